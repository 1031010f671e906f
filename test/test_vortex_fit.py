"""Choosing the vortex model's constant, the calibrations and the shipped file (vortex_fit)."""

from dataclasses import asdict, replace
import json
import math

import numpy as np
import pytest

from npam_ros.analysis.extended_fit import CaseScore, load_reference_cases
from npam_ros.io.force_history import ForceHistory, write_force_history
from npam_ros.core.kinematics import Kinematics
from npam_ros.analysis.statistics import ErrorStats
from npam_ros.models.vortex import (BLASIUS, periodic_forces, periodic_wrench, simulate,
                                    VortexParams)
from npam_ros.analysis.vortex_fit import (add_viscous, adopted, choose_lesp, chord_frame, DATA,
                                          disc_velocity, from_chord_frame, leave_one_out,
                                          load_cache, measured_friction, measured_kutta,
                                          measured_studies, measured_suction, save_cache,
                                          selection, simulate_grid, Study, StudyResult,
                                          viscous_cases, where_the_error_is)
from npam_ros.core.section import SECTION_THICKNESS
from npam_ros.io.force_history import viscous_file
from npam_ros.models.constants import DEFAULT_VORTEX as DEFAULT_CONSTANTS, \
    load_vortex as load_constants


def _score(ct, cz):
    e = np.zeros(1)
    return CaseScore(ErrorStats(ct, ct, 0.0, 1), ErrorStats(cz, cz, 0.0, 1), e, e)


def test_choice_and_leave_one_out_follow_the_selection_rule():
    # case c prefers 0.3; a and b prefer 0.2: held out, each case gets the others' choice
    grid = {0.2: {'a': _score(0.2, 0.5), 'b': _score(0.2, 0.5), 'c': _score(0.9, 0.9)},
            0.3: {'a': _score(0.3, 0.6), 'b': _score(0.3, 0.6), 'c': _score(0.1, 0.1)}}
    assert selection(grid[0.2], ['a', 'b']) == pytest.approx(0.2 / 0.3 + 0.5 / 0.7)
    assert choose_lesp(grid, ['a', 'b', 'c']) == 0.3    # (0.7/3)/0.3+(1.2/3)/0.7 < ...
    loco = leave_one_out(grid, ['a', 'b', 'c'])
    assert loco['c'][0] == 0.2 and loco['c'][1].ct.eps_avg == 0.9   # c never picks itself
    assert loco['a'][0] == 0.3 and loco['b'][0] == 0.3
    with pytest.raises(ValueError, match='leave-one-out'):
        leave_one_out(grid, ['a'])
    with pytest.raises(ValueError, match='names'):
        choose_lesp(grid, [])


def test_friction_factor_from_a_run_at_rest(tmp_path):
    t = np.linspace(0.0, 10.0, 500)
    kin = Kinematics(h0=1e-3, theta0=0.0)
    path = tmp_path / 'rest.csv'
    write_force_history(path, ForceHistory(t, np.full(t.size, 0.0616), np.zeros(t.size),
                                           kinematics=kin))
    factor, drag = measured_friction(path, 1000.0)
    assert drag == pytest.approx(0.0616)
    assert factor == pytest.approx(0.0616 / (BLASIUS / math.sqrt(1000.0)), rel=1e-12)


@pytest.mark.slow
def test_suction_calibration_recovers_the_suction_of_a_model_run(tmp_path):
    """Round trip: a 'resolved' run made by the model with suction 0.6 gives back 0.6."""
    kin = Kinematics(h0=1e-3, k=1.41, theta_m=math.radians(5.0), theta0=0.0)
    prm = VortexParams(friction=1.4, suction=0.6, periods=4)
    r = simulate(kin, prm)
    path = tmp_path / 'a5.csv'
    write_force_history(path, ForceHistory(r.t, r.fx, r.fz, kinematics=kin))
    suction, nums = measured_suction(path, replace(prm, suction=1.0))
    assert suction == pytest.approx(0.6, abs=1e-3)
    assert nums['suction_x'] == pytest.approx(math.pi * math.sin(0.0873) ** 2, rel=0.1)


