"""pimpleFoam's cost in the environment a sweep task gives it, against a Dask worker's own.

A Dask nanny starts its workers with ``MALLOC_TRIM_THRESHOLD_=65536``;
:func:`npam_ros.cfd.queue.solver_environment` removes it before pimpleFoam
starts.  This script writes one L0 case (case 1003's motion, NACA 0009 at
Re 2000 as the second wing's sweep) and runs the same ``--steps`` time steps
from rest in both environments, alternating ``--rounds`` times, and prints
per run: wall time, the solver's user and kernel CPU, and its minor page
faults (from ``getrusage`` of the child).

Needs OpenFOAM (``pimpleFoam``).
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time

from npam_ros.cfd import queue as Q
from npam_ros.cfd.case import case_kinematics, CaseConfig, write_case

NANNY_VALUE = '65536'
"""What ``distributed.nanny`` sets ``MALLOC_TRIM_THRESHOLD_`` to in its workers."""


def _run(case_dir: str, env: dict) -> dict:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    with open(os.path.join(case_dir, 'log'), 'w') as log:
        subprocess.run(['pimpleFoam', '-case', case_dir], stdout=log, stderr=subprocess.STDOUT,
                       env=env, check=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return {'wall_s': wall, 'user_s': after.ru_utime - before.ru_utime,
            'sys_s': after.ru_stime - before.ru_stime,
            'minor_faults': after.ru_minflt - before.ru_minflt}


def main(argv=None) -> int:
    """Run the benchmark and print its figures."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--steps', type=int, default=300, help='time steps per run (default 300)')
    p.add_argument('--rounds', type=int, default=2, help='alternating rounds (default 2)')
    a = p.parse_args(argv)
    if shutil.which('pimpleFoam') is None:
        print('pimpleFoam not on PATH: nothing to measure')
        return 1
    root = tempfile.mkdtemp(prefix='npam_bench_solver_env_')
    try:
        probe = CaseConfig('1003', 'L0', 1, thickness=0.09, reynolds=2000,
                           motion=case_kinematics('1003'))
        cfg = CaseConfig('1003', 'L0', a.steps / probe.n_steps_period, thickness=0.09,
                         reynolds=2000, motion=case_kinematics('1003'))
        envs = {'task (solver_environment)': Q.solver_environment(os.environ),
                f'worker (MALLOC_TRIM_THRESHOLD_={NANNY_VALUE})':
                    dict(Q.solver_environment(os.environ), MALLOC_TRIM_THRESHOLD_=NANNY_VALUE)}
        rows = {name: [] for name in envs}
        for r in range(a.rounds):
            for name, env in envs.items():
                case = write_case(cfg, os.path.join(root, f'{r}-{len(rows[name])}-{name[:4]}'))
                rows[name].append(_run(case, env))
    finally:
        shutil.rmtree(root, ignore_errors=True)
    print(f'pimpleFoam, L0 ({a.steps} steps of case 1003, NACA 0009, Re 2000), '
          f'load average {os.getloadavg()[0]:.1f}')
    for name, runs in rows.items():
        for run in runs:
            print(f"  {name}: wall {run['wall_s']:.2f} s, user {run['user_s']:.2f} s, "
                  f"kernel {run['sys_s']:.2f} s, minor faults {run['minor_faults']}")
    mean = {n: sum(r['wall_s'] for r in runs) / len(runs) for n, runs in rows.items()}
    task, worker = mean.values()
    print(f'  wall time ratio worker / task environment: {worker / task:.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
