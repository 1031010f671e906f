"""The vortex model marched step by step: cost per step and what bounding the wake costs.

Usage: ``python benchmarks/bench_vortex_march.py [--bounds 20,8] [--max-vortices 0,200]
[--merge 0,0.5]``

Prints, for the compiled marcher (:class:`npam_ros.models.vortex_march.CompiledMarcher`):

* the first-start cost: numba's compilation, or its load from the on-disk
  cache (:data:`~npam_ros.models.jit.CACHE_DIR`);
* for each wake bound (``far_wake`` in chords, ``max_vortices`` and the
  amalgamation distance ``merge_distance`` in chords): the
  thread CPU time per step (p50, p99, max; in-process, so scheduling jitter
  of the VM is not counted), the largest free-vortex count, and the mean
  ε_avg of Ct and Cz over the 18 grid cases and the three off-grid runs
  against our OpenFOAM data (shipped constants, 125 steps per period, four
  periods, phase average from the second), beside the shipped periodic
  ``simulate`` figures.

With ``--per-period N`` it also marches the 18 grid cases N periods with
the estimator's wake bound (``march_far_wake``, ``march_merge_distance``)
and prints the mean ε_avg of each single period from the second on, beside
the phase average of periods 2–4 (what the periodic table is built from):
how much a marched estimate varies from one period to the next.  With
``--single-bounds FAR:MERGE,...`` it does so for each of those wake bounds
instead, ``--realisations R`` times (the plunge scaled by 1 + r·1e-9, r = 0…R−1:
the wake is chaotic, so each is another realisation of the same flow), and
prints the mean, lowest and highest ε_avg of the single periods 4…N over the
realisations, with the CPU per step and the largest wake, and the same for
the single periods of the periodic model itself (``simulate``, its wake to
20 c, central differences): the periodic table's score is the average of
periods 2–4, not a single period.

With ``--same-phase P,...`` it also times the estimator's same-phase mean
over P periods (:class:`npam_ros.estimator.updates.SamePhaseMean`, what a
marched step adds with ``march_periods`` P) on a repeating motion, where every
earlier period is averaged in: p50 / p99 / max per step.

The real-time budget at 30 Hz flapping with 125 steps per period is
1/3750 s = 0.27 ms per step.
"""

import argparse
from dataclasses import replace
import json
import sys
import time

import numpy as np

from npam_ros.analysis.extended_fit import load_reference_cases, score
from npam_ros.core.conventions import thrust_coefficient, vertical_coefficient
from npam_ros.core.resources import OFFGRID_DIR, REFERENCE_DIR
from npam_ros.models.constants import DEFAULT_VORTEX, load_vortex
from npam_ros.models.vortex_march import CompiledMarcher, warm_up


def march(case, prm, periods, max_vortices=0, merge=0.0, times=None, scale=1.0):
    """March ``case`` ``periods`` periods on its harmonic states (ĥ times ``scale``).

    Returns (F̂x, F̂z, M̂) per step and the largest wake; the thread CPU time
    of each step is appended to ``times`` when given.
    """
    kin = case.kin
    n = prm.steps_per_period
    dt = kin.period / n
    t = np.arange(n * periods) * dt
    h, hd, th, thd = kin.plunge(t) * scale, kin.plunge_rate(t), kin.pitch(t), kin.pitch_rate(t)
    m = CompiledMarcher(prm, case.pivot, kin.beta, dt, max_vortices=max_vortices or None,
                        merge_distance=merge or None)
    out, nv = np.empty((t.size, 3)), 0
    for i in range(t.size):
        a = time.thread_time_ns()
        out[i] = m.step(t[i], h[i], hd[i], th[i], thd[i])
        if times is not None:
            times.append(time.thread_time_ns() - a)
        nv = max(nv, m.nv)
    return out, nv


def eps_of_period(case, prm, one):
    """(Ct, Cz) ε_avg of one period of (F̂x, F̂z[, M̂]) rows against ``case``."""
    s = score(case, case.kin.period_samples(prm.steps_per_period),
              thrust_coefficient(one[:, 0]), vertical_coefficient(one[:, 1]))
    return s.ct.eps_avg, s.cz.eps_avg


def run(case, prm, max_vortices, merge, times):
    """One case marched on its harmonic states; its (Ct, Cz) ε_avg and largest wake."""
    n = prm.steps_per_period
    out, nv = march(case, prm, prm.periods, max_vortices, merge, times)
    return eps_of_period(case, prm, out[prm.average_from * n:].reshape(-1, n, 3).mean(axis=0)), nv


