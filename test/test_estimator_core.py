"""The estimator's ROS-free core: updates, per-sample forces, strokes, config."""

from concurrent.futures import Future, ThreadPoolExecutor
import math

import numpy as np
import pytest

from npam_ros.models.cases import nearest_case, thesis_case
from npam_ros.core.units import KinematicsSI, Scale
from npam_ros.core.conventions import to_wing_frame
from npam_ros.estimator import (check_parameter, compute_update, EstimatorConfig, EstimatorCore,
                                Fault, joint_values, PARAMETERS, run_offline, SampleForce,
                                StrokeMean, UpdateApplied)
from npam_ros.models.npam import predict

W = 2 * math.pi * 3.74
T0_NS = 1_765_000_000_000_000_000  # an epoch-like origin


def feed(core, n, freq=3.74, h0=0.03, theta_m=math.radians(10), theta0=math.radians(30),
         phi=math.radians(90), psi=0.4, start=0):
    """Feed ``n`` samples at 1 kHz of the thesis motion; return the events."""
    w = 2 * math.pi * freq
    events = []
    for i in range(start, start + n):
        tau = i * 1e-3
        ns = T0_NS + i * 1_000_000
        events += core.add_plunge(ns, h0 * math.sin(w * tau + psi),
                                  w * h0 * math.cos(w * tau + psi))
        events += core.add_pitch(ns, theta_m + theta0 * math.sin(w * tau + psi + phi),
                                 w * theta0 * math.cos(w * tau + psi + phi))
    return events


def samples(n, start=0, psi=0.4):
    i = np.arange(start, start + n)
    tau = i * 1e-3
    return (T0_NS + i * 1_000_000, W * 0.03 * np.cos(W * tau + psi),
            math.radians(10) + math.radians(30) * np.sin(W * tau + psi + math.pi / 2))


def test_nominal_update_is_the_library_prediction():
    cfg = EstimatorConfig()
    core = EstimatorCore(cfg)
    scale = Scale(0.03, 0.1, 1.2, 0.5, 0.25)
    kin = KinematicsSI(0.03, 3.74, math.radians(10), math.radians(30),
                       math.radians(90)).to_hat(scale)
    res = predict(kin, thesis_case('1003').coefficients, option=2)
    upd = core.update
    assert upd.source == 'nominal' and upd.converged and upd.case == 'case:1003'
    assert upd.k == pytest.approx(1.41, abs=1e-3)
    # Option 2 means, N, in the wing frame (thrust = -Fx_model)
    unit = 1.2 * 0.5 ** 2 * 0.03 * 0.1
    assert upd.mean_force_x == pytest.approx(-res.mean_fx * unit, rel=1e-12)
    assert upd.mean_force_z == pytest.approx(res.mean_fz * unit, rel=1e-12)
    # the Option 1 defaults are those means
    assert cfg.mean_force_x == pytest.approx(upd.mean_force_x, rel=1e-9)
    assert cfg.mean_force_z == pytest.approx(upd.mean_force_z, rel=1e-9)
    ns, hd, th = samples(100)
    events = feed(core, 100)
    forces = [e for e in events if isinstance(e, SampleForce)]
    assert [f.stamp_ns for f in forces] == list(ns)
    fx, fz, _ = res.state.force(hd / 0.5, th)
    got = np.array([f.force for f in forces])
    np.testing.assert_allclose(got[:, 0], -fx * unit, rtol=1e-12)
    np.testing.assert_allclose(got[:, 2], fz * unit, rtol=1e-12)
    assert np.all(got[:, 1] == 0.0)


