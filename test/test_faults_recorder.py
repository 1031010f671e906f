"""Fault catalogue (issue 5), item 10: the recorder process over loopback DDS (domain 91).

Extends ``test/test_recorder.py`` (SIGINT / SIGTERM mid-write, unwritable
directory, size split under load, RLIMIT_FSIZE "full disk", uninstalled
type, burst) with a destination that really fills up — a 2 MiB tmpfs
mounted for the test (``mount -t tmpfs -o size=2m``; "space returns" is a
remount to 64 MiB) — while the bag splits, a stop while the disk is still
full, and duration splits under load stopped mid-stream.  Every message the
recorder received must be in the bag, readable by three readers, in order.
"""

from __future__ import annotations

import os
from pathlib import Path
import re
import resource
import signal
import subprocess
import sys

import pytest
import yaml

from npam_ros.ros import rosbag as mcap_io

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _io_support import finish, start, wait_for_line  # noqa: E402
from test_recorder import assert_in_order_without_gaps, check_bag, COUNTS, publisher_cmd, \
    recorder_cmd  # noqa: E402

pytestmark = pytest.mark.dds

DOMAIN = 91
ERROR_LEVEL = b'\x02'


class SmallDisk:
    """A 2 MiB destination that can be given more space later.

    A tmpfs mounted for the test; where mounting is impossible (no
    CAP_SYS_ADMIN) the fallback is a 2 MiB RLIMIT_FSIZE in the recorder
    process (``write(2)`` then fails with EFBIG instead of ENOSPC).
    """

    SIZE = 2 * 1024 * 1024

    def __init__(self, path: Path):
        """Mount (or prepare the fallback) at ``path``."""
        self.path = path
        path.mkdir()
        res = subprocess.run(['mount', '-t', 'tmpfs', '-o', f'size={self.SIZE}', 'tmpfs',
                              str(path)], capture_output=True, text=True)
        self.mounted = res.returncode == 0
        self.kind = 'tmpfs' if self.mounted else 'RLIMIT_FSIZE'
        self.error = 'No space left on device' if self.mounted else 'File too large'

    def prelude(self) -> str:
        """Code the recorder runs before ``main`` (the fallback's size limit)."""
        if self.mounted:
            return ''
        return ('import resource, signal; signal.signal(signal.SIGXFSZ, signal.SIG_IGN); '
                f'resource.setrlimit(resource.RLIMIT_FSIZE, ({self.SIZE}, '
                'resource.RLIM_INFINITY))')

    def grow(self, pid: int) -> None:
        """Give the destination room again (remount bigger / lift the limit)."""
        if self.mounted:
            subprocess.run(['mount', '-o', 'remount,size=64m', str(self.path)], check=True)
        else:
            resource.prlimit(pid, resource.RLIMIT_FSIZE,
                             (resource.RLIM_INFINITY, resource.RLIM_INFINITY))

    def close(self) -> None:
        """Unmount."""
        if self.mounted:
            if subprocess.run(['umount', str(self.path)]).returncode != 0:
                subprocess.run(['umount', '-l', str(self.path)])


@pytest.fixture
def disk(tmp_path):
    """A small destination, unmounted at teardown."""
    d = SmallDisk(tmp_path / 'disk')
    try:
        yield d
    finally:
        d.close()


def counts(log: str):
    """``(received, written)`` from the recorder's last log line."""
    return tuple(map(int, COUNTS.search(log).groups()))


