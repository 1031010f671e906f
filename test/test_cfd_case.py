"""OpenFOAM case writer, motion table, conventions, post-processing and queue helpers."""

import json
import math
import os
import re
import subprocess

import numpy as np
import pytest

from npam_ros.cfd import case as C
from npam_ros.cfd import postprocess as pp
from npam_ros.cfd import queue as Q
from npam_ros.cli.main import main as npam
from npam_ros.io.force_history import read_force_history

T_PERIOD = 2 * math.pi / 1.41


def queue_main(argv):
    """``npam study cfd ARGV`` (the queue's command line)."""
    return npam(['study', 'cfd', *argv])


def _theta_deg(case, t):
    """Independent pitch law θ = θm + 30 sin(1.41 t + φ) in degrees."""
    tm = {'0': 0.0, '1': 10.0, '2': 20.0}[case[0]]
    phi = 30.0 + 20.0 * int(case[3])
    return tm + 30.0 * np.sin(1.41 * t + math.radians(phi))


def test_case_table():
    assert len(C.CASES) == 18
    assert C.CASES['1003'] == (10.0, 90.0)
    assert C.CASES['2000'] == (20.0, 30.0)
    assert C.CASES['0005'] == (0.0, 130.0)
    kin = C.case_kinematics('2004')
    assert kin.theta_m == pytest.approx(math.radians(20))
    assert kin.phi == pytest.approx(math.radians(110))
    assert kin.period == pytest.approx(T_PERIOD)
    with pytest.raises(ValueError):
        C.case_kinematics('3003')


@pytest.mark.parametrize('case', ['1003', '2000', '0001'])
def test_motion_table_equals_kinematics(tmp_path, case):
    cfg = C.CaseConfig(case, 'S', periods=2)
    C.write_case(cfg, str(tmp_path))
    with open(tmp_path / 'constant' / '6DoF.dat') as fh:
        t, d, r = C.parse_motion_table(fh.read())
    assert t[0] == 0.0 and t[-1] >= 2 * T_PERIOD
    assert np.all(np.diff(t) > 0)
    assert np.allclose(d[:, 0], 0.0, atol=1e-15) and np.allclose(d[:, 2], 0.0, atol=1e-15)
    assert np.max(np.abs(d[:, 1] - np.sin(1.41 * t))) < 1e-9
    assert np.allclose(r[:, :2], 0.0, atol=1e-15)
    expected_rz = -(_theta_deg(case, t) - _theta_deg(case, 0.0))
    assert np.max(np.abs(r[:, 2] - expected_rz)) < 1e-9


def _read_points(path):
    """Vectors of an ascii OpenFOAM vectorField file (header and // comments skipped)."""
    with open(path) as fh:
        body = fh.read().split('}', 1)[1]
    body = '\n'.join(ln for ln in body.splitlines() if not ln.lstrip().startswith('//'))
    body = body.split('(', 1)[1]
    return np.array(body.replace('(', ' ').replace(')', ' ').split(), float).reshape(-1, 3)


def _mesh_points(case_dir):
    return _read_points(os.path.join(case_dir, 'constant', 'polyMesh', 'points'))


def test_initial_pose_and_nose_up_sign(tmp_path):
    """Trailing edge is at pivot + 0.75 (cos θ, -sin θ) + (0, h) at every table time."""
    cfg = C.CaseConfig('1003', 'S', periods=1)
    C.write_case(cfg, str(tmp_path))
    pts = _mesh_points(str(tmp_path))
    te0 = pts[0, :2]
    th0 = math.radians(40.0)  # θ(0) = 10 + 30 sin 90°
    assert te0 == pytest.approx([0.25 + 0.75 * math.cos(th0), -0.75 * math.sin(th0)], abs=1e-10)
    t, d, r = C.motion_table(cfg.kinematics, T_PERIOD, 64)
    for ti, di, ri in zip(t, d, r):
        te = C.transform_points(te0[None, :], 0.25, di, ri)[0]
        th = math.radians(_theta_deg('1003', ti))
        assert te == pytest.approx([0.25 + 0.75 * math.cos(th),
                                    math.sin(1.41 * ti) - 0.75 * math.sin(th)], abs=1e-9)
    # θ(0) is the maximum of case 1003: every later rotation is nose-down and
    # raises the trailing edge; in case 0000 θ first grows (nose-up) and lowers it.
    assert np.all(C.transform_points(te0[None, :], 0.25, 0 * d[1], r[1])[0, 1] > te0[1])
    kin0 = C.case_kinematics('0000')
    t0, d0, r0 = C.motion_table(kin0, T_PERIOD, 64)
    assert kin0.pitch(t0[1]) > kin0.pitch(0.0) and r0[1, 2] < 0
    te_00 = np.array([0.25 + 0.75 * math.cos(kin0.pitch(0.0)), -0.75 * math.sin(kin0.pitch(0.0))])
    assert C.transform_points(te_00[None, :], 0.25, 0 * d0[1], r0[1])[0, 1] < te_00[1]


