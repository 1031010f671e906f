"""Models against our OpenFOAM maneuvers, sample by sample in time (no phase folding).

A maneuver (:mod:`npam_ros.core.motion`: a ramp of the flapping parameters
between two settings) does not repeat, so phase averaging is wrong for it:
the model's force history is compared with the reference's sample by sample
on the reference's times.  Two views:

* :func:`onboard_history` — what the estimator would publish
  (:func:`npam_ros.estimator.core.run_offline`, its exact offline twin) for
  state samples of the maneuver at 1 kHz at the bundled bags' scale, in the
  model's nondimensional frame;
* :func:`score_maneuver` — the time-domain comparison of every ``npam``
  figure (:func:`npam_ros.analysis.comparison.compare_in_time`, with
  :func:`~npam_ros.analysis.comparison.stroke_errors`: ε_avg of Ct and Cz
  per stroke, a stroke ending at a plunge reversal, thesis §2.1, each
  labelled before, during or after the change), so a figure
  (:func:`plot_stroke_errors`) shows how the error moves through it.

Statistics are the thesis's (:func:`npam_ros.analysis.statistics.error_stats`)
on ``Ct = −2 F̂x`` and ``Cz = 2 F̂z``, and on the pitching moment
``C_m = 2 M̂`` (about the pivot, nose up > 0) where the onboard model
publishes one (:func:`onboard_history`); a model without a moment shows
``n/a``, never a zero.
"""

from __future__ import annotations

from dataclasses import replace
import json
import math
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
from tqdm import tqdm

from npam_ros.analysis.comparison import (change_window, compare_in_time, during_over_after,
                                          on_reference_times, SETTLE_PERIODS, StrokeError,
                                          stroke_errors)
from npam_ros.analysis.held_settings import held_setting, HeldSetting, maneuver_ramp, \
    on_line, settings_section
from npam_ros.analysis.plotting import plt, save_figure
from npam_ros.analysis.statistics import ErrorStats
from npam_ros.core.conventions import moment_coefficient, thrust_coefficient, \
    vertical_coefficient
from npam_ros.core.units import Scale
from npam_ros.estimator.core import run_offline
from npam_ros.estimator.parameters import EstimatorConfig, SPECS
from npam_ros.io.force_history import ForceHistory, motion_from_metadata, read_force_history
from npam_ros.models.constants import DEFAULT_VORTEX, load_vortex
from npam_ros.models.vortex import simulate, VortexParams

__all__ = ['change_window', 'on_reference_times', 'StrokeError', 'stroke_errors',
           'ErrorStats', 'state_samples', 'onboard_history', 'score_maneuver',
           'plot_stroke_errors', 'plot_in_time', 'thrust_vertical', 'MODELS',
           'compare_onboard', 'write_report', 'SAMPLE_RATE', 'offline_vortex_history',
           'offline_section', 'march_scores', 'march_section', 'during_over_ends',
           'MARCHED', 'held_runs', 'mesh_scores', 'mesh_section', 'MESH_LABELS',
           'sparse_scores', 'sparse_section']
"""Public names; the comparison's are re-exported from :mod:`npam_ros.analysis.comparison`."""

SAMPLE_RATE = 1000.0
"""State samples per second fed to the estimator [Hz]."""


def state_samples(motion, scale: Scale, t_end: float, rate: float = SAMPLE_RATE):
    """``(joint, stamp_ns, position, velocity)`` of a motion sampled at ``rate`` [Hz] in SI.

    Plunge ``h = ĥ c`` [m] and ``ḣ`` [m/s], pitch θ [rad] and ``θ̇`` [rad/s],
    from ``t̂ = 0`` to ``t_end`` [c/U∞]; stamps from 0 ns.
    """
    tu = scale.time_unit
    n = int(t_end * tu * rate)
    t = np.arange(n) / rate
    th = t / tu
    h, hd = motion.plunge(th) * scale.chord, motion.plunge_rate(th) * scale.u_inf
    p, pd = motion.pitch(th), motion.pitch_rate(th) / tu
    stamps = np.round(t * 1e9).astype(np.int64)
    for i in range(n):
        yield 'plunge', int(stamps[i]), float(h[i]), float(hd[i])
        yield 'pitch', int(stamps[i]), float(p[i]), float(pd[i])


def _reference_motion(reference: ForceHistory):
    """The motion in ``reference``'s metadata; ValueError naming the field if it has none."""
    motion = motion_from_metadata(reference.metadata, 'reference')
    if motion is None:
        raise ValueError('reference metadata motion is invalid: allowed a maneuver or '
                         'harmonic motion (force-history metadata)')
    return motion


def onboard_history(reference: ForceHistory, config: EstimatorConfig) -> ForceHistory:
    """The estimator's published force (and moment) for the reference's maneuver, nondimensional.

    ``config``'s scale (chord, span, ρ, U∞) sets the SI samples; the result is
    in the model frame on the estimator's stamps (t̂ from the motion's 0).
    When the offline run has ``torques`` (N m, wing frame, one row per
    wrench, as ``forces``) the history carries ``m_hat = −τ_y / (ρ U∞² c² b)``
    (nose up > 0); otherwise ``m_hat`` is None (no moment in the model).
    """
    motion = _reference_motion(reference)
    sc = config.scale
    run = run_offline(config, state_samples(motion, sc, float(reference.t_hat[-1])))
    t_hat = run.stamps_ns.astype(float) * 1e-9 / sc.time_unit
    unit = sc.force_unit
    torques = getattr(run, 'torques', None)
    m_hat = None if torques is None else -np.asarray(torques, dtype=float)[:, 1] / sc.moment_unit
    return ForceHistory(t_hat, -run.forces[:, 0] / unit, run.forces[:, 2] / unit,
                        metadata={'source': f'estimator ({config.model})'}, m_hat=m_hat)


