"""rosbag2-layout MCAP bags with rclpy messages: the ROS side of :mod:`npam_ros.io.bag`.

:mod:`npam_ros.io.bag` reads and writes the container and its metadata and
imports no ROS code.  This module adds what needs rclpy and the installed
message packages: message classes by type name, (de)serialisation with
:mod:`rclpy.serialization`, and QoS dictionaries turned back into
``rclpy.qos.QoSProfile``.  :class:`BagReader` here decodes by default and
:class:`BagWriter` gains :meth:`BagWriter.write_message`.
"""

from __future__ import annotations

import importlib
from typing import Any, Dict, Optional

from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, \
    ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message

from npam_ros.io import bag as _bag
from npam_ros.io.bag import (BagMessage, DEFAULT_QOS_PROFILE, DURABILITY_NAMES, enum_value,
                             HISTORY_NAMES, INFINITE_DURATION, LIVELINESS_NAMES,
                             message_definition, MessageCodec, normalize_type_name,
                             qos_profile_from_rclpy, qos_profiles_from_yaml,
                             qos_profiles_to_yaml, RELIABILITY_NAMES, ROSBAG2_METADATA_VERSION,
                             TopicInfo, type_description_hash)

__all__ = [
    'BagMessage', 'BagReader', 'BagWriter', 'TopicInfo', 'DEFAULT_QOS_PROFILE',
    'ROSBAG2_METADATA_VERSION', 'RclpyCodec', 'get_message_class', 'message_definition',
    'normalize_type_name', 'qos_profiles_from_yaml', 'qos_profiles_to_yaml',
    'qos_profile_from_rclpy', 'qos_profile_to_rclpy', 'type_description_hash',
]

_CLASS_CACHE: Dict[str, type] = {}


def get_message_class(type_name: str) -> type:
    """Return the rclpy message class of ``type_name`` (``pkg/msg/Type``).

    Uses ``rosidl_runtime_py.utilities.get_message`` when that package is
    installed, otherwise imports ``pkg.msg`` directly.  Raises ValueError
    naming the type when it is not installed.
    """
    full = normalize_type_name(type_name)
    cls = _CLASS_CACHE.get(full)
    if cls is not None:
        return cls
    pkg, ns, name = full.split('/')
    try:
        try:
            from rosidl_runtime_py.utilities import get_message
        except ImportError:
            cls = getattr(importlib.import_module(f'{pkg}.{ns}'), name)
        else:
            cls = get_message(full)
    except (ImportError, AttributeError, ValueError) as exc:
        raise ValueError(f'message type {full!r} is not installed: {exc}') from None
    _CLASS_CACHE[full] = cls
    return cls


def qos_profile_to_rclpy(profile: Dict[str, Any]):
    """Build an ``rclpy.qos.QoSProfile`` from a rosbag2 QoS dictionary (v8 ints or v9 names).

    Durations left at rosbag2's infinite value or at zero become the rmw
    default, as ``ros2 bag play`` does.
    """
    history = HistoryPolicy(enum_value(HISTORY_NAMES, profile.get('history', 1), 'history'))
    depth = int(profile.get('depth', 10) or 0)
    if history == HistoryPolicy.KEEP_LAST and depth <= 0:
        depth = 10
    kwargs = dict(
        history=history, depth=depth,
        reliability=ReliabilityPolicy(
            enum_value(RELIABILITY_NAMES, profile.get('reliability', 1), 'reliability')),
        durability=DurabilityPolicy(
            enum_value(DURABILITY_NAMES, profile.get('durability', 2), 'durability')),
        liveliness=LivelinessPolicy(
            enum_value(LIVELINESS_NAMES, profile.get('liveliness', 1), 'liveliness')),
        avoid_ros_namespace_conventions=bool(
            profile.get('avoid_ros_namespace_conventions', False)),
    )
    for key in ('deadline', 'lifespan', 'liveliness_lease_duration'):
        d = profile.get(key) or {}
        sec, nsec = int(d.get('sec', 0)), int(d.get('nsec', 0))
        if (sec, nsec) != (0, 0) and sec < INFINITE_DURATION['sec'] and sec < 0x7FFFFFFF:
            kwargs[key] = Duration(seconds=sec, nanoseconds=nsec)
    return QoSProfile(**kwargs)


class RclpyCodec(MessageCodec):
    """Message classes of the installed packages, (de)serialised by :mod:`rclpy.serialization`."""

    def message_class(self, type_name: str) -> type:
        """See :func:`get_message_class`."""
        return get_message_class(type_name)

    def deserialize(self, data: bytes, cls: type) -> Any:
        """:func:`rclpy.serialization.deserialize_message`."""
        return deserialize_message(data, cls)

    def serialize(self, msg: Any) -> bytes:
        """:func:`rclpy.serialization.serialize_message`."""
        return serialize_message(msg)


RCLPY_CODEC = RclpyCodec()


class BagReader(_bag.BagReader):
    """:class:`npam_ros.io.bag.BagReader` whose messages are decoded rclpy messages."""

    codec = RCLPY_CODEC


class BagWriter(_bag.BagWriter):
    """:class:`npam_ros.io.bag.BagWriter` that also writes rclpy messages."""

    def write_message(self, topic: str, msg: Any, log_time_ns: int,
                      publish_time_ns: Optional[int] = None) -> None:
        """Serialise an rclpy message with :func:`rclpy.serialization.serialize_message`."""
        self.write(topic, RCLPY_CODEC.serialize(msg), log_time_ns, publish_time_ns)
