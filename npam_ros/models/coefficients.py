"""Lift, drag and efficiency laws of NPAM (thesis section 3.2).

Sign convention (section 3.2.3): the efficiency is positive when the forces
have their expected signs, i.e. ``E = sign(α_eff) · Cl / Cd``.  The drag
cut-off ``|Cd| >= 0.2 |Cl|`` keeps ``|E| <= 5``; it preserves the sign of
``Cd`` (a fitted ``K1 < 0`` can make the parabolic drag negative, which is
what produces the extra jumps of the thesis's fig. 4.4).

Two efficiency models (section 3.2.3):

* ``constant``  — ``E± = sign · Cl± / Cd±`` with ``Cd±`` the mean of the
  fitted ``Cd(α)`` over each sign of α (tables 3.11 → 3.12);
* ``parabolic`` — ``E(α) = sign · Cl± / Cd_cut(K1 + K2 α²)`` (table 3.3).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Tuple

import numpy as np

from npam_ros.core.validation import check_finite, check_nonzero

CUTOFF_RATIO = 0.2
"""Minimum |Cd| / |Cl| (section 3.2.3): ``|E| <= 1 / 0.2 = 5``."""

E_MODELS = ('constant', 'parabolic')


def cutoff_drag(cd, cl):
    """Apply ``|Cd| >= 0.2 |Cl|`` keeping the sign of Cd (section 3.2.3).

    Works on scalars or arrays; ``Cd = 0`` is treated as positive.
    """
    cd = np.asarray(cd, dtype=float)
    sign = np.where(cd < 0.0, -1.0, 1.0)
    out = sign * np.maximum(np.abs(cd), CUTOFF_RATIO * np.abs(np.asarray(cl, dtype=float)))
    return out if out.ndim else float(out)


def efficiency_constant(cl_pos: float, cl_neg: float, cd_pos: float,
                        cd_neg: float) -> Tuple[float, float]:
    """Constant efficiencies ``(E+, E−)`` with the cut-off (tables 3.5, 3.11 → 3.12).

    ``E+ = Cl+ / Cd+,cut`` and ``E− = −Cl− / Cd−,cut``, so ``|E±| <= 5``; e.g.
    MAS 2001 (``Cl− = +0.4301``, ``Cd− = 0.0860``) gives ``E− = −5``.
    """
    cp = check_finite('cl_pos (Cl for alpha_eff > 0)', cl_pos)
    cn = check_finite('cl_neg (Cl for alpha_eff < 0)', cl_neg)
    dp = check_finite('cd_pos (Cd for alpha_eff > 0)', cd_pos)
    dn = check_finite('cd_neg (Cd for alpha_eff < 0)', cd_neg)
    for name, c, d in (('cl_pos, cd_pos', cp, dp), ('cl_neg, cd_neg', cn, dn)):
        if c == 0.0 and d == 0.0:
            raise ValueError(f'{name} = 0, 0 is invalid: allowed Cl or Cd nonzero '
                             f'(E = Cl/Cd undefined)')
    return float(cp / cutoff_drag(dp, cp)), float(-cn / cutoff_drag(dn, cn))


def efficiency_parabolic(alpha, cl_pos: float, cl_neg: float, k1: float, k2: float):
    """``E(α) = sign(α) Cl± / Cd_cut(K1 + K2 α²)`` (section 3.2.3.2); α in rad."""
    alpha = np.asarray(alpha, dtype=float)
    pos = alpha >= 0.0
    cl = np.where(pos, check_finite('cl_pos (Cl for alpha_eff > 0)', cl_pos),
                  check_finite('cl_neg (Cl for alpha_eff < 0)', cl_neg))
    cd = cutoff_drag(check_finite('k1 (drag constant K1)', k1)
                     + check_finite('k2 (drag constant K2)', k2) * alpha * alpha, cl)
    with np.errstate(divide='ignore', invalid='ignore'):
        return np.where(cd != 0.0, np.where(pos, 1.0, -1.0) * cl / np.where(cd != 0.0, cd, 1.0),
                        0.0)


@dataclass(frozen=True)
class Coefficients:
    """Fitted aerodynamic constants of one case.

    Attributes
    ----------
    cl_pos, cl_neg: constant lift coefficient for α_eff > 0 and < 0 (table 3.5).
    k1, k2: parabolic drag ``Cd = K1 + K2 α_eff²``, α in rad (table 3.3).
    cd_pos, cd_neg: mean of that drag over each sign of α_eff (table 3.11).
    """

    cl_pos: float
    cl_neg: float
    k1: float
    k2: float
    cd_pos: float
    cd_neg: float

    def __post_init__(self):
        """Validate: all finite, Cl± nonzero (E = 0 is not allowed)."""
        for name in ('k1', 'k2', 'cd_pos', 'cd_neg'):
            check_finite(name, getattr(self, name))
        check_nonzero('cl_pos (Cl for alpha_eff > 0)', self.cl_pos)
        check_nonzero('cl_neg (Cl for alpha_eff < 0)', self.cl_neg)

    @property
    def efficiency(self) -> Tuple[float, float]:
        """Constant-model efficiencies ``(E+, E−)`` (table 3.12)."""
        return efficiency_constant(self.cl_pos, self.cl_neg, self.cd_pos, self.cd_neg)


@dataclass(frozen=True)
class ForceLaw:
    """Instantaneous ``Cl(α)`` and ``Cd(α)`` used by the force model.

    ``lift_pos``/``lift_neg`` are the lift coefficients applied in the force
    (Option 2: ``Cl±``; Option 1: the unit law ``±1``, scaled later by
    ``C_L0``, eqs. 2.39–2.40).  The drag follows from the efficiency,
    ``Cd = sign(α) Cl / E(α)`` (eq. 2.11 with 2.38).
    """

    lift_pos: float
    lift_neg: float
    coefficients: Coefficients
    e_model: str = 'constant'

    def __post_init__(self):
        """Validate the efficiency model name; cache the constant efficiencies."""
        if self.e_model not in E_MODELS:
            raise ValueError(f'e_model = {self.e_model!r} is invalid: allowed one of '
                             f'{", ".join(E_MODELS)}')
        e_pos, e_neg = self.coefficients.efficiency
        check_nonzero('E+ (efficiency for alpha_eff > 0)', e_pos)
        check_nonzero('E- (efficiency for alpha_eff < 0)', e_neg)
        object.__setattr__(self, '_inv_e', (1.0 / e_pos, 1.0 / e_neg))

    def lift_drag(self, alpha):
        """Return ``(Cl, Cd)`` arrays for effective angles ``alpha`` [rad]."""
        c = self.coefficients
        pos = np.asarray(alpha) >= 0.0
        cl = np.where(pos, self.lift_pos, self.lift_neg)
        if self.e_model == 'constant':
            inv_e = np.where(pos, self._inv_e[0], self._inv_e[1])
        else:  # 1/E = sign(α) Cd_cut / Cl± (validated constants: no checks on the hot path)
            a = np.asarray(alpha, dtype=float)
            cl_ref = np.where(pos, c.cl_pos, c.cl_neg)
            cd = c.k1 + c.k2 * a * a
            cd_cut = np.where(cd < 0.0, -1.0, 1.0) * np.maximum(np.abs(cd),
                                                                CUTOFF_RATIO * np.abs(cl_ref))
            inv_e = np.where(pos, 1.0, -1.0) * cd_cut / cl_ref
        return cl, np.where(pos, 1.0, -1.0) * cl * inv_e

    def lift_drag_scalar(self, alpha: float) -> Tuple[float, float]:
        """Scalar fast path of :meth:`lift_drag` (plain floats)."""
        c = self.coefficients
        pos = alpha >= 0.0
        cl = self.lift_pos if pos else self.lift_neg
        if self.e_model == 'constant':
            inv_e = self._inv_e[0] if pos else self._inv_e[1]
        else:
            cl_ref = c.cl_pos if pos else c.cl_neg
            cd = c.k1 + c.k2 * alpha * alpha
            cd = math.copysign(max(abs(cd), CUTOFF_RATIO * abs(cl_ref)), 1.0 if cd >= 0 else -1.0)
            inv_e = (1.0 if pos else -1.0) * cd / cl_ref
        return cl, (1.0 if pos else -1.0) * cl * inv_e

    def breakpoints(self) -> Tuple[float, ...]:
        """Sorted angles [rad] where ``Cl`` or ``Cd`` jump or kink.

        Always α = 0 (eq. 2.39).  For the parabolic model also the zeros
        ``±√(−K1/K2)`` of ``K1 + K2 α²`` (the sign-keeping cut-off flips the
        drag there) and the kinks where ``|K1 + K2 α²| = 0.2 |Cl±|`` (the
        cut-off starts or stops), so that every piece between two
        breakpoints is smooth.
        """
        c = self.coefficients
        points = [0.0]
        if self.e_model == 'parabolic' and c.k2 != 0.0:
            for sign, cl in ((1.0, c.cl_pos), (-1.0, c.cl_neg)):
                for level in (0.0, CUTOFF_RATIO * abs(cl), -CUTOFF_RATIO * abs(cl)):
                    a2 = (level - c.k1) / c.k2
                    if a2 > 0.0:
                        points.append(sign * math.sqrt(a2))
        return tuple(sorted(set(points)))
