"""A replayed recording against its reference: ``npam demo`` and ``npam replay-test``.

The recording's ``wrench`` (:func:`npam_ros.io.bag_forces.model_from_bag`) is
compared with the reference — the source bag's ``dns/wrench``, a
``--reference`` force history or bag, else the bundled reference of the
bag's case — sample by sample when both share a clock, else one
phase-averaged period of each (:mod:`npam_ros.analysis.comparison`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import List, Optional

import numpy as np

from npam_ros.analysis.comparison import fold_one_period, reference_period
from npam_ros.analysis.plotting import plot_ct_cz
from npam_ros.analysis.statistics import compare_coefficients, CoefficientComparison
from npam_ros.io.bag import BagReader
from npam_ros.io.bag_forces import (bag_provenance, check_bag_period, kinematics_from_provenance,
                                    model_from_bag, reference_from_bag, REFERENCE_TOPIC)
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
                      plot: Optional[str] = None,
                      settle_periods: float = 0.0) -> ReplayComparison:
    """Compare the recorded wrench of ``recorded`` (a replay of ``bag``) with the reference.

    Optionally plot one period; ``settle_periods`` leaves the first periods of
    the recording out of the comparison and the plot (:func:`settled`).
    """
    run = ReplayComparison(Path(bag), Path(recorded))
    ref, run.reference_source = resolve_reference(run.bag, reference)
    prov = bag_provenance(run.bag)
    kin = ref.kinematics if ref is not None and ref.kinematics is not None else None
    kin = kin or kinematics_from_provenance(prov)
    if kin is None and prov.get('case'):
        kin = thesis_case(prov['case']).kinematics
    model = model_from_bag(run.recorded, kin)
    run.model = model
    if kin is None:
        run.notes.append('no kinematics known for the bag: comparison skipped')
        return run
    full = model
    if settle_periods:
        model = settled(model, kin.period, settle_periods)
        run.notes.append(f'first {settle_periods:g} period(s) of the recording left out '
                         '(estimator warm-up)')
    if ref is None and prov.get('case'):
        ref = _offline_prediction(prov['case'], kin)
        run.reference_source = (f'offline NPAM Option 2 (E constant) of case {prov["case"]}: '
                                'no DNS reference for this bag yet')
    series = {'estimator (recorded wrench)': fold_one_period(
        model.t_hat, model.ct, model.cz, kin)}
    if ref is not None:
        run.reference = ref
        check_bag_period(run.bag, kin)
        run.notes += check_reference(ref, kin, f'reference {run.reference_source}',
                                     model.fx_hat, model.fz_hat)
        if _overlap(full, ref):  # same clock: sample by sample, no folding
            if model is not full:
                ref = ref.select(ref.t_hat >= model.t_hat[0] - 1e-9)
            ct = np.interp(ref.t_hat, model.t_hat, model.ct)
            cz = np.interp(ref.t_hat, model.t_hat, model.cz)
            run.comparison = compare_coefficients(ref.t_hat, ct, cz, ref.t_hat,
                                                  ref.ct, ref.cz, kin=kin)
        else:  # different recordings: compare one phase-averaged period of each
            t1, ct1, cz1 = fold_one_period(model.t_hat, model.ct, model.cz, kin)
            run.comparison = compare_coefficients(t1, ct1, cz1, *_ref_one(ref, kin),
                                                  kin=kin, period=kin.period)
        r1 = reference_period(ref, kin)
        ref_label = ('offline NPAM (stand-in reference)' if 'offline' in run.reference_source
                     else 'reference')
        series[ref_label] = (r1.t_hat, r1.ct, r1.cz)
    if plot:
        t = kin.period_samples(1000)
        run.plot = plot_ct_cz(t, kin.period, series, h_hat=kin.plunge(t), path=plot,
                              title=f'{run.bag.name}: estimator vs reference',
                              reference_label=ref_label if ref is not None else None)
    return run


def _offline_prediction(case: str, kin) -> ForceHistory:
    """The library's NPAM prediction over one period, as a stand-in reference."""
    r = predict(kin, thesis_case(case).coefficients, 2, 'constant')
    return ForceHistory(r.t, r.fx, r.fz, metadata={'case': case}, kinematics=kin)


def _ref_one(ref: ForceHistory, kin):
    r1 = reference_period(ref, kin)
    return r1.t_hat, r1.ct, r1.cz


def _overlap(model: ForceHistory, ref: ForceHistory) -> bool:
    """Whether the reference times lie within the recording (same clock)."""
    return ref.t_hat[0] >= model.t_hat[0] - 1e-9 and ref.t_hat[-1] <= model.t_hat[-1] + 1e-9
