"""``model = vortex`` in the estimator core: the background table and the per-sample sum."""

from concurrent.futures import Future
import json
import math

import numpy as np
import pytest

from npam_ros.core.conventions import to_wing_frame
from npam_ros.estimator import compute_update, EstimatorConfig, EstimatorCore, Fault, UpdateApplied
from npam_ros.models.vortex_table import compute_table, key_kinematics, table_key, VortexSampler

from test_estimator_extended import feed, NOMINAL, SCALE


@pytest.fixture(scope='module')
def fed():
    core = EstimatorCore(EstimatorConfig(model='vortex', vortex_path='table',
                                         update_worker='inline'))
    return core, feed(core, 1500)


def test_table_key_round_trips_within_its_quanta():
    kin = NOMINAL.to_hat(SCALE)
    back, re = key_kinematics(table_key(kin, 1000.0))
    assert back.k == pytest.approx(kin.k, rel=0.003)
    assert back.h0 == pytest.approx(kin.h0, rel=0.003)
    for name in ('theta_m', 'theta0', 'phi'):
        assert abs(getattr(back, name) - getattr(kin, name)) <= math.radians(0.125) + 1e-12
    assert re == pytest.approx(1000.0, rel=0.011)
    assert table_key(back, re) == table_key(kin, 1000.0)


@pytest.mark.slow
def test_inline_core_applies_the_table_from_the_nominal_update_on(fed):
    core, (stamps, t_hat, forces, events) = fed
    ups = [e.update for e in events if isinstance(e, UpdateApplied)]
    assert ups and all(u.vortex.startswith('applied') for u in ups)
    assert isinstance(core.active.state, VortexSampler)
    assert core.active.source == 'identified'
    assert len(core._tables) == 1           # a steady motion computes one table
    assert dict(core.active.status())['vortex_table'].startswith('applied (125 phases')


def test_sample_is_extended_plus_the_table_at_the_plunge_phase(fed):
    core, _ = fed
    s = core.active.state
    kin = core.active.kinematics.to_hat(SCALE)
    t = np.linspace(0.0, kin.period, 37, endpoint=False)
    for tt in t:
        h, hd = s.h_off + kin.h0 * math.sin(kin.k * tt), kin.k * kin.h0 * math.cos(kin.k * tt)
        assert s.phase(h, hd) == pytest.approx((kin.k * tt) % (2 * math.pi), abs=1e-9)
        th, thd = kin.pitch(tt), kin.pitch_rate(tt)
        lag = s.base.state.x1, s.base.state.x2      # the Jones lag is stateful
        fx, fz, _ = s.wrench_sample(h, hd, float(th), float(thd))
        s.base.state.x1, s.base.state.x2 = lag
        bx, bz, _ = s.base.wrench_sample(h, hd, float(th), float(thd))
        x = np.interp(s.phase(h, hd) * s.n / (2 * math.pi), np.arange(s.n + 1),
                      np.append(s.table.dfx, s.table.dfx[0]))
        z = np.interp(s.phase(h, hd) * s.n / (2 * math.pi), np.arange(s.n + 1),
                      np.append(s.table.dfz, s.table.dfz[0]))
        assert fx - bx == pytest.approx(x, abs=1e-12)
        assert fz - bz == pytest.approx(z, abs=1e-12)


def test_published_force_is_the_vortex_models_periodic_force(fed):
    """Harmonic motion: the estimate is the vortex model's own period (the extended parts cancel).

    Within 0.5 % of Cz's peak-to-peak (measured 0.27 %): the table subtracts
    the period the causal Jones lag settles to (``onboard_equivalent``); with
    Theodorsen's C(k) instead the two extended parts differ by ≈ 0.04 in Ct, Cz.
    """
    core, (stamps, t_hat, forces, events) = fed
    tab = core.active.state.table
    unit = SCALE.force_unit
    kin = core.active.kinematics.to_hat(SCALE)
    late = stamps[-500:]
    got = np.array([forces[int(s)] for s in late])
    ph = (kin.k * t_hat[-500:]) % (2 * math.pi)
    grid = np.arange(tab.n + 1) * 2 * math.pi / tab.n
    fx = np.interp(ph, grid, np.append(tab.fx, tab.fx[0]))
    fz = np.interp(ph, grid, np.append(tab.fz, tab.fz[0]))
    want = np.array([to_wing_frame(a * unit, b * unit) for a, b in zip(fx, fz)])
    p2p = np.ptp(want[:, 2])
    assert np.abs(got[:, 2] - want[:, 2]).max() < 0.005 * p2p
    assert np.abs(got[:, 0] - want[:, 0]).max() < 0.005 * p2p


