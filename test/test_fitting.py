"""Tests of npam_ros.analysis.fitting (thesis chapter 3, §3.2)."""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from npam_ros.analysis.fitting import (CdParabolicModel, cutoff_drag, efficiency_constant,
                                       efficiency_from_coefficients, efficiency_parabolic, fit_all,
                                       fit_cd_alpha2, fit_cd_cl2, fit_cl_constant, fit_cl_linear,
                                       forces_from_lift_drag, lift_drag_from_forces,
                                       mean_cd_by_sign)
from npam_ros.io.force_history import ForceHistory
from npam_ros.core.kinematics import Kinematics

# Independent expectations typed from the thesis text (E. Morales Tirado).
# Table 3.5: C_l for alpha_eff > 0 and < 0 (C_l = constant model).
TABLE_3_5 = {
    '0000': (1.1724, -1.2003), '0001': (1.0380, -1.0380), '0002': (1.0837, -1.0837),
    '0003': (1.0606, -1.0605), '0004': (1.3342, -1.3342), '0005': (1.7616, -1.7557),
    '1000': (0.9179, -1.2834), '1001': (0.8822, -1.1061), '1002': (1.1239, -0.9586),
    '1003': (1.5176, -0.4222), '1004': (1.7741, -0.8243), '1005': (1.8819, -1.3698),
    '2000': (0.7028, -1.1206), '2001': (1.2302, 0.4301), '2002': (1.0482, -0.4752),
    '2003': (1.4754, 0.4604), '2004': (1.8652, -0.1318), '2005': (1.9462, -0.3611),
}
# Table 3.11: mean of C_d = K1 + K2 alpha_eff^2 over alpha_eff > 0 and < 0.
TABLE_3_11 = {
    '0000': (0.8849, 0.8849), '0001': (0.6264, 0.6264), '0002': (0.4932, 0.4932),
    '0003': (0.4812, 0.4812), '0004': (0.7109, 0.7109), '0005': (1.1394, 1.1394),
    '1000': (1.0798, 0.5367), '1001': (0.8349, 0.3721), '1002': (0.7960, 0.2919),
    '1003': (0.8595, 0.2307), '1004': (1.1172, 0.3868), '1005': (1.4978, 0.6934),
    '2000': (1.3516, 0.2241), '2001': (1.2156, 0.0860), '2002': (1.0350, 0.0950),
    '2003': (1.1194, 0.0921), '2004': (1.3402, 0.2351), '2005': (1.6809, 0.3881),
}
# Table 3.3: K1, K2 of C_d = K1 + K2 alpha_eff^2.
TABLE_3_3 = {
    '0000': (-0.0584, 2.3223), '0001': (0.1579, 1.7882), '0002': (0.2105, 1.6841),
    '0003': (0.1436, 2.4975), '0004': (0.1181, 3.5312), '0005': (0.1851, 3.6427),
    '1000': (0.0476, 1.8188), '1001': (0.0877, 1.8768), '1002': (0.1156, 2.3389),
    '1003': (0.0788, 3.0640), '1004': (0.1313, 3.3893), '1005': (0.1991, 3.2622),
    '2000': (-0.2487, 2.1473), '2001': (-0.1763, 2.5584), '2002': (-0.0128, 2.5237),
    '2003': (0.0191, 2.8571), '2004': (0.1749, 2.8067), '2005': (0.1874, 2.7452),
}
# Table 3.7: K1, K2 of C_d = K1 + K2 C_l^2 (C_l constant model).
TABLE_3_7 = {
    '0000': (-1.9096, 1.9851), '0001': (0.3355, 0.2700), '0002': (0.2910, 0.1722),
    '0003': (0.3169, 0.1461), '0004': (0.3930, 0.1786), '0005': (0.7387, 0.1296),
    '1000': (1.3681, -0.4404), '1001': (1.4527, -0.8423), '1002': (-1.0518, 1.4628),
    '1003': (0.1517, 0.3149), '1004': (0.1559, 0.3102), '1005': (-0.2626, 0.5006),
    '2000': (1.8910, -1.2951), '2001': (-0.1383, 0.8893), '2002': (-0.0683, 0.9586),
    '2003': (-0.0280, 0.5161), '2004': (0.1322, 0.3602), '2005': (0.2078, 0.4063),
}
# Table 3.8: C_d for alpha_eff > 0 and < 0 of the C_d = K1 + K2 C_l^2 model.
TABLE_3_8 = {
    '0000': (0.8192, 0.9506), '0001': (0.6264, 0.6264), '0002': (0.4932, 0.4932),
    '0003': (0.4812, 0.4812), '0004': (0.7109, 0.7109), '0005': (1.1408, 1.1381),
    '1000': (0.9971, 0.6427), '1001': (0.7972, 0.4223), '1002': (0.7958, 0.2923),
    '1003': (0.8771, 0.2079), '1004': (1.1323, 0.3667), '1005': (1.5103, 0.6767),
    '2000': (1.2513, 0.2646), '2001': (1.2076, 0.0262), '2002': (0.9850, 0.1482),
    '2003': (1.0955, 0.0814), '2004': (1.3853, 0.1385), '2005': (1.7465, 0.2608),
}
# Table 3.12: E = constant, E for alpha_eff > 0 and < 0.
TABLE_3_12 = {
    '0000': (1.3250, 1.3565), '0001': (1.6571, 1.6571), '0002': (2.1974, 2.1974),
    '0003': (2.2041, 2.2041), '0004': (1.8768, 1.8769), '0005': (1.5460, 1.5409),
    '1000': (0.8500, 2.3915), '1001': (1.0567, 2.9724), '1002': (1.4118, 3.2835),
    '1003': (1.7657, 1.8295), '1004': (1.5879, 2.1314), '1005': (1.2564, 1.9755),
    '2000': (0.5200, 5.0000), '2001': (1.0121, -5.0000), '2002': (1.0128, 5.0000),
    '2003': (1.3180, -5.0000), '2004': (1.3917, 0.5609), '2005': (1.1578, 0.9306),
}


