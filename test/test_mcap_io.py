"""MCAP I/O: round trips, rosbag2 layout, third-party readers, splits, damage, full disks."""

from __future__ import annotations

import math
import os
from pathlib import Path
import subprocess
import sys
import textwrap

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from hypothesis import given, settings, strategies as st
from mcap.reader import make_reader
import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
import yaml

from npam_ros.ros import rosbag as mcap_io

REPO = Path(__file__).resolve().parent.parent
T0 = 1_765_000_000_000_000_000
os.environ.setdefault('AMENT_PREFIX_PATH', str(REPO / '.venv'))


def joint_state(i: int, name: str = 'plunge') -> JointState:
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(T0 + i * 1_000_000, 10**9)
    msg.name = [name]
    msg.position = [0.03 * math.sin(0.01 * i)]
    msg.velocity = [0.705 * math.cos(0.01 * i)]
    msg.effort = [float(i)]
    return msg


def wrench(i: int) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(T0 + i * 1_000_000, 10**9)
    msg.header.frame_id = 'wing'
    msg.wrench.force.x = 1e-3 * i
    msg.wrench.force.z = -2.5e-4 * i + 0.125
    return msg


def diagnostics(i: int) -> DiagnosticArray:
    msg = DiagnosticArray()
    msg.status = [DiagnosticStatus(level=DiagnosticStatus.WARN, name='npam', message=f'm{i}',
                                   values=[KeyValue(key='k', value=str(i))])]
    return msg


def write_sample_bag(path: Path, n: int = 200, **kwargs) -> dict:
    """Bag with three topics; return the messages written, by topic."""
    sent = {'/plunge_state': [], '/wrench': [], '/diagnostics': []}
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT,
                     durability=DurabilityPolicy.VOLATILE)
    with mcap_io.BagWriter(path, **kwargs) as bag:
        bag.add_topic('/plunge_state', 'sensor_msgs/msg/JointState', [qos])
        bag.add_topic('/wrench', 'geometry_msgs/WrenchStamped')
        bag.add_topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')
        for i in range(n):
            t = T0 + i * 1_000_000
            for topic, msg in (('/plunge_state', joint_state(i)), ('/wrench', wrench(i))):
                bag.write_message(topic, msg, t, t - 5000)
                sent[topic].append((msg, t, t - 5000))
            if i % 10 == 0:
                bag.write_message('/diagnostics', diagnostics(i), t + 1)
                sent['/diagnostics'].append((diagnostics(i), t + 1, t + 1))
    return sent


@pytest.fixture(scope='module')
def sample_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('io') / 'sample'
    return path, write_sample_bag(path)


def test_round_trip_decoded_messages_and_times(sample_bag):
    path, sent = sample_bag
    reader = mcap_io.BagReader(path)
    got = reader.read_all()
    assert set(got) == set(sent)
    for topic, items in sent.items():
        assert len(got[topic]) == len(items)
        for (msg, log_t, pub_t), item in zip(items, got[topic]):
            assert item.msg == msg
            assert (item.log_time_ns, item.publish_time_ns) == (log_t, pub_t)
    assert reader.message_count == 200 + 200 + 20
    assert reader.topics['/plunge_state'].type == 'sensor_msgs/msg/JointState'
    only = list(reader.messages(['wrench']))  # leading '/' optional
    assert [m.msg for m in only] == [m for m, _, _ in sent['/wrench']]


