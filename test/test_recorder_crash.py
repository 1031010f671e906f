"""Recorder and replay processes that are hung up on, killed, or lose their bag directory.

Over loopback DDS (domain 113): SIGHUP closes the bag as SIGINT does (and
stops the replay); after SIGKILL everything received before the last flush
is in the bag, whose ``metadata.yaml`` was there from the start and kept
current, and ``npam bag recover`` makes it readable by rosbags; a bag
directory deleted while recording is an ERROR at the next flush and is
re-created with nothing lost; a full disk with a memory cap drops the oldest
held messages and counts them.
"""

from __future__ import annotations

import os
from pathlib import Path
import re
import shutil
import signal
import sys
import time

import pytest
import yaml

from npam_ros.cli.main import main as npam

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _io_support import finish, REPO, start, wait_for_line  # noqa: E402
from test_faults_recorder import SmallDisk  # noqa: E402
from test_recorder import assert_in_order_without_gaps, check_bag, COUNTS, publisher_cmd, \
    recorder_cmd  # noqa: E402

pytestmark = pytest.mark.dds

DOMAIN = 113
ERROR_LEVEL = b'\x02'


@pytest.fixture
def small_disk(tmp_path):
    """A 2 MiB destination (tmpfs, else RLIMIT_FSIZE), unmounted at teardown."""
    d = SmallDisk(tmp_path / 'disk')
    try:
        yield d
    finally:
        d.close()


