"""The time-domain comparison of maneuvers (npam_ros.analysis.comparison) and its commands.

A maneuver's reference (metadata ``motion`` a ramp) is compared sample by
sample in time after the first period, a periodic one is folded onto one
period exactly as before; ``npam compare`` and the replay comparison say
which method they used.
"""

import json
import math

import numpy as np
import pytest

from npam_ros.analysis import comparison as C
from npam_ros.cli.main import main
from npam_ros.core.kinematics import Kinematics
from npam_ros.core.motion import motion_dict, Ramp, Setting
from npam_ros.core.resources import REFERENCE_DIR
from npam_ros.io.force_history import ForceHistory, read_force_history, write_force_history

RAMP = Ramp.stroke_aligned(Setting.from_degrees(1.0, 1.41, 10, 30, 90),
                           Setting.from_degrees(1.0, 1.10, 10, 30, 90), 2.0, 2.0)
"""k 1.41 → 1.10 after two periods over two periods (the k-down maneuver's law)."""
FOLDED = ('one period at 2000 phase points; model: last 5 periods phase-averaged, '
          'reference: last 5 periods phase-averaged')


def _maneuver(fx, fz, t=None, motion=RAMP) -> ForceHistory:
    """A maneuver history of ``fx(t̂)``, ``fz(t̂)`` on ``t`` (default 0 … 30 at 0.01)."""
    t = np.arange(1, 3001) * 0.01 if t is None else t
    return ForceHistory(t, fx(t), fz(t), h_hat=motion.plunge(t), theta=motion.pitch(t),
                        metadata={'motion': json.dumps(motion_dict(motion)),
                                  'maneuver': 'test ramp'})


def _ref():
    return _maneuver(lambda t: -0.2 + 0.3 * np.sin(1.3 * t), lambda t: 0.5 * np.cos(0.7 * t))


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_a_maneuver_against_itself_scores_zero_in_the_time_domain():
    ref = _ref()
    comp = C.compare_histories(ref, ref, C.reference_motion(ref))
    assert comp.ct.eps_avg == 0.0 and comp.ct.eps_max == 0.0 and comp.cz.sigma == 0.0
    assert comp.method.startswith('time domain, sample by sample after the first period')
    assert all(s.ct.eps_max == 0.0 and s.cz.eps_max == 0.0 for s in comp.strokes)


def test_a_known_offset_gives_the_known_eps_on_the_samples_after_the_first_period():
    """F̂x + 0.1 is Ct − 0.2 (Ct = −2 F̂x); F̂z − 0.05 is Cz − 0.1; compared from t̂ = T̂ only.

    The model is on another time grid (interpolated linearly: exact for a
    line) and wrong by 10 before the first period, which must not count.
    """
    ref = _maneuver(lambda t: 0.02 * t - 0.3, lambda t: 0.4 - 0.01 * t)
    period = RAMP.period
    t_model = np.linspace(0.0, 30.5, 977)
    model = ForceHistory(t_model, 0.02 * t_model - 0.3 + 0.1 + 10.0 * (t_model < period - 0.05),
                         0.4 - 0.01 * t_model - 0.05)
    comp = C.compare_in_time(model, ref, RAMP)
    assert comp.ct.eps_avg == pytest.approx(0.2, abs=1e-12)
    assert comp.ct.eps_max == pytest.approx(0.2, abs=1e-12)
    assert comp.ct.sigma == pytest.approx(0.0, abs=1e-12)
    assert comp.cz.eps_avg == pytest.approx(0.1, abs=1e-12)
    n_after = int(np.sum(ref.t_hat >= period))
    assert comp.ct.n == n_after and comp.t_hat[0] >= period
    assert f'{n_after} reference samples' in comp.method
    assert all(s.ct.eps_avg == pytest.approx(0.2, abs=1e-12) for s in comp.strokes)
    # a model that ends before the first period is refused, in one line naming the span
    with pytest.raises(ValueError, match=r'model t_hat spans \[0, 4\] is invalid: allowed to '
                                         r'overlap the reference after its first period'):
        C.compare_in_time(ForceHistory(np.linspace(0, 4, 50), np.zeros(50), np.zeros(50)),
                          ref, RAMP)


