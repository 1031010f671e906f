"""Fault catalogue (issue 5), item 11: replay and compare on bad bags and bad references.

``npam-replay`` runs as a real process into a subscriber process (loopback,
domain 92); ``npam compare --bag`` and ``npam replay-test`` are run as the
user runs them.  The good bag is synthetic: case 1003's motion at 1 kHz with
the ``wrench`` the estimator publishes for it (:func:`run_offline`), so the
comparison against the library's NPAM prediction is known.  Every bad input
must end in one clear ``npam: error:`` line and a non-zero exit, never a
traceback, and never a silent comparison of mismatched data.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import sys
from typing import Optional, Sequence

from geometry_msgs.msg import WrenchStamped
import numpy as np
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from npam_ros.ros import rosbag as mcap_io
from npam_ros.models.cases import thesis_case
from npam_ros.estimator import EstimatorConfig, run_offline
from npam_ros.io.force_history import ForceHistory, write_force_history
from npam_ros.models.npam import predict

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _estimator_support import motion  # noqa: E402
from _io_support import _fields, finish, REPO, ros_env, start, wait_for_line  # noqa: E402

pytestmark = pytest.mark.dds

DOMAIN = 92
SUPPORT = os.path.join(os.path.dirname(os.path.abspath(__file__)), '_io_support.py')
REPLAY = [sys.executable, '-m', 'npam_ros.ros.replay']
N = 1605  # 6 periods at 3.74 Hz, as the bundled bags


def make_bag(path: Path, freq: float = 3.74, topics: Sequence[str] = (
        '/plunge_state', '/pitch_state', '/wrench'), provenance: bool = True,
        chunk_size: int = 4096) -> Path:
    """A single-file bag: case 1003's motion and the estimator's wrench for it."""
    samples = [motion(i, freq=freq) for i in range(N)]
    stream = [(j, ns, p, v) for ns, h, hd, th, thd in samples
              for j, p, v in (('plunge', h, hd), ('pitch', th, thd))]
    run = run_offline(EstimatorConfig(), stream)
    forces = dict(zip(run.stamps_ns.tolist(), run.forces.tolist()))
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    with mcap_io.BagWriter(path, chunk_size=chunk_size) as bag:
        for t in topics:
            bag.add_topic(t, 'geometry_msgs/msg/WrenchStamped' if t == '/wrench'
                          else 'sensor_msgs/msg/JointState', [qos])
        if provenance:
            prov = mcap_io.BagReader(Path(REPO) / 'bags' / 'case_1003.mcap').metadata_records()
            bag.add_metadata('npam_provenance', prov['npam_provenance'])
        for ns, h, hd, th, thd in samples:
            sec_ns = divmod(ns, 10**9)
            for topic, name, pos, vel in (('/plunge_state', 'plunge', h, hd),
                                          ('/pitch_state', 'pitch', th, thd)):
                if topic in topics:
                    js = JointState(name=[name], position=[pos], velocity=[vel])
                    js.header.stamp.sec, js.header.stamp.nanosec = sec_ns
                    bag.write_message(topic, js, ns)
            if '/wrench' in topics and ns in forces:
                w = WrenchStamped()
                w.header.stamp.sec, w.header.stamp.nanosec = sec_ns
                w.header.frame_id = 'wing'
                w.wrench.force.x, _, w.wrench.force.z = forces[ns]
                bag.write_message('/wrench', w, ns + 1000)
    return path


def make_reference(path: Path, t_scale: float = 1.0, f_scale: float = 1.0,
                   theta_deg: bool = False, kinematics: bool = True, h_hat: bool = True,
                   k: Optional[float] = None, header: Optional[str] = None) -> Path:
    """Case 1003's Option 2 prediction as a reference file, optionally spoiled."""
    case = thesis_case('1003')
    r = predict(case.kinematics, case.coefficients, option=2)
    kin = case.kinematics
    meta = {'case': '1003'}
    if kinematics:
        meta.update(k=repr(k or kin.k), h0='1.0', theta_m_deg='10.0', theta0_deg='30.0',
                    phi_deg='90.0')
    theta = kin.pitch(r.t)
    hist = ForceHistory(r.t * t_scale, r.fx * f_scale, r.fz * f_scale,
                        kin.plunge(r.t) if h_hat else None,
                        np.degrees(theta) if theta_deg else theta, metadata=meta)
    write_force_history(path, hist)
    if header is not None:
        lines = path.read_text().splitlines()
        i = next(j for j, ln in enumerate(lines) if ln.startswith('t_hat'))
        lines[i] = header
        path.write_text('\n'.join(lines) + '\n')
    return path


