"""Import cost of a module in a fresh interpreter: wall time and modules loaded.

Usage: ``python benchmarks/bench_import.py [MODULE ...] [--repeat N]``
(default: the estimator node's module).  Prints, per module, the median
wall time of ``import MODULE`` over N fresh interpreters, the number of
modules it loaded in all and of ``npam_ros`` modules, and whether any of
the off-board packages (analysis, cfd, matplotlib, scipy.signal) came in.
"""

import argparse
import json
import statistics
import subprocess
import sys

PROBE = r'''
import sys, time, json
t0 = time.perf_counter()
import importlib
importlib.import_module(sys.argv[1])
dt = time.perf_counter() - t0
mods = sorted(sys.modules)
print(json.dumps({"seconds": dt, "modules": len(mods),
                  "npam": [m for m in mods if m == "npam_ros" or m.startswith("npam_ros.")],
                  "offboard": [m for m in mods if m.split(".")[0] == "matplotlib"
                               or m == "scipy.signal" or m.startswith("npam_ros.analysis")
                               or m.startswith("npam_ros.cfd")]}))
'''

DEFAULT = 'npam_ros.ros.estimator'


def measure(module: str, repeat: int) -> dict:
    """Median import time [s] of ``module`` over ``repeat`` fresh interpreters, and its modules."""
    runs = []
    for _ in range(repeat):
        out = subprocess.run([sys.executable, '-c', PROBE, module], check=True,
                             capture_output=True, text=True).stdout
        runs.append(json.loads(out))
    last = runs[-1]
    return {'module': module, 'median_s': statistics.median(r['seconds'] for r in runs),
            'modules': last['modules'], 'npam_modules': len(last['npam']),
            'offboard': last['offboard'], 'npam': last['npam']}


def main() -> int:
    """Print the figures of every module asked for."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('modules', nargs='*', default=[DEFAULT])
    p.add_argument('--repeat', type=int, default=7)
    p.add_argument('--list', action='store_true', help='also list the npam_ros modules')
    args = p.parse_args()
    for m in args.modules:
        r = measure(m, args.repeat)
        print(f'{m}: import {r["median_s"] * 1e3:.0f} ms (median of {args.repeat}), '
              f'{r["modules"]} modules loaded, {r["npam_modules"]} of npam_ros, '
              f'off-board: {", ".join(r["offboard"][:6]) or "none"}'
              + (f' (+{len(r["offboard"]) - 6} more)' if len(r['offboard']) > 6 else ''))
        if args.list:
            print('  ' + ' '.join(r['npam']))
    return 0


if __name__ == '__main__':
    sys.exit(main())
