"""Closed-form checks of the unsteady terms and the extended model (npam_ros.models.unsteady)."""

import math

import numpy as np
import pytest
from scipy import special

from npam_ros.core.kinematics import Kinematics
from npam_ros.models.momentum import induced_velocity, InducedVelocity, residual
from npam_ros.models.unsteady import (ADDED_MASS, added_mass_force, CausalDerivative,
                                      harmonic_accelerations, ExtendedConstants, ExtendedModel,
                                      garrick_heave_mean_thrust, jones_transfer, Motion,
                                      motion_basis, normal_velocity, periodic_filter,
                                      rotational_circulation, Terms, theodorsen,
                                      theodorsen_garrick, theodorsen_noncirculatory_lift,
                                      wagner_jones, WagnerFilter)

K = 1.41


def _motion(kin, n=2000):
    t = kin.period_samples(n)
    return t, Motion.from_kinematics(kin, t)


# ---------------------------------------------------------------------------
# Added mass

def test_added_mass_of_pure_heave_is_minus_pi_over_4_hddot_exactly():
    kin = Kinematics(h0=1.0, k=K, theta_m=0.0, theta0=0.0)
    t, m = _motion(kin)
    fx, fz = added_mass_force(m, pivot=0.25)
    assert np.array_equal(fx, np.zeros_like(t))
    np.testing.assert_allclose(fz, -math.pi / 4.0 * kin.plunge_accel(t), rtol=0, atol=1e-15)
    # amplitude (π/4) k² h0 = 1.5614 at k = 1.41, h0/c = 1 (issue 6)
    assert np.max(np.abs(fz)) == pytest.approx(math.pi / 4 * K ** 2, rel=1e-5)
    assert math.pi / 4 * K ** 2 == pytest.approx(1.5614, abs=1e-4)


@pytest.mark.parametrize('pivot', [0.0, 0.25, 0.5, 1.0])
def test_added_mass_small_angle_limit_is_theodorsen_to_order_theta0_squared(pivot):
    errs = []
    for theta0 in (0.04, 0.02, 0.01):
        kin = Kinematics(h0=1.0, k=K, theta_m=0.0, theta0=theta0, phi=math.radians(70))
        t, m = _motion(kin)
        _, fz = added_mass_force(m, pivot)
        ref = theodorsen_noncirculatory_lift(m.hddot, m.thetadot, m.thetaddot, pivot)
        errs.append(np.max(np.abs(fz - ref)))
    # error / θ0² bounded, and halving θ0 quarters it
    assert errs[0] / 0.04 ** 2 < 5.0
    assert errs[1] / errs[2] == pytest.approx(4.0, rel=0.05)
    assert errs[0] / errs[1] == pytest.approx(4.0, rel=0.05)


def test_added_mass_is_minus_time_derivative_of_the_impulse():
    """Independent check of the derivative: −dP/dt of P = (π/4) v_n e_n by finite differences."""
    kin = Kinematics.from_degrees(h0=0.8, k=1.2, theta_m_deg=10, theta0_deg=35, phi_deg=80,
                                  beta_deg=15)
    t = kin.period_samples(20000)
    m = Motion.from_kinematics(kin, t)
    vn = normal_velocity(m.hdot, m.theta, m.thetadot, 0.3, kin.beta)
    px, pz = ADDED_MASS * vn * np.sin(m.theta), ADDED_MASS * vn * np.cos(m.theta)
    dt = t[1] - t[0]
    dpx = (np.roll(px, -1) - np.roll(px, 1)) / (2 * dt)
    dpz = (np.roll(pz, -1) - np.roll(pz, 1)) / (2 * dt)
    fx, fz = added_mass_force(m, 0.3, kin.beta)
    scale = np.max(np.abs(fz))
    assert np.max(np.abs(fx + dpx)) < 1e-6 * scale
    assert np.max(np.abs(fz + dpz)) < 1e-6 * scale
    # and therefore zero period mean (it does not change momentum theory)
    assert abs(fx.mean()) < 1e-12 and abs(fz.mean()) < 1e-12


