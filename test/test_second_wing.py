"""The second wing the package ships: the NACA 0009 at Re 2000 swept and calibrated.

``sweeps/naca0009_re2000.yaml`` ran through ``npam sweep`` (OpenFOAM, L0) and
``npam calibrate`` wrote ``sweeps/naca0009_re2000/calibrated/``.  These tests
hold the shipped results to the sweep file, the calibrated constants to the
runs they were measured on, and the estimator to flying on them.
"""

import math
from pathlib import Path

import numpy as np
import pytest

from npam_ros.analysis import calibration as cal
from npam_ros.analysis.maneuvers import state_samples
from npam_ros.analysis.vortex_fit import LOCAL_LESP_GRID
from npam_ros.cfd import queue as Q
from npam_ros.cfd.sweep import load_sweep
from npam_ros.estimator.core import run_offline
from npam_ros.estimator.parameters import EstimatorConfig
from npam_ros.io.force_history import read_force_history
from npam_ros.models.constants import load_extended, load_vortex

REPO = Path(__file__).resolve().parents[1]
SWEEP_FILE = REPO / 'sweeps' / 'naca0009_re2000.yaml'
OUT = REPO / 'sweeps' / 'naca0009_re2000'
CAL = OUT / 'calibrated'


def test_every_case_of_the_sweep_file_has_its_current_result_in_the_repository(monkeypatch):
    monkeypatch.setenv('NPAM_RUNS', '/nonexistent')        # results only, no run directory
    sweep = load_sweep(str(SWEEP_FILE))
    stems = list(sweep.stems())
    assert len([c for c, _ in stems if c.kind == 'flapping']) >= 9
    for case, stem in stems:
        assert Q.result_is_current(case.cfg, stem), stem
        hist = read_force_history(stem + '.csv')
        assert 'NACA 0009, Re 2000' in hist.metadata['source']
        assert np.all(np.isfinite(hist.fx_hat)) and np.all(np.isfinite(hist.fz_hat))


def test_the_calibrated_constants_are_the_ones_measured_on_the_shipped_runs():
    """Friction from the run at rest at 0° over Blasius at Re 2000, recomputed from its CSV;
    the section, Re and the LESP candidates; the extended model fitted on the 9 cases."""
    v = load_vortex(str(CAL / 'vortex_constants.json'))
    assert (v.reynolds, v.thickness, v.lesp_local) == (2000.0, 0.09, True)
    rest = read_force_history(str(OUT / 'calibration' / 'steady-a0.csv'))
    last = rest.t_hat >= rest.t_hat[-1] - 2 * math.pi / 1.41
    assert v.friction == pytest.approx(rest.fx_hat[last].mean() / (1.328 / math.sqrt(2000.0)),
                                       rel=1e-9)
    assert 0.5 < v.friction < 3.0 and 0.0 < v.suction <= 1.0
    assert v.lesp_crit in LOCAL_LESP_GRID
    names = sorted(c.name for c in cal.load_sweep_dir(str(OUT)).cases)
    assert sorted(load_extended(str(CAL / 'extended_constants.json')).fitted_on) == names
    text = (CAL / 'calibration.md').read_text(encoding='utf-8')
    assert 'NACA 0009 at Re = 2000' in text and '## Mesh study' in text
    assert f'LESP_c **{v.lesp_crit:g}**' in text


def test_the_estimator_flies_the_second_wing_on_its_constants():
    """The calibrated files load in the estimator and change its wrench: the vortex model's
    friction at Re 2000 and the thinner section move the period-mean drag of r1003."""
    hist = read_force_history(str(OUT / 'r1003.csv'))
    kin = hist.kinematics
    base = EstimatorConfig()
    sc = base.scale
    nominal = dict(nominal_h0=kin.h0 * sc.chord,
                   nominal_frequency=kin.k / (2 * np.pi * sc.time_unit),
                   nominal_theta_m=kin.theta_m, nominal_theta0=kin.theta0, nominal_phi=kin.phi)
    runs = {}
    for label, files in (('naca0012', {}),
                         ('naca0009', {'vortex_file': str(CAL / 'vortex_constants.json'),
                                       'extended_file': str(CAL / 'extended_constants.json')})):
        cfg = EstimatorConfig(update_worker='inline', model='vortex', vortex_path='table',
                              **nominal, **files)
        cfg.validate()
        runs[label] = run_offline(cfg, state_samples(kin, sc, 4 * kin.period))
    t = runs['naca0009'].stamps_ns * 1e-9 / sc.time_unit
    last = t >= 3 * kin.period
    for r in runs.values():
        assert np.all(np.isfinite(r.forces)) and np.all(np.isfinite(r.torques))
    fx = {k: r.forces[last, 0].mean() / sc.force_unit for k, r in runs.items()}
    assert abs(fx['naca0009'] - fx['naca0012']) > 1e-3, fx
