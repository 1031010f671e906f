#!/usr/bin/env python3
"""Recorder throughput in msg/s: the MCAP writer alone, and the recorder node through DDS.

1. **Writer alone**: :class:`npam_ros.io.bag.BagWriter` writing pre-serialised
   ``sensor_msgs/JointState`` (76 B CDR) for each chunk compression.
2. **Through DDS, take + write**: a recorder node in this process; a
   publisher process fills its reader queue (batches of 4000, acknowledged),
   then the node's take-and-write loop (:meth:`Recorder.drain`) is timed.
   This is the recorder's own cost per message, without the DDS transport.
3. **Through DDS, streaming**: the real recorder process and a publisher of
   raw JointState bytes in another (loopback, reliable), both pinned to one
   CPU (or a core each with ``--pub-cpu``), as fast as possible and paced,
   first with Fast DDS defaults, then with the high-rate profile of
   :mod:`npam_ros.ros.dds_profile` in both processes (the recorder installs it
   for itself; publishers need it too — ``npam fastdds-profile``).
   Reported: the end-to-end rate (messages recorded over the span of their
   log times), the drops (published − recorded) and the recorder process's
   CPU time per message (take + write + the DDS receive threads), whose
   inverse is the rate it sustains with a core of its own.
4. **Crash loss** (``--crash``): the recorder process (``flush_period`` 1 s)
   records a paced publisher (the high-rate profile) and is killed with
   SIGKILL at a random phase of its flush cycle; ``npam bag recover`` then
   makes the bag readable and the messages lost are counted: published
   before the kill minus recovered (whatever was in flight counts as lost),
   also as seconds of data at that rate, and the age of the newest
   recovered message at the kill.
5. **fsync cost** (``--fsync``): :meth:`BagWriter.checkpoint` (finish the
   chunk, write it, refresh ``metadata.yaml``) timed on this disk for each
   ``fsync`` policy, after 1 s worth of messages at 2 000 and 20 000 msg/s.

Usage::

    .venv/bin/python benchmarks/bench_recorder.py [--count 200000] [--cpu N]
    .venv/bin/python benchmarks/bench_recorder.py --cpu 1 --pub-cpu 0 --rates 0 50000
    .venv/bin/python benchmarks/bench_recorder.py --sustain 300 --rates 10000   # load run
    .venv/bin/python benchmarks/bench_recorder.py --soak        # highest lossless rate, 5 min
    .venv/bin/python benchmarks/bench_recorder.py --crash [--crash-rates 100 2000 20000]
    .venv/bin/python benchmarks/bench_recorder.py --fsync

Uses ROS_DOMAIN_ID 27 (or the one set) and loopback discovery only.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from typing import Optional

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                  AMENT_PREFIX_PATH=str(REPO / '.venv'), PYTHONUNBUFFERED='1')
os.environ.setdefault('ROS_DOMAIN_ID', '27')

PUBLISHER = r'''
import sys, time
import rclpy
from rclpy.duration import Duration
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
count, rate, topic, batch = int(sys.argv[1]), float(sys.argv[2]), sys.argv[3], int(sys.argv[4])
rclpy.init()
node = rclpy.create_node('bench_publisher')
pub = node.create_publisher(JointState, topic, QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=min(count, 5000),
    reliability=ReliabilityPolicy.RELIABLE))
while pub.get_subscription_count() < 1:
    time.sleep(0.01)
time.sleep(0.5)
data = serialize_message(JointState(name=['plunge'], position=[0.01], velocity=[0.7]))
print('start', flush=True)
if batch:
    # Batches on request: publish, wait until the reader acknowledged them, report.
    for _ in range(count // batch):
        sys.stdin.readline()
        for i in range(batch):
            pub.publish(data)
        pub.wait_for_all_acked(Duration(seconds=30))
        print('acked', flush=True)
else:
    t0 = time.perf_counter()
    period = 1.0 / rate if rate > 0 else 0.0
    for i in range(count):
        pub.publish(data)
        if period:
            delay = t0 + (i + 1) * period - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
    dt = time.perf_counter() - t0
    pub.wait_for_all_acked(Duration(seconds=30))
    print(f'published {count} in {dt:.3f} s', flush=True)
node.destroy_node()
rclpy.try_shutdown()
'''


CRASH_PUBLISHER = r'''
import signal, struct, sys, time
import rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
rate, topic, out = float(sys.argv[1]), sys.argv[2], sys.argv[3]
rclpy.init()
node = rclpy.create_node('bench_crash_publisher')
pub = node.create_publisher(JointState, topic, QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=5000, reliability=ReliabilityPolicy.RELIABLE))
while pub.get_subscription_count() < 1:
    time.sleep(0.01)
time.sleep(0.5)
template = JointState(name=['plunge'], position=[0.01], velocity=[0.7])
template.header.stamp.sec = 0x7A7A7A7A
data = bytearray(serialize_message(template))
offset = data.index(bytes.fromhex('7a7a7a7a'))
stop = []
signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
times = []
print('start', flush=True)
t0 = time.perf_counter()
i = 0
while not stop:
    struct.pack_into('<I', data, offset, i)     # header.stamp.sec = index
    times.append(time.time())
    pub.publish(bytes(data))
    i += 1
    delay = t0 + i / rate - time.perf_counter()
    if delay > 0.001 or (delay > 0 and rate < 5000):
        time.sleep(delay)
with open(out, 'w') as f:
    f.write('\n'.join(f'{t:.6f}' for t in times))
print(f'published {i}', flush=True)
node.destroy_node()
rclpy.try_shutdown()
'''


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of process ``pid``."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def bench_writer(count: int, tmp: Path) -> None:
    """Print BagWriter msg/s for each compression."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from npam_ros.io.bag import BagWriter
    data = serialize_message(JointState(name=['plunge'], position=[0.01], velocity=[0.7]))
    for compression in ('zstd', 'lz4', 'none'):
        path = tmp / f'writer_{compression}'
        t0 = time.perf_counter()
        with BagWriter(path, compression=compression) as bag:
            bag.add_topic('/bench_state', 'sensor_msgs/msg/JointState')
            write = bag.write
            for i in range(count):
                write('/bench_state', data, 1_000_000_000 + i * 1000)
        dt = time.perf_counter() - t0
        size = sum(f.stat().st_size for f in path.glob('*.mcap'))
        print(f'writer alone  {compression:>4}: {count / dt:9.0f} msg/s '
              f'({count} msgs in {dt:.2f} s, {size / 1e6:.1f} MB file)')


