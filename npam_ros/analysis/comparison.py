"""One period of a reference, and a model compared with it (thesis §3.2.1, §4).

The thesis averaged five periods of its non-periodic cases (section 3.2.1);
:func:`reference_period` does the same to a reference force history, and
:func:`compare_to_reference` scores a model's Ct and Cz over one period
against it (:func:`npam_ros.analysis.statistics.compare_coefficients`).
"""

from __future__ import annotations

from typing import Tuple

import numpy as np

from npam_ros.analysis.statistics import compare_coefficients, CoefficientComparison
from npam_ros.core.conventions import fx_from_thrust, fz_from_vertical
from npam_ros.core.kinematics import Kinematics
from npam_ros.io.force_history import ForceHistory, phase_average, whole_periods
from npam_ros.models.npam import DEFAULT_SAMPLES

REFERENCE_PERIODS = 5
"""Whole periods of a reference averaged into one (the thesis's five, section 3.2.1)."""


def reference_period(ref: ForceHistory, kin: Kinematics) -> ForceHistory:
    """The reference over one period: phase average of its last (up to 5) whole periods.

    A reference shorter than one period is used as it is.
    """
    m0, m1 = whole_periods(ref, kin.period)
    if m1 - m0 < 1:
        return ref
    return phase_average(ref, kin.period, n_bins=DEFAULT_SAMPLES,
                         n_periods=min(REFERENCE_PERIODS, m1 - m0))


def fold_one_period(t, ct, cz, kin: Kinematics) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Phase-average a multi-period series ``(t̂, Ct, Cz)`` onto one period (as the reference)."""
    hist = ForceHistory(np.asarray(t), fx_from_thrust(ct), fz_from_vertical(cz), kinematics=kin)
    one = reference_period(hist, kin)
    return one.t_hat, one.ct, one.cz


def compare_to_reference(t, ct, cz, ref: ForceHistory,
                         kin: Kinematics) -> CoefficientComparison:
    """ε_avg, ε_max, σ of a model's one-period ``(t̂, Ct, Cz)`` against ``ref``'s samples."""
    return compare_coefficients(t, ct, cz, ref.t_hat, ref.ct, ref.cz, kin=kin, period=kin.period)
