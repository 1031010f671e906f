#!/usr/bin/env python3
"""Benchmark of the NPAM model library (prints figures; asserts nothing).

Reports, for every thesis case at 2000 samples per period:
µs per period for Option 1 and Option 2 (both E models) and µs per
single-sample force evaluation (scalar fast path and 1-element numpy path).
Targets (issue "The NPAM model library"): Option 2 <= 1000 µs per period
(the thesis's MATLAB took 2.9 s), single sample <= 20 µs.

    python benchmarks/bench_model.py [--repeat 20] [--cases 0002 1003 2000]
"""

import argparse
import statistics
import time

from npam_ros.models.cases import CASE_NAMES, thesis_case
from npam_ros.models.npam import option1, option2


def best_us(fn, repeat: int, number: int = 1) -> float:
    """Best-of-``repeat`` wall time of ``number`` calls, in µs per call."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return min(times) * 1e6


def main() -> None:
    """Run the benchmark and print a table."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--repeat', type=int, default=20)
    p.add_argument('--samples', type=int, default=2000)
    p.add_argument('--cases', nargs='*', default=list(CASE_NAMES))
    a = p.parse_args()
    print(f'{"case":6} {"E model":10} {"opt1 us":>9} {"opt2 us":>9} {"iters":>5} '
          f'{"sample us":>9} {"np1 us":>8}')
    o1s, o2s, s1s, its = [], [], [], []
    for name in a.cases:
        case = thesis_case(name)
        kin, c = case.kinematics, case.coefficients
        for e in ('constant', 'parabolic'):
            r2 = option2(kin, c, e, n=a.samples)
            means = (r2.mean_fx, r2.mean_fz)
            o1 = best_us(lambda: option1(kin, c, means, e, a.samples), a.repeat)
            o2 = best_us(lambda: option2(kin, c, e, n=a.samples), a.repeat)
            s1 = best_us(lambda: r2.state.force_scalar(0.7, 0.3), a.repeat, 2000)
            v1 = best_us(lambda: r2.state.force(0.7, 0.3), a.repeat, 200)
            o1s.append(o1)
            o2s.append(o2)
            s1s.append(s1)
            its.append(r2.iterations)
            print(f'{name:6} {e:10} {o1:9.0f} {o2:9.0f} {r2.iterations:5d} {s1:9.2f} {v1:8.1f}')
    print(f'\nmedian over {len(o2s)} runs: Option 1 {statistics.median(o1s):.0f} us/period, '
          f'Option 2 {statistics.median(o2s):.0f} us/period (max {max(o2s):.0f}), '
          f'single sample {statistics.median(s1s):.2f} us '
          f'({a.samples} samples per period); Option 2 {statistics.mean(its):.1f} iterations '
          'on average')
    print('targets: Option 2 <= 1000 us/period, single sample <= 20 us')


if __name__ == '__main__':
    main()