def bench_dds(count: int, rate: float, cpu: int, tmp: Path,
              pub_cpu: Optional[int] = None, profile: bool = True) -> dict:
    """Recorder node ← publisher over loopback DDS, pinned to ``cpu`` (and ``pub_cpu``).

    ``profile``: both processes use npam_ros.ros.dds_profile's high-rate Fast DDS
    profile (what ``npam fastdds-profile`` writes for your publishers);
    otherwise Fast DDS defaults for both (the recorder's own is disabled).
    """
    from npam_ros.ros import dds_profile
    from npam_ros.io.bag import BagReader
    bag = tmp / f'dds_{int(rate)}'
    log = tmp / f'recorder_{int(rate)}.log'
    env = dict(os.environ)
    if profile:
        xml = tmp / 'fastdds_high_rate.xml'
        xml.write_text(dds_profile.profile_xml(dds_profile.localhost_only(env)))
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(xml)
    else:
        env['NPAM_FASTDDS_PROFILE'] = '0'

    def pin():
        os.sched_setaffinity(0, {cpu})

    with open(log, 'w') as out:
        rec = subprocess.Popen(
            [sys.executable, '-m', 'npam_ros.ros.recorder', '--ros-args',
             '-p', 'topics:=[bench_state]', '-p', f'output:={bag}',
             '-p', f'qos_depth:={min(count + 1000, 1000000)}', '-p', 'discovery_period:=0.1'],
            cwd=REPO, stdout=out, stderr=subprocess.STDOUT, preexec_fn=pin, env=env)
    pub = subprocess.Popen([sys.executable, '-c', PUBLISHER, str(count), str(rate), 'bench_state',
                            '0'],
                           cwd=REPO, stdout=subprocess.PIPE, text=True, env=env,
                           preexec_fn=pin if pub_cpu is None else
                           (lambda: os.sched_setaffinity(0, {pub_cpu})))
    try:
        assert pub.stdout.readline().strip() == 'start'
        cpu0 = cpu_seconds(rec.pid)
        line = pub.stdout.readline().strip()
        pub.wait(120)
        time.sleep(0.5)
        cpu1 = cpu_seconds(rec.pid)
        rec.send_signal(signal.SIGINT)
        rec.wait(120)
    finally:
        for p in (pub, rec):
            if p.poll() is None:
                p.kill()
                p.wait()
    text = log.read_text()
    m = re.search(r'received (\d+) messages, written (\d+)', text)
    if not m:
        print(text)
        raise SystemExit('recorder did not report its counts')
    received, written = map(int, m.groups())
    times = [t for _, _, t, _ in BagReader(bag).messages(decode=False)]
    from rosbags.highlevel import AnyReader
    with AnyReader([bag]) as any_reader:
        n_rosbags = sum(1 for _ in any_reader.messages())
    span = (times[-1] - times[0]) * 1e-9
    per_msg = (cpu1 - cpu0) / max(received, 1)
    label = 'as fast as possible' if rate <= 0 else f'paced at {rate:.0f} msg/s'
    label += ', high-rate profile' if profile else ', Fast DDS defaults'
    print(f'through DDS, {label}: {received / span:9.0f} msg/s recorded end to end '
          f'({received} of {count} received, {written} written, {count - received} dropped; '
          f'publisher: {line})')
    print(f'  recorder CPU {per_msg * 1e6:.1f} us/msg -> {1.0 / per_msg:.0f} msg/s on a '
          f'core of its own (' + ('publisher and recorder shared CPU '
                                  f'{cpu}' if pub_cpu is None else f'recorder on CPU {cpu}, '
                                  f'publisher on CPU {pub_cpu}') + '); bag valid: '
          f'{len(times)} messages read back, {n_rosbags} by rosbags')
    shutil.rmtree(bag, ignore_errors=True)
    return {'count': count, 'received': received, 'written': written, 'read': len(times),
            'rosbags': n_rosbags, 'rate': received / span if span > 0 else 0.0}


