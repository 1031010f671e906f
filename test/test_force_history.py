"""Tests of npam_ros.io.force_history: the CSV format and the period helpers."""

import math
import re

import numpy as np
import pytest

from npam_ros.analysis.fitting import fit_all, forces_from_lift_drag
from npam_ros.io.force_history import (ForceHistory, last_periods, phase_average,
                                       read_force_history, resample_period, whole_periods,
                                       write_force_history)
from npam_ros.core.kinematics import Kinematics

GOOD = """# npam-force-history v1
# case: 1003
# k: 1.41
# h0: 1.0
# theta_m_deg: 10
# theta0_deg: 30
# phi_deg: 90
# source: OpenFOAM v1912 pimpleFoam, mesh L1, dt 7.4e-4
t_hat,fx_hat,fz_hat,h_hat,theta
{rows}"""


def _rows(n=10, bad=None):
    lines = []
    for i in range(n):
        cells = [f'{0.1 * i:.3f}', f'{0.01 * i}', f'{-0.02 * i}', '0.0', '0.1745']
        if bad is not None and bad[0] == i:
            cells[bad[1]] = bad[2]
        lines.append(','.join(cells))
    return '\n'.join(lines) + '\n'


def _write(tmp_path, text, name='f.csv'):
    p = tmp_path / name
    p.write_text(text, encoding='utf-8')
    return p


def test_read_documented_example(tmp_path):
    h = read_force_history(_write(tmp_path, GOOD.format(rows=_rows())))
    assert len(h) == 10
    assert h.t_hat[3] == pytest.approx(0.3)
    assert h.fz_hat[2] == pytest.approx(-0.04)
    assert h.theta[0] == pytest.approx(0.1745)
    assert h.metadata['case'] == '1003'
    assert h.metadata['source'].startswith('OpenFOAM v1912')
    kin = h.kinematics
    assert kin.k == 1.41 and kin.h0 == 1.0
    assert kin.theta_m == pytest.approx(math.radians(10))
    assert kin.phi == pytest.approx(math.radians(90))


def test_read_robust_variants(tmp_path):
    text = ('\ufeff# a free comment without colon\n\n'
            '  Extra , FZ_HAT ,T_Hat,  fx_hat \r\n'
            + ''.join(f' junk{i} , {-0.5 * i} , {i}.0 , {2.0 * i}  \r\n# mid comment\n'
                      for i in range(8))
            + '\n')
    h = read_force_history(_write(tmp_path, text))
    assert np.allclose(h.t_hat, np.arange(8.0))
    assert np.allclose(h.fx_hat, 2.0 * np.arange(8))
    assert np.allclose(h.fz_hat, -0.5 * np.arange(8))
    assert h.h_hat is None and h.theta is None and h.kinematics is None


def test_read_whitespace_separated(tmp_path):
    text = 't_hat fx_hat fz_hat\n' + ''.join(f'{i} {i} {-i}\n' for i in range(9))
    h = read_force_history(_write(tmp_path, text))
    assert np.allclose(h.fz_hat, -np.arange(9))


def test_round_trip_is_bit_exact(tmp_path):
    kin = Kinematics.from_degrees(theta_m_deg=20, phi_deg=130, beta_deg=15)
    t = np.linspace(0.0, 3 * kin.period, 301)
    rng = np.random.default_rng(7)
    h = ForceHistory(t_hat=t, fx_hat=rng.normal(size=t.size), fz_hat=rng.normal(size=t.size),
                     h_hat=kin.plunge(t), theta=kin.pitch(t), metadata={'Case': '2005'},
                     kinematics=kin)
    p = tmp_path / 'rt.csv'
    write_force_history(p, h)
    assert p.read_text().startswith('# npam-force-history v1\n')
    g = read_force_history(p)
    for name in ('t_hat', 'fx_hat', 'fz_hat', 'h_hat', 'theta'):
        assert np.array_equal(getattr(g, name), getattr(h, name)), name
    assert g.metadata['case'] == '2005'
    assert g.kinematics.k == kin.k and g.kinematics.h0 == kin.h0
    for f in ('theta_m', 'theta0', 'phi', 'beta'):
        assert getattr(g.kinematics, f) == pytest.approx(getattr(kin, f), abs=1e-15)


