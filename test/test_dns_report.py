"""The DNS report: constants and statistics against the thesis, end to end."""

import numpy as np
import pytest

from npam_ros.models.cases import thesis_case
from npam_ros.cli.main import main
from npam_ros.analysis.dns_report import analyse_case, thesis_statistics, write_report
from npam_ros.analysis.fitting import forces_from_lift_drag
from npam_ros.io.force_history import ForceHistory, write_force_history


def synthetic_reference(name, periods=6, per_period=400):
    """Forces of the chapter-3 model itself (eqs. 3.3-3.6 inverted) with the thesis's constants."""
    case = thesis_case(name)
    kin, c = case.kinematics, case.coefficients
    t = np.arange(periods * per_period) * (kin.period / per_period)
    hd = kin.plunge_rate(t)
    eps = np.arctan(hd)
    alpha = kin.pitch(t) - eps
    cl = np.where(alpha >= 0, c.cl_pos, c.cl_neg)
    fx, fz = forces_from_lift_drag(cl, c.k1 + c.k2 * alpha ** 2, eps, np.sqrt(1 + hd ** 2))
    return ForceHistory(t, fx, fz, kin.plunge(t), kin.pitch(t), metadata={'case': name},
                        kinematics=kin)


@pytest.mark.parametrize('name', ['0002', '1003', '2000'])
def test_fit_on_model_generated_reference_recovers_thesis_constants(name):
    a = analyse_case(name, synthetic_reference(name))
    c = thesis_case(name)
    assert a.fit.cl_pos == pytest.approx(c.coefficients.cl_pos, rel=1e-6)
    assert a.fit.cl_neg == pytest.approx(c.coefficients.cl_neg, rel=1e-6)
    assert a.fit.k1_alpha2 == pytest.approx(c.coefficients.k1, rel=1e-6, abs=1e-9)
    assert a.fit.k2_alpha2 == pytest.approx(c.coefficients.k2, rel=1e-6)
    # table 3.11 is the mean of that drag over each sign of alpha: same kinematics
    assert a.fit.cd_cut_pos == pytest.approx(c.extras['cd_pos'], abs=1e-2)
    assert a.periods_averaged == 5 and len(a.period_means) == 6
    assert a.periodicity[0] < 1e-9  # exactly periodic input
    for key, m in a.models.items():
        assert 'ct' in m, (key, m)
        assert np.isfinite(m['ct'].eps_avg) and m['ct'].eps_avg >= 0


def test_thesis_statistics_table():
    th = thesis_statistics()
    assert th[('4.5', '0002')].eps_avg == pytest.approx(0.1626)
    assert th[('4.8', '2005')].sigma == pytest.approx(1.0323)
    assert len(th) == 14 * 18


@pytest.mark.slow
def test_report_written_with_figures(tmp_path, capsys):
    ref = tmp_path / 'ref'
    ref.mkdir()
    write_force_history(ref / '1003.csv', synthetic_reference('1003'))
    out = tmp_path / 'report.md'
    assert main(['report', '--reference-dir', str(ref), '--out', str(out), '--img-dir',
                 str(tmp_path / 'img')]) == 0
    text = out.read_text()
    assert '1 of 18 cases' in text and '| 1003 |' in text
    assert '+1.5176' in text  # thesis Cl+ beside ours
    pngs = sorted(p.name for p in (tmp_path / 'img').iterdir())
    assert pngs == ['ct_cz_1003_constant.png', 'ct_cz_1003_parabolic.png', 'forces_1003.png']
    analyses = write_report(tmp_path / 'empty', tmp_path / 'r2.md', tmp_path / 'img2')
    assert analyses == [] and 'No reference data yet' in (tmp_path / 'r2.md').read_text()


def test_period_to_period_scatter_and_agreement_counts():
    """Periodic input: every single-period fit equals the thesis; alternating Cl−: known std."""
    from npam_ros.analysis.dns_report import agreement
    a = analyse_case('1003', synthetic_reference('1003'))
    assert len(a.per_period) == 5
    for attr in ('k1_alpha2', 'k2_alpha2', 'cl_pos', 'cl_neg'):
        assert a.scatter(attr) < 1e-9
    rows = {r[0]: r for r in agreement([a])}
    assert rows['cl_pos'][1:3] == (1, 1) and rows['cl_pos'][3] < 1e-6  # within 10 %, Δ ≈ 0
    # a period-doubled flow: Cl− alternates between two values from one period to the next
    case = thesis_case('1003')
    kin, c = case.kinematics, case.coefficients
    per = 400
    t = np.arange(6 * per) * (kin.period / per)
    hd = kin.plunge_rate(t)
    eps = np.arctan(hd)
    alpha = kin.pitch(t) - eps
    odd = (np.floor(t / kin.period + 1e-9) % 2).astype(bool)
    cl_neg = np.where(odd, c.cl_neg * 1.5, c.cl_neg * 0.5)
    cl = np.where(alpha >= 0, c.cl_pos, cl_neg)
    fx, fz = forces_from_lift_drag(cl, c.k1 + c.k2 * alpha ** 2, eps, np.sqrt(1 + hd ** 2))
    b = analyse_case('1003', ForceHistory(t, fx, fz, kin.plunge(t), kin.pitch(t),
                                          metadata={'case': '1003'}, kinematics=kin))
    # periods 1..5 averaged: values 1.5, 0.5, 1.5, 0.5, 1.5 (x cl_neg): std = 0.4899 |cl_neg|
    assert b.scatter('cl_neg') == pytest.approx(np.std([1.5, 0.5, 1.5, 0.5, 1.5])
                                                * abs(c.cl_neg), rel=1e-3)
    assert b.scatter('cl_pos') < 1e-6


def test_periodicity_is_relative_to_the_force_when_the_mean_is_zero():
    """θm = 0: F̄z ≈ 0, so a mean shift is measured against the force's std, not the mean."""
    h = synthetic_reference('0002')
    kin = h.kinematics
    step = np.floor(h.t_hat / kin.period + 1e-9) * 1e-3        # mean F̂z grows 1e-3 / period
    fz = h.fz_hat - np.mean(h.fz_hat) + step
    a = analyse_case('0002', ForceHistory(h.t_hat, h.fx_hat, fz, h.h_hat, h.theta,
                                          metadata=h.metadata, kinematics=kin))
    std = np.std(a.one_period.fz_hat)
    assert abs(a.period_means[-1, 1]) < 0.01 and std > 0.5
    assert a.periodicity[1] == pytest.approx(1e-3 / std, rel=1e-3)


def test_drag_conditioning_matches_a_direct_least_squares_covariance():
    from npam_ros.analysis.dns_report import drag_conditioning
    a = analyse_case('1003', synthetic_reference('1003'))
    corr, ours, theirs = drag_conditioning(a)
    kin = a.one_period.kinematics
    t = kin.period_samples(2000)
    alpha = kin.pitch(t) - np.arctan(kin.plunge_rate(t))
    cov = np.linalg.inv(np.column_stack([np.ones_like(alpha), alpha ** 2]).T
                        @ np.column_stack([np.ones_like(alpha), alpha ** 2]))
    assert corr == pytest.approx(cov[0, 1] / np.sqrt(cov[0, 0] * cov[1, 1]), rel=1e-9)
    assert -1.0 < corr < -0.5
    assert ours == pytest.approx(theirs, rel=1e-6)   # model-generated data: thesis K1, K2
