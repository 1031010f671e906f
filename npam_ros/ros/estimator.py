"""NPAM force estimator node: joint states in, aerodynamic wrench out.

A thin adapter over :class:`npam_ros.estimator.core.EstimatorCore`
(parameters → library call → message); see ``docs/ros_interface.md``.

Subscriptions (sensor-data QoS: best effort, keep last ``qos_depth`` = 1000,
volatile — best effort matches both best-effort and reliable publishers, and
1000 deep holds a full second at 1 kHz so a burst is not lost to the queue):

* ``plunge_state``, ``pitch_state`` (``sensor_msgs/JointState``; joints
  ``plunge_joint`` [m, m/s, up +] and ``pitch_joint`` [rad, rad/s, nose up +]),
  or both on ``joint_states`` when ``use_joint_states`` is true;
* ``u_inf`` (``std_msgs/Float64`` [m/s]), used when ``u_inf_source = topic``.

Publications (reliable, so every subscriber kind can match):

* ``wrench`` (``geometry_msgs/WrenchStamped``): one per paired sample, stamp =
  the sample's stamp, force [N] for the configured span in frame
  ``frame_id`` = ``wing`` (REP-103: x forward = −x of the thesis, so thrust
  is +x; y left; z up); torque [N m] = ``(0, −M, 0)``, ``M`` the model's
  pitching moment about the pivot, nose up > 0 (docs/conventions.md).
* ``stroke_wrench`` (same type): mean force and torque over each complete
  stroke, stamped with the stroke-end sample.
* ``stroke_power`` (``geometry_msgs/Vector3Stamped``, same stamp): x = the
  stroke's mean aerodynamic power the wing supplies ``P̄ = −mean(F·e_p ḣ +
  M θ̇)`` [W], y = its mean thrust ``T̄`` [N] (force x), z = the propulsive
  efficiency ``η = T̄ U∞ / P̄`` (NaN unless T̄ > 0 and P̄ > 0).
* ``diagnostics`` (``diagnostic_msgs/DiagnosticArray``): each model update
  (converged, iterations, identified kinematics, in-envelope flag, processing
  time, coefficient source), each rejected input or parameter (field, value,
  allowed range), and a heartbeat every ``diagnostics_period``.

Hot path: the state subscriptions are served by :class:`SubscriptionPump`
(own thread and wait set, not the executor) and their messages are decoded,
and each ``wrench`` encoded, by :mod:`npam_ros.io.cdr`.

Run: ``ros2 run npam_ros estimator`` or ``npam-estimator``; without
``--params-file`` the source tree's ``config/estimator.yaml``, else the
installed ``share/npam_ros/config/estimator.yaml``, is loaded.
"""

from __future__ import annotations

from concurrent.futures import BrokenExecutor, ProcessPoolExecutor, ThreadPoolExecutor
import gc
import multiprocessing
import os
import signal
import sys
import threading
import time
from typing import List, Optional, Sequence, Tuple

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from rcl_interfaces.msg import ParameterDescriptor, \
    SetParametersResult
import rclpy
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException, \
    ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from npam_ros.core.resources import config_file, PACKAGE_DIR
from npam_ros.core.validation import interval
from npam_ros.estimator.core import EstimatorCore, joint_values
from npam_ros.estimator.events import Fault, SampleForce, StrokeMean, UpdateApplied, \
    WORKER_FAULT
from npam_ros.estimator.parameters import check_parameter, EstimatorConfig, \
    is_known_parameter, normalize_value, PARAMETERS, ParameterError, ParamSpec, SPECS, \
    unknown_parameter_reason
from npam_ros.io.cdr import parse_joint_state, wrench_stamped
from npam_ros.ros.command_line import params_files_error, rcl_error_line, refuse, wants_help
from npam_ros.ros.pump import parameter_override, parameter_overrides, StateCallbackGroup, \
    SubscriptionPump

