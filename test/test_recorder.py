"""Recorder node in a real process over loopback DDS: stops, faults and what is on disk."""

from __future__ import annotations

import os
from pathlib import Path
import re
import signal
import sys

import pytest

from npam_ros.ros import rosbag as mcap_io

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _io_support import finish, start, wait_for_line  # noqa: E402

pytestmark = pytest.mark.dds

DOMAIN = 25
HERE = os.path.dirname(os.path.abspath(__file__))
SUPPORT = os.path.join(HERE, '_io_support.py')
COUNTS = re.compile(r'received (\d+) messages, written (\d+) to')


def recorder_cmd(output: Path, topics: str = '[plunge_state,wrench]',
                 extra=(), prelude: str = '') -> list:
    args = ['--ros-args', '-p', f'topics:={topics}', '-p', f'output:={output}',
            '-p', 'discovery_period:=0.1', '-p', 'retry_period:=0.2'] + list(extra)
    if prelude:
        code = (f'import sys; {prelude}; from npam_ros.ros.recorder import main; '
                'sys.exit(main())')
        return [sys.executable, '-c', code] + args
    return [sys.executable, '-m', 'npam_ros.ros.recorder'] + args


def publisher_cmd(count: int, rate: float = 2000.0, extra=()) -> list:
    return [sys.executable, SUPPORT, 'publish', '--count', str(count), '--rate', str(rate),
            *extra]


def check_bag(path: Path, received: int) -> dict:
    """Open the bag with all three readers; return the decoded messages by topic."""
    from mcap_ros2.reader import read_ros2_messages
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import get_typestore, Stores
    reader = mcap_io.BagReader(path)
    msgs = reader.read_all()
    assert sum(len(v) for v in msgs.values()) == reader.message_count == received
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as any_reader:
        decoded = [(c.topic, any_reader.deserialize(raw, c.msgtype))
                   for c, _, raw in any_reader.messages()]
    assert len(decoded) == received
    efforts = [m.effort[0] for t, m in decoded if t == '/plunge_state']
    assert efforts == [m.msg.effort[0] for m in msgs.get('/plunge_state', [])]
    m2 = sum(1 for f in reader.files for _ in read_ros2_messages(str(f)))
    assert m2 == received
    return msgs


def assert_in_order_without_gaps(msgs: dict) -> int:
    """Each topic holds indexes 0..n-1 in order (reliable, paced): return n of plunge_state."""
    plunge = [int(m.msg.effort[0]) for m in msgs['/plunge_state']]
    wrench = [int(m.msg.wrench.force.x) for m in msgs['/wrench']]
    assert plunge == list(range(len(plunge)))
    assert wrench == list(range(len(wrench)))
    return len(plunge)


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_stop_mid_stream_keeps_every_received_message(tmp_path, sig):
    bag = tmp_path / 'bag'
    rec = start(recorder_cmd(bag), DOMAIN, str(tmp_path / 'rec.log'))
    pub = start(publisher_cmd(4000), DOMAIN, str(tmp_path / 'pub.log'))
    try:
        wait_for_line(str(tmp_path / 'pub.log'), r'published 1000', 30, pub)
        assert pub.poll() is None
        rc = finish(rec, sig=sig)
    finally:
        finish(pub)
        finish(rec, timeout=5)
    log = (tmp_path / 'rec.log').read_text()
    assert rc == 0, log
    assert f'{signal.Signals(sig).name} received' in log
    received, written = map(int, COUNTS.search(log).groups())
    assert received == written
    msgs = check_bag(bag, received)
    n = assert_in_order_without_gaps(msgs)
    assert 1000 <= n < 4000  # stopped mid-stream
    assert (bag / 'metadata.yaml').is_file()


def test_uninstalled_type_warns_and_recording_goes_on(tmp_path):
    bag = tmp_path / 'bag'
    # nav_msgs is hidden from the recorder's interpreter: its type is "not installed" there.
    rec = start(recorder_cmd(bag, '[plunge_state,wrench,odom,diagnostics]',
                             prelude="sys.modules['nav_msgs'] = None"),
                DOMAIN, str(tmp_path / 'rec.log'))
    pub = start(publisher_cmd(1500, extra=['--odom', '--linger', '1.5']), DOMAIN,
                str(tmp_path / 'pub.log'))
    try:
        wait_for_line(str(tmp_path / 'pub.log'), r'done 1500', 30, pub)
        wait_for_line(str(tmp_path / 'rec.log'), r'WARN.*not recording /odom: type '
                      r'nav_msgs/msg/Odometry is not installed', 5, rec)
        rc = finish(rec, sig=signal.SIGTERM)
    finally:
        finish(pub)
        finish(rec, timeout=5)
    log = (tmp_path / 'rec.log').read_text()
    assert rc == 0, log
    received, written = map(int, COUNTS.search(log).groups())
    msgs = mcap_io.BagReader(bag).read_all()
    assert '/odom' not in msgs
    assert assert_in_order_without_gaps(msgs) == 1500
    assert len(msgs['/wrench']) == 1500
    warns = [s for m in msgs['/diagnostics'] for s in m.msg.status
             if s.name == 'npam_recorder' and s.level == b'\x01']
    assert warns and 'nav_msgs/msg/Odometry' in warns[0].message
    assert received == written == 3000 + len(msgs['/diagnostics'])


