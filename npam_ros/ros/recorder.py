"""MCAP recorder node (``ros2 run npam_ros recorder``, console script ``npam-recorder``).

Records the configured topics to a bag directory in rosbag2's MCAP layout
(:mod:`npam_ros.io.bag`): profile ``ros2``, ``ros2msg`` schemas built from
the installed ``.msg`` files, ``cdr`` messages, each channel's
``offered_qos_profiles`` and the ``rosbag2`` metadata record, chunked and
split by size or duration.

* Topics are subscribed raw (CDR bytes, no Python decoding) once a
  publisher appears, as rosbag2 does: a name that only has subscribers is
  not recorded until a publisher comes.  The type and the QoS are taken from
  the publishers (``qos_reliability``); a publisher that appears later with
  an incompatible QoS is reported on ``diagnostics`` (WARN) and, with
  ``qos_reliability = auto``, the topic is subscribed again with a QoS that
  matches every publisher (best effort, volatile).
* Messages are taken in a tight loop after each wake-up of the recorder's
  own wait set (the executor is only polled in between), so the node
  records far more than an executor's per-callback rate.
* SIGINT, SIGTERM and SIGHUP stop the node; everything already in the DDS
  queues is taken, the bag is closed and the counts are logged, so every
  message the node received is on disk.
* Crash safety: every ``flush_period`` the open MCAP chunk is finished and
  written and ``metadata.yaml`` (present from the start) is brought up to
  date, so a recorder killed outright (SIGKILL, power cut with
  ``fsync = flush``) loses at most the last ``flush_period`` of messages;
  ``npam bag recover BAG`` then makes the bag whole for any reader.
* A topic whose type is not installed gives a WARN (log and
  ``diagnostics``); the node keeps recording the others.
* An unwritable destination or a full disk gives an ERROR; messages stay in
  memory (at most ``max_pending_bytes``; beyond it ``drop_policy`` drops
  messages and counts them) and are written as soon as the destination
  accepts them again.  A bag directory deleted while recording is an ERROR
  at the next flush; the directory is re-created and the open file copied
  back from its still-open descriptor (files already closed are lost, and
  reported).

Usage::

    ros2 run npam_ros recorder                       # colcon install
    npam-recorder --ros-args -p output:=run1         # bag directory run1/run1_0.mcap ...
    npam-recorder --ros-args -p output:=run1.mcap    # one .mcap file (no split)
    npam-recorder --ros-args -p topics:='[wrench, diagnostics]' -p max_bag_size:=100000000

Parameters (read-only, read at start-up; invalid values exit 2 with one line):

=================  =========================  ==========================================
name               default                    meaning
=================  =========================  ==========================================
topics             plunge_state, pitch_state, topics to record (relative names resolve in
                   wrench, stroke_wrench,     the node namespace)
                   stroke_power, diagnostics,
                   dns/wrench
output             npam_bag_<date-time>       bag directory, or a ``.mcap`` file path
max_bag_size       0                          split at this many bytes per file (0: never)
max_bag_duration   0.0                        split at this many seconds per file (0: never)
compression        zstd                       chunk compression: zstd, lz4, none
chunk_size         1048576                    uncompressed chunk size [bytes]
batch_delay        0.001                      s to let messages accumulate after a wake-up
qos_depth          5000                       subscription queue depth (keep last)
qos_reliability    auto                       auto (as rosbag2: reliable if every publisher
                                              offers it), reliable, best_effort
discovery_period   0.5                        s between looks for topics not seen yet
retry_period       1.0                        s between retries of a failing destination
shutdown_timeout   5.0                        s to keep retrying at exit before giving up
flush_period       1.0                        s between chunk flushes and metadata.yaml
                                              updates (the most a crash can lose)
fsync              close                      never, close (each file as it closes), flush
                                              (also at every flush: survives power loss)
max_pending_bytes  268435456                  bytes held in memory for a failing
                                              destination (0: no limit)
drop_policy        oldest                     past max_pending_bytes drop the oldest held
                                              messages, or the newest arriving ones
=================  =========================  ==========================================

The log time of a message is its reception time (wall clock, or the ROS
clock with ``use_sim_time``); its publish time is the DDS source timestamp.
At exit the node logs ``received N messages, written N to BAG`` and exits 0,
or 1 when bytes could not reach the destination within ``shutdown_timeout``
or messages were dropped or lost.  It publishes its status at 1 Hz on
``diagnostics`` (name ``npam_recorder``: OK, WARN for uninstalled types and
incompatible publishers, ERROR while the destination fails and once messages
were dropped or lost), again with every count when the destination recovers
and at exit (so a bag that records ``diagnostics`` ends with its own final
status), and an ERROR at once for each file deleted while recording.
"""