def npam(*args: str) -> subprocess.CompletedProcess:
    """``npam ARGS`` as the user runs it (loopback, domain 92)."""
    return subprocess.run([sys.executable, '-m', 'npam_ros.cli.main', *args], env=ros_env(DOMAIN),
                          cwd=REPO, capture_output=True, text=True, timeout=120)


def assert_one_line_error(p: subprocess.CompletedProcess, fragment: str, rc: int = 2) -> None:
    """Exit ``rc``, stderr exactly one line ``npam: error: …fragment…``, no traceback."""
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert p.returncode == rc, (p.returncode, p.stdout, p.stderr)
    assert len(lines) == 1 and lines[0].startswith('npam: error: '), p.stderr
    assert fragment in lines[0], (fragment, lines[0])
    assert 'Traceback' not in p.stdout + p.stderr


def spoil(path: Path, out: Path, how: str) -> Path:
    """A truncated copy (first 2/3) or a corrupt one (64 bytes inverted at 60 %)."""
    data = bytearray(path.read_bytes())
    if how == 'truncated':
        out.write_bytes(bytes(data[:len(data) * 2 // 3]))
    else:
        at = len(data) * 3 // 5
        for i in range(at, at + 64):
            data[i] ^= 0xFF
        out.write_bytes(bytes(data))
    return out


@pytest.fixture(scope='module')
def files(tmp_path_factory):
    """The good bag and reference, written once."""
    d = tmp_path_factory.mktemp('item11')
    return {'bag': make_bag(d / 'good.mcap'), 'ref': make_reference(d / 'ref.csv'), 'dir': d}


def test_compare_bag_good_inputs_give_the_known_errors(files):
    p = npam('compare', '--bag', str(files['bag']), '--reference', str(files['ref']), '--json')
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    # the estimator (n = 64 means, identified kinematics) against the library's prediction
    assert d['comparison']['ct']['eps_avg'] < 0.03 and d['comparison']['cz']['eps_avg'] < 0.03
    assert 'warnings' not in d and p.stderr == ''


@pytest.mark.parametrize('how', ['truncated', 'corrupt'])
def test_compare_bag_truncated_or_corrupt_is_one_line_exit_2(files, how):
    bad = spoil(files['bag'], files['dir'] / f'{how}.mcap', how)
    p = npam('compare', '--bag', str(bad), '--reference', str(files['ref']))
    assert_one_line_error(p, f'{bad}: corrupt or truncated MCAP file')
    if how == 'corrupt':  # the summary is intact: the chunk (zstd frame or CRC) is not
        assert 'ZstdError' in p.stderr or 'CRCValidationError' in p.stderr


@pytest.mark.parametrize('missing', ['/wrench', '/plunge_state'])
def test_compare_bag_missing_a_topic(files, missing):
    topics = [t for t in ('/plunge_state', '/pitch_state', '/wrench') if t != missing]
    bag = make_bag(files['dir'] / f'no{missing.replace("/", "_")}.mcap', topics=topics)
    p = npam('compare', '--bag', str(bag), '--reference', str(files['ref']))
    assert_one_line_error(p, f"topic '{missing}' not in bag")


@pytest.mark.parametrize('spoilt, fragment', [
    (dict(header='t_hat,ct,cz,h_hat,theta'),
     "lacks required column(s) fx_hat, fz_hat: allowed a header with t_hat, fx_hat, fz_hat"),
    (dict(t_scale=0.03 / 0.5), 't_hat spans 0.267236 is invalid: allowed at least one whole '
                               'period T_hat = 2 pi / k = 4.45616 (t_hat is t U_inf / c, not '
                               'seconds)'),
    (dict(f_scale=1.2 * 0.5 ** 2 * 0.03 * 0.1), 'force RMS of fx_hat, fz_hat = '),
    (dict(theta_deg=True), 'column theta max |theta| = 40 is invalid: allowed (-pi/2, pi/2) '
                           'rad (degrees given?)'),
    (dict(k=2.82), 'metadata k = 2.82 is invalid: allowed 1.41 +- 0.0141 (the compared '
                   'motion): the reference is for another motion or period'),
    (dict(kinematics=False, t_scale=2.0), 'h_hat RMS deviation from h0 sin(k t_hat) = '),
    (dict(kinematics=False, t_scale=2.0), 'is invalid: allowed <= 0.1 (h0 = 1, T_hat = 2 pi / '
                                          'k = 4.45616): another period or phase'),
])
def test_compare_refuses_a_reference_with_wrong_columns_units_or_period(files, spoilt,
                                                                        fragment):
    ref = make_reference(files['dir'] / 'spoilt.csv', **spoilt)
    p = npam('compare', '--bag', str(files['bag']), '--reference', str(ref))
    assert_one_line_error(p, fragment)
    # the same reference against the library's own NPAM run is refused just as well
    if 'header' not in spoilt:
        q = npam('compare', '--reference', str(ref), '--case', '1003')
        assert q.returncode == 2 and 'npam: error:' in q.stderr, q.stderr


def test_compare_refuses_a_bag_of_another_motion(files):
    bag = make_bag(files['dir'] / 'fast.mcap', freq=7.48, provenance=False)
    p = npam('compare', '--bag', str(bag), '--reference', str(files['ref']))
    assert_one_line_error(p, 'plunge period = 2.22816 (t U_inf / c) is invalid: allowed the '
                             "compared kinematics' T_hat = 2 pi / k = 4.45616 +- 2 %")


def test_compare_flags_a_reference_whose_period_cannot_be_checked(files):
    ref = make_reference(files['dir'] / 'bare.csv', kinematics=False, h_hat=False)
    p = npam('compare', '--bag', str(files['bag']), '--reference', str(ref), '--json')
    assert p.returncode == 0, p.stderr
    warning = (f'reference {ref} has neither kinematics metadata nor h_hat: its period cannot '
               'be checked against T_hat = 4.45616')
    assert p.stderr.strip() == f'npam: warning: {warning}'
    assert json.loads(p.stdout)['warnings'] == [warning]


def test_replay_test_refuses_a_bag_without_pitch_before_starting_anything(files):
    bag = make_bag(files['dir'] / 'nopitch.mcap', topics=['/plunge_state', '/wrench'])
    p = npam('replay-test', str(bag), '--out', str(files['dir'] / 'run'))
    assert_one_line_error(p, "topic '/pitch_state' not in bag")
    assert not (files['dir'] / 'run').exists()
    bad = spoil(files['bag'], files['dir'] / 'rt_corrupt.mcap', 'corrupt')
    p = npam('replay-test', str(bad), '--out', str(files['dir'] / 'run'))
    assert_one_line_error(p, 'corrupt or truncated MCAP file')


def test_replay_of_a_corrupt_bag_publishes_the_intact_part_then_exits_2(files, tmp_path):
    bad = spoil(files['bag'], tmp_path / 'corrupt.mcap', 'corrupt')
    want = [_fields(m.msg) for m in mcap_io.BagReader(files['bag']).messages(['/plunge_state'])]
    out = tmp_path / 'received.json'
    sub = start([sys.executable, SUPPORT, 'subscribe', '--out', str(out), '--expect',
                 str(len(want)), '--timeout', '12', '/plunge_state:sensor_msgs/msg/JointState'],
                DOMAIN, str(tmp_path / 'sub.log'))
    wait_for_line(str(tmp_path / 'sub.log'), 'ready', 20, sub)
    rep = subprocess.run(REPLAY + [str(bad), '--topics', 'plunge_state', '--rate', '10',
                                   '--wait-for-subscribers', '1'], env=ros_env(DOMAIN),
                         cwd=REPO, capture_output=True, text=True, timeout=60)
    try:
        assert sub.wait(30) == 0
    finally:
        finish(sub)
    assert rep.returncode == 2, rep.stderr
    errors = [ln for ln in rep.stderr.splitlines() if 'ERROR' in ln]
    assert len(errors) == 1 and f'{bad}: corrupt or truncated MCAP file (' in errors[0], \
        rep.stderr
    assert 'Traceback' not in rep.stderr
    got = [f for _, f in json.loads(out.read_text()).get('/plunge_state', [])]
    # what it published is exactly the bag's beginning, intact and in order
    assert 0 < len(got) < len(want) and got == want[:len(got)]


@pytest.mark.parametrize('args, fragment', [
    (['--topics', '/dns/wrench'], "topic '/dns/wrench' not in bag"),
    (['--wait-topics', '/wrench', '--topics', '/plunge_state'],
     '--wait-topics /wrench not replayed'),
])
def test_replay_bag_missing_a_topic_is_one_line_exit_2(files, args, fragment):
    rep = subprocess.run(REPLAY + [str(files['bag'])] + args, env=ros_env(DOMAIN), cwd=REPO,
                         capture_output=True, text=True, timeout=60)
    lines = [ln for ln in rep.stderr.splitlines() if ln.strip()]
    assert rep.returncode == 2 and len(lines) == 1 and fragment in lines[0], rep.stderr