@pytest.mark.parametrize('case', sorted(TABLE_3_12))
def test_table_3_12_from_tables_3_5_and_3_11(case):
    cl_pos, cl_neg = TABLE_3_5[case]
    cd_pos, cd_neg = TABLE_3_11[case]
    e_pos, e_neg = efficiency_constant(cl_pos, cl_neg, cd_pos, cd_neg)
    assert e_pos == pytest.approx(TABLE_3_12[case][0], abs=2e-3)
    assert e_neg == pytest.approx(TABLE_3_12[case][1], abs=2e-3)
    assert abs(e_pos) <= 5.0 + 1e-12 and abs(e_neg) <= 5.0 + 1e-12


@pytest.mark.parametrize('case', sorted(TABLE_3_11))
def test_table_3_11_from_table_3_3_and_kinematics(case):
    # Independent check of the alpha_eff convention (theta - atan(dh/dt)) and of
    # mean_cd_by_sign: the means of K1 + K2 alpha^2 (table 3.3) over one period of
    # the case's kinematics (table 3.1), cut off at 0.2|Cl| (table 3.5), give
    # table 3.11.  The residual (< 6e-3, always slightly below the thesis) is
    # the thesis's DNS sampling and rounding of K1, K2.
    kin = Kinematics.from_degrees(theta_m_deg=10 * int(case[0]), phi_deg=30 + 20 * int(case[3]))
    t = kin.period_samples(4000)
    alpha = kin.pitch(t) - np.arctan(kin.plunge_rate(t))
    cd_pos, cd_neg = mean_cd_by_sign(alpha, *TABLE_3_3[case])
    cl_pos, cl_neg = TABLE_3_5[case]
    assert float(cutoff_drag(cd_pos, cl_pos)) == pytest.approx(TABLE_3_11[case][0], abs=6e-3)
    assert float(cutoff_drag(cd_neg, cl_neg)) == pytest.approx(TABLE_3_11[case][1], abs=6e-3)


@pytest.mark.parametrize('case', sorted(TABLE_3_8))
def test_table_3_8_from_tables_3_5_and_3_7(case):
    # Table 3.8 is K1 + K2 Cl+-^2 of table 3.7 at the Cl+- of table 3.5 (no cut-off).
    model = CdParabolicModel(*TABLE_3_7[case], variable='cl')
    cd = model(np.array(TABLE_3_5[case]))
    assert cd == pytest.approx(TABLE_3_8[case], abs=5e-4)


