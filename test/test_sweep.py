"""Sweep files, the section and Re of a case, and the engine on synthetic runs (no OpenFOAM)."""

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from npam_ros.cfd import case as C
from npam_ros.cfd import engine as E
from npam_ros.cfd import queue as Q
from npam_ros.cfd.mesh import build_polymesh, cell_area_sums, cell_volumes, LEVELS
from npam_ros.cfd.sweep import design_points, load_sweep, PARAMS, sweep_from_dict, SweepError
from npam_ros.cli.main import main as npam
from npam_ros.core.section import naca_thickness, parse_section, section_name
from npam_ros.core.validation import InvalidValue
from npam_ros.io.force_history import read_force_history

ROOT = Path(__file__).resolve().parent.parent
SWEEPS = ROOT / 'sweeps'


def _write(tmp_path, text, name='s.yaml'):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


# --- the shipped sweep files ------------------------------------------------------------------

def test_the_database_sweep_is_the_shipped_database_case_for_case(monkeypatch):
    """Every run of sweeps/naca0012_re1000.yaml lands where the database has it, from the same
    run directory, so the same command regenerates it (and finds the runs already done)."""
    monkeypatch.setenv('NPAM_RUNS', '/runs')
    sweep = load_sweep(SWEEPS / 'naca0012_re1000.yaml')
    assert sweep.output == str(ROOT / 'npam_ros' / 'data' / 'reference')
    names = {c.name for c in sweep.by_kind('named')}
    assert set(C.CASES) <= names and set(C.OFF_GRID) <= names
    for case, stem in sweep.stems():
        ref = C.CaseConfig(case.name, case.cfg.level, case.cfg.periods)
        assert case.cfg.motion == ref.motion, case.name
        assert Q.run_dir(case.cfg) == Q.run_dir(ref) == f'/runs/{ref.level}/{case.name}'
        assert stem == Q.output_stem(ref), case.name
        assert Q.config_key(case.cfg) == Q.config_key(ref)
    rest = {c.name: c.cfg for c in sweep.by_kind('rest')}
    assert sorted(rest) == sorted(C.CALIBRATION)
    for name, cfg in rest.items():
        assert cfg.motion == C.case_kinematics(name) and cfg.periods == 4
    mesh = [(c.name, c.cfg.level) for c in sweep.by_kind('mesh-study')]
    assert mesh == [('1003', 'L1'), ('2000', 'L1')]


def test_a_grid_over_the_thesis_values_is_the_18_cases(tmp_path):
    path = _write(tmp_path, 'name: g\noutput: o\ngrid: {k: 1.41, h0: 1.0, theta0_deg: 30, '
                            'theta_m_deg: [0, 10, 20], phi_deg: [30, 50, 70, 90, 110, 130], '
                            "names: '{theta_m_deg:.0f}-{phi_deg:.0f}'}\n")
    sweep = load_sweep(path)
    assert len(sweep.cases) == 18 and sweep.cases[0].name == '0-30'
    motions = sorted((c.cfg.motion.theta_m, c.cfg.motion.phi) for c in sweep.cases)
    expect = sorted((C.case_kinematics(n).theta_m, C.case_kinematics(n).phi) for n in C.CASES)
    np.testing.assert_allclose(motions, expect, atol=1e-12)
    assert sweep.output == str(tmp_path / 'o') and sweep.run_group == 'g'


def test_the_second_wing_sweep(monkeypatch):
    monkeypatch.setenv('NPAM_RUNS', '/runs')
    sweep = load_sweep(SWEEPS / 'naca0009_re2000.yaml')
    assert (sweep.thickness, sweep.reynolds) == (0.09, 2000.0)
    flapping = sweep.by_kind('flapping')
    assert len(flapping) >= 8 + 1 and [c.name for c in sweep.by_kind('rest')] == ['steady-a0',
                                                                                  'steady-a5']
    for c in sweep.cases:
        assert c.cfg.thickness == 0.09 and c.cfg.reynolds == 2000.0 and c.cfg.nu == 5e-4
        assert Q.run_dir(c.cfg).startswith('/runs/naca0009-re2000/')
        assert c.cfg.run_name.endswith('_tc0.09_re2000')
    mesh = sweep.by_kind('mesh-study')
    assert [(c.name, c.cfg.level, c.subdir) for c in mesh] == [('r1003', 'L1', 'studies/L1')]
    base = next(c for c in flapping if c.name == 'r1003')
    assert mesh[0].cfg.motion == base.cfg.motion == C.case_kinematics('1003')


