"""The estimator's whole wrench: the pitching moment as torque, stroke means, power, efficiency.

Independent expectations: the sign of a lift ahead of or behind the pivot
(statics), the library's vectorised moment of each model (NPAM's
centre-of-pressure extension, the extended model's ``wrench``, the vortex
model's moment law on its periodic force), the trapezoid of ``P = −(F·e_p ḣ +
M θ̇)`` over the published samples and ``η = T̄ U∞ / P̄``.
"""

from dataclasses import replace
import math

import numpy as np
import pytest

from npam_ros.core.conventions import power_coefficient
from npam_ros.core.units import KinematicsSI, Scale
from npam_ros.estimator import EstimatorConfig, EstimatorCore, run_offline, SampleForce, \
    StrokeMean
from npam_ros.estimator.updates import npam_centre_of_pressure, NpamSampler
from npam_ros.models.constants import load_extended, load_vortex_moment, save_extended
from npam_ros.models.moment import npam_cop
from npam_ros.models.unsteady import ExtendedConstants, force_law_moment, moment_basis, \
    Motion, motion_basis, ScalarMomentLaw, Terms

SCALE = Scale(0.03, 0.1, 1.2, 0.5, 0.25)
NOMINAL = KinematicsSI(0.03, 3.74, math.radians(10), math.radians(30), math.radians(90))
T0_NS = 1_765_000_000_000_000_000


def stream(n, kin=NOMINAL, psi=0.4, rate=1000.0, scale=SCALE):
    """Samples of the thesis motion: stamps [ns], h, ḣ, θ, θ̇ (SI) and t̂ of each."""
    w = 2 * math.pi * kin.frequency
    tau = np.arange(n) / rate
    ph = w * tau + psi
    stamps = T0_NS + np.round(tau * 1e9).astype(np.int64)
    h, hd = kin.h0 * np.sin(ph), w * kin.h0 * np.cos(ph)
    th = kin.theta_m + kin.theta0 * np.sin(ph + kin.phi)
    thd = w * kin.theta0 * np.cos(ph + kin.phi)
    return stamps, h, hd, th, thd, ph / kin.to_hat(scale).k


def samples_of(stamps, h, hd, th, thd):
    for i in range(len(stamps)):
        yield 'plunge', int(stamps[i]), float(h[i]), float(hd[i])
        yield 'pitch', int(stamps[i]), float(th[i]), float(thd[i])


def feed(core, n, **kw):
    stamps, h, hd, th, thd, t_hat = stream(n, **kw)
    events = []
    for i in range(n):
        events += core.add_plunge(int(stamps[i]), float(h[i]), float(hd[i]))
        events += core.add_pitch(int(stamps[i]), float(th[i]), float(thd[i]))
    return stamps, t_hat, events


@pytest.mark.parametrize('model', ['npam', 'extended'])
def test_a_nose_up_moment_is_a_negative_torque_y(model):
    """A wing held nose up makes lift; ahead of a trailing-edge pivot it pitches the nose up.

    Statics: the normal force (up, θ > 0) acts between the leading edge and
    mid-chord, so about a pivot at the trailing edge its moment is nose up
    (REP-103: torque.y < 0), about a pivot at the leading edge nose down
    (torque.y > 0).
    """
    torque = {}
    for pivot in (0.0, 1.0):
        cfg = EstimatorConfig(model=model, pivot=pivot)
        n = 300
        stamps = T0_NS + np.arange(n) * 1_000_000
        run = run_offline(cfg, samples_of(stamps, np.zeros(n), np.zeros(n), np.full(n, 0.3),
                                          np.zeros(n)))
        assert len(run.forces) == n and not run.faults
        assert np.all(run.forces[:, 2] > 0.0)               # lift up
        assert np.all(run.torques[:, 0] == 0.0) and np.all(run.torques[:, 2] == 0.0)
        torque[pivot] = run.torques[:, 1]
    assert np.all(torque[1.0] < 0.0) and np.all(torque[0.0] > 0.0)


