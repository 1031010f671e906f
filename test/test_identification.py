"""Kinematics identification, stroke detection and pairing (pure, no ROS)."""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from npam_ros.core.units import Scale
from npam_ros.estimator.identification import identify_period, initial_omega, wrap_angle
from npam_ros.estimator.streams import interpolate_pitch, Pairer, reversal_indices, \
    reversal_times, StrokeDetector

SCALE = Scale(chord=0.03, span=0.1, rho=1.2, u_inf=0.5)
RATE = 1000.0  # Hz


def stream(h0=0.03, freq=3.74, theta_m=math.radians(10), theta0=math.radians(30),
           phi=math.radians(90), psi=0.0, t_origin=0.0, periods=1.0, rate=RATE,
           h_offset=0.0, noise=0.0, seed=0):
    """Exact samples of the thesis motion (eqs. 2.32, 3.1) over ``periods`` periods.

    ``psi`` is the plunge phase at the first sample and ``t_origin`` the time
    of the first sample; relative times are used for the signals so that an
    epoch-like origin costs no precision in the data themselves.
    """
    w = 2.0 * math.pi * freq
    n = int(round(periods * rate / freq))
    tau = np.arange(n) / rate
    ph = w * tau + psi
    h = h_offset + h0 * np.sin(ph)
    hd = w * h0 * np.cos(ph)
    th = theta_m + theta0 * np.sin(ph + phi)
    thd = w * theta0 * np.cos(ph + phi)
    if noise:
        rng = np.random.default_rng(seed)
        h = h + noise * h0 * rng.standard_normal(n)
        hd = hd + noise * w * h0 * rng.standard_normal(n)
        th = th + noise * theta0 * rng.standard_normal(n)
        thd = thd + noise * w * theta0 * rng.standard_normal(n)
    return t_origin + tau, h, hd, th, thd


def assert_kinematics(ident, h0, freq, theta_m, theta0, phi, tol):
    assert ident.valid, ident.reason
    kin = ident.kinematics
    k_true = 2.0 * math.pi * freq * SCALE.time_unit
    assert ident.reduced_frequency(SCALE) == pytest.approx(k_true, rel=tol)
    assert kin.to_hat(SCALE).k == pytest.approx(k_true, rel=tol)
    assert kin.h0 == pytest.approx(h0, rel=tol)
    assert kin.theta_m == pytest.approx(theta_m, abs=tol)
    assert kin.theta0 == pytest.approx(theta0, rel=tol)
    assert abs(wrap_angle(kin.phi - phi)) < tol


def test_recovers_thesis_case_exactly():
    ident = identify_period(*stream(periods=1.0))
    assert_kinematics(ident, 0.03, 3.74, math.radians(10), math.radians(30),
                      math.radians(90), 1e-9)
    assert ident.residual_rms < 1e-9
    assert ident.periods == pytest.approx(1.0, abs=0.01)
    assert ident.to_hat(SCALE).h0 == pytest.approx(1.0, rel=1e-9)  # h0/c of the thesis


@settings(max_examples=40, deadline=None)
@given(psi=st.floats(0.0, 2 * math.pi), t_origin=st.floats(0.0, 2e9),
       freq=st.floats(0.5, 20.0), h0=st.floats(0.005, 0.1),
       theta_m=st.floats(-0.6, 0.6), theta0=st.floats(0.05, 0.9),
       phi=st.floats(-math.pi, math.pi), periods=st.floats(0.95, 2.2))
def test_recovers_random_kinematics_phase_and_origin(
        psi, t_origin, freq, h0, theta_m, theta0, phi, periods):
    t = stream(h0, freq, theta_m, theta0, phi, psi, t_origin, periods)
    ident = identify_period(*t)
    # float times near 2e9 s are quantised to 2.4e-7 s, hence 1e-5 (not 1e-9)
    assert_kinematics(ident, h0, freq, theta_m, theta0, phi, 1e-5)
    # t0 is where the plunge phase is zero (thesis time origin): h = 0 going up
    phase_t0 = 2 * math.pi * freq * (ident.t0 - t_origin) + psi
    assert abs(wrap_angle(phase_t0)) < 1e-4


