"""Fitting and scoring the pitching moment (analysis.moment_fit) and the study's report."""

from dataclasses import replace
import json
import math
import shutil

import numpy as np
import pytest

from npam_ros.analysis import extended_fit as xf
from npam_ros.analysis import moment_fit as mf
from npam_ros.analysis.statistics import ErrorStats
from npam_ros.core.conventions import fx_from_thrust
from npam_ros.io.force_history import ForceHistory, write_force_history
from npam_ros.models.cases import thesis_case
from npam_ros.models.constants import load_extended, load_vortex_moment
from npam_ros.models.moment import normal_force, npam_cop_table
from npam_ros.models.unsteady import ExtendedConstants

TRUE = {'g_am_moment': 0.6, 'xcp0': 0.31, 'xcp_sep': 0.22}
"""Moment constants of the synthetic references."""


def _synthetic(name, model, periods=3, n=250, kin=None, moment=None):
    """A reference case made by ``model`` itself: ``periods`` repeats of its period."""
    kin = kin or thesis_case(name).kinematics
    r = model.predict(kin, n)
    m = r.m if moment is None else moment(kin, r)
    t = np.concatenate([r.t + j * kin.period for j in range(periods)])
    rep = [np.tile(a, periods) for a in (r.fx, r.fz, m)]
    hist = ForceHistory(t, rep[0], rep[1], h_hat=kin.plunge(t), theta=kin.pitch(t),
                        m_hat=rep[2], kinematics=kin, metadata={'case': name})
    return xf.reference_case(name, hist, model.pivot)


def _truth():
    ext = load_extended().model
    return replace(ext, constants=replace(ext.constants, **TRUE))


def test_extended_moment_constants_are_recovered_leave_one_case_out():
    """References made by the extended model with known moment constants: the linear fit
    recovers them (1e-8), on all cases and with any case left out, and predicts the held-out
    case's C_m to round-off."""
    truth = _truth()
    cases = [_synthetic(n, truth) for n in ('0002', '1003', '2000', '1005')]
    spec = xf.spec_by_label(load_extended().label)
    fit = xf.fit_constants(cases, spec)
    preds = {c.name: mf.force_prediction(c, spec, fit) for c in cases}
    full = mf.MomentSpec('all', fit=mf.MOMENT_NAMES)
    got = mf.fit_moment_constants(cases, preds, full)
    for k, v in TRUE.items():
        assert got[k] == pytest.approx(v, abs=1e-8)
    held = mf.fit_moment_constants(cases[1:], preds, full)
    assert held['xcp_sep'] == pytest.approx(TRUE['xcp_sep'], abs=1e-8)
    w = mf.extended_wrench(preds[cases[0].name], held)
    assert mf.score_wrench(cases[0], w).cm.eps_avg < 1e-8
    # a spec that fits a subset keeps the others at theory (or at its fixed values)
    part = mf.fit_moment_constants(
        cases, preds, mf.MomentSpec('p', fit=('xcp0',), fixed={'g_am_moment': 0.6}))
    assert part['g_am_moment'] == 0.6 and part['xcp_sep'] == 0.0
    rows, off, fits = mf.extended_rows(cases, cases[:1], spec, None,
                                       specs=(full, mf.EXTENDED_MOMENTS[0]))
    assert rows[0].mean() < 1e-7 and rows[1].mean() > 0.01 and rows[0].kind == 'LOCO'
    assert fits['all']['values']['xcp0'] == pytest.approx(TRUE['xcp0'], abs=1e-8)
    assert off[0].scores[cases[0].name].cm.eps_avg < 1e-7


def test_the_moment_law_on_the_vortex_force_is_the_models_pure_function():
    """The study's fit basis on a vortex run and ``force_law_moment`` give the same moment."""
    from npam_ros.models.moment import MomentLaw
    from npam_ros.models.unsteady import force_law_moment, Motion
    from npam_ros.models.vortex import periodic_wrench, VortexParams
    case = _synthetic('1003', load_extended().model)
    prm = VortexParams(steps_per_period=40, periods=2, lesp_crit=0.2)
    run = periodic_wrench(case.kin, prm, case.pivot)
    pred = mf.vortex_prediction(case, run, 'abs_sin')
    law = MomentLaw(0.3, 0.2, 0.4, 'abs_sin')
    got = mf.extended_wrench(pred, {'xcp0': 0.3, 'xcp_sep': 0.2, 'g_am_moment': 0.4}).m
    direct = force_law_moment(Motion.from_kinematics(case.kin, run[0]), run[1], run[2], law,
                              case.pivot)
    np.testing.assert_allclose(got, direct, atol=1e-14)
    np.testing.assert_allclose(periodic_wrench(case.kin, prm, case.pivot, law)[3], direct,
                               atol=1e-12)


