"""The estimator's ``model = extended``: the shipped file, updates and per-sample forces."""

from dataclasses import replace
import json
import math

import numpy as np
import pytest

from npam_ros.core.units import KinematicsSI, Scale
from npam_ros.estimator import (compute_update, EstimatorConfig, EstimatorCore, ExtendedSampler,
                                SampleForce)
from npam_ros.models.constants import DEFAULT_PATH, load_extended, model_from_dict, \
    model_to_dict, save_extended
from npam_ros.models.momentum import induced_velocity
from npam_ros.models.unsteady import ExtendedConstants, harmonic_accelerations, Motion, \
    motion_basis, Terms
from npam_ros.models.cases import reference_path

SCALE = Scale(0.03, 0.1, 1.2, 0.5, 0.25)
NOMINAL = KinematicsSI(0.03, 3.74, math.radians(10), math.radians(30), math.radians(90))
T0_NS = 1_765_000_000_000_000_000


def stream(n, kin=NOMINAL, psi=0.4, rate=1000.0):
    """Samples of the thesis motion: stamps [ns], h, ḣ, θ, θ̇ (SI) and t̂ of each."""
    w = 2 * math.pi * kin.frequency
    tau = np.arange(n) / rate
    ph = w * tau + psi
    stamps = T0_NS + np.round(tau * 1e9).astype(np.int64)
    h, hd = kin.h0 * np.sin(ph), w * kin.h0 * np.cos(ph)
    th = kin.theta_m + kin.theta0 * np.sin(ph + kin.phi)
    thd = w * kin.theta0 * np.cos(ph + kin.phi)
    k = kin.to_hat(SCALE).k
    return stamps, h, hd, th, thd, ph / k


def feed(core, n, **kw):
    stamps, h, hd, th, thd, t_hat = stream(n, **kw)
    events = []
    for i in range(n):
        events += core.add_plunge(int(stamps[i]), float(h[i]), float(hd[i]))
        events += core.add_pitch(int(stamps[i]), float(th[i]), float(thd[i]))
    forces = {e.stamp_ns: e.force for e in events if isinstance(e, SampleForce)}
    return stamps, t_hat, forces, events


CONSTS = ExtendedConstants(cl_pos=0.5, cl_neg=0.5, cl_sin=2.9, cd0=0.0, cd2=2.3)


def model_file(tmp_path, terms: Terms, consts=CONSTS):
    base = load_extended().model
    path = tmp_path / 'ext.json'
    save_extended(str(path), 'test', replace(base, terms=terms, constants=consts), ['x'], {})
    return str(path)


def test_shipped_file_loads_and_names_cases_we_ship():
    d = load_extended()
    assert d.path == DEFAULT_PATH and d.model.terms.added_mass and d.model.terms.rotational
    assert d.fitted_on and all(reference_path(c) is not None for c in d.fitted_on)
    assert d.model.constants.g_am == 1.0 and d.model.constants.g_rot == 1.0  # theory gains
    # a round trip through the file's JSON object is the identity
    again = model_from_dict(model_to_dict(d.label, d.model, d.fitted_on, d.provenance))
    assert again.model == d.model and again.fitted_on == d.fitted_on


@pytest.mark.parametrize('text, match', [
    ('{', 'not JSON'),
    ('[]', 'allowed a JSON object'),
    ('{"terms": {}}', 'constants is missing'),
    ('{"terms": {"wagner": "foo"}, "constants": {}}', "wagner = 'foo' is invalid"),
    ('{"terms": {}, "constants": {"cl_x": 1}}', r'constants\.cl_x is invalid'),
    ('{"terms": {}, "constants": {"cd0": NaN}}', 'cd0'),
])
def test_bad_model_files_are_rejected_naming_the_field(tmp_path, text, match):
    p = tmp_path / 'bad.json'
    p.write_text(text)
    with pytest.raises(ValueError, match=match):
        load_extended(str(p))
    with pytest.raises(ValueError, match="extended_file = '.*bad.json' is invalid"):
        EstimatorConfig(model='extended', extended_file=str(p)).validate()


def test_model_parameter_choices_and_missing_file():
    with pytest.raises(ValueError, match="model = 'npam3' is invalid: allowed one of npam, "
                       'extended'):
        EstimatorConfig(model='npam3').validate()
    with pytest.raises(ValueError, match='No such file'):
        EstimatorConfig(model='extended', extended_file='/nonexistent.json').validate()
    assert EstimatorConfig(model='extended').validate().model == 'extended'


def test_harmonic_accelerations_are_those_of_the_motion():
    kin = NOMINAL.to_hat(SCALE)
    t = kin.period_samples(50)
    m = Motion.from_kinematics(kin, t)
    hdd, thdd = harmonic_accelerations(kin.k, kin.plunge(t), m.theta, kin.theta_m)
    np.testing.assert_allclose(hdd, m.hddot, atol=1e-12)
    np.testing.assert_allclose(thdd, m.thetaddot, atol=1e-12)


