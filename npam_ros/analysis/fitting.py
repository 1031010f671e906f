"""Lift, drag and efficiency models fitted to force histories (thesis chapter 3, §3.2).

Post-processing of a force history (nondimensional forces ``F̂ = F/(ρ U∞² c)``
per unit span, time ``t̂ = t U∞/c``) into section coefficients, following
eqs. 3.3–3.6 with no induced velocity, exactly as the thesis did:

* relative wind on the airfoil ``w = (1 − ḣ sin β, −ḣ cos β)`` (units of U∞),
  which for the thesis's vertical stroke (β = 0) is ``(1, −ḣ)``;
* ``ε = atan2(ḣ cos β, 1 − ḣ sin β)`` (= atan ḣ, eq. 3.5) [rad];
* ``Û_eff = |w|`` (= sqrt(1 + ḣ²), eq. 3.6) [U∞];
* ``C_l = 2 (F̂x sin ε + F̂z cos ε) / Û_eff²``  (eq. 3.3);
* ``C_d = 2 (F̂x cos ε − F̂z sin ε) / Û_eff²``  (eq. 3.4);
* ``α_eff = θ − ε`` [rad].

The four model combinations of §3.2.2 (``C_l = 2π α_eff`` or ``C_l ≡`` constant
per sign of α_eff, each with ``C_d = K1 + K2 α_eff²`` or ``C_d = K1 + K2 C_l²``),
fitted by linear least squares, and the two efficiency models of §3.2.3
(``E ≡`` constant per sign, ``E = C_l,const / C_d(α_eff²)``), both with the drag
cut-off ``|C_d| ≥ 0.2 |C_l|`` (so ``|E| ≤ 5``).

Sign of E (§3.2.3): E is positive when the forces have their expected signs,
i.e. ``E = sign(α_eff) · C_l / C_d,cut``.  Samples with α_eff exactly 0 are
excluded from the per-sign means; when a model is *evaluated* at α_eff = 0
the positive branch is used.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
import math
from typing import Optional, Tuple

import numpy as np

from npam_ros.models.coefficients import cutoff_drag, efficiency_constant, \
    efficiency_parabolic  # noqa: F401 - re-exported: the fits use the model's laws
from npam_ros.core.kinematics import Kinematics
from npam_ros.analysis.statistics import ErrorStats, error_stats
from npam_ros.core.validation import check_array, check_finite


@dataclass(frozen=True)
class LiftDrag:
    """Section coefficients along a force history (eqs. 3.3–3.6).

    Attributes
    ----------
    t_hat: time t U∞/c.
    cl, cd: lift and drag coefficients on the effective velocity (nondimensional).
    alpha_eff: effective angle of attack θ − ε [rad].
    eps: angle ε of the effective velocity below the +x axis, seen from the airfoil,
        i.e. the downward inclination of the relative wind [rad] (eq. 3.5).
    u_eff: effective speed Û_eff in units of U∞ (eq. 3.6).
    """

    t_hat: np.ndarray
    cl: np.ndarray
    cd: np.ndarray
    alpha_eff: np.ndarray
    eps: np.ndarray
    u_eff: np.ndarray


def _same_length(**arrays) -> None:
    sizes = {k: v.size for k, v in arrays.items()}
    if len(set(sizes.values())) != 1:
        desc = ', '.join(f'{k}={n}' for k, n in sizes.items())
        raise ValueError(f'array lengths {desc} are invalid: allowed equal lengths')


def lift_drag_from_forces(t_hat, fx_hat, fz_hat, kin: Kinematics) -> LiftDrag:
    """Lift and drag coefficients and α_eff from nondimensional forces (eqs. 3.3–3.6).

    ``fx_hat``/``fz_hat`` are ``F/(ρ U∞² c)`` along +x (downstream) and +z (up);
    ``t_hat`` is in c/U∞ with the kinematics time origin.  The relative wind is
    ``(1 − ḣ sin β, −ḣ cos β)`` (no induced velocity, as in the thesis), which
    for β = 0 gives ε = atan ḣ and Û_eff = sqrt(1 + ḣ²).
    """
    if not isinstance(kin, Kinematics):
        raise ValueError(f'kin = {kin!r} is invalid: allowed a Kinematics instance')
    t = check_array('t_hat (time)', t_hat)
    fx = check_array('fx_hat (force F_x/(rho U^2 c))', fx_hat)
    fz = check_array('fz_hat (force F_z/(rho U^2 c))', fz_hat)
    _same_length(t_hat=t, fx_hat=fx, fz_hat=fz)
    hd = kin.plunge_rate(t)
    wx = 1.0 - hd * math.sin(kin.beta)
    wz = hd * math.cos(kin.beta)          # minus the z component of the relative wind
    eps = np.arctan2(wz, wx)
    u2 = wx * wx + wz * wz
    if np.any(u2 <= 0.0):
        i = int(np.flatnonzero(u2 <= 0.0)[0])
        raise ValueError(f'U_eff at t_hat = {t[i]:.6g} is 0: allowed (0, inf) '
                         f'(the stroke velocity cancels the free stream)')
    s, c = np.sin(eps), np.cos(eps)
    cl = 2.0 * (fx * s + fz * c) / u2
    cd = 2.0 * (fx * c - fz * s) / u2
    return LiftDrag(t_hat=t, cl=cl, cd=cd, alpha_eff=kin.pitch(t) - eps, eps=eps,
                    u_eff=np.sqrt(u2))


def forces_from_lift_drag(cl, cd, eps, u_eff) -> Tuple[np.ndarray, np.ndarray]:
    """Invert eqs. 3.3–3.4 into nondimensional forces.

    ``F̂x = ½Û²(C_l sin ε + C_d cos ε)``, ``F̂z = ½Û²(C_l cos ε − C_d sin ε)``;
    ``eps`` in rad, ``u_eff`` in U∞; returns nondimensional (F̂x, F̂z).
    """
    cl, cd = np.asarray(cl, dtype=float), np.asarray(cd, dtype=float)
    eps, u2 = np.asarray(eps, dtype=float), np.asarray(u_eff, dtype=float) ** 2
    s, c = np.sin(eps), np.cos(eps)
    return 0.5 * u2 * (cl * s + cd * c), 0.5 * u2 * (cl * c - cd * s)


# ---------------------------------------------------------------------------
# Lift models (§3.2.2.1, §3.2.2.2)

@dataclass(frozen=True)
class ClLinearModel:
    """Thin-airfoil lift ``C_l = 2π α_eff`` (§3.2.2.1); α in rad."""

    slope: float = 2.0 * math.pi

    def __call__(self, alpha) -> np.ndarray:
        """Evaluate ``C_l(α_eff)`` for α_eff in rad."""
        return self.slope * np.asarray(alpha, dtype=float)


@dataclass(frozen=True)
class ClConstantModel:
    """Lift constant per sign of α_eff (§3.2.2.2, table 3.5).

    ``cl_pos`` for α_eff ≥ 0, ``cl_neg`` for α_eff < 0 (nondimensional).
    """

    cl_pos: float
    cl_neg: float

    def __call__(self, alpha) -> np.ndarray:
        """Evaluate ``C_l(α_eff)`` for α_eff in rad."""
        return np.where(np.asarray(alpha, dtype=float) >= 0.0, self.cl_pos, self.cl_neg)


@dataclass(frozen=True)
class CdParabolicModel:
    """Parabolic drag ``C_d = K1 + K2 x²`` with x = α_eff [rad] or x = C_l (§3.2.2).

    ``variable`` is ``'alpha'`` (table 3.3) or ``'cl'`` (table 3.7).
    """

    k1: float
    k2: float
    variable: str = 'alpha'
    rank: int = 2

    def __call__(self, x) -> np.ndarray:
        """Evaluate ``C_d`` at x (α_eff in rad, or C_l)."""
        x = np.asarray(x, dtype=float)
        return self.k1 + self.k2 * x * x


def _sign_masks(alpha: np.ndarray, name: str = 'alpha_eff') -> Tuple[np.ndarray, np.ndarray]:
    pos, neg = alpha > 0.0, alpha < 0.0
    if not np.any(pos) or not np.any(neg):
        raise ValueError(f'{name} has {int(pos.sum())} positive and {int(neg.sum())} '
                         f'negative samples: allowed at least one of each sign')
    return pos, neg


def fit_cl_linear(alpha, cl=None) -> ClLinearModel:
    """Return the ``C_l = 2π α_eff`` model (§3.2.2.1): there is nothing to fit.

    ``alpha`` (rad) and ``cl`` are validated for a uniform interface only.
    """
    a = check_array('alpha_eff [rad]', alpha)
    if cl is not None:
        _same_length(alpha_eff=a, cl=check_array('cl', cl))
    return ClLinearModel()


def fit_cl_constant(alpha, cl) -> ClConstantModel:
    """Fit ``C_l ≡`` constant per sign of α_eff: the means of C_l over α>0 and α<0 (table 3.5).

    That is the least-squares fit of a two-valued model; α in rad.
    """
    a = check_array('alpha_eff [rad]', alpha)
    c = check_array('cl', cl)
    _same_length(alpha_eff=a, cl=c)
    pos, neg = _sign_masks(a)
    return ClConstantModel(cl_pos=float(c[pos].mean()), cl_neg=float(c[neg].mean()))


def _fit_parabola(x: np.ndarray, cd: np.ndarray, variable: str) -> CdParabolicModel:
    design = np.column_stack((np.ones_like(x), x * x))
    (k1, k2), _, rank, _ = np.linalg.lstsq(design, cd, rcond=None)
    return CdParabolicModel(k1=float(k1), k2=float(k2), variable=variable, rank=int(rank))


def fit_cd_alpha2(alpha, cd) -> CdParabolicModel:
    """Least-squares K1, K2 of ``C_d = K1 + K2 α_eff²`` over all samples (table 3.3); α in rad."""
    a = check_array('alpha_eff [rad]', alpha)
    d = check_array('cd', cd)
    _same_length(alpha_eff=a, cd=d)
    return _fit_parabola(a, d, 'alpha')


def fit_cd_cl2(cl_model, cd) -> CdParabolicModel:
    """Least-squares K1, K2 of ``C_d = K1 + K2 C_l,model²`` over all samples (table 3.7).

    ``cl_model`` is the *model* lift (2π α_eff or the per-sign constants).  With
    the constant model the regressor takes two values, so the fitted C_d is the
    mean C_d of each sign (table 3.8); if ``C_l+² = C_l−²`` exactly the problem
    is rank deficient and the minimum-norm (K1, K2) is returned (``rank`` = 1),
    which still reproduces the mean C_d.
    """
    c = check_array('cl_model', cl_model)
    d = check_array('cd', cd)
    _same_length(cl_model=c, cd=d)
    return _fit_parabola(c, d, 'cl')


def mean_cd_by_sign(alpha, k1: float, k2: float) -> Tuple[float, float]:
    """Means of ``C_d,model = K1 + K2 α_eff²`` over α>0 and α<0 samples (table 3.11); α in rad.

    These are the raw means; table 3.11 prints them after the cut-off
    (:func:`cutoff_drag` with the C_l± of table 3.5), which only matters where
    the mean is below 0.2|C_l| (MAS 2000–2003, α < 0).
    """
    a = check_array('alpha_eff [rad]', alpha)
    k1 = check_finite('k1 (drag constant K1)', k1)
    k2 = check_finite('k2 (drag constant K2)', k2)
    pos, neg = _sign_masks(a)
    cd = k1 + k2 * a * a
    return float(cd[pos].mean()), float(cd[neg].mean())


# ---------------------------------------------------------------------------
# Efficiency models (§3.2.3)

def _efficiency(alpha_sign, cl, cd) -> np.ndarray:
    cut = cutoff_drag(cd, cl)
    with np.errstate(divide='ignore', invalid='ignore'):
        e = np.where(cut != 0.0, alpha_sign * cl / np.where(cut != 0.0, cut, 1.0), 0.0)
    return e


def efficiency_from_coefficients(alpha, cl, cd) -> np.ndarray:
    """Reference efficiency ``E = sign(α_eff) · C_l / C_d,cut`` per sample (§3.2.3).

    This is the "E of the MAS" the E models are judged against (tables
    3.13–3.14).  Samples with C_l = C_d = 0 get E = 0; α in rad.
    """
    a = check_array('alpha_eff [rad]', alpha)
    c = check_array('cl', cl)
    d = check_array('cd', cd)
    _same_length(alpha_eff=a, cl=c, cd=d)
    return _efficiency(np.where(a >= 0.0, 1.0, -1.0), c, d)


# ---------------------------------------------------------------------------
# Everything at once

@dataclass(frozen=True)
class FitResult:
    """All chapter-3 constants and statistics of one force history.

    Constants (nondimensional; the thesis table in brackets):
    ``cl_pos``, ``cl_neg`` (3.5); ``k1_alpha2``, ``k2_alpha2`` [K2 per rad²] (3.3);
    ``k1_cl2``, ``k2_cl2`` with C_l constant (3.7); ``cd_cl2_pos``,
    ``cd_cl2_neg`` (3.8); ``cd_mean_pos``, ``cd_mean_neg`` (raw means of the α²
    model) and ``cd_cut_pos``, ``cd_cut_neg`` (the same after the cut-off
    ``|C_d| ≥ 0.2|C_l±|``, which is what table 3.11 prints: its MAS 2000–2003
    C_d− entries equal 0.2|C_l−| exactly); ``e_pos``,
    ``e_neg`` (3.12); ``k1_cl2_linear``, ``k2_cl2_linear`` for C_d = K1 + K2 C_l²
    with C_l = 2π α (coincides with the α² model: K2 = K2,α/(4π²)).

    Statistics of |model − reference|: ``stats_cl_linear`` (3.2),
    ``stats_cd_alpha2`` (3.4), ``stats_cl_constant`` (3.6), ``stats_cd_cl2``
    (3.9), ``stats_cd_cl2_linear`` (= 3.4), ``stats_e_constant`` (3.13),
    ``stats_e_parabolic`` (3.14).

    Counts: ``n_samples``, ``n_pos`` (α_eff > 0), ``n_neg`` (α_eff < 0).
    """

    n_samples: int
    n_pos: int
    n_neg: int
    cl_pos: float
    cl_neg: float
    k1_alpha2: float
    k2_alpha2: float
    k1_cl2: float
    k2_cl2: float
    cd_cl2_pos: float
    cd_cl2_neg: float
    cd_mean_pos: float
    cd_mean_neg: float
    cd_cut_pos: float
    cd_cut_neg: float
    e_pos: float
    e_neg: float
    k1_cl2_linear: float
    k2_cl2_linear: float
    stats_cl_linear: ErrorStats
    stats_cd_alpha2: ErrorStats
    stats_cl_constant: ErrorStats
    stats_cd_cl2: ErrorStats
    stats_cd_cl2_linear: ErrorStats
    stats_e_constant: ErrorStats
    stats_e_parabolic: ErrorStats

    def as_dict(self) -> dict:
        """Return all constants and statistics as a JSON-friendly nested dict."""
        return asdict(self)


def fit_all(history, kin: Optional[Kinematics] = None) -> FitResult:
    """Fit the four C_l/C_d combinations and the two E models to a force history (§3.2).

    ``history`` is a :class:`npam_ros.io.force_history.ForceHistory` (or any object
    with ``t_hat``, ``fx_hat``, ``fz_hat`` arrays); ``kin`` defaults to
    ``history.kinematics``.  All samples are used: slice with
    :func:`~npam_ros.io.force_history.last_periods` or average with
    :func:`~npam_ros.io.force_history.phase_average` first (the thesis used one
    period of a periodic case and five periods of a non-periodic one).
    """
    if kin is None:
        kin = getattr(history, 'kinematics', None)
        if kin is None:
            raise ValueError('kin (kinematics) = None is invalid: allowed a Kinematics, '
                             'or a history whose metadata gives k, h0, theta_m_deg, '
                             'theta0_deg, phi_deg')
    ld = lift_drag_from_forces(history.t_hat, history.fx_hat, history.fz_hat, kin)
    a, cl, cd = ld.alpha_eff, ld.cl, ld.cd
    pos, neg = _sign_masks(a)

    lin = fit_cl_linear(a, cl)
    const = fit_cl_constant(a, cl)
    cd_a = fit_cd_alpha2(a, cd)
    cl_const = const(a)
    cd_c = fit_cd_cl2(cl_const, cd)
    cl_lin = lin(a)
    cd_l = fit_cd_cl2(cl_lin, cd)
    cd_mean_pos, cd_mean_neg = mean_cd_by_sign(a, cd_a.k1, cd_a.k2)
    e_pos, e_neg = efficiency_constant(const.cl_pos, const.cl_neg, cd_mean_pos, cd_mean_neg)

    e_ref = efficiency_from_coefficients(a, cl, cd)
    e_const = np.where(a >= 0.0, e_pos, e_neg)
    e_par = efficiency_parabolic(a, const.cl_pos, const.cl_neg, cd_a.k1, cd_a.k2)
    cd_c_pos, cd_c_neg = cd_c(np.array([const.cl_pos, const.cl_neg]))

    return FitResult(
        n_samples=int(a.size), n_pos=int(pos.sum()), n_neg=int(neg.sum()),
        cl_pos=const.cl_pos, cl_neg=const.cl_neg,
        k1_alpha2=cd_a.k1, k2_alpha2=cd_a.k2,
        k1_cl2=cd_c.k1, k2_cl2=cd_c.k2,
        cd_cl2_pos=float(cd_c_pos), cd_cl2_neg=float(cd_c_neg),
        cd_mean_pos=cd_mean_pos, cd_mean_neg=cd_mean_neg,
        cd_cut_pos=float(cutoff_drag(cd_mean_pos, const.cl_pos)),
        cd_cut_neg=float(cutoff_drag(cd_mean_neg, const.cl_neg)),
        e_pos=e_pos, e_neg=e_neg,
        k1_cl2_linear=cd_l.k1, k2_cl2_linear=cd_l.k2,
        stats_cl_linear=error_stats(cl_lin, cl),
        stats_cd_alpha2=error_stats(cd_a(a), cd),
        stats_cl_constant=error_stats(cl_const, cl),
        stats_cd_cl2=error_stats(cd_c(cl_const), cd),
        stats_cd_cl2_linear=error_stats(cd_l(cl_lin), cd),
        stats_e_constant=error_stats(e_const, e_ref),
        stats_e_parabolic=error_stats(e_par, e_ref),
    )
