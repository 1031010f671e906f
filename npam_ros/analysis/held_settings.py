"""The strokes during a change against the settings they are flown at, each held steady.

A maneuver's strokes during its change (:mod:`npam_ros.analysis.maneuvers`)
are flown at settings the model may be more or less accurate at than the
settings before and after it, so "during / after" mixes two things: how
well the model follows a change, and how accurate it is at the settings in
between.  Periodic runs at those settings separate them:

* :func:`setting_fraction` — where a harmonic motion lies on the straight
  line in (k, h0/c, θm, θ0, φ) from a ramp's start setting (0) to its end
  setting (1), NaN when it is off that line;
* :func:`held_setting` — a periodic run flown as a maneuver is (the
  estimator's marched path, :func:`npam_ros.analysis.maneuvers.held_runs`):
  its mean stroke ε_avg over periods 2 to 6, time domain;
* :func:`stroke_held_error`, :func:`expected_error` — for a stroke of a
  maneuver (or the mean over one phase of them), the held error at the
  settings it is flown at: the held errors interpolated linearly in the
  fraction, averaged over the stroke's samples of the ramp's blend ``s(τ)``
  (:func:`npam_ros.core.motion.blend`); :func:`plot_held` draws both per stroke;
* :func:`settings_section` — the report section: the held settings, and per
  maneuver whose change passes through them the strokes during it over
  their held error ("during / held": 1 when following the change costs
  nothing beyond the settings it is flown at) and the same after it.

ε is the thesis's (:func:`npam_ros.analysis.statistics.error_stats`) on
``Cz = 2 F̂z`` and ``Ct = −2 F̂x``, per stroke (a run of one sign of dĥ/dt̂).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

from npam_ros.core.kinematics import Kinematics
from npam_ros.core.motion import blend, Ramp
from npam_ros.io.force_history import ForceHistory, motion_from_metadata

PARAMETERS = ('k', 'h0', 'theta_m', 'theta0', 'phi')
"""The five harmonic parameters (eqs. 2.32, 3.1) a setting has (k, h0/c; θm, θ0, φ in rad)."""

HELD_PERIODS = 6
"""A held run is scored on its strokes of periods 2 to this one: the span of the maneuvers
and of the runs of the settings sweep and the database, all 6 periods long."""

ON_LINE_TOLERANCE = 1e-6
"""Largest spread of the per-parameter fractions, and offset of a parameter the ramp
holds [its unit], for a setting to count as on a ramp's line."""


@dataclass(frozen=True)
class HeldSetting:
    """The marched path on a periodic run at one setting, held steady.

    Attributes
    ----------
    name : str
        The periodic run.
    kinematics : Kinematics
        Its motion.
    ct, cz : float
        Mean ε_avg of Ct and Cz over its strokes of periods 2 to
        :data:`HELD_PERIODS` (dimensionless, the time-domain statistic of a
        maneuver's strokes).
    strokes : int
        How many strokes the means are over.
    """

    name: str
    kinematics: Kinematics
    ct: float
    cz: float
    strokes: int


def setting_fraction(kin: Kinematics, ramp: Ramp, tol: float = ON_LINE_TOLERANCE) -> float:
    """Where ``kin`` lies from ``ramp``'s start setting (0) to its end setting (1).

    Each parameter the ramp changes gives ``(p − p_a) / (p_b − p_a)``; the
    setting is on the ramp's line when they agree within ``tol`` and every
    parameter the ramp holds equals the start's within ``tol``.  NaN off
    the line, or for a ramp that changes nothing.
    """
    fractions = []
    for name in PARAMETERS:
        a, b, v = (float(getattr(s, name)) for s in (ramp.start, ramp.end, kin))
        if abs(b - a) <= tol:
            if abs(v - a) > tol:
                return math.nan
            continue
        fractions.append((v - a) / (b - a))
    if not fractions or max(fractions) - min(fractions) > tol:
        return math.nan
    return float(np.mean(fractions))