@pytest.mark.parametrize('update_at', ['next_stroke', 'delay'])
def test_stroke_means_updates_and_identified_kinematics(update_at):
    core = EstimatorCore(EstimatorConfig(update_at=update_at))
    events = feed(core, 1200)
    forces = {e.stamp_ns: e.force for e in events if isinstance(e, SampleForce)}
    strokes = [e for e in events if isinstance(e, StrokeMean)]
    updates = [e for e in events if isinstance(e, UpdateApplied)]
    assert len(forces) == 1200
    # 1.2 s at 3.74 Hz: 8.98 strokes from psi = 0.4 -> 9 reversals, 8 complete strokes
    assert len(strokes) == 8 and [s.index for s in strokes] == list(range(1, 9))
    ordered = sorted(forces)
    for prev, s in zip(strokes, strokes[1:]):
        inside = [forces[t] for t in ordered if prev.stamp_ns < t <= s.stamp_ns]
        assert s.samples == len(inside)
        # time-weighted: the trapezoid from the previous stroke's end sample to this one
        edges = [t for t in ordered if prev.stamp_ns <= t <= s.stamp_ns]
        for i in (0, 2):
            rel = (np.array(edges, dtype=np.int64) - edges[0]).astype(float)  # exact in ns
            integral = np.trapezoid([forces[t][i] for t in edges], rel)
            assert s.force[i] == pytest.approx(integral / (s.stamp_ns - prev.stamp_ns),
                                               rel=1e-12)
        assert s.duration_ns == s.stamp_ns - prev.stamp_ns and s.gap_ns == 1_000_000
    # an update per stroke end once a full period exists, applied update_delay later
    # (delay) or at the following stroke end (next_stroke)
    if update_at == 'delay':
        assert len(updates) == 7
        applied = [s.stamp_ns + 50_000_000 for s in strokes[1:]]  # update_delay
    else:
        assert len(updates) == 6
        applied = [s.stamp_ns for s in strokes[2:]]
    for s, u, at in zip(strokes[1:], updates, applied):
        assert u.stamp_ns == at and u.update.stamp_ns == s.stamp_ns  # computed at s
        assert u.update.source == 'identified' and u.update.converged
        kin = u.update.kinematics
        assert kin.frequency == pytest.approx(3.74, rel=1e-6)
        assert kin.h0 == pytest.approx(0.03, rel=1e-6)
        assert kin.theta_m == pytest.approx(math.radians(10), abs=1e-6)
        assert kin.theta0 == pytest.approx(math.radians(30), rel=1e-6)
        assert kin.phi == pytest.approx(math.radians(90), abs=1e-6)
        assert u.update.in_envelope and u.update.near_thesis_kinematics
    # every sample's force is the library's force with the update in effect at its stamp
    hist = list(core.history)
    ns, hd, th = samples(1200)
    for t, h, a in zip(ns, hd, th):
        upd = [u for s, u in hist if s <= t][-1]
        sc = upd.scale
        fx, fz, _ = upd.state.state.force(np.array([h / sc.u_inf]), np.array([a]))
        assert forces[t][0] == pytest.approx(-fx[0] * sc.force_unit, rel=1e-12)
        assert forces[t][2] == pytest.approx(fz[0] * sc.force_unit, rel=1e-12)


def test_worker_thread_gives_the_same_outputs_as_inline():
    """Updates computed in time (the worker idle every 20 ms of samples, as at 1 kHz)."""
    inline = feed(EstimatorCore(EstimatorConfig()), 800)
    with ThreadPoolExecutor(1) as pool:
        core, threaded = EstimatorCore(EstimatorConfig(), pool.submit), []
        for start in range(0, 800, 20):
            threaded += feed(core, 20, start=start)
            pool.submit(int).result()           # what 20 ms of real time gives the worker
    a = [(e.stamp_ns, e.force) for e in inline if isinstance(e, (SampleForce, StrokeMean))]
    b = [(e.stamp_ns, e.force) for e in threaded if isinstance(e, (SampleForce, StrokeMean))]
    assert a == b and len(a) > 800
    assert core.late_updates == 0


def test_a_stalled_worker_never_stalls_the_samples():
    """The worker stops: every sample still gets its wrench from the update in use, the
    late update and the skipped ones are faults; once it runs again the late update is
    applied at the next sample and updates resume."""
    held = []

    def stalled(fn, *args):
        fut = Future()
        held.append((fut, fn, args))
        return fut
    core = EstimatorCore(EstimatorConfig(), stalled)
    events = feed(core, 1600)
    forces = [e for e in events if isinstance(e, SampleForce)]
    assert len(forces) == 1600 and core.active.source == 'nominal'
    keys = [e.key for e in events if isinstance(e, Fault)]
    assert keys.count('update.late') == 1 and keys.count('update.skipped') >= 6
    assert len(held) == 1 and core.late_updates == 1
    fut, fn, args = held[0]
    fut.set_result(fn(*args))                   # the worker comes back
    more = feed(core, 10, start=1600)
    applied = [e for e in more if isinstance(e, UpdateApplied)]
    assert len(applied) == 1 and applied[0].stamp_ns == T0_NS + 1600 * 1_000_000
    assert applied[0].update.source == 'identified'
    feed(core, 400, start=1610)
    assert len(held) == 2                       # a new request once the worker is free