from __future__ import annotations

import datetime
import signal
import sys
import textwrap
import time
from typing import Callable, Dict, List, Optional

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import rclpy
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType)
from rclpy.exceptions import ParameterException
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSPolicyKind, QoSProfile,
                       ReliabilityPolicy)
from rclpy.signals import SignalHandlerOptions

from npam_ros.ros import dds_profile, rosbag
from npam_ros.ros.command_line import params_files_error, rcl_error_line, refuse, wants_help
from npam_ros.ros.pump import RawTaker, SubscriptionWaitSet

DEFAULT_TOPICS = ['plunge_state', 'pitch_state', 'wrench', 'stroke_wrench', 'stroke_power',
                  'diagnostics', 'dns/wrench']


class Recorder(Node):
    """Subscribe to the configured topics and write every message to an MCAP bag."""

    def __init__(self, **kwargs) -> None:
        """Declare the parameters, open the bag and subscribe as publishers appear."""
        super().__init__('npam_recorder', **kwargs)
        self._declare_parameters()
        p = self.get_parameter
        self.topics: List[str] = [self.resolve_topic_name(t)
                                  for t in p('topics').value if t]
        output = p('output').value or datetime.datetime.now().strftime(
            'npam_bag_%Y_%m_%d-%H_%M_%S')
        self.qos_depth = int(p('qos_depth').value)
        self.qos_reliability = str(p('qos_reliability').value)
        self.shutdown_timeout = float(p('shutdown_timeout').value)
        self.batch_delay = float(p('batch_delay').value)
        self.flush_period = float(p('flush_period').value)
        self.writer = rosbag.BagWriter(
            output, compression=p('compression').value, chunk_size=int(p('chunk_size').value),
            max_bagfile_size=int(p('max_bag_size').value),
            max_bagfile_duration=float(p('max_bag_duration').value),
            retry_period=float(p('retry_period').value), fsync=str(p('fsync').value),
            max_pending_bytes=int(p('max_pending_bytes').value),
            drop_policy=str(p('drop_policy').value))
        # Log time: wall clock, or the ROS clock (e.g. /clock from npam-replay) with use_sim_time.
        if self.get_parameter('use_sim_time').value:
            clock = self.get_clock()
            self._now_ns: Callable[[], int] = lambda: clock.now().nanoseconds
        else:
            self._now_ns = time.time_ns
        self.received = 0
        self.received_by_topic: Dict[str, int] = {t: 0 for t in self.topics}
        self._subs: Dict[str, object] = {}
        self._qos: Dict[str, QoSProfile] = {}
        self.subs_version = 0
        """Counts changes of the subscriptions (the spin loop rebuilds its wait set)."""
        self._unavailable: Dict[str, str] = {}
        self._incompatible: List[tuple] = []
        self._qos_problems: Dict[str, str] = {}
        self.qos_events = 0
        self._disk_error: Optional[str] = None
        self._reported_drops = 0
        self._next_checkpoint = time.monotonic() + self.flush_period
        self._diag_pub = self.create_publisher(DiagnosticArray, 'diagnostics', 100)
        self._diag_timer = self.create_timer(1.0, self.publish_status)
        self._discover_timer = self.create_timer(float(p('discovery_period').value),
                                                 self.discover)
        self._retry_timer = self.create_timer(float(p('retry_period').value), self.check_disk)
        self.get_logger().info(
            f'recording {", ".join(self.topics)} to {self.writer.path} '
            f'(compression {p("compression").value}, split at '
            f'{self.writer.max_bagfile_size or "no"} bytes / '
            f'{p("max_bag_duration").value or "no"} s; flush every {self.flush_period:g} s, '
            f'fsync {self.writer.fsync_policy})')
        self.discover()

    def _declare_parameters(self) -> None:
        def desc(text: str, ptype: int, **extra) -> ParameterDescriptor:
            return ParameterDescriptor(description=text, type=ptype, read_only=True, **extra)
        self.declare_parameter('topics', DEFAULT_TOPICS, desc(
            'Topics to record (relative names resolve in the node namespace).',
            ParameterType.PARAMETER_STRING_ARRAY))
        self.declare_parameter('output', '', desc(
            'Bag directory to create; default npam_bag_<date-time> in the working directory.',
            ParameterType.PARAMETER_STRING))
        self.declare_parameter('max_bag_size', 0, desc(
            'Split to a new .mcap file once a file reaches this many bytes (0: never).',
            ParameterType.PARAMETER_INTEGER,
            integer_range=[IntegerRange(from_value=0, to_value=2**62, step=1)]))
        self.declare_parameter('max_bag_duration', 0.0, desc(
            'Split to a new .mcap file once a file spans this many seconds (0: never).',
            ParameterType.PARAMETER_DOUBLE,
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1e9)]))
        self.declare_parameter('compression', 'zstd', desc(
            'MCAP chunk compression: zstd, lz4 or none.', ParameterType.PARAMETER_STRING,
            additional_constraints='one of zstd, lz4, none'))
        self.declare_parameter('chunk_size', 1024 * 1024, desc(
            'Uncompressed MCAP chunk size in bytes (data reach the file a chunk at a time).',
            ParameterType.PARAMETER_INTEGER,
            integer_range=[IntegerRange(from_value=1024, to_value=2**31, step=1)]))
        self.declare_parameter('batch_delay', 0.001, desc(
            'Seconds to let messages accumulate after a wake-up before taking them: fewer '
            'wake-ups per message at high rates (0: take at once).',
            ParameterType.PARAMETER_DOUBLE,
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=0.1)]))
        self.declare_parameter('qos_depth', 5000, desc(
            'Subscription history depth (keep last), deep enough to absorb bursts; 5000 is '
            'also the most samples a Fast DDS reader queue holds here.',
            ParameterType.PARAMETER_INTEGER,
            integer_range=[IntegerRange(from_value=1, to_value=1000000, step=1)]))
        self.declare_parameter('qos_reliability', 'auto', desc(
            'auto (reliable when every publisher offers it, as rosbag2 does), reliable or '
            'best_effort.', ParameterType.PARAMETER_STRING,
            additional_constraints='one of auto, reliable, best_effort'))
        self.declare_parameter('discovery_period', 0.5, desc(
            'Seconds between looks for configured topics that have not appeared yet.',
            ParameterType.PARAMETER_DOUBLE,
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=60.0)]))
        self.declare_parameter('retry_period', 1.0, desc(
            'Seconds between attempts to write to a failing destination.',
            ParameterType.PARAMETER_DOUBLE,
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=60.0)]))
        self.declare_parameter('shutdown_timeout', 5.0, desc(
            'At exit, seconds to keep retrying a failing destination before giving up.',
            ParameterType.PARAMETER_DOUBLE,
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=3600.0)]))
        self.declare_parameter('flush_period', 1.0, desc(
            'Seconds between flushes: the open MCAP chunk is finished and written and '
            'metadata.yaml updated, so a crash loses at most this much.',
            ParameterType.PARAMETER_DOUBLE,
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=3600.0)]))
        self.declare_parameter('fsync', 'close', desc(
            'When to fsync: never, close (each file as it is closed) or flush (also at every '
            'flush, so that a power loss loses at most flush_period).',
            ParameterType.PARAMETER_STRING, additional_constraints='one of never, close, flush'))
        self.declare_parameter('max_pending_bytes', 256 * 1024 * 1024, desc(
            'Bytes of messages held in memory while the destination fails (0: no limit); '
            'beyond it drop_policy applies and the dropped messages are counted.',
            ParameterType.PARAMETER_INTEGER,
            integer_range=[IntegerRange(from_value=0, to_value=2**62, step=1)]))
        self.declare_parameter('drop_policy', 'oldest', desc(
            'Which messages to drop when max_pending_bytes is reached: oldest (the oldest held) '
            'or newest (the arriving ones).', ParameterType.PARAMETER_STRING,
            additional_constraints='one of oldest, newest'))
        reliability = self.get_parameter('qos_reliability').value
        if reliability not in ('auto', 'reliable', 'best_effort'):
            raise ValueError(f'qos_reliability = {reliability!r} is invalid: allowed auto, '
                             'reliable, best_effort')

    # ------------------------------------------------------------------ discovery
    def _subscription_qos(self, endpoints) -> QoSProfile:
        """The QoS to subscribe with to a topic whose publishers are ``endpoints``.

        ``auto``: reliable when every publisher is reliable, else best effort
        (which matches both); transient local when every publisher is.
        """
        profiles = [e.qos_profile for e in endpoints]
        if self.qos_reliability == 'reliable':
            reliability = ReliabilityPolicy.RELIABLE
        elif self.qos_reliability == 'best_effort' or not profiles or not all(
                q.reliability == ReliabilityPolicy.RELIABLE for q in profiles):
            reliability = ReliabilityPolicy.BEST_EFFORT
        else:
            reliability = ReliabilityPolicy.RELIABLE
        durability = (DurabilityPolicy.TRANSIENT_LOCAL if profiles and all(
            q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in profiles)
            else DurabilityPolicy.VOLATILE)
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.qos_depth,
                          reliability=reliability, durability=durability)

    def discover(self) -> None:
        """Subscribe to every configured topic that now has a publisher.

        As rosbag2 does, a topic is subscribed only once a publisher appears
        (a name that only has subscribers, such as the estimator's inputs, is
        waited for), with its type and a QoS chosen from its publishers.
        """
        pending = [t for t in self.topics if t not in self._subs]
        if not pending:
            self._discover_timer.cancel()
            return
        for topic in pending:
            endpoints = self.get_publishers_info_by_topic(topic)
            if not endpoints:
                continue
            type_name = endpoints[0].topic_type
            others = sorted({e.topic_type for e in endpoints} - {type_name})
            try:
                msg_class = rosbag.get_message_class(type_name)
                definition = rosbag.message_definition(type_name)
            except ValueError as exc:
                if self._unavailable.get(topic) != type_name:
                    self._unavailable[topic] = type_name
                    self.get_logger().warning(
                        f'not recording {topic}: type {type_name} is not installed ({exc})')
                    self._publish_diagnostic(DiagnosticStatus.WARN,
                                             f'{topic}: type {type_name} not installed',
                                             topic=topic, type=type_name, error=str(exc))
                continue
            qos = self._subscription_qos(endpoints)
            self.writer.add_topic(topic, type_name, [e.qos_profile for e in endpoints],
                                  definition=definition)
            self._subscribe(topic, msg_class, qos)
            self._unavailable.pop(topic, None)
            self.get_logger().info(
                f'recording {topic} [{type_name}] from {len(endpoints)} publisher(s), '
                f'{qos.reliability.name.lower()} depth {qos.depth}'
                + (f' (publishers of other types not recorded: {", ".join(others)})'
                   if others else ''))

    def _subscribe(self, topic: str, msg_class, qos: QoSProfile) -> None:
        def on_incompatible(info) -> None:
            self._incompatible.append((topic, info.total_count_change,
                                       int(info.last_policy_kind)))

        self._subs[topic] = self.create_subscription(
            msg_class, topic, self._make_callback(topic), qos, raw=True,
            event_callbacks=SubscriptionEventCallbacks(incompatible_qos=on_incompatible))
        self._qos[topic] = qos
        self.subs_version += 1

    def handle_qos_events(self) -> None:
        """Report publishers with an incompatible QoS; with ``auto``, subscribe again to match.

        Runs after the executor (never inside the event's own callback): the
        old subscription's queue is taken first, then it is replaced by one
        whose QoS matches every current publisher (best effort, volatile).
        """
        while self._incompatible:
            topic, count, kind = self._incompatible.pop(0)
            self.qos_events += 1
            try:
                policy = QoSPolicyKind(kind).name.lower()
            except ValueError:
                policy = str(kind)
            current = self._qos[topic]
            endpoints = self.get_publishers_info_by_topic(topic)
            wanted = self._subscription_qos(endpoints)
            text = (f'{topic}: {max(count, 1)} publisher(s) offer a QoS incompatible with the '
                    f'recorder\'s {current.reliability.name.lower()} / '
                    f'{current.durability.name.lower()} subscription (policy {policy})')
            resubscribe = self.qos_reliability == 'auto' and (
                wanted.reliability, wanted.durability) != (current.reliability,
                                                           current.durability)
            if resubscribe:
                self.drain(limit=10**9)
                sub = self._subs.pop(topic)
                msg_class = sub.msg_type
                self.destroy_subscription(sub)
                self._subscribe(topic, msg_class, wanted)
                info = self.writer.topics.get(topic)
                if info is not None:
                    info.offered_qos_profiles = [rosbag.qos_profile_from_rclpy(e.qos_profile)
                                                 for e in endpoints]
                text += (f'; subscribed again {wanted.reliability.name.lower()} / '
                         f'{wanted.durability.name.lower()}, which matches all '
                         f'{len(endpoints)} publisher(s)')
                self._qos_problems.pop(topic, None)
            else:
                text += ('; their messages are not recorded (qos_reliability = '
                         f'{self.qos_reliability})')
                self._qos_problems[topic] = text
            self.get_logger().warning(text)
            self._publish_diagnostic(DiagnosticStatus.WARN, text, topic=topic, policy=policy,
                                     incompatible_publishers=str(max(count, 1)))

    def _make_callback(self, topic: str) -> Callable[[bytes], None]:
        def callback(data: bytes) -> None:
            self._store(topic, data, self._now_ns(), 0)
        return callback

    # ------------------------------------------------------------------ messages
    def _store(self, topic: str, data: bytes, log_time: int, publish_time: int) -> None:
        self.received += 1
        self.received_by_topic[topic] += 1
        self.writer.write(topic, data, log_time, publish_time or log_time)

    def drain(self, limit: int = 100000) -> int:
        """Take every queued message of every subscription (at most ``limit``); return how many.

        This is the recorder's hot path: one ``take`` per message straight
        from the subscription handle, no executor round, no decoding.
        """
        taken = 0
        write, now_ns = self.writer.write, self._now_ns
        for topic, sub in self._subs.items():
            n = 0
            with RawTaker(sub) as take:
                while taken + n < limit:
                    item = take()
                    if item is None:
                        break
                    n += 1
                    write(topic, item[0], now_ns(),
                          item[1].get('source_timestamp') or None)
            self.received += n
            self.received_by_topic[topic] += n
            taken += n
        return taken

    # ------------------------------------------------------------------ faults
    def _publish_diagnostic(self, level: bytes, message: str, **values: str) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        status = DiagnosticStatus(level=level, name='npam_recorder', message=message,
                                  hardware_id=str(self.writer.path))
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        msg.status = [status]
        self._diag_pub.publish(msg)

    def publish_status(self, event: str = '') -> None:
        """Status: ERROR while the disk fails or once data were lost, WARN, else OK.

        Published at 1 Hz, when the destination recovers and at exit, each
        time with every count; ``event`` prefixes the message.
        """
        w = self.writer
        values = {'received': self.received, 'written_to_bag': w.message_count,
                  'pending_bytes': w.pending_bytes, 'queued_messages': w.queued_messages,
                  'dropped': w.dropped, 'lost_files': ' '.join(w.lost_files),
                  'lost_messages': w.lost_messages, 'qos_events': self.qos_events,
                  'recording': ' '.join(self._subs),
                  'waiting_for': ' '.join(t for t in self.topics if t not in self._subs)}
        for topic, type_name in self._unavailable.items():
            values[f'not_installed {topic}'] = type_name
        if self._disk_error is not None:
            level, text = DiagnosticStatus.ERROR, self._disk_error
        elif w.dropped or w.lost_files:
            level, text = DiagnosticStatus.ERROR, self._loss_text()
        elif self._unavailable or self._qos_problems:
            level, text = DiagnosticStatus.WARN, '; '.join(
                [f'type not installed: {t} [{ty}]' for t, ty in self._unavailable.items()]
                + list(self._qos_problems.values()))
        else:
            level, text = DiagnosticStatus.OK, 'recording'
        self._publish_diagnostic(level, f'{event}; {text}' if event else text, **values)

    def _loss_text(self) -> str:
        """What is missing from the bag for good (dropped messages, deleted files), or ''."""
        w = self.writer
        parts = []
        if w.dropped:
            parts.append(
                f'{w.dropped} messages dropped: the memory held for the failing destination '
                f'reached max_pending_bytes = {w.max_pending_bytes} (drop_policy '
                f'{w.drop_policy}; ' + ', '.join(
                    f'{t}: {n}' for t, n in w.dropped_by_topic.items()) + ')')
        if w.lost_files:
            parts.append(f'{len(w.lost_files)} closed file(s) deleted while recording '
                         f'({", ".join(w.lost_files)}): {w.lost_messages} messages lost')
        return '; '.join(parts)

    def _report_writer(self, ok: bool) -> None:
        """Log and publish what happened to the bag: files deleted, write errors, drops."""
        w = self.writer
        for event in w.take_events():
            self.get_logger().error(event)
            self._publish_diagnostic(DiagnosticStatus.ERROR, event, path=str(w.path))
        if w.dropped > self._reported_drops:
            self._reported_drops = w.dropped
            self.get_logger().error(self._loss_text(), throttle_duration_sec=10.0)
        err = w.error
        if not ok and err is not None:
            orphaned = w.pending_bytes - w.memory_bytes
            text = (f'cannot write bag {w.path}: {w.error_text}; {w.message_count} messages '
                    f'recorded, {w.memory_bytes} bytes held in memory for the disk'
                    + (f', {orphaned} only in a deleted file' if orphaned else '')
                    + f', retrying every {self._retry_timer.timer_period_ns * 1e-9:g} s')
            self.get_logger().error(text, throttle_duration_sec=10.0)
            if self._disk_error is None:
                self._publish_diagnostic(DiagnosticStatus.ERROR, text, path=str(err.filename),
                                         error=w.error_text,
                                         pending_bytes=str(w.pending_bytes))
            self._disk_error = text
        elif ok and self._disk_error is not None:
            self._disk_error = None
            self.get_logger().info(f'bag {w.path} writable again; backlog written')
            self.publish_status('destination writable again')

    def check_disk(self) -> None:
        """Retry a failing destination; log ERROR while it fails, INFO when it recovers."""
        self._report_writer(self.writer.flush(force=False))

    def time_to_checkpoint(self) -> float:
        """Seconds until the next flush is due (<= 0: due now)."""
        return self._next_checkpoint - time.monotonic()

    def maybe_checkpoint(self) -> None:
        """Flush when due: finish the open chunk, update ``metadata.yaml``, report.

        A flush starts ``min(0.1 s, 0.1 flush_period)`` before each
        ``flush_period`` is up, so that with the loop's own latency (a batch being taken, the flush
        itself) no received message waits in memory longer than
        ``flush_period``.
        """
        now = time.monotonic()
        if now < self._next_checkpoint:
            return
        self._next_checkpoint = now + self.flush_period - min(0.1, 0.1 * self.flush_period)
        ok = self.writer.checkpoint()
        self.get_logger().debug(f'flushed: {self.received} messages received, '
                                f'{self.writer.message_count} in the bag, on disk: {ok}')
        self._report_writer(ok)

    def finish(self) -> bool:
        """Publish a last status, take what is queued, close the bag, log the counts.

        Returns True when every message received is on disk.
        """
        self.publish_status('closing the bag')
        self.drain(limit=10**9)
        ok = self.writer.close()
        deadline = time.monotonic() + self.shutdown_timeout
        while not ok and time.monotonic() < deadline:
            time.sleep(min(0.2, self.shutdown_timeout))
            ok = self.writer.flush()
        w = self.writer
        for event in w.take_events():
            self.get_logger().error(event)
        per_topic = ', '.join(f'{t}: {n}' for t, n in self.received_by_topic.items() if n)
        loss = self._loss_text()
        if ok:
            line = (f'received {self.received} messages, written {w.message_count} to '
                    f'{w.path} ({len(w.files)} file(s)) [{per_topic}]')
            if loss:
                self.get_logger().error(f'{line}; {loss}')
            else:
                self.get_logger().info(line)
        else:
            self.get_logger().error(
                f'received {self.received} messages, written {w.message_count} but '
                f'{w.pending_bytes} bytes could not reach {w.path}: '
                f'{w.error_text or "the destination did not accept them"}'
                + (f'; {loss}' if loss else ''))
        return ok and not loss


