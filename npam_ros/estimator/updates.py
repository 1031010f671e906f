"""Model updates: the identified kinematics turned into the per-sample force model.

:func:`compute_update` — one update (thesis figs. 3.1 / 3.2): SI kinematics →
nondimensional (eq. 2.30) → coefficients (named case, explicit constants, or
the thesis table nearest the identified θm, φ) →
:func:`npam_ros.models.npam.predict` (induced velocity eq. 2.76, then ``C_L0``
eq. 2.43 for Option 1 or the Option 2 fixed point), or the extended model
(:meth:`npam_ros.models.unsteady.ExtendedModel.predict`) and, for the vortex
model, the request of its periodic correction table
(:class:`~npam_ros.models.vortex_table.TableRequest`).
:func:`identify_and_update` first identifies the kinematics of a stroke window
(:func:`npam_ros.estimator.identification.identify_period`).

An update never raises for a model failure: its ``error`` says what failed
and its ``error_key`` (the fault key) says which kind, so nothing parses the
text.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from enum import Enum
import math
import time
from bisect import bisect_left
from typing import List, Optional, Sequence, Tuple, Union

import numpy as np

from npam_ros.core.conventions import to_wing_frame
from npam_ros.core.motion import hermite
from npam_ros.core.units import KinematicsSI, Scale
from npam_ros.estimator.identification import identify_period, Identification
from npam_ros.estimator.parameters import EstimatorConfig
from npam_ros.models.cases import in_validity_envelope, nearest_case, THESIS_H0, THESIS_K, \
    THESIS_THETA0_DEG, thesis_case
from npam_ros.models.coefficients import Coefficients
from npam_ros.models.npam import predict, WingState
from npam_ros.models.moment import npam_cop_table, NpamCop
from npam_ros.models.unsteady import ExtendedState, ScalarMomentLaw
from npam_ros.models.vortex_table import table_key, TableRequest

NOMINAL_SAMPLE_DT = 1e-3
"""Sample interval [s] assumed by the extended model's lag before the first identification."""
EXTRAPOLATION = 0.1
"""k, h0/c and θ0 further than this (relative) from the thesis's database give a WARN."""
MARCH_SETTLE = 1.0
"""Periods after a marched wake starts (from rest, or again) that the same-phase mean skips."""
SUBSTEP_SPAN = 0.25
"""Longest sample interval [periods] the marched path interpolates steps across."""


class TableState(str, Enum):
    """Where the vortex model's correction table of an update stands (``model = vortex``)."""

    NONE = ''
    """Not the vortex model."""
    PENDING = 'pending'
    """Requested; the extended model alone until it is computed."""
    APPLIED = 'applied'
    """In use."""
    FAILED = 'failed'
    """Its computation failed; the extended model alone for these kinematics."""


