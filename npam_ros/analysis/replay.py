"""A replayed recording against its reference: ``npam demo`` and ``npam replay-test``.

The recording's ``wrench`` (:func:`npam_ros.io.bag_forces.model_from_bag`) is
compared with the reference — the source bag's ``dns/wrench``, a
``--reference`` force history or bag, else the bundled reference of the
bag's case — one phase-averaged period of each, as every ``npam`` command
compares (:mod:`npam_ros.analysis.comparison`; the recorded torque is the
moment, ``m_hat = −torque.y / (ρ U∞² c² b)``, so C_m and C_P are compared
too, and a recording of zero torque has a zero moment); a maneuver (a reference or
bag whose motion does not repeat) sample by sample in time after its first
period instead (:func:`compare_recording_in_time`), with a figure of Ct and
Cz over the run and one of ε_avg per stroke through the change.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Dict, List, Optional

from npam_ros.analysis.comparison import averaged_periods, change_window, cm_of, \
    compare_in_time, compare_periods, during_over_after, is_periodic, one_period, reference_kind, \
    reference_label, reference_motion, SETTLE_PERIODS
from npam_ros.analysis.plotting import plot_ct_cz
from npam_ros.analysis.statistics import CoefficientComparison
from npam_ros.core.kinematics import Kinematics
from npam_ros.io.bag import BagReader
from npam_ros.io.bag_forces import (bag_provenance, check_bag_period, kinematics_from_provenance,
                                    MODEL_TOPIC, model_from_bag, motion_from_provenance,
                                    reference_from_bag, REFERENCE_TOPIC, time_origin_ns)
from npam_ros.io.force_history import check_reference, ForceHistory, read_force_history
from npam_ros.models.cases import reference_path, thesis_case
from npam_ros.models.npam import predict


@dataclass
class ReplayComparison:
    """The recording of a replay compared with its reference."""

    bag: Path
    recorded: Path
    reference: Optional[ForceHistory] = None
    reference_source: str = ''
    model: Optional[ForceHistory] = None
    comparison: Optional[CoefficientComparison] = None
    plot: Optional[str] = None
    notes: List[str] = field(default_factory=list)
    kinematics: Optional[Kinematics] = None
    model_period: Optional[ForceHistory] = None
    """The recording over one period (what was compared)."""
    reference_period: Optional[ForceHistory] = None
    """The reference over one period (what was compared)."""
    reference_label: Optional[str] = None
    """What the reference is, for plots and tables."""
    motion: Optional[object] = None
    """A maneuver's motion when the comparison was in the time domain, else None."""
    stroke_plot: Optional[str] = None
    """The per-stroke ε figure of a time-domain comparison."""


MODEL_NAMES = {'npam': 'NPAM', 'extended': 'extended model', 'vortex': 'vortex model'}
"""How the estimator's models are named in figures."""


def _has_topic(bag: Path, topic: str) -> bool:
    return topic in BagReader(bag).topics


def resolve_reference(bag: Path, reference: Optional[str]):
    """The reference to compare with, and a phrase saying where it came from."""
    if reference:
        p = Path(reference)
        if p.suffix == '.mcap' or p.is_dir():
            return reference_from_bag(p), f'{p} ({REFERENCE_TOPIC})'
        return read_force_history(p), str(p)
    if _has_topic(bag, REFERENCE_TOPIC):
        return reference_from_bag(bag), f'{bag} ({REFERENCE_TOPIC})'
    case = bag_provenance(bag).get('case')
    path = reference_path(case) if case else None
    if path is not None:
        return read_force_history(path), f'bundled reference of case {case}'
    return None, 'none: the bag has no dns/wrench and no reference data exist for its case'


def settled(model: ForceHistory, period: float, periods: float) -> ForceHistory:
    """The recording without its first ``periods`` periods (the estimator's warm-up).

    Before its first identification the estimator runs on the configured
    nominal kinematics; for a bag of other kinematics those first strokes
    say nothing about the settled estimate.  At least one whole period must
    remain.
    """
    periods = float(periods)
    span = (float(model.t_hat[-1]) - float(model.t_hat[0])) / period if model.t_hat.size else 0.0
    if not (math.isfinite(periods) and 0.0 <= periods <= span - 1.0):
        raise ValueError(f'--settle-periods = {periods:g} is invalid: allowed 0 to '
                         f'{max(span - 1.0, 0.0):.3g} (the recording spans {span:.3g} periods '
                         'and one whole period must remain)')
    if periods == 0.0:
        return model
    return model.select(model.t_hat >= model.t_hat[0] + periods * period - 1e-9)


