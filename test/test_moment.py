"""Pitching moment and power of the models: closed forms, statics, the per-sample path."""

from dataclasses import replace
import json
import math

import numpy as np
import pytest

from npam_ros.core.conventions import (moment_coefficient, power_coefficient,
                                       propulsive_efficiency, torque_to_wing_frame)
from npam_ros.core.kinematics import Kinematics
from npam_ros.models.constants import load_extended, model_from_dict
from npam_ros.models.moment import (centre_of_pressure, moment_of_normal_force, normal_force,
                                    npam_cop, npam_cop_table, npam_moment, NpamCop,
                                    separation_shape, write_npam_cop_table)
from npam_ros.models.momentum import InducedVelocity
from npam_ros.models.unsteady import (added_mass_force, added_mass_moment, ExtendedConstants,
                                      ExtendedModel, Motion, noncirculatory_moment, Terms,
                                      theodorsen_garrick)

ZERO = InducedVelocity(0.0, 0.0)


def test_noncirculatory_moment_is_theodorsens_at_small_angles():
    """Small heave and pitch about three pivots: M̂_nc → Theodorsen's non-circulatory moment,
    the error O(amplitude²) (ratio 4 on halving the amplitude)."""
    for pivot in (0.0, 0.25, 0.6):
        err = []
        for amp in (0.02, 0.01):
            kin = Kinematics(h0=amp, k=1.2, theta_m=0.0, theta0=amp, phi=1.0)
            t = kin.period_samples(400)
            got = noncirculatory_moment(Motion.from_kinematics(kin, t), pivot)
            lin = theodorsen_garrick(kin, t, pivot).m_noncirculatory
            err.append(np.abs(got - lin).max() / np.abs(lin).max())
        assert err[0] < 2e-3
        assert err[0] / err[1] == pytest.approx(4.0, rel=0.05)


def test_noncirculatory_moment_is_kirchhoff_less_munks_three_quarter_chord_moment():
    """M̂_nc = M̂_Kirchhoff + (π/4) v_c v_{n,¾} at large angles and a tilted stroke."""
    kin = Kinematics(h0=1.0, k=1.41, theta_m=0.3, theta0=0.5, phi=1.2, beta=0.2)
    t = kin.period_samples(300)
    mo = Motion.from_kinematics(kin, t)
    pivot = 0.3
    vc = mo.hdot * np.sin(mo.theta - kin.beta) + np.cos(mo.theta)
    vn34 = mo.hdot * np.cos(mo.theta - kin.beta) - np.sin(mo.theta) - (0.75 - pivot) * mo.thetadot
    expected = added_mass_moment(mo, pivot, kin.beta) + 0.25 * math.pi * vc * vn34
    np.testing.assert_allclose(noncirculatory_moment(mo, pivot, kin.beta), expected, atol=1e-13)


def test_heave_moment_moves_with_the_pivot_as_statics_says():
    """Pure heave is one motion for any pivot: the moment changes by Δx_p × the normal force."""
    kin = Kinematics(h0=1.0, k=1.41, theta_m=0.2, theta0=0.0)
    mo = Motion.from_kinematics(kin, kin.period_samples(200))
    fx, fz = added_mass_force(mo, 0.25)
    fn = normal_force(fx, fz, mo.theta)
    diff = noncirculatory_moment(mo, 0.7) - noncirculatory_moment(mo, 0.25)
    np.testing.assert_allclose(diff, (0.7 - 0.25) * fn, atol=1e-13)


def test_centre_of_pressure_law_and_moment_of_a_normal_force():
    assert centre_of_pressure(0.0, 0.25, 0.4) == 0.25            # attached: the quarter chord
    assert centre_of_pressure(math.pi / 2, 0.25, 0.25) == pytest.approx(0.5)   # a plate ⟂ V
    assert separation_shape(-0.3, 'abs_sin') == pytest.approx(math.sin(0.3))
    assert separation_shape(-0.3) == pytest.approx(math.sin(0.3) ** 2)
    with pytest.raises(ValueError, match='cop law'):
        separation_shape(0.1, 'cubic')
    # a normal force aft of the pivot pitches the nose down
    assert moment_of_normal_force(1.0, 0.5, 0.25) == pytest.approx(-0.25)
    assert normal_force(0.0, 1.0, 0.0) == 1.0 and normal_force(1.0, 0.0, math.pi / 2) == 1.0


