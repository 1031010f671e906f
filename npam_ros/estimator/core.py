"""The estimator's logic without ROS: streams in, wrenches, stroke means and faults out.

:mod:`npam_ros.ros.estimator` is a thin adapter around :class:`EstimatorCore`:
it turns messages into calls and the returned events
(:mod:`npam_ros.estimator.events`) into messages.  All of the behaviour the
node promises is here and testable without DDS.  :class:`EstimatorCore`
pairs the streams, evaluates the force of every paired sample with the
current update (:mod:`npam_ros.estimator.updates`), detects strokes,
accumulates the stroke mean, identifies the kinematics of the last full
period at each stroke end and schedules the next update.

Frames.  The model works in the thesis frame (x downstream, z up, θ nose up).
The published frame ``wing`` follows REP-103 (x forward, y left, z up):
:func:`npam_ros.core.conventions.to_wing_frame`.  Option 1's input means are
given in that frame too.

Update timing (deterministic).  An update requested at the stroke end with
stamp ``t_e`` takes effect at the next stroke end (``update_at =
next_stroke``, the default: the worker has a whole stroke to compute it), or
at the first paired sample with stamp ``≥ t_e + update_delay``
(``update_at = delay``); never at the stroke-end sample itself.  So the
force of every sample is a function of the sample stream and the
configuration only, whether updates run inline or in a worker thread or
process, and an offline run reproduces it exactly — as long as each update
is computed in time.  The sample path waits at most ``update_timeout``
(50 ms) for one: an update not computed by then is late (an ``update.late`` fault, counted in
``late_updates``); the update in use goes on, the late one is applied at the
first sample after it completes, and no new one is requested while it runs
(``update.skipped``).  A worker that died (``update.worker``, ERROR) is the
adapter's to replace (:meth:`EstimatorCore.set_submit`).
"""

from __future__ import annotations

from collections import deque
from concurrent.futures import BrokenExecutor, Future
from dataclasses import dataclass, replace
import math
import time
from typing import Callable, Deque, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from npam_ros.core.conventions import propulsive_efficiency, to_wing_frame, \
    torque_to_wing_frame
from npam_ros.core.validation import interval, InvalidValue
from npam_ros.estimator.events import Event, Fault, SampleForce, StrokeMean, UpdateApplied, \
    WORKER_FAULT
from npam_ros.estimator.parameters import EstimatorConfig, SPECS
from npam_ros.estimator.streams import Pairer, PairedSample, StampOutlier, StreamsRestarted, \
    StrokeDetector
from npam_ros.estimator.updates import compute_update, ExtendedSampler, \
    extrapolation_message, identify_and_update, MarchSampler, ModelUpdate, TableState
from npam_ros.models.unsteady import ScalarMomentLaw
from npam_ros.models.vortex_march import CompiledMarcher, warm_up
from npam_ros.models.vortex_table import compute_requested, VortexSampler, VortexTable

_NEVER = 2 ** 63 - 1
MAX_GAP_NS = 1_000_000_000
"""A gap longer than this between paired samples restarts the strokes (1 s)."""
MAX_STROKE_SAMPLES = 200_000
"""A stroke longer than this (200 s at 1 kHz) is abandoned (no reversal)."""
NO_REVERSAL_PERIODS = 5.0
"""A stroke longer than this many nominal periods gives a WARN (no plunge reversal)."""
DROPOUT_FACTOR = 1.5
"""A stamp gap beyond this many sample periods of a stream counts as lost samples."""
STROKE_GAP_PERIODS = 5.0
"""A stroke whose estimates are further apart than this many sample periods is flagged."""
PERIOD_AVERAGING = 64
"""Samples over which a stream's sample period is averaged (exponentially)."""
SILENT_STREAM_NS = 250_000_000
"""A stream whose newest stamp is this far behind the other stream's is silent (0.25 s)."""
MARCH_MIN_SCALE = 0.05
"""The smallest amplitude (h0/c, θ0 [rad]) that scales ``march_repeat_tolerance``."""
MARCH_U_TOLERANCE = 0.05
"""Relative change of U∞ past which the marched wake starts again (its units are U∞ c)."""


def _done(value) -> Future:
    fut: Future = Future()
    fut.set_result(value)
    return fut


def _call_inline(fn: Callable, *args) -> Future:
    return _done(fn(*args))


def _ready_to_march(config: EstimatorConfig) -> float:
    """Compile (or load) the marched vortex path's step if ``config`` uses it; seconds taken."""
    if config.model == 'vortex' and config.vortex_path == 'march':
        return warm_up()
    return 0.0


