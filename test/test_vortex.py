"""The discrete-vortex model (npam_ros.models.vortex) against closed forms and linear theory."""

import functools
import math

import numpy as np
import pytest
from scipy import integrate

from npam_ros.core.kinematics import Kinematics
from npam_ros.models.unsteady import theodorsen_garrick, wagner_jones
from npam_ros.core.section import naca_thickness_slope
from npam_ros.models.vortex import (blob_velocity, bound_circulation, bound_impulse,
                                    fourier_coefficients, friction_force, node_circulations,
                                    phase_average, relaxed_sheet, simulate, thickness_force,
                                    VortexParams, XI)

INVISCID_ATTACHED = dict(lesp_crit=math.inf, friction=0.0)
SMALL = {'heave': Kinematics(h0=0.02, k=1.0, theta_m=0.0, theta0=0.0),
         'pitch': Kinematics(h0=1e-9, k=1.0, theta_m=0.0, theta0=math.radians(1.0))}
"""Small harmonic motions of the Theodorsen / Garrick convergence tests."""


@functools.lru_cache(maxsize=None)
def small_amplitude_run(motion: str, steps: int, pivot: float):
    """``(kin, params, simulate(...))`` of :data:`SMALL` ``motion`` at ``steps`` per period.

    Four periods, the far wake at 60 c, inviscid and attached; cached, so the
    force and the moment tests share the heave runs (a heave's flow does not
    depend on the pivot, only its moment does).
    """
    kin = SMALL[motion]
    prm = VortexParams(steps_per_period=steps, periods=4, far_wake=60.0, **INVISCID_ATTACHED)
    return kin, prm, simulate(kin, prm, pivot=pivot)


def test_uniform_through_flow_is_the_flat_plate_at_incidence():
    """W = sin α: A0 = sin α, A1..3 = 0, Γ = π sin α (Cl = 2π sin α)."""
    a = fourier_coefficients(np.full(XI.size, math.sin(0.1)))
    assert a[0] == pytest.approx(math.sin(0.1), rel=1e-12)
    assert np.abs(a[1:]).max() < 1e-12
    assert bound_circulation(a) == pytest.approx(math.pi * math.sin(0.1), rel=1e-12)


@pytest.mark.parametrize('pivot', [0.0, 0.25, 0.5])
def test_pitch_rate_gives_the_kramer_circulation(pivot):
    """W = (ξ − x_p) θ̇: Γ = π θ̇ (3/4 − x_p) (Sane & Dickinson 2002)."""
    a = fourier_coefficients((XI - pivot) * 0.7)
    assert a[0] == pytest.approx((0.5 - pivot) * 0.7, abs=1e-12)
    assert a[1] == pytest.approx(0.35, rel=1e-9)
    assert bound_circulation(a) == pytest.approx(math.pi * 0.7 * (0.75 - pivot), rel=1e-9)


def _gamma_xi(a, xi):
    th = np.arccos(1.0 - 2.0 * xi)
    b = a[4] if len(a) > 4 else 0.0
    return 2.0 * (a[0] * (1 + np.cos(th)) / np.sin(th) + b * (1 - np.cos(th)) / np.sin(th)
                  + sum(a[n] * np.sin(n * th) for n in (1, 2, 3)))


def _through_flow(a, xi):
    """Normal velocity the sheet ``a`` induces at ``xi`` (Cauchy principal value).

    ``(1/2π) ⨍ γ(ξ) dξ / (ξ − x)``, up to a sign common to every sheet, in
    ``ξ = (1 − cos ϑ)/2`` where ``γ dξ`` is regular at both edges.
    """
    b = a[4] if len(a) > 4 else 0.0
    t0 = math.acos(1.0 - 2.0 * xi)

    def f(th):
        g = (a[0] * (1 + math.cos(th)) + b * (1 - math.cos(th))
             + sum(a[n] * math.sin(n * th) for n in (1, 2, 3)) * math.sin(th))
        d = math.cos(t0) - math.cos(th)
        pole = (th - t0) / d if abs(d) > 1e-14 else 1.0 / math.sin(t0)
        return g * 2.0 * pole / (2 * math.pi)
    return integrate.quad(f, 0.0, math.pi, weight='cauchy', wvar=t0, limit=400)[0]


