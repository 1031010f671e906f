"""``npam study …``: the research jobs behind the shipped constants, reports and reference data.

* ``npam study extended --out MD --img DIR [--write-constants JSON]`` — fit
  and select the extended model (:mod:`npam_ros.analysis.extended_fit`);
* ``npam study vortex --out MD --img DIR [--write-constants JSON]`` — choose
  the vortex model's LESP criterion and score it
  (:mod:`npam_ros.analysis.vortex_fit`);
* ``npam study moment --out MD --img DIR [--write-constants JSON]
  [--write-npam-cop CSV] [--write-vortex-moment JSON] [--write-vortex-power
  JSON]`` — the pitching
  moment, power and efficiency of
  every model against the DNS (:mod:`npam_ros.analysis.moment_fit`);
* ``npam study cfd --cases … [--jobs N] [--scheduler ADDRESS]`` — run and
  post-process named OpenFOAM reference cases into the database: a front end
  of the sweep engine (:mod:`npam_ros.cfd.engine`) that ``npam sweep`` runs;
* ``npam study cfd-status [--update-doc MD]`` — the status table of the runs
  (:mod:`npam_ros.cfd.report`).

Reports, figures and constants files go where the command line says;
``npam study cfd`` writes its results into the reference data
(``npam_ros/data/reference``, :func:`npam_ros.cfd.queue.output_stem`) and the
vortex studies cache their runs in ``--cache`` (``out/vortex_runs.npz``).
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import json
import os
from pathlib import Path
from typing import List

import numpy as np

from npam_ros.analysis import extended_fit as xf
from npam_ros.analysis import maneuvers as man
from npam_ros.analysis import moment_fit as mf
from npam_ros.analysis import vortex_fit as vf
from npam_ros.cfd import engine as ce
from npam_ros.cfd import queue as cq
from npam_ros.cfd.case import CASES, MANEUVERS
from npam_ros.cfd import report as cr
from npam_ros.cli import sweep as sweep_cmd
from npam_ros.cli.common import CliError
from npam_ros.core.resources import CALIBRATION_DIR, OFFGRID_DIR, REFERENCE_DIR, SETTINGS_DIR
from npam_ros.core.section import SECTION_THICKNESS
from npam_ros.io.force_history import viscous_file
from npam_ros.models.constants import load_vortex
from npam_ros.models.vortex import VortexParams


def _extended(a) -> int:
    cases = xf.load_reference_cases(a.reference_dir)
    if not cases:
        print(f'no reference cases in {a.reference_dir}')
        return 1
    if a.no_report:
        comp, best = None, xf.RECOMMENDED
        if a.write_constants is not None and len(cases) >= 2:
            comp = xf.compare(cases, [xf.spec_by_label(c) for c in xf.CANDIDATES])
            best = xf.select(comp)
    else:
        if not (a.out and a.img):
            raise ValueError('--out and --img are invalid when missing: allowed a report path '
                             'and a figure directory (or --no-report)')
        offgrid = (xf.load_reference_cases(a.offgrid_dir, names=())
                   if os.path.isdir(a.offgrid_dir) else [])
        comp = xf.write_report(cases, a.out, a.img, offgrid=offgrid)
        best = xf.select(comp)
    if a.write_constants is not None:
        path = xf.write_constants(cases, a.write_constants, xf.spec_by_label(best))
        print(f'wrote {path}: {best!r} fitted on {len(cases)} cases')
    if comp is None:
        return 0
    if a.json:
        Path(a.json).write_text(json.dumps(
            {label: dict(zip(('ct_eps_avg', 'cz_eps_avg', 'cases'), comp.mean(label)))
             for label in comp.scores}, indent=1))
    for label in comp.scores:
        ct, cz, n = comp.mean(label)
        print(f'{label:45s} Ct eps_avg {ct:.3f}  Cz eps_avg {cz:.3f}  ({n} cases)')
    return 0


def _vortex(a) -> int:
    cases = xf.load_reference_cases(a.reference_dir)
    off = (xf.load_reference_cases(a.offgrid_dir, names=()) if os.path.isdir(a.offgrid_dir)
           else [])
    os.makedirs(os.path.dirname(a.cache) or '.', exist_ok=True)
    params, note = VortexParams(thickness=a.thickness, lesp_local=a.lesp_local), ''
    if os.path.exists(a.calibration):
        factor, drag = vf.measured_friction(a.calibration, params.reynolds)
        params = replace(params, friction=factor)
        note = (f'measured: the airfoil at rest at zero incidence has mean F̂x = {drag:.4f}, '
                f'{factor:.3f} × Blasius, {os.path.basename(a.calibration)}')
        if os.path.exists(viscous_file(a.calibration)):
            _, shear = vf.measured_friction(viscous_file(a.calibration), params.reynolds)
            note += (f'; of it {shear:.4f} is wall shear and {drag - shear:.4f} pressure '
                     '(form) drag, so the factor stands for both')
    if a.realised_suction and os.path.exists(a.suction_study):
        su, _ = vf.measured_suction(a.suction_study, params)
        params = replace(params, suction=su)
        note += (f'; leading-edge suction realised {su:.3f} (measured at rest, '
                 f'{os.path.basename(a.suction_study)})')
    studies = vf.measured_studies(params, a.suction_study, a.calibration)
    head = vf.write_report(cases, off, a.out, a.img, params, vf.lesp_grid(params),
                           jobs=a.jobs, cache=a.cache, constants_path=a.write_constants,
                           friction_note=note, sensitivity=not a.no_sensitivity,
                           studies=studies, viscous_dir=Path(a.reference_dir) / 'viscous')
    print(json.dumps(head, indent=1))
    return 0


def _moment(a) -> int:
    cases = xf.load_reference_cases(a.reference_dir)
    if not cases:
        print(f'no reference cases in {a.reference_dir}')
        return 1
    off = (xf.load_reference_cases(a.offgrid_dir, names=()) if os.path.isdir(a.offgrid_dir)
           else [])
    if a.cache:
        os.makedirs(os.path.dirname(a.cache) or '.', exist_ok=True)
    vortex = None if a.no_vortex else load_vortex(a.vortex_file or None)
    calib = [str(Path(a.calibration_dir) / f'steady-a{deg}.csv') for deg in (5, 20, 40)]
    head = mf.write_report(cases, off, a.out, a.img, vortex=vortex, calibration=calib,
                           jobs=a.jobs, cache=a.cache or None,
                           constants_path=a.write_constants, npam_cop_path=a.write_npam_cop,
                           vortex_moment_path=a.write_vortex_moment,
                           vortex_power_path=a.write_vortex_power,
                           sensitivity=not a.no_sensitivity, reference_dir=a.reference_dir,
                           progress=not a.no_progress)
    print(json.dumps(head, indent=1, default=str))
    return 0


def _cfd(a) -> int:
    np.seterr(all='ignore')
    names = {'all': sorted(CASES), 'maneuvers': list(MANEUVERS)}.get(' '.join(a.cases),
                                                                     a.cases)
    cfgs = [cq.CaseConfig(c, a.level, a.periods, a.pivot, a.steps_per_period) for c in names]
    if a.status:
        for cfg in cfgs:
            print(cq.status_line(cfg))
        return 0
    tasks = ce.tasks_for((cfg, cq.output_stem(cfg)) for cfg in cfgs)
    with ce.open_client(a.jobs, a.scheduler, processes=False) as client:
        if a.scheduler:
            print(f'[sweep] scheduler {a.scheduler}; dashboard {ce.dashboard_address(client)}',
                  flush=True)
        status = ce.run_cases(tasks, client, a.samples, a.postprocess_only, a.force,
                              not a.no_progress, to_log=bool(a.scheduler))
    print(f'[sweep] {ce.summary(status)}', flush=True)
    return ce.exit_code(status)


def _maneuvers(a) -> int:
    periodic = None if a.no_periodic else man.periodic_paths(progress=not a.no_progress)
    sweeps = {}
    for name, text, option in (('march_window', a.march_windows, '--march-windows'),
                               ('march_periods', a.march_periods, '--march-periods')):
        if text:
            sweeps[name] = man.march_scores(_sweep_values(text, name, option),
                                            a.reference_dir, progress=not a.no_progress,
                                            name=name)
    sparse = (man.sparse_scores(_integers(a.samples_per_period, '--samples-per-period',
                                          *SAMPLES_PER_PERIOD, 'samples'),
                                progress=not a.no_progress)
              if a.samples_per_period else None)
    held = () if a.no_held else man.held_runs(a.reference_dir, [REFERENCE_DIR, SETTINGS_DIR],
                                              progress=not a.no_progress)
    results = man.write_report(a.reference_dir, a.out, a.img, periodic=periodic,
                               sweeps=sweeps, held=held, mesh_dir=a.mesh_dir or None,
                               sparse=sparse)
    for name, res in results.items():
        for label, r in res.items():
            print(f'{name:12s} {label:36s} Ct {r["ct"].eps_avg:.3f}  Cz {r["cz"].eps_avg:.3f}  '
                  f'during/after {r["during_over_after"]["ct"]:.2f} '
                  f'{r["during_over_after"]["cz"]:.2f}')
    print(f'report written to {a.out} (figures in {a.img})')
    return 0


SAMPLES_PER_PERIOD = (8, 100000)
"""Range of ``--samples-per-period`` (state samples a period)."""


def _sweep_values(text: str, name: str, option: str) -> List[int]:
    """``option``'s values of estimator parameter ``name``: :func:`_integers` in its range."""
    from npam_ros.estimator.parameters import SPECS
    return _integers(text, option, SPECS[name].low, SPECS[name].high,
                     'steps' if name == 'march_window' else 'periods')


