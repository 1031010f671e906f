"""Models against maneuvers sample by sample in time (npam_ros.analysis.maneuvers)."""

import math
from pathlib import Path

import numpy as np
import pytest

from npam_ros.analysis import maneuvers as M
from npam_ros.core.motion import motion_dict, Ramp, Setting
from npam_ros.core.resources import REFERENCE_DIR
from npam_ros.estimator import EstimatorConfig
from npam_ros.estimator.parameters import SPECS
from npam_ros.io.force_history import ForceHistory, motion_from_metadata, read_force_history

RAMP = Ramp(Setting.from_degrees(1.0, 1.41, 10, 30, 90), Setting.from_degrees(1.0, 1.10, 10,
                                                                              30, 90),
            8.9, 18.9)


def _reference(model: ForceHistory) -> ForceHistory:
    import json
    return ForceHistory(model.t_hat, model.fx_hat, model.fz_hat,
                        metadata={'motion': json.dumps(motion_dict(RAMP))})


def test_a_model_against_itself_scores_zero_and_strokes_follow_the_reversals():
    """The estimator's own output as the reference: ε = 0 overall and per stroke; the
    strokes end at the plunge reversals and are labelled before / during / after."""
    cfg = EstimatorConfig(update_worker='inline', model='extended')
    first = M.onboard_history(_reference(ForceHistory(np.linspace(0, 30, 400), np.zeros(400),
                                                      np.zeros(400))), cfg)
    ref = _reference(first)
    r = M.score_maneuver(first, ref)
    assert r['ct'].eps_avg == 0.0 and r['cz'].eps_max == 0.0
    assert math.isnan(r['during_over_after']['ct'])      # 0 / 0: no ratio, not an error
    phases = [s.phase for s in r['strokes']]
    assert phases[0] == 'before' and 'during' in phases and phases[-1] == 'after'
    assert phases == sorted(phases, key=['before', 'during', 'after'].index)
    # one stroke per π of the ramp's phase ψ(t̂) after the first period (the first and
    # last may be cut short by the window)
    t0 = RAMP.period
    psi = RAMP.phase(np.array([t0, first.t_hat[-1]]))
    assert abs(len(r['strokes']) - (psi[1] - psi[0]) / math.pi) <= 1.5
    for s in r['strokes']:        # each stroke moves the way its label says, mid-stroke
        mid = float(RAMP.plunge_rate(np.array([0.5 * (s.t_start + s.t_end)]))[0])
        assert np.sign(mid) == (1 if s.direction == 'up' else -1), s


@pytest.mark.slow
def test_the_marched_vortex_model_meets_the_goals_on_a_frequency_ramp():
    """k 1.41 → 1.10 (OpenFOAM L0): the time-marched vortex path onboard has ε_avg ≤ 0.30
    (Ct) and ≤ 0.70 (Cz) after the first period, and its strokes during the change are no
    worse than 1.3 × those after it (measured 0.145 / 0.371, 1.06 / 1.10)."""
    path = REFERENCE_DIR / 'maneuvers' / 'k-down.csv'
    ref = read_force_history(path)
    cfg = EstimatorConfig(update_worker='inline', model='vortex', vortex_path='march')
    r = M.score_maneuver(M.onboard_history(ref, cfg), ref)
    assert r['ct'].eps_avg <= 0.30 and r['cz'].eps_avg <= 0.70
    assert r['during_over_after']['ct'] <= 1.3 and r['during_over_after']['cz'] <= 1.3


def _stats(v):
    from npam_ros.analysis.statistics import ErrorStats
    return ErrorStats(v, 2 * v, v / 2, 10)