def test_dictionaries(tmp_path):
    cfg = C.CaseConfig('2000', 'S', periods=6, pivot=1 / 3)
    C.write_case(cfg, str(tmp_path))
    with open(tmp_path / 'system' / 'controlDict') as fh:
        cd = fh.read()
    dt = float(re.search(r'^deltaT\s+(\S+);', cd, re.M).group(1))
    end = float(re.search(r'^endTime\s+(\S+);', cd, re.M).group(1))
    assert dt == pytest.approx(T_PERIOD / 1500, rel=1e-12)
    assert end == pytest.approx(6 * T_PERIOD, rel=1e-12)
    assert re.search(r'startFrom\s+latestTime;', cd)
    assert re.search(r'type\s+forces;', cd) and re.search(r'patches\s+\(airfoil\);', cd)
    assert re.search(r'rho\s+rhoInf;', cd) and re.search(r'rhoInf\s+1;', cd)
    assert re.search(r'CofR\s+\(0.333333333333333 0 0\);', cd)
    m = re.search(r'forces\s*\{(.*?)\}', cd, re.S).group(1)
    assert re.search(r'writeControl\s+timeStep;', m) and re.search(r'writeInterval\s+1;', m)
    with open(tmp_path / 'constant' / 'transportProperties') as fh:
        assert re.search(r'nu\s+0.001;', fh.read())
    with open(tmp_path / 'constant' / 'dynamicMeshDict') as fh:
        dm = fh.read()
    assert 'dynamicMotionSolverFvMesh' in dm and 'tabulated6DoFMotion' in dm
    assert re.search(r'CofG\s+\(0.333333333333333 0 0\);', dm)
    with open(tmp_path / 'system' / 'fvSolution') as fh:
        assert re.search(r'nNonOrthogonalCorrectors\s+1;', fh.read())
    with open(tmp_path / '0' / 'U') as fh:
        u = fh.read()
    assert 'movingWallVelocity' in u and 'freestreamVelocity' in u
    assert cfg.run_name == '2000_pivot0.3333'


def _synthetic_force_dat(t, f_total, f_visc):
    lines = ['# Force', '# CofR : (2.5e-01 0 0)', '#',
             '# Time (total_x total_y total_z) (pressure_x pressure_y pressure_z) '
             '(viscous_x viscous_y viscous_z)']
    for ti, ft, fv in zip(t, f_total, f_visc):
        fp = ft - fv
        lines.append(f'{ti:.15g}\t({ft[0]:.12e} {ft[1]:.12e} 0)\t({fp[0]:.12e} {fp[1]:.12e} 0)'
                     f'\t({fv[0]:.12e} {fv[1]:.12e} 0)')
    return '\n'.join(lines) + '\n'