def test_npam_centre_of_pressure_is_recovered_per_sign_of_alpha():
    """A DNS whose moment is its normal force at 0.4 c (α_eff ≥ 0) and 0.3 c (< 0)."""
    def moment(kin, r):
        alpha = kin.pitch(r.t) - np.arctan(kin.plunge_rate(r.t))
        xcp = np.where(alpha >= 0.0, 0.4, 0.3)
        return (0.25 - xcp) * normal_force(r.fx, r.fz, kin.pitch(r.t))
    case = _synthetic('1003', load_extended().model, moment=moment)
    cop, info = mf.fit_npam_cop(case)
    assert cop.xcp_pos == pytest.approx(0.4, abs=2e-3)
    assert cop.xcp_neg == pytest.approx(0.3, abs=2e-3)
    assert info['samples_pos'] + info['samples_neg'] == case.n and info['rms_cm'] < 0.02
    glob = mf.fit_global_cop([case, case])
    assert glob.xcp_pos == pytest.approx(cop.xcp_pos, abs=1e-12)


def test_centre_of_pressure_measured_at_rest(tmp_path):
    """Runs at rest whose moment puts the normal force at 0.25 + 0.5 sin² α give that law."""
    paths = []
    for deg in (0, 10, 30):
        a = math.radians(deg)
        t = np.linspace(0.0, 10.0, 400)
        fn = 0.0 if deg == 0 else 0.8 * math.sin(a)
        kin = thesis_case('1003').kinematics
        kin = replace(kin, h0=1e-3, theta_m=a, theta0=0.0)
        fx, fz = fn * math.sin(a) * np.ones(t.size), fn * math.cos(a) * np.ones(t.size)
        m = (0.25 - (0.25 + 0.5 * math.sin(a) ** 2)) * fn * np.ones(t.size)
        p = tmp_path / f'steady-a{deg}.csv'
        write_force_history(p, ForceHistory(t, fx, fz, m_hat=m, kinematics=kin))
        paths.append(p)
    (x0, xs), pts = mf.measured_centre_of_pressure(paths)
    assert len(pts) == 2                           # zero incidence: no normal force
    assert x0 == pytest.approx(0.25, abs=1e-9) and xs == pytest.approx(0.5, abs=1e-9)
    with pytest.raises(ValueError, match='run'):
        mf.measured_centre_of_pressure(paths[:2])


def _row(label, eps, n_fitted=0, kind='none', eligible=True):
    e = np.zeros(1)
    pm = mf.PowerMeans(0.0, 1.0, math.nan)
    return mf.Row(label, {'a': mf.MomentScore(ErrorStats(eps, eps, 0.0, 1), e, pm)},
                  kind=kind, eligible=eligible, n_fitted=n_fitted)


def test_the_selection_rule_prefers_fewer_constants_within_the_spread():
    rows = [_row('none', 0.255), _row('three', 0.21, 3, 'LOCO'), _row('two', 0.23, 2, 'LOCO'),
            _row('gain', 0.10, 1, 'empirical', eligible=False)]
    assert mf.best_model(rows, 0.049).label == 'none'       # 0.255 − 0.21 ≤ 0.049
    assert mf.best_model(rows, 0.025).label == 'two'         # 0.23 within 0.025 of 0.21
    assert mf.best_model(rows, 0.0).label == 'three'
    with pytest.raises(ValueError, match='eligible'):
        mf.best_model(rows[3:], 0.0)
    assert mf.power_score({'rel_cp': 0.1, 'eta': 0.05}) == pytest.approx(2.0)
    assert mf.power_score({'rel_cp': 0.1, 'eta': math.nan}) == math.inf


