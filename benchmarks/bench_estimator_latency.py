#!/usr/bin/env python3
"""Added latency of the estimator (state in → wrench out) at 1 kHz, over an echo floor.

Three processes on loopback DDS (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``):

* the estimator (``python -m npam_ros.ros.estimator``, default configuration);
* a bare echo node (this script with ``--echo``): subscribes ``pitch_state``
  with the estimator's QoS and republishes each message unchanged on ``echo``
  — the floor of one hop through rclpy and DDS.  Like the estimator it takes
  the serialised message (``raw=True``) and every queued message per executor
  wake, so the difference is the estimator's own work (decode, pair, force,
  encode), not executor scheduling;
* this driver: publishes ``plunge_state`` then ``pitch_state`` (same stamp) at
  the rate, and receives ``wrench`` and ``echo``.

The latency of a sample is the time from publishing its pitch message (the
one that completes the pair) to receiving the message carrying its stamp, on
the driver's monotonic clock.  Reported: p50/p99/max for both paths, the
added latency (estimator − echo) at p50 and p99, the per-sample difference
(which cancels delays common to both paths, e.g. the driver's own
scheduling), the CPU each process used, and the drops (messages sent but
never received).  On a machine where other work competes for the cores the
tails measure that competition (look at the echo floor's p99).  On a VM the
vCPUs themselves pause for milliseconds (the timer-jitter lines, measured
first, show it); ``--fifo 50`` runs all three processes at real-time
priority, as onboard.  Usage::

    .venv/bin/python benchmarks/bench_estimator_latency.py [--duration 60] [--rate 1000] \
        [--fifo 50]
"""

from __future__ import annotations

import argparse
import gc
import os
import subprocess
import sys
import threading
import time

import numpy as np

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState

