#!/usr/bin/env python3
"""Estimator soak test: 1 kHz state streams for a long time (default 10 min).

Two processes on loopback DDS (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``):
the estimator (``python -m npam_ros.ros.estimator``, default configuration:
best-effort state subscriptions, update worker process) and this driver,
which publishes ``plunge_state`` and ``pitch_state`` paced at the rate, each
sample serialised as it is sent, and receives ``wrench`` on its own wait-set
thread.  The states are thesis case 1003's motion (3.74 Hz) by default; with
``--motion`` a maneuver's (:func:`continued_states`): the ramp of an OpenFOAM
maneuver reference's metadata (``--motion k-down`` names
``npam_ros/data/reference/maneuvers/k-down.csv``; a path names any force
history), flown forward and back again, phase-continuous, for the whole
duration.  ``--param NAME:=VALUE`` sets an estimator parameter (checked
before anything starts, as ``npam replay-test`` checks it), e.g.
``--param model:=vortex --param vortex_path:=march``; with ``--motion`` the
chord and U∞ of the states follow the configuration's scale (the default
harmonic states are the bundled bags': 0.03 m, 3.74 Hz).

Reported: samples sent, wrenches received, drops (sent − received, and the
estimator's own ``lost_*`` / ``unpaired`` counters), latency (pitch publish →
wrench receipt, driver monotonic clock) p50 / p99 / p99.9 / max overall and per
minute, resident memory of the estimator and its update worker at start
(after 10 s of streaming) and at the end, sampled every 10 s, and the number
of stroke updates (and how many the sample path had to wait for).  On a
shared machine the tails measure the competition for the cores.  Usage::

    .venv/bin/python benchmarks/bench_estimator_soak.py [--duration 600] [--rate 1000]
    .venv/bin/python benchmarks/bench_estimator_soak.py --motion k-down \
        --param model:=vortex --param vortex_path:=march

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


def _phase_end(ramp, holds: int) -> float:
    """First t̂ after ``t_b`` + ``holds`` end-setting periods where ψ is a whole 2π [c/U∞].

    After the change the phase is ``ψ(t̂) = ψ(t̂_b) + k_b (t̂ − t̂_b)`` (the ramp's
    eq. ψ = ∫ k dt̂), so the leg ends where the next one, starting at ψ = 0,
    continues h, ḣ, θ and θ̇.
    """
    psi_b = float(ramp.phase(np.array([ramp.t_b]))[0])
    whole = math.ceil(psi_b / (2.0 * math.pi) - 1e-9) + holds
    return ramp.t_b + (2.0 * math.pi * whole - psi_b) / ramp.end.k


def continued_states(motion, scale, rate: float, n: int):
    """``(h [m], ḣ [m/s], θ [rad], θ̇ [rad/s])`` of ``n`` samples at ``rate`` [Hz] from t = 0.

    A harmonic motion (``Kinematics``) is sampled as it is.  A ramp
    (``npam_ros.core.motion.Ramp``) is flown forward (start → end setting),
    held, then back (end → start, the same change reversed), held, and so on:
    each leg ends at a whole turn of the phase after as many periods at its
    end setting as the maneuver holds before its change (at least one), so
    the legs join with continuous position and rate.  SI from the
    nondimensional motion: ``h = c ĥ``, ``ḣ = U∞ dĥ/dt̂``, ``θ̇ = (U∞/c) dθ/dt̂``.
    """
    from npam_ros.core.motion import Ramp
    t_hat = np.arange(n) / rate / scale.time_unit
    legs = [(motion, 0.0)]
    if isinstance(motion, Ramp):
        holds = max(1, round(motion.t_a / motion.period))
        back_a = holds * 2.0 * math.pi / motion.end.k
        back = Ramp(motion.end, motion.start, back_a, back_a + motion.duration, motion.order,
                    motion.beta)
        forth_len, back_len = _phase_end(motion, holds), _phase_end(back, holds)
        local = np.mod(t_hat, forth_len + back_len)
        legs = [(motion, None), (back, forth_len)]
        which = local >= forth_len
    out = np.empty((4, n))
    for i, (leg, offset) in enumerate(legs):
        if len(legs) == 1:
            mask, t = slice(None), t_hat
        else:
            mask = which if i else ~which
            t = local[mask] - (offset or 0.0)
        out[:, mask] = (scale.chord * leg.plunge(t), scale.u_inf * leg.plunge_rate(t),
                        leg.pitch(t), leg.pitch_rate(t) / scale.time_unit)
    return out


def default_states(rate: float, n: int):
    """Case 1003's motion at 3.74 Hz (the soak's default), as :func:`continued_states` gives."""
    w = 2 * math.pi * 3.74
    tau = np.arange(n) / rate
    return np.array([0.03 * np.sin(w * tau + 0.4), 0.03 * w * np.cos(w * tau + 0.4),
                     0.1745 + 0.5236 * np.sin(w * tau + 0.4 + math.pi / 2),
                     0.5236 * w * np.cos(w * tau + 0.4 + math.pi / 2)])


def load_motion(name: str):
    """The motion of a maneuver reference (name in the shipped maneuvers, or a CSV path)."""
    from npam_ros.core.resources import REFERENCE_DIR
    from npam_ros.io.force_history import motion_from_metadata, read_force_history
    path = name if os.path.isfile(name) else str(REFERENCE_DIR / 'maneuvers' / f'{name}.csv')
    if not os.path.isfile(path):
        known = sorted(p.stem for p in (REFERENCE_DIR / 'maneuvers').glob('*.csv'))
        raise SystemExit(f'bench_estimator_soak: --motion = {name!r} is invalid: allowed one '
                         f'of {", ".join(known)} or a force-history CSV path')
    motion = motion_from_metadata(read_force_history(path).metadata, path)
    if motion is None:
        raise SystemExit(f'bench_estimator_soak: --motion = {name!r} is invalid: allowed a '
                         'reference whose metadata motion is a ramp or harmonic')
    return motion, path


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
    ap.add_argument('--param', action='append', default=[], metavar='NAME:=VALUE',
                    help='estimator parameter, e.g. --param model:=vortex')
    ap.add_argument('--motion', metavar='MANEUVER',
                    help='fly a maneuver forward and back (k-down, k-up, h0-down, ... or a '
                         'reference CSV) instead of case 1003\'s harmonic motion')
    args = ap.parse_args()
    os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(args.domain),
                      AMENT_PREFIX_PATH=os.path.join(REPO, '.venv'))
    from npam_ros.ros.pipeline import check_estimator_configuration, ros_env
    ros_args = list(args.estimator_arg) + [a for p in args.param for a in ('-p', p)]
    try:
        config = check_estimator_configuration(ros_args, ros_env(args.domain))
    except ValueError as exc:
        raise SystemExit(f'bench_estimator_soak: {exc}') from None
    n = int(args.duration * args.rate)
    if args.motion:
        motion, motion_path = load_motion(args.motion)
        states = continued_states(motion, config.scale, args.rate, n)
        motion_text = (f'maneuver {args.motion} ({os.path.relpath(motion_path, REPO)}) forward '
                       'and back')
    else:
        states = default_states(args.rate, n)
        motion_text = 'case 1003 harmonic, 3.74 Hz'
    h_all, hd_all, th_all, thd_all = (a.tolist() for a in states)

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
    if ros_args:
        cmd += ['--ros-args'] + ros_args
    log_path = os.path.join('/tmp', f'npam_soak_estimator_{os.getpid()}.log')
    log = open(log_path, 'w')
    est = subprocess.Popen(cmd, env=env, cwd=REPO, stdout=log, stderr=subprocess.STDOUT)

    ctx = Context()
    rclpy.init(args=sys.argv[:1], context=ctx, domain_id=args.domain)  # not NAME:=VALUE
    node = Node('soak_driver', context=ctx)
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
            h_msg.position, h_msg.velocity = [h_all[i]], [hd_all[i]]
            t_msg.position, t_msg.velocity = [th_all[i]], [thd_all[i]]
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
    print(f'motion: {motion_text}; estimator model {config.model}'
          + (f', vortex_path {config.vortex_path}' if config.model == 'vortex' else '')
          + (f', accelerations {config.accelerations}' if config.model != 'npam' else '')
          + (f'; parameters {" ".join(args.param)}' if args.param else ''))
    print(f'wrench received {received[0]}, drops {drops} ({100.0 * drops / n:.3f} %)')
    statuses = [{kv.key: kv.value for kv in st.values} for m in list(diags) for st in m.status
                if st.name == 'estimator: heartbeat']
    if statuses:
        hb = statuses[-1]
        print('estimator counters (last heartbeat): ' + ', '.join(
            f'{k} {hb.get(k)}' for k in ('paired', 'unpaired', 'rejected_stamps', 'lost_plunge',
                                         'lost_pitch', 'strokes', 'late_updates', 'faults')))
        march = {k: hb[k] for k in hb if k.startswith('march') or k == 'model_path'}
        if march:
            print('model path (last heartbeat): '
                  + ', '.join(f'{k} {v}' for k, v in march.items()))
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
    half = [m for t, m in rss if t >= streamed / 2.0]
    if half:
        print(f'resident memory over the second half: {half[0]:.1f} -> {last:.1f} MiB '
              f'({last - half[0]:+.1f} MiB)')
    print(f'estimator log: {log_path}')
    return 0 if drops == 0 and last - first < args.max_growth else 1


if __name__ == '__main__':
    sys.exit(main())