class EstimatorCore:
    """Stream-to-estimate pipeline of the estimator node (no ROS).

    Feed samples with :meth:`add_plunge`, :meth:`add_pitch` (or
    :meth:`add_joints`); each returns the list of events to publish, in order.
    ``submit(fn, *args) -> Future`` runs stroke updates (default inline; the
    node passes its worker pool's ``submit``, by default a process pool's).
    ``history`` keeps the last updates with the stamp they took effect at.
    """

    def __init__(self, config: EstimatorConfig = EstimatorConfig(),
                 submit: Callable[..., Future] = _call_inline,
                 clock: Callable[[], float] = time.monotonic,
                 table_submit: Optional[Callable[..., Future]] = None):
        """Validate ``config`` and compute the nominal update.

        ``table_submit`` runs the vortex model's tables (``model = vortex``;
        default: ``submit``); the node gives them a worker of their own.
        """
        self.config = config.validate()
        self._envelope = self.config.envelope
        self.received = {'plunge': 0, 'pitch': 0}
        """State samples that arrived, per stream (whatever became of them)."""
        self.wrenches = 0
        """Wrenches produced (one per estimated plunge sample)."""
        self._seen: Dict[str, Optional[float]] = {'plunge': None, 'pitch': None}
        self._last_wrench: Optional[float] = None
        self.rejected_samples = 0
        """Samples dropped as non-finite or outside the plausibility envelope."""
        self.implausible_wrenches = 0
        """Samples whose wrench was not published: non-finite or beyond the envelope."""
        self._submit = submit
        self._table_submit = table_submit or submit
        self._tables: Dict[tuple, Union[VortexTable, str]] = {}
        self._table_pending: Optional[Tuple[tuple, Future]] = None
        self._clock = clock
        self._started = clock()
        self.pairer = Pairer(int(round(config.pairing_tolerance * 1e9)),
                             int(round(config.pairing_max_wait * 1e9)))
        self.detector = StrokeDetector(config.reversal_hysteresis)
        self._strokes: Deque[List[Tuple[int, float, float, float, float]]] = deque(maxlen=2)
        self._current: List[Tuple[int, float, float, float, float]] = []
        self._int = [0.0] * 4    # ∫ (Fx, Fz, τy, P) dt over the stroke [N ns, N m ns, W ns]
        self._ep = (math.sin(self.config.beta), math.cos(self.config.beta))   # plunge e_p
        self._gap_ns = 0         # the stroke's longest interval between estimated samples
        self._edge: Optional[Tuple[int, float, float, float, float]] = None   # last estimate
        self._stroke_t0: Optional[int] = None   # stamp the stroke's integral starts at
        self.strokes = 0
        self.last_stroke: Optional[StrokeMean] = None
        """The newest complete stroke's means (wrench, power, efficiency)."""
        self.late_updates = 0
        self.skipped_updates = 0
        self._late: Optional[Tuple[int, Future]] = None   # (stroke-end stamp, future) past due
        self._last_stamp: Optional[int] = None
        self._prev_stamp: Dict[str, Optional[int]] = {'plunge': None, 'pitch': None}
        self._sample_dt: Dict[str, Optional[float]] = {'plunge': None, 'pitch': None}
        self.lost: Dict[str, int] = {'plunge': 0, 'pitch': 0}
        self._silent: Dict[str, bool] = {'plunge': False, 'pitch': False}
        self._stroke_forces = 0
        self._no_reversal_warned = False
        self._unpaired_seen = 0
        self.u_inf_topic: Optional[Tuple[float, float]] = None  # (value, receipt time)
        self._pending: Optional[Tuple[int, Future]] = None
        self._requested_ns = 0
        self._marcher = None          # (key, CompiledMarcher, its U∞) of vortex_path = march
        self.march_start_s = _ready_to_march(self.config)
        """Seconds the marched path's compiled step took to compile or load (0: not used)."""
        # (t̂, stamp, time unit) where t̂ of the time-domain samplers was last anchored
        self._t_anchor: Optional[Tuple[float, int, float]] = None
        self._units: tuple = (None,)            # (scale, its per-sample factors) in use
        self.update = compute_update(self.config, self.config.nominal_kinematics, 'nominal')
        early: List[Event] = []
        if self.update.state is not None and self.update.table is not None:
            self.update = self._with_table(self.update, 0, early)
        self.update = self._with_march(self.update)
        self._active = self.update if self.update.state is not None else None
        self.history: Deque[Tuple[int, ModelUpdate]] = deque([(0, self.update)], maxlen=1000)
        self.startup_events: List[Event] = [UpdateApplied(0, self.update)] + early
        if self._active is None:
            self.startup_events.append(
                Fault('model', f'nominal update failed: {self.update.error}', 'ERROR'))

    # ------------------------------------------------------------------ configuration
    @property
    def active(self) -> Optional[ModelUpdate]:
        """The update in use for per-sample forces (``None`` before any succeeded)."""
        return self._active

    def set_config(self, config: EstimatorConfig) -> List[Event]:
        """Adopt a validated configuration; recompute the update at once.

        :meth:`prepare_config` then :meth:`adopt_config`; an adapter that must
        not hold its sample path while the update computes calls the two
        apart (the first outside its lock).
        """
        return self.adopt_config(*self.prepare_config(config))

    def prepare_config(self, config: EstimatorConfig) -> Tuple[EstimatorConfig, ModelUpdate]:
        """Validate ``config`` and compute its update; changes nothing in the core.

        The update keeps the kinematics in use (source ``reconfigured``), or
        the nominal ones before any identification.
        """
        config = config.validate()
        _ready_to_march(config)
        act = self._active
        if act is not None and act.source != 'nominal':
            kin, source = act.kinematics, 'reconfigured'
        else:
            kin, source = config.nominal_kinematics, 'nominal'
        return config, compute_update(config, kin, source, self._u_inf(config)[0])

    def adopt_config(self, config: EstimatorConfig, upd: ModelUpdate) -> List[Event]:
        """Take a configuration and its update from :meth:`prepare_config` (cheap)."""
        old = self.config
        self.config = config
        self._envelope = config.envelope
        self._ep = (math.sin(config.beta), math.cos(config.beta))
        if config.pairing_tolerance != old.pairing_tolerance:
            self.pairer.tolerance_ns = int(round(config.pairing_tolerance * 1e9))
        self.pairer.max_wait_ns = int(round(config.pairing_max_wait * 1e9))
        self.detector.hysteresis = config.reversal_hysteresis
        return self._install(upd, self.history[-1][0] if self.history else 0)

    def set_u_inf(self, value: float) -> List[Event]:
        """A U∞ reading from the topic [m/s]: a float in the ``u_inf`` parameter's range.

        Anything else (an int, NaN, ≤ 0, beyond the range) is a Fault naming the
        range, and the previous value is kept.
        """
        spec = SPECS['u_inf']
        if not (isinstance(value, float) and math.isfinite(value)
                and spec.low <= value <= spec.high):
            return [Fault('u_inf', f'u_inf (topic) = {value!r} m/s is invalid: allowed '
                          f'{interval(spec.low, spec.high)} m/s; keeping the previous value')]
        self.u_inf_topic = (value, self._clock())
        return []

    def current_u_inf(self) -> Tuple[float, str]:
        """U∞ [m/s] to use for the next update and where it came from."""
        return self._u_inf(self.config)

    def _u_inf(self, cfg: EstimatorConfig) -> Tuple[float, str]:
        if cfg.u_inf_source == 'topic':
            if self.u_inf_topic is not None and \
                    self._clock() - self.u_inf_topic[1] <= cfg.u_inf_timeout:
                return self.u_inf_topic[0], 'topic'
            return cfg.u_inf, 'parameter (u_inf topic silent)'
        return cfg.u_inf, 'parameter'

    def start_clock(self) -> None:
        """Count the health timeouts from now (the adapter's start-up is over)."""
        self._started = self._clock()

    @property
    def samples_without_wrench(self) -> int:
        """Plunge samples that arrived and got no wrench (not those still waiting for pitch)."""
        return self.received['plunge'] - self.wrenches - self.pairer.pending

    def health(self, timeout: float) -> Tuple[str, List[str]]:
        """``(level, problems)`` of the inputs and outputs now (``OK`` / ``WARN`` / ``ERROR``).

        WARN when a stream was never seen, or has been silent, for more than
        ``timeout`` [s]; ERROR when state arrives but no wrench was produced
        for more than ``timeout``, or no update is in use.
        """
        now, level, problems = self._clock(), 'OK', []
        arriving = False
        for stream, seen in self._seen.items():
            if seen is None:
                if now - self._started > timeout:
                    level = 'WARN'
                    problems.append(f'{stream} stream never received in {now - self._started:.3g}'
                                    f' s: allowed silent <= {timeout:g} s; no estimates')
            elif now - seen > timeout:
                level = 'WARN'
                problems.append(f'{stream} stream silent for {now - seen:.3g} s: allowed <= '
                                f'{timeout:g} s')
            else:
                arriving = True
        quiet = self._last_wrench is None or now - self._last_wrench > timeout
        if arriving and quiet and now - self._started > timeout:
            level = 'ERROR'
            since = (now - self._last_wrench if self._last_wrench is not None
                     else now - self._started)
            problems.append(f'state arrives but no wrench for {since:.3g} s: allowed <= '
                            f'{timeout:g} s ({self.samples_without_wrench} plunge samples '
                            'without a wrench)')
        if self._active is None:
            level = 'ERROR'
            problems.append('no model update in use: no estimates until one succeeds')
        return level, problems

    # ------------------------------------------------------------------ inputs
    def _check(self, joint: str, position, velocity, limits, units) -> Optional[Fault]:
        for fname, v, limit, unit in (('position', position, limits[0], units[0]),
                                      ('velocity', velocity, limits[1], units[1])):
            if not math.isfinite(v):
                self.rejected_samples += 1
                return Fault(f'{joint}.{fname}', f'{joint}.{fname} = {v!r} is invalid: '
                             'allowed a finite number; sample dropped')
            if abs(v) > limit:
                self.rejected_samples += 1
                return Fault(f'{joint}.{fname}.implausible', (
                    f'{joint}.{fname} = {v:.6g} {unit} is invalid: allowed [{-limit:.6g}, '
                    f'{limit:.6g}] {unit} (plausibility_factor = '
                    f'{self.config.plausibility_factor:g} x the configured scale); sample '
                    'dropped'))
        return None

    def _check_plunge(self, h: float, hdot: float) -> Optional[Fault]:
        env = self._envelope
        return self._check(self.config.plunge_joint, h, hdot, (env.plunge, env.plunge_rate),
                           ('m', 'm/s'))

    def _check_pitch(self, theta: float, thetadot: float) -> Optional[Fault]:
        env = self._envelope
        return self._check(self.config.pitch_joint, theta, thetadot,
                           (env.pitch, env.pitch_rate), ('rad', 'rad/s'))

    def _arrived(self, stream: str) -> None:
        self.received[stream] += 1
        self._seen[stream] = self._clock()

    def add_plunge(self, stamp_ns: int, h: float, hdot: float) -> List[Event]:
        """A plunge sample: stamp [ns], h [m] (up +), ḣ [m/s]."""
        self._arrived('plunge')
        bad = self._check_plunge(h, hdot)
        if bad:
            return [bad]
        return self._paired(self.pairer.add_plunge(stamp_ns, h, hdot), 'plunge', stamp_ns)

    def add_pitch(self, stamp_ns: int, theta: float, thetadot: float) -> List[Event]:
        """A pitch sample: stamp [ns], θ [rad] (nose up +), θ̇ [rad/s]."""
        self._arrived('pitch')
        bad = self._check_pitch(theta, thetadot)
        if bad:
            return [bad]
        return self._paired(self.pairer.add_pitch(stamp_ns, theta, thetadot), 'pitch', stamp_ns)

    def add_joints(self, stamp_ns: int, h: float, hdot: float, theta: float,
                   thetadot: float) -> List[Event]:
        """Both joints at one stamp (a ``joint_states`` message)."""
        self._arrived('plunge')
        self._arrived('pitch')
        bad = self._check_plunge(h, hdot) or self._check_pitch(theta, thetadot)
        if bad:
            return [bad]
        out = self._paired(self.pairer.add_pitch(stamp_ns, theta, thetadot), 'pitch', stamp_ns)
        return out + self._paired(self.pairer.add_plunge(stamp_ns, h, hdot), 'plunge', stamp_ns)

    def _paired(self, samples: List[PairedSample], stream: str, stamp_ns: int) -> List[Event]:
        """Events of one arrival: its stamp events, stream health, then the paired samples."""
        out: List[Event] = []
        for ev in self.pairer.drain_events():
            if isinstance(ev, StreamsRestarted):
                out.append(Fault('stamp.reset', ev.message))
                if self._pending is not None:  # its apply stamp may never come again
                    fut, self._pending = self._pending[1], None
                    out.extend(self._due(self._requested_ns, fut,
                                         samples[0].stamp_ns if samples else 0))
                self._reset_strokes()
                self._prev_stamp = {'plunge': None, 'pitch': None}
                self._silent = {'plunge': False, 'pitch': False}
                self._restart_time()
            else:
                kind = 'stamp_outlier' if isinstance(ev, StampOutlier) else 'stamp'
                out.append(Fault(f'{ev.stream}.{kind}', ev.message + '; sample dropped'))
        for accepted in self.pairer.accepted:
            out.extend(self._track(stream, accepted))
        for s in samples:
            out.extend(self._sample(s))
        return out

    def _track(self, stream: str, stamp_ns: int) -> List[Event]:
        """Stamp-based stream health: lost samples (gaps) and a silent other stream."""
        out: List[Event] = []
        prev, self._prev_stamp[stream] = self._prev_stamp[stream], stamp_ns
        if prev is not None and stamp_ns > prev:
            dt, period = stamp_ns - prev, self._sample_dt[stream]
            if period is None:
                self._sample_dt[stream] = float(dt)
            elif dt <= DROPOUT_FACTOR * period:  # the sample period, robust to stamp jitter
                self._sample_dt[stream] = period + (dt - period) / PERIOD_AVERAGING
            else:                                # a dropout, or a pause (> 1 s)
                n = max(int(round(dt / period)) - 1, 1)
                self.lost[stream] += n
                out.append(Fault(f'{stream}.dropout', f'{stream} stamp gap = {dt * 1e-6:.6g} ms '
                                 f'is invalid: allowed <= {DROPOUT_FACTOR:g} x the sample period '
                                 f'{period * 1e-6:.6g} ms; {n} sample(s) lost (total '
                                 f'{self.lost[stream]})'))
        self._silent[stream] = False
        other = 'pitch' if stream == 'plunge' else 'plunge'
        last = self._prev_stamp[other]
        steady = prev is not None and 0 < stamp_ns - prev <= SILENT_STREAM_NS  # not a pause
        if steady and last is not None and stamp_ns - last > SILENT_STREAM_NS and \
                not self._silent[other]:
            self._silent[other] = True
            out.append(Fault(f'{other}.silent', f'{other} stream silent: its newest stamp is '
                             f'{(stamp_ns - last) * 1e-9:.6g} s behind the {stream} stamp = '
                             f'{stamp_ns} ns: allowed <= {SILENT_STREAM_NS * 1e-9:g} s; '
                             + ('plunge samples go unpaired' if other == 'pitch' else
                                'no paired samples, no estimates')))
        if self.pairer.unpaired > self._unpaired_seen:
            n = self.pairer.unpaired - self._unpaired_seen
            out.append(Fault('pairing', f'{n} plunge sample(s) unpaired (total '
                             f'{self.pairer.unpaired}): no pitch sample within pairing_tolerance '
                             f'= {self.config.pairing_tolerance:g} s of their stamps, allowed '
                             f'|pitch stamp - plunge stamp| <= {self.config.pairing_tolerance:g} '
                             's; dropped'))
        self._unpaired_seen = self.pairer.unpaired
        return out

    # ------------------------------------------------------------------ per sample
    def _install(self, upd: ModelUpdate, stamp_ns: int) -> List[Event]:
        events: List[Event] = []
        if upd.state is not None and upd.table is not None:
            upd = self._with_table(upd, stamp_ns, events)
        upd = self._with_march(upd)
        self.update = upd
        self.history.append((stamp_ns, upd))
        events.insert(0, UpdateApplied(stamp_ns, upd))
        if upd.state is not None:
            if isinstance(upd.state, (ExtendedSampler, VortexSampler, MarchSampler)) and \
                    self._active is not None:
                upd.state.inherit(self._active.state)
            self._active = upd
        if upd.error:
            level = 'ERROR' if upd.state is None else 'WARN'
            keep = ('' if upd.state is not None else '; keeping the previous update'
                    if self._active is not None else
                    '; no update in use: no estimates until one succeeds')
            events.append(Fault(upd.error_key or 'model', upd.error + keep, level))
        if upd.state is not None and not upd.near_thesis_kinematics:
            events.append(Fault('kinematics.extrapolated', extrapolation_message(upd)))
        return events

    # ------------------------------------------------------------------ vortex marching
    def _with_march(self, upd: ModelUpdate) -> ModelUpdate:
        """``upd`` with its extended sampler wrapped by the marcher (``vortex_path = march``)."""
        if upd.state is None or upd.model != 'vortex' or self.config.vortex_path != 'march' \
                or not isinstance(upd.state, ExtendedSampler):
            return upd
        return replace(upd, state=self._march_sampler(upd, upd.state))

    def _march_sampler(self, upd: ModelUpdate, base: ExtendedSampler) -> MarchSampler:
        """A marched sampler over ``base`` for ``upd``'s motion (its period and amplitudes)."""
        cfg, kin = self.config, upd.kinematics
        period = upd.kinematics_period_hat
        a_h = max(kin.h0 / upd.scale.chord, MARCH_MIN_SCALE)
        a_theta = max(kin.theta0, MARCH_MIN_SCALE)
        return MarchSampler(base, self._marcher_for(upd), period / cfg.march_steps_per_period,
                            self._vortex_law(), cfg.march_window, cfg.march_periods,
                            cfg.march_repeat_tolerance, period,
                            (a_h, upd.k * a_h, a_theta, upd.k * a_theta))

    def _vortex_law(self) -> ScalarMomentLaw:
        """The vortex model's wrench law about this wing's pivot (``vortex_file``).

        Its moment law and the gain of the force's pitch-coupled added mass.
        """
        cfg = self.config
        return ScalarMomentLaw(cfg.vortex_moment_law(), cfg.pivot, cfg.beta,
                               cfg.vortex_pitch_gain())

    def _marcher_for(self, upd: ModelUpdate):
        """The marcher of ``upd``'s wing and flow: the one in use, or a fresh one.

        A new one starts whenever the vortex parameters, the chord, the pivot,
        the stroke plane or the merge distance change, or U∞ moves more than
        :data:`MARCH_U_TOLERANCE` from the one the marcher was started at
        (its Reynolds number and the units of its wake's circulation);
        otherwise the wake carries on, t̂ continuing across the change of
        its time unit c/U∞.
        """
        cfg, sc = self.config, upd.scale
        prm = replace(cfg.vortex_params(), far_wake=cfg.march_far_wake)
        key = (prm, sc.chord, cfg.kinematic_viscosity, cfg.pivot, cfg.beta,
               cfg.march_merge_distance)
        old = self._marcher
        if old is None or old[0] != key or \
                abs(sc.u_inf / old[2] - 1.0) > MARCH_U_TOLERANCE:
            dt = upd.kinematics_period_hat / cfg.march_steps_per_period
            re = sc.u_inf * sc.chord / cfg.kinematic_viscosity
            self._marcher = (key, CompiledMarcher(replace(prm, reynolds=re), cfg.pivot,
                                                  cfg.beta, dt,
                                                  merge_distance=cfg.march_merge_distance
                                                  or None), sc.u_inf)
        return self._marcher[1]

    # ------------------------------------------------------------------ vortex tables
    def _with_table(self, upd: ModelUpdate, stamp_ns: int, events: List[Event]) -> ModelUpdate:
        """``upd`` with its vortex table if known, else with the table requested."""
        key = upd.table[0]
        if key not in self._tables and (self._table_pending is None
                                        or self._table_pending[0] != key):
            self._table_pending = (key, self._table_submit(compute_requested, upd.table))
        if self._table_pending is not None and self._table_pending[0] == key and \
                self._table_pending[1].done():    # inline: at once
            events.extend(self._store_table())
        table = self._tables.get(key)
        if isinstance(table, VortexTable):
            sc = upd.scale
            state = VortexSampler(upd.state, table, upd.k, upd.kinematics.h0 / sc.chord,
                                  upd.state.h_off, self._vortex_law())
            return replace(upd, state=state, table=None,
                           vortex=TableState.APPLIED,
                           vortex_detail=f' ({table.n} phases, computed in '
                                         f'{table.seconds:.3g} s)')
        if isinstance(table, str):
            return replace(upd, vortex=TableState.FAILED,
                           vortex_detail=': ' + table + '; extended model alone')
        return replace(upd, vortex=TableState.PENDING,
                       vortex_detail=': extended model alone until it is computed')

    def _store_table(self) -> List[Event]:
        """Move the finished table request into the cache; a failure is a Fault."""
        key, fut = self._table_pending
        self._table_pending = None
        try:
            self._tables[key] = fut.result()
            out: List[Event] = []
        except Exception as exc:  # noqa: B902 - e.g. a broken worker process
            self._tables[key] = f'{type(exc).__name__}: {exc}'
            out = [Fault('model.vortex', f'vortex table failed: {self._tables[key]}; '
                         'using the extended model alone for these kinematics', 'ERROR')]
        while len(self._tables) > 16:
            self._tables.pop(next(iter(self._tables)))
        return out

    def wait_for_table(self, timeout: float) -> List[Event]:
        """Wait up to ``timeout`` s for the requested vortex table and apply it (start-up).

        The node calls this once before it subscribes, so that the nominal
        kinematics' table is in use from the first sample; later tables are
        never waited for (:meth:`_poll_table`).
        """
        if self._table_pending is None:
            return []
        try:
            self._table_pending[1].result(timeout=timeout)
        except Exception:  # noqa: B902 - timeout, or a failure _store_table reports
            pass
        stamp = self.history[-1][0] if self.history else 0
        return self._poll_table(stamp)

    def _poll_table(self, stamp_ns: int) -> List[Event]:
        """At a stroke end: apply a table finished since (never waits for one)."""
        if self._table_pending is None or not self._table_pending[1].done():
            return []
        events = self._store_table()
        act = self._active
        if act is not None and act.table is not None:  # waiting for this or a newer table
            events += self._install(act, stamp_ns)
        return events

    def _collect(self, fut: Future, stamp_ns: int) -> List[Event]:
        """Install the result of a finished update; a crash of it is a Fault."""
        try:
            upd = fut.result(timeout=0)
        except BrokenExecutor as exc:
            return [Fault(WORKER_FAULT, f'update worker died: {type(exc).__name__}: {exc}; '
                          'keeping the previous update until a new worker runs', 'ERROR')]
        except Exception as exc:  # noqa: B902 - the update's own failure
            return [Fault('model', f'update failed: {type(exc).__name__}: {exc}; keeping the '
                          'previous update', 'ERROR')]
        return self._install(upd, stamp_ns)

    def _due(self, requested_ns: int, fut: Future, stamp_ns: int) -> List[Event]:
        """An update reached its apply point: install it if computed, else it is late.

        The sample path waits for it at most ``update_timeout`` (a busy machine
        keeps the estimate reproducible; a stalled worker never holds it longer).
        """
        if not fut.done() and self.config.update_timeout > 0.0:
            try:
                fut.result(timeout=self.config.update_timeout)
            except Exception:  # noqa: B902 - a timeout, or the failure _collect reports
                pass
        if fut.done():
            return self._collect(fut, stamp_ns)
        self.late_updates += 1
        self._late = (requested_ns, fut)
        return [Fault('update.late', (
            f'update requested at the stroke end stamp = {requested_ns} ns is late: not '
            f'computed by its apply stamp = {stamp_ns} ns (allowed: computed by '
            f'update_at = {self.config.update_at}); estimating with the update in use until '
            f'it is (late updates: {self.late_updates})'))]

    def set_submit(self, submit: Callable[..., Future],
                   table_submit: Optional[Callable[..., Future]] = None) -> None:
        """Run updates (and tables) with new workers, e.g. after one died.

        A pending or late update of the old worker is given up.
        """
        self._submit = submit
        self._table_submit = table_submit or submit
        self._pending = self._late = None
        if self._table_pending is not None and not self._table_pending[1].done():
            self._table_pending = None

    def _sample(self, s: PairedSample) -> List[Event]:
        events: List[Event] = []
        if self._late is not None and self._late[1].done():    # a late update arrived
            fut, self._late = self._late[1], None
            events.extend(self._collect(fut, s.stamp_ns))
        if self._pending is not None and s.stamp_ns >= self._pending[0]:
            (_, fut), self._pending = self._pending, None
            events.extend(self._due(self._requested_ns, fut, s.stamp_ns))
        last, self._last_stamp = self._last_stamp, s.stamp_ns
        if last is not None and s.stamp_ns - last > MAX_GAP_NS and self._current:
            events.append(Fault('stamp.gap', f'paired stamp = {s.stamp_ns} ns jumped forward by '
                                f'{(s.stamp_ns - last) * 1e-9:.6g} s: allowed <= '
                                f'{MAX_GAP_NS * 1e-9:g} s between samples; strokes restarted '
                                '(pause or dropout)'))
            self._reset_strokes()
        act = self._active
        if act is not None:
            units = self._units
            if units[0] is not act.scale:          # conversion factors of this scale, once
                sc = act.scale
                units = self._units = (sc, sc.chord, sc.u_inf, sc.time_unit, sc.force_unit,
                                       sc.moment_unit)
            _, chord, u_inf, time_unit, unit, m_unit = units
            anchor = self._t_anchor
            if anchor is None:
                anchor = self._t_anchor = (0.0, s.stamp_ns, time_unit)
            elif anchor[2] != time_unit:       # U∞ or chord changed: t̂ goes on from here
                anchor = self._t_anchor = (
                    anchor[0] + (s.stamp_ns - anchor[1]) * 1e-9 / anchor[2], s.stamp_ns,
                    time_unit)
            fx_hat, fz_hat, m_hat = act.state.wrench_sample(
                s.h / chord, s.hdot / u_inf, s.theta, s.thetadot * time_unit,
                anchor[0] + (s.stamp_ns - anchor[1]) * 1e-9 / time_unit)
            force = to_wing_frame(fx_hat * unit, fz_hat * unit)
            torque = torque_to_wing_frame(m_hat * m_unit)
            env = self._envelope
            if not (abs(force[0]) <= env.force and abs(force[2]) <= env.force
                    and abs(torque[1]) <= env.torque):          # NaN fails too
                self.implausible_wrenches += 1
                events.append(Fault('wrench.implausible', (
                    f'wrench (force x, force z, torque y) = ({force[0]:.6g} N, '
                    f'{force[2]:.6g} N, {torque[1]:.6g} N m) at stamp {s.stamp_ns} ns is '
                    f'invalid: allowed finite, force within +-{env.force:.6g} N and torque '
                    f'within +-{env.torque:.6g} N m (plausibility_factor = '
                    f'{self.config.plausibility_factor:g} x the configured scale); not '
                    'published')))
                act = None
                self._edge = None
        if act is not None:
            events.append(SampleForce(s.stamp_ns, force, torque))
            self.wrenches += 1
            self._last_wrench = self._clock()
            # P = −(F·e_p ḣ + M θ̇) [W]: the power the wing's actuators supply
            sb, cb = self._ep
            power = -(unit * (fx_hat * sb + fz_hat * cb) * s.hdot + m_hat * m_unit * s.thetadot)
            edge = self._edge
            if edge is not None:
                dt = s.stamp_ns - edge[0]
                acc = self._int
                acc[0] += 0.5 * (force[0] + edge[1]) * dt
                acc[1] += 0.5 * (force[2] + edge[2]) * dt
                acc[2] += 0.5 * (torque[1] + edge[3]) * dt
                acc[3] += 0.5 * (power + edge[4]) * dt
                if dt > self._gap_ns:
                    self._gap_ns = dt
            self._edge = (s.stamp_ns, force[0], force[2], torque[1], power)
            self._stroke_forces += 1
        else:
            self._edge = None           # no mean across a stretch without estimates
        # strokes are tracked (and identified) even without an update in use: one may succeed
        self._current.append((s.stamp_ns, s.h, s.hdot, s.theta, s.thetadot))
        if self.detector.update(s.hdot):
            events.extend(self._stroke_end(s.stamp_ns))
        elif len(self._current) > MAX_STROKE_SAMPLES:
            events.append(Fault('stroke', f'stroke length = {len(self._current)} samples is '
                                f'invalid: allowed [1, {MAX_STROKE_SAMPLES}] (no plunge '
                                'reversal); stroke discarded'))
            self._reset_strokes()
        elif not self._no_reversal_warned:
            limit = NO_REVERSAL_PERIODS / self.config.nominal_frequency
            length = (s.stamp_ns - self._current[0][0]) * 1e-9
            if length > limit:
                self._no_reversal_warned = True
                events.append(Fault('stroke.no_reversal', (
                    f'stroke duration = {length:.6g} s without a plunge reversal is invalid: '
                    f'allowed <= {limit:.6g} s ({NO_REVERSAL_PERIODS:g} nominal periods; '
                    f'|hdot| must cross reversal_hysteresis = '
                    f'{self.config.reversal_hysteresis:g} m/s): no plunge motion (h0 -> 0) or '
                    f'a stroke that never reverses; keeping the current update')))
        return events

    def _restart_time(self) -> None:
        """Stamps went back (a bag loop): t̂ starts again, and so does a marched wake."""
        self._t_anchor = None
        act = self._active
        if act is not None and isinstance(act.state, MarchSampler):
            self._marcher = None
            fresh = self._march_sampler(act, act.state.base)
            self._active = replace(act, state=fresh)

    def _stroke_mean(self, stamp_ns: int, t0: int, n: int) -> List[Event]:
        """The stroke's time-weighted mean wrench and power (trapezoidal); a fault on a gap."""
        duration = stamp_ns - t0
        fx, fz, ty, p = (v / duration for v in self._int)
        u_inf = self._active.scale.u_inf if self._active is not None else self.config.u_inf
        mean = StrokeMean(stamp_ns, (fx, 0.0, fz), n, self.strokes - 1, duration, self._gap_ns,
                          (0.0, ty, 0.0), p, propulsive_efficiency(fx * u_inf, p))
        self.last_stroke = mean
        period = self.pairer.guards['plunge'].period
        if period is None or self._gap_ns <= STROKE_GAP_PERIODS * period:
            return [mean]
        return [mean, Fault('stroke.gap', (
            f'stroke {mean.index} gap = {self._gap_ns * 1e-6:.6g} ms between estimates is '
            f'invalid: allowed <= {STROKE_GAP_PERIODS:g} x the sample period '
            f'{period * 1e-6:.6g} ms; its mean ({duration * 1e-6:.6g} ms, {n} samples) '
            'interpolates across the gap'))]

    def _reset_strokes(self) -> None:
        self._strokes.clear()
        self._current = []
        self._int = [0.0] * 4
        self._gap_ns = 0
        self._edge = None
        self._stroke_t0 = None
        self._stroke_forces = 0
        self._no_reversal_warned = False
        self.detector.reset()
        self.strokes = 0

    def _stroke_end(self, stamp_ns: int) -> List[Event]:
        events: List[Event] = self._poll_table(stamp_ns)
        stroke, n = self._current, len(self._current)
        self.strokes += 1
        t0 = self._stroke_t0
        if self.strokes > 1:  # the first "stroke" starts mid-way: not a complete one
            # a mean only over a stroke estimated throughout, from its first edge to its last
            if self._stroke_forces == n and t0 is not None and stamp_ns > t0:
                events.extend(self._stroke_mean(stamp_ns, t0, n))
            self._strokes.append(stroke)
        self._current = []
        self._int = [0.0] * 4
        self._gap_ns = 0
        edge = self._edge
        self._stroke_t0 = stamp_ns if edge is not None and edge[0] == stamp_ns else None
        self._stroke_forces = 0
        self._no_reversal_warned = False
        if len(self._strokes) == 2:
            if self._pending is not None:  # the previous stroke's update takes effect now
                (_, fut), self._pending = self._pending, None
                events.extend(self._due(self._requested_ns, fut, stamp_ns))
            if self._late is not None:     # the worker is still on an older one
                self.skipped_updates += 1
                events.append(Fault('update.skipped', (
                    f'update at the stroke end stamp = {stamp_ns} ns skipped: the worker is '
                    f'still computing the one requested at {self._late[0]} ns (allowed: one '
                    f'update at a time; skipped: {self.skipped_updates})')))
                return events
            window = stroke_window(self._strokes[0] + self._strokes[1])
            fallback = (self._active.kinematics if self._active is not None
                        else self.config.nominal_kinematics)
            try:
                fut = self._submit(identify_and_update, self.config, window, stamp_ns,
                                   self.current_u_inf()[0] if self.config.u_inf_source == 'topic'
                                   else None, fallback)
            except BrokenExecutor as exc:
                events.append(Fault(WORKER_FAULT, f'update worker died: {type(exc).__name__}: '
                                    f'{exc}; keeping the update in use until a new worker runs',
                                    'ERROR'))
                return events
            self._requested_ns = stamp_ns
            if self.config.update_at == 'delay':
                delay = max(int(round(self.config.update_delay * 1e9)), 1)
                self._pending = (stamp_ns + delay, fut)
            else:                          # at the next stroke end (above), never per sample
                self._pending = (_NEVER, fut)
        return events