@dataclass(frozen=True)
class ModelUpdate:
    """One NPAM update and what produced it (diagnostics are built from it).

    ``state`` evaluates the nondimensional wrench of a sample
    (``wrench_sample``); ``scale`` turns the sample into model units and the
    wrench into N and N m.  ``state is None``
    when the update failed (``error`` says why); the previous one stays in use.
    """

    source: str
    kinematics: KinematicsSI
    scale: Scale
    state: Optional[Union['NpamSampler', 'ExtendedSampler', 'MarchSampler']]
    case: str
    option: int
    e_model: str
    converged: bool
    iterations: int
    mean_force_x: float
    mean_force_z: float
    in_envelope: bool
    processing_time: float
    identification: Optional[Identification] = None
    stamp_ns: int = 0
    error: str = ''
    cl0: Optional[float] = None
    model: str = 'npam'
    table: Optional[TableRequest] = None
    """``model = vortex``: the table still to apply (``None`` once applied)."""
    vortex: TableState = TableState.NONE
    """``model = vortex``: the correction table's state."""
    vortex_detail: str = ''
    """What :attr:`vortex` adds for diagnostics (table size and cost, or the failure)."""
    error_key: str = ''
    """The fault key of :attr:`error`: ``model.<Exception>`` or ``identification.<quantity>``."""

    @property
    def model_path(self) -> str:
        """Which path produces the published force (npam, extended, vortex table/march)."""
        st = self.state
        if isinstance(st, MarchSampler):
            return 'vortex march (time-marched on the measured states)'
        if self.model == 'vortex':
            return ('vortex table (periodic correction at the plunge phase)'
                    if self.vortex is TableState.APPLIED else
                    'extended (the vortex table is not in use yet)')
        if self.model == 'extended':
            return 'extended (' + ('causal' if getattr(st, 'causal', False) else 'harmonic') \
                + ' accelerations)'
        return 'npam'

    @property
    def kinematics_period_hat(self) -> float:
        """Period of the update's kinematics in c/U∞ (``2π/k``)."""
        return 2.0 * math.pi / self.k

    @property
    def k(self) -> float:
        """Reduced frequency ``k = 2π f c / U∞`` (eq. 2.30)."""
        return 2.0 * math.pi * self.kinematics.frequency * self.scale.time_unit

    @property
    def near_thesis_kinematics(self) -> bool:
        """k, h0/c and θ0 within 10 % of the thesis's database (1.41, 1, 30°).

        :attr:`in_envelope` checks θm and φ (section 5.1); the thesis's
        conclusions hold for its k, h0/c and θ0 only, hence this second flag.
        """
        kin = self.kinematics
        return (abs(self.k / THESIS_K - 1.0) <= 0.1
                and abs(kin.h0 / self.scale.chord / THESIS_H0 - 1.0) <= 0.1
                and abs(kin.theta0 / math.radians(THESIS_THETA0_DEG) - 1.0) <= 0.1)

    def status(self) -> List[Tuple[str, str]]:
        """Key/value pairs for the diagnostics message."""
        kin = self.kinematics
        kv = [('model', self.model),
              ('kinematics_source', self.source), ('converged', str(self.converged).lower()),
              ('iterations', str(self.iterations)), ('option', str(self.option)),
              ('e_model', self.e_model), ('coefficients', self.case),
              ('k', repr(self.k)), ('h0_over_c', repr(kin.h0 / self.scale.chord)),
              ('h0_m', repr(kin.h0)), ('frequency_hz', repr(kin.frequency)),
              ('theta_m_rad', repr(kin.theta_m)), ('theta0_rad', repr(kin.theta0)),
              ('phi_rad', repr(kin.phi)), ('u_inf_mps', repr(self.scale.u_inf)),
              ('in_envelope', str(self.in_envelope).lower()),
              ('near_thesis_kinematics', str(self.near_thesis_kinematics).lower()),
              ('mean_force_x_n', repr(self.mean_force_x)),
              ('mean_force_z_n', repr(self.mean_force_z)),
              ('processing_time_ms', f'{self.processing_time * 1e3:.3f}'),
              ('stamp_ns', str(self.stamp_ns))]
        if self.cl0 is not None:
            kv.append(('cl0', repr(self.cl0)))
        if self.vortex is not TableState.NONE:
            kv.append(('vortex_table', self.vortex.value + self.vortex_detail))
        kv.append(('model_path', self.model_path))
        st = self.state
        law = getattr(st, 'law', None)
        if isinstance(law, ScalarMomentLaw):       # the vortex paths' wrench law
            kv.append(('vortex_pitch_added_mass_gain', repr(law.g1 + 1.0)))
        if isinstance(st, MarchSampler):
            # inline: never behind real time; the share of real time a step costs
            budget = st.dt_step * self.scale.time_unit
            kv += [('march_steps', str(st.steps)), ('march_vortices', str(st.marcher.nv)),
                   ('march_periods_averaged', str(st.comb.used)),
                   ('march_step_cpu_ms', f'{st.cpu_s * 1e3:.3f}'),
                   ('march_real_time_load', f'{st.cpu_s / budget:.3f}' if budget > 0 else '0'),
                   ('march_behind_s', '0')]
        if self.identification is not None:
            ident = self.identification
            kv += [('identification_valid', str(ident.valid).lower()),
                   ('identification_rms', repr(ident.residual_rms)),
                   ('identification_samples', str(ident.n_samples))]
        if self.error:
            kv.append(('error', self.error))
        return kv


