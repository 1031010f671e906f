"""Bags that survive what goes wrong while recording (library level, no DDS).

A process killed between two flushes (the directory copied while the writer
is open, as SIGKILL leaves it), recovery with ``npam bag recover``, the
``fsync`` policy, the memory cap of a failing destination and its drop
policy, a bag directory deleted while recording, unreadable
``metadata.yaml`` files and bags whose topics hold other types.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path
import re
import shutil

from mcap.reader import make_reader
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores
from std_msgs.msg import Float64
import yaml

from npam_ros.cli.main import main as npam
from npam_ros.io import bag as bag_io
from npam_ros.ros import rosbag as mcap_io
from test_mcap_io import joint_state, T0, wrench

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def metadata_of(bag: Path) -> dict:
    return yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']


def rosbags_read(bag: Path) -> list:
    """Every message of ``bag`` through rosbags' AnyReader, as (topic, decoded)."""
    with AnyReader([bag], default_typestore=TYPESTORE) as reader:
        return [(c.topic, reader.deserialize(raw, c.msgtype)) for c, _, raw in reader.messages()]


def open_bag(path: Path, **kwargs) -> mcap_io.BagWriter:
    bag = mcap_io.BagWriter(path, **kwargs)
    bag.add_topic('/plunge_state', 'sensor_msgs/msg/JointState')
    bag.add_topic('/wrench', 'geometry_msgs/msg/WrenchStamped')
    return bag


def write(bag: mcap_io.BagWriter, start: int, stop: int) -> None:
    for i in range(start, stop):
        bag.write_message('/plunge_state', joint_state(i), T0 + i * 1_000_000)
        bag.write_message('/wrench', wrench(i), T0 + i * 1_000_000)


def plunge_indexes(messages) -> list:
    return [int(m.effort[0]) for t, m in messages if t == '/plunge_state']


def killed_copy(bag: Path, dest: Path) -> Path:
    """What a SIGKILL leaves on disk: the files as they are, the writer never closed."""
    shutil.copytree(bag, dest)
    return dest


def test_metadata_is_there_from_the_start_and_current_at_each_checkpoint(tmp_path):
    bag = open_bag(tmp_path / 'bag', chunk_size=1024 * 1024)
    meta = metadata_of(tmp_path / 'bag')
    assert meta['relative_file_paths'] == ['bag_0.mcap'] and meta['message_count'] == 0
    write(bag, 0, 500)                       # 1000 messages, far less than one chunk
    before = killed_copy(tmp_path / 'bag', tmp_path / 'before')
    assert sum(1 for _ in mcap_io.BagReader(before, allow_truncated=True)
               .messages(decode=False)) == 0  # all still in the open chunk
    assert bag.checkpoint()
    meta = metadata_of(tmp_path / 'bag')
    assert meta['message_count'] == 1000
    assert [t['message_count'] for t in meta['topics_with_message_count']] == [500, 500]
    after = killed_copy(tmp_path / 'bag', tmp_path / 'after')
    partial = mcap_io.BagReader(after, allow_truncated=True).read_all()
    assert [int(m.msg.effort[0]) for m in partial['/plunge_state']] == list(range(500))
    with pytest.raises(Exception, match='magic'):   # rosbags refuses it until recovered
        rosbags_read(after)
    write(bag, 500, 600)
    assert bag.close()
    assert metadata_of(tmp_path / 'bag')['message_count'] == 1200


