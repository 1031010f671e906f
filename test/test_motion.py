"""Non-harmonic motions (npam_ros.core.motion): ramps, start/stop, tables, validation."""

import math

import numpy as np
import pytest

from npam_ros.core.kinematics import Kinematics
from npam_ros.core.motion import (MOTION_FUNCTIONS, Motion, Ramp, Setting, TableMotion, blend,
                                  check_motion, end_of, hermite, motion_dict,
                                  motion_from_dict, upward_crossing_period)
from npam_ros.core.validation import InvalidValue

A = Kinematics.from_degrees(theta_m_deg=10.0)                           # case 1003
B = Kinematics.from_degrees(h0=0.6, k=1.10, theta_m_deg=0.0, theta0_deg=25.0, phi_deg=70.0)
RATES = (('plunge', 'plunge_rate'), ('plunge_rate', 'plunge_accel'),
         ('pitch', 'pitch_rate'), ('pitch_rate', 'pitch_accel'))


def _ramp(order=2):
    return Ramp(A, B, 5.0, 14.0, order)


def test_every_motion_meets_the_protocol_a_kinematics_included():
    table = TableMotion.sample(A, np.linspace(0.0, 10.0, 101))
    for m in (A, _ramp(), Ramp.from_rest(A, 1.0, 3.0), table):
        assert isinstance(m, Motion)
        assert check_motion('motion', m) is m
        for name in MOTION_FUNCTIONS:
            out = getattr(m, name)(np.zeros((2, 3)))
            assert out.shape == (2, 3)                       # vectorised, shape kept
        assert m.period > 0 and m.beta == 0.0
    with pytest.raises(InvalidValue, match=r'^motion = int is invalid: allowed a motion '
                                           r'\(.*it lacks plunge\)$'):
        check_motion('motion', 3)


@pytest.mark.parametrize('order', [1, 2])
def test_blend_is_a_smoothstep_of_the_stated_continuity(order):
    tau = np.array([-1.0, 0.0, 0.25, 0.5, 0.75, 1.0, 2.0])
    s, ds, d2s, big_s = blend(tau, order)
    np.testing.assert_allclose(s, [0, 0, 1 - s[4], 0.5, s[4], 1, 1], atol=1e-15)   # symmetric
    assert ds[0] == ds[1] == ds[5] == ds[6] == 0.0             # C¹ at both ends
    np.testing.assert_allclose(big_s[[5, 6]], [0.5, 1.5], atol=1e-15)
    # S' = s, s' and s'' by differences
    u = np.linspace(0.01, 0.99, 99)
    e = 1e-6
    sp, dsp, _, bp = blend(u + e, order)
    sm, dsm, _, bm = blend(u - e, order)
    s, ds, d2s, _ = blend(u, order)
    np.testing.assert_allclose((bp - bm) / (2 * e), s, atol=1e-8)
    np.testing.assert_allclose((sp - sm) / (2 * e), ds, atol=1e-7)
    np.testing.assert_allclose((dsp - dsm) / (2 * e), d2s, atol=1e-6)
    if order == 2:                                              # C²: s'' vanishes at the ends
        assert abs(blend(1e-9, 2)[2]) < 1e-6 and abs(blend(1 - 1e-9, 2)[2]) < 1e-6
    else:
        assert blend(1e-9, 1)[2] == pytest.approx(6.0)


@pytest.mark.parametrize('order', [1, 2])
def test_ramp_derivatives_are_those_of_the_motion(order):
    """Rates and accelerations against central differences, through the change and beyond."""
    ramp = _ramp(order)
    t = np.linspace(0.0, 25.0, 5001)
    t = t[np.min(np.abs(t[:, None] - [ramp.t_a, ramp.t_b]), axis=1) > 1e-3]   # off the kinks
    e = 1e-5
    for f, df in RATES:
        fd = (getattr(ramp, f)(t + e) - getattr(ramp, f)(t - e)) / (2 * e)
        np.testing.assert_allclose(getattr(ramp, df)(t), fd, atol=2e-8, err_msg=df)
    # the phase: ψ' = k(t), continuous, and the parameters' own derivatives
    fd = (ramp.phase(t + e) - ramp.phase(t - e)) / (2 * e)
    np.testing.assert_allclose(ramp.parameter('k', t), fd, atol=1e-8)
    for p in ('k', 'h0', 'theta_m', 'theta0', 'phi'):
        for d in (0, 1):
            fd = (ramp.parameter(p, t + e, d) - ramp.parameter(p, t - e, d)) / (2 * e)
            np.testing.assert_allclose(ramp.parameter(p, t, d + 1), fd, atol=1e-7)


