"""The ``npam`` command line: values, files, exit codes."""

import json

import numpy as np
import pytest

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
    (['fit', '/nonexistent/file.csv'], 'file.csv'),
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