def extrapolation_message(upd: ModelUpdate) -> str:
    """Which of k, h0/c, θ0 of ``upd`` lie outside the thesis's database, with the range."""
    kin, lo, hi = upd.kinematics, 1.0 - EXTRAPOLATION, 1.0 + EXTRAPOLATION
    parts = []
    for name, value, ref in (('k', upd.k, THESIS_K),
                             ('h0/c', kin.h0 / upd.scale.chord, THESIS_H0),
                             ('theta0', kin.theta0, math.radians(THESIS_THETA0_DEG))):
        if not lo <= value / ref <= hi:
            parts.append(f'{name} = {value:.6g} is outside the thesis database: allowed '
                         f'[{lo * ref:.6g}, {hi * ref:.6g}]')
    return '; '.join(parts) + f' ({upd.source} kinematics): NPAM extrapolates, estimate untested'


def select_coefficients(config: EstimatorConfig,
                        kin: KinematicsSI) -> Tuple[Coefficients, str]:
    """Coefficients per ``coefficient_source`` and a label naming them."""
    if config.coefficient_source == 'explicit':
        return config.explicit_coefficients(), 'explicit'
    if config.coefficient_source == 'table':
        case = nearest_case(kin.theta_m, kin.phi)
        return case.coefficients, f'table:{case.name}'
    return thesis_case(config.case).coefficients, f'case:{config.case}'


EXTENDED_GRID = 256
"""Samples per period of the extended model's induced-velocity iteration in an update."""


class ExtendedSampler:
    """Per-sample force of the extended model (the hot path of ``model = extended``).

    Inputs per sample in model units: ``ĥ = h/c``, ``ḣ/U∞``, θ [rad],
    ``θ̇ c/U∞``.  The accelerations the added-mass force needs come from the
    identified harmonic kinematics, ``ḧ = −k²(ĥ − ĥ_off)`` and
    ``θ̈ = −k²(θ − θm)`` (:func:`npam_ros.models.unsteady.harmonic_accelerations`,
    inlined): no delay and no differentiation noise; exact for the
    thesis's motion (eqs. 2.32, 3.1), wrong in proportion to any other
    harmonic in the motion.  The Wagner lag (Jones' filter) runs at the
    identified sample interval and carries over from one update to the next
    (:meth:`inherit`); the first one starts on the period-mean circulation
    (:meth:`~npam_ros.models.unsteady.ExtendedModel.mean_circulation`), so its slow
    pole (≈ 2.5 periods) has no start-up transient of the mean.

    With ``causal`` (``accelerations = causal``) the accelerations are
    instead the backward differences of the measured rates over the actual
    sample interval, smoothed by a first-order low pass of two nominal
    intervals (:class:`~npam_ros.models.unsteady.CausalDerivative`'s law): any
    motion, at the cost of a delay of about 2.5 samples and noise.
    """

    __slots__ = ('state', 'k2', 'h_off', 'theta_m', 'causal', 'tau', 'last', 'acc')

    def __init__(self, state: ExtendedState, k: float, h_off: float, theta_m: float,
                 circulation: float = 0.0, causal: bool = False, dt: float = 0.0):
        """Sample the extended model through ``state`` at reduced frequency ``k``.

        ``h_off`` is the plunge offset ĥ, ``theta_m`` the mean pitch [rad]; the
        lag starts on ``circulation`` (Γ̂); ``dt`` the nominal sample interval
        [c/U∞] of the causal accelerations' smoothing.
        """
        self.state = state
        self.k2 = k * k
        self.h_off = h_off
        self.theta_m = theta_m
        self.causal = causal
        self.tau = 2.0 * dt
        self.last: Optional[Tuple[float, float, float]] = None   # (t̂, ḣ, θ̇)
        self.acc = (0.0, 0.0)
        state.reset(circulation)

    def _causal(self, t: float, hdot: float, thetadot: float) -> Tuple[float, float]:
        last, self.last = self.last, (t, hdot, thetadot)
        if last is None or not t > last[0]:
            return self.acc
        dt = t - last[0]
        a = math.exp(-dt / self.tau) if self.tau > 0.0 else 0.0
        ah, at = self.acc
        self.acc = (a * ah + (1.0 - a) * (hdot - last[1]) / dt,
                    a * at + (1.0 - a) * (thetadot - last[2]) / dt)
        return self.acc

    def sample(self, h: float, hdot: float, theta: float, thetadot: float,
               t: float = 0.0) -> Tuple[float, float, float, float, float]:
        """``(F̂x, F̂z, M̂, ḧ, θ̈)`` of one sample at time ``t`` [c/U∞] (model units).

        The wrench of :meth:`~npam_ros.models.unsteady.ExtendedState.wrench_scalar`
        (``M̂`` about the pivot, nose up > 0) and the accelerations it used.
        """
        if self.causal:
            hdd, tdd = self._causal(t, hdot, thetadot)
        else:
            k2 = self.k2
            hdd, tdd = -k2 * (h - self.h_off), -k2 * (theta - self.theta_m)
        fx, fz, m = self.state.wrench_scalar(hdot, hdd, theta, thetadot, tdd)
        return fx, fz, m, hdd, tdd

    def wrench_sample(self, h: float, hdot: float, theta: float, thetadot: float,
                      t: float = 0.0) -> Tuple[float, float, float]:
        """``(F̂x, F̂z, M̂)`` of one sample at time ``t`` [c/U∞] (model frame, nondimensional)."""
        fx, fz, m, _, _ = self.sample(h, hdot, theta, thetadot, t)
        return fx, fz, m

    def inherit(self, other) -> None:
        """Continue the Wagner-lag states (and the causal derivatives) of the previous one."""
        other = getattr(other, 'base', other)
        if isinstance(other, ExtendedSampler):
            self.state.x1, self.state.x2 = other.state.x1, other.state.x2
            self.last, self.acc = other.last, other.acc


