"""SI ⇄ nondimensional conversion, so the ROS layer never does the bookkeeping.

References (thesis section 2.2): chord ``c`` [m], free stream ``U∞`` [m/s],
density ``ρ`` [kg/m³], span ``b`` [m].  Then

* ``t̂ = t U∞ / c``, ``ĥ = h / c``, ``dĥ/dt̂ = ḣ / U∞``, ``dθ/dt̂ = θ̇ c / U∞``;
* ``k = ω c / U∞ = 2π f c / U∞`` (eq. 2.30);
* ``F = F̂ ρ U∞² c b`` [N] (the thesis's ``F̂ = F / (ρ U∞² c)`` per unit span);
* ``M = M̂ ρ U∞² c² b`` [N m] (pitching moment about the pivot, nose up > 0,
  ``M̂ = M / (ρ U∞² c²)`` per unit span; docs/conventions.md);
* ``P = P̂ ρ U∞³ c b`` [W], a power (``P̂ = C_P / 2``).

The pivot (fraction of the chord from the leading edge) is the point whose
plunge is measured and the axis the pitching moment is taken about; NPAM
treats the airfoil as one element, so it changes no force.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from npam_ros.core.kinematics import Kinematics
from npam_ros.core.validation import check_positive, check_range


@dataclass(frozen=True)
class Scale:
    """Physical scale of the wing and flow (SI)."""

    chord: float = 0.03
    span: float = 0.1
    rho: float = 1.2
    u_inf: float = 0.5
    pivot: float = 0.25

    def __post_init__(self):
        """Validate every field, naming it and its allowed range."""
        check_positive('chord [m]', self.chord)
        check_positive('span [m]', self.span)
        check_positive('rho (air density) [kg/m^3]', self.rho)
        check_positive('u_inf (free-stream speed) [m/s]', self.u_inf)
        check_range('pivot (fraction of chord from leading edge)', self.pivot, 0.0, 1.0)

    @property
    def time_unit(self) -> float:
        """Seconds per unit of t̂: ``c / U∞``."""
        return self.chord / self.u_inf

    @property
    def force_unit(self) -> float:
        """Newtons per unit of F̂: ``ρ U∞² c b``."""
        return self.rho * self.u_inf ** 2 * self.chord * self.span

    @property
    def moment_unit(self) -> float:
        """Newton metres per unit of M̂: ``ρ U∞² c² b`` (:attr:`force_unit` × chord)."""
        return self.force_unit * self.chord

    @property
    def power_unit(self) -> float:
        """Watts per unit of nondimensional power ``P̂ = P / (ρ U∞³ c b)``."""
        return self.force_unit * self.u_inf

    def reynolds(self, nu: float = 1.5e-5) -> float:
        """Reynolds number ``U∞ c / ν`` for kinematic viscosity ``nu`` [m²/s]."""
        return self.u_inf * self.chord / check_positive('nu [m^2/s]', nu)

    def t_hat(self, t_s):
        """Nondimensional time from seconds."""
        return np.asarray(t_s, dtype=float) / self.time_unit

    def force_n(self, f_hat):
        """Force in N from nondimensional force."""
        return np.asarray(f_hat, dtype=float) * self.force_unit

    def moment_nm(self, m_hat):
        """Moment in N m from nondimensional moment: ``M = M̂ ρ U∞² c² b``."""
        return np.asarray(m_hat, dtype=float) * self.moment_unit

    def m_hat(self, moment_nm):
        """``M̂ = M / (ρ U∞² c² b)`` from a moment in N m."""
        return np.asarray(moment_nm, dtype=float) / self.moment_unit

    def plunge_hat(self, h_m):
        """``ĥ = h / c``."""
        return np.asarray(h_m, dtype=float) / self.chord

    def plunge_rate_hat(self, hdot_mps):
        """``dĥ/dt̂ = ḣ / U∞``."""
        return np.asarray(hdot_mps, dtype=float) / self.u_inf

    def pitch_rate_hat(self, thetadot_rps):
        """``dθ/dt̂ = θ̇ c / U∞``."""
        return np.asarray(thetadot_rps, dtype=float) * self.time_unit


@dataclass(frozen=True)
class KinematicsSI:
    """Harmonic motion in SI: ``h = h0 sin(ωt)``, ``θ = θm + θ0 sin(ωt + φ)``."""

    h0: float
    frequency: float
    theta_m: float
    theta0: float
    phi: float
    beta: float = 0.0

    def __post_init__(self):
        """Validate the dimensional fields (angles are checked by Kinematics)."""
        check_positive('h0 (plunge amplitude) [m]', self.h0)
        check_positive('frequency [Hz]', self.frequency)

    def to_hat(self, scale: Scale) -> Kinematics:
        """Nondimensional kinematics: ``h0/c`` and ``k = 2π f c / U∞`` (eq. 2.30)."""
        return Kinematics(self.h0 / scale.chord, 2.0 * math.pi * self.frequency * scale.time_unit,
                          self.theta_m, self.theta0, self.phi, self.beta)

    @classmethod
    def from_hat(cls, kin: Kinematics, scale: Scale) -> 'KinematicsSI':
        """Inverse of :meth:`to_hat`."""
        return cls(kin.h0 * scale.chord, kin.k / (2.0 * math.pi * scale.time_unit),
                   kin.theta_m, kin.theta0, kin.phi, kin.beta)
