"""Momentum theory: closed-form limits, root choice, domain errors (eqs. 2.27–2.76)."""

import math

import numpy as np
import pytest

from npam_ros.models.momentum import (axial_induced_velocity, hover_induced_speed,
                                      induced_velocity, MomentumDomainError, residual, solve_disc)


def test_zero_force_gives_zero_induced_velocity():
    v = induced_velocity(0.0, 0.0, 1.0)
    assert (v.u, v.w) == (0.0, 0.0)


@pytest.mark.parametrize('thrust,rho,area', [(1.0, 1.2, 0.06), (0.37, 1.0, 2.0),
                                             (25.0, 1.225, 0.5)])
def test_hover_limit_matches_eq_2_27(thrust, rho, area):
    # a hovering disc (U = 0) lifting T upward: v_i = sqrt(T / (2 rho S)) downward
    span = 1.0
    v = solve_disc(0.0, thrust, area / span, u_inf=0.0, rho=rho)
    assert v.u == 0.0
    assert v.w == pytest.approx(-math.sqrt(thrust / (2 * rho * area)), rel=1e-12)
    assert -v.w == pytest.approx(hover_induced_speed(thrust, rho, area), rel=1e-12)


def test_hover_nondimensional_eq_2_35():
    # eq. 2.35 with h0 = c: v_hat = sqrt(T_hat / 4), here as a hover-type disc in x
    t_hat = 0.8
    v = solve_disc(-t_hat, 0.0, 2.0, u_inf=0.0)
    assert v.u == pytest.approx(math.sqrt(t_hat / 4.0), rel=1e-12)


@pytest.mark.parametrize('t_hat,h0', [(0.01, 1.0), (0.3, 1.0), (2.0, 0.5), (10.0, 2.0)])
def test_axial_limit_matches_eq_2_61(t_hat, h0):
    v = induced_velocity(-t_hat, 0.0, h0)
    expected = axial_induced_velocity(t_hat, h0)
    assert v.u == pytest.approx(expected, rel=1e-12)
    assert v.w == 0.0
    # the closed form itself: T = 4 (h0/c) (v^2 + v)
    assert 4 * h0 * (expected ** 2 + expected) == pytest.approx(t_hat, rel=1e-12)


@pytest.mark.parametrize('fx,fz', [(-0.2, 0.54), (0.3, 0.8), (-1.0, -2.0), (0.05, -0.3),
                                   (0.5, 0.0001), (-3.0, 0.1)])
def test_general_solution_satisfies_eq_2_76(fx, fz):
    v = induced_velocity(fx, fz, 1.0)
    rx, rz = residual(v, fx, fz, 1.0)
    assert abs(rx) < 1e-12 and abs(rz) < 1e-12
    # root choice: induced velocity antiparallel to the force on the airfoil
    assert np.sign(v.u) == -np.sign(fx) and np.sign(v.w) == -np.sign(fz)


def test_lift_gives_downwash_and_thrust_gives_positive_u():
    v = induced_velocity(-0.2, 0.5, 1.0)  # thrust and lift, as in case 1003
    assert v.u > 0.0 and v.w < 0.0


def test_smallest_root_is_continuous_from_zero():
    forces = np.linspace(0.0, 0.999, 200)
    speeds = [induced_velocity(f, 0.0, 1.0).speed for f in forces]  # axial drag
    assert np.all(np.diff(speeds) > 0)
    assert speeds[-1] < 0.5  # far wake 1 - 2 s stays downstream


@pytest.mark.parametrize('scale', [1e-8, 1e-20, 1e-53, 1e-150])
def test_tiny_drag_is_the_linear_limit(scale):
    """|F| → 0 along the stream: ``v̂ = −F̂/(4 h0/c)`` (eq. 2.76 linearised), however small.

    The companion-matrix roots lose this root to rounding below ~1e-8 (a
    hypothesis example found it at 5e-53); the rising branch is solved directly.
    """
    v = induced_velocity(5.0 * scale, 0.0027 * scale, 2.0)
    assert v.u == pytest.approx(-5.0 * scale / 8.0, rel=1e-6)
    assert v.w == pytest.approx(-0.0027 * scale / 8.0, rel=1e-6)


def test_drag_beyond_turbulent_wake_limit_raises():
    # axial drag: F_hat <= 4 (h0/c) * max s(1 - s) = h0/c
    induced_velocity(0.999, 0.0, 1.0)
    with pytest.raises(MomentumDomainError, match='mean force'):
        induced_velocity(1.2, 0.0, 1.0)


@pytest.mark.parametrize('args,name', [((float('nan'), 0.0, 1.0), 'mean Fx'),
                                       ((0.0, float('inf'), 1.0), 'mean Fz'),
                                       ((0.1, 0.1, 0.0), 'h0'),
                                       ((0.1, 0.1, -1.0), 'h0')])
def test_bad_input_names_parameter(args, name):
    with pytest.raises(ValueError, match=name):
        induced_velocity(*args)