def test_goal_lines_pick_the_best_model_and_judge_every_goal():
    """Best = lowest ε_avg Ct/0.30 + Cz/0.70; "met" only when all four figures are within."""
    from types import SimpleNamespace as NS
    pairs = (('before', 0.5), ('during', 0.4), ('during', 0.2), ('after', 0.1))
    strokes = [NS(phase=p, cz=_stats(v)) for p, v in pairs]
    res = {'m1': {'a': {'ct': _stats(0.20), 'cz': _stats(0.60), 'strokes': [],
                        'during_over_after': {'ct': 1.1, 'cz': 1.2}},
                  'b': {'ct': _stats(0.35), 'cz': _stats(0.20), 'strokes': strokes,
                        'during_over_after': {'ct': 0.9, 'cz': 0.9}}},
           'm2': {'a': {'ct': _stats(0.10), 'cz': _stats(0.30), 'strokes': [],
                        'during_over_after': {'ct': 1.31, 'cz': 1.0}}}}
    lines = M.goal_lines(res)
    rows = [ln for ln in lines if ln.startswith(('| m1 ', '| m2 '))]
    # m1: a scores 0.20/0.3 + 0.6/0.7 = 1.524, b 0.35/0.3 + 0.2/0.7 = 1.452 → b, Ct 0.35 > 0.30
    # during 0.3 over the mean of before 0.5 and after 0.1
    assert rows[0] == ('| m1 | b | 0.350 | 0.200 | 0.90, 0.90 | **no** | 0.500 / 0.300 / 0.100 '
                       '| 1.00 |')
    assert rows[1] == '| m2 | a | 0.100 | 0.300 | 1.31, 1.00 | **no** | – / – / – | – |'  # > 1.3
    res['m2']['a']['during_over_after']['ct'] = 1.3
    rows = [ln for ln in M.goal_lines(res) if ln.startswith('| m2 ')]
    assert rows[0].endswith('| yes | – / – / – | – |')
    strokes[0].cz = _stats(0.9)                      # before 0.9: (0.9 + 0.1) / 2 = 0.5
    assert M.during_over_ends(strokes) == pytest.approx(0.6)


def test_periodic_section_names_the_better_path_and_the_default():
    from types import SimpleNamespace as NS

    def case(ct, cz):
        return NS(ct=_stats(ct), cz=_stats(cz), cm=None)
    results = {'table': {'grid': ['0', '1'], 'offgrid': ['x'], '0': case(0.3, 0.5),
                         '1': case(0.3, 0.7), 'x': case(0.2, 0.3)},
               'march': {'grid': ['0', '1'], 'offgrid': ['x'], '0': case(0.2, 0.4),
                         '1': case(0.4, 0.6), 'x': case(0.1, 0.2)}}
    assert SPECS['vortex_path'].default == 'march'
    text = '\n'.join(M.periodic_section(results))
    assert '| table | 0.300 | 0.600 | nan | 0.200 | 0.300 |' in text
    assert '| march (default) | 0.300 | 0.500 | nan | 0.100 | 0.200 |' in text
    assert 'Lower on periodic motion' in text and '**march**; the shipped default is ' \
        '**march** — the default is the better path here too.' in text
    swapped = {'table': results['march'], 'march': results['table']}
    assert '**table**; the shipped default is **march** — the default is not the better ' \
        'path here.' in '\n'.join(M.periodic_section(swapped))
    # the model itself is listed, never chosen: better than both, the march still wins
    results[M.MODEL_ROW] = {'grid': ['0', '1'], 'offgrid': ['x'], '0': case(0.1, 0.1),
                            '1': case(0.1, 0.1), 'x': case(0.1, 0.1)}
    text = '\n'.join(M.periodic_section(results))
    assert '| `simulate`: the model itself, its last period (not onboard) | 0.100 | 0.100 | ' \
        'nan | 0.100 | 0.100 |' in text
    assert '**march**; the shipped default is **march**' in text
    import json
    from npam_ros.models.constants import DEFAULT_VORTEX
    sc = json.loads(Path(DEFAULT_VORTEX).read_text(encoding='utf-8'))['provenance']['scores']
    assert f'averaged (`npam study vortex`: {sc["in_sample_ct"]:.3f} / ' \
        f'{sc["in_sample_cz"]:.3f} on the 18 cases)' in text


