"""The NPAM force model: relative wind, unit force, Option 1 and Option 2.

Thesis sections 2.2–2.4 and 3.1, in the one convention of
``docs/conventions.md`` (x downstream, z up, nose-up θ, everything
nondimensional with c, U∞ and ρ):

* relative wind of the air seen by the airfoil (corrected eqs. 2.63–2.66)::

      V = e_x + v_i − ḣ e_p,   e_p = (sin β, cos β)
      Vx = 1 + u_i − ḣ sin β,  Vz = w_i − ḣ cos β,   Û² = Vx² + Vz²

  (the thesis prints ``+ ḣ``; with its own ε = atan(ḣ) of eq. 3.5 and the
  momentum result 2.74 the wing velocity must be subtracted);
* inflow angle ``ε = atan2(−Vz, Vx)`` (eq. 3.5 when v_i = 0, β = 0) and
  effective angle ``α_eff = θ − ε``;
* lift along ``l̂ = (sin ε, cos ε)`` (normal to V), drag along
  ``d̂ = (cos ε, −sin ε)`` (along V), so that (eqs. 2.40–2.42 with
  ``ψ = ε + π/2`` and ``tan χ = Cd/Cl``)::

      F̂ = ½ Û² (Cl l̂ + Cd d̂)
      F̂x = ½ Û (−Cl Vz + Cd Vx),   F̂z = ½ Û (Cl Vx + Cd Vz)

* ``Cl = Cl± `` by the sign of α_eff (eq. 2.39) and ``Cd = sign(α) Cl / E``
  (eqs. 2.11, 2.38).

**Option 1** (fig. 3.1): mean forces in → induced velocity (eq. 2.76) → unit
force with ``Cl = sign(α)`` (eq. 2.40) → ``C_L0`` from the mean x-force
(eq. 2.43) → forces (eqs. 2.44–2.45).  **Option 2** (fig. 3.2): ``Cl±``
known; the mean forces are iterated to a fixed point with tolerance 1e-8.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Optional, Sequence, Tuple

import numpy as np

from npam_ros.core.conventions import ForceCoefficients
from npam_ros.models.coefficients import Coefficients, E_MODELS, ForceLaw
from npam_ros.core.kinematics import Kinematics
from npam_ros.models.momentum import induced_velocity, InducedVelocity, MomentumDomainError
from npam_ros.core.validation import check_finite, check_positive

DEFAULT_SAMPLES = 2000
DEFAULT_TOL = 1e-8
ANDERSON_DEPTH = 2  # mixing depth of Option 2: a secant (quasi-Newton) step in 2-D
ANDERSON_ITERATIONS = 25  # then plain damped fixed-point steps
OPTIONS = (1, 2)


class ConvergenceError(ValueError):
    """Option 2's fixed-point iteration did not converge."""


def relative_wind(hdot, u_i: float, w_i: float, beta: float = 0.0):
    """Relative-wind components ``(Vx, Vz, Û)`` (corrected eqs. 2.63–2.65).

    ``hdot`` is ``dĥ/dt̂`` (units of U∞) along the stroke direction; ``u_i``,
    ``w_i`` the induced velocity; β the stroke-plane tilt [rad].
    """
    hdot = np.asarray(hdot, dtype=float)
    vx = 1.0 + u_i - hdot * math.sin(beta)
    vz = w_i - hdot * math.cos(beta)
    return vx, vz, np.sqrt(vx * vx + vz * vz)


def effective_angle(theta, vx, vz):
    """``α_eff = θ − ε`` with ``ε = atan2(−Vz, Vx)`` (eq. 3.5 generalised), rad."""
    return np.asarray(theta, dtype=float) - np.arctan2(-np.asarray(vz), np.asarray(vx))


def aerodynamic_force(cl, cd, vx, vz, speed):
    """Force ``(F̂x, F̂z) = ½ Û² (Cl l̂ + Cd d̂)`` per unit span (eqs. 2.40–2.45)."""
    half = 0.5 * speed
    return half * (cd * vx - cl * vz), half * (cl * vx + cd * vz)


