"""Error statistics of a model against a reference signal (thesis §3.2.2, §4).

The thesis judges every model by three numbers computed from the pointwise
absolute error ``ε(t) = |model(t) − reference(t)|`` (tables 3.2–3.14 and
4.1–4.8):

* ``ε_avg`` — the mean of ε over the samples,
* ``ε_max`` — the maximum of ε,
* ``σ``     — the standard deviation of ε (*not* of the signed error).

The thesis does not say which normalisation its MATLAB ``std`` used; this
module uses the population standard deviation (``ddof = 0``, divide by N),
which is the natural descriptive statistic of a fully sampled period.  For
the thesis's ~10³ samples per period the difference from ``ddof = 1`` is
below 0.1 %.

All statistics are plain sample statistics, as in the thesis: for a
uniformly sampled signal they equal time averages.  Coefficients compared
here are nondimensional: thrust ``C_t = −2 F̂x`` and vertical force
``C_z = 2 F̂z`` (eqs. 2.46–2.47); when both sides have a moment, the
pitching moment ``C_m = 2 M̂`` about the pivot (nose up > 0) and, when the
motion's rates are known too, the aerodynamic power the wing supplies
``C_P = −2 (F̂·ṙ_p + M̂ θ̇)`` (docs/conventions.md) get the same three
numbers, and the means ``C̄t``, ``C̄_P`` and ``η = C̄t / C̄_P`` of both sides
are kept (:class:`PowerComparison`).  Where a side has no moment these are
None — never a zero.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import List, Optional

import numpy as np

from npam_ros.core.conventions import (fx_from_thrust, fz_from_vertical, m_from_moment,
                                       moment_coefficient, power_coefficient,
                                       propulsive_efficiency, thrust_coefficient,
                                       vertical_coefficient)
from npam_ros.core.kinematics import Kinematics
from npam_ros.core.validation import check_array, check_positive


@dataclass(frozen=True)
class ErrorStats:
    """Statistics of ``ε = |model − reference|`` (units of the compared quantity).

    Attributes
    ----------
    eps_avg: mean of ε.
    eps_max: maximum of ε.
    sigma: population standard deviation (ddof = 0) of ε.
    n: number of samples.
    """

    eps_avg: float
    eps_max: float
    sigma: float
    n: int

    def as_dict(self) -> dict:
        """Return the statistics as a JSON-friendly dict."""
        return {'eps_avg': self.eps_avg, 'eps_max': self.eps_max, 'sigma': self.sigma,
                'n': self.n}


def error_stats(model, reference) -> ErrorStats:
    """Return ε_avg, ε_max and σ of ``|model − reference|`` (tables 3.2–3.14, 4.1–4.8).

    Both arguments are 1-D arrays of equal length (any common unit).  σ is the
    population standard deviation (ddof = 0) of the absolute error.
    """
    m = check_array('model', model)
    r = check_array('reference', reference)
    if m.shape != r.shape:
        raise ValueError(f'model has {m.size} samples, reference has {r.size}: '
                         f'allowed equal lengths')
    eps = np.abs(m - r)
    return ErrorStats(eps_avg=float(eps.mean()), eps_max=float(eps.max()),
                      sigma=float(eps.std(ddof=0)), n=int(eps.size))


def interpolate_onto(t_src, y_src, t_dst, period: Optional[float] = None) -> np.ndarray:
    """Linearly interpolate ``y_src(t_src)`` onto ``t_dst`` (times in units of c/U∞).

    With ``period`` (T̂ = 2π/k) the source is treated as periodic in t̂ with the
    kinematics time origin t̂ = 0 (so a model computed over ``[0, T̂)`` is
    phase-aligned with a reference at any later times).  Without it the
    destination times must lie within the source's time span.
    """
    ts = check_array('t_src (time t_hat)', t_src, min_len=2)
    ys = check_array('y_src', y_src, min_len=2)
    td = check_array('t_dst (time t_hat)', t_dst)
    if ts.shape != ys.shape:
        raise ValueError(f'y_src has {ys.size} samples, t_src has {ts.size}: '
                         f'allowed equal lengths')
    if period is not None:
        period = check_positive('period (T_hat = 2 pi / k)', period)
        return np.interp(td, ts, ys, period=period)
    if np.any(np.diff(ts) <= 0.0):
        raise ValueError('t_src (time t_hat) is invalid: allowed strictly increasing times')
    span = 1e-9 * max(1.0, float(np.abs(ts).max()))
    if td.min() < ts[0] - span or td.max() > ts[-1] + span:
        raise ValueError(f't_dst (time t_hat) spans [{td.min():.6g}, {td.max():.6g}]: '
                         f'allowed within the model times [{ts[0]:.6g}, {ts[-1]:.6g}] '
                         f'(or give period for periodic alignment)')
    return np.interp(td, ts, ys)


def _stats_dict(st: Optional[ErrorStats]) -> Optional[dict]:
    return None if st is None else st.as_dict()


def _finite_or_none(x: float) -> Optional[float]:
    return float(x) if math.isfinite(x) else None


@dataclass(frozen=True)
class StrokeStats:
    """Error statistics of one stroke (a run of samples with one sign of dĥ/dt̂).

    Attributes
    ----------
    index: stroke number in time order, from 0.
    direction: ``'up'`` (dĥ/dt̂ > 0) or ``'down'`` (dĥ/dt̂ < 0).
    t_start, t_end: first and last sample time of the stroke [c/U∞].
    ct, cz: statistics of C_t and C_z over the stroke.
    phase: for a motion that changes (a maneuver, compared in the time
        domain): ``'before'``, ``'during'`` or ``'after'`` the change; ``''``
        for a periodic motion.
    cm: statistics of C_m over the stroke; None when a side has no moment.
    """

    index: int
    direction: str
    t_start: float
    t_end: float
    ct: ErrorStats
    cz: ErrorStats
    phase: str = ''
    cm: Optional[ErrorStats] = None

    def as_dict(self) -> dict:
        """The stroke statistics as a JSON-friendly dict (``cm`` None without a moment)."""
        out = {'index': self.index, 'direction': self.direction, 't_start': self.t_start,
               't_end': self.t_end, 'ct': self.ct.as_dict(), 'cz': self.cz.as_dict(),
               'cm': _stats_dict(self.cm)}
        if self.phase:
            out['phase'] = self.phase
        return out


@dataclass(frozen=True)
class PowerComparison:
    """Means over the compared samples of the model and the reference (nondimensional).

    ``ct_*`` is ``C̄t``, ``cp_*`` the mean power the wing supplies
    ``C̄_P = P̄ / (½ ρ U∞³ c b)``, ``eta_*`` the propulsive efficiency
    ``η = C̄t / C̄_P`` (NaN unless both means are positive,
    :func:`npam_ros.core.conventions.propulsive_efficiency`).  Over one
    uniformly sampled period these are period means.
    """

    ct_model: float
    ct_ref: float
    cp_model: float
    cp_ref: float
    eta_model: float
    eta_ref: float

    def as_dict(self) -> dict:
        """JSON-friendly dict; an undefined η is None."""
        return {k: _finite_or_none(getattr(self, k)) for k in
                ('ct_model', 'ct_ref', 'cp_model', 'cp_ref', 'eta_model', 'eta_ref')}


NO_MODEL_MOMENT = 'n/a (no moment in the model)'
NO_REFERENCE_MOMENT = 'n/a (no moment in the reference)'
NO_RATES = 'n/a (no motion rates: neither h_dot/theta_dot columns nor a known motion)'


@dataclass(frozen=True)
class CoefficientComparison:
    """Model against reference for C_t and C_z on the reference time grid.

    Attributes
    ----------
    t_hat: reference times [c/U∞].
    ct_model, ct_ref, cz_model, cz_ref: the compared series (nondimensional).
    ct, cz: whole-series statistics (tables 4.1–4.8).
    strokes: per-stroke statistics, split at plunge-velocity reversals
        (empty when no kinematics were given).
    method: how the two series were brought onto the compared samples
        (:func:`npam_ros.analysis.comparison.method_text`), or ``''``.
    cm_model, cm_ref, cm: ``C_m = 2 M̂`` of both and its statistics, when
        both have a moment; else None and ``cm_note`` says which lacks it.
    cp_model, cp_ref, cp: ``C_P = −2 (F̂·ṙ_p + M̂ θ̇)`` of both (the
        reference's motion rates at the compared samples) and its
        statistics, when both have a moment and the rates are known; else
        None and ``cp_note`` says why.
    power: the means C̄t, C̄_P and η of both (:class:`PowerComparison`), with ``cp``.
    """

    t_hat: np.ndarray
    ct_model: np.ndarray
    ct_ref: np.ndarray
    cz_model: np.ndarray
    cz_ref: np.ndarray
    ct: ErrorStats
    cz: ErrorStats
    strokes: List[StrokeStats] = field(default_factory=list)
    method: str = ''
    cm_model: Optional[np.ndarray] = None
    cm_ref: Optional[np.ndarray] = None
    cm: Optional[ErrorStats] = None
    cp_model: Optional[np.ndarray] = None
    cp_ref: Optional[np.ndarray] = None
    cp: Optional[ErrorStats] = None
    power: Optional[PowerComparison] = None
    cm_note: str = NO_MODEL_MOMENT
    cp_note: str = NO_MODEL_MOMENT

    def as_dict(self) -> dict:
        """Return the statistics (not the series) as a JSON-friendly dict.

        ``cm``, ``cp`` and ``power`` are None when not available, with the
        reason in ``cm_note`` / ``cp_note``.
        """
        out = {'ct': self.ct.as_dict(), 'cz': self.cz.as_dict(), 'cm': _stats_dict(self.cm),
               'cp': _stats_dict(self.cp),
               'power': None if self.power is None else self.power.as_dict(),
               'strokes': [s.as_dict() for s in self.strokes]}
        if self.cm is None:
            out['cm_note'] = self.cm_note
        if self.cp is None:
            out['cp_note'] = self.cp_note
        if self.method:
            out['method'] = self.method
        return out


def wrench_fields(ct_model, cz_model, cm_model, ct_ref, cz_ref, cm_ref, hdot=None,
                  thetadot=None, beta: float = 0.0) -> dict:
    """The C_m and C_P fields of a :class:`CoefficientComparison` on compared samples.

    All arrays on the same samples (nondimensional): ``Ct``, ``Cz``, ``C_m``
    of model and reference (``cm_*`` None when that side has no moment),
    ``hdot = dĥ/dt̂`` [U∞] and ``thetadot = dθ/dt̂`` [U∞/c] of the motion
    there (None: unknown), ``beta`` the stroke-plane tilt [rad].  Each
    side's ``C_P = −2 (F̂·ṙ_p + M̂ θ̇)`` uses its own force and moment
    (``F̂x = −Ct/2``, ``F̂z = Cz/2``, ``M̂ = C_m/2``) with the same rates
    (:func:`npam_ros.core.conventions.power_coefficient`).  Returns the
    keyword arguments for ``dataclasses.replace``.
    """
    if cm_model is None or cm_ref is None:
        note = NO_MODEL_MOMENT if cm_model is None else NO_REFERENCE_MOMENT
        return {'cm_note': note, 'cp_note': note}
    cmm, cmr = np.asarray(cm_model, dtype=float), np.asarray(cm_ref, dtype=float)
    out = {'cm_model': cmm, 'cm_ref': cmr, 'cm': error_stats(cmm, cmr), 'cm_note': ''}
    if hdot is None or thetadot is None:
        return dict(out, cp_note=NO_RATES)

    def power(ct, cz, cm):
        return power_coefficient(fx_from_thrust(ct), fz_from_vertical(cz), m_from_moment(cm),
                                 hdot, thetadot, beta)
    cpm, cpr = power(ct_model, cz_model, cmm), power(ct_ref, cz_ref, cmr)
    means = [float(np.mean(a)) for a in (ct_model, ct_ref, cpm, cpr)]
    pw = PowerComparison(means[0], means[1], means[2], means[3],
                         propulsive_efficiency(means[0], means[2]),
                         propulsive_efficiency(means[1], means[3]))
    return dict(out, cp_model=cpm, cp_ref=cpr, cp=error_stats(cpm, cpr), power=pw, cp_note='')


def stroke_segments(t_hat, kin: Kinematics) -> List[tuple]:
    """Split sample times into strokes at the reversals of dĥ/dt̂ (eq. 2.33).

    Returns ``(start, stop, direction)`` index ranges (``stop`` exclusive) of
    maximal runs with one sign of the plunge velocity; a sample where dĥ/dt̂
    is exactly zero joins the stroke before it.
    """
    t = check_array('t_hat (time)', t_hat)
    sign = np.sign(kin.plunge_rate(t))
    # Exact zeros inherit the previous nonzero sign (forward fill, vectorised).
    nz = sign != 0
    if not np.any(nz):
        return [(0, t.size, 'up')]
    idx = np.where(nz, np.arange(t.size), 0)
    np.maximum.accumulate(idx, out=idx)
    first = int(np.flatnonzero(nz)[0])
    sign = sign[idx]
    sign[:first] = sign[first]
    breaks = np.flatnonzero(np.diff(sign) != 0) + 1
    starts = np.concatenate(([0], breaks))
    stops = np.concatenate((breaks, [t.size]))
    return [(int(a), int(b), 'up' if sign[a] > 0 else 'down') for a, b in zip(starts, stops)]


def compare_coefficients(t_model, ct_model, cz_model, t_ref, ct_ref, cz_ref,
                         kin: Optional[Kinematics] = None,
                         period: Optional[float] = None, cm_model=None, cm_ref=None,
                         hdot_ref=None, thetadot_ref=None) -> CoefficientComparison:
    """Compare model C_t, C_z (and C_m, C_P) with a reference (tables 4.1–4.8), per stroke too.

    Times are t̂ = t U∞/c; coefficients are nondimensional (C_t = −2 F̂x,
    C_z = 2 F̂z).  If the model times differ from the reference times the
    model is linearly interpolated onto the reference times; when a period is
    known (``period`` or ``kin.period`` = 2π/k) the interpolation is periodic
    about the kinematics time origin t̂ = 0, so a model computed over one
    period ``[0, T̂)`` aligns in phase with a reference at any later times.
    With ``kin`` the reference is also split into strokes at the reversals of
    dĥ/dt̂ and each stroke gets its own statistics.  ``cm_model`` (on the
    model times) and ``cm_ref`` (on the reference times) are ``C_m = 2 M̂``,
    compared the same way when both are given; ``hdot_ref``,
    ``thetadot_ref`` (dĥ/dt̂ [U∞], dθ/dt̂ [U∞/c] at the reference times,
    default ``kin``'s analytic rates) give C_P (:func:`wrench_fields`).
    """
    tr = check_array('t_ref (time t_hat)', t_ref)
    ctr = check_array('ct_ref', ct_ref)
    czr = check_array('cz_ref', cz_ref)
    tm = check_array('t_model (time t_hat)', t_model)
    ctm = check_array('ct_model', ct_model)
    czm = check_array('cz_model', cz_model)
    if not (tr.shape == ctr.shape == czr.shape):
        raise ValueError(f'reference arrays have lengths t={tr.size}, ct={ctr.size}, '
                         f'cz={czr.size}: allowed equal lengths')
    if not (tm.shape == ctm.shape == czm.shape):
        raise ValueError(f'model arrays have lengths t={tm.size}, ct={ctm.size}, '
                         f'cz={czm.size}: allowed equal lengths')
    if period is None and kin is not None:
        period = kin.period
    cmm = None if cm_model is None else check_array('cm_model', cm_model)
    cmr = None if cm_ref is None else check_array('cm_ref', cm_ref)
    if cmm is not None and cmm.shape != tm.shape:
        raise ValueError(f'cm_model has {cmm.size} samples: allowed {tm.size} (t_model)')
    if cmr is not None and cmr.shape != tr.shape:
        raise ValueError(f'cm_ref has {cmr.size} samples: allowed {tr.size} (t_ref)')
    if not (tm.shape == tr.shape and np.allclose(tm, tr, rtol=0.0, atol=1e-12)):
        ctm = interpolate_onto(tm, ctm, tr, period)
        czm = interpolate_onto(tm, czm, tr, period)
        if cmm is not None:
            cmm = interpolate_onto(tm, cmm, tr, period)
    if kin is not None and hdot_ref is None and thetadot_ref is None:
        hdot_ref, thetadot_ref = kin.plunge_rate(tr), kin.pitch_rate(tr)
    extra = wrench_fields(ctm, czm, cmm, ctr, czr, cmr, hdot_ref, thetadot_ref,
                          kin.beta if kin is not None else 0.0)
    cm_m, cm_r = extra.get('cm_model'), extra.get('cm_ref')
    strokes: List[StrokeStats] = []
    if kin is not None:
        for i, (a, b, d) in enumerate(stroke_segments(tr, kin)):
            strokes.append(StrokeStats(index=i, direction=d, t_start=float(tr[a]),
                                       t_end=float(tr[b - 1]),
                                       ct=error_stats(ctm[a:b], ctr[a:b]),
                                       cz=error_stats(czm[a:b], czr[a:b]),
                                       cm=None if cm_m is None else
                                       error_stats(cm_m[a:b], cm_r[a:b])))
    return CoefficientComparison(t_hat=tr, ct_model=ctm, ct_ref=ctr, cz_model=czm,
                                 cz_ref=czr, ct=error_stats(ctm, ctr),
                                 cz=error_stats(czm, czr), strokes=strokes, **extra)


def compare_forces(t_model, fx_model, fz_model, t_ref, fx_ref, fz_ref,
                   kin: Optional[Kinematics] = None,
                   period: Optional[float] = None, m_model=None,
                   m_ref=None) -> CoefficientComparison:
    """Like :func:`compare_coefficients` but from nondimensional forces F̂x, F̂z (and M̂).

    Forces are ``F / (ρ U∞² c)``, moments ``M / (ρ U∞² c²)``; they are
    converted to C_t = −2 F̂x, C_z = 2 F̂z (eqs. 2.46–2.47) and C_m = 2 M̂
    before comparison.
    """
    return compare_coefficients(t_model, thrust_coefficient(fx_model),
                                vertical_coefficient(fz_model), t_ref,
                                thrust_coefficient(fx_ref), vertical_coefficient(fz_ref),
                                kin=kin, period=period,
                                cm_model=None if m_model is None else moment_coefficient(m_model),
                                cm_ref=None if m_ref is None else moment_coefficient(m_ref))