def test_layout_profile_schema_channels_and_metadata(sample_bag):
    path, _ = sample_bag
    assert sorted(p.name for p in path.iterdir()) == ['metadata.yaml', 'sample_0.mcap']
    with open(path / 'sample_0.mcap', 'rb') as f:
        reader = make_reader(f)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        records = {m.name: m.metadata for m in reader.iter_metadata()}
    schemas = {s.name: s for s in summary.schemas.values()}
    assert set(schemas) == {'sensor_msgs/msg/JointState', 'geometry_msgs/msg/WrenchStamped',
                            'diagnostic_msgs/msg/DiagnosticArray'}
    for s in schemas.values():
        assert s.encoding == 'ros2msg'
        assert s.data.decode() == mcap_io.message_definition(s.name)
    share = REPO / '.venv' / 'share'
    sep = '\n' + '=' * 80 + '\n'
    expected = (share / 'geometry_msgs/msg/WrenchStamped.msg').read_text()
    for dep in ('geometry_msgs/Wrench', 'geometry_msgs/Vector3', 'std_msgs/Header',
                'builtin_interfaces/Time'):
        pkg, name = dep.split('/')
        expected += sep + f'MSG: {dep}\n' + (share / pkg / 'msg' / f'{name}.msg').read_text()
    assert schemas['geometry_msgs/msg/WrenchStamped'].data.decode() == expected
    channels = {c.topic: c for c in summary.channels.values()}
    assert all(c.message_encoding == 'cdr' for c in channels.values())
    qos = yaml.safe_load(channels['/plunge_state'].metadata['offered_qos_profiles'])
    assert qos == [{'history': 'keep_last', 'depth': 1000, 'reliability': 'best_effort',
                    'durability': 'volatile',
                    'deadline': {'sec': 0, 'nsec': 0}, 'lifespan': {'sec': 0, 'nsec': 0},
                    'liveliness': 'system_default',
                    'liveliness_lease_duration': {'sec': 0, 'nsec': 0},
                    'avoid_ros_namespace_conventions': False}]
    default = yaml.safe_load(channels['/wrench'].metadata['offered_qos_profiles'])
    assert default == [mcap_io.DEFAULT_QOS_PROFILE]
    assert default[0]['deadline'] == {'sec': 9223372036, 'nsec': 854775807}
    assert channels['/wrench'].metadata['topic_type_hash'].startswith('RIHS01_')
    assert summary.statistics.message_count == 420
    meta = yaml.safe_load(records['rosbag2']['serialized_metadata'])
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    assert meta['message_count'] == 420 and meta['ros_distro'] == 'jazzy'
    assert meta['relative_file_paths'] == ['sample_0.mcap']
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert counts == {'/plunge_state': 200, '/wrench': 200, '/diagnostics': 20}
    assert info['starting_time']['nanoseconds_since_epoch'] == T0
    assert info['duration']['nanoseconds'] == 199 * 1_000_000
    assert info['files'][0]['message_count'] == 420


def test_readable_by_rosbags_anyreader(sample_bag):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import get_typestore, Stores
    path, sent = sample_bag
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        assert reader.message_count == 420
        assert {c.topic: c.msgtype for c in reader.connections} == {
            '/plunge_state': 'sensor_msgs/msg/JointState',
            '/wrench': 'geometry_msgs/msg/WrenchStamped',
            '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray'}
        conn = next(c for c in reader.connections if c.topic == '/plunge_state')
        assert conn.ext.offered_qos_profiles[0].reliability.name == 'BEST_EFFORT'
        got = {}
        for c, t, raw in reader.messages():
            got.setdefault(c.topic, []).append((t, reader.deserialize(raw, c.msgtype)))
    for (msg, log_t, _), (t, m) in zip(sent['/plunge_state'], got['/plunge_state']):
        assert t == log_t and list(m.position) == list(msg.position)
        assert list(m.effort) == list(msg.effort) and m.name == msg.name
    for (msg, _, _), (_, m) in zip(sent['/wrench'], got['/wrench']):
        assert (m.wrench.force.x, m.wrench.force.z) == (msg.wrench.force.x, msg.wrench.force.z)
        assert m.header.frame_id == 'wing'
    assert [m.status[0].message for _, m in got['/diagnostics']] == [
        f'm{i}' for i in range(0, 200, 10)]


def test_readable_by_mcap_ros2_reader(sample_bag):
    from mcap_ros2.reader import read_ros2_messages
    path, sent = sample_bag
    got = {}
    for view in read_ros2_messages(str(path / 'sample_0.mcap')):
        got.setdefault(view.channel.topic, []).append(view)
    assert {k: len(v) for k, v in got.items()} == {k: len(v) for k, v in sent.items()}
    for (msg, log_t, pub_t), view in zip(sent['/plunge_state'], got['/plunge_state']):
        assert list(view.ros_msg.velocity) == list(msg.velocity)
        assert view.ros_msg.header.stamp.nanosec == msg.header.stamp.nanosec
        assert (view.log_time_ns, view.publish_time_ns) == (log_t, pub_t)
    assert got['/diagnostics'][3].ros_msg.status[0].values[0].value == '30'


