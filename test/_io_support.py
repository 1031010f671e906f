"""Helpers of the recorder and replay process tests: a paced publisher and a recording subscriber.

Run as a script in a child process::

    python test/_io_support.py publish --count N --rate HZ [--odom] [--start-index I]
                                       [--best-effort] [--subscribers N]
    python test/_io_support.py subscribe --out FILE.json --expect N [--clock] [--best-effort]
                                         TOPIC:TYPE ...

``publish`` sends ``N`` JointState on ``plunge_state`` (effort[0] = index) and
``N`` WrenchStamped on ``wrench`` (force.x = index) once each topic has a
subscriber (``--subscribers N``: N matched subscriptions), printing ``published K``
every 100 samples and ``done N``; ``--best-effort`` offers best effort, as
sensor drivers do.
``subscribe`` records what it receives (decoded fields) to JSON, printing
``ready`` when its subscriptions exist.
"""

from __future__ import annotations

import argparse
import json
import re
import signal
import subprocess
import sys
import time
from typing import Dict, List, Optional

from _process_support import REPO, ros_env, start  # noqa: F401 (re-exported)

T0_NS = 1_765_000_000_000_000_000


def wait_for_line(log_path: str, pattern: str, timeout: float,
                  proc: Optional[subprocess.Popen] = None) -> re.Match:
    """Poll ``log_path`` until a line matches ``pattern``; fail with the log on timeout."""
    deadline = time.monotonic() + timeout
    regex = re.compile(pattern)
    while time.monotonic() < deadline:
        with open(log_path) as f:
            for line in f:
                m = regex.search(line)
                if m:
                    return m
        if proc is not None and proc.poll() is not None:
            time.sleep(0.2)
            with open(log_path) as f:
                text = f.read()
            m = regex.search(text)
            if m:
                return m
            raise AssertionError(f'process exited ({proc.returncode}) before {pattern!r}:\n'
                                 f'{text}')
        time.sleep(0.05)
    with open(log_path) as f:
        raise AssertionError(f'no line matching {pattern!r} within {timeout} s:\n{f.read()}')


def finish(proc: subprocess.Popen, timeout: float = 20.0, sig: int = signal.SIGINT) -> int:
    """Send ``sig`` if still running and wait; kill only if it does not exit."""
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        return -9


# --------------------------------------------------------------------------- child processes

def _publish(opts) -> int:
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    rclpy.init()
    node = rclpy.create_node('io_test_publisher')
    # the writer history holds the whole test stream: a reliable keep-last writer that a
    # busy reader lags by more than its depth overwrites unacknowledged samples
    qos = QoSProfile(depth=max(1000, int(opts.count)),
                     reliability=ReliabilityPolicy.BEST_EFFORT if opts.best_effort
                     else ReliabilityPolicy.RELIABLE)
    pubs = {'plunge_state': node.create_publisher(JointState, 'plunge_state', qos),
            'wrench': node.create_publisher(WrenchStamped, 'wrench', qos)}
    odom = None
    if opts.odom:
        from nav_msgs.msg import Odometry
        odom = node.create_publisher(Odometry, 'odom', qos)
    deadline = time.monotonic() + 30.0
    while any(p.get_subscription_count() < opts.subscribers for p in pubs.values()):
        if time.monotonic() > deadline:
            print('no subscriber', flush=True)
            return 1
        time.sleep(0.01)
    print('matched', flush=True)
    period = 1.0 / opts.rate
    t_start = time.monotonic()
    for k in range(opts.count):
        i = opts.start_index + k
        stamp = divmod(T0_NS + i * 1_000_000, 10**9)
        js = JointState()
        js.header.stamp.sec, js.header.stamp.nanosec = stamp
        js.name = ['plunge']
        js.position = [1e-3 * i]
        js.velocity = [-2e-3 * i]
        js.effort = [float(i)]
        w = WrenchStamped()
        w.header.stamp.sec, w.header.stamp.nanosec = stamp
        w.header.frame_id = 'wing'
        w.wrench.force.x = float(i)
        w.wrench.force.z = 0.5 * i
        pubs['plunge_state'].publish(js)
        pubs['wrench'].publish(w)
        if odom is not None and k % 10 == 0:
            odom.publish(Odometry())
        if (k + 1) % 100 == 0:
            print(f'published {k + 1}', flush=True)
        delay = t_start + (k + 1) * period - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    for p in pubs.values():
        from rclpy.duration import Duration
        p.wait_for_all_acked(Duration(seconds=2))
    print(f'done {opts.count}', flush=True)
    time.sleep(opts.linger)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def _subscribe(opts) -> int:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    sys.path.insert(0, REPO)
    from npam_ros.ros import rosbag as mcap_io
    rclpy.init()
    node = rclpy.create_node('io_test_subscriber')
    qos = QoSProfile(depth=10000, reliability=ReliabilityPolicy.BEST_EFFORT if opts.best_effort
                     else ReliabilityPolicy.RELIABLE)
    got: Dict[str, list] = {}
    t_first: List[float] = []

    def make_cb(topic: str):
        def cb(msg) -> None:
            now = time.monotonic()
            if not t_first:
                t_first.append(now)
            got.setdefault(topic, []).append([now - t_first[0], _fields(msg)])
        return cb

    subs = []
    for spec in opts.topics:
        topic, type_name = spec.split(':')
        subs.append(node.create_subscription(mcap_io.get_message_class(type_name), topic,
                                             make_cb(topic), qos))
    if opts.clock:
        from rosgraph_msgs.msg import Clock
        subs.append(node.create_subscription(Clock, '/clock', make_cb('/clock'), qos))
    stop: List[int] = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    print('ready', flush=True)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    deadline = time.monotonic() + opts.timeout
    try:
        while not stop and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            n = sum(len(v) for k, v in got.items() if k != '/clock')
            if opts.expect and n >= opts.expect:
                t_end = time.monotonic() + 0.3  # catch stragglers and duplicates, if any
                while time.monotonic() < t_end:
                    executor.spin_once(timeout_sec=0.02)
                break
    finally:
        with open(opts.out, 'w') as f:
            json.dump(got, f)
        print(f'received {sum(len(v) for v in got.values())}', flush=True)
        _exit_if_teardown_hangs(TEARDOWN_LIMIT)
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


