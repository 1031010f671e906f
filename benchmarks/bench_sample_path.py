#!/usr/bin/env python3
"""The estimator's own time per state message, in process (prints figures; asserts nothing).

What the node adds between taking a state message and handing the wrench to
DDS, without DDS or a second process: :class:`EstimatorCore` fed the 1 kHz
plunge and pitch samples of thesis case 1003's motion at the bundled bags'
scale (3.74 Hz), paced in real time, with the stroke updates in the same
spawned worker process the node uses (``update_worker = process``), and the
wire decode/encode of :mod:`npam_ros.io.cdr` around each call.  Reported:
p50 / p99 / p99.9 / max of the per-message time overall, and separately for
the messages that end a stroke (stroke mean, update hand-off and install),
plus the timer jitter of this process as the floor of the machine.

The latency benchmark (bench_estimator_latency.py) measures the same work
end to end through DDS beside an echo node, where the VM's own scheduling
pauses dominate the tail.  Usage::

    .venv/bin/python benchmarks/bench_sample_path.py [--duration 30] [--fifo 50] \
        [--model vortex] [--freq 30]
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import time

import numpy as np

from builtin_interfaces.msg import Time
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from npam_ros.estimator import EstimatorConfig, EstimatorCore, SampleForce
from npam_ros.ros.estimator import make_pool
from npam_ros.io import cdr as wire

FREQ, H0, THETA_M, THETA0, PHI, PSI = 3.74, 0.03, math.radians(10), math.radians(30), \
    math.radians(90), 0.4
K_1003 = 1.41
"""Reduced frequency of case 1003: ``--freq`` sets U∞ = 2π f c / k to keep it."""


def motion(i: int, dt: float, freq: float = FREQ):
    """Sample ``i`` of the motion: (stamp ns, h [m], ḣ [m/s], θ [rad], θ̇ [rad/s])."""
    w = 2.0 * math.pi * freq
    tau = i * dt
    return (1_700_000_000_000_000_000 + int(round(tau * 1e9)), H0 * math.sin(w * tau + PSI),
            w * H0 * math.cos(w * tau + PSI), THETA_M + THETA0 * math.sin(w * tau + PSI + PHI),
            w * THETA0 * math.cos(w * tau + PSI + PHI))


def stats(x_us: np.ndarray) -> str:
    """p50 / p99 / p99.9 / max in µs."""
    if not x_us.size:
        return 'none'
    return (f'p50 {np.percentile(x_us, 50):7.1f}  p99 {np.percentile(x_us, 99):7.1f}  '
            f'p99.9 {np.percentile(x_us, 99.9):8.1f}  max {x_us.max():8.1f} µs')


def main() -> int:
    """Feed the core in real time and time every message."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--duration', type=float, default=30.0, help='seconds of streaming')
    ap.add_argument('--rate', type=float, default=1000.0, help='state rate [Hz]')
    ap.add_argument('--fifo', type=int, default=0, metavar='PRIO',
                    help='run under SCHED_FIFO at this priority (the worker drops it)')
    ap.add_argument('--worker', default='process', choices=('process', 'thread', 'inline'))
    ap.add_argument('--model', default='npam', choices=('npam', 'extended', 'vortex'),
                    help='model (vortex: its default path, march)')
    ap.add_argument('--freq', type=float, default=FREQ,
                    help='flapping frequency [Hz] of case 1003 (U∞ follows, k = 1.41): 30 '
                         'at 1 kHz gives 33 samples a period, fewer than the marched steps')
    args = ap.parse_args()
    if args.fifo:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.fifo))
    pool = make_pool(args.worker)
    cfg = EstimatorConfig(model=args.model, nominal_frequency=args.freq,
                          u_inf=2.0 * math.pi * args.freq * EstimatorConfig().chord / K_1003)
    core = EstimatorCore(cfg, pool.submit) if pool else EstimatorCore(cfg)
    dt = 1.0 / args.rate
    n = int(args.duration * args.rate)
    # the messages as they come off the wire (serialised JointState)
    msgs = []
    for i in range(n):
        ns, h, hd, th, thd = motion(i, dt, args.freq)
        sec, nsec = divmod(ns, 1_000_000_000)
        head = Header(stamp=Time(sec=sec, nanosec=nsec))
        msgs.append(tuple(serialize_message(JointState(header=head, name=[name], position=[x],
                                                       velocity=[v]))
                          for name, x, v in (('plunge', h, hd), ('pitch', th, thd))))
    times, stroke_times, jitter = [], [], []
    strokes = core.strokes
    gc.collect()
    gc.freeze()
    start = time.monotonic() + 0.5
    for i, (bh, bt) in enumerate(msgs):
        due = start + i * dt
        while True:                       # pace in real time, as the sensors would
            now = time.monotonic()
            if now >= due:
                break
            time.sleep(min(due - now, 2e-4))
        jitter.append(now - due)
        for buf in (bh, bt):
            t0 = time.perf_counter()
            stamp, names, position, velocity = wire.parse_joint_state(buf)
            add = core.add_plunge if names[0] == 'plunge' else core.add_pitch
            for ev in add(stamp, position[0], velocity[0]):
                if isinstance(ev, SampleForce):   # the node encodes each wrench it publishes
                    wire.wrench_stamped(ev.stamp_ns, 'wing', ev.force)
            t1 = time.perf_counter()
            (stroke_times if core.strokes != strokes else times).append((t1 - t0) * 1e6)
            strokes = core.strokes
    if pool:
        pool.shutdown()
    all_t = np.array(times + stroke_times)
    print(f'{n} samples at {args.rate:g} Hz ({2 * n} messages), model {args.model}, wing at '
          f'{args.freq:g} Hz ({args.rate / args.freq:.0f} samples a period), update worker '
          f'{args.worker}, {"SCHED_FIFO " + str(args.fifo) if args.fifo else "SCHED_OTHER"}')
    if args.model == 'vortex':
        status = dict(core.active.status())
        print(f'marched steps {status.get("march_steps")}, CPU per step '
              f'{status.get("march_step_cpu_ms")} ms, real-time load '
              f'{status.get("march_real_time_load")}')
    print(f'every message      {stats(all_t)}')
    print(f'not a stroke end   {stats(np.array(times))}')
    print(f'stroke ends ({len(stroke_times):4d})  {stats(np.array(stroke_times))}')
    print(f'late updates (the sample path waited): {core.late_updates}')
    print(f'pacing jitter of this loop  {stats(np.array(jitter) * 1e6)}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
