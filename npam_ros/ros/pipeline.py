"""Replay → estimator(s) → recorder → comparison, as separate processes on loopback DDS.

This is the main job (``npam demo``) and the replay test an MAV team puts in
its CI (``npam replay-test BAG``):

0. check the estimator's configuration before anything starts: the
   parameters file must be readable, and every value the estimator would be
   given (the file and each ``-p NAME:=VALUE``, parsed by rcl as the node
   will parse them) must be a known parameter with an allowed value
   (:func:`check_estimator_configuration`); otherwise ValueError, one line
   naming the parameter and the reason;
1. start the recorder (every topic of the bag plus the estimators' outputs)
   and a fresh estimator (``--params-file``, default
   ``config/estimator.yaml``, with reliable state subscriptions so that
   nothing is lost under load) — and, for ``other_models``, one more
   estimator per model in namespace ``/<model>`` on the same state topics,
   with the same configuration but that model;
2. wait until every estimator's first heartbeat (which lists any start-up
   value it rejected or did not know: those fail the run too) and until the
   recorder subscribes to every estimator's ``wrench``;
3. replay the bag, which waits until each state topic has every estimator
   and the recorder as subscribers and each other topic (``/dns/wrench``)
   the recorder, so that nothing is lost;
4. stop the recorder (SIGINT: everything received is on disk) and the
   estimators.

The comparison of the recording with the reference is
:func:`npam_ros.analysis.replay.compare_recording` (the ``npam`` command
runs both).

Every process gets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
import os
from pathlib import Path
import signal
import subprocess
import sys
import threading
import time
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import yaml

from npam_ros.core.resources import config_file
from npam_ros.estimator.parameters import check_overrides, EstimatorConfig, MODELS, SPECS
from npam_ros.io.bag import BagReader
from npam_ros.ros.command_line import params_files_error, rcl_error_line

QUEUE_DEPTH = 5000
"""History depth of the replay's publishers and the estimators' state subscriptions.

The most samples a Fast DDS reader queue holds here; 5 s at 1 kHz.
"""
REPLAY_UPDATE_TIMEOUT = SPECS['update_timeout'].high
"""``update_timeout`` [s] of a replay's estimators: the parameter's maximum (see run_pipeline)."""
REPLAY_PAIRING_WAIT = 10.0
"""``pairing_max_wait`` [s] of a replay's estimators: longer than a bundled bag, so that a
plunge sample delivered before its pitch (an estimator starved of CPU) waits for it."""
OUTPUT_TOPICS = ('/wrench', '/stroke_wrench', '/stroke_power', '/diagnostics')
STATE_TOPICS = ('/plunge_state', '/pitch_state')


@dataclass
class EstimatorRun:
    """One estimator process of a pipeline run: its model, topics, log and output count."""

    model: str
    namespace: str
    """``''`` for the configured estimator, ``/<model>`` for the others."""
    log: Path
    wrench_count: int = 0
    last_update: Dict[str, str] = field(default_factory=dict)
    """Key/values of its last ``estimator: update`` diagnostics in the recording."""

    @property
    def wrench_topic(self) -> str:
        """The topic its ``wrench`` is published and recorded on."""
        return f'{self.namespace}/wrench'

    @property
    def diagnostics_topic(self) -> str:
        """The topic of its diagnostics."""
        return f'{self.namespace}/diagnostics'


@dataclass
class PipelineRun:
    """What one pipeline run produced: the recording, the processes' logs, the counts."""

    bag: Path
    recorded: Path
    logs: Dict[str, Path]
    wrench_count: int = 0
    state_count: int = 0
    notes: List[str] = field(default_factory=list)
    config: Optional[Any] = None
    """The configured estimator's :class:`EstimatorConfig` (its model: ``config.model``)."""
    estimators: List[EstimatorRun] = field(default_factory=list)
    """The configured estimator first, then one per other model."""
    bag_counts: Dict[str, int] = field(default_factory=dict)
    """Messages per topic of the replayed bag."""
    recorded_counts: Dict[str, int] = field(default_factory=dict)
    """Messages per topic of the recording."""

    @property
    def incomplete(self) -> List[str]:
        """``'<topic>: <recorded> of <bag>'`` for every bag topic the recording misses some of."""
        return [f'{t}: {self.recorded_counts.get(t, 0)} of {n}'
                for t, n in self.bag_counts.items() if self.recorded_counts.get(t, 0) != n]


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


