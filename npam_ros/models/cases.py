"""The thesis's 18 reference cases and their fitted constants (default data).

Data: ``npam_ros/data/thesis_constants.csv``, extracted from the thesis's
tables 3.1, 3.3, 3.5, 3.7, 3.8, 3.11 and 3.12 by
``scripts/extract_thesis_tables.py`` (provenance in the file header).  Case
names follow table 3.1: ``TTPP`` with ``θm = TT`` degrees and
``φ = 30 + 20·PP`` degrees (``2005``: θm = 20°, φ = 130°); every case has
``k = 1.41``, ``h0/c = 1``, ``θ0 = 30°``, NACA 0012 at Re = 1000.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from functools import lru_cache
import math
from typing import Dict, Tuple

from npam_ros.models.coefficients import Coefficients
from npam_ros.core.kinematics import Kinematics
from npam_ros.core.resources import data_file, OFFGRID_DIR, REFERENCE_DIR

THESIS_K = 1.41
THESIS_H0 = 1.0
THESIS_THETA0_DEG = 30.0
THESIS_SOURCE = ('E. Morales Tirado, "Aerodynamic models for high-amplitude, low Reynolds '
                 'flapping airfoils", BSc thesis, Universidad Carlos III de Madrid')


@dataclass(frozen=True)
class Case:
    """One reference case: kinematics, fitted constants and the thesis's extras."""

    name: str
    theta_m_deg: float
    phi_deg: float
    periodic: bool
    coefficients: Coefficients
    extras: Dict[str, float]

    @property
    def kinematics(self) -> Kinematics:
        """Kinematics of the case: k = 1.41, h0/c = 1, θ0 = 30° and its θm, φ."""
        return Kinematics.from_degrees(THESIS_H0, THESIS_K, self.theta_m_deg,
                                       THESIS_THETA0_DEG, self.phi_deg)

    @property
    def efficiency(self) -> Tuple[float, float]:
        """Table 3.12 values ``(E+, E−)`` as printed in the thesis."""
        return self.extras['e_pos'], self.extras['e_neg']


@lru_cache(maxsize=1)
def _load() -> Dict[str, Case]:
    text = data_file('thesis_constants.csv').read_text(encoding='utf-8')
    rows = csv.DictReader(line for line in text.splitlines() if not line.startswith('#'))
    out = {}
    for r in rows:
        vals = {k: float(v) for k, v in r.items() if k not in ('case', 'periodic')}
        coeffs = Coefficients(vals['cl_pos'], vals['cl_neg'], vals['k1'], vals['k2'],
                              vals['cd_pos'], vals['cd_neg'])
        out[r['case']] = Case(r['case'], vals['theta_m_deg'], vals['phi_deg'],
                              r['periodic'] == '1', coeffs, vals)
    return out


CASE_NAMES = tuple(sorted(_load()))


def thesis_case(name: str) -> Case:
    """Return the case named ``name`` (``'0000'`` … ``'2005'``)."""
    cases = _load()
    key = str(name).strip()
    if key not in cases:
        raise ValueError(f'case = {name!r} is invalid: allowed one of {", ".join(CASE_NAMES)}')
    return cases[key]


def reference_path(name: str):
    """Path of the bundled reference force history of case ``name``, or None.

    Our own OpenFOAM results (``npam_ros/data/reference/<case>.csv``, see
    docs/cfd.md), or an off-grid validation run of that name
    (``reference/offgrid/<name>.csv``, e.g. ``1003-k0.8``); None when the
    simulation has not been run.
    """
    for path in (REFERENCE_DIR / f'{name}.csv', OFFGRID_DIR / f'{name}.csv'):
        if path.is_file():
            return path
    return None


def nearest_case(theta_m: float, phi: float) -> Case:
    """The grid case closest to ``(θm, φ)`` given in **radians**.

    Distance is measured in degrees on the (θm, φ) grid, φ wrapped to
    [-180, 180); used by the estimator's ``table`` coefficient source.
    """
    tm, ph = math.degrees(theta_m), math.degrees(phi)

    def dist(c: Case) -> float:
        dphi = (ph - c.phi_deg + 180.0) % 360.0 - 180.0
        return math.hypot(tm - c.theta_m_deg, dphi)
    return min(_load().values(), key=dist)


def in_validity_envelope(theta_m: float, phi: float, tol_deg: float = 10.0) -> bool:
    """Whether ``(θm, φ)`` [rad] lies where the thesis found NPAM useful (section 5.1).

    The thesis concludes NPAM is useful for θm ∈ {0°, 10°} and φ ∈ {70°, 90°,
    110°}; we accept θm ∈ [-tol, 10 + tol] and φ ∈ [70 − tol, 110 + tol]
    degrees (k = 1.41, h0/c = 1, θ0 = 30° implied).
    """
    tm, ph = math.degrees(theta_m), math.degrees(phi) % 360.0
    return -tol_deg <= tm <= 10.0 + tol_deg and 70.0 - tol_deg <= ph <= 110.0 + tol_deg
