"""O-grid generator of a symmetric NACA 4-digit section writing ``constant/polyMesh`` directly.

Geometry (chord ``c = 1``, lengths in chords): the airfoil lies in the
OpenFOAM x-y plane with the leading edge at ``(0, 0)`` and the trailing
edge at ``(1, 0)``; x is downstream and OpenFOAM y is our z (up).  The mesh
is one cell thick in OpenFOAM z (``0 <= z <= span``) with ``empty`` front
and back patches.

The O-grid is marched outward from the airfoil: each new layer is the
previous one offset along its smoothed outward normals by a geometrically
growing step, then its points are gradually redistributed toward uniform
arc length so the far field is nearly a circle with even spacing.  The
airfoil is a closed-trailing-edge symmetric NACA 4-digit section of any t/c
in :data:`~npam_ros.core.section.THICKNESS_RANGE` (default the database's
NACA 0012; last thickness coefficient ``-0.1036`` instead of ``-0.1015``),
so the O-grid has no blunt base.

Index layout: ``N`` points around (index ``i``, counter-clockwise, ``i = 0``
at the trailing edge, upper surface first), ``M + 1`` layers (index ``j``,
``j = 0`` on the airfoil, ``j = M`` the far field); cell ``(i, j)`` has
index ``j N + i`` and spans points ``i, i + 1`` (mod ``N``) of layers
``j, j + 1``.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
from typing import Dict, List, Tuple

import numpy as np

from npam_ros.core.section import check_thickness, naca_thickness, SECTION_THICKNESS


@dataclass(frozen=True)
class MeshLevel:
    """Resolution parameters of one O-grid level (lengths in chords).

    Attributes
    ----------
    name: level label (``S``, ``L0``, ``L1``, ``L2``).
    n_around: points (and cells) around the airfoil.
    n_layers: cell layers from the wall to the far field.
    first_cell: wall-normal height of the first cell [c].
    far_field: minimum distance of the outer boundary from the airfoil [c].
    steps_per_period: time steps per motion period (sets Δt = T / steps).
    le_cluster: extra point density at the leading edge (dimensionless).
    te_cluster: extra point density at the trailing edge (dimensionless).
    """

    name: str
    n_around: int
    n_layers: int
    first_cell: float
    far_field: float = 20.0
    steps_per_period: int = 6000
    le_cluster: float = 3.0
    te_cluster: float = 4.0

    @property
    def n_cells(self) -> int:
        """Number of cells ``n_around * n_layers``."""
        return self.n_around * self.n_layers


#: Resolution levels.  ``S`` is for smoke tests only; ``L0`` is the base level of the
#: reference data (``queue.BASE_LEVEL``), ``L1`` its check.
LEVELS: Dict[str, MeshLevel] = {
    'S': MeshLevel('S', 64, 24, 5e-3, steps_per_period=1500),
    'L0': MeshLevel('L0', 160, 56, 1.6e-3, steps_per_period=4000),
    'L1': MeshLevel('L1', 256, 84, 1.0e-3, steps_per_period=6000),
    'L2': MeshLevel('L2', 360, 120, 7.0e-4, steps_per_period=9000),
}


def _naca_loop(beta: np.ndarray, thickness: float = SECTION_THICKNESS) -> np.ndarray:
    """Airfoil points for loop parameter ``beta`` in [0, 2π): (n, 2) array.

    ``x = (1 + cos β) / 2``; ``y = +y_t`` for ``β <= π`` (upper), ``-y_t`` beyond;
    ``y_t`` of the section of t/c ``thickness``.
    """
    x = 0.5 * (1.0 + np.cos(beta))
    y = naca_thickness(x, thickness) * np.where(np.mod(beta, 2 * np.pi) <= np.pi, 1.0, -1.0)
    return np.column_stack([x, y])


def airfoil_points(n: int, le_cluster: float = 3.0, te_cluster: float = 4.0,
                   width: float = 0.05, thickness: float = SECTION_THICKNESS) -> np.ndarray:
    """``n`` airfoil surface points, counter-clockwise from the trailing edge.

    Spacing follows an arc-length density ``1 + a_le g(d_le) + a_te g(d_te)``
    with Gaussian ``g(d) = exp(-(d / width)^2)`` of the arc distance ``d`` to
    the leading / trailing edge, so both edges are refined without the
    vanishing cosine spacing at the trailing edge; ``thickness`` is t/c.
    """
    thickness = check_thickness('thickness (t/c of the section)', thickness)
    beta = np.linspace(0.0, 2 * np.pi, 20001)
    dense = _naca_loop(beta, thickness)
    seg = np.linalg.norm(np.diff(dense, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    perim = s[-1]
    s_le = np.interp(np.pi, beta, s)
    d_te = np.minimum(s, perim - s)
    d_le = np.abs(s - s_le)
    dens = (1.0 + le_cluster * np.exp(-(d_le / width) ** 2)
            + te_cluster * np.exp(-(d_te / width) ** 2))
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * seg)])
    targets = np.arange(n) * (cdf[-1] / n)
    beta_n = np.interp(targets, cdf, beta)
    return _naca_loop(beta_n, thickness)


def _normals(loop: np.ndarray) -> np.ndarray:
    """Outward unit normals of a closed counter-clockwise loop (central differences)."""
    tang = np.roll(loop, -1, axis=0) - np.roll(loop, 1, axis=0)
    nrm = np.column_stack([tang[:, 1], -tang[:, 0]])
    return nrm / np.linalg.norm(nrm, axis=1)[:, None]


def _smooth_loop(v: np.ndarray, nu: float, iters: int) -> np.ndarray:
    """Periodic Laplacian smoothing ``v += nu (v[i-1] - 2 v[i] + v[i+1])``."""
    for _ in range(iters):
        v = v + nu * (np.roll(v, 1, axis=0) - 2 * v + np.roll(v, -1, axis=0))
    return v


def _redistribute(loop: np.ndarray, weight: float) -> np.ndarray:
    """Move points along the closed polyline toward uniform arc length.

    The new arc-length fraction of point ``i`` is ``(1 - weight) f_i + weight i/N``;
    point 0 stays fixed.
    """
    n = loop.shape[0]
    closed = np.vstack([loop, loop[:1]])
    seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    frac = s[:-1] / s[-1]
    target = ((1.0 - weight) * frac + weight * np.arange(n) / n) * s[-1]
    return np.column_stack([np.interp(target, s, closed[:, 0]),
                            np.interp(target, s, closed[:, 1])])


def growth_ratio(first: float, total: float, n: int) -> float:
    """Geometric ratio ``q`` with ``first * (q^n - 1) / (q - 1) = total`` (bisection)."""
    if first * n >= total:
        raise ValueError(f'first cell {first} x {n} layers already exceeds {total}')
    lo, hi = 1.0 + 1e-12, 2.0
    while first * (hi ** n - 1) / (hi - 1) < total:
        hi *= 1.5
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if first * (mid ** n - 1) / (mid - 1) < total:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def ogrid_points_2d(level: MeshLevel, margin: float = 0.5,
                    thickness: float = SECTION_THICKNESS) -> np.ndarray:
    """2-D O-grid node coordinates around the section of t/c ``thickness``, ``(M + 1, N, 2)`` [c].

    The marching distance is ``far_field + margin`` so that the smoothed
    outer boundary still stays at least ``far_field`` from the airfoil.
    """
    n, m = level.n_around, level.n_layers
    surf = airfoil_points(n, level.le_cluster, level.te_cluster, thickness=thickness)
    q = growth_ratio(level.first_cell, level.far_field + margin, m)
    steps = level.first_cell * q ** np.arange(m)
    dist = np.concatenate([[0.0], np.cumsum(steps)])
    grid = np.empty((m + 1, n, 2))
    grid[0] = surf
    layer = surf
    for j in range(m):
        frac = dist[j + 1] / dist[-1]
        nrm = _smooth_loop(_normals(layer), 0.25, 20 + int(40 * frac))
        nrm /= np.linalg.norm(nrm, axis=1)[:, None]
        new = layer + steps[j] * nrm
        if dist[j + 1] > 0.02:
            new = _redistribute(new, 0.12 * min(1.0, frac * 4.0))
        grid[j + 1] = new
        layer = new
    return grid


@dataclass
class PolyMesh:
    """An OpenFOAM polyMesh in memory (0-based indices).

    ``faces`` is an ``(F, 4)`` int array (all faces are quads); internal
    faces come first in upper-triangular order, then the boundary patches in
    the order of ``patches`` (name, type, start, size).
    """

    points: np.ndarray
    faces: np.ndarray
    owner: np.ndarray
    neighbour: np.ndarray
    patches: List[Tuple[str, str, int, int]]
    span: float

    @property
    def n_cells(self) -> int:
        """Number of cells."""
        return int(self.owner.max()) + 1

    @property
    def n_internal_faces(self) -> int:
        """Number of internal faces."""
        return int(self.neighbour.size)


def face_centres_areas(points: np.ndarray, faces: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Centroids (mean of vertices) and area vectors (Newell) of quad faces."""
    p = points[faces]
    cen = p.mean(axis=1)
    area = 0.5 * np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1])
    return cen, area