def test_the_offline_model_is_the_first_settings_periodic_model_until_the_change():
    """``offline_vortex_history``: the vortex model over the whole ramp, known in advance.

    Before the ramp starts (t̂_a = 8.9) the motion is the first setting's, so the
    run is the periodic model of that setting step for step (the central
    difference looks one step ahead, so up to two steps before t̂_a); after the
    change it follows the new motion, far from the first setting's model; it
    covers the reference's whole time.
    """
    from dataclasses import replace
    from npam_ros.models.constants import load_vortex
    from npam_ros.models.vortex import simulate
    ref = _reference(ForceHistory(np.linspace(0, 30, 400), np.zeros(400), np.zeros(400)))
    off = M.offline_vortex_history(ref)
    assert off.t_hat[0] == 0.0 and off.t_hat[-1] >= 30.0
    prm = load_vortex()
    per = simulate(RAMP.start.kinematics(), replace(prm, periods=3), 0.25)
    dt = RAMP.start.kinematics().period / prm.steps_per_period
    n = int(np.searchsorted(per.t, RAMP.t_a - 2 * dt))
    assert n >= 2 * prm.steps_per_period - 2          # two periods before the change
    np.testing.assert_allclose(off.t_hat[:n], per.t[:n], rtol=0, atol=1e-12)
    np.testing.assert_allclose(off.fx_hat[:n], per.fx[:n], rtol=0, atol=1e-9)
    np.testing.assert_allclose(off.fz_hat[:n], per.fz[:n], rtol=0, atol=1e-9)
    # after the change (k 1.41 -> 1.10) the force is the new motion's: the first
    # setting's period no longer repeats in it
    late = (off.t_hat > RAMP.t_b + 2.0) & (off.t_hat < RAMP.t_b + 2.0 + per.t[-1] - 3 * dt)
    first = np.interp(off.t_hat[late] - RAMP.t_b - 2.0, per.t, per.fz)
    assert np.abs(off.fz_hat[late] - first).mean() > 0.05


def test_the_report_puts_the_offline_model_beside_the_marched_path(tmp_path):
    """``write_report`` with the offline model: one row per maneuver, the scores of
    ``score_maneuver(offline_vortex_history(ref), ref)`` and the onboard ratio beside."""
    ref_path = REFERENCE_DIR / 'maneuvers' / 'k-thm-fast.csv'
    (tmp_path / 'refs').mkdir()
    (tmp_path / 'refs' / 'k-thm-fast.csv').write_text(ref_path.read_text())
    models = (('vortex, time-marched', {'model': 'vortex', 'vortex_path': 'march'}),)
    res = M.write_report(tmp_path / 'refs', tmp_path / 'm.md', tmp_path / 'img', models=models)
    ref = read_force_history(ref_path)
    own = M.score_maneuver(M.offline_vortex_history(ref), ref)
    text = (tmp_path / 'm.md').read_text()
    assert f'## The {M.OFFLINE_LABEL} (not onboard)' in text
    row = next(x for x in text.splitlines() if x.startswith('| k-thm-fast |')
               and x.count('|') == 7).split('|')
    assert float(row[2]) == pytest.approx(own['ct'].eps_avg, abs=5e-4)
    assert float(row[3]) == pytest.approx(own['cz'].eps_avg, abs=5e-4)
    da = res['k-thm-fast']['vortex, time-marched']['during_over_after']
    assert row[6].strip() == f'{da["ct"]:.2f}, {da["cz"]:.2f}'