def score_maneuver(model: ForceHistory, reference: ForceHistory,
                   settle_periods: float = SETTLE_PERIODS) -> Dict[str, object]:
    """ε over the run after ``settle_periods`` reference periods, and per stroke.

    The time-domain comparison of every ``npam`` figure
    (:func:`npam_ros.analysis.comparison.compare_in_time`).  Returns ``ct``,
    ``cz`` (:class:`ErrorStats`), ``strokes`` (:class:`StrokeError` list),
    ``during_over_after`` — the mean Ct and Cz ε_avg of the strokes during
    the change over those after it — ``cm`` (:class:`ErrorStats` of C_m, None
    when the model or reference has no moment) and ``comparison`` (the whole
    result).
    """
    motion = motion_from_metadata(reference.metadata, 'reference')
    comp = compare_in_time(model, reference, motion, settle_periods)
    return {'ct': comp.ct, 'cz': comp.cz, 'cm': comp.cm, 'strokes': comp.strokes,
            'during_over_after': during_over_after(comp.strokes), 'comparison': comp}


def _save(fig, axes, title: str, path) -> str:
    """Title, the shared legend below the panels, write ``path`` (PNG) and close; the path."""
    axes[0].set_title(title)
    fig.legend(loc='lower center', ncol=2, fontsize=7, frameon=False)
    return save_figure(fig, path, rect=(0, 0.12, 1, 1))


def plot_stroke_errors(results: Dict[str, Dict[str, object]], title: str,
                       change: Tuple[float, float], path) -> str:
    """Per-stroke ε_avg of Ct and Cz over the run, one line per model; the change shaded."""
    fig, axes = plt.subplots(2, 1, figsize=(8.0, 6.4), sharex=True)
    for label, res in results.items():
        mid = [0.5 * (s.t_start + s.t_end) for s in res['strokes']]
        for ax, what in zip(axes, ('ct', 'cz')):
            ax.plot(mid, [getattr(s, what).eps_avg for s in res['strokes']], 'o-', ms=3,
                    label=f'{label} (run: Ct {res["ct"].eps_avg:.3f}, '
                          f'Cz {res["cz"].eps_avg:.3f})' if what == 'ct' else None)
    for ax, what in zip(axes, ('Ct', 'Cz')):
        ax.axvspan(change[0], change[1], color='0.9', label='change' if what == 'Ct' else None)
        ax.set_ylabel(f'ε_avg {what} per stroke')
        ax.grid(alpha=0.3)
    axes[1].set_xlabel('t U∞ / c')
    return _save(fig, axes, title, path)


def plot_in_time(series: Dict[str, Tuple[np.ndarray, np.ndarray, np.ndarray]], title: str,
                 change: Tuple[float, float], path, reference_label: Optional[str] = None) -> str:
    """Ct and Cz over the run against t U∞/c, one line per series; the change shaded.

    ``series`` maps a label to ``(t̂, Ct, Cz)`` (``Ct = −2 F̂x``, ``Cz = 2 F̂z``,
    eqs. 2.46–2.47) or ``(t̂, Ct, Cz, C_m)`` (``C_m = 2 M̂``, None: no
    moment); the one named ``reference_label`` is drawn thick and black.  A
    C_m panel is added when the reference and another series have a moment.
    Returns the path.
    """
    with_cm = [k for k, v in series.items() if len(v) == 4 and v[3] is not None]
    panel_cm = reference_label in with_cm and len(with_cm) >= 2
    fig, axes = plt.subplots(3 if panel_cm else 2, 1, figsize=(9.0, 9.0 if panel_cm else 6.4),
                             sharex=True)
    for label, data in series.items():
        t, ct, cz = data[:3]
        style = dict(color='k', lw=1.8, zorder=3) if label == reference_label else \
            dict(lw=1.1, zorder=4)
        axes[0].plot(t, ct, label=label, **style)
        axes[1].plot(t, cz, **style)
        if panel_cm and label in with_cm:
            axes[2].plot(t, data[3], **style)
    for ax, what in zip(axes, ('Ct', 'Cz', 'C_m (nose up)')):
        if change[1] > change[0]:
            ax.axvspan(change[0], change[1], color='0.9',
                       label='change' if what == 'Ct' else None)
        ax.set_ylabel(what)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel('t U∞ / c')
    return _save(fig, axes, title, path)


GOALS = (0.30, 0.70, 1.3)
"""ε_avg Ct, ε_avg Cz after the first period, and during/after, of the best model."""


def goal_score(ct: float, cz: float) -> float:
    """``ε_avg Ct / 0.30 + ε_avg Cz / 0.70`` (:data:`GOALS`): lower is better, 2 at the goals."""
    return ct / GOALS[0] + cz / GOALS[1]


def _phases(strokes) -> str:
    """Mean stroke ε_avg of Cz before / during / after the change (:func:`_phase_mean`)."""
    return ' / '.join(_phase_mean(strokes, p) for p in ('before', 'during', 'after'))


def _phase_value(strokes, phase: str) -> float:
    """Mean stroke ε_avg of Cz over the strokes of ``phase`` (NaN if none)."""
    vals = [st.cz.eps_avg for st in strokes if st.phase == phase]
    return float(np.mean(vals)) if vals else math.nan


def _phase_mean(strokes, phase: str) -> str:
    """:func:`_phase_value` with 3 decimals; ``–`` if none."""
    v = _phase_value(strokes, phase)
    return '–' if math.isnan(v) else f'{v:.3f}'