class SamePhaseMean:
    """The mean of a signal over the same phase of the newest periods, while the motion repeats.

    A causal comb filter: each :meth:`add` of a value ``v(t)`` returns the
    mean of ``v(t)`` and ``v(t − pT)`` for p = 1 … ``periods`` − 1 (linear
    interpolation between the stored steps), stopping at the first p whose
    motion state ``x(t − pT)`` differs from ``x(t)`` by more than
    ``tolerance`` times its scale in any component — so a motion that
    changes is followed at once, with the newest value alone.  It averages
    the scatter of the point-vortex wake over periods as the periodic
    model's phase average does (docs/vortex_model.md, "Single periods and
    the far-wake bound"), without the periodic assumption.
    """

    __slots__ = ('periods', 'tolerance', 'times', 'states', 'values', 'used')

    def __init__(self, periods: int, tolerance: float):
        """Average over ``periods`` (≥ 1; 1: the newest value alone) within ``tolerance``."""
        self.periods = int(periods)
        self.tolerance = float(tolerance)
        self.times: List[float] = []
        self.states: List[Tuple[float, ...]] = []
        self.values: List[Tuple[float, float]] = []
        self.used = 1
        """Periods the newest mean took (1 … ``periods``)."""

    def add(self, t: float, state: Tuple[float, ...], value: Tuple[float, float],
            period: float, scale: Sequence[float], keep: bool = True) -> Tuple[float, float]:
        """Store ``value`` of time ``t`` and motion ``state``; the same-phase mean.

        ``period`` is the motion's period T (same unit as ``t``), ``scale``
        one positive scale per component of ``state``; with ``keep`` False,
        or ``t`` not after the newest stored time, the value is neither
        stored nor averaged.
        """
        sx, sz, used = value[0], value[1], 1
        times, tol = self.times, self.tolerance
        if not keep or (times and not t > times[-1]):   # a transient, or time not forward
            self.used = 1
            return sx, sz
        if self.periods > 1 and times:
            for p in range(1, self.periods):
                tp = t - p * period
                i = bisect_left(times, tp)
                if i == 0 or i == len(times):
                    break
                w = (tp - times[i - 1]) / (times[i] - times[i - 1])
                a, b = self.states[i - 1], self.states[i]
                if any(abs(ai + w * (bi - ai) - xi) > tol * si
                       for ai, bi, xi, si in zip(a, b, state, scale)):
                    break
                va, vb = self.values[i - 1], self.values[i]
                sx += va[0] + w * (vb[0] - va[0])
                sz += va[1] + w * (vb[1] - va[1])
                used += 1
        if self.periods > 1:
            times.append(t)
            self.states.append(tuple(state))
            self.values.append((value[0], value[1]))
            old = bisect_left(times, t - (self.periods - 1) * period * 1.5) - 1
            if old > 64:
                del times[:old], self.states[:old], self.values[:old]
        self.used = used
        return sx / used, sz / used