def _window_result(ct, cz, off=(0.2, 0.6), man=((0.1, 0.3, 1.0, 1.2),)):
    """march_scores-shaped result: the grid cases score (ct, cz), the off-grid run ``off``."""
    from types import SimpleNamespace as NS
    per = {'grid': ['0', '1'], 'offgrid': ['x'],
           '0': NS(ct=_stats(ct), cz=_stats(cz), cm=None),
           '1': NS(ct=_stats(ct), cz=_stats(cz), cm=None),
           'x': NS(ct=_stats(off[0]), cz=_stats(off[1]), cm=None)}
    maneuvers = {f'm{i}': {'ct': _stats(a), 'cz': M.ErrorStats(b, c, b / 2, 10),
                           'during_over_after': {'ct': 1.0, 'cz': d}}
                 for i, (a, b, c, d) in enumerate(man)}
    return {'periodic': per, 'maneuvers': maneuvers}


def test_window_section_scores_each_window_and_names_the_rules_pick():
    """The rule: lowest Ct/0.30 + Cz/0.70 on the grid, ties within 0.01 go to the shortest."""
    shipped = SPECS['march_window'].default
    scores = {1: _window_result(0.3, 0.7),                        # 2.000
              shipped: _window_result(0.27, 0.49),                # 0.900 + 0.700 = 1.600
              shipped + 2: _window_result(0.27, 0.486,            # 1.594: within 0.01
                                          man=((0.1, 0.3, 1.0, 1.2), (0.2, 0.5, 2.0, 1.6)))}
    text = '\n'.join(M.march_section(scores))
    assert '| 1 | 0.300 / 0.700 | 2.000 | 0.200 / 0.600 | 0.100 / 0.300 | 1.000 | 1.20 |' in text
    assert f'| {shipped} (shipped) | 0.270 / 0.490 | 1.600 |' in text
    assert f'| {shipped + 2} | 0.270 / 0.486 | 1.594 | 0.200 / 0.600 | 0.150 / 0.400 | ' \
        '1.500 | 1.60 |' in text
    assert f'picks **{shipped}**; the shipped `march_window` is **{shipped}**.' in text
    scores[shipped + 2] = _window_result(0.25, 0.45)               # 1.476: lower by 0.12
    assert f'picks **{shipped + 2}**; the shipped `march_window` is **{shipped}** — the ' \
        'shipped window is not the pick here.' in '\n'.join(M.march_section(scores))


def test_march_scores_runs_every_path_with_its_window(monkeypatch, tmp_path):
    """Each window reaches the periodic runs and every maneuver's estimator configuration."""
    import shutil
    for ext in ('csv', 'json'):
        shutil.copy(REFERENCE_DIR / 'maneuvers' / f'k-down.{ext}', tmp_path)
    seen = []

    def periodic(paths, progress, with_model, values):
        seen.append(('periodic', tuple(paths), with_model, values['march_window']))
        return {'march': {'grid': [], 'offgrid': []}}

    def onboard(ref, base, models):
        seen.append(('maneuver', ref.metadata['maneuver'], base.march_window,
                     models[0][1]['vortex_path']))
        return {'march': 'scored'}

    monkeypatch.setattr(M, 'periodic_paths', periodic)
    monkeypatch.setattr(M, 'compare_onboard', onboard)
    out = M.march_scores([1, 5], tmp_path, progress=False)
    name = read_force_history(tmp_path / 'k-down.csv').metadata['maneuver']
    assert seen == [('periodic', ('march',), False, 1), ('maneuver', name, 1, 'march'),
                    ('periodic', ('march',), False, 5), ('maneuver', name, 5, 'march')]
    assert out[5]['maneuvers'] == {'k-down': 'scored'}


def test_march_section_of_the_same_phase_average_names_its_pick():
    """The same rule for march_periods: ties go to the fewest periods."""
    shipped = SPECS['march_periods'].default
    scores = {1: _window_result(0.3, 0.7), shipped: _window_result(0.26, 0.42),
              shipped + 1: _window_result(0.26, 0.415)}                 # within 0.01
    text = '\n'.join(M.march_section(scores, 'march_periods'))
    assert text.startswith("## The marched path's same-phase average")
    assert f'| {shipped} (shipped) | 0.260 / 0.420 | 1.467 |' in text
    assert f'values within 0.01 of it tied, the fewest periods) picks **{shipped}**; the ' \
        f'shipped `march_periods` is **{shipped}**.' in text