def test_recover_makes_a_killed_split_recording_whole_for_rosbags(tmp_path, capsys):
    bag = open_bag(tmp_path / 'bag', chunk_size=4096, max_bagfile_size=60_000)
    write(bag, 0, 2000)
    assert bag.checkpoint()
    write(bag, 2000, 2300)                   # after the last checkpoint: partly in memory
    crashed = killed_copy(tmp_path / 'bag', tmp_path / 'crashed')
    files = sorted(crashed.glob('*.mcap'), key=lambda p: int(p.stem.split('_')[-1]))
    assert len(files) >= 3
    last = files[-1]
    with open(last, 'r+b') as f:             # and a torn last record
        f.truncate(last.stat().st_size - 37)
    bag.close()

    assert npam(['bag', 'recover', str(crashed)]) == 0
    out = capsys.readouterr().out
    assert re.search(rf'{last.name} +recovered \d+ messages', out), out
    assert re.search('metadata.yaml +written from the files', out), out
    got = rosbags_read(crashed)
    indexes = plunge_indexes(got)
    assert indexes == list(range(len(indexes)))       # a prefix, in order, nothing doubled
    assert len(indexes) >= 2000                       # everything before the checkpoint
    ours = mcap_io.BagReader(crashed)
    assert ours.message_count == len(got) == metadata_of(crashed)['message_count']
    assert metadata_of(crashed)['relative_file_paths'] == [p.name for p in files]
    assert (crashed / f'{last.name}.crashed').is_file()
    for f in files:                                   # every file complete, with a summary
        with open(f, 'rb') as stream:
            assert make_reader(stream).get_summary() is not None
    with capsys.disabled():
        print(f'recovered {len(got)} of 4600 messages, {len(indexes)} of 2300 plunge samples')

    assert npam(['bag', 'recover', str(crashed)]) == 0   # a second run changes nothing
    assert 'nothing to recover' in capsys.readouterr().out


