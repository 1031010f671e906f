"""One OpenFOAM case from set-up to result: run, resume, lock, post-process.

This module is the unit of work; scheduling many cases is the Dask engine's
(:mod:`npam_ros.cfd.engine`, ``npam sweep`` and its front end ``npam study
cfd``), which calls :func:`process_case` once per case on a worker.

Each case runs in ``$NPAM_RUNS[/<group>]/<level>/<run_name>`` (default
``/var/tmp/npam_runs``, outside the git work tree).  A case is set up once;
afterwards pimpleFoam restarts from the latest complete time directory (time
directories cut short by a kill are deleted first).  Every case runs under a
lock in its run directory, so two sweeps given overlapping cases never run
the same case at once.  A case whose latest time reaches its end time is
finished; its post-processed forces (CSV, wall-shear part, provenance JSON)
are written beside a stem: by default the database's
``npam_ros/data/reference/<case>.csv`` + ``.json`` (base level L0,
quarter-chord pivot, default Δt; off-grid, calibration and maneuver cases in
``offgrid/``, ``calibration/`` and ``maneuvers/`` there) or
``npam_ros/data/reference/studies/<level>/<run_name>.csv`` + ``.json`` (any
other configuration, and a motion of one's own); a sweep gives its own.
"""

from __future__ import annotations

from contextlib import contextmanager
import ctypes
import fcntl
import hashlib
import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from typing import Callable, Dict, Iterator, List, Optional

import numpy as np
from tqdm import tqdm

from npam_ros.cfd import postprocess as pp
from npam_ros.cfd.case import (CALIBRATION, CaseConfig, MANEUVERS, OFF_GRID, case_motion,
                               checkpoint_interval, every_whole, write_case, write_control)
from npam_ros.core.motion import Ramp, motion_dict
from npam_ros.core.resources import REFERENCE_DIR
from npam_ros.core.section import SECTION_THICKNESS, section_name
from npam_ros.io.force_history import viscous_file

#: Base (production) configuration whose results go to ``reference/<case>.*``.
BASE_LEVEL = 'L0'
BASE_PIVOT = 0.25
#: Default output samples per period of the CSV (a minimum: every n-th step is kept).
SAMPLES_PER_PERIOD = 240
_FIELDS = ('U', 'p', 'phi', os.path.join('polyMesh', 'points'))
_FOOTER = b'// ****'


def runs_root() -> str:
    """Root of run directories: ``$NPAM_RUNS`` or ``/var/tmp/npam_runs``."""
    return os.environ.get('NPAM_RUNS', '/var/tmp/npam_runs')


def run_dir(cfg: CaseConfig) -> str:
    """Run directory of a configuration: ``<runs root>[/<group>]/<level>/<run_name>``."""
    if cfg.group:
        return os.path.join(runs_root(), cfg.group, cfg.level, cfg.run_name)
    return os.path.join(runs_root(), cfg.level, cfg.run_name)


def config_key(cfg: CaseConfig) -> str:
    """Digest of everything that shapes a run but its length: motion, mesh, Δt, section, Re.

    Stored in every result's JSON; a result with the same key and at least
    the periods asked for is current (:func:`result_is_current`).
    """
    d = {'motion': motion_dict(cfg.motion), 'level': cfg.level, 'pivot': cfg.pivot,
         'steps_per_period': cfg.n_steps_period, 'span': cfg.span,
         'table_per_period': cfg.table_per_period,
         'checkpoints_per_period': cfg.checkpoints_per_period,
         'thickness': cfg.thickness, 'reynolds': cfg.reynolds}
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


