"""The ``npam`` command line: values, files, exit codes."""

import json

import numpy as np
import pytest

from npam_ros.core.resources import REFERENCE_DIR
from npam_ros.models.cases import thesis_case
from npam_ros.cli.main import main
from npam_ros.analysis.fitting import forces_from_lift_drag
from npam_ros.io.force_history import ForceHistory, write_force_history
from npam_ros.models.npam import option1, option2
from npam_ros.core.kinematics import Kinematics


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_predict_json_equals_library(capsys):
    code, out, _ = run(capsys, 'predict', '--case', '1003', '--option', '2', '--e-model',
                       'constant', '--json')
    assert code == 0
    d = json.loads(out)
    case = thesis_case('1003')
    r = option2(case.kinematics, case.coefficients)
    assert d['mean_fx'] == pytest.approx(r.mean_fx, abs=1e-12)
    assert d['mean_fz'] == pytest.approx(r.mean_fz, abs=1e-12)
    assert d['mean_ct'] == pytest.approx(-2 * r.mean_fx, abs=1e-12)
    assert d['iterations'] == r.iterations and d['converged'] is True
    assert d['kinematics']['phi_deg'] == 90.0


def test_predict_table_and_plot(capsys, tmp_path):
    png = tmp_path / 'f.png'
    csv = tmp_path / 'f.csv'
    code, out, _ = run(capsys, 'predict', '--case', '0002', '--plot', str(png), '--csv',
                       str(csv))
    assert code == 0 and 'mean Ct, Cz' in out and str(png) in out
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and png.stat().st_size > 20000
    assert csv.read_text().count('\n') > 2000


def test_predict_option1_with_explicit_means_and_overrides(capsys):
    code, out, _ = run(capsys, 'predict', '--case', '1003', '--option', '1', '--mean-fx',
                       '-0.25', '--mean-fz', '0.6', '--phi-deg', '70', '--cl-pos', '1.4',
                       '--json')
    d = json.loads(out)
    case = thesis_case('1003')
    kin = Kinematics.from_degrees(1.0, 1.41, 10.0, 30.0, 70.0)
    c = case.coefficients.__class__(1.4, case.coefficients.cl_neg, case.coefficients.k1,
                                    case.coefficients.k2, case.coefficients.cd_pos,
                                    case.coefficients.cd_neg)
    r = option1(kin, c, (-0.25, 0.6))
    assert code == 0 and d['mean_fx'] == -0.25
    assert d['cl0'] == pytest.approx(r.cl0, rel=1e-12)
    assert d['mean_fz'] == pytest.approx(r.mean_fz, rel=1e-12)


def _synthetic_history(path, kin, cl_pos=1.5, cl_neg=-0.4, k1=0.08, k2=3.0, periods=2):
    t = np.arange(periods * 400) * (kin.period / 400)
    hd = kin.plunge_rate(t)
    eps = np.arctan(hd)
    alpha = kin.pitch(t) - eps
    cl = np.where(alpha >= 0, cl_pos, cl_neg)
    cd = k1 + k2 * alpha ** 2
    fx, fz = forces_from_lift_drag(cl, cd, eps, np.sqrt(1 + hd ** 2))
    write_force_history(path, ForceHistory(t, fx, fz, kin.plunge(t), kin.pitch(t),
                                           metadata={'case': '1003'}, kinematics=kin))


def test_fit_recovers_synthetic_constants(capsys, tmp_path):
    kin = thesis_case('1003').kinematics
    _synthetic_history(tmp_path / 'h.csv', kin)
    code, out, _ = run(capsys, 'fit', str(tmp_path / 'h.csv'), '--json')
    d = json.loads(out)
    assert code == 0
    assert d['cl_pos'] == pytest.approx(1.5, abs=1e-9)
    assert d['cl_neg'] == pytest.approx(-0.4, abs=1e-9)
    assert d['k1_alpha2'] == pytest.approx(0.08, abs=1e-9)
    assert d['k2_alpha2'] == pytest.approx(3.0, abs=1e-9)
    code, out, _ = run(capsys, 'fit', str(tmp_path / 'h.csv'))
    assert 'thesis +1.5176' in out  # printed beside the thesis's table 3.5 value