def estimator_overrides(ros_args: Sequence[str], env: Dict[str, str]) -> Dict[str, Any]:
    """The start-up values an estimator started with ``--ros-args *ros_args`` is given.

    rcl parses them, as it will in the node (YAML rules: ``1`` is an
    integer, ``1.0`` a float): a throw-away context and a node named as the
    estimator, no spinning.  ValueError (one line) when rcl refuses the
    arguments.
    """
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ['ROS_DOMAIN_ID'] = env['ROS_DOMAIN_ID']
    # imported here: the `npam` command loads rclpy only when it runs a pipeline
    import rclpy
    from rclpy.context import Context
    from npam_ros.ros.pump import parameter_overrides
    ctx = Context()
    try:
        rclpy.init(args=['npam-estimator', '--ros-args', *ros_args], context=ctx)
    except RuntimeError as exc:   # rcl's RCLError
        raise ValueError(f'estimator arguments refused: {rcl_error_line(exc)}') from None
    try:
        node = rclpy.create_node('estimator', context=ctx, start_parameter_services=False,
                                 enable_rosout=False)
        try:
            return parameter_overrides(node)
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def refused_line(refused: Sequence[Tuple[str, str]]) -> str:
    """One line naming every refused estimator parameter and the reason."""
    return 'estimator parameter refused: ' + '; '.join(reason for _, reason in refused)


def check_estimator_configuration(ros_args: Sequence[str],
                                  env: Dict[str, str]) -> EstimatorConfig:
    """The configuration an estimator started with ``ros_args`` runs with, checked first.

    ValueError (one line, naming the parameter and the reason) for an
    unusable parameters file, an unknown parameter name (with the closest
    known one), a value of the wrong type or out of range, or a cross-field
    conflict: anything the node would reject or ignore at start-up.
    """
    error = params_files_error(['npam-estimator', '--ros-args', *ros_args])
    if error:
        raise ValueError(error)
    values = estimator_overrides(ros_args, env)
    refused = check_overrides(values)
    if refused:
        raise ValueError(refused_line(refused))
    return EstimatorConfig().with_values({k: v for k, v in values.items() if k in SPECS})


def config_params_file(config: EstimatorConfig, path: Path, model: str) -> Path:
    """Write ``config`` with ``model`` as a parameters file (``/**``) for another estimator."""
    values = {f.name: getattr(config, f.name) for f in fields(config)}
    values['model'] = model
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': values}}, sort_keys=False),
                    encoding='utf-8')
    return path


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


def _last_line(path: Path) -> str:
    try:
        lines = [ln for ln in path.read_text(errors='replace').splitlines() if ln.strip()]
    except OSError:
        return ''
    return lines[-1].strip() if lines else ''


class _Probe:
    """An in-process node that watches the graph and counts the estimators' ``wrench``."""

    def __init__(self, env, wrench_topics: Sequence[str], diagnostics_topics: Sequence[str]):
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
        self.counts: Dict[str, int] = {t: 0 for t in wrench_topics}
        self.heartbeats: Dict[str, int] = {t: 0 for t in diagnostics_topics}
        self.refused: Dict[str, List[Tuple[str, str]]] = {t: [] for t in diagnostics_topics}
        self.models: Dict[str, str] = {}
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        for t in wrench_topics:
            self.node.create_subscription(WrenchStamped, t,
                                          lambda _m, t=t: self._on_wrench(t), qos)
        for t in diagnostics_topics:
            self.node.create_subscription(DiagnosticArray, t,
                                          lambda m, t=t: self._on_diag(t, m), qos)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    @property
    def count(self) -> int:
        """Wrenches received on all watched topics."""
        return sum(self.counts.values())

    def _on_wrench(self, topic: str) -> None:
        self.counts[topic] += 1

    def _on_diag(self, topic: str, msg) -> None:
        for st in msg.status:
            if st.name != 'estimator: heartbeat':
                continue
            kv = {v.key: v.value for v in st.values}
            if not self.heartbeats[topic]:
                self.refused[topic] = [(k[len('parameter.'):], v) for k, v in kv.items()
                                       if k.startswith('parameter.')]
                self.models[topic] = kv.get('model', '')
            self.heartbeats[topic] += 1

    @staticmethod
    def _wait(ready: Callable[[], bool], what: str, timeout: float,
              procs: Dict[str, Tuple[subprocess.Popen, Path]]) -> None:
        """Poll ``ready`` until true; fail if a process exits first or after ``timeout``."""
        deadline = time.monotonic() + timeout
        while not ready():
            for name, (p, log) in procs.items():
                if p.poll() is not None:
                    last = _last_line(log)
                    raise RuntimeError(f'{name} exited with status {p.returncode} before the '
                                       f'pipeline started' + (f': {last}' if last else '')
                                       + f' (log: {log})')
            if time.monotonic() > deadline:
                raise RuntimeError(f'timed out after {timeout:g} s waiting for {what}')
            time.sleep(0.05)

    def wait_for_estimators(self, timeout: float, procs) -> None:
        """Block until every estimator's first heartbeat: each is up and serving its inputs."""
        self._wait(lambda: all(self.heartbeats.values()),
                   "every estimator's first heartbeat on its diagnostics", timeout, procs)

    def _spin(self) -> None:
        while not self._stop.is_set() and self.ctx.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def wait_for_subscribers(self, topic: str, count: int, timeout: float, procs) -> None:
        """Block until ``topic`` has ``count`` subscriptions besides this probe's."""
        own = 1 if topic in self.counts else 0
        self._wait(lambda: self.node.count_subscribers(topic) >= count + own,
                   f'{count} subscriber(s) on {topic}', timeout, procs)

    def wait_for_wrenches(self, expected: int, idle: float = 2.0, timeout: float = 60.0):
        """Wait until every topic has ``expected`` wrenches, or none came for ``idle`` s."""
        deadline = time.monotonic() + timeout
        last, since = self.count, time.monotonic()
        while min(self.counts.values()) < expected and time.monotonic() < deadline:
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