def test_march_scores_sets_the_swept_parameter(monkeypatch, tmp_path):
    """march_periods reaches the periodic runs and the maneuvers' configuration."""
    import shutil
    for ext in ('csv', 'json'):
        shutil.copy(REFERENCE_DIR / 'maneuvers' / f'k-down.{ext}', tmp_path)
    seen = []
    monkeypatch.setattr(M, 'periodic_paths', lambda paths, progress, with_model, values: (
        seen.append(values) or {'march': {'grid': [], 'offgrid': []}}))
    monkeypatch.setattr(M, 'compare_onboard', lambda ref, base, models: (
        seen.append(base.march_periods) or {'march': 'scored'}))
    M.march_scores([2, 3], tmp_path, progress=False, name='march_periods')
    assert seen == [{'march_periods': 2}, 2, {'march_periods': 3}, 3]


def test_study_maneuvers_refuses_a_window_out_of_range(capsys, tmp_path):
    from npam_ros.cli.main import main
    for bad in ('0', '3,x', '21'):
        code = main(['study', 'maneuvers', '--out', str(tmp_path / 'r.md'), '--img',
                     str(tmp_path), '--no-periodic', '--march-windows', bad])
        err = capsys.readouterr().err
        assert code == 2 and err.count('\n') == 1, err
        assert f"--march-windows = '{bad}' is invalid: allowed comma-separated integers 1 " \
            'to 20 (steps)' in err
    code = main(['study', 'maneuvers', '--out', str(tmp_path / 'r.md'), '--img',
                 str(tmp_path), '--no-periodic', '--march-periods', '9'])
    err = capsys.readouterr().err
    assert code == 2 and "--march-periods = '9' is invalid: allowed comma-separated " \
        'integers 1 to 8 (periods)' in err
    code = main(['study', 'maneuvers', '--out', str(tmp_path / 'r.md'), '--img',
                 str(tmp_path), '--no-periodic', '--samples-per-period', '33,4'])
    err = capsys.readouterr().err
    assert code == 2 and "--samples-per-period = '33,4' is invalid: allowed comma-separated " \
        'integers 8 to 100000 (samples)' in err
    assert not (tmp_path / 'r.md').exists()


def test_sparse_section_lists_each_sample_count_with_the_1_khz_row_first():
    """Rows in order of samples a period, the 1 kHz periodic row on top, means over the
    grid and the off-grid cases, the equivalent flapping frequency at 1 kHz."""
    from types import SimpleNamespace as NS

    def res(ct, cz):
        case = NS(ct=_stats(ct), cz=_stats(cz), cm=None)
        return {'grid': ['0'], 'offgrid': ['x'], '0': case, 'x': NS(ct=_stats(ct / 2),
                                                                    cz=_stats(cz / 2),
                                                                    cm=None)}
    text = M.sparse_section({17: res(0.4, 0.8), 33: res(0.3, 0.6), 0: res(0.2, 0.4)})
    rows = [x for x in text if x.startswith('| ') and not x.startswith('| samples')]
    assert rows == ['| 1 kHz (≈ 267 on the grid) | 3.7 Hz (the bags) | 0.200 | 0.400 | nan | '
                    '0.100 | 0.200 |',
                    '| 33 | 30 Hz | 0.300 | 0.600 | nan | 0.150 | 0.300 |',
                    '| 17 | 59 Hz | 0.400 | 0.800 | nan | 0.200 | 0.400 |']


