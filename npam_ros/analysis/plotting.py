"""Figures in the style of the thesis (matplotlib, Agg backend, files only).

* :func:`plot_ct_cz` — C_t and C_z over one period against t/T̂, model lines
  against the reference, the plunge position ĥ = h/c dashed on a secondary
  axis (figures 4.1–4.12); a third panel of the pitching moment
  ``C_m = 2 M̂`` (about the pivot, nose up > 0) when the reference and a
  model both have one.
* :func:`plot_forces_periods` — F̂x and F̂z of two periods overlaid against
  t/T̂, to judge periodicity (figures 3.4–3.5).

Times are t̂ = t U∞/c and the phase t/T̂ is taken about the kinematics time
origin (t̂ = 0 is mid up-stroke).  Nothing is ever shown on a display.
"""

from __future__ import annotations

import os
from typing import Dict, Optional, Sequence, Tuple, Union

import matplotlib

matplotlib.use('Agg', force=True)

import matplotlib.pyplot as plt  # noqa: E402  (backend must be chosen first)
import numpy as np  # noqa: E402

from npam_ros.io.force_history import whole_periods  # noqa: E402
from npam_ros.core.validation import check_array, check_positive  # noqa: E402

PathLike = Union[str, 'os.PathLike[str]']
Series = Union[Tuple[Sequence[float], Sequence[float]],
               Tuple[Sequence[float], Sequence[float], Sequence[float]],
               Tuple[Sequence[float], Sequence[float], Sequence[float],
                     Optional[Sequence[float]]]]


def save_figure(fig, path: PathLike, dpi: int = 110, title: Optional[str] = None,
                rect: Optional[Tuple[float, float, float, float]] = None) -> str:
    """Title ``fig`` (when given), lay it out within ``rect``, write ``path`` (PNG), close it.

    Returns ``path`` as a string.  Every figure of the package ends here, so
    a figure is never left open and the layout is the same for all.
    """
    if title:
        fig.suptitle(title)
    if rect is None:
        fig.tight_layout()
    else:
        fig.tight_layout(rect=rect)
    out = os.fspath(path)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out


def _folded(t: np.ndarray, y: np.ndarray, period: float) -> Tuple[np.ndarray, np.ndarray]:
    """Fold ``y(t)`` onto one period: phase t/T̂ sorted in [0, 1], closed at 1.

    The first sample is repeated at phase + 1 so that the curve of a periodic
    signal closes the period.
    """
    ph = np.mod(t, period) / period
    order = np.argsort(ph, kind='stable')
    ph, y = ph[order], y[order]
    return np.append(ph, ph[0] + 1.0), np.append(y, y[0])