def test_option1_reproduces_the_input_mean_thrust():
    cfg = EstimatorConfig(option=1, mean_force_x=2.0e-4, mean_force_z=3.0e-4)
    upd = EstimatorCore(cfg).update
    assert upd.converged and upd.cl0 is not None
    # eq. 2.43: C_L0 is chosen so the output mean x-force equals the input one
    assert upd.mean_force_x == pytest.approx(2.0e-4, rel=1e-9)


def test_table_source_takes_the_nearest_case():
    cfg = EstimatorConfig(coefficient_source='table', nominal_theta_m=math.radians(19),
                          nominal_phi=math.radians(52))
    upd = EstimatorCore(cfg).update
    assert upd.case == 'table:2001' == 'table:' + nearest_case(cfg.nominal_theta_m,
                                                               cfg.nominal_phi).name
    assert not upd.in_envelope and upd.near_thesis_kinematics
    # twice the frequency: k = 2.82, far from the thesis's 1.41
    fast = EstimatorCore(EstimatorConfig(nominal_frequency=7.48)).update
    assert fast.in_envelope and not fast.near_thesis_kinematics
    assert dict(fast.status())['near_thesis_kinematics'] == 'false'


def test_model_failure_is_reported_not_raised():
    kin = KinematicsSI(0.03, 3.74, 0.1, 0.5, 1.5)
    upd = compute_update(EstimatorConfig(max_iterations=1), kin)
    assert upd.state is None and not upd.converged
    assert upd.error.startswith('ConvergenceError: Option 2 did not converge')


@pytest.mark.parametrize('name, value, reason', [
    ('chord', -0.03, 'chord = -0.03 m is invalid: allowed [1e-06, 100] m'),
    ('rho', 0.0, 'rho = 0 kg/m^3 is invalid: allowed [1e-06, 2000] kg/m^3'),
    ('case', '9999', "case = '9999' is invalid: allowed one of 0000, 0001"),
    ('e_model', 'linear', "e_model = 'linear' is invalid: allowed one of constant, parabolic"),
    ('tolerance', 0.0, 'tolerance = 0 is invalid: allowed [1e-14, 0.01]'),
    ('option', 3, 'option = 3 is invalid: allowed [1, 2]'),
    ('u_inf', math.nan, 'u_inf = nan m/s is invalid'),
    ('chord', 'wide', "chord = 'wide' is invalid: allowed a value of type float"),
])
def test_invalid_parameters_have_reasons(name, value, reason):
    assert reason in check_parameter(name, value)
    with pytest.raises(ValueError) as exc:
        EstimatorConfig().with_values({name: value})
    assert reason in str(exc.value)


def test_defaults_are_valid_and_cross_checked():
    cfg = EstimatorConfig().validate()
    assert all(check_parameter(p.name, getattr(cfg, p.name)) is None for p in PARAMETERS)
    assert EstimatorConfig().with_values({'case': 2005}).case == '2005'
    assert EstimatorConfig().with_values({'chord': 1}).chord == 1.0
    with pytest.raises(ValueError, match='explicit coefficients are invalid: cl_pos'):
        EstimatorConfig().with_values({'coefficient_source': 'explicit', 'cl_pos': 0.0})


def test_rejected_samples_and_u_inf():
    now = [0.0]
    core = EstimatorCore(EstimatorConfig(u_inf_source='topic'), clock=lambda: now[0])
    ev = core.add_plunge(T0_NS, math.nan, 0.0)
    assert ev == [Fault('plunge.position', 'plunge.position = nan is invalid: allowed a '
                        'finite number; sample dropped')]
    assert core.set_u_inf(-1.0)[0].message.startswith('u_inf (topic) = -1.0 m/s is invalid')
    assert core.current_u_inf() == (0.5, 'parameter (u_inf topic silent)')
    assert core.set_u_inf(0.7) == [] and core.current_u_inf() == (0.7, 'topic')
    now[0] = 1.5  # older than u_inf_timeout = 1 s
    assert core.current_u_inf() == (0.5, 'parameter (u_inf topic silent)')


def test_joint_values_names_the_field():
    assert joint_values(['a', 'pitch'], [1.0, 2.0], [3.0, 4.0], 'pitch', 't') == (2.0, 4.0)
    with pytest.raises(ValueError, match=r"t.name = \['a'\] is invalid: allowed a list "
                       r"containing 'pitch'"):
        joint_values(['a'], [1.0], [1.0], 'pitch', 't')
    with pytest.raises(ValueError, match='t.velocity length = 1 is invalid'):
        joint_values(['a', 'pitch'], [1.0, 2.0], [1.0], 'pitch', 't')


