"""``npam demo`` and ``npam replay-test``: a bag through the real nodes, compared and plotted.

:func:`npam_ros.ros.pipeline.run_pipeline` runs replay → estimator →
recorder as processes on loopback DDS; :func:`npam_ros.analysis.replay.
compare_recording` compares the recording with the reference.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
import sys
from typing import Dict, Optional, Tuple

from npam_ros.analysis.comparison import during_over_after
from npam_ros.analysis.replay import compare_recording, plot_models, ReplayComparison
from npam_ros.cli.common import CliError, stats_rows, stroke_rows, table, threshold_failures
from npam_ros.core.resources import bundled_bag
from npam_ros.ros.pipeline import PipelineRun, run_pipeline


OTHER_MODELS = ('extended', 'vortex')
"""Models ``npam demo`` replays beside the configured one (default NPAM) for its figure."""


def _pipeline(args, bag: Path, other_models=()) -> Tuple[PipelineRun, Dict[str, ReplayComparison]]:
    """Run the pipeline; the comparison of each estimator's recording, configured one first."""
    out = Path(args.out)
    extra = [a for p in (args.param or []) for a in ('-p', p)]
    settle = getattr(args, 'settle_periods', 0.0) or 0.0
    if not (math.isfinite(settle) and settle >= 0.0):   # before anything starts
        raise CliError(f'--settle-periods = {settle:g} is invalid: allowed >= 0 (periods)')
    run = run_pipeline(bag, out, args.params_file, args.rate, args.domain_id, extra,
                       other_models=other_models)
    cmps: Dict[str, ReplayComparison] = {}
    try:
        for i, e in enumerate(run.estimators):
            cmps[e.model] = compare_recording(
                run.bag, run.recorded, getattr(args, 'reference', None),
                str(out / 'ct_cz.png') if i == 0 else None, settle, topic=e.wrench_topic,
                label=f'estimator, model {e.model}')
    except ValueError as exc:
        raise CliError(str(exc)) from None
    return run, cmps


def _model_text(cfg) -> str:
    """The configured estimator's model in words (``npam``: option, E model, constants)."""
    if cfg.model == 'npam':
        return (f'npam (NPAM Option {cfg.option}, E {cfg.e_model}, constants '
                f'{cfg.coefficient_source}' + (f' {cfg.case}' if cfg.coefficient_source == 'case'
                                               else '') + ')')
    if cfg.model == 'vortex' and getattr(cfg, 'vortex_path', 'table') == 'march':
        return 'vortex (extended model + the vortex model time-marched on the measured states)'
    return {'extended': 'extended (NPAM momentum core + added mass, rotation, Wagner lag)',
            'vortex': 'vortex (extended model + the vortex model\'s periodic correction)'
            }.get(cfg.model, cfg.model)


