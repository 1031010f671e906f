"""Sweep files: the cases of a CFD sweep described in YAML, validated field by field.

A sweep is one wing (a symmetric NACA 4-digit section at one Reynolds
number, one pitch axis) and the runs it needs: flapping cases given one by
one, as a full-factorial grid or as a space-filling design over the five
harmonic parameters (k, h0/c, θ0, θm, φ; thesis eqs. 2.32 and 3.1), the runs
at rest that measure the vortex model's viscous constants, named cases of
the catalogue (:mod:`npam_ros.cfd.case`) and a mesh study.  The file's keys
(docs/cfd.md, "Sweeps", has an example)::

    name: naca0009-re2000        # letters, digits, . _ -
    output: ../out/sweeps/naca0009-re2000   # results; relative to this file
    section: NACA 0009           # symmetric NACA 4-digit name, or t/c (0.04 ... 0.30)
    reynolds: 2000               # chord Reynolds number (nu = 1/Re)
    pivot: 0.25                  # pitch axis x_p/c
    mesh: L0                     # mesh level (S, L0, L1, L2)
    periods: 6                   # motion periods of every flapping case
    steps_per_period: null       # null: the level's time step
    checkpoints_per_period: 4    # restart writes per period
    samples: 240                 # CSV samples per period (>= 2)
    run_group: naca0009-re2000   # run directories: $NPAM_RUNS/<run_group>/<level>/...
    cases: [{name: r1003, k: 1.41, h0: 1.0, theta0_deg: 30, theta_m_deg: 10, phi_deg: 90}]
    grid: {k: [1.41], h0: [1.0], theta0_deg: [30], theta_m_deg: [0, 10], phi_deg: [50, 90],
           names: 'g{index:02d}'}
    design: {method: lhs, n: 8, seed: 19, prefix: d,
             ranges: {k: [0.8, 1.41], h0: [0.5, 1.0], theta0_deg: [20, 30],
                      theta_m_deg: [0, 20], phi_deg: [30, 130]}}
    rest: {incidences_deg: [0, 5], periods: 4}
    named: [all]                 # catalogue cases ('all' = the 18 of table 3.1, 'maneuvers')
    mesh_study: {levels: [L1], cases: [r1003]}

Results land in ``output`` as the shipped database does in
``npam_ros/data/reference``: flapping cases ``<name>.csv/.json`` (wall-shear
part in ``viscous/``), runs at rest in ``calibration/`` (named
``steady-a<deg>``), off-grid and maneuver names in ``offgrid/`` and
``maneuvers/``, the mesh study in ``studies/<level>/``.  Every error is one
line naming the file and the field (:class:`SweepError`).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import os
import re
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
import yaml

from npam_ros.cfd.case import (CALIBRATION, CASES, CaseConfig, MANEUVERS, OFF_GRID,
                               REYNOLDS_RANGE)
from npam_ros.cfd.mesh import LEVELS
from npam_ros.core.kinematics import Kinematics
from npam_ros.core.section import parse_section
from npam_ros.core.validation import InvalidValue

PARAMS = ('k', 'h0', 'theta0_deg', 'theta_m_deg', 'phi_deg')
"""The harmonic parameters of a flapping case (k, h0/c, θ0 [deg], θm [deg], φ [deg])."""
BOUNDS = {'k': (0.05, 10.0), 'h0': (1e-4, 5.0), 'theta0_deg': (0.0, 80.0),
          'theta_m_deg': (-60.0, 60.0), 'phi_deg': (-360.0, 360.0)}
"""Allowed range of each harmonic parameter in a sweep file."""
DESIGNS = ('lhs', 'sobol', 'halton')
"""Space-filling designs (:mod:`scipy.stats.qmc`)."""
REST_H0 = 1e-3
"""Plunge amplitude of a run at rest [c] (as the catalogue's ``steady-a*``)."""
TOP_KEYS = ('name', 'output', 'section', 'reynolds', 'pivot', 'mesh', 'periods',
            'steps_per_period', 'checkpoints_per_period', 'samples', 'run_group', 'cases',
            'grid', 'design', 'rest', 'named', 'mesh_study', 'description')
_NAME = re.compile(r'[A-Za-z0-9][A-Za-z0-9._-]*')


class SweepError(InvalidValue):
    """A sweep file that cannot be run; ``field`` is the dotted key, the message one line."""


@dataclass(frozen=True)
class SweepCase:
    """One run of a sweep and where its result goes.

    ``name`` is the result's file name (no extension), ``subdir`` its folder
    under the sweep's output ('' for a flapping case, ``calibration``,
    ``offgrid``, ``maneuvers``, ``studies/<level>``) and ``kind`` one of
    ``flapping``, ``rest``, ``named``, ``mesh-study``.
    """

    name: str
    cfg: CaseConfig
    subdir: str = ''
    kind: str = 'flapping'

    def stem(self, output: str) -> str:
        """Path of the result without extension, under the directory ``output``."""
        return os.path.join(output, self.subdir, self.name)


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file: the wing, the numerics and its cases."""

    name: str
    path: str
    output: str
    thickness: float
    reynolds: float
    pivot: float
    level: str
    periods: float
    run_group: str
    samples: int
    cases: Tuple[SweepCase, ...]
    description: str = ''

    def stems(self, output: Optional[str] = None) -> List[Tuple[SweepCase, str]]:
        """``(case, output stem)`` of every case (under ``output``, default the file's)."""
        return [(c, c.stem(output or self.output)) for c in self.cases]

    def by_kind(self, kind: str) -> List[SweepCase]:
        """The cases of one kind (``flapping``, ``rest``, ``named``, ``mesh-study``)."""
        return [c for c in self.cases if c.kind == kind]


def _fail(path: str, field: str, message: str) -> SweepError:
    return SweepError(field, f'sweep file {path}: {field} {message}')


def _number(path: str, field: str, value, low=None, high=None, integer: bool = False,
            low_open: bool = False) -> float:
    """``value`` as a number in [low, high]; SweepError naming ``field`` otherwise."""
    what = 'an integer' if integer else 'a number'
    rng = ''
    if low is not None or high is not None:
        lo = '-inf' if low is None else f'{low:g}'
        hi = 'inf' if high is None else f'{high:g}'
        rng = f' in {"(" if low_open else "["}{lo}, {hi}]'
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if ok and integer:
        ok = float(value).is_integer()
    if ok:
        v = float(value)
        ok = (math.isfinite(v) and (low is None or v > low or (not low_open and v == low))
              and (high is None or v <= high))
    if not ok:
        raise _fail(path, field, f'= {value!r} is invalid: allowed {what}{rng}')
    return int(value) if integer else float(value)


def _mapping(path: str, field: str, value, allowed: Sequence[str],
             required: Sequence[str] = ()) -> Dict[str, Any]:
    if not isinstance(value, dict):
        raise _fail(path, field, f'= {value!r} is invalid: allowed a mapping with keys '
                                 f'{", ".join(allowed)}')
    for key in value:
        if key not in allowed:
            raise _fail(path, f'{field}.{key}' if field else str(key),
                        f'is invalid: not a key of {field or "a sweep file"} '
                        f'(allowed {", ".join(allowed)})')
    for key in required:
        if key not in value:
            raise _fail(path, f'{field}.{key}' if field else key,
                        'is missing: it is required')
    return value


def _list(path: str, field: str, value, min_len: int = 1) -> list:
    if not isinstance(value, list) or len(value) < min_len:
        raise _fail(path, field, f'= {value!r} is invalid: allowed a list of at least '
                                 f'{min_len} item{"s" if min_len > 1 else ""}')
    return value


def _name(path: str, field: str, value) -> str:
    if not isinstance(value, str) or not _NAME.fullmatch(value):
        raise _fail(path, field, f'= {value!r} is invalid: allowed letters, digits, '
                                 "'.', '_' and '-' (starting with a letter or digit)")
    return value


def _kinematics(path: str, field: str, values: Dict[str, float]) -> Kinematics:
    v = {p: _number(path, f'{field}.{p}', values[p], *BOUNDS[p],
                    low_open=p in ('k', 'h0')) for p in PARAMS}
    try:
        return Kinematics.from_degrees(h0=v['h0'], k=v['k'], theta_m_deg=v['theta_m_deg'],
                                       theta0_deg=v['theta0_deg'], phi_deg=v['phi_deg'])
    except ValueError as exc:
        raise _fail(path, field, f'is invalid: {exc}') from None


def design_points(method: str, n: int, seed: int,
                  ranges: Dict[str, Tuple[float, float]]) -> List[Dict[str, float]]:
    """``n`` points of a space-filling design over :data:`PARAMS` within ``ranges``.

    ``lhs`` (Latin hypercube, McKay et al. 1979), ``sobol`` (scrambled,
    Sobol' 1967) or ``halton`` (scrambled) from :mod:`scipy.stats.qmc`,
    reproducible by ``seed``; k and h0 rounded to 1e-3, angles to 0.1°.  A
    parameter whose range is one value is held there.
    """
    from scipy.stats import qmc           # scipy's qmc loads only for a design
    free = [p for p in PARAMS if ranges[p][1] > ranges[p][0]]
    if free:
        if method == 'lhs':
            sampler = qmc.LatinHypercube(d=len(free), seed=seed)
        elif method == 'sobol':
            sampler = qmc.Sobol(d=len(free), scramble=True, seed=seed)
        else:
            sampler = qmc.Halton(d=len(free), scramble=True, seed=seed)
        unit = sampler.random(n)
        scaled = qmc.scale(unit, [ranges[p][0] for p in free], [ranges[p][1] for p in free])
    else:
        scaled = np.zeros((n, 0))
    out = []
    for row in scaled:
        point = {p: float(ranges[p][0]) for p in PARAMS}
        point.update(dict(zip(free, map(float, row))))
        for p in PARAMS:
            point[p] = round(point[p], 3 if p in ('k', 'h0') else 1)
        out.append(point)
    return out


def _named_cases(path: str, names) -> List[str]:
    out: List[str] = []
    for i, n in enumerate(_list(path, 'named', names)):
        field = f'named[{i}]'
        if n == 'all':
            out += sorted(CASES)
        elif n == 'maneuvers':
            out += list(MANEUVERS)
        elif n in CASES or n in OFF_GRID or n in CALIBRATION or n in MANEUVERS:
            out.append(n)
        else:
            raise _fail(path, field, f'= {n!r} is invalid: allowed a catalogue name (a case '
                                     "of table 3.1, an off-grid, calibration or maneuver name, "
                                     "'all' or 'maneuvers')")
    return out


def _subdir(name: str) -> str:
    if name in MANEUVERS:
        return 'maneuvers'
    if name in OFF_GRID:
        return 'offgrid'
    if name in CALIBRATION:
        return 'calibration'
    return ''


def load_sweep(path: str) -> Sweep:
    """Read and validate a sweep file; :class:`SweepError` (one line, naming the field)."""
    path = os.fspath(path)
    try:
        with open(path, encoding='utf-8') as fh:
            doc = yaml.safe_load(fh)
    except OSError as exc:
        raise SweepError('file', f'sweep file {path} is invalid: {exc.strerror}') from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' (line {mark.line + 1}, column {mark.column + 1})' if mark else ''
        problem = getattr(exc, 'problem', None) or 'malformed'
        raise SweepError('file', f'sweep file {path} is invalid: not YAML{where}: '
                                 f'{problem}') from None
    return sweep_from_dict(doc, path)


def sweep_from_dict(doc, path: str = '<sweep>') -> Sweep:
    """Validate the parsed YAML of a sweep file (``path`` names it in errors)."""
    doc = _mapping(path, '', doc, TOP_KEYS, ('name', 'output'))
    name = _name(path, 'name', doc['name'])
    if not isinstance(doc['output'], str) or not doc['output'].strip():
        raise _fail(path, 'output', f'= {doc["output"]!r} is invalid: allowed a directory '
                                    'path (relative to the sweep file)')
    base = os.path.dirname(os.path.abspath(path)) if os.path.isfile(path) else os.getcwd()
    output = os.path.normpath(os.path.join(base, os.path.expanduser(doc['output'])))
    try:
        thickness = parse_section('section', doc.get('section', 'NACA 0012'))
    except InvalidValue as exc:
        raise _fail(path, 'section', str(exc).split('section', 1)[1].strip()) from None
    reynolds = _number(path, 'reynolds', doc.get('reynolds', 1000.0), *REYNOLDS_RANGE)
    pivot = _number(path, 'pivot', doc.get('pivot', 0.25), 0.0, 1.0)
    level = doc.get('mesh', 'L0')
    if level not in LEVELS:
        raise _fail(path, 'mesh', f'= {level!r} is invalid: allowed {", ".join(LEVELS)}')
    periods = _number(path, 'periods', doc.get('periods', 6), 0.0, 1000.0, low_open=True)
    spp = doc.get('steps_per_period')
    if spp is not None:
        spp = _number(path, 'steps_per_period', spp, 32, 10 ** 6, integer=True)
    cpp = _number(path, 'checkpoints_per_period', doc.get('checkpoints_per_period', 4), 1,
                  10 ** 4, integer=True)
    samples = _number(path, 'samples', doc.get('samples', 240), 2, 10 ** 5, integer=True)
    group = doc.get('run_group', name)
    if group != '':
        group = _name(path, 'run_group', group)
    common = dict(level=level, pivot=pivot, steps_per_period=spp, thickness=thickness,
                  reynolds=reynolds, group=group, checkpoints_per_period=cpp)

    def config(case_name: str, field: str, periods_: float, motion=None, lvl=None):
        kw = dict(common, level=lvl or level)
        try:
            cfg = CaseConfig(case_name, periods=periods_, motion=motion, **kw)
            steps = cfg.periods * cfg.n_steps_period
        except ValueError as exc:
            raise _fail(path, field, f'is invalid: {exc}') from None
        if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
            raise _fail(path, 'periods', f'= {periods_:g} is invalid: allowed a number of '
                                         f'periods that is a whole number of time steps '
                                         f'({cfg.n_steps_period} per period for {case_name})')
        return cfg

    cases: List[SweepCase] = []
    seen: Dict[str, str] = {}

    def add(case: SweepCase, field: str) -> None:
        key = os.path.join(case.subdir, case.name)
        if key in seen:
            raise _fail(path, field, f'= {case.name!r} is invalid: the name is already used '
                                     f'by {seen[key]}')
        seen[key] = field
        cases.append(case)

    for i, entry in enumerate(_list(path, 'cases', doc['cases']) if 'cases' in doc else []):
        field = f'cases[{i}]'
        entry = _mapping(path, field, entry, ('name',) + PARAMS, ('name',) + PARAMS)
        nm = _name(path, f'{field}.name', entry['name'])
        add(SweepCase(nm, config(nm, field, periods, _kinematics(path, field, entry))), field)
    if 'grid' in doc:
        grid = _mapping(path, 'grid', doc['grid'], PARAMS + ('names',), PARAMS)
        axes = []
        for p in PARAMS:
            vals = grid[p] if isinstance(grid[p], list) else [grid[p]]
            _list(path, f'grid.{p}', vals)
            axes.append([_number(path, f'grid.{p}[{j}]', v, *BOUNDS[p],
                                 low_open=p in ('k', 'h0')) for j, v in enumerate(vals)])
        template = grid.get('names', 'g{index:02d}')
        points = [dict(zip(PARAMS, combo)) for combo in _product(axes)]
        for j, point in enumerate(points, start=1):
            try:
                nm = str(template).format(index=j, **point)
            except (KeyError, ValueError, IndexError) as exc:
                raise _fail(path, 'grid.names', f'= {template!r} is invalid: allowed a format '
                                                f'of index, {", ".join(PARAMS)} ({exc})') from None
            nm = _name(path, 'grid.names', nm)
            add(SweepCase(nm, config(nm, 'grid', periods, _kinematics(path, 'grid', point))),
                f'grid point {j}')
    if 'design' in doc:
        d = _mapping(path, 'design', doc['design'], ('method', 'n', 'seed', 'ranges', 'prefix'),
                     ('n', 'ranges'))
        method = d.get('method', 'lhs')
        if method not in DESIGNS:
            raise _fail(path, 'design.method', f'= {method!r} is invalid: allowed '
                                               f'{", ".join(DESIGNS)}')
        n = _number(path, 'design.n', d['n'], 1, 10000, integer=True)
        seed = _number(path, 'design.seed', d.get('seed', 0), 0, 2 ** 32 - 1, integer=True)
        ranges_raw = _mapping(path, 'design.ranges', d['ranges'], PARAMS, PARAMS)
        ranges = {}
        for p in PARAMS:
            r = ranges_raw[p] if isinstance(ranges_raw[p], list) else [ranges_raw[p]] * 2
            if len(r) != 2:
                raise _fail(path, f'design.ranges.{p}', f'= {ranges_raw[p]!r} is invalid: '
                                                        'allowed [low, high] or one value')
            lo, hi = (_number(path, f'design.ranges.{p}[{j}]', r[j], *BOUNDS[p],
                              low_open=p in ('k', 'h0')) for j in (0, 1))
            if hi < lo:
                raise _fail(path, f'design.ranges.{p}', f'= {r!r} is invalid: allowed '
                                                        '[low, high] with low <= high')
            ranges[p] = (lo, hi)
        prefix = _name(path, 'design.prefix', d.get('prefix', 'd'))
        width = max(2, len(str(n)))
        for j, point in enumerate(design_points(method, n, seed, ranges), start=1):
            nm = f'{prefix}{j:0{width}d}'
            add(SweepCase(nm, config(nm, f'design point {j}', periods,
                                     _kinematics(path, f'design point {j}', point))),
                f'design point {j}')
    if 'rest' in doc:
        r = _mapping(path, 'rest', doc['rest'], ('incidences_deg', 'periods'),
                     ('incidences_deg',))
        rest_periods = _number(path, 'rest.periods', r.get('periods', 4), 0.0, 1000.0,
                               low_open=True)
        for j, a in enumerate(_list(path, 'rest.incidences_deg', r['incidences_deg'])):
            deg = _number(path, f'rest.incidences_deg[{j}]', a, -60.0, 60.0)
            nm = f'steady-a{deg:g}'
            kin = Kinematics.from_degrees(h0=REST_H0, k=1.41, theta_m_deg=deg, theta0_deg=0.0,
                                          phi_deg=90.0)
            add(SweepCase(nm, config(nm, f'rest.incidences_deg[{j}]', rest_periods, kin),
                          'calibration', 'rest'), f'rest.incidences_deg[{j}]')
    if 'named' in doc:
        for j, nm in enumerate(_named_cases(path, doc['named'])):
            p_named = periods if nm not in CALIBRATION else doc.get('rest', {}).get('periods', 4)
            add(SweepCase(nm, config(nm, f'named {nm}', p_named), _subdir(nm), 'named'),
                f'named {nm}')
    if 'mesh_study' in doc:
        m = _mapping(path, 'mesh_study', doc['mesh_study'], ('levels', 'cases', 'periods'),
                     ('levels', 'cases'))
        m_periods = _number(path, 'mesh_study.periods', m.get('periods', periods), 0.0, 1000.0,
                            low_open=True)
        known = {c.name: c for c in cases}
        for j, lvl in enumerate(_list(path, 'mesh_study.levels', m['levels'])):
            if lvl not in LEVELS:
                raise _fail(path, f'mesh_study.levels[{j}]', f'= {lvl!r} is invalid: allowed '
                                                             f'{", ".join(LEVELS)}')
            for i, nm in enumerate(_list(path, 'mesh_study.cases', m['cases'])):
                if nm not in known:
                    raise _fail(path, f'mesh_study.cases[{i}]', f'= {nm!r} is invalid: allowed '
                                                                'a case of this sweep')
                base_cfg = known[nm].cfg
                cfg = config(base_cfg.case, f'mesh_study.cases[{i}]', m_periods,
                             None if known[nm].kind == 'named' else base_cfg.motion, lvl)
                add(SweepCase(nm, cfg, f'studies/{lvl}', 'mesh-study'),
                    f'mesh_study {lvl} {nm}')
    if not cases:
        raise _fail(path, 'cases', 'is missing: allowed at least one of cases, grid, design, '
                                   'rest, named')
    desc = doc.get('description', '')
    return Sweep(name, path, output, thickness, reynolds, pivot, level, periods, group,
                 samples, tuple(cases), str(desc or ''))


def _product(axes: Sequence[Sequence[float]]) -> List[Tuple[float, ...]]:
    """Full-factorial combinations, the last axis fastest."""
    out: List[Tuple[float, ...]] = [()]
    for axis in axes:
        out = [prev + (v,) for prev in out for v in axis]
    return out