def test_wing_frame_is_rep103():
    # model x is downstream; the wing frame's x is forward: thrust (Fx_model < 0) is +x
    assert to_wing_frame(-1.0, 2.0) == (1.0, 0.0, 2.0)


def test_bag_loop_restarts_strokes_and_keeps_estimating():
    core = EstimatorCore(EstimatorConfig())
    first = feed(core, 1200)
    again = feed(core, 1200)  # the same stamps again: a bag loop
    faults = [e for e in again if isinstance(e, Fault)]
    assert faults[0].key == 'stamp.reset' and 'jumped back by 1.199 s' in faults[0].message
    f1 = [e for e in first if isinstance(e, SampleForce)]
    f2 = [e for e in again if isinstance(e, SampleForce)]
    assert len(f2) == 1200 and [e.stamp_ns for e in f2] == [e.stamp_ns for e in f1]
    # after the restart the strokes are counted afresh and updates resume
    s2 = [e for e in again if isinstance(e, StrokeMean)]
    assert [s.index for s in s2] == list(range(1, 9))
    u2 = [e for e in again if isinstance(e, UpdateApplied) and e.update.source == 'identified']
    assert len(u2) >= 7


def test_run_offline_matches_the_streaming_core():
    core = EstimatorCore(EstimatorConfig())
    events = feed(core, 900)
    stream = []
    for i in range(900):
        ns = T0_NS + i * 1_000_000
        tau = i * 1e-3
        stream.append(('pitch', ns, math.radians(10) + math.radians(30) * math.sin(
            W * tau + 0.4 + math.radians(90)), W * math.radians(30) * math.cos(
            W * tau + 0.4 + math.radians(90))))  # pitch first this time: order-independent
        stream.append(('plunge', ns, 0.03 * math.sin(W * tau + 0.4),
                       W * 0.03 * math.cos(W * tau + 0.4)))
    run = run_offline(EstimatorConfig(), stream)
    forces = [e for e in events if isinstance(e, SampleForce)]
    assert run.stamps_ns.tolist() == [e.stamp_ns for e in forces]
    np.testing.assert_array_equal(run.forces, np.array([e.force for e in forces]))
    assert [s.force for s in run.strokes] == [e.force for e in events
                                              if isinstance(e, StrokeMean)]
    assert run.updates[0].update.source == 'nominal' and len(run.updates) >= 4
    with pytest.raises(ValueError, match="joint = 'yaw' is invalid"):
        run_offline(EstimatorConfig(), [('yaw', 0, 0.0, 0.0)])


def test_a_crashing_update_is_a_fault_and_estimation_goes_on():
    def broken(fn, *args):
        fut = Future()
        fut.set_exception(RuntimeError('worker died'))
        return fut
    core = EstimatorCore(EstimatorConfig(), broken)
    events = feed(core, 900)
    faults = [e for e in events if isinstance(e, Fault)]
    assert faults and all(f.message == 'update failed: RuntimeError: worker died; keeping the '
                          'previous update' and f.level == 'ERROR' for f in faults)
    assert len([e for e in events if isinstance(e, SampleForce)]) == 900
    assert core.active.source == 'nominal'


def test_pause_and_one_stream_stopping_then_estimates_resume():
    core = EstimatorCore(EstimatorConfig())
    feed(core, 900)
    before = core.active
    assert before.source == 'identified'
    # the pitch stream stops for 0.4 s: plunge samples go unpaired, nothing piles up
    w = 2 * math.pi * 3.74
    alone = []
    for i in range(900, 1300):
        tau = i * 1e-3
        alone += core.add_plunge(T0_NS + i * 1_000_000, 0.03 * math.sin(w * tau + 0.4),
                                 w * 0.03 * math.cos(w * tau + 0.4))
    assert core.pairer.pending <= 501 and len(core.pairer._pitch) <= 1
    silent = [e for e in alone if isinstance(e, Fault)]
    assert [e.key for e in silent] == ['pitch.silent']  # 0.25 s of plunge stamps without pitch
    assert silent[0].message.startswith('pitch stream silent: its newest stamp is 0.251 s '
                                        'behind the plunge stamp')
    # both streams come back 5 s later (a pause) with another phase
    events = feed(core, 1200, start=6300, psi=2.0)
    forces = [e for e in events if isinstance(e, SampleForce)]
    assert len(forces) == 1200
    faults = [e for e in events if isinstance(e, Fault)]
    assert [e.key for e in faults] == ['plunge.dropout', 'pairing', 'pitch.dropout', 'stamp.gap']
    # the pause counts as lost samples of both streams (stamps at the stream's cadence)
    assert core.lost == {'plunge': 5000, 'pitch': 5400}
    assert '5000 sample(s) lost' in faults[0].message
    # the 400 plunge samples that waited for pitch are dropped as unpaired, and said so
    assert faults[1].message.startswith('400 plunge sample(s) unpaired (total 400): no pitch '
                                        'sample within pairing_tolerance = 0.002 s')
    assert 'jumped forward by 5.401 s: allowed <= 1 s' in faults[3].message
    ups = [e.update for e in events if isinstance(e, UpdateApplied)]
    assert ups and ups[-1].source == 'identified'
    assert ups[-1].kinematics.frequency == pytest.approx(3.74, rel=1e-6)