def test_a_slow_table_never_blocks_and_applies_at_a_later_stroke_end():
    pending = []

    def table_submit(fn, *args):
        fut = Future()
        pending.append((fut, fn, args))
        return fut

    core = EstimatorCore(EstimatorConfig(model='vortex', vortex_path='table',
                                         update_worker='inline'),
                         table_submit=table_submit)
    assert core.update.vortex.startswith('pending') and len(pending) == 1
    stamps, _, forces, events = feed(core, 600)
    assert len(pending) == 1                # the same key is not requested again
    assert not isinstance(core.active.state, VortexSampler)  # extended alone meanwhile
    fut, fn, args = pending[0]
    fut.set_result(fn(*args))
    stamps2, _, forces2, events2 = feed(core, 900)
    applied = [e for e in events2 if isinstance(e, UpdateApplied)
               and e.update.vortex.startswith('applied')]
    assert applied and isinstance(core.active.state, VortexSampler)


def test_a_failed_table_is_a_fault_and_the_extended_model_stays():
    def table_submit(fn, *args):
        fut = Future()
        fut.set_exception(RuntimeError('worker died'))
        return fut

    core = EstimatorCore(EstimatorConfig(model='vortex', vortex_path='table',
                                         update_worker='inline'),
                         table_submit=table_submit)
    faults = [e for e in core.startup_events if isinstance(e, Fault)]
    assert faults and faults[0].key == 'model.vortex' and 'worker died' in faults[0].message
    assert core.update.vortex.startswith('failed')
    _, _, forces, _ = feed(core, 400)
    ext = EstimatorCore(EstimatorConfig(model='extended', update_worker='inline'))
    _, _, want, _ = feed(ext, 400)
    assert forces and forces.keys() == want.keys()
    for k in want:                      # the extended model's force, sample by sample
        np.testing.assert_allclose(np.asarray(forces[k])[:3], np.asarray(want[k])[:3],
                                   rtol=1e-12, atol=1e-15)


def test_bad_vortex_file_and_viscosity_are_rejected_naming_the_field(tmp_path):
    bad = tmp_path / 'v.json'
    bad.write_text(json.dumps({'params': {'lesp_crit': -1.0}}))
    with pytest.raises(ValueError, match='vortex_file.*lesp_crit'):
        EstimatorConfig(model='vortex', vortex_file=str(bad)).validate()
    bad.write_text(json.dumps({'params': {'lesp': 0.2}}))
    with pytest.raises(ValueError, match=r"vortex_file.*\['lesp'\]"):
        EstimatorConfig(model='vortex', vortex_file=str(bad)).validate()
    with pytest.raises(ValueError, match='vortex_file.*No such file'):
        EstimatorConfig(model='vortex', vortex_file=str(tmp_path / 'none.json')).validate()
    with pytest.raises(ValueError, match='kinematic_viscosity'):
        EstimatorConfig().with_values({'kinematic_viscosity': 0.0})


def test_reynolds_number_of_the_table_is_the_wings():
    upd = compute_update(EstimatorConfig(model='vortex', vortex_path='table',
                                         kinematic_viscosity=3e-5), NOMINAL)
    _, re = key_kinematics(upd.table[0])
    assert re == pytest.approx(0.5 * 0.03 / 3e-5, rel=0.011)
    assert compute_update(EstimatorConfig(model='extended'), NOMINAL).table is None


def test_equal_keys_give_the_same_table():
    upd = compute_update(EstimatorConfig(model='vortex', vortex_path='table'), NOMINAL)
    a = compute_table(*upd.table)
    b = compute_table(*upd.table)
    assert a is b and np.isfinite(a.dfx).all() and a.n == 125


