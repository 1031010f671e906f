"""Kinematics identification: the harmonic motion of the last period of measured states.

The estimator sees only measured states: plunge ``h`` [m] and ``ḣ`` [m/s],
pitch ``θ`` [rad] and ``θ̇`` [rad/s], each stamped.  This module turns them
into what the model needs:

* :func:`identify_period` fits the harmonic motion of the thesis (eqs. 2.32,
  3.1 and their derivatives 2.33)::

      h(t) = h_off + h0 sin(ω t + ψ_h)
      θ(t) = θm + θ0 sin(ω t + ψ_h + φ)

  to one period of samples by least squares and returns the SI kinematics
  (:class:`~npam_ros.core.units.KinematicsSI`; ``k = ω c / U∞``, eq. 2.30,
  follows from a :class:`~npam_ros.core.units.Scale`).  ω starts from the
  timing of the plunge reversals, the amplitudes and phases from a linear
  least-squares fit on ``sin ωt`` / ``cos ωt`` at that ω, and all seven
  parameters are then refined together by :func:`scipy.optimize.least_squares`.
  The plunge offset ``h_off`` is a nuisance parameter (an unzeroed sensor);
  the thesis's motion has none.

Times are floats in seconds relative to the first sample, so epoch stamps
(~1.7e9 s) lose no precision.  Strokes and stream pairing:
:mod:`npam_ros.estimator.streams`.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Optional, Sequence, Tuple

import numpy as np
from scipy.optimize import least_squares

from npam_ros.core.units import KinematicsSI, Scale
from npam_ros.core.kinematics import Kinematics
from npam_ros.core.validation import check_array, check_range
from npam_ros.estimator.streams import reversal_times

MIN_SAMPLES = 16
"""Fewest samples :func:`identify_period` accepts (7 parameters, 4 channels)."""

DEFAULT_MAX_REL_RMS = 0.1
"""Largest normalised residual RMS for which an identification is valid."""

MIN_PERIODS = 0.9
"""Smallest fraction of a period the window must cover to be valid."""


def wrap_angle(a: float) -> float:
    """Wrap an angle [rad] to ``[-π, π)``."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class Identification:
    """Result of :func:`identify_period`.

    Attributes
    ----------
    kinematics: the identified SI kinematics (``h0`` [m], ``frequency`` [Hz],
        ``theta_m``, ``theta0``, ``phi`` [rad]); ``None`` when the fitted values
        are outside what :class:`KinematicsSI` accepts.
    omega: angular frequency ω [rad/s].
    h_offset: plunge offset [m] (zero for the thesis's motion).
    t0: a time [s, in the input's time base] where ``ω t + ψ_h ≡ 0``, i.e. the
        thesis's time origin (mid-stroke going up, eq. 2.32).
    residual_rms: RMS of the residuals of the four channels, each divided by
        the channel's standard deviation (dimensionless; 0 = perfect fit).
    channel_rms: RMS residual per channel ``(h [m], ḣ [m/s], θ [rad], θ̇ [rad/s])``.
    periods: how many periods the window spans (``ω · duration / 2π``).
    n_samples: number of samples fitted.
    valid: whether the fit can be trusted (see ``reason``).
    reason: ``''`` when valid, else why not (names the quantity, value and range).
    quantity: ``''`` when valid, else the quantity ``reason`` names (``residual_rms``,
        ``window``, ``max`` (the largest pitch), ``identified`` (the fitted kinematics)).
    """

    kinematics: Optional[KinematicsSI]
    omega: float
    h_offset: float
    t0: float
    residual_rms: float
    channel_rms: Tuple[float, float, float, float]
    periods: float
    n_samples: int
    valid: bool
    reason: str = ''
    quantity: str = ''

    @property
    def frequency(self) -> float:
        """Flapping frequency ``f = ω / 2π`` [Hz]."""
        return self.omega / (2.0 * math.pi)

    def reduced_frequency(self, scale: Scale) -> float:
        """``k = ω c / U∞`` (eq. 2.30)."""
        return self.omega * scale.time_unit

    def to_hat(self, scale: Scale) -> Kinematics:
        """Nondimensional kinematics; raises ValueError when not valid."""
        if not self.valid or self.kinematics is None:
            raise ValueError(f'identification is invalid: {self.reason}')
        return self.kinematics.to_hat(scale)


# --------------------------------------------------------------------------- identification