@pytest.mark.parametrize('seed', range(5))
def test_recovers_kinematics_with_noise(seed):
    rng = np.random.default_rng(100 + seed)
    psi, t_origin = rng.uniform(0, 2 * math.pi), rng.uniform(0, 1e6)
    truth = dict(h0=0.03, freq=3.74, theta_m=math.radians(10), theta0=math.radians(30),
                 phi=math.radians(90))
    # 0.2 % of each channel's amplitude, three periods of the 1 kHz stream
    t = stream(**truth, psi=psi, t_origin=t_origin, periods=3.0, noise=2e-3, seed=seed)
    ident = identify_period(*t)
    assert_kinematics(ident, *truth.values(), 1e-3)
    assert 1e-3 < ident.residual_rms < 5e-3  # the residual is the noise (2e-3 per channel)


def test_plunge_offset_is_a_nuisance_parameter():
    ident = identify_period(*stream(h_offset=0.004, psi=1.0))
    assert ident.h_offset == pytest.approx(0.004, abs=1e-12)
    assert ident.kinematics.h0 == pytest.approx(0.03, rel=1e-9)


def test_initial_omega_from_reversal_timing():
    t, h, hd, th, thd = stream(periods=3.0, psi=0.3)
    w = 2 * math.pi * 3.74
    assert initial_omega(t - t[0], hd) == pytest.approx(w, rel=2e-3)
    # one period has two reversals: still within a few percent
    t, h, hd, th, thd = stream(periods=1.0, psi=0.3)
    assert initial_omega(t - t[0], hd) == pytest.approx(w, rel=5e-2)
    # fewer than two reversals: the window is taken as one period
    assert initial_omega(np.arange(100) * 1e-3, np.ones(100)) == pytest.approx(
        2 * math.pi / 0.1)


def test_non_harmonic_motion_is_invalid_with_reason():
    t, h, hd, th, thd = stream()
    square = np.sign(hd) * 0.5
    ident = identify_period(t, h, square, th, thd)
    assert not ident.valid
    assert 'residual_rms' in ident.reason and 'allowed [0, 0.1]' in ident.reason


def test_short_window_is_invalid_with_reason():
    ident = identify_period(*stream(periods=0.5), omega0=2 * math.pi * 3.74)
    assert not ident.valid
    assert ident.reason.startswith('window = 0.5') and 'allowed [0.9, inf)' in ident.reason


def test_pitch_beyond_90_degrees_is_invalid():
    ident = identify_period(*stream(theta_m=1.2, theta0=0.6))
    assert not ident.valid
    assert ident.reason.startswith('max |theta| = |theta_m| + theta0 = 1.8 rad is invalid')


@pytest.mark.parametrize('bad, name', [('nan_h', 'h (plunge) [m][3]'),
                                       ('short_th', 'theta (pitch) [rad] has 99 samples'),
                                       ('t_back', 't[50]'), ('tiny', 'allowed at least 16')])
def test_invalid_input_raises_naming_the_field(bad, name):
    t, h, hd, th, thd = (a[:100].copy() for a in stream())
    if bad == 'nan_h':
        h[3] = math.nan
    elif bad == 'short_th':
        th = th[:99]
    elif bad == 't_back':
        t[50] = t[49]
    elif bad == 'tiny':
        t, h, hd, th, thd = (a[:10] for a in (t, h, hd, th, thd))
    with pytest.raises(ValueError) as exc:
        identify_period(t, h, hd, th, thd)
    assert name in str(exc.value)


# --------------------------------------------------------------------------- strokes


def test_stroke_detector_counts_reversals_of_a_clean_sine():
    t, h, hd, th, thd = stream(periods=3.0, psi=0.1)
    idx = reversal_indices(hd)
    # hd = cos(ωt + 0.1): zero crossings at ωt + 0.1 = π/2 + nπ
    w = 2 * math.pi * 3.74
    expected = [(math.pi / 2 + n * math.pi - 0.1) / w for n in range(6)]
    expected = [x for x in expected if x <= t[-1] - t[0]]
    assert len(idx) == len(expected) == 6
    for i, x in zip(idx, expected):
        assert 0.0 <= t[i] - x < 1e-3  # declared at the first sample past the crossing
    # the interpolated crossing times are far more precise than the sampling
    assert np.allclose(reversal_times(t, hd), expected, atol=2e-6)


