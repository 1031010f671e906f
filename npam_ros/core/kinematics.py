"""Plunge and pitch kinematics of the airfoil, nondimensional.

References: chord ``c``, free-stream speed ``U∞`` (so time ``t̂ = t U∞ / c``);
angles in radians.  Thesis equations 2.29–2.33 and 3.1–3.2:

* plunge  ``ĥ(t̂) = (h0/c) sin(k t̂)``                      (2.32, 3.2)
* rate    ``dĥ/dt̂ = k (h0/c) cos(k t̂)``                    (2.33)
* pitch   ``θ(t̂) = θm + θ0 sin(k t̂ + φ)``  (nose up > 0)     (3.1)

The plunge is along the stroke direction ``e_p = (sin β, cos β)`` in the
(x downstream, z up) frame; ``β = 0`` (the thesis's database) is a vertical
stroke.  Time origin: ``t̂ = 0`` is mid-stroke going up (ĥ = 0, dĥ/dt̂ > 0).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from npam_ros.core.validation import check_finite, check_positive, check_range


def check_angles_deg(theta_m_deg: float, theta0_deg: float, phi_deg: float) -> None:
    """Refuse, in degrees and naming the argument, pitch angles outside the motion's ranges.

    θm in (−90°, 90°), θ0 in [0°, 90°), φ finite: the ranges every motion
    checks in radians (eq. 3.1).  InvalidValue (one line) otherwise.
    """
    check_range('theta_m_deg (mean pitch)', theta_m_deg, -90.0, 90.0, True, True, ' deg')
    check_range('theta0_deg (pitch amplitude)', theta0_deg, 0.0, 90.0, False, True, ' deg')
    check_finite('phi_deg (pitch phase)', phi_deg)


@dataclass(frozen=True)
class Kinematics:
    """Harmonic plunge-and-pitch motion (nondimensional, angles in rad).

    Attributes
    ----------
    h0: plunge semi-amplitude over chord, ``h0/c`` (> 0).
    k: reduced frequency ``k = 2π f c / U∞`` (> 0).
    theta_m: mean pitch angle θm [rad], in (-π/2, π/2).
    theta0: pitch amplitude θ0 [rad], in [0, π/2).
    phi: phase of pitch ahead of plunge φ [rad].
    beta: stroke-plane tilt β [rad] from vertical toward +x, in (-π/2, π/2).
    """

    h0: float = 1.0
    k: float = 1.41
    theta_m: float = 0.0
    theta0: float = math.radians(30.0)
    phi: float = math.radians(90.0)
    beta: float = 0.0

    def __post_init__(self):
        """Validate every field; raise ValueError naming it."""
        check_positive('h0 (plunge amplitude h0/c)', self.h0)
        check_positive('k (reduced frequency)', self.k)
        check_range('theta_m (mean pitch) [rad]', self.theta_m, -math.pi / 2, math.pi / 2,
                    True, True)
        check_range('theta0 (pitch amplitude) [rad]', self.theta0, 0.0, math.pi / 2,
                    False, True)
        check_finite('phi (pitch phase) [rad]', self.phi)
        check_range('beta (stroke-plane tilt) [rad]', self.beta, -math.pi / 2, math.pi / 2,
                    True, True)

    @classmethod
    def from_degrees(cls, h0: float = 1.0, k: float = 1.41, theta_m_deg: float = 0.0,
                     theta0_deg: float = 30.0, phi_deg: float = 90.0,
                     beta_deg: float = 0.0) -> 'Kinematics':
        """Build from angles in degrees (the thesis's table 3.1 units).

        An angle out of range is refused in degrees, naming the argument.
        """
        check_angles_deg(theta_m_deg, theta0_deg, phi_deg)
        check_range('beta_deg (stroke-plane tilt)', beta_deg, -90.0, 90.0, True, True, ' deg')
        return cls(h0=h0, k=k, theta_m=math.radians(theta_m_deg),
                   theta0=math.radians(theta0_deg), phi=math.radians(phi_deg),
                   beta=math.radians(beta_deg))

    @property
    def period(self) -> float:
        """Nondimensional period ``T̂ = 2π / k``."""
        return 2.0 * math.pi / self.k

    def plunge(self, t):
        """Plunge displacement ``ĥ = (h0/c) sin(k t̂)`` (eq. 2.32)."""
        return self.h0 * np.sin(self.k * np.asarray(t, dtype=float))

    def plunge_rate(self, t):
        """Plunge velocity ``dĥ/dt̂ = k (h0/c) cos(k t̂)`` in units of U∞ (eq. 2.33)."""
        return self.k * self.h0 * np.cos(self.k * np.asarray(t, dtype=float))

    def plunge_accel(self, t):
        """Plunge acceleration ``d²ĥ/dt̂² = -k² (h0/c) sin(k t̂)`` in U∞²/c."""
        return -self.k ** 2 * self.h0 * np.sin(self.k * np.asarray(t, dtype=float))

    def pitch(self, t):
        """Pitch angle ``θ = θm + θ0 sin(k t̂ + φ)`` [rad] (eq. 3.1)."""
        return self.theta_m + self.theta0 * np.sin(self.k * np.asarray(t, dtype=float)
                                                   + self.phi)

    def pitch_rate(self, t):
        """Pitch rate ``dθ/dt̂ = k θ0 cos(k t̂ + φ)`` [rad per unit t̂]."""
        return self.k * self.theta0 * np.cos(self.k * np.asarray(t, dtype=float) + self.phi)

    def pitch_accel(self, t):
        """Pitch acceleration ``d²θ/dt̂² = -k² θ0 sin(k t̂ + φ)``."""
        return -self.k ** 2 * self.theta0 * np.sin(self.k * np.asarray(t, dtype=float)
                                                   + self.phi)

    def period_samples(self, n: int = 2000) -> np.ndarray:
        """``n`` uniformly spaced times over one period, endpoint excluded.

        With the endpoint excluded the plain sample mean is the exact
        trapezoidal period mean of a periodic signal.
        """
        if int(n) < 8:
            raise ValueError(f'n (samples per period) = {n} is invalid: allowed [8, inf)')
        return np.arange(int(n)) * (self.period / int(n))