def test_no_plunge_motion_keeps_the_nominal_update():
    core = EstimatorCore(EstimatorConfig())
    events = feed(core, 1500, h0=1e-5)  # |hdot| <= 2.3e-4 m/s, inside the 0.01 m/s band
    assert not [e for e in events if isinstance(e, (StrokeMean, UpdateApplied))]
    assert core.active.source == 'nominal'
    assert len([e for e in events if isinstance(e, SampleForce)]) == 1500


def test_docs_parameter_table_is_the_declared_parameters():
    """docs/ros_interface.md embeds :func:`parameter_table` verbatim (no drift)."""
    from pathlib import Path
    from npam_ros.estimator import parameter_table
    doc = (Path(__file__).resolve().parent.parent / 'docs' / 'ros_interface.md').read_text()
    table = parameter_table()
    assert len(table) == len(PARAMETERS) + 2
    assert '\n'.join(table) in doc


def test_stroke_window_keeps_every_nanosecond_of_the_stamps():
    """Absolute stamps (~1.7e18 ns) exceed a float's 53-bit mantissa; relative ones do not."""
    from npam_ros.estimator import stroke_window
    t0 = 1_700_000_000_123_456_789
    rows = [(t0 + 1_000_001 * i + (i % 3), 0.01 * i, -0.2 * i, 0.3 + i, 0.4 - i)
            for i in range(540)]
    w = stroke_window(rows)
    assert w.shape == (540, 5) and w.dtype == np.float64
    np.testing.assert_array_equal(w[:, 0], [1_000_001 * i + (i % 3) for i in range(540)])
    np.testing.assert_array_equal(w[:, 1:], np.array([r[1:] for r in rows]))
    assert float(t0 + 1) == float(t0)   # why: the absolute stamp would lose the nanoseconds


def test_config_file_and_configuration_are_the_parameter_table():
    """config/estimator.yaml is ``npam params-file``; EstimatorConfig has the spec's fields."""
    from dataclasses import fields
    from pathlib import Path
    import yaml
    from npam_ros.estimator import params_yaml
    text = (Path(__file__).resolve().parent.parent / 'config' / 'estimator.yaml').read_text()
    assert text == params_yaml()
    values = yaml.safe_load(text)['/**']['ros__parameters']
    assert list(values) == [p.name for p in PARAMETERS]
    for p in PARAMETERS:
        assert values[p.name] == p.default and type(values[p.name]) is type(p.default), p.name
    cfg = EstimatorConfig()
    assert [(f.name, f.type, f.default) for f in fields(cfg)] == [
        (p.name, type(p.default), p.default) for p in PARAMETERS]


@pytest.mark.slow
def test_outlier_stamps_never_hold_the_estimator_on_nominal_kinematics():
    """Zero stamps every 0.25 s (uninitialised headers): each is one fault, every good
    sample gets its wrench and the kinematics are identified as without them."""
    core, ref = EstimatorCore(EstimatorConfig()), EstimatorCore(EstimatorConfig())
    w = 2 * math.pi * 3.74
    events, clean = [], feed(ref, 4000)
    for i in range(4000):
        tau, ns = i * 1e-3, T0_NS + i * 1_000_000
        if i % 250 == 100:
            events += core.add_plunge(0, 0.0, 0.0)
        events += core.add_plunge(ns, 0.03 * math.sin(w * tau + 0.4),
                                  w * 0.03 * math.cos(w * tau + 0.4))
        events += core.add_pitch(ns, math.radians(10) + math.radians(30) * math.sin(
            w * tau + 0.4 + math.pi / 2), w * math.radians(30) * math.cos(w * tau + 0.4
                                                                          + math.pi / 2))
    faults = [e for e in events if isinstance(e, Fault)]
    assert {f.key for f in faults} == {'plunge.stamp_outlier'} and len(faults) == 16
    got = [(e.stamp_ns, e.force) for e in events if isinstance(e, SampleForce)]
    assert got == [(e.stamp_ns, e.force) for e in clean if isinstance(e, SampleForce)]
    assert core.active.source == 'identified'


