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

from dataclasses import dataclass, field
import json
import os
from pathlib import Path
import re
import shutil
import struct
import time
from typing import Any, Dict, Iterable, Iterator, List, NamedTuple, Optional, Sequence, Union

from mcap.exceptions import McapError
from mcap.reader import make_reader, NonSeekingReader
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
    MCAP writer only sees a stream whose :meth:`tell` grows.
    """

    def __init__(self, path: Path, retry_period: float = 0.5):
        self.path = path
        self.retry_period = retry_period
        self.error: Optional[OSError] = None
        self._fd: Optional[int] = None
        self._offset = 0
        self._backlog = bytearray()
        self._next_retry = 0.0
        self._closed = False
        self._open()

    def _open(self) -> bool:
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        except OSError as exc:
            self._fail(exc)
            return False
        return True

    def _fail(self, exc: OSError) -> None:
        self.error = exc
        self._next_retry = time.monotonic() + self.retry_period

    @property
    def pending_bytes(self) -> int:
        """Bytes held in memory, not yet on disk."""
        return len(self._backlog)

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

    def _write_fd(self, view: memoryview) -> Optional[memoryview]:
        """Write ``view``; return the unwritten tail on error, else None."""
        while len(view):
            try:
                written = os.write(self._fd, view)
            except InterruptedError:
                continue
            except OSError as exc:
                self._fail(exc)
                return view
            view = view[written:]
        return None

    def retry(self, force: bool = False) -> bool:
        """Try to write the backlog; return True when nothing is pending."""
        if self._closed or (not self._backlog and self._fd is not None):
            return True
        if not force and time.monotonic() < self._next_retry:
            return False
        if self._fd is None and not self._open():
            return False
        rest = self._write_fd(memoryview(self._backlog))
        if rest is None:
            self._backlog = bytearray()
            self.error = None
            return True
        self._backlog = bytearray(rest)
        return False

    def close(self) -> bool:
        """Write what is pending and close; return False (keeping the backlog) on failure."""
        if self._closed:
            return True
        if not self.retry(force=True):
            return False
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

    A ``path`` ending in ``.mcap`` writes that single file instead of a
    directory (no split, no ``metadata.yaml``; the ``rosbag2`` record inside
    the file still describes it), as ``ros2 bag play FILE.mcap`` accepts.

    Writing never raises for an unwritable destination or a full disk: the
    data stay in memory (see :attr:`pending_bytes` and :attr:`error`) and
    every later call, or :meth:`flush`, tries again.
    """

    def __init__(self, path: Union[str, os.PathLike], *, compression: str = 'zstd',
                 chunk_size: int = 1024 * 1024, max_bagfile_size: int = 0,
                 max_bagfile_duration: float = 0.0, overwrite: bool = False,
                 retry_period: float = 0.5):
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
        self.topics: Dict[str, TopicInfo] = {}
        self._definitions: Dict[str, str] = {}
        self._closed_files: List[Dict[str, Any]] = []
        self._retired: List[_OpenFile] = []
        self._file: Optional[_OpenFile] = None
        self.message_count = 0
        self._start_ns: Optional[int] = None
        self._end_ns: Optional[int] = None
        self._closed = False
        self._metadata_stale = False
        self._extra_metadata: Dict[str, Dict[str, str]] = {}
        self._open_next()

    # ---- files
    def _file_path(self, index: int) -> Path:
        if self.single_file:
            return self.path
        return self.path / f'{self.name}_{index}.mcap'

    def _open_next(self) -> None:
        index = len(self._closed_files)  # every finished file, written out or still retrying
        path = self._file_path(index)
        spool = _SpoolFile(path, self._retry_period)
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
        f.writer.add_metadata('rosbag2', {
            'serialized_metadata': yaml.safe_dump(self.metadata()['rosbag2_bagfile_information'],
                                                  default_flow_style=False, sort_keys=False)})
        f.writer.finish()
        f.finished = True
        if not f.spool.close():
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
        """Append one CDR-serialised message of a declared topic."""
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
        if f.message_count and (
                (self.max_bagfile_size and f.spool.tell() >= self.max_bagfile_size)
                or (self.max_bagfile_duration_ns
                    and log_time_ns - f.start_ns >= self.max_bagfile_duration_ns)):
            self.split()
            f = self._file
            cid = f.channel_ids[topic]
        f.writer.add_message(cid, log_time_ns, data, publish_time_ns, sequence)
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
        if f.spool._backlog:
            f.spool.retry()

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
    def pending_bytes(self) -> int:
        """Bytes accepted but not yet on disk because the destination failed."""
        total = sum(f.spool.pending_bytes for f in self._retired)
        if self._file is not None:
            total += self._file.spool.pending_bytes
        return total

    @property
    def error(self) -> Optional[OSError]:
        """The last write error not yet resolved, or None when everything reached the disk."""
        for f in self._retired + ([self._file] if self._file else []):
            if f.spool.error is not None and (f.spool.pending_bytes or f.spool._fd is None):
                return f.spool.error
        return None

    def flush(self, force: bool = True) -> bool:
        """Retry writing bytes held in memory; return True when none are pending.

        Messages still inside the open MCAP chunk are written when the chunk
        fills or at :meth:`close`.
        """
        ok = True
        still = []
        for f in self._retired:
            if f.spool.close():
                continue
            ok = False
            still.append(f)
        self._retired = still
        if self._file is not None and not self._file.spool.retry(force=force):
            ok = False
        if ok and (self._closed or self._metadata_stale):
            # e.g. the disk is still full: a stale metadata.yaml would hide split files
            ok = self._write_metadata_file()
            self._metadata_stale = not ok
        return ok

    def metadata(self) -> Dict[str, Any]:
        """Return the bag's rosbag2 metadata, version 9, as a dictionary."""
        files = list(self._closed_files)
        if self._file is not None:
            files.append(self._file_entry(self._file))
        start = self._start_ns or 0
        topics = []
        for info in self.topics.values():
            topics.append({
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
            'duration': {'nanoseconds': (self._end_ns or start) - start},
            'starting_time': _stamp_dict(start),
            'message_count': self.message_count,
            'topics_with_message_count': topics,
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [e['path'] for e in files],
            'files': files,
            'custom_data': None,
            'ros_distro': ROS_DISTRO,
        }}

    def _write_metadata_file(self) -> bool:
        if self.single_file:
            return True
        target = self.path / 'metadata.yaml'
        tmp = self.path / 'metadata.yaml.tmp'
        try:
            tmp.write_text(yaml.safe_dump(self.metadata(), default_flow_style=False,
                                          sort_keys=False), encoding='utf-8')
            os.replace(tmp, target)
        except OSError:
            return False
        return True

    def close(self) -> bool:
        """Finish the open file and write ``metadata.yaml``; safe to call twice.

        Returns True when every byte reached the disk; False when some are
        still held in memory (call :meth:`flush` later to retry).
        """
        if self._closed:
            return self.flush()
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
                try:
                    self.metadata = yaml.safe_load(meta_path.read_text('utf-8'))[
                        'rosbag2_bagfile_information']
                    files = [self.path / p for p in self.metadata['relative_file_paths']]
                except (yaml.YAMLError, KeyError, TypeError) as exc:
                    raise ValueError(f'{meta_path}: invalid rosbag2 metadata: {exc}') from None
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
                             f'{exc})') from None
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