def held_setting(name: str, kin: Kinematics, strokes,
                 periods: float = HELD_PERIODS) -> HeldSetting:
    """The held error of a periodic run from its strokes flown as a maneuver's.

    ``strokes``: the time-domain strokes after the first period
    (:func:`npam_ros.analysis.maneuvers.score_maneuver`); those that end by
    ``periods`` periods of ``kin`` count.  ValueError naming the run without any.
    """
    kept = [s for s in strokes if s.t_end <= periods * kin.period]
    if not kept:
        raise ValueError(f'{name}: strokes after the first period = 0 is invalid: allowed a '
                         'run of at least two periods')
    return HeldSetting(name, kin, float(np.mean([s.ct.eps_avg for s in kept])),
                       float(np.mean([s.cz.eps_avg for s in kept])), len(kept))


def on_line(kin: Optional[Kinematics], ramps: Sequence[Ramp]) -> bool:
    """Whether ``kin`` is a setting one of ``ramps`` passes through (fraction in [0, 1])."""
    return kin is not None and any(
        -ON_LINE_TOLERANCE <= setting_fraction(kin, r) <= 1.0 + ON_LINE_TOLERANCE for r in ramps)


def on_ramp(held: Sequence[HeldSetting], ramp: Ramp,
            tol: float = ON_LINE_TOLERANCE) -> List[tuple]:
    """``[(fraction, HeldSetting)]`` of the held settings the change passes through.

    Those on ``ramp``'s line with a fraction in [0, 1] (within ``tol``), by fraction.
    """
    pts = [(setting_fraction(h.kinematics, ramp, tol), h) for h in held]
    return sorted([p for p in pts if -tol <= p[0] <= 1.0 + tol], key=lambda p: p[0])


def _spans(points: Sequence[tuple]) -> bool:
    """Whether ``points`` (:func:`on_ramp`) hold both ends of the change, fractions 0 and 1."""
    return len(points) >= 2 and abs(points[0][0]) <= ON_LINE_TOLERANCE and \
        abs(points[-1][0] - 1.0) <= ON_LINE_TOLERANCE


def stroke_held_error(stroke, ramp: Ramp, points: Sequence[tuple], what: str = 'cz',
                      samples: int = 64) -> float:
    """The held ε_avg at the settings one stroke is flown at.

    A stroke from ``t̂₀`` to ``t̂₁`` is flown at the fractions
    ``s((t̂ − t̂_a)/(t̂_b − t̂_a))`` (the ramp's blend); the held errors of
    ``points`` (:func:`on_ramp`; ``what``: ``'ct'`` or ``'cz'``), linear in
    the fraction, averaged over ``samples`` times of the stroke.  NaN unless
    ``points`` span fractions 0 to 1 (no extrapolation).
    """
    if not _spans(points):
        return math.nan
    fr = np.array([p[0] for p in points])
    err = np.array([getattr(p[1], what) for p in points])
    t = np.linspace(stroke.t_start, stroke.t_end, samples)
    s = blend((t - ramp.t_a) / ramp.duration, ramp.order)[0]
    return float(np.mean(np.interp(s, fr, err)))


def expected_error(strokes, ramp: Ramp, points: Sequence[tuple], phase: str,
                   what: str = 'cz') -> float:
    """Mean over ``phase``'s strokes of :func:`stroke_held_error`; NaN without any."""
    vals = [stroke_held_error(st, ramp, points, what) for st in strokes if st.phase == phase]
    return float(np.mean(vals)) if vals else math.nan


def plot_held(strokes, ramp: Ramp, points: Sequence[tuple], title: str, path) -> str:
    """Per-stroke ε_avg Cz of a maneuver and the held error at each stroke's settings (PNG)."""
    from npam_ros.analysis.plotting import plt, save_figure
    mid = [0.5 * (st.t_start + st.t_end) for st in strokes]
    fig, ax = plt.subplots(figsize=(8.0, 3.8))
    ax.axvspan(ramp.t_a, ramp.t_b, color='0.9', label='change')
    ax.plot(mid, [st.cz.eps_avg for st in strokes], 'o-', ms=4, label='maneuver, per stroke')
    ax.plot(mid, [stroke_held_error(st, ramp, points) for st in strokes], 's--', ms=4,
            label='held at the stroke\'s settings (periodic runs: '
                  + ', '.join(h.name for _, h in points) + ')')
    ax.set_xlabel('t U∞ / c')
    ax.set_ylabel('ε_avg Cz per stroke')
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc='upper right')
    return save_figure(fig, path)


