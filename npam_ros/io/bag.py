"""MCAP bag I/O in rosbag2's layout (pure Python, no node code).

A bag is a directory ``NAME/`` holding ``NAME_0.mcap``, ``NAME_1.mcap`` … (one
per split) and ``metadata.yaml``, as ``ros2 bag record -s mcap`` writes it in
ROS 2 Jazzy (rosbag2 metadata version 9):

* MCAP profile ``ros2``; one schema per message type, encoding ``ros2msg``,
  whose text is the type's ``.msg`` file followed by every dependency, each
  introduced by a line of 80 ``=`` and ``MSG: pkg/Type`` (see
  :func:`message_definition`);
* channels with message encoding ``cdr`` and metadata
  ``offered_qos_profiles`` (a YAML list of QoS profiles with string enums,
  see :func:`qos_profiles_to_yaml`) and ``topic_type_hash`` (RIHS01);
* a metadata record named ``rosbag2`` whose ``serialized_metadata`` is the
  bag's metadata as YAML;
* chunked, compressed with zstd or lz4.

:class:`BagWriter` writes such bags (split by size or duration) and keeps
every message in memory while the destination cannot be written, retrying
until it can.  :class:`BagReader` reads them (and single ``.mcap`` files
from other writers) back, as CDR bytes.  This module imports no ROS code:
decoding to message objects goes through a :class:`MessageCodec`, which the
ROS layer supplies (:mod:`npam_ros.ros.rosbag`: rclpy's serialisation).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
import errno
import json
import os
from pathlib import Path
import re
import shutil
import struct
import time
from typing import (Any, Deque, Dict, Iterable, Iterator, List, NamedTuple, Optional, Sequence,
                    Union)

from mcap.exceptions import McapError
from mcap.reader import make_reader, NonSeekingReader
from mcap.records import Channel, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer
import yaml
from zstandard import ZstdError

from npam_ros.core.resources import interface_share_dirs

__all__ = [
    'BagMessage', 'BagReader', 'BagWriter', 'TopicInfo', 'DEFAULT_QOS_PROFILE',
    'MessageCodec', 'ROSBAG2_METADATA_VERSION', 'message_definition',
    'normalize_type_name', 'qos_profiles_from_yaml', 'qos_profiles_to_yaml',
    'qos_profile_from_rclpy', 'type_description_hash',
]

ROSBAG2_METADATA_VERSION = 9
"""Metadata version written by rosbag2 in ROS 2 Jazzy."""

ROS_DISTRO = 'jazzy'
_SEPARATOR = '=' * 80 + '\n'
_PRIMITIVES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'})
# The first token of a field line ("pkg/Type" in "pkg/Type[] name"), as rosbag2 parses it.
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_TYPE_NAME = re.compile(r'^([a-zA-Z][a-zA-Z0-9_]*)/(?:([a-zA-Z][a-zA-Z0-9_]*)/)?'
                        r'([a-zA-Z][a-zA-Z0-9_]*)$')
# RMW_DURATION_INFINITE as rosbag2 writes it.
INFINITE_DURATION = {'sec': 9223372036, 'nsec': 854775807}

DEFAULT_QOS_PROFILE: Dict[str, Any] = {
    'history': 'keep_last', 'depth': 10, 'reliability': 'reliable',
    'durability': 'volatile', 'deadline': dict(INFINITE_DURATION),
    'lifespan': dict(INFINITE_DURATION),
    'liveliness': 'automatic', 'liveliness_lease_duration': dict(INFINITE_DURATION),
    'avoid_ros_namespace_conventions': False,
}
"""A publisher's default offer (``rclpy.qos.QoSProfile(depth=10)``) as rosbag2 writes it."""


# --------------------------------------------------------------------------- types

def normalize_type_name(type_name: str) -> str:
    """Return ``pkg/msg/Type`` for ``pkg/Type`` or ``pkg/msg/Type``; ValueError otherwise."""
    m = _TYPE_NAME.match(str(type_name))
    if not m:
        raise ValueError(f'message type {type_name!r} is invalid: allowed pkg/msg/Type')
    return f'{m.group(1)}/{m.group(2) or "msg"}/{m.group(3)}'


def _find_interface_file(type_name: str, suffix: str) -> Path:
    pkg, ns, name = normalize_type_name(type_name).split('/')
    for share in interface_share_dirs():
        candidate = share / pkg / ns / f'{name}{suffix}'
        if candidate.is_file():
            return candidate
    raise ValueError(f'message type {type_name!r} is not installed: no {pkg}/{ns}/{name}{suffix} '
                     f'under {", ".join(str(d) for d in interface_share_dirs())}')


def _msg_dependencies(text: str, package: str) -> List[str]:
    deps = set()
    for m in _FIELD_TYPE.finditer(text):
        token = m.group(1)
        if token in _PRIMITIVES:
            continue
        deps.add(token if '/' in token else f'{package}/{token}')
    return sorted(deps)


def message_definition(type_name: str) -> str:
    r"""Full ``ros2msg`` schema text of ``type_name`` from the installed ``.msg`` files.

    The text is the type's own ``.msg`` followed, depth first and in sorted
    order of each file's dependencies, by every message it uses once, each
    preceded by ``"\\n" + "=" * 80 + "\\nMSG: pkg/Type\\n"`` exactly as rosbag2's
    local message definition source concatenates them.  Raises ValueError
    naming the type when a ``.msg`` file is missing.
    """
    seen = set()

    def expand(name: str, depth: int) -> str:
        if depth <= 0:
            raise ValueError(f'message type {type_name!r}: dependency recursion too deep')
        path = _find_interface_file(name, '.msg')
        text = path.read_text(encoding='utf-8')
        out = text
        for dep in _msg_dependencies(text, normalize_type_name(name).split('/')[0]):
            if dep in seen:
                continue
            seen.add(dep)
            out += '\n' + _SEPARATOR + f'MSG: {dep}\n' + expand(dep, depth - 1)
        return out

    return expand(type_name, 50)


def type_description_hash(type_name: str) -> str:
    """RIHS01 type hash of ``type_name`` from its installed ``.json`` description, or ''."""
    try:
        path = _find_interface_file(type_name, '.json')
        hashes = json.loads(path.read_text(encoding='utf-8'))['type_hashes']
    except (ValueError, KeyError, OSError):
        return ''
    full = normalize_type_name(type_name)
    for entry in hashes:
        if entry.get('type_name') == full:
            return str(entry.get('hash_string', ''))
    return ''


# --------------------------------------------------------------------------- QoS

HISTORY_NAMES = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
RELIABILITY_NAMES = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
                     4: 'best_available'}
DURABILITY_NAMES = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
                    4: 'best_available'}
LIVELINESS_NAMES = {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic', 4: 'unknown',
                    5: 'best_available'}