def compare_recording(bag, recorded, reference: Optional[str] = None,
                      plot: Optional[str] = None, settle_periods: float = 0.0,
                      topic: str = MODEL_TOPIC, label: str = 'estimator') -> ReplayComparison:
    """Compare the wrench ``topic`` of ``recorded`` (a replay of ``bag``) with the reference.

    Both are reduced to one period and compared there
    (:func:`npam_ros.analysis.comparison.compare_periods`, the method every
    ``npam`` command uses).  Optionally plot that period; ``settle_periods``
    leaves the first periods of the recording out of the comparison and the
    plot (:func:`settled`).  ``label`` names the estimate in the plot.
    """
    run = ReplayComparison(Path(bag), Path(recorded))
    ref, run.reference_source = resolve_reference(run.bag, reference)
    prov = bag_provenance(run.bag)
    motion = reference_motion(ref, f'reference {run.reference_source}') \
        if ref is not None else None
    motion = motion or motion_from_provenance(prov, str(run.bag))
    if motion is not None and not is_periodic(motion):
        return compare_recording_in_time(run, ref, motion, plot, settle_periods, topic, label,
                                         bool(reference))
    kin = ref.kinematics if ref is not None and ref.kinematics is not None else None
    kin = kin or kinematics_from_provenance(prov)
    if kin is None and prov.get('case'):
        kin = thesis_case(prov['case']).kinematics
    model = model_from_bag(run.recorded, kin, topic=topic)
    run.model = model
    if kin is None:
        run.notes.append('no kinematics known for the bag: comparison skipped')
        return run
    if settle_periods:
        model = settled(model, kin.period, settle_periods)
        run.notes.append(f'first {settle_periods:g} period(s) of the recording left out '
                         '(estimator warm-up)')
    if ref is None and prov.get('case'):
        ref = _offline_prediction(prov['case'], kin)
        run.reference_source = (f'offline NPAM Option 2 (E constant) of case {prov["case"]}: '
                                'no DNS reference for this bag yet')
    run.model_period = one_period(model, kin)
    series = {f'{label} ({topic}, {_periods(run.model_period)})': (
        run.model_period.t_hat, run.model_period.ct, run.model_period.cz,
        cm_of(run.model_period))}
    ref_label = None
    if ref is not None:
        run.reference = ref
        check_bag_period(run.bag, kin)
        run.notes += check_reference(ref, kin, f'reference {run.reference_source}',
                                     model.fx_hat, model.fz_hat)
        run.comparison = compare_periods(model, ref, kin)
        run.reference_period = one_period(ref, kin)
        if 'offline' in run.reference_source:
            ref_label = 'offline NPAM (stand-in reference)'
        else:
            where = (f'{Path(reference).name}' if reference else
                     f"the bag's {REFERENCE_TOPIC}" if run.reference_source.endswith(
                         f'({REFERENCE_TOPIC})') else run.reference_source)
            ref_label = reference_label(run.reference_period, where,
                                        prov.get('reference_source', '') if not reference
                                        else '')
        run.reference_label = ref_label
        r1 = run.reference_period
        series[ref_label] = (r1.t_hat, r1.ct, r1.cz, cm_of(r1))
    if plot:
        t = kin.period_samples(1000)
        run.plot = plot_ct_cz(t, kin.period, series, h_hat=kin.plunge(t), path=plot,
                              title=f'{run.bag.name}: {label} vs reference, one period',
                              reference_label=ref_label)
    run.kinematics = kin
    return run


