"""The strokes during a change against the settings they are flown at (held_settings)."""

import math

import numpy as np
import pytest

from npam_ros.analysis import held_settings as H
from npam_ros.analysis import maneuvers as M
from npam_ros.analysis.statistics import ErrorStats, StrokeStats
from npam_ros.core.kinematics import Kinematics
from npam_ros.core.motion import Ramp, Setting
from npam_ros.core.resources import REFERENCE_DIR
from npam_ros.io.force_history import read_force_history

# k-thm-down's line: k 1.41 -> 1.10 and theta_m 10 -> 0 deg together
START, END = Setting.from_degrees(1.0, 1.41, 10, 30, 90), Setting.from_degrees(1.0, 1.10, 0,
                                                                               30, 90)
RAMP = Ramp(START, END, 8.9, 17.8)


def _stats(v):
    return ErrorStats(v, v, 0.0, 10)


def _stroke(t0, t1, phase, cz, ct=0.1):
    return StrokeStats(0, 'up', t0, t1, _stats(ct), _stats(cz), phase)


def _held(name, kin, cz, ct=0.1):
    return H.HeldSetting(name, kin, ct, cz, 10)


def test_setting_fraction_on_and_off_the_line():
    """Both changed parameters agree (k and θm a quarter, half, all of the way); a setting
    with only one of them moved, or a held parameter changed, is off the line."""
    for f in (0.0, 0.25, 0.5, 0.75, 1.0, -1.0):
        kin = Kinematics.from_degrees(1.0, 1.41 - 0.31 * f, 10 - 10 * f, 30, 90)
        assert H.setting_fraction(kin, RAMP) == pytest.approx(f, abs=1e-12)
    assert math.isnan(H.setting_fraction(Kinematics.from_degrees(1.0, 1.255, 10, 30, 90), RAMP))
    assert math.isnan(H.setting_fraction(Kinematics.from_degrees(0.9, 1.255, 5, 30, 90), RAMP))
    assert math.isnan(H.setting_fraction(Kinematics.from_degrees(1.0, 1.41, 10, 30, 90),
                                         Ramp(START, START, 1.0, 2.0)))     # changes nothing
    assert H.on_line(Kinematics.from_degrees(1.0, 1.255, 5, 30, 90), [RAMP])
    assert not H.on_line(Kinematics.from_degrees(1.0, 1.72, 20, 30, 90), [RAMP])  # fraction -1
    assert not H.on_line(None, [RAMP])


def test_expected_error_is_the_held_error_at_the_settings_of_each_stroke():
    """Held Cz 0.4 at the start and 0.2 at the end, linear between: a stroke over the whole
    change is flown at s(τ) whose mean over symmetric samples is ½ (s(τ) + s(1 − τ) = 1),
    so 0.3; strokes before and after it, 0.4 and 0.2; without a held run at an end, NaN."""
    pts = H.on_ramp([_held('end', Kinematics.from_degrees(1.0, 1.10, 0, 30, 90), 0.2),
                     _held('start', Kinematics.from_degrees(1.0, 1.41, 10, 30, 90), 0.4),
                     _held('beyond', Kinematics.from_degrees(1.0, 1.72, 20, 30, 90), 9.0)],
                    RAMP)
    assert [h.name for _, h in pts] == ['start', 'end']            # 'beyond': fraction −1
    strokes = [_stroke(2.0, 4.0, 'before', 0.5), _stroke(8.9, 17.8, 'during', 0.45),
               _stroke(20.0, 22.0, 'after', 0.3), _stroke(22.0, 24.0, 'after', 0.1)]
    assert H.expected_error(strokes, RAMP, pts, 'during') == pytest.approx(0.3, abs=1e-12)
    assert H.expected_error(strokes, RAMP, pts, 'after') == pytest.approx(0.2, abs=1e-12)
    assert H.expected_error(strokes, RAMP, pts, 'before') == pytest.approx(0.4, abs=1e-12)
    assert H.expected_error(strokes, RAMP, pts, 'during', 'ct') == pytest.approx(0.1)
    # the second half of the change alone: s > ½ there, closer to the end's 0.2
    late = [_stroke(13.35, 17.8, 'during', 0.3)]
    assert 0.2 < H.expected_error(late, RAMP, pts, 'during') < 0.25
    assert math.isnan(H.expected_error(strokes, RAMP, pts[:1], 'during'))
    assert math.isnan(H.expected_error(strokes[:1], RAMP, pts, 'during'))   # none during


