"""Replay → estimator → recorder → comparison, as separate processes on loopback DDS.

This is the main job (``npam demo``) and the replay test an MAV team puts in
its CI (``npam replay-test BAG``):

1. start the recorder (all of the bag's topics plus the estimator's outputs)
   and a fresh estimator (``--params-file``, default ``config/estimator.yaml``,
   with reliable state subscriptions so that nothing is lost under load);
2. wait until the recorder subscribes to the estimator's ``wrench``;
3. replay the bag (it waits until both the estimator and the recorder
   subscribe to the state topics, so nothing is lost);
4. stop the recorder (SIGINT: everything received is on disk) and the
   estimator;
5. compare the recorded ``wrench`` with the reference — the source bag's
   ``dns/wrench``, a ``--reference`` force history or bag, else the bundled
   reference of the bag's case — aligned by plunge phase, and plot.

Every process gets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import threading
import time
from typing import Callable, Dict, List, Optional

import numpy as np

from .bag_reference import (bag_provenance, check_bag_period, kinematics_from_provenance,
                            model_from_bag, reference_from_bag, REFERENCE_TOPIC)
from .cases import reference_path, thesis_case
from .force_history import check_reference, ForceHistory, read_force_history

OUTPUT_TOPICS = ('/wrench', '/stroke_wrench', '/diagnostics')
STATE_TOPICS = ('/plunge_state', '/pitch_state')


@dataclass
class PipelineRun:
    """What one pipeline run produced."""

    bag: Path
    recorded: Path
    logs: Dict[str, Path]
    wrench_count: int = 0
    state_count: int = 0
    reference: Optional[ForceHistory] = None
    reference_source: str = ''
    model: Optional[ForceHistory] = None
    comparison: object = None
    plot: Optional[str] = None
    notes: List[str] = field(default_factory=list)


def ros_env(domain_id: Optional[int] = None) -> Dict[str, str]:
    """The environment for every child process: loopback-only DDS."""
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(int(domain_id))
    env.setdefault('ROS_DOMAIN_ID', '0')
    env.setdefault('PYTHONUNBUFFERED', '1')
    prefix = str(Path(sys.prefix))
    if prefix not in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        env['AMENT_PREFIX_PATH'] = os.pathsep.join(
            p for p in (prefix, env.get('AMENT_PREFIX_PATH', '')) if p)
    return env


def _start(name: str, argv: List[str], env, log_dir: Path) -> subprocess.Popen:
    log = open(log_dir / f'{name}.log', 'wb')
    return subprocess.Popen(argv, env=env, stdout=log, stderr=subprocess.STDOUT)


def _stop(proc: subprocess.Popen, timeout: float = 15.0) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            return proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
    return proc.wait()


class _Probe:
    """An in-process node that watches the graph and counts the estimator's ``wrench``."""

    def __init__(self, env):
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        os.environ['ROS_DOMAIN_ID'] = env['ROS_DOMAIN_ID']
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import WrenchStamped
        self._rclpy = rclpy
        self.ctx = Context()
        rclpy.init(args=[], context=self.ctx)  # not the CLI's argv (NAME:=VALUE)
        self.node = rclpy.create_node('npam_pipeline_probe', context=self.ctx)
        self.count = 0
        self.heartbeats = 0
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(WrenchStamped, '/wrench', self._on_wrench, qos)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, qos)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _on_wrench(self, _msg) -> None:
        self.count += 1

    def _on_diag(self, msg) -> None:
        if any(st.name == 'estimator: heartbeat' for st in msg.status):
            self.heartbeats += 1

    @staticmethod
    def _wait(ready: Callable[[], bool], what: str, timeout: float,
              procs: List[subprocess.Popen]) -> None:
        """Poll ``ready`` until true; fail if a process exits first or after ``timeout``."""
        deadline = time.monotonic() + timeout
        while not ready():
            for p in procs:
                if p.poll() is not None:
                    raise RuntimeError(f'{p.args[2]} exited with status {p.returncode} '
                                       'before the pipeline started (see its log)')
            if time.monotonic() > deadline:
                raise RuntimeError(f'timed out after {timeout:g} s waiting for {what}')
            time.sleep(0.05)

    def wait_for_estimator(self, timeout: float, procs: List[subprocess.Popen]) -> None:
        """Block until the estimator's first heartbeat: it is up and serving its inputs."""
        self._wait(lambda: self.heartbeats >= 1,
                   "the estimator's first heartbeat on /diagnostics", timeout, procs)

    def _spin(self) -> None:
        while not self._stop.is_set() and self.ctx.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def wait_for_subscribers(self, topic: str, count: int, timeout: float,
                             procs: List[subprocess.Popen]) -> None:
        """Block until ``topic`` has ``count`` subscriptions besides this probe's."""
        own = 1 if topic == '/wrench' else 0
        self._wait(lambda: self.node.count_subscribers(topic) >= count + own,
                   f'{count} subscriber(s) on {topic}', timeout, procs)

    def wait_for_wrenches(self, expected: int, idle: float = 2.0, timeout: float = 60.0):
        """Wait until ``expected`` wrenches arrived, or none for ``idle`` seconds."""
        deadline = time.monotonic() + timeout
        last, since = self.count, time.monotonic()
        while self.count < expected and time.monotonic() < deadline:
            time.sleep(0.05)
            if self.count != last:
                last, since = self.count, time.monotonic()
            elif time.monotonic() - since > idle:
                break
        time.sleep(0.3)  # the recorder's subscription sees the same samples

    def close(self) -> None:
        """Stop spinning, join the thread, shut the context down."""
        self._stop.set()
        self.thread.join()
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.ctx)