def test_recover_a_single_file_and_a_listed_file_that_is_missing(tmp_path, capsys):
    bag = open_bag(tmp_path / 'one.mcap')
    write(bag, 0, 300)
    assert bag.checkpoint()
    crashed = tmp_path / 'crashed.mcap'
    shutil.copy(tmp_path / 'one.mcap', crashed)
    bag.close()
    result = bag_io.recover_bag(crashed, backup=False)
    assert [f.state for f in result.files] == ['recovered'] and result.message_count == 600
    assert not crashed.with_name('crashed.mcap.crashed').exists()
    assert len(mcap_io.BagReader(crashed).read_all()['/wrench']) == 300

    d = open_bag(tmp_path / 'gone', max_bagfile_size=20_000, chunk_size=2048)
    write(d, 0, 500)
    d.close()
    first = metadata_of(tmp_path / 'gone')['relative_file_paths'][0]
    (tmp_path / 'gone' / first).unlink()
    result = bag_io.recover_bag(tmp_path / 'gone')
    assert result.files[0].state == 'missing' and result.metadata_written
    assert first not in metadata_of(tmp_path / 'gone')['relative_file_paths']
    assert len(rosbags_read(tmp_path / 'gone')) == result.message_count > 0

    assert npam(['bag', 'recover', str(tmp_path / 'nothing')]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'no such bag file or directory' in err


@pytest.mark.parametrize('policy, at_checkpoint, at_close', [
    ('flush', 3, 2), ('close', 0, 1), ('never', 0, 0)])
def test_fsync_policy(tmp_path, monkeypatch, policy, at_checkpoint, at_close):
    calls = []
    real = os.fsync
    monkeypatch.setattr(os, 'fsync', lambda fd: (calls.append(fd), real(fd))[1])
    bag = open_bag(tmp_path / 'bag', fsync=policy)
    calls.clear()
    write(bag, 0, 10)
    assert bag.checkpoint()
    assert len(calls) == at_checkpoint       # the file, metadata.yaml and the directory
    calls.clear()
    assert bag.close()
    assert len(calls) >= at_close if at_close else calls == []
    with pytest.raises(ValueError, match=r"fsync = 'always' is invalid: allowed one of never, "
                                         r'close, flush'):
        open_bag(tmp_path / 'other', fsync='always')


class FailingDisk:
    """``write(2)`` of the bag's files fails with ENOSPC while ``full``."""

    def __init__(self, monkeypatch):
        self.full = False
        real = bag_io._SpoolFile._write_fd
        disk = self

        def write_fd(spool, view):
            if disk.full:
                spool._fail(OSError(errno.ENOSPC, 'No space left on device', str(spool.path)))
                return view
            return real(spool, view)
        monkeypatch.setattr(bag_io._SpoolFile, '_write_fd', write_fd)


@pytest.mark.parametrize('policy', ['oldest', 'newest'])
def test_memory_cap_of_a_full_disk_drops_and_counts(tmp_path, monkeypatch, policy):
    disk = FailingDisk(monkeypatch)
    cap = 40_000
    bag = open_bag(tmp_path / 'bag', chunk_size=1024, max_pending_bytes=cap, drop_policy=policy,
                   retry_period=60.0)
    write(bag, 0, 300)
    disk.full = True
    for i in range(300, 3000):
        write(bag, i, i + 1)
        assert bag.memory_bytes <= cap
    assert bag.error_text == f'No space left on device ({tmp_path / "bag" / "bag_0.mcap"})'
    assert not bag.checkpoint()
    dropped = bag.dropped
    assert dropped > 0 and sum(bag.dropped_by_topic.values()) == dropped
    disk.full = False
    assert bag.flush() and bag.close()
    msgs = mcap_io.BagReader(tmp_path / 'bag').read_all()
    kept = [int(m.msg.effort[0]) for m in msgs['/plunge_state']]
    assert len(kept) + len(msgs['/wrench']) + dropped == 6000
    assert kept == sorted(kept) and len(set(kept)) == len(kept)
    kept_set = set(kept)
    gap = [i for i in range(3000) if i not in kept_set]
    assert gap == list(range(gap[0], gap[-1] + 1))        # one run of dropped samples
    if policy == 'oldest':
        assert kept[-1] == 2999                           # the newest survive
    else:
        assert gap[-1] == 2999                            # the newest were refused
    assert 300 <= gap[0]
    print(f'{policy}: {dropped} of 6000 messages dropped at a {cap}-byte cap')


def test_unlimited_memory_keeps_everything_for_a_full_disk(tmp_path, monkeypatch):
    disk = FailingDisk(monkeypatch)
    bag = open_bag(tmp_path / 'bag', chunk_size=1024, retry_period=60.0)
    disk.full = True
    write(bag, 0, 800)
    assert bag.dropped == 0 and bag.queued_messages > 1500
    disk.full = False
    assert bag.close()
    assert plunge_indexes(rosbags_read(tmp_path / 'bag')) == list(range(800))


def test_bag_directory_deleted_while_recording_is_recreated_with_nothing_lost(tmp_path):
    path = tmp_path / 'bag'
    bag = open_bag(path)
    write(bag, 0, 1000)
    assert bag.checkpoint()
    shutil.rmtree(path)
    write(bag, 1000, 1500)
    assert bag.checkpoint()                  # noticed, re-created from the open file
    events = bag.take_events()
    assert len(events) == 1 and 'was deleted while recording: re-created it' in events[0]
    assert bag.error is None and metadata_of(path)['message_count'] == 3000
    write(bag, 1500, 2000)
    assert bag.close()
    got = rosbags_read(path)
    assert plunge_indexes(got) == list(range(2000)) and len(got) == 4000


def test_closed_files_of_a_deleted_directory_are_reported_lost(tmp_path):
    path = tmp_path / 'bag'
    bag = open_bag(path, max_bagfile_size=40_000, chunk_size=2048)
    write(bag, 0, 1000)
    assert bag.checkpoint()
    closed = len(bag.files) - 1
    assert closed >= 2
    shutil.rmtree(path)
    write(bag, 1000, 1100)
    assert bag.checkpoint()
    events = bag.take_events()
    assert sum('(closed) was deleted while recording' in e for e in events) == closed
    assert len(bag.lost_files) == closed and bag.lost_messages > 0
    assert bag.close()
    got = rosbags_read(path)
    meta = metadata_of(path)
    assert len(got) == meta['message_count'] == bag.message_count - bag.lost_messages
    indexes = plunge_indexes(got)
    assert indexes == list(range(indexes[0], 1100))   # what was in the open files survives


def test_a_directory_that_cannot_be_recreated_gives_the_real_error(tmp_path, monkeypatch):
    path = tmp_path / 'bag'
    bag = open_bag(path)
    write(bag, 0, 500)
    assert bag.checkpoint()
    shutil.rmtree(path)
    real_mkdir = Path.mkdir

    def refuse(self, *args, **kwargs):
        raise PermissionError(errno.EACCES, 'Permission denied', str(self))
    monkeypatch.setattr(Path, 'mkdir', refuse)
    assert not bag.checkpoint()
    assert bag.error_text == f'Permission denied ({path})'
    assert bag.pending_bytes > bag.memory_bytes       # the bytes live in the deleted file
    assert not bag.close() and 'Permission denied' in bag.error_text
    monkeypatch.setattr(Path, 'mkdir', real_mkdir)
    assert bag.flush()
    assert plunge_indexes(rosbags_read(path)) == list(range(500))


@pytest.mark.parametrize('content, needle', [
    (b'\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR', 'binary data, not'),
    (b'\xff\xfe\x00r\x00o', 'binary data, not UTF-8 text (byte 0xff at offset 0)'),
    (b'rosbag2_bagfile_information:\n  version: 9\n   files: [\n', 'not valid YAML: mapping '
     'values are not allowed here at line 3, column 9'),
    (b'rosbag2_bagfile_information: [1, 2]\n', 'allowed a mapping with key '
     'rosbag2_bagfile_information'),
    (b'- a\n- b\n', 'found list'),
    (b'rosbag2_bagfile_information:\n  version: 9\n', 'relative_file_paths = None is invalid'),
])
def test_bad_metadata_yaml_is_one_line_naming_the_file(tmp_path, capsys, content, needle):
    bag = open_bag(tmp_path / 'bag')
    write(bag, 0, 10)
    bag.close()
    meta = tmp_path / 'bag' / 'metadata.yaml'
    meta.write_bytes(content)
    with pytest.raises(ValueError) as info:
        mcap_io.BagReader(tmp_path / 'bag')
    text = str(info.value)
    assert text.startswith(f'{meta}: invalid rosbag2 metadata: ') and '\n' not in text
    assert needle in text
    rc = npam(['compare', '--bag', str(tmp_path / 'bag'), '--reference',
               str(Path(__file__).parent.parent / 'npam_ros/data/reference/1003.csv')])
    err = capsys.readouterr().err
    assert rc == 2 and err == f'npam: error: {text}\n'


def wrong_types_bag(path: Path, state_type: str = 'std_msgs/msg/Float64') -> Path:
    with mcap_io.BagWriter(path) as bag:
        for topic in ('/plunge_state', '/pitch_state'):
            bag.add_topic(topic, state_type)
        bag.add_topic('/wrench', 'geometry_msgs/msg/WrenchStamped')
        for i in range(200):
            for topic in ('/plunge_state', '/pitch_state'):
                bag.write_message(topic, Float64(data=0.01 * i), T0 + i * 1_000_000)
            bag.write_message('/wrench', wrench(i), T0 + i * 1_000_000)
    return path


def test_bags_whose_topics_hold_other_types_are_one_line_exit_2(tmp_path, capsys):
    bag = wrong_types_bag(tmp_path / 'float_states')
    line = (f'npam: error: {bag}: topic /plunge_state holds std_msgs/msg/Float64 messages: '
            'expected sensor_msgs/msg/JointState\n')
    ref = str(Path(__file__).parent.parent / 'npam_ros/data/reference/1003.csv')
    assert npam(['compare', '--bag', str(bag), '--reference', ref]) == 2
    assert capsys.readouterr().err == line
    # replay-test refuses it before any process starts (it used to wait 67 s for subscribers)
    assert npam(['replay-test', str(bag), '--out', str(tmp_path / 'out')]) == 2
    assert capsys.readouterr().err == line
    assert not (tmp_path / 'out').exists()
    # the model's wrench of another type, as the reference's
    with mcap_io.BagWriter(tmp_path / 'joint_wrench') as w:
        w.add_topic('/plunge_state', 'sensor_msgs/msg/JointState')
        w.add_topic('/wrench', 'sensor_msgs/msg/JointState')
        for i in range(200):
            w.write_message('/plunge_state', joint_state(i), T0 + i * 1_000_000)
            w.write_message('/wrench', joint_state(i), T0 + i * 1_000_000)
    assert npam(['compare', '--bag', str(tmp_path / 'joint_wrench'), '--reference', ref,
                 '--case', '1003']) == 2
    err = capsys.readouterr().err
    assert err.endswith('topic /wrench holds sensor_msgs/msg/JointState messages: expected '
                        'geometry_msgs/msg/WrenchStamped\n') and err.count('\n') == 1
