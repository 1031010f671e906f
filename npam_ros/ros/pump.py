"""Every use of rclpy's private API, in one guarded module.

rclpy's executor rebuilds its wait set on every wake, which costs more than
the estimator spends on a sample and more than the recorder spends on a
message.  The hot paths therefore wait on a wait set of their own and take
messages straight from the subscription handles — both private rclpy API
(``rclpy.impl.implementation_singleton.rclpy_implementation.WaitSet``,
``Subscription.handle.take_message``), as is the node's parameter-override
table the estimator reads to name a rejected start-up value
(``Node._parameter_overrides``).  Nothing else in the package touches them,
and :func:`check_private_api` (run by the test suite) says at once which of
them a ROS upgrade removed.
"""

from __future__ import annotations

from contextlib import ExitStack
from functools import partial
import threading
from typing import Any, Callable, Dict, List, Optional, Sequence

from rclpy.callback_groups import CallbackGroup
from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node

DRAIN_BUDGET = 2000
"""Most state messages handled per wake of :class:`SubscriptionPump`."""


def check_private_api(node: Optional[Node] = None) -> List[str]:
    """The private rclpy names this module uses that are missing (empty: all present).

    With ``node``, its subscriptions' handles and its parameter-override table
    are checked too.
    """
    missing = [f'rclpy_implementation.{n}' for n in ('WaitSet',) if not hasattr(_rclpy, n)]
    ws = getattr(_rclpy, 'WaitSet', None)
    for name in ('clear_entities', 'add_subscription', 'add_guard_condition', 'wait',
                 'get_ready_entities'):
        if ws is not None and not hasattr(ws, name):
            missing.append(f'WaitSet.{name}')
    if node is not None:
        if not isinstance(getattr(node, '_parameter_overrides', None), dict):
            missing.append('Node._parameter_overrides')
        for sub in node.subscriptions:
            if not hasattr(getattr(sub, 'handle', None), 'take_message'):
                missing.append('Subscription.handle.take_message')
                break
    return missing


def parameter_override(node: Node, name: str) -> Any:
    """The value given for parameter ``name`` at start-up (``-p``, params file), or ``None``."""
    given = node._parameter_overrides.get(name)
    return given.value if given is not None else None


def parameter_overrides(node: Node) -> Dict[str, Any]:
    """Every start-up value given to ``node`` (``-p``, params file), by parameter name.

    The values are as ROS parsed them (YAML rules: ``1`` is an integer,
    ``1.0`` a float), whether or not the node declares the parameter.
    """
    return {name: p.value for name, p in node._parameter_overrides.items()}


class SubscriptionWaitSet:
    """One reusable wait set over subscriptions and, optionally, one guard condition."""

    def __init__(self, subscriptions: Sequence[Any], context,
                 guard: Optional[GuardCondition] = None):
        """Wait on ``subscriptions`` of ``context`` (and ``guard``, e.g. a stop trigger)."""
        self._subs = list(subscriptions)
        self._ctx = context
        self._guard = guard
        self._ws = _rclpy.WaitSet(len(self._subs), 1 if guard is not None else 0, 0, 0, 0, 0,
                                  context.handle)

    def wait(self, timeout_ns: int) -> bool:
        """Block until a subscription has data, the guard triggers or ``timeout_ns`` passes.

        True when a subscription is ready.
        """
        ws = self._ws
        with ExitStack() as stack:
            stack.enter_context(self._ctx.handle)
            for sub in self._subs:
                stack.enter_context(sub.handle)
            if self._guard is not None:
                stack.enter_context(self._guard.handle)
            ws.clear_entities()
            for sub in self._subs:
                ws.add_subscription(sub.handle)
            if self._guard is not None:
                ws.add_guard_condition(self._guard.handle)
            ws.wait(int(timeout_ns))
            return bool(ws.get_ready_entities('subscription'))


def take_once(sub) -> Optional[tuple]:
    """One message of ``sub`` (serialised if it was created with ``raw=True``), or ``None``.

    Returns ``(message, info)`` as rclpy's ``take_message`` does.
    """
    with sub.handle:
        return sub.handle.take_message(sub.msg_type, sub.raw)


class RawTaker:
    """``with RawTaker(sub) as take:`` — ``take()`` returns ``(bytes, info)`` or ``None``."""

    def __init__(self, sub):
        """Take from subscription ``sub`` (serialised messages)."""
        self._sub = sub

    def __enter__(self) -> Callable[[], Optional[tuple]]:
        """Hold the handle; the taking function."""
        handle = self._sub.handle
        handle.__enter__()
        self._handle = handle
        return partial(handle.take_message, self._sub.msg_type, True)

    def __exit__(self, *exc) -> None:
        """Release the handle."""
        self._handle.__exit__(*exc)


class StateCallbackGroup(CallbackGroup):
    """A callback group no executor runs: its entities are served by the state thread."""

    def can_execute(self, entity) -> bool:
        """Never: the executor leaves these subscriptions out of its wait set."""
        return False

    def beginning_execution(self, entity) -> bool:
        """Never."""
        return False

    def ending_execution(self, entity) -> None:
        """Nothing to release."""


class SubscriptionPump:
    """Serve subscriptions from a dedicated thread with one reused wait set.

    rclpy's executor rebuilds its wait set on every wake, which costs more
    than the estimator spends on a sample; at 1 kHz on a loaded core it would
    fall behind one message at a time.  The state subscriptions are therefore
    created in a :class:`StateCallbackGroup` (so the executor leaves them out)
    and served here: one wait set, reused; each wake takes every queued
    message (at most ``budget``), alternating between the subscriptions so that
    two streams stay close in time.  Handlers run under ``lock``.
    Everything else (parameters, U∞, timers) stays on the executor.
    """

    def __init__(self, node: Node, subs, lock: Optional[threading.Lock] = None,
                 budget: int = DRAIN_BUDGET):
        """``subs``: ``(subscription, handler(msg))`` pairs of ``node``."""
        self._node = node
        self._subs = list(subs)
        self._lock = lock or threading.Lock()
        self._budget = budget
        self._stop = False
        self._wake = GuardCondition(None, None, node.context)
        self._thread = threading.Thread(target=self._loop, name='npam_pump', daemon=True)

    def start(self) -> None:
        """Start serving."""
        self._thread.start()

    def stop(self) -> None:
        """Stop and join the thread (idempotent)."""
        if not self._stop:
            self._stop = True
            self._wake.trigger()
            if self._thread.is_alive():
                self._thread.join(5.0)
            self._wake.destroy()

    def _loop(self) -> None:
        ctx = self._node.context
        try:
            wait_set = SubscriptionWaitSet([sub for sub, _ in self._subs], ctx, self._wake)
            while not self._stop and ctx.ok():
                wait_set.wait(100_000_000)
                if self._stop:
                    break
                self.drain()
        except Exception as exc:  # noqa: B902 - handles invalidated at shutdown
            if not self._stop and ctx.ok():
                self._node.get_logger().error(
                    f'subscription pump stopped: {type(exc).__name__}: {exc}')

    def drain(self) -> int:
        """Take and handle every queued message (at most ``budget``); the count."""
        taken, progress = 0, True
        while progress and taken < self._budget:
            progress = False
            for sub, handler in self._subs:
                got = take_once(sub)
                if got is not None:
                    try:
                        with self._lock:
                            handler(got[0])
                    except Exception as exc:  # noqa: B902 - never let a handler stop the pump
                        self._node.get_logger().error(
                            f'state handler failed: {type(exc).__name__}: {exc}',
                            throttle_duration_sec=1.0)
                    taken += 1
                    progress = True
        return taken