def during_over_ends(strokes) -> float:
    """Mean Cz ε_avg of the strokes during the change over the mean of those before and after.

    1 when the strokes during the change are as accurate as the two settings
    around it on average, as a model that follows the change without lag
    would be; NaN without strokes before or after.
    """
    ends = 0.5 * (_phase_value(strokes, 'before') + _phase_value(strokes, 'after'))
    return _phase_value(strokes, 'during') / ends if ends > 0 else math.nan


def goal_lines(results: Dict[str, Dict[str, Dict[str, object]]]) -> list:
    """Markdown lines: per maneuver, the best model (lowest ε_avg Ct/0.30 + Cz/0.70), the goals."""
    lines = ['## Goals per maneuver (best onboard model)', '',
             f'Goals: ε_avg Ct ≤ {GOALS[0]:.2f}, ε_avg Cz ≤ {GOALS[1]:.2f} after the first '
             f'period, during / after ≤ {GOALS[2]:.1f} in both.', '',
             '| maneuver | best model | ε_avg Ct | ε_avg Cz | during / after (Ct, Cz) | met | '
             'mean stroke ε_avg Cz before / during / after | Cz during / mean of before and '
             'after |', '|---|---|---|---|---|---|---|---|']
    for name, res in results.items():
        label = min(res, key=lambda k: goal_score(res[k]['ct'].eps_avg, res[k]['cz'].eps_avg))
        r = res[label]
        da = r['during_over_after']
        met = (r['ct'].eps_avg <= GOALS[0] and r['cz'].eps_avg <= GOALS[1]
               and da['ct'] <= GOALS[2] and da['cz'] <= GOALS[2])
        phases = _phases(r['strokes'])
        ends = during_over_ends(r['strokes'])
        lines.append(f'| {name} | {label} | {r["ct"].eps_avg:.3f} | {r["cz"].eps_avg:.3f} | '
                     f'{da["ct"]:.2f}, {da["cz"]:.2f} | {"yes" if met else "**no**"} | '
                     f'{phases} | {"–" if math.isnan(ends) else f"{ends:.2f}"} |')
    lines += ['', 'The last column is not a goal: where the two settings differ in accuracy, '
              'it says how the strokes during the change compare with the settings around it '
              '(1: as accurate as their mean).']
    return lines


def offline_vortex_history(reference: ForceHistory,
                           params: Optional[VortexParams] = None) -> ForceHistory:
    """The vortex model simulated over the reference's whole motion, known in advance.

    :func:`npam_ros.models.vortex.simulate` on the maneuver's motion
    (``params``, default the shipped constants: ``steps_per_period`` steps per
    period of the first setting, the far wake at ``far_wake``, the force by
    central differences of the impulse) from t̂ = 0 past the reference's end,
    about the estimator's default pivot.  Not an onboard path: nothing in it
    is causal or bounded, so its errors are the model's own, and the onboard
    rows' excess over it is what the onboard path adds (lag, the bounded wake).
    """
    motion = _reference_motion(reference)
    prm = params if params is not None else load_vortex()
    periods = max(2, int(math.ceil(float(reference.t_hat[-1]) / motion.period)) + 1)
    r = simulate(motion, replace(prm, periods=periods), SPECS['pivot'].default)
    return ForceHistory(r.t, r.fx, r.fz, metadata={'source': 'vortex.simulate (offline)'})


OFFLINE_LABEL = 'vortex model offline, whole motion known'
"""Label of :func:`offline_vortex_history` in the reports (not an onboard model)."""


def offline_section(offline: Dict[str, Dict[str, object]],
                    onboard: Dict[str, Dict[str, Dict[str, object]]],
                    label: str = 'vortex, time-marched') -> list:
    """Markdown lines: per maneuver, the offline model's scores beside the onboard ``label``.

    ``offline``: ``{maneuver: score_maneuver(offline_vortex_history(ref), ref)}``;
    ``onboard``: the report's results (``{maneuver: {label: score}}``).
    """
    lines = [f'## The {OFFLINE_LABEL} (not onboard)', '',
             '`vortex.simulate` over each maneuver\'s whole motion, known in advance (the '
             'shipped constants, far wake 20 c, the force by central differences: nothing '
             'causal or bounded; `offline_vortex_history`), scored as the rows above.  Its '
             'errors are the model\'s own; what the onboard path adds to them is its lag and '
             f'its bounded wake.  Beside it the onboard `{label}` row.', '',
             '| maneuver | ε_avg Ct | ε_avg Cz | during / after (Ct, Cz) | mean stroke ε_avg '
             f'Cz before / during / after | {label}: during / after (Ct, Cz) |',
             '|---|---|---|---|---|---|']
    for name, r in offline.items():
        da = r['during_over_after']
        phases = _phases(r['strokes'])
        ob = onboard.get(name, {}).get(label)
        obt = (f'{ob["during_over_after"]["ct"]:.2f}, {ob["during_over_after"]["cz"]:.2f}'
               if ob is not None else '–')
        lines.append(f'| {name} | {r["ct"].eps_avg:.3f} | {r["cz"].eps_avg:.3f} | '
                     f'{da["ct"]:.2f}, {da["cz"]:.2f} | {phases} | {obt} |')
    worst = {n: max(r['during_over_after'].values()) for n, r in offline.items()}
    over = [f'{n} ({w:.2f})' for n, w in worst.items() if w > GOALS[2]]
    lines += ['', (f'With the whole motion known the model itself has during / after > '
                   f'{GOALS[2]:.1f} on {", ".join(over)}: there the strokes after the change '
                   'are more accurate than those during it whatever the onboard path does.'
                   if over else f'With the whole motion known the model has during / after '
                   f'≤ {GOALS[2]:.1f} on every maneuver.')]
    return lines


