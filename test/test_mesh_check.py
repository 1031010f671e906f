"""scripts/mesh_check.py: every L1 run against its L0 run, and the model against both."""

from npam_ros.core.resources import REFERENCE_DIR

from _process_support import load_script

mesh_check = load_script('mesh_check')


def _cells(line):
    return [c.strip() for c in line.strip('|').split('|')]


def test_every_fine_run_with_a_coarse_one_has_a_row_and_the_model_errs_more_than_the_mesh():
    rows = [_cells(ln) for ln in mesh_check.check_lines()[2:]]
    names = {r[0] for r in rows}
    fine = {p.stem for p in (REFERENCE_DIR / 'studies' / 'L1').glob('*.csv')}
    assert {'1003', '2000', '1003-a20'} <= names <= fine
    for name, mesh, v0, v1 in rows:
        mesh_cz, v0_cz, v1_cz = (float(x.split('/')[1]) for x in (mesh, v0, v1))
        # the mesh moves Cz by a fraction of the model's own error against either mesh
        assert mesh_cz < 0.5 * min(v0_cz, v1_cz), name


def test_a_maneuver_on_the_finer_mesh_is_left_to_the_maneuver_report(tmp_path):
    """A maneuver in studies/L1 (no harmonic kinematics) gets no row and breaks no other."""
    for p in REFERENCE_DIR.iterdir():
        if p.is_file() or p.name == 'offgrid':
            (tmp_path / p.name).symlink_to(p)
    fine = tmp_path / 'studies' / 'L1'
    fine.mkdir(parents=True)
    for name in ('1003.csv', '1003.json'):
        (fine / name).symlink_to(REFERENCE_DIR / 'studies' / 'L1' / name)
    (fine / 'k-thm-fast.csv').symlink_to(REFERENCE_DIR / 'maneuvers' / 'k-thm-fast.csv')
    rows = [_cells(ln) for ln in mesh_check.check_lines(tmp_path)[2:]]
    assert [r[0] for r in rows] == ['1003']
