"""Replay node in a real process into a subscriber in another process, over loopback DDS."""

from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import sys
import time

from geometry_msgs.msg import WrenchStamped
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from npam_ros.ros import rosbag as mcap_io

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _io_support import _fields, finish, REPO, ros_env, start, wait_for_line  # noqa: E402

pytestmark = pytest.mark.dds

DOMAIN = 26
SUPPORT = os.path.join(os.path.dirname(os.path.abspath(__file__)), '_io_support.py')
T0 = 1_765_000_000_000_000_000
REPLAY = [sys.executable, '-m', 'npam_ros.ros.replay']


def make_bag(path: Path, n: int) -> Path:
    """n samples at 1 kHz on plunge_state and wrench (reliable offer)."""
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    with mcap_io.BagWriter(path) as bag:
        bag.add_topic('/plunge_state', 'sensor_msgs/msg/JointState', [qos])
        bag.add_topic('/wrench', 'geometry_msgs/msg/WrenchStamped', [qos])
        for i in range(n):
            t = T0 + i * 1_000_000
            js = JointState(name=['plunge'], position=[0.03 * i / n], velocity=[-0.5 + i / n],
                            effort=[])
            js.header.stamp.sec, js.header.stamp.nanosec = divmod(t, 10**9)
            w = WrenchStamped()
            w.header.stamp = js.header.stamp
            w.header.frame_id = 'wing'
            w.wrench.force.x, w.wrench.force.z = 1e-4 * i, 2e-4 * (n - i)
            bag.write_message('/plunge_state', js, t)
            bag.write_message('/wrench', w, t)
    return path


def subscriber(tmp_path: Path, topics, expect: int, clock: bool = False):
    out = tmp_path / 'received.json'
    cmd = [sys.executable, SUPPORT, 'subscribe', '--out', str(out), '--expect', str(expect),
           '--timeout', '40'] + (['--clock'] if clock else []) + list(topics)
    proc = start(cmd, DOMAIN, str(tmp_path / 'sub.log'))
    wait_for_line(str(tmp_path / 'sub.log'), 'ready', 20, proc)
    return proc, out


def expected_fields(path: Path, topics=None) -> dict:
    return {m_topic: [_fields(m.msg) for m in items]
            for m_topic, items in mcap_io.BagReader(path).read_all(topics).items()}


def test_replay_delivers_every_message_with_timing_and_clock(tmp_path):
    bag = make_bag(tmp_path / 'bag', 600)
    sub, out = subscriber(tmp_path, ['/plunge_state:sensor_msgs/msg/JointState',
                                     '/wrench:geometry_msgs/msg/WrenchStamped'], 1200, clock=True)
    rep = start(REPLAY + [str(bag), '--rate', '0.5', '--clock', '200',
                          '--wait-for-subscribers', '1'], DOMAIN, str(tmp_path / 'rep.log'))
    try:
        assert rep.wait(60) == 0, (tmp_path / 'rep.log').read_text()
        assert sub.wait(60) == 0
    finally:
        finish(rep)
        finish(sub)
    got = json.loads(out.read_text())
    want = expected_fields(bag)
    for topic in ('/plunge_state', '/wrench'):
        assert [f for _, f in got[topic]] == want[topic]
    # Original timing at half speed: 599 ms of bag time take 1.198 s (never less; more only
    # if this loaded machine makes the subscriber lag).
    times = [t for t, _ in got['/plunge_state']]
    assert 1.1 < times[-1] - times[0] < 5.0
    clock = [tuple(f) for _, f in got['/clock']]
    assert clock == sorted(clock) and len(clock) >= 60  # 200 Hz of bag time over 0.6 s
    assert divmod(T0, 10**9) <= clock[0] and clock[-1] <= divmod(T0 + 599_000_000, 10**9)
    assert 'published 1200 messages in' in (tmp_path / 'rep.log').read_text()