def _duration_dict(d) -> Dict[str, int]:
    ns = int(d.nanoseconds)
    if ns <= 0 or ns >= INFINITE_DURATION['sec'] * 10**9:
        return dict(INFINITE_DURATION) if ns != 0 else {'sec': 0, 'nsec': 0}
    return {'sec': ns // 10**9, 'nsec': ns % 10**9}


def qos_profile_from_rclpy(qos) -> Dict[str, Any]:
    """Convert an ``rclpy.qos.QoSProfile`` to rosbag2's (version 9) dictionary form."""
    return {
        'history': HISTORY_NAMES.get(int(qos.history), 'unknown'),
        'depth': int(qos.depth),
        'reliability': RELIABILITY_NAMES.get(int(qos.reliability), 'unknown'),
        'durability': DURABILITY_NAMES.get(int(qos.durability), 'unknown'),
        'deadline': _duration_dict(qos.deadline),
        'lifespan': _duration_dict(qos.lifespan),
        'liveliness': LIVELINESS_NAMES.get(int(qos.liveliness), 'unknown'),
        'liveliness_lease_duration': _duration_dict(qos.liveliness_lease_duration),
        'avoid_ros_namespace_conventions': bool(qos.avoid_ros_namespace_conventions),
    }


def enum_value(table: Dict[int, str], value, what: str) -> int:
    """The integer of a QoS policy given as rosbag2's name or as an integer (v8 bags)."""
    if isinstance(value, bool):
        raise ValueError(f'QoS {what} = {value!r} is invalid')
    if isinstance(value, int):
        return value
    inverse = {v: k for k, v in table.items()}
    if str(value) not in inverse:
        raise ValueError(f'QoS {what} = {value!r} is invalid: allowed {sorted(inverse)}')
    return inverse[str(value)]


def qos_profiles_to_yaml(profiles: Sequence[Any]) -> str:
    """Serialise QoS profiles (dicts or rclpy QoSProfiles) as rosbag2's YAML string.

    This is the value of the MCAP channel metadata ``offered_qos_profiles``:
    a YAML block sequence of mappings with keys in rosbag2's order, string
    enums (metadata version 9) and ``{sec, nsec}`` durations; ``''`` for none.
    """
    dicts = [p if isinstance(p, dict) else qos_profile_from_rclpy(p) for p in profiles]
    if not dicts:
        return ''
    ordered = [{k: d.get(k, DEFAULT_QOS_PROFILE[k]) for k in DEFAULT_QOS_PROFILE} for d in dicts]
    return yaml.safe_dump(ordered, default_flow_style=False, sort_keys=False).rstrip('\n')


def qos_profiles_from_yaml(text: str) -> List[Dict[str, Any]]:
    """Parse an ``offered_qos_profiles`` YAML string (or list) into a list of dicts."""
    if text in (None, ''):
        return []
    data = yaml.safe_load(text) if isinstance(text, str) else text
    if not isinstance(data, list) or not all(isinstance(d, dict) for d in data):
        raise ValueError(f'offered_qos_profiles = {text!r} is invalid: allowed a YAML list '
                         'of QoS mappings')
    return data


# --------------------------------------------------------------------------- records

@dataclass
class TopicInfo:
    """A recorded topic: name, type, serialization format and offered QoS."""

    name: str
    type: str
    offered_qos_profiles: List[Dict[str, Any]] = field(default_factory=list)
    type_description_hash: str = ''
    serialization_format: str = 'cdr'
    message_count: int = 0


class BagMessage(NamedTuple):
    """One message read from a bag (unpacks as ``topic, msg, log_time_ns, publish_time_ns``)."""

    topic: str
    msg: Any
    log_time_ns: int
    publish_time_ns: int


def _stamp_dict(ns: int) -> Dict[str, int]:
    return {'nanoseconds_since_epoch': int(ns)}


class _SpoolFile:
    """Write-only byte stream that never loses data when the destination fails.

    Bytes that cannot be written (file not creatable, disk full, size limit)
    are kept in memory, in order, and written on the next :meth:`retry`; the
    MCAP writer only sees a stream whose :meth:`tell` grows.  A file deleted
    while open (its directory removed) still holds every byte written in the
    inode the descriptor keeps alive: :meth:`check_linked` notices it and
    :meth:`relink` re-creates the file from that descriptor.
    """

    def __init__(self, path: Path, retry_period: float = 0.5,
                 events: Optional[List[str]] = None):
        self.path = path
        self.retry_period = retry_period
        self.events = events if events is not None else []
        self.error: Optional[OSError] = None
        self.deleted = False
        self._fd: Optional[int] = None
        self._offset = 0
        self._backlog = bytearray()
        self._next_retry = 0.0
        self._closed = False
        self._open()

    def _open(self) -> bool:
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            # read access too: a deleted file is copied back from this descriptor
            self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_TRUNC, 0o644)
        except OSError as exc:
            self._fail(exc)
            return False
        return True

    def _fail(self, exc: OSError) -> None:
        self.error = exc
        self._next_retry = time.monotonic() + self.retry_period

    @property
    def failing(self) -> bool:
        """True while bytes wait in memory or the file could not be created."""
        return bool(self._backlog) or (self._fd is None and not self._closed)

    @property
    def pending_bytes(self) -> int:
        """Bytes held in memory, not yet on disk."""
        return len(self._backlog)

    @property
    def orphaned_bytes(self) -> int:
        """Bytes only in a deleted file (alive while its descriptor is open)."""
        return self._offset - len(self._backlog) if self.deleted else 0

    def tell(self) -> int:
        return self._offset

    def write(self, data) -> int:
        n = len(data)
        self._offset += n
        if self._backlog or self._fd is None:
            self._backlog += data
            self.retry()
        else:
            rest = self._write_fd(memoryview(data))
            if rest is not None:
                self._backlog += rest
        return n

    def flush(self) -> None:
        """Nothing to do: every write goes to the file descriptor at once."""

    def _write_fd(self, view: memoryview) -> Optional[memoryview]:
        """Write ``view``; return the unwritten tail on error, else None."""
        while len(view):
            try:
                written = os.write(self._fd, view)
            except InterruptedError:
                continue
            except OSError as exc:
                if exc.filename is None:   # write(2) errors name no file: name it
                    exc = type(exc)(exc.errno, exc.strerror, str(self.path))
                self._fail(exc)
                return view
            view = view[written:]
        return None

    def check_linked(self) -> bool:
        """False (and :attr:`deleted` set) when the open file was deleted or replaced."""
        if self._fd is None or self._closed or self.deleted:
            return not self.deleted
        try:
            st = os.fstat(self._fd)
            cur = os.stat(self.path)
            gone = st.st_nlink == 0 or (cur.st_ino, cur.st_dev) != (st.st_ino, st.st_dev)
        except FileNotFoundError:
            gone = True
        except OSError as exc:   # e.g. a directory no longer searchable
            self._fail(exc)
            return True
        if gone:
            self.deleted = True
            self._fail(FileNotFoundError(errno.ENOENT, 'file deleted while recording',
                                         str(self.path)))
        return not gone

    def relink(self) -> bool:
        """Re-create a deleted file (and its directory) from the open descriptor's bytes."""
        size = self._offset - len(self._backlog)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_TRUNC, 0o644)
        except OSError as exc:
            self._fail(exc)
            return False
        try:
            pos = 0
            while pos < size:
                block = os.pread(self._fd, min(1 << 20, size - pos), pos)
                if not block:
                    raise OSError(errno.EIO, 'short read of the deleted file', str(self.path))
                view = memoryview(block)
                while len(view):
                    view = view[os.write(fd, view):]
                pos += len(block)
        except OSError as exc:
            os.close(fd)
            self._fail(exc)
            return False
        os.close(self._fd)
        self._fd = fd
        self.deleted = False
        if not self._backlog:
            self.error = None
        self.events.append(f'bag file {self.path} was deleted while recording: re-created it '
                           f'from the open file ({size} bytes, nothing lost)')
        return True

    def retry(self, force: bool = False) -> bool:
        """Try to write the backlog (re-create a deleted file); True when nothing is pending."""
        if self._closed or (not self._backlog and self._fd is not None and not self.deleted):
            return True
        if not force and time.monotonic() < self._next_retry:
            return False
        if self._fd is None and not self._open():
            return False
        if self.deleted and not self.relink():
            return False
        rest = self._write_fd(memoryview(self._backlog))
        if rest is None:
            self._backlog = bytearray()
            self.error = None
            return True
        self._backlog = bytearray(rest)
        return False

    def fsync(self) -> bool:
        """``fsync`` the file; False (the error kept) when that fails."""
        if self._fd is None or self._closed:
            return self._closed
        try:
            os.fsync(self._fd)
        except OSError as exc:
            self._fail(exc)
            return False
        return True

    def close(self, sync: bool = True) -> bool:
        """Write what is pending, ``fsync`` if ``sync``, and close; False on failure."""
        if self._closed:
            return True
        if not self.check_linked() and not self.relink():
            return False    # the descriptor holds the only copy: keep it open
        if not self.retry(force=True):
            return False
        if sync:
            try:
                os.fsync(self._fd)
            except OSError:
                pass
        os.close(self._fd)
        self._fd = None
        self._closed = True
        return True


