#!/usr/bin/env python3
"""Study: can a fitted correction close the extended model's gap on the grid and transfer.

The study behind docs/extended_model.md, "Where the rest of the error is, and what
fitting it does".  Starting
from the shipped extended model (npam_ros/data/extended_constants.json, its
self-consistent induced velocity), the residual force of each reference case
is fitted by a correction that depends on the instantaneous flow state only:

* ``poly-N``: coefficients along the lift direction ``l̂`` (odd) and the wind
  ``V̂`` (even) of the state ``(α_eff, α̇ c/Û, θ̇ c/Û)``, polynomials of total
  degree ≤ N, force ``½ Û² ΔC`` — the mirror symmetry of the symmetric
  section is built in (lift odd, drag even under α, α̇, θ̇ → −α, −α̇, −θ̇);
* ``gated-poly-N``: the same, multiplied by a gate ``1/(1 + exp(−(|α| −
  10°)/3°))`` that switches it off in attached flow (|α_eff| < 10°), where
  the model reduces to linear theory;
* ``gbr-state`` / ``gbr-kinematics`` (only if scikit-learn is installed): a
  gradient-boosted regression of ΔF̂x, ΔF̂z on ``(sin α, cos α, α̇, Û, θ̇)``,
  or on the raw kinematic state ``(θ, θ̇, ḣ, ḧ)``.

Each is scored leave-one-case-out on the 18 grid cases and, fitted on all 18,
on the off-grid runs (reference/offgrid).  The induced velocity is held at
the shipped model's (the correction's own mean is not iterated), so the
numbers bound what such a term could do inside the model.  Usage::

    .venv/bin/python scripts/state_correction_study.py
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Callable, Dict, List, Sequence, Tuple

import numpy as np

from npam_ros.models.constants import load_extended
from npam_ros.analysis.extended_fit import load_reference_cases, ReferenceCase
from npam_ros.models.unsteady import circulation_basis, Motion

REF = Path(__file__).resolve().parent.parent / 'npam_ros' / 'data' / 'reference'


def case_data(case: ReferenceCase, model) -> Dict[str, np.ndarray]:
    """State, directions, reference force and shipped-model force on the case's samples."""
    if case.kin.beta != 0.0:
        raise ValueError(f'case {case.name}: beta = {case.kin.beta} is invalid here: '
                         'allowed 0 (vertical stroke, as every reference case)')
    r = model.predict(case.kin, case.n)
    t = case.kin.period_samples(case.n)
    m = Motion.from_kinematics(case.kin, t)
    _, (vx, vz, speed, alpha) = circulation_basis(m, model.terms, r.induced, model.pivot,
                                                  case.kin.beta)
    # α̇ = θ̇ − dψ/dt̂, ψ = atan2(−Vz, Vx), with V̇ = −ḧ e_p (β = 0 here: e_p = e_z)
    adot = m.thetadot - vx * m.hddot / speed ** 2
    return {'alpha': alpha, 'ra': adot / speed, 'rt': m.thetadot / speed, 'U': speed,
            'lx': -vz / speed, 'lz': vx / speed, 'theta': m.theta, 'thetadot': m.thetadot,
            'hdot': m.hdot, 'hddot': m.hddot, 'adot': adot,
            'fx': case.fx, 'fz': case.fz, 'bx': r.fx, 'bz': r.fz}


def monomials(degree: int, parity: int) -> List[Tuple[int, ...]]:
    """Exponent index tuples of (α, r_α, r_θ) monomials of total degree ≤ ``degree``."""
    return [c for d in range(degree + 1) if d % 2 == parity
            for c in itertools.combinations_with_replacement(range(3), d)]


GATE_DEG = (10.0, 3.0)
"""Gate of the separated-flow correction: centre and width in degrees of |α_eff|."""


def gate(alpha: np.ndarray) -> np.ndarray:
    """Smooth switch from 0 (attached, |α| well below 10°) to 1 (separated)."""
    centre, width = np.radians(GATE_DEG)
    return 1.0 / (1.0 + np.exp(-(np.abs(alpha) - centre) / width))


