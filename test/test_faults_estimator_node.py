"""The estimator process under a stalled, slow or killed worker, silence and signals.

Outside the node, over loopback DDS: the worker is stopped (SIGSTOP) or
killed (SIGKILL) as the OOM killer would, a heavy but valid parameter
change is made while samples stream, a stream never appears, the node is
killed or hung up.  Every state sample must still get its wrench, the
heartbeat must say what is wrong, and no worker may outlive the node.
"""

import os
import signal
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.qos import QoSProfile, ReliabilityPolicy
import pytest
from sensor_msgs.msg import JointState

from _estimator_support import diag_values, Driver, motion, start_estimator, stop, wait_until

pytestmark = pytest.mark.dds

DOMAIN = 93


def children(pid: int) -> list:
    """Process ids whose parent is ``pid`` (from /proc)."""
    out = []
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            try:
                with open(f'/proc/{entry}/stat') as f:
                    fields = f.read().rsplit(')', 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(entry))
    return out


def alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie does not count)."""
    try:
        with open(f'/proc/{pid}/stat') as f:
            return f.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except OSError:
        return False


def worker_of(proc) -> int:
    """The update worker process of the estimator ``proc`` (spawned by multiprocessing)."""
    assert wait_until(lambda: any('spawn_main' in open(f'/proc/{c}/cmdline').read()
                                  for c in children(proc.pid)), 30)
    return next(c for c in children(proc.pid)
                if 'spawn_main' in open(f'/proc/{c}/cmdline').read() and
                'resource_tracker' not in open(f'/proc/{c}/cmdline').read())


class Stream:
    """Publishes the thesis motion at 1 kHz into one estimator and collects its outputs."""

    def __init__(self, driver: Driver):
        """Publishers for the two state topics, collectors of wrench and diagnostics."""
        self.driver = driver
        self.plunge = driver.publisher(JointState, 'plunge_state', 5000)
        self.pitch = driver.publisher(JointState, 'pitch_state', 5000)
        self.wrenches = driver.collect(WrenchStamped, 'wrench', 100000)
        self.arrivals = []                        # monotonic receipt time of each wrench
        driver.node.create_subscription(
            WrenchStamped, 'wrench', lambda m: self.arrivals.append(time.monotonic()),
            QoSProfile(depth=100000, reliability=ReliabilityPolicy.RELIABLE))
        self.diags = driver.collect(DiagnosticArray, 'diagnostics', 10000)
        assert wait_until(lambda: self.plunge.get_subscription_count() >= 1
                          and self.pitch.get_subscription_count() >= 1, 30)
        assert wait_until(lambda: self.heartbeats(), 30)

    def play(self, indices, plunge: bool = True, pitch: bool = True,
             realtime: bool = True) -> None:
        """Publish samples ``indices`` (1 kHz stamps) of either stream, paced at real time."""
        t0 = time.monotonic()
        for n, i in enumerate(indices):
            ns, h, hd, th, thd = motion(i)
            stamp = divmod(ns, 1_000_000_000)
            for pub, name, pos, vel in ((self.plunge, 'plunge', h, hd),
                                        (self.pitch, 'pitch', th, thd)):
                if not (pitch if name == 'pitch' else plunge):
                    continue
                msg = JointState(name=[name], position=[pos], velocity=[vel])
                msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
                pub.publish(msg)
            if realtime and n % 20 == 19:
                ahead = t0 + (n + 1) * 1e-3 - time.monotonic()
                if ahead > 0:
                    time.sleep(ahead)

    def heartbeats(self) -> list:
        """Heartbeat statuses received so far."""
        with self.driver.lock:
            return [s for m in self.diags for s in m.status if s.name == 'estimator: heartbeat']

    def faults(self, key: str) -> list:
        """Fault statuses with ``key``."""
        with self.driver.lock:
            return [s for m in self.diags for s in m.status if s.name == 'estimator: fault'
                    and diag_values(s).get('key') == key]

    def updates(self) -> list:
        """Update statuses."""
        with self.driver.lock:
            return [s for m in self.diags for s in m.status if s.name == 'estimator: update']

    def wrench_count(self) -> int:
        """Wrenches received so far."""
        with self.driver.lock:
            return len(self.wrenches)


@pytest.fixture()
def node(tmp_path):
    """A fresh estimator (process worker) and a driver; yields (proc, stream)."""
    proc = start_estimator(DOMAIN, str(tmp_path / 'estimator.log'),
                           ['-p', 'qos_reliability:=reliable', '-p', 'qos_depth:=5000'])
    driver = Driver(DOMAIN, 'faults_node_driver')
    try:
        yield proc, Stream(driver)
    finally:
        driver.close()
        assert stop(proc) == 0, open(tmp_path / 'estimator.log').read()[-2000:]


def test_a_stopped_worker_never_silences_the_wrench(node):
    """SIGSTOP the worker for 3 s of streaming: every sample still gets its wrench, a
    fault names the late update, and updates resume once it runs again."""
    proc, s = node
    worker = worker_of(proc)
    s.play(range(0, 1000))
    assert wait_until(lambda: s.wrench_count() == 1000, 20)
    os.kill(worker, signal.SIGSTOP)
    try:
        s.play(range(1000, 4000))
        assert wait_until(lambda: s.wrench_count() == 4000, 20), s.wrench_count()
        assert wait_until(lambda: s.faults('update.late'), 10)
    finally:
        os.kill(worker, signal.SIGCONT)
    before = len(s.updates())
    s.play(range(4000, 5500))
    assert wait_until(lambda: s.wrench_count() == 5500, 20)
    assert wait_until(lambda: len(s.updates()) > before, 10)
    hb = diag_values(s.heartbeats()[-1])
    assert int(hb['late_updates']) >= 1 and int(hb['samples_without_wrench']) == 0


def test_a_heavy_parameter_change_keeps_every_wrench(node):
    """Explicit Cl ±100, Cd 0.01, max_iterations 10000, tolerance 1e-14 while streaming:
    the update computes off the sample path — wrenches keep coming (no pause of 0.5 s;
    the sample path was blocked for the whole computation) — and the change applies."""
    proc, s = node
    s.play(range(0, 600))
    first = len(s.arrivals)
    values = {'coefficient_source': 'explicit', 'cl_pos': 100.0, 'cl_neg': -100.0,
              'cd_pos': 0.01, 'cd_neg': 0.01, 'max_iterations': 10000, 'tolerance': 1e-14}
    params = []
    for name, value in values.items():
        v = ParameterValue()
        if isinstance(value, int):
            v.type, v.integer_value = ParameterType.PARAMETER_INTEGER, value
        elif isinstance(value, float):
            v.type, v.double_value = ParameterType.PARAMETER_DOUBLE, value
        else:
            v.type, v.string_value = ParameterType.PARAMETER_STRING, value
        params.append(ParameterMsg(name=name, value=v))
    client = s.driver.node.create_client(SetParametersAtomically,
                                         '/estimator/set_parameters_atomically')
    assert client.wait_for_service(10)
    fut = client.call_async(SetParametersAtomically.Request(parameters=params))
    s.play(range(600, 2600))
    assert wait_until(fut.done, 20) and fut.result().result.successful
    assert wait_until(lambda: s.wrench_count() == 2600, 30), s.wrench_count()
    assert wait_until(lambda: any(diag_values(u).get('coefficients') == 'explicit'
                                  for u in s.updates()), 30)
    times = s.arrivals[first:]
    assert max(b - a for a, b in zip(times, times[1:])) < 0.5


def test_a_killed_worker_is_replaced_and_said(node):
    """SIGKILL the worker (the OOM killer's way): a fault, the heartbeat says ERROR until a
    new worker runs, then identified updates resume; no wrench is lost meanwhile."""
    proc, s = node
    worker = worker_of(proc)
    s.play(range(0, 800))
    os.kill(worker, signal.SIGKILL)
    s.play(range(800, 2000))
    assert wait_until(lambda: s.faults('update.worker'), 20)
    assert wait_until(lambda: s.faults('update.worker.replaced'), 60)
    assert wait_until(lambda: worker_of(proc) != worker, 30)
    before = len(s.updates())
    s.play(range(2000, 3200))
    assert wait_until(lambda: s.wrench_count() == 3200, 20), s.wrench_count()
    assert wait_until(lambda: any(diag_values(u).get('kinematics_source') == 'identified'
                                  for u in s.updates()[before:]), 20)
    assert any(h.level == DiagnosticStatus.ERROR and 'update worker' in h.message
               for h in s.heartbeats())


def test_a_stream_that_never_appears_makes_the_heartbeat_unhealthy(node):
    """Pitch alone for 3 s on a fresh node: the heartbeat is ERROR — the plunge stream
    never received, state arriving without wrenches — and counts the samples."""
    proc, s = node
    n = len(s.heartbeats())
    s.play(range(0, 3000), plunge=False)
    assert wait_until(lambda: len(s.heartbeats()) >= n + 2, 10)
    last = s.heartbeats()[-1]
    assert last.level == DiagnosticStatus.ERROR, last.message
    assert 'plunge stream never received' in last.message
    assert 'state arrives but no wrench' in last.message
    values = diag_values(last)
    assert int(values['received_pitch']) >= 2900 and values['wrenches'] == '0'
    s.play(range(3000, 4000))                    # both streams: healthy again
    assert wait_until(lambda: s.heartbeats()[-1].level == DiagnosticStatus.OK, 10)


def test_no_worker_outlives_a_killed_node_and_sighup_is_a_clean_stop(tmp_path):
    """kill -9 of the node: its worker exits within 2 s; SIGHUP ends a node with rc 0."""
    proc = start_estimator(DOMAIN + 1, str(tmp_path / 'a.log'))
    worker = worker_of(proc)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert wait_until(lambda: not alive(worker), 5), 'worker outlived the node'
    proc = start_estimator(DOMAIN + 1, str(tmp_path / 'b.log'))
    worker = worker_of(proc)
    assert stop(proc, sig=signal.SIGHUP) == 0
    assert wait_until(lambda: not alive(worker), 5)