def _integers(text: str, option: str, low: float, high: float, unit: str) -> List[int]:
    """Comma-separated integers in ``[low, high]``; CliError naming the range and ``unit``."""
    try:
        vals = [int(v) for v in text.split(',')]
    except ValueError:
        vals = []
    if not vals or any(not low <= v <= high for v in vals):
        raise CliError(f'{option} = {text!r} is invalid: allowed comma-separated '
                       f'integers {low:g} to {high:g} ({unit})')
    return vals


def _cfd_status(a) -> int:
    text = cr.status_markdown()
    if a.update_doc:
        cr.update_doc(a.update_doc, text)
    else:
        print(text)
    return 0


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f'{value} is invalid: allowed >= 1')
    return value


def add_parser(sub) -> None:
    """Add ``study`` and its sub-commands, ``sweep`` and ``calibrate`` to the sub-parsers ``sub``.

    ``npam sweep`` and ``npam calibrate`` (:mod:`npam_ros.cli.sweep`) are the
    research jobs of a wing of one's own and sit beside ``npam study``.
    """
    sweep_cmd.add_parser(sub)
    study = sub.add_parser('study', help='research jobs: model fits and studies, CFD runs',
                           description=__doc__.split('\n')[0])
    jobs = study.add_subparsers(dest='study', required=True)

    p = jobs.add_parser('extended', help='fit and select the extended model, write its report')
    p.add_argument('--reference-dir', default=str(REFERENCE_DIR))
    p.add_argument('--offgrid-dir', default=str(OFFGRID_DIR),
                   help='off-grid validation cases (every *.csv; none: skipped)')
    p.add_argument('--out', help='Markdown report to write (e.g. docs/extended_results.md)')
    p.add_argument('--img', help='directory of the figures (e.g. docs/img/extended)')
    p.add_argument('--json', default=None, help='also write the mean table as JSON')
    p.add_argument('--write-constants', metavar='JSON',
                   help="fit the selected model on every case and write the estimator's "
                        'extended-model file here (the shipped one: '
                        'npam_ros/data/extended_constants.json)')
    p.add_argument('--no-report', action='store_true', help='skip the tables and figures')
    p.set_defaults(func=_extended)

    p = jobs.add_parser('vortex', help="choose the vortex model's constant, write its report")
    p.add_argument('--reference-dir', default=str(REFERENCE_DIR))
    p.add_argument('--offgrid-dir', default=str(OFFGRID_DIR))
    p.add_argument('--out', required=True,
                   help='Markdown report to write (e.g. docs/vortex_results.md)')
    p.add_argument('--img', required=True, help='directory of the figures (docs/img/vortex)')
    p.add_argument('--cache', default='out/vortex_runs.npz',
                   help='simulations are stored (and resumed) here')
    p.add_argument('--jobs', type=int, default=2)
    p.add_argument('--calibration', default=str(CALIBRATION_DIR / 'steady-a0.csv'),
                   help='run at rest at zero incidence that sets the friction factor')
    p.add_argument('--suction-study', default=str(CALIBRATION_DIR / 'steady-a5.csv'),
                   help='run at rest at a small incidence that measures the realised suction '
                        '(scored LOCO beside the potential-flow suction)')
    p.add_argument('--thickness', type=float, default=SECTION_THICKNESS,
                   help='t/c of the section whose slopes carry the chordwise pressure force '
                        '(0 = flat plate; default: the NACA 0012 of the database)')
    p.add_argument('--freestream-lesp', dest='lesp_local', action='store_false',
                   help="shed when |A0| > LESP_c instead of LESP_c times the leading edge's "
                        'air speed (the local-speed criterion, shipped)')
    p.add_argument('--potential-suction', dest='realised_suction', action='store_false',
                   help='ship the whole potential-flow suction instead of the fraction the '
                        'section realises at rest (--suction-study)')
    p.add_argument('--no-sensitivity', action='store_true',
                   help='skip the numerical-sensitivity runs (~5 min)')
    p.add_argument('--write-constants', metavar='JSON',
                   help='store the chosen parameters here (the shipped file: '
                        'npam_ros/data/vortex_constants.json)')
    p.set_defaults(func=_vortex)

    p = jobs.add_parser('moment', help='pitching moment, power and efficiency of every model '
                        'against the DNS; write the report',
                        description=mf.__doc__.split('\n')[0])
    p.add_argument('--reference-dir', default=str(REFERENCE_DIR))
    p.add_argument('--offgrid-dir', default=str(OFFGRID_DIR))
    p.add_argument('--calibration-dir', default=str(CALIBRATION_DIR),
                   help='runs at rest (steady-a5/a20/a40) that measure the static centre of '
                        'pressure')
    p.add_argument('--out', required=True,
                   help='Markdown report to write (e.g. docs/moment_results.md)')
    p.add_argument('--img', required=True, help='directory of the figures (docs/img/moment)')
    p.add_argument('--cache', default='out/vortex_runs.npz',
                   help="vortex-model runs are stored (and resumed) here, the vortex study's "
                        "cache ('' = none)")
    p.add_argument('--jobs', type=_positive_int, default=1)
    p.add_argument('--vortex-file', default='',
                   help="vortex-model parameters ('' = the shipped vortex_constants.json)")
    p.add_argument('--no-vortex', action='store_true', help='skip the vortex-model rows')
    p.add_argument('--no-sensitivity', action='store_true',
                   help='skip the vortex model at twice the time steps (the spread)')
    p.add_argument('--no-progress', action='store_true')
    p.add_argument('--write-constants', metavar='JSON',
                   help="write the selected extended moment (fitted on every case) into this "
                        'extended-model file (the shipped one: '
                        'npam_ros/data/extended_constants.json; run after npam study extended)')
    p.add_argument('--write-npam-cop', metavar='CSV',
                   help="write NPAM's per-case centre of pressure table here (the shipped one: "
                        'npam_ros/data/npam_cop_constants.csv)')
    p.add_argument('--write-vortex-moment', metavar='JSON',
                   help='write the selected moment law on the vortex force into this vortex '
                        'file (the shipped one: npam_ros/data/vortex_constants.json; run after '
                        'npam study vortex)')
    p.add_argument('--write-vortex-power', metavar='JSON',
                   help='write a vortex file of the model best in power (the pitch added '
                        'mass at its fitted gain and its moment law; the shipped one: '
                        'npam_ros/data/vortex_power.json)')
    p.set_defaults(func=_moment)

    p = jobs.add_parser('cfd', help='run and post-process OpenFOAM reference cases',
                        description=cq.__doc__.split('\n')[0],
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--cases', nargs='+', default=['1003'],
                   help='case names from table 3.1 (or off-grid / calibration / maneuver '
                        'names), "all" (the 18 of table 3.1) or "maneuvers"')
    p.add_argument('--periods', type=int, default=6)
    p.add_argument('--level', default=cq.BASE_LEVEL)
    p.add_argument('--pivot', type=float, default=cq.BASE_PIVOT, help='pitch axis x/c')
    p.add_argument('--steps-per-period', type=int, default=None)
    p.add_argument('--samples', type=int, default=cq.SAMPLES_PER_PERIOD,
                   help='CSV samples per period (a minimum: every n-th time step is kept)')
    p.add_argument('--status', action='store_true', help='print status and exit')
    p.add_argument('--postprocess-only', action='store_true',
                   help='rewrite CSV/JSON of finished runs without running')
    p.add_argument('--no-progress', action='store_true')
    p.add_argument('--jobs', type=_positive_int, default=1,
                   help='cases run at once, one pimpleFoam (one core) each: the workers of '
                        'the local Dask cluster, threads of this process (default 1)')
    p.add_argument('--scheduler', metavar='ADDRESS', default=None,
                   help='run on an existing Dask scheduler (e.g. tcp://head:8786) instead')
    p.add_argument('--force', action='store_true',
                   help='also run (post-process) cases whose result is current')
    p.set_defaults(func=_cfd)

    p = jobs.add_parser('maneuvers', help='onboard models against the OpenFOAM maneuvers, '
                        'sample by sample in time')
    p.add_argument('--reference-dir', default=str(REFERENCE_DIR / 'maneuvers'),
                   help='maneuver force histories (every *.csv)')
    p.add_argument('--out', required=True,
                   help='Markdown report to write (e.g. docs/maneuver_results.md)')
    p.add_argument('--img', required=True, help='figure directory (e.g. docs/img/maneuvers)')
    p.add_argument('--no-periodic', action='store_true',
                   help='skip the section on the periodic runs (the vortex paths onboard on '
                        'the 18 + off-grid cases, which says the default)')
    p.add_argument('--no-held', action='store_true',
                   help='skip the section on the periodic runs at the settings a change '
                        'passes through (the database and reference/settings)')
    p.add_argument('--samples-per-period', default='', metavar='N,...',
                   help='also score the marched path on the periodic runs fed N state '
                        'samples a period (a fast wing: 33 is 30 Hz at 1 kHz) in a section '
                        'of its own')
    p.add_argument('--mesh-dir', default=str(REFERENCE_DIR / 'studies' / 'L1'),
                   help='the maneuvers run again on a finer mesh (directory named as the '
                        'level; each *.csv found there gets the mesh section; "": none)')
    p.add_argument('--march-windows', default='', metavar='W,...',
                   help='also score the marched vortex path with each march_window (steps; '
                        'periodic runs and maneuvers) in a section of its own')
    p.add_argument('--march-periods', default='', metavar='P,...',
                   help='also score the marched vortex path with each march_periods (the '
                        'same-phase average; periodic runs and maneuvers) in a section of '
                        'its own')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    p.set_defaults(func=_maneuvers)

    p = jobs.add_parser('cfd-status', help='status table of the CFD reference runs')
    p.add_argument('--update-doc', default=None,
                   help='Markdown file whose cfd-status section to rewrite (e.g. docs/cfd.md)')
    p.set_defaults(func=_cfd_status)
