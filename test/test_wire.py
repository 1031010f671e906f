"""Hand-rolled CDR of the hot path against rclpy's own serialiser (no DDS)."""

import math

from geometry_msgs.msg import WrenchStamped
from hypothesis import given, settings, strategies as st
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from npam_ros.io.cdr import parse_joint_state, wrench_stamped

finite = st.floats(allow_nan=False, allow_infinity=False)
any_float = st.floats(allow_nan=True, allow_infinity=True)


@settings(max_examples=200, deadline=None)
@given(sec=st.integers(0, 2 ** 31 - 1), nanosec=st.integers(0, 999_999_999),
       frame=st.text(max_size=12), names=st.lists(st.text(max_size=9), max_size=4),
       position=st.lists(any_float, max_size=4), velocity=st.lists(any_float, max_size=4),
       effort=st.lists(finite, max_size=3))
def test_parse_joint_state_equals_rclpy(sec, nanosec, frame, names, position, velocity,
                                        effort):
    if not position and velocity:
        velocity = []  # see test_empty_position_before_velocity
    msg = JointState(name=names, position=position, velocity=velocity, effort=effort)
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    msg.header.frame_id = frame
    buf = serialize_message(msg)
    ref = deserialize_message(buf, JointState)  # e.g. a name with a NUL ends at the NUL
    stamp, got_names, got_pos, got_vel = parse_joint_state(buf)
    assert stamp == sec * 1_000_000_000 + nanosec
    assert got_names == list(ref.name)
    for got, want in ((got_pos, ref.position), (got_vel, ref.velocity)):
        assert len(got) == len(want)
        for a, b in zip(got, want):
            assert (math.isnan(a) and math.isnan(b)) or a == b


def test_empty_position_before_velocity():
    msg = JointState(name=['plunge'], position=[], velocity=[0.25])
    _, _, pos, vel = parse_joint_state(serialize_message(msg))
    assert pos == () and vel == (0.25,)


@settings(max_examples=200, deadline=None)
@given(ns=st.integers(0, (2 ** 31 - 1) * 1_000_000_000),
       frame=st.text(st.characters(blacklist_characters='\x00', blacklist_categories=('Cs',)),
                     max_size=20),  # ROS strings are UTF-8: no lone surrogates
       f=st.tuples(finite, finite, finite), t=st.tuples(finite, finite, finite))
def test_wrench_stamped_decodes_with_rclpy(ns, frame, f, t):
    msg = deserialize_message(wrench_stamped(ns, frame, f, t), WrenchStamped)
    assert msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec == ns
    assert msg.header.frame_id == frame
    w = msg.wrench
    assert (w.force.x, w.force.y, w.force.z) == f
    assert (w.torque.x, w.torque.y, w.torque.z) == t


# named ids: the serialised message's padding bytes are not initialised, and pytest-xdist's
# workers must collect the same test ids
@pytest.mark.parametrize('buf, text', [
    (b'', 'CDR encapsulation =  is invalid'),
    (b'\x01\x00\x00\x00' + bytes(20), 'CDR encapsulation = 01000000 is invalid'),
    (serialize_message(JointState(name=['a'], position=[1.0]))[:40], 'is invalid'),
    (b'\x00\x01\x00\x00' + b'\x00' * 8 + b'\xff\xff\xff\x7f' + bytes(8), 'is invalid'),
], ids=['empty', 'unknown-encapsulation', 'truncated', 'frame-id-length-2-GiB'])
def test_malformed_joint_state_raises(buf, text):
    with pytest.raises(ValueError, match=text):
        parse_joint_state(buf)