NODE_NAME = 'estimator'
LEVELS = {'OK': DiagnosticStatus.OK, 'WARN': DiagnosticStatus.WARN,
          'ERROR': DiagnosticStatus.ERROR}
SWITCH_INTERVAL = 2e-4
"""GIL switch interval [s] of a node whose updates run in a thread pool (Python's is 5 ms)."""
FAULT_REPEAT = 1.0
"""Seconds between two diagnostics of the same fault key (all are counted)."""


TABLE_STARTUP_TIMEOUT = 60.0
"""Seconds the node waits at start-up for the nominal vortex table (``model = vortex``)."""


def worst(*levels: str) -> str:
    """The most severe of diagnostic levels ``OK`` < ``WARN`` < ``ERROR``."""
    return max(levels, key=('OK', 'WARN', 'ERROR').index)


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """ParameterDescriptor with the description, unit, type and allowed values of a spec.

    The type and the range are written in the description and checked by the
    node itself (:func:`~npam_ros.estimator.parameters.check_parameter`), not
    by rclpy: a rejected value then gets the node's reason, a log line and a
    fault on ``diagnostics`` whichever tool set it.
    """
    unit = f' [{spec.unit}]' if spec.unit else ''
    text = spec.description + unit
    if spec.choices:
        text += ' (one of: ' + ', '.join(spec.choices) + ')'
    elif spec.low is not None:
        text += f' (allowed {interval(spec.low, spec.high)}{" " + spec.unit if spec.unit else ""})'
    kind = type(spec.default).__name__
    text += f' ({"integer" if kind == "int" else "double" if kind == "float" else kind})'
    return ParameterDescriptor(description=text, read_only=spec.read_only,
                               dynamic_typing=True)


def default_params_file() -> Optional[str]:
    """``config/estimator.yaml``: the source tree's, else the installed share directory's."""
    path = config_file('estimator.yaml')
    return str(path) if path is not None else None


def with_default_params(argv: Sequence[str]) -> List[str]:
    """``argv`` with ``--params-file <default>`` added when none is given.

    It is inserted right after the first ``--ros-args`` so that any ``-p``
    given by the user still overrides it.
    """
    argv = list(argv)
    if '--params-file' in argv:
        return argv
    path = default_params_file()
    if path is None:
        return argv
    if '--ros-args' in argv:
        i = argv.index('--ros-args') + 1
        return argv[:i] + ['--params-file', path] + argv[i:]
    return argv + ['--ros-args', '--params-file', path]


def drop_realtime() -> bool:
    """Leave a real-time policy inherited from the node (``SCHED_FIFO``/``RR`` → ``OTHER``).

    A node run at real-time priority (``chrt -f``) hands it to the update
    worker it spawns; the stroke updates would then compete
    with the sample path at the same priority.  Dropping it needs no
    privilege.  True when the policy was changed.
    """
    rt = {getattr(os, n) for n in ('SCHED_FIFO', 'SCHED_RR') if hasattr(os, n)}
    if not hasattr(os, 'sched_getscheduler') or os.sched_getscheduler(0) not in rt:
        return False
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    return True


PR_SET_PDEATHSIG = 1
"""prctl(2) option: the signal a process receives when its parent dies (Linux)."""


def exit_with_parent(parent: int) -> None:
    """End this worker process when ``parent`` (the node) dies, however it dies.

    Linux: ``prctl(PR_SET_PDEATHSIG, SIGTERM)``; and everywhere a daemon
    thread that exits once the parent process id changes (checked every
    0.5 s), so no worker (nor the resource tracker it keeps open) outlives a
    node killed with SIGKILL.
    """
    try:
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    except (OSError, AttributeError):
        pass

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(0)
    threading.Thread(target=watch, name='npam_parent_watch', daemon=True).start()
    if os.getppid() != parent:
        os._exit(0)