def rotate_nose_up(xy: np.ndarray, theta: float, pivot: float) -> np.ndarray:
    """Rotate 2-D points nose-up by ``theta`` [rad] about ``(pivot, 0)``.

    Nose-up is clockwise in the OpenFOAM x-y plane (x downstream, y up).
    """
    c, s = np.cos(theta), np.sin(theta)
    rel = np.asarray(xy, dtype=float) - np.array([pivot, 0.0])
    out = np.empty_like(rel)
    out[..., 0] = c * rel[..., 0] + s * rel[..., 1] + pivot
    out[..., 1] = -s * rel[..., 0] + c * rel[..., 1]
    return out


def build_polymesh(level: MeshLevel, span: float = 0.1, theta_init: float = 0.0,
                   pivot: float = 0.25, thickness: float = SECTION_THICKNESS) -> PolyMesh:
    """Build the 2-D (one cell thick) O-grid polyMesh for ``level``.

    The grid is built around the section of t/c ``thickness`` at zero
    incidence and then pitched nose-up by ``theta_init`` [rad] about
    ``(pivot, 0)``: the initial pose of the case, so that the first time
    step does not jump by θ(0).
    """
    grid = ogrid_points_2d(level, thickness=thickness)
    if theta_init != 0.0:
        grid = rotate_nose_up(grid, theta_init, pivot)
    m1, n, _ = grid.shape
    m = m1 - 1
    npl = m1 * n
    xy = grid.reshape(-1, 2)
    points = np.vstack([np.column_stack([xy, np.zeros(npl)]),
                        np.column_stack([xy, np.full(npl, span)])])

    def pid(i, j, k):
        return k * npl + j * n + np.mod(i, n)

    def cid(i, j):
        return j * n + np.mod(i, n)

    ii, jj = np.meshgrid(np.arange(n), np.arange(m), indexing='xy')
    ii, jj = ii.ravel(), jj.ravel()
    # Internal layer faces: between cells (i, j) and (i, j + 1), on layer j + 1.
    sel = jj < m - 1
    i1, j1 = ii[sel], jj[sel] + 1
    f_lay = np.column_stack([pid(i1, j1, 0), pid(i1 + 1, j1, 0),
                             pid(i1 + 1, j1, 1), pid(i1, j1, 1)])
    o_lay, n_lay = cid(i1, j1 - 1), cid(i1, j1)
    # Internal ray faces: through point i between cells (i - 1, j) and (i, j).
    f_ray = np.column_stack([pid(ii, jj, 0), pid(ii, jj + 1, 0),
                             pid(ii, jj + 1, 1), pid(ii, jj, 1)])
    ca, cb = cid(ii - 1, jj), cid(ii, jj)
    o_ray, n_ray = np.minimum(ca, cb), np.maximum(ca, cb)
    f_int = np.vstack([f_lay, f_ray])
    own = np.concatenate([o_lay, o_ray])
    nei = np.concatenate([n_lay, n_ray])
    order = np.lexsort((nei, own))
    f_int, own, nei = f_int[order], own[order], nei[order]
    # Boundary faces.
    ia = np.arange(n)
    f_wall = np.column_stack([pid(ia, 0, 0), pid(ia + 1, 0, 0), pid(ia + 1, 0, 1), pid(ia, 0, 1)])
    o_wall = cid(ia, 0)
    f_far = np.column_stack([pid(ia, m, 0), pid(ia + 1, m, 0), pid(ia + 1, m, 1), pid(ia, m, 1)])
    o_far = cid(ia, m - 1)
    f_fb = [np.column_stack([pid(ii, jj, k), pid(ii + 1, jj, k), pid(ii + 1, jj + 1, k),
                             pid(ii, jj + 1, k)]) for k in (0, 1)]
    o_fb = np.concatenate([cid(ii, jj), cid(ii, jj)])
    faces = np.vstack([f_int, f_wall, f_far, f_fb[0], f_fb[1]]).astype(np.int64)
    owner = np.concatenate([own, o_wall, o_far, o_fb]).astype(np.int64)
    # Orient every face so its normal points out of its owner cell.
    cell_cen = _cell_centres_by_vertices(points, n, m, npl)
    fcen, farea = face_centres_areas(points, faces)
    flip = np.einsum('ij,ij->i', farea, fcen - cell_cen[owner]) < 0
    faces[flip] = faces[flip][:, ::-1]
    nint = own.size
    patches = [('airfoil', 'wall', nint, n), ('farfield', 'patch', nint + n, n),
               ('frontAndBack', 'empty', nint + 2 * n, 2 * n * m)]
    return PolyMesh(points, faces, owner, nei.astype(np.int64), patches, span)


