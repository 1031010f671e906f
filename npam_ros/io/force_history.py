"""Force histories: the ``npam-force-history v1`` CSV file and period helpers.

The file format is specified in ``docs/force_history_format.md``: optional
``#`` metadata lines (``# key: value``), one header line, one row per sample.
Required columns ``t_hat`` (t U∞/c, strictly increasing), ``fx_hat`` and
``fz_hat`` (F/(ρ U∞² c) per unit span along +x downstream and +z up);
optional ``h_hat`` (h/c), ``theta`` (pitch, nose up, rad), ``m_hat`` (pitching
moment), ``h_dot`` (dĥ/dt̂, U∞) and ``theta_dot`` (dθ/dt̂, rad per c/U∞).  Column names
are case-insensitive, extra columns are ignored, cells may carry surrounding
whitespace.  Metadata keys ``k``, ``h0``, ``theta_m_deg``, ``theta0_deg``,
``phi_deg`` (and, as an extension, ``beta_deg``, default 0) give the
kinematics (eqs. 3.1–3.2) when all five are present; a non-harmonic motion
is described by the key ``motion`` instead (JSON of
:func:`npam_ros.core.motion.motion_dict`, see :func:`motion_from_metadata`).

The period helpers reproduce the thesis's treatment of the DNS (§3.2.1):
periodic cases use one period, non-periodic ones the average of five.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import json
import math
import os
from typing import Dict, List, Optional, Tuple, Union

import numpy as np

from npam_ros.core.conventions import thrust_coefficient, vertical_coefficient
from npam_ros.core.kinematics import Kinematics
from npam_ros.core.motion import Motion, motion_from_dict
from npam_ros.core.validation import check_array, check_positive

FORMAT_TAG = 'npam-force-history v1'
REQUIRED_COLUMNS = ('t_hat', 'fx_hat', 'fz_hat')
OPTIONAL_COLUMNS = ('h_hat', 'theta', 'm_hat', 'h_dot', 'theta_dot')
KINEMATIC_KEYS = ('k', 'h0', 'theta_m_deg', 'theta0_deg', 'phi_deg')
MIN_ROWS = 8

PathLike = Union[str, 'os.PathLike[str]']


def kinematics_from_metadata(metadata: Dict[str, str],
                             source: str = 'metadata') -> Optional[Kinematics]:
    """Build :class:`Kinematics` from metadata keys (angles in degrees).

    Returns None when none of ``k, h0, theta_m_deg, theta0_deg, phi_deg`` is
    present; raises ValueError (naming ``source``) when only some are, or a
    value is not a valid number.  ``beta_deg`` is optional (default 0).
    """
    present = [k for k in KINEMATIC_KEYS if k in metadata]
    if not present:
        return None
    missing = [k for k in KINEMATIC_KEYS if k not in metadata]
    if missing:
        raise ValueError(f'{source}: kinematics metadata is incomplete, missing '
                         f'{", ".join(missing)}: allowed all of {", ".join(KINEMATIC_KEYS)} '
                         f'or none')
    values = {}
    for key in KINEMATIC_KEYS + ('beta_deg',):
        if key not in metadata:
            continue
        try:
            values[key] = float(metadata[key])
        except ValueError:
            raise ValueError(f'{source}: metadata {key} = {metadata[key]!r} is invalid: '
                             f'allowed a finite real number') from None
    try:
        return Kinematics.from_degrees(h0=values['h0'], k=values['k'],
                                       theta_m_deg=values['theta_m_deg'],
                                       theta0_deg=values['theta0_deg'],
                                       phi_deg=values['phi_deg'],
                                       beta_deg=values.get('beta_deg', 0.0))
    except ValueError as exc:
        raise ValueError(f'{source}: metadata gives invalid kinematics: {exc}') from None


def motion_from_metadata(metadata: Dict[str, str], source: str = 'metadata') -> Optional[Motion]:
    """The motion a history's metadata describes: a ramp, a harmonic motion, or None.

    The key ``motion`` (JSON of :func:`npam_ros.core.motion.motion_dict`)
    takes precedence over the five kinematic keys
    (:func:`kinematics_from_metadata`); a table motion's description does
    not hold its samples, so it gives None (the ``h_hat``/``theta`` columns
    are the motion).  Raises ValueError naming ``source`` on a malformed
    ``motion``.
    """
    if 'motion' not in metadata:
        return kinematics_from_metadata(metadata, source)
    try:
        desc = json.loads(metadata['motion'])
    except ValueError:
        raise ValueError(f'{source}: metadata motion = {metadata["motion"]!r} is invalid: '
                         'allowed a JSON object (npam_ros.core.motion.motion_dict)') from None
    if isinstance(desc, dict) and desc.get('type') == 'table':
        return None
    try:
        return motion_from_dict(desc)
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f'{source}: metadata motion is invalid: {exc}') from None


@dataclass
class ForceHistory:
    """A sampled force history (nondimensional, per unit span).

    Attributes
    ----------
    t_hat: time t U∞/c, strictly increasing, at least 8 samples.
    fx_hat: F_x/(ρ U∞² c), +x downstream.
    fz_hat: F_z/(ρ U∞² c), +z up.
    h_hat: optional plunge displacement h/c.
    theta: optional pitch angle [rad], nose up positive.
    metadata: ``# key: value`` pairs of the file (keys lower case, values str).
    kinematics: the motion; built from ``metadata`` when not given and the
        metadata holds all kinematic keys.
    m_hat: optional pitching moment about the pitch axis, M/(ρ U∞² c²) per unit
        span, nose up positive.
    h_dot: optional plunge velocity dĥ/dt̂ = ḣ/U∞.
    theta_dot: optional pitch rate dθ/dt̂ = θ̇ c/U∞ [rad].
    """

    t_hat: np.ndarray
    fx_hat: np.ndarray
    fz_hat: np.ndarray
    h_hat: Optional[np.ndarray] = None
    theta: Optional[np.ndarray] = None
    metadata: Dict[str, str] = field(default_factory=dict)
    kinematics: Optional[Kinematics] = None
    m_hat: Optional[np.ndarray] = None
    h_dot: Optional[np.ndarray] = None
    theta_dot: Optional[np.ndarray] = None

    def __post_init__(self):
        """Validate the arrays; build ``kinematics`` from metadata if absent."""
        self.t_hat = check_array('t_hat (time)', self.t_hat, min_len=MIN_ROWS)
        n = self.t_hat.size
        bad = np.flatnonzero(np.diff(self.t_hat) <= 0.0)
        if bad.size:
            i = int(bad[0]) + 1
            raise ValueError(f't_hat[{i}] = {self.t_hat[i]:.9g} is invalid: allowed > '
                             f't_hat[{i - 1}] = {self.t_hat[i - 1]:.9g} (strictly increasing)')
        for name in ('fx_hat', 'fz_hat') + OPTIONAL_COLUMNS:
            value = getattr(self, name)
            if value is None:
                continue
            arr = check_array(name, value)
            if arr.size != n:
                raise ValueError(f'{name} has {arr.size} samples: allowed {n} '
                                 f'(the length of t_hat)')
            setattr(self, name, arr)
        self.metadata = {str(k).strip().lower(): str(v).strip()
                         for k, v in dict(self.metadata).items()}
        if self.kinematics is None:
            self.kinematics = kinematics_from_metadata(self.metadata)

    def __len__(self) -> int:
        """Number of samples."""
        return int(self.t_hat.size)

    ct = property(lambda self: thrust_coefficient(self.fx_hat),
                  doc='``Ct = −2 F̂x`` (:func:`~npam_ros.core.conventions.thrust_coefficient`).')
    cz = property(lambda self: vertical_coefficient(self.fz_hat),
                  doc='``Cz = 2 F̂z`` (:func:`~npam_ros.core.conventions.vertical_coefficient`).')

    def select(self, mask_or_slice) -> 'ForceHistory':
        """Return a new history with the samples picked by a slice or boolean mask."""
        def pick(a):
            return None if a is None else a[mask_or_slice]
        return replace(self, t_hat=self.t_hat[mask_or_slice], fx_hat=self.fx_hat[mask_or_slice],
                       fz_hat=self.fz_hat[mask_or_slice], h_hat=pick(self.h_hat),
                       theta=pick(self.theta), m_hat=pick(self.m_hat),
                       h_dot=pick(self.h_dot), theta_dot=pick(self.theta_dot),
                       metadata=dict(self.metadata))


# ---------------------------------------------------------------------------
# Reading

def _split(line: str, delimiter: Optional[str]) -> List[str]:
    return [c.strip() for c in (line.split(delimiter) if delimiter else line.split())]


def read_force_history(path: PathLike) -> ForceHistory:
    """Read an ``npam-force-history v1`` CSV file (docs/force_history_format.md).

    Robust to ``#`` comment/metadata lines anywhere, blank lines, a UTF-8 BOM,
    CRLF line ends, case-insensitive header names, surrounding whitespace and
    extra columns (ignored, their cells are not parsed).  A header without
    commas is split on whitespace.  Raises ValueError naming the file, the
    line and the column for: an empty file, missing required columns, rows
    with too few cells, non-numeric, NaN or infinite cells, non-increasing
    ``t_hat`` and fewer than 8 rows.
    """
    name = os.fspath(path)
    try:
        with open(name, 'r', encoding='utf-8-sig', newline=None) as fh:
            lines = fh.read().splitlines()
    except UnicodeDecodeError as exc:
        raise ValueError(f'{name}: not UTF-8 text ({exc.reason} at byte {exc.start}): '
                         f'allowed a UTF-8 CSV file') from None

    metadata: Dict[str, str] = {}
    header: Optional[List[str]] = None
    header_line = 0
    delimiter: Optional[str] = ','
    used: Dict[str, int] = {}
    rows: List[Tuple[int, List[str]]] = []
    for lineno, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith('#'):
            body = line[1:].strip()
            if body.lower().startswith('npam-force-history'):
                if body.lower() != FORMAT_TAG:
                    raise ValueError(f'{name}:{lineno}: format tag {body!r} is invalid: '
                                     f'allowed {FORMAT_TAG!r}')
            elif ':' in body:
                key, value = body.split(':', 1)
                if key.strip():
                    metadata[key.strip().lower()] = value.strip()
            continue
        if header is None:
            delimiter = ',' if ',' in line else None
            header = [c.lower() for c in _split(line, delimiter)]
            header_line = lineno
            missing = [c for c in REQUIRED_COLUMNS if c not in header]
            if missing:
                raise ValueError(f'{name}:{header_line}: header {line!r} lacks required '
                                 f'column(s) {", ".join(missing)}: allowed a header with '
                                 f'{", ".join(REQUIRED_COLUMNS)} (optional '
                                 f'{", ".join(OPTIONAL_COLUMNS)})')
            for col in REQUIRED_COLUMNS + OPTIONAL_COLUMNS:
                if header.count(col) > 1:
                    raise ValueError(f'{name}:{header_line}: column {col!r} appears '
                                     f'{header.count(col)} times: allowed once')
                if col in header:
                    used[col] = header.index(col)
            continue
        rows.append((lineno, _split(line, delimiter)))

    if header is None:
        raise ValueError(f'{name}: file is empty (no header line): allowed a header '
                         f'{",".join(REQUIRED_COLUMNS)} and at least {MIN_ROWS} rows')
    if len(rows) < MIN_ROWS:
        raise ValueError(f'{name}: {len(rows)} data rows is invalid: allowed at least '
                         f'{MIN_ROWS}')

    need = max(used.values()) + 1
    data = {col: np.empty(len(rows)) for col in used}
    for r, (lineno, cells) in enumerate(rows):
        if len(cells) < need:
            raise ValueError(f'{name}:{lineno}: row has {len(cells)} cells: allowed at '
                             f'least {need} (columns of header line {header_line})')
        for col, j in used.items():
            cell = cells[j]
            try:
                v = float(cell)
            except ValueError:
                raise ValueError(f'{name}:{lineno}: column {col!r} (column {j + 1}) = '
                                 f'{cell!r} is invalid: allowed a number') from None
            if not math.isfinite(v):
                raise ValueError(f'{name}:{lineno}: column {col!r} (column {j + 1}) = '
                                 f'{cell!r} is invalid: allowed a finite number')
            data[col][r] = v

    t = data['t_hat']
    bad = np.flatnonzero(np.diff(t) <= 0.0)
    if bad.size:
        r = int(bad[0]) + 1
        raise ValueError(f'{name}:{rows[r][0]}: column \'t_hat\' (column '
                         f'{used["t_hat"] + 1}) = {t[r]:.9g} is invalid: allowed > '
                         f'{t[r - 1]:.9g} (line {rows[r - 1][0]}; t_hat strictly increasing)')
    kin = kinematics_from_metadata(metadata, source=name)
    return ForceHistory(t_hat=t, fx_hat=data['fx_hat'], fz_hat=data['fz_hat'],
                        h_hat=data.get('h_hat'), theta=data.get('theta'),
                        metadata=metadata, kinematics=kin, m_hat=data.get('m_hat'),
                        h_dot=data.get('h_dot'), theta_dot=data.get('theta_dot'))


# ---------------------------------------------------------------------------
# Writing

def _kinematics_metadata(kin: Kinematics) -> Dict[str, str]:
    meta = {'k': repr(kin.k), 'h0': repr(kin.h0),
            'theta_m_deg': repr(math.degrees(kin.theta_m)),
            'theta0_deg': repr(math.degrees(kin.theta0)),
            'phi_deg': repr(math.degrees(kin.phi))}
    if kin.beta != 0.0:
        meta['beta_deg'] = repr(math.degrees(kin.beta))
    return meta


COMPACT_FORMAT = ('%.8f', '%.6g')
"""``(t̂, other columns)`` formats of the shipped reference data: t̂ to 1e-8, forces
and kinematics to 6 significant digits (1e-6 relative, well below the solver's error),
so 18 cases × 6 periods × 250 samples stay under 2 MB."""


def write_force_history(path: PathLike, history: ForceHistory,
                        formats: Optional[Tuple[str, str]] = None) -> None:
    """Write ``history`` as an ``npam-force-history v1`` CSV file.

    The tag line, then the metadata (the kinematic keys filled in from
    ``history.kinematics`` when the metadata lacks them), the header and the
    rows.  By default numbers are written with 17 significant digits, so
    reading the file back gives bit-identical arrays; ``formats`` =
    ``(t̂ format, other columns' format)``, e.g. :data:`COMPACT_FORMAT`,
    trades that for size.  The parent directory is created if needed.
    """
    meta = dict(history.metadata)
    if history.kinematics is not None and not all(k in meta for k in KINEMATIC_KEYS):
        meta.update(_kinematics_metadata(history.kinematics))
    cols = [history.t_hat, history.fx_hat, history.fz_hat]
    names = list(REQUIRED_COLUMNS)
    for col in OPTIONAL_COLUMNS:
        arr = getattr(history, col)
        if arr is not None:
            cols.append(arr)
            names.append(col)
    lines = [f'# {FORMAT_TAG}']
    for key, value in meta.items():
        key, value = str(key).replace(':', '_').replace('\n', ' '), str(value).replace('\n', ' ')
        lines.append(f'# {key}: {value}')
    lines.append(','.join(names))
    table = np.column_stack(cols)
    fmt = '%.17g' if formats is None else [formats[0]] + [formats[1]] * (len(cols) - 1)
    os.makedirs(os.path.dirname(os.path.abspath(os.fspath(path))), exist_ok=True)
    with open(os.fspath(path), 'w', encoding='utf-8', newline='\n') as fh:
        fh.write('\n'.join(lines) + '\n')
        np.savetxt(fh, table, fmt=fmt, delimiter=',')


# ---------------------------------------------------------------------------
# Period helpers

def viscous_file(csv_path) -> str:
    """Where the wall-shear part of a run's CSV is: ``<dir>/viscous/<name>.csv``."""
    return os.path.join(os.path.dirname(os.fspath(csv_path)), 'viscous',
                        os.path.basename(os.fspath(csv_path)))


def whole_periods(history: ForceHistory, period: float) -> Tuple[int, int]:
    """Return ``m0, m1``: the periods [mT, (m+1)T), m0 ≤ m < m1, that the samples cover.

    The end of a period counts as covered when the last sample is within one
    sample spacing of it (so endpoint-excluded sampling qualifies).  Period
    indices count from the kinematics time origin t̂ = 0; ``period`` in c/U∞.
    """
    period = check_positive('period (T_hat = 2 pi / k)', period)
    t = history.t_hat
    m1 = math.floor((t[-1] + (t[-1] - t[-2])) / period + 1e-9)
    m0 = math.ceil(t[0] / period - 1e-9)
    return m0, m1


def last_periods(history: ForceHistory, period: float, n_periods: int = 1) -> ForceHistory:
    """Return the samples of the last ``n_periods`` whole periods.

    Periods are aligned with the kinematics time origin: the k-th period is
    ``[k T̂, (k+1) T̂)`` (T̂ = 2π/k in c/U∞), endpoint excluded, so the result
    starts at a phase-0 sample and plain sample means are period means.  The
    last period counts as whole when the samples reach to within one sample
    spacing of its end.
    """
    period = check_positive('period (T_hat = 2 pi / k)', period)
    n = int(n_periods)
    m0, m1 = whole_periods(history, period)
    available = max(m1 - m0, 0)
    if n < 1 or n > available:
        raise ValueError(f'n_periods = {n_periods} is invalid: allowed [1, {available}] '
                         f'(whole periods of T_hat = {period:.6g} in t_hat '
                         f'[{history.t_hat[0]:.6g}, {history.t_hat[-1]:.6g}])')
    end = m1 * period
    start = (m1 - n) * period
    tol = 1e-9 * period
    t = history.t_hat
    mask = (t >= start - tol) & (t < end - tol)
    if int(mask.sum()) < MIN_ROWS:
        raise ValueError(f'n_periods = {n_periods} selects {int(mask.sum())} samples: '
                         f'allowed at least {MIN_ROWS} (the sampling is too coarse)')
    return history.select(mask)


def resample_period(t, y, period: float, n: int) -> Tuple[np.ndarray, np.ndarray]:
    """Resample a periodic signal onto ``n`` uniform times ``j T̂/n``, j = 0…n−1.

    ``t`` in c/U∞ (any offset: the phase is taken about the time origin
    t̂ = 0), ``y`` in any unit; linear periodic interpolation.  With the
    endpoint excluded the sample mean of the result is a period mean.  The
    input should cover one period (use :func:`phase_average` for several).
    """
    period = check_positive('period (T_hat = 2 pi / k)', period)
    if int(n) < MIN_ROWS:
        raise ValueError(f'n (samples per period) = {n} is invalid: allowed '
                         f'[{MIN_ROWS}, inf)')
    tt = check_array('t (time t_hat)', t, min_len=2)
    yy = check_array('y', y, min_len=2)
    if tt.shape != yy.shape:
        raise ValueError(f'y has {yy.size} samples, t has {tt.size}: allowed equal lengths')
    grid = np.arange(int(n)) * (period / int(n))
    return grid, np.interp(grid, tt, yy, period=period)


def phase_average(history: ForceHistory, period: float, n_bins: int = 1000,
                  n_periods: Optional[int] = None) -> ForceHistory:
    """Average several whole periods onto one period grid (thesis §3.2.1).

    Each of the last ``n_periods`` whole periods (default: all whole periods
    in the history) is linearly interpolated onto the phase grid
    ``t̂_j = j T̂/n_bins`` (j = 0…n_bins−1, time origin of the kinematics) and
    the periods are averaged point by point — the thesis averaged its
    non-periodic cases over five periods.  Returns a one-period history on
    ``[0, T̂)`` with the averaged F̂x, F̂z (and the optional columns present);
    metadata gains ``phase_averaged_periods``.
    """
    period = check_positive('period (T_hat = 2 pi / k)', period)
    nb = int(n_bins)
    if nb < MIN_ROWS:
        raise ValueError(f'n_bins = {n_bins} is invalid: allowed [{MIN_ROWS}, inf)')
    m0, m1 = whole_periods(history, period)
    available = max(m1 - m0, 0)
    n = available if n_periods is None else int(n_periods)
    if n < 1 or n > available:
        raise ValueError(f'n_periods = {n_periods} is invalid: allowed [1, {available}] '
                         f'(whole periods of T_hat = {period:.6g} in t_hat '
                         f'[{history.t_hat[0]:.6g}, {history.t_hat[-1]:.6g}])')
    grid = np.arange(nb) * (period / nb)
    times = ((np.arange(m1 - n, m1) * period)[:, None] + grid[None, :]).ravel()

    def avg(a):
        if a is None:
            return None
        return np.interp(times, history.t_hat, a).reshape(n, nb).mean(axis=0)

    meta = dict(history.metadata)
    meta['phase_averaged_periods'] = str(n)
    return ForceHistory(t_hat=grid, fx_hat=avg(history.fx_hat), fz_hat=avg(history.fz_hat),
                        h_hat=avg(history.h_hat), theta=avg(history.theta),
                        m_hat=avg(history.m_hat), h_dot=avg(history.h_dot),
                        theta_dot=avg(history.theta_dot), metadata=meta,
                        kinematics=history.kinematics)


# ---------------------------------------------------------------------------
# Comparability


PERIOD_RTOL = 0.02
"""Largest relative difference of two periods taken to be the same motion."""
PLUNGE_RTOL = 0.1
"""Largest RMS deviation of a reference's ``h_hat`` from the compared plunge, over h0."""
MAGNITUDE_FACTOR = 20.0
"""Largest ratio of the reference's to the model's force RMS before units are suspect."""


def check_reference(ref: ForceHistory, kin: Kinematics, source: str = 'reference',
                    model_fx=None, model_fz=None) -> List[str]:
    """Refuse a reference that cannot be compared with a model of kinematics ``kin``.

    Raises ValueError (naming ``source``, the field, its value and what is
    allowed) when the reference's kinematics metadata differ from ``kin``
    (another motion or period), when it spans less than one period
    ``T̂ = 2π/k`` (e.g. ``t_hat`` given in seconds), when its ``h_hat`` is
    not the compared plunge ``h0 sin(k t̂)`` (another period or phase, or
    another time unit), when ``theta`` is not in radians, or when
    its force RMS is more than :data:`MAGNITUDE_FACTOR` away from the
    model's (``model_fx``/``model_fz``; e.g. newtons instead of
    ``F/(ρ U∞² c)``).  Returns warnings for what cannot be checked.
    """
    warnings: List[str] = []
    if ref.kinematics is not None:
        rk = ref.kinematics
        for name, a, b, tol, unit in (
                ('k', rk.k, kin.k, PERIOD_RTOL * kin.k / 2, ''),
                ('h0', rk.h0, kin.h0, 0.01 * kin.h0, ''),
                ('theta_m_deg', math.degrees(rk.theta_m), math.degrees(kin.theta_m), 0.5,
                 ' deg'),
                ('theta0_deg', math.degrees(rk.theta0), math.degrees(kin.theta0), 0.5, ' deg'),
                ('phi_deg', math.degrees(rk.phi), math.degrees(kin.phi), 0.5, ' deg'),
                ('beta_deg', math.degrees(rk.beta), math.degrees(kin.beta), 0.5, ' deg')):
            if abs(a - b) > tol:
                raise ValueError(f'{source}: metadata {name} = {a:.6g}{unit} is invalid: allowed '
                                 f'{b:.6g}{unit} +- {tol:.3g} (the compared motion): the '
                                 'reference is for another motion or period')
    period = kin.period
    m0, m1 = whole_periods(ref, period)
    if m1 - m0 < 1:
        span = float(ref.t_hat[-1] - ref.t_hat[0])
        raise ValueError(f'{source}: t_hat spans {span:.6g} is invalid: allowed at least one '
                         f'whole period T_hat = 2 pi / k = {period:.6g} (t_hat is t U_inf / c, '
                         'not seconds)')
    if ref.h_hat is not None:  # the reference's plunge must be the compared one, in phase
        dev = float(np.sqrt(np.mean((ref.h_hat - kin.plunge(ref.t_hat)) ** 2)))
        if dev > PLUNGE_RTOL * kin.h0:
            raise ValueError(f'{source}: h_hat RMS deviation from h0 sin(k t_hat) = {dev:.4g} '
                             f'is invalid: allowed <= {PLUNGE_RTOL * kin.h0:.4g} (h0 = '
                             f'{kin.h0:.6g}, T_hat = 2 pi / k = {period:.6g}): another period '
                             'or phase, or t_hat is not t U_inf / c')
    elif ref.kinematics is None:
        warnings.append(f'{source} has neither kinematics metadata nor h_hat: its period '
                        f'cannot be checked against T_hat = {period:.6g}')
    if ref.theta is not None and float(np.max(np.abs(ref.theta))) >= math.pi / 2:
        raise ValueError(f'{source}: column theta max |theta| = '
                         f'{float(np.max(np.abs(ref.theta))):.6g} is invalid: allowed '
                         '(-pi/2, pi/2) rad (degrees given?)')
    if model_fx is not None and model_fz is not None:
        r_ref = float(np.sqrt(np.mean(ref.fx_hat ** 2 + ref.fz_hat ** 2)))
        r_mod = float(np.sqrt(np.mean(np.asarray(model_fx) ** 2 + np.asarray(model_fz) ** 2)))
        if r_mod > 0.0 and not 1.0 / MAGNITUDE_FACTOR <= r_ref / r_mod <= MAGNITUDE_FACTOR:
            raise ValueError(f'{source}: force RMS of fx_hat, fz_hat = {r_ref:.4g} is invalid: '
                             f'allowed within a factor {MAGNITUDE_FACTOR:g} of the model\'s '
                             f'{r_mod:.4g} (forces are F / (rho U_inf^2 c) per unit span, not '
                             'newtons)')
    return warnings