def test_designs_fill_the_ranges_reproducibly():
    ranges = {'k': (0.8, 1.41), 'h0': (0.5, 1.0), 'theta0_deg': (20.0, 30.0),
              'theta_m_deg': (0.0, 20.0), 'phi_deg': (30.0, 130.0)}
    for method in ('lhs', 'sobol', 'halton'):
        pts = design_points(method, 8, 19, ranges)
        assert pts == design_points(method, 8, 19, ranges)
        assert pts != design_points(method, 8, 20, ranges)
        for p in PARAMS:
            v = np.array([q[p] for q in pts])
            assert np.all(v >= ranges[p][0] - 1e-9) and np.all(v <= ranges[p][1] + 1e-9)
    lhs = design_points('lhs', 8, 19, ranges)
    for p in PARAMS:               # Latin hypercube: one point in each eighth of every range
        lo, hi = ranges[p]
        strata = np.floor((np.array([q[p] for q in lhs]) - lo) / (hi - lo) * 8 - 1e-9)
        assert sorted(np.clip(strata, 0, 7).astype(int)) == list(range(8)), p
    held = dict(ranges, k=(1.41, 1.41))
    assert {q['k'] for q in design_points('lhs', 5, 1, held)} == {1.41}


# --- bad sweep files: one line naming the field -----------------------------------------------

GOOD = {'name': 's', 'output': 'o',
        'cases': [{'name': 'a', 'k': 1.41, 'h0': 1.0, 'theta0_deg': 30, 'theta_m_deg': 10,
                   'phi_deg': 90}]}


def _bad(**change):
    doc = json.loads(json.dumps(GOOD))
    for key, value in change.items():
        node, *path = key.split('__')
        if path:
            target = doc[node]
            for p in path[:-1]:
                target = target[int(p)] if p.isdigit() else target[p]
            last = path[-1]
            if value is KeyError:
                del target[int(last) if last.isdigit() else last]
            else:
                target[int(last) if last.isdigit() else last] = value
        elif value is KeyError:
            del doc[node]
        else:
            doc[node] = value
    return doc


@pytest.mark.parametrize('doc, field, allowed', [
    (_bad(nmae='x'), 'nmae', 'not a key of a sweep file'),
    (_bad(name=KeyError), 'name', 'is missing'),
    (_bad(name='a b'), 'name', 'allowed letters, digits'),
    (_bad(section='NACA 2412'), 'section', "allowed a symmetric NACA 4-digit name"),
    (_bad(section='NACA 0050'), 'section', 'allowed [0.04, 0.3]'),
    (_bad(reynolds=0), 'reynolds', 'allowed a number in [10, 100000]'),
    (_bad(mesh='L9'), 'mesh', 'allowed S, L0, L1, L2'),
    (_bad(periods=-1), 'periods', 'allowed a number in (0, 1000]'),
    (_bad(periods=1.0001), 'periods', 'whole number of time steps'),
    (_bad(pivot='front'), 'pivot', 'allowed a number in [0, 1]'),
    (_bad(samples=1.5), 'samples', 'allowed an integer'),
    (_bad(cases__0__k=KeyError), 'cases[0].k', 'is missing'),
    (_bad(cases__0__phi_deg='x'), 'cases[0].phi_deg', 'allowed a number'),
    (_bad(cases__0__k=-1), 'cases[0].k', 'allowed a number in (0.05, 10]'),
    (_bad(cases__0__theta0_deg=95), 'cases[0].theta0_deg', 'allowed a number in [0, 80]'),
    (_bad(cases=[GOOD['cases'][0], GOOD['cases'][0]]), 'cases[1]', 'already used'),
    (_bad(cases=[]), 'cases', 'at least 1 item'),
    (_bad(cases=KeyError), 'cases', 'allowed at least one of cases, grid, design'),
    (_bad(design={'n': 4, 'method': 'grid', 'ranges': {}}), 'design.method',
     'allowed lhs, sobol, halton'),
    (_bad(design={'n': 4, 'ranges': {p: [0.9, 1] for p in PARAMS} | {'k': [2, 1]}}),
     'design.ranges.k', 'low <= high'),
    (_bad(design={'n': 4, 'ranges': {'k': [1, 2]}}), 'design.ranges.h0', 'is missing'),
    (_bad(design={'n': 0, 'ranges': {p: [0.9, 1] for p in PARAMS}}), 'design.n',
     'allowed an integer in [1, 10000]'),
    (_bad(rest={'incidences_deg': [0, 'five']}), 'rest.incidences_deg[1]', 'allowed a number'),
    (_bad(named=['1003', '9999']), 'named[1]', 'allowed a catalogue name'),
    (_bad(mesh_study={'levels': ['L1'], 'cases': ['zz']}), 'mesh_study.cases[0]',
     'allowed a case of this sweep'),
    (_bad(grid={'k': 1, 'h0': 1, 'theta0_deg': 1, 'theta_m_deg': 1, 'phi_deg': 1,
                'names': '{nope}'}), 'grid.names', 'allowed a format'),
])
def test_a_bad_sweep_file_is_one_line_naming_the_field(doc, field, allowed):
    with pytest.raises(SweepError) as err:
        sweep_from_dict(doc, 'bad.yaml')
    msg = str(err.value)
    assert '\n' not in msg and msg.startswith(f'sweep file bad.yaml: {field} ')
    assert allowed in msg and err.value.field == field