def test_hysteresis_rejects_noise_around_zero_velocity():
    t, h, hd, th, thd = stream(periods=3.0, psi=0.1)
    rng = np.random.default_rng(7)
    noisy = hd + 0.02 * rng.standard_normal(hd.size)  # |hd| peaks at 0.7 m/s
    assert len(reversal_indices(noisy, 0.0)) > 6  # noise makes spurious strokes...
    idx = reversal_indices(noisy, 0.1)  # ...the band does not
    assert len(idx) == 6
    assert np.allclose(reversal_times(t, noisy, 0.1), reversal_times(t, hd), atol=3e-3)


def test_stroke_detector_states():
    det = StrokeDetector(0.1)
    assert [det.update(v) for v in (0.05, 0.2, 0.05, -0.05, -0.11, -0.5, 0.09, 0.2)] == \
        [False, False, False, False, True, False, False, True]
    assert det.count == 2 and det.sign == 1
    det.reset()
    assert not det.update(-1.0) and det.sign == -1
    with pytest.raises(ValueError, match='hysteresis'):
        StrokeDetector(-1.0)


# --------------------------------------------------------------------------- pairing


def test_interpolate_pitch_exact_inside_and_outside_tolerance():
    a, b = (1000, 0.1, 1.0), (2000, 0.3, 3.0)
    assert interpolate_pitch(1000, a, b, 10) == (0.1, 1.0)
    assert interpolate_pitch(2000, a, b, 10) == (0.3, 3.0)
    th, thd = interpolate_pitch(1250, a, b, 1000)
    assert th == pytest.approx(0.15, abs=1e-15) and thd == pytest.approx(1.5, abs=1e-15)
    assert interpolate_pitch(1250, a, b, 749) is None  # the far neighbour is 750 ns away
    assert interpolate_pitch(1250, a, b, 750) is not None
    assert interpolate_pitch(1250, None, b, 10 ** 9) is None


def test_pairer_interpolates_offset_streams():
    pairer = Pairer(tolerance_ns=1_000_000)
    out = []
    for i in range(200):
        t = 5_000_000_000 + i * 1_000_000
        out += pairer.add_plunge(t, 0.001 * i, -0.001 * i)
        tp = t + 400_000  # pitch sampled 0.4 ms after the plunge
        out += pairer.add_pitch(tp, 2e-9 * (tp - 5e9), 7.0)
    assert len(out) == 199 and pairer.paired == 199  # sample 0 has no earlier neighbour
    assert pairer.unpaired == 1
    for i, s in enumerate(out, start=1):
        assert s.stamp_ns == 5_000_000_000 + i * 1_000_000
        assert s.h == 0.001 * i and s.hdot == -0.001 * i
        assert s.theta == pytest.approx(2e-9 * (s.stamp_ns - 5e9), rel=1e-12)
        assert s.thetadot == 7.0


def test_pairer_pitch_first_or_plunge_first_same_stamps():
    for pitch_first in (True, False):
        pairer = Pairer(tolerance_ns=1)
        out = []
        for i in range(50):
            t = i * 1_000_000
            calls = [lambda: pairer.add_pitch(t, float(i), 0.0),
                     lambda: pairer.add_plunge(t, 0.0, 1.0)]
            for c in (calls if pitch_first else calls[::-1]):
                out += c()
        assert [s.theta for s in out] == [float(i) for i in range(50)]
        assert pairer.pending == 0 and pairer.unpaired == 0