def _model(terms=None, pivot=0.25, **consts):
    terms = terms or Terms(added_mass=True, rotational=True, wagner='none', sine_lift=True)
    return ExtendedModel(ExtendedConstants(cl_pos=0.0, cl_neg=0.0, cl_sin=math.pi, cd0=0.02,
                                           cd2=2.0, **consts), terms, pivot)


def test_circulatory_force_at_the_quarter_chord_has_no_moment_about_it():
    """Centre of pressure ¼ (theory) and no added mass: M̂ ≡ 0 about c/4, and about another
    pivot the moment of the normal force at c/4, ``(x_p − ¼) F̂_n``."""
    kin = Kinematics(h0=1.0, k=1.41, theta_m=0.17, theta0=0.52, phi=1.57)
    iv = InducedVelocity(0.1, -0.2)
    terms = Terms(rotational=True, wagner='theodorsen', sine_lift=True)
    _, _, _, m, _, parts = _model(terms).wrench(kin, iv, 256)
    np.testing.assert_allclose(m, 0.0, atol=1e-14)
    assert set(parts) == {'circulatory'}
    t, fx, fz, m, _, _ = _model(terms, pivot=0.4).wrench(kin, iv, 256)
    np.testing.assert_allclose(m, (0.4 - 0.25) * normal_force(fx, fz, kin.pitch(t)),
                               atol=1e-13)


def test_moment_constants_are_linear_and_separate_circulatory_from_noncirculatory():
    kin = Kinematics(h0=1.0, k=1.41, theta_m=0.17, theta0=0.52, phi=1.0)
    base = _model(xcp0=0.3, xcp_sep=0.4, g_am_moment=0.7)
    t, fx, fz, m, contrib, parts = base.wrench(kin, ZERO, 200)
    np.testing.assert_allclose(parts['circulatory'] + parts['noncirculatory'], m, atol=1e-14)
    mo = Motion.from_kinematics(kin, t)
    np.testing.assert_allclose(parts['noncirculatory'], 0.7 * noncirculatory_moment(mo),
                               atol=1e-14)
    ax, az = contrib['added_mass']
    alpha = mo.theta - np.arctan2(mo.hdot, 1.0)
    xcp = centre_of_pressure(alpha, 0.3, 0.4)
    np.testing.assert_allclose(parts['circulatory'], moment_of_normal_force(
        normal_force(fx - ax, fz - az, mo.theta), xcp), atol=1e-13)
    r = base.predict(kin, 200, mean_forces=(0.0, 0.0))
    assert r.cm == pytest.approx(moment_coefficient(r.m)) and r.m.shape == (200,)


@pytest.mark.parametrize('formulation,beta,law',
                         [('wind', 0.0, 'sin2'), ('chord', 0.17, 'abs_sin'),
                          ('wind', -0.1, 'abs_sin')])
def test_per_sample_wrench_equals_the_vectorised_one(formulation, beta, law):
    """``ExtendedState.wrench_scalar`` (plain floats) = ``ExtendedModel.wrench`` to round-off,
    its force = ``force_scalar``'s exactly; with Jones' lag the force is force_scalar's too."""
    kin = Kinematics(h0=0.9, k=1.3, theta_m=0.15, theta0=0.5, phi=1.2, beta=beta)
    terms = Terms(formulation=formulation, added_mass=True, rotational=True, sine_lift=True,
                  lev=True, cop_law=law)
    model = ExtendedModel(ExtendedConstants(cl_pos=0.4, cl_neg=-0.3, cl_sin=3.0, cl_lev=0.5,
                                            g_am=0.9, g_rot=1.1, g_am_moment=0.8, xcp0=0.27,
                                            xcp_sep=0.35), terms, 0.3)
    iv = InducedVelocity(0.05, -0.1)
    n = 300
    t, fx, fz, m, _, _ = model.wrench(kin, iv, n, cell_average=False)
    mo = Motion.from_kinematics(kin, t)
    rows = list(zip(mo.hdot, mo.hddot, mo.theta, mo.thetadot, mo.thetaddot))
    st, st_f = model.state(iv, kin.period / n, beta), model.state(iv, kin.period / n, beta)
    w = np.array([st.wrench_scalar(*map(float, r)) for r in rows])
    f = np.array([st_f.force_scalar(*map(float, r)) for r in rows])
    np.testing.assert_allclose(w[:, 0], fx, atol=1e-12)
    np.testing.assert_allclose(w[:, 1], fz, atol=1e-12)
    np.testing.assert_allclose(w[:, 2], m, atol=1e-12)
    np.testing.assert_array_equal(w[:, :2], f)
    assert all(type(x) is float for x in st.wrench_scalar(*map(float, rows[0])))
    lagged = replace(model, terms=replace(terms, wagner='jones'))
    a, b = lagged.state(iv, 0.01, beta), lagged.state(iv, 0.01, beta)
    for r in rows:
        assert a.wrench_scalar(*map(float, r))[:2] == b.force_scalar(*map(float, r))