class MarchSampler:
    """Per-sample force of ``model = vortex``, ``vortex_path = march``: the marched model.

    ``base`` is the update's :class:`ExtendedSampler`; ``marcher`` a
    :class:`~npam_ros.models.vortex_march.CompiledMarcher` that lives across
    updates (the wake is carried from step to step, whatever the motion).
    The marcher steps at the first sample at or after each time of the
    schedule ``t0 + j dt_step`` [c/U∞] (uneven steps of whole sample
    intervals, on average ``dt_step``).  When the samples are sparser than
    the steps (a sample interval longer than ``dt_step``: a fast wing),
    every scheduled time in the interval is stepped at its own time on the
    state interpolated between the two samples
    (:func:`~npam_ros.core.motion.hermite` on ĥ, ḣ and θ, θ̇; the extended
    force linearly), so the model keeps ``dt_step`` whatever the sample
    rate; across an interval longer than :data:`SUBSTEP_SPAN` periods (a
    gap) it steps once, at the sample.  A marcher other than the previous
    update's (:meth:`EstimatorCore._marcher_for` built a new one) starts a
    new wake and a new schedule.  Every sample gets the
    extended model's force plus the difference ``ΔF̂ = F̂_vortex − F̂_extended``
    of the newest ``window`` steps, averaged, where each step's ``F̂_vortex`` is
    first averaged over the same phase of the newest ``periods`` periods while the motion repeats
    (:class:`SamePhaseMean`, period ``period`` [c/U∞], state scales ``scale``);
    between steps the extended model carries the fast part, and with
    ``window`` 1 and ``periods`` 1 the newest step's alone.  ``law`` (the
    vortex file's wrench law) then gives the published force and moment.
    """

    __slots__ = ('base', 'marcher', 'dt_step', 'law', 't_step', 'delta', 'steps', 'cpu_s',
                 'window', 'recent', 'comb', 'period', 'scale', 'prev')
    # t_step: the next scheduled step time [c/U∞]; recent: the newest ΔF̂ of the window

    def __init__(self, base: ExtendedSampler, marcher, dt_step: float, law: ScalarMomentLaw,
                 window: int = 1, periods: int = 1, tolerance: float = 0.0,
                 period: float = 0.0, scale: Sequence[float] = (1.0, 1.0, 1.0, 1.0)):
        """Wrap ``base`` with ``marcher``, stepping on the schedule of ``dt_step`` [c/U∞].

        ``law`` is the vortex file's wrench law (:class:`ScalarMomentLaw`);
        ``window`` (≥ 1) steps' ΔF̂ are averaged (a causal moving mean), each
        from the vortex force's mean over ``periods`` periods' same phase
        within ``tolerance`` of the motion's ``scale`` of (ĥ, ḣ, θ, θ̇).
        """
        self.base = base
        self.marcher = marcher
        self.dt_step = float(dt_step)
        self.law = law
        self.window = int(window)
        self.recent: List[Tuple[float, float]] = []
        self.comb = SamePhaseMean(periods, tolerance)
        self.period = float(period)
        self.scale = tuple(float(v) for v in scale)
        self.t_step: Optional[float] = None
        self.delta = (0.0, 0.0)
        self.steps = 0
        self.cpu_s = 0.0
        """Exponentially averaged CPU time of a step [s] (diagnostics)."""
        self.prev: Optional[Tuple[float, ...]] = None
        """The previous sample: ``(t̂, ĥ, ḣ, θ, θ̇, F̂x, F̂z)`` (extended force), for sub-steps."""

    def wrench_sample(self, h: float, hdot: float, theta: float, thetadot: float,
                      t: float = 0.0) -> Tuple[float, float, float]:
        """``(F̂x, F̂z, M̂)`` of one sample at time ``t`` [c/U∞] (model frame, nondimensional).

        The force and ``M̂`` of the wrench law on the corrected force
        (:meth:`~npam_ros.models.unsteady.ScalarMomentLaw.wrench`).
        """
        fx, fz, _, hdd, tdd = self.base.sample(h, hdot, theta, thetadot, t)
        ts, prev, dt = self.t_step, self.prev, self.dt_step
        self.prev = now = (t, h, hdot, theta, thetadot, fx, fz)
        if ts is None:
            self._step(t, h, hdot, theta, thetadot, fx, fz)
            self.t_step = t + dt
        elif prev is not None and dt < t - prev[0] <= SUBSTEP_SPAN * self.period:
            # sparser than the steps: every scheduled time in (t_prev, t] at its own time
            if ts <= prev[0]:
                ts += (math.floor((prev[0] - ts) / dt) + 1.0) * dt
            j = 0
            while ts + j * dt <= t:
                self._substep(ts + j * dt, prev, now)
                j += 1
            self.t_step = ts + j * dt
        elif t >= ts:
            self._step(t, h, hdot, theta, thetadot, fx, fz)
            # the next step on the schedule t0 + j dt_step (on average steps_per_period)
            self.t_step = max(ts + dt, t)
        dx, dz = self.delta
        fx += dx
        fz += dz
        return self.law.wrench(fx, fz, hdot, hdd, theta, thetadot, tdd)

    def _substep(self, s: float, a: Tuple[float, ...], b: Tuple[float, ...]) -> None:
        """A step at ``s`` [c/U∞] between samples ``a`` and ``b`` (:attr:`prev` tuples)."""
        h, hdot = hermite(a[0], a[1], a[2], b[0], b[1], b[2], s)
        theta, thetadot = hermite(a[0], a[3], a[4], b[0], b[3], b[4], s)
        w = (s - a[0]) / (b[0] - a[0])
        self._step(s, h, hdot, theta, thetadot, a[5] + w * (b[5] - a[5]),
                   a[6] + w * (b[6] - a[6]))

    def _step(self, t: float, h: float, hdot: float, theta: float, thetadot: float,
              fx: float, fz: float) -> None:
        """March the vortex model to ``t`` and update the correction (extended force fx, fz)."""
        c0 = time.thread_time()
        vx, vz, _ = self.marcher.step(t, h, hdot, theta, thetadot)
        self.cpu_s += 0.05 * (time.thread_time() - c0 - self.cpu_s)
        self.steps += 1
        if self.steps >= 3:        # the impulse history holds a derivative from here
            rec = self.recent
            mx, mz = self.comb.add(t, (h, hdot, theta, thetadot), (vx, vz), self.period,
                                   self.scale,
                                   self.steps * self.dt_step > MARCH_SETTLE * self.period)
            rec.append((mx - fx, mz - fz))
            if len(rec) > self.window:
                del rec[0]
            k = len(rec)
            self.delta = (sum(d[0] for d in rec) / k, sum(d[1] for d in rec) / k)

    def inherit(self, other) -> None:
        """Continue the previous update's step clock, differences and history on its marcher.

        Only when ``other`` marches the same marcher: a new one (its key
        changed, :meth:`EstimatorCore._marcher_for`) starts afresh.
        """
        self.base.inherit(getattr(other, 'base', other))
        if isinstance(other, MarchSampler) and other.marcher is self.marcher:
            self.t_step, self.prev = other.t_step, other.prev
            self.delta, self.steps, self.cpu_s = other.delta, other.steps, other.cpu_s
            self.recent = other.recent[-self.window:]
            mine, theirs = self.comb, other.comb
            mine.times, mine.states, mine.values = theirs.times, theirs.states, theirs.values
            mine.used = theirs.used