def test_viscous_parts_add_to_an_inviscid_run_exactly(tmp_path):
    """add_viscous(inviscid run) = a run simulated with friction and suction loss."""
    case = next(c for c in load_reference_cases(DATA) if c.name == '1003')
    base = VortexParams(steps_per_period=64, periods=2, lesp_crit=0.2)
    cache = tmp_path / 'runs.npz'
    prm = replace(base, friction=1.5, suction=0.7)
    got = simulate_grid([case], [0.2], prm, cache=cache)[('1003', 0.2)]
    t, fx, fz, m = periodic_wrench(case.kin, prm, case.pivot)
    np.testing.assert_allclose(got[0], t)
    np.testing.assert_allclose(got[1], fx, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(got[2], fz, rtol=1e-10, atol=1e-12)
    # friction and lost suction act along the chord, through the pivot: the moment is the run's
    np.testing.assert_allclose(got[3], m, rtol=1e-10, atol=1e-12)
    t2, fx2, fz2 = periodic_forces(case.kin, prm, case.pivot)
    np.testing.assert_array_equal(fx2, fx)
    stored = load_cache(cache)
    assert len(stored) == 1 and '"friction": 0.0' in next(iter(stored))
    save_cache(cache, stored)                        # a round trip keeps every array
    again = load_cache(cache)
    for a, b in zip(next(iter(again.values())), next(iter(stored.values()))):
        np.testing.assert_array_equal(a, b)
    assert add_viscous(next(iter(stored.values())), case, prm)[1] == pytest.approx(got[1])


def test_shipped_constants_load_and_say_how_they_were_chosen():
    prm = load_constants()
    doc = json.loads(DEFAULT_CONSTANTS.read_text())
    assert doc['provenance']['fitted_on'] == [c.name for c in load_reference_cases(DATA)]
    assert prm.lesp_crit in doc['provenance']['chosen_from']
    assert prm.thickness == SECTION_THICKNESS == 0.12     # the NACA 0012 of the database
    assert prm.friction == pytest.approx(measured_friction(
        DATA / 'calibration' / 'steady-a0.csv', prm.reynolds)[0], rel=1e-9)


def test_bad_constants_files_name_the_problem(tmp_path):
    p = tmp_path / 'x.json'
    p.write_text('{')
    with pytest.raises(ValueError, match='x.json'):
        load_constants(p)
    p.write_text(json.dumps({'params': {'steps_per_period': 10}}))
    with pytest.raises(ValueError, match='steps_per_period'):
        load_constants(p)
    p.write_text(json.dumps([1, 2]))
    with pytest.raises(ValueError, match="'params'"):
        load_constants(p)


@pytest.mark.slow
def test_shipped_vortex_model_off_the_grid_beats_the_shipped_extended_model():
    """Real data no choice has seen: each off-grid run within the goals, mean below extended.

    Measured: 0.141–0.251 / 0.432–0.638 per run, mean 0.205 / 0.556 against
    the extended model's 0.268 / 0.658 (docs/vortex_model.md).
    """
    from npam_ros.models.constants import load_extended
    from npam_ros.analysis.extended_fit import score
    cases = load_reference_cases(DATA / 'offgrid', names=())
    prm = load_constants()
    ext = load_extended().model
    ours, theirs = [], []
    for c in cases:
        t, fx, fz = periodic_forces(c.kin, prm, c.pivot)
        s = score(c, t, -2 * fx, 2 * fz)
        assert s.ct.eps_avg <= 0.30 and s.cz.eps_avg <= 0.70, c.name
        ours.append((s.ct.eps_avg, s.cz.eps_avg))
        r = ext.predict(c.kin, c.n)
        e = score(c, r.t, r.ct, r.cz)
        theirs.append((e.ct.eps_avg, e.cz.eps_avg))
    assert np.all(np.mean(ours, axis=0) < np.mean(theirs, axis=0))


@pytest.mark.slow
def test_disc_velocity_of_a_thrusting_symmetric_case_is_a_jet_like_momentum_theory():
    """Case 0002 (θm = 0): mean thrust, so both the resolved wake and eq. 2.76 push air aft.

    The symmetric motion has no mean lift, so the disc's mean downwash is
    zero in both (the wake's to 0.01).  Measured: u 0.126 (wake) against
    0.114 (momentum theory).
    """
    from npam_ros.analysis.extended_fit import load_reference_cases as load
    case = next(c for c in load(DATA) if c.name == '0002')
    d = disc_velocity(case, load_constants())
    assert d['fx'] < 0.0 and d['u_wake'] > 0.0 and d['u_mt'] > 0.0
    assert d['u_wake'] == pytest.approx(d['u_mt'], rel=0.3)
    assert abs(d['w_wake']) < 0.01 and abs(d['w_mt']) < 0.01


@pytest.mark.slow
def test_trailing_edge_calibration_recovers_the_kutta_factor_of_a_model_run(tmp_path):
    """Round trip: a 'resolved' run made by the model with κ = 0.6 gives back 0.6."""
    kin = Kinematics(h0=1e-3, k=1.41, theta_m=math.radians(5.0), theta0=0.0)
    prm = VortexParams(friction=1.4, kutta=0.6, periods=3, steps_per_period=64)
    r = simulate(kin, prm)
    path = tmp_path / 'a5.csv'
    write_force_history(path, ForceHistory(r.t, r.fx, r.fz, kinematics=kin))
    kappa, nums = measured_kutta(path, replace(prm, kutta=1.0), tol=1e-4)
    assert kappa == pytest.approx(0.6, abs=2e-4)
    assert nums['dns_fz'] == pytest.approx(0.6 * nums['model_fz_kutta'], rel=0.05)


def test_chord_frame_is_inverted_and_puts_suction_forward():
    th = np.array([0.0, 0.3, -0.7])
    ct, cz = np.array([0.4, -1.0, 2.0]), np.array([3.0, 0.5, -2.0])
    cn, ctan = chord_frame(th, ct, cz)
    np.testing.assert_allclose(from_chord_frame(th, cn, ctan), (ct, cz), atol=1e-14)
    # level airfoil: a force towards the leading edge (C_T < 0) is thrust, C_N is lift
    cn0, ct0 = chord_frame(0.0, 0.4, 3.0)
    assert ct0 == pytest.approx(-0.4) and cn0 == pytest.approx(3.0)


def _result(ct, cz):
    return StudyResult(Study('x', VortexParams()), 0.2, ct, cz)


def test_adoption_needs_the_spread_and_no_step_away_from_a_missed_goal():
    shipped = _result(0.309, 0.623)                  # score 1.920
    assert adopted(_result(0.28, 0.55), shipped, 0.049)
    assert not adopted(_result(0.30, 0.61), shipped, 0.049)        # within the spread
    # lower score, but Ct moves further from the goal it misses: not adopted
    assert not adopted(_result(0.336, 0.518), shipped, 0.049)
    # Cz rises but stays within its goal: adopted
    assert adopted(_result(0.25, 0.65), shipped, 0.049)


def test_error_attribution_of_a_perfect_model_is_zero_and_the_friction_swap_is_the_shear():
    """A 'model' equal to the DNS has no error in any row; swapping in the resolved wall
    shear then only moves it by the difference between that shear and the model's friction."""
    case = next(c for c in load_reference_cases(DATA) if c.name == '1003')
    runs = {'1003': (case.t, case.fx, case.fz, case.m)}
    visc = viscous_cases(DATA / 'viscous', [case])
    assert set(visc) == {'1003'} and visc['1003'].fx.shape == case.fx.shape
    prm = load_constants()
    w = where_the_error_is([case], runs, visc, prm)
    for label in ('model', 'its chordwise force C_T replaced by the resolved one',
                  'its normal force C_N replaced by the resolved one'):
        assert w[label]['ct_eps_avg'] < 1e-9 and w[label]['cz_eps_avg'] < 1e-9
    fr = w['friction']
    assert 0.0 < fr['resolved wall shear, mean F̂x'] < fr['model friction, mean F̂x']
    swapped = w['its friction replaced by the resolved wall shear']['ct_eps_avg']
    assert swapped > 0.0


@pytest.mark.slow
def test_measured_studies_take_their_constants_from_the_runs_at_rest():
    """The shipped model realises the suction measured at rest at 5° (0.832) and sheds on
    the local-speed criterion; its studies score it against the flat plate, the freestream
    criterion and the whole potential suction, and a model with the whole suction gets the
    measured one as a study."""
    prm = load_constants()
    a5, a0 = DATA / 'calibration' / 'steady-a5.csv', DATA / 'calibration' / 'steady-a0.csv'
    assert prm.suction == pytest.approx(measured_suction(a5, prm)[0], rel=1e-9)
    assert 0.78 < prm.suction < 0.88
    studies = measured_studies(prm, a5, a0)

    def one(prefix, among=studies):
        return next(s for s in among if s.label.startswith(prefix))
    assert one('flat plate').params == replace(prm, thickness=0.0)
    assert prm.lesp_local
    assert one('freestream LESP').params == replace(prm, lesp_local=False)
    assert one('potential-flow suction').params == replace(prm, suction=1.0)
    assert prm.diffusion == 0.0
    assert one('viscous core growth').params == replace(prm, diffusion=1.0)
    assert not any(s.label.startswith('realised suction') for s in studies)
    kut = one('relaxed trailing edge')
    assert 0.4 < kut.params.kutta < 0.6                   # 0.515: half the Kutta lift at 5°
    fr = one('friction = wall shear')
    assert fr.params.friction == pytest.approx(
        measured_friction(viscous_file(a0), prm.reynolds)[0])
    assert 1.0 < fr.params.friction < prm.friction        # the shear alone, 1.06 × Blasius
    whole = measured_studies(replace(prm, suction=1.0), a5, None)
    assert one('realised suction', whole).params.suction == pytest.approx(prm.suction)
    assert not any(s.label.startswith('local-speed') for s in whole)   # already local
    glob = measured_studies(replace(prm, suction=1.0, lesp_local=False), a5, None)
    both = one('local-speed LESP and realised suction', glob).params
    assert both.lesp_local and both.suction == pytest.approx(prm.suction)
    assert [s.label.split(' ')[0] for s in measured_studies(prm, None, None)] == [
        'flat', 'freestream', 'viscous', 'potential-flow']   # no files: no others


@pytest.mark.slow
def test_thickness_force_accounts_for_the_resolved_chordwise_pressure_force():
    """Against the OpenFOAM runs' pressure part along the chord (total minus wall shear):
    the shipped model's pressure force on the NACA 0012's slopes (no constant: the
    section's geometry) removes at least a quarter of the flat plate's rms error in
    C_T in each of three cases, and follows its oscillation (correlation > 0.6).

    Measured with the shipped constants: rms 0.563 → 0.356 (0000), 0.390 → 0.253
    (0005), 0.332 → 0.181 (2002); correlation of the term with the flat plate's error
    0.83, 0.97, 0.83.
    """
    from npam_ros.analysis.statistics import interpolate_onto
    prm = load_constants()
    cases = [c for c in load_reference_cases(DATA) if c.name in ('0000', '0005', '2002')]
    visc = viscous_cases(DATA / 'viscous', cases)
    for c in cases:
        th = c.kin.pitch(c.t)
        resolved = chord_frame(th, c.ct, c.cz)[1] - chord_frame(th, -2 * visc[c.name].fx,
                                                                2 * visc[c.name].fz)[1]
        rms, parts = [], []
        for p in (replace(prm, thickness=0.0), prm):
            r = simulate(c.kin, p, c.pivot)
            n = p.steps_per_period
            t = c.kin.period_samples(n)

            def avg(y):
                return interpolate_onto(t, y[n:].reshape(-1, n).mean(axis=0), c.t,
                                        c.kin.period)
            fx, fz = avg(r.fx - r.fx_friction), avg(r.fz - r.fz_friction)
            ct_model = chord_frame(th, -2 * fx, 2 * fz)[1]
            rms.append(float(np.sqrt(np.mean((resolved - ct_model) ** 2))))
            parts.append(ct_model)
        assert rms[1] < 0.75 * rms[0], c.name
        term, err = parts[1] - parts[0], resolved - parts[0]
        assert np.corrcoef(term, err)[0, 1] > 0.6, c.name


def test_cache_keys_name_the_thickness_and_moment_revisions():
    """A key with a thickness names the term's revision, so a code change cannot reuse it;
    every key names the moment revision, so a run stored without the moment is never served."""
    from npam_ros.analysis.vortex_fit import MOMENT_REVISION, run_key, THICKNESS_REVISION
    flat = json.loads(run_key('1003', VortexParams()).split('|', 1)[1])
    assert 'thickness' not in flat and 'thickness_revision' not in flat
    thick = json.loads(run_key('1003', VortexParams(thickness=0.12)).split('|', 1)[1])
    assert thick['thickness'] == 0.12 and thick['thickness_revision'] == THICKNESS_REVISION
    assert run_key('1003', VortexParams(thickness=0.12)) != run_key('1003', VortexParams())
    assert flat['moment_revision'] == thick['moment_revision'] == MOMENT_REVISION


def test_a_cache_of_the_old_layout_serves_nothing(tmp_path):
    """Runs stored before the moment (five arrays, keys without the moment revision) are
    dropped on load, and the grid simulates the case again, with its moment."""
    case = next(c for c in load_reference_cases(DATA) if c.name == '1003')
    prm = VortexParams(steps_per_period=40, periods=2, lesp_crit=0.2)
    cache = tmp_path / 'old.npz'
    old = asdict(replace(prm, friction=0.0))
    del old['thickness']                             # a flat-plate key of the old layout
    old_key = '1003|' + json.dumps(old, sort_keys=True)
    z = np.zeros(40)
    np.savez_compressed(cache, keys=np.array([old_key]), t0=z, x0=z, z0=z, u0=z, v0=z)
    assert load_cache(cache) == {}
    run = simulate_grid([case], [0.2], prm, cache=cache)[('1003', 0.2)]
    assert len(run) == 4 and np.abs(run[3]).max() > 0.0
    assert len(load_cache(cache)) == 1
