"""Tests of npam_ros.analysis.statistics: ε_avg, ε_max, σ and model-vs-reference comparison."""

import math

import numpy as np
import pytest

from npam_ros.core.kinematics import Kinematics
from npam_ros.analysis.statistics import (compare_coefficients, compare_forces, error_stats,
                                          interpolate_onto, stroke_segments, thrust_coefficient,
                                          vertical_coefficient)


def test_hand_worked_example():
    # eps = |[1,2,3,4] - [1,1,5,4]| = [0,1,2,0]: mean 0.75, max 2,
    # population variance ((.75)^2 + (.25)^2 + (1.25)^2 + (.75)^2)/4 = 0.6875.
    s = error_stats([1, 2, 3, 4], [1, 1, 5, 4])
    assert s.eps_avg == pytest.approx(0.75, abs=1e-15)
    assert s.eps_max == pytest.approx(2.0, abs=1e-15)
    assert s.sigma == pytest.approx(math.sqrt(0.6875), abs=1e-15)
    assert s.n == 4


def test_sigma_is_of_absolute_error_not_signed():
    # Signed errors +1, -1: std of signed error is 1, of |error| is 0.
    s = error_stats([1.0, -1.0], [0.0, 0.0])
    assert s.eps_avg == 1.0 and s.eps_max == 1.0 and s.sigma == 0.0


def test_identical_series_give_zero():
    s = error_stats(np.linspace(-1, 1, 11), np.linspace(-1, 1, 11))
    assert (s.eps_avg, s.eps_max, s.sigma) == (0.0, 0.0, 0.0)


@pytest.mark.parametrize('model, ref, word', [
    ([1, 2], [1, 2, 3], 'equal lengths'),
    ([1, float('nan')], [1, 2], 'model[1]'),
    ([1, 2], [1, float('inf')], 'reference[1]'),
    ([], [], 'at least 1'),
])
def test_bad_input(model, ref, word):
    with pytest.raises(ValueError, match=word.replace('[', r'\[').replace(']', r'\]')):
        error_stats(model, ref)


def test_coefficient_conversions():
    assert np.allclose(thrust_coefficient([0.5, -0.25]), [-1.0, 0.5])
    assert np.allclose(vertical_coefficient([0.5, -0.25]), [1.0, -0.5])


def test_periodic_interpolation_aligns_phase():
    kin = Kinematics()
    t_model = kin.period_samples(400)
    y_model = np.sin(kin.k * t_model)
    t_ref = 7 * kin.period + np.linspace(0.0, kin.period, 97)
    y = interpolate_onto(t_model, y_model, t_ref, period=kin.period)
    assert np.max(np.abs(y - np.sin(kin.k * t_ref))) < 2e-4


def test_non_periodic_interpolation_out_of_range():
    with pytest.raises(ValueError, match='t_dst'):
        interpolate_onto([0.0, 1.0, 2.0], [0.0, 1.0, 2.0], [2.5])


def test_compare_coefficients_interpolates_model_and_splits_strokes():
    kin = Kinematics()
    t_model = kin.period_samples(2000)
    ct_model = 1.0 + np.cos(kin.k * t_model)
    cz_model = np.sin(kin.k * t_model)
    # Reference: two later periods, same signals + known offsets (0.1 on Ct, none on Cz).
    t_ref = 3 * kin.period + kin.period_samples(500)
    ct_ref = 1.1 + np.cos(kin.k * t_ref)
    cz_ref = np.sin(kin.k * t_ref)
    cmp = compare_coefficients(t_model, ct_model, cz_model, t_ref, ct_ref, cz_ref, kin=kin)
    assert cmp.ct.eps_avg == pytest.approx(0.1, abs=1e-5)
    assert cmp.ct.sigma < 1e-5
    assert cmp.cz.eps_max < 1e-5
    # One period starting at mid up-stroke: up (first quarter), down (half), up (last quarter).
    assert [s.direction for s in cmp.strokes] == ['up', 'down', 'up']
    assert sum(s.ct.n for s in cmp.strokes) == 500
    assert all(s.ct.eps_avg == pytest.approx(0.1, abs=1e-5) for s in cmp.strokes)
    d = cmp.as_dict()
    assert set(d) == {'ct', 'cz', 'strokes', 'cm', 'cm_note', 'cp', 'cp_note', 'power'}
    assert d['cm'] is None and d['cp'] is None and d['power'] is None   # no moment given
    assert d['cm_note'] and d['cp_note']


def test_compare_forces_converts_to_coefficients():
    t = np.linspace(0.0, 1.0, 9)
    cmp = compare_forces(t, np.zeros(9), np.zeros(9), t, np.full(9, 0.5), np.full(9, 0.25))
    assert cmp.ct.eps_avg == pytest.approx(1.0)   # |0 − (−2·0.5)|
    assert cmp.cz.eps_avg == pytest.approx(0.5)   # |0 − 2·0.25|
    assert cmp.strokes == []


def test_stroke_segments_two_periods():
    kin = Kinematics()
    t = np.linspace(0.0, 2 * kin.period, 801)[:-1]
    segs = stroke_segments(t, kin)
    assert [d for _, _, d in segs] == ['up', 'down', 'up', 'down', 'up']
    assert segs[0][0] == 0 and segs[-1][1] == t.size
    hd = kin.plunge_rate(t)
    for a, b, d in segs:
        assert np.all(hd[a:b] >= 0) if d == 'up' else np.all(hd[a:b] <= 0)
