"""Per-sample cost of the estimator core against another revision, side by side.

The same measurement runs in this tree and in a detached ``git worktree`` of
``--baseline`` (default ``HEAD~1``), alternating rounds so that both see the
same machine load: ``EstimatorCore.add_plunge`` + ``add_pitch`` (pairing,
stream checks, the model's per-sample wrench, stroke tracking) over 1 s of
1 kHz samples of the bundled motion, after 0.3 s of warm-up (the nominal
update and, for the vortex model's table path, its table applied), for each
model and vortex path.  It
prints the best-of-rounds thread CPU µs per paired sample of each tree (CPU
time, so the VM's scheduling of other processes is not counted) and the ratio
current / baseline; this is how the cost of a change of the sample path
(e.g. the pitching moment) is judged.

Usage: ``python benchmarks/bench_wrench_cost.py [--baseline REV] [--rounds N]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
MODELS = (('npam', {}), ('extended', {}), ('vortex', {'vortex_path': 'table'}),
          ('vortex', {'vortex_path': 'march'}))

CHILD = r'''
import json, math, sys, time
from npam_ros.estimator import EstimatorConfig, EstimatorCore
model, extra = sys.argv[1], json.loads(sys.argv[2])
cfg = EstimatorConfig()
w = 2 * math.pi * cfg.nominal_frequency
def stream(i0, n):      # a rising plunge (no reversal: no stroke update), pitch at 3.74 Hz
    for i in range(i0, i0 + n):
        t = i * 1e-3
        yield (1_000_000_000_000 + i * 1_000_000, 0.01 + 0.02 * t, 0.02,
               cfg.nominal_theta_m + cfg.nominal_theta0 * math.sin(w * t + cfg.nominal_phi),
               cfg.nominal_theta0 * w * math.cos(w * t + cfg.nominal_phi))
try:
    config = EstimatorConfig(model=model, update_worker='inline', **extra)
except TypeError:
    print(json.dumps(None)); sys.exit(0)
core = EstimatorCore(config)
for ns, h, hd, th, thd in stream(0, 300):          # warm-up
    core.add_plunge(ns, h, hd); core.add_pitch(ns, th, thd)
best = math.inf
for r in range(5):
    rows = list(stream(300 + r * 1000, 1000))
    t0 = time.thread_time()          # CPU time of this thread: not the time descheduled
    for ns, h, hd, th, thd in rows:
        core.add_plunge(ns, h, hd); core.add_pitch(ns, th, thd)
    best = min(best, (time.thread_time() - t0) / len(rows))
assert core.wrenches == 5300, core.wrenches
print(json.dumps(best * 1e6))
'''


def measure(tree: Path, model: str, extra: dict) -> float:
    """Best µs per paired sample of ``model`` in the checkout ``tree`` (its own npam_ros)."""
    out = subprocess.run([sys.executable, '-c', CHILD, model, json.dumps(extra)], cwd=tree,
                         capture_output=True, text=True, check=True,
                         env=dict(os.environ, OPENBLAS_NUM_THREADS='1', PYTHONPATH=str(tree)))
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> None:
    """Alternate the measurement between this tree and the baseline; print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--baseline', default='HEAD~1', help='git revision to compare with')
    ap.add_argument('--rounds', type=int, default=3, help='alternating rounds per model')
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / 'baseline'
        subprocess.run(['git', '-C', str(REPO), 'worktree', 'add', '--detach', str(base),
                        a.baseline], check=True, capture_output=True)
        try:
            rev = subprocess.run(['git', '-C', str(base), 'rev-parse', '--short', 'HEAD'],
                                 capture_output=True, text=True).stdout.strip()
            print(f'baseline {a.baseline} ({rev}) vs this tree; best of {a.rounds} '
                  'alternating rounds, µs per paired sample (1 kHz, per-sample path)')
            for model, extra in MODELS:
                cur, old = [], []
                for r in range(a.rounds):     # alternate which tree goes first
                    pair = ((base, old), (REPO, cur))
                    for tree, out in (pair if r % 2 == 0 else pair[::-1]):
                        out.append(measure(tree, model, extra))
                name = model + (f' ({extra["vortex_path"]})' if extra else '')
                if None in old:
                    print(f'{name:18s} this tree {min(cur):7.2f} us; not in the baseline')
                    continue
                print(f'{name:18s} baseline {min(old):7.2f} us   this tree {min(cur):7.2f} us'
                      f'   ratio {min(cur) / min(old):.3f}')
        finally:
            subprocess.run(['git', '-C', str(REPO), 'worktree', 'remove', '--force',
                            str(base)], capture_output=True)


if __name__ == '__main__':
    main()