@pytest.mark.slow
@pytest.mark.parametrize('periods', [1, 3])
def test_the_marched_path_publishes_the_marched_vortex_model(periods):
    """vortex_path = march: at every sample where the model steps, the published force is
    the vortex model marched on the same states (an independent marcher, here), no table is
    requested, every sample gets a wrench, and the path is said in the update (march_window
    1: the newest step's correction alone).  With march_periods 3 on this repeating motion
    it is the mean of the independent marcher's force now and one and two periods before
    (interpolated between its steps; its first period, the start, not used)."""
    import math
    from dataclasses import replace
    from npam_ros.core.conventions import to_wing_frame
    from npam_ros.estimator import SampleForce
    from npam_ros.models.vortex_march import CompiledMarcher
    from test_estimator_core import feed
    cfg = EstimatorConfig(model='vortex', vortex_path='march', march_window=1,
                          march_periods=periods)
    core = EstimatorCore(cfg)
    events = feed(core, 1200)
    forces = [e for e in events if isinstance(e, SampleForce)]
    assert len(forces) == 1200 and core.active.table is None
    assert core.active.case.startswith('vortex march:')
    sc, kin = core.active.scale, core.active.kinematics
    prm = replace(cfg.vortex_params(), reynolds=sc.u_inf * sc.chord / cfg.kinematic_viscosity,
                  far_wake=cfg.march_far_wake)
    period = 2 * math.pi / (2 * math.pi * kin.frequency * sc.time_unit)
    ref = CompiledMarcher(prm, cfg.pivot, cfg.beta, period / cfg.march_steps_per_period,
                          merge_distance=cfg.march_merge_distance)
    w, dt_step, nxt, checked = 2 * math.pi * 3.74, period / cfg.march_steps_per_period, None, 0
    steps, kept, averaged = [], [], 1
    for i, f in enumerate(forces):
        tau = i * 1e-3
        t = (f.stamp_ns - forces[0].stamp_ns) * 1e-9 / sc.time_unit
        if nxt is None or t >= nxt:
            nxt = t + dt_step if nxt is None else max(nxt + dt_step, t)
            h, hd = 0.03 * math.sin(w * tau + 0.4), w * 0.03 * math.cos(w * tau + 0.4)
            th = math.radians(10) + math.radians(30) * math.sin(w * tau + 0.4 + math.pi / 2)
            thd = w * math.radians(30) * math.cos(w * tau + 0.4 + math.pi / 2)
            vx, vz, _ = ref.step(t, h / sc.chord, hd / sc.u_inf, th, thd * sc.time_unit)
            steps.append((t, vx, vz))
            if len(steps) * dt_step > period:      # past the first period: averaged
                kept.append((t, vx, vz))
                ts, fx, fz = np.array(kept).T
                back = [t - p * period for p in range(periods) if p == 0 or t - p * period > ts[0]]
                vx = np.mean([np.interp(tb, ts, fx) for tb in back])
                vz = np.mean([np.interp(tb, ts, fz) for tb in back])
                averaged = max(averaged, len(back))
            if i > 10:
                want = to_wing_frame(vx * sc.force_unit, vz * sc.force_unit)
                assert f.force == pytest.approx(want, rel=1e-9, abs=1e-15)
                checked += 1
    assert checked > 540          # 125 steps per period on average, 4.5 periods
    assert averaged == periods
    assert dict(core.active.status())['march_periods_averaged'] == str(periods)


