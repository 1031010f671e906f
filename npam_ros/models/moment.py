"""Pitching moment of the quasi-steady models: centre-of-pressure laws and NPAM's moment.

Convention (docs/conventions.md): nondimensional with c, U∞ and ρ; the
moment ``M̂ = M/(ρ U∞² c²)`` per unit span is taken about the pivot
(``x_p`` chords from the leading edge, on the chord line) and is **nose
up positive**; ``C_m = 2 M̂``.  Airfoil normal ``e_n = (sin θ, cos θ)``.
A force ``F̂`` whose chord-normal part ``F̂_n = F̂·e_n`` acts at ``x_cp``
chords from the leading edge has the moment

    M̂ = (x_p − x_cp) F̂_n                                   (moment_of_normal_force)

(a normal force aft of the pivot pitches the nose down); its chordwise
part acts along the chord line, through the pivot, and adds nothing.

* :func:`centre_of_pressure` — the law ``x_cp = x_cp0 + x_sep f(α)`` with
  ``f = sin² α`` or ``|sin α|``: the quarter chord of thin-airfoil theory
  (Katz & Plotkin 2001 §5.2) for attached flow, moving aft as the flow
  separates towards the mid-chord of a plate normal to the stream (the
  Kirchhoff-flow trend of the static moment, e.g. Leishman 2006 §7.8);
  used by the extended model (:mod:`npam_ros.models.unsteady`).
* :class:`MomentLaw` — those constants as one object, for a force computed
  elsewhere (the vortex model's: :func:`npam_ros.models.unsteady.force_law_moment`,
  :func:`npam_ros.models.vortex.periodic_wrench`).
* **NPAM's moment — an extension of ours, not the thesis's** (the thesis has
  no moment): the whole NPAM force, whose chord-normal part acts at a
  centre of pressure ``x_cp±`` per sign of α_eff, fitted on the DNS of each
  case as the thesis fits Cl± (:func:`npam_moment`; the per-case table
  ``npam_ros/data/npam_cop_constants.csv`` is written by
  ``npam study moment --write-npam-cop``, :func:`npam_cop_table`).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Dict, Optional, Union

import numpy as np

from npam_ros.core.kinematics import Kinematics
from npam_ros.core.resources import data_file
from npam_ros.core.validation import check_finite
from npam_ros.models.cases import nearest_case

COP_LAWS = ('sin2', 'abs_sin')
"""Shapes ``f(α)`` of the centre-of-pressure law: ``sin² α`` or ``|sin α|``."""
NPAM_COP_FILE = 'npam_cop_constants.csv'
"""The shipped per-case centre-of-pressure table of NPAM's moment (``npam_ros/data``)."""


def separation_shape(alpha, law: str = 'sin2'):
    """``f(α)`` of the centre-of-pressure law: ``sin² α`` (``'sin2'``) or ``|sin α|``.

    Both are 0 in attached flow at α = 0, even in α, and 1 for a plate
    normal to the stream.  A float stays a float.
    """
    if law not in COP_LAWS:
        raise ValueError(f'cop law = {law!r} is invalid: allowed one of {", ".join(COP_LAWS)}')
    s = np.sin(alpha)
    return s * s if law == 'sin2' else np.abs(s)


def centre_of_pressure(alpha, xcp0: float = 0.25, xcp_sep: float = 0.0, law: str = 'sin2'):
    """``x_cp = x_cp0 + x_sep f(α)`` [chords from the leading edge] (module doc).

    Theory: ``x_cp0 = ¼`` (thin-airfoil theory, attached flow) and
    ``x_sep > 0`` moves the centre aft as the flow separates; α is the
    effective angle of attack [rad].
    """
    return xcp0 + xcp_sep * separation_shape(alpha, law)


@dataclass(frozen=True)
class MomentLaw:
    """A moment law: centre of pressure ``x_cp = xcp0 + xcp_sep f(α)`` and a non-circulatory gain.

    The chord-normal part of a force less its added-mass part acts at
    ``x_cp`` (chords from the leading edge; ``f`` by ``cop_law``, one of
    :data:`COP_LAWS`), and ``g_am_moment`` times the non-circulatory moment
    is added (:func:`npam_ros.models.unsteady.force_law_moment`).  Theory:
    ``(¼, 0, 1)``.
    """

    xcp0: float = 0.25
    xcp_sep: float = 0.0
    g_am_moment: float = 1.0
    cop_law: str = 'sin2'

    def __post_init__(self):
        """Validate: finite constants, a known law."""
        for name in ('xcp0', 'xcp_sep', 'g_am_moment'):
            check_finite(name, getattr(self, name))
        separation_shape(0.0, self.cop_law)


def normal_force(fx, fz, theta):
    """Chord-normal part ``F̂_n = F̂·e_n = F̂x sin θ + F̂z cos θ`` of a force (F̂ units)."""
    fx, fz = np.asarray(fx, dtype=float), np.asarray(fz, dtype=float)
    return fx * np.sin(theta) + fz * np.cos(theta)


def moment_of_normal_force(fn, x_cp, pivot: float = 0.25):
    """``M̂ = (x_p − x_cp) F̂_n``: a chord-normal force ``F̂_n`` at ``x_cp``, about the pivot."""
    return (pivot - np.asarray(x_cp, dtype=float)) * np.asarray(fn, dtype=float)