def test_compare_identical_is_zero_and_thresholds_exit_1(capsys, tmp_path):
    case = thesis_case('1003')
    r = option2(case.kinematics, case.coefficients)
    path = tmp_path / 'model.csv'
    write_force_history(path, ForceHistory(r.t, r.fx, r.fz, kinematics=case.kinematics,
                                           metadata={'case': '1003'}))
    code, out, _ = run(capsys, 'compare', '--reference', str(path), '--model', str(path),
                       '--json')
    d = json.loads(out)
    assert code == 0
    assert d['comparison']['ct']['eps_max'] == 0.0 and d['comparison']['cz']['eps_avg'] == 0.0
    # NPAM Option 2 against a shifted reference: known error, threshold enforced
    shifted = tmp_path / 'shifted.csv'
    write_force_history(shifted, ForceHistory(r.t, r.fx + 0.05, r.fz - 0.1,
                                              kinematics=case.kinematics,
                                              metadata={'case': '1003'}))
    code, out, err = run(capsys, 'compare', '--reference', str(shifted), '--max-eps-ct',
                         '0.05', '--max-eps-cz', '1.0')
    assert code == 1 and 'Ct eps_avg 0.1000 > 0.05' in err
    assert 'stroke 0 (up)' in out


@pytest.mark.parametrize('argv,needle', [
    (['predict', '--case', '9999'], 'case'),
    (['predict', '--k', '-1'], 'k (reduced frequency)'),
    (['predict', '--h0', '0'], 'h0'),
    (['predict', '--option', '1', '--mean-fx', '0.1'], '--mean-fz'),
    (['predict', '--option', '1', '--mean-fx', '5', '--mean-fz', '0'], 'mean force'),
    (['fit', '/nonexistent/file.csv'], 'forces /nonexistent/file.csv: no such file (allowed a '
                                       'force-history CSV'),
    (['compare', '--reference', '/nonexistent/r.csv'],
     '--reference /nonexistent/r.csv: no such file (allowed a force-history CSV or a bag'),
    (['compare', '--reference', str(REFERENCE_DIR / '1003.csv'), '--model', '/no/m.csv'],
     '--model /no/m.csv: no such file'),
    (['predict', '--theta-m-deg', '400'],
     'theta_m_deg (mean pitch) = 400 deg is invalid: allowed (-90, 90) deg'),
    (['predict', '--theta0-deg', '90'],
     'theta0_deg (pitch amplitude) = 90 deg is invalid: allowed [0, 90) deg'),
])
def test_bad_input_is_one_line_and_exit_2(capsys, argv, needle):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ''
    assert err.startswith('npam: error:') and needle in err and err.count('\n') == 1


def test_malformed_reference_file(capsys, tmp_path):
    bad = tmp_path / 'bad.csv'
    bad.write_text('t_hat,fx_hat\n0,1\n1,2\n')
    code, _, err = run(capsys, 'compare', '--reference', str(bad))
    assert code == 2 and 'fz_hat' in err