def _worker_init(parent: int) -> None:
    """Update worker process: Ctrl-C goes to the node, which stops the worker; no RT policy."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    exit_with_parent(parent)
    drop_realtime()


def make_pool(kind: str):
    """The executor of stroke updates for ``update_worker`` (``None`` = inline).

    ``process``: one spawned worker process, so an update never holds the GIL
    the sample path needs (the results are the same floats: same code, same
    inputs); ``thread``: a worker thread; ``inline``: in the sample path.
    """
    if kind == 'process':
        try:
            pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context('spawn'),
                                       initializer=_worker_init, initargs=(os.getpid(),))
            pool.submit(int).result(timeout=60)  # start it now, not at the first stroke end
            return pool
        except Exception:  # noqa: B902 - e.g. no /dev/shm for semaphores: use a thread
            kind = 'thread'
    if kind == 'thread':
        return ThreadPoolExecutor(1, thread_name_prefix='npam_update')
    return None


def stamp_ns(stamp) -> int:
    """``builtin_interfaces/Time`` → integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class EstimatorNode(Node):
    """ROS adapter of :class:`EstimatorCore`."""

    def __init__(self, params_source: str = ''):
        """Declare parameters, build the core, create the endpoints.

        ``params_source`` only goes to the start-up log line.
        """
        super().__init__(NODE_NAME)
        self.startup_rejected: List[Tuple[str, str]] = []
        """``(parameter, reason)`` of every value rejected at start-up."""
        self.add_pre_set_parameters_callback(self._coerce_parameters)
        values = {spec.name: self._declare(spec) for spec in PARAMETERS}
        self.startup_unknown: List[Tuple[str, str]] = [
            (name, unknown_parameter_reason(name) + '; ignored')
            for name in parameter_overrides(self) if not is_known_parameter(name)]
        """``(name, reason)`` of every start-up value for a parameter the node does not know."""
        config = EstimatorConfig()
        for name, value in values.items():  # cross-field checks, one field at a time
            try:
                config = config.with_values({name: value})
            except ValueError as exc:
                self._reject_startup(name, str(exc))
                self.set_parameters([Parameter(name, value=SPECS[name].default)])
        self.config = config
        self._pool = make_pool(config.update_worker)
        if config.update_worker == 'process' and isinstance(self._pool, ThreadPoolExecutor):
            self.get_logger().warning('update_worker = process unavailable here (no worker '
                                      'process could start): using a thread')
        self._table_pool = None
        self._table_thread = ThreadPoolExecutor(1, thread_name_prefix='npam_table')
        self._reconfig = ThreadPoolExecutor(1, thread_name_prefix='npam_reconfig')
        self.worker = 'running' if self._pool is not None else 'inline'
        """State of the update worker: running, inline, dead or restarting."""
        self.worker_restarts = 0
        self.core = EstimatorCore(config, self._pool.submit,
                                  table_submit=self._submit_table) if self._pool else \
            EstimatorCore(config)
        if self.core.march_start_s:
            self.get_logger().info(f'vortex_path march: compiled step ready in '
                                   f'{self.core.march_start_s:.1f} s (numba; cached on disk '
                                   'after the first compilation)')
        # model vortex: the nominal motion's table is ready before anything is subscribed
        table_events = (self.core.wait_for_table(TABLE_STARTUP_TIMEOUT)
                        if config.model == 'vortex' else [])
        self._fault_counts = {}
        self._fault_last = {}
        self._pending_config: Optional[EstimatorConfig] = None

        reliability = (ReliabilityPolicy.BEST_EFFORT if config.qos_reliability == 'best_effort'
                       else ReliabilityPolicy.RELIABLE)
        state_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=config.qos_depth,
                               reliability=reliability, durability=DurabilityPolicy.VOLATILE)
        out_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
        self.pub_wrench = self.create_publisher(WrenchStamped, 'wrench', out_qos)
        self.pub_stroke = self.create_publisher(WrenchStamped, 'stroke_wrench', out_qos)
        self.pub_power = self.create_publisher(Vector3Stamped, 'stroke_power', out_qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, 'diagnostics', 100)
        hidden = StateCallbackGroup()
        if config.use_joint_states:
            subs = [(self.create_subscription(JointState, 'joint_states', self._joint_states,
                                              state_qos, callback_group=hidden, raw=True),
                     self._joint_states)]
        else:
            subs = [(self.create_subscription(JointState, 'plunge_state', self._plunge,
                                              state_qos, callback_group=hidden, raw=True),
                     self._plunge),
                    (self.create_subscription(JointState, 'pitch_state', self._pitch,
                                              state_qos, callback_group=hidden, raw=True),
                     self._pitch)]
        self._lock = threading.Lock()
        self._pump = SubscriptionPump(self, subs, self._lock)
        u_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.create_subscription(Float64, 'u_inf', self._on_u_inf, u_qos)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)
        self.create_timer(config.diagnostics_period, self._heartbeat)
        self._handle(self.core.startup_events + table_events)
        self.core.start_clock()
        self._pump.start()
        for name, reason in self.startup_rejected:
            self._publish_fault(Fault('parameter.' + name, 'rejected at start-up: ' + reason,
                                      'ERROR'))
        for name, reason in self.startup_unknown:
            self._publish_fault(Fault('parameter.' + name, reason, 'WARN'))
        self.get_logger().info(
            f'estimator ready: model {config.model}, option {config.option}, '
            f'e_model {config.e_model}, '
            f'coefficients {self.core.update.case}, U_inf {config.u_inf} m/s, '
            f'frame {config.frame_id!r}, inputs '
            f'{"joint_states" if config.use_joint_states else "plunge_state + pitch_state"}'
            f'; npam_ros from {PACKAGE_DIR}'
            + (f'; {params_source}' if params_source else ''))

    # ------------------------------------------------------------------ parameters
    @staticmethod
    def _coerce_parameters(params: List[Parameter]) -> List[Parameter]:
        """An integer set for a floating-point parameter becomes that float (``u_inf 1``).

        ROS types ``1`` as an integer, and rclpy refuses an integer for a
        parameter declared as a double; every ROS tool types it so.
        """
        out = []
        for p in params:
            spec = SPECS.get(p.name)
            if spec is not None and p.type_ == Parameter.Type.INTEGER and \
                    isinstance(spec.default, float):
                p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
            out.append(p)
        return out

    def _declare(self, spec: ParamSpec):
        desc = descriptor(spec)
        given = parameter_override(self, spec.name)
        try:
            if isinstance(spec.default, float) and isinstance(given, int) and \
                    not isinstance(given, bool):   # -p u_inf:=1, or u_inf: 1 in a params file
                return self.declare_parameter(spec.name, normalize_value(spec.name, given),
                                              desc, ignore_override=True).value
            return self.declare_parameter(spec.name, spec.default, desc).value
        except (InvalidParameterValueException, InvalidParameterTypeException,
                ParameterException) as exc:
            reason = check_parameter(spec.name, given) or str(exc)
            self._reject_startup(spec.name, reason)
            return self.declare_parameter(spec.name, spec.default, desc,
                                          ignore_override=True).value

    def _reject_startup(self, name: str, reason: str) -> None:
        self.startup_rejected.append(
            (name, f'{reason}; using the default {SPECS[name].default!r}'))

    def _on_set_parameters(self, params: List[Parameter]) -> SetParametersResult:
        """Validate a runtime change as a whole; reject it with the reason."""
        try:
            values = {p.name: p.value for p in params}
            for name, value in values.items():
                reason = check_parameter(name, value)
                if reason:
                    raise ParameterError(name, reason)
                if SPECS[name].read_only and value != getattr(self.config, name):
                    raise ParameterError(name, f'{name} is read-only: allowed only at start-up')
            self._pending_config = self.config.with_values(values)
        except Exception as exc:  # noqa: B902 - ValueError, or TypeError from odd values
            self._pending_config = None
            self._publish_fault(Fault.of(exc, '; change rejected', prefix='parameter.'))
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _after_set_parameters(self, params: List[Parameter]) -> None:
        """Compute the new configuration's update off the sample path, then adopt it.

        The update is computed in a thread of its own, outside the lock the
        state handlers hold, so samples keep their wrenches (from the update in
        use) however long it takes; changes are applied in the order set.
        """
        cfg, self._pending_config = self._pending_config, None
        if cfg is None or not hasattr(self, 'core'):
            return
        self._reconfig.submit(self._reconfigure, cfg)

    def _reconfigure(self, cfg: EstimatorConfig) -> None:
        try:
            cfg, upd = self.core.prepare_config(cfg)
            with self._lock:
                self.config = cfg
                self._handle(self.core.adopt_config(cfg, upd))
        except Exception as exc:  # noqa: B902 - never let a worker thread die silently
            self._publish_fault(Fault('parameter', f'applying parameters failed: {exc}',
                                      'ERROR'))

    def wait_reconfigured(self, timeout: float = 10.0) -> None:
        """Block until every parameter change set so far is applied (tests, tools)."""
        self._reconfig.submit(int).result(timeout=timeout)

    def _replace_workers(self) -> None:
        """A worker died: start new ones off the sample path, then hand them to the core."""
        if self.worker == 'restarting' or self._pool is None:
            return
        self.worker = 'restarting'

        def restart() -> None:
            old = self._pool
            pool = make_pool(self.config.update_worker)
            with self._lock:
                self._pool = pool
                table, self._table_pool = self._table_pool, None
                self.core.set_submit(pool.submit, self._submit_table)
                self.worker_restarts += 1
                self.worker = 'running'
            for dead in (old, table):
                if dead is not None:
                    dead.shutdown(wait=False, cancel_futures=True)
            self._publish_fault(Fault(WORKER_FAULT + '.replaced', (
                f'update worker replaced (restarts: {self.worker_restarts}); updates resume '
                'at the next stroke'), 'WARN'))
        self._reconfig.submit(restart)

    # ------------------------------------------------------------------ inputs
    @staticmethod
    def _decode(buf: bytes):
        """``(stamp_ns, name, position, velocity)`` of a serialised JointState.

        The fast path is :func:`npam_ros.io.cdr.parse_joint_state`; anything it
        does not handle (another encapsulation) goes through rclpy.
        """
        try:
            return parse_joint_state(buf)
        except ValueError as exc:
            try:
                msg = deserialize_message(buf, JointState)
            except Exception:  # noqa: B902 - rclpy raises its own error types
                raise exc from None
            return stamp_ns(msg.header.stamp), msg.name, msg.position, msg.velocity

    def _plunge(self, buf: bytes) -> None:
        self._on_joint(buf, 'plunge_state', self.config.plunge_joint, self.core.add_plunge)

    def _pitch(self, buf: bytes) -> None:
        self._on_joint(buf, 'pitch_state', self.config.pitch_joint, self.core.add_pitch)

    def _on_joint(self, buf, topic, joint, add) -> None:
        try:
            stamp, names, position, velocity = self._decode(buf)
            pos, vel = joint_values(names, position, velocity, joint, topic)
            self._handle(add(stamp, pos, vel))
        except ValueError as exc:  # keyed by the field: "plunge_state.name" ...
            self._publish_fault(Fault.of(exc, '; message dropped'))
        except Exception as exc:  # noqa: B902 - never let a callback raise
            self._publish_fault(Fault(f'{topic}.internal', f'{type(exc).__name__}: {exc}',
                                      'ERROR'))

    def _joint_states(self, buf: bytes) -> None:
        try:
            cfg = self.config
            stamp, names, position, velocity = self._decode(buf)
            h, hd = joint_values(names, position, velocity, cfg.plunge_joint, 'joint_states')
            th, thd = joint_values(names, position, velocity, cfg.pitch_joint, 'joint_states')
            self._handle(self.core.add_joints(stamp, h, hd, th, thd))
        except ValueError as exc:
            self._publish_fault(Fault.of(exc, '; message dropped'))
        except Exception as exc:  # noqa: B902 - never let a callback raise
            self._publish_fault(Fault('joint_states.internal',
                                      f'{type(exc).__name__}: {exc}', 'ERROR'))

    def _on_u_inf(self, msg: Float64) -> None:
        try:
            with self._lock:
                self._handle(self.core.set_u_inf(msg.data))
        except Exception as exc:  # noqa: B902 - never let a callback raise
            self._publish_fault(Fault('u_inf.internal', f'{type(exc).__name__}: {exc}',
                                      'ERROR'))

    # ------------------------------------------------------------------ outputs
    def _handle(self, events) -> None:
        frame = self.config.frame_id
        for ev in events:
            if isinstance(ev, SampleForce):  # the hot path: serialised by npam_ros.io.cdr
                self.pub_wrench.publish(wrench_stamped(ev.stamp_ns, frame, ev.force, ev.torque))
            elif isinstance(ev, StrokeMean):
                self.pub_stroke.publish(self._wrench(ev.stamp_ns, ev.force, ev.torque, frame))
                self.pub_power.publish(self._power(ev, frame))
            elif isinstance(ev, UpdateApplied):
                self._publish_update(ev)
            elif isinstance(ev, Fault):
                self._publish_fault(ev)
                if ev.key == WORKER_FAULT:
                    self.worker = 'dead'
                    self._replace_workers()

    @staticmethod
    def _wrench(ns: int, force, torque, frame: str) -> WrenchStamped:
        msg = WrenchStamped()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        msg.header.frame_id = frame
        f, t = msg.wrench.force, msg.wrench.torque
        f.x, f.y, f.z = force
        t.x, t.y, t.z = torque
        return msg

    @staticmethod
    def _power(ev: StrokeMean, frame: str) -> Vector3Stamped:
        """``stroke_power``: (P̄ [W], T̄ [N], η) of a stroke (module doc)."""
        msg = Vector3Stamped()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ev.stamp_ns, 1_000_000_000)
        msg.header.frame_id = frame
        msg.vector.x, msg.vector.y, msg.vector.z = ev.power, ev.force[0], ev.efficiency
        return msg

    def _status(self, name: str, level: str, message: str, kv) -> DiagnosticStatus:
        return DiagnosticStatus(level=LEVELS[level], name=f'{NODE_NAME}: {name}',
                                message=message, hardware_id=self.config.frame_id,
                                values=[KeyValue(key=k, value=str(v)) for k, v in kv])

    def _publish(self, statuses) -> None:
        msg = DiagnosticArray(status=statuses)
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(msg)

    def _counters(self):
        p = self.core.pairer
        u, u_src = self.core.current_u_inf()
        return [('paired', p.paired), ('unpaired', p.unpaired), ('rejected_stamps', p.rejected),
                ('lost_plunge', self.core.lost['plunge']),
                ('lost_pitch', self.core.lost['pitch']),
                ('pending_plunge', p.pending), ('strokes', self.core.strokes),
                ('late_updates', self.core.late_updates),
                ('skipped_updates', self.core.skipped_updates),
                ('samples_without_wrench', self.core.samples_without_wrench),
                ('rejected_samples', self.core.rejected_samples),
                ('implausible_wrenches', self.core.implausible_wrenches),
                ('received_plunge', self.core.received['plunge']),
                ('received_pitch', self.core.received['pitch']),
                ('wrenches', self.core.wrenches),
                ('worker', self.worker), ('worker_restarts', self.worker_restarts),
                ('u_inf_now_mps', repr(u)), ('u_inf_source', u_src),
                ('faults', sum(self._fault_counts.values()))] + self._stroke_values()

    def _stroke_values(self):
        """The newest complete stroke's power, thrust, efficiency and moment (heartbeat)."""
        m = self.core.last_stroke
        if m is None:
            return [('stroke_power_w', 'nan'), ('stroke_thrust_n', 'nan'),
                    ('stroke_efficiency', 'nan'), ('stroke_torque_y_nm', 'nan')]
        return [('stroke_power_w', repr(m.power)), ('stroke_thrust_n', repr(m.force[0])),
                ('stroke_efficiency', repr(m.efficiency)),
                ('stroke_torque_y_nm', repr(m.torque[1]))]

    def _update_message(self, upd) -> tuple:
        if upd.state is None:
            return 'ERROR', f'update failed: {upd.error}'
        if upd.source == 'nominal':
            return 'OK', 'no complete period yet: using the nominal kinematics'
        if upd.error:
            return 'WARN', upd.error
        return 'OK', f'updated from {upd.source} kinematics'

    def _publish_update(self, ev: UpdateApplied) -> None:
        level, text = self._update_message(ev.update)
        self._publish([self._status('update', level, text,
                                    ev.update.status() + [('applied_at_ns', ev.stamp_ns)]
                                    + self._counters())])

    def _publish_fault(self, fault: Fault) -> None:
        self._fault_counts[fault.key] = self._fault_counts.get(fault.key, 0) + 1
        now = time.monotonic()
        if now - self._fault_last.get(fault.key, -1e9) < FAULT_REPEAT:
            return
        self._fault_last[fault.key] = now
        self.get_logger().warning(fault.message) if fault.level == 'WARN' else \
            self.get_logger().error(fault.message)
        self._publish([self._status('fault', fault.level, fault.message,
                                    [('key', fault.key),
                                     ('count', self._fault_counts[fault.key])])])

    def _check_worker(self) -> None:
        """A dead worker is found at the latest by the heartbeat (a submit fails at once)."""
        if self._pool is None or self.worker != 'running':
            return
        try:
            self._pool.submit(int)
        except BrokenExecutor:
            self.worker = 'dead'
            self._publish_fault(Fault(WORKER_FAULT, 'update worker died (found by the '
                                      'heartbeat); replacing it', 'ERROR'))
            self._replace_workers()

    def _heartbeat(self) -> None:
        try:
            self._check_worker()
            with self._lock:
                upd = self.core.active or self.core.update
                level, text = self._update_message(upd)
                health, problems = self.core.health(self.config.health_timeout)
                kv = upd.status() + self._counters() + [
                    ('parameter.' + name, reason)
                    for name, reason in self.startup_rejected + self.startup_unknown]
                u_src = self.core.current_u_inf()[1]
            if self.config.u_inf_source == 'topic' and u_src != 'topic':
                level = 'ERROR' if level == 'ERROR' else 'WARN'
                text += (f'; u_inf topic silent for more than u_inf_timeout = '
                         f'{self.config.u_inf_timeout:g} s: using the parameter u_inf = '
                         f'{self.config.u_inf:g} m/s')
            if self.startup_rejected:
                level = 'ERROR' if level == 'ERROR' else 'WARN'
                text += '; rejected at start-up: ' + ' | '.join(
                    reason for _, reason in self.startup_rejected)
            if self.startup_unknown:
                level = 'ERROR' if level == 'ERROR' else 'WARN'
                text += '; unknown parameters: ' + ' | '.join(
                    reason for _, reason in self.startup_unknown)
            if self.worker in ('dead', 'restarting'):
                health = 'ERROR'
                problems.append(f'update worker {self.worker}: identified updates stopped')
            if problems:
                level = worst(level, health)
                text += '; ' + '; '.join(problems)
            self._publish([self._status('heartbeat', level, text, kv)])
        except Exception as exc:  # noqa: B902 - never let a callback raise
            self.get_logger().error(f'heartbeat failed: {type(exc).__name__}: {exc}')

    def _submit_table(self, fn, *args):
        """Run a vortex table in a worker of its own, started at the first one.

        Stroke updates keep their worker, so a table never makes one late; the
        worker is started in a thread, never under the lock
        of the sample path.
        """
        def run():
            if self._table_pool is None:
                self._table_pool = make_pool(self.config.update_worker)
            return self._table_pool.submit(fn, *args).result()
        return self._table_thread.submit(run)

    def destroy_node(self):
        """Stop the state thread and the update workers, then the node."""
        self._pump.stop()
        self._reconfig.shutdown(wait=True, cancel_futures=True)
        self._table_thread.shutdown(wait=False, cancel_futures=True)
        for pool in (self._pool, self._table_pool):
            if pool is not None:
                pool.shutdown(wait=True, cancel_futures=True)
        return super().destroy_node()


