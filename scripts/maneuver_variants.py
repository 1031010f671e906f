#!/usr/bin/env python3
"""How firm the maneuvers' during / after ratio is, and where the vortex model's Cz errs.

Two measurements behind docs/maneuver_results.md's unmet ratio goal (prints
figures, asserts nothing):

* the vortex model offline over the whole motion of k-thm-down and
  k-thm-fast (:func:`~npam_ros.analysis.maneuvers.offline_vortex_history`,
  scored as the report scores it), shipped and with one numerical or
  physical setting changed — the far-wake bound and the viscous core
  growth: how far the strokes' during / after ratio moves with the model's
  realisation;
* per grid case, the peak of the shipped vortex model's periodic Cz
  (:func:`~npam_ros.models.vortex.periodic_forces`) over the DNS's peak
  (its phase average), the largest and the smallest Cz of the period.

Usage::

    .venv/bin/python scripts/maneuver_variants.py
"""

from __future__ import annotations

from dataclasses import replace
import sys

import numpy as np

from npam_ros.analysis.extended_fit import load_reference_cases
from npam_ros.analysis.maneuvers import offline_vortex_history, score_maneuver
from npam_ros.core.conventions import vertical_coefficient
from npam_ros.core.resources import REFERENCE_DIR
from npam_ros.io.force_history import read_force_history
from npam_ros.models.constants import load_vortex
from npam_ros.models.vortex import periodic_forces

MANEUVERS = ('k-thm-down', 'k-thm-fast')
"""The maneuvers whose ratio misses 1.3."""


def variants():
    """``(label, VortexParams)``: the shipped model and one change each."""
    base = load_vortex()
    return (('shipped (far wake 20 c)', base), ('far wake 8 c', replace(base, far_wake=8.0)),
            ('Lamb-Oseen core growth (diffusion 1)', replace(base, diffusion=1.0)))


def ratio_lines():
    """One line per maneuver and variant: ε_avg and the during / after ratio."""
    out = []
    for name in MANEUVERS:
        ref = read_force_history(REFERENCE_DIR / 'maneuvers' / f'{name}.csv')
        for label, prm in variants():
            s = score_maneuver(offline_vortex_history(ref, prm), ref)
            da = s['during_over_after']
            out.append(f'{name:11s} {label:38s} Ct {s["ct"].eps_avg:.3f} Cz '
                       f'{s["cz"].eps_avg:.3f}  during / after {da["ct"]:.2f}, {da["cz"]:.2f}')
    return out


def peak_lines():
    """Per grid case: the model's Cz extremes over the DNS's, and their range."""
    prm = load_vortex()
    out, ratios = [], []
    for c in load_reference_cases(REFERENCE_DIR):
        _, _, fz = periodic_forces(c.kin, prm, c.pivot)
        cz = vertical_coefficient(fz)
        hi, lo = cz.max() / c.cz.max(), cz.min() / c.cz.min()
        ratios.append(hi)
        out.append(f'{c.name}  max Cz model / DNS {hi:.3f}   min Cz model / DNS {lo:.3f}')
    out.append(f'max Cz model / DNS over the 18 cases: {min(ratios):.3f} to {max(ratios):.3f}, '
               f'mean {np.mean(ratios):.3f}')
    return out


def main() -> int:
    """Print both tables."""
    print('\n'.join(ratio_lines()))
    print()
    print('\n'.join(peak_lines()))
    return 0


if __name__ == '__main__':
    sys.exit(main())