def stroke_window(rows: Sequence[Tuple[int, float, float, float, float]]) -> np.ndarray:
    """Rows ``(stamp_ns, h, ḣ, θ, θ̇)`` as an ``(n, 5)`` float array, stamps from the first.

    The stamps are made relative in int64 before the conversion to float, so
    no nanosecond is lost to the float's 53-bit mantissa (absolute stamps are
    ~1.7e18 ns).  Built column by column, which is faster than
    ``np.array(rows)`` on the sample thread at a stroke end.
    """
    stamps, h, hdot, theta, thetadot = zip(*rows)
    window = np.empty((len(rows), 5))
    window[:, 0] = np.array(stamps, dtype=np.int64) - stamps[0]
    window[:, 1] = h
    window[:, 2] = hdot
    window[:, 3] = theta
    window[:, 4] = thetadot
    return window


def joint_values(names, positions, velocities, joint: str, topic: str) -> Tuple[float, float]:
    """``(position, velocity)`` of ``joint`` in a JointState's arrays.

    Raises ValueError naming the topic, field, value and what is allowed when
    the joint is missing or ``position`` / ``velocity`` do not have one entry
    per name.
    """
    try:
        i = list(names).index(joint)
    except ValueError:
        raise InvalidValue(f'{topic}.name', f'{topic}.name = {list(names)!r} is invalid: '
                           f'allowed a list containing {joint!r} (the configured joint '
                           'name)') from None
    for fname, arr in (('position', positions), ('velocity', velocities)):
        if len(arr) != len(names):  # sensor_msgs/JointState: one entry per name
            raise InvalidValue(f'{topic}.{fname}', f'{topic}.{fname} length = {len(arr)} is '
                               f'invalid: allowed len(name) = {len(names)} entries (joint '
                               f'{joint!r} at {i})')
    return float(positions[i]), float(velocities[i])