def test_cutoff_worked_examples():
    # MAS 2001: Cl- = +0.4301 with Cd- = 0.0860 < 0.2*0.4301 -> cut, E- = -5.
    assert efficiency_constant(1.2302, 0.4301, 1.2156, 0.0860)[1] == pytest.approx(-5.0)
    # MAS 2000: Cl- = -1.1206, Cd- = 0.2241 < 0.22412 -> cut, E- = +5.
    assert efficiency_constant(0.7028, -1.1206, 1.3516, 0.2241)[1] == pytest.approx(5.0)
    # Negative drag keeps its sign under the cut-off.
    assert cutoff_drag(-0.01, 1.0) == pytest.approx(-0.2)
    assert cutoff_drag(0.0, 1.0) == pytest.approx(0.2)
    assert cutoff_drag(0.5, 1.0) == pytest.approx(0.5)


def test_efficiency_constant_rejects_zero_zero():
    with pytest.raises(ValueError, match='cl_pos, cd_pos'):
        efficiency_constant(0.0, -1.0, 0.0, 0.3)
    with pytest.raises(ValueError, match='cd_neg'):
        efficiency_constant(1.0, -1.0, 0.3, float('nan'))


def test_eq_3_3_3_4_hand_example():
    # k h0 = 1 -> dh/dt = 1 at t = 0: eps = 45 deg, U_eff^2 = 2.
    kin = Kinematics(h0=1.0 / 1.41, k=1.41, theta0=0.0, theta_m=0.0)
    t = np.zeros(1)
    ld = lift_drag_from_forces(t, [0.0], [1.0], kin)
    assert ld.eps[0] == pytest.approx(math.pi / 4)
    assert ld.u_eff[0] == pytest.approx(math.sqrt(2.0))
    assert ld.cl[0] == pytest.approx(2 * math.cos(math.pi / 4) / 2)      # 0.7071
    assert ld.cd[0] == pytest.approx(-2 * math.sin(math.pi / 4) / 2)     # -0.7071
    assert ld.alpha_eff[0] == pytest.approx(-math.pi / 4)


def test_beta_zero_matches_thesis_formulas():
    kin = Kinematics.from_degrees(theta_m_deg=10, phi_deg=70)
    t = kin.period_samples(200)
    rng = np.random.default_rng(1)
    fx, fz = rng.normal(size=200), rng.normal(size=200)
    ld = lift_drag_from_forces(t, fx, fz, kin)
    hd = kin.k * kin.h0 * np.cos(kin.k * t)
    eps = np.arctan(hd)
    u2 = 1 + hd ** 2
    assert np.allclose(ld.eps, eps, atol=1e-14)
    assert np.allclose(ld.u_eff, np.sqrt(u2), atol=1e-14)
    assert np.allclose(ld.cl, 2 * (fx * np.sin(eps) + fz * np.cos(eps)) / u2, atol=1e-13)
    assert np.allclose(ld.cd, 2 * (fx * np.cos(eps) - fz * np.sin(eps)) / u2, atol=1e-13)
    assert np.allclose(ld.alpha_eff, kin.pitch(t) - eps, atol=1e-14)


def test_beta_relative_wind():
    kin = Kinematics.from_degrees(beta_deg=30.0)
    t = kin.period_samples(64)
    ld = lift_drag_from_forces(t, np.zeros(64), np.zeros(64), kin)
    hd = kin.plunge_rate(t)
    wx, wz = 1 - hd * math.sin(kin.beta), -hd * math.cos(kin.beta)
    assert np.allclose(ld.u_eff, np.hypot(wx, wz))
    assert np.allclose(np.cos(ld.eps) * ld.u_eff, wx)
    assert np.allclose(-np.sin(ld.eps) * ld.u_eff, wz)


