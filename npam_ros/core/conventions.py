"""Frames, signs and force coefficients: the one definition of each (docs/conventions.md).

Model frame (the thesis's, chapter 2): x downstream, z up, θ nose up; forces
nondimensional as ``F̂ = F / (ρ U∞² c b)``.  Coefficients (eqs. 2.46–2.47,
section 4.1): ``C = 2 F̂`` with the thrust coefficient ``Ct = −Cx = −2 F̂x``
and the vertical-force coefficient ``Cz = 2 F̂z``.

Pitching moment ``M̂ = M / (ρ U∞² c² b)`` about the pivot (the pitch axis,
which moves with the plunge), **nose up positive**; its coefficient is
``C_m = 2 M̂``.  Aerodynamic power the wing must supply (positive when the
wing does work on the air), ``C_P = P / (½ ρ U∞³ c b) = −2 (F̂·ṙ_p + M̂ θ̇)``
with ``ṙ_p = ḣ e_p`` the pivot's velocity [U∞] and ``θ̇`` the pitch rate
[U∞/c]; propulsive efficiency ``η = C̄t / C̄_P`` (period means; defined when
both are positive).

Published frame ``wing`` (REP-103: x forward, y left, z up) is the model
frame turned 180° about z: ``F_x,wing = −F_x,model`` (thrust positive),
``F_y,wing = 0``, ``F_z,wing = F_z,model`` (lift positive).  Its y axis points
out of the page when the stream runs left to right, so a nose-up moment is a
clockwise turn there: ``τ_y,wing = −M`` (``τ_x = τ_z = 0``).
"""

from __future__ import annotations

from typing import Tuple, TypeVar

import math

import numpy as np

Number = TypeVar('Number', float, np.ndarray)


def _numeric(value):
    return value if isinstance(value, (float, np.ndarray)) else np.asarray(value, dtype=float)


def thrust_coefficient(fx_hat: Number) -> Number:
    """Thrust coefficient ``Ct = −Cx = −2 F̂x`` (eqs. 2.46–2.47, section 4.1), nondimensional.

    A float stays a float, anything else becomes a float array.
    """
    return -2.0 * _numeric(fx_hat)


def vertical_coefficient(fz_hat: Number) -> Number:
    """Vertical-force coefficient ``Cz = 2 F̂z`` (eq. 2.47), nondimensional."""
    return 2.0 * _numeric(fz_hat)


def fx_from_thrust(ct: Number) -> Number:
    """``F̂x = −Ct / 2``, the inverse of :func:`thrust_coefficient`."""
    return -0.5 * _numeric(ct)


def fz_from_vertical(cz: Number) -> Number:
    """``F̂z = Cz / 2``, the inverse of :func:`vertical_coefficient`."""
    return 0.5 * _numeric(cz)


def moment_coefficient(m_hat: Number) -> Number:
    """Pitching-moment coefficient ``C_m = 2 M̂ = M / (½ ρ U∞² c² b)``, nose up positive."""
    return 2.0 * _numeric(m_hat)


def m_from_moment(cm: Number) -> Number:
    """``M̂ = C_m / 2``, the inverse of :func:`moment_coefficient`."""
    return 0.5 * _numeric(cm)


def power_coefficient(fx_hat, fz_hat, m_hat, hdot, thetadot, beta: float = 0.0):
    """Aerodynamic power the wing supplies, ``C_P = −2 (F̂·ṙ_p + M̂ θ̇)`` (nondimensional).

    ``C_P = P / (½ ρ U∞³ c b)``: ``F̂`` the force on the wing (model frame,
    ``F/(ρ U∞² c b)``), ``M̂`` its moment about the pivot (nose up > 0,
    ``M/(ρ U∞² c² b)``), ``ṙ_p = ḣ e_p`` the pivot's velocity with
    ``e_p = (sin β, cos β)`` and ``ḣ = dĥ/dt̂`` [U∞], ``θ̇ = dθ/dt̂`` [U∞/c].
    The air does work ``F·ṙ_p + M θ̇`` on the wing; the wing (its actuators)
    supplies the opposite, positive on average for a flapping wing.  Arrays
    broadcast; the result is a float array.
    """
    fx, fz, m = (np.asarray(a, dtype=float) for a in (fx_hat, fz_hat, m_hat))
    hd, td = np.asarray(hdot, dtype=float), np.asarray(thetadot, dtype=float)
    return -2.0 * (hd * (fx * math.sin(beta) + fz * math.cos(beta)) + m * td)


def propulsive_efficiency(ct_mean: float, cp_mean: float) -> float:
    """Propulsive efficiency ``η = C̄t / C̄_P = T̄ U∞ / P̄`` of period means (nondimensional).

    Defined when the wing makes thrust and costs power (``C̄t > 0`` and
    ``C̄_P > 0``); NaN otherwise.
    """
    ct, cp = float(ct_mean), float(cp_mean)
    return ct / cp if ct > 0.0 and cp > 0.0 else math.nan


def to_wing_frame(fx_model: float, fz_model: float) -> Tuple[float, float, float]:
    """Model-frame force (x downstream, z up) → REP-103 wing frame (x fwd, y left, z up)."""
    return -fx_model, 0.0, fz_model


def torque_to_wing_frame(m_model: float) -> Tuple[float, float, float]:
    """Pitching moment (nose up > 0) → REP-103 wing-frame torque ``(0, −M, 0)`` (module doc)."""
    return 0.0, -m_model, 0.0


class ForceCoefficients:
    """Mixin: ``ct`` and ``cz`` of a result holding ``fx`` and ``fz`` (F̂, model frame)."""

    fx: np.ndarray
    fz: np.ndarray

    @property
    def ct(self) -> np.ndarray:
        """``Ct = −2 F̂x`` (:func:`thrust_coefficient`)."""
        return thrust_coefficient(self.fx)

    @property
    def cz(self) -> np.ndarray:
        """``Cz = 2 F̂z`` (:func:`vertical_coefficient`)."""
        return vertical_coefficient(self.fz)