def test_power_means_of_a_case_by_hand():
    """The DNS's power: C̄t and C̄_P of its force and moment with the kinematics' rates."""
    kin = thesis_case('1003').kinematics
    t = kin.period_samples(500)
    fz = -0.3 * kin.plunge_rate(t)                   # a damping force: C_P = 0.6 ḣ²
    p = mf.power_means(kin, t, fx_from_thrust(0.4) + 0.0 * t, fz, 0.0 * t)
    assert p.ct == pytest.approx(0.4)
    assert p.cp == pytest.approx(0.3 * (kin.h0 * kin.k) ** 2, rel=1e-9)
    assert p.eta == pytest.approx(0.4 / p.cp)


@pytest.mark.parametrize('phi_deg,pivot', [(30.0, 0.25), (90.0, 0.25), (130.0, 0.0)])
def test_added_mass_power_is_the_small_angle_closed_form(phi_deg, pivot):
    """θ0 = 0.05°: −(π/4) h0 θ0 k² [cos φ − (½ − x_p) k sin φ] (the neglected terms are
    O(θ0²)); pure plunge does no work."""
    from npam_ros.core.kinematics import Kinematics
    kin = Kinematics.from_degrees(1.0, 1.41, 0.0, 0.05, phi_deg)
    t = np.arange(2000) * kin.period / 2000
    th0, phi = math.radians(0.05), math.radians(phi_deg)
    closed = -math.pi / 4 * kin.h0 * th0 * kin.k ** 2 * (
        math.cos(phi) - (0.5 - pivot) * kin.k * math.sin(phi))
    assert mf.added_mass_power(kin, t, pivot) == pytest.approx(closed, rel=1e-3)
    plunge = Kinematics.from_degrees(1.0, 1.41, 0.0, 0.0, phi_deg)
    assert abs(mf.added_mass_power(plunge, t, pivot)) < 1e-12


def test_the_pitch_added_mass_gain_is_recovered_and_the_in_phase_harmonic_is_exact():
    """References made as a force plus (γ − 1) times its pitch added mass, γ = 0.6: the
    least-squares fit gives γ back (1e-10), and with_pitch_gain(γ) rebuilds the reference;
    the in-phase harmonic of a cos(k t̂) + b sin(k t̂) + c is a."""
    from npam_ros.models.unsteady import Motion, pitch_added_mass_force
    gamma, cases, runs = 0.6, [], {}
    for name in ('0002', '1003', '2005'):
        kin = thesis_case(name).kinematics
        t = kin.period_samples(300)
        fx, fz = 0.2 * np.sin(kin.k * t) - 0.1, 1.5 * np.cos(kin.k * t + 0.3)
        px, pz = pitch_added_mass_force(Motion.from_kinematics(kin, t), 0.25, kin.beta)
        tt = np.concatenate([t + j * kin.period for j in range(3)])
        hist = ForceHistory(tt, np.tile(fx + (gamma - 1) * px, 3),
                            np.tile(fz + (gamma - 1) * pz, 3), h_hat=kin.plunge(tt),
                            theta=kin.pitch(tt), m_hat=0.0 * tt, kinematics=kin,
                            metadata={'case': name})
        c = xf.reference_case(name, hist, 0.25)
        cases.append(c)
        runs[name] = (t, fx, fz, 0.0 * t)
    assert mf.fit_pitch_gain(cases, runs) == pytest.approx(gamma, abs=1e-10)
    c = cases[1]
    t, gx, gz, _ = mf.with_pitch_gain(c, runs[c.name], gamma)
    np.testing.assert_allclose(np.interp(c.t, t, gz, period=c.kin.period), c.fz, atol=1e-9)
    kin = c.kin
    f = 0.7 * np.cos(kin.k * t) - 0.4 * np.sin(kin.k * t) + 2.0
    assert mf.in_phase_harmonic(kin, t, f) == pytest.approx(0.7, abs=1e-12)