def last_update(recorded: Path, topic: str) -> Dict[str, str]:
    """Key/values of the last ``estimator: update`` status on ``topic`` of a recording.

    ``late_updates`` is the most any status of the estimator reported: updates
    not computed by the sample they were due at (a loaded machine), after
    which the estimate is no longer the offline one of the same samples.
    """
    from npam_ros.ros.rosbag import BagReader as RosBagReader   # rclpy messages
    reader = RosBagReader(recorded)
    if topic not in reader.topics:
        return {}
    kv: Dict[str, str] = {}
    late = 0
    for m in reader.messages([topic]):
        for st in m.msg.status:
            values = {v.key: v.value for v in st.values}
            late = max(late, int(values.get('late_updates', 0) or 0))
            if st.name == 'estimator: update':
                kv = values
    if kv:
        kv['late_updates'] = str(late)
    return kv


def replay_wait_topics(bag_topics: Sequence[str], estimators: int) -> List[str]:
    """``--wait-topics`` of the replay: ``TOPIC:N`` subscribers to wait for on each topic.

    A state topic waits for every estimator and the recorder, any other
    topic of the bag (``/dns/wrench``) for the recorder.
    """
    return [f'{t}:{estimators + 1 if t in STATE_TOPICS else 1}' for t in bag_topics]