def test_pitch_added_mass_is_the_pitch_part_and_theodorsens_pitch_lift_at_small_angles():
    """The pitch-coupled normal force plus the plunge part −(π/4) ḧ cos(θ−β) e_n and the
    chordwise (π/4) θ̇ v_n e_c is the whole added-mass force; at small angles it is
    Theodorsen's (π/4)(θ̇ + (½ − x_p) θ̈), and without pitch it is zero."""
    from npam_ros.models.unsteady import pitch_added_mass_force
    kin = Kinematics.from_degrees(h0=0.8, k=1.2, theta_m_deg=10, theta0_deg=35, phi_deg=80,
                                  beta_deg=15)
    t = kin.period_samples(400)
    m = Motion.from_kinematics(kin, t)
    px, pz = pitch_added_mass_force(m, 0.3, kin.beta)
    s, c = np.sin(m.theta), np.cos(m.theta)
    a_h = -ADDED_MASS * m.hddot * np.cos(m.theta - kin.beta)
    b = ADDED_MASS * normal_velocity(m.hdot, m.theta, m.thetadot, 0.3, kin.beta) * m.thetadot
    fx, fz = added_mass_force(m, 0.3, kin.beta)
    np.testing.assert_allclose(px + a_h * s - b * c, fx, rtol=0, atol=1e-12)
    np.testing.assert_allclose(pz + a_h * c + b * s, fz, rtol=0, atol=1e-12)
    small = Kinematics(h0=1.0, k=K, theta_m=0.0, theta0=0.01, phi=math.radians(110))
    ms = Motion.from_kinematics(small, small.period_samples(400))
    _, pz = pitch_added_mass_force(ms, 0.25)
    want = ADDED_MASS * (ms.thetadot + 0.25 * ms.thetaddot)
    # first order in θ0 (the ḣ θ̇ sin θ term): 1.41 θ0 at h0/c = 1, k = 1.41
    assert np.max(np.abs(pz - want)) < 1.5 * K * 0.01 * np.max(np.abs(want))
    heave = Motion.from_kinematics(Kinematics(h0=1.0, k=K, theta_m=0.1, theta0=0.0),
                                   small.period_samples(50))
    assert not np.any(pitch_added_mass_force(heave)[1])


def test_added_mass_signs_in_our_frame():
    # wing accelerating upward (ḧ > 0) at θ = 0: the fluid pushes it down
    m = Motion(np.array([0.0]), np.array([1.0]), np.array([0.0]), np.array([0.0]),
               np.array([0.0]))
    fx, fz = added_mass_force(m)
    assert fz[0] == pytest.approx(-math.pi / 4) and fx[0] == 0.0
    # nose-up angular acceleration about c/4: mid-chord accelerates down, fluid pushes up
    m = Motion(np.array([0.0]), np.array([0.0]), np.array([0.0]), np.array([0.0]),
               np.array([1.0]))
    assert added_mass_force(m, 0.25)[1][0] == pytest.approx(math.pi / 4 * 0.25)


# ---------------------------------------------------------------------------
# Rotational circulation

def test_rotational_circulation_sane_dickinson_value_and_force_direction():
    assert rotational_circulation(2.0, 0.25) == pytest.approx(math.pi * 2.0 * 0.5)
    assert rotational_circulation(1.0, 0.75) == 0.0
    iv = InducedVelocity(0.05, -0.1)
    m = Motion(np.array([0.7]), np.array([0.0]), np.array([0.3]), np.array([1.0]),
               np.array([0.0]))
    terms = Terms(rotational=True)
    b = motion_basis(m, terms, iv, 0.25)['g_rot']
    vx, vz = 1.0 + iv.u, iv.w - 0.7
    speed = math.hypot(vx, vz)
    # Kutta–Joukowski: |F| = Γ Û, normal to V, lift side (F × V > 0 for Γ > 0)
    assert math.hypot(b[0][0], b[1][0]) == pytest.approx(math.pi * 0.5 * speed)
    assert b[0][0] * vx + b[1][0] * vz == pytest.approx(0.0, abs=1e-14)
    assert b[1][0] > 0.0
    bc = motion_basis(m, Terms(rotational=True, formulation='chord'), iv, 0.25)['g_rot']
    # chord-normal: no component along e_c = (−cos θ, sin θ)
    assert -bc[0][0] * math.cos(0.3) + bc[1][0] * math.sin(0.3) == pytest.approx(0, abs=1e-14)


# ---------------------------------------------------------------------------
# Theodorsen, Wagner, Jones