def _harmonic_ls(tau: np.ndarray, x: np.ndarray, xdot: np.ndarray, omega: float,
                 wx: float, wv: float) -> np.ndarray:
    """Linear LS for ``x = c + A sin ωτ + B cos ωτ`` and its derivative at fixed ω."""
    s, c = np.sin(omega * tau), np.cos(omega * tau)
    one, zero = np.ones_like(tau), np.zeros_like(tau)
    m = np.vstack((np.column_stack((one, s, c)) * wx,
                   np.column_stack((zero, omega * c, -omega * s)) * wv))
    rhs = np.concatenate((x * wx, xdot * wv))
    return np.linalg.lstsq(m, rhs, rcond=None)[0]


def _residuals(p, tau, chans, weights):
    omega, h_off, a, b, tm, cc, dd = p
    s, c = np.sin(omega * tau), np.cos(omega * tau)
    h, hd, th, thd = chans
    wh, whd, wth, wthd = weights
    return np.concatenate((
        wh * (h_off + a * s + b * c - h),
        whd * (omega * (a * c - b * s) - hd),
        wth * (tm + cc * s + dd * c - th),
        wthd * (omega * (cc * c - dd * s) - thd)))


def _jacobian(p, tau, chans, weights):
    omega, _h_off, a, b, _tm, cc, dd = p
    s, c = np.sin(omega * tau), np.cos(omega * tau)
    wh, whd, wth, wthd = weights
    n = tau.size
    jac = np.zeros((4 * n, 7))
    # plunge position: h_off + a s + b c
    jac[:n, 0] = wh * tau * (a * c - b * s)
    jac[:n, 1] = wh
    jac[:n, 2] = wh * s
    jac[:n, 3] = wh * c
    # plunge velocity: ω (a c − b s)
    jac[n:2 * n, 0] = whd * ((a * c - b * s) - omega * tau * (a * s + b * c))
    jac[n:2 * n, 2] = whd * omega * c
    jac[n:2 * n, 3] = -whd * omega * s
    # pitch angle: tm + cc s + dd c
    jac[2 * n:3 * n, 0] = wth * tau * (cc * c - dd * s)
    jac[2 * n:3 * n, 4] = wth
    jac[2 * n:3 * n, 5] = wth * s
    jac[2 * n:3 * n, 6] = wth * c
    # pitch rate: ω (cc c − dd s)
    jac[3 * n:, 0] = wthd * ((cc * c - dd * s) - omega * tau * (cc * s + dd * c))
    jac[3 * n:, 5] = wthd * omega * c
    jac[3 * n:, 6] = -wthd * omega * s
    return jac


def initial_omega(t: np.ndarray, hdot: np.ndarray) -> float:
    """First guess of ω [rad/s] from the timing of the plunge reversals.

    Successive zero crossings of ``ḣ`` are half a period apart; with two or
    more the half period is their mean spacing (least-squares slope of the
    crossing times).  With fewer the window is taken as one period.  The
    hysteresis is a tenth of the largest ``|ḣ|``, far above sensor noise.
    """
    span = float(t[-1] - t[0])
    dt = span / max(len(t) - 1, 1)
    hyst = 0.1 * float(np.max(np.abs(hdot)))
    tz = reversal_times(t, hdot, hyst)
    if tz.size >= 2:
        half = float(np.polyfit(np.arange(tz.size), tz, 1)[0])
        if half > 0.0:
            return math.pi / half
    return 2.0 * math.pi / (span + dt)