def test_parse_and_merge_restarts(tmp_path):
    dt = 0.01
    t1 = dt * np.arange(1, 101)       # first segment to t = 1.0 (killed at 1.0)
    t2 = dt * np.arange(81, 151)      # restart from 0.8 overrides 0.81..1.0
    f1 = np.column_stack([np.full(100, 1.0), np.full(100, 2.0), np.zeros(100)])
    f2 = np.column_stack([np.full(70, 3.0), np.full(70, 4.0), np.zeros(70)])
    for start, t, f in (('0', t1, f1), ('0.8', t2, f2)):
        d = tmp_path / 'postProcessing' / 'forces' / start
        d.mkdir(parents=True)
        text = _synthetic_force_dat(t, f, 0.25 * f)
        if start == '0.8':
            text += '1.51\t(1 2'   # truncated last line of a killed run
        (d / 'force.dat').write_text(text)
    t, f = pp.read_run_forces(str(tmp_path))
    assert np.allclose(t, dt * np.arange(1, 151))
    assert np.allclose(f[:80, 0], 1.0) and np.allclose(f[80:, 0], 3.0)
    assert np.allclose(f[:80, 1], 2.0) and np.allclose(f[80:, 1], 4.0)
    # the parts: viscous is 1/4 of the total, pressure the rest, merged the same way
    tv, fv = pp.read_run_forces(str(tmp_path), 'viscous')
    tp, fp = pp.read_run_forces(str(tmp_path), 'pressure')
    assert np.array_equal(tv, t) and np.array_equal(tp, t)
    assert np.allclose(fv, 0.25 * f) and np.allclose(fp, 0.75 * f)
    with pytest.raises(ValueError, match='part'):
        pp.read_run_forces(str(tmp_path), 'shear')


def test_postprocess_round_trip(tmp_path, monkeypatch):
    monkeypatch.setenv('NPAM_RUNS', str(tmp_path / 'runs'))
    monkeypatch.setattr(Q, 'reference_dir', lambda: str(tmp_path / 'ref'))
    cfg = C.CaseConfig('1003', 'L1', periods=3, span=0.1)
    cdir = Q.run_dir(cfg)
    assert cdir == str(tmp_path / 'runs' / 'L1' / '1003')
    n = 3 * cfg.n_steps_period
    t = cfg.dt * np.arange(1, n + 1)
    fx = -0.2 + 0.5 * np.sin(1.41 * t)        # F̂x per unit span
    fz = 0.8 + 1.5 * np.cos(1.41 * t + 0.3)   # F̂z
    f = np.column_stack([fx, fz, np.zeros(n)]) * cfg.span
    d = os.path.join(cdir, 'postProcessing', 'forces', '0')
    os.makedirs(d)
    with open(os.path.join(d, 'force.dat'), 'w') as fh:
        fh.write(_synthetic_force_dat(t, f, 0.1 * f))
    os.makedirs(os.path.join(cdir, f'{t[-1]:.12g}'))
    csv = Q.postprocess_case(cfg, samples=240)
    assert csv == str(tmp_path / 'ref' / 'studies' / 'L1' / '1003.csv')  # L0 is the base
    with open(csv) as fh:
        lines = fh.read().splitlines()
    assert lines[0] == '# npam-force-history v1'
    assert '# case: 1003' in lines and '# k: 1.41' in lines and '# phi_deg: 90' in lines
    assert '# theta_m_deg: 10' in lines and '# theta0_deg: 30' in lines
    header = [ln for ln in lines if not ln.startswith('#')][0]
    assert header == 't_hat,fx_hat,fz_hat,h_hat,theta'
    hist = read_force_history(csv)   # the library's reader: the file is valid
    cols = {'t_hat': hist.t_hat, 'fx_hat': hist.fx_hat, 'fz_hat': hist.fz_hat,
            'h_hat': hist.h_hat, 'theta': hist.theta}
    assert hist.kinematics is not None and hist.kinematics.k == pytest.approx(1.41)
    ts = cols['t_hat']
    assert ts.size == 3 * 240 and np.all(np.diff(ts) > 0)
    assert np.allclose(np.diff(ts), T_PERIOD / 240, rtol=1e-4)
    assert np.allclose(cols['fx_hat'], -0.2 + 0.5 * np.sin(1.41 * ts), atol=2e-6)
    assert np.allclose(cols['fz_hat'], 0.8 + 1.5 * np.cos(1.41 * ts + 0.3), atol=5e-6)
    assert np.allclose(cols['h_hat'], np.sin(1.41 * ts), atol=1e-6)
    assert np.allclose(cols['theta'], np.radians(_theta_deg('1003', ts)), atol=1e-6)
    with open(str(tmp_path / 'ref' / 'studies' / 'L1' / '1003.json')) as fh:
        info = json.load(fh)
    assert info['periods'] == 3 and info['mesh_cells'] == 21504
    assert info['pivot_x_over_c'] == 0.25
    assert info['dt'] == pytest.approx(T_PERIOD / 6000)
    assert np.allclose(info['mean_fx_per_period'], -0.2, atol=1e-9)
    assert np.allclose(info['mean_fz_per_period'], 0.8, atol=1e-9)
    assert max(info['rel_change_mean_fz']) < 1e-9
    # Period means recomputed from the CSV: every sample lands in its own period
    # (t_hat is printed precisely enough for the period boundary samples).
    assert np.allclose(pp.period_means(ts, cols['fz_hat'], T_PERIOD), 0.8, atol=1e-5)
    assert os.path.getsize(csv) < 150_000
    # the viscous part (a tenth of the force here) at the same samples, apart
    visc = read_force_history(str(tmp_path / 'ref' / 'studies' / 'L1' / 'viscous' / '1003.csv'))
    assert np.array_equal(visc.t_hat, ts)
    assert np.allclose(visc.fx_hat, 0.1 * cols['fx_hat'], atol=2e-7)
    assert np.allclose(visc.fz_hat, 0.1 * cols['fz_hat'], atol=5e-7)
    assert 'viscous' in visc.metadata['part']