@pytest.mark.slow
def test_the_study_writes_its_report_on_a_small_synthetic_reference(tmp_path):
    """Three grid cases and one off-grid run made by the extended model with known moment
    constants, runs at rest, a tiny vortex model: every section, every figure, the constants
    written into a copy of the extended file and the NPAM table, through the command line."""
    from npam_ros.cli.main import main
    truth = _truth()
    ref, off, cal = tmp_path / 'ref', tmp_path / 'ref' / 'offgrid', tmp_path / 'cal'
    for d in (ref, off, cal):
        d.mkdir(parents=True)
    for name in ('0002', '1003', '2000'):
        c = _synthetic(name, truth)
        write_force_history(ref / f'{name}.csv', c.history)
        (ref / f'{name}.json').write_text(json.dumps({'pivot_x_over_c': 0.25}))
    kin = replace(thesis_case('1003').kinematics, k=0.8)
    write_force_history(off / '1003-k0.8.csv', _synthetic('1003-k0.8', truth, kin=kin).history)
    for deg, x in ((5, 0.24), (20, 0.32), (40, 0.47)):
        a = math.radians(deg)
        t = np.linspace(0.0, 9.0, 300)
        k = replace(thesis_case('1003').kinematics, h0=1e-3, theta_m=a, theta0=0.0)
        one = np.ones(t.size)
        write_force_history(cal / f'steady-a{deg}.csv', ForceHistory(
            t, 0.5 * math.sin(a) * one, 0.5 * math.cos(a) * one, m_hat=(0.25 - x) * 0.5 * one,
            kinematics=k))
    ext_file = tmp_path / 'extended.json'
    shutil.copy(load_extended().path, ext_file)
    cop_file, out = tmp_path / 'cop.csv', tmp_path / 'docs' / 'moment_results.md'
    vortex = tmp_path / 'vortex.json'
    vortex.write_text(json.dumps({'params': {'lesp_crit': 0.2, 'steps_per_period': 40,
                                             'periods': 2, 'lesp_local': True}}))
    rc = main(['study', 'moment', '--reference-dir', str(ref), '--offgrid-dir', str(off),
               '--calibration-dir', str(cal), '--out', str(out), '--img',
               str(tmp_path / 'docs' / 'img'), '--cache', str(tmp_path / 'runs.npz'),
               '--vortex-file', str(vortex), '--write-constants', str(ext_file),
               '--write-npam-cop', str(cop_file), '--write-vortex-moment', str(vortex),
               '--write-vortex-power', str(tmp_path / 'power.json'), '--no-progress'])
    assert rc == 0
    text = out.read_text()
    for head in ('## The rule, stated before the results', '## 18-case means',
                 '## Per case', '## Off the grid', '## Power and efficiency', '## Figures',
                 'Centre of pressure measured at rest', mf.VORTEX, mf.VORTEX_LAWS[0].label,
                 '### The pitch-coupled added mass', mf.PITCH_GAIN + ' + moment law'):
        assert head in text, head
    header = next(line for line in text.splitlines() if line.startswith('| case | σ C_m DNS'))
    keys = [k.strip() for k in header.strip('|').split('|')][2:]
    assert len(keys) == len(set(keys)) == 20, keys       # every column has its own key
    for fig in ('moment_1003.png', 'moment_2000.png', 'moment_1003-k0.8.png',
                'moment_errors.png', 'moment_power.png'):
        assert (tmp_path / 'docs' / 'img' / fig).stat().st_size > 1000, fig
        assert f'](img/{fig})' in text
    written = load_extended(str(ext_file))
    assert written.provenance['moment']['fitted_on'] == ['0002', '1003', '2000']
    assert written.model.constants.cd0 == load_extended().model.constants.cd0   # force kept
    assert written.model.constants != ExtendedConstants()
    law = load_vortex_moment(vortex)
    assert law is not None and json.loads(vortex.read_text())['params']['steps_per_period'] == 40
    table = npam_cop_table(cop_file)
    assert set(table) <= {'0002', '1003', '2000'} and table
    from npam_ros.models.constants import load_vortex, load_vortex_pitch_gain
    power = tmp_path / 'power.json'
    assert load_vortex(power) == load_vortex(vortex) and load_vortex_moment(power) is not None
    prov = json.loads(power.read_text())['force']['provenance']
    assert prov['fitted_on'] == ['0002', '1003', '2000'] and 0 <= prov['rel_error_cp'] < 1
    assert 0.0 <= load_vortex_pitch_gain(power) <= 2.0


def test_shipped_moment_constants_say_how_they_were_chosen():
    """The shipped files carry the study's choices: the extended moment (centre of pressure
    fitted, no non-circulatory moment), the moment law on the vortex force, NPAM's table of
    the 18 cases; the force constants are the extended study's."""
    from npam_ros.models.constants import load_vortex
    ext = load_extended()
    assert ext.provenance['moment']['variant'] == mf.EXTENDED_MOMENTS[6].label
    assert ext.model.constants.g_am_moment == 0.0
    assert 0.25 < ext.model.constants.xcp0 < 0.4 and 0.0 < ext.model.constants.xcp_sep < 0.3
    assert ext.provenance['fitted'] == ['cd0', 'cd2']
    law = load_vortex_moment()
    assert law is not None and law.g_am_moment == 0.0 and 0.25 < law.xcp0 < 0.35
    assert load_vortex().lesp_crit == 0.2
    table = npam_cop_table()
    assert sorted(table) == sorted(c.name for c in xf.load_reference_cases(mf.vf.DATA))
    assert all(0.2 < c.xcp_pos < 0.5 and 0.2 < c.xcp_neg < 0.6 for c in table.values())