def identify_period(t: Sequence[float], h: Sequence[float], hdot: Sequence[float],
                    theta: Sequence[float], thetadot: Sequence[float],
                    omega0: Optional[float] = None, beta: float = 0.0,
                    max_rel_rms: float = DEFAULT_MAX_REL_RMS,
                    refine: bool = True) -> Identification:
    """Identify ``(h0, f, θm, θ0, φ)`` from about one period of state samples.

    Parameters
    ----------
    t: sample times [s], strictly increasing (any origin).
    h, hdot: plunge position [m] and velocity [m/s] (up positive).
    theta, thetadot: pitch angle [rad] and rate [rad/s] (nose up positive).
    omega0: first guess of ω [rad/s]; default from the reversal timing
        (:func:`initial_omega`).
    beta: stroke-plane tilt [rad] to attach to the result (not identified).
    max_rel_rms: validity threshold on the normalised residual RMS.
    refine: refine ω and all amplitudes/phases by nonlinear least squares.

    Each channel is weighted by the inverse of its standard deviation, so that
    positions and rates of both joints count alike.  Raises ValueError (naming
    the input) for non-finite, mismatched, too short or non-increasing input;
    returns ``valid = False`` with a reason for a fit that is not trustworthy.
    """
    tt = check_array('t (sample times) [s]', t, min_len=MIN_SAMPLES)
    n = tt.size
    chans = []
    for name, arr in (('h (plunge) [m]', h), ('hdot (plunge rate) [m/s]', hdot),
                      ('theta (pitch) [rad]', theta),
                      ('thetadot (pitch rate) [rad/s]', thetadot)):
        a = check_array(name, arr)
        if a.size != n:
            raise ValueError(f'{name} has {a.size} samples: allowed {n} (as many as t)')
        chans.append(a)
    if np.any(np.diff(tt) <= 0.0):
        i = int(np.flatnonzero(np.diff(tt) <= 0.0)[0]) + 1
        raise ValueError(f't[{i}] = {tt[i]!r} is invalid: allowed > t[{i - 1}] = {tt[i - 1]!r} '
                         '(strictly increasing)')
    max_rel_rms = check_range('max_rel_rms', max_rel_rms, 0.0, None, low_open=True)
    h_, hd_, th_, thd_ = chans
    tau = tt - tt[0]
    weights = tuple(1.0 / max(float(np.std(a)), floor) for a, floor in
                    zip(chans, (1e-12, 1e-12, 1e-9, 1e-9)))
    if omega0 is None:
        omega = initial_omega(tau, hd_)
    else:
        omega = check_range('omega0 [rad/s]', omega0, 0.0, None, low_open=True)
    ph = _harmonic_ls(tau, h_, hd_, omega, weights[0], weights[1])
    pt = _harmonic_ls(tau, th_, thd_, omega, weights[2], weights[3])
    p = np.array([omega, *ph, *pt])
    if refine:
        sol = least_squares(_residuals, p, jac=_jacobian, method='lm',
                            args=(tau, chans, weights), xtol=1e-12, ftol=1e-12)
        if np.all(np.isfinite(sol.x)) and sol.x[0] > 0.0:
            p = sol.x
    omega, h_off, a, b, tm, cc, dd = (float(v) for v in p)
    r = _residuals(p, tau, chans, weights).reshape(4, n)
    channel_rms = tuple(float(np.sqrt(np.mean(ri * ri)) / w) for ri, w in zip(r, weights))
    rel_rms = float(np.sqrt(np.mean(r * r)))
    h0, psi_h = math.hypot(a, b), math.atan2(b, a)
    theta0, psi_t = math.hypot(cc, dd), math.atan2(dd, cc)
    phi = wrap_angle(psi_t - psi_h)
    period = 2.0 * math.pi / omega
    t0 = float(tt[0]) + ((-psi_h) % (2.0 * math.pi)) / omega
    duration = float(tau[-1]) + float(tau[-1]) / (n - 1)
    periods = duration / period
    reason, quantity = '', ''
    kin = None
    try:
        kin = KinematicsSI(h0, omega / (2.0 * math.pi), tm, theta0, phi, beta)
        Kinematics(1.0, 1.0, tm, theta0, phi, beta)  # validates the angles
    except ValueError as exc:
        kin, reason, quantity = None, f'identified {exc}', 'identified'
    if not reason and abs(tm) + theta0 >= math.pi / 2:
        quantity = 'max'
        reason = (f'max |theta| = |theta_m| + theta0 = {abs(tm) + theta0:.4g} rad is invalid: '
                  f'allowed [0, {math.pi / 2:.6g}) rad (pitch beyond 90 deg)')
    if not reason and rel_rms > max_rel_rms:
        quantity = 'residual_rms'
        reason = (f'residual_rms (normalised fit residual) = {rel_rms:.4g} is invalid: '
                  f'allowed [0, {max_rel_rms:g}] (the motion is not harmonic)')
    if not reason and periods < MIN_PERIODS:
        quantity = 'window'
        reason = (f'window = {periods:.3g} periods is invalid: allowed [{MIN_PERIODS:g}, inf) '
                  '(too short to identify the kinematics)')
    return Identification(kin, omega, h_off, t0, rel_rms, channel_rms, periods, n,
                          not reason, reason, quantity)