class _OpenFile:
    """Bookkeeping of one split file."""

    def __init__(self, path: Path, writer, spool: _SpoolFile):
        self.path = path
        self.writer = writer
        self.spool = spool
        self.channel_ids: Dict[str, int] = {}
        self.schema_ids: Dict[str, int] = {}
        self.message_count = 0
        self.counts: Dict[str, int] = {}
        self.start_ns: Optional[int] = None
        self.end_ns: Optional[int] = None
        self.finished = False


FSYNC_POLICIES = ('never', 'close', 'flush')
"""When :class:`BagWriter` calls ``fsync``: never, when a file is closed, or at every flush."""

DROP_POLICIES = ('oldest', 'newest')
"""Which messages a full memory spool drops: the oldest it holds, or the ones arriving."""


def bag_metadata(topics: Iterable[TopicInfo], files: Sequence[Dict[str, Any]]
                 ) -> Dict[str, Any]:
    """rosbag2 metadata (version 9) of ``topics`` in ``files`` (each a rosbag2 file entry).

    Every file entry holds ``path``, ``starting_time``, ``duration`` and
    ``message_count`` as rosbag2 writes them; the bag's start, duration and
    count follow from them.
    """
    starts = [e['starting_time']['nanoseconds_since_epoch'] for e in files
              if e['message_count']]
    ends = [e['starting_time']['nanoseconds_since_epoch'] + e['duration']['nanoseconds']
            for e in files if e['message_count']]
    start = min(starts) if starts else 0
    topic_list = []
    for info in topics:
        topic_list.append({
            'topic_metadata': {
                'name': info.name, 'type': info.type,
                'serialization_format': info.serialization_format,
                'offered_qos_profiles': [
                    {k: p.get(k, DEFAULT_QOS_PROFILE[k]) for k in DEFAULT_QOS_PROFILE}
                    for p in info.offered_qos_profiles],
                'type_description_hash': info.type_description_hash,
            },
            'message_count': info.message_count,
        })
    return {'rosbag2_bagfile_information': {
        'version': ROSBAG2_METADATA_VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': (max(ends) - start) if ends else 0},
        'starting_time': _stamp_dict(start),
        'message_count': sum(int(e['message_count']) for e in files),
        'topics_with_message_count': topic_list,
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [e['path'] for e in files],
        'files': [dict(e) for e in files],
        'custom_data': None,
        'ros_distro': ROS_DISTRO,
    }}


def _write_yaml_atomically(path: Path, data: Dict[str, Any], sync: bool) -> None:
    """Write ``data`` as YAML to ``path`` through a temporary file (OSError on failure)."""
    tmp = path.with_name(path.name + '.tmp')
    with open(tmp, 'w', encoding='utf-8') as stream:
        # libyaml's emitter where installed (faster than the pure-Python one)
        yaml.dump(data, stream, Dumper=getattr(yaml, 'CSafeDumper', yaml.SafeDumper),
                  default_flow_style=False, sort_keys=False)
        if sync:
            stream.flush()
            os.fsync(stream.fileno())
    os.replace(tmp, path)
    if sync:
        dir_fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)


