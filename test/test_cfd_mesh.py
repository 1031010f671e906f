"""Validity of the NACA 0012 O-grid polyMesh (no OpenFOAM needed)."""

import math
import os

import numpy as np
import pytest

from npam_ros.core import section
from npam_ros.cfd import mesh as M


def _shoelace(loop):
    """Signed area of a closed polygon (counter-clockwise positive)."""
    x, y = loop[:, 0], loop[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


@pytest.fixture(scope='module', params=['S', 'L1'])
def level_mesh(request):
    level = M.LEVELS[request.param]
    return level, M.build_polymesh(level, span=0.1)


def test_counts(level_mesh):
    level, pm = level_mesh
    n, m = level.n_around, level.n_layers
    assert pm.n_cells == n * m
    assert pm.points.shape == (2 * n * (m + 1), 3)
    # Every hex has 6 faces: 2 N M (front/back) + N (wall) + N (far) boundary faces.
    assert pm.faces.shape[0] - pm.n_internal_faces == 2 * n * m + 2 * n
    uses = np.bincount(pm.owner, minlength=pm.n_cells) + np.bincount(pm.neighbour,
                                                                     minlength=pm.n_cells)
    assert np.all(uses == 6)


def test_l1_cell_count_is_base_size():
    assert 20000 <= M.LEVELS['L1'].n_cells <= 23000
    assert M.LEVELS['L2'].n_cells >= 2 * M.LEVELS['L1'].n_cells * 0.95


def test_cells_closed_and_positive(level_mesh):
    _, pm = level_mesh
    _, area = M.face_centres_areas(pm.points, pm.faces)
    scale = np.linalg.norm(area, axis=1).max()
    assert np.abs(M.cell_area_sums(pm)).max() < 1e-12 * scale
    vol = M.cell_volumes(pm)
    assert vol.min() > 0


def test_total_volume_equals_annulus_area(level_mesh):
    level, pm = level_mesh
    grid = M.ogrid_points_2d(level)
    expected = (_shoelace(grid[-1]) - _shoelace(grid[0])) * pm.span
    assert M.cell_volumes(pm).sum() == pytest.approx(expected, rel=1e-10)
    # Airfoil polygon area is close to the NACA 0012 area 0.0822 c^2 (closed TE ~0.0821).
    assert _shoelace(grid[0]) == pytest.approx(0.0821, abs=1e-3)


def test_upper_triangular_order(level_mesh):
    _, pm = level_mesh
    own, nei = pm.owner[:pm.n_internal_faces], pm.neighbour
    assert np.all(own < nei)
    key = own.astype(np.int64) * pm.n_cells + nei
    assert np.all(np.diff(key) > 0)


def test_patches_cover_boundary(level_mesh):
    level, pm = level_mesh
    starts = [p[2] for p in pm.patches]
    sizes = [p[3] for p in pm.patches]
    assert starts[0] == pm.n_internal_faces
    assert all(s + z == s2 for s, z, s2 in zip(starts, sizes, starts[1:]))
    assert starts[-1] + sizes[-1] == pm.faces.shape[0]
    expected = [('airfoil', 'wall'), ('farfield', 'patch'), ('frontAndBack', 'empty')]
    assert [p[:2] for p in pm.patches] == expected
    fcen, farea = M.face_centres_areas(pm.points, pm.faces)
    name = {p[0]: slice(p[2], p[2] + p[3]) for p in pm.patches}
    # Airfoil faces: normals point into the airfoil (out of the fluid domain).
    wall = name['airfoil']
    inside = np.array([0.4, 0.0, fcen[wall][0, 2]])
    assert np.all(np.einsum('ij,ij->i', farea[wall], fcen[wall] - inside) < 0)
    # Far-field faces: outward, and at least 20 c from every airfoil point.
    far = name['farfield']
    assert np.all(np.einsum('ij,ij->i', farea[far], fcen[far] - [0.5, 0, 0.05]) > 0)
    surf = M.ogrid_points_2d(level)[0]
    far_pts = pm.points[np.unique(pm.faces[far])][:, :2]
    dmin = np.min(np.linalg.norm(far_pts[:, None, :] - surf[None, :, :], axis=2))
    assert dmin >= 20.0
    # Front/back faces are planar at z = 0 or z = span with normals along ∓z.
    fb = name['frontAndBack']
    z = pm.points[pm.faces[fb]][:, :, 2]
    assert np.all(np.ptp(z, axis=1) == 0)
    assert np.all(np.sign(farea[fb][:, 2]) == np.where(z[:, 0] > 0, 1, -1))
    assert np.allclose(farea[fb][:, :2], 0)


def test_airfoil_surface_is_naca0012():
    level = M.LEVELS['L1']
    surf = M.ogrid_points_2d(level)[0]
    x, y = surf[:, 0], surf[:, 1]
    a = (0.2969, -0.1260, -0.3516, 0.2843, -0.1036)
    yt = 0.6 * (a[0] * np.sqrt(x) + a[1] * x + a[2] * x ** 2 + a[3] * x ** 3 + a[4] * x ** 4)
    assert np.allclose(np.abs(y), yt, atol=1e-12)
    # Upper surface first (counter-clockwise from the trailing edge).
    assert surf[0, 0] == pytest.approx(1.0) and surf[0, 1] == pytest.approx(0.0, abs=1e-12)
    assert np.all(y[1:level.n_around // 2 - 2] > 0)
    # Maximum half thickness 0.06 c (t/c = 12 %) near x = 0.3 c.
    assert y.max() == pytest.approx(0.06, abs=2e-4)
    assert x[np.argmax(y)] == pytest.approx(0.30, abs=0.02)
    # The classical (open trailing edge) formula differs only by < 0.0021 x^4 * 0.6.
    yt_open = section.naca_thickness(x, coeffs=section.NACA_COEFFS_OPEN)
    assert np.max(np.abs(yt_open - np.abs(y))) <= 0.6 * 0.0021 + 1e-12


def test_first_cell_and_growth():
    level = M.LEVELS['L1']
    grid = M.ogrid_points_2d(level)
    h1 = np.linalg.norm(grid[1] - grid[0], axis=1)
    assert np.median(h1) == pytest.approx(level.first_cell, rel=0.05)
    q = M.growth_ratio(1e-3, 20.5, 84)
    assert 1e-3 * (q ** 84 - 1) / (q - 1) == pytest.approx(20.5, rel=1e-9)


def test_rotate_nose_up_lowers_trailing_edge():
    pts = np.array([[0.0, 0.0], [1.0, 0.0]])
    out = M.rotate_nose_up(pts, math.radians(20.0), 0.25)
    assert out[0, 1] == pytest.approx(0.25 * math.sin(math.radians(20)))
    assert out[1, 1] == pytest.approx(-0.75 * math.sin(math.radians(20)))
    assert out[1, 0] == pytest.approx(0.25 + 0.75 * math.cos(math.radians(20)))


def test_rotated_mesh_still_valid():
    pm = M.build_polymesh(M.LEVELS['S'], 0.1, math.radians(40.0), 0.25)
    assert M.cell_volumes(pm).min() > 0
    te = pm.points[0]
    assert te[0] == pytest.approx(0.25 + 0.75 * math.cos(math.radians(40)))
    assert te[1] == pytest.approx(-0.75 * math.sin(math.radians(40)))


def _read_list(path):
    with open(path) as fh:
        text = fh.read()
    body = text.split('}', 1)[1]
    head, rest = body.split('(', 1)
    return int(head.split()[-1]), text, rest


def test_written_polymesh_files(tmp_path):
    pm = M.build_polymesh(M.LEVELS['S'], 0.1)
    out = M.write_polymesh(pm, str(tmp_path))
    assert sorted(os.listdir(out)) == ['boundary', 'faces', 'neighbour', 'owner', 'points']
    n_pts, _, rest = _read_list(os.path.join(out, 'points'))
    assert n_pts == pm.points.shape[0]
    vals = np.array(rest.replace('(', ' ').replace(')', ' ').split(), float).reshape(-1, 3)
    assert np.allclose(vals, pm.points, atol=1e-11)
    n_own, text, rest = _read_list(os.path.join(out, 'owner'))
    assert n_own == pm.faces.shape[0]
    assert f'nCells:{pm.n_cells}' in text
    assert np.array_equal(np.array(rest.replace(')', ' ').split(), int), pm.owner)
    n_f, _, rest = _read_list(os.path.join(out, 'faces'))
    assert n_f == pm.faces.shape[0]
    assert rest.lstrip().startswith('4(')
    with open(os.path.join(out, 'boundary')) as fh:
        bnd = fh.read()
    for name, ptype, start, size in pm.patches:
        assert f'    {name}\n' in bnd
        assert f'nFaces          {size};\n        startFace       {start};' in bnd
