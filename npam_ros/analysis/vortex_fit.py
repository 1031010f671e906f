r"""Choosing the vortex model's one constant honestly, and its report against the DNS.

The vortex model (:mod:`npam_ros.models.vortex`) has a single constant fitted
on the cases, the critical leading-edge suction parameter ``LESP_c``; its
friction factor (× Blasius's laminar law) and realised suction are measured
on the runs at rest (:func:`measured_friction`, :func:`measured_suction`).
Because the force is not linear in ``LESP_c``, it is chosen from a grid
(:func:`lesp_grid`: :data:`LOCAL_LESP_GRID` for the local-speed criterion,
:data:`LESP_GRID` for the freestream one): every case is simulated at every grid value once
(:func:`simulate_grid`, cached and checkpointed in an ``.npz`` file), and

* in-sample: the value with the lowest 18-case selection score
  ``mean ε_avg(Ct)/0.30 + mean ε_avg(Cz)/0.70`` (the goals 0.30 / 0.70; the
  rule of :func:`npam_ros.analysis.extended_fit.selection_score`) — :func:`choose_lesp`;
* leave one case out: for each case the value chosen on the other 17,
  scored on the held-out case — :func:`leave_one_out`;
* off the grid: the in-sample value, scored on runs no choice has seen.

Command line (re-runs read the cache)::

    npam study vortex --out docs/vortex_results.md --img docs/img/vortex \\
        --write-constants npam_ros/data/vortex_constants.json
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
import json
import math
import multiprocessing
import os
from pathlib import Path
from typing import Callable, Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np
from tqdm import tqdm

from npam_ros.analysis.extended_fit import (CaseScore, GOALS, leave_one_out as ext_loco,
                                            npam_scores, reference_case, ReferenceCase, score,
                                            spec_by_label)
from npam_ros.analysis.plotting import plot_ct_cz, plt, save_figure
from npam_ros.analysis.statistics import interpolate_onto
from npam_ros.core.conventions import (moment_coefficient as cm_of, thrust_coefficient as ct_of,
                                       vertical_coefficient as cz_of)
from npam_ros.core.resources import REFERENCE_DIR
from npam_ros.io.force_history import read_force_history, viscous_file
from npam_ros.models.constants import load_extended, save_vortex
from npam_ros.models.momentum import induced_velocity, MomentumDomainError
from npam_ros.models.vortex import (BLASIUS, chord_friction, phase_average, phase_average_moment,
                                    simulate, VortexParams)

LESP_GRID = (0.1, 0.125, 0.15, 0.175, 0.2, 0.225, 0.25, 0.3, 0.4)
"""Candidate critical LESP values (Ramesh et al. 2014 report 0.05–0.3 for their airfoils)."""
LOCAL_LESP_GRID = (0.05, 0.075, 0.1, 0.125, 0.15, 0.175, 0.2, 0.225, 0.25)
"""Candidates of the local-speed LESP (``lesp_local``: the cap is ``LESP_c |V_LE|``)."""


def lesp_grid(params: VortexParams) -> Tuple[float, ...]:
    """The LESP_c candidates of ``params``' shedding criterion (local-speed or freestream)."""
    return LOCAL_LESP_GRID if params.lesp_local else LESP_GRID


@dataclass(frozen=True)
class Study:
    """A variant of the model scored beside the shipped one (LESP_c chosen again on its grid).

    ``params``: the variant's parameters (``lesp_crit`` is replaced by the
    grid); ``source``: where its changed constant comes from (a measurement,
    never the 18 cases).
    """

    label: str
    params: VortexParams
    lesps: Tuple[float, ...] = LESP_GRID
    source: str = ''


@dataclass(frozen=True)
class StudyResult:
    """LOCO means, the in-sample choice and its off-grid means of one :class:`Study`."""

    study: Study
    chosen: float
    loco_ct: float
    loco_cz: float
    offgrid_ct: float = math.nan
    offgrid_cz: float = math.nan

    @property
    def score(self) -> float:
        """The selection score of the LOCO means (lower is better)."""
        return self.loco_ct / GOALS[0] + self.loco_cz / GOALS[1]


def adopted(result: StudyResult, shipped: StudyResult, spread: float) -> bool:
    """The adoption rule of a study (docs/vortex_results.md).

    It must lower the LOCO selection score by more than the numerical
    ``spread``, and must not raise the LOCO ε_avg of a coefficient that then
    misses its goal (a trade that moves the model away from a goal it misses
    is not an improvement, whatever the score).
    """
    if shipped.score - result.score <= spread:
        return False
    for new, old, goal in ((result.loco_ct, shipped.loco_ct, GOALS[0]),
                           (result.loco_cz, shipped.loco_cz, GOALS[1])):
        if new > goal and new > old:
            return False
    return True


THICKNESS_REVISION = 2
"""Revision of :func:`npam_ros.models.vortex.thickness_force` in the cache keys.

2: closed trailing edge.

Raise it whenever that function's result changes."""
MOMENT_REVISION = 1
"""Revision of the stored runs' contents in the cache keys: 1 = with the pitching moment.

Runs stored before the moment have keys without it and are never served."""
FLAT = 'flat plate (no pressure force on the thickness)'
"""Label of the model without :func:`npam_ros.models.vortex.thickness_force` (ablation, study)."""
DATA = REFERENCE_DIR

