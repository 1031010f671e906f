"""Maneuver cases: catalogue, motion table, post-processing, the rate columns, a pimpleFoam run."""

import argparse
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
from npam_ros.cli import study
from npam_ros.core.kinematics import Kinematics
from npam_ros.core.motion import Ramp, Setting, TableMotion, motion_dict
from npam_ros.core.validation import InvalidValue
from npam_ros.io.force_history import (ForceHistory, motion_from_metadata, read_force_history,
                                       write_force_history)

BASE = Kinematics.from_degrees(theta_m_deg=10.0)       # case 1003


def npam(argv):
    """``npam ARGV`` for the ``study`` sub-commands (the parser ``npam`` mounts)."""
    parser = argparse.ArgumentParser(prog='npam')
    study.add_parser(parser.add_subparsers(dest='command', required=True))
    args = parser.parse_args(argv)
    return args.func(args)


def _synthetic_force_dat(t, f):
    lines = ['# Force', '# Time (total_x total_y total_z) (pressure_x pressure_y pressure_z) '
             '(viscous_x viscous_y viscous_z)']
    for ti, ft in zip(t, f):
        lines.append(f'{ti:.15g}\t({ft[0]:.12e} {ft[1]:.12e} 0)\t({0.8 * ft[0]:.12e} '
                     f'{0.8 * ft[1]:.12e} 0)\t({0.2 * ft[0]:.12e} {0.2 * ft[1]:.12e} 0)')
    return '\n'.join(lines) + '\n'


# --- the catalogue ----------------------------------------------------------------------------

def test_the_catalogue_has_the_maneuvers_the_reference_data_needs():
    m = C.MANEUVERS
    assert len(m) >= 5
    assert (m['k-down'].start.k, m['k-down'].end.k) == (1.41, 1.10)
    assert (m['k-up'].start.k, m['k-up'].end.k) == (1.10, 1.41)
    assert (m['h0-down'].start.h0, m['h0-down'].end.h0) == (1.0, 0.6)
    assert math.degrees(m['thm-down'].start.theta_m) == pytest.approx(10.0)
    assert m['thm-down'].end.theta_m == 0.0
    comb = m['k-thm-down']
    assert comb.end.k == 1.10 and comb.end.theta_m == 0.0
    assert m['from-rest'].start.at_rest and m['from-rest'].end == Setting.of(BASE)


@pytest.mark.parametrize('name', sorted(C.MANEUVERS))
def test_every_maneuver_is_valid_and_inside_the_envelope(name):
    """L0, c/4, ≥ 6 strokes with the change in the middle, parameters around case 1003."""
    man = C.MANEUVERS[name]
    cfg = C.CaseConfig(name)
    assert (cfg.level, cfg.pivot, cfg.periods) == ('L0', 0.25, 6)
    assert not cfg.harmonic and cfg.maneuver is man
    ramp = cfg.motion
    assert isinstance(ramp, Ramp) and ramp.order == 2
    for s in (man.start, man.end):
        assert 1.10 <= s.k <= 1.41
        assert s.at_rest or 0.6 <= s.h0 <= 1.0
        assert 0.0 <= math.degrees(s.theta_m) <= 10.0 + 1e-12
        assert s.at_rest or math.degrees(s.theta0) == pytest.approx(30.0)
        assert math.degrees(s.phi) == pytest.approx(90.0)
    # whole strokes before, the change in the middle third, at least one stroke after
    assert cfg.strokes(ramp.t_a) == pytest.approx(man.strokes_before)
    assert cfg.strokes(ramp.t_b) == pytest.approx(man.strokes_before + man.strokes_ramp)
    assert 1.5 <= man.strokes_before and man.strokes_before + man.strokes_ramp <= 4.5
    assert cfg.strokes(cfg.end_time) >= 6.0 - 1e-9
    # the level's time step (the one of the grid cases) and a restart write at the end
    assert cfg.dt == pytest.approx(C.CaseConfig('1003').dt, rel=1e-3)
    steps = round(cfg.end_time / cfg.dt)
    assert steps % C.checkpoint_interval(cfg) == 0
    assert cfg.n_steps_period // C.checkpoint_interval(cfg) >= cfg.checkpoints_per_period
    assert Q.output_stem(cfg).endswith(os.path.join('reference', 'maneuvers', name))
    # the pitch stays within the grid's range (|θ| ≤ θm + θ0 = 40°)
    t = np.linspace(0.0, cfg.end_time, 4001)
    assert np.max(np.abs(np.degrees(ramp.pitch(t)))) <= 40.0 + 1e-9
    assert np.max(np.abs(ramp.plunge(t))) <= 1.0 + 1e-12


