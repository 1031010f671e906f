"""Post-processing of OpenFOAM ``forces`` output into npam force-history files.

Reads every ``postProcessing/forces/<start>/force.dat`` of a run (one per
restart), merges them (a later restart overrides the overlapping tail of an
earlier one), converts to nondimensional forces in our frame
(``F̂x = F_x / span``, ``F̂z = F_y / span`` with ρ = U = c = 1), downsamples
and writes the ``npam-force-history v1`` CSV of docs/force_history_format.md.
"""

from __future__ import annotations

import glob
import json
import math
import os
from typing import Dict, Iterable, List, Optional, Tuple

import numpy as np

from npam_ros.analysis.fitting import fit_cd_alpha2, fit_cl_constant, lift_drag_from_forces
from npam_ros.core.kinematics import Kinematics
from npam_ros.io.force_history import COMPACT_FORMAT, ForceHistory, write_force_history as write


def parse_force_dat(text: str) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Parse a v1912 ``force.dat``: ``(t, pressure (n, 3), viscous (n, 3))``.

    Rows are ``t (tot_x tot_y tot_z) (p_x p_y p_z) (v_x v_y v_z)``; comment
    lines start with ``#``.  Incomplete (truncated) last lines are dropped.
    """
    rows = []
    for line in text.splitlines():
        if not line.strip() or line.lstrip().startswith('#'):
            continue
        vals = line.replace('(', ' ').replace(')', ' ').split()
        if len(vals) != 10:
            continue
        try:
            rows.append([float(v) for v in vals])
        except ValueError:
            continue
    arr = np.array(rows, dtype=float).reshape(-1, 10)
    return arr[:, 0], arr[:, 4:7], arr[:, 7:10]


def merge_segments(segments: Iterable[Tuple[float, np.ndarray, np.ndarray]]
                   ) -> Tuple[np.ndarray, np.ndarray]:
    """Merge restart segments ``(start, t, F)``: each later start overrides ``t > start``.

    Returns strictly increasing ``t`` and the matching rows of ``F``.
    """
    t_all: List[np.ndarray] = []
    f_all: List[np.ndarray] = []
    for start, t, f in sorted(segments, key=lambda s: s[0]):
        keep_prev = [tt <= start + 1e-12 for tt in t_all]
        t_all = [tt[k] for tt, k in zip(t_all, keep_prev)]
        f_all = [ff[k] for ff, k in zip(f_all, keep_prev)]
        t_all.append(t)
        f_all.append(f)
    if not t_all:
        return np.zeros(0), np.zeros((0, 3))
    t = np.concatenate(t_all)
    f = np.concatenate(f_all)
    order = np.argsort(t, kind='stable')
    t, f = t[order], f[order]
    keep = np.concatenate([[True], np.diff(t) > 0])
    return t[keep], f[keep]


PARTS = ('total', 'pressure', 'viscous')
"""Parts of an OpenFOAM force: their sum, the pressure and the viscous (wall shear) part."""


def _read_run_dat(run_dir: str, stem: str, part: str = 'total') -> Tuple[np.ndarray, np.ndarray]:
    """``part`` (:data:`PARTS`) of every ``<stem>*.dat`` restart segment of a run, merged."""
    if part not in PARTS:
        raise ValueError(f'part = {part!r} is invalid: allowed one of {PARTS}')
    segs = []
    for path in glob.glob(os.path.join(run_dir, 'postProcessing', 'forces', '*',
                                       f'{stem}*.dat')):
        try:
            start = float(os.path.basename(os.path.dirname(path)))
        except ValueError:
            continue
        with open(path, encoding='ascii', errors='replace') as fh:
            t, part_p, part_v = parse_force_dat(fh.read())
        segs.append((start, t, {'total': part_p + part_v, 'pressure': part_p,
                                'viscous': part_v}[part]))
    return merge_segments(segs)


def read_run_forces(run_dir: str, part: str = 'total') -> Tuple[np.ndarray, np.ndarray]:
    """Force history of a run: ``(t, F (n, 3))`` per span; ``part`` of :data:`PARTS`."""
    return _read_run_dat(run_dir, 'force', part)


def read_run_moments(run_dir: str) -> Tuple[np.ndarray, np.ndarray]:
    """Total moment (pressure + viscous) about the fixed ``CofR`` of a run: ``(t, M (n, 3))``.

    ``moment.dat`` has the layout of ``force.dat``; empty arrays when absent.
    """
    return _read_run_dat(run_dir, 'moment')


def pitching_moment(t_m: np.ndarray, m: np.ndarray, t: np.ndarray, fx_of: np.ndarray,
                    h: np.ndarray, span: float) -> np.ndarray:
    """``M̂`` about the moving pitch axis, nose up positive, per unit span, at times ``t``.

    OpenFOAM's moment is about the fixed ``CofR`` (the pivot's rest position);
    the pivot sits ``h`` above it (OpenFOAM +y), so about the pivot
    ``M_z = M_z,CofR − (d × F)_z = M_z,CofR + h F_x`` with ``d = (0, h, 0)``.
    OpenFOAM's +z is counter-clockwise seen from +z, nose-up pitch is
    clockwise there (docs/cfd.md): ``M̂ = −M_z / span`` (ρ = U∞ = c = 1).
    ``fx_of`` is OpenFOAM's F_x [per the mesh thickness] at ``t``.
    """
    mz = np.interp(t, t_m, m[:, 2])
    return -(mz + h * fx_of) / span


def downsample(t: np.ndarray, dt: float, stride: int) -> np.ndarray:
    """Boolean mask of samples whose step index ``round(t / dt)`` is a multiple of ``stride``."""
    step = np.rint(np.asarray(t) / dt).astype(np.int64)
    return (step % int(stride)) == 0


def nondimensional(f: np.ndarray, span: float) -> Tuple[np.ndarray, np.ndarray]:
    """``(F̂x, F̂z)`` from OpenFOAM forces: x stays x, OpenFOAM y is our z; per unit span."""
    return f[:, 0] / span, f[:, 1] / span


def write_force_history(path: str, t: np.ndarray, fx: np.ndarray, fz: np.ndarray,
                        h: Optional[np.ndarray] = None, theta: Optional[np.ndarray] = None,
                        meta: Optional[Dict[str, object]] = None,
                        m: Optional[np.ndarray] = None, h_dot: Optional[np.ndarray] = None,
                        theta_dot: Optional[np.ndarray] = None) -> str:
    """Write a run's forces as the library's compact ``npam-force-history v1`` CSV.

    :func:`npam_ros.io.force_history.write_force_history` with
    :data:`~npam_ros.io.force_history.COMPACT_FORMAT` (docs/force_history_format.md);
    ``h_dot``, ``theta_dot``: the motion columns dĥ/dt̂ and dθ/dt̂ [rad].
    """
    def opt(a):
        return None if a is None else np.asarray(a, float)
    hist = ForceHistory(np.asarray(t, float), np.asarray(fx, float), np.asarray(fz, float),
                        opt(h), opt(theta),
                        metadata={str(k): str(v) for k, v in (meta or {}).items()},
                        m_hat=opt(m), h_dot=opt(h_dot), theta_dot=opt(theta_dot))
    write(path, hist, COMPACT_FORMAT)
    return path


def period_means(t: np.ndarray, y: np.ndarray, period: float) -> np.ndarray:
    """Sample mean of ``y`` over each complete period ``(n T, (n + 1) T]``.

    The half-open interval matches the solver output, which starts at
    ``t = Δt`` and has a sample at ``t = T``; with uniform steps it is the
    exact period mean of a periodic signal.
    """
    t = np.asarray(t, dtype=float)
    idx = np.ceil(t / period - 1e-6).astype(int) - 1
    n_full = int(math.floor(t[-1] / period + 1e-9)) if t.size else 0
    return np.array([np.mean(y[idx == n]) for n in range(n_full) if np.any(idx == n)])


def relative_changes(means: np.ndarray) -> List[float]:
    """Period-to-period change ``|m_n - m_{n-1}| / max(|m_n|, 1e-3)``."""
    m = np.asarray(means, float)
    return [float(abs(m[i] - m[i - 1]) / max(abs(m[i]), 1e-3)) for i in range(1, m.size)]


def thesis_constants(t: np.ndarray, fx: np.ndarray, fz: np.ndarray,
                     kin: Kinematics) -> Dict[str, float]:
    """Cl±, K1, K2 of thesis eqs. 3.3-3.6 over the given samples (quick check).

    Cl± are the means of Cl where α_eff ≷ 0 and ``Cd ≈ K1 + K2 α_eff²`` by
    least squares — the library's :mod:`npam_ros.analysis.fitting`, applied to a slice.
    """
    ld = lift_drag_from_forces(t, fx, fz, kin)
    cl = fit_cl_constant(ld.alpha_eff, ld.cl)
    cd = fit_cd_alpha2(ld.alpha_eff, ld.cd)
    return {'cl_pos': float(cl.cl_pos), 'cl_neg': float(cl.cl_neg),
            'k1': float(cd.k1), 'k2': float(cd.k2)}


def write_json(path: str, data: Dict[str, object]) -> str:
    """Write provenance JSON (sorted keys, 2-space indent)."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, 'w', encoding='utf-8') as fh:
        json.dump(data, fh, indent=2, sort_keys=True)
        fh.write('\n')
    return path