def _theodorsen_from_bessel(k):
    j0, j1, y0, y1 = special.j0(k), special.j1(k), special.y0(k), special.y1(k)
    den = (j1 + y0) ** 2 + (y1 - j0) ** 2
    return (j1 * (j1 + y0) + y1 * (y1 - j0)) / den, -(y1 * y0 + j1 * j0) / den


def test_theodorsen_function_against_bessel_form_and_tables():
    k = np.array([0.01, 0.05, 0.1, 0.3, 0.5, 0.705, 1.0, 2.0, 10.0])
    c = theodorsen(k)
    f, g = _theodorsen_from_bessel(k)
    np.testing.assert_allclose(c.real, f, rtol=1e-12)
    np.testing.assert_allclose(c.imag, g, rtol=1e-12)
    assert theodorsen(0.0) == 1.0
    assert abs(theodorsen(1e4) - 0.5) < 1e-4
    assert theodorsen(0.5).real == pytest.approx(0.5979, abs=1e-4)
    assert theodorsen(0.5).imag == pytest.approx(-0.1507, abs=1e-4)
    # tabulated (Bisplinghoff, Ashley & Halfman 1955, table 5-1)
    assert theodorsen(0.1).real == pytest.approx(0.8319, abs=1e-3)
    assert theodorsen(0.1).imag == pytest.approx(-0.1723, abs=1e-3)
    assert theodorsen(1.0).real == pytest.approx(0.5394, abs=1e-3)
    assert theodorsen(1.0).imag == pytest.approx(-0.1003, abs=1e-3)


def test_jones_approximation_is_close_to_theodorsen_and_has_its_limits():
    k = np.linspace(0.0, 3.0, 301)
    assert np.max(np.abs(jones_transfer(k) - theodorsen(k))) < 0.02
    assert jones_transfer(0.0) == 1.0
    assert abs(jones_transfer(1e9) - 0.5) < 1e-8
    assert wagner_jones(0.0) == pytest.approx(0.5)
    assert wagner_jones(1e4) == pytest.approx(1.0)


@pytest.mark.slow
def test_wagner_filter_step_response_is_jones_formula():
    dt = 0.01
    f = WagnerFilter(dt)
    y = f.filter(np.ones(5000))
    np.testing.assert_allclose(y, wagner_jones(2.0 * dt * np.arange(5000)), rtol=0, atol=1e-13)
    # the scalar step path and chunked filtering agree with one call
    g = WagnerFilter(dt)
    u = np.sin(0.3 * np.arange(600))
    y1 = np.array([g.step(v) for v in u[:200]])
    y2 = g.filter(u[200:450])
    y3 = np.array([g.step(v) for v in u[450:]])
    np.testing.assert_allclose(np.concatenate((y1, y2, y3)), WagnerFilter(dt).filter(u),
                               rtol=0, atol=1e-13)


def test_causal_filter_settles_to_the_periodic_jones_solution():
    kin = Kinematics(k=K)
    n = 2000
    t = kin.period_samples(n)
    u = 0.3 + np.cos(K * t) + 0.4 * np.sin(2 * K * t + 0.3)
    f = WagnerFilter(kin.period / n)
    for _ in range(40):
        y = f.filter(u)
    per = periodic_filter(u, K, 'jones')
    # zero-order hold lags by half a sample: O(k dt) difference
    assert np.max(np.abs(y - per)) < 3e-3
    # C(0) = 1: a constant passes unchanged
    np.testing.assert_allclose(periodic_filter(np.full(64, 0.7), K, 'theodorsen'), 0.7,
                               rtol=1e-14)
    # one harmonic is multiplied by C(k/2) exactly
    c = complex(theodorsen(K / 2))
    np.testing.assert_allclose(periodic_filter(np.cos(K * t), K, 'theodorsen'),
                               np.real(c * np.exp(1j * K * t)), atol=1e-12)


# ---------------------------------------------------------------------------
# Theodorsen / Garrick baseline

def test_garrick_mean_thrust_of_pure_heave_matches_closed_form():
    for k, h0 in ((K, 1.0), (0.4, 0.3), (3.0, 0.1)):
        kin = Kinematics(h0=h0, k=k, theta_m=0.0, theta0=0.0)
        r = theodorsen_garrick(kin, kin.period_samples(4000))
        c = theodorsen(k / 2)
        closed = math.pi * k * k * h0 * h0 * (c.real ** 2 + c.imag ** 2)
        assert r.ct.mean() == pytest.approx(closed, rel=1e-12)
        assert garrick_heave_mean_thrust(k, h0) == pytest.approx(closed, rel=1e-14)
    # k → 0: Knoller–Betz quasi-steady thrust π k² h0² (|C| → 1)
    assert garrick_heave_mean_thrust(1e-4, 1.0) / (math.pi * 1e-8) == pytest.approx(1, abs=1e-3)
    assert garrick_heave_mean_thrust(K, 1.0) == pytest.approx(2.0869, abs=1e-4)