def per_period(cases, prm, merge, n_periods):
    """Mean (Ct, Cz) ε_avg over ``cases`` of each single period 2..N, and of the 2–4 average."""
    single, avg = [], []
    for case in cases:
        out, _ = march(case, prm, n_periods, merge=merge)
        per = out.reshape(n_periods, prm.steps_per_period, 3)
        single.append([eps_of_period(case, prm, per[k]) for k in range(1, n_periods)])
        avg.append(eps_of_period(case, prm, per[1:4].mean(axis=0)))
    return np.mean(single, axis=0), np.mean(avg, axis=0)


def single_periods(cases, prm, bounds, n_periods, realisations):
    """Per wake bound ``(far_wake, merge)``: the single periods 4..N over realisations.

    Returns ``{bound: (mean, low, high) of ε_avg (Ct, Cz), CPU p50 and p99 per step [ms],
    largest wake}``; each realisation scales ĥ by ``1 + r·1e-9``.
    """
    out = {}
    for fw, md in bounds:
        p = replace(prm, far_wake=fw)
        eps, times, nv = [], [], 0
        for r in range(realisations):
            per_case = []
            for case in cases:
                run_, n = march(case, p, n_periods, merge=md, times=times, scale=1.0 + r * 1e-9)
                nv = max(nv, n)
                per = run_.reshape(n_periods, p.steps_per_period, 3)
                per_case.append([eps_of_period(case, p, per[k]) for k in range(3, n_periods)])
            eps.append(np.mean(per_case, axis=0))       # (periods 4..N, 2) over the cases
        ms = np.array(times) * 1e-6
        out[(fw, md)] = spread(eps) + (np.percentile(ms, 50), np.percentile(ms, 99), nv)
    return out


def spread(eps):
    """``(mean, lowest, highest)`` (Ct, Cz) of per-realisation, per-period ε_avg rows."""
    e = np.array(eps)
    return e.mean(axis=(0, 1)), e.min(axis=(0, 1)), e.max(axis=(0, 1))


def simulate_single_periods(cases, prm, n_periods, realisations):
    """:func:`single_periods` of the periodic model itself (``simulate``, as shipped).

    The same realisations and periods, from ``vortex.simulate`` (the wake to
    ``far_wake``, no merging, central differences): what a single period of
    the model scores, against which the marched path's single periods stand.
    Returns ``(mean, low, high)`` of ε_avg (Ct, Cz).
    """
    from npam_ros.models.vortex import simulate
    n, eps = prm.steps_per_period, []
    for r in range(realisations):
        per_case = []
        for case in cases:
            kin = replace(case.kin, h0=case.kin.h0 * (1.0 + r * 1e-9))
            res = simulate(kin, replace(prm, periods=n_periods), case.pivot)
            one = np.column_stack([res.fx, res.fz])[:n_periods * n].reshape(n_periods, n, 2)
            per_case.append([eps_of_period(case, prm, one[j]) for j in range(3, n_periods)])
        eps.append(np.mean(per_case, axis=0))
    return spread(eps)


def same_phase_cost(periods: int, steps: int = 125):
    """Wall time per :meth:`SamePhaseMean.add` [ms] on a harmonic motion: p50, p99, max, used."""
    import math
    from npam_ros.estimator.updates import SamePhaseMean
    period = 2 * math.pi / 1.41
    comb, times = SamePhaseMean(periods, 0.02), []
    for j in range((periods + 4) * steps):
        t = j * period / steps
        x = (math.sin(1.41 * t), 1.41 * math.cos(1.41 * t), 0.5 * math.cos(1.41 * t),
             -0.7 * math.sin(1.41 * t))
        t0 = time.perf_counter_ns()
        comb.add(t, x, (x[0], x[2]), period, (1.0, 1.41, 0.5, 0.7))
        times.append(time.perf_counter_ns() - t0)
    ms = np.array(times[periods * steps:]) * 1e-6   # once every period is averaged in
    return np.percentile(ms, 50), np.percentile(ms, 99), ms.max(), comb.used