def test_ramp_is_phase_continuous_and_as_smooth_as_its_blend():
    """No jump of ĥ, θ or their rates anywhere (C² keeps the accelerations continuous too)."""
    for order in (1, 2):
        ramp = _ramp(order)
        for tk in (ramp.t_a, ramp.t_b):
            for f in ('plunge', 'plunge_rate', 'pitch', 'pitch_rate', 'phase'):
                lo, hi = getattr(ramp, f)(tk - 1e-9), getattr(ramp, f)(tk + 1e-9)
                assert abs(hi - lo) < 1e-7, (order, f)
            jump = abs(ramp.plunge_accel(tk + 1e-9) - ramp.plunge_accel(tk - 1e-9))
            assert (jump < 1e-7) if order == 2 else (jump > 1e-3)
    # the phase is ψ = ∫ k dt̂: the quadrature of k(t) from 0
    ramp = _ramp()
    t = np.linspace(0.0, 20.0, 200001)
    k = ramp.parameter('k', t)
    quad = np.concatenate([[0.0], np.cumsum(0.5 * (k[1:] + k[:-1]) * np.diff(t))])
    np.testing.assert_allclose(ramp.phase(t), quad, atol=1e-8)


def test_ramp_end_states_are_the_two_kinematics():
    ramp = _ramp()
    before = np.linspace(0.0, ramp.t_a, 400)
    after = np.linspace(ramp.t_b, ramp.t_b + 30.0, 400)
    shift = ramp.end_time_shift
    for name in MOTION_FUNCTIONS:
        np.testing.assert_array_equal(getattr(ramp, name)(before), getattr(A, name)(before))
        np.testing.assert_allclose(getattr(ramp, name)(after), getattr(B, name)(after - shift),
                                   atol=1e-12, err_msg=name)
    assert ramp.setting(0.0) == Setting.of(A) and ramp.setting(ramp.t_b + 1.0) == Setting.of(B)
    mid = ramp.setting(0.5 * (ramp.t_a + ramp.t_b))
    assert mid.k == pytest.approx(0.5 * (A.k + B.k)) and mid.h0 == pytest.approx(0.8)
    assert ramp.period == A.period and ramp.duration == 9.0


def test_a_ramp_between_equal_settings_is_the_harmonic_motion():
    ramp = Ramp(A, A, 3.0, 11.0)
    t = np.linspace(-1.0, 30.0, 3001)
    for name in MOTION_FUNCTIONS:
        np.testing.assert_allclose(getattr(ramp, name)(t), getattr(A, name)(t), rtol=0,
                                   atol=2e-15, err_msg=name)
    assert ramp.end_time_shift == pytest.approx(0.0, abs=1e-14)


def test_stroke_aligned_ramps_keep_whole_strokes_whole():
    ramp = Ramp.stroke_aligned(A, B, 2, 1.5)
    assert ramp.t_a == pytest.approx(2 * A.period)
    assert ramp.phase(ramp.t_a) == pytest.approx(4 * math.pi)
    assert ramp.phase(ramp.t_b) == pytest.approx(7 * math.pi)
    psi = np.linspace(0.0, 40.0, 97)
    np.testing.assert_allclose(ramp.phase(ramp.time_at_phase(psi)), psi, atol=1e-12)
    assert ramp.time_at_phase(2 * math.pi) == pytest.approx(A.period)


