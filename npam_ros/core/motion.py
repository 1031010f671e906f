"""Plunge-and-pitch motions that need not repeat: ramps between settings and tables.

Everything is nondimensional as in :mod:`npam_ros.core.kinematics`: time
``t̂ = t U∞ / c``, plunge ``ĥ = h / c`` along the stroke direction
``e_p = (sin β, cos β)``, pitch θ in rad (nose up > 0), rates per unit t̂.

A *motion* is anything with the six vectorised functions of time of
:class:`~npam_ros.core.kinematics.Kinematics` — ``plunge``, ``plunge_rate``,
``plunge_accel``, ``pitch``, ``pitch_rate``, ``pitch_accel`` — plus the
stroke-plane tilt ``beta`` [rad] and a reference ``period`` T̂ (the time
scale time steps are sized from).  :class:`Motion` states that protocol, so
a :class:`Kinematics` is a motion and code written for motions (the vortex
model's ``simulate``, the OpenFOAM case writer) takes either.

Two non-harmonic motions:

* :class:`Ramp` — the harmonic law of thesis eqs. 2.32 and 3.1 with its five
  parameters (k, h0, θ0, θm, φ) blended smoothly from one :class:`Setting`
  to another over ``[t̂_a, t̂_b]``, phase-continuous: with the phase
  ``ψ(t̂) = ∫₀^t̂ k(s) ds``

  * ``ĥ(t̂) = h0(t̂) sin ψ(t̂)``                        (eq. 2.32 with ``k t̂ → ψ``)
  * ``θ(t̂) = θm(t̂) + θ0(t̂) sin(ψ(t̂) + φ(t̂))``       (eq. 3.1 with ``k t̂ → ψ``)

  and every derivative analytic, the terms of the changing parameters
  included.  A setting with zero amplitudes is the wing at rest at θm, so a
  start from rest and a stop are ramps too.
* :class:`TableMotion` — samples ``(t̂, ĥ, θ)`` through a not-a-knot cubic
  spline, the derivatives those of the spline.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Dict, Optional, Protocol, Tuple, Union, runtime_checkable

import numpy as np

from npam_ros.core.kinematics import check_angles_deg, Kinematics
from npam_ros.core.validation import (InvalidValue, check_array, check_finite, check_positive,
                                      check_range)

MOTION_FUNCTIONS = ('plunge', 'plunge_rate', 'plunge_accel', 'pitch', 'pitch_rate',
                    'pitch_accel')
"""The vectorised functions of t̂ every motion has (those of :class:`Kinematics`)."""


@runtime_checkable
class Motion(Protocol):
    """A plunge-and-pitch motion (nondimensional; :class:`Kinematics` is one).

    Attributes
    ----------
    beta : float
        Stroke-plane tilt β [rad] from vertical toward +x; the plunge is
        along ``e_p = (sin β, cos β)``.
    period : float
        Reference period T̂ [c/U∞]: the harmonic period, or for a maneuver
        that of its initial setting; time steps are sized from it.

    The six functions take an array of times t̂ and return arrays of its
    shape: ``plunge`` ĥ = h/c, ``plunge_rate`` dĥ/dt̂ [U∞],
    ``plunge_accel`` d²ĥ/dt̂² [U∞²/c], ``pitch`` θ [rad], ``pitch_rate``
    dθ/dt̂ [rad per c/U∞], ``pitch_accel`` d²θ/dt̂² [rad per (c/U∞)²].
    """

    beta: float

    @property
    def period(self) -> float:
        """Reference period T̂ [c/U∞]."""

    def plunge(self, t):
        """Plunge ĥ = h/c at times ``t`` [c/U∞]."""

    def plunge_rate(self, t):
        """Plunge velocity dĥ/dt̂ [U∞]."""

    def plunge_accel(self, t):
        """Plunge acceleration d²ĥ/dt̂² [U∞²/c]."""

    def pitch(self, t):
        """Pitch θ [rad], nose up."""

    def pitch_rate(self, t):
        """Pitch rate dθ/dt̂ [rad per c/U∞]."""

    def pitch_accel(self, t):
        """Pitch acceleration d²θ/dt̂² [rad per (c/U∞)²]."""


def check_motion(name: str, motion) -> Motion:
    """Return ``motion`` if it has the :class:`Motion` attributes, else raise InvalidValue.

    The message names ``name`` and the first missing attribute.
    """
    for attr in MOTION_FUNCTIONS + ('beta', 'period'):
        if not hasattr(motion, attr) or (attr in MOTION_FUNCTIONS
                                         and not callable(getattr(motion, attr))):
            raise InvalidValue(name, f'{name} = {type(motion).__name__} is invalid: allowed a '
                                     f'motion (Kinematics, Ramp, TableMotion; it lacks {attr})')
    return motion


# ---------------------------------------------------------------------------
# Settings and ramps

@dataclass(frozen=True)
class Setting:
    """The five parameters of the harmonic law (eqs. 2.32, 3.1), amplitudes may be zero.

    Attributes
    ----------
    k : float
        Reduced frequency ``k = 2π f c / U∞`` (> 0); at rest it only runs
        the phase clock.
    h0 : float
        Plunge semi-amplitude h0/c (≥ 0).
    theta_m : float
        Mean pitch θm [rad], in (-π/2, π/2).
    theta0 : float
        Pitch amplitude θ0 [rad], in [0, π/2).
    phi : float
        Phase φ [rad] of the pitch ahead of the plunge.

    ``h0 = θ0 = 0`` is the wing at rest at incidence θm.
    """

    k: float
    h0: float
    theta_m: float
    theta0: float
    phi: float

    def __post_init__(self):
        """Validate every field; raise InvalidValue naming it."""
        check_positive('k (reduced frequency)', self.k)
        check_range('h0 (plunge amplitude h0/c)', self.h0, 0.0, None)
        check_range('theta_m (mean pitch) [rad]', self.theta_m, -math.pi / 2, math.pi / 2,
                    True, True)
        check_range('theta0 (pitch amplitude) [rad]', self.theta0, 0.0, math.pi / 2,
                    False, True)
        check_finite('phi (pitch phase) [rad]', self.phi)

    @classmethod
    def of(cls, kin: Kinematics) -> 'Setting':
        """The setting of a harmonic :class:`Kinematics` (β is not a setting)."""
        return cls(kin.k, kin.h0, kin.theta_m, kin.theta0, kin.phi)

    @classmethod
    def rest(cls, kin: Union[Kinematics, 'Setting']) -> 'Setting':
        """At rest at ``kin``'s mean pitch: amplitudes 0, k and φ kept (the phase clock)."""
        return cls(kin.k, 0.0, kin.theta_m, 0.0, kin.phi)

    @classmethod
    def from_degrees(cls, h0: float = 1.0, k: float = 1.41, theta_m_deg: float = 0.0,
                     theta0_deg: float = 30.0, phi_deg: float = 90.0) -> 'Setting':
        """Build from angles in degrees (the thesis's table 3.1 units); refused in degrees."""
        check_angles_deg(theta_m_deg, theta0_deg, phi_deg)
        return cls(k, h0, math.radians(theta_m_deg), math.radians(theta0_deg),
                   math.radians(phi_deg))

    @property
    def at_rest(self) -> bool:
        """True when both amplitudes are zero."""
        return self.h0 == 0.0 and self.theta0 == 0.0

    def kinematics(self, beta: float = 0.0) -> Kinematics:
        """The harmonic :class:`Kinematics` of this setting (``h0`` must be > 0)."""
        return Kinematics(h0=self.h0, k=self.k, theta_m=self.theta_m, theta0=self.theta0,
                          phi=self.phi, beta=beta)

    def to_dict(self) -> Dict[str, float]:
        """JSON-able form, angles in degrees (the force-history metadata's units)."""
        return {'k': self.k, 'h0': self.h0, 'theta_m_deg': math.degrees(self.theta_m),
                'theta0_deg': math.degrees(self.theta0), 'phi_deg': math.degrees(self.phi)}

    @classmethod
    def from_dict(cls, d: Dict[str, float]) -> 'Setting':
        """Inverse of :meth:`to_dict`."""
        return cls.from_degrees(h0=float(d['h0']), k=float(d['k']),
                                theta_m_deg=float(d['theta_m_deg']),
                                theta0_deg=float(d['theta0_deg']), phi_deg=float(d['phi_deg']))


