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
``C_z = 2 F̂z`` (eqs. 2.46–2.47).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import List, Optional

import numpy as np

from npam_ros.core.conventions import thrust_coefficient, vertical_coefficient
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
    """

    index: int
    direction: str
    t_start: float
    t_end: float
    ct: ErrorStats
    cz: ErrorStats
    phase: str = ''

    def as_dict(self) -> dict:
        """Return the stroke statistics as a JSON-friendly dict."""
        out = {'index': self.index, 'direction': self.direction, 't_start': self.t_start,
               't_end': self.t_end, 'ct': self.ct.as_dict(), 'cz': self.cz.as_dict()}
        if self.phase:
            out['phase'] = self.phase
        return out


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

    def as_dict(self) -> dict:
        """Return the statistics (not the series) as a JSON-friendly dict."""
        out = {'ct': self.ct.as_dict(), 'cz': self.cz.as_dict(),
               'strokes': [s.as_dict() for s in self.strokes]}
        if self.method:
            out['method'] = self.method
        return out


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
                         period: Optional[float] = None) -> CoefficientComparison:
    """Compare model C_t, C_z with a reference (tables 4.1–4.8), plus per-stroke statistics.

    Times are t̂ = t U∞/c; coefficients are nondimensional (C_t = −2 F̂x,
    C_z = 2 F̂z).  If the model times differ from the reference times the
    model is linearly interpolated onto the reference times; when a period is
    known (``period`` or ``kin.period`` = 2π/k) the interpolation is periodic
    about the kinematics time origin t̂ = 0, so a model computed over one
    period ``[0, T̂)`` aligns in phase with a reference at any later times.
    With ``kin`` the reference is also split into strokes at the reversals of
    dĥ/dt̂ and each stroke gets its own statistics.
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
    if not (tm.shape == tr.shape and np.allclose(tm, tr, rtol=0.0, atol=1e-12)):
        ctm = interpolate_onto(tm, ctm, tr, period)
        czm = interpolate_onto(tm, czm, tr, period)
    strokes: List[StrokeStats] = []
    if kin is not None:
        for i, (a, b, d) in enumerate(stroke_segments(tr, kin)):
            strokes.append(StrokeStats(index=i, direction=d, t_start=float(tr[a]),
                                       t_end=float(tr[b - 1]),
                                       ct=error_stats(ctm[a:b], ctr[a:b]),
                                       cz=error_stats(czm[a:b], czr[a:b])))
    return CoefficientComparison(t_hat=tr, ct_model=ctm, ct_ref=ctr, cz_model=czm,
                                 cz_ref=czr, ct=error_stats(ctm, ctr),
                                 cz=error_stats(czm, czr), strokes=strokes)


def compare_forces(t_model, fx_model, fz_model, t_ref, fx_ref, fz_ref,
                   kin: Optional[Kinematics] = None,
                   period: Optional[float] = None) -> CoefficientComparison:
    """Like :func:`compare_coefficients` but from nondimensional forces F̂x, F̂z.

    Forces are ``F / (ρ U∞² c)``; they are converted to C_t = −2 F̂x and
    C_z = 2 F̂z (eqs. 2.46–2.47) before comparison.
    """
    return compare_coefficients(t_model, thrust_coefficient(fx_model),
                                vertical_coefficient(fz_model), t_ref,
                                thrust_coefficient(fx_ref), vertical_coefficient(fz_ref),
                                kin=kin, period=period)