@pytest.mark.slow
def test_shipped_vortex_moment_law_off_the_grid_is_within_the_goal():
    """The three OpenFOAM runs no fit has seen: the vortex model with the shipped moment law
    scores ε_avg(C_m) ≤ 0.15 on average (measured 0.113; its own angular-impulse moment
    0.122, zero moment 0.212)."""
    from npam_ros.models.constants import load_vortex
    from npam_ros.models.vortex import periodic_wrench
    cases = xf.load_reference_cases(mf.vf.DATA / 'offgrid', names=())
    prm, law = load_vortex(), load_vortex_moment()
    eps = []
    for c in cases:
        t, fx, fz, m = periodic_wrench(c.kin, prm, c.pivot, law)
        eps.append(mf.score_wrench(c, mf.Wrench(t, fx, fz, m)).cm.eps_avg)
    assert np.mean(eps) <= 1.5 * mf.GOAL_CM
    assert np.mean(eps) < np.mean([np.mean(np.abs(c.cm)) for c in cases])


def test_the_mesh_comparison_of_power_scales_with_the_fine_meshs_forces(tmp_path):
    """A fine-mesh run whose force and moment are 1.1 × the coarse one's: C̄_P 1.1 ×, η the
    same, C_m's ε_avg 0.1 × its mean magnitude; the table states each, and a model's error
    against both meshes."""
    from npam_ros.core.resources import REFERENCE_DIR
    from npam_ros.io.force_history import read_force_history
    for ext in ('csv', 'json'):
        shutil.copy(REFERENCE_DIR / f'1003.{ext}', tmp_path)
    h = read_force_history(tmp_path / '1003.csv')
    fine = ForceHistory(h.t_hat, 1.1 * h.fx_hat, 1.1 * h.fz_hat, h.h_hat, h.theta,
                        metadata=dict(h.metadata), m_hat=1.1 * h.m_hat)
    write_force_history(tmp_path / 'studies' / 'L1' / '1003.csv', fine)
    cases = xf.load_reference_cases(tmp_path)
    assert [c.name for c in cases] == ['1003']
    (lo, hi), = mf.mesh_power(tmp_path, cases).values()
    assert hi.cp == pytest.approx(1.1 * lo.cp, rel=1e-12) and lo.cp > 2.0
    assert hi.eta == pytest.approx(lo.eta, rel=1e-12)
    assert mf.mesh_spread(tmp_path, cases)['1003'] == pytest.approx(
        0.1 * np.mean(np.abs(cases[0].cm)), rel=1e-9)
    model = mf.PowerMeans(ct=0.7, cp=1.05 * lo.cp, eta=0.25)
    rows = mf.mesh_power_lines({'1003': (lo, hi)}, {'1003': model}, 'M')
    assert rows[-1] == (f'| 1003 | {lo.cp:.3f} | {hi.cp:.3f} | +10.0 % | {lo.eta:.3f} | '
                        f'{hi.eta:.3f} | +5.0 % | -4.5 % |')
    # over two cases, one with an L1 run: |+5 %| and |−10 %| against L0; the finest meshes
    # give |−4.5 %| for 1003 and the same |−10 %| for the other
    other = mf.PowerMeans(ct=0.5, cp=2.0, eta=0.25)
    dns = {'1003': lo, 'x': other}
    models = {'1003': model, 'x': mf.PowerMeans(ct=0.5, cp=1.8, eta=0.28)}
    coarse, finest = mf.finest_power_error({'1003': (lo, hi)}, dns, models)
    assert coarse == pytest.approx(0.075, rel=1e-9)
    assert finest == pytest.approx(0.5 * (abs(1.05 / 1.1 - 1) + 0.1), rel=1e-9)
    rows = mf.mesh_power_lines({'1003': (lo, hi)}, models, 'M', dns)
    assert rows[-1] == ('Mean relative error of C̄_P of M over the 2 cases: 7.5 % against L0, '
                        '7.3 % against the finest mesh run (L1 for 1003, L0 elsewhere).')
    assert mf.mesh_power(REFERENCE_DIR, cases) and not mf.mesh_power(tmp_path / 'none', cases)


