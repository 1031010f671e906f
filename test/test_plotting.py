"""Tests of npam_ros.analysis.plotting: the figures are written as valid, non-trivial PNGs."""

import struct

import numpy as np
import pytest

from npam_ros.io.force_history import ForceHistory
from npam_ros.core.kinematics import Kinematics
from npam_ros.analysis.plotting import plot_ct_cz, plot_forces_periods

PNG_MAGIC = b'\x89PNG\r\n\x1a\n'


def _check_png(path, min_bytes=15000):
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC
    assert data[12:16] == b'IHDR'
    width, height = struct.unpack('>II', data[16:24])
    assert width >= 400 and height >= 300
    assert data.rstrip(b'\x00')[-8:-4] == b'IEND'
    assert len(data) > min_bytes, len(data)


def test_plot_ct_cz(tmp_path):
    kin = Kinematics.from_degrees(theta_m_deg=10, phi_deg=90)
    t = kin.period_samples(400)
    ref = (1.0 + np.cos(2 * kin.k * t), 2.0 * np.sin(kin.k * t))
    model = (0.9 + np.cos(2 * kin.k * t + 0.1), 1.8 * np.sin(kin.k * t))
    t2 = 4 * kin.period + kin.period_samples(97)          # its own grid, later periods
    other = (t2, 0.5 + 0 * t2, np.sin(kin.k * t2))
    out = plot_ct_cz(t, kin.period, {'DNS reference': ref, 'NPAM option 1': model,
                                     'other': other},
                     h_hat=kin.plunge(t), path=tmp_path / 'ctcz.png', title='MAS 1003')
    _check_png(tmp_path / 'ctcz.png')
    assert out.endswith('ctcz.png')


def test_plot_ct_cz_bad_input(tmp_path):
    t = np.linspace(0, 1, 10)
    with pytest.raises(ValueError, match='series'):
        plot_ct_cz(t, 1.0, {}, path=tmp_path / 'x.png')
    with pytest.raises(ValueError, match='equal lengths'):
        plot_ct_cz(t, 1.0, {'a': (t, t[:5])}, path=tmp_path / 'x.png')
    with pytest.raises(ValueError, match='period'):
        plot_ct_cz(t, 0.0, {'a': (t, t)}, path=tmp_path / 'x.png')


def test_plot_forces_periods(tmp_path):
    kin = Kinematics()
    t = np.arange(3 * 300) * (kin.period / 300)
    m = np.floor(t / kin.period)
    h = ForceHistory(t, np.sin(kin.k * t) + 0.05 * m, np.cos(kin.k * t), kinematics=kin)
    plot_forces_periods(h, kin.period, path=tmp_path / 'fp.png', title='MAS 0000')
    _check_png(tmp_path / 'fp.png')
    plot_forces_periods(h, kin.period, path=tmp_path / 'fp01.png', periods=(0, 1))
    _check_png(tmp_path / 'fp01.png')
    with pytest.raises(ValueError, match='periods'):
        plot_forces_periods(h, kin.period, path=tmp_path / 'no.png', periods=(0, 3))