Run = Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""``(t̂, F̂x, F̂z, M̂)`` of one period (``M̂`` the moment about the pivot, nose up > 0)."""
Stored = Tuple[np.ndarray, ...]
"""``(t̂, F̂x, F̂z, Ŝx, Ŝz, M̂)``: an inviscid, full-suction run, its suction ``π A0² e_t``
and its moment."""
STORED = 'txzuvm'
"""Array-name letters of a stored run in the cache file, in :data:`Stored` order."""


def run_key(name: str, params: VortexParams) -> str:
    """Cache key of one simulation: the case, every parameter and :data:`MOMENT_REVISION`.

    ``thickness`` is left out at 0 (flat plate); otherwise the key also
    names :data:`THICKNESS_REVISION`, so a change of that term's code cannot
    be served stale runs.  The moment revision does the same for the
    stored contents: a run stored without the moment is never served.
    """
    d = asdict(params)
    if d.get('thickness') == 0.0:
        del d['thickness']
    else:
        d['thickness_revision'] = THICKNESS_REVISION
    d['moment_revision'] = MOMENT_REVISION
    return name + '|' + json.dumps(d, sort_keys=True)


def _simulate(job) -> Tuple[str, Stored]:
    key, case, params = job
    r = simulate(case.kin, params, case.pivot)
    fx, fz, _, _, sx, sz = phase_average(r, params)
    return key, (case.kin.period_samples(params.steps_per_period), fx, fz, sx, sz,
                 phase_average_moment(r, params))


def load_cache(path) -> Dict[str, Stored]:
    """Runs stored by :func:`simulate_grid` (empty if ``path`` is None or missing).

    Entries of an older layout (without a moment) are dropped: their keys,
    without :data:`MOMENT_REVISION`, are never asked for.
    """
    if path is None or not os.path.exists(path):
        return {}
    with np.load(path, allow_pickle=False) as z:
        keys = [str(k) for k in z['keys']]
        return {k: tuple(z[f'{c}{i}'] for c in STORED) for i, k in enumerate(keys)
                if f'{STORED[-1]}{i}' in z.files}


def save_cache(path, runs: Dict[str, Stored]) -> None:
    """Write ``runs`` atomically (a crash leaves the previous file)."""
    arrays = {'keys': np.array(list(runs))}
    for i, run in enumerate(runs.values()):
        arrays.update({f'{c}{i}': a for c, a in zip(STORED, run)})
    tmp = f'{path}.tmp.npz'
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, path)


def add_viscous(run: Stored, case: ReferenceCase, params: VortexParams) -> Run:
    """An inviscid run plus the friction and the lost suction of ``params``.

    Neither changes the wake, so both add to the stored forces exactly;
    both act along the chord, through a pivot on it, so the moment is the
    stored one (:mod:`npam_ros.models.vortex`).
    """
    t, fx, fz, sx, sz, m = run
    fr = chord_friction(case.kin, t, params, case.pivot)
    lost = 1.0 - params.suction
    return t, fx + fr[:, 0] + lost * sx, fz + fr[:, 1] + lost * sz, m


def simulate_grid(cases: Sequence[ReferenceCase], lesps: Sequence[float],
                  params: VortexParams = VortexParams(), jobs: int = 1,
                  cache=None, progress: bool = False,
                  mapper: Optional[Callable[[Callable, Sequence], Iterable]] = None
                  ) -> Dict[Tuple[str, float], Run]:
    """Every case at every ``LESP_c`` of ``lesps``: ``{(case, lesp): (t̂, F̂x, F̂z, M̂)}``.

    The vortex dynamics are simulated inviscid with the whole suction and
    the friction and lost suction of ``params`` added (:func:`add_viscous`).
    Runs already in ``cache`` (an ``.npz`` path) are read, the others
    simulated on ``jobs`` processes — or by ``mapper(func, jobs)``, an
    unordered map such as the sweep engine's on a Dask cluster — and added
    to it after each one (checkpoint), with a progress bar if ``progress``.
    """
    stored = load_cache(cache)
    inviscid = replace(params, friction=0.0, suction=1.0)
    want = {(c.name, float(v)): (run_key(c.name, replace(inviscid, lesp_crit=float(v))), c,
                                 replace(inviscid, lesp_crit=float(v)))
            for c in cases for v in lesps}
    todo = [job for job in want.values() if job[0] not in stored]
    if todo:
        bar = None
        if progress:
            bar = tqdm(total=len(todo), desc='vortex runs', unit='run')
        pool = None
        if mapper is not None:
            it = mapper(_simulate, todo)
        else:
            if jobs > 1:
                pool = multiprocessing.get_context('spawn').Pool(jobs)
            it = pool.imap_unordered(_simulate, todo) if pool else map(_simulate, todo)
        try:
            for key, run in it:
                stored[key] = run
                if cache is not None:
                    save_cache(cache, stored)
                if bar is not None:
                    bar.update(1)
        finally:
            if pool is not None:
                pool.terminate()
            if bar is not None:
                bar.close()
    return {k: add_viscous(stored[job[0]], job[1], params) for k, job in want.items()}


def evaluate_study(cases: Sequence[ReferenceCase], offgrid: Sequence[ReferenceCase],
                   study: Study, jobs: int = 1, cache=None, progress: bool = False
                   ) -> StudyResult:
    """Choose LESP_c for ``study`` (LOCO and in-sample) and score it off the grid."""
    names = [c.name for c in cases]
    grid = score_grid(cases, simulate_grid(cases, study.lesps, study.params, jobs, cache,
                                           progress))
    m = mean_stats([s for _, s in leave_one_out(grid, names).values()])
    chosen = choose_lesp(grid, names)
    off_ct = off_cz = math.nan
    if offgrid:
        off = score_grid(offgrid, simulate_grid(offgrid, [chosen], study.params, jobs, cache,
                                                progress))[chosen]
        om = mean_stats(list(off.values()))
        off_ct, off_cz = om['ct_eps_avg'], om['cz_eps_avg']
    return StudyResult(study, chosen, m['ct_eps_avg'], m['cz_eps_avg'], off_ct, off_cz)


def measured_friction(path, reynolds: float = 1000.0) -> Tuple[float, float]:
    """``(factor, drag)`` from a run of the airfoil at rest at zero incidence.

    ``drag`` is the mean ``F̂x`` of the last period of ``path`` (a force
    history, e.g. ``reference/calibration/steady-a0.csv``); ``factor`` its
    ratio to the Blasius friction of both faces at U∞, ``1.328/√Re``: the
    factor on :func:`npam_ros.models.vortex.friction_force` that makes the model's
    chordwise viscous force that of the resolved airfoil.
    """
    hist = read_force_history(path)
    t = hist.t_hat
    last = t >= t[-1] - (hist.kinematics.period if hist.kinematics else 1.0)
    drag = float(np.mean(hist.fx_hat[last]))
    return drag / (BLASIUS / math.sqrt(reynolds)), drag


def score_grid(cases: Sequence[ReferenceCase], runs: Dict[Tuple[str, float], Run]
               ) -> Dict[float, Dict[str, CaseScore]]:
    """``{lesp: {case: CaseScore}}`` of every run against its reference (C_m too, if it has it)."""
    by = {c.name: c for c in cases}
    out: Dict[float, Dict[str, CaseScore]] = {}
    for (name, lesp), (t, fx, fz, m) in runs.items():
        out.setdefault(lesp, {})[name] = score(by[name], t, ct_of(fx), cz_of(fz), cm=cm_of(m))
    return out


def selection(scores: Dict[str, CaseScore], names: Sequence[str]) -> float:
    """``mean ε_avg(Ct)/0.30 + mean ε_avg(Cz)/0.70`` over ``names`` (lower is better)."""
    ct = float(np.mean([scores[n].ct.eps_avg for n in names]))
    cz = float(np.mean([scores[n].cz.eps_avg for n in names]))
    return ct / GOALS[0] + cz / GOALS[1]


def choose_lesp(grid: Dict[float, Dict[str, CaseScore]], names: Sequence[str]) -> float:
    """The grid value with the lowest :func:`selection` over ``names`` (ties: the smaller)."""
    if not names:
        raise ValueError('names = [] is invalid: allowed at least one training case')
    usable = [v for v in sorted(grid) if all(n in grid[v] for n in names)]
    if not usable:
        raise ValueError(f'no LESP value has runs of every case in {list(names)}')
    return min(usable, key=lambda v: (selection(grid[v], names), v))


def leave_one_out(grid: Dict[float, Dict[str, CaseScore]], names: Sequence[str]
                  ) -> Dict[str, Tuple[float, CaseScore]]:
    """For each case: ``(LESP_c chosen on the others, its score on the case)``."""
    if len(names) < 2:
        raise ValueError(f'{len(names)} case(s) is invalid for leave-one-out: allowed >= 2')
    out = {}
    for n in names:
        v = choose_lesp(grid, [o for o in names if o != n])
        out[n] = (v, grid[v][n])
    return out


def mean_stats(scores: Sequence[CaseScore]) -> Dict[str, float]:
    """Case means of ε_avg, ε_max, σ of Ct and Cz (and of C_m when every score has it)."""
    out = {}
    coefs = ('ct', 'cz') + (('cm',) if scores and all(s.cm is not None for s in scores) else ())
    for coef in coefs:
        for stat in ('eps_avg', 'eps_max', 'sigma'):
            out[f'{coef}_{stat}'] = float(np.mean([getattr(getattr(s, coef), stat)
                                                   for s in scores]))
    return out


def measured_suction(path, params: VortexParams, pivot: float = 0.25
                     ) -> Tuple[float, Dict[str, float]]:
    """``(suction, numbers)`` from a run of the airfoil at rest at a small incidence.

    The model of that run (same kinematics, time origin and length as the
    history at ``path``, e.g. ``reference/calibration/steady-a5.csv``) is
    attached (``|A0| = sin α`` below LESP_c), so its drag is the friction plus
    ``(1 − suction)`` of the potential suction: with the last-period means
    ``F̂x_DNS = F̂x(suction = 1) + (1 − suction) Ŝx``, solved for ``suction``
    (clipped to [0, 1]).  ``numbers`` has the means used.
    """
    hist, r, last, t_last = _calibration(path, replace(params, suction=1.0), pivot)
    dns = float(np.mean(hist.fx_hat[t_last]))
    full = float(np.mean(r.fx[last]))
    sx = float(np.mean(r.sx[last]))
    suction = 1.0 - (dns - full) / sx if sx > 0.0 else 1.0
    return min(1.0, max(0.0, suction)), {
        'dns_fx': dns, 'dns_fz': float(np.mean(hist.fz_hat[t_last])), 'model_fx_full': full,
        'model_fz': float(np.mean(r.fz[last])), 'suction_x': sx, 'raw': suction}


def _calibration(path, params: VortexParams, pivot: float):
    """The history at ``path``, its model run under ``params`` and both last periods."""
    hist = read_force_history(path)
    kin = hist.kinematics
    if kin is None:
        raise ValueError(f'calibration run {str(path)!r} is invalid: allowed a force history '
                         'with kinematics metadata')
    periods = max(2, int(round(float(hist.t_hat[-1]) / kin.period)))
    r = simulate(kin, replace(params, periods=periods), pivot)
    last = r.t >= (periods - 1) * kin.period - 1e-9
    t_last = hist.t_hat >= hist.t_hat[-1] - kin.period
    return hist, r, last, t_last


def measured_kutta(path, params: VortexParams, pivot: float = 0.25, tol: float = 1e-4
                   ) -> Tuple[float, Dict[str, float]]:
    """``(kutta, numbers)``: the trailing-edge condition κ that gives a resolved steady lift.

    ``path`` is a run of the airfoil at rest at a small incidence (e.g.
    ``reference/calibration/steady-a5.csv``), attached in the model.  κ is
    solved (bisection in [0, 1] to ``tol``) so that the model's last-period
    mean F̂z equals the resolved one; the model's steady lift is κ times
    Kutta–Joukowski's (:func:`npam_ros.models.vortex.relaxed_sheet`), so this is
    the measured ratio of the section's circulation to the Kutta value,
    with the run's own finite start-up time.  κ = 1 if the resolved lift
    reaches the Kutta value.
    """
    def lift(kappa):
        hist, r, last, t_last = _calibration(path, replace(params, kutta=kappa), pivot)
        return float(np.mean(r.fz[last])), float(np.mean(hist.fz_hat[t_last]))
    full, dns = lift(1.0)
    lo, hi = 0.0, 1.0
    if dns < full:
        while hi - lo > tol:
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if lift(mid)[0] < dns else (lo, mid)
    kappa = 0.5 * (lo + hi) if dns < full else 1.0
    return kappa, {'dns_fz': dns, 'model_fz_kutta': full, 'kutta': kappa}


def disc_velocity(case: ReferenceCase, params: VortexParams, n_probe: int = 41
                  ) -> Dict[str, float]:
    """Mean induced velocity on NPAM's actuator disc: the resolved wake against eq. 2.76.

    The disc is the plunge line through the pivot, ``x = 0``,
    ``z ∈ [−h0, h0]`` (thesis §2.4).  ``u_wake, w_wake``: the velocity all
    vorticity induces there, averaged over the line and the averaged
    periods; ``u_mt, w_mt``: momentum theory's ``v_i`` from the same run's
    mean forces (:func:`npam_ros.models.momentum.induced_velocity`; NaN where no
    momentum solution exists).
    """
    z = np.linspace(-case.kin.h0, case.kin.h0, int(n_probe))
    r = simulate(case.kin, params, case.pivot, probes=1j * z)
    i0 = int(params.average_from) * int(params.steps_per_period)
    v = complex(r.probe_velocity[i0:].mean())
    fx, fz = float(r.fx[i0:].mean()), float(r.fz[i0:].mean())
    try:
        iv = induced_velocity(fx, fz, case.kin.h0)
        u_mt, w_mt = iv.u, iv.w
    except MomentumDomainError:
        u_mt = w_mt = math.nan
    return {'u_wake': v.real, 'w_wake': v.imag, 'u_mt': u_mt, 'w_mt': w_mt,
            'fx': fx, 'fz': fz}


# ---------------------------------------------------------------------------
# Shipped constants

# ---------------------------------------------------------------------------
# Report

def _row(label: str, s: CaseScore, extra: str = '') -> str:
    cm = f'{s.cm.eps_avg:.3f}' if s.cm is not None else '—'
    return (f'| {label} | {s.ct.eps_avg:.3f} | {s.ct.eps_max:.3f} | {s.ct.sigma:.3f} | '
            f'{s.cz.eps_avg:.3f} | {s.cz.eps_max:.3f} | {s.cz.sigma:.3f} | {cm} |{extra}')


def _mean_row(label: str, scores: Sequence[CaseScore], extra: str = '') -> str:
    m = mean_stats(scores)
    cm = f'{m["cm_eps_avg"]:.3f}' if 'cm_eps_avg' in m else '—'
    return (f'| **{label}** | **{m["ct_eps_avg"]:.3f}** | {m["ct_eps_max"]:.3f} | '
            f'{m["ct_sigma"]:.3f} | **{m["cz_eps_avg"]:.3f}** | {m["cz_eps_max"]:.3f} | '
            f'{m["cz_sigma"]:.3f} | {cm} |{extra}')


HEADER = ('| {first} | ε_avg Ct | ε_max Ct | σ Ct | ε_avg Cz | ε_max Cz | σ Cz | ε_avg C_m |'
          '{extra}',
          '|---|---|---|---|---|---|---|---|{extra_rule}')


def _header(first: str, extra: str = '') -> List[str]:
    rule = '---|' * extra.count('|')
    return [HEADER[0].format(first=first, extra=extra),
            HEADER[1].format(extra_rule=rule)]


def comparison_scores(cases: Sequence[ReferenceCase]) -> Dict[str, Dict[str, CaseScore]]:
    """NPAM Option 2 (E constant, per-case constants) and the shipped extended model (LOCO)."""
    label = load_extended(None).label
    _, ext = ext_loco(list(cases), spec_by_label(label))
    out = {f'extended ({label}), LOCO': ext, 'NPAM Opt 2, E constant': {}}
    for c in cases:
        s = npam_scores(c).get('NPAM Opt 2, E constant')
        if s is not None:
            out['NPAM Opt 2, E constant'][c.name] = s
    return out


def plot_cases(cases: Sequence[ReferenceCase],
               series: Dict[str, Dict[str, Tuple[np.ndarray, np.ndarray, np.ndarray]]],
               img_dir, names: Sequence[str]) -> List[str]:
    """Ct and Cz over a period for ``names``: DNS against each labelled model."""
    paths = []
    for c in cases:
        if c.name not in names:
            continue
        s = {'DNS (OpenFOAM)': (c.t, c.ct, c.cz)}
        for label, runs in series.items():
            if c.name in runs:
                t, ct, cz = runs[c.name]
                s[label] = (t, ct, cz)
        path = os.path.join(img_dir, f'vortex_{c.name}.png')
        paths.append(plot_ct_cz(c.t, c.kin.period, s, h_hat=c.kin.plunge(c.t), path=path,
                                title=f'Case {c.name}: DNS vs NPAM vs extended vs vortex',
                                reference_label='DNS (OpenFOAM)'))
    return paths


def plot_wake(case: ReferenceCase, params: VortexParams, path) -> str:
    """The wake at the end of a simulation: vortices by sign and origin, and the airfoil."""
    r = simulate(case.kin, params, case.pivot)
    t = r.t[-1] + case.kin.period / params.steps_per_period
    th, h = float(case.kin.pitch(t)), float(case.kin.plunge(t))
    fig, ax = plt.subplots(figsize=(10, 3.6))
    size = 4.0 + 400.0 * np.abs(r.wake_gamma)
    for lev, marker, name in ((False, 'o', 'trailing edge'), (True, '^', 'leading edge')):
        m = r.wake_lev == lev
        for sign, color in ((1, 'tab:red'), (-1, 'tab:blue')):
            k = m & (np.sign(r.wake_gamma) == sign)
            ax.scatter(r.wake.real[k], r.wake.imag[k], s=size[k], c=color, marker=marker,
                       alpha=0.5, linewidths=0,
                       label=f'{name}, {"clockwise" if sign > 0 else "counter-clockwise"}')
    x = np.array([-case.pivot, 1.0 - case.pivot])
    ax.plot(x * math.cos(th), h - x * math.sin(th), 'k-', lw=3, label='airfoil')
    ax.set_aspect('equal')
    ax.set_xlabel('x/c (free stream →)')
    ax.set_ylabel('z/c')
    ax.set_title(f'Case {case.name}: wake of the vortex model after {params.periods} periods '
                 f'(LESP_c {params.lesp_crit:g})')
    ax.legend(fontsize=7, loc='upper right', ncol=3)
    return save_figure(fig, path)


def chord_frame(theta, ct, cz) -> Tuple[np.ndarray, np.ndarray]:
    """``(C_N, C_T)``: a force ``(C_t, C_z)`` along ``e_n`` and ``e_t`` of the airfoil.

    ``e_n = (sin θ, cos θ)``, ``e_t = (cos θ, −sin θ)`` (leading to trailing
    edge; module :mod:`npam_ros.models.vortex`), ``F = (−C_t, C_z)``: ``C_T > 0``
    pushes the airfoil towards its trailing edge (drag-like), ``C_T < 0`` is
    leading-edge suction.
    """
    fx, fz = -np.asarray(ct, float), np.asarray(cz, float)
    s, c = np.sin(theta), np.cos(theta)
    return fx * s + fz * c, fx * c - fz * s


def from_chord_frame(theta, cn, ctan) -> Tuple[np.ndarray, np.ndarray]:
    """``(C_t, C_z)`` from :func:`chord_frame`'s ``(C_N, C_T)`` (its inverse)."""
    s, c = np.sin(theta), np.cos(theta)
    return -(cn * s + ctan * c), cn * c - ctan * s