def help_text() -> str:
    """``npam-estimator --help``: usage, the default parameters file and every parameter."""
    path = default_params_file()
    lines = [
        'usage: npam-estimator [--ros-args [--params-file FILE] [-p NAME:=VALUE ...] '
        '[-r FROM:=TO ...]]',
        '       ros2 run npam_ros estimator [--ros-args ...]',
        '',
        __doc__.splitlines()[0],
        'Subscribes plunge_state and pitch_state (sensor_msgs/JointState), publishes wrench, '
        'stroke_wrench',
        '(geometry_msgs/WrenchStamped: force and pitching moment), stroke_power '
        '(geometry_msgs/Vector3Stamped:',
        'power, thrust, efficiency) and diagnostics; docs/ros_interface.md.',
        '',
        f'Without --params-file it loads {path or "config/estimator.yaml (not found here)"}.',
        'Parameters (-p NAME:=VALUE; `npam params-file` writes them all with their defaults):',
    ]
    for p in PARAMETERS:
        default = repr(p.default) if isinstance(p.default, str) else str(p.default).lower() \
            if isinstance(p.default, bool) else f'{p.default:g}'
        unit = f' {p.unit}' if p.unit else ''
        allowed = (f'{p.choices[0]} ... {p.choices[-1]}' if p.name == 'case' else
                   ' | '.join(p.choices) if p.choices else
                   interval(p.low, p.high) + unit if p.low is not None else '')
        text = f'  {p.name} = {default}{unit}' + (f'  ({allowed})' if allowed else '')
        lines.append(text + '  ' + p.summary())
    lines += ['', 'Runs until SIGINT, SIGTERM or SIGHUP (exit 0); an unusable parameters file '
              'exits 2.']
    return '\n'.join(lines) + '\n'


