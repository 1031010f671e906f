"""The vortex model marched on measured states (npam_ros.models.vortex_march)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from npam_ros.core.kinematics import Kinematics
from npam_ros.models.constants import load_vortex
from npam_ros.models.vortex import simulate, VortexParams
from npam_ros.models.vortex_march import CompiledMarcher, merge_allowed, VortexMarcher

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


def _wake(m, x, gam, le, t=3.0):
    n = len(x)
    m.pos[:n] = np.asarray(x) + 0.1j * np.arange(n)
    m.gam[:n], m.from_le[:n], m.count[:n], m.nv = gam, le, 1.0, n
    return m.pos[:n].copy(), m.gam[:n].copy()


def _invariants(m, t=3.0):
    p, g = m.pos[:m.nv], m.gam[:m.nv]
    return (g.sum(), (g * p).sum(), 0.5 * (g * np.abs(p - t) ** 2).sum() + m.frozen_s2)


def test_merging_keeps_circulation_and_impulse_and_follows_the_rule():
    """Amalgamation: Γ, Σ Γ r and ½ Σ Γ |r − t|² (free + the frozen offset) unchanged; with
    D = 1 the vortices between 2 and 3 c merge in same-sign pairs of one edge, those nearer
    than 2 c and neighbours of opposite sign or other edges never."""
    m = VortexMarcher(PRM, merge_distance=1.0)
    x = [1.5, 1.6, 1.7] + list(np.linspace(2.1, 2.9, 8)) + [2.2, 2.4, 2.6]
    gam = [0.1, 0.1, 0.1] + [0.05] * 8 + [0.2, -0.2, 0.2]
    le = [False] * 11 + [True] * 3
    _wake(m, x, gam, le)
    before = _invariants(m)
    m._merge()
    after = _invariants(m)
    np.testing.assert_allclose(np.array(after, dtype=complex), np.array(before, dtype=complex),
                               rtol=1e-14, atol=1e-15)
    assert m.nv == 3 + 4 + 3                 # 8 TEVs in pairs; near and alternating ones kept
    assert sorted(m.count[:m.nv]) == [1.0] * 6 + [2.0] * 4
    # the rule: within 1 + D of the pivot or over the count, no merging
    assert not merge_allowed(1.9, 2.5, 1.0, 1.0, 1.0, 1.0, 1.0)
    assert merge_allowed(3.05, 3.1, 1.0, 1.0, 2.0, 1.0, 1.0)
    assert not merge_allowed(3.05, 3.1, 1.0, 1.0, 2.0, 2.0, 1.0)
    assert not merge_allowed(3.05, 3.1, 1.0, -1.0, 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match='merge_distance'):
        VortexMarcher(PRM, merge_distance=0.0)


def test_a_merged_wake_counts_every_shed_vortex_and_changes_the_force_little():
    """Six periods, no freezing (far_wake 1000 c): the merged wake's counts add up to every
    vortex shed (one TEV a step, one LEV a step past the critical LESP), it holds under a
    third as many vortices, and over periods 2-6 its force differs from the unmerged model's
    by under 5 % of its amplitude and its moment (whose angular impulse weighs each vortex by
    its distance) by under 10 % (no jumps: the impulse is kept).  Five periods, not one: the
    wake is chaotic, and a single period of two different wakes differs by chance too (the
    same wake with the plunge scaled by 1 + 1e-9 differs by 1-4 % of the amplitude there)."""
    prm = replace(PRM, far_wake=1000.0)
    n = prm.steps_per_period
    dt = KIN.period / n
    t = np.arange(6 * n) * dt
    h, hd, th, thd = KIN.plunge(t), KIN.plunge_rate(t), KIN.pitch(t), KIN.pitch_rate(t)
    plain = VortexMarcher(prm, 0.25, 0.0, dt)
    merged = VortexMarcher(prm, 0.25, 0.0, dt, merge_distance=1.0)
    out, shed = {}, {}
    for m in (plain, merged):
        rows, shed[m] = [], 0
        for i in range(t.size):
            rows.append(m.step(t[i], h[i], hd[i], th[i], thd[i]))
            shed[m] += 1 + m.lev
        out[m] = np.array(rows)
    # the two wakes differ, so a step where |A0| is at the critical LESP may shed in one only
    assert plain.nv == shed[plain] and merged.count[:merged.nv].sum() == shed[merged]
    assert abs(shed[merged] - shed[plain]) <= 0.01 * shed[plain]
    assert merged.nv < plain.nv / 3
    late = slice(n, 6 * n)
    for col, bound in ((0, 0.05), (1, 0.05), (2, 0.10)):
        d = np.abs(out[merged][late, col] - out[plain][late, col]).mean()
        assert d < bound * np.ptp(out[plain][late, col]), col


@pytest.mark.slow
@pytest.mark.parametrize('max_vortices,merge', [(None, None), (80, None), (None, 0.5)])
def test_the_compiled_step_is_the_interpreted_one(max_vortices, merge):
    """One numba-compiled function per step: equal to VortexMarcher to 1e-9 over 100 steps
    (round-off thereafter grows with the wake's chaos), bounded and merged wakes alike."""
    dt = KIN.period / PRM.steps_per_period
    _, a, _, _ = _march(VortexMarcher(PRM, 0.25, 0.0, dt, max_vortices=max_vortices,
                                      merge_distance=merge), KIN, 110, dt)
    compiled = CompiledMarcher(PRM, 0.25, 0.0, dt, max_vortices=max_vortices,
                               merge_distance=merge)
    _, b, _, _ = _march(compiled, KIN, 110, dt)
    np.testing.assert_allclose(b[:100], a[:100], rtol=0, atol=1e-9)
    with pytest.raises(ValueError, match='diffusion'):
        CompiledMarcher(VortexParams(diffusion=1.0))