def result_is_current(cfg: CaseConfig, stem: str) -> bool:
    """True when ``stem.csv`` and ``stem.json`` hold this configuration's result.

    The JSON's ``config_key`` must be :func:`config_key` of ``cfg`` and its
    end time at least ``cfg.end_time`` (a JSON written before those keys
    existed: same mesh level, Δt and pivot, the database's section and Re,
    and at least ``cfg.periods`` periods).
    """
    if not (os.path.isfile(stem + '.csv') and os.path.isfile(stem + '.json')):
        return False
    try:
        with open(stem + '.json', encoding='utf-8') as fh:
            info = json.load(fh)
    except (OSError, ValueError):
        return False
    if 'config_key' in info:
        same = info['config_key'] == config_key(cfg)
        if 'end_time' in info:
            return same and float(info['end_time']) >= cfg.end_time - 0.5 * cfg.dt
    else:
        same = (info.get('mesh_level') == cfg.level
                and abs(float(info.get('dt', -1.0)) - cfg.dt) < 1e-12
                and abs(float(info.get('pivot_x_over_c', -1.0)) - cfg.pivot) < 1e-12
                and abs(cfg.thickness - SECTION_THICKNESS) < 1e-12
                and abs(cfg.reynolds - 1000.0) < 1e-9)
    return same and int(info.get('periods', 0)) >= cfg.periods


def reference_dir() -> str:
    """``npam_ros/data/reference`` inside the package."""
    return str(REFERENCE_DIR)


def _named(cfg: CaseConfig) -> bool:
    """True when ``cfg`` runs a named case's own motion (not a motion of one's own)."""
    try:
        return cfg.motion == case_motion(cfg.case)
    except ValueError:
        return False


def output_stem(cfg: CaseConfig) -> str:
    """Path stem (no extension) of the CSV/JSON of a configuration."""
    if (cfg.level == BASE_LEVEL and cfg.run_name == cfg.case
            and abs(cfg.pivot - BASE_PIVOT) < 1e-12 and _named(cfg)):
        if cfg.case in MANEUVERS:
            return os.path.join(reference_dir(), 'maneuvers', cfg.case)
        if cfg.case in OFF_GRID:
            return os.path.join(reference_dir(), 'offgrid', cfg.case)
        if cfg.case in CALIBRATION:
            return os.path.join(reference_dir(), 'calibration', cfg.case)
        return os.path.join(reference_dir(), cfg.case)
    return os.path.join(reference_dir(), 'studies', cfg.level, cfg.run_name)


def _complete(tdir: str) -> bool:
    """True if every restart field of a time directory ends with the OpenFOAM footer."""
    for name in _FIELDS:
        path = os.path.join(tdir, name)
        if not os.path.isfile(path) or os.path.getsize(path) < 64:
            return False
        with open(path, 'rb') as fh:
            fh.seek(max(0, os.path.getsize(path) - 200))
            if _FOOTER not in fh.read():
                return False
    return True


def time_dirs(case_dir: str) -> List[float]:
    """Numeric time directories (> 0) of a case, sorted."""
    out = []
    if not os.path.isdir(case_dir):
        return out
    for name in os.listdir(case_dir):
        try:
            val = float(name)
        except ValueError:
            continue
        if val > 0 and os.path.isdir(os.path.join(case_dir, name)):
            out.append((val, name))
    return [v for v, _ in sorted(out)]


def clean_incomplete(case_dir: str) -> List[str]:
    """Delete time directories whose fields were cut short by a kill; return their names."""
    removed = []
    for name in os.listdir(case_dir) if os.path.isdir(case_dir) else []:
        try:
            val = float(name)
        except ValueError:
            continue
        path = os.path.join(case_dir, name)
        if val > 0 and os.path.isdir(path) and not _complete(path):
            shutil.rmtree(path)
            removed.append(name)
    return removed


def latest_time(case_dir: str) -> float:
    """Latest complete time of a case (0 if none)."""
    times = [t for t in time_dirs(case_dir)]
    return times[-1] if times else 0.0


def is_finished(cfg: CaseConfig) -> bool:
    """True when the run reached ``cfg.end_time``.

    Judged by the latest complete time directory, or, when no further write
    falls before the end (a run set up before the write interval divided the
    period), by the force history, which is logged every step.
    """
    cdir = run_dir(cfg)
    end = cfg.end_time - 0.5 * cfg.dt
    last = latest_time(cdir)
    if last >= end:
        return True
    if last <= 0.0 or last + checkpoint_interval(cfg) * cfg.dt < end:
        return False
    t, _ = pp.read_run_forces(cdir)
    return bool(t.size) and float(t[-1]) >= end