def test_predict_extended_model_matches_the_library_and_its_own_forces(capsys, tmp_path):
    from npam_ros.models.constants import load_extended
    ext = load_extended()
    kin = thesis_case('2000').kinematics
    lib = ext.model.predict(kin, 2000)
    code, out, _ = run(capsys, 'predict', '--case', '2000', '--model', 'extended', '--json',
                       '--csv', str(tmp_path / 'ext.csv'))
    assert code == 0
    d = json.loads(out)
    assert d['model'].startswith('extended (') and d['converged']
    assert d['ext_mean_fx'] == pytest.approx(lib.mean_fx, rel=1e-12)
    assert d['ext_mean_cz'] == pytest.approx(2 * lib.mean_fz, rel=1e-12)
    # compared against its own written forces: zero error
    code, out, _ = run(capsys, 'predict', '--case', '2000', '--model', 'extended', '--json',
                       '--reference', str(tmp_path / 'ext.csv'))
    d = json.loads(out)
    assert d['comparison']['ct']['eps_max'] < 1e-9 and d['comparison']['cz']['eps_max'] < 1e-9
    # Option 1: the induced velocity from the given means (eq. 2.76)
    from npam_ros.models.momentum import induced_velocity
    code, out, _ = run(capsys, 'predict', '--case', '2000', '--model', 'extended', '--option',
                       '1', '--mean-fx', '0.3', '--mean-fz', '0.5', '--json')
    d = json.loads(out)
    iv = induced_velocity(0.3, 0.5, kin.h0)
    assert (d['ext_u_i'], d['ext_w_i']) == pytest.approx((iv.u, iv.w), rel=1e-12)
    assert d['iterations'] == 1
    code, _, err = run(capsys, 'predict', '--case', '2000', '--model', 'extended',
                       '--extended-file', str(tmp_path / 'missing.json'))
    assert code == 2 and "extended model file = " in err and 'missing.json' in err


@pytest.mark.slow
def test_predict_vortex_model_is_the_library_and_scores_against_the_dns(capsys, tmp_path):
    from npam_ros.models.vortex import periodic_forces
    from npam_ros.models.constants import load_vortex as load_constants
    kin = thesis_case('1003').kinematics
    t, fx, fz = periodic_forces(kin, load_constants(), 0.25)
    from npam_ros.models.cases import reference_path
    ref = str(reference_path('1003'))
    code, out, _ = run(capsys, 'predict', '--case', '1003', '--model', 'vortex', '--json',
                       '--reference', ref)
    assert code == 0
    d = json.loads(out)
    assert d['model'] == 'vortex (LDVM)'
    assert d['vortex_mean_cz'] == pytest.approx(2 * fz.mean(), rel=1e-12)
    assert d['vortex_mean_ct'] == pytest.approx(-2 * fx.mean(), rel=1e-12)
    assert d['comparison']['ct']['eps_avg'] < 0.25 and d['comparison']['cz']['eps_avg'] < 0.6
    code, _, err = run(capsys, 'predict', '--case', '1003', '--model', 'vortex',
                       '--vortex-file', str(tmp_path / 'missing.json'))
    assert code == 2 and 'vortex constants file' in err and 'missing.json' in err


def test_predict_with_the_power_file_holds_its_gain_and_comes_nearer_the_dns_power(capsys):
    """Case 0005 (φ = 130°): with vortex_power.json the period's force is the shipped
    file's plus (γ − 1) F̂_p, the text says the gain, and its mean C_P is nearer the DNS's."""
    from npam_ros.core.resources import data_file
    from npam_ros.models.cases import reference_path
    from npam_ros.models.constants import load_vortex_pitch_gain
    power, ref = str(data_file('vortex_power.json')), str(reference_path('0005'))
    gamma = load_vortex_pitch_gain(power)
    runs = {}
    for name, extra in (('shipped', []), ('power', ['--vortex-file', power])):
        code, out, _ = run(capsys, 'predict', '--case', '0005', '--model', 'vortex', '--json',
                           '--reference', ref, *extra)
        assert code == 0
        runs[name] = json.loads(out)
    assert runs['power']['pitch_added_mass_gain'] == pytest.approx(gamma)
    assert runs['shipped']['pitch_added_mass_gain'] == 1.0
    err = {k: abs(v['comparison']['power']['cp_model'] - v['comparison']['power']['cp_ref'])
           for k, v in runs.items()}
    assert err['power'] < 0.8 * err['shipped'], err
    code, out, _ = run(capsys, 'predict', '--case', '0005', '--model', 'vortex',
                       '--vortex-file', power)
    assert f'pitch-coupled added mass of the force at gain {gamma:.3f}' in out


