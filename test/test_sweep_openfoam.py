"""The sweep engine end to end on real pimpleFoam runs: a Dask LocalCluster of two workers.

A mini sweep (S mesh, two cases, a few hundred steps at most) through
:func:`npam_ros.cfd.engine.run_cases`; one test kills the worker running a
case mid-run and checks that the case is retried, resumed from its last
complete time directory and that its force history has every time step.
"""

import json
import os
import signal
import time

import numpy as np
import pytest

from npam_ros.cfd import engine as E
from npam_ros.cfd import postprocess as pp
from npam_ros.cfd import queue as Q
from npam_ros.cfd.sweep import load_sweep
from npam_ros.io.force_history import read_force_history

pytestmark = [pytest.mark.openfoam, pytest.mark.slow]

MINI = """name: mini
output: out
section: NACA 0009
reynolds: 2000
mesh: S
periods: {periods}
checkpoints_per_period: {checkpoints}
samples: 1500
cases:
  - {{name: a, k: 1.41, h0: 1.0, theta0_deg: 30, theta_m_deg: 10, phi_deg: 90}}
  - {{name: b, k: 1.41, h0: 0.5, theta0_deg: 20, theta_m_deg: 0, phi_deg: 70}}
"""


def mini_sweep(tmp_path, periods=0.02, checkpoints=150):
    """The two-case sweep file (S mesh: 1500 steps per period) and its loaded form."""
    path = tmp_path / 'mini.yaml'
    path.write_text(MINI.format(periods=periods, checkpoints=checkpoints))
    return load_sweep(str(path))


@pytest.fixture
def env(tmp_path, monkeypatch):
    monkeypatch.setenv('NPAM_RUNS', str(tmp_path / 'runs'))
    monkeypatch.setenv('WM_PROJECT_DIR', os.environ.get('WM_PROJECT_DIR', '/usr/share/openfoam'))
    return tmp_path


def _complete_history(cfg, csv):
    """The CSV has every step from dt to the end time, once, in order (stride 1)."""
    hist = read_force_history(csv)
    n = int(round(cfg.end_time / cfg.dt))
    np.testing.assert_allclose(hist.t_hat, cfg.dt * np.arange(1, n + 1), rtol=2e-6)  # 6 digits
    assert np.all(np.isfinite(hist.fx_hat)) and np.all(np.isfinite(hist.fz_hat))
    return hist


def test_two_workers_run_a_mini_sweep_end_to_end(env):
    sweep = mini_sweep(env)
    tasks = E.tasks_for((c.cfg, stem) for c, stem in sweep.stems())
    with E.open_client(2, dashboard=':0') as client:
        assert len(client.scheduler_info()['workers']) == 2
        status = E.run_cases(tasks, client, sweep.samples, progress=False)
        assert status == {t.label: 'finished' for t in tasks}
        assert E.run_cases(tasks, client, sweep.samples, progress=False) == {
            t.label: 'skipped' for t in tasks}
    for case, stem in sweep.stems():
        _complete_history(case.cfg, stem + '.csv')
        assert os.path.isfile(os.path.join(os.path.dirname(stem), 'viscous', case.name + '.csv'))
        info = json.loads(open(stem + '.json').read())
        assert info['section'] == 'NACA 0009' and info['reynolds'] == 2000.0
        assert info['mesh_cells'] == 1536 and info['segments'][0]['host']


def _worker_of(client, key):
    """Address of the worker processing ``key`` (None while it waits)."""
    for addr, keys in client.processing().items():
        if key in keys:
            return addr
    return None


def test_a_killed_worker_loses_nothing(env):
    """SIGKILL the worker running case a after its first restart write: the scheduler runs the
    task again, it resumes from that write (a second segment starting there), and both cases end
    with every time step; the killed worker's pimpleFoam died with it."""
    sweep = mini_sweep(env, periods=0.2, checkpoints=50)      # 300 steps, a write every 30
    tasks = E.tasks_for((c.cfg, stem) for c, stem in sweep.stems())
    a = tasks[0]
    with E.open_client(2, dashboard=':0') as client:
        fut = client.submit(E.case_task, a.cfg, sweep.samples, pure=False, key='case-a')
        other = client.submit(E.case_task, tasks[1].cfg, sweep.samples, pure=False,
                              key='case-b')
        cdir = Q.run_dir(a.cfg)
        deadline = time.time() + 120
        while Q.latest_time(cdir) <= 0.0 and time.time() < deadline and not fut.done():
            time.sleep(0.05)
        t_kill = Q.latest_time(cdir)
        assert 0.0 < t_kill < a.cfg.end_time - 0.5 * a.cfg.dt, 'no write before the end'
        addr = _worker_of(client, 'case-a')
        assert addr is not None
        pid = client.run(os.getpid, workers=[addr])[addr]
        foam = [int(p) for p in os.listdir('/proc') if p.isdigit()
                and _parent(int(p)) == pid and 'pimpleFoam' in _cmdline(int(p))]
        assert foam, 'the worker runs no pimpleFoam'
        os.kill(pid, signal.SIGKILL)
        results = {'a': fut.result(timeout=300), 'b': other.result(timeout=300)}
        for f in foam:          # the orphan would have kept writing into the run directory
            assert not os.path.exists(f'/proc/{f}') or _zombie(f)
    for (case, stem), t in zip(sweep.stems(), tasks):
        name = case.name
        assert results[name]['status'] == 'finished'
        E.write_result(stem, results[name]['files'])
        _complete_history(case.cfg, stem + '.csv')
    state = json.loads(open(os.path.join(cdir, 'npam_state.json')).read())
    starts = [s['start'] for s in state['segments']]
    assert len(starts) >= 2 and starts[0] == 0.0 and starts[-1] >= t_kill - 1e-9 > 0.0
    t, f = pp.read_run_forces(cdir)
    assert np.all(np.diff(t) > 0)       # the restart's overlap merged: no step twice


def _parent(pid):
    try:
        with open(f'/proc/{pid}/stat') as fh:
            return int(fh.read().rsplit(')', 1)[1].split()[1])
    except OSError:
        return -1


def _cmdline(pid):
    try:
        with open(f'/proc/{pid}/cmdline', 'rb') as fh:
            return fh.read().decode(errors='replace')
    except OSError:
        return ''


def _zombie(pid):
    try:
        with open(f'/proc/{pid}/stat') as fh:
            return fh.read().rsplit(')', 1)[1].split()[0] == 'Z'
    except OSError:
        return True