class BagWriter:
    """Write a rosbag2-layout MCAP bag directory, split by size or duration.

    Example::

        with BagWriter('out/run1') as bag:
            bag.add_topic('/wrench', 'geometry_msgs/msg/WrenchStamped')
            bag.write('/wrench', cdr_bytes, log_time_ns)

    writes ``out/run1/run1_0.mcap`` and ``out/run1/metadata.yaml``.

    Parameters
    ----------
    path: the bag directory (created; must not exist unless ``overwrite``).
    compression: ``'zstd'`` (default), ``'lz4'`` or ``'none'`` chunk compression.
    chunk_size: uncompressed chunk size in bytes.
    max_bagfile_size: split to a new file once a file reaches this many bytes (0: never).
    max_bagfile_duration: split once a file spans this many seconds of log time (0: never).
    overwrite: remove an existing bag of the same name first.
    retry_period: seconds between attempts to write to a failing destination.
    fsync: ``'close'`` (default: each file when it is closed), ``'flush'`` (also at
        every :meth:`checkpoint`, with ``metadata.yaml`` and the directory) or ``'never'``.
    max_pending_bytes: memory the bag may hold for a failing destination, in bytes
        (0: no limit); past it messages are dropped and counted (:attr:`dropped`).
    drop_policy: ``'oldest'`` (default: the oldest held messages make room) or
        ``'newest'`` (arriving messages are dropped).

    A ``path`` ending in ``.mcap`` writes that single file instead of a
    directory (no split, no ``metadata.yaml``; the ``rosbag2`` record inside
    the file still describes it), as ``ros2 bag play FILE.mcap`` accepts.

    ``metadata.yaml`` exists from the start and :meth:`checkpoint` keeps it
    current; :meth:`checkpoint` also finishes the open MCAP chunk, so a
    process killed afterwards loses nothing written before it
    (:func:`recover_bag` then makes the bag whole again).

    Writing never raises for an unwritable destination, a full disk or a
    deleted directory: the data stay in memory (see :attr:`pending_bytes` and
    :attr:`error`), a deleted directory is re-created with the open file
    copied back, and every later call, or :meth:`flush`, tries again.
    """

    def __init__(self, path: Union[str, os.PathLike], *, compression: str = 'zstd',
                 chunk_size: int = 1024 * 1024, max_bagfile_size: int = 0,
                 max_bagfile_duration: float = 0.0, overwrite: bool = False,
                 retry_period: float = 0.5, fsync: str = 'close', max_pending_bytes: int = 0,
                 drop_policy: str = 'oldest'):
        """Open the bag (see the class documentation for the arguments)."""
        comp = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE, '': CompressionType.NONE}
        if str(compression).lower() not in comp:
            raise ValueError(f'compression = {compression!r} is invalid: allowed zstd, lz4, none')
        if int(chunk_size) < 1024:
            raise ValueError(f'chunk_size = {chunk_size} is invalid: allowed [1024, inf) bytes')
        if int(max_bagfile_size) < 0:
            raise ValueError(f'max_bagfile_size = {max_bagfile_size} is invalid: allowed '
                             '0 (no split) or [1024, inf) bytes')
        if 0 < int(max_bagfile_size) < 1024:
            raise ValueError(f'max_bagfile_size = {max_bagfile_size} is invalid: allowed '
                             '0 (no split) or [1024, inf) bytes')
        if not float(max_bagfile_duration) >= 0.0:
            raise ValueError(f'max_bagfile_duration = {max_bagfile_duration} is invalid: '
                             'allowed 0 (no split) or (0, inf) s')
        if fsync not in FSYNC_POLICIES:
            raise ValueError(f'fsync = {fsync!r} is invalid: allowed one of '
                             f'{", ".join(FSYNC_POLICIES)}')
        if int(max_pending_bytes) < 0:
            raise ValueError(f'max_pending_bytes = {max_pending_bytes} is invalid: allowed '
                             '0 (no limit) or [1, inf) bytes')
        if drop_policy not in DROP_POLICIES:
            raise ValueError(f'drop_policy = {drop_policy!r} is invalid: allowed one of '
                             f'{", ".join(DROP_POLICIES)}')
        self.path = Path(path)
        self.single_file = self.path.suffix == '.mcap'
        if self.single_file and (int(max_bagfile_size) or float(max_bagfile_duration)):
            raise ValueError(f'bag path {self.path} is a single .mcap file: it cannot be split '
                             '(give a directory path to split)')
        self.name = self.path.stem if self.single_file else self.path.name
        if not self.name:
            raise ValueError(f'bag path = {str(path)!r} is invalid: allowed a directory name')
        if self.path.exists() and not overwrite:
            raise ValueError(f'bag path {self.path} already exists (pass overwrite=True)')
        if self.path.exists() and overwrite:
            if self.path.is_dir():
                shutil.rmtree(self.path)
            else:
                self.path.unlink()
        self._compression = comp[str(compression).lower()]
        self._compression_name = str(compression).lower()
        self._chunk_size = int(chunk_size)
        self.max_bagfile_size = int(max_bagfile_size)
        self.max_bagfile_duration_ns = int(float(max_bagfile_duration) * 1e9)
        self._retry_period = float(retry_period)
        self.fsync_policy = fsync
        self.max_pending_bytes = int(max_pending_bytes)
        self.drop_policy = drop_policy
        self.topics: Dict[str, TopicInfo] = {}
        self._definitions: Dict[str, str] = {}
        self._closed_files: List[Dict[str, Any]] = []
        self._closed_counts: List[Dict[str, int]] = []
        self._retired: List[_OpenFile] = []
        self._file: Optional[_OpenFile] = None
        self._next_index = 0
        self.message_count = 0
        self.dropped = 0
        """Messages dropped because the memory held for a failing destination was full."""
        self.dropped_by_topic: Dict[str, int] = {}
        self.lost_files: List[str] = []
        """Finished files of the bag deleted from the disk while recording."""
        self.lost_messages = 0
        """Messages in :attr:`lost_files`."""
        self._queue: Deque[tuple] = deque()
        self._queued_bytes = 0
        self._events: List[str] = []
        self._start_ns: Optional[int] = None
        self._end_ns: Optional[int] = None
        self._closed = False
        self._metadata_stale = False
        self._metadata_error: Optional[OSError] = None
        self._metadata_signature: Optional[tuple] = None
        self._extra_metadata: Dict[str, Dict[str, str]] = {}
        self._open_next()
        self._metadata_stale = not self._write_metadata_file()

    # ---- files
    def _file_path(self, index: int) -> Path:
        if self.single_file:
            return self.path
        return self.path / f'{self.name}_{index}.mcap'

    def _open_next(self) -> None:
        path = self._file_path(self._next_index)
        self._next_index += 1
        spool = _SpoolFile(path, self._retry_period, self._events)
        chunk_size = self._chunk_size
        if self.max_bagfile_size:
            # The file grows a chunk at a time: keep chunks small against the split size.
            chunk_size = max(1024, min(chunk_size, self.max_bagfile_size // 4))
        writer = Writer(spool, chunk_size=chunk_size, compression=self._compression)
        writer.start(profile='ros2', library='npam_ros mcap_io (python mcap)')
        self._file = _OpenFile(path, writer, spool)
        for info in self.topics.values():
            self._register(info)
        for name, data in self._extra_metadata.items():
            writer.add_metadata(name, data)

    def _register(self, info: TopicInfo) -> int:
        f = self._file
        schema_id = f.schema_ids.get(info.type)
        if schema_id is None:
            text = self._definitions[info.type]
            schema_id = f.writer.register_schema(info.type, 'ros2msg', text.encode('utf-8'))
            f.schema_ids[info.type] = schema_id
        metadata = {'offered_qos_profiles': qos_profiles_to_yaml(info.offered_qos_profiles),
                    'topic_type_hash': info.type_description_hash}
        cid = f.writer.register_channel(info.name, 'cdr', schema_id, metadata)
        f.channel_ids[info.name] = cid
        f.counts[info.name] = 0
        return cid

    def _file_entry(self, f: _OpenFile) -> Dict[str, Any]:
        start = f.start_ns or 0
        return {'path': f.path.name, 'starting_time': _stamp_dict(start),
                'duration': {'nanoseconds': (f.end_ns or start) - start},
                'message_count': f.message_count}

    def _finish_file(self) -> None:
        f = self._file
        self._file = None
        entry = self._file_entry(f)
        self._closed_files.append(entry)
        self._closed_counts.append(dict(f.counts))
        f.writer.add_metadata('rosbag2', {
            'serialized_metadata': yaml.safe_dump(self.metadata()['rosbag2_bagfile_information'],
                                                  default_flow_style=False, sort_keys=False)})
        f.writer.finish()
        f.finished = True
        if not f.spool.close(sync=self.fsync_policy != 'never'):
            self._retired.append(f)

    def add_metadata(self, name: str, data: Dict[str, str]) -> None:
        """Add a key-value metadata record (other than ``rosbag2``) to every file."""
        self._check_open()
        if name == 'rosbag2':
            raise ValueError("metadata name 'rosbag2' is reserved for the bag's own metadata")
        self._extra_metadata[name] = {str(k): str(v) for k, v in data.items()}
        self._file.writer.add_metadata(name, self._extra_metadata[name])

    def split(self) -> None:
        """Close the current file and continue in the next ``NAME_<i+1>.mcap``."""
        self._check_open()
        self._finish_file()
        self._open_next()
        # on a failing destination the old file list stays on disk: rewrite it on recovery
        self._metadata_stale = not self._write_metadata_file()

    def _check_files(self) -> None:
        """Notice files deleted while recording; re-create the open ones from their bytes."""
        open_files = self._retired + ([self._file] if self._file is not None else [])
        for f in open_files:
            if not f.spool.check_linked() and f.spool.relink():
                self._metadata_stale = True
        if self.single_file:
            return
        still_open = {f.path.name for f in open_files}
        for i in reversed(range(len(self._closed_files))):
            entry = self._closed_files[i]
            if entry['path'] in still_open or (self.path / entry['path']).exists():
                continue
            counts = self._closed_counts.pop(i)
            del self._closed_files[i]
            self.lost_files.insert(0, entry['path'])
            self.lost_messages += int(entry['message_count'])
            for topic, n in counts.items():
                self.topics[topic].message_count -= n
            self._metadata_stale = True
            self._events.append(
                f'bag file {self.path / entry["path"]} (closed) was deleted while recording: '
                f'its {entry["message_count"]} messages are lost')

    def take_events(self) -> List[str]:
        """What happened to the bag's files since the last call (deleted, re-created)."""
        events = list(self._events)
        self._events.clear()   # the list is shared with the files' spools
        return events

    # ---- topics and messages
    def _check_open(self) -> None:
        if self._closed:
            raise ValueError(f'bag {self.path} is closed')

    def add_topic(self, name: str, type_name: str,
                  offered_qos_profiles: Optional[Sequence[Any]] = None,
                  definition: Optional[str] = None) -> TopicInfo:
        """Declare a topic; its ``ros2msg`` schema is built from the installed ``.msg`` files.

        ``offered_qos_profiles`` are dicts (rosbag2 form) or rclpy QoSProfiles;
        default: one publisher with rclpy's default offer.  ``definition``
        overrides the schema text.  Raises ValueError naming the type when its
        ``.msg`` files are not installed, or if the topic exists with another type.
        """
        self._check_open()
        full = normalize_type_name(type_name)
        if name in self.topics:
            if self.topics[name].type != full:
                raise ValueError(f'topic {name!r} already recorded as {self.topics[name].type}, '
                                 f'not {full}')
            return self.topics[name]
        if full not in self._definitions:
            self._definitions[full] = (definition if definition is not None
                                       else message_definition(full))
        profiles = (list(offered_qos_profiles) if offered_qos_profiles is not None
                    else [dict(DEFAULT_QOS_PROFILE)])
        profiles = [p if isinstance(p, dict) else qos_profile_from_rclpy(p) for p in profiles]
        info = TopicInfo(name=name, type=full, offered_qos_profiles=profiles,
                         type_description_hash=type_description_hash(full))
        self.topics[name] = info
        self._register(info)
        return info

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: Optional[int] = None, sequence: int = 0) -> None:
        """Append one CDR-serialised message of a declared topic.

        While the destination fails, messages wait in memory (at most
        ``max_pending_bytes``, then ``drop_policy`` applies) and are written,
        in order, once it accepts data again.
        """
        f = self._file
        cid = f.channel_ids.get(topic) if f is not None else None
        if cid is None:
            self._check_open()
            raise ValueError(f'topic {topic!r} was not added to bag {self.path}')
        log_time_ns = int(log_time_ns)
        publish_time_ns = log_time_ns if publish_time_ns is None else int(publish_time_ns)
        if not (0 <= log_time_ns < 2**64 and 0 <= publish_time_ns < 2**64):
            raise ValueError(f'{topic}: log_time_ns = {log_time_ns} / publish_time_ns = '
                             f'{publish_time_ns} is invalid: allowed [0, 2^64) ns')
        if self._queue or f.spool.failing:
            self._enqueue((topic, data, log_time_ns, publish_time_ns, sequence))
            self._write_queued(force=False)
            return
        self._append(topic, data, log_time_ns, publish_time_ns, sequence)

    def _append(self, topic: str, data, log_time_ns: int, publish_time_ns: int,
                sequence: int) -> None:
        f = self._file
        if f.message_count and (
                (self.max_bagfile_size and f.spool.tell() >= self.max_bagfile_size)
                or (self.max_bagfile_duration_ns
                    and log_time_ns - f.start_ns >= self.max_bagfile_duration_ns)):
            self.split()
            f = self._file
        f.writer.add_message(f.channel_ids[topic], log_time_ns, data, publish_time_ns,
                             sequence)
        if f.start_ns is None:
            f.start_ns = log_time_ns
        if self._start_ns is None:
            self._start_ns = log_time_ns
        f.start_ns = min(f.start_ns, log_time_ns)
        f.end_ns = log_time_ns if f.end_ns is None else max(f.end_ns, log_time_ns)
        self._start_ns = min(self._start_ns, log_time_ns)
        self._end_ns = log_time_ns if self._end_ns is None else max(self._end_ns, log_time_ns)
        f.message_count += 1
        f.counts[topic] += 1
        self.topics[topic].message_count += 1
        self.message_count += 1

    def _drop(self, topic: str) -> None:
        self.dropped += 1
        self.dropped_by_topic[topic] = self.dropped_by_topic.get(topic, 0) + 1

    def _enqueue(self, item: tuple) -> None:
        """Hold a message for the failing destination, within ``max_pending_bytes``."""
        size = len(item[1])
        limit = self.max_pending_bytes
        if limit and self.memory_bytes + size > limit:
            if self.drop_policy == 'oldest':
                while self._queue and self.memory_bytes + size > limit:
                    old = self._queue.popleft()
                    self._queued_bytes -= len(old[1])
                    self._drop(old[0])
            if self.memory_bytes + size > limit:
                self._drop(item[0])
                return
        self._queue.append((item[0], bytes(item[1])) + tuple(item[2:]))
        self._queued_bytes += size

    def _write_queued(self, force: bool) -> bool:
        """Retry the open file and, once it takes data, write the held messages; True if done."""
        f = self._file
        if f is None:
            return not self._queue
        if f.spool.failing and not f.spool.retry(force=force):
            return False
        while self._queue:
            if self._file.spool.failing:
                return False
            item = self._queue.popleft()
            self._queued_bytes -= len(item[1])
            self._append(*item)
        return not self._file.spool.failing

    # ---- state
    @property
    def files(self) -> List[Path]:
        """Paths of the files written so far, including the open one."""
        base = self.path.parent if self.single_file else self.path
        paths = [base / e['path'] for e in self._closed_files]
        if self._file is not None:
            paths.append(self._file.path)
        return paths

    @property
    def queued_messages(self) -> int:
        """Messages held in memory because the destination fails (not yet in a file)."""
        return len(self._queue)

    @property
    def memory_bytes(self) -> int:
        """Bytes held in memory for a failing destination (file bytes and messages)."""
        total = sum(f.spool.pending_bytes for f in self._retired) + self._queued_bytes
        if self._file is not None:
            total += self._file.spool.pending_bytes
        return total

    @property
    def pending_bytes(self) -> int:
        """Bytes accepted but not yet on disk: held in memory, or only in a deleted file."""
        total = self.memory_bytes + sum(f.spool.orphaned_bytes for f in self._retired)
        if self._file is not None:
            total += self._file.spool.orphaned_bytes
        return total

    @property
    def error(self) -> Optional[OSError]:
        """The last write error not yet resolved, or None when everything reached the disk."""
        for f in self._retired + ([self._file] if self._file else []):
            if f.spool.error is not None and (f.spool.failing or f.spool.deleted):
                return f.spool.error
        if self._metadata_stale and self._metadata_error is not None:
            return self._metadata_error
        return None

    @property
    def error_text(self) -> str:
        """:attr:`error` in words (``No space left on device (PATH)``), or ``''``."""
        err = self.error
        if err is None:
            return ''
        text = err.strerror or str(err) or type(err).__name__
        return f'{text} ({err.filename})' if err.filename else text

    def flush(self, force: bool = True) -> bool:
        """Retry writing what is held in memory; return True when nothing is pending.

        Messages still inside the open MCAP chunk are written when the chunk
        fills, at :meth:`checkpoint` or at :meth:`close`.
        """
        self._check_files()
        ok = True
        still = []
        for f in self._retired:
            if f.spool.close(sync=self.fsync_policy != 'never'):
                continue
            ok = False
            still.append(f)
        self._retired = still
        if self._file is not None and (not self._write_queued(force=force)
                                       or self._file.spool.deleted):
            ok = False
        if ok and (self._closed or self._metadata_stale):
            # e.g. the disk is still full: a stale metadata.yaml would hide split files
            ok = self._write_metadata_file()
            self._metadata_stale = not ok
        return ok

    def checkpoint(self) -> bool:
        """Put everything written so far in the file and make ``metadata.yaml`` current.

        Finishes the open MCAP chunk (``mcap.writer.Writer.flush``), retries a
        failing destination, re-creates deleted files, rewrites
        ``metadata.yaml`` when it changed and, with ``fsync='flush'``,
        ``fsync``s both.  After it returns True a killed process has lost
        nothing written before the call.
        """
        if self._closed:
            return self.flush()
        self._file.writer.flush()
        ok = self.flush(force=False)
        if ok and self.fsync_policy == 'flush':
            ok = self._file.spool.fsync()
        if ok:
            ok = self._write_metadata_file(only_if_changed=True)
            self._metadata_stale = not ok
        return ok

    def metadata(self) -> Dict[str, Any]:
        """Return the bag's rosbag2 metadata, version 9, as a dictionary."""
        files = list(self._closed_files)
        if self._file is not None:
            files.append(self._file_entry(self._file))
        return bag_metadata(self.topics.values(), files)

    def _write_metadata_file(self, only_if_changed: bool = False) -> bool:
        if self.single_file:
            return True
        signature = (self.message_count, len(self.topics), len(self.files),
                     len(self.lost_files))
        if only_if_changed and signature == self._metadata_signature:
            return True
        try:
            _write_yaml_atomically(self.path / 'metadata.yaml', self.metadata(),
                                   self.fsync_policy == 'flush')
        except OSError as exc:
            self._metadata_error = exc
            return False
        self._metadata_error = None
        self._metadata_signature = signature
        return True

    def close(self) -> bool:
        """Finish the open file and write ``metadata.yaml``; safe to call twice.

        Returns True when every byte reached the disk; False when some are
        still held in memory (call :meth:`flush` later to retry).
        """
        if self._closed:
            return self.flush()
        self._write_queued(force=True)
        while self._queue:     # the destination still fails: into the file's memory backlog
            item = self._queue.popleft()
            self._queued_bytes -= len(item[1])
            self._append(*item)
        self._check_files()
        self._finish_file()
        self._closed = True
        return self.flush()

    @property
    def closed(self) -> bool:
        """True once :meth:`close` has been called."""
        return self._closed

    def __enter__(self) -> 'BagWriter':
        """Use as a context manager; the bag is closed on exit."""
        return self

    def __exit__(self, *exc) -> None:
        """Close the bag."""
        self.close()


# --------------------------------------------------------------------------- reading

def yaml_error_line(exc: Exception) -> str:
    """A YAML parser error in one line: the problem and where (line, column or position)."""
    mark = getattr(exc, 'problem_mark', None)
    problem = getattr(exc, 'problem', None)
    if problem and mark is not None:
        context = getattr(exc, 'context', None)
        return (f'{problem} at line {mark.line + 1}, column {mark.column + 1}'
                + (f' ({context})' if context else ''))
    if isinstance(exc, yaml.reader.ReaderError):
        return (f'unacceptable character #x{exc.character:04x} at position {exc.position} '
                '(not YAML text)' if isinstance(exc.character, int)
                else f'{exc.reason} at position {exc.position}')
    return ' '.join(str(exc).split())


def read_metadata_file(path: Union[str, os.PathLike]) -> Dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping of a ``metadata.yaml``.

    Raises ValueError, one line naming the file, for a file that cannot be
    read, is not UTF-8 text (binary), is not valid YAML (the problem with its
    line and column), or lacks the mapping or its ``relative_file_paths``.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ValueError(f'{path}: rosbag2 metadata cannot be read: '
                         f'{exc.strerror or exc}') from None
    try:
        text = raw.decode('utf-8')
    except UnicodeDecodeError as exc:
        raise ValueError(f'{path}: invalid rosbag2 metadata: binary data, not UTF-8 text '
                         f'(byte 0x{raw[exc.start]:02x} at offset {exc.start})') from None
    if '\x00' in text:
        raise ValueError(f'{path}: invalid rosbag2 metadata: binary data, not YAML text '
                         f'(a NUL byte at offset {text.index(chr(0))})')
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ValueError(f'{path}: invalid rosbag2 metadata: not valid YAML: '
                         f'{yaml_error_line(exc)}') from None
    info = data.get('rosbag2_bagfile_information') if isinstance(data, dict) else None
    if not isinstance(info, dict):
        raise ValueError(f'{path}: invalid rosbag2 metadata: allowed a mapping with key '
                         f'rosbag2_bagfile_information, found {type(data).__name__}'
                         + (f' with keys {", ".join(map(str, data))}'
                            if isinstance(data, dict) else ''))
    paths = info.get('relative_file_paths')
    if not isinstance(paths, list) or not all(isinstance(p, str) and p for p in paths):
        raise ValueError(f'{path}: invalid rosbag2 metadata: relative_file_paths = '
                         f'{paths!r} is invalid: allowed a list of file names')
    return info


def _mcap_errors():
    # ZstdError: a corrupt zstd chunk whose CRC is not checked first (CRC 0: none recorded)
    return (McapError, EOFError, OSError, ValueError, KeyError, IndexError, UnicodeDecodeError,
            AssertionError, RuntimeError, TypeError, struct.error, ZstdError)


class MessageCodec:
    """How message objects are made from CDR bytes and back (the ROS layer provides one)."""

    def message_class(self, type_name: str) -> type:
        """The message class of ``type_name`` (``pkg/msg/Type``); ValueError if unknown."""
        raise NotImplementedError

    def deserialize(self, data: bytes, cls: type) -> Any:
        """The message of class ``cls`` in ``data``."""
        raise NotImplementedError

    def serialize(self, msg: Any) -> bytes:
        """The CDR bytes of ``msg``."""
        raise NotImplementedError


class BagReader:
    """Read a rosbag2 MCAP bag directory, or a single ``.mcap`` file.

    ``BagReader(path).messages(topics)`` yields :class:`BagMessage` tuples
    ``(topic, msg, log_time_ns, publish_time_ns)``; ``msg`` is the CDR bytes,
    or the decoded message when the reader has a :attr:`codec` (the ROS
    layer's subclass, :class:`npam_ros.ros.rosbag.BagReader`).  Every problem
    with the data (missing, truncated or corrupt file, unknown topic, type not
    installed) raises ValueError naming
    the file and, where relevant, the topic.  ``allow_truncated=True`` reads
    the intact messages of a file that lacks its summary (a recording killed
    with SIGKILL) instead of raising.
    """

    codec: Optional[MessageCodec] = None
    """Decodes messages; ``None``: :meth:`messages` yields CDR bytes."""

    def __init__(self, path: Union[str, os.PathLike], allow_truncated: bool = False):
        """Open ``path`` and read every file's summary (ValueError naming the problem)."""
        self.path = Path(path)
        self.allow_truncated = allow_truncated
        if self.path.is_dir():
            meta_path = self.path / 'metadata.yaml'
            self.metadata: Optional[Dict[str, Any]] = None
            files: List[Path] = []
            if meta_path.is_file():
                self.metadata = read_metadata_file(meta_path)
                files = [self.path / p for p in self.metadata['relative_file_paths']]
            if not files:
                files = sorted(self.path.glob('*.mcap'), key=_split_index)
            if not files:
                raise ValueError(f'{self.path}: no .mcap file in bag directory')
        elif self.path.is_file():
            self.metadata = None
            files = [self.path]
        else:
            raise ValueError(f'{self.path}: no such bag file or directory')
        for f in files:
            if not f.is_file():
                raise ValueError(f'{f}: file of bag {self.path} is missing')
        self.files = files
        self.topics: Dict[str, TopicInfo] = {}
        self.profile = ''
        self._summaries = [self._read_summary(f) for f in files]

    def _read_summary(self, path: Path):
        try:
            with open(path, 'rb') as stream:
                reader = make_reader(stream, validate_crcs=True)
                header = reader.get_header()
                self.profile = header.profile
                summary = reader.get_summary()
                if summary is None:
                    raise ValueError('no summary section')
                if summary.statistics is None:
                    raise ValueError('no statistics record')
        except _mcap_errors() as exc:
            if self.allow_truncated:
                return self._scan(path)
            raise ValueError(f'{path}: corrupt or truncated MCAP file ({type(exc).__name__}: '
                             f'{exc}); npam bag recover {self.path} keeps its intact '
                             'messages') from None
        counts = summary.statistics.channel_message_counts
        for cid, ch in summary.channels.items():
            schema = summary.schemas.get(ch.schema_id)
            self._add_topic(ch, schema, counts.get(cid, 0))
        return summary

    def _scan(self, path: Path):
        """Fallback for a file without summary: stream its records up to the damage."""
        schemas: Dict[int, Any] = {}
        counts: Dict[int, int] = {}
        with open(path, 'rb') as stream:
            it = NonSeekingReader(stream, validate_crcs=True).iter_messages(
                log_time_order=False)
            try:
                for schema, channel, _ in it:
                    schemas.setdefault(channel.id, (channel, schema))
                    counts[channel.id] = counts.get(channel.id, 0) + 1
            except _mcap_errors():
                pass
        for cid, (channel, schema) in schemas.items():
            self._add_topic(channel, schema, counts[cid])
        return None

    def _add_topic(self, ch, schema, count: int) -> None:
        if schema is None:
            type_name = ''
        else:
            type_name = schema.name
        info = self.topics.get(ch.topic)
        if info is None:
            try:
                qos = qos_profiles_from_yaml(ch.metadata.get('offered_qos_profiles', ''))
            except (ValueError, yaml.YAMLError):
                qos = []
            info = TopicInfo(name=ch.topic, type=type_name, offered_qos_profiles=qos,
                             type_description_hash=ch.metadata.get('topic_type_hash', ''),
                             serialization_format=ch.message_encoding)
            self.topics[ch.topic] = info
        info.message_count += count

    def require_types(self, expected: Dict[str, str]) -> None:
        """Raise ValueError (one line) unless each topic holds messages of its expected type.

        ``expected`` maps topic names (resolved as :meth:`resolve_topic` does)
        to ``pkg/msg/Type``; the error names the file, the topic, the type
        found and the type expected.
        """
        for topic, want in expected.items():
            name = self.resolve_topic(topic)
            found = self.topics[name].type
            try:
                same = normalize_type_name(found) == normalize_type_name(want)
            except ValueError:
                same = False
            if not same:
                raise ValueError(f'{self.path}: topic {name} holds {found or "untyped"} '
                                 f'messages: expected {normalize_type_name(want)}')

    def metadata_records(self, index: int = 0) -> Dict[str, Dict[str, str]]:
        """The MCAP metadata records of file ``index`` by name (``rosbag2`` among them)."""
        path = self.files[index]
        try:
            with open(path, 'rb') as stream:
                reader = make_reader(stream, validate_crcs=True)
                return {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        except _mcap_errors() as exc:
            raise ValueError(f'{path}: corrupt or truncated MCAP file ({type(exc).__name__}: '
                             f'{exc})') from None

    @property
    def message_count(self) -> int:
        """Messages in the bag according to the files' statistics."""
        return sum(t.message_count for t in self.topics.values())

    def resolve_topic(self, topic: str) -> str:
        """Return the bag's name for ``topic`` (tolerating a missing or extra leading '/')."""
        if topic in self.topics:
            return topic
        alt = topic[1:] if topic.startswith('/') else '/' + topic
        if alt in self.topics:
            return alt
        raise ValueError(f'{self.path}: topic {topic!r} not in bag (topics: '
                         f'{", ".join(sorted(self.topics)) or "none"})')

    def messages(self, topics: Optional[Iterable[str]] = None, decode: Optional[bool] = None
                 ) -> Iterator[BagMessage]:
        """Yield messages in log-time order within each file, files in split order.

        ``topics`` restricts to those topics (ValueError naming the file and
        topic when one is absent); ``decode=False`` yields the CDR bytes,
        ``decode=True`` decoded messages (needs a :attr:`codec`); the default
        decodes when the reader has a codec.
        """
        codec = self.codec
        decode = codec is not None if decode is None else decode
        if decode and codec is None:
            raise ValueError(f'{self.path}: decode = True is invalid for a reader without a '
                             'message codec: allowed decode = False (CDR bytes), or '
                             'npam_ros.ros.rosbag.BagReader')
        wanted = None
        if topics is not None:
            wanted = {self.resolve_topic(t) for t in topics}
        classes: Dict[str, type] = {}
        if decode:
            for name, info in self.topics.items():
                if wanted is None or name in wanted:
                    try:
                        classes[name] = codec.message_class(info.type)
                    except ValueError as exc:
                        raise ValueError(f'{self.path}: topic {name!r}: {exc}') from None
        for path, summary in zip(self.files, self._summaries):
            yield from self._iter_file(path, summary, wanted, classes if decode else None,
                                       codec.deserialize if decode else None)

    def _iter_file(self, path, summary, wanted, classes, deserialize):
        with open(path, 'rb') as stream:
            if summary is None:
                reader = NonSeekingReader(stream, validate_crcs=True)
                it = reader.iter_messages(topics=list(wanted) if wanted else None,
                                          log_time_order=False)
            else:
                reader = make_reader(stream, validate_crcs=True)
                it = reader.iter_messages(topics=list(wanted) if wanted else None,
                                          log_time_order=True)
            while True:
                try:
                    _, channel, message = next(it)
                except StopIteration:
                    return
                except _mcap_errors() as exc:
                    if self.allow_truncated and summary is None:
                        return
                    raise ValueError(f'{path}: corrupt or truncated MCAP file '
                                     f'({type(exc).__name__}: {exc})') from None
                data = message.data
                if deserialize is not None:
                    try:
                        msg = deserialize(data, classes[channel.topic])
                    except Exception as exc:  # noqa: B902 - rclpy raises various types
                        raise ValueError(f'{path}: topic {channel.topic!r}: message at log time '
                                         f'{message.log_time} cannot be decoded as '
                                         f'{self.topics[channel.topic].type}: {exc}') from None
                else:
                    msg = data
                yield BagMessage(channel.topic, msg, message.log_time, message.publish_time)

    def __iter__(self) -> Iterator[BagMessage]:
        """Iterate over all messages (see :meth:`messages`)."""
        return self.messages()

    def read_all(self, topics: Optional[Iterable[str]] = None) -> Dict[str, List[BagMessage]]:
        """All messages grouped by topic."""
        out: Dict[str, List[BagMessage]] = {}
        for item in self.messages(topics):
            out.setdefault(item.topic, []).append(item)
        return out


def _split_index(path: Path) -> tuple:
    m = re.search(r'_(\d+)\.mcap$', path.name)
    return (int(m.group(1)) if m else -1, path.name)


# --------------------------------------------------------------------------- recovery

@dataclass
class FileRecovery:
    """What :func:`recover_bag` found and did with one file of a bag."""

    path: Path
    state: str
    """``intact`` (had its summary), ``recovered`` (rewritten), ``missing`` (listed, absent)."""
    messages: int = 0
    lost_bytes: int = 0
    """Bytes after the last intact record (a torn chunk, the missing summary)."""
    backup: Optional[Path] = None
    """The damaged original, kept beside the rewritten file."""
    problem: str = ''


@dataclass
class BagRecovery:
    """The result of :func:`recover_bag`."""

    path: Path
    files: List[FileRecovery]
    metadata_written: bool

    @property
    def message_count(self) -> int:
        """Messages in the recovered bag."""
        return sum(f.messages for f in self.files)

    @property
    def changed(self) -> bool:
        """True when a file or ``metadata.yaml`` was rewritten."""
        return self.metadata_written or any(f.state != 'intact' for f in self.files)


class _FileScan:
    """Schemas, channels, metadata records and message statistics of one MCAP file."""

    def __init__(self, path: Path):
        self.path = path
        self.profile = 'ros2'
        self.library = ''
        self.schemas: Dict[int, Any] = {}
        self.channels: Dict[int, Any] = {}
        self.metadata: List[Any] = []
        self.counts: Dict[int, int] = {}
        self.start_ns: Optional[int] = None
        self.end_ns: Optional[int] = None
        self.intact = False
        self.good_bytes = 0
        self.problem = ''

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    def _add_message(self, channel_id: int, log_time: int) -> None:
        self.counts[channel_id] = self.counts.get(channel_id, 0) + 1
        self.start_ns = log_time if self.start_ns is None else min(self.start_ns, log_time)
        self.end_ns = log_time if self.end_ns is None else max(self.end_ns, log_time)

    def read_summary(self) -> bool:
        """Take everything from the file's summary; False when it has none (or is corrupt)."""
        try:
            with open(self.path, 'rb') as stream:
                reader = make_reader(stream, validate_crcs=True)
                header = reader.get_header()
                summary = reader.get_summary()
                if summary is None or summary.statistics is None:
                    return False
                for _ in reader.iter_messages(log_time_order=False):
                    pass   # every chunk's CRC checked
                self.metadata = list(reader.iter_metadata())
        except _mcap_errors() as exc:
            self.problem = f'{type(exc).__name__}: {exc}'
            return False
        self.profile, self.library = header.profile, header.library
        self.schemas = dict(summary.schemas)
        self.channels = dict(summary.channels)
        stats = summary.statistics
        self.counts = {cid: n for cid, n in stats.channel_message_counts.items() if n}
        if stats.message_count:
            self.start_ns, self.end_ns = stats.message_start_time, stats.message_end_time
        self.intact = True
        self.good_bytes = self.path.stat().st_size
        return True

    def records(self) -> Iterator[Any]:
        """The file's intact records in order, up to the first damage (noted in ``problem``)."""
        with open(self.path, 'rb') as stream:
            reader = StreamReader(stream, validate_crcs=True)
            it = reader.records
            while True:
                try:
                    record = next(it)
                except StopIteration:
                    return
                except _mcap_errors() as exc:
                    self.problem = self.problem or f'{type(exc).__name__}: {exc}'
                    return
                if isinstance(record, Header):
                    self.profile, self.library = record.profile, record.library
                self.good_bytes = stream.tell()
                if isinstance(record, Footer):
                    return
                yield record

    def scan(self) -> None:
        """Statistics of a file without a usable summary, from its intact records."""
        for record in self.records():
            if isinstance(record, Message):
                if record.channel_id in self.channels:
                    self._add_message(record.channel_id, record.log_time)
            elif isinstance(record, Schema):
                self.schemas.setdefault(record.id, record)
            elif isinstance(record, Channel):
                self.channels.setdefault(record.id, record)
            elif isinstance(record, Metadata) and record.name != 'rosbag2':
                self.metadata.append(record)

    def topics(self) -> List[TopicInfo]:
        """One :class:`TopicInfo` per channel with its message count."""
        out = []
        for cid, ch in self.channels.items():
            schema = self.schemas.get(ch.schema_id)
            try:
                qos = qos_profiles_from_yaml(ch.metadata.get('offered_qos_profiles', ''))
            except (ValueError, yaml.YAMLError):
                qos = []
            out.append(TopicInfo(name=ch.topic, type=schema.name if schema else '',
                                 offered_qos_profiles=qos,
                                 type_description_hash=ch.metadata.get('topic_type_hash', ''),
                                 serialization_format=ch.message_encoding,
                                 message_count=self.counts.get(cid, 0)))
        return out

    def entry(self) -> Dict[str, Any]:
        """The file's rosbag2 metadata entry."""
        start = self.start_ns or 0
        return {'path': self.path.name, 'starting_time': _stamp_dict(start),
                'duration': {'nanoseconds': (self.end_ns or start) - start},
                'message_count': self.message_count}

    def rewrite(self, target: Path, rosbag2_yaml: str) -> int:
        """Write the intact records as a complete MCAP file at ``target``; messages written."""
        written = 0
        wanted = self.message_count
        with open(target, 'wb') as out:
            writer = Writer(out, compression=CompressionType.ZSTD)
            writer.start(profile=self.profile or 'ros2',
                         library=(self.library + '; ' if self.library else '')
                         + 'recovered by npam bag recover')
            schema_ids: Dict[int, int] = {}
            channel_ids: Dict[int, int] = {}
            for record in self.records():
                if isinstance(record, Schema) and record.id not in schema_ids:
                    schema_ids[record.id] = writer.register_schema(record.name, record.encoding,
                                                                   record.data)
                elif isinstance(record, Channel) and record.id not in channel_ids:
                    channel_ids[record.id] = writer.register_channel(
                        record.topic, record.message_encoding,
                        schema_ids.get(record.schema_id, 0), dict(record.metadata))
                elif isinstance(record, Message) and record.channel_id in channel_ids:
                    if written == wanted:
                        break
                    writer.add_message(channel_ids[record.channel_id], record.log_time,
                                       record.data, record.publish_time, record.sequence)
                    written += 1
            for record in self.metadata:
                writer.add_metadata(record.name, dict(record.metadata))
            writer.add_metadata('rosbag2', {'serialized_metadata': rosbag2_yaml})
            writer.finish()
            out.flush()
            os.fsync(out.fileno())
        return written


def recover_bag(path: Union[str, os.PathLike], backup: bool = True) -> BagRecovery:
    """Make a bag whose recording was cut short (SIGKILL, power loss) whole again.

    Every ``.mcap`` file of the bag (a rosbag2 directory, or one file) that
    lacks its summary, or whose data are damaged, is rewritten from its intact
    records — every message up to the first torn or corrupt record, with its
    schemas, channels and metadata records — as a complete MCAP file with a
    ``rosbag2`` record; the damaged original is kept as ``NAME.mcap.crashed``
    unless ``backup`` is False.  A directory's ``metadata.yaml`` is written
    again from the files' contents when anything was rewritten or it is
    missing, unreadable or disagrees with them.  Files listed in
    ``metadata.yaml`` but absent are reported as ``missing`` and left out.
    Raises ValueError naming the path when it is not a bag.
    """
    path = Path(path)
    if path.is_dir():
        meta_path = path / 'metadata.yaml'
        listed: List[str] = []
        meta_ok = False
        if meta_path.is_file():
            try:
                listed = list(read_metadata_file(meta_path)['relative_file_paths'])
                meta_ok = True
            except ValueError:
                listed = []
        names = list(dict.fromkeys(listed + [p.name for p in sorted(
            path.glob('*.mcap'), key=_split_index)]))
        if not names:
            raise ValueError(f'{path}: no .mcap file in bag directory')
        candidates = sorted((path / n for n in names), key=_split_index)
    elif path.is_file():
        meta_path, listed, meta_ok = None, [], True
        candidates = [path]
    else:
        raise ValueError(f'{path}: no such bag file or directory')
    results: List[FileRecovery] = []
    scans: List[_FileScan] = []
    for f in candidates:
        if not f.is_file():
            results.append(FileRecovery(f, 'missing', problem='listed in metadata.yaml, absent'))
            continue
        scan = _FileScan(f)
        if not scan.read_summary():
            problem = scan.problem
            scan = _FileScan(f)
            scan.scan()
            scan.problem = scan.problem or problem or 'no summary section'
        scans.append(scan)
    topics: Dict[str, TopicInfo] = {}
    for scan in scans:
        for info in scan.topics():
            if info.name in topics:
                topics[info.name].message_count += info.message_count
            else:
                topics[info.name] = info
    metadata = bag_metadata(topics.values(), [s.entry() for s in scans])
    record_yaml = yaml.safe_dump(metadata['rosbag2_bagfile_information'],
                                 default_flow_style=False, sort_keys=False)
    for scan in scans:
        f = scan.path
        if scan.intact:
            results.append(FileRecovery(f, 'intact', scan.message_count))
            continue
        size = f.stat().st_size
        tmp = f.with_name(f.name + '.recovering')
        written = scan.rewrite(tmp, record_yaml)
        saved = None
        if backup:
            saved = f.with_name(f.name + '.crashed')
            os.replace(f, saved)
        os.replace(tmp, f)
        results.append(FileRecovery(f, 'recovered', written, max(0, size - scan.good_bytes),
                                    saved, scan.problem))
    results.sort(key=lambda r: _split_index(r.path))
    metadata_written = False
    if meta_path is not None:
        current = None
        if meta_ok:
            try:
                current = read_metadata_file(meta_path)
            except ValueError:
                current = None
        fresh = metadata['rosbag2_bagfile_information']
        if (current is None or any(r.state != 'intact' for r in results)
                or current.get('relative_file_paths') != fresh['relative_file_paths']
                or current.get('message_count') != fresh['message_count']):
            _write_yaml_atomically(meta_path, metadata, True)
            metadata_written = True
        stale = path / 'metadata.yaml.tmp'
        if stale.exists():
            stale.unlink()
    return BagRecovery(path, results, metadata_written)