_PARAMS = ('k', 'h0', 'theta_m', 'theta0', 'phi')

BLEND_ORDERS = (1, 2)
"""Continuity of the blend: 1 → C¹ (cubic smoothstep), 2 → C² (quintic smoothstep)."""


def blend(tau, order: int = 2) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Smoothstep ``s(τ)`` and its derivatives ``s'``, ``s''`` and integral ``S = ∫₀^τ s``.

    ``s`` rises from 0 at τ ≤ 0 to 1 at τ ≥ 1; ``order`` 1 is
    ``3τ² − 2τ³`` (s' continuous), order 2 is ``10τ³ − 15τ⁴ + 6τ⁵`` (s''
    continuous too).  Both are symmetric, so ``S(1) = ½``; beyond τ = 1,
    ``S = ½ + (τ − 1)``.  Dimensionless; derivatives per unit τ.
    """
    tau = np.asarray(tau, dtype=float)
    u = np.clip(tau, 0.0, 1.0)
    if order == 1:
        s = u * u * (3.0 - 2.0 * u)
        ds = 6.0 * u * (1.0 - u)
        d2s = 6.0 - 12.0 * u
        big_s = u ** 3 - 0.5 * u ** 4
    elif order == 2:
        s = u ** 3 * (10.0 - 15.0 * u + 6.0 * u * u)
        ds = 30.0 * u * u * (1.0 - u) ** 2
        d2s = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u)
        big_s = u ** 4 * (2.5 - 3.0 * u + u * u)
    else:
        raise InvalidValue('order (blend continuity)', f'order (blend continuity) = {order!r} '
                           f'is invalid: allowed one of {BLEND_ORDERS}')
    inside = (tau > 0.0) & (tau < 1.0)
    d2s = np.where(inside, d2s, 0.0)
    big_s = big_s + np.maximum(tau - 1.0, 0.0)
    return s, ds, d2s, big_s


def _setting(name: str, value) -> Setting:
    if isinstance(value, Setting):
        return value
    if isinstance(value, Kinematics):
        return Setting.of(value)
    raise InvalidValue(name, f'{name} = {type(value).__name__} is invalid: allowed a Setting '
                             'or a Kinematics')


@dataclass(frozen=True)
class Ramp:
    """Phase-continuous smooth change of (k, h0, θ0, θm, φ) between two settings.

    Each parameter ``p`` is ``p_a + (p_b − p_a) s((t̂ − t̂_a)/(t̂_b − t̂_a))``
    with the smoothstep ``s`` of :func:`blend` (constant before ``t̂_a`` and
    after ``t̂_b``); the phase is ``ψ = ∫₀^t̂ k dt̂ = k_a t̂ + Δk D S(τ)``,
    ``D = t̂_b − t̂_a``, so that ``ĥ = h0(t̂) sin ψ`` and
    ``θ = θm(t̂) + θ0(t̂) sin(ψ + φ(t̂))`` (eqs. 2.32 and 3.1 with ``k t̂ → ψ``).
    Before ``t̂_a`` the motion is the start setting's harmonic motion; after
    ``t̂_b`` it is the end setting's, shifted in time by
    :attr:`end_time_shift`.

    Attributes
    ----------
    start, end : Setting or Kinematics
        The settings before ``t_a`` and after ``t_b`` (a Kinematics is
        taken as its setting; its β becomes the ramp's when ``beta`` is
        None).
    t_a, t_b : float
        Start (≥ 0) and end (> t_a) of the change [c/U∞].
    order : int
        Continuity of the blend (:data:`BLEND_ORDERS`): 2 keeps the
        accelerations continuous, 1 only the rates.
    beta : float or None
        Stroke-plane tilt β [rad], in (-π/2, π/2); None: that of a
        Kinematics given as ``start`` or ``end``, else 0.
    """

    start: Union[Setting, Kinematics]
    end: Union[Setting, Kinematics]
    t_a: float
    t_b: float
    order: int = 2
    beta: Optional[float] = None
    _delta: Dict[str, float] = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        """Validate; turn Kinematics into settings; raise InvalidValue naming the field."""
        betas = [v.beta for v in (self.start, self.end) if isinstance(v, Kinematics)]
        if self.beta is None:
            beta = betas[0] if betas else 0.0
            if len(betas) == 2 and betas[0] != betas[1]:
                raise InvalidValue('end.beta (stroke-plane tilt) [rad]',
                                   f'end.beta (stroke-plane tilt) [rad] = {betas[1]:.6g} is '
                                   f'invalid: allowed {betas[0]:.6g} (the start\'s; the stroke '
                                   'plane does not ramp)')
        else:
            beta = self.beta
        object.__setattr__(self, 'beta', check_range('beta (stroke-plane tilt) [rad]', beta,
                                                     -math.pi / 2, math.pi / 2, True, True))
        object.__setattr__(self, 'start', _setting('start', self.start))
        object.__setattr__(self, 'end', _setting('end', self.end))
        check_range('t_a (ramp start) [c/U_inf]', self.t_a, 0.0, None)
        check_range('t_b (ramp end) [c/U_inf]', self.t_b, float(self.t_a), None, low_open=True)
        if self.order not in BLEND_ORDERS:
            raise InvalidValue('order (blend continuity)', f'order (blend continuity) = '
                               f'{self.order!r} is invalid: allowed one of {BLEND_ORDERS}')
        object.__setattr__(self, 't_a', float(self.t_a))
        object.__setattr__(self, 't_b', float(self.t_b))
        object.__setattr__(self, '_delta', {p: getattr(self.end, p) - getattr(self.start, p)
                                            for p in _PARAMS})

    # -- construction helpers ------------------------------------------------

    @classmethod
    def stroke_aligned(cls, start, end, strokes_before: float, strokes_ramp: float,
                       order: int = 2, beta: Optional[float] = None) -> 'Ramp':
        """The change starts after ``strokes_before`` strokes and lasts ``strokes_ramp``.

        ``t̂_a = strokes_before · 2π/k_a``; the symmetric blend advances the
        phase by ``D (k_a + k_b)/2`` during the change, so
        ``D = 4π strokes_ramp / (k_a + k_b)`` makes ψ(t̂_b) =
        2π (strokes_before + strokes_ramp): whole strokes stay whole.
        """
        a, b = _setting('start', start), _setting('end', end)
        n_a = check_range('strokes_before', strokes_before, 0.0, None)
        n_r = check_positive('strokes_ramp', strokes_ramp)
        t_a = n_a * 2.0 * math.pi / a.k
        ramp = cls(start, end, t_a, t_a + 4.0 * math.pi * n_r / (a.k + b.k), order, beta)
        return ramp

    @classmethod
    def from_rest(cls, kin: Kinematics, t_a: float, t_b: float, order: int = 2) -> 'Ramp':
        """Start from rest at θm: both amplitudes rise from 0 to ``kin``'s over [t̂_a, t̂_b]."""
        return cls(Setting.rest(kin), kin, t_a, t_b, order, kin.beta)

    @classmethod
    def to_rest(cls, kin: Kinematics, t_a: float, t_b: float, order: int = 2) -> 'Ramp':
        """Stop: both amplitudes fall from ``kin``'s to 0 over [t̂_a, t̂_b], θm held."""
        return cls(kin, Setting.rest(kin), t_a, t_b, order, kin.beta)

    # -- the parameters and the phase ---------------------------------------

    @property
    def period(self) -> float:
        """Reference period ``T̂ = 2π / k_a`` [c/U∞] (the start setting's)."""
        return 2.0 * math.pi / self.start.k

    @property
    def duration(self) -> float:
        """Length of the change ``D = t̂_b − t̂_a`` [c/U∞]."""
        return self.t_b - self.t_a

    def _tau(self, t):
        return (np.asarray(t, dtype=float) - self.t_a) / self.duration

    def parameter(self, name: str, t, derivative: int = 0) -> np.ndarray:
        """One parameter of the law at ``t``, or its 1st/2nd time derivative.

        ``name`` in ``k, h0, theta_m, theta0, phi`` (units of :class:`Setting`;
        derivatives per unit t̂).
        """
        if name not in _PARAMS:
            raise InvalidValue('name', f'name = {name!r} is invalid: allowed one of {_PARAMS}')
        s, ds, d2s, _ = blend(self._tau(t), self.order)
        dp, d = self._delta[name], self.duration
        if derivative == 0:
            return getattr(self.start, name) + dp * s
        if derivative == 1:
            return dp * ds / d
        if derivative == 2:
            return dp * d2s / (d * d)
        raise InvalidValue('derivative', f'derivative = {derivative!r} is invalid: allowed '
                                         '0, 1 or 2')

    def setting(self, t: float) -> Setting:
        """The instantaneous setting at one time ``t`` [c/U∞]."""
        return Setting(*(float(self.parameter(p, t)) for p in _PARAMS))

    def phase(self, t) -> np.ndarray:
        """Phase ``ψ = ∫₀^t̂ k dt̂ = k_a t̂ + Δk D S(τ)`` [rad]; ψ/2π counts strokes."""
        t = np.asarray(t, dtype=float)
        _, _, _, big_s = blend(self._tau(t), self.order)
        return self.start.k * t + self._delta['k'] * self.duration * big_s

    def time_at_phase(self, psi) -> np.ndarray:
        """Inverse of :meth:`phase` (ψ is increasing: k > 0 throughout) [c/U∞]."""
        psi = np.asarray(psi, dtype=float)
        psi_a, psi_b = self.start.k * self.t_a, float(self.phase(self.t_b))
        t = np.where(psi <= psi_a, psi / self.start.k,
                     self.t_b + (psi - psi_b) / self.end.k)
        inside = (psi > psi_a) & (psi < psi_b)
        if np.any(inside):
            lo = np.full(psi.shape, self.t_a)
            hi = np.full(psi.shape, self.t_b)
            for _ in range(64):                    # bisection: 2^-64 of D
                mid = 0.5 * (lo + hi)
                below = self.phase(mid) < psi
                lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
            t = np.where(inside, 0.5 * (lo + hi), t)
        return t

    @property
    def end_time_shift(self) -> float:
        """``t̂_s`` with ``ψ = k_b (t̂ − t̂_s)`` after the change [c/U∞].

        For ``t̂ ≥ t̂_b`` the ramp equals ``end.kinematics()`` evaluated at
        ``t̂ − t̂_s``.
        """
        return self.t_b - float(self.phase(self.t_b)) / self.end.k

    # -- the motion ----------------------------------------------------------

    def _terms(self, t):
        t = np.asarray(t, dtype=float)
        p = {n: [self.parameter(n, t, d) for d in (0, 1, 2)] for n in _PARAMS}
        return self.phase(t), p

    def plunge(self, t):
        """Plunge ``ĥ = h0(t̂) sin ψ`` (eq. 2.32 with ``k t̂ → ψ``), in chords."""
        return self.parameter('h0', t) * np.sin(self.phase(t))

    def plunge_rate(self, t):
        """``dĥ/dt̂ = h0' sin ψ + h0 k cos ψ`` in units of U∞."""
        psi, p = self._terms(t)
        (h0, dh0, _), (k, _, _) = p['h0'], p['k']
        return dh0 * np.sin(psi) + h0 * k * np.cos(psi)

    def plunge_accel(self, t):
        """``d²ĥ/dt̂² = h0'' sin ψ + (2 h0' k + h0 k') cos ψ − h0 k² sin ψ`` in U∞²/c."""
        psi, p = self._terms(t)
        (h0, dh0, d2h0), (k, dk, _) = p['h0'], p['k']
        return ((d2h0 - h0 * k * k) * np.sin(psi)
                + (2.0 * dh0 * k + h0 * dk) * np.cos(psi))

    def pitch(self, t):
        """Pitch ``θ = θm(t̂) + θ0(t̂) sin(ψ + φ(t̂))`` [rad] (eq. 3.1 with ``k t̂ → ψ``)."""
        psi, p = self._terms(t)
        return p['theta_m'][0] + p['theta0'][0] * np.sin(psi + p['phi'][0])

    def pitch_rate(self, t):
        """``dθ/dt̂ = θm' + θ0' sin χ + θ0 χ' cos χ``, ``χ = ψ + φ``, ``χ' = k + φ'``."""
        psi, p = self._terms(t)
        chi = psi + p['phi'][0]
        dchi = p['k'][0] + p['phi'][1]
        th0, dth0, _ = p['theta0']
        return p['theta_m'][1] + dth0 * np.sin(chi) + th0 * dchi * np.cos(chi)

    def pitch_accel(self, t):
        """``d²θ/dt̂² = θm'' + (θ0'' − θ0 χ'²) sin χ + (2 θ0' χ' + θ0 χ'') cos χ``."""
        psi, p = self._terms(t)
        chi = psi + p['phi'][0]
        dchi = p['k'][0] + p['phi'][1]
        d2chi = p['k'][1] + p['phi'][2]
        th0, dth0, d2th0 = p['theta0']
        return (p['theta_m'][2] + (d2th0 - th0 * dchi * dchi) * np.sin(chi)
                + (2.0 * dth0 * dchi + th0 * d2chi) * np.cos(chi))

    # -- description ---------------------------------------------------------

    def to_dict(self) -> Dict[str, object]:
        """JSON-able description (angles in degrees); :func:`motion_from_dict` inverts it."""
        return {'type': 'ramp', 'start': self.start.to_dict(), 'end': self.end.to_dict(),
                't_a': self.t_a, 't_b': self.t_b, 'order': self.order,
                'beta_deg': math.degrees(self.beta)}