def test_start_from_rest_and_stop():
    start = Ramp.from_rest(A, 4.0, 9.0)
    t = np.linspace(0.0, 4.0, 200)
    for name in ('plunge', 'plunge_rate', 'plunge_accel', 'pitch_rate', 'pitch_accel'):
        np.testing.assert_array_equal(getattr(start, name)(t), 0.0)
    np.testing.assert_array_equal(start.pitch(t), A.theta_m)       # at rest at θm
    assert start.start.at_rest and start.parameter('h0', 0.0) == 0.0
    t = np.linspace(9.0, 30.0, 200)                                 # then 1003, same phase clock
    for name in MOTION_FUNCTIONS:
        np.testing.assert_allclose(getattr(start, name)(t), getattr(A, name)(t), atol=1e-12)
    stop = Ramp.to_rest(A, 4.0, 9.0)
    t = np.linspace(9.0, 30.0, 200)
    np.testing.assert_array_equal(stop.plunge(t), 0.0)
    np.testing.assert_allclose(stop.pitch(t), A.theta_m, atol=0)
    np.testing.assert_allclose(stop.plunge(np.linspace(0, 4, 50)), A.plunge(np.linspace(0, 4, 50)))


def test_table_motion_reproduces_a_harmonic_motion():
    t = np.linspace(0.0, 6 * A.period, 6 * 400 + 1)
    table = TableMotion.sample(A, t)
    assert table.period == A.period
    q = np.linspace(0.0, 6 * A.period, 9999)
    tol = {'plunge': 1e-9, 'pitch': 1e-9, 'plunge_rate': 1e-6, 'pitch_rate': 1e-6,
           'plunge_accel': 1e-3, 'pitch_accel': 1e-3}
    for name in MOTION_FUNCTIONS:
        np.testing.assert_allclose(getattr(table, name)(q), getattr(A, name)(q), atol=tol[name],
                                   err_msg=name)
    # the spline goes through the samples; its period estimate is the plunge's
    np.testing.assert_allclose(table.plunge(t), A.plunge(t), atol=1e-15)
    assert TableMotion(t, A.plunge(t), A.pitch(t)).period == pytest.approx(A.period, rel=1e-6)
    # a cubic is reproduced exactly (not-a-knot), on a non-uniform grid too
    x = np.sort(np.random.default_rng(3).uniform(0.0, 5.0, 40))
    cubic = TableMotion(x, 0.1 * x ** 3 - x, 0.01 * x ** 2, period=1.0)
    u = np.linspace(x[0], x[-1], 300)
    np.testing.assert_allclose(cubic.plunge(u), 0.1 * u ** 3 - u, atol=1e-12)
    np.testing.assert_allclose(cubic.plunge_accel(u), 0.6 * u, atol=1e-10)
    np.testing.assert_allclose(cubic.pitch_rate(u), 0.02 * u, atol=1e-12)
    assert end_of(cubic) == x[-1] and end_of(A) == math.inf


def test_table_of_a_ramp_follows_the_ramp():
    ramp = Ramp.stroke_aligned(A, B, 1, 1)
    t = np.linspace(0.0, 20.0, 4001)
    table = TableMotion.sample(ramp, t)
    q = np.linspace(0.0, 20.0, 777)
    np.testing.assert_allclose(table.plunge_rate(q), ramp.plunge_rate(q), atol=1e-6)
    np.testing.assert_allclose(table.pitch_accel(q), ramp.pitch_accel(q), atol=1e-3)