def _cm_text(st: Optional[ErrorStats]) -> str:
    """``ε_avg`` of C_m to 3 decimals, or ``n/a`` (no moment in the model)."""
    return 'n/a' if st is None else f'{st.eps_avg:.3f}'


def thrust_vertical(fx, fz) -> Tuple[np.ndarray, np.ndarray]:
    """``(Ct, Cz)`` of model-frame F̂ (:mod:`npam_ros.core.conventions`)."""
    return thrust_coefficient(np.asarray(fx)), vertical_coefficient(np.asarray(fz))


MARCHED: Tuple[str, Dict[str, object]] = ('vortex, time-marched',
                                          {'model': 'vortex', 'vortex_path': 'march'})
"""The marched vortex path: the best onboard model on every maneuver, and the one the
held settings are flown with (:func:`held_runs`)."""

MODELS: Sequence[Tuple[str, Dict[str, object]]] = (
    ('NPAM (table)', {'model': 'npam', 'coefficient_source': 'table'}),
    ('extended, harmonic accelerations', {'model': 'extended'}),
    ('extended, causal accelerations', {'model': 'extended', 'accelerations': 'causal'}),
    ('vortex, periodic table', {'model': 'vortex', 'vortex_path': 'table',
                                'update_worker': 'inline'}),
    MARCHED,
)
"""The onboard variants a maneuver report compares (estimator parameters)."""


def compare_onboard(reference: ForceHistory, base: Optional[EstimatorConfig] = None,
                    models=MODELS) -> Dict[str, Dict[str, object]]:
    """:func:`score_maneuver` of each onboard variant on one maneuver reference."""
    base = base or EstimatorConfig(update_worker='inline')
    out = {}
    for label, values in models:
        model = onboard_history(reference, base.with_values(dict(values)))
        out[label] = score_maneuver(model, reference)
    return out


MESH_LABELS = ('finer mesh against the reference', 'vortex, time-marched against the reference',
               'vortex, time-marched against the finer mesh')
"""Rows of :func:`mesh_scores`: the two meshes' difference and the marched path against each."""


def mesh_scores(reference: ForceHistory, fine: ForceHistory,
                marched: Dict[str, object]) -> Dict[str, object]:
    """A maneuver's reference against the same run on a finer mesh, and the marched path on both.

    ``fine`` is the maneuver run again on a finer mesh (and its Δt): scored as
    if it were a model against ``reference`` (:func:`score_maneuver`, sample
    by sample after the first period), its ε is the reference's own
    discretisation spread, stroke by stroke through the change.
    ``marched`` is :data:`MARCHED`'s score against ``reference``; the same
    onboard path is scored against ``fine`` too (:func:`compare_onboard`:
    the motions are the same, so is the estimate).  Returns ``rows`` (keys
    :data:`MESH_LABELS`) and ``change`` (:func:`change_window`).
    """
    on_fine = compare_onboard(fine, models=(MARCHED,))[MARCHED[0]]
    return {'rows': dict(zip(MESH_LABELS, (score_maneuver(fine, reference), marched, on_fine))),
            'change': change_window(reference)}


def mesh_section(scores: Dict[str, Dict[str, object]], level: str, img_dir, doc_dir) -> list:
    """Markdown lines: per maneuver run on mesh ``level`` too, the rows of :func:`mesh_scores`."""
    lines = [f'## The reference\'s own spread: the maneuvers on mesh {level}', '',
             f'Maneuvers run again on mesh {level} (docs/cfd.md: finer mesh, smaller Δt; '
             f'`npam_ros/data/reference/studies/{level}/`), scored against the L0 reference as '
             'a model would be (sample by sample after the first period, strokes before, '
             'during and after the change), and the marched path (the best onboard model) '
             'against each mesh.  Where the two meshes differ most during the change, the '
             'reference is least certain there.', '',
             '| maneuver | comparison | ε_avg Ct | ε_avg Cz | mean stroke ε_avg Cz before / '
             'during / after | during / after (Ct, Cz) |', '|---|---|---|---|---|---|']
    for name, score in scores.items():
        rows = score['rows']
        for label, r in rows.items():
            da = r['during_over_after']
            lines.append(f'| {name} | {label} | {r["ct"].eps_avg:.3f} | {r["cz"].eps_avg:.3f} | '
                         f'{_phases(r["strokes"])} | {da["ct"]:.2f}, {da["cz"]:.2f} |')
        fig = plot_stroke_errors(rows, f'{name}: the two meshes, and the marched path against '
                                 f'each, ε_avg per stroke',
                                 score['change'],
                                 Path(img_dir) / f'{name}_mesh.png')
        lines += ['', f'![mesh spread, {name}]({Path(fig).relative_to(doc_dir)})', '']
    return lines


def held_runs(maneuver_dir, directories: Sequence, progress: bool = True
              ) -> List[HeldSetting]:
    """The periodic runs of ``directories`` at settings a maneuver's change passes through.

    Every ``*.csv`` there whose harmonic motion lies on the line of one of
    the ramps of ``maneuver_dir``'s maneuvers (:func:`held_settings.on_line`),
    flown by the marched path (:data:`MARCHED`) as a maneuver is and reduced
    to its held error (:func:`held_settings.held_setting`).  Runs off every
    line are not flown.
    """
    ramps = [r for r in (maneuver_ramp(read_force_history(p))
                         for p in sorted(Path(maneuver_dir).glob('*.csv'))) if r is not None]
    todo = [(p.stem, ref) for d in directories for p in sorted(Path(d).glob('*.csv'))
            for ref in [read_force_history(p)] if on_line(ref.kinematics, ramps)]
    out = []
    for name, ref in tqdm(todo, desc='held settings, marched path', unit='run',
                          disable=not progress):
        strokes = compare_onboard(ref, models=(MARCHED,))[MARCHED[0]]['strokes']
        out.append(held_setting(name, ref.kinematics, strokes))
    return out