@pytest.mark.slow
def test_the_marched_correction_is_the_causal_mean_of_the_newest_window_steps(monkeypatch):
    """march_window w: every sample publishes the extended model's force plus the mean of
    the newest w steps' corrections (vortex − extended), where window 1 publishes the
    newest alone; checked against a window-1 run on the same states, sample by sample, with
    the extended part each run's sampler computed."""
    from npam_ros.core.conventions import to_wing_frame
    from npam_ros.estimator import SampleForce
    from npam_ros.estimator.updates import ExtendedSampler
    from test_estimator_core import feed
    seen = []
    plain = ExtendedSampler.sample

    def recorded(self, *args):
        out = plain(self, *args)
        seen.append(out[:2])
        return out

    monkeypatch.setattr(ExtendedSampler, 'sample', recorded)

    def correction(window):
        seen.clear()
        core = EstimatorCore(EstimatorConfig(model='vortex', vortex_path='march',
                                             march_window=window))
        f = np.array([e.force for e in feed(core, 900) if isinstance(e, SampleForce)])
        assert len(seen) == len(f)
        sc = core.active.scale
        ext = np.array([to_wing_frame(fx * sc.force_unit, fz * sc.force_unit)
                        for fx, fz in seen])
        return f - ext, np.abs(ext).max()

    one, big = correction(1)
    five, _ = correction(5)
    # the window-1 correction changes at a step and holds between steps
    steps = np.flatnonzero(np.abs(np.diff(one, axis=0)).sum(axis=1) > 1e-12 * big) + 1
    assert 380 < steps.size < 450            # 125 per period at 3.74 Hz, 900 samples
    newest, checked = one[steps], 0
    for j in range(5, steps.size):
        lo, hi = steps[j], steps[j + 1] if j + 1 < steps.size else len(five)
        want = newest[j - 4:j + 1].mean(axis=0)
        assert np.allclose(five[lo:hi], want, rtol=1e-9, atol=1e-12 * big)
        checked += hi - lo
    assert checked > 800
    assert not np.allclose(five[steps[5]:], one[steps[5]:])   # the window does average


def test_the_marched_step_is_compiled_before_the_first_sample_and_before_a_switch():
    """vortex_path march: the core compiles (or loads) the step when it is built and when a
    configuration with it is prepared — off the sample path — so no sample waits for numba."""
    from npam_ros.models import vortex_march
    vortex_march._WARM.clear()
    core = EstimatorCore(EstimatorConfig(model='extended'))
    assert core.march_start_s == 0.0 and not vortex_march._WARM
    cfg, upd = core.prepare_config(EstimatorConfig(model='vortex', vortex_path='march'))
    assert len(vortex_march._WARM) == 1 and vortex_march._WARM[0] > 0.0
    core.adopt_config(cfg, upd)
    assert EstimatorCore(cfg).march_start_s == 0.0        # once per process


def test_a_new_march_window_at_run_time_keeps_the_wake_and_its_newest_corrections():
    """Reconfiguring march_window (a runtime parameter) carries the marched wake on and
    keeps the newest corrections that fit the new window."""
    from test_estimator_core import feed
    core = EstimatorCore(EstimatorConfig(model='vortex', vortex_path='march'))
    feed(core, 600)
    st = core.active.state
    marcher, recent = st.marcher, list(st.recent)
    assert st.window == 4 and len(recent) == 4
    cfg, upd = core.prepare_config(core.config.with_values({'march_window': 2}))
    core.adopt_config(cfg, upd)
    st = core.active.state
    assert st.window == 2 and st.marcher is marcher and st.recent == recent[-2:]
    n = st.steps
    feed(core, 40, start=600)
    assert core.active.state.steps > n and core.active.state.marcher is marcher
    assert len(core.active.state.recent) == 2


def test_a_new_march_periods_at_run_time_keeps_the_same_phase_history():
    """Reconfiguring march_periods carries the stored periods on: the new average uses them
    at once (here 2 of the 2 now asked for, after three periods of a repeating motion)."""
    from test_estimator_core import feed
    core = EstimatorCore(EstimatorConfig(model='vortex', vortex_path='march'))
    feed(core, 800)
    st = core.active.state
    assert st.comb.periods == 5 and st.comb.used == 2    # period 1 (the start) not stored
    times = list(st.comb.times)
    cfg, upd = core.prepare_config(core.config.with_values({'march_periods': 2}))
    core.adopt_config(cfg, upd)
    st = core.active.state
    assert st.comb.periods == 2 and st.comb.times == times
    feed(core, 40, start=800)
    assert core.active.state.comb.used == 2