def _load_state(case_dir: str) -> Dict[str, object]:
    path = os.path.join(case_dir, 'npam_state.json')
    if os.path.isfile(path):
        with open(path, encoding='utf-8') as fh:
            return json.load(fh)
    return {'segments': []}


def _save_state(case_dir: str, state: Dict[str, object]) -> None:
    with open(os.path.join(case_dir, 'npam_state.json'), 'w', encoding='utf-8') as fh:
        json.dump(state, fh, indent=2)


def solver_version(case_dir: str) -> str:
    """``OpenFOAM v1912 (build ...)`` from the first pimpleFoam log of a run."""
    for name in sorted(os.listdir(case_dir)):
        if name.startswith('log.pimpleFoam'):
            with open(os.path.join(case_dir, name), encoding='ascii', errors='replace') as fh:
                for line in fh:
                    if line.startswith('Build'):
                        return 'OpenFOAM v1912 pimpleFoam (' + line.split(':', 1)[1].strip() + ')'
    return 'OpenFOAM v1912 pimpleFoam'


_STOP = threading.Event()
"""Set by the engine on Ctrl-C: every case running in this process stops its pimpleFoam and
saves its state."""
PR_SET_PDEATHSIG = 1
"""prctl(2) option: the signal a process receives when its parent thread dies (Linux)."""


SOLVER_ENV_DROPPED = ('MALLOC_TRIM_THRESHOLD_',)
"""Variables a worker's own environment has that the solver must not inherit.

A Dask nanny starts its worker with ``MALLOC_TRIM_THRESHOLD_=65536`` to give
Python's memory back to the system; in pimpleFoam it turns every time step's
field temporaries into ``mmap``/``munmap`` pairs and page faults.
"""


def solver_environment(environ) -> Dict[str, str]:
    """Return the environment pimpleFoam runs in.

    That is ``environ`` with ``WM_PROJECT_DIR`` set (default
    ``/usr/share/openfoam``) and :data:`SOLVER_ENV_DROPPED` removed.
    """
    env = {k: v for k, v in environ.items() if k not in SOLVER_ENV_DROPPED}
    env.setdefault('WM_PROJECT_DIR', '/usr/share/openfoam')
    return env


def _die_with_parent() -> None:  # pragma: no cover - runs in the child before exec
    """Ask Linux to SIGKILL this process when the worker that started it dies.

    So a killed Dask worker leaves no orphaned pimpleFoam writing into the
    run directory that the retried task resumes from.
    """
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):
        pass