def test_unwritable_destination_logs_error_keeps_messages_and_writes_them_later(tmp_path):
    blocker = tmp_path / 'blocker'
    blocker.write_text('not a directory')
    bag = blocker / 'bag'
    rec = start(recorder_cmd(bag), DOMAIN, str(tmp_path / 'rec.log'))
    pub = start(publisher_cmd(1000), DOMAIN, str(tmp_path / 'pub.log'))
    try:
        wait_for_line(str(tmp_path / 'pub.log'), r'done 1000', 30, pub)
        wait_for_line(str(tmp_path / 'rec.log'),
                      r'ERROR.*cannot write bag .*held in memory for the disk', 5, rec)
        assert rec.poll() is None  # still up
        blocker.unlink()
        wait_for_line(str(tmp_path / 'rec.log'), r'writable again', 10, rec)
        rc = finish(rec)
    finally:
        finish(pub)
        finish(rec, timeout=5)
    log = (tmp_path / 'rec.log').read_text()
    assert rc == 0, log
    received, written = map(int, COUNTS.search(log).groups())
    assert received == written == 2000
    msgs = check_bag(bag, 2000)
    assert assert_in_order_without_gaps(msgs) == 1000


def test_split_by_size_under_load_loses_nothing(tmp_path):
    bag = tmp_path / 'bag'
    rec = start(recorder_cmd(bag, extra=['-p', 'max_bag_size:=60000']), DOMAIN,
                str(tmp_path / 'rec.log'))
    pub = start(publisher_cmd(3000, rate=5000.0), DOMAIN, str(tmp_path / 'pub.log'))
    try:
        wait_for_line(str(tmp_path / 'pub.log'), r'done 3000', 30, pub)
        rc = finish(rec)
    finally:
        finish(pub)
        finish(rec, timeout=5)
    log = (tmp_path / 'rec.log').read_text()
    assert rc == 0, log
    received, written = map(int, COUNTS.search(log).groups())
    assert received == written == 6000
    reader = mcap_io.BagReader(bag)
    assert len(reader.files) >= 3
    assert [f.name for f in reader.files] == [f'bag_{i}.mcap' for i in range(len(reader.files))]
    msgs = check_bag(bag, 6000)
    assert assert_in_order_without_gaps(msgs) == 3000


def test_full_disk_logs_error_and_loses_nothing_once_space_returns(tmp_path):
    import resource
    bag = tmp_path / 'bag'
    # A 60 kB file-size limit (RLIMIT_FSIZE) in the recorder: write(2) fails with EFBIG
    # like a full disk.  Raising the limit from here is "freeing space".
    prelude = ("import resource, signal; signal.signal(signal.SIGXFSZ, signal.SIG_IGN); "
               "resource.setrlimit(resource.RLIMIT_FSIZE, (60000, resource.RLIM_INFINITY))")
    rec = start(recorder_cmd(bag, extra=['-p', 'chunk_size:=8192', '-p', 'compression:=none'],
                             prelude=prelude), DOMAIN, str(tmp_path / 'rec.log'))
    pub = start(publisher_cmd(2000), DOMAIN, str(tmp_path / 'pub.log'))
    try:
        wait_for_line(str(tmp_path / 'pub.log'), r'done 2000', 30, pub)
        wait_for_line(str(tmp_path / 'rec.log'), r'ERROR.*cannot write bag .*File too large',
                      5, rec)
        assert (bag / 'bag_0.mcap').stat().st_size <= 60000
        resource.prlimit(rec.pid, resource.RLIMIT_FSIZE,
                         (resource.RLIM_INFINITY, resource.RLIM_INFINITY))
        wait_for_line(str(tmp_path / 'rec.log'), r'writable again', 10, rec)
        rc = finish(rec)
    finally:
        finish(pub)
        finish(rec, timeout=5)
    log = (tmp_path / 'rec.log').read_text()
    assert rc == 0, log
    received, written = map(int, COUNTS.search(log).groups())
    assert received == written == 4000
    msgs = check_bag(bag, 4000)
    assert assert_in_order_without_gaps(msgs) == 2000


def test_invalid_parameters_exit_2_with_one_clear_line(tmp_path):
    import subprocess
    from _io_support import ros_env
    (tmp_path / 'exists').mkdir()
    cases = [(['-p', 'max_bag_size:=-5'], 'max_bag_size out of range'),
             (['-p', 'compression:=gzip'], "compression = 'gzip' is invalid"),
             (['-p', 'topics:=5'], "'topics'"),
             (['-p', 'qos_reliability:=sometimes'], "qos_reliability = 'sometimes'"),
             (['-p', f'output:={tmp_path / "exists"}'], 'already exists')]
    for extra, text in cases:
        args = ['-p', f'output:={tmp_path / "new"}'] + extra
        proc = subprocess.run([sys.executable, '-m', 'npam_ros.ros.recorder', '--ros-args']
                              + args, env=ros_env(DOMAIN), capture_output=True, text=True,
                              timeout=30, cwd=os.path.dirname(HERE))
        assert proc.returncode == 2, (extra, proc.stderr)
        lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith('npam-recorder: ') and text in lines[0], (
            extra, proc.stderr)
    assert not (tmp_path / 'new').exists()


def test_burst_of_1000_messages_at_once_is_recorded_whole(tmp_path):
    bag = tmp_path / 'bag'
    rec = start(recorder_cmd(bag), DOMAIN, str(tmp_path / 'rec.log'))
    pub = start(publisher_cmd(1000, rate=1e9), DOMAIN, str(tmp_path / 'pub.log'))  # no pacing
    try:
        wait_for_line(str(tmp_path / 'pub.log'), r'done 1000', 30, pub)
        rc = finish(rec)
    finally:
        finish(pub)
        finish(rec, timeout=5)
    log = (tmp_path / 'rec.log').read_text()
    assert rc == 0, log
    assert tuple(map(int, COUNTS.search(log).groups())) == (2000, 2000)
    assert assert_in_order_without_gaps(check_bag(bag, 2000)) == 1000