@pytest.mark.parametrize('a', [np.array([0.3, -0.2, 0.15, 0.05]),
                               np.array([0.3, -0.2, 0.15, 0.05, -0.12])])
def test_bound_sheet_circulation_and_moment_by_quadrature(a):
    """Γ_b and the first moment of the sheet (with or without the trailing-edge term B)
    equal direct quadratures of γ(ξ)."""
    gam = integrate.quad(lambda x: _gamma_xi(a, x), 0, 1, limit=200)[0]
    mom = integrate.quad(lambda x: _gamma_xi(a, x) * x, 0, 1, limit=200)[0]
    assert bound_circulation(a) == pytest.approx(gam, rel=1e-6)
    # the impulse of the sheet at the origin along +x is (Γ z, −Γ x) summed: (0, −M1)
    imp = bound_impulse(a, np.zeros(2), np.array([1.0, 0.0]))
    assert imp[0] == pytest.approx(0.0, abs=1e-15)
    assert -imp[1] == pytest.approx(mom, rel=1e-6)
    assert node_circulations(a).sum() == pytest.approx(gam, rel=1e-3)


def test_trailing_edge_term_induces_the_mirror_uniform_through_flow():
    """``B (1 − cos ϑ)/sin ϑ`` induces a uniform through-flow opposite to ``A0``'s, so the
    relaxed sheet cancels the same ``W`` as the Kutta sheet: its induced flow is that
    of ``Ā`` at every chord point (Cauchy principal-value quadrature)."""
    abar = fourier_coefficients(np.sin(0.2) + (XI - 0.25) * 0.6 + 0.3 * XI ** 2)
    for kappa in (1.0, 0.5, 0.0):
        sheet = relaxed_sheet(abar, kappa)
        assert sheet[0] - sheet[4] == pytest.approx(abar[0], abs=1e-15)
        for xi in (0.1, 0.4, 0.77):
            assert _through_flow(sheet, xi) == pytest.approx(_through_flow(abar, xi), abs=1e-7)
        # only the circulation changes: κ times the Kutta circulation
        assert bound_circulation(sheet) == pytest.approx(kappa * bound_circulation(abar),
                                                         abs=1e-15)
    b_only = np.array([0.0, 0.0, 0.0, 0.0, 0.1])
    a_only = np.array([0.1, 0.0, 0.0, 0.0])
    for xi in (0.1, 0.5, 0.9):
        assert _through_flow(b_only, xi) == pytest.approx(-_through_flow(a_only, xi), rel=1e-6)


def test_blob_far_field_is_a_clockwise_point_vortex_and_the_core_is_regular():
    v = blob_velocity(np.array([0.0 + 2.0j, 3.0 + 0.0j, 0.0j]), np.array([0.0j]),
                      np.array([2.0]), 0.01)
    # above a clockwise vortex the air moves downstream (+x), to its right it moves down
    assert v[0] == pytest.approx(2.0 / (2 * math.pi * 2.0), rel=1e-6)
    assert v[1] == pytest.approx(-2.0j / (2 * math.pi * 3.0), rel=1e-6)
    assert v[2] == 0.0


