"""The main job and the user replay test: real processes over loopback DDS."""

import json
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from npam_ros.models.cases import thesis_case
from npam_ros.estimator import EstimatorConfig, run_offline
from npam_ros.io.force_history import ForceHistory, write_force_history
from npam_ros.models.npam import option2
from npam_ros.ros.rosbag import BagReader

from _process_support import load_script, ros_env, worker_domain

pytestmark = pytest.mark.dds

REPO = Path(__file__).resolve().parent.parent
FIGURES = load_script('readme_figures')
"""scripts/readme_figures.py, whose demo figures the README quotes."""
CASE_0002 = ('--param', "case:='0002'", '--param', 'nominal_theta_m:=0.0', '--param',
             'nominal_phi:=1.2217304763960306')  # estimator configured for case 0002


def npam(*args, domain):
    return subprocess.run([sys.executable, '-m', 'npam_ros.cli', *args], env=ros_env(domain),
                          cwd=REPO, capture_output=True, text=True, timeout=240)


def _stamp(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


@pytest.mark.slow
def test_demo_pipeline_equals_offline_library_and_compares_with_dns(tmp_path):
    """The main job: every message of the bag recorded, the three models, one ε method.

    The configured estimator (NPAM) equals the library's offline estimate
    sample by sample; the extended and vortex models ran beside it on the
    same bag; the figures are those of ``npam compare --bag`` on the
    recording (both one period, :mod:`npam_ros.analysis.comparison`).
    """
    p = npam('demo', '--out', str(tmp_path), '--json', domain=61)
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert d['state_samples'] == 1605 and d['wrench_messages'] == 1605 and d['dropped'] == 0
    assert d['model'] == 'npam'
    # the recording holds every message of every topic of the bag (/dns/wrench included)
    assert d['bag_messages'] == {'/plunge_state': 1605, '/pitch_state': 1605,
                                 '/dns/wrench': 1603}
    assert all(d['recorded_messages'][t] == n for t, n in d['bag_messages'].items())
    assert not any('incomplete' in n for n in d['notes'])
    assert (tmp_path / 'ct_cz.png').read_bytes()[:4] == b'\x89PNG'
    # every recorded wrench equals the library's offline estimate of the same samples
    bag = BagReader(REPO / 'bags' / 'case_1003.mcap')
    samples = [(m.topic.strip('/').split('_')[0], _stamp(m.msg), m.msg.position[0],
                m.msg.velocity[0]) for m in bag.messages(['/plunge_state', '/pitch_state'])]
    offline = run_offline(EstimatorConfig(), samples)
    rec = {_stamp(m.msg): m.msg.wrench
           for m in BagReader(tmp_path / 'recorded.mcap').messages(['/wrench'])}
    assert len(rec) == len(offline.stamps_ns) == 1605
    got = np.array([[rec[s].force.x, rec[s].force.y, rec[s].force.z]
                    for s in offline.stamps_ns])
    np.testing.assert_allclose(got, offline.forces, rtol=1e-9, atol=1e-15)
    tq = np.array([[rec[s].torque.x, rec[s].torque.y, rec[s].torque.z]
                   for s in offline.stamps_ns])
    np.testing.assert_allclose(tq, offline.torques, rtol=1e-9, atol=1e-18)
    assert np.abs(tq[:, 1]).max() > 0.0            # the moment is published
    assert d['reference'].endswith('(/dns/wrench)')
    cmp = d['comparison']
    assert cmp['method'] == ('one period at 2000 phase points; model: last 5 periods '
                             'phase-averaged, reference: last 5 periods phase-averaged')
    # the same method and figures as `npam compare` of the recording
    q = npam('compare', '--bag', str(tmp_path / 'recorded.mcap'), '--reference',
             str(REPO / 'bags' / 'case_1003.mcap'), '--json', domain=61)
    assert q.returncode == 0, q.stderr
    assert json.loads(q.stdout)['comparison'] == cmp
    # the extended and vortex models ran beside NPAM, all drawn in one figure
    others = d['other_models']
    assert sorted(others) == ['extended', 'vortex']
    assert all(o['wrench_messages'] == 1605 for o in others.values())
    assert d['recorded_messages']['/vortex/wrench'] == 1605
    eps = {m: o['comparison']['ct']['eps_avg'] for m, o in others.items()}
    assert eps['vortex'] < eps['extended'] < cmp['ct']['eps_avg']
    assert (tmp_path / 'models.png').read_bytes()[:4] == b'\x89PNG'
    assert d['models_plot'] == str(tmp_path / 'models.png')
    # the README quotes this run's figures (scripts/readme_figures.py): the same figures
    # (the vortex model's within the tolerance of another CPU's realisation)
    kept = json.loads(FIGURES.FIGURES.read_text())
    got = FIGURES.demo_figures(d)        # ComputedLate (a late update) fails the test
    assert FIGURES.differing(got, kept) == [] and len(got) == 4, (got, kept)


def test_replay_test_fails_past_threshold_against_a_wrong_reference(tmp_path):
    case = thesis_case('0002')
    r = option2(case.kinematics, case.coefficients)
    ref = tmp_path / 'shifted.csv'
    write_force_history(ref, ForceHistory(r.t, r.fx - 0.25, r.fz, kinematics=case.kinematics,
                                          metadata={'case': '0002'}))
    p = npam('replay-test', str(REPO / 'bags' / 'case_0002.mcap'), '--reference', str(ref),
             '--max-eps-ct', '0.3', '--out', str(tmp_path / 'run'), '--json', *CASE_0002,
             domain=62)
    assert p.returncode == 1, p.stdout + p.stderr
    d = json.loads(p.stdout)
    assert d['dropped'] == 0
    assert abs(d['comparison']['ct']['eps_avg'] - 0.5) < 0.05  # the 2 * 0.25 shift in Ct
    assert 'Ct eps_avg' in p.stderr and 'FAIL' in p.stderr


def test_replay_test_passes_and_compare_reads_the_recording(tmp_path):
    # reference: the library's own Option 2 prediction of case 0002 (the onboard estimate
    # must reproduce it), not the bundled DNS
    case = thesis_case('0002')
    r = option2(case.kinematics, case.coefficients)
    ref = tmp_path / 'offline.csv'
    write_force_history(ref, ForceHistory(r.t, r.fx, r.fz, kinematics=case.kinematics,
                                          metadata={'case': '0002'}))
    p = npam('replay-test', str(REPO / 'bags' / 'case_0002.mcap'), '--reference', str(ref),
             '--max-eps-ct', '0.05', '--max-eps-cz', '0.05', '--out', str(tmp_path),
             '--json', *CASE_0002, domain=63)
    assert p.returncode == 0, p.stdout + p.stderr
    assert 'npam: PASS' in p.stderr
    replayed = json.loads(p.stdout)
    assert replayed['dropped'] == 0 and replayed['comparison']['ct']['eps_avg'] < 0.05
    # offline compare of the recorded bag with the library: the same numbers
    q = npam('compare', '--bag', str(tmp_path / 'recorded.mcap'), '--reference', str(ref),
             '--json', domain=64)
    assert q.returncode == 0, q.stderr
    d = json.loads(q.stdout)
    for coef in ('ct', 'cz'):
        for stat in ('eps_avg', 'eps_max', 'sigma'):
            assert d['comparison'][coef][stat] == pytest.approx(
                replayed['comparison'][coef][stat], rel=1e-9), (coef, stat)


def _replay_equals_offline(tmp_path, model, domain, **values):
    """Replay case 1003 through DDS with ``model`` (and parameter ``values``); assert every
    wrench is the core's offline one.

    Returns the offline run, the bag's state samples and the last value of
    each diagnostics key.
    """
    params = [a for k, v in dict(model=model, **values).items()
              for a in ('--param', f'{k}:={v}')]
    p = npam('replay-test', str(REPO / 'bags' / 'case_1003.mcap'), *params,
             '--out', str(tmp_path), '--json', domain=domain)
    assert p.returncode == 0, p.stdout + p.stderr
    d = json.loads(p.stdout)
    assert d['dropped'] == 0 and d['wrench_messages'] == 1605
    bag = BagReader(REPO / 'bags' / 'case_1003.mcap')
    samples = [(m.topic.strip('/').split('_')[0], _stamp(m.msg), m.msg.position[0],
                m.msg.velocity[0]) for m in bag.messages(['/plunge_state', '/pitch_state'])]
    offline = run_offline(EstimatorConfig(model=model, **values), samples)
    rec = {_stamp(m.msg): m.msg.wrench
           for m in BagReader(tmp_path / 'recorded.mcap').messages(['/wrench'])}
    got = np.array([[rec[s].force.x, rec[s].force.y, rec[s].force.z]
                    for s in offline.stamps_ns])
    np.testing.assert_allclose(got, offline.forces, rtol=1e-9, atol=1e-15)
    tq = np.array([[rec[s].torque.x, rec[s].torque.y, rec[s].torque.z]
                   for s in offline.stamps_ns])
    np.testing.assert_allclose(tq, offline.torques, rtol=1e-9, atol=1e-18)
    assert np.abs(tq[:, 1]).max() > 0.0            # the moment is published
    diag = [m.msg for m in BagReader(tmp_path / 'recorded.mcap').messages(['/diagnostics'])]
    values = {kv.key: kv.value for m in diag for s in m.status for kv in s.values}
    return offline, samples, values


def test_replay_test_with_the_extended_model_equals_its_offline_run(tmp_path):
    """``model:=extended`` through real DDS: every wrench is the core's offline value."""
    offline, samples, values = _replay_equals_offline(tmp_path, 'extended', 65)
    npam_run = run_offline(EstimatorConfig(), samples)
    assert np.max(np.abs(offline.forces - npam_run.forces)) > 1e-4  # a different model
    assert values.get('model') == 'extended'


def test_replay_test_with_the_vortex_table_equals_its_offline_run(tmp_path):
    """``model:=vortex vortex_path:=table`` through real DDS: table ready at start-up, every
    wrench as offline.

    The node waits for the nominal motion's table before it subscribes; the
    bag's identified kinematics quantise to the same table, so every wrench
    equals the core's inline run.
    """
    offline, samples, values = _replay_equals_offline(tmp_path, 'vortex', 67, vortex_path='table')
    extended = run_offline(EstimatorConfig(model='extended'), samples)
    assert np.max(np.abs(offline.forces - extended.forces)) > 1e-4  # the table is in use
    assert values.get('model') == 'vortex'
    assert values.get('vortex_table', '').startswith('applied')


def test_settled_leaves_out_the_first_periods_and_names_the_allowed_range():
    from npam_ros.analysis.replay import settled
    period = 2.0
    t = np.arange(0.0, 6 * period + 1e-9, 0.01) + 10.0
    hist = ForceHistory(t, np.sin(t), np.cos(t))
    assert settled(hist, period, 0) is hist
    two = settled(hist, period, 2)
    assert two.t_hat[0] == pytest.approx(10.0 + 2 * period) and two.t_hat[-1] == t[-1]
    np.testing.assert_array_equal(two.fx_hat, np.sin(two.t_hat))
    for bad in (-1.0, 5.5, float('nan')):
        with pytest.raises(ValueError, match=r'--settle-periods = .* is invalid: allowed 0 to 5 '
                                             r'\(the recording spans 6 periods'):
            settled(hist, period, bad)


def test_replay_test_of_an_off_grid_bag_identifies_it_and_keeps_its_offline_score(tmp_path):
    """k = 0.8 (the grid has only 1.41): identified onboard, scored after the warm-up.

    The extended model through DDS, the first 2 periods (nominal k = 1.41
    until the first identification) left out: ε_avg 0.204 / 0.603 measured,
    against 0.197 / 0.585 for the offline model on the phase-averaged case
    (docs/extended_model.md) and 0.379 / 0.588 for NPAM with the thesis
    table onboard.
    """
    bag = REPO / 'bags' / 'case_1003-k0.8.mcap'
    p = npam('replay-test', str(bag), '--param', 'model:=extended', '--settle-periods', '2',
             '--max-eps-ct', '0.25', '--max-eps-cz', '0.70', '--out', str(tmp_path), '--json',
             domain=66)
    assert p.returncode == 0, p.stdout + p.stderr
    d = json.loads(p.stdout)
    assert d['dropped'] == 0 and d['wrench_messages'] == 2828
    assert d['comparison']['ct']['eps_avg'] < 0.25 and d['comparison']['cz']['eps_avg'] < 0.70
    assert any('first 2 period(s)' in n for n in d['notes'])
    diag = [m.msg for m in BagReader(tmp_path / 'recorded.mcap').messages(['/diagnostics'])]
    values = {kv.key: kv.value for m in diag for s in m.status for kv in s.values}
    assert float(values['k']) == pytest.approx(0.8, abs=1e-3)
    assert values['kinematics_source'] == 'identified'
    assert values['near_thesis_kinematics'] == 'false'
    # a settle period the recording cannot give is refused, naming the range
    p = npam('replay-test', str(bag), '--settle-periods', '-1', '--out', str(tmp_path / 'x'),
             domain=66)
    assert p.returncode != 0 and '--settle-periods = -1 is invalid: allowed >= 0' in p.stderr


REFUSED = [
    (['--param', 'model:=nonsense'],
     "model = 'nonsense' is invalid: allowed one of npam, extended, vortex"),
    (['--param', 'model:=extendd'], "model = 'extendd' is invalid: allowed one of npam"),
    (['--param', 'rhoo:=1.0'],
     'rhoo is invalid: not a parameter of the estimator (did you mean rho?)'),
    (['--param', 'option:=3'], 'option = 3 is invalid: allowed [1, 2]'),
    (['--param', 'u_inf:=-1'], 'u_inf = -1 m/s is invalid: allowed [1e-06, 1000] m/s'),
    ('u_inf: fast', "u_inf = 'fast' is invalid: allowed a value of type float"),
    ('rhoo: 1.0', 'rhoo is invalid: not a parameter of the estimator (did you mean rho?)'),
    ('coefficient_source: explicit\n    cl_pos: 0.0\n    cl_neg: 0.0',
     'explicit coefficients are invalid'),
    (None, 'no such file'),
    ('u_inf: [1,', 'not valid YAML'),
]


def _given_args(tmp_path, given):
    """``--param`` arguments as they are, or a params file holding ``given`` (None: missing)."""
    if isinstance(given, list):
        return given
    params = tmp_path / 'wing.yaml'
    if given is not None:
        params.write_text('/**:\n  ros__parameters:\n    ' + given + '\n')
    return ['--params-file', str(params)]


@pytest.mark.parametrize('given,reason', REFUSED, ids=[r for _, r in REFUSED])
def test_the_configuration_check_refuses_what_the_estimator_would_not_take(
        tmp_path, given, reason):
    from npam_ros.ros.pipeline import check_estimator_configuration, ros_env as pipeline_env
    args = ['-p' if a == '--param' else a for a in _given_args(tmp_path, given)]
    with pytest.raises(ValueError) as err:
        check_estimator_configuration(['-p', 'qos_reliability:=reliable'] + args,
                                      pipeline_env(worker_domain(81)))
    assert reason in str(err.value) and '\n' not in str(err.value)


@pytest.mark.slow
@pytest.mark.parametrize('command,case', [('replay-test', 0), ('replay-test', 2),
                                          ('replay-test', 5), ('demo', 1), ('demo', 6),
                                          ('demo', 9)])
def test_a_refused_configuration_exits_2_naming_it_before_anything_starts(tmp_path, command,
                                                                          case):
    """Any value the estimator would reject or ignore: one line, exit 2, no process started."""
    given, reason = REFUSED[case]
    bag = [str(REPO / 'bags' / 'case_1003.mcap')] if command == 'replay-test' else []
    p = npam(command, *bag, '--out', str(tmp_path / 'out'), *_given_args(tmp_path, given),
             domain=80)
    assert p.returncode == 2, p.stdout + p.stderr
    assert p.stdout == '' and p.stderr.startswith('npam: error: ') and reason in p.stderr
    assert p.stderr.count('\n') == 1, p.stderr
    assert not (tmp_path / 'out').exists()     # nothing started, nothing written


def test_the_configuration_check_takes_integers_for_doubles_as_ros_parses_them():
    from npam_ros.ros.pipeline import check_estimator_configuration, ros_env as pipeline_env
    cfg = check_estimator_configuration(
        ['--params-file', str(REPO / 'config' / 'estimator.yaml'), '-p', 'u_inf:=1',
         '-p', 'case:=2000', '-p', 'nominal_theta_m:=0'], pipeline_env(worker_domain(81)))
    assert (cfg.u_inf, cfg.case, cfg.nominal_theta_m) == (1.0, '2000', 0.0)
    assert isinstance(cfg.u_inf, float) and cfg.model == 'npam'


@pytest.mark.slow
def test_a_value_the_node_refuses_fails_the_run_through_its_diagnostics(tmp_path, monkeypatch):
    """Past the up-front check (disabled here), the node's heartbeat still fails the run."""
    from npam_ros.ros import pipeline
    monkeypatch.setattr(pipeline, 'check_overrides', lambda values: [])
    with pytest.raises(ValueError, match=r'^estimator parameter refused: rhoo is invalid: not a '
                       r'parameter of the estimator \(did you mean rho\?\); ignored$'):
        pipeline.run_pipeline(REPO / 'bags' / 'case_1003.mcap', tmp_path,
                              domain_id=worker_domain(82), estimator_args=['-p', 'rhoo:=1.0'])
    assert (tmp_path / 'estimator.log').exists() and not (tmp_path / 'replay.log').exists()


def test_a_process_that_dies_at_start_up_is_named_with_its_last_line_and_log(tmp_path):
    from npam_ros.ros.pipeline import _Probe
    log = tmp_path / 'estimator.log'
    with open(log, 'w') as f:
        p = subprocess.Popen([sys.executable, '-c', 'print("first"); print("the reason");'
                              'raise SystemExit(3)'], stdout=f)
        p.wait(30)
    with pytest.raises(RuntimeError) as err:
        _Probe._wait(lambda: False, 'nothing', 10, {'estimator': (p, log)})
    assert str(err.value) == (f'estimator exited with status 3 before the pipeline started: '
                              f'the reason (log: {log})')


def test_the_demo_says_which_model_ran():
    from npam_ros.cli.replay import _model_text
    assert _model_text(EstimatorConfig()) == ('npam (NPAM Option 2, E constant, constants case '
                                              '1003)')
    assert _model_text(EstimatorConfig(model='vortex')).startswith('vortex (')
