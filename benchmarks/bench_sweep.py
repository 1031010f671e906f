"""Wall time of a mini CFD sweep on 1 and 2 Dask workers, and the engine's overhead per case.

Runs the two-case mini sweep of ``test/test_sweep_openfoam.py`` (S mesh,
NACA 0009, Re 2000, ``--steps`` time steps per case) through
:func:`npam_ros.cfd.engine.run_cases` on a fresh ``LocalCluster`` of 1 and
of 2 workers (fresh run directories each time) and prints

* the cluster's start-up time and the sweep's wall time on each,
* the ratio ``wall(1 worker) / wall(2 workers)`` (2 on two idle cores),
* the scheduling overhead per case: the 1-worker wall time minus the time
  the tasks themselves took on the worker, over the cases; and the round
  trip of an empty Dask task for scale (``--rounds`` of both sizes in
  alternating order, the median round of each shown);
* the engine's own CPU per minute of a running case (client, scheduler and
  2 workers, while each worker's task waits as a pimpleFoam's does) with
  Dask's default configuration and with :data:`npam_ros.cfd.engine.QUIET_CONFIG`
  (``--idle-seconds``): CPU the solvers on the same cores do not get.

Needs OpenFOAM (``pimpleFoam``).  ``--json FILE`` also writes the numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time

from npam_ros.cfd import engine as E
from npam_ros.cfd.sweep import load_sweep

MINI = """name: bench
output: out
section: NACA 0009
reynolds: 2000
mesh: S
periods: {periods}
checkpoints_per_period: 50
samples: 1500
cases:
  - {{name: a, k: 1.41, h0: 1.0, theta0_deg: 30, theta_m_deg: 10, phi_deg: 90}}
  - {{name: b, k: 1.41, h0: 0.5, theta0_deg: 20, theta_m_deg: 0, phi_deg: 70}}
"""
STEPS_PER_PERIOD_S = 1500
"""Time steps per period of the S mesh at k = 1.41."""


def _noop(x):
    return x


def run(workers: int, steps: int, root: str) -> dict:
    """One mini sweep on a fresh cluster of ``workers``: start-up, wall and task times [s]."""
    work = os.path.join(root, f'w{workers}')
    os.makedirs(work, exist_ok=True)
    os.environ['NPAM_RUNS'] = os.path.join(work, 'runs')
    path = os.path.join(work, 'mini.yaml')
    with open(path, 'w') as fh:
        fh.write(MINI.format(periods=steps / STEPS_PER_PERIOD_S))
    sweep = load_sweep(path)
    tasks = E.tasks_for((c.cfg, stem) for c, stem in sweep.stems())
    t0 = time.perf_counter()
    with E.open_client(workers, dashboard=':0') as client:
        t1 = time.perf_counter()
        futures = [client.submit(E.case_task, t.cfg, sweep.samples, pure=False) for t in tasks]
        results = client.gather(futures)
        t2 = time.perf_counter()
        for t, r in zip(tasks, results):
            E.write_result(t.stem, r['files'])
        t3 = time.perf_counter()
        rtts = []
        for i in range(50):
            s = time.perf_counter()
            client.submit(_noop, i, pure=False).result()
            rtts.append(time.perf_counter() - s)
    return {'workers': workers, 'startup_s': t1 - t0, 'wall_s': t3 - t1,
            'task_s': [r['task_s'] for r in results], 'gather_s': t2 - t1,
            'noop_rtt_ms': 1000.0 * sorted(rtts)[len(rtts) // 2]}


def _wait(seconds: float) -> float:
    time.sleep(seconds)
    return seconds


def engine_cpu_per_minute(quiet: bool, seconds: float) -> float:
    """CPU seconds per minute of this process and its cluster while 2 tasks wait ``seconds``."""
    import dask
    from distributed import Client, LocalCluster
    import psutil
    with dask.config.set(E.QUIET_CONFIG if quiet else {}):
        with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=':0') as cl, \
                Client(cl) as client:
            futures = [client.submit(_wait, seconds + 10.0, pure=False) for _ in range(2)]
            time.sleep(5.0)
            me = psutil.Process()
            procs = [me] + me.children(recursive=True)
            t0 = {p.pid: sum(p.cpu_times()[:2]) for p in procs}
            time.sleep(seconds)
            cpu = sum(sum(p.cpu_times()[:2]) - t0[p.pid] for p in procs)
            client.cancel(futures)
    return 60.0 * cpu / seconds


def main(argv=None) -> int:
    """Run the benchmark and print its figures."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--steps', type=int, default=300, help='time steps per case (default 300)')
    p.add_argument('--json', help='also write the figures here')
    p.add_argument('--rounds', type=int, default=2,
                   help='rounds of both cluster sizes, alternating their order (default 2); '
                   'the median round of each is printed')
    p.add_argument('--idle-seconds', type=float, default=30.0,
                   help="window of the engine's CPU measurement (default 30 s)")
    a = p.parse_args(argv)
    if shutil.which('pimpleFoam') is None:
        print('pimpleFoam not on PATH: nothing to measure')
        return 1
    os.environ.setdefault('WM_PROJECT_DIR', '/usr/share/openfoam')
    root = tempfile.mkdtemp(prefix='npam_bench_sweep_')
    runs = {1: [], 2: []}
    try:
        for r in range(a.rounds):                    # alternate: 1, 2 | 2, 1 | ...
            for workers in ((1, 2) if r % 2 == 0 else (2, 1)):
                runs[workers].append(run(workers, a.steps, os.path.join(root, str(r))))
    finally:
        shutil.rmtree(root, ignore_errors=True)
    one, two = (sorted(runs[w], key=lambda x: x['wall_s'])[(len(runs[w]) - 1) // 2]
                for w in (1, 2))                     # the median round of each
    overhead = (one['wall_s'] - sum(one['task_s'])) / len(one['task_s'])
    idle_default = engine_cpu_per_minute(False, a.idle_seconds)
    idle_quiet = engine_cpu_per_minute(True, a.idle_seconds)
    load = os.getloadavg()[0]
    out = {'steps_per_case': a.steps, 'cases': 2, 'one_worker': one, 'two_workers': two,
           'ratio': one['wall_s'] / two['wall_s'], 'overhead_per_case_s': overhead,
           'engine_cpu_s_per_min_default': idle_default,
           'engine_cpu_s_per_min_quiet': idle_quiet, 'load_average_1min': load}
    print(f'mini sweep: 2 cases x {a.steps} steps, S mesh (1536 cells), load average {load:.1f}')
    for r in (one, two):
        print(f"  {r['workers']} worker(s): cluster start {r['startup_s']:.1f} s, sweep "
              f"{r['wall_s']:.2f} s (tasks {', '.join(f'{x:.2f}' for x in r['task_s'])} s), "
              f"empty task round trip {r['noop_rtt_ms']:.1f} ms")
    print(f"  ratio 1 / 2 workers: {out['ratio']:.2f}")
    print(f'  scheduling overhead per case (1 worker: wall - task time): {overhead:.3f} s')
    print(f"  engine CPU while 2 cases run (client + scheduler + 2 workers): "
          f"{idle_default:.2f} s per minute with Dask's defaults, {idle_quiet:.2f} with "
          f"QUIET_CONFIG")
    if a.json:
        with open(a.json, 'w') as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == '__main__':
    sys.exit(main())