def test_strokes_end_at_the_plunge_reversals_and_carry_the_phase_of_the_change():
    """One stroke per π of the phase ψ after the first period, labelled by the change."""
    ref = _ref()
    comp = C.compare_in_time(ref, ref, RAMP)
    psi = RAMP.phase(np.array([RAMP.period, ref.t_hat[-1]]))
    assert abs(len(comp.strokes) - (psi[1] - psi[0]) / math.pi) <= 1.5
    for s in comp.strokes:
        mid = np.array([0.5 * (s.t_start + s.t_end)])
        assert np.sign(RAMP.plunge_rate(mid)[0]) == (1 if s.direction == 'up' else -1)
        assert s.phase == ('before' if s.t_end < RAMP.t_a else 'after' if s.t_start > RAMP.t_b
                           else 'during')
    assert [s.phase for s in comp.strokes] == sorted(
        (s.phase for s in comp.strokes), key=['before', 'during', 'after'].index)
    assert comp.as_dict()['strokes'][0]['phase'] == 'before'
    # during / after: strokes during the change twice as wrong as after it -> 2
    strokes = [C.StrokeError(i, 'up', 0, 1, err, err, ph) for i, (ph, err) in enumerate(
        (('during', C.error_stats(np.full(4, 0.4), np.zeros(4))),
         ('after', C.error_stats(np.full(4, 0.2), np.zeros(4)))))]
    assert C.during_over_after(strokes) == {'ct': pytest.approx(2.0), 'cz': pytest.approx(2.0)}


def test_a_periodic_reference_still_folds_exactly_as_before():
    """compare_histories of a harmonic motion is compare_periods, figure for figure; a known
    offset over six periods gives the known ε in the folded method."""
    kin = Kinematics.from_degrees(1.0, 1.41, 10, 30, 90)
    t = np.linspace(0, 6 * kin.period, 6 * 400, endpoint=False)
    ref = ForceHistory(t, -0.1 + 0.3 * np.sin(kin.k * t), 0.5 * np.cos(kin.k * t),
                       kinematics=kin)
    model = ForceHistory(t, ref.fx_hat + 0.05, ref.fz_hat - 0.1, kinematics=kin)
    assert C.reference_motion(ref) is kin and C.is_periodic(kin)
    a, b = C.compare_histories(model, ref, kin), C.compare_periods(model, ref, kin)
    assert a.as_dict() == b.as_dict() and a.method == FOLDED
    assert a.ct.eps_avg == pytest.approx(0.1, abs=1e-12)
    assert a.cz.eps_avg == pytest.approx(0.2, abs=1e-12)
    # the period [0, T̂) from mid-upstroke: up, down, up (split at the reversals)
    assert [s.direction for s in a.strokes] == ['up', 'down', 'up']
    assert all(s.phase == '' for s in a.strokes)
    assert 'phase' not in a.as_dict()['strokes'][0]


