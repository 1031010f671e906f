"""Hand-rolled CDR of the two message types the package lives on: JointState and WrenchStamped.

The estimator's hot path decodes every ``sensor_msgs/JointState`` and
encodes every ``geometry_msgs/WrenchStamped`` with these functions:
rclpy's generic (de)serialisation would cost more than the estimator's own
per-sample work (``benchmarks/bench_sample_path.py`` prints both).  The
offline readers of bags (:mod:`npam_ros.io.bag_forces`) use them too, so
reading forces out of a bag needs no ROS installation.

Encoding: OMG CDR as used by ROS 2 (XCDR1, "plain CDR"): a 4-byte
encapsulation header (``00 01 00 00`` little endian, ``00 00 00 00`` big
endian), then the fields with natural alignment (up to 8) counted from the
byte after the header; strings are ``uint32`` length including the NUL, then
the bytes and the NUL; sequences are a ``uint32`` count, then the elements.
``test/test_wire.py`` checks these functions against rclpy's own serialiser.
"""

from __future__ import annotations

import struct
from typing import Dict, List, Tuple

from npam_ros.core.validation import InvalidValue

_ENCAP_LE = b'\x00\x01\x00\x00'
_U32 = {'<': struct.Struct('<I'), '>': struct.Struct('>I')}
_STAMP = {'<': struct.Struct('<iI'), '>': struct.Struct('>iI')}


def _endian(buf: bytes) -> str:
    if len(buf) < 16 or buf[0] != 0 or buf[1] not in (0, 1):
        raise InvalidValue('CDR', f'CDR encapsulation = {bytes(buf[:4]).hex()} is invalid: '
                           'allowed 00000000 or 00010000 (plain CDR, big or little endian)')
    return '<' if buf[1] == 1 else '>'


def parse_joint_state(buf: bytes) -> Tuple[int, List[str], Tuple[float, ...],
                                           Tuple[float, ...]]:
    """``(stamp_ns, name, position, velocity)`` of a serialised ``sensor_msgs/JointState``.

    Raises ValueError for a buffer that is not a well-formed JointState (the
    ``effort`` array, not used by the estimator, is not read).
    """
    try:
        e = _endian(buf)
        u32 = _U32[e].unpack_from
        n = len(buf)
        sec, nanosec = _STAMP[e].unpack_from(buf, 4)
        length = u32(buf, 12)[0]
        o = 16 + length  # frame_id
        o += -(o - 4) % 4
        count = u32(buf, o)[0]
        o += 4
        if count > n:
            raise InvalidValue(
                'JointState', 'JointState CDR is invalid: name count exceeds the message')
        names = []
        for _ in range(count):
            o += -(o - 4) % 4
            length = u32(buf, o)[0]
            o += 4
            if length < 1 or o + length > n:
                raise InvalidValue(
                    'JointState', 'JointState CDR is invalid: name string exceeds the message')
            names.append(bytes(buf[o:o + length - 1]).decode('utf-8'))
            o += length
        arrays = []
        for _ in range(2):  # position, velocity
            o += -(o - 4) % 4
            count = u32(buf, o)[0]
            o += 4
            if count:
                o += -(o - 4) % 8
                if o + 8 * count > n:
                    raise InvalidValue('JointState', 'JointState CDR is invalid: float64 '
                                       'array exceeds the message')
                arrays.append(struct.unpack_from(f'{e}{count}d', buf, o))
                o += 8 * count
            else:
                arrays.append(())
    except (struct.error, UnicodeDecodeError) as exc:
        raise InvalidValue('JointState', f'JointState CDR is invalid: {exc}') from None
    return sec * 1_000_000_000 + nanosec, names, arrays[0], arrays[1]


_WRENCH_STRUCTS: Dict[str, struct.Struct] = {}


def wrench_stamped(stamp_ns: int, frame_id: str, force: Tuple[float, float, float],
                   torque: Tuple[float, float, float] = (0.0, 0.0, 0.0)) -> bytes:
    """Serialised ``geometry_msgs/WrenchStamped`` (little-endian plain CDR)."""
    st = _WRENCH_STRUCTS.get(frame_id)
    if st is None:
        raw = frame_id.encode('utf-8')
        pad = -(12 + len(raw) + 1) % 8  # doubles are 8-aligned after the header
        st = struct.Struct(f'<4siII{len(raw) + 1}s{pad}x6d')
        _WRENCH_STRUCTS[frame_id] = st
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    raw = frame_id.encode('utf-8') + b'\x00'
    return st.pack(_ENCAP_LE, sec, nanosec, len(raw), raw, *force, *torque)


def parse_wrench_stamped(buf: bytes) -> Tuple[int, str, Tuple[float, float, float],
                                              Tuple[float, float, float]]:
    """``(stamp_ns, frame_id, force, torque)`` of a serialised ``geometry_msgs/WrenchStamped``.

    Raises ValueError for a buffer that is not a well-formed WrenchStamped.
    """
    try:
        e = _endian(buf)
        sec, nanosec = _STAMP[e].unpack_from(buf, 4)
        length = _U32[e].unpack_from(buf, 12)[0]
        if length < 1 or 16 + length > len(buf):
            raise InvalidValue(
                'WrenchStamped', 'WrenchStamped CDR is invalid: frame_id exceeds the message')
        frame = bytes(buf[16:16 + length - 1]).decode('utf-8')
        o = 16 + length
        o += -(o - 4) % 8
        values = struct.unpack_from(f'{e}6d', buf, o)
    except (struct.error, UnicodeDecodeError) as exc:
        raise InvalidValue('WrenchStamped', f'WrenchStamped CDR is invalid: {exc}') from None
    return sec * 1_000_000_000 + nanosec, frame, values[:3], values[3:]