PERIODIC_PERIODS = 6
"""Periods each periodic case is fed for; the last one is scored (the earlier ones settle)."""


MODEL_ROW = 'simulate'
"""Key of the periodic model itself in :func:`periodic_paths` (not an onboard path)."""


def periodic_paths(paths: Sequence[str] = ('table', 'march'),
                   progress: bool = True, with_model: bool = True,
                   values: Optional[Dict[str, object]] = None,
                   samples_per_period: Optional[float] = None, at_samples: bool = False
                   ) -> Dict[str, Dict[str, object]]:
    """The onboard vortex model's paths on our periodic runs: ``{path: {case: CaseScore}}``.

    Each of the 18 grid cases and the off-grid runs (``offgrid/``) is fed to the
    estimator (``model = vortex``, ``vortex_path`` each of ``paths``, its
    nominal kinematics the case's, its pivot the run's) as state samples of
    :data:`PERIODIC_PERIODS` periods at 1 kHz; the last period is scored
    against the case as the studies score a model
    (:func:`npam_ros.analysis.extended_fit.score`, phase points of the
    reference, Ct, Cz and C_m).  Keys of the inner dict: ``grid`` and
    ``offgrid`` (case-name lists) besides the case scores.  With
    ``with_model``, :data:`MODEL_ROW` holds the model itself scored the same
    way: ``vortex.simulate`` of the case's harmonic motion for as many periods,
    its last one (C_m by the shipped moment law, as the onboard paths).
    ``values`` are further estimator parameters of every run;
    ``samples_per_period`` feeds each case that many state samples a period
    instead of 1 kHz; ``at_samples`` scores the estimate at its own samples
    (:func:`~npam_ros.analysis.extended_fit.score_at_samples`) instead of
    interpolating it onto the reference's phase points, which sparse samples would make the score's
    own error.
    """
    from npam_ros.analysis.extended_fit import load_reference_cases, score, score_at_samples
    from npam_ros.core.resources import OFFGRID_DIR, REFERENCE_DIR
    grid = load_reference_cases(REFERENCE_DIR)
    off = load_reference_cases(OFFGRID_DIR, names=())
    out: Dict[str, Dict[str, object]] = {}
    for path in paths:
        res: Dict[str, object] = {'grid': [c.name for c in grid],
                                  'offgrid': [c.name for c in off]}
        for c in tqdm(grid + off, desc=f'periodic cases, vortex_path {path}', unit='case',
                      disable=not progress):
            sc = EstimatorConfig().scale
            kin = c.kin
            cfg = EstimatorConfig(update_worker='inline', model='vortex', vortex_path=path,
                                  pivot=c.pivot, nominal_h0=kin.h0 * sc.chord,
                                  nominal_frequency=kin.k / (2 * np.pi * sc.time_unit),
                                  nominal_theta_m=kin.theta_m, nominal_theta0=kin.theta0,
                                  nominal_phi=kin.phi, **(values or {}))
            period = kin.period
            rate = (SAMPLE_RATE if samples_per_period is None else
                    samples_per_period / (period * sc.time_unit))
            run = run_offline(cfg, state_samples(kin, sc, PERIODIC_PERIODS * period, rate))
            t = run.stamps_ns * 1e-9 / sc.time_unit
            ct, cz = thrust_vertical(-run.forces[:, 0] / sc.force_unit,
                                     run.forces[:, 2] / sc.force_unit)
            cm = moment_coefficient(-run.torques[:, 1] / sc.moment_unit)
            last = (t >= (PERIODIC_PERIODS - 1) * period) & (t < PERIODIC_PERIODS * period)
            res[c.name] = (score_at_samples if at_samples else score)(
                c, t[last] - (PERIODIC_PERIODS - 1) * period, ct[last], cz[last], cm=cm[last])
        out[path] = res
    if with_model:
        from npam_ros.models.constants import load_vortex_moment
        from npam_ros.models.unsteady import force_law_moment, Motion
        prm, law = replace(load_vortex(), periods=PERIODIC_PERIODS), load_vortex_moment()
        n = prm.steps_per_period
        res = {'grid': [c.name for c in grid], 'offgrid': [c.name for c in off]}
        for c in tqdm(grid + off, desc='periodic cases, the model itself', unit='case',
                      disable=not progress):
            r = simulate(c.kin, prm, c.pivot)
            t = c.kin.period_samples(n)
            fx, fz = r.fx[-n - 1:-1], r.fz[-n - 1:-1]          # the last period
            m = force_law_moment(Motion.from_kinematics(c.kin, t), fx, fz, law, c.pivot,
                                 c.kin.beta)
            ct, cz = thrust_vertical(fx, fz)
            res[c.name] = score(c, t, ct, cz, cm=moment_coefficient(m))
        out[MODEL_ROW] = res
    return out


def _mean_eps(res: Dict[str, object], names, what: str) -> float:
    vals = [getattr(res[n], what).eps_avg for n in names if getattr(res[n], what) is not None]
    return float(np.mean(vals)) if vals else float('nan')