def test_extended_model_with_theory_constants_has_theodorsens_moment_at_small_amplitude():
    """Theory lift (π sin 2α), Kramer and added mass at gain 1, C(k), centre of pressure ¼,
    no induced velocity: Theodorsen's moment about the pivot, error O(amplitude²)."""
    terms = Terms(induced=False, added_mass=True, rotational=True, wagner='theodorsen',
                  sine_lift=True)
    model = ExtendedModel(ExtendedConstants(cl_pos=0.0, cl_neg=0.0, cl_sin=math.pi, cd0=0.0,
                                            cd2=0.0), terms, 0.4)
    err = []
    for amp in (0.02, 0.01):
        kin = Kinematics(h0=amp, k=1.0, theta_m=0.0, theta0=amp, phi=1.3)
        r = model.predict(kin, 512)
        lin = theodorsen_garrick(kin, r.t, 0.4)
        err.append(np.abs(r.m - lin.m).max() / np.abs(lin.m).max())
    assert err[0] < 5e-3
    assert err[0] / err[1] == pytest.approx(4.0, rel=0.1)


def test_old_extended_files_load_with_theory_moment_constants(tmp_path):
    """A file written before the moment (no moment constants, no cop_law) loads, with the
    theory values: gain 1, centre of pressure ¼, no aft movement, the sin² law."""
    doc = {'label': 'old', 'terms': {'added_mass': True}, 'constants': {'cd0': 0.01}}
    m = model_from_dict(doc).model
    assert (m.constants.g_am_moment, m.constants.xcp0, m.constants.xcp_sep) == (1.0, 0.25, 0.0)
    assert m.terms.cop_law == 'sin2'
    p = tmp_path / 'old.json'
    p.write_text(json.dumps(doc))
    assert load_extended(str(p)).model == m
    with pytest.raises(ValueError, match='cop_law'):
        model_from_dict({'terms': {'cop_law': 'x'}, 'constants': {}})


def test_vortex_file_moment_law_round_trip(tmp_path):
    """A vortex file without a moment law gives None (the angular-impulse moment); a law
    written into it loads back, and the parameters are kept."""
    from npam_ros.models.constants import (DEFAULT_VORTEX, load_vortex, load_vortex_moment,
                                           save_vortex_moment)
    from npam_ros.models.moment import MomentLaw
    p = tmp_path / 'v.json'
    doc = json.loads(DEFAULT_VORTEX.read_text())
    doc.pop('moment', None)
    p.write_text(json.dumps(doc))
    assert load_vortex_moment(p) is None
    law = MomentLaw(0.29, 0.16, 0.0, 'sin2')
    save_vortex_moment(p, law, {'note': 'test'})
    assert load_vortex_moment(p) == law and load_vortex(p) == load_vortex(DEFAULT_VORTEX)
    doc = json.loads(p.read_text())
    doc['moment']['xcp1'] = 0.1
    p.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match='xcp1'):
        load_vortex_moment(p)
    with pytest.raises(ValueError, match='cop law'):
        MomentLaw(cop_law='cubic')