REF_1003 = str(__import__('npam_ros.models.cases', fromlist=['x']).reference_path('1003'))


def test_one_comparison_method_gives_one_figure_for_every_command(capsys, tmp_path):
    """``predict --reference``, ``compare`` and ``compare --model predicted.csv``: one ε."""
    csv = tmp_path / 'p.csv'
    code, out, _ = run(capsys, 'predict', '--case', '1003', '--reference', REF_1003, '--csv',
                       str(csv), '--json')
    first = json.loads(out)['comparison']
    code, out, _ = run(capsys, 'compare', '--reference', REF_1003, '--json')
    second = json.loads(out)['comparison']
    code, out, _ = run(capsys, 'compare', '--reference', REF_1003, '--model', str(csv),
                       '--json')
    third = json.loads(out)['comparison']
    for c in (second, third):
        for q in ('ct', 'cz'):
            for s in ('eps_avg', 'eps_max', 'sigma'):
                assert c[q][s] == pytest.approx(first[q][s], rel=1e-9, abs=1e-12)
    assert first['ct']['eps_avg'] == pytest.approx(0.5525, abs=5e-5)
    assert first['method'] == third['method'] == (
        'one period at 2000 phase points; model: its one period, reference: last 5 periods '
        'phase-averaged')
    code, out, _ = run(capsys, 'compare', '--reference', REF_1003)   # printed beside them
    assert 'compared over    one period at 2000 phase points' in out


def test_predict_with_another_model_names_it_and_prints_its_means(capsys):
    from npam_ros.models.constants import load_extended
    kin = thesis_case('2000').kinematics
    ext = load_extended().model.predict(kin, 2000)
    code, out, _ = run(capsys, 'predict', '--case', '2000', '--model', 'extended',
                       '--reference', str(__import__('npam_ros.models.cases', fromlist=['x'])
                                          .reference_path('2000')))
    rows = dict(line.split(None, 1) if not line.startswith(' ') else ('', line.strip())
                for line in out.splitlines() if line.strip())
    assert code == 0
    model_line = [ln for ln in out.splitlines() if ln.startswith('model ')][0]
    assert 'extended (' in model_line and 'NPAM' not in model_line
    mean_line = [ln for ln in out.splitlines() if ln.startswith('mean Ct, Cz')][0]
    assert f'{-2 * ext.mean_fx:+.6f}  {2 * ext.mean_fz:+.6f}' in mean_line
    stats_of = [ln for ln in out.splitlines() if ln.startswith('statistics of')][0]
    assert 'extended (' in stats_of
    assert rows  # the table parsed
    code, out, _ = run(capsys, 'predict', '--case', '2000', '--model', 'extended', '--json')
    d = json.loads(out)
    assert d['mean_fx'] == pytest.approx(ext.mean_fx, rel=1e-12)
    r2 = option2(kin, thesis_case('2000').coefficients)
    assert d['npam']['mean_fx'] == pytest.approx(r2.mean_fx, rel=1e-12)
    assert d['npam']['model'] == 'NPAM Option 2, E model constant'


def test_option1_says_which_input_it_matches_and_how_far_it_misses_the_other(capsys):
    code, out, _ = run(capsys, 'predict', '--case', '1003', '--option', '1', '--mean-fx', '-0.2',
                       '--mean-fz', '0.54', '--json')
    d = json.loads(out)
    assert d['mean_fx'] == -0.2 and d['mean_fz'] < 0        # the sign of z is not kept
    assert d['option1_matches']['mean_fz_out_minus_in'] == pytest.approx(d['mean_fz'] - 0.54)
    code, out, _ = run(capsys, 'predict', '--case', '1003', '--option', '1', '--mean-fx', '-0.2',
                       '--mean-fz', '0.54')
    line = [ln for ln in out.splitlines() if ln.startswith('Option 1 matches')][0]
    assert 'the input mean Fx_hat exactly' in line and 'not Fz_hat: output -0.058842 vs ' \
        'input +0.540000, off by -0.598842' in line