def periodic_section(results: Dict[str, Dict[str, object]]) -> list:
    """Markdown lines: the vortex paths on periodic motion, and which is the default and why."""
    default = SPECS['vortex_path'].default
    lines = ['## Periodic motion: which vortex path is the default', '',
             f'The same onboard model (`model = vortex`) on our periodic OpenFOAM runs, '
             f'configured with each case\'s motion, fed {PERIODIC_PERIODS} periods of its '
             'states at 1 kHz; ε over the last period at the reference\'s phase points '
             '(`periodic_paths`).', '',
             '| vortex_path | ε_avg Ct (18) | ε_avg Cz (18) | ε_avg C_m (18) | '
             'ε_avg Ct (off-grid) | ε_avg Cz (off-grid) |', '|---|---|---|---|---|---|']
    score_of = {}
    for path, res in results.items():
        g, o = res['grid'], res['offgrid']
        row = [_mean_eps(res, g, 'ct'), _mean_eps(res, g, 'cz'), _mean_eps(res, g, 'cm'),
               _mean_eps(res, o, 'ct'), _mean_eps(res, o, 'cz')]
        if path == MODEL_ROW:
            lines.append('| `simulate`: the model itself, its last period (not onboard) | '
                         + ' | '.join(f'{v:.3f}' for v in row) + ' |')
            continue
        score_of[path] = goal_score(row[0], row[1])
        lines.append(f'| {path}{" (default)" if path == default else ""} | '
                     + ' | '.join(f'{v:.3f}' for v in row) + ' |')
    if MODEL_ROW in results:
        with open(DEFAULT_VORTEX, encoding='utf-8') as f:
            sc = json.load(f)['provenance']['scores']
        lines += ['', '`simulate` is the periodic model as the table computes it, scored on '
                  'the same single period as the paths; the table is built from its periods '
                  f'2–4 averaged (`npam study vortex`: {sc["in_sample_ct"]:.3f} / '
                  f'{sc["in_sample_cz"]:.3f} on the 18 cases), which a single period does not '
                  'reach (docs/vortex_model.md, "Single periods and the far-wake bound").  '
                  'The marched path averages its vortex force over the same phase of the '
                  f'newest `march_periods` = {SPECS["march_periods"].default} periods while '
                  'the motion repeats and its correction over the newest '
                  f'`march_window` = {SPECS["march_window"].default} steps, causal means that '
                  'remove the same scatter of the point-vortex wake (docs/vortex_model.md).']
    best = min(score_of, key=score_of.get)
    lines += ['', f'Lower on periodic motion (ε_avg Ct / 0.30 + ε_avg Cz / 0.70 over the 18 '
              f'cases): **{best}**; the shipped default is **{default}**'
              + (' — the default is the better path here too.' if best == default
                 else ' — the default is not the better path here.'),
              '']
    return lines


def sparse_scores(samples: Sequence[int], progress: bool = True
                  ) -> Dict[int, Dict[str, object]]:
    """The marched path on the periodic runs fed each of ``samples`` state samples a period.

    ``{n: periodic_paths(('march',), samples_per_period=n, at_samples=True)['march']}``
    and, under key 0, the same at 1 kHz: a wing flapping at ``f`` sampled at
    ``r`` gives ``r / f`` samples a period (30 Hz at 1 kHz: 33), fewer than
    the model's steps when the wing is fast.  Scored at the samples.
    """
    out = {0: periodic_paths(('march',), progress, with_model=False, at_samples=True)['march']}
    out.update({int(n): periodic_paths(('march',), progress, with_model=False,
                                       samples_per_period=float(n), at_samples=True)['march']
                for n in samples})
    return out


def sparse_section(scores: Dict[int, Dict[str, object]]) -> list:
    """Markdown lines: the marched path against the number of state samples a period.

    ``scores`` as :func:`sparse_scores` gives them (key 0: 1 kHz).
    """
    steps = SPECS['march_steps_per_period'].default
    lines = ['## Samples sparser than the steps: a fast wing', '',
             f'The marched path steps the model {steps} times a period '
             '(`march_steps_per_period`).  A wing flapping at f Hz with its states sampled '
             'at r Hz gives r / f samples a period: 267 for the bundled bags (3.74 Hz at 1 '
             'kHz), 33 for a 30 Hz wing at 1 kHz.  Where a sample interval holds several '
             'scheduled steps, each is taken at its own time on the state interpolated '
             'between the two samples (cubic Hermite on the positions and rates; '
             'docs/vortex_model.md, "Steps").  The periodic runs as above, each fed '
             f'{PERIODIC_PERIODS} periods of n samples a period, the last period scored at '
             'the estimate\'s own samples against the reference interpolated there (so the '
             'score has no interpolation of the estimate between sparse samples; the 1 kHz '
             'row is scored the same way):', '',
             '| samples a period | a wing at 1 kHz flapping at | ε_avg Ct (18) | ε_avg Cz (18) '
             '| ε_avg C_m (18) | ε_avg Ct (off-grid) | ε_avg Cz (off-grid) |',
             '|---|---|---|---|---|---|---|']
    for n in sorted(scores, key=lambda v: (v != 0, -v)):        # 1 kHz first, then fewer
        res = scores[n]
        g, o = res['grid'], res['offgrid']
        vals = [_mean_eps(res, g, 'ct'), _mean_eps(res, g, 'cz'), _mean_eps(res, g, 'cm'),
                _mean_eps(res, o, 'ct'), _mean_eps(res, o, 'cz')]
        label = ('1 kHz (≈ 267 on the grid)', '3.7 Hz (the bags)') if n == 0 else \
            (f'{n}', f'{1000.0 / n:.0f} Hz')
        lines.append(f'| {label[0]} | {label[1]} | ' + ' | '.join(f'{v:.3f}' for v in vals)
                     + ' |')
    return lines + ['']