def test_round_trip_without_optional_columns(tmp_path):
    t = np.arange(8.0)
    h = ForceHistory(t, np.ones(8), np.zeros(8))
    p = tmp_path / 'min.csv'
    write_force_history(p, h)
    g = read_force_history(p)
    assert g.h_hat is None and g.theta is None and g.kinematics is None
    assert np.array_equal(g.fx_hat, h.fx_hat)


def _error(tmp_path, text):
    p = _write(tmp_path, text, 'bad.csv')
    with pytest.raises(ValueError) as info:
        read_force_history(p)
    msg = str(info.value)
    assert str(p) in msg
    return msg


def test_error_empty_file(tmp_path):
    assert 'empty' in _error(tmp_path, '')
    assert 'empty' in _error(tmp_path, '# npam-force-history v1\n# k: 1.41\n\n')


def test_error_missing_column(tmp_path):
    msg = _error(tmp_path, 't_hat,fx_hat,h_hat\n' + '0,1,2\n' * 8)
    assert ':1:' in msg and 'fz_hat' in msg


def test_error_non_numeric(tmp_path):
    msg = _error(tmp_path, GOOD.format(rows=_rows(bad=(4, 1, 'abc'))))
    # header is on line 9, so row 4 (0-based) is line 14; fx_hat is column 2.
    assert re.search(r':14: column \'fx_hat\' \(column 2\) = \'abc\'', msg), msg


@pytest.mark.parametrize('cell', ['nan', 'NaN', 'inf', '-Infinity'])
def test_error_nan_inf(tmp_path, cell):
    msg = _error(tmp_path, GOOD.format(rows=_rows(bad=(2, 2, cell))))
    assert ':12:' in msg and "'fz_hat'" in msg and 'finite' in msg


def test_error_non_increasing_time(tmp_path):
    msg = _error(tmp_path, GOOD.format(rows=_rows(bad=(5, 0, '0.400'))))
    assert ':15:' in msg and "'t_hat'" in msg and 'strictly increasing' in msg


def test_error_too_few_rows(tmp_path):
    msg = _error(tmp_path, GOOD.format(rows=_rows(n=7)))
    assert '7 data rows' in msg and 'at least 8' in msg


def test_error_short_row(tmp_path):
    text = GOOD.format(rows=_rows()) + '1.5,0.1\n'
    msg = _error(tmp_path, text)
    assert ':20:' in msg and '2 cells' in msg


def test_error_incomplete_kinematics(tmp_path):
    text = '# k: 1.41\n# h0: 1\nt_hat,fx_hat,fz_hat\n' + ''.join(f'{i},0,0\n' for i in range(8))
    msg = _error(tmp_path, text)
    assert 'theta_m_deg' in msg and 'missing' in msg


def test_error_invalid_kinematics_value(tmp_path):
    text = GOOD.replace('# k: 1.41', '# k: -1').format(rows=_rows())
    msg = _error(tmp_path, text)
    assert 'k (reduced frequency)' in msg and '(0, inf)' in msg


def test_error_wrong_format_tag(tmp_path):
    assert 'format tag' in _error(tmp_path, GOOD.replace('v1', 'v9').format(rows=_rows()))


def test_dataclass_validation():
    with pytest.raises(ValueError, match='t_hat'):
        ForceHistory(np.array([0.0, 1.0, 1.0] + list(range(2, 7))), np.zeros(8), np.zeros(8))
    with pytest.raises(ValueError, match='fz_hat has 7 samples'):
        ForceHistory(np.arange(8.0), np.zeros(8), np.zeros(7))
    with pytest.raises(ValueError, match='at least 8'):
        ForceHistory(np.arange(7.0), np.zeros(7), np.zeros(7))