def spin(node: Recorder, executor: SingleThreadedExecutor, stop: Callable[[], bool],
         period: float = 0.1) -> None:
    """Record until ``stop()``.

    The subscriptions are waited on with a wait set of their own (as
    :func:`rclpy.wait_for_message` does) and drained in one go after every
    wake-up, instead of one executor round per message; timers, discovery, QoS events and services
    still run through ``executor``, polled every ``period`` seconds.  The
    bag is flushed every ``flush_period`` whatever the message rate.
    """
    wait_set = None
    version = -1
    next_poll = 0.0
    while not stop() and rclpy.ok(context=node.context):
        now = time.monotonic()
        if now >= next_poll or wait_set is None:
            executor.spin_once(timeout_sec=0.0 if wait_set is not None else min(
                period, max(0.0, node.time_to_checkpoint())))
            node.handle_qos_events()
            next_poll = now + period
        node.maybe_checkpoint()
        if version != node.subs_version:
            subs = list(node._subs.values())
            wait_set = SubscriptionWaitSet(subs, node.context) if subs else None
            version = node.subs_version
        if wait_set is None:
            continue
        timeout = min(period, max(0.0, node.time_to_checkpoint()))
        ready = wait_set.wait(int(timeout * 1e9))
        if node.batch_delay and ready:
            time.sleep(node.batch_delay)
        while node.drain(limit=1000) >= 1000 and not stop():
            node.maybe_checkpoint()   # a flush is never held up by a long backlog


