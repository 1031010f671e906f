"""Helpers of the estimator's process tests: start a node, drive it over loopback DDS."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import threading
import time
from typing import Callable, Dict, List, Optional

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
import yaml

from _process_support import REPO, ros_env, start, worker_domain  # noqa: F401 (re-exported)

CONFIG = os.path.join(REPO, 'config', 'estimator.yaml')
PERIOD_NS = 1_000_000  # 1 kHz
T0_NS = 1_765_000_000_000_000_000


def start_process(cmd: List[str], domain: int, log_path: str) -> subprocess.Popen:
    """Start ``cmd`` with its output in ``log_path``."""
    return start(cmd, domain, log_path)


def start_estimator(domain: int, log_path: str, extra: Optional[List[str]] = None,
                    exe: Optional[List[str]] = None) -> subprocess.Popen:
    """Start the estimator with ``--ros-args --params-file config/estimator.yaml``."""
    exe = exe or [sys.executable, '-m', 'npam_ros.ros.estimator']
    return start_process(exe + ['--ros-args', '--params-file', CONFIG] + (extra or []),
                         domain, log_path)


def stop(proc: subprocess.Popen, timeout: float = 10.0, sig: int = signal.SIGINT) -> int:
    """Send ``sig``, then wait; the return code (kills only if it does not exit)."""
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            return proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            return -9
    return proc.returncode


def config_params() -> dict:
    """The ``ros__parameters`` of ``config/estimator.yaml``."""
    with open(CONFIG) as f:
        return yaml.safe_load(f)['/**']['ros__parameters']


def motion(i: int, freq=3.74, h0=0.03, theta_m=math.radians(10), theta0=math.radians(30),
           phi=math.radians(90), psi=0.4):
    """Sample ``i`` (1 kHz) of the thesis motion: (stamp_ns, h, ḣ, θ, θ̇)."""
    w = 2 * math.pi * freq
    tau = i * 1e-3
    return (T0_NS + i * PERIOD_NS, h0 * math.sin(w * tau + psi),
            w * h0 * math.cos(w * tau + psi), theta_m + theta0 * math.sin(w * tau + psi + phi),
            w * theta0 * math.cos(w * tau + psi + phi))


class Driver:
    """A test-side node in its own context, spun in a thread (joined on close)."""

    def __init__(self, domain: int, name: str = 'test_driver'):
        """Create the context, the node and the spinning thread."""
        self.context = Context()
        rclpy.init(context=self.context, domain_id=worker_domain(domain))
        self.node = Node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.lock = threading.Lock()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        try:
            self.executor.spin()
        except Exception:  # noqa: B902 - shutdown races end the spin
            pass

    def collect(self, msg_type, topic: str, depth: int = 10000, reliable: bool = True) -> list:
        """Subscribe and return the (growing) list of received messages."""
        out = []
        qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE if reliable
                         else ReliabilityPolicy.BEST_EFFORT)

        def cb(msg):
            with self.lock:
                out.append(msg)
        self.node.create_subscription(msg_type, topic, cb, qos)
        return out

    def publisher(self, msg_type, topic: str, depth: int = 1000):
        """A reliable publisher (matches both best-effort and reliable subscriptions)."""
        return self.node.create_publisher(msg_type, topic, QoSProfile(depth=depth))

    def call(self, srv_type, name: str, request, timeout: float = 10.0):
        """Call a service synchronously from the test thread."""
        client = self.node.create_client(srv_type, name)
        assert client.wait_for_service(timeout), f'service {name} not available'
        fut = client.call_async(request)
        end = time.monotonic() + timeout
        while not fut.done() and time.monotonic() < end:
            time.sleep(0.01)
        assert fut.done(), f'service {name} did not answer'
        return fut.result()

    def close(self):
        """Shut the context down and join the spin thread."""
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self._thread.join(10)


def wait_until(cond: Callable[[], bool], timeout: float, step: float = 0.02) -> bool:
    """Poll ``cond`` until true or ``timeout`` seconds pass."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(step)
    return cond()


def diag_values(status) -> Dict[str, str]:
    """A DiagnosticStatus's key/value pairs as a dict."""
    return {kv.key: kv.value for kv in status.values}
