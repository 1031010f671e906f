"""The sweep engine: OpenFOAM cases and model runs as tasks on Dask (``dask.distributed``).

One task per case (:func:`case_task`): on its worker it sets the case up
(or resumes it from its last complete time directory), runs pimpleFoam under
the case's lock (:func:`npam_ros.cfd.queue.process_case`), post-processes it
and returns the result files' bytes; the client writes them into the
sweep's output.  So a worker needs OpenFOAM and a writable ``$NPAM_RUNS``
(node-local or shared), never the output directory.

* **Where it runs** — :func:`open_client`: a ``LocalCluster`` of one
  single-threaded worker per core (each task is one single-core pimpleFoam),
  an existing scheduler (``address``), or a Slurm cluster through
  ``dask-jobqueue`` (``slurm_jobs``; its queue, cores, memory and walltime
  come from the Dask configuration, docs/cfd.md).
* **What is skipped** — a case whose result beside its output stem is
  current (:func:`npam_ros.cfd.queue.result_is_current`) is not submitted.
* **Failures** — a worker that dies mid-case (killed, node lost) makes the
  scheduler run the task again elsewhere (Dask's ``allowed-failures``); the
  pimpleFoam it started dies with it (``PR_SET_PDEATHSIG``) and the retried
  task resumes from the last complete time directory (the same run directory
  when ``$NPAM_RUNS`` is shared or the task lands on the same node).  A
  pimpleFoam that exits non-zero is retried ``retries`` times, then reported.
* **Progress** — one bar of time steps over the sweep, fed by the workers'
  ``npam-progress`` events, and the Dask dashboard's address.

Model runs of the calibration go through the same client: :func:`mapper`
gives the unordered ``map`` that :func:`npam_ros.analysis.vortex_fit.simulate_grid`
takes.
"""

from __future__ import annotations

from contextlib import contextmanager, nullcontext, redirect_stdout
from dataclasses import dataclass
import logging
import os
import socket
import sys
import threading
import time
from typing import Callable, Dict, Iterable, Iterator, List, Optional, Sequence, Tuple
import uuid

from npam_ros.cfd import queue as cq
from npam_ros.cfd.case import CaseConfig
from npam_ros.io.force_history import viscous_file

PROGRESS_TOPIC = 'npam-progress'
"""Dask event topic of the running cases' time steps."""
RESULT_FILES = ('.csv', '.json', 'viscous')
"""The files a finished case returns: its CSV, its JSON and the wall-shear part's CSV."""
QUIET_CONFIG = {
    'distributed.worker.profile.enabled': False,
    'distributed.admin.system-monitor.gil.enabled': False,
    'distributed.admin.tick.interval': '1s',
    'distributed.admin.system-monitor.interval': '5s',
    'distributed.worker.memory.monitor-interval': '5s',
    'distributed.scheduler.work-stealing-interval': '1s',
}
"""Dask settings of the clusters this module starts.

A task here is one single-core pimpleFoam of minutes to hours, so the
defaults' 10 ms statistical profiler, GIL monitor, 20 ms event-loop tick
and 0.1 s work stealing only take CPU from the solver on the same cores;
``benchmarks/bench_sweep.py`` prints the engine's CPU per minute with the
defaults and with these.  An existing cluster (``--scheduler``) keeps its
own configuration; Slurm jobs get it as ``DASK_*`` variables in their job
script (:func:`quiet_environment`).
"""


def quiet_environment() -> Dict[str, str]:
    """:data:`QUIET_CONFIG` as the ``DASK_*`` environment variables a remote worker reads."""
    return {'DASK_' + key.upper().replace('.', '__').replace('-', '_'): str(value)
            for key, value in QUIET_CONFIG.items()}


class CaseFailed(RuntimeError):
    """pimpleFoam of a case exited non-zero (raised on the worker, so Dask retries it)."""


@dataclass(frozen=True)
class CaseTask:
    """A case to run and the output stem (on the client) its result is written beside."""

    cfg: CaseConfig
    stem: str

    @property
    def label(self) -> str:
        """``<level>/<run_name>`` as the queue's messages name a case."""
        return f'{self.cfg.level}/{self.cfg.run_name}'

    @property
    def steps(self) -> int:
        """Time steps to the case's end time."""
        return int(round(self.cfg.end_time / self.cfg.dt))


def _reporter(cfg: CaseConfig) -> Optional[Callable[[int], None]]:
    """A callback that logs the case's latest time step as a Dask event (None off a worker)."""
    try:
        from distributed import get_worker
        worker = get_worker()
    except (ImportError, ValueError):
        return None
    key = f'{cfg.group}/{cfg.level}/{cfg.run_name}'

    def report(step: int) -> None:
        try:
            worker.log_event(PROGRESS_TOPIC, {'case': key, 'step': int(step)})
        except Exception:  # noqa: B902 - progress is best effort; the run goes on
            pass
    return report