def test_the_shipped_power_file_is_closer_to_the_dns_power_where_the_pitch_terms_work():
    """The shipped vortex_power.json against our OpenFOAM runs at φ = 130° (0005, 1005),
    where the pitch-coupled added mass does most work: its C̄_P is nearer the DNS's than the
    shipped vortex file's, each within 15 % (the shipped file: 17–18 %), and its force and
    moment are those of its own gain and law (periodic_wrench)."""
    from npam_ros.core.resources import data_file
    from npam_ros.models.constants import load_vortex, load_vortex_moment, \
        load_vortex_pitch_gain
    from npam_ros.models.vortex import periodic_wrench
    power = data_file('vortex_power.json')
    assert load_vortex(power) == load_vortex()
    gamma = load_vortex_pitch_gain(power)
    from npam_ros.core.resources import REFERENCE_DIR
    for c in [c for c in xf.load_reference_cases(REFERENCE_DIR) if c.name in ('0005', '1005')]:
        d = mf.dns_power(c).cp
        t, fx, fz, m = periodic_wrench(c.kin, load_vortex(), c.pivot, load_vortex_moment())
        t2, gx, gz, gm = periodic_wrench(c.kin, load_vortex(power), c.pivot,
                                         load_vortex_moment(power), gamma)
        shipped = abs(mf.power_means(c.kin, t, fx, fz, m).cp - d) / d
        with_gain = abs(mf.power_means(c.kin, t2, gx, gz, gm).cp - d) / d
        assert with_gain < shipped and with_gain < 0.15 and shipped > 0.15, \
            (c.name, shipped, with_gain)


def test_above_harmonic_leaves_exactly_the_higher_harmonics():
    """y = 1 + 2 cos(k t̂) − sin(2 k t̂) + 0.5 cos(3 k t̂): above harmonic 2 is the third
    harmonic exactly (mean |·| = 0.5 · 2/π), above 3 nothing."""
    kin = thesis_case('1003').kinematics
    t = kin.period_samples(4000)
    third = 0.5 * np.cos(3 * kin.k * t)
    y = 1 + 2 * np.cos(kin.k * t) - np.sin(2 * kin.k * t) + third
    np.testing.assert_allclose(mf.above_harmonic(kin, t, y, 2), third, atol=1e-12)
    above = mf.above_harmonic(kin, t, y, 2)
    assert np.mean(np.abs(above)) == pytest.approx(1 / math.pi, rel=1e-4)
    assert np.abs(mf.above_harmonic(kin, t, y, 3)).max() < 1e-12


def test_the_centre_of_pressure_ceiling_is_exact_for_a_centre_moving_at_the_first_harmonic():
    """A case whose moment is its own normal force (less added mass) at x_cp = 0.3 +
    0.1 cos(k t̂) − 0.05 sin(k t̂), plus 0.7 × the pitch-rate term: H = 1 with free
    non-circulatory gains reproduces it to round-off; H = 0, or no free gains, cannot."""
    from npam_ros.models.unsteady import Motion, added_mass_force, noncirculatory_moment_parts
    truth = _truth()

    def moment(kin, r):
        motion = Motion.from_kinematics(kin, r.t)
        ax, az = added_mass_force(motion, 0.25, kin.beta)
        fn = normal_force(r.fx - ax, r.fz - az, motion.theta)
        x_cp = 0.3 + 0.1 * np.cos(kin.k * r.t) - 0.05 * np.sin(kin.k * r.t)
        return (0.25 - x_cp) * fn + 0.7 * noncirculatory_moment_parts(motion, 0.25, 0.0)[2]

    c = _synthetic('1003', truth, periods=1, n=400, moment=moment)
    assert mf.cop_ceiling(c, 1, free_added_mass=True) < 1e-10
    assert mf.cop_ceiling(c, 0, free_added_mass=True) > 0.01
    assert mf.cop_ceiling(c, 1) > 1e-3
    assert mf.cop_ceiling(c, 3, free_added_mass=True) < 1e-10   # more freedom, still exact