def test_theodorsen_lift_of_pure_heave_amplitude_and_steady_plate():
    kin = Kinematics(h0=1.0, k=K, theta_m=0.0, theta0=0.0)
    t = kin.period_samples(4000)
    r = theodorsen_garrick(kin, t)
    c = complex(theodorsen(K / 2))
    amp = abs(math.pi / 4 * K ** 2 * -1j - math.pi * c * K)  # ĥ = Im e^{ikt}
    assert np.max(np.abs(r.fz)) == pytest.approx(amp, rel=1e-5)
    # steady plate (tiny motion): Cz = 2π θm, suction cancels the tilted lift (no drag)
    kin = Kinematics(h0=1e-9, k=K, theta_m=0.1, theta0=0.0)
    r = theodorsen_garrick(kin, kin.period_samples(64))
    np.testing.assert_allclose(r.cz, 2 * math.pi * 0.1, rtol=1e-7)
    np.testing.assert_allclose(r.fx, 0.0, atol=1e-8)


# ---------------------------------------------------------------------------
# Extended model

ALL = Terms(sine_lift=True, lev=True, added_mass=True, rotational=True)
CONST = ExtendedConstants(cl_pos=1.3, cl_neg=-1.1, cl_sin=0.4, cl_lev=0.7, cd0=0.12, cd2=2.4,
                          g_am=0.9, g_rot=1.1)


@pytest.mark.parametrize('formulation', ['wind', 'chord'])
def test_scalar_path_equals_vectorised_forces(formulation):
    kin = Kinematics.from_degrees(h0=1.0, k=K, theta_m_deg=10, theta0_deg=30, phi_deg=90,
                                  beta_deg=10)
    model = ExtendedModel(CONST, replace_terms(ALL, formulation=formulation), 0.25)
    iv = InducedVelocity(0.03, -0.07)
    t, fx, fz, _ = model.forces(kin, iv, 500, cell_average=False)
    m = Motion.from_kinematics(kin, t)
    st = model.state(iv, kin.period / 500, kin.beta)
    out = np.array([st.force_scalar(float(m.hdot[i]), float(m.hddot[i]), float(m.theta[i]),
                                    float(m.thetadot[i]), float(m.thetaddot[i]))
                    for i in range(t.size)])
    np.testing.assert_allclose(out[:, 0], fx, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[:, 1], fz, rtol=0, atol=1e-12)


def replace_terms(terms, **kw):
    from dataclasses import replace
    return replace(terms, **kw)


def test_causal_jones_scalar_path_settles_to_periodic_jones_model():
    kin = Kinematics.from_degrees(h0=1.0, k=K, theta_m_deg=0, theta0_deg=30, phi_deg=90)
    model = ExtendedModel(CONST, replace_terms(ALL, wagner='jones'), 0.25)
    iv = InducedVelocity(0.02, 0.0)
    n = 400
    t, fx, fz, _ = model.forces(kin, iv, n, cell_average=False)
    m = Motion.from_kinematics(kin, t)
    st = model.state(iv, kin.period / n)
    rows = [(float(m.hdot[i]), float(m.hddot[i]), float(m.theta[i]), float(m.thetadot[i]),
             float(m.thetaddot[i])) for i in range(n)]
    for _ in range(40):
        out = np.array([st.force_scalar(*r) for r in rows])
    assert np.max(np.abs(out[:, 1] - fz)) < 0.05 * np.max(np.abs(fz))
    assert np.mean(np.abs(out[:, 1] - fz)) < 0.01 * np.max(np.abs(fz))


def test_chord_formulation_circulatory_force_is_normal_to_chord():
    kin = Kinematics.from_degrees(1.0, K, 10, 30, 90)
    model = ExtendedModel(CONST, replace_terms(ALL, formulation='chord', wagner='theodorsen'))
    t, _, _, contrib = model.forces(kin, InducedVelocity(0.0, -0.05), 256)
    th = kin.pitch(t)
    cx, cz = contrib['circulatory']
    np.testing.assert_allclose(-cx * np.cos(th) + cz * np.sin(th), 0.0, atol=1e-13)
    rx, rz = contrib['rotational']
    np.testing.assert_allclose(-rx * np.cos(th) + rz * np.sin(th), 0.0, atol=1e-13)