@pytest.mark.slow
def test_split_by_size_and_by_duration(tmp_path):
    sent = write_sample_bag(tmp_path / 'big', n=3000, max_bagfile_size=40_000)
    files = sorted((tmp_path / 'big').glob('*.mcap'))
    assert len(files) >= 3
    names = [f'big_{i}.mcap' for i in range(len(files))]
    assert sorted(f.name for f in files) == sorted(names)
    for f in files:
        # Over the limit by at most one chunk plus the summary (schemas, indexes, metadata).
        assert f.stat().st_size < 40_000 + 16_384
    reader = mcap_io.BagReader(tmp_path / 'big')
    assert [f.name for f in reader.files] == names
    got = [m.msg for m in reader.messages(['/wrench'])]
    assert got == [m for m, _, _ in sent['/wrench']]
    info = yaml.safe_load((tmp_path / 'big' / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']
    assert info['relative_file_paths'] == names
    assert sum(f['message_count'] for f in info['files']) == info['message_count'] == 6300
    from rosbags.highlevel import AnyReader
    with AnyReader([tmp_path / 'big']) as any_reader:
        assert sum(1 for _ in any_reader.messages()) == 6300

    write_sample_bag(tmp_path / 'dur', n=1000, max_bagfile_duration=0.25)
    reader = mcap_io.BagReader(tmp_path / 'dur')
    assert len(reader.files) == 4  # 1 s of log time in 0.25 s files
    for f in reader.files:
        spans = [m.log_time_ns for m in mcap_io.BagReader(f).messages(decode=False)]
        assert max(spans) - min(spans) < 250_000_000
    assert reader.message_count == 2100


def test_truncated_corrupt_and_missing_topic_raise_valueerror_naming_file(sample_bag, tmp_path):
    path, sent = sample_bag
    data = (path / 'sample_0.mcap').read_bytes()
    truncated = tmp_path / 'truncated.mcap'
    truncated.write_bytes(data[:len(data) * 2 // 3])
    with pytest.raises(ValueError, match=r'truncated\.mcap.*(corrupt|truncated)'):
        mcap_io.BagReader(truncated)
    garbage = tmp_path / 'garbage.mcap'
    garbage.write_bytes(b'\x89MCAP0\r\n' + bytes(range(256)) * 8)
    with pytest.raises(ValueError, match='garbage.mcap'):
        list(mcap_io.BagReader(garbage))
    with pytest.raises(ValueError, match=r"sample.*topic '/nope' not in bag"):
        list(mcap_io.BagReader(path).messages(['/nope']))
    with pytest.raises(ValueError, match='no such bag'):
        mcap_io.BagReader(tmp_path / 'absent')
    # A damaged chunk in an intact file is found when reading it.
    damaged = bytearray(data)
    start = len(damaged) // 4
    damaged[start:start + 64] = b'\xff' * 64
    corrupt = tmp_path / 'corrupt.mcap'
    corrupt.write_bytes(bytes(damaged))
    with pytest.raises(ValueError, match='corrupt.mcap'):
        list(mcap_io.BagReader(corrupt))
    # The intact chunks of a truncated file can be recovered on request.
    sent = write_sample_bag(tmp_path / 'small_chunks', chunk_size=4096)
    data = (tmp_path / 'small_chunks' / 'small_chunks_0.mcap').read_bytes()
    truncated.write_bytes(data[:len(data) // 2])
    with pytest.raises(ValueError, match='truncated.mcap'):
        mcap_io.BagReader(truncated)
    partial = list(mcap_io.BagReader(truncated, allow_truncated=True).messages(['/wrench']))
    assert 0 < len(partial) < 200
    assert [m.msg for m in partial] == [m for m, _, _ in sent['/wrench'][:len(partial)]]


def test_unknown_type_and_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match='nonexistent_msgs/msg/Thing.*not installed'):
        mcap_io.message_definition('nonexistent_msgs/msg/Thing')
    with pytest.raises(ValueError, match='not installed'):
        mcap_io.get_message_class('nonexistent_msgs/Thing')
    with pytest.raises(ValueError, match='compression'):
        mcap_io.BagWriter(tmp_path / 'x', compression='gzip')
    bag = mcap_io.BagWriter(tmp_path / 'y', compression='lz4')
    with pytest.raises(ValueError, match="topic '/w' was not added"):
        bag.write('/w', b'', 0)
    bag.add_topic('/w', 'std_msgs/msg/Empty')
    with pytest.raises(ValueError, match=r'/w: log_time_ns = -1 .* is invalid'):
        bag.write('/w', b'', -1)
    bag.close()
    assert bag.close()  # twice is fine
    with pytest.raises(ValueError, match='already exists'):
        mcap_io.BagWriter(tmp_path / 'y')


def test_qos_round_trip():
    qos = QoSProfile(depth=77, reliability=ReliabilityPolicy.BEST_EFFORT,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    text = mcap_io.qos_profiles_to_yaml([qos])
    back = mcap_io.qos_profile_to_rclpy(mcap_io.qos_profiles_from_yaml(text)[0])
    assert (back.depth, back.reliability, back.durability) == (
        77, ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.TRANSIENT_LOCAL)
    v8 = mcap_io.qos_profile_to_rclpy({'history': 1, 'depth': 5, 'reliability': 2,
                                       'durability': 1})
    assert (v8.depth, v8.reliability, v8.durability) == (
        5, ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.TRANSIENT_LOCAL)


def test_unwritable_destination_keeps_messages_until_it_can_write(tmp_path):
    blocker = tmp_path / 'blocker'
    blocker.write_text('a file where the bag directory should go')
    bag = mcap_io.BagWriter(blocker / 'bag', chunk_size=4096, retry_period=0.0)
    bag.add_topic('/wrench', 'geometry_msgs/msg/WrenchStamped')
    for i in range(500):
        bag.write_message('/wrench', wrench(i), T0 + i)
    assert bag.error is not None and bag.pending_bytes > 0
    assert not bag.flush()
    blocker.unlink()
    assert bag.flush()
    assert bag.error is None and bag.pending_bytes == 0
    assert bag.close()
    got = [m.msg for m in mcap_io.BagReader(blocker / 'bag')]
    assert got == [wrench(i) for i in range(500)]


def test_splits_while_the_destination_fails_are_all_written_later(tmp_path):
    blocker = tmp_path / 'blocker'
    blocker.write_text('x')
    bag = mcap_io.BagWriter(blocker / 'bag', max_bagfile_size=8000, retry_period=0.0)
    bag.add_topic('/wrench', 'geometry_msgs/msg/WrenchStamped')
    for i in range(2000):
        bag.write_message('/wrench', wrench(i), T0 + i)
    assert bag.error is not None and bag.queued_messages > 1900  # held until it can write
    assert not bag.close()  # still failing: kept in memory, split as they are written
    assert len(bag.files) >= 4
    blocker.unlink()
    assert bag.flush() and bag.pending_bytes == 0
    reader = mcap_io.BagReader(blocker / 'bag')
    assert [f.name for f in reader.files] == [f'bag_{i}.mcap' for i in range(len(bag.files))]
    assert [m.msg for m in reader] == [wrench(i) for i in range(2000)]


@pytest.mark.slow
def test_full_disk_keeps_messages_and_writes_them_when_space_returns(tmp_path):
    # RLIMIT_FSIZE makes write(2) fail with EFBIG past 200 kB, like a full disk.
    script = textwrap.dedent(f'''
        import resource, signal, sys
        sys.path.insert(0, {str(REPO)!r})
        from npam_ros.ros import rosbag as mcap_io
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
        resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, hard))
        bag = mcap_io.BagWriter({str(tmp_path / 'full')!r}, chunk_size=16384,
                                compression='none', retry_period=0.0)
        bag.add_topic('/data', 'std_msgs/msg/String')
        from std_msgs.msg import String
        for i in range(20000):
            bag.write_message('/data', String(data=f'message {{i:06d}}'), 1000 + i)
        print('error', bag.error.errno, bag.pending_bytes > 0, bag.flush())
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        print('closed', bag.close(), bag.pending_bytes)
    ''')
    out = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                         timeout=60, env=dict(os.environ))
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ['error', '27', 'True', 'False', 'closed', 'True', '0']
    got = [m.msg.data for m in mcap_io.BagReader(tmp_path / 'full')]
    assert got == [f'message {i:06d}' for i in range(20000)]


@pytest.mark.slow
def test_bundled_bags_scale_and_readers():
    from mcap_ros2.reader import read_ros2_messages
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import get_typestore, Stores
    from npam_ros.models.cases import thesis_case
    c, u = 0.03, 0.5
    for case in ('0002', '1003', '2000'):
        path = REPO / 'bags' / f'case_{case}.mcap'
        reader = mcap_io.BagReader(path)
        kin = thesis_case(case).kinematics
        msgs = reader.read_all()
        plunge, pitch = msgs['/plunge_state'], msgs['/pitch_state']
        assert len(plunge) == len(pitch) >= 5 * 267 + 1
        stamps = np.array([m.log_time_ns for m in plunge])
        assert np.all(np.diff(stamps) == 1_000_000)  # 1 kHz
        assert (stamps[-1] - stamps[0]) * 1e-9 >= 5 * 2 * math.pi * c / (kin.k * u)
        t_hat = (stamps - 1_735_689_600 * 10**9) * 1e-9 * u / c
        h = np.array([m.msg.position[0] for m in plunge])
        hdot = np.array([m.msg.velocity[0] for m in plunge])
        th = np.array([m.msg.position[0] for m in pitch])
        thdot = np.array([m.msg.velocity[0] for m in pitch])
        np.testing.assert_allclose(h, c * kin.plunge(t_hat), rtol=0, atol=1e-12)
        np.testing.assert_allclose(hdot, u * kin.plunge_rate(t_hat), rtol=0, atol=1e-12)
        np.testing.assert_allclose(th, kin.pitch(t_hat), rtol=0, atol=1e-12)
        np.testing.assert_allclose(thdot, kin.pitch_rate(t_hat) * u / c, rtol=0, atol=1e-9)
        assert {m.msg.name[0] for m in plunge} == {'plunge'}
        assert all(p.msg.header.stamp == q.msg.header.stamp for p, q in zip(plunge, pitch))
        with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
            rb = [r.deserialize(raw, con.msgtype).position[0]
                  for con, _, raw in r.messages() if con.topic == '/pitch_state']
        assert rb == list(th)
        m2 = [v.ros_msg.velocity[0] for v in read_ros2_messages(str(path))
              if v.channel.topic == '/plunge_state']
        assert m2 == list(hdot)
        assert reader.metadata_records()['npam_provenance']['reynolds'] == '1000'
    assert sum(p.stat().st_size for p in (REPO / 'bags').glob('*.mcap')) < 3 * 1024 * 1024


def test_make_bags_with_reference_history(tmp_path):
    sys.path.insert(0, str(REPO / 'scripts'))
    import make_bags
    from npam_ros.models.cases import thesis_case
    kin = thesis_case('1003').kinematics
    t = np.arange(0.0, 8 * kin.period, 7.4e-3)
    fx, fz = 0.1 * np.sin(kin.k * t), 0.5 + 0.3 * np.cos(kin.k * t)
    ref = tmp_path / '1003.csv'
    rows = '\n'.join(f'{a:.9f},{b:.12f},{d:.12f}' for a, b, d in zip(t, fx, fz))
    ref.write_text('# npam-force-history v1\n# source: synthetic test\n'
                   f't_hat,fx_hat,fz_hat\n{rows}\n')
    row = make_bags.make_bag('1003', tmp_path, periods=5, reference=ref)
    reader = mcap_io.BagReader(tmp_path / 'case_1003.mcap')
    msgs = reader.read_all()
    w = msgs['/dns/wrench']
    assert row['wrench'] == len(w) == len(msgs['/plunge_state'])
    first = (msgs['/plunge_state'][0].log_time_ns - make_bags.EPOCH_NS) * 1e-9 * 0.5 / 0.03
    assert first == pytest.approx(3 * kin.period, abs=1e-6)  # the last 5 whole periods of 8
    unit = 1.2 * 0.5 ** 2 * 0.03 * 0.1
    t_hat = np.array([(m.log_time_ns - make_bags.EPOCH_NS) * 1e-9 * 0.5 / 0.03 for m in w])
    np.testing.assert_allclose([m.msg.wrench.force.x for m in w],
                               -unit * np.interp(t_hat, t, fx), rtol=0, atol=1e-15)
    np.testing.assert_allclose([m.msg.wrench.force.z for m in w],
                               unit * np.interp(t_hat, t, fz), rtol=0, atol=1e-15)
    assert {m.msg.header.frame_id for m in w} == {'wing'}
    assert reader.metadata_records()['npam_provenance']['reference_source'] == 'synthetic test'


_names = st.text(alphabet=st.characters(codec='utf-8', exclude_characters='\x00'),
                 max_size=12)
_floats = st.floats(allow_nan=False, width=64)


@settings(max_examples=25, deadline=None)
@given(samples=st.lists(st.tuples(st.lists(_names, max_size=3), st.lists(_floats, max_size=3),
                                  st.lists(_floats, max_size=3), st.integers(0, 2**57)),
                        min_size=1, max_size=40),
       compression=st.sampled_from(['zstd', 'lz4', 'none']))
@pytest.mark.slow
def test_property_any_joint_states_round_trip(tmp_path_factory, samples, compression):
    path = tmp_path_factory.mktemp('prop') / 'bag'
    sent = []
    with mcap_io.BagWriter(path, compression=compression, chunk_size=1024) as bag:
        bag.add_topic('/js', 'sensor_msgs/msg/JointState')
        for i, (names, pos, vel, t) in enumerate(samples):
            msg = JointState(name=names, position=pos, velocity=vel)
            t = t * 64 + i  # distinct, in any order
            bag.write_message('/js', msg, t)
            sent.append((msg, t))
    got = list(mcap_io.BagReader(path))
    want = sorted(sent, key=lambda item: item[1])  # read back in log-time order
    assert [(m.msg, m.log_time_ns) for m in got] == want


def test_reads_a_bag_written_by_rosbags_rosbag2_writer(tmp_path):
    """Interoperability the other way: rosbags' rosbag2 (v9, mcap storage) writer → BagReader."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import get_typestore, Stores
    ts = get_typestore(Stores.ROS2_JAZZY)
    Wrench = ts.types['geometry_msgs/msg/WrenchStamped']
    Header, Time = ts.types['std_msgs/msg/Header'], ts.types['builtin_interfaces/msg/Time']
    Vector3, W = ts.types['geometry_msgs/msg/Vector3'], ts.types['geometry_msgs/msg/Wrench']
    path = tmp_path / 'rosbags_bag'
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection('/dns/wrench', 'geometry_msgs/msg/WrenchStamped',
                                     typestore=ts)
        for i in range(50):
            msg = Wrench(header=Header(stamp=Time(sec=1, nanosec=i), frame_id='wing'),
                         wrench=W(force=Vector3(x=0.5 * i, y=0.0, z=-1.0 * i),
                                  torque=Vector3(x=0.0, y=0.0, z=0.0)))
            writer.write(conn, T0 + i, ts.serialize_cdr(msg, conn.msgtype))
    reader = mcap_io.BagReader(path)
    assert reader.topics['/dns/wrench'].type == 'geometry_msgs/msg/WrenchStamped'
    got = list(reader.messages(['dns/wrench']))
    assert [(m.msg.wrench.force.x, m.msg.wrench.force.z, m.msg.header.stamp.nanosec)
            for m in got] == [(0.5 * i, -1.0 * i, i) for i in range(50)]
    assert [m.log_time_ns for m in got] == [T0 + i for i in range(50)]