def test_compare_of_a_maneuver_file_is_in_the_time_domain_and_plots_the_strokes(
        capsys, tmp_path):
    ref = _ref()
    write_force_history(tmp_path / 'ref.csv', ref)
    model = _maneuver(lambda t: -0.2 + 0.3 * np.sin(1.3 * t) - 0.125,
                      lambda t: 0.5 * np.cos(0.7 * t))   # Ct + 0.25, Cz exact
    write_force_history(tmp_path / 'model.csv', model)
    png = tmp_path / 'strokes.png'
    code, out, _ = run(capsys, 'compare', '--reference', str(tmp_path / 'ref.csv'), '--model',
                       str(tmp_path / 'model.csv'), '--plot', str(png), '--json')
    assert code == 0
    d = json.loads(out)
    assert d['comparison']['ct']['eps_avg'] == pytest.approx(0.25, abs=1e-12)
    assert d['comparison']['cz']['eps_avg'] == pytest.approx(0.0, abs=1e-15)
    assert d['comparison']['method'].startswith('time domain, sample by sample after the '
                                                'first period')
    assert d['comparison']['during_over_after']['ct'] == pytest.approx(1.0)
    assert png.read_bytes()[:4] == b'\x89PNG' and d['plot'] == str(png)
    code, out, _ = run(capsys, 'compare', '--reference', str(tmp_path / 'ref.csv'), '--model',
                       str(tmp_path / 'model.csv'), '--max-eps-ct', '0.2')
    assert code == 1 and 'compared over  ' in out and 'time domain' in out
    assert '(up, before)' in out and ', during)' in out and ', after)' in out


def test_compare_refuses_what_a_maneuver_or_a_periodic_reference_cannot_take(
        capsys, tmp_path):
    write_force_history(tmp_path / 'ref.csv', _ref())
    code, _, err = run(capsys, 'compare', '--reference', str(tmp_path / 'ref.csv'),
                       '--k', '1.2')
    assert code == 2 and err.count('\n') == 1
    assert '--k is invalid with a maneuver reference: allowed none' in err
    code, _, err = run(capsys, 'compare', '--reference', str(tmp_path / 'ref.csv'),
                       '--param', 'model:=vortx')
    assert code == 2 and err.count('\n') == 1
    assert "model = 'vortx' is invalid: allowed one of npam, extended, vortex" in err
    other = _maneuver(np.sin, np.cos, motion=Ramp(RAMP.start, Setting.from_degrees(
        1.0, 1.2, 10, 30, 90), RAMP.t_a, RAMP.t_b))
    write_force_history(tmp_path / 'other.csv', other)
    code, _, err = run(capsys, 'compare', '--reference', str(tmp_path / 'ref.csv'),
                       '--model', str(tmp_path / 'other.csv'))
    assert code == 2 and 'metadata motion = ' in err and "allowed the reference's" in err
    code, _, err = run(capsys, 'compare', '--reference',
                       str(REFERENCE_DIR / '1003.csv'), '--param', 'model:=vortex')
    assert code == 2 and '--param model:=vortex is invalid with a periodic reference' in err
    code, out, err = run(capsys, 'predict', '--reference', str(tmp_path / 'ref.csv'))
    assert code == 2 and err.count('\n') == 1 and out == ''
    assert 'is a maneuver (its motion does not repeat): allowed a periodic reference' in err
    assert f'npam compare --reference {tmp_path / "ref.csv"} --param model:=vortex' in err


def test_compare_of_a_shipped_maneuver_runs_the_onboard_estimator_offline(capsys):
    """Without --model: the estimator's offline twin on the maneuver's states, as the
    maneuvers study scores it (npam_ros.analysis.maneuvers)."""
    from npam_ros.analysis.maneuvers import onboard_history, score_maneuver
    from npam_ros.estimator import EstimatorConfig
    path = REFERENCE_DIR / 'maneuvers' / 'k-down.csv'
    code, out, _ = run(capsys, 'compare', '--reference', str(path), '--param',
                       'model:=extended', '--json')
    assert code == 0
    d = json.loads(out)
    ref = read_force_history(path)
    r = score_maneuver(onboard_history(ref, EstimatorConfig(update_worker='inline',
                                                            model='extended')), ref)
    assert d['comparison']['ct'] == r['ct'].as_dict()
    assert d['comparison']['cz'] == r['cz'].as_dict()
    assert d['model'].startswith('onboard estimator offline (run_offline), model extended')
    assert d['maneuver'] == 'frequency ramp down, k 1.41 -> 1.10'