def case_task(cfg: CaseConfig, samples: int = cq.SAMPLES_PER_PERIOD,
              postprocess_only: bool = False, to_log: bool = True) -> Dict[str, object]:
    """Run one case on this worker; return its status, host and result files.

    The queue's messages go to ``sweep.log`` in the run directory (with
    ``to_log``; to this process's output otherwise, as for workers that are
    threads of the client); the result is post-processed into ``result/``
    there and returned as bytes (``files``: suffix → content,
    :data:`RESULT_FILES`), so the worker never writes the sweep's output.
    Raises :class:`CaseFailed` when pimpleFoam exits non-zero.
    """
    stage = os.path.join(cq.run_dir(cfg), 'result', cfg.case)
    t0 = time.time()
    os.makedirs(cq.run_dir(cfg), exist_ok=True)
    with open(os.path.join(cq.run_dir(cfg), 'sweep.log'), 'a', encoding='utf-8') as log, \
            (redirect_stdout(log) if to_log else nullcontext()):
        print(f'[{time.strftime("%Y-%m-%d %H:%M:%S")}] task on {socket.gethostname()} '
              f'pid {os.getpid()}', file=log, flush=True)
        status = cq.process_case(cfg, samples, postprocess_only, progress=False, stem=stage,
                                 report=_reporter(cfg))
    if status == 'failed':
        raise CaseFailed(f'pimpleFoam of {cfg.level}/{cfg.run_name} failed on '
                         f'{socket.gethostname()} (see the log.pimpleFoam.* in '
                         f'{cq.run_dir(cfg)})')
    files: Dict[str, bytes] = {}
    if status == 'finished':
        for suffix in RESULT_FILES:
            path = viscous_file(stage + '.csv') if suffix == 'viscous' else stage + suffix
            if os.path.isfile(path):
                with open(path, 'rb') as fh:
                    files[suffix] = fh.read()
    return {'status': status, 'host': socket.gethostname(), 'files': files,
            'task_s': time.time() - t0}


def write_result(stem: str, files: Dict[str, bytes]) -> List[str]:
    """Write a task's files beside ``stem`` (atomically: a crash leaves the old file)."""
    out = []
    for suffix, data in files.items():
        path = viscous_file(stem + '.csv') if suffix == 'viscous' else stem + suffix
        os.makedirs(os.path.dirname(path) or '.', exist_ok=True)
        tmp = f'{path}.tmp{os.getpid()}'
        with open(tmp, 'wb') as fh:
            fh.write(data)
        os.replace(tmp, path)
        out.append(path)
    return out


