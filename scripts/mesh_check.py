#!/usr/bin/env python3
"""Mesh check of the force: every run on the finer mesh L1 against its L0 run.

For each ``npam_ros/data/reference/studies/L1/<case>.csv`` whose L0 run is in
the database or in ``offgrid/``, both phase-averaged over their last five
periods (:func:`~npam_ros.analysis.extended_fit.reference_case`): ε_avg of
Ct and Cz of L1 against L0 (the thesis statistics, docs/dns_report.md), and
the shipped vortex model's periodic force
(:func:`~npam_ros.models.vortex.periodic_wrench`) scored against each mesh.
A model error much larger than the L1-against-L0 one is the model's, not
the mesh's.  Maneuvers run on L1 (they do not repeat) are compared in the
time domain by ``npam study maneuvers`` instead (docs/maneuver_results.md).
The power is checked by ``npam study moment`` (docs/moment_results.md).
Usage::

    .venv/bin/python scripts/mesh_check.py
"""

from __future__ import annotations

from pathlib import Path
import sys
from typing import Dict, List

from npam_ros.analysis import extended_fit as xf
from npam_ros.core.resources import REFERENCE_DIR
from npam_ros.models.constants import load_vortex
from npam_ros.models.vortex import periodic_wrench


def coarse_runs(reference_dir: Path) -> Dict[str, xf.ReferenceCase]:
    """The L0 runs by name: the database's and the off-grid ones."""
    runs = {c.name: c for c in xf.load_reference_cases(reference_dir)}
    offgrid = xf.load_reference_cases(reference_dir / 'offgrid', names=())
    runs.update({c.name: c for c in offgrid})
    return runs


def check_lines(reference_dir: Path = REFERENCE_DIR) -> List[str]:
    """A Markdown table, one row per case run on both meshes."""
    coarse = coarse_runs(reference_dir)
    fine = xf.load_reference_cases(reference_dir / 'studies' / 'L1', names=sorted(coarse))
    params = load_vortex()
    lines = ['| case | L1 against L0: ε_avg Ct / Cz | vortex against L0 | vortex against L1 |',
             '|---|---|---|---|']
    for f in sorted(fine, key=lambda c: c.name):
        c = coarse.get(f.name)
        if c is None:
            continue
        mesh = xf.score(c, f.t, f.ct, f.cz)
        t, fx, fz, _ = periodic_wrench(c.kin, params, c.pivot)
        v0, v1 = xf.score(c, t, -2 * fx, 2 * fz), xf.score(f, t, -2 * fx, 2 * fz)
        lines.append(f'| {c.name} | {mesh.ct.eps_avg:.3f} / {mesh.cz.eps_avg:.3f} | '
                     f'{v0.ct.eps_avg:.3f} / {v0.cz.eps_avg:.3f} | '
                     f'{v1.ct.eps_avg:.3f} / {v1.cz.eps_avg:.3f} |')
    return lines


def main() -> int:
    """Print the table."""
    print('\n'.join(check_lines()))
    return 0


if __name__ == '__main__':
    sys.exit(main())
