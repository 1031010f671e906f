#!/usr/bin/env python3
"""Estimator soak test: 1 kHz state streams for a long time (default 10 min).

Two processes on loopback DDS (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``):
the estimator (``python -m npam_ros.ros.estimator``, default configuration:
best-effort state subscriptions, update worker process) and this driver,
which publishes ``plunge_state`` and ``pitch_state`` (thesis case 1003's
motion, 3.74 Hz) paced at the rate, each sample serialised as it is sent, and
receives ``wrench`` on its own wait-set thread.

Reported: samples sent, wrenches received, drops (sent − received, and the
estimator's own ``lost_*`` / ``unpaired`` counters), latency (pitch publish →
wrench receipt, driver monotonic clock) p50 / p99 / p99.9 / max overall and per
minute, resident memory of the estimator and its update worker at start
(after 10 s of streaming) and at the end, sampled every 10 s, and the number
of stroke updates (and how many the sample path had to wait for).  On a
shared machine the tails measure the competition for the cores.  Usage::

    .venv/bin/python benchmarks/bench_estimator_soak.py [--duration 600] [--rate 1000]

Exit status 0 when nothing was dropped and memory grew by less than
``--max-growth`` MiB (default 8), else 1.
"""

from __future__ import annotations

import argparse
import math
import os
import struct
import subprocess
import sys
import threading
import time
from typing import Dict, List

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)


def rss_mib(pid: int) -> float:
    """Resident memory [MiB] of ``pid`` plus its child processes (Linux /proc)."""
    total, pids = 0.0, [pid]
    try:
        with open(f'/proc/{pid}/task/{pid}/children') as f:
            pids += [int(p) for p in f.read().split()]
    except OSError:
        pass
    for p in pids:
        try:
            with open(f'/proc/{p}/status') as f:
                for line in f:
                    if line.startswith('VmRSS:'):
                        total += int(line.split()[1]) / 1024.0
        except OSError:
            pass
    return total