def bag_count(bag: Path) -> int:
    """``message_count`` of ``bag/metadata.yaml`` (written atomically: always whole)."""
    return yaml.safe_load((bag / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']['message_count']


def test_sighup_closes_the_bag_as_sigint_does(tmp_path):
    bag = tmp_path / 'bag'
    rec = start(recorder_cmd(bag), DOMAIN, str(tmp_path / 'rec.log'))
    pub = start(publisher_cmd(4000), DOMAIN, str(tmp_path / 'pub.log'))
    try:
        wait_for_line(str(tmp_path / 'pub.log'), r'published 1000', 30, pub)
        rc = finish(rec, sig=signal.SIGHUP)
    finally:
        finish(pub)
        finish(rec, timeout=5)
    log = (tmp_path / 'rec.log').read_text()
    assert rc == 0 and 'SIGHUP received: closing the bag' in log, log
    received, written = map(int, COUNTS.search(log).groups())
    assert received == written
    assert 1000 <= assert_in_order_without_gaps(check_bag(bag, received)) < 4000


def test_replay_stops_on_sighup(tmp_path):
    log = tmp_path / 'replay.log'
    replay = start([sys.executable, '-m', 'npam_ros.ros.replay',
                    os.path.join(REPO, 'bags', 'case_1003.mcap'), '--rate', '0.1'],
                   DOMAIN, str(log))
    try:
        wait_for_line(str(log), r'/plunge_state \[sensor_msgs/msg/JointState\]', 30, replay)
        rc = finish(replay, sig=signal.SIGHUP)
    finally:
        finish(replay, timeout=5)
    text = log.read_text()
    assert rc == 0 and 'Traceback' not in text, text
    assert re.search(r'published \d+ messages', text), text


def test_after_sigkill_everything_flushed_is_kept_and_recover_makes_it_readable(tmp_path, capsys):
    bag = tmp_path / 'bag'
    rec = start(recorder_cmd(bag, extra=['-p', 'flush_period:=0.3']), DOMAIN,
                str(tmp_path / 'rec.log'))
    pub = None
    counts = []
    try:
        wait_for_line(str(tmp_path / 'rec.log'), r'recording .* to ', 30, rec)
        assert bag_count(bag) == 0            # metadata.yaml from the start
        pub = start(publisher_cmd(3000, rate=1000.0), DOMAIN, str(tmp_path / 'pub.log'))
        deadline = time.monotonic() + 60
        while 'done 3000' not in (tmp_path / 'pub.log').read_text():
            assert time.monotonic() < deadline and pub.poll() in (None, 0)
            counts.append(bag_count(bag))
            time.sleep(0.05)
        while bag_count(bag) < 6000:          # the flush after the last message
            assert time.monotonic() < deadline, bag_count(bag)
            time.sleep(0.05)
        rec.kill()
        assert rec.wait(10) == -signal.SIGKILL
    finally:
        if pub is not None:
            finish(pub)
        finish(rec, timeout=5)
    seen = sorted(set(counts))
    assert seen == sorted(seen) and len([c for c in seen if 0 < c < 6000]) >= 3, seen
    from rosbags.highlevel import AnyReader
    with pytest.raises(Exception, match='magic'):   # no summary: rosbags refuses it
        with AnyReader([bag]) as reader:
            list(reader.messages())
    assert npam(['bag', 'recover', str(bag)]) == 0
    out = capsys.readouterr().out
    assert re.search(r'bag_0\.mcap +recovered 6000 messages', out), out
    msgs = check_bag(bag, 6000)               # three readers, every message
    assert assert_in_order_without_gaps(msgs) == 3000 and len(msgs['/wrench']) == 3000
    with capsys.disabled():
        print(f'metadata.yaml message counts while recording: {seen}')


@pytest.mark.slow
def test_bag_directory_deleted_while_recording_is_recreated_at_once(tmp_path):
    bag = tmp_path / 'bag'
    rec = start(recorder_cmd(bag, '[plunge_state,wrench,diagnostics]',
                             extra=['-p', 'flush_period:=0.2']), DOMAIN,
                str(tmp_path / 'rec.log'))
    pub = start(publisher_cmd(6000, rate=2000.0), DOMAIN, str(tmp_path / 'pub.log'))
    try:
        wait_for_line(str(tmp_path / 'pub.log'), r'published 1000', 30, pub)
        deleted_at = time.time()
        shutil.rmtree(bag)
        wait_for_line(str(tmp_path / 'rec.log'), r'ERROR.*bag_0\.mcap was deleted while '
                      r'recording: re-created it from the open file', 10, rec)
        wait_for_line(str(tmp_path / 'pub.log'), r'done 6000', 30, pub)
        rc = finish(rec)
    finally:
        finish(pub)
        finish(rec, timeout=5)
    log = (tmp_path / 'rec.log').read_text()
    assert rc == 0 and 'Traceback' not in log, log
    received, written = map(int, COUNTS.search(log).groups())
    assert received == written
    msgs = check_bag(bag, received)
    assert assert_in_order_without_gaps(msgs) == 6000 and len(msgs['/wrench']) == 6000
    errors = [(m.log_time_ns, s) for m in msgs['/diagnostics'] for s in m.msg.status
              if s.name == 'npam_recorder' and s.level == ERROR_LEVEL]
    assert errors and 'was deleted while recording' in errors[0][1].message
    delay = errors[0][0] * 1e-9 - deleted_at
    assert delay < 5.0
    print(f'deleted directory reported on /diagnostics {delay:.2f} s after the deletion')


@pytest.mark.slow
def test_full_disk_with_a_memory_cap_drops_the_oldest_and_counts_them(tmp_path, small_disk):
    disk = small_disk
    bag = disk.path / 'bag'
    rec = start(recorder_cmd(bag, '[plunge_state,wrench,diagnostics]', extra=[
        '-p', 'compression:=none', '-p', 'chunk_size:=65536', '-p', 'max_pending_bytes:=300000',
        '-p', 'drop_policy:=oldest'], prelude=disk.prelude()), DOMAIN, str(tmp_path / 'rec.log'))
    pub = start(publisher_cmd(15000, rate=5000.0), DOMAIN, str(tmp_path / 'pub.log'))
    try:
        wait_for_line(str(tmp_path / 'pub.log'), r'done 15000', 40, pub)
        wait_for_line(str(tmp_path / 'rec.log'), r'ERROR.*\d+ messages dropped: the memory held '
                      r'for the failing destination reached max_pending_bytes = 300000', 10, rec)
        disk.grow(rec.pid)
        wait_for_line(str(tmp_path / 'rec.log'), r'writable again; backlog written', 10, rec)
        rc = finish(rec, sig=signal.SIGTERM)
    finally:
        finish(pub)
        finish(rec, timeout=5)
    log = (tmp_path / 'rec.log').read_text()
    assert rc == 1 and 'Traceback' not in log, log   # exit 1: not every message is in the bag
    m = re.search(r'received (\d+) messages, written (\d+) to .*; (\d+) messages dropped', log)
    assert m, log
    received, written, dropped = map(int, m.groups())
    assert received == written + dropped and dropped > 0
    msgs = check_bag(bag, written)
    plunge = [int(x.msg.effort[0]) for x in msgs['/plunge_state']]
    assert plunge == sorted(set(plunge)) and plunge[-1] == 14999   # the oldest went
    statuses = [s for x in msgs['/diagnostics'] for s in x.msg.status if s.name == 'npam_recorder']
    last = statuses[-1]   # the bag ends with the recorder's own final status
    assert last.level == ERROR_LEVEL and last.message.startswith('closing the bag; '), last
    assert int({v.key: v.value for v in last.values}['dropped']) == dropped
    print(f'{disk.kind}: {dropped} of {received} messages dropped at a 300000-byte cap')
