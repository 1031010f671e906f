"""NPAM force model: Option 1 / Option 2 contracts, physical limits, bad input."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from npam_ros.models.cases import CASE_NAMES, thesis_case
from npam_ros.models.coefficients import Coefficients, ForceLaw
from npam_ros.core.units import KinematicsSI, Scale
from npam_ros.models.npam import (ConvergenceError, option1, option2, period_mean, predict,
                                  WingState)
from npam_ros.core.kinematics import Kinematics
from npam_ros.models.momentum import InducedVelocity, MomentumDomainError

E_MODELS = ('constant', 'parabolic')
SYMMETRIC = Coefficients(cl_pos=1.1, cl_neg=-1.1, k1=0.15, k2=2.0, cd_pos=0.5, cd_neg=0.5)


@pytest.mark.parametrize('name', CASE_NAMES)
@pytest.mark.parametrize('e_model', E_MODELS)
def test_option2_converges_and_reproduces_its_input_means(name, e_model):
    case = thesis_case(name)
    r = option2(case.kinematics, case.coefficients, e_model)
    assert r.converged and 1 <= r.iterations < 50
    assert abs(r.mean_fx - r.mean_fx_in) < 1e-8
    assert abs(r.mean_fz - r.mean_fz_in) < 1e-8
    assert r.history[-1] < 1e-8


@pytest.mark.parametrize('name', ['0002', '1003', '2000'])
def test_option2_fixed_point_does_not_depend_on_the_guess(name):
    case = thesis_case(name)
    a = option2(case.kinematics, case.coefficients, initial_guess=(0.0, 0.0))
    b = option2(case.kinematics, case.coefficients, initial_guess=(-0.5, 1.0))
    assert a.mean_fx == pytest.approx(b.mean_fx, abs=2e-8)
    assert a.mean_fz == pytest.approx(b.mean_fz, abs=2e-8)


@pytest.mark.parametrize('name', CASE_NAMES)
@pytest.mark.parametrize('e_model', E_MODELS)
def test_option1_output_mean_fx_equals_input(name, e_model):
    case = thesis_case(name)
    r = option1(case.kinematics, case.coefficients, (-0.2, 0.5), e_model)
    assert r.mean_fx == -0.2 or abs(r.mean_fx + 0.2) < 1e-15
    assert r.cl0 is not None and math.isfinite(r.cl0)
    # the sampled forces are C_L0 times the unit force (eqs. 2.44-2.45)
    unit = WingState(r.state.induced, r.state.law, 1.0)
    fx_u, fz_u, _ = unit.force(case.kinematics.plunge_rate(r.t), case.kinematics.pitch(r.t))
    np.testing.assert_allclose(r.fx, r.cl0 * fx_u, rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize('phi_deg', [30, 70, 90, 130])
def test_symmetric_constants_at_zero_mean_pitch_give_zero_mean_lift(phi_deg):
    kin = Kinematics.from_degrees(1.0, 1.41, 0.0, 30.0, phi_deg)
    r = option2(kin, SYMMETRIC)
    assert abs(r.mean_fz) < 1e-10 and abs(r.induced.w) < 1e-10
    # half-period antisymmetry: Fz(t + T/2) = -Fz(t), Fx(t + T/2) = Fx(t)
    half = len(r.t) // 2
    np.testing.assert_allclose(np.roll(r.fz, -half), -r.fz, atol=1e-12)
    np.testing.assert_allclose(np.roll(r.fx, -half), r.fx, atol=1e-12)
    r1 = option1(kin, SYMMETRIC, (r.mean_fx, 0.0))
    assert abs(r1.mean_fz) < 1e-10


def test_steady_airfoil_gives_half_cd_and_half_cl():
    law = ForceLaw(1.2, -0.9, SYMMETRIC)
    state = WingState(InducedVelocity(0.0, 0.0), law)
    fx, fz, alpha = state.force(0.0, math.radians(5.0))
    cl, cd = law.lift_drag(alpha)
    assert alpha == pytest.approx(math.radians(5.0))
    assert fx == pytest.approx(0.5 * cd) and fz == pytest.approx(0.5 * 1.2)
    fx, fz = state.force_scalar(0.0, math.radians(-5.0))
    assert fz == pytest.approx(0.5 * -0.9)


def test_pure_plunge_with_no_drag_gives_knoller_betz_thrust():
    # theta = 0: alpha = -eps, so Cl = -C sign(hdot) and F_x = -1/2 C |hdot| U_eff < 0
    kin = Kinematics(h0=1.0, k=1.41, theta_m=0.0, theta0=0.0, phi=0.0)
    big_e = Coefficients(1.0, -1.0, 0.0, 0.0, 1e-9, 1e-9)
    state = WingState(InducedVelocity(0.0, 0.0), ForceLaw(1.0, -1.0, big_e))
    fx, fz = period_mean(kin, state)

    def integrand(t):
        hd = kin.plunge_rate(t)
        return -0.5 * abs(hd) * math.sqrt(1 + hd * hd)
    # Cd = 0.2|Cl| after the cut-off: drag adds +1/2 U_eff Cd Vx = 0.1 U_eff
    drag, _ = quad(lambda t: 0.1 * math.sqrt(1 + kin.plunge_rate(t) ** 2), 0, kin.period)
    lift, _ = quad(integrand, 0, kin.period, points=[kin.period / 4, 3 * kin.period / 4])
    assert fx == pytest.approx((lift + drag) / kin.period, rel=1e-10)
    assert abs(fz) < 1e-12
    assert lift < 0.0


@pytest.mark.parametrize('name', ['0000', '1003', '2001'])
@pytest.mark.parametrize('e_model', E_MODELS)
def test_period_mean_matches_brute_force(name, e_model):
    case = thesis_case(name)
    r = option2(case.kinematics, case.coefficients, e_model)
    kin = case.kinematics
    t = kin.period_samples(400000)
    fx, fz, _ = r.state.force(kin.plunge_rate(t), kin.pitch(t))
    assert r.mean_fx == pytest.approx(np.mean(fx), abs=1e-5)
    assert r.mean_fz == pytest.approx(np.mean(fz), abs=1e-5)


@pytest.mark.parametrize('hdot,theta', [(0.9, 0.3), (-1.2, 0.1), (0.4, -0.6), (-0.1, -0.2)])
def test_forces_equal_thesis_eqs_2_40_to_2_42_with_psi_eps_plus_90(hdot, theta):
    # independent formulation: F_unit = 1/2 U^2 sgn / cos(chi), chi = chi0 sgn,
    # tan(chi0) = 1/E, Fx = -F cos(chi + psi), Fz = F sin(chi + psi), psi = eps + 90 deg
    u, w = 0.05, -0.12
    coeffs = thesis_case('1003').coefficients
    law = ForceLaw(1.0, -1.0, coeffs)
    fx, fz, alpha = WingState(InducedVelocity(u, w), law).force(hdot, theta)
    vx, vz = 1 + u, w - hdot
    eps = math.atan2(-vz, vx)
    sgn = 1.0 if theta - eps >= 0 else -1.0
    e = coeffs.efficiency[0] if sgn > 0 else coeffs.efficiency[1]
    chi = math.atan(1.0 / e) * sgn
    psi = eps + math.pi / 2
    f = 0.5 * (vx * vx + vz * vz) * sgn / math.cos(chi)
    assert fx == pytest.approx(-f * math.cos(chi + psi), rel=1e-12)
    assert fz == pytest.approx(f * math.sin(chi + psi), rel=1e-12)


def test_scalar_and_vector_paths_agree():
    case = thesis_case('2003')
    for e_model in E_MODELS:
        r = option2(case.kinematics, case.coefficients, e_model)
        fx, fz, _ = r.state.force(np.array([0.7, -0.3]), np.array([0.2, 0.9]))
        for i, (hd, th) in enumerate([(0.7, 0.2), (-0.3, 0.9)]):
            sx, sz = r.state.force_scalar(hd, th)
            assert sx == pytest.approx(fx[i], rel=1e-13)
            assert sz == pytest.approx(fz[i], rel=1e-13)


def test_dimensional_round_trip_and_scale():
    scale = Scale(chord=0.03, span=0.1, rho=1.2, u_inf=0.5)
    si = KinematicsSI(0.03, 1.41 * 0.5 / (2 * math.pi * 0.03), 0.1, 0.5, 1.5)
    kin = si.to_hat(scale)
    assert kin.k == pytest.approx(1.41, rel=1e-14) and kin.h0 == pytest.approx(1.0)
    assert si.frequency == pytest.approx(3.7401, rel=1e-4)
    assert KinematicsSI.from_hat(kin, scale).frequency == pytest.approx(si.frequency)
    assert scale.force_n(1.0) == pytest.approx(1.2 * 0.25 * 0.03 * 0.1)
    assert scale.reynolds(1.5e-5) == pytest.approx(1000.0)


@pytest.mark.parametrize('kwargs,name', [
    (dict(k=0.0), 'k'), (dict(k=-1.0), 'k'), (dict(h0=0.0), 'h0'), (dict(h0=-2.0), 'h0'),
    (dict(k=float('nan')), 'k'), (dict(theta_m=2.0), 'theta_m'),
    (dict(phi=float('inf')), 'phi')])
def test_bad_kinematics_raise_naming_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        Kinematics(**kwargs)


def test_bad_model_input_raises_naming_the_parameter():
    case = thesis_case('1003')
    kin, c = case.kinematics, case.coefficients
    with pytest.raises(ValueError, match='option'):
        predict(kin, c, option=3)
    with pytest.raises(ValueError, match='e_model'):
        predict(kin, c, e_model='linear')
    with pytest.raises(ValueError, match='mean_forces'):
        predict(kin, c, option=1)
    with pytest.raises(ValueError, match='mean_fx'):
        option1(kin, c, (float('nan'), 0.0))
    with pytest.raises(ValueError, match='cl_pos'):
        Coefficients(0.0, -1.0, 0.1, 2.0, 0.5, 0.5)  # E = 0
    with pytest.raises(ValueError, match='cd_pos'):
        Coefficients(1.0, -1.0, 0.1, 2.0, float('inf'), 0.5)
    with pytest.raises(ValueError, match='tol'):
        option2(kin, c, tol=0.0)
    with pytest.raises(MomentumDomainError, match='mean force'):
        option1(kin, c, (3.0, 0.0))  # drag with no momentum-theory solution


def test_option2_failure_is_reported_clearly():
    case = thesis_case('1003')
    with pytest.raises(ConvergenceError, match='did not converge'):
        option2(case.kinematics, case.coefficients, max_iter=2)
    draggy = Coefficients(0.3, -0.3, 30.0, 0.0, 30.0, 30.0)  # |E| = 0.01: drag dominated
    with pytest.raises(ConvergenceError, match='momentum-theory domain'):
        option2(case.kinematics, draggy)