def test_per_sample_force_without_lag_equals_the_library_basis(tmp_path):
    """No Wagner lag: each wrench is Σ c_j B_j of the exact motion (closed-form accelerations)."""
    path = model_file(tmp_path, Terms(added_mass=True, rotational=True, sine_lift=True))
    cfg = EstimatorConfig(model='extended', extended_file=path)
    core = EstimatorCore(cfg)
    upd = core.update
    assert upd.model == 'extended' and upd.converged and upd.source == 'nominal'
    stamps, t_hat, forces, _ = feed(core, 120)    # before the first stroke update
    kin = NOMINAL.to_hat(SCALE)
    model = load_extended(path).model
    iv = upd.state.state.induced
    # the update's induced velocity is momentum theory's for its mean forces (eq. 2.76)
    mom = induced_velocity(-upd.mean_force_x / SCALE.force_unit,
                           upd.mean_force_z / SCALE.force_unit, kin.h0)
    assert (iv.u, iv.w) == pytest.approx((mom.u, mom.w), rel=1e-6)
    basis = motion_basis(Motion.from_kinematics(kin, t_hat), model.terms, iv, 0.25)
    fx = sum(getattr(model.constants, k) * b[0] for k, b in basis.items())
    fz = sum(getattr(model.constants, k) * b[1] for k, b in basis.items())
    got = np.array([forces[int(s)] for s in stamps])
    np.testing.assert_allclose(got[:, 0], -fx * SCALE.force_unit, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(got[:, 2], fz * SCALE.force_unit, rtol=1e-9, atol=1e-15)
    assert np.all(got[:, 1] == 0.0)
    # the update's means are the period means of these forces (self-consistent, Option 2)
    full = motion_basis(Motion.from_kinematics(kin, kin.period_samples(4096)), model.terms,
                        iv, 0.25, cell_average=True)
    mz = sum(getattr(model.constants, k) * b[1].mean() for k, b in full.items())
    assert upd.mean_force_z == pytest.approx(mz * SCALE.force_unit, rel=1e-6)


def test_jones_lag_settles_to_the_periodic_lag(tmp_path):
    """With the causal Jones filter the stream's force tends to the periodic-filter force."""
    terms = Terms(added_mass=True, rotational=True, sine_lift=True, wagner='jones')
    path = model_file(tmp_path, terms)
    core = EstimatorCore(EstimatorConfig(model='extended', extended_file=path,
                                         update_worker='inline'))
    n_per = int(round(1000 / NOMINAL.frequency))
    stamps, t_hat, forces, events = feed(core, 16 * n_per)
    act = core.active
    assert act.source == 'identified' and act.converged
    iv = act.state.state.induced
    kin = NOMINAL.to_hat(SCALE)
    model = load_extended(path).model
    t_last = t_hat[-n_per:]
    # periodic reference: the same circulation lagged by Jones' transfer function per harmonic
    tp = kin.period_samples(4096)
    ref = motion_basis(Motion.from_kinematics(kin, tp), replace(terms, wagner='jones'), iv,
                       0.25, kin.beta, kin.k)
    fz = sum(getattr(model.constants, k) * b[1] for k, b in ref.items())
    ref_z = np.interp(np.mod(t_last, kin.period), tp, fz, period=kin.period)
    got_z = np.array([forces[int(s)][2] for s in stamps[-n_per:]]) / SCALE.force_unit
    amp = np.ptp(ref_z)
    assert np.max(np.abs(got_z - ref_z)) < 0.005 * amp  # measured 0.0014
    # and the lag matters: the unlagged force differs by much more than that
    plain = motion_basis(Motion.from_kinematics(kin, tp), replace(terms, wagner='none'), iv,
                         0.25)
    fz0 = sum(getattr(model.constants, k) * b[1] for k, b in plain.items())
    plain_z = np.interp(np.mod(t_last, kin.period), tp, fz0, period=kin.period)
    assert np.max(np.abs(plain_z - ref_z)) > 0.1 * amp


def test_option1_takes_the_induced_velocity_from_the_input_means():
    cfg = EstimatorConfig(model='extended', option=1, mean_force_x=2e-4, mean_force_z=5e-4)
    upd = compute_update(cfg, NOMINAL)
    assert upd.state is not None and upd.iterations == 1
    expect = induced_velocity(-2e-4 / SCALE.force_unit, 5e-4 / SCALE.force_unit, 1.0)
    got = upd.state.state.induced
    assert (got.u, got.w) == pytest.approx((expect.u, expect.w), rel=1e-12)


def test_lag_state_carries_over_updates_and_runs_are_reproducible():
    cfg = EstimatorConfig(model='extended', update_worker='inline')
    a = EstimatorCore(cfg)
    b = EstimatorCore(cfg)
    fa = feed(a, 900)[2]
    fb = feed(b, 900)[2]
    assert fa == fb                       # deterministic, bit for bit
    assert a.active.source == 'identified' and isinstance(a.active.state, ExtendedSampler)
    assert a.active.state.state.x1 is not None


def test_diagnostics_name_the_model():
    upd = compute_update(EstimatorConfig(model='extended'), NOMINAL)
    kv = dict(upd.status())
    assert kv['model'] == 'extended' and kv['coefficients'] == 'extended:shipped'
    assert dict(compute_update(EstimatorConfig(), NOMINAL).status())['model'] == 'npam'


def test_file_json_is_plain_numbers():
    raw = json.loads(open(DEFAULT_PATH).read())
    assert all(isinstance(v, float) for v in raw['constants'].values())


def test_an_edited_model_file_is_read_again(tmp_path):
    path = model_file(tmp_path, Terms(added_mass=True))
    a = EstimatorConfig(model='extended', extended_file=path).extended_model()
    raw = json.loads(open(path).read())
    raw['constants']['cd2'] = 9.5
    import os
    st = os.stat(path)
    with open(path, 'w') as fh:
        json.dump(raw, fh)
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))
    b = EstimatorConfig(model='extended', extended_file=path).extended_model()
    assert a.constants.cd2 == 2.3 and b.constants.cd2 == 9.5


