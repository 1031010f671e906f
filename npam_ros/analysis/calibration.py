"""Calibrating the models' free constants to a CFD sweep of one's own wing.

The sweep's directory (``npam sweep``, docs/cfd.md) holds flapping runs
``<case>.csv`` and runs at rest ``calibration/steady-a<deg>.csv``, each with
its provenance JSON (section t/c, Reynolds number, pivot).  From them:

* **vortex model** (:mod:`npam_ros.models.vortex`): the friction factor from
  the drag of the run at rest at 0° over Blasius's ``1.328/√Re``
  (:func:`npam_ros.analysis.vortex_fit.measured_friction`), the realised
  leading-edge suction from the drag at rest at a small incidence
  (:func:`~npam_ros.analysis.vortex_fit.measured_suction`), the section's
  t/c for the pressure force on its slopes, and the shedding criterion
  LESP_c chosen from the local-speed grid by the lowest
  ``ε_avg(Ct)/0.30 + ε_avg(Cz)/0.70`` — in-sample and leave one case out
  (:func:`~npam_ros.analysis.vortex_fit.leave_one_out`), exactly as
  ``npam study vortex`` does for the NACA 0012 database;
* **extended model** (:mod:`npam_ros.models.unsteady`): the candidate
  variants of :data:`npam_ros.analysis.extended_fit.CANDIDATES` fitted by
  linear least squares, the one with the lowest LOCO score shipped
  (:func:`~npam_ros.analysis.extended_fit.select`);
* beside both, the shipped NACA 0012 constants used unchanged on the same
  cases (nothing fitted: their scores are out of sample by construction).

The vortex runs (cases × LESP_c values) take a ``mapper`` — the sweep
engine's Dask map (:func:`npam_ros.cfd.engine.mapper`) — and are cached and
checkpointed in an ``.npz``.  Outputs: ``vortex_constants.json`` and
``extended_constants.json`` (the estimator's ``vortex_file`` /
``extended_file``), ``calibration.md`` with figures in ``img/``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import glob
import json
import math
import os
from pathlib import Path
from typing import Callable, Dict, Iterable, List, Optional, Sequence, Tuple

from npam_ros.analysis import extended_fit as xf
from npam_ros.analysis import vortex_fit as vf
from npam_ros.analysis.plotting import plot_ct_cz, plt, save_figure
from npam_ros.core.conventions import thrust_coefficient as ct_of, vertical_coefficient as cz_of
from npam_ros.core.section import section_name, SECTION_THICKNESS
from npam_ros.io.force_history import read_force_history
from npam_ros.models.constants import load_extended, load_vortex, save_vortex
from npam_ros.models.momentum import MomentumDomainError
from npam_ros.models.unsteady import ExtendedModel
from npam_ros.models.vortex import VortexParams

Mapper = Callable[[Callable, Sequence], Iterable]
"""An unordered ``map(func, items)`` (the sweep engine's, or None: this process)."""
REST_SUCTION_MAX_DEG = 10.0
"""Largest incidence of a run at rest that measures the realised suction (attached flow)."""


@dataclass
class SweepData:
    """What a sweep directory holds: flapping cases, runs at rest, mesh-study runs."""

    directory: str
    cases: List[xf.ReferenceCase]
    thickness: float
    reynolds: float
    rest: Dict[float, str] = field(default_factory=dict)
    mesh: Dict[str, Dict[str, str]] = field(default_factory=dict)


def _provenance(csv_path: str) -> dict:
    path = os.path.splitext(csv_path)[0] + '.json'
    if os.path.isfile(path):
        with open(path, encoding='utf-8') as fh:
            return json.load(fh)
    return {}


def load_sweep_dir(directory) -> SweepData:
    """Read a sweep's results; ValueError naming what is missing or inconsistent.

    Flapping cases are every ``<dir>/*.csv`` with harmonic kinematics
    metadata (phase-averaged over their last five periods,
    :func:`~npam_ros.analysis.extended_fit.reference_case`); runs at rest are
    ``calibration/*.csv`` keyed by incidence [deg]; mesh-study runs
    ``studies/<level>/*.csv``.  The section and Re come from the JSONs
    (the NACA 0012 at Re = 1000 where a JSON predates those keys) and must
    be the same for every run.
    """
    directory = os.fspath(directory)
    if not os.path.isdir(directory):
        raise ValueError(f'sweep directory = {directory!r} is invalid: not a directory')
    cases, sections = [], set()
    for csv in sorted(glob.glob(os.path.join(directory, '*.csv'))):
        hist = read_force_history(csv)
        if hist.kinematics is None:
            continue
        prov = _provenance(csv)
        sections.add((float(prov.get('thickness', SECTION_THICKNESS)),
                      float(prov.get('reynolds', 1000.0))))
        cases.append(xf.reference_case(Path(csv).stem, hist,
                                       float(prov.get('pivot_x_over_c', xf.DEFAULT_PIVOT))))
    if len(cases) < 2:
        raise ValueError(f'sweep directory {directory}: {len(cases)} flapping case(s) is '
                         'invalid: allowed >= 2 (leave one case out needs two)')
    rest: Dict[float, str] = {}
    for csv in sorted(glob.glob(os.path.join(directory, 'calibration', '*.csv'))):
        hist = read_force_history(csv)
        kin = hist.kinematics
        if kin is None or kin.theta0 != 0.0:
            continue
        prov = _provenance(csv)
        sections.add((float(prov.get('thickness', SECTION_THICKNESS)),
                      float(prov.get('reynolds', 1000.0))))
        rest[round(math.degrees(kin.theta_m), 6)] = csv
    if len(sections) != 1:
        raise ValueError(f'sweep directory {directory}: sections and Reynolds numbers '
                         f'{sorted(sections)} are invalid: allowed one wing (t/c, Re)')
    mesh: Dict[str, Dict[str, str]] = {}
    for csv in sorted(glob.glob(os.path.join(directory, 'studies', '*', '*.csv'))):
        mesh.setdefault(Path(csv).parent.name, {})[Path(csv).stem] = csv
    (thickness, reynolds), = sections
    return SweepData(directory, cases, thickness, reynolds, rest, mesh)


def fixed_extended_scores(cases: Sequence[xf.ReferenceCase],
                          path: Optional[str] = None) -> Dict[str, xf.CaseScore]:
    """An extended-model file (default: the shipped NACA 0012 one) scored unchanged on ``cases``.

    Each case is predicted from its kinematics alone (self-consistent
    induced velocity; without it where momentum theory has no solution, as
    :func:`~npam_ros.analysis.extended_fit.predict_case`).
    """
    loaded = load_extended(path)
    out = {}
    for c in cases:
        model = ExtendedModel(loaded.model.constants, loaded.model.terms, c.pivot)
        try:
            r = model.predict(c.kin, c.n)
        except MomentumDomainError:
            r = ExtendedModel(model.constants, replace(model.terms, induced=False),
                              c.pivot).predict(c.kin, c.n)
        out[c.name] = xf.score(c, r.t, r.ct, r.cz)
    return out


@dataclass
class Calibration:
    """The calibrated constants, how they were measured and their scores."""

    data: SweepData
    vortex: VortexParams
    friction_drag: float
    suction_note: str
    lesp_grid: Tuple[float, ...]
    vortex_grid: Dict[float, Dict[str, xf.CaseScore]]
    vortex_loco: Dict[str, Tuple[float, xf.CaseScore]]
    vortex_runs: Dict[Tuple[str, float], vf.Run]
    shipped_vortex: VortexParams
    shipped_vortex_scores: Dict[str, xf.CaseScore]
    extended_label: str
    extended_comparison: xf.Comparison
    shipped_extended_label: str
    shipped_extended_scores: Dict[str, xf.CaseScore]
    shipped_vortex_runs: Dict[Tuple[str, float], vf.Run] = field(default_factory=dict)

    def headline(self) -> Dict[str, float]:
        """Case means of ε_avg Ct and Cz of the four rows of the report's first table."""
        names = [c.name for c in self.data.cases]
        v = vf.mean_stats([s for _, s in self.vortex_loco.values()])
        vs = vf.mean_stats([self.shipped_vortex_scores[n] for n in names])
        ect, ecz, _ = self.extended_comparison.mean(f'{self.extended_label} [LOCO]')
        xs = vf.mean_stats([self.shipped_extended_scores[n] for n in names])
        return {'vortex_loco_ct': v['ct_eps_avg'], 'vortex_loco_cz': v['cz_eps_avg'],
                'vortex_naca0012_ct': vs['ct_eps_avg'], 'vortex_naca0012_cz': vs['cz_eps_avg'],
                'extended_loco_ct': ect, 'extended_loco_cz': ecz,
                'extended_naca0012_ct': xs['ct_eps_avg'],
                'extended_naca0012_cz': xs['cz_eps_avg'],
                'lesp_crit': self.vortex.lesp_crit, 'friction': self.vortex.friction,
                'suction': self.vortex.suction, 'cases': len(names)}


def calibrate(data: SweepData, mapper: Optional[Mapper] = None, cache=None,
              progress: bool = False, lesps: Optional[Sequence[float]] = None) -> Calibration:
    """Measure, choose and score every constant on ``data`` (module doc)."""
    if 0.0 not in data.rest:
        raise ValueError(f'sweep directory {data.directory}: a run at rest at 0 deg is '
                         'missing (calibration/steady-a0.csv): allowed a sweep with rest: '
                         '{incidences_deg: [0, 5]}')
    params = VortexParams(thickness=data.thickness, reynolds=data.reynolds, lesp_local=True)
    factor, drag = vf.measured_friction(data.rest[0.0], data.reynolds)
    params = replace(params, friction=factor)
    small = sorted(a for a in data.rest if 0.0 < a <= REST_SUCTION_MAX_DEG)
    if small:
        su, _ = vf.measured_suction(data.rest[small[0]], params)
        params = replace(params, suction=su)
        note = (f'{su:.3f} of the potential suction realised (drag at rest at '
                f'{small[0]:g}°, {os.path.basename(data.rest[small[0]])})')
    else:
        note = ('potential-flow suction (no run at rest between 0 and '
                f'{REST_SUCTION_MAX_DEG:g}° to measure it)')
    grid_values = tuple(lesps or vf.lesp_grid(params))
    names = [c.name for c in data.cases]
    runs = vf.simulate_grid(data.cases, grid_values, params, cache=cache, progress=progress,
                            mapper=mapper)
    grid = vf.score_grid(data.cases, runs)
    chosen = vf.choose_lesp(grid, names)
    loco = vf.leave_one_out(grid, names)
    shipped = load_vortex(None)
    s_runs = vf.simulate_grid(data.cases, [shipped.lesp_crit], shipped, cache=cache,
                              progress=progress, mapper=mapper)
    s_scores = vf.score_grid(data.cases, s_runs)[shipped.lesp_crit]
    comp = xf.compare(data.cases, [xf.spec_by_label(c) for c in xf.CANDIDATES])
    best = xf.select(comp)
    shipped_ext = load_extended(None)
    return Calibration(data, replace(params, lesp_crit=chosen), drag, note, grid_values, grid,
                       loco, runs, shipped, s_scores, best, comp, shipped_ext.label,
                       fixed_extended_scores(data.cases), s_runs)


def write_constants(cal: Calibration, out_dir) -> Tuple[str, str]:
    """Write ``vortex_constants.json`` and ``extended_constants.json`` into ``out_dir``."""
    os.makedirs(out_dir, exist_ok=True)
    names = [c.name for c in cal.data.cases]
    head = cal.headline()
    vpath = os.path.join(out_dir, 'vortex_constants.json')
    save_vortex(vpath, cal.vortex, {
        'generated_by': 'npam calibrate',
        'reference': f'OpenFOAM sweep {os.path.abspath(cal.data.directory)}: '
                     f'{section_name(cal.data.thickness)}, Re {cal.data.reynolds:g}',
        'chosen_from': list(cal.lesp_grid), 'fitted_on': names,
        'rule': f'lowest mean eps_avg(Ct)/{xf.GOALS[0]} + eps_avg(Cz)/{xf.GOALS[1]}',
        'friction': (f'measured: the airfoil at rest at zero incidence has mean F̂x = '
                     f'{cal.friction_drag:.4f}, {cal.vortex.friction:.3f} × Blasius at Re '
                     f'{cal.data.reynolds:g}'),
        'suction': cal.suction_note,
        'scores': {'loco_ct': head['vortex_loco_ct'], 'loco_cz': head['vortex_loco_cz']}})
    epath = xf.write_constants(cal.data.cases, os.path.join(out_dir, 'extended_constants.json'),
                               xf.spec_by_label(cal.extended_label))
    with open(epath, encoding='utf-8') as fh:
        doc = json.load(fh)
    doc['provenance'].update(generated_by='npam calibrate',
                             sweep=os.path.abspath(cal.data.directory),
                             section=section_name(cal.data.thickness),
                             reynolds=cal.data.reynolds,
                             loco_ct=head['extended_loco_ct'], loco_cz=head['extended_loco_cz'])
    with open(epath, 'w', encoding='utf-8') as fh:
        json.dump(doc, fh, indent=1, ensure_ascii=False)
        fh.write('\n')
    return vpath, epath


def mesh_study_rows(data: SweepData) -> List[str]:
    """Markdown rows: each mesh-study run against the same case of the sweep's own level.

    Both runs over their common window: the sweep's run is cut at the end of
    the mesh-study run when that is shorter.  Mean F̂x, F̂z of the phase
    average (:func:`~npam_ros.analysis.extended_fit.reference_case`) and the
    mean ``|ΔCt|``, ``|ΔCz|`` between the two levels over the period.
    """
    by = {c.name: c for c in data.cases}
    rows = []
    for level, runs in sorted(data.mesh.items()):
        for name, csv in sorted(runs.items()):
            if name not in by:
                continue
            hist = read_force_history(csv)
            base = by[name]
            t_end = hist.t_hat[-1] + 0.5 * (hist.t_hat[-1] - hist.t_hat[-2])
            if base.history.t_hat[-1] > t_end:
                base = xf.reference_case(name, base.history.select(base.history.t_hat <= t_end),
                                         base.pivot)
            other = xf.reference_case(name, hist, base.pivot)
            s = xf.score(base, other.t, other.ct, other.cz)
            prov = _provenance(csv)
            base_prov = _provenance(os.path.join(data.directory, f'{name}.csv'))
            rows.append(f'| {name} | {base_prov.get("mesh_level", "?")} → {level} | '
                        f'{base_prov.get("mesh_cells", "?")} → {prov.get("mesh_cells", "?")} | '
                        f'{base.means[0]:.4f} → {other.means[0]:.4f} | '
                        f'{base.means[1]:.4f} → {other.means[1]:.4f} | '
                        f'{s.ct.eps_avg:.3f} | {s.cz.eps_avg:.3f} |')
    return rows


def _lesp_figure(cal: Calibration, path) -> str:
    names = [c.name for c in cal.data.cases]
    vals = sorted(cal.vortex_grid)
    ct = [vf.mean_stats([cal.vortex_grid[v][n] for n in names])['ct_eps_avg'] for v in vals]
    cz = [vf.mean_stats([cal.vortex_grid[v][n] for n in names])['cz_eps_avg'] for v in vals]
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    ax.plot(vals, ct, 'o-', label='ε_avg Ct')
    ax.plot(vals, cz, 's-', label='ε_avg Cz')
    ax.axvline(cal.vortex.lesp_crit, color='0.5', ls='--', lw=0.8,
               label=f'chosen {cal.vortex.lesp_crit:g}')
    ax.set_xlabel('LESP_c (local-speed criterion)')
    ax.set_ylabel('case mean, in-sample')
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def write_report(cal: Calibration, out_md, img_dir) -> Dict[str, float]:
    """The Markdown report with its figures; returns :meth:`Calibration.headline`."""
    os.makedirs(img_dir, exist_ok=True)
    data, names = cal.data, [c.name for c in cal.data.cases]
    head = cal.headline()
    wing = f'{section_name(data.thickness)} at Re = {data.reynolds:g}'
    sv = cal.shipped_vortex
    lines = [
        f'# Models calibrated to {wing} (generated)', '',
        f'Generated by `npam calibrate {data.directory}` from {len(names)} OpenFOAM flapping '
        f'runs and {len(data.rest)} run(s) at rest (docs/cfd.md, "Sweeps").  ε = |model − '
        'DNS| over one period (the DNS phase-averaged over up to its last five periods, '
        'never its first), case '
        'means; LOCO = the constant chosen or fitted without the case it scores.', '',
        '## Leave one case out, calibrated constants beside the NACA 0012 ones', '',
        '| model | constants | ε_avg Ct | ε_avg Cz |', '|---|---|---|---|',
        f'| vortex | calibrated here, LOCO (LESP_c chosen on the other {len(names) - 1}) | '
        f'{head["vortex_loco_ct"]:.3f} | {head["vortex_loco_cz"]:.3f} |',
        f'| vortex | NACA 0012, Re {sv.reynolds:g} (shipped, unchanged: LESP_c {sv.lesp_crit:g}, '
        f'friction {sv.friction:.3f}, suction {sv.suction:.3f}, t/c {sv.thickness:g}) | '
        f'{head["vortex_naca0012_ct"]:.3f} | {head["vortex_naca0012_cz"]:.3f} |',
        f'| extended ({cal.extended_label}) | calibrated here, LOCO | '
        f'{head["extended_loco_ct"]:.3f} | {head["extended_loco_cz"]:.3f} |',
        f'| extended ({cal.shipped_extended_label}) | NACA 0012 (shipped, unchanged) | '
        f'{head["extended_naca0012_ct"]:.3f} | {head["extended_naca0012_cz"]:.3f} |',
        '', f'Goals of the NACA 0012 database (LOCO): ε_avg ≤ {xf.GOALS[0]} (Ct), '
        f'≤ {xf.GOALS[1]} (Cz).', '',
        '## The constants', '',
        f'* Section {section_name(data.thickness)} (t/c = {data.thickness:g}): the vortex '
        "model's pressure force on the section's slopes.",
        f'* Friction factor **{cal.vortex.friction:.3f}** × Blasius (1.328/√Re): the airfoil at '
        f'rest at 0° has mean F̂x = {cal.friction_drag:.4f} over its last period '
        f'({os.path.basename(data.rest[0.0])}).',
        f'* Leading-edge suction: **{cal.vortex.suction:.3f}** — {cal.suction_note}.',
        f'* LESP_c **{cal.vortex.lesp_crit:g}** (local-speed criterion), chosen from '
        f'{list(cal.lesp_grid)} on all {len(names)} cases; in each LOCO fold: '
        + ', '.join(f'{n} {v:g}' for n, (v, _) in cal.vortex_loco.items()) + '.',
        f'* Extended model: **{cal.extended_label}** (lowest LOCO score of '
        f'{list(xf.CANDIDATES)}), constants '
        + ', '.join(f'{k} {v:.4g}' for k, v in
                    cal.extended_comparison.fits[cal.extended_label].values.items()) + '.',
        '', '## Every LESP_c (in-sample case means)', '',
        '| LESP_c | ε_avg Ct | ε_avg Cz | selection score |', '|---|---|---|---|']
    for v in sorted(cal.vortex_grid):
        m = vf.mean_stats([cal.vortex_grid[v][n] for n in names])
        lines.append(f'| {v:g} | {m["ct_eps_avg"]:.3f} | {m["cz_eps_avg"]:.3f} | '
                     f'{vf.selection(cal.vortex_grid[v], names):.3f} |')
    ext_loco = cal.extended_comparison.scores[f'{cal.extended_label} [LOCO]']
    lines += ['', '## Per case (ε_avg Ct / Cz)', '',
              '| case | k | h0/c | θ0 | θm | φ | vortex LOCO | vortex NACA 0012 | '
              'extended LOCO | extended NACA 0012 |', '|---|---|---|---|---|---|---|---|---|---|']
    for c in data.cases:
        k = c.kin
        _, s = cal.vortex_loco[c.name]
        cells = [s, cal.shipped_vortex_scores[c.name], ext_loco[c.name],
                 cal.shipped_extended_scores[c.name]]
        lines.append(f'| {c.name} | {k.k:g} | {k.h0:g} | {math.degrees(k.theta0):.1f}° | '
                     f'{math.degrees(k.theta_m):.1f}° | {math.degrees(k.phi):.1f}° | '
                     + ' | '.join(f'{x.ct.eps_avg:.3f} / {x.cz.eps_avg:.3f}' for x in cells)
                     + ' |')
    rows = mesh_study_rows(data)
    if rows:
        lines += ['', '## Mesh study', '',
                  'The same case on a finer mesh, both over their common window: mean forces, '
                  'and the '
                  'mean |ΔCt|, |ΔCz| between the levels over the period (the resolution error '
                  'to set beside the models\' ε).', '',
                  '| case | level | cells | mean F̂x | mean F̂z | mean abs ΔCt | '
                  'mean abs ΔCz |', '|---|---|---|---|---|---|---|'] + rows
    figs = [_lesp_figure(cal, os.path.join(img_dir, 'lesp_scan.png'))]
    chosen = cal.vortex.lesp_crit
    for c in data.cases[:3]:
        t, fx, fz, _ = cal.vortex_runs[(c.name, chosen)]
        ts, sfx, sfz, _ = cal.shipped_vortex_runs[(c.name, sv.lesp_crit)]
        e = ext_loco[c.name]
        series = {'DNS (OpenFOAM)': (c.t, c.ct, c.cz),
                  f'vortex, calibrated (LESP_c {chosen:g})': (t, ct_of(fx), cz_of(fz)),
                  'vortex, NACA 0012 constants': (ts, ct_of(sfx), cz_of(sfz)),
                  'extended, calibrated (LOCO)': (c.t, e.ct_model, e.cz_model)}
        figs.append(plot_ct_cz(c.t, c.kin.period, series, h_hat=c.kin.plunge(c.t),
                               path=os.path.join(img_dir, f'calibrated_{c.name}.png'),
                               title=f'{wing}, case {c.name}',
                               reference_label='DNS (OpenFOAM)'))
    rel = os.path.relpath(img_dir, os.path.dirname(os.path.abspath(out_md)))
    lines += ['', '## Figures', '']
    lines += [f'![{os.path.basename(p)}]({rel}/{os.path.basename(p)})' for p in figs]
    Path(out_md).write_text('\n'.join(lines) + '\n', encoding='utf-8')
    return head


__all__ = ['Calibration', 'calibrate', 'fixed_extended_scores', 'load_sweep_dir',
           'mesh_study_rows', 'SweepData', 'write_constants', 'write_report']