def test_npam_moment_is_its_centre_of_pressure_extension():
    """NPAM (default, case 1003): ``M = (x_p − x_cp±) F·e_n`` with the shipped row of 1003."""
    cfg = EstimatorConfig()
    stamps, h, hd, th, thd, _ = stream(150)      # before the first stroke update
    run = run_offline(cfg, samples_of(stamps, h, hd, th, thd))
    assert len(run.forces) == 150
    cop = npam_cop('1003')
    assert npam_centre_of_pressure('case:1003') == cop
    core = EstimatorCore(cfg)
    state = core.active.state
    assert isinstance(state, NpamSampler)
    fx = -run.forces[:, 0] / SCALE.force_unit       # model frame, F̂
    fz = run.forces[:, 2] / SCALE.force_unit
    _, _, alpha = state.state.force(hd / SCALE.u_inf, th)
    xcp = np.where(alpha >= 0.0, cop.xcp_pos, cop.xcp_neg)
    m = (0.25 - xcp) * (fx * np.sin(th) + fz * np.cos(th))
    assert np.any(alpha >= 0.0) and np.any(alpha < 0.0)     # both centres are used
    np.testing.assert_allclose(run.torques[:, 1], -m * SCALE.moment_unit, rtol=1e-9,
                               atol=1e-18)
    # explicit constants take the mean of the shipped table
    mean = npam_centre_of_pressure('explicit')
    assert (mean.xcp_pos, mean.xcp_neg) == pytest.approx((0.36322, 0.34896), abs=1e-5)


def test_extended_moment_equals_the_library_wrench(tmp_path):
    """No Wagner lag: each torque is the library's moment of the exact motion (moment_basis)."""
    consts = ExtendedConstants(cl_pos=0.5, cl_neg=0.5, cl_sin=2.9, cd0=0.0, cd2=2.3,
                               g_am_moment=0.6, xcp0=0.31, xcp_sep=0.15)
    terms = Terms(added_mass=True, rotational=True, sine_lift=True)
    base = load_extended().model
    path = str(tmp_path / 'ext.json')
    save_extended(path, 'test', replace(base, terms=terms, constants=consts), ['x'], {})
    core = EstimatorCore(EstimatorConfig(model='extended', extended_file=path))
    stamps, t_hat, events = feed(core, 120)
    got = np.array([e.torque for e in events if isinstance(e, SampleForce)])
    kin = NOMINAL.to_hat(SCALE)
    model = load_extended(path).model
    iv = core.active.state.state.induced
    motion = Motion.from_kinematics(kin, t_hat)
    basis = motion_basis(motion, terms, iv, 0.25, cell_average=False)
    fx = sum(getattr(consts, k) * b[0] for k, b in basis.items())
    fz = sum(getattr(consts, k) * b[1] for k, b in basis.items())
    fx_c, fz_c = fx - consts.g_am * basis['g_am'][0], fz - consts.g_am * basis['g_am'][1]
    mb = moment_basis(motion, model.terms, iv, fx_c, fz_c, 0.25)
    m = sum(b if k == 'fixed' else getattr(consts, k) * b for k, b in mb.items())
    np.testing.assert_allclose(got[:, 1], -m * SCALE.moment_unit, rtol=1e-9, atol=1e-18)
    assert np.ptp(got[:, 1]) > 0.1 * np.abs(got[:, 1]).max()


def test_scalar_moment_law_is_the_vectorised_one():
    """:class:`ScalarMomentLaw` = :func:`force_law_moment` sample by sample (any β, law)."""
    from npam_ros.models.moment import MomentLaw
    rng = np.random.default_rng(3)
    n = 40
    motion = Motion(rng.uniform(-1, 1, n), rng.uniform(-2, 2, n), rng.uniform(-0.8, 0.8, n),
                    rng.uniform(-1, 1, n), rng.uniform(-2, 2, n))
    fx, fz = rng.uniform(-1, 1, n), rng.uniform(-2, 2, n)
    for law, pivot, beta in ((MomentLaw(0.29, 0.16, 0.0, 'sin2'), 0.25, 0.0),
                             (MomentLaw(0.3, 0.1, 0.7, 'abs_sin'), 0.4, 0.2)):
        want = force_law_moment(motion, fx, fz, law, pivot, beta)
        s = ScalarMomentLaw(law, pivot, beta)
        got = [s.moment(fx[i], fz[i], motion.hdot[i], motion.hddot[i], motion.theta[i],
                        motion.thetadot[i], motion.thetaddot[i]) for i in range(n)]
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-14)