TEARDOWN_LIMIT = 15.0
"""Seconds the subscriber's DDS teardown may take once its results are written."""


def _exit_if_teardown_hangs(seconds: float) -> None:
    """Exit 0 with a logged stack if the teardown outlasts ``seconds`` (results are on disk).

    The recording is complete when this is armed; a Fast DDS participant
    teardown that hangs on a loaded machine must not turn into a test's
    timeout.  The log line and the stacks say where it hung.
    """
    import faulthandler
    import os
    import threading

    def bail() -> None:
        print(f'teardown took more than {seconds:g} s after the results were written: '
              'exiting (stacks below)', flush=True)
        faulthandler.dump_traceback(file=sys.stdout, all_threads=True)
        sys.stdout.flush()
        os._exit(0)
    timer = threading.Timer(seconds, bail)
    timer.daemon = True
    timer.start()


def _fields(msg) -> list:
    """The values the tests compare, per message type."""
    name = type(msg).__name__
    if name == 'JointState':
        return [msg.header.stamp.sec, msg.header.stamp.nanosec, list(msg.name),
                list(msg.position), list(msg.velocity), list(msg.effort)]
    if name == 'WrenchStamped':
        f = msg.wrench.force
        return [msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id,
                f.x, f.y, f.z]
    if name == 'Clock':
        return [msg.clock.sec, msg.clock.nanosec]
    return [repr(msg)]


def main() -> int:
    """Dispatch ``publish`` / ``subscribe``."""
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest='cmd', required=True)
    p = sub.add_parser('publish')
    p.add_argument('--count', type=int, required=True)
    p.add_argument('--rate', type=float, default=1000.0)
    p.add_argument('--start-index', type=int, default=0)
    p.add_argument('--odom', action='store_true')
    p.add_argument('--linger', type=float, default=0.5)
    p.add_argument('--best-effort', action='store_true')
    p.add_argument('--subscribers', type=int, default=1)
    s = sub.add_parser('subscribe')
    s.add_argument('topics', nargs='+')
    s.add_argument('--out', required=True)
    s.add_argument('--expect', type=int, default=0)
    s.add_argument('--clock', action='store_true')
    s.add_argument('--timeout', type=float, default=30.0)
    s.add_argument('--best-effort', action='store_true')
    opts = parser.parse_args()
    try:
        return _publish(opts) if opts.cmd == 'publish' else _subscribe(opts)
    except KeyboardInterrupt:
        return 0


if __name__ == '__main__':
    sys.exit(main())