@pytest.mark.parametrize('path', ['march', 'table'])
def test_the_power_file_adds_its_pitch_added_mass_gain_to_every_published_force(
        monkeypatch, path):
    """vortex_file = the shipped vortex_power.json (γ < 1): every wrench's force is the
    shipped file's plus (γ − 1) F̂_p of that sample's state and accelerations (the extended
    sampler's), exactly; the moment follows its own law."""
    from npam_ros.core.conventions import to_wing_frame
    from npam_ros.core.resources import data_file
    from npam_ros.estimator import SampleForce
    from npam_ros.estimator.updates import ExtendedSampler
    from npam_ros.models.constants import load_vortex_pitch_gain
    from npam_ros.models.unsteady import Motion, pitch_added_mass_force
    from test_estimator_core import feed
    power = str(data_file('vortex_power.json'))
    gamma = load_vortex_pitch_gain(power)
    assert 0.0 < gamma < 1.0
    seen = []
    plain = ExtendedSampler.sample

    def recorded(self, h, hdot, theta, thetadot, t=0.0):
        out = plain(self, h, hdot, theta, thetadot, t)
        seen.append((hdot, theta, thetadot, out[4]))
        return out

    monkeypatch.setattr(ExtendedSampler, 'sample', recorded)

    def run(vortex_file):
        seen.clear()
        core = EstimatorCore(EstimatorConfig(model='vortex', vortex_path=path,
                                             vortex_file=vortex_file, update_worker='inline'))
        events = feed(core, 700)
        f = np.array([e.force for e in events if isinstance(e, SampleForce)])
        tq = np.array([e.torque for e in events if isinstance(e, SampleForce)])
        return f, tq, np.array(seen), core.active

    base, tq0, states, act = run('')
    withg, tq1, states1, act_power = run(power)
    np.testing.assert_array_equal(states, states1)
    sc = act.scale
    mo = Motion(states[:, 0], np.zeros(len(states)), states[:, 1], states[:, 2], states[:, 3])
    px, pz = pitch_added_mass_force(mo, act.state.law.pivot, act.state.law.beta)
    add = np.array([to_wing_frame(x * sc.force_unit, z * sc.force_unit)
                    for x, z in zip((gamma - 1) * px, (gamma - 1) * pz)])
    np.testing.assert_allclose(withg - base, add, rtol=1e-9, atol=1e-12 * np.abs(base).max())
    assert dict(act.status())['vortex_pitch_added_mass_gain'] == '1.0'
    assert float(dict(act_power.status())['vortex_pitch_added_mass_gain']) == pytest.approx(gamma)
    assert np.abs(add).max() > 0.05 * np.abs(base).max()       # a visible change
    assert not np.allclose(tq1, tq0)


@pytest.mark.parametrize('samples', [17, 33, 100, 267])
def test_sparse_samples_are_stepped_on_the_schedule(monkeypatch, samples):
    """With fewer state samples a period than model steps (a fast wing) the marched path
    steps exactly on its schedule t0 + j T/125, one step a scheduled time, on the state
    interpolated between the two samples around it (within the cubic Hermite error of the
    true motion, rates included).  With more samples than steps (267, the bags) every step
    is at a sample, the first at or after its scheduled time."""
    import math
    from npam_ros.analysis.maneuvers import state_samples
    from npam_ros.core.kinematics import Kinematics
    from npam_ros.estimator import run_offline
    from npam_ros.models.vortex_march import CompiledMarcher
    calls = []
    plain = CompiledMarcher.step

    def recorded(self, t, h, hdot, theta, thetadot):
        calls.append((id(self), t, h, hdot, theta, thetadot))
        return plain(self, t, h, hdot, theta, thetadot)

    monkeypatch.setattr(CompiledMarcher, 'step', recorded)
    kin = Kinematics.from_degrees(theta_m_deg=10.0, phi_deg=90.0)
    cfg = EstimatorConfig(update_worker='inline', model='vortex', vortex_path='march')
    sc = cfg.scale
    run = run_offline(cfg, state_samples(kin, sc, 3 * kin.period,
                                         samples / (kin.period * sc.time_unit)))
    t_samples = run.stamps_ns * 1e-9 / sc.time_unit
    ids = [c[0] for c in calls]
    wing = max(set(ids), key=ids.count)           # not the compile-ahead marcher's steps
    t, h, hd, th, thd = np.array([c[1:] for c in calls if c[0] == wing]).T
    dt = kin.period / cfg.march_steps_per_period
    assert np.all(np.diff(t) > 0)
    assert abs(t.size - (t_samples[-1] - t_samples[0]) / dt) < 3
    if samples > cfg.march_steps_per_period:
        assert np.isin(t, t_samples).all()
        return
    # every interval one step of the schedule (the identified period differs from the
    # nominal one by 4e-5, so the spacing by as much)
    np.testing.assert_allclose(np.diff(t[1:]), dt, rtol=1e-4)
    tol = 2.0 * (2 * math.pi / samples) ** 4 / 384        # Hermite error of n a period
    late = t > t_samples[1]
    assert np.abs(h - kin.plunge(t))[late].max() < tol * kin.h0
    assert np.abs(th - kin.pitch(t))[late].max() < tol * kin.theta0
    rate_tol = 8.0 * (2 * math.pi / samples) ** 3 / 72
    assert np.abs(hd - kin.plunge_rate(t))[late].max() < rate_tol * kin.k * kin.h0
    assert np.abs(thd - kin.pitch_rate(t))[late].max() < rate_tol * kin.k * kin.theta0


