"""The whole wrench against the reference: C_m and C_P in bags, comparisons and commands."""

from dataclasses import replace
import json
import math
from pathlib import Path
import sys

import numpy as np
import pytest

from npam_ros.analysis import comparison as C
from npam_ros.analysis.statistics import NO_MODEL_MOMENT, NO_REFERENCE_MOMENT
from npam_ros.cli.common import stats_rows, table
from npam_ros.cli.main import main
from npam_ros.core.kinematics import Kinematics
from npam_ros.core.units import Scale
from npam_ros.io.bag_forces import model_from_bag, reference_from_bag
from npam_ros.io.force_history import ForceHistory, read_force_history, write_force_history
from npam_ros.models.cases import CASE_NAMES

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / 'scripts'))
import make_bags  # noqa: E402

REF = REPO / 'npam_ros' / 'data' / 'reference'
BAG_SCALE = Scale(chord=0.03, span=0.1, rho=1.2, u_inf=0.5)


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


# ---------------------------------------------------------------------------
# units and closed forms

def test_moment_unit_is_force_unit_times_chord_and_converts_both_ways():
    s = Scale(chord=0.2, span=0.5, rho=1000.0, u_inf=0.3)
    assert s.moment_unit == pytest.approx(1000.0 * 0.09 * 0.04 * 0.5, rel=1e-15)
    assert s.moment_unit == pytest.approx(s.force_unit * 0.2, rel=1e-15)
    assert s.m_hat(s.moment_nm(0.37)) == pytest.approx(0.37, rel=1e-15)
    assert BAG_SCALE.moment_unit == pytest.approx(2.7e-5, rel=1e-12)


def _heave(n=C.PHASE_POINTS):
    """Pure heave (θ ≡ 0), k = 0.8, h0 = 0.5: ḣ = h0 k cos(k t̂), on the compared phase points."""
    kin = Kinematics(h0=0.5, k=0.8, theta_m=0.0, theta0=0.0, phi=0.0)
    t = kin.period_samples(n)
    return kin, t, kin.h0 * kin.k * np.cos(kin.k * t)


def test_power_of_a_plate_in_pure_heave_with_a_damping_force_is_the_closed_form():
    """F̂z = −A ḣ, F̂x = −T, M̂ = 0: C_P = 2 A ḣ², C̄_P = A (h0 k)², η = 2T / (A (h0 k)²)."""
    kin, t, hdot = _heave()
    a_model, a_ref, thrust = 0.9, 0.6, 0.05
    zero = np.zeros_like(t)
    model = ForceHistory(t, -thrust + zero, -a_model * hdot, kinematics=kin, m_hat=zero)
    ref = ForceHistory(t, -thrust + zero, -a_ref * hdot, kinematics=kin, m_hat=zero)
    comp = C.compare_periods(model, ref, kin)
    v2 = (kin.h0 * kin.k) ** 2
    assert comp.power.cp_model == pytest.approx(a_model * v2, rel=1e-12)
    assert comp.power.cp_ref == pytest.approx(a_ref * v2, rel=1e-12)
    np.testing.assert_allclose(comp.cp_ref, 2 * a_ref * kin.plunge_rate(comp.t_hat) ** 2,
                               rtol=0, atol=1e-12)
    assert comp.power.eta_model == pytest.approx(2 * thrust / (a_model * v2), rel=1e-12)
    assert comp.power.eta_ref == pytest.approx(2 * thrust / (a_ref * v2), rel=1e-12)
    # ε = 2 |ΔA| ḣ²: its mean is |ΔA| (h0 k)², its maximum 2 |ΔA| (h0 k)²
    assert comp.cp.eps_avg == pytest.approx(abs(a_model - a_ref) * v2, rel=1e-9)
    assert comp.cp.eps_max == pytest.approx(2 * abs(a_model - a_ref) * v2, rel=1e-9)
    assert comp.cm.eps_avg == 0.0


