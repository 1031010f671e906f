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
   the two strokes of the period each on its own;
3. the pitching moment ``C_m = 2 M̂`` (about the pivot, nose up > 0) is
   carried through steps 1 and 2 in the same way when **both** histories
   have ``m_hat``, and the aerodynamic power ``C_P = −2 (F̂·ṙ_p + M̂ θ̇)``
   of each side (docs/conventions.md) is then summarised too, with the
   motion's rates at the compared samples: the reference's ``h_dot`` and
   ``theta_dot`` columns when it has them, else the analytic rates of the
   motion (``Kinematics``, or the maneuver's ramp); the means C̄t, C̄_P and
   η = C̄t / C̄_P of both sides come with it (over one period these are
   period means; in the time domain, means over the compared samples).
   Without a moment on either side the C_m and C_P fields are None and
   say which side lacks it
   (:func:`npam_ros.analysis.statistics.wrench_fields`).

That is right for a periodic motion only.  A reference whose motion does
not repeat (a maneuver: its metadata ``motion`` is a ramp of
:mod:`npam_ros.core.motion`, not a harmonic motion) is compared **in the
time domain** instead (:func:`compare_in_time`): the model is interpolated
linearly onto the reference's own samples after the first period of the
motion (:data:`SETTLE_PERIODS`; the estimator's warm-up on its nominal
kinematics), ε = |model − reference| of Ct and Cz (and C_m, C_P as in
step 3) is summarised over those samples, and over each stroke (strokes
end at the plunge reversals, thesis §2.1, each labelled before, during or
after the change).
:func:`compare_histories` picks the method from the motion, and
:func:`time_method_text` says it beside the figures as :func:`method_text`
does for the folded one.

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
import math
import re
from typing import Dict, List, Optional, Tuple, Union

import numpy as np

from npam_ros.analysis.statistics import (compare_coefficients, CoefficientComparison,
                                          error_stats, StrokeStats, wrench_fields)
from npam_ros.core.conventions import (fx_from_thrust, fz_from_vertical, m_from_moment,
                                       moment_coefficient)
from npam_ros.core.kinematics import Kinematics
from npam_ros.core.motion import Motion
from npam_ros.io.force_history import (ForceHistory, motion_from_metadata, phase_average,
                                       whole_periods)
from npam_ros.models.npam import DEFAULT_SAMPLES

SETTLE_PERIODS = 1.0
"""Periods of a maneuver's motion (its start setting's T̂) left out of a time-domain comparison."""
MIN_STROKE_SAMPLES = 4
"""Fewest compared samples of a stroke that gets its own statistics (time domain)."""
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


def cm_of(hist: ForceHistory) -> Optional[np.ndarray]:
    """``C_m = 2 M̂`` of a history (nondimensional, nose up > 0), None when it has no moment."""
    return None if hist.m_hat is None else moment_coefficient(hist.m_hat)


def compare_periods(model: ForceHistory, ref: ForceHistory,
                    kin: Kinematics) -> CoefficientComparison:
    """ε_avg, ε_max, σ of ``model`` against ``ref``, both reduced to one period first.

    The method of this module's documentation: Ct, Cz, and C_m and C_P
    where both have a moment (step 3; the rates are the reference's
    ``h_dot``/``theta_dot`` columns, else ``kin``'s).  The result's
    ``method`` says how many periods of each went into it.
    """
    m1, r1 = one_period(model, kin), one_period(ref, kin)
    hdot, thetadot = motion_rates(r1, kin)
    comp = compare_coefficients(m1.t_hat, m1.ct, m1.cz, r1.t_hat, r1.ct, r1.cz, kin=kin,
                                period=kin.period, cm_model=cm_of(m1), cm_ref=cm_of(r1),
                                hdot_ref=hdot, thetadot_ref=thetadot)
    return replace(comp, method=method_text(averaged_periods(m1), averaged_periods(r1)))


def motion_rates(ref: ForceHistory, motion, mask=None) -> Tuple[Optional[np.ndarray],
                                                                Optional[np.ndarray]]:
    """``(dĥ/dt̂ [U∞], dθ/dt̂ [U∞/c])`` at the reference's samples (``mask`` picks some).

    The reference's ``h_dot``/``theta_dot`` columns when it has both, else
    the analytic rates of ``motion`` (a :class:`Kinematics` or a maneuver);
    ``(None, None)`` when neither is known.
    """
    pick = slice(None) if mask is None else mask
    if ref.h_dot is not None and ref.theta_dot is not None:
        return ref.h_dot[pick], ref.theta_dot[pick]
    if motion is None:
        return None, None
    t = ref.t_hat[pick]
    return motion.plunge_rate(t), motion.pitch_rate(t)


def compare_series(t, ct, cz, ref: ForceHistory, kin: Kinematics,
                   cm=None) -> CoefficientComparison:
    """:func:`compare_periods` of a model given as ``(t̂, Ct, Cz)`` arrays (and ``C_m``)."""
    hist = ForceHistory(np.asarray(t, dtype=float), fx_from_thrust(np.asarray(ct)),
                        fz_from_vertical(np.asarray(cz)), kinematics=kin,
                        m_hat=None if cm is None else m_from_moment(np.asarray(cm)))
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


# ---------------------------------------------------------------------------
# Motions that do not repeat: the time-domain comparison


def reference_motion(ref: ForceHistory, source: str = 'reference') -> Optional[Motion]:
    """The motion of a reference: its metadata ``motion`` (a ramp), else its kinematics.

    None when neither is known.  ValueError (one line, naming ``source``) on a
    malformed ``motion``.
    """
    motion = motion_from_metadata(ref.metadata, source)
    return motion if motion is not None else ref.kinematics


def is_periodic(motion) -> bool:
    """True for a harmonic motion (:class:`Kinematics`, phase folding applies)."""
    return isinstance(motion, Kinematics)


def change_window(motion_or_reference: Union[Motion, ForceHistory]) -> Tuple[float, float]:
    """``(t̂_a, t̂_b)`` [c/U∞] of a maneuver's change (a ramp's), ``(0, 0)`` if none.

    Takes the motion, or a reference whose metadata describes it.
    """
    motion = motion_or_reference
    if isinstance(motion, ForceHistory):
        motion = reference_motion(motion)
    return float(getattr(motion, 't_a', 0.0)), float(getattr(motion, 't_b', 0.0))


def on_reference_times(model: ForceHistory, reference: ForceHistory,
                       t_from: float = 0.0) -> Tuple[np.ndarray, np.ndarray, np.ndarray,
                                                     np.ndarray, np.ndarray]:
    """``(t̂, Ct_model, Cz_model, Ct_ref, Cz_ref)`` on the reference's samples after ``t_from``.

    Times t̂ = t U∞/c from the motion's origin; ``Ct = −2 F̂x``, ``Cz = 2 F̂z``
    (eqs. 2.46–2.47).  The model is interpolated linearly onto the
    reference's times inside its own span (sample by sample in time, no
    folding).
    """
    t = reference.t_hat
    keep = (t >= t_from) & (t >= model.t_hat[0]) & (t <= model.t_hat[-1])
    t = t[keep]
    ct = np.interp(t, model.t_hat, model.ct)
    cz = np.interp(t, model.t_hat, model.cz)
    return t, ct, cz, reference.ct[keep], reference.cz[keep]


StrokeError = StrokeStats
"""A stroke of a time-domain comparison (:class:`StrokeStats` with its ``phase``)."""


def stroke_errors(t, ct, cz, ct_ref, cz_ref, hdot_ref,
                  change: Tuple[float, float], cm=None, cm_ref=None) -> List[StrokeStats]:
    """Per-stroke ε of sample-by-sample series; strokes end where ``hdot_ref`` changes sign.

    ``hdot_ref`` is dĥ/dt̂ [U∞] of the motion at ``t`` (a stroke is a run of
    one sign of it, thesis §2.1; samples where it is zero join the stroke
    they are in).  ``change = (t̂_a, t̂_b)``: a stroke overlapping it is
    ``during``, one before ``before``, one after ``after``.  Strokes of fewer
    than :data:`MIN_STROKE_SAMPLES` samples (the window's cut ends) are left
    out.  ``cm``, ``cm_ref`` (C_m of both, when both have a moment) give each
    stroke its C_m statistics too.
    """
    sign = np.sign(hdot_ref)
    ends = np.flatnonzero(sign[1:] * sign[:-1] < 0) + 1
    edges = [0] + list(ends) + [int(np.size(t))]
    out = []
    for i, (a, b) in enumerate(zip(edges, edges[1:])):
        if b - a < MIN_STROKE_SAMPLES:
            continue
        t0, t1 = float(t[a]), float(t[b - 1])
        phase = 'before' if t1 < change[0] else 'after' if t0 > change[1] else 'during'
        up = float(np.sum(sign[a:b])) >= 0.0
        out.append(StrokeStats(i, 'up' if up else 'down', t0, t1,
                               error_stats(ct[a:b], ct_ref[a:b]),
                               error_stats(cz[a:b], cz_ref[a:b]), phase,
                               None if cm is None or cm_ref is None else
                               error_stats(cm[a:b], cm_ref[a:b])))
    return out


def _ratio(num: float, den: float) -> float:
    """``num / den``, NaN when either is NaN or ``den`` is 0 (no strokes, or exact)."""
    return num / den if den > 0 and math.isfinite(num) else float('nan')


def during_over_after(strokes: List[StrokeStats]) -> Dict[str, float]:
    """Mean ε_avg of the strokes during the change over that of those after it, Ct and Cz.

    NaN where a side has no strokes or the strokes after are exact.
    """
    def mean(phase, what):
        vals = [getattr(s, what).eps_avg for s in strokes if s.phase == phase]
        return float(np.mean(vals)) if vals else float('nan')
    return {w: _ratio(mean('during', w), mean('after', w)) for w in ('ct', 'cz')}


def time_method_text(t_from: float, samples: int) -> str:
    """The time-domain method in one line: from when [c/U∞] and over how many samples."""
    return (f'time domain, sample by sample after the first period (t U_inf/c >= '
            f'{t_from:.4g}; {samples} reference samples, not phase-folded: the motion does not '
            'repeat)')


def compare_in_time(model: ForceHistory, ref: ForceHistory, motion: Motion,
                    settle_periods: float = SETTLE_PERIODS) -> CoefficientComparison:
    """ε_avg, ε_max, σ of ``model`` against ``ref`` sample by sample after the first period.

    The reference's samples from ``t̂ = settle_periods · T̂`` (T̂ the motion's
    reference period, its start setting's) that the model spans are
    compared (:func:`on_reference_times`); the strokes (:func:`stroke_errors`)
    follow the motion's plunge reversals and its change window.  C_m and C_P
    as step 3 of the module doc, the rates from the reference's columns or
    the motion (:func:`motion_rates`).  ValueError (one line) when the model
    does not reach past the settle time.
    """
    t_from = float(settle_periods) * float(motion.period)
    t, ct, cz, ctr, czr = on_reference_times(model, ref, t_from)
    if t.size < 2:
        raise ValueError(f'model t_hat spans [{model.t_hat[0]:.6g}, {model.t_hat[-1]:.6g}] is '
                         f'invalid: allowed to overlap the reference after its first period '
                         f'(t_hat >= {t_from:.6g}, up to {ref.t_hat[-1]:.6g})')
    keep = (ref.t_hat >= t_from) & (ref.t_hat >= model.t_hat[0]) & \
        (ref.t_hat <= model.t_hat[-1])       # the samples on_reference_times kept
    cmm = None if model.m_hat is None else np.interp(t, model.t_hat, cm_of(model))
    cmr = None if ref.m_hat is None else cm_of(ref)[keep]
    hdot, thetadot = motion_rates(ref, motion, keep)
    extra = wrench_fields(ct, cz, cmm, ctr, czr, cmr, hdot, thetadot,
                          float(getattr(motion, 'beta', 0.0)))
    strokes = stroke_errors(t, ct, cz, ctr, czr, motion.plunge_rate(t), change_window(motion),
                            extra.get('cm_model'), extra.get('cm_ref'))
    return CoefficientComparison(t_hat=t, ct_model=ct, ct_ref=ctr, cz_model=cz, cz_ref=czr,
                                 ct=error_stats(ct, ctr), cz=error_stats(cz, czr),
                                 strokes=strokes, method=time_method_text(t_from, t.size),
                                 **extra)


def compare_histories(model: ForceHistory, ref: ForceHistory,
                      motion: Union[Motion, Kinematics]) -> CoefficientComparison:
    """The one comparison: folded onto one period for a harmonic motion, else in time.

    :func:`compare_periods` when ``motion`` is a :class:`Kinematics`,
    :func:`compare_in_time` (after :data:`SETTLE_PERIODS`) otherwise; the
    result's ``method`` says which.
    """
    if is_periodic(motion):
        return compare_periods(model, ref, motion)
    return compare_in_time(model, ref, motion)