def default_workers() -> int:
    """Workers of a local cluster: this machine's cores (those this process may use)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


@contextmanager
def open_client(workers: Optional[int] = None, address: Optional[str] = None,
                processes: bool = True, slurm_jobs: Optional[int] = None,
                dashboard: str = ':8787') -> Iterator[object]:
    """A ``distributed.Client``: a new ``LocalCluster``, an existing scheduler, or Slurm.

    ``workers`` single-threaded workers (default :func:`default_workers`),
    worker processes unless ``processes`` is False (threads of this
    process: the cases' pimpleFoam still run as processes of their own);
    ``address`` connects to a running scheduler instead; ``slurm_jobs``
    starts a ``dask_jobqueue.SLURMCluster`` of that many jobs configured by
    the Dask configuration (``jobqueue.slurm``).  The cluster is closed on
    exit (its workers' pimpleFoam with them).
    """
    import dask
    from distributed import Client, LocalCluster       # the engine loads Dask only here
    with dask.config.set(QUIET_CONFIG):                 # the workers inherit it at spawn
        cluster = None
        if address:
            client = Client(address)
        elif slurm_jobs:
            from dask_jobqueue import SLURMCluster
            prologue = list(dask.config.get('jobqueue.slurm.job-script-prologue', None) or [])
            prologue += [f'export {k}={v}' for k, v in quiet_environment().items()]
            cluster = SLURMCluster(job_script_prologue=prologue)
            cluster.scale(jobs=int(slurm_jobs))
            client = Client(cluster)
        else:
            n = int(workers or default_workers())
            if n < 1:
                raise ValueError(f'workers = {n} is invalid: allowed >= 1')
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=processes,
                                   dashboard_address=dashboard, silence_logs=logging.CRITICAL)
            client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
            if cluster is not None:
                cluster.close()


def dashboard_address(client) -> str:
    """The Dask dashboard's address of ``client`` ('' without one)."""
    try:
        return str(client.dashboard_link or '')
    except Exception:  # noqa: B902 - no dashboard service (bokeh missing, remote scheduler)
        return ''


class _Progress:
    """A bar of time steps over every case, fed by the workers' progress events."""

    def __init__(self, tasks: Sequence[CaseTask], enabled: bool):
        from tqdm import tqdm
        self.total = {self._key(t.cfg): t.steps for t in tasks}
        self.done = {k: 0 for k in self.total}
        self.lock = threading.Lock()
        self.bar = (tqdm(total=sum(self.total.values()), unit='step', desc='sweep',
                         mininterval=2, file=sys.stdout, smoothing=0.05)
                    if enabled and self.total else None)

    @staticmethod
    def _key(cfg: CaseConfig) -> str:
        return f'{cfg.group}/{cfg.level}/{cfg.run_name}'

    def event(self, event) -> None:
        """Handler of :data:`PROGRESS_TOPIC` events ``(time, {'case', 'step'})``."""
        msg = event[1] if isinstance(event, tuple) else event
        if isinstance(msg, dict) and msg.get('case') in self.done:
            self._set(msg['case'], int(msg.get('step', 0)))

    def finished(self, cfg: CaseConfig) -> None:
        """A case is done (or skipped): its steps count whole."""
        self._set(self._key(cfg), self.total.get(self._key(cfg), 0))

    def _set(self, key: str, step: int) -> None:
        with self.lock:
            self.done[key] = min(max(self.done[key], step), self.total[key])
            if self.bar is not None:
                self.bar.n = sum(self.done.values())
                self.bar.refresh()

    def write(self, text: str) -> None:
        """A message line above the bar."""
        if self.bar is not None:
            self.bar.write(text)
        else:
            print(text, flush=True)

    def close(self) -> None:
        """Close the bar."""
        if self.bar is not None:
            self.bar.close()


def run_cases(tasks: Sequence[CaseTask], client, samples: int = cq.SAMPLES_PER_PERIOD,
              postprocess_only: bool = False, force: bool = False, progress: bool = True,
              retries: int = 1, to_log: bool = True) -> Dict[str, str]:
    """Run ``tasks`` on ``client``'s cluster; returns ``{label: status}``.

    ``to_log``: the workers write the queue's messages into each run's
    ``sweep.log`` (False for workers that are threads of this process: they
    print them here).

    Status: ``skipped`` (result current; ``force`` re-runs the
    post-processing), ``finished``, ``unfinished``, ``busy`` (another sweep
    holds the case), ``failed`` (pimpleFoam failed ``retries + 1`` times, or
    the workers running it died past Dask's ``allowed-failures``).  Ctrl-C
    stops the cases and re-raises.
    """
    from distributed import as_completed
    status: Dict[str, str] = {}
    todo: List[CaseTask] = []
    bar = _Progress(tasks, progress)
    for t in tasks:
        if not (force or postprocess_only) and cq.result_is_current(t.cfg, t.stem):
            status[t.label] = 'skipped'
            bar.finished(t.cfg)
            bar.write(f'[sweep] skipped {t.label}: result current ({t.stem}.csv)')
        else:
            todo.append(t)
    if not todo:
        bar.close()
        return status
    client.subscribe_topic(PROGRESS_TOPIC, bar.event)
    futures = {}
    for t in todo:
        fut = client.submit(case_task, t.cfg, samples, postprocess_only, to_log,
                            retries=retries,
                            pure=False, key=f'case-{t.label}-{uuid.uuid4().hex[:8]}')
        futures[fut] = t
    try:
        for fut in as_completed(list(futures)):
            t = futures[fut]
            try:
                res = fut.result()
            except Exception as exc:  # noqa: B902 - CaseFailed, KilledWorker: reported
                status[t.label] = 'failed'
                bar.write(f'[sweep] failed {t.label}: {type(exc).__name__}: '
                          f'{str(exc).splitlines()[0] if str(exc) else ""}')
                continue
            status[t.label] = str(res['status'])
            if res['files']:
                paths = write_result(t.stem, res['files'])
                bar.finished(t.cfg)
                bar.write(f'[sweep] {res["status"]} {t.label} on {res["host"]} -> {paths[0]}')
            else:
                bar.write(f'[sweep] {res["status"]} {t.label} on {res["host"]}')
    except KeyboardInterrupt:
        cq._STOP.set()                     # cases running in this process stop and save
        client.cancel(list(futures))
        raise
    finally:
        try:
            client.unsubscribe_topic(PROGRESS_TOPIC)
        except Exception:  # noqa: B902 - the client is closing
            pass
        bar.close()
    return status


def exit_code(status: Dict[str, str]) -> int:
    """1 if any case failed, else 0."""
    return 1 if any(s == 'failed' for s in status.values()) else 0


def mapper(client) -> Callable[[Callable, Iterable], Iterator]:
    """``map(func, items)`` on ``client``, results in completion order (model runs).

    What :func:`npam_ros.analysis.vortex_fit.simulate_grid` and
    :mod:`npam_ros.analysis.calibration` take to spread their simulations.
    """
    from distributed import as_completed

    def run(func: Callable, items: Iterable) -> Iterator:
        futures = client.map(func, list(items), pure=False)
        try:
            for fut in as_completed(futures):
                yield fut.result()
        finally:
            client.cancel(futures)
    return run


def summary(status: Dict[str, str]) -> str:
    """``3 finished, 15 skipped`` of a sweep's statuses."""
    counts: Dict[str, int] = {}
    for s in status.values():
        counts[s] = counts.get(s, 0) + 1
    return ', '.join(f'{n} {s}' for s, n in sorted(counts.items())) or 'no cases'


def tasks_for(cases: Iterable[Tuple[CaseConfig, str]]) -> List[CaseTask]:
    """:class:`CaseTask` of ``(config, stem)`` pairs."""
    return [CaseTask(cfg, stem) for cfg, stem in cases]