def _synthetic(kin, cl_pos, cl_neg, k1, k2, drag='alpha', n=2000, periods=1):
    t = np.arange(n * periods) * (kin.period / n)
    hd = kin.plunge_rate(t)
    eps = np.arctan2(hd * math.cos(kin.beta), 1 - hd * math.sin(kin.beta))
    u = np.hypot(1 - hd * math.sin(kin.beta), hd * math.cos(kin.beta))
    alpha = kin.pitch(t) - eps
    cl = np.where(alpha >= 0, cl_pos, cl_neg)
    cd = k1 + k2 * (alpha ** 2 if drag == 'alpha' else cl ** 2)
    fx, fz = forces_from_lift_drag(cl, cd, eps, u)
    return ForceHistory(t_hat=t, fx_hat=fx, fz_hat=fz, kinematics=kin)


@pytest.mark.parametrize('tm, phi, beta', [(10, 90, 0), (0, 30, 0), (20, 130, 0),
                                           (10, 70, 20)])
def test_round_trip_alpha2(tm, phi, beta):
    kin = Kinematics.from_degrees(theta_m_deg=tm, phi_deg=phi, beta_deg=beta)
    h = _synthetic(kin, 1.5176, -0.4222, 0.0788, 3.0640)
    ld = lift_drag_from_forces(h.t_hat, h.fx_hat, h.fz_hat, kin)
    const = fit_cl_constant(ld.alpha_eff, ld.cl)
    assert const.cl_pos == pytest.approx(1.5176, abs=1e-6)
    assert const.cl_neg == pytest.approx(-0.4222, abs=1e-6)
    cd = fit_cd_alpha2(ld.alpha_eff, ld.cd)
    assert cd.k1 == pytest.approx(0.0788, abs=1e-6)
    assert cd.k2 == pytest.approx(3.0640, abs=1e-6)
    res = fit_all(h)
    assert res.cl_pos == pytest.approx(1.5176, abs=1e-6)
    assert res.k1_alpha2 == pytest.approx(0.0788, abs=1e-6)
    assert res.k2_alpha2 == pytest.approx(3.0640, abs=1e-6)
    assert res.stats_cl_constant.eps_max < 1e-9
    assert res.stats_cd_alpha2.eps_max < 1e-9
    # E = Cl_const / Cd(alpha^2) reproduces the synthetic E exactly.
    assert res.stats_e_parabolic.eps_max < 1e-9
    # The linear-Cl drag model in Cl^2 coincides with the alpha^2 one (§3.2.2.1).
    assert res.k1_cl2_linear == pytest.approx(res.k1_alpha2, abs=1e-9)
    assert res.k2_cl2_linear == pytest.approx(res.k2_alpha2 / (4 * math.pi ** 2), abs=1e-9)
    assert res.stats_cd_cl2_linear.eps_avg == pytest.approx(res.stats_cd_alpha2.eps_avg,
                                                            abs=1e-9)
    assert res.n_pos + res.n_neg <= res.n_samples
    assert res.cd_cut_pos == pytest.approx(max(res.cd_mean_pos, 0.2 * abs(res.cl_pos)))


def test_round_trip_cl2():
    kin = Kinematics.from_degrees(theta_m_deg=10, phi_deg=110)
    h = _synthetic(kin, 1.7741, -0.8243, 0.1559, 0.3102, drag='cl')
    res = fit_all(h, kin)
    assert res.k1_cl2 == pytest.approx(0.1559, abs=1e-6)
    assert res.k2_cl2 == pytest.approx(0.3102, abs=1e-6)
    assert res.cd_cl2_pos == pytest.approx(0.1559 + 0.3102 * 1.7741 ** 2, abs=1e-6)
    assert res.cd_cl2_neg == pytest.approx(0.1559 + 0.3102 * 0.8243 ** 2, abs=1e-6)
    assert res.stats_cd_cl2.eps_max < 1e-9
    # With Cd constant per sign the reference E is piecewise constant; the
    # E = constant model uses the alpha^2-drag means (table 3.11), so it is not exact.
    assert res.cd_mean_pos != pytest.approx(res.cd_cl2_pos, abs=1e-6)
    d = res.as_dict()
    assert d['stats_cd_cl2']['eps_max'] < 1e-9


@settings(max_examples=25, deadline=None)
@given(cl_pos=st.floats(0.3, 2.5), cl_neg=st.floats(-2.5, -0.3), k1=st.floats(-0.3, 0.4),
       k2=st.floats(0.5, 4.0), tm=st.sampled_from([0, 10, 20]),
       phi=st.sampled_from([30, 50, 70, 90, 110, 130]))