def _measured(strokes, phase: str, what: str = 'cz') -> float:
    vals = [getattr(st, what).eps_avg for st in strokes if st.phase == phase]
    return float(np.mean(vals)) if vals else math.nan


def _ratio(a: float, b: float) -> str:
    return f'{a / b:.2f}' if math.isfinite(a) and math.isfinite(b) and b > 0 else '–'


def _num(v: float) -> str:
    return f'{v:.3f}' if math.isfinite(v) else '–'


def maneuver_ramp(reference: ForceHistory) -> Optional[Ramp]:
    """The ramp a maneuver reference's metadata describes; None for another motion."""
    motion = motion_from_metadata(reference.metadata, 'reference')
    return motion if isinstance(motion, Ramp) else None


def settings_section(held: Sequence[HeldSetting], maneuvers: Dict[str, tuple],
                     img_dir=None, link_root=None) -> List[str]:
    """Markdown lines: the held settings, and the maneuvers' strokes against them.

    ``maneuvers``: ``{name: (ramp, strokes)}`` — each maneuver's ramp and the
    marched path's strokes (:func:`npam_ros.analysis.maneuvers.score_maneuver`).
    Only maneuvers whose line has held settings at both ends get a row; with
    ``img_dir`` each also gets a figure ``<name>_held.png`` (:func:`plot_held`),
    linked relative to ``link_root``.
    """
    lines = ['## The settings the change passes through', '',
             'Periodic OpenFOAM runs (L0, c/4 pivot) at settings on the straight line from '
             'a change\'s start setting (fraction 0) to its end setting (1), each flown by '
             'the marched path as the maneuvers are and scored the same way: the mean '
             f'ε_avg of its strokes of periods 2 to {HELD_PERIODS}, sample by sample in time '
             '(`npam_ros.analysis.held_settings`; the runs: `sweeps/maneuver_settings.yaml` '
             'and the 18-case database).', '',
             '| periodic run | k | θm [deg] | h0/c | θ0 [deg] | φ [deg] | strokes | '
             'held ε_avg Ct | held ε_avg Cz |', '|---|---|---|---|---|---|---|---|---|']
    for h in sorted(held, key=lambda h: (-h.kinematics.k, -h.kinematics.theta_m, h.name)):
        k = h.kinematics
        lines.append(f'| {h.name} | {k.k:.4g} | {math.degrees(k.theta_m):.4g} | {k.h0:.3g} | '
                     f'{math.degrees(k.theta0):.3g} | {math.degrees(k.phi):.3g} | '
                     f'{h.strokes} | {h.ct:.3f} | {h.cz:.3f} |')
    lines += ['', 'Each maneuver whose change runs along such a line, its strokes against '
              'the held error at the settings they are flown at (the held errors '
              'interpolated in the fraction of the change over each stroke, '
              '`expected_error`): "during / held" is 1 when following the change costs '
              'nothing beyond the accuracy of the settings it passes through.', '',
              '| maneuver | held runs on its line (fraction) | Cz during | held at the same '
              'settings | during / held | Cz after | held at the end setting | after / held | '
              'during / after |', '|---|---|---|---|---|---|---|---|---|']
    figures = []
    for name, (ramp, strokes) in maneuvers.items():
        pts = on_ramp(held, ramp)
        if not _spans(pts):
            continue
        if img_dir is not None:
            fig = Path(plot_held(strokes, ramp, pts, f'{name}: the strokes against the held '
                                 'settings', Path(img_dir) / f'{name}_held.png'))
            link = fig.relative_to(link_root) if link_root is not None else fig
            figures += ['', f'![{name} against the held settings]({link})']
        runs = ', '.join(f'{h.name} ({f:.2f})' for f, h in pts)
        dm, de = _measured(strokes, 'during'), expected_error(strokes, ramp, pts, 'during')
        am, ae = _measured(strokes, 'after'), expected_error(strokes, ramp, pts, 'after')
        lines.append(f'| {name} | {runs} | {_num(dm)} | {_num(de)} | {_ratio(dm, de)} | '
                     f'{_num(am)} | {_num(ae)} | {_ratio(am, ae)} | {_ratio(dm, am)} |')
    return lines + figures