def test_settings_section_rows_ratios_and_figure(tmp_path):
    """One row per held run; a maneuver with held runs at both ends of its line gets its
    measured / held ratios and a figure; one without them gets neither."""
    held = [_held('start', Kinematics.from_degrees(1.0, 1.41, 10, 30, 90), 0.4),
            _held('mid', Kinematics.from_degrees(1.0, 1.255, 5, 30, 90), 0.3),
            _held('end', Kinematics.from_degrees(1.0, 1.10, 0, 30, 90), 0.2)]
    strokes = [_stroke(8.9, 17.8, 'during', 0.45), _stroke(20.0, 22.0, 'after', 0.25)]
    other = Ramp(START, Setting.from_degrees(0.6, 1.41, 10, 30, 90), 8.9, 17.8)
    text = '\n'.join(H.settings_section(held, {'combo': (RAMP, strokes),
                                               'h0': (other, strokes)}, tmp_path, tmp_path))
    assert '| mid | 1.255 | 5 | 1 | 30 | 90 | 10 | 0.100 | 0.300 |' in text
    assert '| combo | start (0.00), mid (0.50), end (1.00) | 0.450 | 0.300 | 1.50 | 0.250 | ' \
        '0.200 | 1.25 | 1.80 |' in text
    assert '| h0 |' not in text
    assert '![combo against the held settings](combo_held.png)' in text
    assert (tmp_path / 'combo_held.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert not (tmp_path / 'h0_held.png').exists()


def test_held_setting_keeps_the_strokes_of_its_span_and_refuses_none():
    kin = Kinematics.from_degrees(1.0, 1.41, 10, 30, 90)
    T = kin.period
    strokes = [_stroke(1.2 * T, 1.6 * T, 'after', 0.2), _stroke(5.5 * T, 5.99 * T, 'after', 0.4),
               _stroke(6.1 * T, 6.5 * T, 'after', 9.0)]
    h = H.held_setting('r', kin, strokes)
    assert (h.cz, h.strokes) == (pytest.approx(0.3), 2)
    with pytest.raises(ValueError, match=r'^r: strokes after the first period = 0 is invalid'):
        H.held_setting('r', kin, strokes[2:])


def test_a_held_run_is_scored_as_the_maneuvers_strokes_before_their_change(tmp_path):
    """Case 1003 held, flown by the marched path: until k-thm-down's change the maneuver is
    the same motion, flown by the same estimator, against another OpenFOAM run of the same
    motion, so their strokes of the second period agree (measured 0.472 / 0.452 both)."""
    import shutil
    for ext in ('csv', 'json'):
        shutil.copy(REFERENCE_DIR / f'1003.{ext}', tmp_path)
    (tmp_path / 'maneuvers').mkdir()
    shutil.copy(REFERENCE_DIR / 'maneuvers' / 'k-thm-down.csv', tmp_path / 'maneuvers')
    held = M.held_runs(tmp_path / 'maneuvers', [tmp_path], progress=False)
    assert [h.name for h in held] == ['1003']
    ref = read_force_history(tmp_path / 'maneuvers' / 'k-thm-down.csv')
    man = M.compare_onboard(ref, models=(M.MARCHED,))[M.MARCHED[0]]['strokes']
    own = M.compare_onboard(read_force_history(tmp_path / '1003.csv'),
                            models=(M.MARCHED,))[M.MARCHED[0]]['strokes']
    before = [s for s in man if s.phase == 'before']
    assert len(before) == 2
    for a, b in zip(before, own[:2]):
        assert a.t_start == pytest.approx(b.t_start, abs=0.02)
        assert a.cz.eps_avg == pytest.approx(b.cz.eps_avg, abs=0.005)
        assert a.ct.eps_avg == pytest.approx(b.ct.eps_avg, abs=0.005)
    # periods 2 to 6: ten strokes and the two quarter strokes at the ends
    assert held[0].strokes == len(own) == 11
    assert held[0].cz == pytest.approx(np.mean([s.cz.eps_avg for s in own]), abs=1e-12)