def test_zero_motion_limits():
    kin = Kinematics(h0=1e-12, k=K, theta_m=0.2, theta0=0.0)
    t, m = _motion(kin, 128)
    fx, fz = added_mass_force(m)
    assert np.max(np.abs(fx)) < 1e-11 and np.max(np.abs(fz)) < 1e-11
    assert np.max(np.abs(rotational_circulation(m.thetadot))) == 0.0
    # a steady plate: the Wagner lag changes nothing (C(0) = 1), unsteady terms vanish
    iv = InducedVelocity(0.0, 0.0)
    quasi = ExtendedModel(CONST, Terms(induced=False, sine_lift=True, lev=True)
                          ).forces(kin, iv, 128)
    full = ExtendedModel(CONST, replace_terms(ALL, induced=False, wagner='theodorsen')
                         ).forces(kin, iv, 128)
    np.testing.assert_allclose(full[1], quasi[1], atol=1e-10)
    np.testing.assert_allclose(full[2], quasi[2], atol=1e-10)
    # steady plate at θm = 0.2 rad: lift ½(Cl+ + cl_sin sin 0.4), drag ½(cd0 + cd2 θm²)
    lift = 1.3 + 0.4 * math.sin(0.4) + 0.7 * math.sin(0.2) ** 2
    assert quasi[2][0] == pytest.approx(0.5 * lift, rel=1e-9)
    assert quasi[1][0] == pytest.approx(0.5 * (0.12 + 2.4 * 0.04), rel=1e-9)


def test_self_consistent_induced_velocity_satisfies_momentum_theory():
    kin = Kinematics.from_degrees(1.0, K, 10, 30, 90)
    model = ExtendedModel(CONST, replace_terms(ALL, wagner='theodorsen'))
    r = model.predict(kin, n=2000)
    assert r.converged and r.iterations < 50
    rx, rz = residual(r.induced, r.mean_fx, r.mean_fz, kin.h0)
    assert abs(rx) < 1e-8 and abs(rz) < 1e-8
    # given the same means ("Option 1" path) the forces are identical
    r1 = model.predict(kin, n=2000, mean_forces=(r.mean_fx, r.mean_fz))
    np.testing.assert_allclose(r1.fz, r.fz, atol=1e-7)
    iv = induced_velocity(r.mean_fx, r.mean_fz, kin.h0)
    assert iv.w == pytest.approx(r.induced.w, abs=1e-8)


def test_terms_validation():
    with pytest.raises(ValueError, match='formulation'):
        Terms(formulation='body')
    with pytest.raises(ValueError, match='wagner'):
        Terms(wagner='sears')
    with pytest.raises(ValueError, match='cd0'):
        ExtendedConstants(cd0=float('nan'))
    assert Terms(added_mass=True, rotational=True).constant_names() == (
        'cl_pos', 'cl_neg', 'cd0', 'cd2', 'g_am', 'g_rot')


def test_accelerations_for_the_estimator():
    kin = Kinematics.from_degrees(0.8, 1.2, 10, 30, 70)
    t = kin.period_samples(300)
    hdd, tdd = harmonic_accelerations(kin.k, kin.plunge(t) + 0.1, kin.pitch(t), kin.theta_m,
                                      h_off=0.1)
    np.testing.assert_allclose(hdd, kin.plunge_accel(t), atol=1e-14)
    np.testing.assert_allclose(tdd, kin.pitch_accel(t), atol=1e-14)
    # causal differentiator: delay dt/2 + τ, amplitude 1/sqrt(1 + (ωτ)²) at low ωτ
    dt, tau = kin.period / 2000, 0.02
    d = CausalDerivative(dt, tau)
    tt = np.arange(20000) * dt
    out = np.array([d.step(v) for v in kin.plunge_rate(tt)])
    lagged = kin.plunge_accel(tt - dt / 2 - tau) / math.sqrt(1 + (kin.k * tau) ** 2)
    tail = slice(10000, None)
    assert np.max(np.abs(out[tail] - lagged[tail])) < 2e-3 * np.max(np.abs(lagged))
    assert CausalDerivative(0.1).step(3.0) == 0.0