def test_blob_sums_equal_the_vatistas_formula_term_by_term_for_every_shape():
    """The compiled sums against the formula summed in Python: one strength set, several
    sets at once (each column the one-set answer), per-source cores, a 2-D target array;
    at |d| = δ one blob moves the air at Γ / (2√2 π δ)."""
    rng = np.random.default_rng(7)
    tg = rng.normal(size=5) + 1j * rng.normal(size=5)
    src = rng.normal(size=7) + 1j * rng.normal(size=7)
    gam, core = rng.normal(size=(7, 3)), rng.uniform(0.01, 0.3, 7)

    def direct(z, g, d):
        return sum(gj * ((z - sj).imag - 1j * (z - sj).real)
                   / (2 * math.pi * math.sqrt(abs(z - sj) ** 4 + dj ** 4))
                   for sj, gj, dj in zip(src, g, d))
    many = blob_velocity(tg, src, gam, core)
    assert many.shape == (5, 3)
    for r in range(3):
        one = blob_velocity(tg, src, gam[:, r], core)
        assert one.shape == (5,)
        np.testing.assert_allclose(many[:, r], one, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(one, [direct(z, gam[:, r], core) for z in tg],
                                   rtol=1e-12, atol=1e-14)
    grid = blob_velocity(tg.reshape(5, 1) + np.zeros((1, 2)), src, gam[:, 0], 0.05)
    assert grid.shape == (5, 2)
    np.testing.assert_allclose(grid[:, 1], [direct(z, gam[:, 0], [0.05] * 7) for z in tg],
                               rtol=1e-12, atol=1e-14)
    at_core = blob_velocity(np.array([0.1j]), np.array([0j]), np.array([1.0]), 0.1)
    assert abs(at_core[0]) == pytest.approx(1.0 / (2 * math.sqrt(2) * math.pi * 0.1), rel=1e-12)
    assert blob_velocity(tg, np.zeros(0, dtype=complex), np.zeros((0, 2)), 0.1).shape == (5, 2)


def test_blasius_friction_closed_form():
    f = friction_force(np.array([1.0, -4.0]), np.array([[1.0, 0.0], [0.0, 1.0]]),
                       VortexParams(reynolds=1000.0))
    cf1 = 2 * 1.328 / math.sqrt(1000.0)
    assert f[0] == pytest.approx([0.5 * cf1, 0.0], rel=1e-12)
    assert f[1, 1] == pytest.approx(-0.5 * 2 * 1.328 / math.sqrt(4000.0) * 16.0, rel=1e-12)


@pytest.fixture(scope='module')
def impulsive_start():
    """A plate at 5° started impulsively (no plunge, no pitch motion), inviscid, attached."""
    kin = Kinematics(h0=1e-9, k=0.2, theta_m=math.radians(5.0), theta0=0.0)
    prm = VortexParams(steps_per_period=1000, periods=2, **INVISCID_ATTACHED)
    return kin, simulate(kin, prm)


@pytest.mark.slow
def test_impulsive_start_follows_wagner(impulsive_start):
    """Lift / steady lift follows Wagner's function (Jones' fit) over s = 2t̂ = 2…40.

    The first semichords are within 0.04: the lumped starting vortex converges
    slowly there (0.70 at Δt̂ = T̂/1000, 0.69 at T̂/2000 against 0.666 at s = 2).
    """
    kin, r = impulsive_start
    steady = math.pi * math.sin(kin.theta_m)     # F̂z = Γ, Cz = 2π sin α
    for s, tol in ((2.0, 0.04), (4.0, 0.02), (8.0, 0.02), (16.0, 0.02), (40.0, 0.02)):
        i = int(np.argmin(np.abs(2.0 * r.t - s)))
        assert r.fz[i] / steady == pytest.approx(float(wagner_jones(2.0 * r.t[i])), abs=tol)


@pytest.mark.slow
def test_impulsive_start_settles_on_kutta_joukowski(impulsive_start):
    """Far from the start: F̂z = π sin α, and no force along the stream (d'Alembert)."""
    kin, r = impulsive_start
    late = r.t > 45.0
    steady = math.pi * math.sin(kin.theta_m)
    assert r.fz[late].mean() == pytest.approx(steady, rel=0.01)
    assert abs(r.fx[late].mean()) < 0.005 * steady
    assert not r.lev.any()


@pytest.mark.slow
@pytest.mark.parametrize('motion', ['heave', 'pitch'])
def test_small_amplitude_converges_to_theodorsen_garrick(motion):
    """Small harmonic motion: Theodorsen's lift and Garrick's thrust, closer as Δt̂ → 0.

    First harmonic of Cz against Theodorsen (1935): amplitude ratio 1.09,
    1.07, 1.05 and phase 4.0°, 2.7°, 1.9° at 125, 250, 500 steps per period
    (the discrete near wake); mean Ct against Garrick (1936) within 5 %.
    """
    # the heave about mid-chord: the same flow as about c/4, and the moment test's runs
    pivot = 0.5 if motion == 'heave' else 0.25
    errors = []
    for steps in (250, 500):
        kin, prm, r = small_amplitude_run(motion, steps, pivot)
        fx, fz = phase_average(r, prm)[:2]
        t = kin.period_samples(steps)
        lin = theodorsen_garrick(kin, t, pivot)
        ratio = np.fft.rfft(2 * fz)[1] / np.fft.rfft(lin.cz)[1]
        errors.append((abs(abs(ratio) - 1.0), abs(math.degrees(np.angle(ratio)))))
        assert (-2 * fx).mean() == pytest.approx(lin.ct.mean(), rel=0.05)
        assert abs((2 * fz).mean()) < 0.01 * np.abs(lin.cz).max()
    assert errors[1][0] < errors[0][0] and errors[1][1] < errors[0][1]
    assert errors[1][0] < 0.05 and errors[1][1] < 2.5


def test_leading_edge_shedding_caps_the_lesp():
    kin = Kinematics.from_degrees(theta_m_deg=10.0, phi_deg=90.0)
    r = simulate(kin, VortexParams(lesp_crit=0.2, steps_per_period=125, periods=2))
    assert r.lev.any() and not r.lev.all()
    assert np.abs(r.a0).max() <= 0.2 + 1e-12
    free = simulate(kin, VortexParams(lesp_crit=math.inf, steps_per_period=125, periods=2))
    assert np.abs(free.a0).max() > 0.4
    assert not free.lev.any()


@pytest.mark.parametrize('field,value', [('lesp_crit', 0.0), ('lesp_crit', float('nan')),
                                         ('friction', -1.0), ('reynolds', 0.0),
                                         ('steps_per_period', 10), ('steps_per_period', 100.5),
                                         ('periods', 1), ('average_from', 4),
                                         ('core', 0.0), ('far_wake', -1.0), ('diffusion', -1.0),
                                         ('kutta', 1.5), ('kutta', -0.1),
                                         ('kutta', float('nan')), ('thickness', -0.01),
                                         ('thickness', 0.5), ('thickness', float('nan'))])
def test_bad_parameters_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        VortexParams(**{field: value})


@pytest.mark.slow
def test_suction_basis_is_garricks_leading_edge_suction(impulsive_start):
    """Attached steady plate: ``π A0² e_t`` with ``A0 = sin α`` (Garrick 1936 suction)."""
    kin, r = impulsive_start
    late = r.t > 45.0
    a = kin.theta_m
    s = math.pi * math.sin(a) ** 2
    assert r.sx[late].mean() == pytest.approx(s * math.cos(a), rel=0.01)
    assert r.sz[late].mean() == pytest.approx(-s * math.sin(a), rel=0.01)
    # suction 0 turns it into drag: the force then lies along the chord, F̂x = F̂z tan α
    full = simulate(kin, VortexParams(steps_per_period=1000, periods=2, friction=0.0,
                                      lesp_crit=math.inf, suction=0.0))
    assert full.fx[late].mean() == pytest.approx(full.fz[late].mean() * math.tan(a), rel=0.01)


@pytest.mark.slow
def test_viscous_core_growth_keeps_kutta_joukowski_and_slows_near_wake_swirl():
    """Lamb–Oseen growth of the free cores (``diffusion``) smooths the wake, not the lift.

    Far from the impulsive start the plate's lift is still π sin α (the
    starting vortex is far away); the core radius after an age τ is
    ``√(δ0² + 5.03 τ/Re)``, so a vortex near the plate induces less swirl.
    """
    kin = Kinematics(h0=1e-9, k=0.2, theta_m=math.radians(5.0), theta0=0.0)
    prm = VortexParams(steps_per_period=400, periods=2, diffusion=1.0, reynolds=100.0,
                       **INVISCID_ATTACHED)
    r = simulate(kin, prm)
    late = r.t > 45.0
    assert r.fz[late].mean() == pytest.approx(math.pi * math.sin(kin.theta_m), rel=0.01)
    grown = blob_velocity(np.array([0.05 + 0.0j]), np.array([0.0j]), np.array([1.0]),
                          math.sqrt(0.01 ** 2 + 5.026 * 10.0 / 100.0))
    fresh = blob_velocity(np.array([0.05 + 0.0j]), np.array([0.0j]), np.array([1.0]), 0.01)
    assert abs(grown[0]) < 0.2 * abs(fresh[0])


@pytest.mark.slow
@pytest.mark.parametrize('kappa', [0.75, 0.5, 0.25])
def test_relaxed_trailing_edge_scales_the_steady_lift_and_keeps_dalembert(kappa):
    """Plate at rest at 5°, trailing-edge condition κ: far from the start F̂z = κ π sin α,
    no drag, and the leading-edge singularity ``A0 = (1 + κ)/2 · sin α``."""
    kin = Kinematics(h0=1e-9, k=0.2, theta_m=math.radians(5.0), theta0=0.0)
    r = simulate(kin, VortexParams(steps_per_period=500, periods=2, kutta=kappa,
                                   **INVISCID_ATTACHED))
    late = r.t > 45.0
    lift = math.pi * math.sin(kin.theta_m)
    assert r.fz[late].mean() == pytest.approx(kappa * lift, rel=0.01)
    assert abs(r.fx[late].mean()) < 0.005 * lift
    assert r.a0[late].mean() == pytest.approx(0.5 * (1 + kappa) * math.sin(kin.theta_m),
                                              rel=1e-3)


@pytest.mark.slow
def test_no_circulation_leaves_the_added_mass_of_a_heaving_plate():
    """κ = 0: nothing is shed and the force is the non-circulatory one, ``F̂z = −(π/4) ḧ``
    (added mass ``π ρ c²/4``; Theodorsen 1935), with no force along the stream."""
    kin = Kinematics(h0=0.1, k=1.41, theta_m=0.0, theta0=0.0)
    r = simulate(kin, VortexParams(steps_per_period=250, periods=2, kutta=0.0,
                                   **INVISCID_ATTACHED))
    hdd = kin.plunge_accel(r.t)
    assert np.abs(r.fz[1:-1] + 0.25 * math.pi * hdd[1:-1]).max() < 1e-3 * np.abs(hdd).max()
    assert np.abs(r.fx).max() < 1e-12


def test_local_speed_lesp_caps_a0_at_lesp_times_the_leading_edge_speed():
    """``lesp_local``: the leading edge sheds when |A0| exceeds LESP_c |V_LE|, so where it
    sheds |A0| equals that cap; at rest (|V_LE| = 1) it is the freestream criterion."""
    kin = Kinematics.from_degrees(theta_m_deg=10.0, phi_deg=90.0)
    prm = VortexParams(lesp_crit=0.15, steps_per_period=125, periods=2, lesp_local=True)
    r = simulate(kin, prm)
    t = r.t
    en = np.sin(kin.pitch(t)) + 1j * np.cos(kin.pitch(t))
    v_le = np.abs(1.0 - (kin.plunge_rate(t) * 1j + 0.25 * kin.pitch_rate(t) * en))
    cap = 0.15 * v_le
    assert r.lev.any() and not r.lev.all()
    assert np.all(np.abs(r.a0) <= cap + 1e-12)
    np.testing.assert_allclose(np.abs(r.a0[r.lev]), cap[r.lev], rtol=1e-10)
    assert cap.max() > 1.5 * 0.15                      # the plunge speeds the edge up
    rest = Kinematics(h0=1e-9, k=0.2, theta_m=math.radians(15.0), theta0=0.0)
    a = simulate(rest, VortexParams(lesp_crit=0.1, steps_per_period=125, periods=2))
    b = simulate(rest, VortexParams(lesp_crit=0.1, steps_per_period=125, periods=2,
                                    lesp_local=True))
    assert a.lev.any()
    np.testing.assert_allclose(b.fz, a.fz, rtol=1e-6, atol=1e-9)


def _naca_half_thickness(xi, t):
    """Closed-trailing-edge NACA four-digit thickness (the OpenFOAM mesh's section)."""
    return 5 * t * (0.2969 * np.sqrt(xi) - 0.1260 * xi - 0.3516 * xi ** 2 + 0.2843 * xi ** 3
                    - 0.1036 * xi ** 4)


def test_naca_slope_integrates_to_the_section_with_its_maximum_at_thirty_percent():
    """∫₀^ξ y_t' = y_t (the NACA four-digit formula, closed trailing edge as the mesh's);
    NACA 0012: y_t(0.3) = 0.06 = t/2 and y_t(1) = 0."""
    for x in (0.05, 0.3, 0.7, 1.0):
        val, _ = integrate.quad(lambda q: 2 * q * naca_thickness_slope(q * q, 0.12), 0.0,
                                math.sqrt(x))           # ξ = q², regular at the nose
        assert val == pytest.approx(_naca_half_thickness(x, 0.12), abs=1e-9)
    assert _naca_half_thickness(0.3, 0.12) == pytest.approx(0.06, abs=2e-4)
    assert _naca_half_thickness(1.0, 0.12) == pytest.approx(0.0, abs=1e-15)
    assert naca_thickness_slope(0.29, 0.12) > 0 > naca_thickness_slope(0.31, 0.12)
    assert naca_thickness_slope(0.5, 0.24) == pytest.approx(2 * naca_thickness_slope(0.5, 0.12))


def _thickness_force_of(u, u_conv, a, theta=0.0, v=0.0, t=0.12):
    e_t, e_n = complex(math.cos(theta), -math.sin(theta)), complex(math.sin(theta),
                                                                   math.cos(theta))
    return thickness_force(np.broadcast_to(np.asarray(u, complex), XI.shape),
                           np.broadcast_to(np.asarray(u_conv, float), XI.shape),
                           np.asarray(a, float), e_t, e_n,
                           np.broadcast_to(np.asarray(v, complex), XI.shape), t)


def test_thickness_force_in_a_uniform_stream_vanishes():
    """No vortices, no sheet: ``p_u + p_l = −cos² θ`` everywhere, so
    ``F̂_T = −cos² θ ∫ y_t' = −cos² θ · y_t(1) = 0`` for the closed section:
    a body in a uniform stream has no force (d'Alembert).  The open-edge
    NACA formula (−0.1015) would leave −0.00126 cos² θ, a spurious thrust."""
    for theta in (0.0, 0.3):
        f = _thickness_force_of(0.0, 0.0, np.zeros(4), theta)
        assert abs(f) < 2e-5                 # the 64 nodes integrate y_t' to 1.1e-5
    assert _thickness_force_of(0.0, 0.0, np.zeros(4), t=0.0) == 0.0
    # a uniform plunge velocity w_n of the plate adds w_n², uniform along the chord too
    assert abs(_thickness_force_of(0.0, 0.0, np.zeros(4), v=2.5j)) < 1e-4


@pytest.mark.parametrize('xi_v', [0.1, 0.6])
def test_thickness_force_under_a_vortex_carried_by_the_stream(xi_v):
    """A vortex of strength Γ at height η above the chord, carried by the free
    stream (ż = U∞): the terms linear in Γ cancel (Galilean invariance), leaving
    ``p_u + p_l = −1 − u_t²`` (the uniform −1 has no force on the closed
    section).  Against an independent quadrature of the same integrand, and,
    for η ≪ the slope's scale, the closed form
    ``F̂_T ≈ −Γ²/(8π η) · y_t'(ξ_v)``: suction forward of the maximum
    thickness, drag aft of it."""
    eta, gam = 0.05, 0.8
    z_v = complex(xi_v, eta)
    u = blob_velocity(XI.astype(complex), np.array([z_v]), np.array([gam]), 1e-4)
    uc = (blob_velocity(XI.astype(complex), np.array([z_v]), np.array([[gam, 0.0]]), 1e-4)
          [:, 0]).real                                    # ż = (1, 0): Σ ż·u_i = u_x
    f = _thickness_force_of(u, uc, np.zeros(4))
    f_neg = _thickness_force_of(-u, -uc, np.zeros(4))
    assert f == pytest.approx(f_neg, abs=1e-12)           # quadratic in Γ

    def ut(x):
        return gam * eta / (2 * math.pi * ((x - xi_v) ** 2 + eta ** 2))
    ref, _ = integrate.quad(lambda x: (-1.0 - ut(x) ** 2) * naca_thickness_slope(x, 0.12),
                            0.0, 1.0, points=[xi_v], limit=400)
    assert f == pytest.approx(ref, rel=0.02)
    closed = -gam ** 2 / (8 * math.pi * eta) * float(naca_thickness_slope(xi_v, 0.12))
    assert f == pytest.approx(closed, rel=0.25)
    assert f * (1 if xi_v > 0.3 else -1) > 0


@pytest.mark.slow
def test_thickness_force_vanishes_in_steady_attached_flow():
    """Plate at rest at 5° after an impulsive start: the sheet settles on its ``A0`` term
    alone and the wake leaves, so the thickness adds no steady force (d'Alembert kept)
    although it does while the starting vortex is near.  With thickness 0 the model is
    the flat plate exactly."""
    kin = Kinematics(h0=1e-9, k=0.2, theta_m=math.radians(5.0), theta0=0.0)
    prm = VortexParams(steps_per_period=250, periods=2, thickness=0.12, **INVISCID_ATTACHED)
    r = simulate(kin, prm)
    flat = simulate(kin, VortexParams(steps_per_period=250, periods=2, **INVISCID_ATTACHED))
    late = r.t > 45.0
    lift = math.pi * math.sin(kin.theta_m)
    assert abs(r.fx_thickness[late].mean()) < 1e-4 * lift
    assert np.abs(r.fx_thickness[:20]).max() > 10 * abs(r.fx_thickness[late].mean())
    np.testing.assert_allclose(r.fx - r.fx_thickness, flat.fx, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(flat.fx_thickness, 0.0)


@pytest.mark.parametrize('pivot', [0.0, 0.25, 0.5])
def test_steady_plate_moment_is_thin_airfoil_theory(pivot):
    """At rest at 5°: the lift acts at the quarter chord, M̂ = (π/4) sin α cos α (4 x_p − 1).

    Thin-airfoil theory (Katz & Plotkin 2001 §5.2): nose-down about the
    leading edge, zero about c/4, nose-up about mid-chord.
    """
    kin = Kinematics(h0=1e-9, k=0.2, theta_m=math.radians(5.0), theta0=0.0)
    r = simulate(kin, VortexParams(steps_per_period=250, periods=2, **INVISCID_ATTACHED),
                 pivot=pivot)
    late = r.t > 45.0
    a = kin.theta_m
    expected = 0.25 * math.pi * math.sin(a) * math.cos(a) * (4.0 * pivot - 1.0)
    assert r.m[late].mean() == pytest.approx(expected, abs=2e-5)


def test_heave_moment_moves_with_the_pivot_as_statics_says():
    """Pure heave is the same motion for any pivot: M̂(p2) − M̂(p1) = (p2 − p1) F̂ along e_n."""
    kin = Kinematics(h0=0.3, k=1.0, theta_m=math.radians(4.0), theta0=0.0)
    prm = VortexParams(steps_per_period=125, periods=2, lesp_crit=0.2)
    a, b = simulate(kin, prm, pivot=0.25), simulate(kin, prm, pivot=0.6)
    np.testing.assert_allclose(a.fx, b.fx, rtol=0, atol=1e-12)
    th = kin.theta_m
    # the normal force through the pivots' line: F̂·e_n, e_n = (sin θ, cos θ)
    fn = (a.fx - a.fx_friction - a.fx_thickness) * math.sin(th) + \
        (a.fz - a.fz_friction - a.fz_thickness) * math.cos(th)
    np.testing.assert_allclose(b.m - a.m, (0.6 - 0.25) * fn, rtol=0, atol=1e-9)


@pytest.mark.slow
def test_small_amplitude_moment_converges_to_theodorsen():
    """Small heave and pitch about mid-chord: the first harmonic of M̂ → Theodorsen (1935).

    Amplitude ratio 1.008 and 1.004, phase −2.8° and −2.1° at 250 and 500
    steps per period (heave); the discrete near wake makes the difference.
    """
    for motion in ('heave', 'pitch'):
        errors = []
        for steps in (250, 500):
            kin, prm, r = small_amplitude_run(motion, steps, 0.5)
            m = r.m[steps:].reshape(-1, steps).mean(axis=0)
            lin = theodorsen_garrick(kin, kin.period_samples(steps), 0.5)
            ratio = np.fft.rfft(m)[1] / np.fft.rfft(lin.m)[1]
            errors.append((abs(abs(ratio) - 1.0), abs(math.degrees(np.angle(ratio)))))
            assert abs(m.mean()) < 0.01 * np.abs(lin.m).max()
        assert errors[1][0] <= errors[0][0] + 1e-3 and errors[1][1] < errors[0][1]
        assert errors[1][0] < 0.03 and errors[1][1] < 3.0


class _Mirrored:
    """A motion mirrored in the stroke plane: ĥ → −ĥ, θ → −θ, β → −β (the same period)."""

    def __init__(self, kin: Kinematics):
        self.kin, self.beta, self.period = kin, -kin.beta, kin.period

    def plunge(self, t):
        return -self.kin.plunge(t)

    def plunge_rate(self, t):
        return -self.kin.plunge_rate(t)

    def pitch(self, t):
        return -self.kin.pitch(t)

    def pitch_rate(self, t):
        return -self.kin.pitch_rate(t)


def test_the_mirrored_motion_gives_the_mirrored_wrench_exactly():
    """The whole model (LEV shedding, thickness force, friction, angular impulse) is
    symmetric about the chord line: the mirrored motion gives F̂x the same and F̂z, M̂ and
    the shed circulations opposite, to round-off, however chaotic the wake."""
    from dataclasses import replace
    from npam_ros.models.constants import load_vortex
    kin = Kinematics.from_degrees(theta_m_deg=10.0, phi_deg=70.0, beta_deg=5.0)
    prm = replace(load_vortex(), periods=3)
    a, b = simulate(kin, prm, 0.25), simulate(_Mirrored(kin), prm, 0.25)
    assert np.abs(a.lev).max() > 0.0                            # leading-edge vortices shed
    np.testing.assert_allclose(b.fx, a.fx, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.fz, -a.fz, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.m, -a.m, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.fx_thickness, a.fx_thickness, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.wake_gamma, -a.wake_gamma, rtol=0, atol=1e-12)