def test_explicit_kinematics_are_not_labelled_as_the_case(capsys):
    code, out, _ = run(capsys, 'predict', '--k', '1.2', '--h0', '0.8', '--json')
    assert json.loads(out)['case'] == 'explicit kinematics (constants of case 1003)'
    code, out, _ = run(capsys, 'predict', '--case', '0002', '--cl-pos', '1.3', '--json')
    assert json.loads(out)['case'] == 'case 0002 kinematics, explicit constants'
    code, out, _ = run(capsys, 'predict', '--case', '0002', '--json')
    assert json.loads(out)['case'] == '0002'


@pytest.mark.parametrize('argv, needle', [
    (['predict', '--bogus'], '--bogus'), (['predict', '--option', '3'], '--option'),
    (['nonsense'], 'nonsense'), (['compare'], '--reference'),
    (['study', 'vortex', '--jobs', 'x'], '--jobs'),
    (['compare', '--reference', 'r.csv', '--max-eps-ct', '-1'],
     "argument --max-eps-ct: '-1' is invalid: allowed a finite eps_avg >= 0"),
    (['replay-test', 'b.mcap', '--max-eps-cm', 'nan'],
     "argument --max-eps-cm: 'nan' is invalid: allowed a finite eps_avg >= 0")])
def test_argument_errors_are_one_line_and_exit_2(capsys, argv, needle):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    out, err = capsys.readouterr()
    assert exc.value.code == 2 and out == ''
    assert err.count('\n') == 1 and err.startswith('npam') and ': error: ' in err
    assert '--help)' in err and 'usage:' not in err and needle in err


def test_plot_legends_say_what_the_reference_is(capsys, tmp_path, monkeypatch):
    from npam_ros.cli import main as cli
    seen = {}

    def capture(t, period, series, **kw):
        seen.update(series=list(series), reference_label=kw.get('reference_label'))
        return str(kw.get('path'))
    monkeypatch.setattr(cli, 'plot_ct_cz', capture)
    run(capsys, 'compare', '--reference', REF_1003, '--plot', str(tmp_path / 'c.png'))
    label = 'OpenFOAM L0 (1003.csv; 5 periods phase-averaged)'
    assert seen['reference_label'] == label and label in seen['series']
    run(capsys, 'predict', '--case', '1003', '--reference', REF_1003, '--plot',
        str(tmp_path / 'p.png'))
    assert seen['reference_label'] == label


def test_fit_plots_every_period_it_fitted(capsys, tmp_path, monkeypatch):
    from npam_ros.cli import main as cli
    seen = {}

    def capture(hist, period, path, periods=None, title=None):
        seen.update(periods=periods, title=title)
        return str(path)
    monkeypatch.setattr(cli, 'plot_forces_periods', capture)
    run(capsys, 'fit', REF_1003, '--periods', '5', '--plot', str(tmp_path / 'f.png'))
    assert seen['periods'] == (1, 2, 3, 4, 5) and 'the 5 fitted periods' in seen['title']


def test_plot_forces_periods_draws_any_number_of_periods(tmp_path):
    import matplotlib.pyplot as plt
    from npam_ros.analysis.plotting import plot_forces_periods
    from npam_ros.io.force_history import read_force_history
    hist = read_force_history(REF_1003)
    period = thesis_case('1003').kinematics.period
    drawn = []
    real = plt.Figure.savefig

    def spy(fig, *a, **k):
        drawn.append(len(fig.axes[0].get_lines()))
        return real(fig, *a, **k)
    import unittest.mock as um
    with um.patch.object(plt.Figure, 'savefig', spy):
        plot_forces_periods(hist, period, tmp_path / 'p.png', periods=(1, 2, 3, 4, 5))
    assert drawn == [5]
