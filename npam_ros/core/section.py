"""The airfoil section: symmetric NACA four-digit thickness (Abbott & von Doenhoff 1959, §6.4).

One definition of the section shared by the OpenFOAM mesh
(:mod:`npam_ros.cfd.mesh`) and the vortex model's pressure force on the
thickness (:func:`npam_ros.models.vortex.thickness_force`).  Lengths in
chords, ``0 ≤ ξ ≤ 1`` from the leading edge.
"""

from __future__ import annotations

import re
from typing import Tuple

import numpy as np

from npam_ros.core.validation import check_range, InvalidValue

NACA_COEFFS_OPEN = (0.2969, -0.1260, -0.3516, 0.2843, -0.1015)
"""NACA 4-digit thickness coefficients, open trailing edge (the classical set)."""
NACA_COEFFS_CLOSED = (0.2969, -0.1260, -0.3516, 0.2843, -0.1036)
"""Closed trailing-edge variant (last coefficient −0.1036): ``y_t(1) = 0``; the mesh's section."""
SECTION_THICKNESS = 0.12
"""t/c of the reference database's section, the NACA 0012."""
THICKNESS_RANGE = (0.04, 0.30)
"""t/c of the symmetric sections the O-grid generator is checked for (NACA 0004 … 0030)."""


def check_thickness(name: str, thickness) -> float:
    """``thickness`` (t/c) as a float in :data:`THICKNESS_RANGE`; InvalidValue naming ``name``."""
    return float(check_range(name, thickness, *THICKNESS_RANGE))


def parse_section(name: str, text) -> float:
    """t/c of a symmetric NACA 4-digit section given as ``'NACA 0009'``, ``'0009'`` or ``0.09``.

    The last two digits are the maximum thickness in percent of the chord
    (Abbott & von Doenhoff 1959, §6.4); the first two must be ``00``
    (symmetric: no camber).  InvalidValue naming ``name`` otherwise.
    """
    if isinstance(text, bool):
        raise InvalidValue(name, f'{name} = {text!r} is invalid: allowed a symmetric NACA '
                                 "4-digit name such as 'NACA 0009' or t/c as a number")
    if isinstance(text, (int, float)):
        return check_thickness(name, text)
    m = re.fullmatch(r'\s*(?:naca\s*)?(\d{4})\s*', str(text), flags=re.I)
    if m is None or not m.group(1).startswith('00'):
        raise InvalidValue(name, f'{name} = {text!r} is invalid: allowed a symmetric NACA '
                                 "4-digit name 'NACA 00xx' (xx = t/c in percent, "
                                 f'{round(100 * THICKNESS_RANGE[0]):02d}-'
                                 f'{round(100 * THICKNESS_RANGE[1]):02d}) or t/c as a number')
    return check_thickness(name, int(m.group(1)[2:]) / 100.0)


def section_name(thickness: float) -> str:
    """``'NACA 0012'`` for t/c 0.12 (whole percent), else ``'NACA 4-digit symmetric, t/c = …'``."""
    pct = 100.0 * float(thickness)
    if abs(pct - round(pct)) < 1e-9:
        return f'NACA 00{int(round(pct)):02d}'
    return f'NACA 4-digit symmetric, t/c = {float(thickness):g}'


def naca_thickness(x: np.ndarray, t: float = SECTION_THICKNESS,
                   coeffs: Tuple[float, ...] = NACA_COEFFS_CLOSED) -> np.ndarray:
    """Half thickness ``y_t(x)`` of a symmetric NACA 4-digit section [c].

    ``y_t = 5 t (a0 sqrt(x) + a1 x + a2 x^2 + a3 x^3 + a4 x^4)``, ``0 <= x <= 1``.
    """
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    a0, a1, a2, a3, a4 = coeffs
    return 5.0 * t * (a0 * np.sqrt(x) + x * (a1 + x * (a2 + x * (a3 + x * a4))))


def naca_thickness_slope(xi, thickness: float) -> np.ndarray:
    """``dy_t/dξ`` of the NACA four-digit symmetric half-thickness ``y_t(ξ)`` (t/c ``thickness``).

    ``y_t = 5t (0.2969 √ξ − 0.1260 ξ − 0.3516 ξ² + 0.2843 ξ³ − 0.1036 ξ⁴)``:
    the closed-trailing-edge variant (:data:`NACA_COEFFS_CLOSED`) that the
    OpenFOAM mesh uses, so ``y_t(1) = 0`` and a uniform pressure has no
    chordwise force.  Zero at ξ = 0.30 (maximum thickness), ``∝ 1/√ξ`` at
    the leading edge.
    """
    xi = np.asarray(xi, dtype=float)
    c = NACA_COEFFS_CLOSED
    return 5.0 * thickness * (0.5 * c[0] / np.sqrt(xi) + c[1] + 2.0 * c[2] * xi
                              + 3.0 * c[3] * xi * xi + 4.0 * c[4] * xi ** 3)
