"""Discrete-vortex model of the flapping airfoil with leading-edge shedding (LDVM).

The quasi-steady models (NPAM, :mod:`npam_ros.models.unsteady`) replace the wake by
momentum theory and a lag.  This module resolves it: the airfoil is a flat
plate (thin-airfoil theory; its thickness enters through the pressure on its
slopes, :func:`thickness_force`), every time step sheds a trailing-edge vortex
(Kutta condition), and a leading-edge vortex is shed whenever the
leading-edge suction parameter exceeds a critical value — the
LESP-modulated discrete-vortex method (LDVM) of Ramesh, Gopalarathnam,
Granlund, Ol & Edwards (2014), *J. Fluid Mech.* 751:500–538.  The free
vortices convect with the local velocity, so the wake's roll-up, the
Wagner effect, wake capture and the leading-edge vortex all follow from
the motion; the added mass is in the bound vorticity.

Convention (``docs/conventions.md``): nondimensional with c, U∞ and ρ;
ground frame with the free stream ``+x``, ``z`` up; the wing's pivot moves
with ``ĥ e_p``, ``e_p = (sin β, cos β)``, and pitches nose up by θ.
Circulation is **clockwise positive** (a positive bound circulation gives
lift with the stream from the left).  Airfoil axes: ``e_t = (cos θ, −sin θ)``
from the leading to the trailing edge, ``e_n = (sin θ, cos θ)``.

Equations (each is the function named beside it):

* thin-airfoil vortex sheet (Katz & Plotkin 2001 §5.2, §13.8; Ramesh et al.
  2014 §2), with ``ξ = (1 − cos ϑ)/2``::

      γ(ϑ) = 2 [A0 (1 + cos ϑ)/sin ϑ + Σ An sin nϑ]
      A0 = (1/π) ∫ W dϑ,  An = −(2/π) ∫ W cos nϑ dϑ       (fourier_coefficients)
      W(ξ) = sin θ − ḣ cos(θ − β) + (ξ − x_p) θ̇ + u_ind·e_n   (simulate)

  ``W`` is the flow through the plate (relative to it, along ``e_n``) that
  the sheet must cancel; steady flat plate: ``A0 = sin α``, ``Cl = 2π sin α``;
* bound circulation ``Γ_b = π (A0 + A1/2)`` and first moment
  ``∫ γ ξ dξ = (π/4)(A0 + A1 − A2/2)``                     (bound_impulse);
* relaxed trailing-edge condition (``kutta`` = κ < 1, a viscous section
  that does not carry the Kutta circulation): the sheet gains the
  trailing-edge-singular term ``2 B (1 − cos ϑ)/sin ϑ``, the mirror image of
  the leading-edge term, which induces a uniform through-flow of ``+B``
  where ``A0``'s induces ``−A0``; its circulation is ``π B`` and its first
  moment ``(3π/4) B``.  With ``Ā`` the Kutta coefficients of the same ``W``
  the sheet is ``A0 = Ā0 + B``, ``B = −(1 − κ)/2 (Ā0 + Ā1/2)``, so that
  ``Γ_b = κ π (Ā0 + Ā1/2)``: κ scales the circulatory part and leaves the
  non-circulatory (added-mass) sheet ``∝ cos ϑ/sin ϑ`` whole.  κ = 1 is the
  Kutta condition, κ = 0 a plate that sheds nothing (relaxed_sheet);
* Kelvin: ``Γ_b + Σ Γ_v = 0`` fixes the new trailing-edge vortex; when
  ``|A0| > LESP_c`` a leading-edge vortex is shed too, with strength making
  ``|A0| = LESP_c`` (Ramesh et al. 2014 §2)            (simulate);
* blob velocity with a Vatistas (n = 2) core of radius ``δ = 1.3 Δt̂``
  (Ramesh et al. 2014 §2)                                 (blob_velocity);
* force on the plate from the fluid impulse of all vorticity (Wu 1981;
  Saffman 1992 §3.2), ``F̂ = d/dt̂ Σ Γ (z, −x)`` (clockwise Γ)  (simulate);
  it holds the added mass, the leading-edge suction and the vortex lift;
* pitching moment about the pivot from the angular impulse of the same
  vorticity (Wu 1981; Saffman 1992 §3.3), in the frame of the fluid at
  rest far away (``r' = r − t̂ e_x``; the angular impulse, unlike the
  impulse, is not Galilean invariant), about the point of that frame where
  the pivot is at the instant::

      M̂ = d/dt̂ ½ Σ Γ |r' − r'_p(t̂_n)|²       (nose up > 0, clockwise Γ)

  the bound sheet's share from its moments ``∫ γ ξ^k dξ``, k = 0, 1, 2
  (:func:`bound_moments`); the friction, the lost suction and the thickness
  force act along the chord, through a pivot on it, and add no moment
                                                          (simulate);
* skin friction along the chord, laminar Blasius on both faces,
  ``C_f = 2 · 1.328/√(Re |V_t|)``, times a factor ``friction`` (1 = theory)
  (friction_force);
* leading-edge suction realised: potential flow puts ``Ŝ = π A0²`` on the
  leading edge (Garrick 1936; Katz & Plotkin 2001 §5.3); a viscous section
  realises a fraction ``suction`` of it, the rest acts along ``e_t``:
  ``F̂_lost = (1 − suction) π A0² e_t``                     (suction_loss);
* chordwise pressure force on the section's thickness (``thickness`` =
  t/c of a NACA four-digit symmetric section, 0 = flat plate), first order
  in t/c: ``F̂_T = ∫ (p_u + p_l) y_t'(ξ) dξ`` along ``e_t``, with the two
  faces' pressures from the unsteady Bernoulli equation in the ground frame
  on the plate's flow::

      p_u + p_l = −w_t² + w_n² − 2 w_n f_n − (2 γ_s γ_r + γ_r²)/4 + 2 Σ ż_i·u_i

  ``w_t = (e_x + u)·e_t`` and ``f_n = (e_x + u)·e_n`` the free stream plus
  the free vortices' velocity ``u`` along and across the chord, ``w_n`` the
  plate's own normal velocity, ``γ = γ_s + γ_r`` the sheet (``γ_s`` its
  leading-edge-singular ``A0`` term, whose square is the leading-edge
  suction ``π A0²`` already in the impulse), ``ż_i`` the velocity of free
  vortex ``i`` and ``u_i`` its velocity at the chord point.  A flat plate
  has no surface facing along its chord, so its chordwise force is the
  leading-edge suction alone; a thick one feels the low pressure under a
  vortex on its slopes: suction forward of the maximum thickness (ξ = 0.3),
  drag aft of it.  The section is the closed-trailing-edge NACA 0012 of
  the OpenFOAM mesh; steady attached flow gives ``F̂_T = 0`` (d'Alembert
  kept)                                                   (thickness_force).

The hot loop runs over time steps (each vectorised over all vortices; the
default four periods of 125 steps shed up to ~900 vortices).  It is an
update-rate model: :func:`periodic_forces` (:func:`periodic_wrench` with
the moment) gives one period of the periodic response to harmonic
kinematics, which the estimator computes once per identified motion
(:mod:`npam_ros.estimator.core`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import time
from typing import Optional, Tuple

import numpy as np

from npam_ros.core.kinematics import Kinematics
from npam_ros.core.section import naca_thickness_slope
from npam_ros.core.validation import check_positive, check_range
from npam_ros.models.jit import compiled
from npam_ros.models.moment import MomentLaw
from npam_ros.models.unsteady import force_law_moment, Motion, with_pitch_added_mass

N_THETA = 64
"""Midpoint nodes in ϑ ∈ (0, π) on the chord (Fourier integrals, bound vortices)."""
_TH = (np.arange(N_THETA) + 0.5) * math.pi / N_THETA
_DTH = math.pi / N_THETA
XI = 0.5 * (1.0 - np.cos(_TH))
"""Chord positions of the nodes, ξ = x/c from the leading edge."""
_COS = np.cos(np.outer(np.arange(4), _TH))
_SIN = np.sin(np.outer(np.arange(1, 4), _TH))
_QUAD = 0.5 * np.sin(_TH) * _DTH
"""Weights of ``∫₀¹ f dξ`` on the nodes."""
LAMB_OSEEN = 4.0 * 1.25643
"""Lamb–Oseen vortex: its radius of peak swirl grows as ``r² = 4 · 1.25643 ν t``."""
BLASIUS = 1.328
"""Laminar flat-plate skin-friction constant, ``C_f = 1.328/√Re_x`` per face (Blasius 1908)."""


@dataclass(frozen=True)
class VortexParams:
    """Physical and numerical parameters of the vortex model.

    Attributes
    ----------
    lesp_crit: critical leading-edge suction parameter ``LESP_c`` (= |A0|
        at which the leading edge sheds; ``inf`` = attached flow, no LEV).
    friction: factor on the laminar Blasius skin friction (1 = theory,
        0 = inviscid).
    suction: fraction of the potential-flow leading-edge suction the
        section realises, in [0, 1] (1 = potential flow).
    reynolds: chord Reynolds number ``U∞ c/ν`` of the friction (> 0).
    steps_per_period: time steps per period (≥ 32).
    periods: periods simulated (≥ 2).
    average_from: first period (0-based) of the phase average of the output.
    core: vortex-core radius over the time step (δ = core · Δt̂).
    far_wake: chords downstream beyond which vortices no longer induce
        velocity (they keep their circulation and impulse).
    diffusion: factor on the viscous growth of the free vortices' cores
        (Lamb–Oseen at ``reynolds``: ``δ² = δ0² + 5.03 diffusion · age/Re``;
        0 = cores keep ``δ0``).
    kutta: trailing-edge condition κ in [0, 1]: the bound circulation is κ
        times the Kutta circulation of the same through-flow (1 = Kutta;
        see :func:`relaxed_sheet`).
    lesp_local: shed when ``|A0| > LESP_c |V_LE|`` (the leading edge's
        kinematic air speed in U∞ units) instead of ``|A0| > LESP_c``.
    thickness: t/c of the NACA four-digit symmetric section whose slopes
        carry the chordwise pressure force (:func:`thickness_force`), in
        [0, 0.3]; 0 = flat plate.  The database's NACA 0012 is 0.12.
    """

    lesp_crit: float = 0.2
    friction: float = 1.0
    suction: float = 1.0
    reynolds: float = 1000.0
    steps_per_period: int = 125
    periods: int = 4
    average_from: int = 1
    core: float = 1.3
    far_wake: float = 20.0
    diffusion: float = 0.0
    kutta: float = 1.0
    lesp_local: bool = False
    thickness: float = 0.0

    def __post_init__(self):
        """Validate every field; raise ValueError naming it."""
        if self.lesp_crit != math.inf:
            check_positive('lesp_crit (critical LESP; inf = no leading-edge shedding)',
                           self.lesp_crit)
        check_range('friction (factor on Blasius)', self.friction, 0.0, None)
        check_range('suction (realised fraction of the leading-edge suction)', self.suction,
                    0.0, 1.0)
        check_positive('reynolds (chord Reynolds number)', self.reynolds)
        for name, low, high in (('steps_per_period', 32, 100_000), ('periods', 2, 1000)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise ValueError(f'{name} = {value!r} is invalid: allowed an integer in '
                                 f'[{low}, {high}]')
            check_range(name, value, low, high)
        check_range('average_from (first averaged period)', self.average_from, 0,
                    self.periods - 1)
        check_positive('core (vortex core / time step)', self.core)
        check_positive('far_wake (chords)', self.far_wake)
        check_range('diffusion (factor on the viscous core growth)', self.diffusion, 0.0, None)
        check_range('kutta (trailing-edge condition: Γ_b / Kutta Γ_b)', self.kutta, 0.0, 1.0)
        check_range('thickness (t/c of the NACA four-digit section)', self.thickness, 0.0, 0.3)


@dataclass(frozen=True)
class VortexResult:
    """A simulated history (arrays over time steps, nondimensional).

    ``t`` [c/U∞]; ``fx, fz`` force on the airfoil F̂ (impulse + friction +
    lost suction); ``m`` the pitching moment about the pivot,
    ``M̂ = M/(ρ U∞² c²)``, nose up > 0 (angular impulse; see the module doc);
    ``fx_friction, fz_friction`` the friction part;
    ``sx, sz`` the full potential suction ``π A0² e_t`` (the lost part is
    ``(1 − suction)`` of it); ``fx_thickness, fz_thickness`` the pressure
    force on the thickness (:func:`thickness_force`, in ``fx, fz``);
    ``a0`` the LESP (A0);
    ``lev`` whether a leading-edge vortex was shed at the step;
    ``n_vortices`` free vortices inducing velocity after the step;
    ``wake`` (complex ``x + i z``) and ``wake_gamma`` the free vortices
    within ``far_wake`` at the last step, and ``wake_lev`` which of them
    were shed at the leading edge (a snapshot for figures).
    """

    t: np.ndarray
    fx: np.ndarray
    fz: np.ndarray
    fx_friction: np.ndarray
    fz_friction: np.ndarray
    sx: np.ndarray
    sz: np.ndarray
    a0: np.ndarray
    lev: np.ndarray
    n_vortices: np.ndarray
    wake: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=complex))
    wake_gamma: np.ndarray = field(default_factory=lambda: np.zeros(0))
    wake_lev: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    probe_velocity: Optional[np.ndarray] = None
    fx_thickness: Optional[np.ndarray] = None
    fz_thickness: Optional[np.ndarray] = None
    m: Optional[np.ndarray] = None


def fourier_coefficients(w: np.ndarray) -> np.ndarray:
    """``A0..A3`` of the sheet cancelling the through-flow ``w`` at the nodes (see module doc).

    ``w``: shape ``(N_THETA,)`` or ``(N_THETA, m)`` (m right-hand sides).
    """
    a = -(2.0 / math.pi) * _DTH * np.tensordot(_COS, w, axes=(1, 0))
    a[0] = (1.0 / math.pi) * _DTH * np.sum(w, axis=0)
    return a


def relaxed_sheet(abar: np.ndarray, kutta: float) -> np.ndarray:
    """Sheet ``(A0, A1, A2, A3, B)`` for the Kutta coefficients ``abar`` = ``Ā0..Ā3``.

    ``B = −(1 − κ)/2 (Ā0 + Ā1/2)`` is the trailing-edge-singular term and
    ``A0 = Ā0 + B`` keeps the through-flow cancelled (module doc), so
    ``Γ_b = κ π (Ā0 + Ā1/2)``.  Linear: ``abar`` may have extra columns
    (shape ``(4,)`` or ``(4, m)`` → ``(5,)`` or ``(5, m)``).
    """
    b = -0.5 * (1.0 - kutta) * (abar[0] + 0.5 * abar[1])
    return np.concatenate([(abar[0] + b)[None], abar[1:4], np.asarray(b)[None]])


def _b(a: np.ndarray) -> float:
    return a[4] if len(a) > 4 else 0.0


def bound_circulation(a: np.ndarray) -> float:
    """``Γ_b = π (A0 + A1/2 + B)`` (clockwise positive, units U∞ c; ``B = a[4]`` or 0)."""
    return math.pi * (a[0] + 0.5 * a[1] + _b(a))


def shed(a_all: np.ndarray, g_free: float, v_le: float, params: VortexParams
         ) -> Tuple[np.ndarray, float, float]:
    """The sheet and the circulations of the vortices shed in one step (LDVM, module doc).

    ``a_all``: the sheet (:func:`relaxed_sheet`, shape ``(5, 3)``) of the
    flow without new vortices and per unit circulation of the new trailing-
    and leading-edge vortices; ``g_free`` the free vortices' circulation and
    ``v_le`` the leading edge's kinematic air speed (U∞ c, U∞).  Kelvin's
    theorem ``Γ_b + Γ_free + Γ_TEV + Γ_LEV = 0`` gives ``Γ_TEV`` with no LEV;
    if then ``|A0|`` exceeds LESP_c (× ``|v_le|`` with ``lesp_local``), the
    LEV is shed with ``A0`` held at ±that value (Ramesh et al. 2014).
    Returns the sheet ``A``, ``Γ_TEV`` and ``Γ_LEV``.
    """
    a_base, a_t, a_l = a_all[:, 0], a_all[:, 1], a_all[:, 2]
    kb, kt, kl = bound_circulation(a_base), bound_circulation(a_t), bound_circulation(a_l)
    g_tev = -(kb + g_free) / (kt + 1.0)
    a = a_base + g_tev * a_t
    g_lev = 0.0
    crit = params.lesp_crit * abs(v_le) if params.lesp_local else params.lesp_crit
    if abs(a[0]) > crit:
        target = math.copysign(crit, a[0])
        m = np.array([[a_t[0], a_l[0]], [kt + 1.0, kl + 1.0]])
        g_tev, g_lev = np.linalg.solve(m, [target - a_base[0], -(kb + g_free)])
        a = a_base + g_tev * a_t + g_lev * a_l
    return a, g_tev, g_lev


def bound_impulse(a: np.ndarray, r_le: np.ndarray, e_t: np.ndarray) -> np.ndarray:
    """``Σ Γ (z, −x)`` of the bound sheet: ``Γ_b (z, −x)_LE + M1 (e_tz, −e_tx)``.

    ``M1 = ∫ γ ξ dξ = (π/4)(A0 + A1 − A2/2 + 3B)`` is the sheet's first moment
    about the leading edge ``r_le`` along the chord ``e_t``.
    """
    gb = bound_circulation(a)
    m1 = 0.25 * math.pi * (a[0] + a[1] - 0.5 * a[2] + 3.0 * _b(a))
    return np.array([gb * r_le[1] + m1 * e_t[1], -gb * r_le[0] - m1 * e_t[0]])


def bound_moments(a: np.ndarray) -> Tuple[float, float, float]:
    """``(∫ γ dξ, ∫ γ ξ dξ, ∫ γ ξ² dξ)`` of the sheet ``a`` (ξ from the leading edge).

    With ``ξ = (1 − cos ϑ)/2`` the integrals of the sheet's terms are exact:
    ``Γ_b = π (A0 + A1/2 + B)``, ``M1 = (π/4)(A0 + A1 − A2/2 + 3B)`` and
    ``M2 = π (A0/8 + 5 A1/32 − A2/8 + A3/32 + 5B/8)``.
    """
    b = _b(a)
    return (math.pi * (a[0] + 0.5 * a[1] + b),
            0.25 * math.pi * (a[0] + a[1] - 0.5 * a[2] + 3.0 * b),
            math.pi * (a[0] / 8.0 + 5.0 * a[1] / 32.0 - a[2] / 8.0 + a[3] / 32.0
                       + 5.0 * b / 8.0))


def node_circulations(a: np.ndarray) -> np.ndarray:
    """Circulation of the sheet per node, ``∫ γ dξ`` over each ϑ cell (midpoint rule)."""
    return _DTH * (a[0] * (1.0 + np.cos(_TH)) + (a[1:4] @ _SIN) * np.sin(_TH)
                   + _b(a) * (1.0 - np.cos(_TH)))


def blob_velocity(targets: np.ndarray, sources: np.ndarray, gamma: np.ndarray,
                  delta) -> np.ndarray:
    """Velocity (complex ``u + i w``) at ``targets`` of clockwise blobs at ``sources``.

    Positions are complex ``x + i z``; ``gamma`` is ``(m,)`` or ``(m, r)``
    (r sets of strengths); ``delta`` one core radius or one per source.
    Vatistas (n = 2) core of radius δ:
    ``u + i w = Σ Γ (d_z − i d_x) / (2π √(|d|⁴ + δ⁴))``, ``d = target − source``
    (a point vortex for ``|d| ≫ δ``).  The sums run in one compiled loop
    (:func:`npam_ros.models.jit.compiled`).
    """
    gamma = np.asarray(gamma, dtype=float)
    targets = np.asarray(targets, dtype=complex)
    if sources.size == 0:
        return np.zeros(targets.shape + gamma.shape[1:], dtype=complex)
    g = np.ascontiguousarray(gamma.reshape(gamma.shape[0], -1).T)
    d4 = np.ascontiguousarray(np.broadcast_to(np.asarray(delta, dtype=float) ** 4,
                                              sources.shape), dtype=float)
    tx, tz = np.ascontiguousarray(targets.real).ravel(), np.ascontiguousarray(targets.imag).ravel()
    out = np.empty((tx.size, g.shape[0]), dtype=complex)
    compiled(_blob_sums)(tx, tz, np.ascontiguousarray(sources.real),
                         np.ascontiguousarray(sources.imag), g, d4, out.real, out.imag)
    return out.reshape(targets.shape + gamma.shape[1:])


def _blob_sums(tx, tz, sx, sz, g, d4, u, w):
    """``u + i w`` of :func:`blob_velocity` for targets ``(tx, tz)``, sources ``(sx, sz)``.

    ``g`` is ``(r, m)``, ``d4`` the sources' ``δ⁴``; ``u`` and ``w`` ``(n, r)``
    (written in place).
    """
    c = 0.5 / math.pi
    m = sx.size
    kx = np.empty(m)
    kz = np.empty(m)
    for i in range(tx.size):
        for j in range(m):
            dx = tx[i] - sx[j]
            dz = tz[i] - sz[j]
            q = dx * dx + dz * dz
            k = c / math.sqrt(q * q + d4[j])
            kx[j] = dx * k
            kz[j] = dz * k
        for r in range(g.shape[0]):
            a = 0.0
            b = 0.0
            for j in range(m):
                a += kz[j] * g[r, j]
                b += kx[j] * g[r, j]
            u[i, r] = a
            w[i, r] = -b


def warm_up() -> float:
    """Compile :func:`blob_velocity`'s loop, or load it from the cache, now; seconds taken."""
    t0 = time.perf_counter()
    blob_velocity(np.zeros(1, dtype=complex), np.ones(1, dtype=complex), np.ones(1), 0.1)
    return time.perf_counter() - t0


