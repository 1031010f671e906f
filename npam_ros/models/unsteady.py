"""Unsteady terms beyond NPAM and the extended model that combines them.

Everything is nondimensional in the convention of ``docs/conventions.md``:
x downstream, z up, nose-up pitch θ [rad], plunge ĥ = h/c up along
``e_p = (sin β, cos β)``, time ``t̂ = t U∞/c``, forces
``F̂ = F/(ρ U∞² c)`` per unit span, ``Ct = −2 F̂x``, ``Cz = 2 F̂z``.  Dots
are derivatives in t̂ (so ``ḣ`` is in U∞, ``θ̇`` in U∞/c, ``ḧ`` in U∞²/c).
The pitch axis (pivot) is at ``x_p`` chords from the leading edge (0.25 in
our OpenFOAM runs, docs/cfd.md).

Airfoil axes (flat plate of chord c):

* ``e_c = (−cos θ, sin θ)`` along the chord towards the leading edge,
* ``e_n = (sin θ, cos θ)`` normal to the chord, up at θ = 0.

A point ξ chords from the leading edge moves with
``ṙ(ξ) = ḣ e_p − (ξ − x_p) θ̇ e_n`` (the trailing edge moves down when the
nose pitches up).

Terms (each one a function of this module; sources in the docstrings):

* :func:`added_mass_force` — non-circulatory force ``−dP/dt`` of the
  flat-plate fluid impulse ``P = m22 v_n e_n`` (large angles);
* :func:`rotational_circulation` — Kramer / rotational circulation
  ``Γ_rot = π c² θ̇ (3/4 − x_p)`` (Sane & Dickinson 2002);
* :func:`theodorsen` / :func:`jones_transfer` / :func:`wagner_jones` /
  :class:`WagnerFilter` / :func:`periodic_filter` — the Wagner lag of the
  circulation (Wagner 1925, Jones 1938/1940, Theodorsen 1935);
* :func:`theodorsen_garrick` — the linear small-amplitude baseline
  (Theodorsen 1935 lift, Garrick 1936 propulsive force with leading-edge
  suction);
* :class:`ExtendedModel` — NPAM's momentum-theory core with the
  quasi-steady circulatory force (NPAM wind axes, or chord-normal as in
  Moriche, Flores & García-Villalba 2017) plus the terms above, each
  switchable by :class:`Terms`, with few global constants
  (:class:`ExtendedConstants`);
* its pitching moment about the pivot ``M̂ = M/(ρ U∞² c²)`` (nose up > 0):
  the non-circulatory moment :func:`noncirculatory_moment` (gain
  ``g_am_moment``) plus the chord-normal part of every other force at a
  centre of pressure ``x_cp(α_eff)``
  (:func:`npam_ros.models.moment.centre_of_pressure`), :func:`moment_basis`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from functools import lru_cache
import math
from typing import Dict, Optional, Sequence, Tuple

import numpy as np
from scipy import special

from npam_ros.core.conventions import ForceCoefficients, moment_coefficient
from npam_ros.core.kinematics import Kinematics
from npam_ros.models.moment import COP_LAWS, MomentLaw, separation_shape
from npam_ros.models.momentum import induced_velocity, InducedVelocity, MomentumDomainError
from npam_ros.core.validation import check_finite, check_positive, check_range

ADDED_MASS = math.pi / 4.0
"""Nondimensional added mass of a flat plate normal to itself, ``m22/(ρ c²) = π/4``."""

JONES_A = (0.165, 0.335)
"""Amplitudes of Jones' two-exponential approximation of Wagner's function."""
JONES_B = (0.0455, 0.3)
"""Rates of Jones' approximation per semichord travelled, ``s = 2 t̂``."""

COARSE_SAMPLES = 256
"""Grid of the first, cheap stage of the self-consistent induced-velocity iteration."""

WAGNER_MODES = ('none', 'jones', 'theodorsen', 'travel')
FORMULATIONS = ('wind', 'chord')

Pair = Tuple[np.ndarray, np.ndarray]


# ---------------------------------------------------------------------------
# Kinematic state

@dataclass(frozen=True)
class Motion:
    """Instantaneous kinematic state (nondimensional arrays of one shape).

    Attributes
    ----------
    hdot, hddot: plunge rate dĥ/dt̂ [U∞] and acceleration d²ĥ/dt̂² [U∞²/c].
    theta, thetadot, thetaddot: pitch [rad], dθ/dt̂ and d²θ/dt̂².
    """

    hdot: np.ndarray
    hddot: np.ndarray
    theta: np.ndarray
    thetadot: np.ndarray
    thetaddot: np.ndarray

    @classmethod
    def from_kinematics(cls, kin: Kinematics, t) -> 'Motion':
        """Evaluate the harmonic kinematics (eqs. 2.32–2.33, 3.1) at times ``t`` [c/U∞]."""
        return cls(kin.plunge_rate(t), kin.plunge_accel(t), kin.pitch(t),
                   kin.pitch_rate(t), kin.pitch_accel(t))


def harmonic_accelerations(k: float, h, theta, theta_m: float, h_off: float = 0.0):
    """``(ḧ, θ̈)`` of identified harmonic motion: ``−k²(ĥ − ĥ_off)``, ``−k²(θ − θm)``.

    For the thesis's motion (eqs. 2.32, 3.1) the accelerations follow from
    the measured ĥ and θ with no delay once ``k`` (chord-based, t̂ units),
    θm and the plunge offset are identified
    (:func:`npam_ros.estimator.identification.identify_period`); exact for harmonic
    motion, wrong in proportion to any other harmonic content.
    """
    k2 = check_positive('k (reduced frequency)', k) ** 2
    return (-k2 * (np.asarray(h, dtype=float) - h_off),
            -k2 * (np.asarray(theta, dtype=float) - theta_m))


class CausalDerivative:
    """Causal derivative of a sampled rate (for ḧ from ḣ, θ̈ from θ̇), any motion.

    Backward difference smoothed by a first-order low pass of time constant
    ``tau``: ``y_n = a y_{n−1} + (1 − a)(x_n − x_{n−1})/dt``,
    ``a = exp(−dt/τ)`` (``tau = 0``: the plain difference).  Group delay
    ``≈ dt/2 + τ`` at low frequency; amplitude ``≈ 1/√(1 + (ωτ)²)``.
    Times in any consistent unit (t̂ for the model).
    """

    def __init__(self, dt: float, tau: float = 0.0):
        """Fixed sample interval ``dt`` and smoothing time ``tau`` (≥ 0)."""
        self.dt = check_positive('dt (sample interval)', dt)
        tau = check_range('tau (smoothing time)', tau, 0.0, None)
        self.a = math.exp(-self.dt / tau) if tau > 0.0 else 0.0
        self.prev: Optional[float] = None
        self.y = 0.0

    def step(self, x: float) -> float:
        """Feed one sample, return the derivative estimate (0 for the first sample)."""
        if self.prev is None:
            self.prev = x
            return 0.0
        d = (x - self.prev) / self.dt
        self.prev = x
        self.y = self.a * self.y + (1.0 - self.a) * d
        return self.y


# ---------------------------------------------------------------------------
# Non-circulatory (added-mass) force

def normal_velocity(hdot, theta, thetadot, pivot: float = 0.25, beta: float = 0.0):
    """Chord-normal velocity of the mid-chord relative to the far fluid, ``v̂_n`` [U∞].

    ``v_n = (ṙ(½) − U∞ e_x)·e_n = ḣ cos(θ − β) − sin θ − (½ − x_p) θ̇``
    (the wing moves with ``ṙ``, the far fluid with ``U∞ e_x``).
    """
    theta = np.asarray(theta, dtype=float)
    return (np.asarray(hdot, dtype=float) * np.cos(theta - beta) - np.sin(theta)
            - (0.5 - pivot) * np.asarray(thetadot, dtype=float))


