#!/usr/bin/env python3
"""The vortex model's wake sums: the compiled loop against the numpy formula, side by side.

:func:`npam_ros.models.vortex.blob_velocity` sums the Vatistas blobs in one
numba-compiled loop.  This benchmark runs :func:`~npam_ros.models.vortex.simulate`
for thesis case 1003 with the shipped constants (a periodic table's
simulation: 4 periods × 125 steps) with that loop and with the same formula
written as numpy outer-product arrays (``numpy_blob_velocity`` below, the
reference), alternating the two ``--repeat`` times, and prints per variant the
median wall time, the user and kernel CPU of the process (``resource``), the
page faults, and how far apart their F̂z histories are: equal to round-off at
first, the difference grows about tenfold every 25 steps (the point-vortex
wake amplifies round-off), so by the last period the two differ by about 1e-3,
more where a vortex passes near the plate.  Usage::

    python benchmarks/bench_vortex_kernel.py [--repeat 3]
"""

import argparse
from contextlib import contextmanager
import math
import resource
import statistics
import time

import numpy as np

from npam_ros.models import vortex
from npam_ros.models.cases import thesis_case
from npam_ros.models.constants import load_vortex


def numpy_blob_velocity(targets, sources, gamma, delta):
    """``blob_velocity``'s formula as numpy arrays of every target-source pair."""
    gamma = np.asarray(gamma, dtype=float)
    if sources.size == 0:
        return np.zeros(targets.shape + gamma.shape[1:], dtype=complex)
    dx = np.subtract.outer(targets.real, sources.real)
    dz = np.subtract.outer(targets.imag, sources.imag)
    k = 0.5 / math.pi / np.sqrt((dx * dx + dz * dz) ** 2 + np.asarray(delta, dtype=float) ** 4)
    return (dz * k) @ gamma - 1j * ((dx * k) @ gamma)


@contextmanager
def kernel(fn):
    """``vortex.blob_velocity`` replaced by ``fn`` inside the block."""
    kept = vortex.blob_velocity
    vortex.blob_velocity = fn
    try:
        yield
    finally:
        vortex.blob_velocity = kept


def timed(fn):
    """(result, wall s, user s, kernel s, page faults) of ``fn()``."""
    r0, t0 = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
    out = fn()
    t1, r1 = time.perf_counter(), resource.getrusage(resource.RUSAGE_SELF)
    return (out, t1 - t0, r1.ru_utime - r0.ru_utime, r1.ru_stime - r0.ru_stime,
            (r1.ru_minflt + r1.ru_majflt) - (r0.ru_minflt + r0.ru_majflt))


def main() -> None:
    """Run both variants alternately and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--repeat', type=int, default=3)
    a = ap.parse_args()
    kin, prm = thesis_case('1003').kinematics, load_vortex()
    print(f'first use of the compiled loop (compile or cache load): {vortex.warm_up():.2f} s')
    variants = {'compiled loop': vortex.blob_velocity, 'numpy arrays': numpy_blob_velocity}
    rows = {name: [] for name in variants}
    runs = {}
    for _ in range(a.repeat):
        for name, fn in variants.items():
            with kernel(fn):
                runs[name], *figures = timed(lambda: vortex.simulate(kin, prm))
            rows[name].append(figures)
    most = int(runs['compiled loop'].n_vortices.max())
    print(f'simulate, case 1003, {prm.periods} periods x {prm.steps_per_period} steps, '
          f'{most} free vortices at most; median of {a.repeat}:')
    print(f'{"variant":<15} {"wall s":>8} {"user s":>8} {"kernel s":>9} {"page faults":>12}')
    for name, r in rows.items():
        med = [statistics.median(col) for col in zip(*r)]
        print(f'{name:<15} {med[0]:8.2f} {med[1]:8.2f} {med[2]:9.2f} {med[3]:12.0f}')
    ratio = (statistics.median(r[0] for r in rows['numpy arrays'])
             / statistics.median(r[0] for r in rows['compiled loop']))
    c, n = runs['compiled loop'], runs['numpy arrays']
    d = np.abs(c.fz - n.fz)
    grown = np.flatnonzero(d > 1e-6)
    print(f'wall-time ratio numpy / compiled: {ratio:.2f}')
    print(f'F̂z of the two: equal to {d[:50].max():.0e} over the first 50 steps, past 1e-6 from '
          f'step {grown[0] if grown.size else "-"}; over the last period mean |ΔF̂z| '
          f'{d[-prm.steps_per_period:].mean():.1e}, largest {d.max():.2f} '
          f'(max |F̂z| {np.abs(n.fz).max():.2f})')


if __name__ == '__main__':
    main()