@contextmanager
def case_lock(cfg: CaseConfig) -> Iterator[bool]:
    """Hold the run directory's ``queue.lock`` (flock); yields False if another queue has it.

    Two queues given overlapping case lists (e.g. one per core) then never run
    the same case at once: the second skips it.  The lock dies with its process.
    """
    cdir = run_dir(cfg)
    os.makedirs(cdir, exist_ok=True)
    with open(os.path.join(cdir, 'queue.lock'), 'a') as fh:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            yield False
            return
        try:
            yield True
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def run_case(cfg: CaseConfig, progress: bool = True, position: int = 0,
             report: Optional[Callable[[int], None]] = None) -> float:
    """Run (or resume) one case to ``cfg.end_time``; returns wall time of this segment [s].

    ``report(step)``, if given, is called with the latest time step every
    few seconds (the engine's progress events).
    """
    cdir = run_dir(cfg)
    if not os.path.isfile(os.path.join(cdir, 'constant', 'polyMesh', 'owner')):
        write_case(cfg, cdir)
    else:
        write_control(cfg, cdir)
    clean_incomplete(cdir)
    t0 = latest_time(cdir)
    if t0 >= cfg.end_time - 0.5 * cfg.dt:
        return 0.0
    state = _load_state(cdir)
    nlog = len([n for n in os.listdir(cdir) if n.startswith('log.pimpleFoam.')])
    log_path = os.path.join(cdir, f'log.pimpleFoam.{nlog:02d}')
    # The segment is recorded at once and its wall time refreshed every minute,
    # so a killed session (SIGKILL) loses at most a minute of the cost record.
    seg = {'start': t0, 'end': t0, 'wall_s': 0.0, 'returncode': None,
           'log': os.path.basename(log_path), 'host': socket.gethostname()}
    state['segments'].append(seg)
    _save_state(cdir, state)
    env = solver_environment(os.environ)
    bar = None
    if progress:
        bar = tqdm(total=round(cfg.end_time / cfg.dt), initial=round(t0 / cfg.dt),
                   desc=f'{cfg.level}/{cfg.run_name}', unit='step', mininterval=5,
                   file=sys.stdout, position=position)
    wall0 = time.time()
    with open(log_path, 'w', encoding='ascii') as log:
        proc = subprocess.Popen(['pimpleFoam', '-case', cdir], stdout=log,
                                stderr=subprocess.STDOUT, env=env,
                                preexec_fn=_die_with_parent if sys.platform == 'linux' else None)
        last_save = time.time()
        try:
            while proc.poll() is None:
                if _STOP.wait(5):
                    raise KeyboardInterrupt
                t_log = _log_time(log_path)
                if report is not None:
                    report(round(t_log / cfg.dt))
                if bar is not None:
                    bar.update(max(0, round(t_log / cfg.dt) - bar.n))
                if time.time() - last_save > 60:
                    seg.update(end=t_log, wall_s=time.time() - wall0)
                    _save_state(cdir, state)
                    last_save = time.time()
                    if bar is None and int(seg['wall_s']) % 600 < 60:
                        print(f'[queue] {cfg.level}/{cfg.run_name} t={t_log:.3f} '
                              f'({float(cfg.strokes(t_log)):.2f} of {cfg.periods} periods)',
                              flush=True)
        except BaseException:
            proc.terminate()
            proc.wait(timeout=60)
            seg.update(end=latest_time(cdir), wall_s=time.time() - wall0,
                       returncode=proc.returncode)
            _save_state(cdir, state)
            raise
        finally:
            if bar is not None:
                bar.close()
    wall = time.time() - wall0
    seg.update(end=latest_time(cdir), wall_s=wall, returncode=proc.returncode)
    _save_state(cdir, state)
    if proc.returncode != 0:
        raise RuntimeError(f'pimpleFoam failed (rc {proc.returncode}), see {log_path}')
    return wall


def _log_time(log_path: str) -> float:
    """Last ``Time = ...`` value in a pimpleFoam log (0 if none)."""
    try:
        with open(log_path, 'rb') as fh:
            fh.seek(0, os.SEEK_END)
            size = fh.tell()
            fh.seek(max(0, size - 20000))
            tail = fh.read().decode('ascii', errors='replace')
    except OSError:
        return 0.0
    for line in reversed(tail.splitlines()):
        if line.startswith('Time = '):
            try:
                return float(line.split('=')[1])
            except ValueError:
                return 0.0
    return 0.0


def stride_for(steps_per_period: int, samples: int = SAMPLES_PER_PERIOD) -> int:
    """Largest divisor ``s`` of ``steps_per_period`` with ``steps_per_period / s >= samples``."""
    return every_whole(steps_per_period, samples)


