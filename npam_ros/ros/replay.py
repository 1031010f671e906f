"""Bag replay node (``npam-replay BAG``, also ``ros2 run npam_ros replay BAG``).

Publishes the messages of an MCAP bag (a rosbag2 bag directory or one
``.mcap`` file) with their recorded timing, scaled by ``--rate``, with the
QoS each topic's publishers offered when it was recorded
(``offered_qos_profiles``), optionally publishing ``/clock``
(``rosgraph_msgs/Clock``) and looping.  With ``--wait-for-subscribers N`` it
waits until every replayed topic has N matched subscriptions before the
first message, so that reliable subscribers lose nothing; ``--wait-topics
T:N ...`` waits for N subscriptions on topic T (e.g. the estimator and the
recorder on each state topic, the recorder alone on ``/dns/wrench``);
``--wait-graph T:N ...`` waits for N subscriptions in the ROS graph on a topic
the bag does not hold (``/wrench:1``: a recorder of the estimator's output
has subscribed before the first state is sent).
Messages are published as the recorded CDR bytes (no decode / encode).

Usage::

    npam-replay BAG [--rate R] [--clock [HZ]] [--loop] [--topics T ...]
                    [--wait-for-subscribers N] [--wait-topics T[:N] ...]
                    [--wait-graph T[:N] ...] [--wait-timeout S] [--qos-depth D]
                    [--ros-args ...]

Exits 0 when the bag has been played (or on SIGINT / SIGTERM / SIGHUP), 1 when
subscribers did not appear in time, 2 on a bad argument or an unreadable bag.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from typing import Dict, List, Optional, Sequence, Tuple

import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock

from npam_ros.ros import dds_profile, rosbag


def _positive_float(text: str) -> float:
    value = float(text)
    if not value > 0.0 or value == float('inf'):
        raise argparse.ArgumentTypeError(f'{text} is invalid: allowed (0, inf)')
    return value


class _OneLineParser(argparse.ArgumentParser):
    """Argument errors in one line (``npam-replay: error: …``), exit status 2."""

    def error(self, message: str):
        """Print the one line and exit 2."""
        self.exit(2, f'{self.prog}: error: {message} (see {self.prog} --help)\n')


def build_parser() -> argparse.ArgumentParser:
    """Command-line interface of ``npam-replay``."""
    parser = _OneLineParser(
        prog='npam-replay', description='Publish the messages of an MCAP bag with their '
        'recorded timing and QoS.')
    parser.add_argument('bag', help='bag directory (rosbag2 layout) or .mcap file')
    parser.add_argument('--rate', type=_positive_float, default=1.0,
                        help='playback speed factor (default 1)')
    parser.add_argument('--clock', type=_positive_float, nargs='?', const=100.0, default=None,
                        metavar='HZ', help='publish /clock (rosgraph_msgs/Clock) at this rate '
                        'of bag time (default 100 Hz when given)')
    parser.add_argument('--loop', action='store_true', help='play again and again until '
                        'interrupted')
    parser.add_argument('--topics', nargs='+', default=None, metavar='TOPIC',
                        help='replay only these topics')
    parser.add_argument('--wait-for-subscribers', type=int, default=0, metavar='N',
                        help='wait until every replayed topic has N subscriptions')
    parser.add_argument('--wait-topics', nargs='+', default=None, metavar='TOPIC[:N]',
                        help='topics to wait for subscribers on before the first message: '
                        'TOPIC waits for --wait-for-subscribers, TOPIC:N for N (default: '
                        'all replayed topics, with --wait-for-subscribers)')
    parser.add_argument('--wait-graph', nargs='+', default=None, metavar='TOPIC[:N]',
                        help='topics of other nodes (not in the bag) to wait for N '
                        'subscriptions on in the ROS graph, e.g. /wrench:1 for a recorder of '
                        'the estimator\'s output (N default 1)')
    parser.add_argument('--wait-timeout', type=_positive_float, default=30.0, metavar='S',
                        help='give up waiting for subscribers after S seconds (default 30)')
    parser.add_argument('--qos-depth', type=int, default=1000, metavar='D',
                        help='minimum publisher history depth (keep last), so that bursts are '
                        'not dropped (default 1000)')
    parser.add_argument('--start-offset', type=float, default=0.0, metavar='S',
                        help='skip the first S seconds of the bag')
    parser.add_argument('--delivery-timeout', type=float, default=5.0, metavar='S',
                        help='at the end, wait up to S seconds for reliable subscribers to '
                        'acknowledge every message before exiting (default 5)')
    return parser


def parse_wait_topic(spec: str, default: int, option: str = '--wait-topics') -> Tuple[str, int]:
    """``'TOPIC:N'`` → ``(TOPIC, N)``; ``'TOPIC'`` → ``(TOPIC, default)``.

    ValueError naming ``option`` and the entry when N is not a whole number
    >= 1 (topic names cannot hold a colon, so the split is unambiguous).
    """
    name, sep, count = spec.rpartition(':')
    if not sep:
        return spec, default
    try:
        n = int(count)
    except ValueError:
        n = 0
    if not name or n < 1:
        raise ValueError(f'{option} {spec!r} is invalid: allowed TOPIC or TOPIC:N with '
                         'N >= 1 subscribers')
    return name, n


class BagPlayer(Node):
    """Publish a bag's messages on their topics with their recorded QoS and timing."""

    def __init__(self, reader: rosbag.BagReader, topics: List[str], qos_depth: int,
                 clock_hz: Optional[float]) -> None:
        """Publishers for ``topics`` of ``reader``; ``/clock`` at ``clock_hz`` if given."""
        super().__init__('npam_replay')
        self.reader = reader
        self.publisher_for: Dict[str, object] = {}
        for topic in topics:
            info = reader.topics[topic]
            msg_class = rosbag.get_message_class(info.type)
            qos = self.playback_qos(info.offered_qos_profiles, qos_depth)
            self.publisher_for[topic] = self.create_publisher(msg_class, topic, qos)
            self.get_logger().info(
                f'{topic} [{info.type}] {info.message_count} msgs, '
                f'{qos.reliability.name.lower()} / {qos.durability.name.lower()} '
                f'depth {qos.depth}')
        self.clock_pub = None
        self.clock_period_ns = 0
        if clock_hz:
            self._clock_class = Clock
            self.clock_pub = self.create_publisher(Clock, '/clock', QoSProfile(depth=100))
            self.clock_period_ns = int(1e9 / clock_hz)
        self.published = 0

    @staticmethod
    def playback_qos(offered: Sequence[dict], min_depth: int) -> QoSProfile:
        """QoS to offer: the recorded one if all publishers agreed (as ``ros2 bag play``).

        Without a record, or with publishers that disagreed, the rclpy default
        (reliable, volatile) is offered.  The history depth is at least
        ``min_depth``; history does not affect compatibility.
        """
        qos = None
        if offered:
            candidates = [rosbag.qos_profile_to_rclpy(p) for p in offered]
            first = candidates[0]
            if all(c.reliability == first.reliability and c.durability == first.durability
                   for c in candidates):
                qos = first
        if qos is None:
            qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        if qos.history != HistoryPolicy.KEEP_ALL:
            qos.history = HistoryPolicy.KEEP_LAST
            qos.depth = max(int(qos.depth), int(min_depth))
        return qos

    def wait_for_subscribers(self, counts: Dict[str, int], timeout: float, stop) -> bool:
        """Block until each topic of ``counts`` has that many matched subscriptions."""
        deadline = time.monotonic() + timeout
        while not stop():
            have = {t: (self.publisher_for[t].get_subscription_count() if t in self.publisher_for
                        else self.count_subscribers(t)) for t in counts}
            missing = [f'{t} ({have[t]} of {n})' for t, n in counts.items() if have[t] < n]
            if not missing:
                return True
            if time.monotonic() > deadline:
                self.get_logger().error(
                    f'timed out after {timeout:g} s waiting for subscribers on '
                    f'{", ".join(missing)}')
                return False
            time.sleep(0.01)
        return False

    def _publish_clock(self, bag_ns: int) -> None:
        msg = self._clock_class()
        msg.clock.sec, msg.clock.nanosec = divmod(int(bag_ns), 10**9)
        self.clock_pub.publish(msg)

    def play(self, rate: float, loop: bool, start_offset: float, stop) -> None:
        """Publish the bag once (or until ``stop()`` when looping) with scaled timing."""
        topics = list(self.publisher_for)
        while not stop():
            bag_t0 = None
            wall_t0 = time.monotonic()
            next_clock = None
            for topic, data, log_ns, _pub_ns in self.reader.messages(topics, decode=False):
                if stop():
                    return
                if bag_t0 is None:
                    bag_t0 = log_ns + int(start_offset * 1e9)
                    next_clock = bag_t0
                if log_ns < bag_t0:
                    continue
                target = wall_t0 + (log_ns - bag_t0) * 1e-9 / rate
                delay = target - time.monotonic()
                if delay > 0.0:
                    time.sleep(delay)
                if self.clock_pub is not None and log_ns >= next_clock:
                    self._publish_clock(log_ns)
                    next_clock = log_ns + self.clock_period_ns
                self.publisher_for[topic].publish(bytes(data))
                self.published += 1
            if not loop:
                return

    def wait_until_delivered(self, timeout: float = 5.0) -> None:
        """Wait until reliable subscribers acknowledged everything (bounded)."""
        deadline = time.monotonic() + timeout
        for pub in self.publisher_for.values():
            left = max(0.0, deadline - time.monotonic())
            pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))