def test_the_wrench_law_holds_the_pitch_added_mass_at_its_gain():
    """``ScalarMomentLaw.wrench`` with pitch_gain γ: the force + (γ − 1) F̂_p of the vectorised
    ``pitch_added_mass_force`` and the moment law's moment of that force, per sample, to
    round-off; with γ = 1 the force is untouched."""
    from npam_ros.models.moment import MomentLaw
    from npam_ros.models.unsteady import (force_law_moment, pitch_added_mass_force,
                                          ScalarMomentLaw)
    kin = Kinematics(h0=0.9, k=1.3, theta_m=0.15, theta0=0.5, phi=2.0, beta=0.1)
    t = kin.period_samples(200)
    mo = Motion.from_kinematics(kin, t)
    fx, fz = 0.3 * np.cos(kin.k * t), 1.2 * np.sin(kin.k * t + 0.4)
    law = MomentLaw(0.29, 0.16, 0.0, 'sin2')
    px, pz = pitch_added_mass_force(mo, 0.3, kin.beta)
    want_x, want_z = fx + (0.68 - 1) * px, fz + (0.68 - 1) * pz
    want_m = force_law_moment(mo, want_x, want_z, law, 0.3, kin.beta)
    sl = ScalarMomentLaw(law, 0.3, kin.beta, 0.68)
    got = np.array([sl.wrench(*map(float, r)) for r in zip(
        fx, fz, mo.hdot, mo.hddot, mo.theta, mo.thetadot, mo.thetaddot)])
    np.testing.assert_allclose(got[:, 0], want_x, atol=1e-12)
    np.testing.assert_allclose(got[:, 1], want_z, atol=1e-12)
    np.testing.assert_allclose(got[:, 2], want_m, atol=1e-12)
    one = ScalarMomentLaw(law, 0.3, kin.beta)
    assert one.wrench(0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7)[:2] == (0.1, 0.2)


def test_vortex_file_pitch_gain_round_trip_and_refusal(tmp_path):
    """Without a force object the gain is theory, 1; written, it loads back with the rest
    kept; out of [0, 2] or not a number it is refused naming the field."""
    from npam_ros.models.constants import (DEFAULT_VORTEX, load_vortex, load_vortex_moment,
                                           load_vortex_pitch_gain, save_vortex_force)
    assert load_vortex_pitch_gain() == 1.0
    p = tmp_path / 'v.json'
    p.write_text(DEFAULT_VORTEX.read_text())
    save_vortex_force(p, 0.7, {'note': 'test'})
    assert load_vortex_pitch_gain(p) == 0.7
    assert load_vortex(p) == load_vortex() and load_vortex_moment(p) == load_vortex_moment()
    for bad in (2.5, 'x', -0.1):
        doc = json.loads(p.read_text())
        doc['force']['pitch_added_mass_gain'] = bad
        p.write_text(json.dumps(doc))
        with pytest.raises(ValueError, match='force.pitch_added_mass_gain'):
            load_vortex_pitch_gain(p)


def test_new_vortex_parameters_drop_the_law_fitted_on_the_old_force(tmp_path):
    """save_vortex over the shipped file: the same parameters (to round-off) keep its moment
    law and pitch gain; a new LESP_c drops both, says so, and the file then serves none."""
    from dataclasses import replace
    from npam_ros.models.constants import (DEFAULT_VORTEX, load_vortex, load_vortex_moment,
                                           load_vortex_pitch_gain, save_vortex,
                                           save_vortex_force)
    p = tmp_path / 'v.json'
    p.write_text(DEFAULT_VORTEX.read_text())
    save_vortex_force(p, 0.7, {'note': 'test'})
    law, params = load_vortex_moment(p), load_vortex(p)
    assert law is not None
    nudged = replace(params, suction=params.suction * (1 + 1e-15))
    assert save_vortex(p, nudged, {'note': 'same'}) == []
    assert load_vortex_moment(p) == law and load_vortex_pitch_gain(p) == 0.7
    assert save_vortex(p, replace(params, lesp_crit=0.25), {'note': 'new'}) == ['moment',
                                                                                'force']
    assert load_vortex_moment(p) is None and load_vortex_pitch_gain(p) == 1.0
    assert load_vortex(p).lesp_crit == 0.25
    assert save_vortex(tmp_path / 'new.json', params, {}) == []      # no file before