def postprocess_case(cfg: CaseConfig, samples: int = SAMPLES_PER_PERIOD,
                     stem: Optional[str] = None) -> str:
    """Write the CSV + JSON of a finished run beside ``stem`` (default :func:`output_stem`).

    Returns the CSV path.

    A harmonic run's CSV has ``t_hat, fx_hat, fz_hat, h_hat, theta`` (and
    ``m_hat``) and its kinematics as metadata; any other motion's (a
    maneuver's) adds the motion columns ``h_dot, theta_dot`` and describes
    the motion by the metadata key ``motion`` (docs/force_history_format.md),
    and its JSON has per-stroke instead of per-period means.
    """
    stem = stem or output_stem(cfg)
    os.makedirs(os.path.dirname(stem) or '.', exist_ok=True)
    if not cfg.harmonic:
        return _postprocess_motion(cfg, samples, stem)
    cdir = run_dir(cfg)
    kin = cfg.kinematics
    t, f, fx, fz, mask, sel = _run_forces(cfg, stride_for(cfg.n_steps_period, samples))
    ts, fxs, fzs = t[mask], fx[mask], fz[mask]
    version = solver_version(cdir)
    meta = {'case': cfg.case, 'k': f'{kin.k:g}', 'h0': f'{kin.h0:g}',
            'theta_m_deg': f'{math.degrees(kin.theta_m):g}',
            'theta0_deg': f'{math.degrees(kin.theta0):g}', 'phi_deg': f'{math.degrees(kin.phi):g}',
            'source': _source(cfg, version)}
    m_hat = _moment(cfg, cdir, ts, f[mask, 0], meta)
    csv = pp.write_force_history(stem + '.csv', ts, fxs, fzs, kin.plunge(ts), kin.pitch(ts), meta,
                                 m_hat)
    write_viscous_part(cdir, cfg, stem, mask, sel, meta)
    mfx = pp.period_means(t, fx, kin.period)
    mfz = pp.period_means(t, fz, kin.period)
    n_done = int(round(t[-1] / kin.period)) if t.size else 0
    consts = {}
    for label, n_last in (('last_period', 1), ('last_5_periods', 5)):
        if n_done >= n_last:
            w = t > t[-1] - n_last * kin.period
            try:
                consts[label] = pp.thesis_constants(t[w], fx[w], fz[w], kin)
            except ValueError as exc:  # e.g. α_eff of one sign only (off-grid kinematics)
                consts[label] = {'error': str(exc)}
    info = {
        **_run_info(cfg, version, n_done),
        'csv_samples_per_period': cfg.n_steps_period // stride_for(cfg.n_steps_period, samples),
        'mean_fx_per_period': mfx.tolist(), 'mean_fz_per_period': mfz.tolist(),
        'rel_change_mean_fx': pp.relative_changes(mfx),
        'rel_change_mean_fz': pp.relative_changes(mfz),
        'thesis_constants_check': consts,
    }
    pp.write_json(stem + '.json', info)
    return csv


def _run_forces(cfg: CaseConfig, stride: int):
    """``(t, F, F̂x, F̂z, mask, sel)`` of a run: every step to the end, the CSV's mask."""
    t, f = pp.read_run_forces(run_dir(cfg))
    sel = t <= cfg.end_time + 0.5 * cfg.dt
    t, f = t[sel], f[sel]
    fx, fz = pp.nondimensional(f, cfg.span)
    return t, f, fx, fz, pp.downsample(t, cfg.dt, stride), sel


def _source(cfg: CaseConfig, version: str) -> str:
    """The CSV's ``source`` line; section and Re named where they are not the database's."""
    text = (f'{version}, mesh {cfg.level} ({cfg.mesh_level.n_cells} cells), '
            f'dt {cfg.dt:.6g}, pivot x/c {cfg.pivot:g}')
    if abs(cfg.thickness - SECTION_THICKNESS) > 1e-12 or abs(cfg.reynolds - 1000.0) > 1e-9:
        text += f', {section_name(cfg.thickness)}, Re {cfg.reynolds:g}'
    return text


def _moment(cfg: CaseConfig, cdir: str, ts: np.ndarray, fx_of: np.ndarray,
            meta: Dict[str, str]):
    """``m_hat`` at ``ts`` about the moving pivot (None without ``moment.dat``)."""
    t_m, mom = pp.read_run_moments(cdir)
    if not (t_m.size and t_m[0] <= ts[0] + 1e-9 and t_m[-1] >= ts[-1] - 1e-9):
        return None
    meta['moment'] = 'm_hat about the moving pivot, nose up positive'
    # the pivot's OpenFOAM displacement: the motion table's, h - h(0) (cfd.case.motion_table)
    h_of = cfg.motion.plunge(ts) - cfg.motion.plunge(0.0)
    return pp.pitching_moment(t_m, mom, ts, fx_of, h_of, cfg.span)