def run_pipeline(bag, out_dir, params_file: Optional[str] = None, rate: float = 1.0,
                 domain_id: Optional[int] = None, estimator_args: Optional[List[str]] = None,
                 timeout: float = 60.0, other_models: Sequence[str] = ()) -> PipelineRun:
    """Replay ``bag`` through a fresh estimator into a recording under ``out_dir``.

    ``other_models`` (of ``npam_ros.estimator.parameters.MODELS``) run beside
    it, each in its own estimator with the same configuration, their
    ``wrench`` recorded on ``/<model>/wrench``.  ValueError before anything
    starts for a refused configuration or bag; RuntimeError when a process
    fails.
    """
    bag, out_dir = Path(bag), Path(out_dir)
    reader = BagReader(bag)  # a missing, truncated or corrupt bag: ValueError, nothing started
    state = [reader.resolve_topic(t) for t in STATE_TOPICS]
    # a bag of other types would replay into no subscriber: say so before anything starts
    reader.require_types({t: 'sensor_msgs/msg/JointState' for t in state})
    if '/dns/wrench' in reader.topics:
        reader.require_types({'/dns/wrench': 'geometry_msgs/msg/WrenchStamped'})
    for _ in reader.messages(sorted(reader.topics), decode=False):
        pass  # every chunk read once: its CRC checked before any process starts
    env = ros_env(domain_id)
    params_file = params_file or (str(config_file('estimator.yaml') or '') or None)
    # replay publishes reliably: a reliable reader makes the run lossless and so exactly
    # reproducible under load (a best-effort one may drop samples when the CPU is busy);
    # keep-last histories as deep as DDS holds on both sides, so that an estimator seconds
    # behind on a loaded machine still gets every sample (a bundled bag has at most 2828)
    # and the offline twin applies every stroke update at its stamp: on a loaded machine a
    # stroke update can take longer than a stroke and would be applied late (a fault, other
    # estimates), so a replay waits for it up to update_timeout's maximum; and a plunge
    # sample delivered seconds before its pitch (one stream's callbacks starved) waits for
    # it, pairing_max_wait being counted in stamps — unless the caller sets them itself
    # (a later -p wins)
    ros_args = (['--params-file', str(params_file)] if params_file else []) + \
        ['-p', 'qos_reliability:=reliable', '-p', f'qos_depth:={QUEUE_DEPTH}',
         '-p', f'update_timeout:={REPLAY_UPDATE_TIMEOUT}',
         '-p', f'pairing_max_wait:={REPLAY_PAIRING_WAIT}'] + list(estimator_args or [])
    config = check_estimator_configuration(ros_args, env)
    others = [m for m in dict.fromkeys(other_models) if m != config.model]
    for m in others:
        if m not in MODELS:
            raise ValueError(f'model = {m!r} is invalid: allowed one of {", ".join(MODELS)}')
    out_dir.mkdir(parents=True, exist_ok=True)
    recorded = out_dir / 'recorded.mcap'
    if recorded.exists():
        recorded.unlink()
    py = sys.executable
    estimators = [EstimatorRun(config.model, '', out_dir / 'estimator.log')] + [
        EstimatorRun(m, f'/{m}', out_dir / f'estimator_{m}.log') for m in others]
    bag_topics = sorted(reader.topics)
    topics = list(dict.fromkeys(bag_topics + list(OUTPUT_TOPICS) + [
        f'{e.namespace}/{t}' for e in estimators[1:]
        for t in ('wrench', 'stroke_wrench', 'stroke_power', 'diagnostics')]))
    logs = {'recorder': out_dir / 'recorder.log'}
    logs.update({e.log.stem: e.log for e in estimators})
    logs['replay'] = out_dir / 'replay.log'
    run = PipelineRun(bag, recorded, logs, config=config, estimators=estimators,
                      bag_counts={t: i.message_count for t, i in reader.topics.items()})
    rec_argv = [py, '-m', 'npam_ros.ros.recorder', '--ros-args', '-p',
                f'output:={recorded}', '-p', 'topics:=[' + ','.join(topics) + ']']
    expected = reader.topics[state[0]].message_count
    probe = _Probe(env, [e.wrench_topic for e in estimators],
                   [e.diagnostics_topic for e in estimators])
    procs: Dict[str, Tuple[subprocess.Popen, Path]] = {}
    try:
        procs['recorder'] = (_start('recorder', rec_argv, env, out_dir), logs['recorder'])
        for e in estimators:
            args = ros_args
            if e.namespace:
                own = config_params_file(config, out_dir / f'estimator_{e.model}.yaml',
                                         e.model)
                args = ['--params-file', str(own), '-r', f'__ns:={e.namespace}'] + [
                    a for t in ('plunge_state', 'pitch_state', 'joint_states', 'u_inf')
                    for a in ('-r', f'{t}:=/{t}')]
            procs[e.log.stem] = (_start(e.log.stem, [py, '-m', 'npam_ros.ros.estimator',
                                                     '--ros-args', *args], env, out_dir), e.log)
        probe.wait_for_estimators(timeout, procs)
        refused = [r for t in probe.refused.values() for r in t]
        if refused:     # the up-front check missed something the node did not take
            raise ValueError(refused_line(refused))
        for e in estimators:
            probe.wait_for_subscribers(e.wrench_topic, 1, timeout, procs)
        with open(logs['replay'], 'wb') as replay_log:
            replay = subprocess.run(
                [py, '-m', 'npam_ros.ros.replay', str(bag), '--rate', str(rate),
                 '--topics', *bag_topics,
                 '--wait-topics', *replay_wait_topics(bag_topics, len(estimators)),
                 '--wait-timeout', str(timeout), '--qos-depth', str(QUEUE_DEPTH)],
                env=env, stdout=replay_log, stderr=subprocess.STDOUT, timeout=timeout + 600)
        if replay.returncode != 0:
            last = _last_line(logs['replay'])
            raise RuntimeError(f'replay exited with status {replay.returncode}'
                               + (f': {last}' if last else '') + f' (log: {logs["replay"]})')
        probe.wait_for_wrenches(expected)  # let the last samples through the estimators
    finally:
        rec_rc = _stop(procs['recorder'][0]) if 'recorder' in procs else 0
        for name, (p, _) in procs.items():
            if name != 'recorder':
                _stop(p)
        probe.close()
    if rec_rc != 0:
        run.notes.append(f'recorder exited with status {rec_rc} (see {logs["recorder"]})')
    out = BagReader(recorded)
    run.recorded_counts = {t.name: t.message_count for t in out.topics.values()}
    for e in estimators:
        e.wrench_count = run.recorded_counts.get(e.wrench_topic, 0)
        e.last_update = last_update(recorded, e.diagnostics_topic)
    run.wrench_count = estimators[0].wrench_count
    run.state_count = run.recorded_counts.get(state[0], 0)
    run.notes += [f'recording incomplete: {t}' for t in run.incomplete]
    run.notes += [f'estimator {e.model}: {e.last_update["late_updates"]} update(s) computed '
                  'late (a loaded machine): the estimate differs from an offline run of the '
                  'same samples' for e in estimators
                  if e.last_update.get('late_updates', '0') != '0']
    return run