def viscous_cases(directory, cases: Sequence[ReferenceCase]) -> Dict[str, ReferenceCase]:
    """The wall-shear part of each case (``<directory>/<case>.csv``), averaged like the case."""
    out = {}
    for c in cases:
        path = Path(directory) / f'{c.name}.csv'
        if path.exists():
            out[c.name] = reference_case(c.name, read_force_history(path), c.pivot,
                                         kin=c.kin)
    return out


def where_the_error_is(cases: Sequence[ReferenceCase], runs: Dict[str, Run],
                       viscous: Dict[str, ReferenceCase], params: VortexParams
                       ) -> Dict[str, Dict[str, float]]:
    """18-case means of the model with one part of its force replaced by the DNS's.

    ``runs``: the model's period per case.  Rows: the model; its friction
    replaced by the resolved wall shear (``viscous``); its chordwise force
    ``C_T`` replaced by the resolved one (normal force kept); its normal
    force replaced.  Also the case means of the resolved viscous ``F̂x``
    and the model's friction ``F̂x``.
    """
    rows: Dict[str, List[CaseScore]] = {k: [] for k in (
        'model', 'its friction replaced by the resolved wall shear',
        'its chordwise force C_T replaced by the resolved one',
        'its normal force C_N replaced by the resolved one')}
    fric = {'resolved wall shear, mean F̂x': [], 'model friction, mean F̂x': []}
    for c in cases:
        t, fx, fz, _ = runs[c.name]
        fr = chord_friction(c.kin, t, params, c.pivot)
        on = [interpolate_onto(t, y, c.t, c.kin.period) for y in (fx, fz, fr[:, 0], fr[:, 1])]
        mfx, mfz, rfx, rfz = on
        th = c.kin.pitch(c.t)
        cn_m, ct_m = chord_frame(th, ct_of(mfx), cz_of(mfz))
        cn_r, ct_r = chord_frame(th, c.ct, c.cz)
        rows['model'].append(score(c, c.t, ct_of(mfx), cz_of(mfz)))
        if c.name in viscous:
            v = viscous[c.name]
            rows['its friction replaced by the resolved wall shear'].append(
                score(c, c.t, ct_of(mfx - rfx + v.fx), cz_of(mfz - rfz + v.fz)))
            fric['resolved wall shear, mean F̂x'].append(float(np.mean(v.fx)))
            fric['model friction, mean F̂x'].append(float(np.mean(rfx)))
        rows['its chordwise force C_T replaced by the resolved one'].append(
            score(c, c.t, *from_chord_frame(th, cn_m, ct_r)))
        rows['its normal force C_N replaced by the resolved one'].append(
            score(c, c.t, *from_chord_frame(th, cn_r, ct_m)))
    out = {k: mean_stats(v) for k, v in rows.items() if v}
    out['friction'] = {k: float(np.mean(v)) for k, v in fric.items() if v}
    return out


