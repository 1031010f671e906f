"""What the estimator core hands its adapter to publish: typed events, in order.

:class:`SampleForce` (one ``wrench``), :class:`StrokeMean` (one
``stroke_wrench``), :class:`UpdateApplied` (a model update took effect) and
:class:`Fault` (a rejected input or a failed step, keyed by what failed).
Forces in N, wing frame (REP-103, :mod:`npam_ros.core.conventions`); stamps in
integer nanoseconds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple, TYPE_CHECKING, Union

if TYPE_CHECKING:
    from npam_ros.estimator.updates import ModelUpdate


@dataclass(frozen=True)
class SampleForce:
    """The wrench of one paired sample, wing frame: ``force`` [N], ``torque`` [N m].

    ``torque = (0, −M, 0)``, ``M`` the pitching moment about the pivot, nose
    up > 0 (:func:`npam_ros.core.conventions.torque_to_wing_frame`).
    """

    stamp_ns: int
    force: Tuple[float, float, float]
    torque: Tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class StrokeMean:
    """Time-weighted means over one complete stroke ending at ``stamp_ns`` (wing frame).

    ``force = ∫ F dt / duration`` [N] (trapezoidal over the estimated samples,
    from the previous stroke's end sample to this one, so a dropout is
    bridged by the straight line across it instead of biasing a sample
    mean), ``torque`` [N m] likewise; ``power`` [W] the mean aerodynamic
    power the wing supplies, ``P = −(F·e_p ḣ + M θ̇)``
    (:func:`npam_ros.core.conventions.power_coefficient` in SI);
    ``efficiency`` the propulsive efficiency ``η = T̄ U∞ / P̄`` with the mean
    thrust ``T̄ = force[0]`` (NaN unless both are positive,
    :func:`npam_ros.core.conventions.propulsive_efficiency`);
    ``duration_ns`` the stroke's length, ``gap_ns`` its longest interval
    between estimates (a gap beyond ``STROKE_GAP_PERIODS`` sample periods
    of :mod:`npam_ros.estimator.core` is also a fault).
    """

    stamp_ns: int
    force: Tuple[float, float, float]
    samples: int
    index: int
    duration_ns: int = 0
    gap_ns: int = 0
    torque: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    power: float = 0.0
    efficiency: float = float('nan')


@dataclass(frozen=True)
class UpdateApplied:
    """A model update took effect at the sample with stamp ``stamp_ns``."""

    stamp_ns: int
    update: 'ModelUpdate'


WORKER_FAULT = 'update.worker'
"""Key of the fault that says the update worker died (the adapter replaces it)."""


@dataclass(frozen=True)
class Fault:
    """A rejected input or a failed step.

    ``key`` says what failed (``<input or step>.<what>``, e.g.
    ``plunge.dropout``, ``parameter.u_inf``, ``model.ConvergenceError``): faults
    are counted and rate-limited per key, so kinds do not mask each other.
    ``message`` names field, value and allowed range; ``level`` is ``WARN`` or
    ``ERROR``.
    """

    key: str
    message: str
    level: str = 'WARN'

    @classmethod
    def of(cls, error: Exception, suffix: str = '', level: str = 'WARN',
           prefix: str = '') -> 'Fault':
        """The fault of a validation error: keyed by its ``field`` (``prefix + field``).

        ``error`` is an :class:`~npam_ros.core.validation.InvalidValue` (its
        ``field`` names the input); any other error is keyed
        ``prefix + 'internal'``.
        """
        name = getattr(error, 'field', None) or 'internal'
        return cls(prefix + name, f'{error}{suffix}', level)


Event = Union[SampleForce, StrokeMean, UpdateApplied, Fault]