def test_a_maneuver_shorter_than_its_change_is_refused_naming_periods():
    with pytest.raises(InvalidValue, match=r'^periods = 4 is invalid: allowed >= 5 for maneuver '
                                           r'k-down') as err:
        C.CaseConfig('k-down', periods=4)
    assert err.value.field == 'periods'
    with pytest.raises(InvalidValue, match='is a maneuver: use case_motion'):
        C.case_kinematics('k-down')
    with pytest.raises(InvalidValue, match=r"or a maneuver \['from-rest'"):
        C.case_motion('nope')


# --- the motion table --------------------------------------------------------------------------

@pytest.mark.parametrize('name', ['k-thm-down', 'from-rest', 'h0-down'])
def test_the_written_motion_table_is_the_maneuver(tmp_path, name):
    cfg = C.CaseConfig(name, 'S')
    C.write_case(cfg, str(tmp_path))
    with open(tmp_path / 'constant' / '6DoF.dat') as fh:
        t, d, r = C.parse_motion_table(fh.read())
    ramp = cfg.motion
    assert t[0] == 0.0 and t[-1] >= cfg.end_time and np.all(np.diff(t) > 0)
    np.testing.assert_allclose(d[:, 1], ramp.plunge(t), atol=1e-12)
    np.testing.assert_allclose(d[:, [0, 2]], 0.0, atol=0.0)
    np.testing.assert_allclose(r[:, 2], -np.degrees(ramp.pitch(t) - ramp.pitch(0.0)), atol=1e-10)
    # the mesh is written in the initial pose θ(0): trailing edge (point 0) there
    pts = _mesh_points(str(tmp_path))
    th0 = float(ramp.pitch(0.0))
    assert pts[0, :2] == pytest.approx([0.25 + 0.75 * math.cos(th0), -0.75 * math.sin(th0)],
                                       abs=1e-10)
    with open(tmp_path / 'system' / 'controlDict') as fh:
        cd = fh.read()
    end = float(re.search(r'^endTime\s+(\S+);', cd, re.M).group(1))
    every = int(re.search(r'^writeInterval\s+(\S+);', cd, re.M).group(1))
    assert end == pytest.approx(cfg.end_time, rel=1e-12)
    assert every == C.checkpoint_interval(cfg)


def test_a_table_motion_of_ones_own_is_written_and_kept_apart(tmp_path):
    """Any motion runs: a table (t, h, θ) makes the same OpenFOAM table, kept in studies/."""
    ramp = C.MANEUVERS['k-thm-down'].motion
    table = TableMotion.sample(ramp, np.linspace(0.0, 40.0, 8001))
    cfg = C.CaseConfig('my-table', 'S', periods=6, motion=table)
    assert cfg.period == pytest.approx(ramp.period) and cfg.end_time == 6 * ramp.period
    C.write_case(cfg, str(tmp_path))
    with open(tmp_path / 'constant' / '6DoF.dat') as fh:
        t, d, r = C.parse_motion_table(fh.read())
    assert t[-1] <= table.t_end
    np.testing.assert_allclose(d[:, 1], ramp.plunge(t), atol=1e-6)
    np.testing.assert_allclose(r[:, 2], -np.degrees(ramp.pitch(t) - ramp.pitch(0.0)), atol=1e-4)
    assert os.path.join('studies', 'S', 'my-table') in Q.output_stem(cfg)
    with pytest.raises(InvalidValue, match=r'^periods = 9 is invalid: allowed <= 8\.97'):
        C.CaseConfig('my-table', 'S', periods=9, motion=table)
    with pytest.raises(InvalidValue, match='^motion = str is invalid: allowed a motion'):
        C.CaseConfig('x', motion='sin')
    # a table that starts off zero: the table holds the pivot's displacement from its start
    shifted = TableMotion(table.t, table.h + 0.3, table.theta, table.period)
    _, d2, _ = C.motion_table(shifted, 10.0, 100)
    assert d2[0, 1] == 0.0
    np.testing.assert_allclose(d2[:, 1], C.motion_table(table, 10.0, 100)[1][:, 1], atol=1e-12)