def plot_ct_cz(t_hat, period: float, series: Dict[str, Series], h_hat=None,
               path: PathLike = 'ct_cz.png', title: Optional[str] = None,
               reference_label: Optional[str] = None, dpi: int = 120) -> str:
    """Plot C_t and C_z over one period against t/T̂ (thesis figures 4.1–4.12); return the path.

    ``series`` maps a label to ``(ct, cz)`` sampled at ``t_hat`` (c/U∞), or to
    ``(t, ct, cz)`` with its own times, or ``(t, ct, cz, cm)`` with the
    moment coefficient ``C_m = 2 M̂`` (None: no moment).  Each series is
    folded onto one period about the time origin; give one period (or a
    phase average) per series.  The series named ``reference_label``
    (default: a label containing "ref", "dns" or "cfd", else none) is drawn
    as a thick black line.  A C_m panel is added when the reference and at
    least one other series have a moment.  ``h_hat`` (h/c at ``t_hat``) is
    drawn dashed on a secondary axis.
    """
    period = check_positive('period (T_hat = 2 pi / k)', period)
    t = check_array('t_hat (time)', t_hat, min_len=2)
    if not series:
        raise ValueError('series = {} is invalid: allowed at least one (ct, cz) series')
    if reference_label is None:
        for label in series:
            if any(w in label.lower() for w in ('ref', 'dns', 'cfd', 'openfoam')):
                reference_label = label
                break

    def moment_of(data):
        return data[3] if len(data) == 4 else None
    with_cm = [label for label, data in series.items() if moment_of(data) is not None]
    panel_cm = reference_label in with_cm and len(with_cm) >= 2
    fig, axes = plt.subplots(3 if panel_cm else 2, 1, figsize=(8.0, 9.0 if panel_cm else 6.4),
                             sharex=True)
    colours = iter(plt.rcParams['axes.prop_cycle'].by_key()['color'])
    for label, data in series.items():
        if len(data) in (3, 4):
            ts = check_array(f'series[{label!r}] t', data[0], min_len=2)
            ct, cz = data[1], data[2]
        elif len(data) == 2:
            ts, (ct, cz) = t, data
        else:
            raise ValueError(f'series[{label!r}] has {len(data)} arrays: allowed '
                             f'(ct, cz), (t, ct, cz) or (t, ct, cz, cm)')
        ct = check_array(f'series[{label!r}] ct', ct, min_len=2)
        cz = check_array(f'series[{label!r}] cz', cz, min_len=2)
        if not (ct.size == cz.size == ts.size):
            raise ValueError(f'series[{label!r}] has lengths t={ts.size}, ct={ct.size}, '
                             f'cz={cz.size}: allowed equal lengths')
        if label == reference_label:
            style = dict(color='k', lw=2.0, zorder=3)
        else:
            style = dict(color=next(colours, None), lw=1.4, zorder=4)
        axes[0].plot(*_folded(ts, ct, period), label=label, **style)
        axes[1].plot(*_folded(ts, cz, period), label=label, **style)
        if panel_cm and moment_of(data) is not None:
            cm = check_array(f'series[{label!r}] cm', moment_of(data), min_len=2)
            if cm.size != ts.size:
                raise ValueError(f'series[{label!r}] has lengths t={ts.size}, cm={cm.size}: '
                                 'allowed equal lengths')
            axes[2].plot(*_folded(ts, cm, period), label=label, **style)
    if h_hat is not None:
        h = check_array('h_hat (plunge h/c)', h_hat, min_len=2)
        if h.size != t.size:
            raise ValueError(f'h_hat has {h.size} samples: allowed {t.size} (len of t_hat)')
        for ax in axes:
            ax2 = ax.twinx()
            h_line, = ax2.plot(*_folded(t, h, period), 'k--', lw=0.9, alpha=0.6,
                               label=r'$h/c$ (right axis)')
            ax2.set_ylabel(r'$h/c$')
            ax.set_zorder(ax2.get_zorder() + 1)   # curves above the h line
            ax.patch.set_visible(False)
    axes[0].set_ylabel(r'$C_t = -2\hat F_x$')
    axes[1].set_ylabel(r'$C_z = 2\hat F_z$')
    if panel_cm:
        axes[2].set_ylabel(r'$C_m = 2\hat M$ (nose up)')
    axes[-1].set_xlabel(r'$t/T$')
    axes[-1].set_xlim(0.0, 1.0)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.axhline(0.0, color='0.6', lw=0.6)
    handles, labels = axes[0].get_legend_handles_labels()
    if h_hat is not None:
        handles.append(h_line)
        labels.append(h_line.get_label())
    axes[0].legend(handles, labels, loc='best', fontsize='small')
    return save_figure(fig, path, dpi, title)


def plot_forces_periods(history, period: float, path: PathLike = 'forces_periods.png',
                        periods: Optional[Sequence[int]] = None,
                        title: Optional[str] = None, dpi: int = 120) -> str:
    """Plot F̂x and F̂z of periods overlaid against t/T̂ (figures 3.4–3.5); return the path.

    ``history`` is a :class:`~npam_ros.io.force_history.ForceHistory` (forces
    F/(ρ U∞² c), times c/U∞).  ``periods`` are the indices m of the periods
    ``[m T̂, (m+1) T̂)`` to overlay, any number of them (default: the last two
    whole periods), each in its own colour.  Coinciding curves mean a
    periodic flow.
    """
    period = check_positive('period (T_hat = 2 pi / k)', period)
    m0, m1 = whole_periods(history, period)
    if periods is None:
        if m1 - m0 < 2:
            raise ValueError(f'history covers {max(m1 - m0, 0)} whole periods of T_hat = '
                             f'{period:.6g}: allowed at least 2')
        periods = (m1 - 2, m1 - 1)
    if len(periods) < 1:
        raise ValueError('periods = () is invalid: allowed at least one period index')
    for m in periods:
        if not m0 <= int(m) < m1:
            raise ValueError(f'periods = {tuple(periods)} is invalid: allowed indices in '
                             f'[{m0}, {m1 - 1}]')
    t = history.t_hat
    fig, axes = plt.subplots(2, 1, figsize=(8.0, 6.0), sharex=True)
    tol = 1e-9 * period
    for i, m in enumerate(periods):
        ls = ('-', '--', ':', '-.')[i % 4]
        sel = (t >= m * period - tol) & (t < (m + 1) * period - tol)
        ph = (t[sel] - m * period) / period
        label = f'period {int(m) + 1}'
        axes[0].plot(ph, history.fx_hat[sel], ls, lw=1.4, label=label)
        axes[1].plot(ph, history.fz_hat[sel], ls, lw=1.4, label=label)
    axes[0].set_ylabel(r'$\hat F_x = F_x/(\rho U_\infty^2 c)$')
    axes[1].set_ylabel(r'$\hat F_z = F_z/(\rho U_\infty^2 c)$')
    axes[1].set_xlabel(r'$t/T$')
    axes[1].set_xlim(0.0, 1.0)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc='best', fontsize='small')
    return save_figure(fig, path, dpi, title)