_LE_SHAPE = (1.0 + np.cos(_TH)) / np.sin(_TH)
_TE_SHAPE = (1.0 - np.cos(_TH)) / np.sin(_TH)
_SLOPE_WEIGHTS = naca_thickness_slope(XI, 1.0) * _QUAD
"""``y_t'(ξ) dξ`` on the nodes per unit t/c (the slope is linear in t/c)."""


def _gamma_parts(a: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """The sheet at the nodes, ``(γ_s, γ_r)``: its ``A0`` term and the rest (module doc)."""
    return 2.0 * a[0] * _LE_SHAPE, 2.0 * (a[1:4] @ _SIN) + 2.0 * _b(a) * _TE_SHAPE


def thickness_force(u: np.ndarray, u_conv: np.ndarray, a: np.ndarray, e_t: complex,
                    e_n: complex, v_nodes: np.ndarray, thickness: float) -> float:
    """Chordwise pressure force ``F̂_T`` on the thickness (along ``e_t``; module doc).

    ``F̂_T = ∫₀¹ (p_u + p_l) y_t'(ξ) dξ``, first order in t/c, on the
    nodes (``∫ f dξ = Σ f sin ϑ/2 Δϑ``, which the ``1/√ξ`` slope and sheet
    keep finite).  ``u``: the free vortices' velocity at the nodes (complex);
    ``u_conv``: ``Σ ż_i·u_i`` there (the free vortices' ``−∂φ/∂t``);
    ``a``: the sheet; ``v_nodes``: the plate's velocity at the nodes
    (complex); unit ``ρ U∞² c``.  ``> 0`` pushes towards the trailing edge.
    """
    if thickness == 0.0:
        return 0.0
    w = 1.0 + u
    wt = (w * np.conj(e_t)).real
    fn = (w * np.conj(e_n)).real
    wn = (v_nodes * np.conj(e_n)).real
    gs, gr = _gamma_parts(a)
    p_sum = -wt * wt + wn * wn - 2.0 * wn * fn - 0.25 * gr * (2.0 * gs + gr) + 2.0 * u_conv
    return thickness * float(p_sum @ _SLOPE_WEIGHTS)


def friction_force(vt: np.ndarray, e_t: np.ndarray, params: VortexParams) -> np.ndarray:
    """Skin friction on both faces along the chord, ``½ C_f |V_t| V_t e_t`` (F̂ units).

    ``V_t`` is the chordwise air speed relative to the mid-chord (along
    ``e_t``); ``C_f = 2 · 1.328 / √(Re |V_t|)`` (Blasius, both faces) times
    ``params.friction``.  Shapes: ``vt (m,)``, ``e_t (m, 2)`` → ``(m, 2)``.
    """
    speed = np.maximum(np.abs(vt), 1e-9)
    cf = params.friction * 2.0 * BLASIUS / np.sqrt(params.reynolds * speed)
    return (0.5 * cf * speed * vt)[:, None] * e_t


def simulate(kin: Kinematics, params: VortexParams = VortexParams(),
             pivot: float = 0.25, probes: Optional[np.ndarray] = None) -> VortexResult:
    """March the vortex model through ``params.periods`` periods of ``kin``.

    Returns the history at ``t̂_n = n Δt̂`` for ``n = 0 … N−1``
    (``Δt̂ = T̂/steps_per_period``); the force is the central difference of
    the impulse (one-sided at the ends).  ``probes`` (complex ``x + i z``,
    fixed in the ground frame): the velocity all vorticity (free and bound)
    induces there is recorded each step in ``VortexResult.probe_velocity``.
    """
    n_per = int(params.steps_per_period)
    dt = kin.period / n_per
    nstep = n_per * int(params.periods)
    delta = params.core * dt
    grow = LAMB_OSEEN * params.diffusion / params.reynolds    # δ² per unit age
    t = np.arange(nstep + 1) * dt
    h, hd = kin.plunge(t), kin.plunge_rate(t)
    th, thd = kin.pitch(t), kin.pitch_rate(t)
    ep = complex(math.sin(kin.beta), math.cos(kin.beta))
    et = np.cos(th) - 1j * np.sin(th)                 # LE → TE
    en = np.sin(th) + 1j * np.cos(th)
    r_piv = h * ep
    r_le, r_te = r_piv - pivot * et, r_piv + (1.0 - pivot) * et
    # flow through the plate from the motion (module doc, W without u_ind)
    w_kin = (np.sin(th) - hd * np.cos(th - kin.beta))[:, None] + np.outer(thd, XI - pivot)
    cap = 2 * nstep + 2
    pos = np.zeros(cap, dtype=complex)
    gam = np.zeros(cap)
    from_le = np.zeros(cap, dtype=bool)
    born = np.zeros(cap)
    nv = 0
    frozen_g, frozen_imp = 0.0, np.zeros(2)
    frozen_s1, frozen_s2 = 0j, 0.0            # Σ Γ r' and ½ Σ Γ |r'|² of the frozen wake
    imp = np.zeros((nstep + 1, 2))
    s1 = np.zeros(nstep + 1, dtype=complex)   # Σ Γ r' (fluid frame, r' = r − t̂)
    s2 = np.zeros(nstep + 1)                  # ½ Σ Γ |r'|²
    a0 = np.zeros(nstep + 1)
    lev = np.zeros(nstep + 1, dtype=bool)
    count = np.zeros(nstep + 1, dtype=int)
    f_thick = np.zeros(nstep + 1)
    last_tev = last_lev = None
    probes = None if probes is None else np.asarray(probes, dtype=complex)
    probe_v = None if probes is None else np.zeros((nstep + 1, probes.size), dtype=complex)
    for n in range(nstep + 1):
        e_t, e_n = et[n], en[n]
        nodes = r_le[n] + XI * e_t
        # candidate positions of the new trailing- and leading-edge vortices
        v_te = 1.0 - (hd[n] * ep - (1.0 - pivot) * thd[n] * e_n)
        v_le = 1.0 - (hd[n] * ep + pivot * thd[n] * e_n)
        p_tev = (r_te[n] + 0.5 * dt * v_te if last_tev is None
                 else r_te[n] + (last_tev - r_te[n]) / 3.0)
        p_lev = (r_le[n] + 0.5 * dt * v_le if last_lev is None
                 else r_le[n] + (last_lev - r_le[n]) / 3.0)
        cores = np.sqrt(delta * delta + grow * (t[n] - born[:nv])) if grow else delta
        u = blob_velocity(nodes, pos[:nv], gam[:nv], cores)
        unit = blob_velocity(nodes, np.array([p_tev, p_lev]), np.eye(2), delta)
        proj = np.column_stack([(u * e_n.conjugate()).real + w_kin[n],
                                (unit * e_n.conjugate()).real])
        # u·e_n of complex u and e_n is Re(u conj(e_n))
        a_all = relaxed_sheet(fourier_coefficients(proj), params.kutta)
        a, g_tev, g_lev = shed(a_all, float(gam[:nv].sum()) + frozen_g, v_le, params)
        a0[n] = a[0]
        pos[nv], gam[nv], from_le[nv], born[nv] = p_tev, g_tev, False, t[n]
        nv += 1
        last_tev = p_tev
        if g_lev != 0.0:
            pos[nv], gam[nv], from_le[nv], born[nv] = p_lev, g_lev, True, t[n]
            nv += 1
            last_lev = p_lev
            lev[n] = True
        else:
            last_lev = None                       # a new LEV sheet starts at the edge
        p, g = pos[:nv], gam[:nv]
        cores = (np.concatenate([np.sqrt(delta * delta + grow * (t[n] - born[:nv])),
                                 np.full(N_THETA, delta)]) if grow else delta)
        imp[n] = (bound_impulse(a, np.array([r_le[n].real, r_le[n].imag]),
                                np.array([e_t.real, e_t.imag]))
                  + [float(g @ p.imag), -float(g @ p.real)] + frozen_imp)
        # angular impulse in the fluid frame: free vortices, bound sheet, frozen wake
        pf, le = p - t[n], r_le[n] - t[n]
        gb, m1, m2 = bound_moments(a)
        s1[n] = complex(g @ pf) + gb * le + m1 * e_t + frozen_s1
        s2[n] = (0.5 * float(g @ (pf.real * pf.real + pf.imag * pf.imag))
                 + 0.5 * (gb * abs(le) ** 2 + 2.0 * m1 * (le * e_t.conjugate()).real + m2)
                 + frozen_s2)
        if probes is not None:
            probe_v[n] = blob_velocity(probes, np.concatenate([p, nodes]),
                                       np.concatenate([g, node_circulations(a)]), cores)
        if n == nstep:
            break
        # convect with the free stream, the free vortices and the bound sheet
        vel = 1.0 + blob_velocity(p, np.concatenate([p, nodes]),
                                  np.concatenate([g, node_circulations(a)]), cores)
        if params.thickness:
            # one kernel: the vortices' velocity at the nodes and Σ ż_i·u_i (columns 1, 2)
            uz = blob_velocity(nodes, p, np.column_stack([g, g * vel.real, g * vel.imag]),
                               cores[:nv] if np.ndim(cores) else cores)
            f_thick[n] = thickness_force(uz[:, 0], uz[:, 1].real + uz[:, 2].imag, a, e_t,
                                         e_n, hd[n] * ep - (XI - pivot) * thd[n] * e_n,
                                         params.thickness)
        pos[:nv] = p + dt * vel
        frozen_imp[1] -= frozen_g * dt              # far vortices move with U∞
        far = pos[:nv].real > params.far_wake
        if far.any():
            keep = ~far
            gf, pf = gam[:nv][far], pos[:nv][far]
            frozen_g += float(gf.sum())
            frozen_imp += [float(gf @ pf.imag), -float(gf @ pf.real)]
            pff = pf - t[n + 1]                     # at rest in the fluid frame from now on
            frozen_s1 += complex(gf @ pff)
            frozen_s2 += 0.5 * float(gf @ (pff.real * pff.real + pff.imag * pff.imag))
            k = int(keep.sum())
            pos[:k], gam[:k], from_le[:k] = pos[:nv][keep], gam[:nv][keep], from_le[:nv][keep]
            born[:k] = born[:nv][keep]
            nv = k
        count[n] = nv
    force = np.gradient(imp, dt, axis=0)
    # d/dt̂ ½ Σ Γ |r' − o|² at the pivot's fluid-frame position o = r_p − t̂ of each step;
    # the ½|o|² d/dt̂ Σ Γ term vanishes: Σ Γ = 0 at every step (Kelvin)
    o = r_piv - t
    moment = np.gradient(s2, dt) - (np.gradient(s1, dt) * o.conjugate()).real
    fr = chord_friction(kin, t, params, pivot)
    sb = suction_loss(a0, et)
    lost = (1.0 - params.suction) * sb
    tk = np.column_stack([f_thick * et.real, f_thick * et.imag])
    sl = slice(0, nstep)
    return VortexResult(t[sl], force[sl, 0] + fr[sl, 0] + lost[sl, 0] + tk[sl, 0],
                        force[sl, 1] + fr[sl, 1] + lost[sl, 1] + tk[sl, 1],
                        fr[sl, 0], fr[sl, 1], sb[sl, 0], sb[sl, 1], a0[sl], lev[sl], count[sl],
                        pos[:nv].copy(), gam[:nv].copy(), from_le[:nv].copy(),
                        None if probe_v is None else probe_v[sl], tk[sl, 0], tk[sl, 1],
                        moment[sl])


def suction_loss(a0: np.ndarray, e_t: np.ndarray) -> np.ndarray:
    """``π A0² e_t`` (rows ``(F̂x, F̂z)``): the potential suction, turned to the trailing edge.

    ``e_t`` complex (``cos θ − i sin θ``).  ``(1 − suction)`` of it is the
    force the section loses to viscosity at its leading edge.
    """
    s = math.pi * np.asarray(a0, dtype=float) ** 2
    return np.column_stack([s * e_t.real, s * e_t.imag])


def chord_friction(kin: Kinematics, t, params: VortexParams = VortexParams(),
                   pivot: float = 0.25) -> np.ndarray:
    """Skin friction ``(F̂x, F̂z)`` at times ``t`` of the motion (rows; :func:`friction_force`).

    The chordwise air speed is that of the free stream relative to the
    moving mid-chord, ``V_t = (e_x − ṙ(½))·e_t``; it depends on the motion
    only, so the friction adds to the vortex force without changing the wake.
    """
    t = np.asarray(t, dtype=float)
    th, thd, hd = kin.pitch(t), kin.pitch_rate(t), kin.plunge_rate(t)
    ep = complex(math.sin(kin.beta), math.cos(kin.beta))
    et = np.cos(th) - 1j * np.sin(th)
    en = np.sin(th) + 1j * np.cos(th)
    v_mid = 1.0 - (hd * ep - (0.5 - pivot) * thd * en)
    vt = (v_mid * et.conjugate()).real
    return friction_force(vt, np.column_stack([et.real, et.imag]), params)


def phase_average(result: VortexResult, params: VortexParams) -> Tuple[np.ndarray, ...]:
    """Phase average of ``(fx, fz, fx_friction, fz_friction, sx, sz)`` from ``average_from``.

    Each output has ``steps_per_period`` samples at ``t̂ = j T̂/n``.
    """
    n = int(params.steps_per_period)
    i0 = int(params.average_from) * n

    def avg(y):
        return y[i0:].reshape(-1, n).mean(axis=0)

    return (avg(result.fx), avg(result.fz), avg(result.fx_friction),
            avg(result.fz_friction), avg(result.sx), avg(result.sz))


def phase_average_moment(result: VortexResult, params: VortexParams) -> np.ndarray:
    """Phase average of ``result.m`` from ``average_from`` (like :func:`phase_average`)."""
    n = int(params.steps_per_period)
    return result.m[int(params.average_from) * n:].reshape(-1, n).mean(axis=0)


def periodic_forces(kin: Kinematics, params: VortexParams = VortexParams(),
                    pivot: float = 0.25) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(t̂, F̂x, F̂z)`` of the periodic response over one period (phase-averaged).

    ``t̂ = j T̂/n``, ``n = steps_per_period``, as ``kin.period_samples(n)``.
    """
    t, fx, fz, _ = periodic_wrench(kin, params, pivot)
    return t, fx, fz


def periodic_wrench(kin: Kinematics, params: VortexParams = VortexParams(), pivot: float = 0.25,
                    law: Optional[MomentLaw] = None, pitch_gain: float = 1.0
                    ) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(t̂, F̂x, F̂z, M̂)`` of the periodic response over one period (phase-averaged).

    The force of :func:`periodic_forces` and the pitching moment about the
    pivot ``x_p = pivot`` (``M̂ = M/(ρ U∞² c²)``, nose up > 0) on the same
    phases ``t̂ = j T̂/n``, ``n = steps_per_period``: the angular impulse of
    the module doc, or with ``law`` the moment law on this force
    (:func:`npam_ros.models.unsteady.force_law_moment`; the shipped law:
    :func:`npam_ros.models.constants.load_vortex_moment`).  With
    ``pitch_gain`` γ the force holds its pitch-coupled added mass at γ,
    ``F̂ + (γ − 1) F̂_p`` (:func:`npam_ros.models.unsteady.pitch_added_mass_force`).
    """
    r = simulate(kin, params, pivot)
    fx, fz, *_ = phase_average(r, params)
    t = kin.period_samples(params.steps_per_period)
    fx, fz = with_pitch_added_mass(Motion.from_kinematics(kin, t), fx, fz, pitch_gain, pivot,
                                   kin.beta)
    if law is None:
        return t, fx, fz, phase_average_moment(r, params)
    return t, fx, fz, force_law_moment(Motion.from_kinematics(kin, t), fx, fz, law, pivot,
                                       kin.beta)