def test_pairer_gap_outside_tolerance_is_unpaired_and_bounded():
    pairer = Pairer(tolerance_ns=2_000_000, max_wait_ns=50_000_000)
    out = []
    for i in range(300):
        t = i * 1_000_000
        out += pairer.add_plunge(t, 0.0, 0.0)
        if not 100 <= i < 200:  # a 100 ms pitch dropout
            out += pairer.add_pitch(t, 1.0, 0.0)
    stamps = {s.stamp_ns // 1_000_000 for s in out}
    assert stamps == set(range(100)) | set(range(200, 300))
    assert pairer.unpaired == 100 and pairer.pending == 0
    # only plunge: samples are released as unpaired after max_wait, nothing piles up
    for i in range(300, 1000):
        pairer.add_plunge(i * 1_000_000, 0.0, 0.0)
    assert pairer.pending <= 51


def test_pairer_rejects_out_of_order_stamps():
    pairer = Pairer(tolerance_ns=1)
    pairer.add_pitch(10, 0.0, 0.0)
    assert pairer.add_pitch(10, 0.0, 0.0) == []
    assert pairer.rejected == 1 and 'pitch stamp = 10 ns is invalid: allowed > 10 ns' in \
        pairer.last_reject.message
    assert len(pairer.add_plunge(10, 0.0, 0.0)) == 1
    assert pairer.add_plunge(5, 0.0, 0.0) == [] and pairer.rejected == 2


def test_pairer_backward_jump_restarts_the_streams():
    pairer = Pairer(tolerance_ns=1, reset_ns=1_000_000_000)
    out = []
    for rep in range(2):  # a bag played twice: stamps jump back 2 s
        for i in range(2000):
            t = 10_000_000_000 + i * 1_000_000
            out += pairer.add_plunge(t, float(rep), 0.0) + pairer.add_pitch(t, 0.0, 0.0)
    assert len(out) == 4000 and pairer.resets == 1 and pairer.rejected == 0
    assert 'jumped back by 1.999 s' in pairer.last_reset.message
    assert [s.h for s in out[1999:2001]] == [0.0, 1.0]
    # a small step back is a reject, not a restart
    assert pairer.add_plunge(11_000_000_000, 0.0, 0.0) == [] and pairer.rejected == 1


def _stream(pairer, stamps, out):
    for t in stamps:
        out += pairer.add_plunge(int(t), 0.0, 0.0) + pairer.add_pitch(int(t), 0.0, 0.0)


def test_one_stamp_in_the_future_is_dropped_alone_and_never_becomes_the_reference():
    """A plunge stamp 0.9 s ahead: that sample alone is dropped; the next 900 are kept."""
    from npam_ros.estimator.streams import StampOutlier
    pairer, out = Pairer(tolerance_ns=1), []
    base = 10_000_000_000
    _stream(pairer, [base + i * 1_000_000 for i in range(100)], out)
    out += pairer.add_plunge(base + 100 * 1_000_000 + 900_000_000, 0.0, 0.0)   # the glitch
    out += pairer.add_pitch(base + 100 * 1_000_000, 0.0, 0.0)
    _stream(pairer, [base + i * 1_000_000 for i in range(101, 1001)], out)
    events = pairer.drain_events()
    assert [type(e) for e in events] == [StampOutlier] and events[0].stream == 'plunge'
    assert 'an outlier of +0.901 s' in events[0].message   # from the previous stamp
    assert pairer.rejected == 1 and pairer.resets == 0
    assert len(out) == 1000 and len({s.stamp_ns for s in out}) == 1000   # 0…1000 but 100


def test_uninitialised_zero_stamps_are_dropped_alone_and_a_real_pause_is_kept():
    from npam_ros.estimator.streams import StampOutlier
    pairer, out = Pairer(tolerance_ns=1), []
    base = 10_000_000_000
    for i in range(2000):
        t = base + i * 1_000_000
        if i % 250 == 125:                       # a header never filled in, every 0.25 s
            out += pairer.add_plunge(0, 0.0, 0.0)
        out += pairer.add_plunge(t, 0.0, 0.0) + pairer.add_pitch(t, 0.0, 0.0)
    events = pairer.drain_events()
    assert len(events) == 8 and all(isinstance(e, StampOutlier) for e in events)
    assert pairer.resets == 0 and len(out) == 2000
    # a real 3 s pause: the first stamp after it is held one sample, then both are kept
    late = base + 2000 * 1_000_000 + 3_000_000_000
    _stream(pairer, [late + i * 1_000_000 for i in range(10)], out)
    assert pairer.drain_events() == [] and len(out) == 2010