def _cell_centres_by_vertices(points: np.ndarray, n: int, m: int, npl: int) -> np.ndarray:
    """Vertex-mean centres of the O-grid hexes, indexed by cell id ``j n + i``."""
    ii, jj = np.meshgrid(np.arange(n), np.arange(m), indexing='xy')
    ii, jj = ii.ravel(), jj.ravel()
    corners = [k * npl + (jj + dj) * n + np.mod(ii + di, n)
               for k in (0, 1) for di in (0, 1) for dj in (0, 1)]
    return np.mean([points[c] for c in corners], axis=0)


_HEADER = """/*--------------------------------*- C++ -*----------------------------------*\\
  Written by npam_ros.cfd.mesh
\\*---------------------------------------------------------------------------*/
FoamFile
{{
    version     2.0;
    format      ascii;
    class       {cls};
    location    "constant/polyMesh";
    object      {obj};
}}
"""


def _write_list(path: str, cls: str, obj: str, lines: List[str], note: str = '') -> None:
    """Write an OpenFOAM ascii list file."""
    with open(path, 'w', encoding='ascii') as fh:
        head = obj if not note else f'{obj};\n    note        "{note}"'
        fh.write(_HEADER.format(cls=cls, obj=head))
        fh.write(f'\n{len(lines)}\n(\n')
        fh.write('\n'.join(lines))
        fh.write('\n)\n')