@pytest.mark.parametrize('make, field, text', [
    (lambda: Ramp(A, B, 5.0, 5.0), 't_b (ramp end) [c/U_inf]',
     r'^t_b \(ramp end\) \[c/U_inf\] = 5 is invalid: allowed \(5, inf\)$'),
    (lambda: Ramp(A, B, -1.0, 5.0), 't_a (ramp start) [c/U_inf]',
     r'^t_a \(ramp start\) \[c/U_inf\] = -1 is invalid: allowed \[0, inf\)$'),
    (lambda: Ramp(A, B, 0.0, 1.0, order=3), 'order (blend continuity)',
     r'^order \(blend continuity\) = 3 is invalid: allowed one of \(1, 2\)$'),
    (lambda: Ramp(A, 'B', 0.0, 1.0), 'end',
     r'^end = str is invalid: allowed a Setting or a Kinematics$'),
    (lambda: Ramp(A, B, 0.0, 1.0, beta=2.0), 'beta (stroke-plane tilt) [rad]',
     r'^beta \(stroke-plane tilt\) \[rad\] = 2 is invalid: allowed \(-1\.5708, 1\.5708\)$'),
    (lambda: Ramp(A, Kinematics(beta=0.1), 0.0, 1.0), 'end.beta (stroke-plane tilt) [rad]',
     r'^end\.beta .* = 0\.1 is invalid: allowed 0 \(the start'),
    (lambda: Setting(0.0, 1.0, 0.0, 0.5, 1.0), 'k (reduced frequency)',
     r'^k \(reduced frequency\) = 0 is invalid: allowed \(0, inf\)$'),
    (lambda: Setting(1.0, -0.1, 0.0, 0.5, 1.0), 'h0 (plunge amplitude h0/c)',
     r'^h0 \(plunge amplitude h0/c\) = -0\.1 is invalid: allowed \[0, inf\)$'),
    (lambda: Setting(1.0, 1.0, 2.0, 0.5, 1.0), 'theta_m (mean pitch) [rad]',
     r'^theta_m \(mean pitch\) \[rad\] = 2 is invalid: allowed \(-1\.5708, 1\.5708\)$'),
    (lambda: Setting.from_degrees(theta_m_deg=95.0), 'theta_m_deg (mean pitch)',
     r'^theta_m_deg \(mean pitch\) = 95 deg is invalid: allowed \(-90, 90\) deg$'),
    (lambda: Kinematics.from_degrees(theta0_deg=-5.0), 'theta0_deg (pitch amplitude)',
     r'^theta0_deg \(pitch amplitude\) = -5 deg is invalid: allowed \[0, 90\) deg$'),
    (lambda: Kinematics.from_degrees(beta_deg=90.0), 'beta_deg (stroke-plane tilt)',
     r'^beta_deg \(stroke-plane tilt\) = 90 deg is invalid: allowed \(-90, 90\) deg$'),
    (lambda: Kinematics.from_degrees(phi_deg=math.inf), 'phi_deg (pitch phase)',
     r'^phi_deg \(pitch phase\) = inf is invalid: allowed a finite real number$'),
    (lambda: Ramp.stroke_aligned(A, B, 1, 0), 'strokes_ramp',
     r'^strokes_ramp = 0 is invalid: allowed \(0, inf\)$'),
    (lambda: TableMotion([0, 1, 1, 2, 3], np.zeros(5), np.zeros(5), 1.0),
     't (table times t_hat)', r'^t \(table times t_hat\)\[2\] = 1 is invalid: allowed > '),
    (lambda: TableMotion([0, 1, 2], np.zeros(3), np.zeros(3), 1.0),
     't (table times t_hat)', r'^t \(table times t_hat\) has 3 samples: allowed at least 4$'),
    (lambda: TableMotion(np.arange(5.0), np.zeros(4), np.zeros(5), 1.0),
     'h (table plunge h/c)', r'^h \(table plunge h/c\) has 4 samples: allowed 5'),
    (lambda: TableMotion(np.arange(5.0), np.zeros(5), np.full(5, 30.0), 1.0),
     'theta (table pitch) [rad]', r'max \|theta\| = 30 is invalid: .*\(degrees given\?\)$'),
    (lambda: TableMotion(np.arange(5.0), [0, np.nan, 0, 0, 0], np.zeros(5), 1.0),
     'h (table plunge h/c)', r'^h \(table plunge h/c\)\[1\] = nan is invalid: allowed finite'),
    (lambda: TableMotion(np.arange(5.0), np.zeros(5), np.zeros(5)),
     'period (reference period) [c/U_inf]', r'fewer than two upward crossings'),
    (lambda: TableMotion.sample(A, np.arange(5.0)).pitch(7.5), 't (time t_hat)',
     r'^t \(time t_hat\) = 7\.5 is invalid: allowed \[0, 4\] \(the table\)$'),
    (lambda: _ramp().parameter('x', 0.0), 'name', r"^name = 'x' is invalid: allowed one of"),
    (lambda: motion_from_dict({'type': 'table'}), 'motion type',
     r"^motion type = 'table' is invalid: allowed 'harmonic' or 'ramp'"),
])
def test_bad_input_raises_one_line_naming_the_field(make, field, text):
    with pytest.raises(InvalidValue, match=text) as err:
        make()
    assert err.value.field == field
    assert '\n' not in str(err.value)