@dataclass(frozen=True)
class OfflineRun:
    """What the estimator node would publish for a sample stream (see :func:`run_offline`).

    ``stamps_ns`` / ``forces`` [N] / ``torques`` [N m] (wing frame, one row
    per ``wrench``), ``strokes`` (``stroke_wrench`` and ``stroke_power``),
    ``updates`` (each applied update), and ``faults`` — in publication order.
    """

    stamps_ns: np.ndarray
    forces: np.ndarray
    strokes: List[StrokeMean]
    updates: List[UpdateApplied]
    faults: List[Fault]
    torques: np.ndarray


def run_offline(config: EstimatorConfig, samples) -> OfflineRun:
    """Feed ``samples`` through an :class:`EstimatorCore` as the node would.

    ``samples`` yields ``(joint, stamp_ns, position, velocity)`` in arrival
    order, ``joint`` being ``'plunge'`` or ``'pitch'`` — e.g. the state
    messages of a bag in log order.  With the node's parameters this is the
    exact offline reference of its ``wrench`` output (updates are applied at
    stamps, not wall-clock times), e.g. for bag-replay tests.
    """
    core = EstimatorCore(config)
    events: List[Event] = list(core.startup_events)
    add = {'plunge': core.add_plunge, 'pitch': core.add_pitch}
    for joint, stamp, pos, vel in samples:
        try:
            events += add[joint](int(stamp), float(pos), float(vel))
        except KeyError:
            raise ValueError(f"joint = {joint!r} is invalid: allowed 'plunge' or "
                             "'pitch'") from None
    forces = [e for e in events if isinstance(e, SampleForce)]
    return OfflineRun(np.array([e.stamp_ns for e in forces], dtype=np.int64),
                      np.array([e.force for e in forces], dtype=float).reshape(-1, 3),
                      [e for e in events if isinstance(e, StrokeMean)],
                      [e for e in events if isinstance(e, UpdateApplied)],
                      [e for e in events if isinstance(e, Fault)],
                      np.array([e.torque for e in forces], dtype=float).reshape(-1, 3))