def test_the_command_says_a_bad_file_in_one_line(tmp_path, capsys):
    assert npam(['sweep', _write(tmp_path, 'name: s\noutput: o\nreynolds: -3\ncases: []\n')]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1
    assert err.startswith('npam: error: sweep file ') and 'reynolds = -3' in err
    assert npam(['sweep', _write(tmp_path, 'name: [s\n', 'y.yaml')]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'not YAML (line 2' in err
    assert npam(['sweep', str(tmp_path / 'missing.yaml')]) == 2
    assert 'No such file' in capsys.readouterr().err


# --- the section and the Reynolds number of a case --------------------------------------------

def test_sections_by_name_and_by_thickness():
    assert parse_section('s', 'NACA 0009') == parse_section('s', 'naca0009') == 0.09
    assert parse_section('s', '0012') == parse_section('s', 0.12) == 0.12
    assert section_name(0.09) == 'NACA 0009' and section_name(0.105).endswith('t/c = 0.105')
    for bad in ('NACA 2412', 'NACA 0002', 'clark-y', True, 0.5):
        with pytest.raises(InvalidValue):
            parse_section('section', bad)


@pytest.mark.parametrize('tc', [0.04, 0.09, 0.12, 0.21, 0.30])
def test_the_mesh_of_any_symmetric_naca_section_is_valid_and_on_the_section(tc):
    mesh = build_polymesh(LEVELS['S'], thickness=tc)
    assert cell_volumes(mesh).min() > 0 and np.abs(cell_area_sums(mesh)).max() < 1e-12
    n = LEVELS['S'].n_around
    wall = mesh.points[:n]
    np.testing.assert_allclose(np.abs(wall[:, 1]), naca_thickness(wall[:, 0], tc), atol=1e-12)
    assert np.max(np.abs(wall[:, 1])) == pytest.approx(tc / 2, rel=0.02)


def test_the_default_section_is_the_database_mesh_unchanged():
    a = build_polymesh(LEVELS['S'], theta_init=0.3)
    b = build_polymesh(LEVELS['S'], theta_init=0.3, thickness=0.12)
    np.testing.assert_array_equal(a.points, b.points)


def test_the_case_writes_nu_from_re_and_names_the_wing(tmp_path, monkeypatch):
    monkeypatch.setenv('NPAM_RUNS', str(tmp_path / 'runs'))
    cfg = C.CaseConfig('1003', 'S', periods=1, thickness=0.09, reynolds=2000, group='w')
    assert cfg.run_name == '1003_tc0.09_re2000' and cfg.nu == 5e-4
    assert Q.run_dir(cfg) == str(tmp_path / 'runs' / 'w' / 'S' / '1003_tc0.09_re2000')
    C.write_case(cfg, str(tmp_path / 'c'))
    assert 'nu              0.0005;' in (tmp_path / 'c/constant/transportProperties').read_text()
    base = C.CaseConfig('1003', 'S', periods=1)
    C.write_case(base, str(tmp_path / 'd'))
    assert 'nu              0.001;' in (tmp_path / 'd/constant/transportProperties').read_text()
    assert Q.config_key(cfg) != Q.config_key(base)
    with pytest.raises(InvalidValue, match=r'reynolds \(chord Reynolds number\) = 5 is invalid'):
        C.CaseConfig('1003', reynolds=5)
    with pytest.raises(InvalidValue, match=r'thickness \(t/c of the section\) = 0.5'):
        C.CaseConfig('1003', thickness=0.5)


def _synthetic_run(cfg):
    """A finished run directory: force.dat to the end time and a last time directory."""
    cdir = Q.run_dir(cfg)
    n = int(round(cfg.end_time / cfg.dt))
    t = cfg.dt * np.arange(1, n + 1)
    f = np.column_stack([np.sin(1.41 * t), 1.0 + np.cos(1.41 * t), 0 * t]) * cfg.span
    d = os.path.join(cdir, 'postProcessing', 'forces', '0')
    os.makedirs(d)
    rows = [f'{ti:.12g} (({a:.8g} {b:.8g} {c:.8g}) ({0.8 * a:.8g} {0.8 * b:.8g} 0) (0 0 0))'
            for ti, (a, b, c) in zip(t, f)]
    Path(d, 'force.dat').write_text('# Time forces\n' + '\n'.join(rows) + '\n')
    os.makedirs(os.path.join(cdir, f'{t[-1]:.12g}'))


@pytest.mark.slow
def test_the_engine_writes_results_into_the_output_and_skips_them_next_time(
        tmp_path, monkeypatch, capsys):
    """Two synthetic finished cases through `npam sweep` (workers as threads): CSV, viscous part
    and provenance (section, Re, key) in the sweep's output; a second run skips them."""
    monkeypatch.setenv('NPAM_RUNS', str(tmp_path / 'runs'))
    path = _write(tmp_path, 'name: w\noutput: out\nsection: NACA 0009\nreynolds: 2000\n'
                            'mesh: L0\nperiods: 2\nrest: {incidences_deg: [0]}\ncases:\n'
                            '  - {name: a, k: 1.41, h0: 1, theta0_deg: 30, theta_m_deg: 10, '
                            'phi_deg: 90}\n')
    sweep = load_sweep(path)
    for c in sweep.cases:
        _synthetic_run(c.cfg)
    ran = []
    monkeypatch.setattr(Q, 'run_case', lambda *a, **k: ran.append(a))
    assert npam(['sweep', path, '--threads', '--workers', '2', '--no-progress',
                 '--dashboard', ':0']) == 0
    assert ran == []
    hist = read_force_history(str(tmp_path / 'out' / 'a.csv'))
    assert 'NACA 0009, Re 2000' in hist.metadata['source']
    assert (tmp_path / 'out' / 'viscous' / 'a.csv').is_file()
    assert (tmp_path / 'out' / 'calibration' / 'steady-a0.csv').is_file()
    info = json.loads((tmp_path / 'out' / 'a.json').read_text())
    assert (info['section'], info['reynolds'], info['thickness']) == ('NACA 0009', 2000.0, 0.09)
    assert info['config_key'] == Q.config_key(sweep.cases[0].cfg)
    assert Q.result_is_current(sweep.cases[0].cfg, str(tmp_path / 'out' / 'a'))
    longer = C.CaseConfig('a', 'L0', 3, motion=sweep.cases[0].cfg.motion, thickness=0.09,
                          reynolds=2000, group='w')
    assert not Q.result_is_current(longer, str(tmp_path / 'out' / 'a'))
    stamps = {f: f.stat().st_mtime_ns for f in (tmp_path / 'out').rglob('*.*')}
    capsys.readouterr()
    assert npam(['sweep', path, '--threads', '--no-progress']) == 0     # all current: no cluster
    assert 'every result is current (2 skipped)' in capsys.readouterr().out
    assert {f: f.stat().st_mtime_ns for f in (tmp_path / 'out').rglob('*.*')} == stamps


def test_a_task_returns_its_files_and_the_client_writes_them(tmp_path, monkeypatch):
    monkeypatch.setenv('NPAM_RUNS', str(tmp_path / 'runs'))
    cfg = C.CaseConfig('0002', 'L0', periods=2, group='g')
    _synthetic_run(cfg)
    res = E.case_task(cfg)
    assert res['status'] == 'finished' and set(res['files']) == {'.csv', '.json', 'viscous'}
    paths = E.write_result(str(tmp_path / 'o' / 'x'), res['files'])
    rel = sorted(os.path.relpath(p, tmp_path / 'o') for p in paths)
    assert rel == ['viscous/x.csv', 'x.csv', 'x.json']
    assert 'task on' in Path(Q.run_dir(cfg), 'sweep.log').read_text()
    assert math.isclose(json.loads(res['files']['.json'])['nu'], 1e-3)


def test_the_slurm_configuration_of_the_docs_makes_one_worker_per_core_job_script():
    """The dask-jobqueue configuration docs/cfd.md shows: each Slurm job (a node) runs 32
    single-threaded workers with the sweep's scratch directory in its environment."""
    import dask
    from dask_jobqueue import SLURMCluster
    conf = {'jobqueue.slurm.cores': 32, 'jobqueue.slurm.processes': 32,
            'jobqueue.slurm.memory': '64GB', 'jobqueue.slurm.walltime': '08:00:00',
            'jobqueue.slurm.queue': 'compute',
            'jobqueue.slurm.job-script-prologue': ['export NPAM_RUNS=/scratch/u/npam_runs']}
    with dask.config.set(conf):
        with SLURMCluster(scheduler_options={'dashboard_address': ':0'}) as cluster:
            script = cluster.job_script()
    assert '#SBATCH -p compute' in script and '#SBATCH -t 08:00:00' in script
    assert 'export NPAM_RUNS=/scratch/u/npam_runs' in script
    assert '--nworkers 32' in script and '--nthreads 1' in script


def test_the_engine_s_clusters_run_quiet_and_leave_the_configuration_as_it_was(monkeypatch):
    """The workers of the cluster the engine starts have Dask's profiler, GIL monitor and fast
    ticks off (they take CPU from the solver beside them); a Slurm job script exports the same
    settings after the user's prologue; the caller's configuration is unchanged afterwards."""
    import dask
    import dask_jobqueue
    from dask_jobqueue import SLURMCluster

    def worker_config():
        import dask as d
        return {k: d.config.get(k) for k in E.QUIET_CONFIG}

    before = {k: dask.config.get(k) for k in E.QUIET_CONFIG}
    assert before['distributed.worker.profile.enabled'] is True      # Dask's default

    def solver_env():
        return os.environ.get('MALLOC_TRIM_THRESHOLD_'), Q.solver_environment(os.environ)

    with E.open_client(1, dashboard=':0') as client:
        on_worker = list(client.run(worker_config).values())
        (trim, solver), = client.run(solver_env).values()
    assert on_worker == [E.QUIET_CONFIG]
    assert trim == '65536'                     # the nanny's, which pimpleFoam must not inherit
    assert 'MALLOC_TRIM_THRESHOLD_' not in solver and solver['WM_PROJECT_DIR']
    assert {k: dask.config.get(k) for k in E.QUIET_CONFIG} == before
    env = E.quiet_environment()
    assert env['DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED'] == 'False'
    assert env['DASK_DISTRIBUTED__ADMIN__TICK__INTERVAL'] == '1s'
    with dask.config.set({'distributed.worker.profile.enabled': True}):
        read = dask.config.collect(paths=[], env=env)  # what a worker makes of its environment
    assert read['distributed']['worker']['profile']['enabled'] is False
    conf = {'jobqueue.slurm.cores': 2, 'jobqueue.slurm.memory': '4GB',
            'jobqueue.slurm.job-script-prologue': ['export NPAM_RUNS=/scratch/npam_runs']}
    seen = {}

    class Probe(SLURMCluster):
        def __init__(self, **kw):
            super().__init__(scheduler_options={'dashboard_address': ':0'}, **kw)
            seen['script'] = self.job_script()

        def scale(self, *a, **kw):
            pass

    monkeypatch.setattr(dask_jobqueue, 'SLURMCluster', Probe)
    with dask.config.set(conf):
        with E.open_client(slurm_jobs=1, dashboard=':0'):
            pass
    script = seen['script']
    assert script.index('export NPAM_RUNS=/scratch/npam_runs') < script.index(
        'export DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False')