def test_destination_fills_up_while_splitting_then_space_returns(tmp_path, disk):
    bag = disk.path / 'bag'
    rec = start(recorder_cmd(bag, '[plunge_state,wrench,diagnostics]', extra=[
        '-p', 'max_bag_size:=400000', '-p', 'compression:=none', '-p', 'chunk_size:=65536'],
        prelude=disk.prelude()), DOMAIN, str(tmp_path / 'rec.log'))
    pub = start(publisher_cmd(15000, rate=5000.0), DOMAIN, str(tmp_path / 'pub.log'))
    try:
        wait_for_line(str(tmp_path / 'pub.log'), r'done 15000', 40, pub)
        wait_for_line(str(tmp_path / 'rec.log'), rf'ERROR.*cannot write bag .*{disk.error}.*'
                      r'held in memory for the disk', 10, rec)
        assert rec.poll() is None  # still up, still receiving
        on_disk = sum(f.stat().st_size for f in bag.glob('*.mcap'))
        assert on_disk <= disk.SIZE
        disk.grow(rec.pid)
        wait_for_line(str(tmp_path / 'rec.log'), r'writable again; backlog written', 10, rec)
        # the file list written at the splits made while the disk was full is current again
        listed = yaml.safe_load((bag / 'metadata.yaml').read_text())[
            'rosbag2_bagfile_information']['relative_file_paths']
        assert listed == sorted((f.name for f in bag.glob('*.mcap')),
                                key=lambda n: int(n[4:-5]))
        rc = finish(rec, sig=signal.SIGTERM)
    finally:
        finish(pub)
        finish(rec, timeout=5)
    log = (tmp_path / 'rec.log').read_text()
    assert rc == 0 and 'Traceback' not in log, log
    received, written = counts(log)
    assert received == written
    msgs = check_bag(bag, received)
    assert assert_in_order_without_gaps(msgs) == 15000 and len(msgs['/wrench']) == 15000
    reader = mcap_io.BagReader(bag)
    assert len(reader.files) >= 5  # 3.5 MB in 400 kB files: splits before and after the fill
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['relative_file_paths'] == [f.name for f in reader.files]
    assert meta['message_count'] == received
    # the diagnostic named the fault (ERROR, the path, the error, the bytes held), then cleared
    statuses = [s for m in msgs['/diagnostics'] for s in m.msg.status
                if s.name == 'npam_recorder']
    errors = [s for s in statuses if s.level == ERROR_LEVEL]
    assert errors and disk.error in errors[0].message and str(bag) in errors[0].message
    kv = {v.key: v.value for v in errors[0].values}
    assert int(kv['pending_bytes']) > 0 and disk.error in kv['error']
    after = statuses[statuses.index(errors[-1]) + 1:]
    assert after and after[0].level == b'\x00'
    print(f'small destination: {disk.kind}')


def test_stop_while_the_destination_is_still_full_exits_1_and_says_what_is_missing(
        tmp_path, disk):
    bag = disk.path / 'bag'
    rec = start(recorder_cmd(bag, extra=['-p', 'compression:=none', '-p', 'chunk_size:=65536',
                                         '-p', 'shutdown_timeout:=1.0'],
                             prelude=disk.prelude()), DOMAIN, str(tmp_path / 'rec.log'))
    pub = start(publisher_cmd(15000, rate=6000.0), DOMAIN, str(tmp_path / 'pub.log'))
    try:
        wait_for_line(str(tmp_path / 'pub.log'), r'done 15000', 40, pub)
        wait_for_line(str(tmp_path / 'rec.log'), rf'ERROR.*cannot write bag .*{disk.error}',
                      10, rec)
        rc = finish(rec, sig=signal.SIGTERM)
    finally:
        finish(pub)
        finish(rec, timeout=5)
    log = (tmp_path / 'rec.log').read_text()
    assert rc == 1 and 'Traceback' not in log, log
    m = re.search(r'received (\d+) messages, written (\d+) but (\d+) bytes could not reach '
                  rf'{re.escape(str(bag))}: .*{disk.error}', log)
    assert m, log
    received, written, pending = map(int, m.groups())
    assert received == written == 30000 and pending > 1_000_000
    # what reached the disk is readable up to the damage (the file has no summary yet)
    intact = sum(1 for _ in mcap_io.BagReader(bag / 'bag_0.mcap', allow_truncated=True)
                 .messages(decode=False))
    assert 0 < intact < received
    with pytest.raises(ValueError, match='corrupt or truncated MCAP file'):
        mcap_io.BagReader(bag / 'bag_0.mcap')


def test_duration_splits_under_load_stopped_mid_stream(tmp_path):
    bag = tmp_path / 'bag'
    rec = start(recorder_cmd(bag, extra=['-p', 'max_bag_duration:=0.4']), DOMAIN,
                str(tmp_path / 'rec.log'))
    pub = start(publisher_cmd(12000, rate=5000.0), DOMAIN, str(tmp_path / 'pub.log'))
    try:
        wait_for_line(str(tmp_path / 'pub.log'), r'published 8000', 30, pub)
        rc = finish(rec, sig=signal.SIGINT)
    finally:
        finish(pub)
        finish(rec, timeout=5)
    log = (tmp_path / 'rec.log').read_text()
    assert rc == 0 and 'Traceback' not in log, log
    received, written = counts(log)
    assert received == written
    msgs = check_bag(bag, received)
    n = assert_in_order_without_gaps(msgs)
    # mid-stream: what was still in flight at SIGINT was never received (a loaded CI run
    # had 7346 of the 8000 published by then); what was received is all there, in order
    assert 1000 <= n < 12000
    reader = mcap_io.BagReader(bag)
    assert len(reader.files) >= 2
    # each file spans at most the split duration, and the files follow each other: no
    # message at a boundary is lost or written twice
    prev_last = -1
    total = 0
    for f in reader.files:
        times = [t for _, _, t, _ in mcap_io.BagReader(f).messages(decode=False)]
        assert times[-1] - times[0] < 400_000_000
        assert times[0] >= prev_last
        prev_last = times[-1]
        total += len(times)
    assert total == received