class NpamSampler:
    """Per-sample wrench of ``model = npam``: the thesis's force and our moment extension.

    ``state`` is the update's :class:`~npam_ros.models.npam.WingState` (the
    force, eqs. 2.39–2.45); the moment ``M̂ = (x_p − x_cp±) F̂·e_n`` is NPAM's
    centre-of-pressure extension (:func:`npam_ros.models.moment.npam_moment`,
    not the thesis's), ``x_cp+`` or ``x_cp−`` by the sign of α_eff.
    """

    __slots__ = ('state', 'lever_pos', 'lever_neg')

    def __init__(self, state: WingState, cop: NpamCop, pivot: float):
        """Sample ``state`` with the centre of pressure ``cop`` about ``pivot`` (x_p/c)."""
        self.state = state
        self.lever_pos = pivot - cop.xcp_pos
        self.lever_neg = pivot - cop.xcp_neg

    def wrench_sample(self, h: float, hdot: float, theta: float, thetadot: float,
                      t: float = 0.0) -> Tuple[float, float, float]:
        """``(F̂x, F̂z, M̂)`` of one sample (model frame, nondimensional; ``h``, θ̇, t unused)."""
        fx, fz, alpha = self.state.force_alpha_scalar(hdot, theta)
        lever = self.lever_pos if alpha >= 0.0 else self.lever_neg
        return fx, fz, lever * (fx * math.sin(theta) + fz * math.cos(theta))