def poly_columns(d: Dict[str, np.ndarray], degree: int,
                 gated: bool = False) -> Tuple[np.ndarray, np.ndarray]:
    """Force columns (x, z) of the symmetric polynomial correction."""
    state = np.column_stack([d['alpha'], d['ra'], d['rt']])
    q = 0.5 * d['U'] ** 2 * (gate(d['alpha']) if gated else 1.0)
    lift = [q * np.prod(state[:, list(c)], axis=1) for c in monomials(degree, 1)]
    drag = [q * np.prod(state[:, list(c)], axis=1) for c in monomials(min(degree, 4), 0)
            if c not in ((), (0, 0))]          # cd0, cd2 α² are in the model already
    wx, wz = d['lz'], -d['lx']
    ax = np.column_stack([c * d['lx'] for c in lift] + [c * wx for c in drag])
    az = np.column_stack([c * d['lz'] for c in lift] + [c * wz for c in drag])
    return ax, az


def poly_method(degree: int, gated: bool = False) -> Callable:
    """Fit/predict pair of the polynomial correction (least squares, tiny ridge)."""
    def run(train: Sequence[Dict], test: Dict) -> Tuple[np.ndarray, np.ndarray]:
        rows, rhs = [], []
        for d in train:
            ax, az = poly_columns(d, degree, gated)
            w = 1.0 / np.sqrt(len(d['fx']))
            rows.append(w * np.vstack([ax, az]))
            rhs.append(w * np.concatenate([d['fx'] - d['bx'], d['fz'] - d['bz']]))
        a, b = np.vstack(rows), np.concatenate(rhs)
        x = np.linalg.solve(a.T @ a + 1e-8 * np.eye(a.shape[1]), a.T @ b)
        ax, az = poly_columns(test, degree, gated)
        return test['bx'] + ax @ x, test['bz'] + az @ x
    return run


def gbr_method(keys: Sequence[str]) -> Callable:
    """Fit/predict pair of a gradient-boosted residual regression on ``keys``."""
    from sklearn.ensemble import HistGradientBoostingRegressor

    def feats(d):
        cols = {'sin': np.sin(d['alpha']), 'cos': np.cos(d['alpha'])}
        return np.column_stack([cols.get(k, d.get(k)) for k in keys])

    def run(train, test):
        x = np.vstack([feats(d) for d in train])
        out = []
        for f, b in (('fx', 'bx'), ('fz', 'bz')):
            y = np.concatenate([d[f] - d[b] for d in train])
            reg = HistGradientBoostingRegressor(max_iter=300, learning_rate=0.05,
                                                max_leaf_nodes=15, min_samples_leaf=40)
            reg.fit(x, y)
            out.append(test[b] + reg.predict(feats(test)))
        return out[0], out[1]
    return run


def eps(d: Dict, fx: np.ndarray, fz: np.ndarray) -> Tuple[float, float]:
    """ε_avg of Ct = −2F̂x and Cz = 2F̂z (uniform samples of one period)."""
    return (float(np.mean(np.abs(2.0 * (fx - d['fx'])))),
            float(np.mean(np.abs(2.0 * (fz - d['fz'])))))


def main() -> int:
    """Print LOCO (grid) and off-grid ε_avg means for every correction."""
    model = load_extended().model
    grid = [case_data(c, model) for c in load_reference_cases(REF)]
    off = [case_data(c, model) for c in load_reference_cases(REF / 'offgrid', names=())]
    methods = {'none (shipped, in-sample)': None}
    methods.update({f'poly-{n}': poly_method(n) for n in (3, 4, 5)})
    methods.update({f'gated-poly-{n}': poly_method(n, True) for n in (3, 4, 5)})
    try:
        methods['gbr-state'] = gbr_method(('sin', 'cos', 'adot', 'U', 'thetadot'))
        methods['gbr-kinematics'] = gbr_method(('theta', 'thetadot', 'hdot', 'hddot'))
    except ImportError:
        print('(scikit-learn not installed: gradient-boosting rows skipped)')
    print(f'{len(grid)} grid cases, {len(off)} off-grid cases; mean ε_avg Ct / Cz')
    print(f'{"correction":24s} {"LOCO on the grid":>18s} {"off the grid":>16s}')
    for name, run in methods.items():
        if run is None:
            loco = [eps(d, d['bx'], d['bz']) for d in grid]
            og = [eps(d, d['bx'], d['bz']) for d in off]
        else:
            loco = [eps(d, *run(grid[:i] + grid[i + 1:], d)) for i, d in enumerate(grid)]
            og = [eps(d, *run(grid, d)) for d in off]
        lc, oc = np.mean(loco, axis=0), np.mean(og, axis=0) if og else (np.nan, np.nan)
        print(f'{name:24s} {lc[0]:8.3f} / {lc[1]:.3f} {oc[0]:8.3f} / {oc[1]:.3f}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