def help_text() -> str:
    """``npam-recorder --help``: usage and the parameters (this module's documentation)."""
    doc = __doc__
    usage = doc[doc.index('Usage::'):doc.index('The log time')].replace('Usage::', 'usage:')
    return (doc.splitlines()[0] + '\n\n' + textwrap.dedent(usage).rstrip()
            + '\n\nRecords until SIGINT, SIGTERM or SIGHUP: exit 0, or 1 if a message could '
            'not be written.\n')


def main(args: Optional[List[str]] = None) -> int:
    """Entry point of ``npam-recorder``: record until SIGINT, SIGTERM or SIGHUP."""
    stop_requested = []

    def request_stop(signum, _frame) -> None:
        stop_requested.append(signum)

    argv = list(sys.argv if args is None else args)
    if wants_help(argv):
        sys.stdout.write(help_text())
        return 0
    error = params_files_error(argv)
    if error:
        return refuse('npam-recorder', error)
    rc = 0
    profile = dds_profile.install()  # before rclpy.init: Fast DDS reads it at start-up
    try:
        try:
            rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
        except RuntimeError as exc:   # rcl's RCLError: e.g. a parameters file it cannot read
            return refuse('npam-recorder', rcl_error_line(exc))
        for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            signal.signal(signum, request_stop)
        try:
            node = Recorder()
        except (ValueError, ParameterException) as exc:
            print(f'npam-recorder: {exc}', file=sys.stderr)
            rclpy.try_shutdown()
            return 2
        node.get_logger().info(profile)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        try:
            spin(node, executor, lambda: bool(stop_requested))
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            if stop_requested:
                node.get_logger().info(
                    f'{signal.Signals(stop_requested[0]).name} received: closing the bag')
            rc = 0 if node.finish() else 1
            executor.remove_node(node)
            node.destroy_node()
            rclpy.try_shutdown()
    except KeyboardInterrupt:
        pass
    finally:
        dds_profile.remove()
    return rc


if __name__ == '__main__':
    sys.exit(main())