def test_thesis_constants_of_synthetic_polar():
    """Forces built from Cl = 2π α, Cd = K1 + K2 α² recover K1, K2 exactly."""
    kin = C.case_kinematics('1003')
    t = kin.period_samples(4000)
    hd = kin.plunge_rate(t)
    eps = np.arctan(hd)
    alpha = kin.pitch(t) - eps
    u2 = 1 + hd ** 2
    cl, cd = 1.1 * np.sign(alpha), 0.07 + 3.1 * alpha ** 2
    # Invert eqs. 3.3-3.4: F̂x = U² (Cd cos ε + Cl sin ε) / 2, F̂z = U² (Cl cos ε − Cd sin ε) / 2.
    fx = u2 * (cd * np.cos(eps) + cl * np.sin(eps)) / 2
    fz = u2 * (cl * np.cos(eps) - cd * np.sin(eps)) / 2
    c = pp.thesis_constants(t, fx, fz, kin)
    assert c['k1'] == pytest.approx(0.07, abs=1e-10)
    assert c['k2'] == pytest.approx(3.1, abs=1e-10)
    assert c['cl_pos'] == pytest.approx(1.1) and c['cl_neg'] == pytest.approx(-1.1)


def test_queue_helpers(tmp_path, monkeypatch):
    monkeypatch.delenv('NPAM_RUNS', raising=False)
    assert Q.runs_root() == '/var/tmp/npam_runs'
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    assert not os.path.abspath(Q.runs_root()).startswith(repo)
    assert Q.stride_for(6000, 240) == 25
    assert Q.stride_for(9000, 240) == 36
    assert Q.stride_for(4000, 240) == 16
    cfg = C.CaseConfig('1003', 'L1', periods=6, pivot=0.5)
    assert Q.output_stem(cfg).endswith(os.path.join('reference', 'studies', 'L1', '1003_pivot0.5'))
    assert Q.output_stem(C.CaseConfig('1003')).endswith(os.path.join('reference', '1003'))
    assert C.CaseConfig('1003').level == Q.BASE_LEVEL == 'L0'
    assert Q.output_stem(C.CaseConfig('1003', 'L1')).endswith(
        os.path.join('studies', 'L1', '1003'))
    stem_l2 = Q.output_stem(C.CaseConfig('1003', 'L2'))
    assert stem_l2.endswith(os.path.join('studies', 'L2', '1003'))
    # Incomplete (killed) time directories are removed; complete ones kept.
    footer = '\n// ' + '*' * 73 + ' //\n'
    for name, ok in (('0.5', True), ('0.75', False)):
        d = tmp_path / name / 'polyMesh'
        d.mkdir(parents=True)
        for f in ('U', 'p', 'phi', 'polyMesh/points'):
            body = 'x' * 100 + (footer if ok else '')
            (tmp_path / name / f).write_text(body)
    assert Q.latest_time(str(tmp_path)) == 0.75
    assert Q.clean_incomplete(str(tmp_path)) == ['0.75']
    assert Q.latest_time(str(tmp_path)) == 0.5