def main() -> int:
    """Print the figures."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--bounds', default='20,8', help='far_wake values [chords]')
    p.add_argument('--max-vortices', default='0', help='max_vortices values (0 = none)')
    p.add_argument('--merge', default='0,0.5', help='merge_distance values [chords] (0 = none)')
    p.add_argument('--per-period', type=int, default=0, metavar='N',
                   help='also score each single period 2..N of a march of N periods (N >= 4)')
    p.add_argument('--single-bounds', default='', metavar='FAR:MERGE,...',
                   help='with --per-period: score single periods for these wake bounds')
    p.add_argument('--realisations', type=int, default=1,
                   help='with --single-bounds: realisations of each (>= 1)')
    p.add_argument('--same-phase', default='', metavar='P,...',
                   help='also time the same-phase mean over P periods per step')
    a = p.parse_args()
    print(f'first start (compile or cache load): {warm_up():.2f} s')
    for periods in (int(v) for v in a.same_phase.split(',') if v):
        p50, p99, top, used = same_phase_cost(periods)
        print(f'same-phase mean over {periods} period(s) ({used} averaged): {p50:.4f} / '
              f'{p99:.4f} / {top:.4f} ms per step p50 / p99 / max')
    shipped = load_vortex()
    cases = load_reference_cases(REFERENCE_DIR)
    off = load_reference_cases(OFFGRID_DIR, names=())
    print('| far_wake [c] | max_vortices | merge_distance [c] | CPU per step p50 / p99 / max '
          '[ms] | vortices | grid Ct / Cz | off-grid Ct / Cz |')
    print('|---|---|---|---|---|---|---|')
    configs = [(float(fw), int(mv), float(md)) for fw in a.bounds.split(',')
               for mv in a.max_vortices.split(',') for md in a.merge.split(',')]
    for fw, mv, md in configs:
        prm = replace(shipped, far_wake=fw)
        times, grid, offg, nv = [], [], [], 0
        for c in cases + off:
            s, n = run(c, prm, mv, md, times)
            (offg if c in off else grid).append(s)
            nv = max(nv, n)
        ms = np.array(times) * 1e-6
        g, o = np.mean(grid, axis=0), np.mean(offg, axis=0)
        print(f'| {fw:g} | {mv or "–"} | {md or "–"} | {np.percentile(ms, 50):.3f} / '
              f'{np.percentile(ms, 99):.3f} / {ms.max():.3f} | {nv} | {g[0]:.3f} / '
              f'{g[1]:.3f} | {o[0]:.3f} / {o[1]:.3f} |', flush=True)
    if a.per_period >= 4 and a.single_bounds:
        bounds = [tuple(float(v) for v in b.split(':')) for b in a.single_bounds.split(',')]
        res = single_periods(cases, shipped, bounds, a.per_period, max(a.realisations, 1))
        print(f'\nsingle periods 4-{a.per_period} of {max(a.realisations, 1)} realisation(s) '
              f'(18 grid cases, {shipped.steps_per_period} steps per period): mean [lowest, '
              'highest] of the mean ε_avg over the cases')
        print('| far_wake [c] | merge_distance [c] | ε_avg Ct | ε_avg Cz | CPU per step p50 / '
              'p99 [ms] | vortices |')
        print('|---|---|---|---|---|---|')
        for (fw, md), (mean, lo, hi, p50, p99, nv) in res.items():
            print(f'| {fw:g} | {md:g} | {mean[0]:.3f} [{lo[0]:.3f}, {hi[0]:.3f}] | '
                  f'{mean[1]:.3f} [{lo[1]:.3f}, {hi[1]:.3f}] | {p50:.3f} / {p99:.3f} | {nv} |',
                  flush=True)
        mean, lo, hi = simulate_single_periods(cases, shipped, a.per_period,
                                               max(a.realisations, 1))
        print(f'| simulate: {shipped.far_wake:g} | – | {mean[0]:.3f} [{lo[0]:.3f}, {hi[0]:.3f}] | '
              f'{mean[1]:.3f} [{lo[1]:.3f}, {hi[1]:.3f}] | – | – |')
    elif a.per_period >= 4:
        from npam_ros.estimator.parameters import SPECS
        fw, md = SPECS['march_far_wake'].default, SPECS['march_merge_distance'].default
        single, avg = per_period(cases, replace(shipped, far_wake=fw), md, a.per_period)
        print(f'\nsingle periods of a {a.per_period}-period march (far_wake {fw:g}, merge '
              f'{md:g}; 18 grid cases, {shipped.steps_per_period} steps per period):')
        print('| period | ' + ' | '.join(str(k + 2) for k in range(len(single))) +
              ' | average of 2–4 |')
        print('|---|' + '---|' * (len(single) + 1))
        for j, name in enumerate(('ε_avg Ct', 'ε_avg Cz')):
            print(f'| {name} | ' + ' | '.join(f'{v:.3f}' for v in single[:, j]) +
                  f' | {avg[j]:.3f} |')
    with open(DEFAULT_VORTEX, encoding='utf-8') as f:
        ref = json.load(f)['provenance']['scores']
    print(f'shipped periodic simulate (central differences, far_wake 20): grid '
          f'{ref["in_sample_ct"]:.3f} / {ref["in_sample_cz"]:.3f}, off-grid '
          f'{ref["offgrid_ct"]:.3f} / {ref["offgrid_cz"]:.3f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