@pytest.mark.parametrize('gap_ms', [20, 40])
@pytest.mark.parametrize('start', [640, 670, 700, 730, 760])
def test_a_dropout_mid_stroke_is_bridged_in_time_and_flagged(gap_ms, start):
    """A 20 or 40 ms dropout in a 134 ms stroke, wherever it falls: the time-weighted
    mean thrust errs by at most a third of what the samples' plain mean does (−83 % …
    +41 % here), Cz by at most 4 % for 20 ms; a ``stroke.gap`` fault names the gap."""
    full, core = EstimatorCore(EstimatorConfig()), EstimatorCore(EstimatorConfig())
    ref = {e.index: e for e in feed(full, 1200) if isinstance(e, StrokeMean)}
    events = feed(core, start) + feed(core, 1200 - start - gap_ms, start=start + gap_ms)
    got = [e for e in events if isinstance(e, StrokeMean)]
    gapped = [g for g in got if g.gap_ns > 1_500_000]
    assert len(gapped) == 1 and gapped[0].gap_ns == (gap_ms + 1) * 1_000_000
    g = gapped[0]
    want = ref[g.index]
    forces = [e for e in events if isinstance(e, SampleForce)]
    prev = next(r for r in got if r.index == g.index - 1)
    plain = np.mean([e.force for e in forces if prev.stamp_ns < e.stamp_ns <= g.stamp_ns],
                    axis=0)
    assert abs(g.force[0] - want.force[0]) <= abs(plain[0] - want.force[0]) / 3
    if gap_ms == 20:
        assert g.force[2] == pytest.approx(want.force[2], rel=0.04)
    faults = [e for e in events if isinstance(e, Fault) and e.key == 'stroke.gap']
    assert len(faults) == 1 and f'gap = {gap_ms + 1} ms' in faults[0].message


def test_health_names_a_stream_never_seen_silence_and_state_without_wrenches():
    """The core's health: WARN for a stream never seen or silent past the timeout, ERROR
    when state arrives but no wrench comes (here: no update can be computed)."""
    now = [0.0]
    core = EstimatorCore(EstimatorConfig(), clock=lambda: now[0])
    assert core.health(1.0) == ('OK', [])
    now[0] = 1.5
    level, problems = core.health(1.0)
    assert level == 'WARN' and len(problems) == 2 and 'plunge stream never received' in \
        problems[0]
    for i in range(1000):                        # pitch only: no pairs, no wrenches
        now[0] = 1.5 + i * 1e-3
        core.add_pitch(T0_NS + i * 1_000_000, 0.1, 0.0)
    now[0] = 2.6
    level, problems = core.health(1.0)
    assert level == 'ERROR' and any('never received' in p for p in problems)
    assert any('state arrives but no wrench for 2.6 s' in p for p in problems)
    feed(core, 500, start=1000)                  # both streams: wrenches again
    level, problems = core.health(1.0)
    assert level == 'OK' and core.samples_without_wrench == 0
    now[0] = 5.0                                 # everything stops
    level, problems = core.health(1.0)
    assert level == 'WARN' and all('silent for 2.4 s' in p for p in problems)


@pytest.mark.parametrize('name, value, reason', [
    ('frame_id', 'w' * 100_000, 'frame_id = \'wwwwwwwwwwwwwwwwwwwwwwww\'… (100000 characters) is '
                                'invalid: allowed at most 256 characters'),
    ('frame_id', 'my wing', "frame_id = 'my wing' is invalid: allowed a non-empty name"),
    ('plunge_joint', '', "plunge_joint = '' is invalid: allowed a non-empty name"),
    ('extended_file', '/nonexistent.json', "extended_file = '/nonexistent.json' is invalid"),
    ('vortex_file', '/nonexistent.json', "vortex_file = '/nonexistent.json' is invalid")])
def test_strings_have_sane_limits_and_files_are_checked_when_set(name, value, reason):
    """Whatever the model: a 100 000-character frame_id, a name with a space, a missing file."""
    with pytest.raises(ValueError) as err:
        EstimatorConfig().with_values({name: value})
    assert str(err.value).startswith(reason) and err.value.field == name