def npam_centre_of_pressure(label: str) -> NpamCop:
    """NPAM's centre of pressure for coefficients ``label`` (:func:`select_coefficients`).

    A named case (``case:NAME``, ``table:NAME``) has its own row of the
    shipped table (:func:`npam_ros.models.moment.npam_cop`); explicit
    constants take the mean of the table's rows.
    """
    name = label.partition(':')[2]
    table = npam_cop_table()
    if name in table:
        return table[name]
    rows = list(table.values())
    return NpamCop('mean', sum(r.xcp_pos for r in rows) / len(rows),
                   sum(r.xcp_neg for r in rows) / len(rows), 'mean of the shipped table')


def _extended(config: EstimatorConfig, kin_hat, means, identification, scale: Scale,
              sample_dt: float):
    """The extended model's update: induced velocity (eq. 2.76) and the sampler."""
    model = replace(config.extended_model(), pivot=config.pivot)  # this wing's pitch axis
    res = model.predict(kin_hat, n=EXTENDED_GRID, mean_forces=means, tol=config.tolerance,
                        max_iter=config.max_iterations)
    h_off = (identification.h_offset / scale.chord
             if identification is not None and identification.valid else 0.0)
    dt_hat = sample_dt / scale.time_unit
    state = model.state(res.induced, dt_hat, kin_hat.beta)
    # the lag starts on its settled mean, not a transient
    gamma = (model.mean_circulation(kin_hat, res.induced) if model.terms.wagner != 'none'
             else 0.0)
    return res, ExtendedSampler(state, kin_hat.k, h_off, kin_hat.theta_m, gamma,
                                config.accelerations == 'causal', dt_hat)