def run_pipeline(bag, out_dir, params_file: Optional[str] = None, rate: float = 1.0,
                 domain_id: Optional[int] = None, estimator_args: Optional[List[str]] = None,
                 timeout: float = 60.0) -> PipelineRun:
    """Replay ``bag`` through a fresh estimator into a recording under ``out_dir``."""
    bag, out_dir = Path(bag), Path(out_dir)
    from .mcap_io import BagReader
    reader = BagReader(bag)  # a missing, truncated or corrupt bag: ValueError, nothing started
    for _ in reader.messages([reader.resolve_topic(t) for t in STATE_TOPICS], decode=False):
        pass  # every chunk read once: its CRC checked before any process starts
    out_dir.mkdir(parents=True, exist_ok=True)
    recorded = out_dir / 'recorded.mcap'
    if recorded.exists():
        recorded.unlink()
    env = ros_env(domain_id)
    py = sys.executable
    topics = list(STATE_TOPICS) + [REFERENCE_TOPIC] + list(OUTPUT_TOPICS)
    logs = {n: out_dir / f'{n}.log' for n in ('recorder', 'estimator', 'replay')}
    run = PipelineRun(bag, recorded, logs)
    est_argv = [py, '-m', 'npam_ros.nodes.estimator', '--ros-args']
    if params_file:
        est_argv += ['--params-file', str(params_file)]
    # replay publishes reliably: a reliable reader makes the run lossless and so exactly
    # reproducible under load (a best-effort one may drop samples when the CPU is busy)
    est_argv += ['-p', 'qos_reliability:=reliable'] + list(estimator_args or [])
    rec_argv = [py, '-m', 'npam_ros.nodes.recorder', '--ros-args', '-p',
                f'output:={recorded}', '-p', 'topics:=[' + ','.join(topics) + ']']
    from .mcap_io import BagReader
    source = BagReader(bag)
    expected = source.topics[source.resolve_topic('/plunge_state')].message_count
    probe = _Probe(env)
    recorder = _start('recorder', rec_argv, env, out_dir)
    estimator = _start('estimator', est_argv, env, out_dir)
    procs = [recorder, estimator]
    try:
        probe.wait_for_estimator(timeout, procs)
        probe.wait_for_subscribers('/wrench', 1, timeout, procs)
        with open(logs['replay'], 'wb') as replay_log:
            replay = subprocess.run(
                [py, '-m', 'npam_ros.nodes.replay', str(bag), '--rate', str(rate),
                 '--topics', *STATE_TOPICS,
                 *([REFERENCE_TOPIC] if REFERENCE_TOPIC in source.topics else []),
                 '--wait-for-subscribers', '2', '--wait-topics', *STATE_TOPICS,
                 '--wait-timeout', str(timeout)],
                env=env, stdout=replay_log, stderr=subprocess.STDOUT, timeout=timeout + 600)
        if replay.returncode != 0:
            raise RuntimeError(f'replay exited with status {replay.returncode} '
                               f'(see {logs["replay"]})')
        probe.wait_for_wrenches(expected)  # let the last samples through the estimator
    finally:
        rec_rc = _stop(recorder)
        _stop(estimator)
        probe.close()
    if rec_rc != 0:
        run.notes.append(f'recorder exited with status {rec_rc} (see {logs["recorder"]})')
    reader = BagReader(recorded)
    counts = {t.name: t.message_count for t in reader.topics.values()}
    run.wrench_count = counts.get('/wrench', 0)
    run.state_count = counts.get('/plunge_state', 0)
    return run


def _has_topic(bag: Path, topic: str) -> bool:
    from .mcap_io import BagReader
    return topic in BagReader(bag).topics


def resolve_reference(bag: Path, reference: Optional[str]):
    """The reference to compare with, and a phrase saying where it came from."""
    if reference:
        p = Path(reference)
        if p.suffix == '.mcap' or p.is_dir():
            return reference_from_bag(p), f'{p} ({REFERENCE_TOPIC})'
        return read_force_history(p), str(p)
    if _has_topic(bag, REFERENCE_TOPIC):
        return reference_from_bag(bag), f'{bag} ({REFERENCE_TOPIC})'
    case = bag_provenance(bag).get('case')
    path = reference_path(case) if case else None
    if path is not None:
        return read_force_history(path), f'bundled reference of case {case}'
    return None, 'none: the bag has no dns/wrench and no reference data exist for its case'


