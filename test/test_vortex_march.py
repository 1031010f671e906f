"""The vortex model marched on measured states (npam_ros.models.vortex_march)."""

import math

import numpy as np
import pytest

from npam_ros.core.kinematics import Kinematics
from npam_ros.models.constants import load_vortex
from npam_ros.models.vortex import simulate, VortexParams
from npam_ros.models.vortex_march import CompiledMarcher, VortexMarcher

KIN = Kinematics.from_degrees(1.0, 1.41, 10, 30, 90)
PRM = load_vortex()


def _march(marcher, kin, steps, dt):
    t = np.arange(steps) * dt
    h, hd, th, thd = kin.plunge(t), kin.plunge_rate(t), kin.pitch(t), kin.pitch_rate(t)
    out, imp, extra = [], [], []
    for i in range(steps):
        out.append(marcher.step(t[i], h[i], hd[i], th[i], thd[i]))
        imp.append(marcher.impulse)
        extra.append(marcher.extra)
    return t, np.array(out), np.array(imp), np.array(extra)


def test_marched_on_the_same_states_it_is_the_simulated_model():
    """Fed simulate's own states one at a time: the impulse history, hence the force by
    simulate's central differences, equals simulate's to round-off until the chaos of the
    leading-edge vortices amplifies the last digits (about one period)."""
    n = PRM.steps_per_period
    dt = KIN.period / n
    ref = simulate(KIN, PRM, 0.25)
    _, out, imp, extra = _march(VortexMarcher(PRM, 0.25, 0.0, dt), KIN, n + 1, dt)
    f = np.gradient(imp, dt, axis=0)
    fx, fz = f[:, 0] + extra[:, 0], f[:, 1] + extra[:, 1]
    np.testing.assert_allclose(fx[2:100], ref.fx[2:100], rtol=0, atol=1e-9)
    np.testing.assert_allclose(fz[2:100], ref.fz[2:100], rtol=0, atol=1e-9)
    # its own causal (three-point backward) derivative is close to the central one
    assert np.abs(out[2:n, 1] - ref.fz[2:n]).mean() < 0.02


def test_a_plate_at_rest_gets_kutta_joukowski_and_the_quarter_chord_moment():
    """Impulsively started at 5°, marched: F̂z → π sin α, no drag, M̂ about LE → −F̂z/4."""
    prm = VortexParams(lesp_crit=math.inf, friction=0.0)
    kin = Kinematics(h0=1e-9, k=0.2, theta_m=math.radians(5.0), theta0=0.0)
    dt = kin.period / 250
    t, out, _, _ = _march(VortexMarcher(prm, 0.0, 0.0, dt), kin, 500, dt)
    late = t > 45.0
    a = kin.theta_m
    assert out[late, 1].mean() == pytest.approx(math.pi * math.sin(a), rel=2e-3)
    assert abs(out[late, 0].mean()) < 2e-3 * math.pi * math.sin(a)
    assert out[late, 2].mean() == pytest.approx(-0.25 * math.pi * math.sin(a) * math.cos(a),
                                                rel=2e-3)


def test_the_wake_is_bounded_and_times_must_increase():
    dt = KIN.period / PRM.steps_per_period
    m = VortexMarcher(PRM, 0.25, 0.0, dt, max_vortices=40)
    _march(m, KIN, 300, dt)
    assert m.nv <= 42 and m.frozen_g != 0.0
    with pytest.raises(ValueError, match='t = 0.0 is invalid: allowed > the previous step'):
        m.step(0.0, 0.0, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match='max_vortices'):
        VortexMarcher(PRM, max_vortices=2)


@pytest.mark.slow
@pytest.mark.parametrize('max_vortices', [None, 80])
def test_the_compiled_step_is_the_interpreted_one(max_vortices):
    """One numba-compiled function per step: equal to VortexMarcher to 1e-9 over 100 steps
    (round-off thereafter grows with the wake's chaos), bounded wakes alike."""
    dt = KIN.period / PRM.steps_per_period
    _, a, _, _ = _march(VortexMarcher(PRM, 0.25, 0.0, dt, max_vortices=max_vortices), KIN,
                        110, dt)
    compiled = CompiledMarcher(PRM, 0.25, 0.0, dt, max_vortices=max_vortices)
    _, b, _, _ = _march(compiled, KIN, 110, dt)
    np.testing.assert_allclose(b[:100], a[:100], rtol=0, atol=1e-9)
    with pytest.raises(ValueError, match='diffusion'):
        CompiledMarcher(VortexParams(diffusion=1.0))