def _read_points(path):
    with open(path) as fh:
        body = fh.read().split('}', 1)[1]
    body = '\n'.join(ln for ln in body.splitlines() if not ln.lstrip().startswith('//'))
    body = body.split('(', 1)[1]
    return np.array(body.replace('(', ' ').replace(')', ' ').split(), float).reshape(-1, 3)


def _mesh_points(case_dir):
    return _read_points(os.path.join(case_dir, 'constant', 'polyMesh', 'points'))


# --- post-processing ---------------------------------------------------------------------------

def test_maneuver_postprocessing_writes_time_domain_history_with_rates(tmp_path, monkeypatch):
    monkeypatch.setenv('NPAM_RUNS', str(tmp_path / 'runs'))
    monkeypatch.setattr(Q, 'reference_dir', lambda: str(tmp_path / 'ref'))
    cfg = C.CaseConfig('k-thm-down', span=0.1)
    ramp = cfg.motion
    cdir = Q.run_dir(cfg)
    n = round(cfg.end_time / cfg.dt)
    t = cfg.dt * np.arange(1, n + 1)
    fz = 0.5 + 0.5 * ramp.parameter('theta_m', t) + np.cos(ramp.phase(t))   # follows θm
    fx = -0.2 + 0.1 * np.sin(2 * ramp.phase(t))
    d = os.path.join(cdir, 'postProcessing', 'forces', '0')
    os.makedirs(d)
    with open(os.path.join(d, 'force.dat'), 'w') as fh:
        fh.write(_synthetic_force_dat(t, np.column_stack([fx, fz, 0 * t]) * cfg.span))
    os.makedirs(os.path.join(cdir, f'{t[-1]:.12g}'))
    assert Q.is_finished(cfg)
    csv = Q.postprocess_case(cfg)
    assert csv == str(tmp_path / 'ref' / 'maneuvers' / 'k-thm-down.csv')
    with open(csv) as fh:
        header = [ln for ln in fh.read().splitlines() if not ln.startswith('#')][0]
    assert header == 't_hat,fx_hat,fz_hat,h_hat,theta,h_dot,theta_dot'
    hist = read_force_history(csv)
    assert hist.kinematics is None                  # not a harmonic motion: no kinematic keys
    assert 'k 1.41 -> 1.10' in hist.metadata['maneuver']
    back = motion_from_metadata(hist.metadata)
    assert isinstance(back, Ramp)
    assert back.t_b == pytest.approx(ramp.t_b, rel=1e-15) and back.end.k == 1.10
    ts = hist.t_hat
    assert ts[-1] == pytest.approx(cfg.end_time)
    for col, want in (('h_hat', ramp.plunge(ts)), ('theta', ramp.pitch(ts)),
                      ('h_dot', ramp.plunge_rate(ts)), ('theta_dot', ramp.pitch_rate(ts)),
                      ('fz_hat', fz[np.rint(ts / cfg.dt).astype(int) - 1])):
        np.testing.assert_allclose(getattr(hist, col), want, rtol=5e-6, atol=1e-6, err_msg=col)
    # at least 240 samples in the shortest period (that of k = 1.41)
    assert np.max(np.diff(ts)) <= 2 * math.pi / 1.41 / 240 + 1e-9
    visc = read_force_history(str(tmp_path / 'ref' / 'maneuvers' / 'viscous' / 'k-thm-down.csv'))
    np.testing.assert_allclose(visc.fz_hat, 0.2 * hist.fz_hat, atol=1e-6)
    assert visc.h_dot is not None
    with open(str(tmp_path / 'ref' / 'maneuvers' / 'k-thm-down.json')) as fh:
        info = json.load(fh)
    assert info['periods'] == 6 and info['strokes_before'] == 2 and info['strokes_ramp'] == 2
    assert info['motion'] == motion_dict(ramp) and info['end_time'] == cfg.end_time
    # per-stroke means: the cos term averages out, θm is 10° before and 0° after the change
    mfz = np.array(info['mean_fz_per_stroke'])
    assert mfz.size == 6
    np.testing.assert_allclose(mfz[:2], 0.5 + 0.5 * math.radians(10.0), atol=2e-4)
    np.testing.assert_allclose(mfz[4:], 0.5, atol=2e-4)
    np.testing.assert_allclose(info['stroke_end_times'][3], ramp.t_b, rtol=1e-12)
    assert info['mesh_cells'] == 8960 and info['pivot_x_over_c'] == 0.25