def test_power_uses_the_references_rate_columns_over_the_kinematics():
    kin, t, hdot = _heave()
    zero = np.zeros_like(t)
    ref = ForceHistory(t, zero, -hdot, kinematics=kin, m_hat=zero)
    doubled = replace(ref, h_dot=2.0 * hdot, theta_dot=zero)   # columns: twice the rate
    v2 = (kin.h0 * kin.k) ** 2
    assert C.compare_periods(ref, ref, kin).power.cp_ref == pytest.approx(v2, rel=1e-12)
    assert C.compare_periods(ref, doubled, kin).power.cp_ref == pytest.approx(2 * v2, rel=1e-9)


def test_dns_power_of_every_case_is_minus_twice_force_times_velocity_plus_moment_times_rate():
    """Independent of the comparison code: the raw samples of the last five periods."""
    for name in CASE_NAMES:
        ref = read_force_history(REF / f'{name}.csv')
        kin = ref.kinematics
        comp = C.compare_periods(ref, ref, kin)
        assert comp.cm.eps_max == 0.0 and comp.cp.eps_max == 0.0
        t = ref.t_hat
        last = t >= t[-1] - 5 * kin.period + 1e-9
        hdot = kin.h0 * kin.k * np.cos(kin.k * t[last])
        thdot = kin.theta0 * kin.k * np.cos(kin.k * t[last] + kin.phi)
        cp = -2.0 * (ref.fz_hat[last] * hdot + ref.m_hat[last] * thdot)
        assert comp.power.cp_ref == pytest.approx(float(np.mean(cp)), rel=2e-3, abs=2e-3), name


# ---------------------------------------------------------------------------
# the comparison

def test_dns_against_itself_gives_zero_cm_and_cp_folded_and_in_time():
    ref = read_force_history(REF / '1003.csv')
    comp = C.compare_periods(ref, ref, ref.kinematics)
    for st in (comp.cm, comp.cp) + tuple(s.cm for s in comp.strokes):
        assert (st.eps_avg, st.eps_max, st.sigma) == (0.0, 0.0, 0.0)
    man = read_force_history(REF / 'maneuvers' / 'k-down.csv')
    comp = C.compare_in_time(man, man, C.reference_motion(man))
    assert comp.cm.eps_max == 0.0 and comp.cp.eps_max == 0.0
    assert comp.power.cp_model == comp.power.cp_ref > 0.0


@pytest.mark.parametrize('delta', [0.0125, -0.04])
def test_a_constant_moment_offset_gives_eps_avg_of_exactly_twice_it(delta):
    ref = read_force_history(REF / '1003.csv')
    kin = ref.kinematics
    model = replace(ref, m_hat=ref.m_hat + delta)
    comp = C.compare_periods(model, ref, kin)
    assert comp.cm.eps_avg == pytest.approx(2 * abs(delta), abs=1e-12)
    assert comp.cm.eps_max == pytest.approx(2 * abs(delta), abs=1e-12)
    assert comp.cm.sigma == pytest.approx(0.0, abs=1e-12)
    assert all(s.cm.eps_avg == pytest.approx(2 * abs(delta), abs=1e-12) for s in comp.strokes)
    assert comp.ct.eps_max == 0.0              # the force is untouched
    # C_P moves by −2 δ θ̇: ε_avg = 2 |δ| mean |θ̇| = 2 |δ| θ0 k (2/π); its mean by 0
    assert comp.cp.eps_avg == pytest.approx(2 * abs(delta) * kin.theta0 * kin.k * 2 / math.pi,
                                            rel=1e-5)
    assert comp.power.cp_model == pytest.approx(comp.power.cp_ref, abs=1e-12)
    man = read_force_history(REF / 'maneuvers' / 'h0-down.csv')
    t_comp = C.compare_in_time(replace(man, m_hat=man.m_hat + delta), man,
                               C.reference_motion(man))
    assert t_comp.cm.eps_avg == pytest.approx(2 * abs(delta), abs=1e-12)
    assert all(s.cm.eps_max == pytest.approx(2 * abs(delta), abs=1e-12)
               for s in t_comp.strokes)


