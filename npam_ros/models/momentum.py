"""Momentum theory for an actuator disc of any orientation (thesis section 2.4.1).

The swept plunge line of height ``2 h0`` (per unit span) is the actuator
"disc".  Mass, momentum and energy conservation (eqs. 2.67–2.73) give
``v_i∞ = 2 v_i`` and the force **on the airfoil** (eq. 2.74)::

    F = −2 ρ S v_i |U∞ e_x + v_i|,          S = 2 h0 b

so the induced velocity is antiparallel to the mean force: thrust
(``F̄x < 0``) accelerates the flow downstream (``u_i > 0``) and lift
(``F̄z > 0``) pushes it down (``w_i < 0``), which is the root choice stated
after eq. 2.76.  Writing ``v_i = −s n̂`` with ``n̂ = F̄/|F̄|`` and ``s ≥ 0``
reduces the 2×2 system (2.75–2.76) to one quartic in the speed ``s``::

    s² (U² − 2 U n_x s + s²) = (|F| / (2 ρ S))²

whose left side rises monotonically from 0 whenever ``n_x ≤ √(8/9)``.  For
drag-dominated forces (``n_x > √(8/9)``) it has a local maximum at
``s* = (3 n_x − √(9 n_x² − 8)) U / 4``; beyond it the flow state is the
turbulent-wake / vortex-ring regime where momentum theory does not apply
(for axial drag this is ``s* = U/2``: the far wake ``U − 2 s`` would stop).
We take the smallest non-negative root, which is the branch continuously
connected to ``F = 0 → v_i = 0``, and raise :class:`MomentumDomainError`
when that branch does not reach the requested force.

Limits checked by the tests: hover (``U = 0``) gives ``s = √(T / (2 ρ S))``
(eq. 2.27; nondimensionally eq. 2.35 for ``h0 = c``); axial thrust gives
``T̂ = 4 (h0/c) (v̂² + v̂)`` (eq. 2.61 made dimensionless).  Note that the
thesis's eq. 2.62 prints a factor 2 instead of 4; 4 follows from its own
eqs. 2.61, 2.75 and 2.76 with ``S = 2 h0 b``, and is what we use.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from npam_ros.core.validation import check_finite, check_positive, check_range

_SQRT_8_9 = math.sqrt(8.0 / 9.0)


class MomentumDomainError(ValueError):
    """The mean force has no solution on the momentum-theory branch."""


@dataclass(frozen=True)
class InducedVelocity:
    """Induced velocity at the disc, components along x (u) and z (w).

    Nondimensional (units of U∞) when produced by :func:`induced_velocity`;
    in m/s when produced by :func:`solve_disc` with ``u_inf`` in m/s.
    """

    u: float
    w: float

    @property
    def speed(self) -> float:
        """Magnitude ``|v_i|``."""
        return math.hypot(self.u, self.w)


def _quartic(s: float, c2: float, n_x: float, u_inf: float):
    """``p(s) = s⁴ − 2 n_x U s³ + U² s² − c²`` and its derivative."""
    p = ((s - 2.0 * n_x * u_inf) * s + u_inf * u_inf) * s * s - c2
    dp = ((4.0 * s - 6.0 * n_x * u_inf) * s + 2.0 * u_inf * u_inf) * s
    return p, dp


def _bracketed_root(c2: float, n_x: float, u_inf: float, lo: float, hi: float) -> float:
    """Root of the quartic in ``[lo, hi]`` where it rises monotonically (Newton + bisection)."""
    s = hi
    for _ in range(200):
        p, dp = _quartic(s, c2, n_x, u_inf)
        if p > 0.0:
            hi = s
        else:
            lo = s
        step = s - p / dp if dp > 0.0 else 0.5 * (lo + hi)
        new = step if lo < step < hi else 0.5 * (lo + hi)
        if abs(new - s) <= 1e-15 * max(new, 1e-300):
            return new
        s = new
    return s


def _speed_root(c2: float, n_x: float, u_inf: float, guess: float = 0.0) -> float:
    """Smallest non-negative root ``s`` of ``s⁴ − 2 n_x U s³ + U² s² − c² = 0``.

    The quartic is ``g(s)² − c²`` with ``g = s |U e_x − s n|``.  Where ``g``
    rises monotonically (``n_x <= √(8/9)``) a bracketed Newton iteration
    finds the unique positive root.  Otherwise ``g`` rises up to its local
    maximum at ``s_max`` (the turbulent-wake limit): a root there is found
    the same way on ``[0, s_max]`` (exact for any small force, where the
    companion-matrix roots lose it to rounding); beyond the limit the
    companion-matrix roots give the far root (which the caller rejects).
    """
    if c2 == 0.0:
        return 0.0
    c = math.sqrt(c2)
    if n_x <= _SQRT_8_9 or u_inf == 0.0:
        lo, hi = 0.0, guess if guess > 0.0 else c / math.sqrt(u_inf * u_inf + c)
        while _quartic(hi, c2, n_x, u_inf)[0] < 0.0:
            lo, hi = hi, 2.0 * hi
        return _bracketed_root(c2, n_x, u_inf, lo, hi)
    s_max = (3.0 * n_x - math.sqrt(9.0 * n_x * n_x - 8.0)) * u_inf / 4.0
    if _quartic(s_max, c2, n_x, u_inf)[0] >= 0.0:    # a root on the rising branch
        return _bracketed_root(c2, n_x, u_inf, 0.0, s_max)
    roots = np.roots([1.0, -2.0 * n_x * u_inf, u_inf * u_inf, 0.0, -c2])
    real = roots[np.abs(roots.imag) <= 1e-7 * max(1.0, float(np.max(np.abs(roots))))].real
    s = float(np.min(real[real > 0.0]))
    p, dp = _quartic(s, c2, n_x, u_inf)  # one Newton polish step, only if it is sound
    if dp > 0.0:
        polished = s - p / dp  # (at a double root, the turbulent-wake limit, dp -> 0)
        if abs(polished - s) <= 1e-6 * s and abs(_quartic(polished, c2, n_x, u_inf)[0]) < abs(p):
            return polished
    return s


def solve_disc(fx: float, fz: float, disc_height: float, u_inf: float = 1.0,
               rho: float = 1.0, guess: float = 0.0) -> InducedVelocity:
    """Induced velocity of a disc of height ``disc_height`` per unit span (eq. 2.74).

    Parameters are in any consistent unit system: ``fx, fz`` force on the
    airfoil per unit span, ``disc_height = 2 h0``, ``u_inf`` free stream
    along +x (``0`` for hover), ``rho`` density.
    """
    fx = check_finite('mean Fx', fx)
    fz = check_finite('mean Fz', fz)
    height = check_positive('disc height 2*h0', disc_height)
    u_inf = check_range('U_inf', u_inf, 0.0, None)
    rho = check_positive('rho', rho)
    f = math.hypot(fx, fz)
    if f == 0.0:
        return InducedVelocity(0.0, 0.0)
    n_x, n_z = fx / f, fz / f
    c = f / (2.0 * rho * height)
    s = _speed_root(c * c, n_x, u_inf, guess)
    if n_x > _SQRT_8_9 and u_inf > 0.0:
        s_max = (3.0 * n_x - math.sqrt(9.0 * n_x * n_x - 8.0)) * u_inf / 4.0
        g_max = s_max * math.sqrt(max(u_inf ** 2 - 2 * u_inf * n_x * s_max + s_max ** 2, 0.0))
        if s > s_max * (1.0 + 1e-12):
            raise MomentumDomainError(
                f'mean force (Fx, Fz) = ({fx:.6g}, {fz:.6g}) is invalid: allowed |F| <= '
                f'{2 * rho * height * g_max:.6g} for this drag-dominated direction '
                f'(Fx/|F| = {n_x:.4f} > sqrt(8/9)); larger drag puts the disc in the '
                'turbulent-wake state where momentum theory has no solution')
    return InducedVelocity(0.0 - s * n_x, 0.0 - s * n_z)


def induced_velocity(mean_fx: float, mean_fz: float, h0: float,
                     guess: float = 0.0) -> InducedVelocity:
    """Nondimensional induced velocity ``(û_i, ŵ_i)`` from the mean forces (eq. 2.76).

    ``mean_fx, mean_fz`` are ``F̄/(ρ U∞² c)`` per unit span, ``h0`` is
    ``h0/c``; solves ``F̄ = −4 (h0/c) v̂ |e_x + v̂|``.
    """
    return solve_disc(mean_fx, mean_fz, 2.0 * check_positive('h0 (h0/c)', h0), 1.0, 1.0,
                      guess)


def residual(v: InducedVelocity, mean_fx: float, mean_fz: float, h0: float):
    """Residual of eq. 2.76, ``F̄ + 4 (h0/c) v̂ |e_x + v̂|`` (both components)."""
    mag = math.hypot(1.0 + v.u, v.w)
    return (mean_fx + 4.0 * h0 * v.u * mag, mean_fz + 4.0 * h0 * v.w * mag)


def hover_induced_speed(thrust: float, rho: float, area: float) -> float:
    """Hover closed form ``v_i = √(T / (2 ρ S))`` (eq. 2.27), SI units."""
    return math.sqrt(check_range('thrust T [N]', thrust, 0.0, None)
                     / (2.0 * check_positive('rho [kg/m^3]', rho)
                        * check_positive('disc area S [m^2]', area)))


def axial_induced_velocity(thrust_hat: float, h0: float) -> float:
    """Axial-flight closed form: positive root of ``T̂ = 4 (h0/c)(v̂² + v̂)`` (eq. 2.61).

    See the module docstring for the factor 4 (the thesis's eq. 2.62 has 2).
    """
    t = check_range('thrust_hat', thrust_hat, 0.0, None)
    a = check_positive('h0 (h0/c)', h0)
    return 0.5 * (-1.0 + math.sqrt(1.0 + t / a))
