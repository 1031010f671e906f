"""``npam sweep`` and ``npam calibrate``: a CFD sweep of one's own wing on Dask, and its models.

* ``npam sweep SWEEP.yaml [--workers N | --scheduler ADDRESS | --slurm JOBS]``
  runs the sweep file's cases (:mod:`npam_ros.cfd.sweep`) as tasks of the
  engine (:mod:`npam_ros.cfd.engine`): by default a local Dask cluster of
  one worker per core; ``--status`` lists them.
* ``npam calibrate SWEEP_DIR [--out DIR]`` fits the models' free constants
  to the sweep's results (:mod:`npam_ros.analysis.calibration`), its vortex
  runs on the same engine, and writes the constants files the estimator
  loads (``vortex_file``, ``extended_file``) and a report.
"""

from __future__ import annotations

import argparse
import json
import os

from npam_ros.analysis import calibration as cal
from npam_ros.cfd import engine as ce
from npam_ros.cfd import queue as cq
from npam_ros.cfd.sweep import load_sweep


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is invalid: allowed an integer >= 1')
    if value < 1:
        raise argparse.ArgumentTypeError(f'{value} is invalid: allowed >= 1')
    return value


def _client_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group('where the tasks run (default: a local Dask cluster)')
    x = g.add_mutually_exclusive_group()
    x.add_argument('--workers', type=_positive_int, default=None,
                   help=f'workers of the local cluster, one core each (default: this '
                        f"machine's cores, {ce.default_workers()})")
    x.add_argument('--scheduler', metavar='ADDRESS', default=None,
                   help='an existing Dask scheduler, e.g. tcp://head:8786')
    x.add_argument('--slurm', metavar='JOBS', type=_positive_int, default=None,
                   help='start a dask-jobqueue SLURMCluster of JOBS jobs (its queue, cores, '
                        'memory, walltime from the Dask configuration: docs/cfd.md)')
    g.add_argument('--threads', action='store_true',
                   help='local workers as threads of this process instead of processes')
    g.add_argument('--dashboard', default=':8787', metavar='ADDRESS',
                   help="the local cluster's dashboard address (default :8787)")


def _client(a):
    return ce.open_client(a.workers, a.scheduler, not a.threads, a.slurm, a.dashboard)


def cmd_sweep(a) -> int:
    """``npam sweep``: run (or list) a sweep file's cases on Dask."""
    sweep = load_sweep(a.sweep)
    output = os.path.abspath(a.output) if a.output else sweep.output
    pairs = sweep.stems(output)
    if a.status:
        for case, stem in pairs:
            print(f'{case.kind:10s} {cq.status_line(case.cfg, stem)}')
        return 0
    print(f'[sweep] {sweep.name}: {len(pairs)} cases -> {output}', flush=True)
    # the runs at rest first (short, and what the calibration needs first), then the mesh
    # study (long: it starts early so that it overlaps the others), then the rest in order
    order = {'rest': 0, 'mesh-study': 1}
    pairs = sorted(pairs, key=lambda p: order.get(p[0].kind, 2))
    tasks = ce.tasks_for((case.cfg, stem) for case, stem in pairs)
    if not (a.force or a.postprocess_only) and all(cq.result_is_current(t.cfg, t.stem)
                                                   for t in tasks):
        print(f'[sweep] {sweep.name}: every result is current ({len(tasks)} skipped)')
        return 0
    with _client(a) as client:
        link = ce.dashboard_address(client)
        n = len(client.scheduler_info().get('workers', {}))
        print(f'[sweep] Dask scheduler {client.scheduler.address}, {n} workers'
              + (f'; dashboard {link}' if link else ''), flush=True)
        status = ce.run_cases(tasks, client, sweep.samples, a.postprocess_only, a.force,
                              not a.no_progress, a.retries, to_log=not a.threads)
    print(f'[sweep] {sweep.name}: {ce.summary(status)}', flush=True)
    return ce.exit_code(status)


def cmd_calibrate(a) -> int:
    """``npam calibrate``: constants files and a report from a sweep's results."""
    data = cal.load_sweep_dir(a.sweep_dir)
    out = a.out or os.path.join(a.sweep_dir, 'calibrated')
    os.makedirs(out, exist_ok=True)
    cache = a.cache or os.path.join(out, 'vortex_runs.npz')
    with _client(a) as client:
        link = ce.dashboard_address(client)
        print(f'[calibrate] {len(data.cases)} cases, {len(data.rest)} runs at rest; Dask '
              f'{client.scheduler.address}' + (f', dashboard {link}' if link else ''),
              flush=True)
        result = cal.calibrate(data, ce.mapper(client), cache, not a.no_progress)
    vpath, epath = cal.write_constants(result, out)
    head = cal.write_report(result, os.path.join(out, 'calibration.md'),
                            os.path.join(out, 'img'))
    print(f'wrote {vpath} (-p vortex_file:={vpath}), {epath} (-p extended_file:={epath}), '
          f'{os.path.join(out, "calibration.md")}')
    print(json.dumps(head, indent=1))
    return 0


def add_parser(sub) -> None:
    """Add ``sweep`` and ``calibrate`` to the ``npam`` sub-parsers ``sub``."""
    p = sub.add_parser('sweep', help='run a sweep file of OpenFOAM cases on Dask (docs/cfd.md)',
                       description=__doc__.split('\n')[0])
    p.add_argument('sweep', help='sweep file (YAML, docs/cfd.md "Sweeps"; the NACA 0012 '
                                 'database: sweeps/naca0012_re1000.yaml)')
    p.add_argument('--output', default=None, help="results here instead of the file's output")
    p.add_argument('--status', action='store_true', help='list the cases and their state')
    p.add_argument('--postprocess-only', action='store_true',
                   help='rewrite the results of finished runs without running')
    p.add_argument('--force', action='store_true',
                   help='also submit cases whose result is current (post-processed again)')
    p.add_argument('--retries', type=int, default=1,
                   help='times a case whose pimpleFoam fails is run again (default 1)')
    p.add_argument('--no-progress', action='store_true')
    _client_args(p)
    p.set_defaults(func=cmd_sweep)
    p = sub.add_parser('calibrate', help="fit the models' constants to a sweep's results",
                       description=cal.__doc__.split('\n')[0])
    p.add_argument('sweep_dir', help="a sweep's output directory (or npam_ros/data/reference)")
    p.add_argument('--out', default=None,
                   help='constants files and report here (default SWEEP_DIR/calibrated)')
    p.add_argument('--cache', default=None,
                   help='vortex runs stored and resumed here (default OUT/vortex_runs.npz)')
    p.add_argument('--no-progress', action='store_true')
    _client_args(p)
    p.set_defaults(func=cmd_calibrate)