def test_vortex_table_moment_is_the_moment_law_on_the_vortex_period():
    """``model = vortex`` (table): the torque is the shipped moment law on the vortex force.

    The offline twin: :func:`force_law_moment` of the table's own periodic
    vortex force on the identified motion; within 1 % of the moment's
    peak-to-peak (the force itself agrees within 0.5 %,
    test_estimator_vortex.py).
    """
    core = EstimatorCore(EstimatorConfig(model='vortex', vortex_path='table',
                                         update_worker='inline'))
    n_per = int(round(1000 / NOMINAL.frequency))
    stamps, t_hat, events = feed(core, 10 * n_per)
    state = core.active.state
    tab = state.table
    kin = core.active.kinematics.to_hat(SCALE)
    law = load_vortex_moment()
    assert law is not None and state.law.lever == pytest.approx(0.25 - law.xcp0)
    torque = {e.stamp_ns: e.torque[1] for e in events if isinstance(e, SampleForce)}
    late = stamps[-n_per:]
    got = np.array([torque[int(s)] for s in late]) / SCALE.moment_unit
    tp = np.arange(tab.n) * kin.period / tab.n
    m_tab = force_law_moment(Motion.from_kinematics(kin, tp), tab.fx, tab.fz, law, 0.25)
    ph = (kin.k * t_hat[-n_per:]) % (2 * math.pi)
    grid = np.arange(tab.n + 1) * 2 * math.pi / tab.n
    want = -np.interp(ph, grid, np.append(m_tab, m_tab[0]))
    assert np.abs(got - want).max() < 0.01 * np.ptp(want)


def test_stroke_means_power_and_efficiency_are_those_of_the_published_samples():
    """Each stroke: trapezoid means of force, torque and ``P = −(F·e_p ḣ + M θ̇)``; η = T̄U∞/P̄."""
    cfg = EstimatorConfig(model='extended')
    stamps, h, hd, th, thd, _ = stream(1500)
    run = run_offline(cfg, samples_of(stamps, h, hd, th, thd))
    assert len(run.strokes) >= 8
    fx_hat = -run.forces[:, 0] / SCALE.force_unit
    fz_hat = run.forces[:, 2] / SCALE.force_unit
    m_hat = -run.torques[:, 1] / SCALE.moment_unit
    cp = power_coefficient(fx_hat, fz_hat, m_hat, hd / SCALE.u_inf, thd * SCALE.time_unit)
    power = 0.5 * cp * SCALE.power_unit                   # [W]
    t = (run.stamps_ns - run.stamps_ns[0]).astype(float)
    for prev, s in zip(run.strokes, run.strokes[1:]):
        a, b = np.searchsorted(run.stamps_ns, [prev.stamp_ns, s.stamp_ns])
        span = slice(a, b + 1)
        dur = t[b] - t[a]
        assert s.duration_ns == dur
        assert s.force[0] == pytest.approx(np.trapezoid(run.forces[span, 0], t[span]) / dur,
                                           rel=1e-9)
        assert s.torque[1] == pytest.approx(np.trapezoid(run.torques[span, 1], t[span]) / dur,
                                            rel=1e-9)
        assert s.power == pytest.approx(np.trapezoid(power[span], t[span]) / dur, rel=1e-9)
        if s.force[0] > 0 and s.power > 0:
            assert s.efficiency == pytest.approx(s.force[0] * SCALE.u_inf / s.power, rel=1e-12)
        else:
            assert math.isnan(s.efficiency)
    # a flapping wing costs power on every stroke, and this one makes thrust on average
    assert all(s.power > 0 for s in run.strokes[1:])
    mean_t = np.mean([s.force[0] for s in run.strokes[1:]])
    assert mean_t > 0