# ---------------------------------------------------------------------------
# Tables

def _spline_slopes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Slopes at the knots of the not-a-knot cubic spline through ``(x, y)`` (columns of y).

    The tridiagonal system of the C² conditions (the not-a-knot end rows
    keep it tridiagonal) solved by the Thomas algorithm; ``len(x) ≥ 4``.
    """
    n = x.size
    dx = np.diff(x)
    m = np.diff(y, axis=0) / dx[:, None]
    lower, diag, upper = np.zeros(n), np.zeros(n), np.zeros(n)
    rhs = np.zeros_like(y)
    diag[1:-1] = 2.0 * (dx[:-1] + dx[1:])
    lower[1:-1] = dx[1:]
    upper[1:-1] = dx[:-1]
    rhs[1:-1] = 3.0 * (dx[1:, None] * m[:-1] + dx[:-1, None] * m[1:])
    d0, d1 = x[2] - x[0], x[-1] - x[-3]
    diag[0], upper[0] = dx[1], d0
    rhs[0] = ((dx[0] + 2.0 * d0) * dx[1] * m[0] + dx[0] ** 2 * m[1]) / d0
    diag[-1], lower[-1] = dx[-2], d1
    rhs[-1] = (dx[-1] ** 2 * m[-2] + (2.0 * d1 + dx[-1]) * dx[-2] * m[-1]) / d1
    c, d = np.zeros(n), np.zeros_like(y)
    c[0], d[0] = upper[0] / diag[0], rhs[0] / diag[0]
    for i in range(1, n):
        den = diag[i] - lower[i] * c[i - 1]
        c[i] = upper[i] / den
        d[i] = (rhs[i] - lower[i] * d[i - 1]) / den
    s = np.zeros_like(y)
    s[-1] = d[-1]
    for i in range(n - 2, -1, -1):
        s[i] = d[i] - c[i] * s[i + 1]
    return s


def hermite(t0: float, y0: float, v0: float, t1: float, y1: float, v1: float,
            t: float) -> Tuple[float, float]:
    """``(y, dy/dt)`` at ``t`` of the cubic Hermite interpolant of two samples (value and rate).

    The cubic through ``(t0, y0)`` and ``(t1, y1)`` with slopes ``v0``, ``v1``
    there (de Boor 2001, ch. IV): ``y = h00 y0 + h10 Δ v0 + h01 y1 + h11 Δ v1``
    with ``Δ = t1 − t0``, ``τ = (t − t0)/Δ`` and the Hermite basis
    ``h00 = 2τ³ − 3τ² + 1``, ``h10 = τ³ − 2τ² + τ``, ``h01 = −2τ³ + 3τ²``,
    ``h11 = τ³ − τ²``.  Exact for a cubic; for a harmonic motion sampled
    ``n`` times a period the error is ``O(n⁻⁴)``.  Any units (``v`` in y per t).
    """
    d = t1 - t0
    u = (t - t0) / d
    u2 = u * u
    u3 = u2 * u
    y = ((2.0 * u3 - 3.0 * u2 + 1.0) * y0 + (u3 - 2.0 * u2 + u) * d * v0
         + (3.0 * u2 - 2.0 * u3) * y1 + (u3 - u2) * d * v1)
    v = ((6.0 * u2 - 6.0 * u) * (y0 - y1) / d + (3.0 * u2 - 4.0 * u + 1.0) * v0
         + (3.0 * u2 - 2.0 * u) * v1)
    return y, v


def upward_crossing_period(t, h) -> Optional[float]:
    """Mean spacing of the upward zero crossings of ``h − mean(h)`` (units of t); None if < 2.

    Each crossing is placed by linear interpolation between the samples
    around it.
    """
    t, h = np.asarray(t, dtype=float), np.asarray(h, dtype=float)
    h = h - np.mean(h)
    i = np.flatnonzero((h[:-1] <= 0.0) & (h[1:] > 0.0))
    if i.size < 2:
        return None
    tz = t[i] - h[i] * (t[i + 1] - t[i]) / (h[i + 1] - h[i])
    return float(np.mean(np.diff(tz)))


@dataclass(frozen=True, eq=False)
class TableMotion:
    """A motion given as samples ``(t̂, ĥ, θ)``, interpolated by not-a-knot cubic splines.

    Between samples ``ĥ`` and θ are the cubic splines through them (C²);
    rates and accelerations are the spline's own derivatives.  Defined on
    ``[t[0], t[-1]]`` only: evaluating outside raises InvalidValue.

    Attributes
    ----------
    t : array
        Sample times t̂ [c/U∞], strictly increasing, at least 4.
    h : array
        Plunge ĥ = h/c at those times.
    theta : array
        Pitch θ [rad], nose up, in (-π/2, π/2).
    period : float or None
        Reference period T̂ [c/U∞]; None: the mean spacing of the upward
        zero crossings of ``ĥ − mean(ĥ)`` (at least two needed).
    beta : float
        Stroke-plane tilt β [rad], in (-π/2, π/2).
    """

    t: np.ndarray
    h: np.ndarray
    theta: np.ndarray
    period: Optional[float] = None
    beta: float = 0.0
    _slopes: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        """Validate the samples and fit the splines; raise InvalidValue naming the field."""
        t = check_array('t (table times t_hat)', self.t, min_len=4).copy()
        bad = np.flatnonzero(np.diff(t) <= 0.0)
        if bad.size:
            i = int(bad[0]) + 1
            raise InvalidValue('t (table times t_hat)',
                               f't (table times t_hat)[{i}] = {t[i]:.9g} is invalid: allowed '
                               f'> t[{i - 1}] = {t[i - 1]:.9g} (strictly increasing)')
        h = check_array('h (table plunge h/c)', self.h, min_len=4).copy()
        theta = check_array('theta (table pitch) [rad]', self.theta, min_len=4).copy()
        for name, arr in (('h (table plunge h/c)', h), ('theta (table pitch) [rad]', theta)):
            if arr.size != t.size:
                raise InvalidValue(name, f'{name} has {arr.size} samples: allowed {t.size} '
                                         '(the length of t)')
        worst = float(np.max(np.abs(theta)))
        if worst >= math.pi / 2:
            raise InvalidValue('theta (table pitch) [rad]',
                               f'theta (table pitch) [rad] max |theta| = {worst:.6g} is invalid: '
                               'allowed (-1.5708, 1.5708) (degrees given?)')
        period = self.period
        if period is None:
            period = upward_crossing_period(t, h)
            if period is None:
                raise InvalidValue('period (reference period) [c/U_inf]',
                                   'period (reference period) [c/U_inf] = None is invalid: '
                                   'allowed a positive number (the plunge has fewer than two '
                                   'upward crossings to estimate it from)')
        object.__setattr__(self, 'period', check_positive('period (reference period) '
                                                          '[c/U_inf]', period))
        object.__setattr__(self, 'beta', check_range('beta (stroke-plane tilt) [rad]',
                                                     self.beta, -math.pi / 2, math.pi / 2,
                                                     True, True))
        for name, arr in (('t', t), ('h', h), ('theta', theta)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, '_slopes', _spline_slopes(t, np.column_stack([h, theta])))

    @classmethod
    def sample(cls, motion: Motion, t, period: Optional[float] = None) -> 'TableMotion':
        """The table of another motion at times ``t`` (its period and β kept by default)."""
        motion = check_motion('motion', motion)
        t = check_array('t (table times t_hat)', t, min_len=4)
        return cls(t, motion.plunge(t), motion.pitch(t),
                   motion.period if period is None else period, motion.beta)

    @property
    def t_start(self) -> float:
        """First table time [c/U∞]."""
        return float(self.t[0])

    @property
    def t_end(self) -> float:
        """Last table time [c/U∞]: the motion is defined up to here."""
        return float(self.t[-1])

    def _eval(self, t, derivative: int, col: int) -> np.ndarray:
        tt = np.asarray(t, dtype=float)
        tol = 1e-9 * max(1.0, abs(self.t_end))
        if tt.size and (np.min(tt) < self.t_start - tol or np.max(tt) > self.t_end + tol
                        or not np.all(np.isfinite(tt))):
            worst = tt.ravel()[np.argmax(np.where(np.isfinite(tt.ravel()),
                                                  np.maximum(self.t_start - tt.ravel(),
                                                             tt.ravel() - self.t_end),
                                                  np.inf))]
            raise InvalidValue('t (time t_hat)', f't (time t_hat) = {worst:.6g} is invalid: '
                                                 f'allowed [{self.t_start:.6g}, '
                                                 f'{self.t_end:.6g}] (the table)')
        tt = np.clip(tt, self.t_start, self.t_end)
        x = self.t
        y = self.h if col == 0 else self.theta
        s = self._slopes[:, col]
        i = np.clip(np.searchsorted(x, tt, side='right') - 1, 0, x.size - 2)
        dx = x[i + 1] - x[i]
        m = (y[i + 1] - y[i]) / dx
        c2 = (3.0 * m - 2.0 * s[i] - s[i + 1]) / dx
        c3 = (s[i] + s[i + 1] - 2.0 * m) / (dx * dx)
        u = tt - x[i]
        if derivative == 0:
            return y[i] + u * (s[i] + u * (c2 + u * c3))
        if derivative == 1:
            return s[i] + u * (2.0 * c2 + 3.0 * c3 * u)
        return 2.0 * c2 + 6.0 * c3 * u

    def plunge(self, t):
        """Plunge ĥ = h/c: the spline through the table."""
        return self._eval(t, 0, 0)

    def plunge_rate(self, t):
        """``dĥ/dt̂`` of the spline, in U∞."""
        return self._eval(t, 1, 0)

    def plunge_accel(self, t):
        """``d²ĥ/dt̂²`` of the spline, in U∞²/c (piecewise linear)."""
        return self._eval(t, 2, 0)

    def pitch(self, t):
        """Pitch θ [rad]: the spline through the table."""
        return self._eval(t, 0, 1)

    def pitch_rate(self, t):
        """``dθ/dt̂`` of the spline [rad per c/U∞]."""
        return self._eval(t, 1, 1)

    def pitch_accel(self, t):
        """``d²θ/dt̂²`` of the spline [rad per (c/U∞)²] (piecewise linear)."""
        return self._eval(t, 2, 1)

    def to_dict(self) -> Dict[str, object]:
        """Short JSON-able description (not the samples): type, size, span, period, β."""
        return {'type': 'table', 'samples': int(self.t.size), 't_start': self.t_start,
                't_end': self.t_end, 'period': self.period, 'beta_deg': math.degrees(self.beta)}


# ---------------------------------------------------------------------------
# Descriptions

def motion_dict(motion: Motion) -> Dict[str, object]:
    """JSON-able description of a motion (a Kinematics as ``{'type': 'harmonic', ...}``)."""
    if isinstance(motion, Kinematics):
        return {'type': 'harmonic', **Setting.of(motion).to_dict(),
                'beta_deg': math.degrees(motion.beta)}
    if hasattr(motion, 'to_dict'):
        return motion.to_dict()
    raise InvalidValue('motion', f'motion = {type(motion).__name__} is invalid: allowed a '
                                 'Kinematics, Ramp or TableMotion')


def motion_from_dict(d: Dict[str, object]) -> Motion:
    """Rebuild a harmonic motion or a ramp from :func:`motion_dict` (a table cannot be)."""
    kind = d.get('type') if isinstance(d, dict) else None
    beta = math.radians(float(d.get('beta_deg', 0.0))) if isinstance(d, dict) else 0.0
    if kind == 'harmonic':
        return Setting.from_dict(d).kinematics(beta)
    if kind == 'ramp':
        return Ramp(Setting.from_dict(d['start']), Setting.from_dict(d['end']),
                    float(d['t_a']), float(d['t_b']), int(d.get('order', 2)), beta)
    raise InvalidValue('motion type', f'motion type = {kind!r} is invalid: allowed '
                                      "'harmonic' or 'ramp' (a table's samples are not in "
                                      'its description)')


def end_of(motion: Motion) -> float:
    """Last time [c/U∞] at which ``motion`` is defined (``inf`` unless it is a table)."""
    return float(getattr(motion, 't_end', math.inf))