def soak(seconds: float, rates, cpu: int, tmp: Path, probe: float = 10.0) -> int:
    """The highest of ``rates`` that loses nothing, held for ``seconds``.

    Each rate, highest first, is probed for ``probe`` s and, if nothing is
    lost, held for ``seconds``; a soak that loses messages steps down to the
    next rate.  Every message must be received, written and read back (by
    BagReader and rosbags): exit status 0 for the first rate that passes,
    1 if none does.
    """
    def complete(r: dict) -> bool:
        return r['count'] == r['received'] == r['written'] == r['read'] == r['rosbags']
    for rate in sorted(rates, reverse=True):
        print(f'probe {rate:.0f} msg/s for {probe:g} s', flush=True)
        if not complete(bench_dds(int(rate * probe), rate, cpu, tmp)):
            continue
        print(f'soak at {rate:.0f} msg/s for {seconds:g} s', flush=True)
        r = bench_dds(int(rate * seconds), rate, cpu, tmp)
        ok = complete(r)
        print(f'soak {"PASS" if ok else "FAIL"}: {r["count"]} published, {r["received"]} '
              f'received, {r["written"]} written, {r["read"]} read back ({r["rosbags"]} by '
              f'rosbags) at {r["rate"]:.0f} msg/s for {seconds:g} s', flush=True)
        if ok:
            return 0
    print('no rate sustained without loss')
    return 1