@pytest.mark.slow
def test_the_queue_command_runs_maneuvers_by_name_and_resumes(tmp_path, monkeypatch, capsys):
    """``npam study cfd --cases maneuvers``: each maneuver is a case of the resumable queue."""
    monkeypatch.setenv('NPAM_RUNS', str(tmp_path / 'runs'))
    monkeypatch.setattr(Q, 'reference_dir', lambda: str(tmp_path / 'ref'))
    ran = []

    def fake_run(cfg, progress=True, position=0, report=None):
        ran.append(cfg.case)
        n = round(cfg.end_time / cfg.dt)
        t = cfg.dt * np.arange(1, n + 1)
        d = os.path.join(Q.run_dir(cfg), 'postProcessing', 'forces', '0')
        os.makedirs(d, exist_ok=True)
        with open(os.path.join(d, 'force.dat'), 'w') as fh:
            fh.write(_synthetic_force_dat(t, np.column_stack([0 * t + 0.1, 0 * t, 0 * t])))
        os.makedirs(os.path.join(Q.run_dir(cfg), f'{t[-1]:.12g}'))
        return 0.0
    monkeypatch.setattr(Q, 'run_case', fake_run)
    assert npam(['study', 'cfd', '--cases', 'maneuvers', '--no-progress']) == 0
    assert sorted(ran) == sorted(C.MANEUVERS)
    for name in C.MANEUVERS:
        assert os.path.isfile(tmp_path / 'ref' / 'maneuvers' / f'{name}.csv')
    ran.clear()
    assert npam(['study', 'cfd', '--cases', 'k-down', 'from-rest', '--no-progress']) == 0
    assert ran == []                                # finished: skipped
    out = capsys.readouterr().out
    assert '[sweep] skipped L0/k-down: result current' in out
    assert npam(['study', 'cfd', '--cases', 'k-down', '--force', '--no-progress']) == 0
    assert ran == [] and '[queue] finished L0/k-down' in capsys.readouterr().out
    assert npam(['study', 'cfd', '--cases', 'k-down', '--status']) == 0
    assert re.search(r'k-down\s+t=\s*31\.19\d/ 31\.19\d \(6\.15 periods\) FINISHED csv',
                     capsys.readouterr().out)


# --- the rate columns of the force-history format ----------------------------------------------