def compare_recording_in_time(run: ReplayComparison, ref: Optional[ForceHistory], motion,
                              plot: Optional[str] = None, settle_periods: float = 0.0,
                              topic: str = MODEL_TOPIC, label: str = 'estimator',
                              reference_given: bool = False) -> ReplayComparison:
    """:func:`compare_recording` for a maneuver: sample by sample in time, not folded.

    The recording's time origin is the source bag's (its provenance
    ``time_origin_ns``, else the motion's first upward plunge crossing,
    :func:`npam_ros.io.bag_forces.time_origin_ns`), so the estimate and the
    reference share t̂.  Compared after ``max(settle_periods, 1)`` periods
    of the motion (:func:`npam_ros.analysis.comparison.compare_in_time`).
    ``plot`` gets Ct and Cz over the run, ``<plot stem>_strokes.png`` the
    per-stroke ε_avg through the change.
    """
    from npam_ros.analysis.maneuvers import plot_in_time, plot_stroke_errors
    origin = time_origin_ns(run.bag, motion)
    model = model_from_bag(run.recorded, None, topic=topic, origin_ns=origin)
    run.model, run.motion = model, motion
    if ref is None:
        run.notes.append('no reference for the maneuver: comparison skipped')
        return run
    settle = max(float(settle_periods or 0.0), SETTLE_PERIODS)
    if not (math.isfinite(settle) and settle * motion.period < float(ref.t_hat[-1])):
        raise ValueError(f'--settle-periods = {settle_periods:g} is invalid: allowed 0 to '
                         f'{float(ref.t_hat[-1]) / motion.period - 1.0:.3g} (the maneuver '
                         f'spans {float(ref.t_hat[-1]) / motion.period:.3g} of its start '
                         'periods)')
    run.reference = ref
    run.comparison = compare_in_time(model, ref, motion, settle)
    if settle > SETTLE_PERIODS:
        run.notes.append(f'first {settle:g} period(s) of the maneuver left out (estimator '
                         'warm-up)')
    extra = bag_provenance(run.bag).get('reference_source', '') if not reference_given else ''
    run.reference_label = f'{reference_kind(ref, extra)} ({run.reference_source}; in time)'
    if plot:
        change = change_window(motion)
        c = run.comparison
        run.plot = plot_in_time({f'{label} ({topic})': (c.t_hat, c.ct_model, c.cz_model,
                                                        c.cm_model),
                                 run.reference_label: (c.t_hat, c.ct_ref, c.cz_ref, c.cm_ref)},
                                f'{run.bag.name}: {label} vs reference, in time', change, plot,
                                run.reference_label)
        stem = Path(plot)
        run.stroke_plot = plot_stroke_errors(
            {f'{label} ({topic})': {'ct': run.comparison.ct, 'cz': run.comparison.cz,
                                    'strokes': run.comparison.strokes}},
            f'{run.bag.name}: {label}, ε_avg per stroke', change,
            stem.with_name(f'{stem.stem}_strokes{stem.suffix or ".png"}'))
    run.notes.append('during / after the change (mean stroke ε_avg): Ct '
                     f'{during_over_after(run.comparison.strokes)["ct"]:.3g}, Cz '
                     f'{during_over_after(run.comparison.strokes)["cz"]:.3g}')
    return run


def _periods(one: ForceHistory) -> str:
    n = averaged_periods(one)
    return f'{n} periods phase-averaged' if n > 1 else 'one period'


def plot_models(runs: Dict[str, ReplayComparison], path: str, title: str) -> Optional[str]:
    """One figure: the reference and each model's period, each one's ε_avg in the legend.

    ``runs`` maps a model's name to its :func:`compare_recording` (same bag
    and reference); runs without a comparison are left out.  Returns the
    path, or ``None`` when nothing could be compared.
    """
    done = {m: r for m, r in runs.items() if r.comparison is not None}
    if not done:
        return None
    first = next(iter(done.values()))
    if first.motion is not None:        # a maneuver: each model against the reference in time
        from npam_ros.analysis.maneuvers import plot_in_time
        c0 = first.comparison
        series = {first.reference_label: (c0.t_hat, c0.ct_ref, c0.cz_ref)}
        for name, r in done.items():
            c = r.comparison
            series[f'{MODEL_NAMES.get(name, name)} onboard: eps_avg Ct {c.ct.eps_avg:.3f}, '
                   f'Cz {c.cz.eps_avg:.3f}'] = (c.t_hat, c.ct_model, c.cz_model)
        return plot_in_time(series, title.replace('one period', 'in time'),
                            change_window(first.motion), path, first.reference_label)
    kin = first.kinematics
    r1 = first.reference_period
    series = {first.reference_label: (r1.t_hat, r1.ct, r1.cz)}
    for name, r in done.items():
        c = r.comparison
        label = MODEL_NAMES.get(name, name)
        series[f'{label} onboard: eps_avg Ct {c.ct.eps_avg:.3f}, Cz {c.cz.eps_avg:.3f}'] = (
            r.model_period.t_hat, r.model_period.ct, r.model_period.cz)
    t = kin.period_samples(1000)
    return plot_ct_cz(t, kin.period, series, h_hat=kin.plunge(t), path=path, title=title,
                      reference_label=first.reference_label)


def _offline_prediction(case: str, kin) -> ForceHistory:
    """The library's NPAM prediction over one period, as a stand-in reference."""
    r = predict(kin, thesis_case(case).coefficients, 2, 'constant')
    return ForceHistory(r.t, r.fx, r.fz, metadata={'case': case}, kinematics=kin)