def plot_chordwise(cases: Sequence[ReferenceCase], runs: Dict[str, Run],
                   viscous: Dict[str, ReferenceCase], params: VortexParams, path,
                   flat: Optional[Dict[str, Run]] = None) -> str:
    """Chordwise force over a period: resolved pressure and wall shear against the model's.

    ``flat``: the same model without the pressure force on the thickness
    (drawn dotted), if given.
    """
    fig, axes = plt.subplots(1, len(cases), figsize=(4.2 * len(cases), 3.4), squeeze=False)
    for ax, c in zip(axes[0], cases):
        def pressure_ct(run):
            """The run's C_T without its friction; and the friction's C_T."""
            t, fx, fz, _ = run
            fr = chord_friction(c.kin, t, params, c.pivot)
            th = c.kin.pitch(t)
            return (chord_frame(th, ct_of(fx - fr[:, 0]), cz_of(fz - fr[:, 1]))[1],
                    chord_frame(th, ct_of(fr[:, 0]), cz_of(fr[:, 1]))[1])
        ct_model, ct_fric = pressure_ct(runs[c.name])
        ph, phm = c.t / c.kin.period, runs[c.name][0] / c.kin.period
        th = c.kin.pitch(c.t)
        _, ct_all = chord_frame(th, c.ct, c.cz)
        ax.plot(ph, ct_all, 'k-', lw=1.6, label='DNS, total')
        if c.name in viscous:
            v = viscous[c.name]
            _, ct_v = chord_frame(th, v.ct, v.cz)
            ax.plot(ph, ct_all - ct_v, 'b-', lw=1, label='DNS, pressure')
            ax.plot(ph, ct_v, 'g-', lw=1, label='DNS, wall shear')
        ax.plot(phm, ct_model, 'b--', lw=1, label='model, vortex (pressure)')
        if flat and c.name in flat:
            ax.plot(flat[c.name][0] / c.kin.period, pressure_ct(flat[c.name])[0], 'b:', lw=1,
                    label='model, flat plate (pressure)')
        ax.plot(phm, ct_fric, 'g--', lw=1, label='model, friction')
        ax.axhline(0.0, color='0.7', lw=0.5)
        ax.set_title(f'case {c.name}', fontsize=9)
        ax.set_xlabel('t / T')
    axes[0][0].set_ylabel('C_T (> 0: towards the trailing edge)')
    axes[0][0].legend(fontsize=7)
    return save_figure(fig, path)