def test_replay_bundled_bag_topic_subset_at_rate(tmp_path):
    bag = Path(REPO) / 'bags' / 'case_1003.mcap'
    want = expected_fields(bag, ['/pitch_state'])['/pitch_state']
    sub, out = subscriber(tmp_path, ['/pitch_state:sensor_msgs/msg/JointState',
                                     '/plunge_state:sensor_msgs/msg/JointState'], len(want))
    rep = start(REPLAY + [str(bag), '--rate', '2', '--topics', 'pitch_state',
                          '--wait-for-subscribers', '1'], DOMAIN, str(tmp_path / 'rep.log'))
    try:
        assert rep.wait(60) == 0, (tmp_path / 'rep.log').read_text()
        assert sub.wait(60) == 0
    finally:
        finish(rep)
        finish(sub)
    got = json.loads(out.read_text())
    assert '/plunge_state' not in got
    assert [f for _, f in got['/pitch_state']] == want
    times = [t for t, _ in got['/pitch_state']]
    assert 0.7 < times[-1] - times[0] < 5.0  # 1.604 s of bag time at 2x: 0.802 s


def test_loop_until_interrupted(tmp_path):
    bag = make_bag(tmp_path / 'short', 50)
    sub, out = subscriber(tmp_path, ['/wrench:geometry_msgs/msg/WrenchStamped'], 160)
    rep = start(REPLAY + [str(bag), '--loop', '--topics', '/wrench', '--wait-for-subscribers',
                          '1'], DOMAIN, str(tmp_path / 'rep.log'))
    try:
        assert sub.wait(60) == 0
        assert finish(rep) == 0
    finally:
        finish(rep)
        finish(sub)
    got = [f for _, f in json.loads(out.read_text())['/wrench']]
    want = expected_fields(bag)['/wrench']
    assert len(got) >= 160
    assert got[:150] == want * 3


