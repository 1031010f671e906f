"""Property-based tests of the model library (hypothesis)."""

import math

from hypothesis import assume, example, given, settings, strategies as st
import numpy as np
import pytest

from npam_ros.models.coefficients import Coefficients
from npam_ros.models.npam import ConvergenceError, option1, option2
from npam_ros.core.kinematics import Kinematics
from npam_ros.models.momentum import induced_velocity, MomentumDomainError, residual

kinematics = st.builds(
    Kinematics,
    h0=st.floats(0.05, 3.0), k=st.floats(0.05, 5.0),
    theta_m=st.floats(-0.6, 0.6), theta0=st.floats(0.0, 1.0),
    phi=st.floats(-math.pi, math.pi), beta=st.floats(-0.5, 0.5))
nonzero_cl = st.floats(0.05, 3.0)
coefficients = st.builds(
    Coefficients,
    cl_pos=nonzero_cl, cl_neg=nonzero_cl.map(lambda x: -x),
    k1=st.floats(-0.3, 0.5), k2=st.floats(0.0, 5.0),
    cd_pos=st.floats(0.01, 2.0), cd_neg=st.floats(0.01, 2.0))
forces = st.floats(-5.0, 5.0)


@settings(max_examples=300, deadline=None)
@given(forces, forces, st.floats(0.05, 5.0))
@example(3.0, 5.960464477539063e-08, 3.0)  # the turbulent-wake limit: a double root
@example(5.01062451101867e-53, 2.7375565234330037e-56, 1.0)  # a tiny drag (found by CI)
def test_induced_velocity_satisfies_momentum_equations(fx, fz, h0):
    try:
        v = induced_velocity(fx, fz, h0)
    except MomentumDomainError:
        assume(False)
    rx, rz = residual(v, fx, fz, h0)
    scale = max(1.0, abs(fx), abs(fz))
    assert abs(rx) <= 1e-10 * scale and abs(rz) <= 1e-10 * scale
    assert v.u * fx <= 0.0 and v.w * fz <= 0.0


@pytest.mark.slow
@settings(max_examples=80, deadline=None)
@given(kinematics, coefficients, st.sampled_from(['constant', 'parabolic']))
def test_option2_is_finite_and_its_means_equal_its_inputs(kin, coeffs, e_model):
    try:
        r = option2(kin, coeffs, e_model, n=256)
    except ConvergenceError:
        assume(False)  # a clear, named failure is an allowed outcome
    assert np.all(np.isfinite(r.fx)) and np.all(np.isfinite(r.fz))
    assert abs(r.mean_fx - r.mean_fx_in) < 1e-8
    assert abs(r.mean_fz - r.mean_fz_in) < 1e-8


@settings(max_examples=80, deadline=None)
@given(kinematics, coefficients, st.sampled_from(['constant', 'parabolic']),
       st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))
def test_option1_is_finite_and_reproduces_mean_fx(kin, coeffs, e_model, mfx, mfz):
    try:
        r = option1(kin, coeffs, (mfx, mfz), e_model, n=256)
    except ValueError as exc:  # only the documented, named failures
        assert 'mean force' in str(exc) or 'mean unit x-force' in str(exc)
        return
    assert np.all(np.isfinite(r.fx)) and np.all(np.isfinite(r.fz))
    assert abs(r.mean_fx - mfx) <= 1e-12 * max(1.0, abs(mfx))