def write_report(cases: Sequence[ReferenceCase], offgrid: Sequence[ReferenceCase],
                 out_md, img_dir, params: VortexParams = VortexParams(),
                 lesps: Sequence[float] = LESP_GRID, jobs: int = 1, cache=None,
                 constants_path=None, progress: bool = True,
                 friction_note: str = '', sensitivity: bool = True,
                 studies: Sequence[Study] = (), disc: bool = True,
                 viscous_dir=None) -> Dict[str, float]:
    """Simulate, choose, score and write the Markdown report; return the headline numbers."""
    names = [c.name for c in cases]
    runs = simulate_grid(cases, lesps, params, jobs, cache, progress)
    grid = score_grid(cases, runs)
    chosen = choose_lesp(grid, names)
    loco = leave_one_out(grid, names)
    best = replace(params, lesp_crit=chosen)
    ablation = {'attached (no LEV, LESP_c = ∞)': replace(best, lesp_crit=math.inf),
                'inviscid (no friction)': replace(best, friction=0.0),
                'flat-plate Blasius friction (factor 1)': replace(best, friction=1.0)}
    if params.thickness:
        ablation[FLAT] = replace(best, thickness=0.0)
    abl_runs = {label: simulate_grid(cases, [p.lesp_crit], p, jobs, cache, progress)
                for label, p in ablation.items()}
    abl = {label: {n: s for n, s in score_grid(cases, r)[p.lesp_crit].items()}
           for (label, r), p in zip(abl_runs.items(), ablation.values())}
    off_runs = simulate_grid(offgrid, [chosen], params, jobs, cache, progress) if offgrid else {}
    off = score_grid(offgrid, off_runs).get(chosen, {}) if offgrid else {}
    comp = comparison_scores(cases)
    ext_label = next(k for k in comp if k.startswith('extended'))
    lines = [
        '# Vortex model (LDVM) against our Navier–Stokes runs (generated)',
        '',
        'Generated by `npam study vortex` from `npam_ros/data/reference` '
        '(OpenFOAM, mesh L0, docs/cfd.md); the model is in docs/vortex_model.md.  '
        f'Numerics: {params.steps_per_period} steps per period, {params.periods} periods, '
        f'phase average from period {params.average_from + 1}; core {params.core} Δt̂; '
        f'Blasius friction × {params.friction:.4g} at Re = {params.reynolds:g}'
        f'{" (" + friction_note + ")" if friction_note else ""}; pressure force on the '
        f'thickness of a NACA four-digit section of t/c = {params.thickness:g}.  One constant, '
        f'LESP_c, chosen from {list(lesps)} by the lowest mean '
        f'ε_avg(Ct)/{GOALS[0]} + ε_avg(Cz)/{GOALS[1]}.',
        '',
        f'**Chosen on all 18 cases: LESP_c = {chosen:g}.**',
        '',
        '## 18-case means',
        '',
    ]
    lines += _header('model')
    lines.append(_mean_row('vortex, LOCO (LESP_c chosen on the other 17)',
                           [s for _, s in loco.values()]))
    lines.append(_mean_row(f'vortex, in-sample (LESP_c = {chosen:g})',
                           [grid[chosen][n] for n in names]))
    for label, sc in abl.items():
        lines.append(_mean_row(f'vortex, {label}', [sc[n] for n in names]))
    for label, sc in comp.items():
        lines.append(_mean_row(label, [sc[n] for n in names if n in sc]))
    lines += ['', f'Goal (LOCO): ε_avg ≤ {GOALS[0]} (Ct) and ≤ {GOALS[1]} (Cz).', '',
              '## Every LESP_c of the grid (in-sample, 18-case means)', '',
              '| LESP_c | ε_avg Ct | ε_avg Cz | selection score |', '|---|---|---|---|']
    for v in sorted(grid):
        m = mean_stats([grid[v][n] for n in names])
        lines.append(f'| {v:g} | {m["ct_eps_avg"]:.3f} | {m["cz_eps_avg"]:.3f} | '
                     f'{selection(grid[v], names):.3f} |')
    spread = 0.0
    if sensitivity:
        lines += ['', f'## Numerical sensitivity (LESP_c = {chosen:g}, 18-case means, '
                  'in-sample)', '', '| numerics | ε_avg Ct | ε_avg Cz | selection score |',
                  '|---|---|---|---|']
        m = mean_stats([grid[chosen][n] for n in names])
        ref = selection(grid[chosen], names)
        lines.append(f'| shipped ({params.steps_per_period} steps, {params.periods} periods, '
                     f'far wake {params.far_wake:g} c) | {m["ct_eps_avg"]:.3f} | '
                     f'{m["cz_eps_avg"]:.3f} | {ref:.3f} |')
        for label, p_var in (('250 steps per period', replace(best, steps_per_period=250)),
                             ('6 periods, average of periods 2–6', replace(best, periods=6)),
                             ('far wake cut at 12 c', replace(best, far_wake=12.0))):
            g_var = score_grid(cases, simulate_grid(cases, [chosen], p_var, jobs, cache,
                                                    progress))[chosen]
            m = mean_stats(list(g_var.values()))
            sc = selection(g_var, names)
            spread = max(spread, abs(sc - ref))
            lines.append(f'| {label} | {m["ct_eps_avg"]:.3f} | {m["cz_eps_avg"]:.3f} | '
                         f'{sc:.3f} |')
        lines += ['', f'The numerics move the selection score by up to {spread:.3f}: a '
                  'difference smaller than that is not a difference of the model.']
    if studies:
        lines += ['', '## Studies: variants scored beside the shipped model', '',
                  'Each variant changes one thing, with its constant measured or from '
                  'theory (never fitted to the 18 cases); LESP_c is chosen again on its '
                  'grid by the same rule, LOCO.  '
                  'Adopted only if it lowers the LOCO selection score by more than the '
                  'numerical spread above and does not raise the LOCO ε_avg of a '
                  'coefficient that then misses its goal.', '',
                  '| variant | its constant, from | LESP_c chosen | LOCO ε_avg Ct | '
                  'LOCO ε_avg Cz | LOCO score | off-grid Ct / Cz | verdict |',
                  '|---|---|---|---|---|---|---|---|']
        lm = mean_stats([s for _, s in loco.values()])
        om = mean_stats(list(off.values())) if off else {}
        base = StudyResult(Study('shipped', params, tuple(lesps)), chosen, lm['ct_eps_avg'],
                           lm['cz_eps_avg'], om.get('ct_eps_avg', math.nan),
                           om.get('cz_eps_avg', math.nan))
        for st in (base,) + tuple(evaluate_study(cases, offgrid, x, jobs, cache, progress)
                                  for x in studies):
            verdict = ('shipped' if st is base else
                       'adopted' if adopted(st, base, spread) else 'not adopted')
            lines.append(f'| {st.study.label} | {st.study.source or "—"} | {st.chosen:g} | '
                         f'{st.loco_ct:.3f} | {st.loco_cz:.3f} | {st.score:.3f} | '
                         f'{st.offgrid_ct:.3f} / {st.offgrid_cz:.3f} | {verdict} |')
    viscous = viscous_cases(viscous_dir, cases) if viscous_dir else {}
    chosen_runs = {n: runs[(n, chosen)] for n in names}
    if viscous:
        w = where_the_error_is(cases, chosen_runs, viscous, best)
        fr = w.pop('friction')
        lines += ['', '## Where the remaining error is (in-sample, 18-case means)', '',
                  'The model with one part of its force replaced by the resolved one (the '
                  'OpenFOAM runs\' force split into pressure and wall shear, '
                  '`reference/viscous`; C_N along e_n, C_T along e_t of the airfoil).', '',
                  '| model | ε_avg Ct | ε_avg Cz |', '|---|---|---|']
        for label, m in w.items():
            lines.append(f'| {label} | {m["ct_eps_avg"]:.3f} | {m["cz_eps_avg"]:.3f} |')
        lines += ['', 'Mean F̂x of the resolved wall shear '
                  f'{fr["resolved wall shear, mean F̂x"]:.4f} against the model\'s friction '
                  f'{fr["model friction, mean F̂x"]:.4f} (18-case means).']
    if disc:
        lines += ['', '## NPAM\'s momentum core against the resolved wake', '',
                  'Mean induced velocity on the actuator disc (the plunge line through the '
                  'pivot, z ∈ [−h0, h0]) over the averaged periods: the vortices\' against '
                  'momentum theory (eq. 2.76) from the same run\'s mean forces.', '',
                  '| case | F̄x | F̄z | u, wake | u, momentum | w, wake | w, momentum |',
                  '|---|---|---|---|---|---|---|']
        for c in cases:
            d = disc_velocity(c, best)
            lines.append(f'| {c.name} | {d["fx"]:.3f} | {d["fz"]:.3f} | {d["u_wake"]:.3f} | '
                         f'{d["u_mt"]:.3f} | {d["w_wake"]:.3f} | {d["w_mt"]:.3f} |')
    lines += ['', '## Per case, leave one case out', '']
    lines += _header('case', ' LESP_c chosen | extended LOCO ε_avg Ct / Cz |')
    for n in names:
        v, s = loco[n]
        e = comp[ext_label].get(n)
        ext = f' {e.ct.eps_avg:.3f} / {e.cz.eps_avg:.3f} |' if e else ' — |'
        lines.append(_row(n, s, f' {v:g} |{ext}'))
    if off:
        lines += ['', '## Off the grid (LESP_c chosen on the 18 grid cases)', '']
        lines += _header('run')
        for c in offgrid:
            lines.append(_row(c.name, off[c.name]))
        lines.append(_mean_row('mean', list(off.values())))
    os.makedirs(img_dir, exist_ok=True)
    series = {'NPAM Opt 2, E constant': {n: (s.ct_model, s.cz_model) for n, s in
                                         comp['NPAM Opt 2, E constant'].items()},
              'extended': {n: (s.ct_model, s.cz_model) for n, s in comp[ext_label].items()},
              f'vortex (LESP_c {chosen:g})': {
                  n: (-2.0 * runs[(n, chosen)][1], 2.0 * runs[(n, chosen)][2]) for n in names}}
    by = {c.name: c for c in cases}
    timed = {}
    for label, per in series.items():
        timed[label] = {}
        for n, (ct, cz) in per.items():
            t = (runs[(n, chosen)][0] if label.startswith('vortex') else by[n].t)
            timed[label][n] = (t, ct, cz)
    figs = plot_cases(cases, timed, img_dir, ('0002', '1003', '2000'))
    terms = {f'vortex (LESP_c {chosen:g})': timed[f'vortex (LESP_c {chosen:g})']}
    for label, r in abl_runs.items():
        terms[label] = {n: (t, ct_of(fx), cz_of(fz)) for (n, _), (t, fx, fz, _) in r.items()}
    for c in cases:
        if c.name == '1003':
            s = {'DNS (OpenFOAM)': (c.t, c.ct, c.cz)}
            s.update({label: per[c.name] for label, per in terms.items()})
            figs.append(plot_ct_cz(c.t, c.kin.period, s, h_hat=c.kin.plunge(c.t),
                                   path=os.path.join(img_dir, 'vortex_terms_1003.png'),
                                   title='Case 1003: what each part of the vortex model '
                                         'contributes', reference_label='DNS (OpenFOAM)'))
            figs.append(plot_wake(c, best, os.path.join(img_dir, 'vortex_wake_1003.png')))
    if viscous:
        flat = ({n: r for (n, _), r in abl_runs[FLAT].items()} if FLAT in abl_runs else None)
        figs.append(plot_chordwise([by[n] for n in ('0000', '0005', '2002') if n in by],
                                   chosen_runs, viscous, best,
                                   os.path.join(img_dir, 'vortex_chordwise.png'), flat))
    lines += ['', '## Figures', '']
    rel = os.path.relpath(img_dir, os.path.dirname(os.path.abspath(out_md)))
    lines += [f'![{os.path.basename(p)}]({rel}/{os.path.basename(p)})' for p in figs]
    Path(out_md).write_text('\n'.join(lines) + '\n', encoding='utf-8')
    loco_m = mean_stats([s for _, s in loco.values()])
    head = {'lesp_crit': chosen, 'loco_ct': loco_m['ct_eps_avg'],
            'loco_cz': loco_m['cz_eps_avg'],
            'in_sample_ct': mean_stats([grid[chosen][n] for n in names])['ct_eps_avg'],
            'in_sample_cz': mean_stats([grid[chosen][n] for n in names])['cz_eps_avg']}
    if off:
        om = mean_stats(list(off.values()))
        head.update(offgrid_ct=om['ct_eps_avg'], offgrid_cz=om['cz_eps_avg'])
    if constants_path is not None:
        head['constants_dropped'] = save_vortex(constants_path, best, {
            'generated_by': 'npam study vortex --write-constants',
            'reference': 'npam_ros OpenFOAM runs (docs/cfd.md), mesh level L0',
            'chosen_from': list(lesps), 'fitted_on': names,
            'rule': f'lowest mean eps_avg(Ct)/{GOALS[0]} + eps_avg(Cz)/{GOALS[1]}',
            'friction': friction_note or 'Blasius flat plate x friction factor',
            'scores': head})
    return head