def compute_update(config: EstimatorConfig, kin: KinematicsSI, source: str = 'nominal',
                   u_inf: Optional[float] = None,
                   identification: Optional[Identification] = None,
                   stamp_ns: int = 0, sample_dt: float = NOMINAL_SAMPLE_DT) -> ModelUpdate:
    """Run one model update; never raises for model failures (``error`` is set instead).

    ``u_inf`` overrides the parameter U∞ (e.g. from the topic).  Option 1's
    input means are the ``mean_force_*`` parameters [N, wing frame], made
    nondimensional with ``ρ U∞² c b`` and turned to the model frame.
    ``model = npam``: :func:`npam_ros.models.npam.predict` with the
    constants of ``coefficient_source``; ``model = extended``: the extended
    model of ``extended_file`` (:meth:`npam_ros.models.unsteady.ExtendedModel.predict`,
    Option 1 = induced velocity from the input means, Option 2 = its
    self-consistent fixed point) whose Wagner lag runs at ``sample_dt`` [s].
    """
    t_start = time.perf_counter()
    scale = config.scale if u_inf is None else replace(config.scale, u_inf=u_inf)
    coeffs, label = config.explicit_coefficients(), 'explicit'
    common = dict(source=source, kinematics=kin, scale=scale, option=config.option,
                  e_model=config.e_model, in_envelope=in_validity_envelope(kin.theta_m,
                                                                           kin.phi),
                  identification=identification, stamp_ns=stamp_ns, model=config.model)
    try:
        kin_hat = kin.to_hat(scale)
        means = None
        if config.option == 1:
            means = (-config.mean_force_x / scale.force_unit,
                     config.mean_force_z / scale.force_unit)
        table = None
        if config.model in ('extended', 'vortex'):
            label = 'extended:' + (config.extended_file or 'shipped')
            res, state = _extended(config, kin_hat, means, identification, scale, sample_dt)
            cl0 = None
            if config.model == 'vortex' and config.vortex_path == 'march':
                label = 'vortex march:' + (config.vortex_file or 'shipped') + '+' + label
            elif config.model == 'vortex':
                label = 'vortex:' + (config.vortex_file or 'shipped') + '+' + label
                re = scale.u_inf * scale.chord / config.kinematic_viscosity
                # the sampler's own model (this wing's pivot)
                table = TableRequest(table_key(kin_hat, re), state.state.model,
                                     config.vortex_params(), means)
        else:
            coeffs, label = select_coefficients(config, kin)
            res = predict(kin_hat, coeffs, option=config.option, e_model=config.e_model,
                          mean_forces=means, n=64, tol=config.tolerance,
                          max_iter=config.max_iterations)
            state, cl0 = NpamSampler(res.state, npam_centre_of_pressure(label),
                                     config.pivot), res.cl0
    except ValueError as exc:
        return ModelUpdate(state=None, case=label, converged=False, iterations=0,
                           mean_force_x=math.nan, mean_force_z=math.nan,
                           processing_time=time.perf_counter() - t_start,
                           error=f'{type(exc).__name__}: {exc}',
                           error_key=f'model.{type(exc).__name__}', **common)
    fx, _, fz = to_wing_frame(res.mean_fx * scale.force_unit, res.mean_fz * scale.force_unit)
    return ModelUpdate(state=state, case=label, converged=res.converged,
                       iterations=res.iterations, mean_force_x=fx, mean_force_z=fz,
                       processing_time=time.perf_counter() - t_start, cl0=cl0, table=table,
                       vortex=TableState.PENDING if table else TableState.NONE, **common)


def identify_and_update(config: EstimatorConfig, window: np.ndarray, stamp_ns: int,
                        u_inf: Optional[float], fallback: KinematicsSI) -> ModelUpdate:
    """Identify the kinematics of ``window`` (rows t_ns, h, ḣ, θ, θ̇) and update.

    An invalid identification keeps ``fallback`` kinematics (source
    ``'previous'``) and records the reason as the update's error.
    """
    t_start = time.perf_counter()
    t = (window[:, 0] - window[0, 0]) * 1e-9
    sample_dt = float(np.median(np.diff(t))) if t.size > 1 else NOMINAL_SAMPLE_DT
    sample_dt = sample_dt if sample_dt > 0.0 else NOMINAL_SAMPLE_DT
    reason, quantity = '', ''
    try:
        ident = identify_period(t, window[:, 1], window[:, 2], window[:, 3], window[:, 4],
                                beta=config.beta, max_rel_rms=config.max_rel_rms)
    except ValueError as exc:
        ident, reason, quantity = None, str(exc), getattr(exc, 'field', 'error')
    if ident is not None and ident.valid:
        upd = compute_update(config, ident.kinematics, 'identified', u_inf, ident, stamp_ns,
                             sample_dt)
    else:
        reason, quantity = reason or ident.reason, quantity or ident.quantity
        upd = compute_update(config, fallback, 'previous', u_inf, ident, stamp_ns, sample_dt)
        upd = replace(upd, error=('identification: ' + reason + (
            '; ' + upd.error if upd.error else '')),
            error_key=upd.error_key if upd.state is None else f'identification.{quantity}')
    return replace(upd, processing_time=time.perf_counter() - t_start)