MARCH_ONLY = (('march', MARCHED[1]),)
"""The marched vortex path alone (:func:`march_scores`)."""

MARCH_SWEEPS = {
    'march_window': ('The marched path\'s window', 'window', (
        '`vortex_path = march` publishes the extended model\'s force plus the correction '
        '(vortex − extended) averaged over the newest `march_window` steps, a causal '
        'moving mean (docs/vortex_model.md).  Each window'), 'the shortest of them'),
    'march_periods': ('The marched path\'s same-phase average', 'value', (
        'The marched vortex force is averaged over the same phase of the newest '
        '`march_periods` periods while the motion repeats (within '
        f'`march_repeat_tolerance` = {SPECS["march_repeat_tolerance"].default:g} of its '
        'amplitude; the first period after a start is not used), before the '
        '`march_window` mean (docs/vortex_model.md).  The periodic runs start from rest '
        f'and last {PERIODIC_PERIODS} periods, so at most {PERIODIC_PERIODS - 1} periods '
        'can be averaged there.  Each value'), 'the fewest periods'),
}
"""Per swept parameter: section title, what a value is called, the text before the
table, and which of the tied values the rule picks (the smallest)."""


def march_scores(values: Sequence[int], reference_dir, progress: bool = True,
                 name: str = 'march_window') -> Dict[int, Dict[str, object]]:
    """The marched path with each value of parameter ``name``: periodic and maneuver scores.

    ``{v: {'periodic': periodic_paths(('march',), values={name: v})['march'],
    'maneuvers': {maneuver: score_maneuver result}}}`` over ``<reference_dir>/*.csv``.
    """
    refs = {p.stem: read_force_history(p) for p in sorted(Path(reference_dir).glob('*.csv'))}
    out: Dict[int, Dict[str, object]] = {}
    for v in tqdm(values, desc=name, unit='value', disable=not progress):
        per = periodic_paths(('march',), progress=False, with_model=False,
                             values={name: int(v)})['march']
        base = EstimatorConfig(update_worker='inline').with_values({name: int(v)})
        man = {stem: compare_onboard(ref, base, MARCH_ONLY)['march']
               for stem, ref in refs.items()}
        out[int(v)] = {'periodic': per, 'maneuvers': man}
    return out


def march_section(scores: Dict[int, Dict[str, object]], name: str = 'march_window') -> list:
    """Markdown lines: the marched path against parameter ``name``, and the rule's pick.

    The rule: the lowest ε_avg Ct / 0.30 + Cz / 0.70 over the 18 grid cases;
    values within 0.01 of it tie, and the smallest of them (the least delay
    or history) is picked.
    """
    title, noun, intro, smallest = MARCH_SWEEPS[name]
    shipped = SPECS[name].default
    lines = [f'## {title}', '',
             intro + ' on the periodic runs (as above: 6 periods at 1 kHz, the last one '
             'scored) and on every maneuver:', '',
             f'| {name} | ε_avg Ct / Cz (18) | Ct / 0.30 + Cz / 0.70 | ε_avg Ct / Cz '
             '(off-grid) | ε_avg Ct / Cz (maneuvers, mean) | ε_max Cz (maneuvers, mean) | '
             'worst during / after Cz |', '|---|---|---|---|---|---|---|']
    rule = {}
    for w, res in sorted(scores.items()):
        per, man = res['periodic'], list(res['maneuvers'].values())
        g = [_mean_eps(per, per['grid'], k) for k in ('ct', 'cz')]
        o = [_mean_eps(per, per['offgrid'], k) for k in ('ct', 'cz')]
        rule[w] = goal_score(*g)
        mark = ' (shipped)' if w == shipped else ''
        lines.append(f'| {w}{mark} | {g[0]:.3f} / {g[1]:.3f} | {rule[w]:.3f} | '
                     f'{o[0]:.3f} / {o[1]:.3f} | '
                     f'{np.mean([r["ct"].eps_avg for r in man]):.3f} / '
                     f'{np.mean([r["cz"].eps_avg for r in man]):.3f} | '
                     f'{np.mean([r["cz"].eps_max for r in man]):.3f} | '
                     f'{max(r["during_over_after"]["cz"] for r in man):.2f} |')
    low = min(rule.values())
    pick = min(w for w, v in rule.items() if v <= low + 0.01)
    lines += ['', f'The rule (the lowest Ct / 0.30 + Cz / 0.70 over the 18 cases, {noun}s '
              f'within 0.01 of it tied, {smallest}) picks **{pick}**; the shipped '
              f'`{name}` is **{shipped}**'
              + ('.' if pick == shipped else f' — the shipped {noun} is not the pick here.'),
              '']
    return lines