def main(args: Optional[List[str]] = None) -> int:
    """Entry point of ``npam-replay``."""
    argv = sys.argv if args is None else args
    parser = build_parser()
    opts = parser.parse_args(remove_ros_args(argv)[1:])
    if (opts.wait_for_subscribers < 0 or opts.qos_depth < 1 or opts.start_offset < 0
            or opts.delivery_timeout < 0):
        parser.error('--wait-for-subscribers, --start-offset and --delivery-timeout must be '
                     '>= 0, --qos-depth >= 1')
    try:
        reader = rosbag.BagReader(opts.bag)
        topics = ([reader.resolve_topic(t) for t in opts.topics] if opts.topics
                  else sorted(reader.topics))
        wait = {}
        for spec in opts.wait_topics or (topics if opts.wait_for_subscribers else []):
            name, n = parse_wait_topic(spec, opts.wait_for_subscribers)
            wait[reader.resolve_topic(name)] = n
        graph = {}
        for spec in opts.wait_graph or []:
            name, n = parse_wait_topic(spec, 1, '--wait-graph')
            name = name if name.startswith('/') else '/' + name
            if name in reader.topics:
                raise ValueError(f'--wait-graph {name} is in the bag: allowed a topic the bag '
                                 'does not hold (use --wait-topics for replayed ones)')
            graph[name] = n
        for t in topics:
            rosbag.get_message_class(reader.topics[t].type)
    except ValueError as exc:
        print(f'npam-replay: {exc}', file=sys.stderr)
        return 2
    missing = [t for t in wait if t not in topics]
    if missing:
        print(f'npam-replay: --wait-topics {", ".join(missing)} not replayed', file=sys.stderr)
        return 2
    wait.update(graph)

    stop_requested: List[int] = []

    def request_stop(signum, _frame) -> None:
        stop_requested.append(signum)

    def stop() -> bool:
        return bool(stop_requested)

    rc = 0
    profile = dds_profile.install()  # a high-rate publisher: larger Fast DDS transports
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
        for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            signal.signal(signum, request_stop)
        try:
            node = BagPlayer(reader, topics, opts.qos_depth, opts.clock)
        except ValueError as exc:
            print(f'npam-replay: {opts.bag}: {exc}', file=sys.stderr)
            rclpy.try_shutdown()
            return 2
        node.get_logger().info(profile)
        try:
            if wait and not node.wait_for_subscribers(wait, opts.wait_timeout, stop):
                rc = 0 if stop() else 1
            else:
                t0 = time.monotonic()
                node.play(opts.rate, opts.loop, opts.start_offset, stop)
                t1 = time.monotonic()
                node.wait_until_delivered(opts.delivery_timeout)
                node.get_logger().info(
                    f'published {node.published} messages in {t1 - t0:.2f} s; acknowledged by '
                    f'reliable subscribers {time.monotonic() - t1:.2f} s later')
        except ValueError as exc:
            node.get_logger().error(str(exc))
            rc = 2
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    except KeyboardInterrupt:
        pass
    finally:
        dds_profile.remove()
    return rc


if __name__ == '__main__':
    sys.exit(main())
