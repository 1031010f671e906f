"""The marched path's same-phase mean over periods (``SamePhaseMean``): closed forms."""

import math

import numpy as np
import pytest

from npam_ros.estimator.updates import SamePhaseMean

T = 4.456          # a period [c/U∞] (k = 1.41)
SCALE = (1.0, 1.41, 0.5, 0.7)


def state(t, k=2 * math.pi / T, h0=1.0):
    """(ĥ, ḣ, θ, θ̇) of a harmonic heave and pitch."""
    return (h0 * math.sin(k * t), h0 * k * math.cos(k * t),
            0.5 * math.sin(k * t + 1.0), 0.5 * k * math.cos(k * t + 1.0))


def test_a_repeating_motion_averages_the_same_phase_of_the_newest_periods():
    """Values v = (p, −p) in period p at 125 steps a period with jittered times: after two
    periods each mean is that of the newest three periods' values at that phase, (p − 1)."""
    rng = np.random.default_rng(3)
    comb = SamePhaseMean(3, 0.02)
    n = 125
    for j in range(6 * n):
        t = (j + rng.uniform(-0.3, 0.3)) * T / n
        p = j // n
        mx, mz = comb.add(t, state(t), (float(p), -float(p)), T, SCALE)
        if 2 < j % n < n - 2 and p >= 2:   # away from the steps of value
            assert comb.used == 3
            assert mx == pytest.approx(p - 1.0, abs=1e-12)
            assert mz == pytest.approx(1.0 - p, abs=1e-12)
        if p == 0:
            assert comb.used == 1 and mx == 0.0
    assert len(comb.times) < 6 * n       # the history is trimmed


def test_interpolation_between_steps_is_exact_for_a_linear_signal():
    """A value linear in time, v = t: the earlier periods' values interpolated at t − pT are
    t − pT exactly, so the mean is t − T (three periods)."""
    comb = SamePhaseMean(3, 0.02)
    for j in range(700):
        t = j * T / 125 + 0.01 * math.sin(j)   # uneven steps
        mx, _ = comb.add(t, state(t), (t, 0.0), T, SCALE)
    assert comb.used == 3 and mx == pytest.approx(t - T, abs=1e-12)


def test_a_motion_that_changes_is_followed_with_the_newest_value_alone():
    """The amplitude steps from 1 to 0.9 (10 % > the 2 % tolerance): from the step on, the
    earlier periods no longer count until the new motion has repeated for a period."""
    comb = SamePhaseMean(3, 0.02)
    n, used = 125, []
    for j in range(8 * n):
        t = j * T / n
        h0 = 1.0 if j < 4 * n else 0.9
        comb.add(t, state(t, h0=h0), (h0, 0.0), T, SCALE)
        used.append(comb.used)
    used = np.array(used)
    assert (used[3 * n + 5:4 * n] == 3).all()
    # right after the change: only points where the heave's difference is within tolerance
    # (near its zeros: 0.1 |sin| <= 0.02 on ~13 % of the phase) may use the earlier period
    assert np.mean(used[4 * n:5 * n] == 1) > 0.8
    assert (used[5 * n + 5:6 * n] == 2).all() and (used[6 * n + 5:] == 3).all()


def test_one_period_is_the_newest_value_and_keeps_no_history():
    comb = SamePhaseMean(1, 0.02)
    for j in range(300):
        t = j * T / 125
        assert comb.add(t, state(t), (j, 2 * j), T, SCALE) == (j, 2 * j)
    assert comb.used == 1 and comb.times == []


def test_a_time_not_after_the_newest_is_neither_averaged_nor_stored():
    """A repeated or earlier time (a clock that stepped back) gives the value alone."""
    comb = SamePhaseMean(3, 0.02)
    for j in range(400):
        t = j * T / 125
        comb.add(t, state(t), (1.0, 1.0), T, SCALE)
    n = len(comb.times)
    assert comb.add(t, state(t), (7.0, 7.0), T, SCALE) == (7.0, 7.0)
    assert comb.add(t - 1.0, state(t - 1.0), (5.0, 5.0), T, SCALE) == (5.0, 5.0)
    assert len(comb.times) == n and comb.used == 1
    t += T / 125
    assert comb.add(t, state(t), (4.0, 1.0), T, SCALE) == (2.0, 1.0) and comb.used == 3


def test_sensor_noise_below_the_tolerance_still_averages_and_above_it_does_not():
    """States with Gaussian noise of 0.3 % of each scale (a 6-sigma margin to the 2 %
    tolerance) average every period; with 5 % noise the motion never counts as repeating."""
    rng = np.random.default_rng(7)
    for noise, want in ((0.003, 3), (0.05, 1)):
        comb, used = SamePhaseMean(3, 0.02), []
        for j in range(5 * 125):
            t = j * T / 125
            x = tuple(v + noise * s * rng.standard_normal() for v, s in zip(state(t), SCALE))
            comb.add(t, x, (0.0, 0.0), T, SCALE)
            used.append(comb.used)
        later = np.array(used[3 * 125:])
        if want == 3:
            assert (later == 3).all()
        else:
            assert np.mean(later == 1) > 0.99
