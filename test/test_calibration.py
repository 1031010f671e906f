"""``npam calibrate``: the models' constants fitted to a sweep directory, through the engine."""

import json
import os
from pathlib import Path
import shutil

import pytest

from npam_ros.analysis import calibration as cal
from npam_ros.analysis import extended_fit as xf
from npam_ros.cfd import engine as E
from npam_ros.core.resources import CALIBRATION_DIR, REFERENCE_DIR
from npam_ros.io.force_history import read_force_history, write_force_history
from npam_ros.models.constants import load_extended, load_vortex

SHIPPED = json.loads((REFERENCE_DIR.parent / 'vortex_constants.json').read_text())['params']


def _sweep_dir(tmp_path, names=('0002', '1003', '2000'), rest=('steady-a0', 'steady-a5')):
    """A sweep directory made of shipped NACA 0012 results (same layout as npam sweep's)."""
    d = tmp_path / 'sweep'
    (d / 'calibration').mkdir(parents=True)
    for n in names:
        for ext in ('.csv', '.json'):
            shutil.copy(REFERENCE_DIR / f'{n}{ext}', d / f'{n}{ext}')
    for n in rest:
        for ext in ('.csv', '.json'):
            shutil.copy(CALIBRATION_DIR / f'{n}{ext}', d / 'calibration' / f'{n}{ext}')
    return d


def test_a_sweep_directory_is_read_with_its_wing(tmp_path):
    data = cal.load_sweep_dir(_sweep_dir(tmp_path))
    assert [c.name for c in data.cases] == ['0002', '1003', '2000']
    assert (data.thickness, data.reynolds) == (0.12, 1000.0) and sorted(data.rest) == [0.0, 5.0]
    with pytest.raises(ValueError, match='1 flapping case'):
        cal.load_sweep_dir(_sweep_dir(tmp_path / 'one', names=('1003',)))
    d = _sweep_dir(tmp_path / 'mixed')
    info = json.loads((d / '1003.json').read_text())
    (d / '1003.json').write_text(json.dumps({**info, 'reynolds': 2000.0}))
    with pytest.raises(ValueError, match='allowed one wing'):
        cal.load_sweep_dir(d)
    with pytest.raises(ValueError, match='run at rest at 0 deg is missing'):
        cal.calibrate(cal.load_sweep_dir(_sweep_dir(tmp_path / 'norest', rest=('steady-a5',))))


@pytest.mark.slow
def test_calibrating_on_the_database_measures_the_shipped_viscous_constants(tmp_path):
    """Three NACA 0012 cases and the runs at rest, two LESP_c values, the vortex runs on a Dask
    cluster: the friction and suction are the shipped ones (same runs at rest), the files load as
    the estimator loads them, the report has its tables and figures."""
    data = cal.load_sweep_dir(_sweep_dir(tmp_path))
    with E.open_client(2, processes=False, dashboard=':0') as client:
        result = cal.calibrate(data, E.mapper(client), cache=str(tmp_path / 'runs.npz'),
                               lesps=(0.15, 0.2))
    assert result.vortex.friction == pytest.approx(SHIPPED['friction'], rel=1e-9)
    assert result.vortex.suction == pytest.approx(SHIPPED['suction'], abs=2e-3)
    assert result.vortex.lesp_crit in (0.15, 0.2) and result.vortex.thickness == 0.12
    assert set(result.vortex_loco) == {'0002', '1003', '2000'}
    out = tmp_path / 'out'
    vpath, epath = cal.write_constants(result, str(out))
    params = load_vortex(vpath)
    assert params == result.vortex and params.lesp_local
    ext = load_extended(epath)
    assert ext.label == result.extended_label and ext.fitted_on == ('0002', '1003', '2000')
    prov = json.loads(Path(epath).read_text())['provenance']
    assert prov['generated_by'] == 'npam calibrate' and prov['reynolds'] == 1000.0
    head = cal.write_report(result, str(out / 'calibration.md'), str(out / 'img'))
    text = (out / 'calibration.md').read_text()
    assert 'NACA 0012 at Re = 1000' in text and 'calibrated here, LOCO' in text
    for key in ('vortex_loco_ct', 'vortex_naca0012_cz', 'extended_loco_ct',
                'extended_naca0012_cz'):
        assert 0.0 < head[key] < 5.0
    figs = sorted(os.listdir(out / 'img'))
    assert 'lesp_scan.png' in figs and 'calibrated_0002.png' in figs


def test_a_shorter_mesh_study_run_is_compared_over_the_common_window(tmp_path):
    """A mesh-study run of 2 periods beside a 6-period run: the rows compare the second period
    of both (here the same data, so no difference), not the 6-period run's last five."""
    d = _sweep_dir(tmp_path)
    hist = read_force_history(str(d / '1003.csv'))
    period = hist.kinematics.period
    (d / 'studies' / 'L1').mkdir(parents=True)
    write_force_history(str(d / 'studies' / 'L1' / '1003.csv'),
                        hist.select(hist.t_hat < 2 * period + 1e-9))
    shutil.copy(d / '1003.json', d / 'studies' / 'L1' / '1003.json')
    data = cal.load_sweep_dir(d)
    (row,) = cal.mesh_study_rows(data)
    cells = [c.strip() for c in row.strip('|').split('|')]
    assert cells[0] == '1003' and cells[-2:] == ['0.000', '0.000']
    full = next(c for c in data.cases if c.name == '1003')
    second = xf.reference_case('1003', hist.select(hist.t_hat < 2 * period + 1e-9), full.pivot)
    assert abs(full.means[1] - second.means[1]) > 0.02     # what a last-five comparison would see