def test_the_mesh_section_scores_the_finer_run_against_the_reference(tmp_path):
    """A "finer run" that is the reference with F̂z × 1.1: its row is ε Ct = 0 and ε Cz =
    0.1 mean |Cz| over the compared samples (a closed form); the marched path's row
    against the reference is the report's own, against the finer run the same Ct."""
    ref_path = REFERENCE_DIR / 'maneuvers' / 'k-thm-fast.csv'
    (tmp_path / 'refs').mkdir()
    (tmp_path / 'refs' / 'k-thm-fast.csv').write_text(ref_path.read_text())
    (tmp_path / 'refs' / 'k-down.csv').write_text(
        (REFERENCE_DIR / 'maneuvers' / 'k-down.csv').read_text())
    ref = read_force_history(ref_path)
    fine_dir = tmp_path / 'L1'
    fine_dir.mkdir()
    lines = ref_path.read_text().splitlines()
    head = [x for x in lines if x.startswith('#')]
    cols = next(x for x in lines if not x.startswith('#')).split(',')
    data = np.loadtxt(ref_path, delimiter=',', comments='#', skiprows=len(head) + 1)
    data[:, cols.index('fz_hat')] *= 1.1
    with open(fine_dir / 'k-thm-fast.csv', 'w') as f:
        f.write('\n'.join(head + [','.join(cols)]) + '\n')
        np.savetxt(f, data, delimiter=',', fmt='%.10g')
    models = (M.MARCHED,)
    res = M.write_report(tmp_path / 'refs', tmp_path / 'm.md', tmp_path / 'img', models=models,
                         mesh_dir=fine_dir)
    text = (tmp_path / 'm.md').read_text()
    assert '## The reference\'s own spread: the maneuvers on mesh L1' in text
    rows = {x.split('|')[2].strip(): x.split('|') for x in text.splitlines()
            if x.startswith('| k-thm-fast |') and x.split('|')[2].strip() in M.MESH_LABELS}
    assert set(rows) == set(M.MESH_LABELS)                 # k-down has no finer run: no rows
    assert not any(x.startswith('| k-down | finer') for x in text.splitlines())
    mesh = rows[M.MESH_LABELS[0]]
    assert float(mesh[3]) == 0.0
    kept = ref.t_hat >= M.SETTLE_PERIODS * motion_from_metadata(ref.metadata, 'ref').period
    assert float(mesh[4]) == pytest.approx(0.1 * np.mean(np.abs(2.0 * ref.fz_hat[kept])),
                                           abs=5e-4)
    own = res['k-thm-fast'][M.MARCHED[0]]
    assert float(rows[M.MESH_LABELS[1]][3]) == pytest.approx(own['ct'].eps_avg, abs=5e-4)
    assert float(rows[M.MESH_LABELS[1]][4]) == pytest.approx(own['cz'].eps_avg, abs=5e-4)
    assert rows[M.MESH_LABELS[2]][3] == rows[M.MESH_LABELS[1]][3]      # F̂x unchanged
    assert rows[M.MESH_LABELS[2]][4] != rows[M.MESH_LABELS[1]][4]
    assert (tmp_path / 'img' / 'k-thm-fast_mesh.png').stat().st_size > 10_000


def test_score_at_samples_judges_the_model_where_it_was_computed():
    """Eight samples a period of the reference itself score 0 at the samples (linear
    interpolation between them would not); a constant offset scores the offset."""
    from npam_ros.analysis.extended_fit import load_reference_cases, score, score_at_samples
    case = load_reference_cases(REFERENCE_DIR, names=())[0]
    per = case.kin.period
    t = np.arange(8) * per / 8 + 0.013 * per
    ct = np.interp(t, case.t, case.ct, period=per)
    cz = np.interp(t, case.t, case.cz, period=per)
    at = score_at_samples(case, t, ct, cz)
    assert at.ct.eps_max < 1e-12 and at.cz.eps_max < 1e-12
    assert score(case, t, ct, cz).cz.eps_avg > 0.05          # between the samples: not 0
    off = score_at_samples(case, t, ct + 0.1, cz - 0.2)
    assert off.ct.eps_avg == pytest.approx(0.1) and off.cz.eps_avg == pytest.approx(0.2)