@pytest.mark.slow
@pytest.mark.openfoam
def test_pimplefoam_smoke(tmp_path):
    """A few real pimpleFoam steps: finite forces, and the moved mesh follows the kinematics."""
    cfg = C.CaseConfig('1003', 'S', periods=1)
    cdir = str(tmp_path / 'case')
    C.write_case(cfg, cdir)
    nsteps = 12
    path = os.path.join(cdir, 'system', 'controlDict')
    with open(path) as fh:
        cd = fh.read()
    cd = re.sub(r'^endTime\s+\S+;', f'endTime {nsteps * cfg.dt:.15g};', cd, flags=re.M)
    cd = re.sub(r'^writeInterval\s+\S+;', f'writeInterval {nsteps};', cd, flags=re.M)
    cd = re.sub(r'^writeFormat\s+\S+;', 'writeFormat ascii;', cd, flags=re.M)
    with open(path, 'w') as fh:
        fh.write(cd)
    env = dict(os.environ, WM_PROJECT_DIR=os.environ.get('WM_PROJECT_DIR',
                                                         '/usr/share/openfoam'))
    res = subprocess.run(['pimpleFoam', '-case', cdir], env=env, capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    t, f = pp.read_run_forces(cdir)
    assert t.size == nsteps and np.allclose(t, cfg.dt * np.arange(1, nsteps + 1))
    assert np.all(np.isfinite(f))
    tend = Q.time_dirs(cdir)[-1]
    assert tend == pytest.approx(nsteps * cfg.dt)
    tname = [n for n in os.listdir(cdir) if n not in ('0',) and n[0].isdigit()][0]
    moved = _read_points(os.path.join(cdir, tname, 'polyMesh', 'points'))
    th = math.radians(_theta_deg('1003', tend))
    h = math.sin(1.41 * tend)
    # Trailing edge (point 0) where the kinematics put it: nose-up lowers it.
    assert moved[0, :2] == pytest.approx([0.25 + 0.75 * math.cos(th),
                                          h - 0.75 * math.sin(th)], abs=1e-6)


def test_report_section(tmp_path, monkeypatch):
    from npam_ros.cfd import report as R
    ref = tmp_path / 'pkg' / 'data' / 'reference'
    ref.mkdir(parents=True)
    th = R.thesis_constants()       # the embedded tables 3.3/3.5 (npam_ros.models.cases)
    assert th['1003']['cl_pos'] == 1.5176 and th['1003']['k1'] == 0.0788 and len(th) == 18
    info = {'case': '1003', 'mesh_cells': 21504, 'dt': 7.4269e-4, 'periods': 6,
            'wall_time_per_period_s': 570.0, 'rel_change_mean_fx': [0.1, 0.004],
            'rel_change_mean_fz': [0.2, 0.01],
            'thesis_constants_check': {'last_period': {'cl_pos': 1.61, 'cl_neg': -0.35,
                                                       'k1': 0.0788, 'k2': 3.17}}}
    (ref / '1003.json').write_text(json.dumps(info))
    monkeypatch.setattr(R, 'reference_dir', lambda: str(ref))
    monkeypatch.setenv('NPAM_RUNS', str(tmp_path / 'none'))
    text = R.status_markdown()
    row = [ln for ln in text.splitlines() if ln.startswith('| `')][0]
    assert '| 21504 |' in row and '| 570 |' in row and '0.40 %' in row and '1.00 %' in row
    assert '1.610 (1.518, +6 %)' in row and '0.079 (0.079, +0 %)' in row
    doc = tmp_path / 'doc.md'
    doc.write_text('# title\n\nintro\n')
    R.update_doc(str(doc), 'first\n')
    R.update_doc(str(doc), 'second\n')
    out = doc.read_text()
    assert out.startswith('# title\n\nintro\n') and 'second' in out and 'first' not in out
    assert out.count(R.BEGIN) == 1 and out.count(R.END) == 1


@pytest.mark.parametrize('name', sorted(C.OFF_GRID))
def test_off_grid_cases_keep_the_time_step_and_land_in_offgrid(name, tmp_path, monkeypatch):
    """Off-grid validation runs: their own kinematics, the level's Δt, ``reference/offgrid``."""
    h0, k, theta_m, theta0, phi = C.OFF_GRID[name]
    cfg = C.CaseConfig(name)
    kin = cfg.kinematics
    assert (kin.h0, kin.k) == (h0, k)
    assert math.degrees(kin.theta0) == pytest.approx(theta0)
    assert cfg.dt == pytest.approx(C.CaseConfig('1003').dt, rel=2e-3)  # same Δt at any k
    assert cfg.run_name == name
    assert Q.output_stem(cfg).endswith(os.path.join('reference', 'offgrid', name))
    # the motion table follows these kinematics, not the thesis's
    t, d, ang = C.motion_table(kin, cfg.end_time, cfg.table_per_period)
    np.testing.assert_allclose(d[:, 1], kin.plunge(t), atol=1e-9)
    # post-processing writes a file whose metadata gives these kinematics back
    monkeypatch.setenv('NPAM_RUNS', str(tmp_path / 'runs'))
    monkeypatch.setattr(Q, 'reference_dir', lambda: str(tmp_path / 'ref'))
    cfg = C.CaseConfig(name, periods=2, span=0.1)
    cdir = Q.run_dir(cfg)
    n = 2 * cfg.n_steps_period
    tt = cfg.dt * np.arange(1, n + 1)
    f = np.column_stack([np.sin(k * tt), np.cos(k * tt), np.zeros(n)]) * cfg.span
    d = os.path.join(cdir, 'postProcessing', 'forces', '0')
    os.makedirs(d)
    with open(os.path.join(d, 'force.dat'), 'w') as fh:
        fh.write(_synthetic_force_dat(tt, f, 0.0 * f))
    os.makedirs(os.path.join(cdir, f'{tt[-1]:.12g}'))
    hist = read_force_history(Q.postprocess_case(cfg))
    back = hist.kinematics
    assert (back.h0, back.k) == pytest.approx((h0, k))
    assert math.degrees(back.theta0) == pytest.approx(theta0)
    assert math.degrees(back.theta_m) == pytest.approx(theta_m)


def test_unknown_case_names_the_allowed_ones():
    with pytest.raises(ValueError, match=r"case = 'x' is invalid: allowed \['0000'.*, an "
                       r"off-grid case \['1003-a20'.* or a calibration case \['steady-a0'"):
        C.case_kinematics('x')


def test_calibration_runs_are_at_rest_and_written_apart_from_the_validation_runs():
    kin = C.case_kinematics('steady-a5')
    assert kin.theta0 == 0.0 and kin.h0 == 1e-3 and math.degrees(kin.theta_m) == 5.0
    cfg = C.CaseConfig('steady-a0')
    assert Q.output_stem(cfg).endswith(os.path.join('reference', 'calibration', 'steady-a0'))
    for name, deg in (('steady-a20', 20.0), ('steady-a40', 40.0)):   # past separation
        kin = C.case_kinematics(name)
        assert kin.theta0 == 0.0 and kin.h0 == 1e-3
        assert math.degrees(kin.theta_m) == pytest.approx(deg)
        assert Q.output_stem(C.CaseConfig(name)).endswith(
            os.path.join('reference', 'calibration', name))


def _finished_synthetic_run(name, periods=2):
    """A run directory whose force.dat and latest time say the run is complete."""
    cfg = C.CaseConfig(name, periods=periods, span=0.1)
    cdir = Q.run_dir(cfg)
    n = periods * cfg.n_steps_period
    t = cfg.dt * np.arange(1, n + 1)
    f = np.column_stack([np.sin(1.41 * t), 1.0 + np.cos(1.41 * t), np.zeros(n)]) * cfg.span
    d = os.path.join(cdir, 'postProcessing', 'forces', '0')
    os.makedirs(d)
    with open(os.path.join(d, 'force.dat'), 'w') as fh:
        fh.write(_synthetic_force_dat(t, f, 0.0 * f))
    os.makedirs(os.path.join(cdir, f'{t[-1]:.12g}'))
    return cfg


@pytest.mark.slow
def test_queue_jobs_locks_and_failures(tmp_path, monkeypatch, capsys):
    """--jobs 2 processes every case (two Dask workers); a case locked by another queue is
    skipped; a failed pimpleFoam is retried, reported, and the others go on (exit 1)."""
    monkeypatch.setenv('NPAM_RUNS', str(tmp_path / 'runs'))
    monkeypatch.setattr(Q, 'reference_dir', lambda: str(tmp_path / 'ref'))
    done = [_finished_synthetic_run(n) for n in ('0002', '1003', '2000')]
    assert queue_main(['--cases', '0002', '1003', '2000', '--periods', '2', '--jobs', '2',
                       '--no-progress']) == 0
    for cfg in done:
        assert os.path.isfile(tmp_path / 'ref' / f'{cfg.case}.csv')
    out = capsys.readouterr().out
    assert out.count('[queue] finished') == 3
    # another queue holds 1003: skipped, not run twice
    with Q.case_lock(done[1]) as mine:
        assert mine
        with Q.case_lock(done[1]) as again:
            assert not again
        assert Q.process_case(done[1]) == 'busy'
    assert 'another queue is running it' in capsys.readouterr().out
    # an unfinished case whose pimpleFoam fails: reported, the finished one still processed

    def boom(cfg, progress=True, position=0, report=None):
        raise RuntimeError('pimpleFoam failed (rc 1), see log')
    monkeypatch.setattr(Q, 'run_case', boom)
    assert queue_main(['--cases', '0003', '0002', '--periods', '2', '--no-progress']) == 1
    out = capsys.readouterr().out
    assert '[queue] failed L0/0003: pimpleFoam failed (rc 1)' in out
    assert '[sweep] failed L0/0003' in out
    assert '[sweep] skipped L0/0002: result current' in out     # finished before: not re-run
    with pytest.raises(SystemExit):
        queue_main(['--cases', '0002', '--jobs', '0'])


def test_pitching_moment_is_taken_about_the_moving_pivot_nose_up_positive():
    """A force through the displaced pivot has no moment about it; a couple is a couple."""
    t = np.linspace(0.0, 1.0, 11)
    h = 0.5 * np.sin(t)
    fx, fy = 0.3 + 0.1 * t, -0.7 + 0.0 * t
    span = 0.1
    # force applied at the pivot (0.25, h): moment about CofR (0.25, 0) is d x F, d = (0, h)
    mz_cofr = 0.0 * fx - h * fx           # (d x F)_z = d_x F_y - d_y F_x
    m = np.column_stack([0 * t, 0 * t, mz_cofr])
    np.testing.assert_allclose(pp.pitching_moment(t, m, t, fx, h, span), 0.0, atol=1e-15)
    # a pure couple M_z (counter-clockwise seen from +z: trailing edge up = nose down)
    couple = np.column_stack([0 * t, 0 * t, 0.02 + 0 * t])
    np.testing.assert_allclose(pp.pitching_moment(t, couple, t, 0 * fx, h, span), -0.2)
    assert fy[0] < 0  # (unused component: the moment about z needs F_x only)


def test_reference_moment_has_the_centre_of_pressure_behind_the_quarter_chord():
    """Shipped 1003 data: M̂ ≈ −x_cp F̂n with x_cp ≈ 0.1 c aft of the c/4 pivot (positive
    lift, nose-down moment), as a separated airfoil at these angles has."""
    from npam_ros.models.cases import reference_path
    path = reference_path('1003')
    hist = read_force_history(path)
    assert hist.m_hat is not None, f'{path} has no m_hat column (re-run the post-processing)'
    sel = hist.t_hat >= hist.kinematics.period
    th = hist.theta[sel]
    fn = hist.fz_hat[sel] * np.cos(th) + hist.fx_hat[sel] * np.sin(th)
    slope = np.polyfit(fn, hist.m_hat[sel], 1)[0]
    assert -0.25 < slope < -0.02
    assert np.corrcoef(fn, hist.m_hat[sel])[0, 1] < -0.7


def test_checkpoints_divide_the_period_so_the_end_time_is_written():
    """k = 0.8 at the level's Δt has 7050 steps per period: writes every 1410, not 1762."""
    cfg = C.CaseConfig('1003-k0.8')
    assert cfg.n_steps_period == 7050
    every = C.checkpoint_interval(cfg)
    assert every == 1410 and cfg.n_steps_period % every == 0
    assert cfg.n_steps_period // every >= cfg.checkpoints_per_period
    assert C.checkpoint_interval(C.CaseConfig('1003')) == 1000      # the grid cases unchanged
    assert re.search(r'writeInterval\s+1410;', C.control_dict(cfg))


def test_a_run_whose_last_steps_were_not_written_is_finished_by_its_force_log(tmp_path,
                                                                              monkeypatch):
    """The solver reached End after the last write: the force log, not the time dirs, decides."""
    monkeypatch.setenv('NPAM_RUNS', str(tmp_path / 'runs'))
    cfg = C.CaseConfig('1003-k0.8', periods=1, span=0.1)
    cdir = Q.run_dir(cfg)
    n = cfg.n_steps_period
    tt = cfg.dt * np.arange(1, n + 1)
    f = np.zeros((n, 3))
    d = os.path.join(cdir, 'postProcessing', 'forces', '0')
    os.makedirs(d)
    last_write = tt[1762 * 4 - 1]                     # the old interval: 2 steps short
    os.makedirs(os.path.join(cdir, f'{last_write:.12g}'))
    with open(os.path.join(d, 'force.dat'), 'w') as fh:
        fh.write(_synthetic_force_dat(tt[:-1], f[:-1], f[:-1]))
    assert not Q.is_finished(cfg)                     # the log stops one step short
    with open(os.path.join(d, 'force.dat'), 'w') as fh:
        fh.write(_synthetic_force_dat(tt, f, f))
    assert Q.is_finished(cfg)
    os.rename(os.path.join(cdir, f'{last_write:.12g}'), os.path.join(cdir, f'{tt[1000]:.12g}'))
    assert not Q.is_finished(cfg)                     # a write is still due: the dirs decide


def test_shipped_viscous_part_at_rest_is_blasius_and_smaller_than_the_flapping_drag():
    """The shipped wall-shear part of the runs (``reference/**/viscous``), physical checks.

    At rest at zero incidence the viscous drag is the laminar flat-plate
    (Blasius) friction of both faces, ``1.328/√Re``, within 10 % (a NACA 0012
    is not a flat plate); there is no viscous lift.  Flapping (case 0000)
    makes the viscous force oscillate beyond its own mean (reverse flow under
    the leading-edge vortices): its standard deviation exceeds its mean.
    """
    ref = os.path.join(os.path.dirname(C.__file__), '..', 'data', 'reference')
    rest = read_force_history(os.path.join(ref, 'calibration', 'viscous', 'steady-a0.csv'))
    last = rest.t_hat >= rest.t_hat[-1] - rest.kinematics.period
    assert rest.fx_hat[last].mean() == pytest.approx(1.328 / np.sqrt(1000.0), rel=0.10)
    assert abs(rest.fz_hat[last].mean()) < 1e-3
    total = read_force_history(os.path.join(ref, 'calibration', 'steady-a0.csv'))
    assert total.fx_hat[last].mean() > rest.fx_hat[last].mean() + 0.01   # + form drag
    flap = read_force_history(os.path.join(ref, 'viscous', '0000.csv'))
    late = flap.t_hat >= flap.t_hat[-1] - flap.kinematics.period
    assert flap.fx_hat[late].std() > flap.fx_hat[late].mean() > 0.0


@pytest.mark.parametrize('name', ['steady-a20', 'steady-a40'])
def test_shipped_runs_past_separation_realise_no_leading_edge_suction(name):
    """At rest at 20° and 40° the resolved chordwise force points to the trailing edge.

    A thin plate with attached flow would feel ``−π sin²α`` of suction along
    the chord (C_T = −0.73 at 20°); the separated NACA 0012 at Re = 1000
    feels drag along the chord from both its pressure and its wall shear
    (measured C_T +0.11: shear +0.07, pressure +0.03…+0.05).
    """
    ref = os.path.join(os.path.dirname(C.__file__), '..', 'data', 'reference', 'calibration')
    total = read_force_history(os.path.join(ref, f'{name}.csv'))
    shear = read_force_history(os.path.join(ref, 'viscous', f'{name}.csv'))
    th = total.kinematics.theta_m
    last = total.t_hat >= total.t_hat[-1] - total.kinematics.period

    def along_chord(h):     # F̂ along e_t = (cos θ, −sin θ)
        return np.mean(h.fx_hat[last] * np.cos(th) - h.fz_hat[last] * np.sin(th))
    assert along_chord(shear) > 0.0
    assert along_chord(total) - along_chord(shear) > 0.0       # pressure: no suction
    assert np.mean(total.fz_hat[last]) > 0.0                    # it still lifts