def _run_info(cfg: CaseConfig, version: str, n_done: int) -> Dict[str, object]:
    """Provenance common to every run: solver, mesh, step, length, cost."""
    state = _load_state(run_dir(cfg))
    wall = float(sum(s['wall_s'] for s in state['segments']))
    return {
        'case': cfg.case, 'solver': version, 'mesh_level': cfg.level,
        'mesh_cells': cfg.mesh_level.n_cells, 'far_field_c': cfg.mesh_level.far_field,
        'first_cell_c': cfg.mesh_level.first_cell, 'dt': cfg.dt,
        'steps_per_period': cfg.n_steps_period, 'periods': n_done, 'period': cfg.period,
        'pivot_x_over_c': cfg.pivot, 'span': cfg.span, 'wall_time_s': wall,
        'wall_time_per_period_s': wall / max(n_done, 1),
        'segments': state['segments'], 'run_dir': run_dir(cfg),
        'section': section_name(cfg.thickness), 'thickness': cfg.thickness,
        'reynolds': cfg.reynolds, 'nu': cfg.nu, 'config_key': config_key(cfg),
        'end_time': cfg.end_time,
    }


def stroke_means(t: np.ndarray, y: np.ndarray, strokes: np.ndarray) -> np.ndarray:
    """Sample mean of ``y`` over each complete stroke ``n < ψ/2π ≤ n + 1``.

    ``strokes`` = ψ/2π at ``t`` (:meth:`CaseConfig.strokes`); with ψ = k t̂
    this is :func:`postprocess.period_means`.
    """
    idx = np.ceil(np.asarray(strokes) - 1e-6).astype(int) - 1
    n_full = int(math.floor(strokes[-1] + 1e-9)) if len(strokes) else 0
    return np.array([np.mean(y[idx == n]) for n in range(n_full) if np.any(idx == n)])