from npam_ros.ros.estimator import StateCallbackGroup, SubscriptionPump

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STATE_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
OUT_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def echo_main() -> int:
    """The echo node: pitch_state → echo, unchanged."""
    rclpy.init()
    node = Node('echo')
    pub = node.create_publisher(JointState, 'echo', OUT_QOS)
    subs = []

    def echo(msg):
        pub.publish(msg)
        progress = True
        while progress:  # the estimator's drain, so the floor has the same executor cost
            progress = False
            with subs[0].handle:
                got = subs[0].handle.take_message(subs[0].msg_type, subs[0].raw)
            if got is not None:
                pub.publish(got[0])
                progress = True
    subs.append(node.create_subscription(JointState, 'pitch_state', echo, STATE_QOS, raw=True))
    gc.collect()
    gc.freeze()
    if '--gc' not in sys.argv:
        gc.disable()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def stamp_ns(msg) -> int:
    """The message header's stamp in integer nanoseconds."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process [s] (Linux /proc)."""
    try:
        with open(f'/proc/{pid}/stat') as f:
            fields = f.read().rsplit(')', 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    except (OSError, IndexError, ValueError):
        return float('nan')


def rss_mib(pid: int) -> float:
    """Resident memory of a process [MiB] (Linux /proc)."""
    try:
        with open(f'/proc/{pid}/status') as f:
            for line in f:
                if line.startswith('VmRSS:'):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float('nan')


def timer_jitter_ms(duration: float) -> np.ndarray:
    """Overshoot [ms] of 1 ms sleeps over ``duration`` s, before anything else starts.

    The scheduling floor of the machine itself: no process here can react
    faster than this at the same percentile, DDS or not.
    """
    over = []
    end = time.monotonic() + duration
    while time.monotonic() < end:
        t0 = time.monotonic()
        time.sleep(0.001)
        over.append(time.monotonic() - t0 - 0.001)
    return np.array(over) * 1e3


def set_fifo(priority: int) -> bool:
    """Put this process under ``SCHED_FIFO`` at ``priority`` (0: leave it); False if refused."""
    if priority <= 0:
        return True
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        return True
    except (PermissionError, OSError):
        return False


def percentiles(x: np.ndarray):
    """p50, p99 and the maximum of ``x``."""
    return np.percentile(x, 50), np.percentile(x, 99), np.max(x)


def main() -> int:
    """Run the benchmark and print its figures."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--duration', type=float, default=60.0, help='seconds of streaming')
    ap.add_argument('--rate', type=float, default=1000.0, help='state rate [Hz]')
    ap.add_argument('--domain', type=int, default=35, help='ROS_DOMAIN_ID')
    ap.add_argument('--estimator-arg', action='append', default=[], metavar='ARG',
                    help='extra --ros-args argument for the estimator, e.g. '
                    '--estimator-arg=-p --estimator-arg=update_worker:=thread')
    ap.add_argument('--gc', action='store_true', help='keep the driver\'s and echo\'s garbage '
                    'collector on while streaming (default off: their pauses are not the '
                    'estimator\'s)')
    ap.add_argument('--fifo', type=int, default=0, metavar='PRIO',
                    help='run the estimator, the echo and the driver under SCHED_FIFO at '
                    'this priority (as an onboard deployment would; needs CAP_SYS_NICE)')
    ap.add_argument('--echo', action='store_true', help=argparse.SUPPRESS)
    args = ap.parse_args()
    os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(args.domain))
    if args.echo:
        return echo_main() if set_fifo(args.fifo) else 1
    jitter = timer_jitter_ms(5.0)
    if not set_fifo(args.fifo):
        print(f'--fifo {args.fifo}: SCHED_FIFO refused (needs CAP_SYS_NICE)')
        return 2
    if args.fifo:     # the same sleeps at real-time priority: what is left is the hypervisor's
        fifo_jitter = timer_jitter_ms(5.0)
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    chrt = ['chrt', '-f', str(args.fifo)] if args.fifo else []
    est = chrt + [sys.executable, '-m', 'npam_ros.ros.estimator']
    if args.estimator_arg:
        est += ['--ros-args'] + args.estimator_arg
    procs = [subprocess.Popen(est, env=env, cwd=REPO, stdout=subprocess.DEVNULL),
             subprocess.Popen([sys.executable, os.path.abspath(__file__), '--echo',
                               '--domain', str(args.domain), '--fifo', str(args.fifo)]
                              + (['--gc'] if args.gc else []), env=env, cwd=REPO)]
    ctx = Context()
    rclpy.init(context=ctx, domain_id=args.domain)
    node = Node('latency_driver', context=ctx)
    sent = {}
    got_w, got_e = {}, {}

    def on_msg(store):
        def cb(msg):
            store[stamp_ns(msg)] = time.monotonic()
        return cb
    # received by the estimator's own pump, so the driver is not the bottleneck it measures
    hidden = StateCallbackGroup()
    pump = SubscriptionPump(node, [(node.create_subscription(
        WrenchStamped, 'wrench', on_msg(got_w), QoSProfile(depth=10000),
        callback_group=hidden), on_msg(got_w)), (node.create_subscription(
            JointState, 'echo', on_msg(got_e), QoSProfile(depth=10000),
            callback_group=hidden), on_msg(got_e))])
    pump.start()
    sys.setswitchinterval(2e-4)
    diags = []
    node.create_subscription(DiagnosticArray, 'diagnostics', diags.append, 100)
    pub_h = node.create_publisher(JointState, 'plunge_state', OUT_QOS)
    pub_t = node.create_publisher(JointState, 'pitch_state', OUT_QOS)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    spin = threading.Thread(target=ex.spin, daemon=True)
    spin.start()
    try:
        end = time.monotonic() + 30
        while time.monotonic() < end and not (pub_h.get_subscription_count() >= 1
                                              and pub_t.get_subscription_count() >= 2):
            time.sleep(0.05)
        time.sleep(1.0)  # let the reverse direction (wrench, echo) match too
        w = 2 * np.pi * 3.74
        n = int(args.duration * args.rate)
        dt = 1.0 / args.rate
        t0_ns = time.time_ns() + 2_000_000_000
        stamps, frames = [], []
        h_msg, t_msg = JointState(name=['plunge']), JointState(name=['pitch'])
        for i in range(n):  # serialised beforehand: the driver's own cost stays small
            tau = i * dt
            ns = t0_ns + int(round(tau * 1e9))
            stamp = divmod(ns, 1_000_000_000)
            h_msg.header.stamp.sec, h_msg.header.stamp.nanosec = stamp
            t_msg.header.stamp.sec, t_msg.header.stamp.nanosec = stamp
            h_msg.position = [0.03 * np.sin(w * tau + 0.4)]
            h_msg.velocity = [0.03 * w * np.cos(w * tau + 0.4)]
            t_msg.position = [0.1745 + 0.5236 * np.sin(w * tau + 0.4 + np.pi / 2)]
            t_msg.velocity = [0.5236 * w * np.cos(w * tau + 0.4 + np.pi / 2)]
            stamps.append(ns)
            frames.append((serialize_message(h_msg), serialize_message(t_msg)))
        pids = {'estimator': procs[0].pid, 'echo': procs[1].pid, 'driver': os.getpid()}
        cpu0 = {k: cpu_seconds(p) for k, p in pids.items()}
        rss0 = rss_mib(procs[0].pid)
        gc.collect()
        gc.freeze()     # the driver's own GC pauses would delay both paths (see --gc)
        if not args.gc:
            gc.disable()
        start = time.monotonic()
        for i in range(n):
            target = start + i * dt
            while True:
                now = time.monotonic()
                if now >= target:
                    break
                time.sleep(min(target - now, 0.0005))
            pub_h.publish(frames[i][0])
            pub_t.publish(frames[i][1])
            sent[stamps[i]] = time.monotonic()
        late = time.monotonic() - start - n * dt
        gc.enable()
        cpu = {k: (cpu_seconds(p) - cpu0[k]) / (n * dt) for k, p in pids.items()}
        rss1 = rss_mib(procs[0].pid)
        end = time.monotonic() + 10
        while time.monotonic() < end and (len(got_w) < n or len(got_e) < n):
            time.sleep(0.05)
    finally:
        for p in procs:
            p.send_signal(2)
        for p in procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
        pump.stop()
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        spin.join(10)
    lat_w = np.array([got_w[s] - t for s, t in sent.items() if s in got_w]) * 1e3
    lat_e = np.array([got_e[s] - t for s, t in sent.items() if s in got_e]) * 1e3
    print(f'{n} samples at {args.rate:g} Hz for {args.duration:g} s (driver lag at end '
          f'{late * 1e3:.1f} ms)')
    print(f'drops: estimator {n - len(lat_w)}, echo {n - len(lat_e)}')
    print('CPU while streaming (fraction of one core): ' + ', '.join(
        f'{k} {v:.2f}' for k, v in cpu.items()) + f'; load average {os.getloadavg()[0]:.2f}')
    print(f'estimator resident memory: {rss0:.1f} MiB at start, {rss1:.1f} MiB at end')
    print(f'machine timer jitter (1 ms sleeps, 5 s, nothing else of ours running): p50 '
          f'{np.percentile(jitter, 50):.3f} ms  p99 {np.percentile(jitter, 99):.3f} ms  '
          f'p99.9 {np.percentile(jitter, 99.9):.3f} ms  max {jitter.max():.3f} ms')
    if args.fifo:
        print(f"  the same at SCHED_FIFO {args.fifo}: "
              f"p50 {np.percentile(fifo_jitter, 50):.3f} ms  "
              f'p99 {np.percentile(fifo_jitter, 99):.3f} ms  '
              f'p99.9 {np.percentile(fifo_jitter, 99.9):.3f} ms  max {fifo_jitter.max():.3f} ms')
    if len(lat_w) and len(lat_e):
        ew, ee = percentiles(lat_w), percentiles(lat_e)
        print(f'echo floor   p50 {ee[0]:.3f} ms  p99 {ee[1]:.3f} ms  max {ee[2]:.3f} ms')
        print(f'estimator    p50 {ew[0]:.3f} ms  p99 {ew[1]:.3f} ms  max {ew[2]:.3f} ms')
        print(f'added        p50 {ew[0] - ee[0]:.3f} ms  p99 {ew[1] - ee[1]:.3f} ms '
              f'(target p99 <= 1 ms)')
        both = [s for s in sent if s in got_w and s in got_e]
        diff = np.array([got_w[s] - got_e[s] for s in both]) * 1e3
        print(f'per sample   estimator - echo: p50 {np.percentile(diff, 50):.3f} ms  '
              f'p99 {np.percentile(diff, 99):.3f} ms (common-mode driver delays cancel)')
        # are the slow samples the estimator's own stroke work (reversals of the plunge
        # velocity, where updates take effect and stroke means and diagnostics go out)?
        phase = (w * (np.array(both, dtype=np.int64) - t0_ns) * 1e-9 + 0.4) % np.pi
        near = np.abs(phase - np.pi / 2) < w * 0.02    # within 20 ms of a reversal
        slow = diff > 2.0
        if slow.any():
            print(f'estimator - echo > 2 ms: {int(slow.sum())} samples, '
                  f'{100 * near[slow].mean():.0f} % of them within 20 ms of a stroke end '
                  f'({100 * near.mean():.0f} % of all samples are)')
    # the update statuses only (the heartbeat repeats the current update's keys)
    statuses = [{kv.key: kv.value for kv in st.values} for m in list(diags) for st in m.status
                if st.name == 'estimator: update']
    times = [float(kv['processing_time_ms']) for kv in statuses
             if kv.get('kinematics_source') == 'identified']
    if times:
        print(f'stroke updates: {len(times)}, processing time p50 {np.median(times):.2f} ms, '
              f'max {max(times):.2f} ms; late (sample path waited) '
              f'{statuses[-1].get("late_updates", "?")}')
    return 0 if len(lat_w) == n and len(lat_e) == n else 1


if __name__ == '__main__':
    sys.exit(main())