def added_mass_force(motion: Motion, pivot: float = 0.25, beta: float = 0.0) -> Pair:
    """Non-circulatory force ``(F̂x, F̂z)`` of a flat plate in large-amplitude motion.

    Kirchhoff/Lamb (Lamb 1932 §§118–124; Sedov 1965; Newman 1977 §4.13): the
    potential-flow impulse of a plate moving with normal velocity ``v_n``
    of its mid-chord is ``P = m22 v_n e_n``, ``m22 = π ρ c²/4`` (the
    tangential added mass is zero and rotation about the mid-chord adds no
    linear impulse).  In the inertial frame moving with the free stream the
    force on the plate is ``F = −dP/dt``; with ``ė_n = −θ̇ e_c``::

        F̂_am = −(π/4) v̇_n e_n + (π/4) θ̇ v_n e_c
        v̇_n = ḧ cos(θ−β) − ḣ θ̇ sin(θ−β) − θ̇ cos θ − (½ − x_p) θ̈

    Small-angle limit (β = 0): ``F̂z ≈ (π/4)(−ḧ + θ̇ + (½ − x_p) θ̈)``,
    Theodorsen's (1935) non-circulatory lift ``π ρ b² (ḧ + U α̇ − b a α̈)``
    written with h up, b = c/2 and ``a = 2 x_p − 1``.  Its period mean is
    zero (an exact time derivative of a periodic impulse), so it does not
    change the induced velocity of momentum theory.
    """
    th = np.asarray(motion.theta, dtype=float)
    td = np.asarray(motion.thetadot, dtype=float)
    hd = np.asarray(motion.hdot, dtype=float)
    s, c = np.sin(th), np.cos(th)
    sb, cb = np.sin(th - beta), np.cos(th - beta)
    vn = hd * cb - s - (0.5 - pivot) * td
    vn_dot = (np.asarray(motion.hddot, dtype=float) * cb - hd * td * sb - td * c
              - (0.5 - pivot) * np.asarray(motion.thetaddot, dtype=float))
    a, b = -ADDED_MASS * vn_dot, ADDED_MASS * vn * td
    # a e_n + b e_c, e_n = (sin θ, cos θ), e_c = (−cos θ, sin θ)
    return a * s - b * c, a * c + b * s


def pitch_added_mass_force(motion: Motion, pivot: float = 0.25, beta: float = 0.0) -> Pair:
    """The pitch-coupled part of the normal added-mass force ``(F̂x, F̂z)``.

    The terms of :func:`added_mass_force`'s ``−(π/4) v̇_n e_n`` that the
    pitch rate and acceleration carry (Kirchhoff/Lamb; Lamb 1932 §§118–124)::

        F̂_p = (π/4) [ḣ θ̇ sin(θ−β) + θ̇ cos θ + (½ − x_p) θ̈] e_n

    In the small-angle limit ``F̂z ≈ (π/4)(θ̇ + (½ − x_p) θ̈)``: Theodorsen's
    (1935) non-circulatory ``U α̇`` and ``b a α̈`` lift.  The rest of the
    added-mass force is ``−(π/4) ḧ cos(θ−β) e_n`` and the chordwise
    ``(π/4) θ̇ v_n e_c``.  Over a period it does work against the plunge
    (:func:`npam_ros.analysis.moment_fit.added_mass_power`).
    """
    th = np.asarray(motion.theta, dtype=float)
    td = np.asarray(motion.thetadot, dtype=float)
    a = ADDED_MASS * (np.asarray(motion.hdot, dtype=float) * td * np.sin(th - beta)
                      + td * np.cos(th)
                      + (0.5 - pivot) * np.asarray(motion.thetaddot, dtype=float))
    return a * np.sin(th), a * np.cos(th)


def with_pitch_added_mass(motion: Motion, fx, fz, gain: float, pivot: float = 0.25,
                          beta: float = 0.0) -> Pair:
    """A force ``(F̂x, F̂z)`` with its pitch-coupled added mass at ``gain`` instead of 1.

    ``F̂ + (γ − 1) F̂_p`` (:func:`pitch_added_mass_force`) on the samples of ``motion``;
    ``gain`` 1 returns it unchanged.
    """
    if gain == 1.0:
        return fx, fz
    px, pz = pitch_added_mass_force(motion, pivot, beta)
    return fx + (gain - 1.0) * px, fz + (gain - 1.0) * pz


ADDED_INERTIA = math.pi / 128.0
"""Added moment of inertia of a plate about its mid-chord over ρc⁴: ``π(c/2)⁴/8``."""


def added_mass_moment(motion: Motion, pivot: float = 0.25, beta: float = 0.0) -> np.ndarray:
    """Non-circulatory pitching moment about the pivot, ``M̂ = M/(ρ U∞² c²)``, nose up > 0.

    Kirchhoff/Lamb (Lamb 1932 §124; Newman 1977 §4.13): with the fluid
    impulse ``P = m22 v_n e_n`` and angular impulse ``I_a θ̇`` about the
    mid-chord (``I_a = π ρ c⁴/128``), the moment about the moving mid-chord
    is ``−I_a θ̈ − (V_m × P)`` and about the pivot::

        M̂_p = −(π/128) θ̈ − (π/4) v_c v_n + (½ − x_p)(π/4) v̇_n
        v_c = V_m·e_c = ḣ sin(θ − β) + cos θ

    (``V_m`` = mid-chord velocity relative to the far fluid; the second term
    is Munk's moment, nose-up for a plate at positive incidence).  Small
    angles (β = 0): ``M̂_p = (π/4)[θ − ḣ + (½ − x_p) ḧ − ((½ − x_p)² + 1/32) θ̈]``,
    which is Theodorsen's non-circulatory moment plus ``(π/4) Q`` — Theodorsen
    books that quasi-steady Munk part with the circulatory moment (his
    circulatory lift then acts at c/4).  Checked by the energy balance
    ``dT/dt = −(F̂·V_p + M̂ θ̇)``, ``T = ½(π/4) v_n² + ½(π/128) θ̇²``.
    """
    th = np.asarray(motion.theta, dtype=float)
    td = np.asarray(motion.thetadot, dtype=float)
    hd = np.asarray(motion.hdot, dtype=float)
    d = 0.5 - pivot
    vn = hd * np.cos(th - beta) - np.sin(th) - d * td
    vn_dot = (np.asarray(motion.hddot, dtype=float) * np.cos(th - beta)
              - hd * td * np.sin(th - beta) - td * np.cos(th)
              - d * np.asarray(motion.thetaddot, dtype=float))
    vc = hd * np.sin(th - beta) + np.cos(th)
    return (-ADDED_INERTIA * np.asarray(motion.thetaddot, dtype=float)
            - ADDED_MASS * vc * vn + d * ADDED_MASS * vn_dot)


def noncirculatory_moment(motion: Motion, pivot: float = 0.25, beta: float = 0.0) -> np.ndarray:
    """Non-circulatory moment about the pivot with the circulatory force at c/4 (nose up > 0).

    ``M̂ = M/(ρ U∞² c²)``.  Kirchhoff's moment (:func:`added_mass_moment`)
    holds Munk's moment ``−(π/4) v_c v_n`` of the flow past the plate, which
    in attached flow is the quasi-steady circulatory lift moved from the
    quarter chord to the mid-chord.  A model that puts its circulatory force
    at a centre of pressure (the quarter chord when attached) must leave that
    part out; Theodorsen (1935) does so with Munk's moment of the
    three-quarter-chord flow, ``−(π/4) v_c v_{n,¾}``, ``v_{n,¾} = v_n − θ̇/4``::

        M̂_nc = M̂_Kirchhoff + (π/4) v_c v_{n,¾}
             = −(π/128) θ̈ + (½ − x_p)(π/4) v̇_n − (π/16) v_c θ̇

    with ``v_n, v̇_n, v_c`` of :func:`added_mass_moment`.  Small angles
    (β = 0): exactly Theodorsen's non-circulatory moment
    ``(π/4)[(½ − x_p) ḧ − (¾ − x_p) θ̇ − ((½ − x_p)² + 1/32) θ̈]``.  The
    first two terms are the added-mass force ``−(π/4) v̇_n e_n`` at the
    mid-chord and the plate's added inertia; the last is the pitch-rate
    (virtual camber) moment about the quarter chord.  Pure heave is the same
    motion for any pivot, and the moment then moves with it as statics
    says, by ``(x_p2 − x_p1)`` times the added-mass normal force.
    """
    inertia, mid_chord, pitch_rate = noncirculatory_moment_parts(motion, pivot, beta)
    return inertia + mid_chord + pitch_rate