def test_no_moment_on_either_side_is_none_and_says_so_never_zero():
    ref = read_force_history(REF / '1003.csv')
    kin = ref.kinematics
    forces_only = replace(ref, m_hat=None)
    for model, reference, note in ((forces_only, ref, NO_MODEL_MOMENT),
                                   (ref, forces_only, NO_REFERENCE_MOMENT)):
        comp = C.compare_periods(model, reference, kin)
        assert comp.cm is None and comp.cp is None and comp.power is None
        assert comp.cm_model is None and all(s.cm is None for s in comp.strokes)
        d = comp.as_dict()
        assert d['cm'] is None and d['cp'] is None and d['power'] is None
        assert d['cm_note'] == note and d['strokes'][0]['cm'] is None
        lines = table(stats_rows(comp)).splitlines()
        cm_row = next(x for x in lines if x.startswith('Cm '))
        cp_row = next(x for x in lines if x.startswith('C_P '))
        assert cm_row.split(None, 1)[1] == note and cp_row.split(None, 1)[1] == note
        assert not any(x.startswith(('mean C_P', 'eta ')) for x in lines)
    man = read_force_history(REF / 'maneuvers' / 'k-up.csv')
    comp = C.compare_in_time(replace(man, m_hat=None), man, C.reference_motion(man))
    assert comp.cm is None and comp.as_dict()['cm_note'] == NO_MODEL_MOMENT


# ---------------------------------------------------------------------------
# bags

def _dns_wrench_by_rosbags(path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import get_typestore, Stores
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == '/dns/wrench']
        stamps, torques = [], []
        for c, t, raw in reader.messages(connections=conns):
            m = reader.deserialize(raw, c.msgtype)
            stamps.append(t)
            torques.append((m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z))
    return np.array(stamps, dtype=np.int64), np.array(torques)


@pytest.mark.parametrize('bag,csv', [('case_1003.mcap', '1003.csv'),
                                     ('case_1003-k0.8.mcap', 'offgrid/1003-k0.8.csv'),
                                     ('maneuver_k-down.mcap', 'maneuvers/k-down.csv')])
def test_bundled_bag_torque_read_by_rosbags_is_minus_the_dns_moment_in_newton_metres(bag, csv):
    stamps, w = _dns_wrench_by_rosbags(REPO / 'bags' / bag)
    ref = read_force_history(REF / csv)
    t_hat = (stamps - make_bags.EPOCH_NS) * 1e-9 * BAG_SCALE.u_inf / BAG_SCALE.chord
    unit = 1.2 * 0.5 ** 2 * 0.03 ** 2 * 0.1           # ρ U∞² c² b [N m]
    expected = -unit * np.interp(t_hat, ref.t_hat, ref.m_hat)
    np.testing.assert_allclose(w[:, 1], expected, rtol=1e-9, atol=1e-15 * unit)
    assert np.all(w[:, 0] == 0.0) and np.all(w[:, 2] == 0.0)
    assert np.max(np.abs(w[:, 1])) > 0.1 * unit       # a real moment, not a zero
    # no interpolation: the bag stamps within 1e-4 c/U∞ of a reference sample (|dM̂/dt̂| ≲ 3)
    near = np.abs(t_hat[:, None] - ref.t_hat[None, :]) < 1e-4
    i, j = np.nonzero(near)
    assert i.size >= 10
    np.testing.assert_allclose(w[i, 1], -unit * ref.m_hat[j], rtol=0, atol=5e-4 * unit)


def test_reference_and_model_from_bag_return_m_hat_from_the_torque():
    bag = REPO / 'bags' / 'case_1003.mcap'
    ref = read_force_history(REF / '1003.csv')
    got = reference_from_bag(bag)
    np.testing.assert_allclose(got.m_hat, np.interp(got.t_hat, ref.t_hat, ref.m_hat),
                               rtol=1e-9, atol=1e-12)
    as_model = model_from_bag(bag, ref.kinematics, topic='/dns/wrench')
    np.testing.assert_array_equal(as_model.m_hat, got.m_hat)
    comp = C.compare_periods(got, ref, ref.kinematics)
    assert comp.cm.eps_avg < 1e-3 and comp.cm.eps_avg > 0.0   # resampling, nothing more


