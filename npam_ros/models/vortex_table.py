"""The vortex model onboard: a periodic correction table on top of the extended model.

A vortex-model period (:func:`npam_ros.models.vortex.periodic_forces`) costs
far more than a sample interval and more than a stroke
(``benchmarks/bench_extended.py`` prints it), so the
estimator (``model = vortex``) splits it:

* **per update, in the background** (:func:`compute_table`): the periodic
  vortex force of the identified harmonic kinematics, minus the periodic
  force the extended model's sampler settles to for the same kinematics
  (:func:`onboard_equivalent`), on
  ``steps_per_period`` phases: the table ``ΔF̂(φ)``.  Kinematics are
  quantised first (:func:`table_key`: 0.5 % in k and h0/c, 0.25° in the
  angles, 2 % in Re), so a steady flapping motion computes one table and
  reuses it; the key, not the exact identification, defines the table.
* **per sample** (:class:`VortexSampler`): the extended model's force of
  the measured state (it follows any departure from the harmonic motion at
  once) plus ``ΔF̂`` at the plunge phase of the state,
  ``φ = atan2((ĥ − ĥ_off)/h0, ḣ/(k h0))`` (``ĥ = h0 sin k t̂``, eq. 2.32),
  linearly interpolated: two array reads and an ``atan2``.

For harmonic motion at the table's kinematics the sum is the vortex model's
periodic force (the extended parts cancel); until the first table is ready
the estimator publishes the extended model alone and says so.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache
import math
import time
from typing import NamedTuple, Optional, Tuple

import numpy as np

from npam_ros.core.kinematics import Kinematics
from npam_ros.models.unsteady import ExtendedModel, ScalarMomentLaw
from npam_ros.models.vortex import periodic_forces, VortexParams

Key = Tuple[int, int, int, int, int, int, int]
"""Quantised (k, h0/c, θm, θ0, φ, β, Re) of a table (see :func:`table_key`)."""

STEP_LOG = 0.005
"""Quantum of ``ln k``, ``ln h0`` (0.5 %)."""
STEP_ANGLE = math.radians(0.25)
"""Quantum of θm, θ0, φ, β [rad]."""
STEP_LOG_RE = 0.02
"""Quantum of ``ln Re`` (2 %)."""


def table_key(kin: Kinematics, reynolds: float) -> Key:
    """Quantised kinematics and Reynolds number of a table (nondimensional ``kin``)."""
    phi = math.remainder(kin.phi, 2.0 * math.pi)
    return (round(math.log(kin.k) / STEP_LOG), round(math.log(kin.h0) / STEP_LOG),
            round(kin.theta_m / STEP_ANGLE), round(kin.theta0 / STEP_ANGLE),
            round(phi / STEP_ANGLE), round(kin.beta / STEP_ANGLE),
            round(math.log(reynolds) / STEP_LOG_RE))


def key_kinematics(key: Key) -> Tuple[Kinematics, float]:
    """The kinematics and Reynolds number a key stands for (the table is computed at them)."""
    lk, lh, tm, t0, ph, be, lr = key
    return (Kinematics(h0=math.exp(lh * STEP_LOG), k=math.exp(lk * STEP_LOG),
                       theta_m=tm * STEP_ANGLE, theta0=t0 * STEP_ANGLE, phi=ph * STEP_ANGLE,
                       beta=be * STEP_ANGLE),
            math.exp(lr * STEP_LOG_RE))


@dataclass(frozen=True)
class VortexTable:
    """``ΔF̂ = F̂_vortex − F̂_extended`` over one period, at phases ``2π j/n``.

    ``fx, fz`` the vortex model's own periodic force on the same phases;
    ``seconds`` the time it took to compute.
    """

    key: Key
    dfx: np.ndarray
    dfz: np.ndarray
    fx: np.ndarray
    fz: np.ndarray
    seconds: float

    @property
    def n(self) -> int:
        """Phases in the table."""
        return int(self.dfx.size)


class TableRequest(NamedTuple):
    """What :func:`compute_table` needs for one table (sent to the background worker)."""

    key: Key
    """The quantised kinematics and Re (:func:`table_key`)."""
    extended: ExtendedModel
    """The model the per-sample sampler evaluates (the wing's pivot)."""
    params: VortexParams
    """The vortex model's parameters."""
    mean_forces: Optional[Tuple[float, float]] = None
    """Option 1's input means (F̂x, F̂z); ``None``: Option 2."""


def compute_requested(request: TableRequest) -> VortexTable:
    """:func:`compute_table` of a :class:`TableRequest`."""
    return compute_table(*request)


def compute_table(key: Key, extended: ExtendedModel, params: VortexParams,
                  mean_forces: Optional[Tuple[float, float]] = None) -> VortexTable:
    """The correction table of ``key`` (runs in the update's background worker).

    ``extended`` is the model the sampler evaluates (its pivot is the wing's);
    ``mean_forces`` its Option 1 input means (``None``: Option 2).  Pure and
    memoised per process: equal keys give the same table.
    """
    return _table(key, extended, params, mean_forces)


def onboard_equivalent(extended: ExtendedModel) -> ExtendedModel:
    """The extended model whose periodic force is what the per-sample sampler settles to.

    Onboard, a ``'theodorsen'`` lag runs as Jones' causal filter
    (:class:`~npam_ros.models.unsteady.ExtendedState`), whose periodic response is
    Jones' transfer function, not C(k): subtracting the C(k) period would
    leave their difference in the estimate.
    """
    if extended.terms.wagner == 'theodorsen':
        return replace(extended, terms=replace(extended.terms, wagner='jones'))
    return extended


@lru_cache(maxsize=16)
def _table(key, extended, params, mean_forces) -> VortexTable:
    t0 = time.perf_counter()
    kin, re = key_kinematics(key)
    prm = replace(params, reynolds=re)
    t, fx, fz = periodic_forces(kin, prm, extended.pivot)
    ext = onboard_equivalent(extended).predict(kin, n=prm.steps_per_period,
                                               mean_forces=mean_forces)
    return VortexTable(key, fx - ext.fx, fz - ext.fz, fx, fz, time.perf_counter() - t0)


class VortexSampler:
    """Per-sample force of ``model = vortex``: extended model + ``ΔF̂`` at the plunge phase.

    ``base`` is the update's :class:`~npam_ros.estimator.core.ExtendedSampler`
    (same inputs: ĥ, ḣ/U∞, θ, θ̇ c/U∞); ``k``, ``h0`` (ĥ amplitude) and
    ``h_off`` the identified plunge that defines the phase.
    """

    __slots__ = ('base', 'table', 'k', 'h0', 'h_off', 'law', 'dfx', 'dfz', 'n', 'scale')

    def __init__(self, base, table: VortexTable, k: float, h0: float, h_off: float,
                 law: ScalarMomentLaw):
        """Wrap ``base`` with ``table`` for a plunge ``ĥ = h_off + h0 sin(k t̂)``.

        ``law`` turns the corrected force into the vortex model's moment (the
        vortex file's moment law).
        """
        self.base = base
        self.table = table
        self.k = float(k)
        self.h0 = float(h0)
        self.h_off = float(h_off)
        self.law = law
        # periodic copies: index j+1 exists for j = n−1
        self.dfx = np.append(table.dfx, table.dfx[0]).tolist()
        self.dfz = np.append(table.dfz, table.dfz[0]).tolist()
        self.n = table.n
        self.scale = table.n / (2.0 * math.pi)

    def phase(self, h: float, hdot: float) -> float:
        """Plunge phase ``k t̂ ∈ [0, 2π)`` of a state (ĥ, ḣ in model units)."""
        p = math.atan2((h - self.h_off) * self.k, hdot)
        return p + 2.0 * math.pi if p < 0.0 else p

    def wrench_sample(self, h: float, hdot: float, theta: float, thetadot: float,
                      t: float = 0.0) -> Tuple[float, float, float]:
        """``(F̂x, F̂z, M̂)`` of one sample at time ``t`` [c/U∞] (model frame, nondimensional).

        The force and ``M̂`` of the wrench law on the corrected force
        (:meth:`~npam_ros.models.unsteady.ScalarMomentLaw.wrench`).
        """
        fx, fz, _, hdd, tdd = self.base.sample(h, hdot, theta, thetadot, t)
        x = self.phase(h, hdot) * self.scale
        j = int(x)
        if j >= self.n:
            j, x = self.n - 1, float(self.n)
        w = x - j
        dfx, dfz = self.dfx, self.dfz
        fx += dfx[j] + w * (dfx[j + 1] - dfx[j])
        fz += dfz[j] + w * (dfz[j + 1] - dfz[j])
        return self.law.wrench(fx, fz, hdot, hdd, theta, thetadot, tdd)

    def inherit(self, other) -> None:
        """Continue the Wagner-lag states of the previous sampler (see the base's)."""
        self.base.inherit(getattr(other, 'base', other))