def _multi_period(kin, n_per=200, periods=6.0, phase_noise=True):
    t = np.arange(int(n_per * periods)) * (kin.period / n_per)
    base = np.sin(kin.k * t)
    # period-to-period variation that averages to zero over consecutive pairs
    m = np.floor(t / kin.period + 1e-9)
    wobble = 0.1 * (-1.0) ** m if phase_noise else 0.0
    return ForceHistory(t, base + wobble, np.cos(kin.k * t), h_hat=kin.plunge(t),
                        kinematics=kin)


def test_last_periods():
    kin = Kinematics()
    h = _multi_period(kin, periods=5.5)
    assert whole_periods(h, kin.period) == (0, 5)
    last2 = last_periods(h, kin.period, 2)
    assert len(last2) == 400
    assert last2.t_hat[0] == pytest.approx(3 * kin.period)
    assert last2.t_hat[-1] < 5 * kin.period
    with pytest.raises(ValueError, match=r'n_periods = 6 is invalid: allowed \[1, 5\]'):
        last_periods(h, kin.period, 6)
    with pytest.raises(ValueError, match='period'):
        last_periods(h, -1.0, 1)


def test_last_period_endpoint_excluded_sampling_counts_as_whole():
    kin = Kinematics()
    h = _multi_period(kin, periods=3.0)        # last sample at 3T - dt
    assert whole_periods(h, kin.period) == (0, 3)
    assert len(last_periods(h, kin.period, 1)) == 200


def test_phase_average_removes_alternating_wobble():
    kin = Kinematics()
    h = _multi_period(kin, periods=4.0)
    avg = phase_average(h, kin.period, n_bins=100)
    assert len(avg) == 100
    assert avg.t_hat[0] == 0.0 and avg.t_hat[-1] < kin.period
    assert np.allclose(avg.fx_hat, np.sin(kin.k * avg.t_hat), atol=1e-3)
    assert np.allclose(avg.fz_hat, np.cos(kin.k * avg.t_hat), atol=1e-3)
    assert np.allclose(avg.h_hat, kin.plunge(avg.t_hat), atol=1e-3)
    assert avg.metadata['phase_averaged_periods'] == '4'
    five = phase_average(_multi_period(kin, periods=7.0), kin.period, 100, n_periods=5)
    # 5 periods with alternating +-0.1: one uncancelled wobble / 5 = 0.02
    assert np.allclose(np.abs(five.fx_hat - np.sin(kin.k * five.t_hat)), 0.02, atol=1e-3)
    with pytest.raises(ValueError, match='n_bins'):
        phase_average(h, kin.period, 4)


def test_resample_period():
    kin = Kinematics()
    t = 10 * kin.period + kin.period_samples(500)
    grid, y = resample_period(t, np.cos(kin.k * t), kin.period, 64)
    assert grid.size == 64 and grid[1] == pytest.approx(kin.period / 64)
    assert np.allclose(y, np.cos(kin.k * grid), atol=1e-4)
    with pytest.raises(ValueError, match='n'):
        resample_period(t, t, kin.period, 3)


def test_fit_after_phase_average_recovers_constants():
    kin = Kinematics.from_degrees(theta_m_deg=10, phi_deg=90)
    t = np.arange(5 * 1000) * (kin.period / 1000) + 0.37   # arbitrary start
    hd = kin.plunge_rate(t)
    eps, u = np.arctan(hd), np.sqrt(1 + hd ** 2)
    alpha = kin.pitch(t) - eps
    fx, fz = forces_from_lift_drag(np.where(alpha >= 0, 1.5, -0.4), 0.08 + 3 * alpha ** 2,
                                   eps, u)
    h = ForceHistory(t, fx, fz, kinematics=kin)
    one = last_periods(h, kin.period, 1)
    res = fit_all(one)
    assert res.k1_alpha2 == pytest.approx(0.08, abs=1e-6)
    assert res.k2_alpha2 == pytest.approx(3.0, abs=1e-6)
    assert res.cl_pos == pytest.approx(1.5, abs=1e-6)
