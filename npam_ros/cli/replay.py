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
from typing import Tuple

from npam_ros.analysis.replay import compare_recording, ReplayComparison
from npam_ros.cli.common import CliError, stats_rows, stroke_rows, table
from npam_ros.core.resources import bundled_bag
from npam_ros.ros.pipeline import PipelineRun, run_pipeline


def _pipeline(args, bag: Path) -> Tuple[PipelineRun, ReplayComparison]:
    out = Path(args.out)
    extra = [a for p in (args.param or []) for a in ('-p', p)]
    settle = getattr(args, 'settle_periods', 0.0) or 0.0
    if not (math.isfinite(settle) and settle >= 0.0):   # before anything starts
        raise CliError(f'--settle-periods = {settle:g} is invalid: allowed >= 0 (periods)')
    run = run_pipeline(bag, out, args.params_file, args.rate, args.domain_id, extra)
    try:
        cmp = compare_recording(run.bag, run.recorded, getattr(args, 'reference', None),
                                str(out / 'ct_cz.png'), settle)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    return run, cmp


def _pipeline_report(run: PipelineRun, cmp: ReplayComparison, args) -> dict:
    notes = run.notes + cmp.notes
    d = {'bag': str(run.bag), 'recorded': str(run.recorded), 'state_samples':
         run.state_count, 'wrench_messages': run.wrench_count,
         'dropped': run.state_count - run.wrench_count,
         'reference': cmp.reference_source, 'plot': cmp.plot, 'notes': notes,
         'logs': {k: str(v) for k, v in run.logs.items()}}
    if cmp.comparison is not None:
        d['comparison'] = cmp.comparison.as_dict()
    if args.json:
        print(json.dumps(d, indent=2))
        return d
    rows = [('bag replayed', str(run.bag)),
            ('state samples / wrenches', f'{run.state_count} / {run.wrench_count} '
                                         f'({d["dropped"]} dropped)'),
            ('recording', str(run.recorded)), ('reference', cmp.reference_source)]
    if cmp.comparison is not None:
        rows += stats_rows(cmp.comparison)
        if getattr(args, 'strokes', False):
            rows += stroke_rows(cmp.comparison)
    rows += [('note', n) for n in notes]
    if cmp.plot:
        rows.append(('plot written to', cmp.plot))
    rows.append(('logs in', str(Path(args.out))))
    print(table(rows))
    return d


def cmd_demo(args) -> int:
    """``npam demo``: the whole pipeline on a bundled bag, no arguments needed."""
    try:
        bag = Path(args.bag) if args.bag else bundled_bag()
    except FileNotFoundError as exc:
        raise CliError(str(exc)) from None
    run, cmp = _pipeline(args, bag)
    _pipeline_report(run, cmp, args)
    return 0


def cmd_replay_test(args) -> int:
    """``npam replay-test BAG``: exit 1 on drops or past the error thresholds."""
    run, cmp = _pipeline(args, Path(args.bag))
    _pipeline_report(run, cmp, args)
    failed = []
    if run.wrench_count != run.state_count:
        failed.append(f'{run.state_count - run.wrench_count} state samples without a wrench')
    comp = cmp.comparison
    if (args.max_eps_ct is not None or args.max_eps_cz is not None) and comp is None:
        failed.append('thresholds given but no reference to compare with')
    if comp is not None and args.max_eps_ct is not None and comp.ct.eps_avg > args.max_eps_ct:
        failed.append(f'Ct eps_avg {comp.ct.eps_avg:.4f} > {args.max_eps_ct}')
    if comp is not None and args.max_eps_cz is not None and comp.cz.eps_avg > args.max_eps_cz:
        failed.append(f'Cz eps_avg {comp.cz.eps_avg:.4f} > {args.max_eps_cz}')
    if failed:
        print('npam: FAIL: ' + '; '.join(failed), file=sys.stderr)
        return 1
    print('npam: PASS', file=sys.stderr if args.json else sys.stdout)  # stdout: JSON only
    return 0