@dataclass(frozen=True)
class NpamCop:
    """NPAM's centre of pressure for one case: ``x_cp+`` (α_eff ≥ 0) and ``x_cp−`` (α_eff < 0).

    Chords from the leading edge; ``source`` says where they come from.
    """

    case: str
    xcp_pos: float
    xcp_neg: float
    source: str = ''

    def __post_init__(self):
        """Validate: both finite."""
        check_finite('xcp_pos (NPAM centre of pressure, α_eff ≥ 0)', self.xcp_pos)
        check_finite('xcp_neg (NPAM centre of pressure, α_eff < 0)', self.xcp_neg)

    def at(self, alpha) -> np.ndarray:
        """``x_cp`` per sample: ``xcp_pos`` where α_eff ≥ 0, ``xcp_neg`` elsewhere."""
        return np.where(np.asarray(alpha, dtype=float) >= 0.0, self.xcp_pos, self.xcp_neg)


def npam_moment(fx, fz, theta, alpha, cop: NpamCop, pivot: float = 0.25) -> np.ndarray:
    """NPAM's pitching moment ``M̂ = (x_p − x_cp±) F̂·e_n`` (nose up > 0; not the thesis's).

    ``fx, fz``: NPAM's force F̂ (:func:`npam_ros.models.npam.predict`),
    ``theta`` the pitch [rad], ``alpha`` NPAM's α_eff [rad] (which picks
    ``x_cp+`` or ``x_cp−``, as it picks Cl±), ``pivot`` x_p/c.  NPAM is one
    quasi-steady element with no added mass, so the whole normal force acts
    at the fitted centre of pressure.
    """
    return moment_of_normal_force(normal_force(fx, fz, theta), cop.at(alpha), pivot)


def npam_cop_table(path: Optional[Union[str, Path]] = None) -> Dict[str, NpamCop]:
    """Read a centre-of-pressure table (default: the shipped one), ``{case: NpamCop}``.

    CSV with ``#`` comment lines and the columns ``case, xcp_pos, xcp_neg``
    (others ignored); ValueError naming the file and the row on bad input.
    """
    if path is None:
        return dict(_shipped())
    return _read(Path(path))


@lru_cache(maxsize=1)
def _shipped() -> Dict[str, NpamCop]:
    return _read(data_file(NPAM_COP_FILE))


def _read(path: Path) -> Dict[str, NpamCop]:
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as exc:
        raise ValueError(f'centre-of-pressure table {str(path)!r} is invalid: '
                         f'{exc.strerror}') from None
    rows = csv.DictReader(line for line in text.splitlines() if not line.startswith('#'))
    out = {}
    for i, r in enumerate(rows, start=1):
        try:
            out[r['case']] = NpamCop(r['case'], float(r['xcp_pos']), float(r['xcp_neg']),
                                     str(path.name))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f'centre-of-pressure table {str(path)!r} row {i} is invalid: '
                             f'{exc} (allowed columns case, xcp_pos, xcp_neg)') from None
    return out


def npam_cop(name: str, path: Optional[Union[str, Path]] = None) -> NpamCop:
    """The centre of pressure of case ``name`` in the table at ``path`` (default: shipped)."""
    table = npam_cop_table(path)
    if name not in table:
        raise ValueError(f'case = {name!r} is invalid for the centre-of-pressure table: '
                         f'allowed one of {", ".join(sorted(table))}')
    return table[name]


def npam_cop_of(case: str, kin: Kinematics,
                path: Optional[Union[str, Path]] = None) -> NpamCop:
    """NPAM's centre of pressure for a run of case ``case`` with kinematics ``kin``.

    The case's row of the table at ``path`` (default: the shipped one), else
    — off the grid, or explicit kinematics — the row of the grid case
    nearest to ``(θm, φ)`` of ``kin`` (:func:`npam_ros.models.cases.nearest_case`),
    as the moment study does off the grid.
    """
    table = npam_cop_table(path)
    if case in table:
        return table[case]
    near = nearest_case(kin.theta_m, kin.phi).name
    if near not in table:
        raise ValueError(f'case = {case!r} is invalid for the centre-of-pressure table: '
                         f'allowed one of {", ".join(sorted(table))} (nor is its nearest grid '
                         f'case {near})')
    return table[near]


def write_npam_cop_table(path: Union[str, Path], rows, header_lines=()) -> str:
    """Write a centre-of-pressure table that :func:`npam_cop_table` reads; returns its path.

    ``rows``: ``(NpamCop, {column: value})`` pairs; ``header_lines`` become
    ``#`` comment lines (provenance).
    """
    rows = list(rows)
    extra = sorted({k for _, e in rows for k in e})
    lines = [f'# {h}' for h in header_lines]
    lines.append(','.join(['case', 'xcp_pos', 'xcp_neg'] + extra))
    for cop, e in rows:
        cells = [cop.case, f'{cop.xcp_pos:.6f}', f'{cop.xcp_neg:.6f}']
        cells += [f'{e[k]:.6g}' if isinstance(e.get(k), float) else str(e.get(k, ''))
                  for k in extra]
        lines.append(','.join(cells))
    Path(path).write_text('\n'.join(lines) + '\n', encoding='utf-8')
    return str(path)


__all__ = ['COP_LAWS', 'NPAM_COP_FILE', 'separation_shape', 'centre_of_pressure', 'MomentLaw',
           'normal_force', 'moment_of_normal_force', 'NpamCop', 'npam_moment',
           'npam_cop_table', 'npam_cop', 'npam_cop_of', 'write_npam_cop_table']