def measured_studies(params: VortexParams, rest_a5, rest_a0) -> List[Study]:
    """The variants of the report, each with its constant measured at rest or from theory.

    ``rest_a5`` (at rest at 5°) gives the realised suction
    (:func:`measured_suction`) and the trailing-edge condition κ
    (:func:`measured_kutta`); the wall shear of ``rest_a0`` (at rest at 0°,
    :func:`viscous_file`) the friction factor of the skin friction alone.
    A model whose vortex cores keep their size is scored with the viscous
    core growth of theory.  Missing files leave their studies out.  A model
    that already realises a
    measured suction (``params.suction < 1``) is scored against the whole
    potential-flow suction instead; one with a thickness, against the flat
    plate.
    """
    out: List[Study] = []
    if params.thickness:
        out.append(Study(FLAT, replace(params, thickness=0.0), lesp_grid(params),
                         source='thickness 0: a flat plate'))
    local = replace(params, lesp_local=True)
    if params.lesp_local:
        out.append(Study('freestream LESP (cap LESP_c)', replace(params, lesp_local=False),
                         LESP_GRID, 'no constant (the criterion\'s reference speed U∞)'))
    else:
        out.append(Study('local-speed LESP (cap LESP_c × edge speed)', local, LOCAL_LESP_GRID,
                         'no constant (the criterion\'s reference speed)'))
    grid = lesp_grid(params)
    if params.diffusion == 0.0:
        out.append(Study('viscous core growth (Lamb–Oseen, diffusion 1)',
                         replace(params, diffusion=1.0), grid,
                         source=f'theory: δ² grows by 5.03 age/Re at Re = {params.reynolds:g}'))
    if params.suction < 1.0:
        out.append(Study('potential-flow suction (1)', replace(params, suction=1.0), grid,
                         source='suction 1: no viscous loss at the leading edge'))
    if rest_a5 and os.path.exists(rest_a5):
        kappa, _ = measured_kutta(rest_a5, params)
        src = f'{os.path.basename(str(rest_a5))}: '
        if params.suction == 1.0:
            su, _ = measured_suction(rest_a5, params)
            out.append(Study(f'realised suction {su:.3f}', replace(params, suction=su), grid,
                             source=src + 'drag at rest'))
            if not params.lesp_local:
                out.append(Study(f'local-speed LESP and realised suction {su:.3f}',
                                 replace(local, suction=su), LOCAL_LESP_GRID,
                                 src + 'drag at rest'))
        out.append(Study(f'relaxed trailing edge κ = {kappa:.3f}', replace(params, kutta=kappa),
                         grid, source=src + 'lift at rest / Kutta lift'))
    if rest_a0 and os.path.exists(viscous_file(rest_a0)):
        factor, _ = measured_friction(viscous_file(rest_a0), params.reynolds)
        out.append(Study(f'friction = wall shear alone ({factor:.3f} × Blasius)',
                         replace(params, friction=factor), grid,
                         source=f'{os.path.basename(str(rest_a0))}: viscous part at rest'))
    return out