def test_bad_input_gives_one_clear_line_and_nonzero_exit(tmp_path):
    bag = make_bag(tmp_path / 'bag', 10)
    truncated = tmp_path / 'truncated.mcap'
    data = (bag / 'bag_0.mcap').read_bytes()
    truncated.write_bytes(data[:len(data) // 2])
    cases = [
        ([str(tmp_path / 'absent')], 2, 'no such bag'),
        ([str(truncated)], 2, 'truncated.mcap: corrupt or truncated'),
        ([str(bag), '--topics', 'nope'], 2, "topic 'nope' not in bag"),
        ([str(bag), '--rate', '0'], 2, 'rate'),
        ([str(bag), '--wait-for-subscribers', '1', '--wait-timeout', '0.5'], 1,
         'timed out after 0.5 s waiting for subscribers on /plunge_state (0 of 1), '
         '/wrench (0 of 1)'),
        ([str(bag), '--wait-topics', '/plunge_state:2', '--wait-timeout', '0.5'], 1,
         'waiting for subscribers on /plunge_state (0 of 2)'),
        ([str(bag), '--wait-topics', '/plunge_state:0'], 2,
         "--wait-topics '/plunge_state:0' is invalid: allowed TOPIC or TOPIC:N with N >= 1"),
        ([str(bag), '--wait-topics', '/nope:1'], 2, "topic '/nope' not in bag"),
        ([str(bag), '--wait-graph', '/nobody:1', '--wait-timeout', '0.5'], 1,
         'waiting for subscribers on /nobody (0 of 1)'),
        ([str(bag), '--wait-graph', 'plunge_state'], 2,
         '--wait-graph /plunge_state is in the bag: allowed a topic the bag does not hold'),
        ([str(bag), '--wait-graph', '/estimate:0'], 2,
         "--wait-graph '/estimate:0' is invalid: allowed TOPIC or TOPIC:N with N >= 1"),
        ([str(bag), '--bogus'], 2, 'npam-replay: error: unrecognized arguments: --bogus'),
    ]
    for args, rc, text in cases:
        proc = subprocess.run(REPLAY + args, env=ros_env(DOMAIN), capture_output=True,
                              text=True, timeout=60, cwd=REPO)
        assert proc.returncode == rc, (args, proc.stdout, proc.stderr)
        assert text in proc.stderr, (args, proc.stderr)
        assert 'Traceback' not in proc.stderr
        if rc == 2:
            assert proc.stderr.count('\n') == 1, proc.stderr   # one line, no usage block


def test_replay_into_recorder_round_trip(tmp_path):
    """Bundled bag → npam-replay → npam-recorder: the new bag holds the same messages."""
    source = Path(REPO) / 'bags' / 'case_0002.mcap'
    out = tmp_path / 'rerecorded'
    rec = start([sys.executable, '-m', 'npam_ros.ros.recorder', '--ros-args', '-p',
                 'topics:=[plunge_state,pitch_state]', '-p', f'output:={out}', '-p',
                 'discovery_period:=0.1'], DOMAIN, str(tmp_path / 'rec.log'))
    rep = start(REPLAY + [str(source), '--rate', '4', '--wait-for-subscribers', '1',
                          '--topics', '/plunge_state', '/pitch_state'],  # not /dns/wrench
                DOMAIN, str(tmp_path / 'rep.log'))
    try:
        assert rep.wait(60) == 0, (tmp_path / 'rep.log').read_text()
        assert finish(rec) == 0, (tmp_path / 'rec.log').read_text()
    finally:
        finish(rep)
        finish(rec)
    want = mcap_io.BagReader(source).read_all()
    reader = mcap_io.BagReader(out)
    got = reader.read_all()
    for topic in ('/plunge_state', '/pitch_state'):
        assert [m.msg for m in got[topic]] == [m.msg for m in want[topic]]
        qos = reader.topics[topic].offered_qos_profiles
        assert len(qos) == 1 and qos[0]['reliability'] == 'reliable'
        assert qos[0]['durability'] == 'volatile'
    assert reader.topics['/pitch_state'].type_description_hash.startswith('RIHS01_')


def test_start_offset_skips_the_beginning(tmp_path):
    bag = Path(REPO) / 'bags' / 'case_2000.mcap'
    items = mcap_io.BagReader(bag).read_all(['/plunge_state'])['/plunge_state']
    first = items[0].log_time_ns
    want = [_fields(m.msg) for m in items if m.log_time_ns >= first + 1_000_000_000]
    assert len(want) == 605
    sub, out = subscriber(tmp_path, ['/plunge_state:sensor_msgs/msg/JointState'], len(want))
    rep = start(REPLAY + [str(bag), '--rate', '2', '--start-offset', '1.0', '--topics',
                          'plunge_state', '--wait-for-subscribers', '1'],
                DOMAIN, str(tmp_path / 'rep.log'))
    try:
        assert rep.wait(60) == 0, (tmp_path / 'rep.log').read_text()
        assert sub.wait(60) == 0
    finally:
        finish(rep)
        finish(sub)
    assert [f for _, f in json.loads(out.read_text())['/plunge_state']] == want


@pytest.mark.slow
def test_wait_topics_waits_for_each_topics_own_subscriber_count(tmp_path):
    """``--wait-topics /plunge_state:2 /wrench:1``: a subscriber that comes late loses nothing;
    ``--wait-graph /estimate`` holds the first message until a node subscribes to a topic the
    bag does not hold."""
    bag = make_bag(tmp_path / 'bag', 300)
    (tmp_path / 'a').mkdir()
    (tmp_path / 'b').mkdir()
    early, early_out = subscriber(tmp_path / 'a', ['/plunge_state:sensor_msgs/msg/JointState'],
                                  300)
    rep = start(REPLAY + [str(bag), '--wait-topics', '/plunge_state:2', '/wrench:1',
                          '--wait-graph', '/estimate', '--wait-timeout', '30'], DOMAIN,
                str(tmp_path / 'rep.log'))
    other = late = None
    try:
        assert rep.poll() is None
        late, late_out = subscriber(tmp_path / 'b', [
            '/plunge_state:sensor_msgs/msg/JointState',
            '/wrench:geometry_msgs/msg/WrenchStamped'], 600)
        time.sleep(1.0)          # both replayed topics are matched: /estimate still holds it
        assert rep.poll() is None
        (tmp_path / 'c').mkdir()
        other, _ = subscriber(tmp_path / 'c', ['/estimate:geometry_msgs/msg/WrenchStamped'], 1)
        assert rep.wait(60) == 0, (tmp_path / 'rep.log').read_text()
        assert late.wait(60) == 0 and early.wait(60) == 0
    finally:
        finish(rep)
        finish(early)
        for proc in (late, other):
            if proc is not None:
                finish(proc)
    want = expected_fields(bag)
    got_late = json.loads(late_out.read_text())
    for topic in ('/plunge_state', '/wrench'):
        assert [f for _, f in got_late[topic]] == want[topic]
    assert [f for _, f in json.loads(early_out.read_text())['/plunge_state']] == \
        want['/plunge_state']