def write_polymesh(mesh: PolyMesh, case_dir: str) -> str:
    """Write ``points, faces, owner, neighbour, boundary`` to ``case_dir/constant/polyMesh``."""
    out = os.path.join(case_dir, 'constant', 'polyMesh')
    os.makedirs(out, exist_ok=True)
    pts = [f'({x:.12g} {y:.12g} {z:.12g})' for x, y, z in mesh.points]
    _write_list(os.path.join(out, 'points'), 'vectorField', 'points', pts)
    fcs = [f'4({a} {b} {c} {d})' for a, b, c, d in mesh.faces]
    _write_list(os.path.join(out, 'faces'), 'faceList', 'faces', fcs)
    note = (f'nPoints:{mesh.points.shape[0]} nCells:{mesh.n_cells} '
            f'nFaces:{mesh.faces.shape[0]} nInternalFaces:{mesh.n_internal_faces}')
    _write_list(os.path.join(out, 'owner'), 'labelList', 'owner',
                [str(v) for v in mesh.owner], note)
    _write_list(os.path.join(out, 'neighbour'), 'labelList', 'neighbour',
                [str(v) for v in mesh.neighbour], note)
    with open(os.path.join(out, 'boundary'), 'w', encoding='ascii') as fh:
        fh.write(_HEADER.format(cls='polyBoundaryMesh', obj='boundary'))
        fh.write(f'\n{len(mesh.patches)}\n(\n')
        for name, ptype, start, size in mesh.patches:
            extra = '        inGroups        1(wall);\n' if ptype == 'wall' else ''
            fh.write(f'    {name}\n    {{\n        type            {ptype};\n{extra}'
                     f'        nFaces          {size};\n'
                     f'        startFace       {start};\n    }}\n')
        fh.write(')\n')
    return out


def cell_volumes(mesh: PolyMesh) -> np.ndarray:
    """Cell volumes by the divergence theorem ``V = (1/3) Σ x_f · S_f`` [c² span]."""
    fcen, farea = face_centres_areas(mesh.points, mesh.faces)
    flux = np.einsum('ij,ij->i', fcen, farea) / 3.0
    vol = np.bincount(mesh.owner, flux, minlength=mesh.n_cells)
    nint = mesh.n_internal_faces
    vol -= np.bincount(mesh.neighbour, flux[:nint], minlength=mesh.n_cells)
    return vol


def cell_area_sums(mesh: PolyMesh) -> np.ndarray:
    """Sum of outward face-area vectors of each cell, ``(n_cells, 3)`` (≈ 0 if closed)."""
    _, farea = face_centres_areas(mesh.points, mesh.faces)
    nint = mesh.n_internal_faces
    out = np.zeros((mesh.n_cells, 3))
    for d in range(3):
        out[:, d] = np.bincount(mesh.owner, farea[:, d], minlength=mesh.n_cells)
        out[:, d] -= np.bincount(mesh.neighbour, farea[:nint, d], minlength=mesh.n_cells)
    return out