def test_npam_moment_extension_and_its_table(tmp_path):
    """NPAM's moment: its whole normal force at x_cp± per sign of α_eff; the table round trip."""
    cop = NpamCop('1003', 0.35, 0.45)
    theta = np.array([0.3, 0.3, -0.2])
    fx, fz = np.array([0.1, -0.2, 0.0]), np.array([1.0, -0.5, 2.0])
    alpha = np.array([0.1, -0.1, 0.0])
    fn = fx * np.sin(theta) + fz * np.cos(theta)
    np.testing.assert_allclose(npam_moment(fx, fz, theta, alpha, cop, 0.25),
                               (0.25 - np.array([0.35, 0.45, 0.35])) * fn)
    np.testing.assert_allclose(npam_moment(fx, fz, theta, alpha, NpamCop('x', 0.25, 0.25)), 0.0)
    path = write_npam_cop_table(tmp_path / 'cop.csv', [(cop, {'rms': 0.1}),
                                                       (NpamCop('2000', 0.3, 0.2), {})],
                                ['fitted on our DNS'])
    table = npam_cop_table(path)
    assert table['1003'].xcp_neg == pytest.approx(0.45) and set(table) == {'1003', '2000'}
    assert npam_cop('2000', path).xcp_pos == pytest.approx(0.3)
    with pytest.raises(ValueError, match='9999'):
        npam_cop('9999', path)
    bad = tmp_path / 'bad.csv'
    bad.write_text('case,xcp_pos\n1003,0.3\n')
    with pytest.raises(ValueError, match='row 1'):
        npam_cop_table(bad)


def test_power_of_a_plate_in_pure_heave_by_hand():
    """ḣ = h0 k cos kt̂: a damping force F̂z = −b ḣ costs C_P = 2 b ḣ², mean b (h0 k)²; the
    added-mass force −(π/4) ḧ costs nothing on average; a moment M̂ against θ̇ costs −2 M̂ θ̇."""
    kin = Kinematics(h0=0.8, k=1.2, theta_m=0.0, theta0=0.0)
    t = kin.period_samples(1000)
    hd, hdd = kin.plunge_rate(t), kin.plunge_accel(t)
    b = 0.7
    cp = power_coefficient(0.0 * t, -b * hd, 0.0, hd, 0.0)
    np.testing.assert_allclose(cp, 2.0 * b * hd ** 2, atol=1e-14)
    assert cp.mean() == pytest.approx(b * (0.8 * 1.2) ** 2, rel=1e-12)
    assert power_coefficient(0.0, -0.25 * math.pi * hdd, 0.0, hd, 0.0).mean() == \
        pytest.approx(0.0, abs=1e-12)
    # a tilted stroke: only the force along e_p does work; the moment with θ̇
    beta = 0.3
    assert power_coefficient(1.0, 0.0, 0.0, 2.0, 0.0, beta) == pytest.approx(-4.0 * math.sin(beta))
    assert power_coefficient(0.0, 0.0, -0.5, 0.0, 2.0) == pytest.approx(2.0)
    assert propulsive_efficiency(0.2, 0.8) == pytest.approx(0.25)
    assert math.isnan(propulsive_efficiency(-0.1, 0.8))
    assert math.isnan(propulsive_efficiency(0.1, -0.8))


def test_nose_up_moment_is_negative_torque_about_the_wing_frames_y():
    """REP-103 wing frame (x forward, y left, z up): a nose-up pitch turns x towards +z, which
    is a negative rotation about +y."""
    assert torque_to_wing_frame(0.3) == (0.0, -0.3, 0.0)
    # the rotation about +y by a small angle a maps x = (1, 0, 0) to (cos a, 0, −sin a):
    a = 0.01
    ry = np.array([[math.cos(a), 0.0, math.sin(a)], [0.0, 1.0, 0.0],
                   [-math.sin(a), 0.0, math.cos(a)]])
    assert (ry @ [1.0, 0.0, 0.0])[2] < 0.0          # positive about +y: nose down