def bench_drain(count: int, cpu: int, tmp: Path) -> None:
    """The recorder's take-and-write loop alone, on messages already delivered by DDS.

    A publisher process sends ``count`` messages into the (deep, reliable)
    reader queue of a recorder node in this process while it is not taking;
    once all are acknowledged, the node's :meth:`Recorder.drain` is timed.
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from npam_ros.ros.recorder import Recorder
    bag = tmp / 'drain'
    rclpy.init(args=['bench', '--ros-args', '-p', 'topics:=[bench_burst]', '-p',
                     f'output:={bag}', '-p', f'qos_depth:={count + 1000}',
                     '-p', 'discovery_period:=0.05'],
               signal_handler_options=SignalHandlerOptions.NO)
    node = Recorder()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    batch = 4000  # Fast DDS keeps at most 5000 samples per reader queue
    pub = subprocess.Popen([sys.executable, '-c', PUBLISHER, str(count), '0', 'bench_burst',
                            str(batch)], cwd=REPO, stdin=subprocess.PIPE,
                           stdout=subprocess.PIPE, text=True,
                           preexec_fn=lambda: os.sched_setaffinity(0, {cpu}))
    wall = cpu_time = 0.0
    try:
        deadline = time.monotonic() + 30
        while not node._subs and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert pub.stdout.readline().strip() == 'start'
        for k in range(count // batch):
            pub.stdin.write('go\n')
            pub.stdin.flush()
            assert pub.stdout.readline().strip() == 'acked'  # all in the reader queue now
            cpu0, t0 = time.process_time(), time.perf_counter()
            target = (k + 1) * batch
            while node.received < target and time.perf_counter() - t0 < 30:
                if not node.drain(limit=10**9):
                    time.sleep(0.0005)
            wall += time.perf_counter() - t0
            cpu_time += time.process_time() - cpu0
        t1 = time.perf_counter()
        ok = node.finish()
        t2 = time.perf_counter()
        pub.wait(30)
    finally:
        if pub.poll() is None:
            pub.kill()
            pub.wait()
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()
    print(f'through DDS, recorder take+write loop: {node.received / wall:9.0f} msg/s '
          f'({node.received} of {count} taken in {wall:.2f} s wall, {cpu_time:.2f} s CPU, '
          f'in batches of {batch} already delivered; bag closed in {t2 - t1:.2f} s, '
          f'complete: {ok})')


def crash_run(rate: float, cpu: int, tmp: Path, flush_period: float = 1.0,
              pub_cpu: Optional[int] = None, fsync: str = 'close') -> dict:
    """Record ``rate`` msg/s, SIGKILL the recorder, recover the bag; count what was lost."""
    from npam_ros.io.bag import BagReader, recover_bag
    from npam_ros.io.cdr import parse_joint_state
    from npam_ros.ros import dds_profile
    bag = tmp / f'crash_{int(rate)}'
    shutil.rmtree(bag, ignore_errors=True)
    times_file = tmp / f'crash_{int(rate)}.times'
    env = dict(os.environ)
    xml = tmp / 'fastdds_high_rate.xml'
    xml.write_text(dds_profile.profile_xml(dds_profile.localhost_only(env)))
    env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(xml)
    log = tmp / f'crash_{int(rate)}.log'
    with open(log, 'w') as out:
        rec = subprocess.Popen(
            [sys.executable, '-m', 'npam_ros.ros.recorder', '--ros-args',
             '-p', 'topics:=[bench_state]', '-p', f'output:={bag}', '-p', 'qos_depth:=5000',
             '-p', 'discovery_period:=0.1', '-p', f'flush_period:={flush_period}',
             '-p', f'fsync:={fsync}', '--log-level', 'npam_recorder:=debug'],
            cwd=REPO, stdout=out, stderr=subprocess.STDOUT, env=env,
            preexec_fn=lambda: os.sched_setaffinity(0, {cpu}))
    pub = subprocess.Popen([sys.executable, '-c', CRASH_PUBLISHER, str(rate), 'bench_state',
                            str(times_file)], cwd=REPO, stdout=subprocess.PIPE, text=True,
                           env=env, preexec_fn=lambda: os.sched_setaffinity(
                               0, {cpu if pub_cpu is None else pub_cpu}))
    try:
        assert pub.stdout.readline().strip() == 'start'
        time.sleep(3.0 + random.uniform(0.0, flush_period))   # a random phase of the flushes
        t_kill = time.time()
        rec.kill()
        rec.wait(30)
        pub.send_signal(signal.SIGTERM)
        published = pub.stdout.readline().strip()
        pub.wait(60)
    finally:
        for p in (pub, rec):
            if p.poll() is None:
                p.kill()
                p.wait()
    times = [float(t) for t in times_file.read_text().split()]
    before = sum(1 for t in times if t < t_kill)
    recovery = recover_bag(bag)
    recovered = list(BagReader(bag).messages(decode=False))
    indexes = [parse_joint_state(m.msg)[0] // 10**9 for m in recovered]
    prefix = indexes == list(range(len(indexes)))
    lost = before - len(indexes)
    # publish side: how old the newest recovered message was; recorder side: how long before
    # the kill the recorder received it (its log time), i.e. what sat unflushed in its memory
    age = t_kill - times[indexes[-1]] if indexes else float('nan')
    window = t_kill - recovered[-1].log_time_ns * 1e-9 if recovered else float('nan')
    flushes = [float(m.group(1)) for m in re.finditer(
        r'\[DEBUG\] \[(\d+\.\d+)\] \[npam_recorder\]: flushed: (\d+) messages received',
        log.read_text()) if float(m.group(1)) < t_kill]
    since_flush = t_kill - flushes[-1] if flushes else float('nan')
    gaps = [b - a for a, b in zip(flushes, flushes[1:])]
    actual = before / (t_kill - times[0]) if before else 0.0
    print(f'SIGKILL at {rate:6.0f} msg/s (flush_period {flush_period:g} s, fsync {fsync}; '
          f'published at {actual:.0f} msg/s): {before} published before the kill, '
          f'{len(indexes)} recovered '
          f'({"0.." + str(len(indexes) - 1) + " in order" if prefix else "NOT a prefix"}), '
          f'lost {lost}; newest recovered message published {age:.3f} s and received '
          f'{window:.3f} s before the kill, the last flush {since_flush:.3f} s before it '
          f'(flushes {min(gaps, default=0):.3f}-{max(gaps, default=0):.3f} s apart); recover: '
          + ', '.join(f'{f.path.name} {f.state}' for f in recovery.files)
          + f' ({published})', flush=True)
    return {'rate': rate, 'lost': lost, 'age': age, 'window': window, 'prefix': prefix,
            'since_flush': since_flush}


def bench_crash(rates, runs: int, cpu: int, tmp: Path, pub_cpu: Optional[int] = None,
                fsync: str = 'close') -> None:
    """``runs`` SIGKILLs at each rate; the worst loss per rate."""
    for rate in rates:
        results = [crash_run(rate, cpu, tmp, pub_cpu=pub_cpu, fsync=fsync)
                   for _ in range(runs)]
        worst = max(results, key=lambda r: r['age'])
        print(f'  worst of {runs} at {rate:.0f} msg/s: lost {worst["lost"]} messages, the last '
              f'{worst["age"]:.3f} s of data (received in the last {worst["window"]:.3f} s; '
              'target: at most flush_period = 1 s); longest time from the last flush to the '
              f'kill: {max(r["since_flush"] for r in results):.3f} s', flush=True)


def bench_fsync(tmp: Path, repeats: int = 20) -> None:
    """Time :meth:`BagWriter.checkpoint` per fsync policy after 1 s of messages."""
    import statistics
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from npam_ros.io.bag import BagWriter
    data = serialize_message(JointState(name=['plunge'], position=[0.01], velocity=[0.7]))
    print(f'checkpoint cost on {tmp} (one file system for the bag and metadata.yaml):')
    for per_second in (2000, 20000):
        for policy in ('never', 'close', 'flush'):
            path = tmp / f'fsync_{policy}_{per_second}'
            shutil.rmtree(path, ignore_errors=True)
            costs = []
            t = 1_000_000_000
            with BagWriter(path, fsync=policy) as bag:
                bag.add_topic('/bench_state', 'sensor_msgs/msg/JointState')
                for _ in range(repeats):
                    for _ in range(per_second):
                        bag.write('/bench_state', data, t)
                        t += 1_000_000_000 // per_second
                    t0 = time.perf_counter()
                    assert bag.checkpoint()
                    costs.append(time.perf_counter() - t0)
            costs.sort()
            print(f'  {per_second:5d} msg/s, fsync {policy:>5}: checkpoint median '
                  f'{statistics.median(costs) * 1e3:7.2f} ms, max {costs[-1] * 1e3:7.2f} ms '
                  f'({repeats} checkpoints of {per_second} messages each)', flush=True)
            shutil.rmtree(path, ignore_errors=True)


def main() -> int:
    """Run both benchmarks and print the results."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--count', type=int, default=200000)
    parser.add_argument('--dds-count', type=int, default=48000)
    parser.add_argument('--rates', type=float, nargs='+', default=[0.0, 10000.0, 20000.0],
                        help='publisher rates for the DDS runs (0: as fast as possible)')
    parser.add_argument('--cpu', type=int, default=sorted(os.sched_getaffinity(0))[-1])
    parser.add_argument('--pub-cpu', type=int, default=None,
                        help='pin the publisher to this CPU instead (a core each)')
    parser.add_argument('--sustain', type=float, default=0.0, metavar='SECONDS',
                        help='load run only: record each paced rate for this long (e.g. 300) '
                        'and check every message is in a valid bag')
    parser.add_argument('--soak', type=float, nargs='?', const=300.0, default=0.0,
                        metavar='SECONDS', help='soak: the highest of --rates (default 20000 '
                        '15000 10000 5000) that loses nothing in a 10 s probe and then for '
                        'SECONDS (default 300), every message checked in a valid bag')
    parser.add_argument('--crash', action='store_true', help='messages lost when the recorder '
                        'is killed with SIGKILL, at each of --crash-rates')
    parser.add_argument('--crash-rates', type=float, nargs='+', default=[100.0, 2000.0, 20000.0])
    parser.add_argument('--crash-runs', type=int, default=3, help='SIGKILLs per rate')
    parser.add_argument('--crash-fsync', default='close', choices=('never', 'close', 'flush'),
                        help="the recorder's fsync policy in the --crash runs")
    parser.add_argument('--fsync', action='store_true', help='cost of each fsync policy at a '
                        'checkpoint (flush)')
    opts = parser.parse_args()
    os.sched_setaffinity(0, {opts.cpu})
    tmp = Path(tempfile.mkdtemp(prefix='npam_bench_recorder_'))
    try:
        if opts.crash:
            bench_crash(opts.crash_rates, opts.crash_runs, opts.cpu, tmp, opts.pub_cpu,
                        opts.crash_fsync)
            return 0
        if opts.fsync:
            bench_fsync(tmp)
            return 0
        if opts.soak > 0:
            rates = [r for r in opts.rates if r > 0]
            if rates == [10000.0, 20000.0]:  # the default list: probe a finer ladder
                rates = [20000.0, 15000.0, 10000.0, 5000.0]
            return soak(opts.soak, rates, opts.cpu, tmp)
        if opts.sustain > 0:
            for rate in (r for r in opts.rates if r > 0):
                bench_dds(int(rate * opts.sustain), rate, opts.cpu, tmp, opts.pub_cpu)
            return 0
        bench_writer(opts.count, tmp)
        bench_drain(opts.dds_count, opts.cpu, tmp)
        for profile in (False, True):
            for rate in opts.rates:
                bench_dds(opts.dds_count, rate, opts.cpu, tmp, opts.pub_cpu, profile)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