def test_the_rate_columns_round_trip_and_old_files_read_as_before(tmp_path):
    ramp = C.MANEUVERS['from-rest'].motion
    t = np.linspace(0.0, 20.0, 501)
    hist = ForceHistory(t, np.sin(t), np.cos(t), ramp.plunge(t), ramp.pitch(t),
                        metadata={'case': 'from-rest', 'motion': json.dumps(motion_dict(ramp))},
                        h_dot=ramp.plunge_rate(t), theta_dot=ramp.pitch_rate(t))
    path = tmp_path / 'f.csv'
    write_force_history(path, hist)
    back = read_force_history(path)
    for name in ('t_hat', 'fx_hat', 'fz_hat', 'h_hat', 'theta', 'h_dot', 'theta_dot'):
        assert np.array_equal(getattr(back, name), getattr(hist, name)), name
    assert back.m_hat is None and back.kinematics is None
    assert motion_from_metadata(back.metadata) == ramp
    # slicing keeps them; a file without them has none
    assert back.select(slice(3, 20)).h_dot.size == 17
    write_force_history(tmp_path / 'g.csv', ForceHistory(t, t, t, t, 0 * t))
    old = read_force_history(tmp_path / 'g.csv')
    assert old.h_dot is None and old.theta_dot is None
    # wrong length: one line naming the column
    with pytest.raises(ValueError, match=r'^h_dot has 3 samples: allowed 501'):
        ForceHistory(t, t, t, h_dot=np.zeros(3))
    with pytest.raises(ValueError, match=r"metadata motion = '\{oops' is invalid"):
        motion_from_metadata({'motion': '{oops'}, 'f.csv')
    assert motion_from_metadata({'k': '1.41', 'h0': '1', 'theta_m_deg': '10',
                                 'theta0_deg': '30', 'phi_deg': '90'}) == BASE


# --- a real pimpleFoam run of a ramp -----------------------------------------------------------

@pytest.mark.slow
@pytest.mark.openfoam
def test_pimplefoam_moves_the_mesh_as_the_ramp_says(tmp_path):
    """A ramp within the first steps (θm 10° → 0°, k and h0 changing): the mesh follows it.

    The trailing edge of the moved mesh sits at ``(x_p + 0.75 cos θ, h − 0.75 sin θ)`` of
    the ramp at every written time, mid-change included.
    """
    cfg0 = C.CaseConfig('1003', 'S')
    nsteps, every = 16, 4
    end = Setting.from_degrees(h0=0.6, k=1.10, theta_m_deg=0.0, theta0_deg=30.0, phi_deg=90.0)
    ramp = Ramp(BASE, end, 0.0, nsteps * cfg0.dt)
    # a fine table: the change lasts 16 steps, OpenFOAM interpolates between rows
    cfg = C.CaseConfig('ramp-smoke', 'S', periods=1, motion=ramp, table_per_period=50_000)
    assert cfg.dt == pytest.approx(cfg0.dt)
    cdir = str(tmp_path / 'case')
    C.write_case(cfg, cdir)
    path = os.path.join(cdir, 'system', 'controlDict')
    with open(path) as fh:
        cd = fh.read()
    cd = re.sub(r'^endTime\s+\S+;', f'endTime {nsteps * cfg.dt:.15g};', cd, flags=re.M)
    cd = re.sub(r'^writeInterval\s+\S+;', f'writeInterval {every};', cd, flags=re.M)
    cd = re.sub(r'^writeFormat\s+\S+;', 'writeFormat ascii;', cd, flags=re.M)
    cd = re.sub(r'^purgeWrite\s+\S+;', 'purgeWrite 0;', cd, flags=re.M)
    with open(path, 'w') as fh:
        fh.write(cd)
    env = dict(os.environ, WM_PROJECT_DIR=os.environ.get('WM_PROJECT_DIR',
                                                         '/usr/share/openfoam'))
    res = subprocess.run(['pimpleFoam', '-case', cdir], env=env, capture_output=True,
                         text=True, timeout=180)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    t, f = pp.read_run_forces(cdir)
    assert t.size == nsteps and np.all(np.isfinite(f))
    times = Q.time_dirs(cdir)
    assert len(times) == nsteps // every
    names = {float(n): n for n in os.listdir(cdir) if n[0].isdigit() and n != '0'}
    checked = 0
    for tw in times:
        moved = _read_points(os.path.join(cdir, names[tw], 'polyMesh', 'points'))
        th, h = float(ramp.pitch(tw)), float(ramp.plunge(tw))
        assert moved[0, :2] == pytest.approx([0.25 + 0.75 * math.cos(th),
                                              h - 0.75 * math.sin(th)], abs=1e-6)
        checked += 1
    assert checked == 4
    # mid-change the pitch differs from the unchanged motion's by over a degree
    tm = times[1]
    assert abs(math.degrees(ramp.pitch(tm) - BASE.pitch(tm))) > 1.0