def write_report(reference_dir, out, img_dir, models=MODELS,
                 periodic: Optional[Dict[str, Dict[str, object]]] = None,
                 with_offline: bool = True,
                 sweeps: Optional[Dict[str, Dict[int, Dict[str, object]]]] = None,
                 held: Sequence[HeldSetting] = (),
                 mesh_dir=None, sparse: Optional[Dict[int, Dict[str, object]]] = None
                 ) -> Dict[str, Dict[str, object]]:
    """``npam study maneuvers``: every maneuver's onboard variants, a table and figures.

    For each ``<reference_dir>/*.csv`` maneuver: ε_avg / ε_max / σ of Ct and Cz
    after the first period and the during/after ratio per model, and a figure
    of the per-stroke ε_avg through the change (``<img_dir>/<name>.png``); the
    goals per maneuver for the best model; with ``with_offline`` the vortex
    model offline over each whole motion beside the marched path
    (:func:`offline_section`); with ``periodic``
    (:func:`periodic_paths`) the section that says which vortex path is the
    default and why; with ``sweeps`` (``{parameter: march_scores result}``)
    the marched path against each swept parameter (:func:`march_section`); with ``held``
    (:func:`held_runs`) the marched path's strokes against the settings they
    are flown at (:func:`npam_ros.analysis.held_settings.settings_section`); with
    ``mesh_dir`` (a directory of the same maneuvers on a finer mesh, named as
    the level: ``studies/L1``) each maneuver found there against its finer
    run (:func:`mesh_section`); with ``sparse`` (:func:`sparse_scores`) the
    marched path fed fewer samples a period (:func:`sparse_section`).
    """
    out, img_dir = Path(out), Path(img_dir)
    img_dir.mkdir(parents=True, exist_ok=True)
    lines = ['# Onboard models against our OpenFOAM maneuvers', '',
             'Generated by `npam study maneuvers` from `npam_ros/data/reference/maneuvers` '
             '(OpenFOAM L0, c/4 pivot; docs/cfd.md).  Each row is what the estimator '
             'publishes (`run_offline`, its exact offline twin) for the maneuver\'s states '
             'sampled at 1 kHz at the bundled bags\' scale, compared with the reference '
             '**sample by sample in time** after the first period (a maneuver does not '
             'repeat: no phase folding).  "during / after" is the mean ε_avg of the strokes '
             'during the change over that of the strokes after it.  ε_avg C_m is the '
             'pitching moment about the pivot (C_m = 2 M̂, nose up > 0) where the onboard '
             'model publishes one, n/a where it publishes none.  Goals: ε_avg ≤ 0.30 '
             '(Ct), ≤ 0.70 (Cz), during / after ≤ 1.3.', '']
    results, offline, ramps = {}, {}, {}
    for path in sorted(Path(reference_dir).glob('*.csv')):
        ref = read_force_history(path)
        res = compare_onboard(ref, models=models)
        results[path.stem] = res
        ramps[path.stem] = maneuver_ramp(ref)
        if with_offline:
            offline[path.stem] = score_maneuver(offline_vortex_history(ref), ref)
        lines += [f'## {path.stem}: {ref.metadata.get("maneuver", "")}', '',
                  '| model | ε_avg Ct | ε_max Ct | σ Ct | ε_avg Cz | ε_max Cz | σ Cz | '
                  'ε_avg C_m | during / after Ct | during / after Cz |',
                  '|---|---|---|---|---|---|---|---|---|---|']
        for label, r in res.items():
            ct, cz, da = r['ct'], r['cz'], r['during_over_after']
            lines.append(f'| {label} | {ct.eps_avg:.3f} | {ct.eps_max:.3f} | {ct.sigma:.3f} | '
                         f'{cz.eps_avg:.3f} | {cz.eps_max:.3f} | {cz.sigma:.3f} | '
                         f'{_cm_text(r.get("cm"))} | {da["ct"]:.2f} | {da["cz"]:.2f} |')
        fig = plot_stroke_errors(res, f'{path.stem}: ε_avg per stroke', change_window(ref),
                                 img_dir / f'{path.stem}.png')
        lines += ['', f'![per-stroke errors, {path.stem}]({Path(fig).relative_to(out.parent)})',
                  '']
    if results:
        lines += ['## Mean over the maneuvers', '', '| model | ε_avg Ct | ε_avg Cz | ε_avg C_m | '
                  'worst during / after (Ct, Cz) |', '|---|---|---|---|---|']
        for label, _ in models:
            rows = [results[m][label] for m in results]
            cms = [r['cm'].eps_avg for r in rows if r.get('cm') is not None]
            cm = f'{np.mean(cms):.3f}' if len(cms) == len(rows) else 'n/a'
            lines.append(f'| {label} | {np.mean([r["ct"].eps_avg for r in rows]):.3f} | '
                         f'{np.mean([r["cz"].eps_avg for r in rows]):.3f} | {cm} | '
                         f'{max(r["during_over_after"]["ct"] for r in rows):.2f}, '
                         f'{max(r["during_over_after"]["cz"] for r in rows):.2f} |')
        lines += [''] + goal_lines(results)
    if offline:
        lines += [''] + offline_section(offline, results)
    if periodic:
        lines += [''] + periodic_section(periodic)
    if sparse:
        lines += [''] + sparse_section(sparse)
    for name, scores in (sweeps or {}).items():
        lines += [''] + march_section(scores, name)
    if held and any(label == MARCHED[0] for label, _ in models):
        lines += [''] + settings_section(
            held, {n: (ramps[n], results[n][MARCHED[0]]['strokes'])
                   for n in results if ramps[n] is not None}, img_dir, out.parent)
    fine = {n: Path(mesh_dir) / f'{n}.csv' for n in results} if mesh_dir else {}
    fine = {n: f for n, f in fine.items() if f.is_file()}
    if fine and any(label == MARCHED[0] for label, _ in models):
        scores = {n: mesh_scores(read_force_history(Path(reference_dir) / f'{n}.csv'),
                                 read_force_history(f), results[n][MARCHED[0]])
                  for n, f in fine.items()}
        lines += [''] + mesh_section(scores, Path(mesh_dir).name, img_dir, out.parent)
    out.write_text('\n'.join(lines) + '\n', encoding='utf-8')
    return results
