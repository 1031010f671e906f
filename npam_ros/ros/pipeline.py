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
   estimator.

The comparison of the recording with the reference is
:func:`npam_ros.analysis.replay.compare_recording` (the ``npam`` command
runs both).

Every process gets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import os
from pathlib import Path
import signal
import subprocess
import sys
import threading
import time
from typing import Callable, Dict, List, Optional


from npam_ros.io.bag import BagReader
from npam_ros.io.bag_forces import REFERENCE_TOPIC

OUTPUT_TOPICS = ('/wrench', '/stroke_wrench', '/diagnostics')
STATE_TOPICS = ('/plunge_state', '/pitch_state')


@dataclass
class PipelineRun:
    """What one pipeline run produced: the recording, the processes' logs, the counts."""

    bag: Path
    recorded: Path
    logs: Dict[str, Path]
    wrench_count: int = 0
    state_count: int = 0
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
        # imported here: the `npam` command loads rclpy only when it runs a pipeline
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import WrenchStamped
        self._rcl = rclpy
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
        self._rcl.try_shutdown(context=self.ctx)


def run_pipeline(bag, out_dir, params_file: Optional[str] = None, rate: float = 1.0,
                 domain_id: Optional[int] = None, estimator_args: Optional[List[str]] = None,
                 timeout: float = 60.0) -> PipelineRun:
    """Replay ``bag`` through a fresh estimator into a recording under ``out_dir``."""
    bag, out_dir = Path(bag), Path(out_dir)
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
    est_argv = [py, '-m', 'npam_ros.ros.estimator', '--ros-args']
    if params_file:
        est_argv += ['--params-file', str(params_file)]
    # replay publishes reliably: a reliable reader makes the run lossless and so exactly
    # reproducible under load (a best-effort one may drop samples when the CPU is busy)
    est_argv += ['-p', 'qos_reliability:=reliable'] + list(estimator_args or [])
    rec_argv = [py, '-m', 'npam_ros.ros.recorder', '--ros-args', '-p',
                f'output:={recorded}', '-p', 'topics:=[' + ','.join(topics) + ']']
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
                [py, '-m', 'npam_ros.ros.replay', str(bag), '--rate', str(rate),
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