def test_round_trip_property(cl_pos, cl_neg, k1, k2, tm, phi):
    kin = Kinematics.from_degrees(theta_m_deg=tm, phi_deg=phi)
    res = fit_all(_synthetic(kin, cl_pos, cl_neg, k1, k2, n=500))
    assert res.cl_pos == pytest.approx(cl_pos, abs=1e-6)
    assert res.cl_neg == pytest.approx(cl_neg, abs=1e-6)
    assert res.k1_alpha2 == pytest.approx(k1, abs=1e-6)
    assert res.k2_alpha2 == pytest.approx(k2, abs=1e-6)


def test_fit_cl_linear_stats_zero_for_thin_airfoil_lift():
    kin = Kinematics.from_degrees(theta_m_deg=0, phi_deg=90)
    t = kin.period_samples(1000)
    hd = kin.plunge_rate(t)
    eps, u = np.arctan(hd), np.sqrt(1 + hd ** 2)
    alpha = kin.pitch(t) - eps
    fx, fz = forces_from_lift_drag(2 * math.pi * alpha, 0.1 + 2 * alpha ** 2, eps, u)
    res = fit_all(ForceHistory(t, fx, fz, kinematics=kin))
    assert res.stats_cl_linear.eps_max < 1e-9
    model = fit_cl_linear(alpha)
    assert np.allclose(model(alpha), 2 * math.pi * alpha)


def test_symmetric_constants_rank_deficient_cl2_fit():
    alpha = np.array([-0.2, -0.1, 0.1, 0.2] * 3)
    cl = np.where(alpha > 0, 1.0, -1.0)
    cd = np.array([0.4, 0.6, 0.5, 0.7] * 3)
    fit = fit_cd_cl2(cl, cd)
    assert fit.rank == 1
    assert np.allclose(fit(cl), cd.mean())


def test_mean_cd_by_sign():
    alpha = np.array([-0.2, -0.1, 0.0, 0.1, 0.3])
    pos, neg = mean_cd_by_sign(alpha, 0.1, 2.0)
    assert pos == pytest.approx(0.1 + 2.0 * (0.01 + 0.09) / 2)
    assert neg == pytest.approx(0.1 + 2.0 * (0.04 + 0.01) / 2)
    with pytest.raises(ValueError, match='alpha_eff has 2 positive and 0 negative'):
        mean_cd_by_sign([0.1, 0.2], 0.1, 2.0)


def test_efficiency_parabolic_and_reference():
    alpha = np.array([-0.3, -0.01, 0.0, 0.01, 0.3])
    e = efficiency_parabolic(alpha, 1.5, -0.4, 0.08, 3.0)
    cd = 0.08 + 3.0 * alpha ** 2
    expect = np.array([0.4 / cd[0], 0.4 / max(cd[1], 0.08), 1.5 / max(cd[2], 0.3),
                       1.5 / max(cd[3], 0.3), 1.5 / cd[4]])
    assert np.allclose(e, expect)
    assert np.all(np.abs(e) <= 5.0 + 1e-12)
    e_ref = efficiency_from_coefficients(alpha, [-0.5, 0.2, 0.0, 1.0, 1.0],
                                         [0.5, 0.01, 0.0, -0.1, 0.5])
    assert np.allclose(e_ref, [1.0, -5.0, 0.0, -5.0, 2.0])


def test_fit_all_requires_kinematics():
    t = np.linspace(0, 4, 16)
    with pytest.raises(ValueError, match='kin'):
        fit_all(ForceHistory(t, np.zeros(16), np.zeros(16)))


def test_bad_array_input():
    kin = Kinematics()
    with pytest.raises(ValueError, match='fx_hat'):
        lift_drag_from_forces([0, 1], [0, float('nan')], [0, 0], kin)
    with pytest.raises(ValueError, match='equal lengths'):
        lift_drag_from_forces([0, 1], [0, 1, 2], [0, 0], kin)
    with pytest.raises(ValueError, match='kin = None'):
        lift_drag_from_forces([0, 1], [0, 1], [0, 0], None)
    with pytest.raises(ValueError, match='cd'):
        fit_cd_alpha2([0.1, 0.2], [0.1, float('inf')])