@dataclass(frozen=True)
class WingState:
    """What the per-sample force evaluation needs after an NPAM update.

    ``scale`` is ``C_L0`` for Option 1 (the law then has unit lift ±1) and
    ``1`` for Option 2.
    """

    induced: InducedVelocity
    law: ForceLaw
    scale: float = 1.0
    beta: float = 0.0

    def force(self, hdot, theta) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Instantaneous ``(F̂x, F̂z, α_eff)`` for plunge rates and pitch angles."""
        vx, vz, speed = relative_wind(hdot, self.induced.u, self.induced.w, self.beta)
        alpha = effective_angle(theta, vx, vz)
        cl, cd = self.law.lift_drag(alpha)
        fx, fz = aerodynamic_force(cl, cd, vx, vz, speed)
        return self.scale * fx, self.scale * fz, alpha

    def force_scalar(self, hdot: float, theta: float) -> Tuple[float, float]:
        """Fast path of :meth:`force` for one sample (plain floats, no numpy): ``(F̂x, F̂z)``."""
        fx, fz, _ = self.force_alpha_scalar(hdot, theta)
        return fx, fz

    def force_alpha_scalar(self, hdot: float, theta: float) -> Tuple[float, float, float]:
        """``(F̂x, F̂z, α_eff)`` of one sample, plain floats (eqs. 2.39–2.45, 2.63–2.66)."""
        vx = 1.0 + self.induced.u - hdot * math.sin(self.beta)
        vz = self.induced.w - hdot * math.cos(self.beta)
        speed = math.sqrt(vx * vx + vz * vz)
        alpha = theta - math.atan2(-vz, vx)
        cl, cd = self.law.lift_drag_scalar(alpha)
        half = 0.5 * speed * self.scale
        return half * (cd * vx - cl * vz), half * (cl * vx + cd * vz), alpha


_GAUSS_NODES, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(20)


class PeriodGrid:
    """Kinematics of one period sampled once, reused by every Option 2 iteration."""

    def __init__(self, kin: Kinematics, n_detect: int = 256):
        """Sample ``kin`` on ``n_detect`` uniform points of one period."""
        self.kin = kin
        self.dt = kin.period / n_detect
        self.t = np.arange(n_detect) * self.dt
        self.hdot = kin.plunge_rate(self.t)
        self.theta = kin.pitch(self.t)

    def alpha(self, state: WingState, t=None):
        """Effective angle at the grid (``t is None``) or at times ``t``."""
        if t is None:
            hdot, theta = self.hdot, self.theta
        else:
            hdot, theta = self.kin.plunge_rate(t), self.kin.pitch(t)
        vx, vz, _ = relative_wind(hdot, state.induced.u, state.induced.w, state.beta)
        return effective_angle(theta, vx, vz)


def period_mean(kin: Kinematics, state: WingState, grid: Optional[PeriodGrid] = None):
    """Exact period mean ``(F̄x, F̄z)`` of the piecewise-smooth NPAM force.

    The force jumps where α_eff crosses a breakpoint of the law (α = 0, eq.
    2.39).  The crossings are found on a uniform grid, refined by one
    regula-falsi step and a final secant, and each smooth piece between them
    is integrated by 20-point Gauss–Legendre.  Unlike a plain sample mean, the result is a
    continuous function of the induced velocity, which is what lets the
    Option 2 fixed point reach 1e-8 (a sample mean jumps by O(1/N) whenever
    one sample changes sign).
    """
    grid = grid if grid is not None else PeriodGrid(kin)
    period = kin.period
    alpha = grid.alpha(state)
    brk = np.asarray(state.law.breakpoints())
    branch = np.searchsorted(brk, alpha, side='right')
    nxt = np.concatenate((branch[1:], branch[:1]))
    idx = np.flatnonzero(branch != nxt)
    if idx.size == 0:  # smooth periodic integrand: the trapezoid rule is spectral
        fx, fz, _ = state.force(grid.hdot, grid.theta)
        return float(np.mean(fx)), float(np.mean(fz))
    if brk.size == 1:  # the usual law: one breakpoint, alpha = 0
        a_brk = brk[0]
    else:  # one crossing per breakpoint passed between two grid points
        lo, hi = np.minimum(branch[idx], nxt[idx]), np.maximum(branch[idx], nxt[idx])
        count = hi - lo
        idx = np.repeat(idx, count)
        a_brk = brk[np.repeat(lo, count) + np.arange(count.sum())
                    - np.repeat(np.cumsum(count) - count, count)]
    alpha_next = np.concatenate((alpha[1:], alpha[:1]))
    t0, t1 = grid.t[idx], grid.t[idx] + grid.dt
    g0, g1 = alpha[idx] - a_brk, alpha_next[idx] - a_brk
    tc = t0 - g0 * (t1 - t0) / (g1 - g0)    # one regula-falsi step keeps the bracket
    gc = grid.alpha(state, tc) - a_brk
    left = np.sign(gc) == np.sign(g0)
    t0, g0 = np.where(left, tc, t0), np.where(left, gc, g0)
    t1, g1 = np.where(left, t1, tc), np.where(left, g1, gc)
    tc = np.sort(t0 - g0 * (t1 - t0) / (g1 - g0))
    starts, ends = tc, np.append(tc[1:], tc[0] + period)
    half = 0.5 * (ends - starts)
    nodes = (starts + half)[:, None] + half[:, None] * _GAUSS_NODES[None, :]
    fx, fz, _ = state.force(kin.plunge_rate(nodes), kin.pitch(nodes))
    w = half[:, None] * _GAUSS_WEIGHTS[None, :]
    return float(np.sum(w * fx) / period), float(np.sum(w * fz) / period)


@dataclass(frozen=True)
class NpamResult(ForceCoefficients):
    """Forces over one period and the update that produced them.

    ``t, fx, fz, alpha`` are sampled on ``n`` uniform points of one period;
    ``mean_fx, mean_fz`` are the exact period means (:func:`period_mean`),
    ``mean_*_in`` the means the induced velocity was computed from.
    """

    option: int
    e_model: str
    kinematics: Kinematics
    t: np.ndarray
    fx: np.ndarray
    fz: np.ndarray
    alpha: np.ndarray
    mean_fx_in: float
    mean_fz_in: float
    mean_fx: float
    mean_fz: float
    state: WingState
    iterations: int = 1
    converged: bool = True
    cl0: Optional[float] = None
    history: Tuple[float, ...] = field(default=(), repr=False)

    @property
    def cx(self) -> np.ndarray:
        """``Cx = 2 F̂x`` (eq. 2.46)."""
        return 2.0 * self.fx

    @property
    def induced(self) -> InducedVelocity:
        """Induced velocity used for the output forces."""
        return self.state.induced


def _check_options(option: int, e_model: str) -> None:
    if option not in OPTIONS:
        raise ValueError(f'option = {option!r} is invalid: allowed 1 or 2')
    if e_model not in E_MODELS:
        raise ValueError(f'e_model = {e_model!r} is invalid: allowed one of '
                         f'{", ".join(E_MODELS)}')


def option1(kin: Kinematics, coeffs: Coefficients, mean_forces: Sequence[float],
            e_model: str = 'constant', n: int = DEFAULT_SAMPLES) -> NpamResult:
    """NPAM Option 1: mean forces in, forces out (thesis fig. 3.1, eqs. 2.40–2.45).

    ``mean_forces = (F̄x, F̄z)`` nondimensional.  ``C_L0`` is solved from
    eq. 2.43 so the output mean F̂x equals the input exactly.
    """
    _check_options(1, e_model)
    mfx = check_finite('mean_fx (input mean Fx_hat)', mean_forces[0])
    mfz = check_finite('mean_fz (input mean Fz_hat)', mean_forces[1])
    unit = WingState(induced_velocity(mfx, mfz, kin.h0),
                     ForceLaw(1.0, -1.0, coeffs, e_model), 1.0, kin.beta)
    mean_unit_x, mean_unit_z = period_mean(kin, unit)
    if abs(mean_unit_x) < 1e-12:
        raise ValueError('mean unit x-force = 0 is invalid for eq. 2.43: allowed nonzero '
                         '(C_L0 undefined for these kinematics and efficiencies)')
    cl0 = mfx / mean_unit_x
    state = WingState(unit.induced, unit.law, cl0, kin.beta)
    return _result(1, e_model, kin, n, state, (mfx, mfz), (mfx, cl0 * mean_unit_z), 1, (),
                   cl0)


def _result(option, e_model, kin, n, state, means_in, means_out, iterations, history,
            cl0=None) -> NpamResult:
    t = kin.period_samples(n)
    fx, fz, alpha = state.force(kin.plunge_rate(t), kin.pitch(t))
    return NpamResult(option, e_model, kin, t, fx, fz, alpha, float(means_in[0]),
                      float(means_in[1]), float(means_out[0]), float(means_out[1]), state,
                      iterations, True, cl0, tuple(history))


def _anderson_weights(dfs, r):
    """Least-squares weights ``γ`` minimising ``|r − Σ γ_j Δf_j|`` (2-D, closed form).

    Uses the last two residual differences when they are well conditioned,
    else the last one alone.  Returns the weights and the indices they apply to.
    """
    last = dfs[-1]
    if len(dfs) >= 2:
        a, b = dfs[-2], last
        det = a[0] * b[1] - a[1] * b[0]
        if abs(det) > 1e-10 * float(a @ a + b @ b):  # square 2x2 system: solve exactly
            return ((r[0] * b[1] - r[1] * b[0]) / det,
                    (a[0] * r[1] - a[1] * r[0]) / det), (len(dfs) - 2, len(dfs) - 1)
    denom = float(last @ last)
    return ((float(last @ r) / denom,), (len(dfs) - 1,)) if denom > 0.0 else ((), ())


def option2(kin: Kinematics, coeffs: Coefficients, e_model: str = 'constant',
            initial_guess: Sequence[float] = (0.0, 0.0), n: int = DEFAULT_SAMPLES,
            tol: float = DEFAULT_TOL, max_iter: int = 200,
            relaxation: float = 1.0) -> NpamResult:
    """NPAM Option 2: iterate the mean forces to a fixed point (thesis fig. 3.2).

    Each iteration: mean forces → induced velocity (eq. 2.76) → forces with
    the known ``Cl±`` → new (exact, :func:`period_mean`) mean forces.  Stops
    when both means change by less than ``tol``.  Anderson mixing of depth 2
    (in two unknowns, a secant quasi-Newton step) accelerates the plain fixed
    point; if the residual grows the history is dropped and the step halved,
    and after ``ANDERSON_ITERATIONS`` the iteration continues unaccelerated.
    Raises :class:`ConvergenceError` after ``max_iter`` iterations or if an
    iterate leaves the momentum-theory domain.
    """
    _check_options(2, e_model)
    tol = check_positive('tol (Option 2 tolerance)', tol)
    relaxation = check_positive('relaxation', relaxation)
    if int(max_iter) < 1:
        raise ValueError(f'max_iter = {max_iter} is invalid: allowed [1, inf)')
    law = ForceLaw(coeffs.cl_pos, coeffs.cl_neg, coeffs, e_model)
    x = np.array([check_finite('initial_guess[0] (mean Fx_hat)', initial_guess[0]),
                  check_finite('initial_guess[1] (mean Fz_hat)', initial_guess[1])])
    grid = PeriodGrid(kin)
    state: Optional[WingState] = None
    history = []
    dxs: list = []  # last ANDERSON_DEPTH differences of iterates and residuals
    dfs: list = []
    prev_x = prev_f = None
    step = relaxation
    fallback = None  # the plain damped step, if the accelerated one fails

    def solve(xv, speed):
        try:
            return induced_velocity(xv[0], xv[1], kin.h0, speed), ''
        except MomentumDomainError as exc:
            return None, str(exc)

    for it in range(1, int(max_iter) + 1):
        speed = 0.0 if state is None else state.induced.speed
        induced, why = solve(x, speed)
        if induced is None and fallback is not None:
            x, fallback = fallback, None  # retry without acceleration, smaller step
            step = max(step * 0.5, 1e-3)
            dxs.clear()
            dfs.clear()
            induced, why = solve(x, speed)
        if induced is None:
            raise ConvergenceError(f'Option 2 left the momentum-theory domain at iteration '
                                   f'{it}: {why}')
        state = WingState(induced, law, 1.0, kin.beta)
        gx = np.array(period_mean(kin, state, grid))
        r = gx - x
        res = float(np.max(np.abs(r)))
        history.append(res)
        if not np.isfinite(res):
            break
        if res < tol:
            return _result(2, e_model, kin, n, state, x, gx, it, history)
        if len(history) > 1 and res > history[-2]:
            step = max(step * 0.5, 1e-3)
            dxs.clear()
            dfs.clear()
        elif prev_x is not None and it <= ANDERSON_ITERATIONS:
            dxs.append(x - prev_x)
            dfs.append(r - prev_f)
            del dxs[:-ANDERSON_DEPTH], dfs[:-ANDERSON_DEPTH]
        new = x + step * r
        fallback = None
        if it > ANDERSON_ITERATIONS:
            dxs.clear()
            dfs.clear()
        if dfs:  # Anderson mixing: least-squares combination of the last residuals
            gamma, cols = _anderson_weights(dfs, r)
            fallback = new
            new = new - sum(g * (dxs[j] + step * dfs[j]) for g, j in zip(gamma, cols))
        prev_x, prev_f = x, r
        x = new
    raise ConvergenceError(
        f'Option 2 did not converge: residual max|dF| = {history[-1]:.3g} after '
        f'{len(history)} iterations, allowed < tol = {tol:g}')


def predict(kin: Kinematics, coeffs: Coefficients, option: int = 2,
            e_model: str = 'constant', mean_forces: Optional[Sequence[float]] = None,
            n: int = DEFAULT_SAMPLES, tol: float = DEFAULT_TOL,
            max_iter: int = 200) -> NpamResult:
    """Run NPAM Option 1 (needs ``mean_forces``) or Option 2 (uses them as guess)."""
    _check_options(option, e_model)
    if option == 1:
        if mean_forces is None:
            raise ValueError('mean_forces = None is invalid for option 1: allowed a pair '
                             '(mean Fx_hat, mean Fz_hat) of finite numbers')
        return option1(kin, coeffs, mean_forces, e_model, n)
    guess = (0.0, 0.0) if mean_forces is None else mean_forces
    return option2(kin, coeffs, e_model, guess, n, tol, max_iter)