def noncirculatory_moment_parts(motion: Motion, pivot: float = 0.25, beta: float = 0.0
                                ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three terms of :func:`noncirculatory_moment`, whose sum it is (M̂, nose up > 0).

    ``−(π/128) θ̈`` (the plate's added inertia about the mid-chord),
    ``(½ − x_p)(π/4) v̇_n`` (the added-mass force at the mid-chord, about the
    pivot) and ``−(π/16) v_c θ̇`` (the pitch-rate moment about the quarter
    chord), with ``v̇_n, v_c`` of :func:`added_mass_moment`.
    """
    th = np.asarray(motion.theta, dtype=float)
    td = np.asarray(motion.thetadot, dtype=float)
    tdd = np.asarray(motion.thetaddot, dtype=float)
    hd = np.asarray(motion.hdot, dtype=float)
    d = 0.5 - pivot
    vn_dot = (np.asarray(motion.hddot, dtype=float) * np.cos(th - beta)
              - hd * td * np.sin(th - beta) - td * np.cos(th) - d * tdd)
    vc = hd * np.sin(th - beta) + np.cos(th)
    return -ADDED_INERTIA * tdd, d * ADDED_MASS * vn_dot, -0.25 * ADDED_MASS * vc * td


def theodorsen_noncirculatory_lift(hddot, thetadot, thetaddot, pivot: float = 0.25):
    """Theodorsen's (1935) non-circulatory lift ``F̂z = (π/4)(−ḧ + θ̇ + (½ − x_p) θ̈)`` (h up)."""
    return ADDED_MASS * (-np.asarray(hddot, dtype=float) + np.asarray(thetadot, dtype=float)
                         + (0.5 - pivot) * np.asarray(thetaddot, dtype=float))


# ---------------------------------------------------------------------------
# Rotational (Kramer) circulation

def rotational_circulation(thetadot, pivot: float = 0.25):
    """Rotational circulation ``Γ̂_rot = Γ/(U∞ c) = π θ̇ (3/4 − x_p)``.

    Sane & Dickinson (2002, J. Exp. Biol. 205, eq. 3 and its theory value
    ``C_rot = π (3/4 − x̂_0)``), the Kutta condition at the trailing edge for
    a plate rotating about ``x_p`` (Fung 1969; the same ``(3/4 − x_p) θ̇``
    term as in Theodorsen's three-quarter-chord downwash).  Nose-up rotation
    (θ̇ > 0) about a pivot ahead of 3/4 chord adds positive (lift-up)
    circulation.  Its force is ``F̂ = Γ̂ Û`` normal to the relative wind
    (Kutta–Joukowski) or to the chord; see :class:`ExtendedModel`.
    """
    return math.pi * (0.75 - pivot) * np.asarray(thetadot, dtype=float)


# ---------------------------------------------------------------------------
# Wagner lag: Theodorsen's C(k), Jones' approximation, filters

def theodorsen(k_t):
    """Theodorsen's function ``C(k) = H1⁽²⁾(k) / (H1⁽²⁾(k) + i H0⁽²⁾(k))`` (Theodorsen 1935).

    ``k_t`` is the reduced frequency on the semichord, ``ω b/U∞ = k/2`` for
    our chord-based ``k``.  ``C(0) = 1`` and ``C → ½`` as ``k → ∞``.
    """
    k = np.asarray(k_t, dtype=float)
    if np.any(k < 0.0):
        raise ValueError('k_t (semichord reduced frequency) < 0 is invalid: allowed [0, inf)')
    out = np.ones(k.shape, dtype=complex)
    pos = k > 0.0
    big = k > 1e6
    kk = k[pos & ~big]
    h1, h0 = special.hankel2(1, kk), special.hankel2(0, kk)
    out[pos & ~big] = h1 / (h1 + 1j * h0)
    out[big] = 0.5
    return out if out.ndim else complex(out)


def jones_transfer(k_t):
    """Jones' approximation of C(k): ``1 − Σ A_i i k/(i k + b_i)`` (Laplace transform of φ)."""
    ik = 1j * np.asarray(k_t, dtype=float)
    out = 1.0 + 0.0 * ik
    for a, b in zip(JONES_A, JONES_B):
        out = out - a * ik / (ik + b)
    return out


def wagner_jones(s):
    """Jones' (1938) Wagner function ``φ(s) = 1 − 0.165 e^{−0.0455 s} − 0.335 e^{−0.3 s}``.

    ``s = 2 t̂`` is the distance travelled in semichords; φ(0) = ½, φ(∞) = 1.
    """
    s = np.asarray(s, dtype=float)
    out = np.ones_like(s)
    for a, b in zip(JONES_A, JONES_B):
        out = out - a * np.exp(-b * s)
    return out


def periodic_filter(y, k: float, mode: str = 'theodorsen', axis: int = -1) -> np.ndarray:
    """Periodic steady state of the Wagner lag applied to one sampled period of ``y``.

    ``y`` is sampled on ``n`` uniform times ``j T̂/n`` of one period of the
    chord-based reduced frequency ``k`` (T̂ = 2π/k).  Harmonic ``m`` is
    multiplied by ``C(m k/2)`` — the exact Theodorsen function (``mode =
    'theodorsen'``, the Fourier image of Wagner's indicial response) or
    Jones' approximation (``'jones'``, the periodic steady state of
    :class:`WagnerFilter`).  The mean passes unchanged (C(0) = 1).
    """
    if mode not in ('theodorsen', 'jones'):
        raise ValueError(f"mode = {mode!r} is invalid: allowed 'theodorsen' or 'jones'")
    k = check_positive('k (reduced frequency)', k)
    y = np.asarray(y, dtype=float)
    n = y.shape[axis]
    spec = np.fft.rfft(y, axis=axis)
    h = _harmonic_transfer(mode, k, spec.shape[axis])
    shape = [1] * y.ndim
    shape[axis] = h.size
    return np.fft.irfft(spec * h.reshape(shape), n=n, axis=axis)


@lru_cache(maxsize=64)
def _harmonic_transfer(mode: str, k: float, m: int) -> np.ndarray:
    """``C(j k/2)`` for harmonics j = 0…m−1 (cached: the Hankel functions are the cost)."""
    kt = 0.5 * k * np.arange(m)
    out = theodorsen(kt) if mode == 'theodorsen' else jones_transfer(kt)
    out.setflags(write=False)
    return out


def periodic_jones_travel(y, speed, k: float) -> np.ndarray:
    """Periodic Jones lag with the wake clock ``ds = 2 Û dt̂`` (distance travelled by the wing).

    Large-amplitude variant of :func:`periodic_filter` (mode ``'jones'``):
    the indicial response is a function of the semichords travelled
    relative to the air, ``s = 2∫Û dt̂``, not of ``2 t̂`` (Leishman 2006
    §8.14.3 for time-varying speed).  The two Jones states then obey the
    linear time-varying ``dx_i/dt̂ = 2 b_i Û(t) (y − x_i)``, whose periodic
    solution is closed-form: with ``B_i(t) = ∫₀ᵗ 2 b_i Û`` (trapezoid on the
    period grid) ``x_i = e^{−B_i}[x_i(0) + ∫₀ᵗ e^{B_i} 2 b_i Û y]`` and
    ``x_i(0)`` from periodicity.  Output ``(1 − A1 − A2) y + A1 x1 + A2 x2``.
    ``y`` is ``(…, n)`` sampled on one period ``j T̂/n``, ``speed`` Û of shape
    ``(n,)``; with ``Û ≡ 1`` this is the periodic Jones solution.
    """
    y = np.asarray(y, dtype=float)
    u = np.broadcast_to(np.asarray(speed, dtype=float), y.shape[-1:])
    n = u.size
    dt = (2.0 * math.pi / check_positive('k (reduced frequency)', k)) / n
    u_ext = np.append(u, u[0])
    y_ext = np.concatenate((y, y[..., :1]), axis=-1)
    out = (1.0 - sum(JONES_A)) * y
    for amp, b in zip(JONES_A, JONES_B):
        rate = 2.0 * b * u_ext
        big_b = np.concatenate(([0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * dt)))
        g = np.exp(big_b) * rate * y_ext
        integ = np.concatenate((np.zeros(y.shape[:-1] + (1,)),
                                np.cumsum(0.5 * (g[..., 1:] + g[..., :-1]) * dt, axis=-1)),
                               axis=-1)
        total = big_b[-1]
        x0 = np.exp(-total) * integ[..., -1] / (1.0 - np.exp(-total))
        x = np.exp(-big_b[:-1]) * (x0[..., None] + integ[..., :-1])
        out = out + amp * x
    return out


class WagnerFilter:
    """Causal Wagner lag (Jones' two-state model), exact for inputs held over a step.

    State-space form of ``Γ_eff(s) = Γ(0) φ(s) + ∫ Γ'(σ) φ(s − σ) dσ`` with
    Jones' φ (Jones 1940, NACA Rep. 681; Leishman 2006 §8.14)::

        Γ_eff = (1 − A1 − A2) Γ + A1 x1 + A2 x2,    dx_i/ds = b_i (Γ − x_i),   s = 2 t̂

    discretised exactly for a zero-order hold of Γ over the sample interval
    ``dt`` [c/U∞]: ``x_i ← a_i x_i + (1 − a_i) Γ``, ``a_i = exp(−2 b_i dt)``.
    A unit step of Γ then gives exactly ``φ(2 n dt)`` at sample n.
    """

    def __init__(self, dt: float, x0: Sequence[float] = (0.0, 0.0)):
        """Filter for a fixed sample interval ``dt`` [c/U∞], initial states ``x0``."""
        self.dt = check_positive('dt (sample interval) [c/U]', dt)
        self.decay = tuple(math.exp(-2.0 * b * self.dt) for b in JONES_B)
        self.direct = 1.0 - sum(JONES_A)
        self.state = [float(x0[0]), float(x0[1])]

    def reset(self, value: float = 0.0) -> None:
        """Set both states to ``value`` (a settled input ``value``)."""
        self.state = [float(value), float(value)]

    def step(self, u: float) -> float:
        """Filter one sample ``u``; return the lagged value (fast scalar path)."""
        x1, x2 = self.state
        y = self.direct * u + JONES_A[0] * x1 + JONES_A[1] * x2
        a1, a2 = self.decay
        self.state = [a1 * x1 + (1.0 - a1) * u, a2 * x2 + (1.0 - a2) * u]
        return y

    def filter(self, u) -> np.ndarray:
        """Filter a sequence (vectorised with :func:`scipy.signal.lfilter`); updates the state.

        ``scipy.signal`` is imported here, not with the module: the onboard
        path filters sample by sample (:meth:`step`) and never loads it.
        """
        from scipy.signal import lfilter
        u = np.asarray(u, dtype=float)
        if u.size == 0:
            return u.copy()
        y = self.direct * u
        new = []
        for a_i, amp, x0 in zip(self.decay, JONES_A, self.state):
            # nxt[n] = x[n+1] = a x[n] + (1 − a) u[n], x[0] = x0
            nxt, _ = lfilter([1.0 - a_i], [1.0, -a_i], u, zi=[a_i * x0])
            y = y + amp * np.concatenate(([x0], nxt[:-1]))
            new.append(float(nxt[-1]))
        self.state = new
        return y


# ---------------------------------------------------------------------------
# Theodorsen / Garrick linear baseline

@dataclass(frozen=True)
class LinearTheoryResult(ForceCoefficients):
    """Theodorsen–Garrick forces at times ``t`` (nondimensional, see module docstring).

    Attributes
    ----------
    t: times [c/U∞].
    fx, fz: total force F̂x (= θ F̂z − Ŝ), F̂z.
    lift_noncirculatory, lift_circulatory: the two parts of F̂z.
    suction: leading-edge suction Ŝ = S/(ρ U∞² c) (acts towards the leading edge).
    m: pitching moment about the pivot, ``M̂ = M/(ρ U∞² c²)``, nose up > 0.
    m_noncirculatory: its non-circulatory part (the rest is the circulatory
        lift acting at the quarter chord).
    """

    t: np.ndarray
    fx: np.ndarray
    fz: np.ndarray
    lift_noncirculatory: np.ndarray
    lift_circulatory: np.ndarray
    suction: np.ndarray
    m: np.ndarray
    m_noncirculatory: np.ndarray


def theodorsen_garrick(kin: Kinematics, t, pivot: float = 0.25) -> LinearTheoryResult:
    """Linear small-amplitude forces of the harmonic motion ``kin`` at times ``t``.

    Theodorsen (1935, NACA Rep. 496) with h up, ``b = c/2``, ``a = 2 x_p − 1``,
    ``k_T = k/2``, written per ``ρ U∞² c``::

        F̂z = (π/4)(−ḧ + θ̇ + (½ − x_p) θ̈) + π C(k_T)·Q,
        Q  = −ḣ + θ + (¾ − x_p) θ̇          (three-quarter-chord downwash angle)

    ``C(k_T)·Q`` means: the mean of Q passes with C(0) = 1 and the first
    harmonic is multiplied by C(k_T) (complex amplitudes, exact for the
    harmonic kinematics).  Garrick (1936, NACA Rep. 567): the leading-edge
    suction ``S = π ρ b (√2 σ U)²``, i.e. ``Ŝ = π σ²`` with the leading-edge
    singularity ``σ = C(k_T)·Q − θ̇/4`` (Glauert's A0 including the wake), and
    the horizontal force is the tilted normal force minus the suction,
    ``F̂x = θ F̂z − Ŝ`` (thrust ``Ct = 2Ŝ − θ Cz``).  Pure heave then gives the
    closed-form mean ``Ct = π k² (h0/c)² (F² + G²)``.  A tilted stroke enters
    only through its chord-normal component ``ḣ cos β`` (linear theory).
    Theodorsen's moment about the pivot (his ``M_α`` with ``h`` down, per
    ``ρ U∞² c²``)::

        M̂ = (π/4)[(½ − x_p) ḧ − (¾ − x_p) θ̇ − ((½ − x_p)² + 1/32) θ̈]
            + (x_p − ¼) π C(k_T)·Q

    the circulatory lift acting at the quarter chord.
    """
    pivot = check_range('pivot x_p (fraction of chord)', pivot, 0.0, 1.0)
    t = np.asarray(t, dtype=float)
    k, cb = kin.k, math.cos(kin.beta)
    ephi = complex(math.cos(kin.phi), math.sin(kin.phi))
    e = np.exp(1j * k * t)
    # complex first-harmonic amplitudes: x(t) = Re(X e^{ikt})
    hdot1 = kin.h0 * k * cb
    theta1 = -1j * kin.theta0 * ephi
    thetadot1 = k * kin.theta0 * ephi
    q1 = -hdot1 + theta1 + (0.75 - pivot) * thetadot1
    cq = kin.theta_m + np.real(complex(theodorsen(0.5 * k)) * q1 * e)
    thetadot = np.real(thetadot1 * e)
    nc = theodorsen_noncirculatory_lift(kin.plunge_accel(t) * cb, thetadot,
                                        kin.pitch_accel(t), pivot)
    lift_c = math.pi * cq
    fz = nc + lift_c
    sigma = cq - 0.25 * thetadot
    suction = math.pi * sigma * sigma
    fx = kin.pitch(t) * fz - suction
    d = 0.5 - pivot
    m_nc = 0.25 * math.pi * (d * kin.plunge_accel(t) * cb - (0.75 - pivot) * thetadot
                             - (d * d + 1.0 / 32.0) * kin.pitch_accel(t))
    m = m_nc + (pivot - 0.25) * lift_c
    return LinearTheoryResult(t, fx, fz, nc, lift_c, suction, m, m_nc)


def garrick_heave_mean_thrust(k: float, h0: float) -> float:
    """Garrick's closed-form mean thrust of pure heave, ``Ct = π k² (h0/c)² (F² + G²)``.

    ``k`` chord-based (C evaluated at ``k/2``), ``h0`` = h0/c; Ct = −2 F̄x.
    """
    c = complex(theodorsen(0.5 * check_positive('k', k)))
    return math.pi * k * k * h0 * h0 * abs(c) ** 2


# ---------------------------------------------------------------------------
# The extended model

@dataclass(frozen=True)
class Terms:
    """Switches of the extended model (every term can be measured on its own).

    Attributes
    ----------
    induced: NPAM's momentum-theory induced velocity from the mean forces
        (eq. 2.76); off gives the plain quasi-steady relative wind.
    formulation: ``'wind'`` — NPAM's circulatory force, lift ⟂ V and drag
        ∥ V (eqs. 2.40–2.42); ``'chord'`` — the vortical force normal to the
        chord and friction along it (Moriche et al. 2017, who find the
        vorticity force of these motions nearly chord-normal).
    sine_lift: add ``cl_sin sin 2α`` to the circulatory coefficient
        (flat-plate normal-force shape, lift ∝ sin α cos α).
    lev: add ``cl_lev sin α |sin α|`` — the leading-edge-vortex normal force
        of Polhamus' (1966) suction analogy, ``K_v sin² α`` with the sign
        of α.
    added_mass: the non-circulatory force, :func:`added_mass_force`.
    rotational: the Kramer circulation, :func:`rotational_circulation`.
    wagner: lag of the circulation — ``'none'``, ``'theodorsen'`` (exact
        periodic C(k) per harmonic), ``'jones'`` (Jones' two-state filter;
        the causal onboard form) or ``'travel'`` (Jones with the wake clock
        ``2∫Û dt̂``, :func:`periodic_jones_travel`).
    cop_law: shape of the centre-of-pressure law of the moment,
        ``x_cp = xcp0 + xcp_sep f(α_eff)`` with ``f = sin² α`` (``'sin2'``)
        or ``|sin α|`` (``'abs_sin'``), :func:`npam_ros.models.moment.centre_of_pressure`.
    """

    induced: bool = True
    formulation: str = 'wind'
    sine_lift: bool = False
    lev: bool = False
    added_mass: bool = False
    rotational: bool = False
    wagner: str = 'none'
    cop_law: str = 'sin2'

    def __post_init__(self):
        """Validate the choices."""
        if self.formulation not in FORMULATIONS:
            raise ValueError(f'formulation = {self.formulation!r} is invalid: allowed one of '
                             f'{", ".join(FORMULATIONS)}')
        if self.wagner not in WAGNER_MODES:
            raise ValueError(f'wagner = {self.wagner!r} is invalid: allowed one of '
                             f'{", ".join(WAGNER_MODES)}')
        if self.cop_law not in COP_LAWS:
            raise ValueError(f'cop_law = {self.cop_law!r} is invalid: allowed one of '
                             f'{", ".join(COP_LAWS)}')

    def constant_names(self) -> Tuple[str, ...]:
        """Names of the constants these terms use (the ones a fit estimates)."""
        names = ['cl_pos', 'cl_neg', 'cd0', 'cd2']
        if self.sine_lift:
            names.append('cl_sin')
        if self.lev:
            names.append('cl_lev')
        if self.added_mass:
            names.append('g_am')
        if self.rotational:
            names.append('g_rot')
        return tuple(names)

    def moment_constant_names(self) -> Tuple[str, ...]:
        """Names of the moment's constants (:func:`moment_basis`); the force does not use them."""
        return (('g_am_moment',) if self.added_mass else ()) + ('xcp0', 'xcp_sep')


@dataclass(frozen=True)
class ExtendedConstants:
    """Global constants of the extended model (nondimensional).

    Attributes
    ----------
    cl_pos, cl_neg: circulatory coefficient for α_eff ≥ 0 and < 0 (NPAM's
        Cl± in wind axes, the normal-force C_N± in chord axes).
    cl_sin: coefficient of ``sin 2α_eff`` added to it.
    cl_lev: coefficient of ``sin α_eff |sin α_eff|`` (Polhamus K_v).
    cd0, cd2: drag (wind) or chordwise friction (chord) ``cd0 + cd2 α_eff²``.
    g_am: gain of the added-mass force (theory 1).
    g_rot: gain of the rotational circulation (theory 1).
    g_am_moment: gain of the non-circulatory moment (theory 1,
        :func:`noncirculatory_moment`).
    xcp0, xcp_sep: centre of pressure of the circulatory and drag forces'
        chord-normal part, ``x_cp = xcp0 + xcp_sep f(α_eff)`` [chords from the
        leading edge] (theory: ``xcp0 = ¼``, ``xcp_sep = 0``).  Files written
        before the moment existed load with these theory values.
    """

    cl_pos: float = 1.2
    cl_neg: float = -1.2
    cl_sin: float = 0.0
    cl_lev: float = 0.0
    cd0: float = 0.1
    cd2: float = 2.5
    g_am: float = 1.0
    g_rot: float = 1.0
    g_am_moment: float = 1.0
    xcp0: float = 0.25
    xcp_sep: float = 0.0

    def __post_init__(self):
        """Validate: all finite."""
        for f in fields(self):
            check_finite(f.name, getattr(self, f.name))

    def values(self, names: Sequence[str]) -> np.ndarray:
        """The constants ``names`` as an array."""
        return np.array([getattr(self, n) for n in names], dtype=float)

    def with_values(self, names: Sequence[str], values) -> 'ExtendedConstants':
        """A copy with ``names`` set to ``values``."""
        return replace(self, **{n: float(v) for n, v in zip(names, values)})


CONTRIBUTION_OF = {'cl_pos': 'circulatory', 'cl_neg': 'circulatory', 'cl_sin': 'circulatory',
                   'cl_lev': 'circulatory',
                   'cd0': 'drag', 'cd2': 'drag', 'g_am': 'added_mass', 'g_rot': 'rotational'}
"""Which physical contribution each constant's basis force belongs to."""


def positive_fraction(alpha) -> np.ndarray:
    """Cell average of the step ``α ≥ 0`` on a uniformly sampled periodic ``α``.

    Each sample stands for the cell ``[t_j − dt/2, t_j + dt/2]``; with α
    linear between samples, the fraction of the cell where α ≥ 0 is used
    instead of the sample's sign.  Away from a sign change this is the
    sharp step of eq. 2.39; at a change the crossing time moves the value
    continuously, so the period mean of the force is a continuous function
    of the induced velocity (which lets the self-consistent iteration
    converge; NPAM's :func:`npam_ros.models.npam.period_mean` integrates
    the pieces exactly for the same reason).
    """
    a = np.asarray(alpha, dtype=float)
    mid_l = 0.5 * (a + np.roll(a, 1))
    mid_r = 0.5 * (a + np.roll(a, -1))

    def frac(x, y):
        """Fraction of a half cell with α ≥ 0, α linear from ``x`` to ``y``."""
        both = np.where((x >= 0.0) & (y >= 0.0), 1.0, 0.0)
        mixed = (x >= 0.0) != (y >= 0.0)
        with np.errstate(invalid='ignore', divide='ignore'):
            part = np.maximum(x, y) / (np.abs(x) + np.abs(y))
        return np.where(mixed, part, both)
    return 0.5 * (frac(mid_l, a) + frac(a, mid_r))


def circulation_basis(motion: Motion, terms: Terms, induced: InducedVelocity,
                      pivot: float = 0.25, beta: float = 0.0, cell_average: bool = False):
    """Circulation per unit value of each circulatory constant, before any Wagner lag.

    ``({name: Γ̂_j(t)}, (Vx, Vz, Û, α_eff))``: ``Γ̂_j = ½ Û C_j(α)`` for the lift
    constants (Kutta–Joukowski) and the Kramer circulation for ``g_rot``
    (see :func:`motion_basis`, which turns them into forces).
    """
    hd = np.asarray(motion.hdot, dtype=float)
    th = np.asarray(motion.theta, dtype=float)
    vx = 1.0 + induced.u - hd * math.sin(beta)
    vz = induced.w - hd * math.cos(beta)
    speed = np.sqrt(vx * vx + vz * vz)
    alpha = th - np.arctan2(-vz, vx)
    pos = positive_fraction(alpha) if cell_average else (alpha >= 0.0).astype(float)
    half_u = 0.5 * speed
    circ = {'cl_pos': pos * half_u, 'cl_neg': (1.0 - pos) * half_u}
    if terms.sine_lift:
        circ['cl_sin'] = half_u * np.sin(2.0 * alpha)
    if terms.lev:
        sa = np.sin(alpha)
        circ['cl_lev'] = half_u * sa * np.abs(sa)
    if terms.rotational:
        circ['g_rot'] = rotational_circulation(motion.thetadot, pivot) + 0.0 * hd
    return circ, (vx, vz, speed, alpha)


def motion_basis(motion: Motion, terms: Terms, induced: InducedVelocity,
                 pivot: float = 0.25, beta: float = 0.0,
                 k: Optional[float] = None, cell_average: bool = False) -> Dict[str, Pair]:
    """Force per unit value of each constant: ``F̂ = Σ_j c_j B_j`` (linear in the constants).

    Relative wind ``V = e_x + v_i − ḣ e_p`` and ``α_eff = θ − atan2(−Vz, Vx)``
    (docs/conventions.md).  Circulatory terms are circulations per constant,
    ``Γ̂_j = ½ Û C_j(α)`` (Kutta–Joukowski ``L = ρ U Γ``) and
    ``Γ̂_rot`` (:func:`rotational_circulation`); with ``terms.wagner`` they are
    lagged (the Wagner lag acts on circulation) and then turned into the
    force ``Γ̂ Û`` along ``l̂ = (−Vz, Vx)/Û`` (wind) or ``e_n`` (chord).  The
    drag/friction basis is ``½ Û² (1, α²)`` along ``V/Û`` (wind) or along
    ``−e_c`` (chord: the chordwise flow runs from the leading edge).  With
    Wagner on, ``motion`` must be one period sampled uniformly from t̂ = 0
    and ``k`` its reduced frequency.  ``cell_average`` (one uniformly
    sampled period only) replaces the sharp sign switch of the constants
    Cl± by :func:`positive_fraction`.
    """
    th = np.asarray(motion.theta, dtype=float)
    circ, (vx, vz, speed, alpha) = circulation_basis(motion, terms, induced, pivot, beta,
                                                     cell_average)
    half_u = 0.5 * speed
    if terms.wagner != 'none':
        if k is None:
            raise ValueError('k = None is invalid with a Wagner lag: allowed the reduced '
                             'frequency of the sampled period')
        values = np.array(list(circ.values()))
        if terms.wagner == 'travel':
            stack = periodic_jones_travel(values, speed, k)
        else:
            stack = periodic_filter(values, k, terms.wagner, axis=-1)
        circ = dict(zip(circ.keys(), stack))
    if terms.formulation == 'wind':
        dx, dz = -vz, vx                      # Û l̂
        tx, tz = half_u * vx, half_u * vz     # ½ Û² V/Û
    else:
        s, c = np.sin(th), np.cos(th)
        dx, dz = speed * s, speed * c         # Û e_n
        u2 = half_u * speed
        tx, tz = u2 * c, -u2 * s              # ½ Û² (−e_c)
    out: Dict[str, Pair] = {name: (g * dx, g * dz) for name, g in circ.items()}
    a2 = alpha * alpha
    out['cd0'] = (tx, tz)
    out['cd2'] = (tx * a2, tz * a2)
    if terms.added_mass:
        out['g_am'] = added_mass_force(motion, pivot, beta)
    return out


def effective_angle(motion: Motion, induced: InducedVelocity, beta: float = 0.0) -> np.ndarray:
    """``α_eff = θ − atan2(−Vz, Vx)`` of the relative wind ``V = e_x + v_i − ḣ e_p`` [rad]."""
    hd = np.asarray(motion.hdot, dtype=float)
    vx = 1.0 + induced.u - hd * math.sin(beta)
    vz = induced.w - hd * math.cos(beta)
    return np.asarray(motion.theta, dtype=float) - np.arctan2(-vz, vx)


def moment_basis(motion: Motion, terms: Terms, induced: InducedVelocity, fx_c, fz_c,
                 pivot: float = 0.25, beta: float = 0.0) -> Dict[str, np.ndarray]:
    """Moment about the pivot per unit value of each moment constant: ``M̂ = B_fixed + Σ c_j B_j``.

    ``fx_c, fz_c``: the model's force without its added-mass term (the
    circulatory, rotational and drag forces, F̂).  Its chord-normal part
    ``F̂_n = F̂_c·e_n`` acts at ``x_cp = xcp0 + xcp_sep f(α_eff)``
    (:func:`npam_ros.models.moment.centre_of_pressure`, ``f`` by
    ``terms.cop_law``), so its moment ``(x_p − x_cp) F̂_n`` is
    ``'fixed'`` ``= x_p F̂_n``, ``'xcp0'`` ``= −F̂_n`` and ``'xcp_sep'``
    ``= −f(α) F̂_n``; the chordwise part runs through the pivot.  With
    ``terms.added_mass`` the key ``'g_am_moment'`` is the non-circulatory
    moment (:func:`noncirculatory_moment`).  Nose up > 0,
    ``M̂ = M/(ρ U∞² c²)``.
    """
    th = np.asarray(motion.theta, dtype=float)
    fn = np.asarray(fx_c, dtype=float) * np.sin(th) + np.asarray(fz_c, dtype=float) * np.cos(th)
    out = {'fixed': pivot * fn, 'xcp0': -fn,
           'xcp_sep': -separation_shape(effective_angle(motion, induced, beta),
                                        terms.cop_law) * fn}
    if terms.added_mass:
        out['g_am_moment'] = noncirculatory_moment(motion, pivot, beta)
    return out


def force_law_moment(motion: Motion, fx, fz, law: MomentLaw, pivot: float = 0.25,
                     beta: float = 0.0, induced: Optional[InducedVelocity] = None) -> np.ndarray:
    """The extended model's moment law on any force that holds the plate's added mass.

    ``M̂ = (x_p − x_cp(α_eff)) (F̂ − F̂_am)·e_n + g_am_moment M̂_nc`` about the
    pivot, nose up > 0, ``M/(ρ U∞² c²)``: ``fx, fz`` a force F̂ over
    ``motion`` (e.g. the vortex model's, whose impulse holds the added mass),
    ``F̂_am`` the plate's added-mass force (:func:`added_mass_force`), the
    centre of pressure and gain of ``law``
    (:class:`npam_ros.models.moment.MomentLaw`) at the α_eff of ``induced``
    (default none: a resolved wake has no momentum-theory velocity) — the
    same terms as :func:`moment_basis`.
    """
    induced = InducedVelocity(0.0, 0.0) if induced is None else induced
    ax, az = added_mass_force(motion, pivot, beta)
    b = moment_basis(motion, Terms(added_mass=True, cop_law=law.cop_law), induced,
                     np.asarray(fx, dtype=float) - ax, np.asarray(fz, dtype=float) - az,
                     pivot, beta)
    return (b['fixed'] + law.xcp0 * b['xcp0'] + law.xcp_sep * b['xcp_sep']
            + law.g_am_moment * b['g_am_moment'])


class ScalarMomentLaw:
    """One sample of :func:`force_law_moment` (no induced velocity), plain floats: the hot path.

    ``M̂ = (x_p − x_cp(α)) (F̂ − F̂_am)·e_n + g_am_moment M̂_nc`` with
    ``(F̂ − F̂_am)·e_n = F̂·e_n + (π/4) v̇_n`` (:func:`added_mass_force`),
    ``α = θ − atan2(ḣ cos β, 1 − ḣ sin β)`` and ``M̂_nc`` of
    :func:`noncirculatory_moment`; nose up > 0, ``M/(ρ U∞² c²)``.  With
    ``pitch_gain`` γ, :meth:`wrench` first holds the force's pitch-coupled
    added mass at γ: ``F̂ + (γ − 1) F̂_p`` (:func:`pitch_added_mass_force`).
    """

    __slots__ = ('pivot', 'lever', 'xsep', 'sq', 'g', 'beta', 'sbeta', 'cbeta', 'g1')

    def __init__(self, law: MomentLaw, pivot: float = 0.25, beta: float = 0.0,
                 pitch_gain: float = 1.0):
        """The law's constants about the pivot ``x_p = pivot`` for plunge direction ``beta``."""
        self.pivot, self.lever = pivot, pivot - law.xcp0
        self.xsep, self.sq, self.g = law.xcp_sep, law.cop_law == 'sin2', law.g_am_moment
        self.beta, self.sbeta, self.cbeta = beta, math.sin(beta), math.cos(beta)
        self.g1 = float(pitch_gain) - 1.0

    def wrench(self, fx: float, fz: float, hdot: float, hddot: float, theta: float,
               thetadot: float, thetaddot: float) -> Tuple[float, float, float]:
        """``(F̂x, F̂z, M̂)``: the force with its pitch added mass at the gain, and its moment."""
        if self.g1:
            a = self.g1 * ADDED_MASS * (hdot * thetadot * math.sin(theta - self.beta)
                                        + thetadot * math.cos(theta)
                                        + (0.5 - self.pivot) * thetaddot)
            fx += a * math.sin(theta)
            fz += a * math.cos(theta)
        return fx, fz, self.moment(fx, fz, hdot, hddot, theta, thetadot, thetaddot)

    def moment(self, fx: float, fz: float, hdot: float, hddot: float, theta: float,
               thetadot: float, thetaddot: float) -> float:
        """``M̂`` of the force ``(F̂x, F̂z)`` of one sample of the motion (model units)."""
        s, c = math.sin(theta), math.cos(theta)
        if self.beta:
            sb, cb = math.sin(theta - self.beta), math.cos(theta - self.beta)
        else:
            sb, cb = s, c
        d = 0.5 - self.pivot
        vn_dot = hddot * cb - hdot * thetadot * sb - thetadot * c - d * thetaddot
        sa = math.sin(theta - math.atan2(hdot * self.cbeta, 1.0 - hdot * self.sbeta))
        m = (self.lever - self.xsep * (sa * sa if self.sq else abs(sa))) \
            * (fx * s + fz * c + ADDED_MASS * vn_dot)
        if self.g:
            m += self.g * (-ADDED_INERTIA * thetaddot + d * ADDED_MASS * vn_dot
                           - 0.25 * ADDED_MASS * (hdot * sb + c) * thetadot)
        return m


MOMENT_CONTRIBUTION_OF = {'fixed': 'circulatory', 'xcp0': 'circulatory',
                          'xcp_sep': 'circulatory', 'g_am_moment': 'noncirculatory'}
"""Which part of the moment each key of :func:`moment_basis` belongs to."""


@dataclass(frozen=True)
class ExtendedResult(ForceCoefficients):
    """Extended-model forces over one period.

    ``t, fx, fz`` on ``n`` uniform samples of one period; ``contributions``
    maps ``circulatory, drag, rotational, added_mass`` to their (F̂x, F̂z);
    ``induced`` is the induced velocity used; ``mean_fx, mean_fz`` the
    sample means (= trapezoidal period means); ``m`` the pitching moment
    about the pivot (``M̂ = M/(ρ U∞² c²)``, nose up > 0) and
    ``moment_contributions`` its ``circulatory`` and ``noncirculatory``
    parts (:func:`moment_basis`).
    """

    t: np.ndarray
    fx: np.ndarray
    fz: np.ndarray
    contributions: Dict[str, Pair]
    induced: InducedVelocity
    mean_fx: float
    mean_fz: float
    iterations: int = 1
    converged: bool = True
    residual: float = 0.0
    m: Optional[np.ndarray] = None
    moment_contributions: Dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def cm(self) -> np.ndarray:
        """``C_m = 2 M̂`` (:func:`npam_ros.core.conventions.moment_coefficient`)."""
        return moment_coefficient(self.m)


@dataclass(frozen=True)
class ExtendedModel:
    """NPAM's momentum core + quasi-steady circulation + unsteady terms (see module docstring).

    ``pivot`` is the pitch axis x_p in chords from the leading edge.
    """

    constants: ExtendedConstants = field(default_factory=ExtendedConstants)
    terms: Terms = field(default_factory=Terms)
    pivot: float = 0.25

    def __post_init__(self):
        """Validate the pivot."""
        check_range('pivot x_p (fraction of chord)', self.pivot, 0.0, 1.0)

    def basis(self, kin: Kinematics, induced: InducedVelocity, n: int = 2000,
              cell_average: bool = True) -> Tuple[np.ndarray, Dict[str, Pair]]:
        """Times of one period and the basis forces of every used constant there.

        ``cell_average`` (default) smooths the sign switch over the one cell
        where α_eff changes sign (:func:`positive_fraction`); False gives the
        sharp per-sample switch of the scalar path.
        """
        t = kin.period_samples(n)
        return t, motion_basis(Motion.from_kinematics(kin, t), self.terms, induced,
                               self.pivot, kin.beta, kin.k, cell_average)

    def forces(self, kin: Kinematics, induced: InducedVelocity, n: int = 2000,
               cell_average: bool = True, contributions: bool = True):
        """``(t, F̂x, F̂z, contributions)`` over one period for a given induced velocity.

        ``contributions`` maps each physical term (:data:`CONTRIBUTION_OF`)
        to its (F̂x, F̂z); ``contributions=False`` skips it (returns ``{}``).
        The force of :meth:`wrench`.
        """
        t, fx, fz, _, contrib, _ = self.wrench(kin, induced, n, cell_average, contributions)
        return t, fx, fz, contrib

    def wrench(self, kin: Kinematics, induced: InducedVelocity, n: int = 2000,
               cell_average: bool = True, contributions: bool = True):
        """``(t, F̂x, F̂z, M̂, contributions, moment_contributions)`` over one period.

        The force ``F̂ = Σ c_j B_j`` (:func:`motion_basis`) and its moment
        about the pivot, ``M̂`` (:func:`moment_basis` of the force without
        its added-mass term, with this model's moment constants), nose up
        > 0.  ``moment_contributions`` maps ``circulatory`` and
        ``noncirculatory`` (:data:`MOMENT_CONTRIBUTION_OF`) to their moments.
        """
        t, basis = self.basis(kin, induced, n, cell_average)
        c = self.constants
        names = list(basis)
        coef = np.array([getattr(c, name) for name in names])
        bx = np.array([basis[name][0] for name in names])
        bz = np.array([basis[name][1] for name in names])
        fx, fz = coef @ bx, coef @ bz
        fx_c, fz_c = fx, fz
        if 'g_am' in basis:
            fx_c, fz_c = fx - c.g_am * basis['g_am'][0], fz - c.g_am * basis['g_am'][1]
        mb = moment_basis(Motion.from_kinematics(kin, t), self.terms, induced, fx_c, fz_c,
                          self.pivot, kin.beta)
        parts = {k: (b if k == 'fixed' else getattr(c, k) * b) for k, b in mb.items()}
        m = sum(parts.values())
        contrib: Dict[str, Pair] = {}
        mcontrib: Dict[str, np.ndarray] = {}
        if contributions:
            for i, name in enumerate(names):
                key = CONTRIBUTION_OF[name]
                px, pz = contrib.get(key, (0.0, 0.0))
                contrib[key] = (px + coef[i] * bx[i], pz + coef[i] * bz[i])
            for name, part in parts.items():
                key = MOMENT_CONTRIBUTION_OF[name]
                mcontrib[key] = mcontrib.get(key, 0.0) + part
        return t, fx, fz, m, contrib, mcontrib

    def predict(self, kin: Kinematics, n: int = 2000,
                mean_forces: Optional[Sequence[float]] = None, tol: float = 1e-9,
                max_iter: int = 200) -> ExtendedResult:
        """Forces over one period.

        Induced velocity (eq. 2.76): zero when ``terms.induced`` is off; from
        ``mean_forces`` when given (like NPAM Option 1); otherwise the
        self-consistent fixed point of mean forces → v_i → forces → means
        (like NPAM Option 2; Anderson(1)-accelerated, stops when both means
        change by less than ``tol``; the added-mass force has zero mean and
        does not enter).  ``converged`` is False when ``max_iter`` is reached
        (the sampled mean jumps by O(1/n) when a sample changes the sign of
        α_eff, which can stall the iteration at that level; ``residual``
        reports it).
        """
        if not self.terms.induced:
            iv = InducedVelocity(0.0, 0.0)
            return self._result(kin, iv, n, 1, True, 0.0)
        if mean_forces is not None:
            iv = induced_velocity(check_finite('mean_forces[0]', mean_forces[0]),
                                  check_finite('mean_forces[1]', mean_forces[1]), kin.h0)
            return self._result(kin, iv, n, 1, True, 0.0)
        # converge on a coarse grid first (cheap), then polish on the n-sample grid
        x, total = np.zeros(2), 0
        for grid in ((min(int(n), COARSE_SAMPLES),) if n > COARSE_SAMPLES else ()) + (n,):
            x, iv, it, ok, res = self._fixed_point(kin, grid, x, tol, int(max_iter))
            total += it
        return self._result(kin, iv, n, total, ok, res)

    def _fixed_point(self, kin: Kinematics, n: int, x: np.ndarray, tol: float, max_iter: int):
        """Anderson(1) iteration of the period-mean forces on an ``n``-sample grid."""
        t = kin.period_samples(n)
        motion = Motion.from_kinematics(kin, t)
        prev_x = prev_r = None
        res = math.inf
        iv = InducedVelocity(0.0, 0.0)
        for it in range(1, max_iter + 1):
            iv = induced_velocity(x[0], x[1], kin.h0, iv.speed)
            basis = motion_basis(motion, self.terms, iv, self.pivot, kin.beta, kin.k, True)
            mx = sum(getattr(self.constants, k) * b[0].mean() for k, b in basis.items())
            mz = sum(getattr(self.constants, k) * b[1].mean() for k, b in basis.items())
            r = np.array([mx, mz]) - x
            res = float(np.max(np.abs(r)))
            if res < tol:
                return x, iv, it, True, res
            new = x + r
            if prev_x is not None:
                dr = r - prev_r
                den = float(dr @ dr)
                if den > 0.0:
                    new = new - (float(r @ dr) / den) * ((x - prev_x) + dr)
            prev_x, prev_r = x, r
            x = new
        return x, iv, max_iter, False, res

    def _result(self, kin, iv, n, it, ok, res) -> ExtendedResult:
        t, fx, fz, m, contrib, mcontrib = self.wrench(kin, iv, n)
        return ExtendedResult(t, fx, fz, contrib, iv, float(fx.mean()), float(fz.mean()),
                              it, ok, res, m, mcontrib)

    def mean_circulation(self, kin: Kinematics, induced: InducedVelocity,
                         n: int = COARSE_SAMPLES) -> float:
        """Period mean of the (unlagged) circulation Γ̂ — the lag's settled mean (C(0) = 1).

        What a causal Wagner filter starts from so that its slow pole (time
        constant ≈ 11 c/U∞, about 2.5 periods at k = 1.41) has no start-up
        transient of the mean.
        """
        t = kin.period_samples(n)
        circ, _ = circulation_basis(Motion.from_kinematics(kin, t), self.terms, induced,
                                    self.pivot, kin.beta, True)
        return float(sum(getattr(self.constants, name) * g.mean() for name, g in circ.items()))

    def state(self, induced: InducedVelocity, dt: float, beta: float = 0.0) -> 'ExtendedState':
        """Per-sample evaluator for a sample interval ``dt`` [c/U∞] (onboard path)."""
        return ExtendedState(self, induced, dt, beta)


class ExtendedState:
    """Per-sample extended-model force (plain floats; the estimator's hot path).

    The Wagner lag, if on, is Jones' causal filter (:class:`WagnerFilter`,
    inlined; the lag is linear, so the total circulation is filtered once;
    ``'theodorsen'`` is run as Jones, ``'travel'`` with per-sample decays
    ``exp(−2 b_i Û dt)``).
    Inputs per sample: ḣ, ḧ, θ, θ̇, θ̈ (t̂ derivatives), at the fixed
    sample interval ``dt`` [c/U∞]; the induced velocity is given.  The sign
    switch is the sharp one of eq. 2.39 (``cell_average=False`` of
    :func:`motion_basis`).  :meth:`force_scalar` gives the force,
    :meth:`wrench_scalar` the force and the moment about the pivot
    (:func:`moment_basis`); both advance the lag by one sample, so call one
    of them per sample.
    """

    def __init__(self, model: ExtendedModel, induced: InducedVelocity, dt: float,
                 beta: float = 0.0):
        """Prepare constants for the fast path."""
        self.model = model
        self.induced = induced
        c, tm = model.constants, model.terms
        lag = WagnerFilter(dt) if tm.wagner != 'none' else None
        self.lag = lag
        self.x1 = self.x2 = 0.0
        self._p = (1.0 + induced.u, induced.w, math.sin(beta), math.cos(beta), beta,
                   0.5 * c.cl_pos, 0.5 * c.cl_neg, 0.5 * c.cl_sin if tm.sine_lift else 0.0,
                   0.5 * c.cl_lev if tm.lev else 0.0, 0.5 * c.cd0, 0.5 * c.cd2,
                   ADDED_MASS * c.g_am if tm.added_mass else 0.0,
                   math.pi * (0.75 - model.pivot) * c.g_rot if tm.rotational else 0.0,
                   0.5 - model.pivot, tm.formulation == 'wind', lag is not None,
                   lag.direct if lag else 1.0, JONES_A[0], JONES_A[1],
                   lag.decay[0] if lag else 0.0, lag.decay[1] if lag else 0.0,
                   tm.wagner == 'travel')
        # 'travel': the decays depend on Û per sample, exp(−2 b_i Û dt)
        self._travel = (-2.0 * JONES_B[0] * dt, -2.0 * JONES_B[1] * dt)
        # moment (moment_basis): centre of pressure and non-circulatory gain
        self._m = (model.pivot - c.xcp0, c.xcp_sep, tm.cop_law == 'sin2',
                   c.g_am_moment if tm.added_mass else 0.0)

    def reset(self, circulation: float = 0.0) -> None:
        """Set the Wagner states to a settled circulation Γ̂ (default 0: impulsive start).

        For a motion already running, start them on the period mean
        (:meth:`ExtendedModel.mean_circulation`): no start-up transient of the mean.
        """
        self.x1 = self.x2 = float(circulation)

    def force_scalar(self, hdot: float, hddot: float, theta: float, thetadot: float,
                     thetaddot: float) -> Tuple[float, float]:
        """``(F̂x, F̂z)`` of one sample: the force of :meth:`wrench_scalar`."""
        fx, fz, _ = self.wrench_scalar(hdot, hddot, theta, thetadot, thetaddot)
        return fx, fz

    def wrench_scalar(self, hdot: float, hddot: float, theta: float, thetadot: float,
                      thetaddot: float) -> Tuple[float, float, float]:
        """``(F̂x, F̂z, M̂)`` of one sample: :meth:`force_scalar` and the moment, plain floats.

        ``M̂ = (x_p − x_cp(α)) F̂_n + g_am_moment M̂_nc`` about the pivot, nose up
        > 0, ``M/(ρ U∞² c²)``: the chord-normal part ``F̂_n`` of the force
        without its added-mass term at ``x_cp = xcp0 + xcp_sep f(α_eff)``,
        and the non-circulatory moment (:func:`moment_basis`,
        :func:`noncirculatory_moment`); the force's terms are those of
        :func:`motion_basis`.
        """
        (ux, w, sb, cb, beta, clp, cln, cls, clv, cd0, cd2, am, rot, hm, wind, lag, d0, a1,
         a2, e1, e2, travel) = self._p
        vx = ux - hdot * sb
        vz = w - hdot * cb
        speed = math.sqrt(vx * vx + vz * vz)
        alpha = theta - math.atan2(-vz, vx)
        s, c = math.sin(theta), math.cos(theta)
        gam = speed * (clp if alpha >= 0.0 else cln)
        if cls or clv:
            us, uc = s * vx + c * vz, c * vx - s * vz
            if cls:
                gam += 2.0 * cls * us * uc / speed
            if clv:
                gam += clv * us * abs(us) / speed
        if rot:
            gam += rot * thetadot
        if lag:
            if travel:
                e1, e2 = math.exp(self._travel[0] * speed), math.exp(self._travel[1] * speed)
            x1, x2 = self.x1, self.x2
            self.x1 = gam + e1 * (x1 - gam)
            self.x2 = gam + e2 * (x2 - gam)
            gam = d0 * gam + a1 * x1 + a2 * x2
        drag = speed * (cd0 + cd2 * alpha * alpha)
        if wind:
            fx = drag * vx - gam * vz
            fz = gam * vx + drag * vz
        else:
            gam *= speed
            drag *= speed
            fx = gam * s + drag * c
            fz = gam * c - drag * s
        lever, xsep, sq, gm = self._m
        sa = math.sin(alpha)
        m = (lever - xsep * (sa * sa if sq else abs(sa))) * (fx * s + fz * c)
        if not (am or gm):
            return fx, fz, m
        if beta:
            sb, cb = math.sin(theta - beta), math.cos(theta - beta)
        else:
            sb, cb = s, c
        vn = hdot * cb - s - hm * thetadot
        q = hdot * thetadot * sb + thetadot * c + hm * thetaddot - hddot * cb    # −v̇_n
        a = am * q
        b = am * vn * thetadot
        if gm:
            m -= gm * (hm * ADDED_MASS * q + ADDED_INERTIA * thetaddot
                       + 0.25 * ADDED_MASS * (hdot * sb + c) * thetadot)
        return fx + a * s - b * c, fz + a * c + b * s, m


__all__ = ['ADDED_MASS', 'JONES_A', 'JONES_B', 'Motion', 'harmonic_accelerations',
           'CausalDerivative', 'normal_velocity', 'added_mass_force',
           'theodorsen_noncirculatory_lift', 'added_mass_moment', 'ADDED_INERTIA',
           'noncirculatory_moment', 'noncirculatory_moment_parts', 'effective_angle',
           'moment_basis', 'MOMENT_CONTRIBUTION_OF',
           'force_law_moment',
           'rotational_circulation', 'theodorsen',
           'jones_transfer', 'wagner_jones', 'periodic_filter', 'periodic_jones_travel',
           'WagnerFilter',
           'LinearTheoryResult', 'theodorsen_garrick', 'garrick_heave_mean_thrust', 'Terms',
           'ExtendedConstants', 'circulation_basis', 'motion_basis', 'ExtendedResult',
           'ExtendedModel', 'ExtendedState', 'MomentumDomainError']