def _pipeline_report(run: PipelineRun, cmps: Dict[str, ReplayComparison], args,
                     figure: Optional[str] = None) -> dict:
    first = run.estimators[0]
    cmp = cmps[first.model]
    notes = run.notes + cmp.notes
    d = {'bag': str(run.bag), 'recorded': str(run.recorded), 'model': first.model,
         'state_samples': run.state_count, 'wrench_messages': run.wrench_count,
         'dropped': run.state_count - run.wrench_count,
         'bag_messages': run.bag_counts, 'recorded_messages': run.recorded_counts,
         'reference': cmp.reference_source, 'plot': cmp.plot, 'notes': notes,
         'stroke_plot': cmp.stroke_plot,
         'last_update': first.last_update,
         'logs': {k: str(v) for k, v in run.logs.items()}}
    if cmp.comparison is not None:
        d['comparison'] = cmp.comparison.as_dict()
        if cmp.motion is not None:      # a maneuver: how the error moves through the change
            d['comparison']['during_over_after'] = during_over_after(cmp.comparison.strokes)
    others = run.estimators[1:]
    if others:
        d['other_models'] = {e.model: {
            'topic': e.wrench_topic, 'wrench_messages': e.wrench_count,
            'last_update': e.last_update,
            'comparison': (cmps[e.model].comparison.as_dict()
                           if cmps[e.model].comparison is not None else None)}
            for e in others}
        d['models_plot'] = figure
    if args.json:
        print(json.dumps(d, indent=2))
        return d
    rows = [('bag replayed', str(run.bag)),
            ('model', _model_text(run.config))]
    upd = first.last_update
    if upd.get('kinematics_source') == 'identified':
        rows.append(('identified motion', f"k {float(upd['k']):.4g}, h0/c "
                                          f"{float(upd['h0_over_c']):.4g} (last update)"))
    rows += [('state samples / wrenches', f'{run.state_count} / {run.wrench_count} '
                                          f'({d["dropped"]} dropped)'),
             ('recording', f'{run.recorded} (' + ', '.join(
                 f'{t} {run.recorded_counts.get(t, 0)}/{n}' for t, n in run.bag_counts.items())
              + ' of the bag)'),
             ('reference', cmp.reference_source)]
    if cmp.comparison is not None:
        rows += stats_rows(cmp.comparison)
        if getattr(args, 'strokes', False):
            rows += stroke_rows(cmp.comparison)
    for e in others:
        c = cmps[e.model].comparison
        score = '' if c is None else (
            f'; eps_avg Ct {c.ct.eps_avg:.4f}, Cz {c.cz.eps_avg:.4f}, Cm '
            + (c.cm_note if c.cm is None else f'{c.cm.eps_avg:.4f}'))
        rows.append((f'model {e.model}',
                     f'{e.wrench_count} wrenches on {e.wrench_topic}{score}'))
    rows += [('note', n) for n in notes]
    if cmp.plot:
        rows.append(('plot written to', cmp.plot))
    if cmp.stroke_plot:
        rows.append(('strokes plotted in', cmp.stroke_plot))
    if figure:
        rows.append(('models compared in', figure))
    rows.append(('logs in', str(Path(args.out))))
    print(table(rows))
    return d


def cmd_demo(args) -> int:
    """``npam demo``: the whole pipeline on a bundled bag, no arguments needed.

    Besides the configured estimator (default NPAM) the bag also goes through
    the extended and vortex models (unless ``--one-model``); one figure draws
    the three against the reference with each one's ε_avg.
    """
    try:
        bag = Path(args.bag) if args.bag else bundled_bag()
    except FileNotFoundError as exc:
        raise CliError(str(exc)) from None
    run, cmps = _pipeline(args, bag, () if args.one_model else OTHER_MODELS)
    figure = None
    if len(cmps) > 1:
        figure = plot_models(cmps, str(Path(args.out) / 'models.png'),
                             f'{bag.name}: the estimator with each model, one period')
    _pipeline_report(run, cmps, args, figure)
    return 0


def cmd_replay_test(args) -> int:
    """``npam replay-test BAG``: exit 1 on drops or past the error thresholds."""
    run, cmps = _pipeline(args, Path(args.bag))
    cmp = cmps[run.estimators[0].model]
    _pipeline_report(run, cmps, args)
    failed = []
    if run.wrench_count != run.state_count:
        failed.append(f'{run.state_count - run.wrench_count} state samples without a wrench')
    if run.incomplete:
        failed.append('recording incomplete: ' + ', '.join(run.incomplete))
    comp = cmp.comparison
    limits = (args.max_eps_ct, args.max_eps_cz, getattr(args, 'max_eps_cm', None))
    if any(v is not None for v in limits) and comp is None:
        failed.append('thresholds given but no reference to compare with')
    if comp is not None:
        failed += threshold_failures(args, comp)
    if failed:
        print('npam: FAIL: ' + '; '.join(failed), file=sys.stderr)
        return 1
    print('npam: PASS', file=sys.stderr if args.json else sys.stdout)  # stdout: JSON only
    return 0