def cpu_seconds(pid: int) -> float:
    """User + system CPU time [s] of ``pid`` (Linux /proc)."""
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def main() -> int:
    """Run the soak and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--duration', type=float, default=600.0, help='seconds of streaming')
    ap.add_argument('--rate', type=float, default=1000.0, help='state rate [Hz]')
    ap.add_argument('--domain', type=int, default=93, help='ROS_DOMAIN_ID')
    ap.add_argument('--max-growth', type=float, default=8.0, metavar='MIB',
                    help='largest acceptable resident-memory growth')
    ap.add_argument('--estimator-arg', action='append', default=[], metavar='ARG',
                    help='extra --ros-args argument for the estimator')
    args = ap.parse_args()
    os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(args.domain),
                      AMENT_PREFIX_PATH=os.path.join(REPO, '.venv'))

    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState
    from npam_ros.ros.estimator import StateCallbackGroup, SubscriptionPump

    env = dict(os.environ, PYTHONUNBUFFERED='1')
    cmd = [sys.executable, '-m', 'npam_ros.ros.estimator']
    if args.estimator_arg:
        cmd += ['--ros-args'] + args.estimator_arg
    log_path = os.path.join('/tmp', f'npam_soak_estimator_{os.getpid()}.log')
    log = open(log_path, 'w')
    est = subprocess.Popen(cmd, env=env, cwd=REPO, stdout=log, stderr=subprocess.STDOUT)

    ctx = Context()
    rclpy.init(context=ctx, domain_id=args.domain)
    node = Node('soak_driver', context=ctx)
    n = int(args.duration * args.rate)
    sent_at: Dict[int, float] = {}
    lat = np.full(n, np.nan)
    index_of: Dict[int, int] = {}
    lock = threading.Lock()
    received = [0]

    def on_wrench(buf) -> None:
        now = time.monotonic()
        sec, nsec = struct.unpack_from('<iI', buf, 4)  # CDR LE: encapsulation, then stamp
        ns = sec * 1_000_000_000 + nsec
        with lock:
            t = sent_at.pop(ns, None)
            i = index_of.pop(ns, None)
        if t is not None:
            lat[i] = now - t
            received[0] += 1

    hidden = StateCallbackGroup()
    sub = node.create_subscription(WrenchStamped, 'wrench', on_wrench, QoSProfile(depth=10000),
                                   callback_group=hidden, raw=True)
    pump = SubscriptionPump(node, [(sub, on_wrench)])
    pump.start()
    sys.setswitchinterval(2e-4)
    diags: List = []
    node.create_subscription(DiagnosticArray, 'diagnostics', diags.append, 100)
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pub_h = node.create_publisher(JointState, 'plunge_state', qos)
    pub_t = node.create_publisher(JointState, 'pitch_state', qos)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    spin = threading.Thread(target=ex.spin, daemon=True)
    spin.start()
    rss: List = []
    try:
        end = time.monotonic() + 30
        while time.monotonic() < end and not (pub_h.get_subscription_count() >= 1
                                              and pub_t.get_subscription_count() >= 1
                                              and sub.get_publisher_count() >= 1):
            time.sleep(0.05)
        time.sleep(1.0)
        w = 2 * math.pi * 3.74
        dt = 1.0 / args.rate
        t0_ns = time.time_ns()
        h_msg, t_msg = JointState(name=['plunge']), JointState(name=['pitch'])
        cpu0 = cpu_seconds(est.pid)
        start = time.monotonic()
        next_rss = start + 10.0
        for i in range(n):
            target = start + i * dt
            while True:
                now = time.monotonic()
                if now >= target:
                    break
                time.sleep(min(target - now, 0.0005))
            tau = i * dt
            ns = t0_ns + int(round(tau * 1e9))
            stamp = divmod(ns, 1_000_000_000)
            h_msg.header.stamp.sec, h_msg.header.stamp.nanosec = stamp
            t_msg.header.stamp.sec, t_msg.header.stamp.nanosec = stamp
            h_msg.position = [0.03 * math.sin(w * tau + 0.4)]
            h_msg.velocity = [0.03 * w * math.cos(w * tau + 0.4)]
            t_msg.position = [0.1745 + 0.5236 * math.sin(w * tau + 0.4 + math.pi / 2)]
            t_msg.velocity = [0.5236 * w * math.cos(w * tau + 0.4 + math.pi / 2)]
            pub_h.publish(serialize_message(h_msg))
            data = serialize_message(t_msg)
            with lock:
                index_of[ns] = i
                sent_at[ns] = time.monotonic()
            pub_t.publish(data)
            if now >= next_rss:
                rss.append((now - start, rss_mib(est.pid)))
                next_rss += 10.0
        streamed = time.monotonic() - start
        cpu = (cpu_seconds(est.pid) - cpu0) / streamed
        rss.append((streamed, rss_mib(est.pid)))
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and received[0] < n:
            time.sleep(0.05)
        time.sleep(1.5)  # one more heartbeat
    finally:
        est.send_signal(2)
        try:
            rc = est.wait(20)
        except subprocess.TimeoutExpired:
            est.kill()
            rc = est.wait()
        pump.stop()
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        spin.join(10)
        log.close()
    ok = lat[np.isfinite(lat)] * 1e3
    drops = n - received[0]
    print(f'{n} samples at {args.rate:g} Hz for {args.duration:g} s (streamed in '
          f'{streamed:.1f} s); estimator exit status {rc}; load average '
          f'{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores')
    print(f'wrench received {received[0]}, drops {drops} ({100.0 * drops / n:.3f} %)')
    statuses = [{kv.key: kv.value for kv in st.values} for m in list(diags) for st in m.status
                if st.name == 'estimator: heartbeat']
    if statuses:
        hb = statuses[-1]
        print('estimator counters (last heartbeat): ' + ', '.join(
            f'{k} {hb.get(k)}' for k in ('paired', 'unpaired', 'rejected_stamps', 'lost_plunge',
                                         'lost_pitch', 'strokes', 'late_updates', 'faults')))
    if ok.size:
        p = np.percentile(ok, [50, 99, 99.9])
        print(f'latency pitch publish -> wrench: p50 {p[0]:.3f} ms  p99 {p[1]:.3f} ms  '
              f'p99.9 {p[2]:.3f} ms  max {ok.max():.3f} ms')
        per_min = int(60 * args.rate)
        rows = []
        for k in range(0, n, per_min):
            seg = lat[k:k + per_min]
            seg = seg[np.isfinite(seg)] * 1e3
            if seg.size:
                rows.append(f'{k // per_min}: {np.percentile(seg, 99):.2f}')
        print('p99 per minute [ms]: ' + ', '.join(rows))
    print(f'estimator CPU while streaming: {cpu:.2f} of one core')
    first = next((m for t, m in rss if t >= 10.0), rss[0][1] if rss else float('nan'))
    last = rss[-1][1] if rss else float('nan')
    print(f'resident memory (estimator + update worker): {first:.1f} MiB at 10 s, '
          f'{last:.1f} MiB at the end (growth {last - first:+.1f} MiB; samples every 10 s: '
          + ' '.join(f'{m:.1f}' for _, m in rss) + ')')
    print(f'estimator log: {log_path}')
    return 0 if drops == 0 and last - first < args.max_growth else 1


if __name__ == '__main__':
    sys.exit(main())
