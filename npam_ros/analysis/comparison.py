"""The one way a model is compared with a reference (thesis §3.2.1, §4).

Every ``npam`` command that prints ε_avg, ε_max and σ (``predict
--reference``, ``compare``, ``demo``, ``replay-test``) scores the model by
:func:`compare_periods`:

1. each force history — the model's (a prediction, a ``--model`` file, a
   recorded ``wrench``) and the reference's — is reduced to one period
   ``[0, T̂)`` by :func:`one_period`: the phase average of its last
   :data:`REFERENCE_PERIODS` (or fewer, when it has fewer) whole periods
   onto :data:`PHASE_POINTS` phase points ``j T̂ / 2000`` about the
   kinematics' time origin (the thesis averaged five periods of its
   non-periodic cases, section 3.2.1); a series shorter than one whole
   period is used as it is;
2. the model's period is interpolated (periodically) onto the reference's
   phase points and ε = |model − reference| of Ct and Cz is summarised
   there (:func:`npam_ros.analysis.statistics.compare_coefficients`), with
   the two strokes of the period each on its own.

A prediction over one period at 2000 samples is its own one-period
series, so ``predict --reference``, ``compare`` and ``compare --model
predicted.csv`` give the same figures; a replayed recording and the
bag's ``/dns/wrench`` (the same OpenFOAM run as the bundled reference)
both lose their first period (the estimator's warm-up on the nominal
kinematics) to the five-period average.  :func:`method_text` says which
periods went into a figure; the commands print it beside the figures.
The research reports (``npam report``, ``npam study``) follow the thesis's
tables instead: a one-period model against the reference's phase average
at its own sampling (docs/dns_report.md).
"""

from __future__ import annotations

from dataclasses import replace
import re
from typing import Tuple

import numpy as np

from npam_ros.analysis.statistics import compare_coefficients, CoefficientComparison
from npam_ros.core.conventions import fx_from_thrust, fz_from_vertical
from npam_ros.core.kinematics import Kinematics
from npam_ros.io.force_history import ForceHistory, phase_average, whole_periods
from npam_ros.models.npam import DEFAULT_SAMPLES

REFERENCE_PERIODS = 5
"""Most whole periods averaged into one (the thesis's five, section 3.2.1)."""
PHASE_POINTS = DEFAULT_SAMPLES
"""Phase points per period of the compared one-period series."""


def one_period(hist: ForceHistory, kin: Kinematics) -> ForceHistory:
    """The history over one period: phase average of its last (up to 5) whole periods.

    Onto :data:`PHASE_POINTS` points ``j T̂ / 2000`` of ``[0, T̂)`` (T̂ = 2π/k
    in c/U∞); metadata ``phase_averaged_periods`` says how many.  A history
    shorter than one whole period is returned as it is.
    """
    m0, m1 = whole_periods(hist, kin.period)
    if m1 - m0 < 1:
        return hist
    return phase_average(hist, kin.period, n_bins=PHASE_POINTS,
                         n_periods=min(REFERENCE_PERIODS, m1 - m0))


def averaged_periods(hist: ForceHistory) -> int:
    """How many periods :func:`one_period` averaged into ``hist`` (0: used as it was)."""
    return int(hist.metadata.get('phase_averaged_periods', 0) or 0)


def method_text(model_periods: int, reference_periods: int) -> str:
    """The comparison method in one line, with the periods each side contributed."""
    def side(n):
        return (f'last {n} period{"s" if n != 1 else ""} phase-averaged' if n > 1 else
                'its one period' if n == 1 else 'its samples as given (under one period)')
    return (f'one period at {PHASE_POINTS} phase points; model: {side(model_periods)}, '
            f'reference: {side(reference_periods)}')


def fold_one_period(t, ct, cz, kin: Kinematics) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Phase-average a multi-period series ``(t̂, Ct, Cz)`` onto one period (as the reference)."""
    hist = ForceHistory(np.asarray(t), fx_from_thrust(ct), fz_from_vertical(cz), kinematics=kin)
    one = one_period(hist, kin)
    return one.t_hat, one.ct, one.cz


def compare_periods(model: ForceHistory, ref: ForceHistory,
                    kin: Kinematics) -> CoefficientComparison:
    """ε_avg, ε_max, σ of ``model`` against ``ref``, both reduced to one period first.

    The method of this module's documentation; the result's ``method`` says
    how many periods of each went into it.
    """
    m1, r1 = one_period(model, kin), one_period(ref, kin)
    comp = compare_coefficients(m1.t_hat, m1.ct, m1.cz, r1.t_hat, r1.ct, r1.cz, kin=kin,
                                period=kin.period)
    return replace(comp, method=method_text(averaged_periods(m1), averaged_periods(r1)))


def compare_series(t, ct, cz, ref: ForceHistory, kin: Kinematics) -> CoefficientComparison:
    """:func:`compare_periods` of a model given as ``(t̂, Ct, Cz)`` arrays."""
    hist = ForceHistory(np.asarray(t, dtype=float), fx_from_thrust(np.asarray(ct)),
                        fz_from_vertical(np.asarray(cz)), kinematics=kin)
    return compare_periods(hist, ref, kin)


def reference_kind(hist: ForceHistory, extra: str = '') -> str:
    """What a reference is (``OpenFOAM L0`` …), from its ``source`` metadata or ``extra``.

    ``'reference'`` when nothing says.
    """
    text = ' '.join(t for t in (str(hist.metadata.get('source', '')), extra) if t)
    if 'OpenFOAM' in text:
        level = re.search(r'mesh (L\d+)', text)
        return 'OpenFOAM' + (f' {level.group(1)}' if level else '')
    if text.startswith('npam_ros '):
        return text[len('npam_ros '):]
    return 'reference'


def reference_label(hist: ForceHistory, where: str, extra: str = '') -> str:
    """A plot label for a one-period reference: what it is, where from, how averaged."""
    n = averaged_periods(hist)
    how = (f'{n} periods phase-averaged' if n > 1 else 'one period' if n == 1
           else 'as given')
    return f'{reference_kind(hist, extra)} ({where}; {how})'