def test_a_new_marcher_starts_a_new_wake_and_schedule():
    """A change of what the marcher is built from (here the merge distance) gives the next
    update a fresh marcher, and the sampler uses it: a new wake, its steps counted from 0;
    an update that changes nothing of it continues the same marcher and its steps."""
    from test_estimator_core import feed
    core = EstimatorCore(EstimatorConfig(model='vortex', vortex_path='march',
                                         update_worker='inline'))
    feed(core, 600)
    first = core.active.state
    assert first.marcher is core._marcher[1] and first.steps > 200
    feed(core, 300, start=600)
    same = core.active.state
    assert same is not first and same.marcher is first.marcher and same.steps > first.steps
    core.set_config(core.config.with_values({'march_merge_distance': 1.5}))
    feed(core, 5, start=900)
    fresh = core.active.state
    assert fresh.marcher is core._marcher[1] and fresh.marcher is not first.marcher
    assert 1 <= fresh.steps <= 5


@pytest.mark.parametrize('change, same', [(1.02, True), (1.10, False)])
def test_a_measured_u_inf_keeps_the_marched_wake_and_its_clock(monkeypatch, change, same):
    """u_inf from the topic, changed mid-run: t̂ goes on without a jump (each step one
    scheduled interval of the new time unit later), and the wake carries on when U∞ moved
    by no more than MARCH_U_TOLERANCE (here 2 %), a new one starts when it moved more
    (10 %)."""
    from npam_ros.estimator.core import MARCH_U_TOLERANCE
    from npam_ros.models.vortex_march import CompiledMarcher
    from test_estimator_core import feed
    times = []
    plain = CompiledMarcher.step

    def recorded(self, t, *state):
        times.append((id(self), t))
        return plain(self, t, *state)

    monkeypatch.setattr(CompiledMarcher, 'step', recorded)
    core = EstimatorCore(EstimatorConfig(model='vortex', vortex_path='march',
                                         update_worker='inline', u_inf_source='topic',
                                         u_inf_timeout=3600.0), clock=lambda: 0.0)
    core.set_u_inf(0.5)
    feed(core, 800)
    before = core.active.state.marcher
    t_before = [t for i, t in times if i == id(before)][-1]
    core.set_u_inf(0.5 * change)
    feed(core, 600, start=800)
    assert core.active.scale.u_inf == pytest.approx(0.5 * change)
    after = core.active.state.marcher
    assert (after is before) == same == (abs(change - 1) <= MARCH_U_TOLERANCE)
    mine = np.array([t for i, t in times if i == id(after)])
    if same:        # the same clock: no jump where the time unit changed
        gaps = np.diff(mine[mine > t_before - 1.0])
        assert gaps.max() < 1.5 * 2 * math.pi / (2 * math.pi * 3.74 * 0.06 / change) / 125
    else:           # a new wake, from the change on
        assert mine.min() >= t_before and core.active.state.steps < 600