def test_symmetric_motion_gives_a_symmetric_estimate_from_the_first_periods():
    """θm = 0: Ct(t + T/2) = Ct(t) by symmetry.  The lag starts on the period-mean
    circulation, so its slow pole (≈ 2.5 periods) leaves no transient (was 8 % in
    period 6 when it started on the first sample's circulation)."""
    kin = KinematicsSI(0.03, 3.74, 0.0, math.radians(30), math.radians(70))
    core = EstimatorCore(EstimatorConfig(model='extended', nominal_theta_m=0.0,
                                         nominal_phi=math.radians(70), update_worker='inline'))
    n = 6 * 268
    stamps, t_hat, forces, _ = feed(core, n, kin=kin, psi=0.0)
    t = (stamps - stamps[0]) * 1e-9
    ct = np.array([2 * forces[int(s)][0] for s in stamps])
    period = 1 / 3.74
    for k in (1, 2, 4):
        base = k * period + 1e-6
        ph = np.linspace(0.0, 0.5 * period, 200, endpoint=False)
        a = np.interp(base + ph, t, ct)
        b = np.interp(base + ph + 0.5 * period, t, ct)
        assert np.max(np.abs(a - b)) < 0.01 * np.ptp(a), k


@pytest.mark.parametrize('values', [{'model': 'extended'},
                                    {'model': 'vortex', 'vortex_path': 'march'},
                                    {'model': 'npam', 'coefficient_source': 'explicit',
                                     'cl_pos': 1.2, 'cl_neg': -0.8, 'cd_pos': 1.1,
                                     'cd_neg': 0.7}],
                         ids=['extended', 'vortex-march', 'npam'])
def test_mirrored_states_give_the_mirrored_wrench(values):
    """States mirrored in the stroke plane (ĥ → −ĥ, θ → −θ, the nominal θm too) give the
    mirrored wrench to round-off once the start has left the filters: F_x the same, F_z
    and the pitching moment (torque.y) of opposite sign.  NPAM's Cl± and Cd± swap with the
    mirror (α_eff changes sign); its moment does not: x_cp± stay tied to the sign of α_eff,
    so only its force is checked."""
    from npam_ros.analysis.maneuvers import state_samples
    from npam_ros.core.kinematics import Kinematics
    from npam_ros.estimator import run_offline
    cfg = EstimatorConfig(update_worker='inline').with_values(values)
    swap = {'nominal_theta_m': -cfg.nominal_theta_m}
    if values['model'] == 'npam':
        swap.update(cl_pos=-values['cl_neg'], cl_neg=-values['cl_pos'],
                    cd_pos=values['cd_neg'], cd_neg=values['cd_pos'])
    kin = Kinematics.from_degrees(theta_m_deg=10.0, phi_deg=90.0)
    states = list(state_samples(kin, cfg.scale, 7 * kin.period))
    a = run_offline(cfg, states)
    b = run_offline(cfg.with_values(swap), [(j, s, -p, -v) for j, s, p, v in states])
    assert np.array_equal(a.stamps_ns, b.stamps_ns)
    late = slice(len(a.stamps_ns) * 5 // 7, None)            # the last two periods
    f, g = a.forces[late], b.forces[late]
    scale = np.abs(f).max()
    assert np.abs(f[:, 0] - g[:, 0]).max() < 1e-12 * scale
    assert np.abs(f[:, 2] + g[:, 2]).max() < 1e-12 * scale
    assert np.abs(f[:, 2]).max() > 0.1 * scale                 # not a zero force
    if values['model'] != 'npam':
        ty, tyb = a.torques[late, 1], b.torques[late, 1]
        assert np.abs(ty).max() > 0.0
        assert np.abs(ty + tyb).max() < 1e-12 * np.abs(ty).max()