def _postprocess_motion(cfg: CaseConfig, samples: int, stem: str) -> str:
    """CSV + JSON of a run of a non-harmonic motion (a maneuver, a table) beside ``stem``."""
    cdir = run_dir(cfg)
    motion = cfg.motion
    steps_short = int(round(cfg.shortest_period / cfg.dt))
    stride = max(1, steps_short // int(samples))
    t, f, fx, fz, mask, sel = _run_forces(cfg, stride)
    ts = t[mask]
    version = solver_version(cdir)
    man = cfg.maneuver
    meta = {'case': cfg.case}
    if man is not None:
        meta['maneuver'] = man.description
    meta.update({'motion': json.dumps(motion_dict(motion)), 'source': _source(cfg, version)})
    m_hat = _moment(cfg, cdir, ts, f[mask, 0], meta)
    csv = pp.write_force_history(stem + '.csv', ts, fx[mask], fz[mask], motion.plunge(ts),
                                 motion.pitch(ts), meta, m_hat, motion.plunge_rate(ts),
                                 motion.pitch_rate(ts))
    write_viscous_part(cdir, cfg, stem, mask, sel, meta)
    strokes = cfg.strokes(t)
    mfx, mfz = stroke_means(t, fx, strokes), stroke_means(t, fz, strokes)
    n_done = int(mfx.size)
    base = _run_info(cfg, version, n_done)
    n_steps = int(round(float(t[-1]) / cfg.dt)) if t.size else 0
    ends = 2.0 * math.pi * np.arange(1, n_done + 1)
    ends = (motion.time_at_phase(ends) if isinstance(motion, Ramp)
            else cfg.period * ends / (2.0 * math.pi))
    info = {
        **base, 'motion': motion_dict(motion), 'end_time': cfg.end_time,
        'wall_time_per_step_s': base['wall_time_s'] / max(n_steps, 1),
        'shortest_period': cfg.shortest_period, 'csv_samples_per_period': steps_short // stride,
        'stroke_end_times': [float(v) for v in ends],
        'mean_fx_per_stroke': mfx.tolist(), 'mean_fz_per_stroke': mfz.tolist(),
        'rel_change_mean_fx': pp.relative_changes(mfx),
        'rel_change_mean_fz': pp.relative_changes(mfz),
    }
    if man is not None:
        info.update(maneuver=man.description, strokes_before=man.strokes_before,
                    strokes_ramp=man.strokes_ramp)
    pp.write_json(stem + '.json', info)
    return csv


def status_line(cfg: CaseConfig, stem: Optional[str] = None) -> str:
    """One-line status of a configuration (its result looked for beside ``stem``)."""
    cdir = run_dir(cfg)
    t = latest_time(cdir)
    done = os.path.isfile((stem or output_stem(cfg)) + '.csv')
    return (f'{cfg.level:3s} {cfg.run_name:18s} t={t:8.3f}/{cfg.end_time:7.3f} '
            f'({float(cfg.strokes(t)):4.2f} periods) '
            f'{"FINISHED" if is_finished(cfg) else "pending"}{" csv" if done else ""}')


def write_viscous_part(cdir: str, cfg: CaseConfig, stem: str, mask: np.ndarray,
                       sel: np.ndarray, meta: Dict[str, str]) -> str:
    """Write the wall-shear (viscous) part of the force at the CSV's samples.

    Same format and times as the run's CSV (``fx_hat, fz_hat`` are the
    viscous part only); the pressure part is the CSV's minus this one.
    """
    t, fv = pp.read_run_forces(cdir, 'viscous')
    t, fv = t[sel], fv[sel]
    fx, fz = pp.nondimensional(fv, cfg.span)
    ts = t[mask]
    path = viscous_file(stem + '.csv')
    os.makedirs(os.path.dirname(path), exist_ok=True)
    motion = cfg.motion
    rates = ((None, None) if cfg.harmonic
             else (motion.plunge_rate(ts), motion.pitch_rate(ts)))
    return pp.write_force_history(path, ts, fx[mask], fz[mask], motion.plunge(ts),
                                  motion.pitch(ts),
                                  {**{k: v for k, v in meta.items() if k != 'moment'},
                                   'part': 'viscous (wall shear) only; pressure = total - this'},
                                  h_dot=rates[0], theta_dot=rates[1])


def process_case(cfg: CaseConfig, samples: int = SAMPLES_PER_PERIOD,
                 postprocess_only: bool = False, progress: bool = True,
                 position: int = 0, stem: Optional[str] = None,
                 report: Optional[Callable[[int], None]] = None) -> str:
    """Run (unless finished) and post-process one case under its lock.

    Results are written beside ``stem`` (default :func:`output_stem`);
    ``report`` is passed to :func:`run_case`.  Returns ``'finished'``,
    ``'unfinished'`` (``postprocess_only`` on a partial run), ``'busy'``
    (another sweep holds the case) or ``'failed'`` (pimpleFoam exited
    non-zero).
    """
    with case_lock(cfg) as mine:
        if not mine:
            print(f'[queue] skipped {cfg.level}/{cfg.run_name}: another queue is running it',
                  flush=True)
            return 'busy'
        if not (postprocess_only or is_finished(cfg)):
            print(f'[queue] running {status_line(cfg)}', flush=True)
            try:
                run_case(cfg, progress=progress, position=position, report=report)
            except RuntimeError as exc:
                print(f'[queue] failed {cfg.level}/{cfg.run_name}: {exc}', flush=True)
                return 'failed'
        if is_finished(cfg):
            path = postprocess_case(cfg, samples, stem)
            print(f'[queue] finished {cfg.level}/{cfg.run_name} -> {path}', flush=True)
            return 'finished'
        print(f'[queue] not finished: {status_line(cfg)}', flush=True)
        return 'unfinished'