def test_descriptions_round_trip():
    for m in (_ramp(), Ramp.from_rest(A, 1.0, 2.0), Ramp(A, B, 0.0, 1.0, 1, 0.2)):
        d = motion_dict(m)
        back = motion_from_dict(d)
        assert isinstance(back, Ramp) and back.order == m.order
        t = np.linspace(0.0, 20.0, 101)
        np.testing.assert_allclose(back.pitch_accel(t), m.pitch_accel(t), atol=1e-12)
        assert back.beta == pytest.approx(m.beta)
    kin = motion_from_dict(motion_dict(B))
    assert kin.k == B.k and kin.theta0 == pytest.approx(B.theta0)
    table = TableMotion.sample(A, np.linspace(0.0, 9.0, 50))
    assert motion_dict(table)['type'] == 'table' and motion_dict(table)['samples'] == 50


def test_the_table_does_not_share_the_callers_arrays():
    t = np.linspace(0.0, 3.0, 10)
    h = np.sin(t)
    table = TableMotion(t, h, 0 * t, period=1.0)
    h[0] = 5.0
    assert h.flags.writeable and table.h[0] == 0.0 and not table.h.flags.writeable


def test_the_vortex_model_marches_a_ramp_as_it_marches_kinematics():
    """``vortex.simulate`` takes any motion: a ramp between equal settings gives the same run."""
    from npam_ros.models.vortex import VortexParams, simulate
    params = VortexParams(steps_per_period=32, periods=2)
    a = simulate(A, params)
    b = simulate(Ramp(A, A, 1.0, 4.0), params)
    np.testing.assert_allclose(b.fx, a.fx, atol=1e-12)
    np.testing.assert_allclose(b.fz, a.fz, atol=1e-12)
    c = simulate(Ramp.stroke_aligned(A, B, 0.5, 1), params)        # and a real change runs
    assert np.all(np.isfinite(c.fz)) and not np.allclose(c.fz, a.fz)


def test_upward_crossing_period_of_a_sampled_sine():
    """Crossings placed by interpolation give the sine's period; a constant has none."""
    t = np.linspace(0.0, 7.3, 1500)
    h = 0.4 + np.sin(2.0 * math.pi * t / 1.7 + 0.3)
    assert upward_crossing_period(t, h) == pytest.approx(1.7, rel=1e-4)
    assert upward_crossing_period(t, np.ones_like(t)) is None
    assert upward_crossing_period(t[:300], h[:300]) is None      # one crossing only


def test_hermite_is_exact_for_a_cubic_and_fourth_order_on_a_sine():
    """Value and rate of the cubic through two samples; a sine sampled n times a period is
    interpolated to within (2π/n)⁴/384 of its amplitude (the cubic Hermite bound)."""
    p = np.polynomial.Polynomial([0.3, -1.2, 0.7, 2.1])
    dp = p.deriv()
    for t in (0.5, 0.9, 1.37, 2.0):
        y, v = hermite(0.5, p(0.5), dp(0.5), 2.0, p(2.0), dp(2.0), t)
        assert y == pytest.approx(p(t), abs=1e-12) and v == pytest.approx(dp(t), abs=1e-12)
    for n in (8, 17, 33):
        d = 2 * math.pi / n
        a, b = math.pi / 2 - d / 2, math.pi / 2 + d / 2    # the fourth derivative near -1
        s = np.linspace(a, b, 41)
        y = np.array([hermite(a, math.sin(a), math.cos(a), b, math.sin(b), math.cos(b), x)[0]
                      for x in s])
        err = np.abs(y - np.sin(s)).max()
        assert err <= d ** 4 / 384 and err > 0.1 * d ** 4 / 384
