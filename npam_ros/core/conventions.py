"""Frames, signs and force coefficients: the one definition of each (docs/conventions.md).

Model frame (the thesis's, chapter 2): x downstream, z up, θ nose up; forces
nondimensional as ``F̂ = F / (ρ U∞² c b)``.  Coefficients (eqs. 2.46–2.47,
section 4.1): ``C = 2 F̂`` with the thrust coefficient ``Ct = −Cx = −2 F̂x``
and the vertical-force coefficient ``Cz = 2 F̂z``.

Published frame ``wing`` (REP-103: x forward, y left, z up) is the model
frame turned 180° about z: ``F_x,wing = −F_x,model`` (thrust positive),
``F_y,wing = 0``, ``F_z,wing = F_z,model`` (lift positive).
"""

from __future__ import annotations

from typing import Tuple, TypeVar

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


def to_wing_frame(fx_model: float, fz_model: float) -> Tuple[float, float, float]:
    """Model-frame force (x downstream, z up) → REP-103 wing frame (x fwd, y left, z up)."""
    return -fx_model, 0.0, fz_model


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