def test_garrick_suction_quasi_steady_limit_is_glauert_a0_at_mid_chord():
    """k → 0 (C → 1): σ = θ + (½ − x_p) θ̇ − ḣ, the mid-chord angle (Glauert's A0)."""
    kin = Kinematics.from_degrees(h0=1000.0, k=1e-5, theta_m_deg=3, theta0_deg=2, phi_deg=60)
    t = kin.period_samples(64)
    pivot = 0.1
    r = theodorsen_garrick(kin, t, pivot)
    a0 = kin.pitch(t) + (0.5 - pivot) * kin.pitch_rate(t) - kin.plunge_rate(t)
    np.testing.assert_allclose(r.suction, math.pi * a0 ** 2, rtol=1e-3)
    # and the circulatory lift is 2π × the three-quarter-chord angle (Pistolesi)
    q = kin.pitch(t) + (0.75 - pivot) * kin.pitch_rate(t) - kin.plunge_rate(t)
    np.testing.assert_allclose(r.lift_circulatory, math.pi * q, rtol=1e-3)


def test_travel_clock_lag_matches_jones_at_unit_speed_and_an_ode_solution():
    from scipy.integrate import solve_ivp
    from npam_ros.models.unsteady import JONES_A, JONES_B, periodic_jones_travel
    k, n = K, 1000
    t = Kinematics(k=k).period_samples(n)
    y = np.array([0.3 + np.cos(k * t) + 0.4 * np.sin(2 * k * t), np.sin(k * t)])
    np.testing.assert_allclose(periodic_jones_travel(y, np.ones(n), k),
                               periodic_filter(y, k, 'jones'), atol=1e-6)

    # time-varying speed: periodic solution against a long ODE integration
    def speed(tt):
        return 1.0 + 0.5 * np.cos(k * tt)

    def rhs(tt, x):
        u = math.cos(k * tt)
        return [2 * b * speed(tt) * (u - xi) for b, xi in zip(JONES_B, x)]
    period = 2 * math.pi / k
    sol = solve_ivp(rhs, (0.0, 40 * period), [0.0, 0.0], t_eval=39 * period + t,
                    rtol=1e-10, atol=1e-12)
    ref = (1 - sum(JONES_A)) * np.cos(k * t) + JONES_A[0] * sol.y[0] + JONES_A[1] * sol.y[1]
    got = periodic_jones_travel(np.cos(k * t), speed(t), k)
    assert np.max(np.abs(got - ref)) < 1e-5


def test_travel_clock_scalar_path_settles_to_the_periodic_solution():
    kin = Kinematics.from_degrees(h0=1.0, k=K, theta_m_deg=10, theta0_deg=30, phi_deg=90)
    model = ExtendedModel(CONST, replace_terms(ALL, wagner='travel'), 0.25)
    iv = InducedVelocity(0.01, -0.04)
    n = 400
    t, fx, fz, _ = model.forces(kin, iv, n, cell_average=False)
    m = Motion.from_kinematics(kin, t)
    st = model.state(iv, kin.period / n)
    rows = [(float(m.hdot[i]), float(m.hddot[i]), float(m.theta[i]), float(m.thetadot[i]),
             float(m.thetaddot[i])) for i in range(n)]
    for _ in range(30):
        out = np.array([st.force_scalar(*r) for r in rows])
    assert np.mean(np.abs(out[:, 1] - fz)) < 0.01 * np.max(np.abs(fz))


@pytest.mark.parametrize('pivot', [0.25, 0.5])
def test_extended_model_with_theory_constants_reduces_to_theodorsen_at_small_amplitude(pivot):
    """cl_sin = π (C = π sin 2α ≈ 2π α), gains 1, C(k) lag, no v_i: F̂z → Theodorsen's lift."""
    const = ExtendedConstants(cl_pos=0.0, cl_neg=0.0, cl_sin=math.pi, cd0=0.0, cd2=0.0,
                              g_am=1.0, g_rot=1.0)
    terms = Terms(induced=False, sine_lift=True, added_mass=True, rotational=True,
                  wagner='theodorsen')
    rel = []
    for eps in (0.02, 0.01):
        kin = Kinematics(h0=eps, k=K, theta_m=0.0, theta0=eps, phi=math.radians(80))
        model = ExtendedModel(const, terms, pivot)
        t, fx, fz, _ = model.forces(kin, InducedVelocity(0.0, 0.0), 512)
        ref = theodorsen_garrick(kin, t, pivot)
        rel.append(np.max(np.abs(fz - ref.fz)) / np.max(np.abs(ref.fz)))
        # the x-force is second order in the amplitude in both
        assert np.max(np.abs(fx)) < 5 * eps * np.max(np.abs(fz))
    assert rel[0] < 3e-3
    # relative error O(ε²): Û = 1 + O(ε²), sin 2α = 2α + O(α³), cos θ = 1 + O(θ²)
    assert rel[0] / rel[1] == pytest.approx(4.0, rel=0.1)