def test_bag_round_trip_of_a_known_moment_and_a_zero_torque(tmp_path):
    kin = Kinematics.from_degrees(1.0, 1.41, 10.0, 30.0, 90.0)
    t_hat = np.arange(0.0, 3 * kin.period, 0.05)
    stamps = make_bags.EPOCH_NS + np.round(t_hat * BAG_SCALE.time_unit * 1e9).astype(np.int64)
    states = (BAG_SCALE.chord * kin.plunge(t_hat), BAG_SCALE.u_inf * kin.plunge_rate(t_hat),
              kin.pitch(t_hat), kin.pitch_rate(t_hat) / BAG_SCALE.time_unit)
    m_hat = 0.3 * np.sin(kin.k * t_hat + 0.4) - 0.05
    fx = 0.2 * np.cos(kin.k * t_hat)
    hist = ForceHistory(t_hat, fx, 0.5 + fx, m_hat=m_hat)
    covered = np.ones(t_hat.size, dtype=bool)
    make_bags._write_bag(tmp_path / 'm.mcap', stamps, states,
                         make_bags.reference_wrench(hist, t_hat, covered),
                         {'generator': 'test', 'time_origin_ns': str(make_bags.EPOCH_NS)})
    back = reference_from_bag(tmp_path / 'm.mcap', BAG_SCALE)
    np.testing.assert_allclose(back.t_hat, t_hat, rtol=0, atol=1e-9)
    np.testing.assert_allclose(back.m_hat, m_hat, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(back.fx_hat, fx, rtol=1e-12, atol=1e-15)
    _, w = _dns_wrench_by_rosbags(tmp_path / 'm.mcap')
    np.testing.assert_allclose(w[:, 1], -m_hat * BAG_SCALE.moment_unit, rtol=1e-12)
    # a reference without m_hat: torque zero, read back as a zero moment (data, not absent)
    make_bags._write_bag(tmp_path / 'z.mcap', stamps, states,
                         make_bags.reference_wrench(replace(hist, m_hat=None), t_hat, covered),
                         {'generator': 'test', 'time_origin_ns': str(make_bags.EPOCH_NS)})
    zero = reference_from_bag(tmp_path / 'z.mcap', BAG_SCALE)
    assert zero.m_hat is not None and np.all(zero.m_hat == 0.0)
    assert np.all(_dns_wrench_by_rosbags(tmp_path / 'z.mcap')[1] == 0.0)


# ---------------------------------------------------------------------------
# commands

def test_compare_prints_and_dumps_cm_and_cp_and_enforces_max_eps_cm(capsys, tmp_path):
    ref = read_force_history(REF / '1003.csv')
    shifted = tmp_path / 'shifted.csv'
    write_force_history(shifted, replace(ref, m_hat=ref.m_hat + 0.03))
    csv = str(REF / '1003.csv')
    code, out, _ = run(capsys, 'compare', '--reference', csv, '--model', str(shifted),
                       '--json')
    d = json.loads(out)['comparison']
    assert code == 0
    assert d['cm']['eps_avg'] == pytest.approx(0.06, abs=1e-9)
    assert d['ct']['eps_avg'] == 0.0 and d['cp']['eps_avg'] > 0.0
    assert set(d['power']) == {'ct_model', 'ct_ref', 'cp_model', 'cp_ref', 'eta_model',
                               'eta_ref'}
    assert d['strokes'][1]['cm']['eps_avg'] == pytest.approx(0.06, abs=1e-9)
    code, out, err = run(capsys, 'compare', '--reference', csv, '--model', str(shifted),
                         '--max-eps-cm', '0.05')
    assert code == 1 and 'Cm eps_avg 0.0600 > 0.05' in err
    rows = {line.split()[0]: line for line in out.splitlines() if line.strip()}
    assert rows['Cm'].split()[1:] == ['0.0600', '0.0600', '0.0000']
    assert 'C_P' in rows and 'eta' in rows
    assert rows['mean'].split()[2:5] == ['model', rows['mean'].split()[3], 'reference']
    assert float(rows['mean'].split()[3].rstrip(',')) == pytest.approx(
        float(rows['mean'].split()[5]), abs=1e-4)      # a moment offset leaves C̄_P alone
    code, _, _ = run(capsys, 'compare', '--reference', csv, '--model', str(shifted),
                     '--max-eps-cm', '0.07', '--max-eps-ct', '1e-9')
    assert code == 0
    # a model without a moment: n/a, and a C_m threshold cannot pass
    forces = tmp_path / 'forces.csv'
    write_force_history(forces, replace(ref, m_hat=None))
    code, out, err = run(capsys, 'compare', '--reference', csv, '--model', str(forces),
                         '--max-eps-cm', '10')
    assert code == 1 and NO_MODEL_MOMENT in out and 'cannot be checked' in err


def test_compare_with_a_bag_reference_runs_npam_with_its_centre_of_pressure(capsys, tmp_path):
    png = tmp_path / 'c.png'
    code, out, _ = run(capsys, 'compare', '--reference', str(REPO / 'bags' / 'case_1003.mcap'),
                       '--json', '--plot', str(png))
    d = json.loads(out)
    assert code == 0 and 'not the thesis' in d['moment_model']
    assert 0.05 < d['comparison']['cm']['eps_avg'] < 1.0
    assert png.stat().st_size > 20000


@pytest.mark.parametrize('model', ['npam', 'extended'])
def test_predict_reference_gives_each_models_moment_and_compare_of_its_csv_agrees(
        capsys, tmp_path, model):
    csv = str(REF / '1003.csv')
    out_csv = tmp_path / 'p.csv'
    code, out, _ = run(capsys, 'predict', '--case', '1003', '--model', model, '--reference',
                       csv, '--json', '--csv', str(out_csv))
    d = json.loads(out)
    assert code == 0
    comp = d['comparison']
    assert comp['cm'] is not None and comp['cp'] is not None
    assert ('not the thesis' in d['moment_model']) == (model == 'npam')
    assert comp['power']['cp_ref'] == pytest.approx(2.8037, abs=1e-3)
    written = read_force_history(out_csv)
    assert written.m_hat is not None and np.ptp(written.m_hat) > 0.05
    code, out, _ = run(capsys, 'compare', '--reference', csv, '--model', str(out_csv),
                       '--json')
    again = json.loads(out)['comparison']
    assert again['cm']['eps_avg'] == pytest.approx(comp['cm']['eps_avg'], rel=1e-5)
    assert again['power']['cp_model'] == pytest.approx(comp['power']['cp_model'], rel=1e-5)


def test_predict_table_prints_cm_and_power_rows(capsys):
    code, out, _ = run(capsys, 'predict', '--case', '2000', '--reference',
                       str(REF / '2000.csv'))
    assert code == 0
    labels = [line.split('  ')[0].strip() for line in out.splitlines()]
    assert {'Ct', 'Cz', 'Cm', 'C_P', 'mean C_P', 'eta'} <= set(labels)
    assert 'n/a (needs mean Ct > 0 and C_P > 0)' in out   # case 2000: NPAM makes drag


# ---------------------------------------------------------------------------
# plots and the maneuvers report

def test_ct_cz_plot_has_a_cm_panel_only_when_model_and_reference_have_one(monkeypatch, tmp_path):
    from npam_ros.analysis import plotting
    rows = []
    real = plotting.plt.subplots

    def spy(n, *a, **kw):
        rows.append(n)
        return real(n, *a, **kw)
    monkeypatch.setattr(plotting.plt, 'subplots', spy)
    kin = Kinematics.from_degrees()
    t = kin.period_samples(100)
    y = np.sin(kin.k * t)
    plotting.plot_ct_cz(t, kin.period, {'model': (t, y, y, y), 'DNS': (t, y, y, y)},
                        path=tmp_path / 'a.png', reference_label='DNS')
    plotting.plot_ct_cz(t, kin.period, {'model': (t, y, y, None), 'DNS': (t, y, y, y)},
                        path=tmp_path / 'b.png', reference_label='DNS')
    plotting.plot_ct_cz(t, kin.period, {'model': (t, y, y), 'DNS': (t, y, y)},
                        path=tmp_path / 'c.png', reference_label='DNS')
    assert rows == [3, 2, 2]


def test_maneuver_report_has_cm_columns_from_the_onboard_torque_or_na(monkeypatch, tmp_path):
    from npam_ros.analysis import maneuvers
    real = maneuvers.run_offline
    ref_path = REF / 'maneuvers' / 'k-up.csv'
    ref = read_force_history(ref_path)
    unit = maneuvers.EstimatorConfig().scale.moment_unit

    class WithTorque:
        """A run that also publishes the DNS moment as torque (as the estimator will)."""

        def __init__(self, run):
            self.__dict__.update(run.__dict__)
            t_hat = run.stamps_ns * 1e-9 / maneuvers.EstimatorConfig().scale.time_unit
            m = np.interp(t_hat, ref.t_hat, ref.m_hat) + 0.01
            self.torques = np.column_stack([0 * m, -m * unit, 0 * m])

    class WithoutTorque:
        """A run of an estimator that publishes no moment (the torque before the moment)."""

        def __init__(self, run):
            self.__dict__.update({k: v for k, v in run.__dict__.items() if k != 'torques'})

    calls = []

    def fake(config, samples):
        calls.append(config.model)
        run = real(config, samples)
        return WithTorque(run) if config.model == 'extended' else WithoutTorque(run)
    monkeypatch.setattr(maneuvers, 'run_offline', fake)
    (tmp_path / 'refs').mkdir()
    (tmp_path / 'refs' / 'k-up.csv').write_text(ref_path.read_text())
    models = (('NPAM (table)', {'model': 'npam', 'coefficient_source': 'table'}),
              ('extended, harmonic accelerations', {'model': 'extended'}))
    res = maneuvers.write_report(tmp_path / 'refs', tmp_path / 'm.md', tmp_path / 'img',
                                 models=models)
    assert res['k-up']['NPAM (table)']['cm'] is None
    # the onboard moment is the DNS's + 0.01 (interpolated): ε_avg C_m ≈ 0.02
    assert res['k-up']['extended, harmonic accelerations']['cm'].eps_avg == pytest.approx(
        0.02, abs=2e-3)
    text = (tmp_path / 'm.md').read_text()
    assert '| ε_avg C_m |' in text
    line = next(x for x in text.splitlines() if x.startswith('| NPAM (table) |'))
    assert line.split('|')[8].strip() == 'n/a'
    line = next(x for x in text.splitlines() if x.startswith('| extended, harmonic'))
    assert float(line.split('|')[8]) == pytest.approx(0.02, abs=2e-3)


def test_replay_test_prints_cm_and_fails_past_max_eps_cm(capsys, monkeypatch, tmp_path):
    """``npam replay-test`` on a stand-in run whose recorded wrench is the bag's ``/dns/wrench``.

    The pipeline (real nodes on DDS) is replaced by a run that "recorded" the
    bundled bag itself on the topic ``/dns/wrench``; the reference is the DNS
    with its moment shifted by 0.05, so ε_avg C_m = 0.10 (to the bag's
    resampling).
    """
    from npam_ros.cli import replay as cli_replay
    from npam_ros.ros.pipeline import EstimatorRun, PipelineRun
    from npam_ros.estimator.parameters import EstimatorConfig
    bag = REPO / 'bags' / 'case_1003.mcap'

    def fake_pipeline(bag_path, out_dir, *a, **kw):
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        est = EstimatorRun('npam', '/dns', tmp_path / 'log', wrench_count=1603)
        return PipelineRun(Path(bag_path), bag, {}, wrench_count=1603, state_count=1603,
                           config=EstimatorConfig(), estimators=[est])
    monkeypatch.setattr(cli_replay, 'run_pipeline', fake_pipeline)
    ref = read_force_history(REF / '1003.csv')
    shifted = tmp_path / 'shifted.csv'
    write_force_history(shifted, replace(ref, m_hat=ref.m_hat - 0.05))
    base = ['replay-test', str(bag), '--reference', str(shifted), '--out', str(tmp_path / 'o')]
    code, out, err = run(capsys, *base, '--json')
    assert code == 0, err
    comp = json.loads(out)['comparison']
    assert code == 0 and comp['cm']['eps_avg'] == pytest.approx(0.10, abs=1e-3)
    assert comp['cp'] is not None and comp['power']['cp_ref'] == pytest.approx(2.8037, abs=1e-3)
    code, out, err = run(capsys, *base, '--max-eps-cm', '0.09')
    assert code == 1 and 'Cm eps_avg 0.10' in err and '> 0.09' in err
    cm_row = next(x for x in out.splitlines() if x.startswith('Cm '))
    assert float(cm_row.split()[1]) == pytest.approx(0.10, abs=1e-3)
    code, out, err = run(capsys, *base, '--max-eps-cm', '0.11')
    assert code == 0 and 'PASS' in out