def main(args: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``ros2 run npam_ros estimator`` / ``npam-estimator``."""
    given = list(sys.argv if args is None else args)
    if wants_help(given):
        sys.stdout.write(help_text())
        return 0
    argv = with_default_params(given)
    source = ''
    if argv != given:
        source = f'default parameters file {argv[argv.index("--params-file") + 1]}'
    error = params_files_error(argv)
    if error:
        return refuse('npam-estimator', error)
    node = None
    stop: List[int] = []
    try:
        # SIGINT and SIGTERM (systemd, docker, launch) both end the node cleanly, rc 0:
        # rclpy's own SIGTERM handler would chain to the default action and kill it
        try:
            rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
        except RuntimeError as exc:   # rcl's RCLError: e.g. a parameters file it cannot read
            return refuse('npam-estimator', rcl_error_line(exc))
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):   # all: a clean stop
            signal.signal(sig, lambda signum, frame: stop.append(signum))
        node = EstimatorNode(source)
        if isinstance(node._pool, ThreadPoolExecutor):  # the pump gets the GIL in 0.2 ms
            sys.setswitchinterval(SWITCH_INTERVAL)
        # everything built so far (rclpy, numpy, scipy, the model) lives as long as the
        # node: keep it out of the collector's scans, whose pauses would hit the sample path
        gc.collect()
        gc.freeze()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not stop and rclpy.ok():  # wakes at least every 0.1 s to see a signal
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