def test_added_mass_moment_energy_balance_and_theodorsen_limit():
    from npam_ros.models.unsteady import ADDED_INERTIA, added_mass_moment
    kin = Kinematics.from_degrees(h0=0.8, k=1.2, theta_m_deg=10, theta0_deg=35, phi_deg=80,
                                  beta_deg=15)
    pivot = 0.3
    t = kin.period_samples(20000)
    m = Motion.from_kinematics(kin, t)
    fx, fz = added_mass_force(m, pivot, kin.beta)
    mom = added_mass_moment(m, pivot, kin.beta)
    # power into the fluid = rate of change of its kinetic energy (frame of the far fluid)
    vn = normal_velocity(m.hdot, m.theta, m.thetadot, pivot, kin.beta)
    energy = 0.5 * ADDED_MASS * vn ** 2 + 0.5 * ADDED_INERTIA * m.thetadot ** 2
    dt = t[1] - t[0]
    de = (np.roll(energy, -1) - np.roll(energy, 1)) / (2 * dt)
    vpx = m.hdot * math.sin(kin.beta) - 1.0
    vpz = m.hdot * math.cos(kin.beta)
    power = -(fx * vpx + fz * vpz + mom * m.thetadot)
    assert np.max(np.abs(power - de)) < 1e-6 * np.max(np.abs(de))
    # small angles: Theodorsen's non-circulatory moment + (π/4) Q (Munk part)
    for p in (0.25, 0.5):
        rel = []
        for theta0 in (0.02, 0.01):
            kin = Kinematics(h0=1.0, k=K, theta_m=0.0, theta0=theta0, phi=math.radians(70))
            t, m = _motion(kin, 500)
            a = 2 * p - 1
            # Theodorsen (h down): πρb²[b a ḧ − U b (½ − a) α̇ − b² (⅛ + a²) α̈]; ours h up
            th_nc = math.pi / 4 * (-0.5 * a * m.hddot - 0.5 * (0.5 - a) * m.thetadot
                                   - 0.25 * (0.125 + a * a) * m.thetaddot)
            q = m.theta - m.hdot + (0.75 - p) * m.thetadot
            ref = th_nc + math.pi / 4 * q
            rel.append(np.max(np.abs(added_mass_moment(m, p) - ref)) / np.max(np.abs(ref)))
        # with h0/c = 1 the neglected terms (ḣ² sin θ, ...) are O(θ0) relative
        assert rel[0] < 0.03
        assert rel[0] / rel[1] == pytest.approx(2.0, rel=0.05)


def test_theodorsen_moment_is_the_quarter_chord_lift_plus_the_noncirculatory_part():
    """Theodorsen's moment: pure heave moves with the pivot as statics says, and steady
    incidence gives the quarter-chord lift's moment (x_p − ¼) F̂z."""
    heave = Kinematics(h0=0.1, k=0.7, theta_m=0.0, theta0=0.0)
    t = heave.period_samples(200)
    a, b = theodorsen_garrick(heave, t, 0.25), theodorsen_garrick(heave, t, 0.7)
    np.testing.assert_allclose(a.fz, b.fz, rtol=0, atol=1e-14)
    np.testing.assert_allclose(b.m - a.m, (0.7 - 0.25) * a.fz, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.m, a.m_noncirculatory, rtol=0, atol=1e-15)  # c/4: no circ.
    steady = Kinematics(h0=1e-12, k=0.7, theta_m=math.radians(3.0), theta0=0.0)
    r = theodorsen_garrick(steady, t, 0.0)
    np.testing.assert_allclose(r.m, -0.25 * math.pi * steady.theta_m, rtol=1e-9)