def settled(model: ForceHistory, period: float, periods: float) -> ForceHistory:
    """The recording without its first ``periods`` periods (the estimator's warm-up).

    Before its first identification the estimator runs on the configured
    nominal kinematics; for a bag of other kinematics those first strokes
    say nothing about the settled estimate.  At least one whole period must
    remain.
    """
    periods = float(periods)
    span = (float(model.t_hat[-1]) - float(model.t_hat[0])) / period if model.t_hat.size else 0.0
    if not (math.isfinite(periods) and 0.0 <= periods <= span - 1.0):
        raise ValueError(f'--settle-periods = {periods:g} is invalid: allowed 0 to '
                         f'{max(span - 1.0, 0.0):.3g} (the recording spans {span:.3g} periods '
                         'and one whole period must remain)')
    if periods == 0.0:
        return model
    return model.select(model.t_hat >= model.t_hat[0] + periods * period - 1e-9)


def compare_run(run: PipelineRun, reference: Optional[str] = None,
                plot: Optional[str] = None, settle_periods: float = 0.0) -> PipelineRun:
    """Compare the recorded wrench with the reference; optionally plot one period.

    ``settle_periods`` leaves the first periods of the recording out of the
    comparison and the plot (:func:`settled`).
    """
    from .cli import _fold_one_period, _reference_period
    from .statistics import compare_coefficients
    ref, run.reference_source = resolve_reference(run.bag, reference)
    prov = bag_provenance(run.bag)
    kin = ref.kinematics if ref is not None and ref.kinematics is not None else None
    kin = kin or kinematics_from_provenance(prov)
    if kin is None and prov.get('case'):
        kin = thesis_case(prov['case']).kinematics
    model = model_from_bag(run.recorded, kin)
    run.model = model
    if kin is None:
        run.notes.append('no kinematics known for the bag: comparison skipped')
        return run
    full = model
    if settle_periods:
        model = settled(model, kin.period, settle_periods)
        run.notes.append(f'first {settle_periods:g} period(s) of the recording left out '
                         '(estimator warm-up)')
    if ref is None and prov.get('case'):
        ref = _offline_prediction(prov['case'], kin)
        run.reference_source = (f'offline NPAM Option 2 (E constant) of case {prov["case"]}: '
                                'no DNS reference for this bag yet')
    series = {'estimator (recorded wrench)': _fold_one_period(
        model.t_hat, -2 * model.fx_hat, 2 * model.fz_hat, kin)}
    if ref is not None:
        run.reference = ref
        check_bag_period(run.bag, kin)
        run.notes += check_reference(ref, kin, f'reference {run.reference_source}',
                                     model.fx_hat, model.fz_hat)
        if _overlap(full, ref):  # same clock: sample by sample, no folding
            if model is not full:
                ref = ref.select(ref.t_hat >= model.t_hat[0] - 1e-9)
            ct = np.interp(ref.t_hat, model.t_hat, -2 * model.fx_hat)
            cz = np.interp(ref.t_hat, model.t_hat, 2 * model.fz_hat)
            run.comparison = compare_coefficients(ref.t_hat, ct, cz, ref.t_hat,
                                                  -2 * ref.fx_hat, 2 * ref.fz_hat, kin=kin)
        else:  # different recordings: compare one phase-averaged period of each
            t1, ct1, cz1 = _fold_one_period(model.t_hat, -2 * model.fx_hat,
                                            2 * model.fz_hat, kin)
            run.comparison = compare_coefficients(t1, ct1, cz1, *_ref_one(ref, kin),
                                                  kin=kin, period=kin.period)
        r1 = _reference_period(ref, kin)
        ref_label = ('offline NPAM (stand-in reference)' if 'offline' in run.reference_source
                     else 'reference')
        series[ref_label] = (r1.t_hat, -2 * r1.fx_hat, 2 * r1.fz_hat)
    if plot:
        from .plotting import plot_ct_cz
        t = kin.period_samples(1000)
        run.plot = plot_ct_cz(t, kin.period, series, h_hat=kin.plunge(t), path=plot,
                              title=f'{run.bag.name}: estimator vs reference',
                              reference_label=ref_label if ref is not None else None)
    return run


def _offline_prediction(case: str, kin) -> ForceHistory:
    """The library's NPAM prediction over one period, as a stand-in reference."""
    from .force_model import predict
    r = predict(kin, thesis_case(case).coefficients, 2, 'constant')
    return ForceHistory(r.t, r.fx, r.fz, metadata={'case': case}, kinematics=kin)


def _ref_one(ref: ForceHistory, kin):
    from .cli import _reference_period
    r1 = _reference_period(ref, kin)
    return r1.t_hat, -2 * r1.fx_hat, 2 * r1.fz_hat


def _overlap(model: ForceHistory, ref: ForceHistory) -> bool:
    """Whether the reference times lie within the recording (same clock)."""
    return ref.t_hat[0] >= model.t_hat[0] - 1e-9 and ref.t_hat[-1] <= model.t_hat[-1] + 1e-9