def test_pure_heave_power_is_minus_lift_times_plunge_rate():
    """θ ≡ 0, θ̇ ≡ 0: the moment does no work, ``P = −F_z ḣ`` sample by sample."""
    cfg = EstimatorConfig(model='extended', nominal_theta0=0.0, nominal_theta_m=0.0)
    kin = replace(NOMINAL, theta_m=0.0, theta0=0.0)
    stamps, h, hd, th, thd, _ = stream(1200, kin=kin)
    assert np.all(th == 0.0)
    core = EstimatorCore(cfg)
    events = []
    for row in samples_of(stamps, h, hd, th, thd):
        events += (core.add_plunge if row[0] == 'plunge' else core.add_pitch)(*row[1:])
    forces = {e.stamp_ns: e.force for e in events if isinstance(e, SampleForce)}
    strokes = [e for e in events if isinstance(e, StrokeMean)]
    assert len(strokes) >= 5
    t = (stamps - stamps[0]).astype(float)
    fz = np.array([forces[int(s)][2] for s in stamps])
    for prev, s in zip(strokes, strokes[1:]):
        a, b = np.searchsorted(stamps, [prev.stamp_ns, s.stamp_ns])
        want = np.trapezoid(-fz[a:b + 1] * hd[a:b + 1], t[a:b + 1]) / (t[b] - t[a])
        assert s.power == pytest.approx(want, rel=1e-9)


class _HugeMoment:
    """A sampler whose moment is absurd (a broken model file, an overflow) and force is fine."""

    def __init__(self, m):
        self.m = m

    def wrench_sample(self, h, hdot, theta, thetadot, t=0.0):
        return 0.01, 0.02, self.m


@pytest.mark.parametrize('m', [1e6, math.inf, math.nan])
def test_an_absurd_or_non_finite_moment_is_not_published(m):
    """The plausibility envelope holds the torque too: beyond it, a fault names it, no wrench."""
    cfg = EstimatorConfig(model='extended')
    core = EstimatorCore(cfg)
    env = cfg.envelope
    assert env.torque == pytest.approx(env.force * cfg.chord)
    ok = core.add_plunge(T0_NS, 0.0, 0.0) + core.add_pitch(T0_NS, 0.0, 0.0)
    assert [e for e in ok if isinstance(e, SampleForce)]
    core._active = replace(core._active, state=_HugeMoment(m))
    ev = core.add_plunge(T0_NS + 10 ** 6, 0.0, 0.0) + core.add_pitch(T0_NS + 10 ** 6, 0.0, 0.0)
    assert not [e for e in ev if isinstance(e, SampleForce)]
    faults = [e for e in ev if getattr(e, 'key', '') == 'wrench.implausible']
    assert len(faults) == 1 and 'torque within +-' in faults[0].message
    assert core.implausible_wrenches == 1


def test_the_node_publishes_torque_and_stroke_power_fields():
    """The ROS adapter maps the events onto WrenchStamped and Vector3Stamped (no DDS needed)."""
    from npam_ros.ros.estimator import EstimatorNode
    ev = StrokeMean(T0_NS, (0.1, 0.0, 0.2), 100, 3, 133_000_000, 1_000_000, (0.0, -0.003, 0.0),
                    0.02, 2.5)
    msg = EstimatorNode._wrench(ev.stamp_ns, ev.force, ev.torque, 'wing')
    assert (msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z) == (0.0, -0.003, 0.0)
    p = EstimatorNode._power(ev, 'wing')
    assert (p.vector.x, p.vector.y, p.vector.z) == (0.02, 0.1, 2.5)
    assert p.header.stamp.sec * 1_000_000_000 + p.header.stamp.nanosec == T0_NS
    assert p.header.frame_id == 'wing'
