"""Kinematics identification, stroke detection and stream pairing (ROS-free).

The estimator sees only measured states: plunge ``h`` [m] and ``ḣ`` [m/s],
pitch ``θ`` [rad] and ``θ̇`` [rad/s], each stamped.  This module turns them
into what the model needs:

* :func:`identify_period` fits the harmonic motion of the thesis (eqs. 2.32,
  3.1 and their derivatives 2.33)::

      h(t) = h_off + h0 sin(ω t + ψ_h)
      θ(t) = θm + θ0 sin(ω t + ψ_h + φ)

  to one period of samples by least squares and returns the SI kinematics
  (:class:`~npam_ros.dimensional.KinematicsSI`; ``k = ω c / U∞``, eq. 2.30,
  follows from a :class:`~npam_ros.dimensional.Scale`).  ω starts from the
  timing of the plunge reversals, the amplitudes and phases from a linear
  least-squares fit on ``sin ωt`` / ``cos ωt`` at that ω, and all seven
  parameters are then refined together by :func:`scipy.optimize.least_squares`.
  The plunge offset ``h_off`` is a nuisance parameter (an unzeroed sensor);
  the thesis's motion has none.
* :class:`StrokeDetector` / :func:`reversal_indices` / :func:`reversal_times`:
  a stroke ends at each sign reversal of the plunge velocity (section 2.1:
  one period is a downstroke plus an upstroke), with a hysteresis band so that
  noise around ``ḣ = 0`` does not produce spurious strokes.
* :class:`Pairer` / :func:`interpolate_pitch`: pairs the plunge and pitch
  streams by stamp, interpolating the pitch to the plunge stamp when both
  neighbouring pitch samples lie within a tolerance.

Times are integers in nanoseconds where they come from message stamps
(:class:`Pairer`) and floats in seconds for the fits; fits work on times
relative to the first sample, so epoch stamps (~1.7e9 s) lose no precision.
"""

from __future__ import annotations

from bisect import bisect_left
from collections import deque
from dataclasses import dataclass
import math
from typing import Deque, List, Optional, Sequence, Tuple

import numpy as np
from scipy.optimize import least_squares

from .dimensional import KinematicsSI, Scale
from .kinematics import Kinematics
from .validation import check_array, check_range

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


# --------------------------------------------------------------------------- strokes


class StrokeDetector:
    """Detect plunge-velocity reversals with hysteresis, one sample at a time.

    The sign of ``ḣ`` is latched once ``|ḣ| > hysteresis``; a reversal is
    declared at the first sample whose ``ḣ`` lies beyond ``hysteresis`` on the
    opposite side.  With ``hysteresis = 0`` it is a plain strict sign change
    (``ḣ = 0`` never reverses).  Noise of amplitude below the band cannot make
    a reversal; a reversal is declared up to ``hysteresis / |ḧ|`` late.
    """

    def __init__(self, hysteresis: float = 0.0):
        """``hysteresis`` [same unit as ḣ, e.g. m/s], ≥ 0."""
        self.hysteresis = check_range('hysteresis [m/s]', hysteresis, 0.0, None)
        self.sign = 0
        self.count = 0

    def reset(self) -> None:
        """Forget the latched sign (e.g. after a stream gap)."""
        self.sign = 0

    def update(self, hdot: float) -> bool:
        """Feed one ``ḣ``; return True when it completes a reversal (a stroke end)."""
        hyst = self.hysteresis
        if hdot > hyst:
            new = 1
        elif hdot < -hyst:
            new = -1
        else:
            return False
        if self.sign == 0:
            self.sign = new
            return False
        if new != self.sign:
            self.sign = new
            self.count += 1
            return True
        return False


def reversal_indices(hdot: Sequence[float], hysteresis: float = 0.0) -> np.ndarray:
    """Indices of the samples at which :class:`StrokeDetector` declares a reversal."""
    det = StrokeDetector(hysteresis)
    return np.array([i for i, v in enumerate(np.asarray(hdot, dtype=float)) if det.update(v)],
                    dtype=int)


def reversal_times(t: Sequence[float], hdot: Sequence[float],
                   hysteresis: float = 0.0) -> np.ndarray:
    """Times of the plunge-velocity zero crossings behind each detected reversal.

    For each reversal declared at sample ``i`` the zero crossing is the last
    sign change of ``ḣ`` before ``i``, located by linear interpolation.
    """
    t = np.asarray(t, dtype=float)
    hd = np.asarray(hdot, dtype=float)
    out = []
    for i in reversal_indices(hd, hysteresis):
        j = i
        while j > 0 and np.sign(hd[j - 1]) == np.sign(hd[i]):
            j -= 1
        if j == 0:
            out.append(t[i])
            continue
        a, b = hd[j - 1], hd[j]
        out.append(t[j - 1] + (t[j] - t[j - 1]) * (a / (a - b) if a != b else 0.5))
    return np.array(out)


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
    reason = ''
    kin = None
    try:
        kin = KinematicsSI(h0, omega / (2.0 * math.pi), tm, theta0, phi, beta)
        Kinematics(1.0, 1.0, tm, theta0, phi, beta)  # validates the angles
    except ValueError as exc:
        kin, reason = None, f'identified {exc}'
    if not reason and abs(tm) + theta0 >= math.pi / 2:
        reason = (f'max |theta| = |theta_m| + theta0 = {abs(tm) + theta0:.4g} rad is invalid: '
                  f'allowed [0, {math.pi / 2:.6g}) rad (pitch beyond 90 deg)')
    if not reason and rel_rms > max_rel_rms:
        reason = (f'residual_rms (normalised fit residual) = {rel_rms:.4g} is invalid: '
                  f'allowed [0, {max_rel_rms:g}] (the motion is not harmonic)')
    if not reason and periods < MIN_PERIODS:
        reason = (f'window = {periods:.3g} periods is invalid: allowed [{MIN_PERIODS:g}, inf) '
                  '(too short to identify the kinematics)')
    return Identification(kin, omega, h_off, t0, rel_rms, channel_rms, periods, n,
                          not reason, reason)


# --------------------------------------------------------------------------- pairing


@dataclass(frozen=True)
class PairedSample:
    """One plunge sample with the pitch at its stamp (SI, stamp in ns)."""

    stamp_ns: int
    h: float
    hdot: float
    theta: float
    thetadot: float


def interpolate_pitch(stamp_ns: int, before: Optional[Tuple[int, float, float]],
                      after: Optional[Tuple[int, float, float]],
                      tolerance_ns: int) -> Optional[Tuple[float, float]]:
    """Pitch ``(θ, θ̇)`` at ``stamp_ns`` from its neighbouring pitch samples.

    ``before``/``after`` are ``(stamp_ns, θ, θ̇)`` with ``before ≤ stamp ≤
    after``.  A sample exactly at the stamp is used as is; otherwise the pair
    is linearly interpolated when both neighbours lie within ``tolerance_ns``
    of the stamp.  Returns ``None`` when the sample cannot be paired.
    """
    if before is not None and before[0] == stamp_ns:
        return before[1], before[2]
    if after is not None and after[0] == stamp_ns:
        return after[1], after[2]
    if before is None or after is None:
        return None
    if stamp_ns - before[0] > tolerance_ns or after[0] - stamp_ns > tolerance_ns:
        return None
    w = (stamp_ns - before[0]) / (after[0] - before[0])
    return (before[1] + w * (after[1] - before[1]), before[2] + w * (after[2] - before[2]))


class Pairer:
    """Pair a plunge stream and a pitch stream by stamp.

    Plunge samples wait until a pitch sample at or after their stamp arrives
    (or until the plunge stream has run ``max_wait_ns`` past them); they are
    then paired by :func:`interpolate_pitch` or dropped as unpaired.  Both
    streams must be in stamp order; a sample whose stamp is not newer than the
    previous one of its stream is rejected (``rejected`` counts them and
    ``last_reject`` says why).  Memory is bounded: the pitch buffer keeps only
    what pending plunge samples may still need.
    """

    def __init__(self, tolerance_ns: int, max_wait_ns: int = 500_000_000,
                 reset_ns: int = 1_000_000_000):
        """``tolerance_ns`` > 0: largest stamp distance of an interpolating neighbour.

        A stamp more than ``reset_ns`` older than its stream's previous one is
        a restart (bag loop, clock reset): both streams are reset and the
        sample is accepted (``resets`` counts them, ``last_reset`` says so).
        """
        self.tolerance_ns = int(check_range('pairing_tolerance [ns]', tolerance_ns, 0.0, None,
                                            low_open=True))
        self.max_wait_ns = int(max_wait_ns)
        self._pitch: Deque[Tuple[int, float, float]] = deque(maxlen=4096)
        self._plunge: Deque[Tuple[int, float, float]] = deque()
        self._last_plunge: Optional[int] = None
        self.paired = 0
        self.unpaired = 0
        self.rejected = 0
        self.last_reject = ''
        self.reset_ns = int(reset_ns)
        self.resets = 0
        self.last_reset = ''

    def reset(self) -> None:
        """Forget both streams (pending plunge samples are dropped as unpaired)."""
        self.unpaired += len(self._plunge)
        self._plunge.clear()
        self._pitch.clear()
        self._last_plunge = None

    def _restart(self, stream: str, stamp_ns: int, last: int) -> bool:
        if stamp_ns >= last - self.reset_ns:
            return False
        self.reset()
        self.resets += 1
        self.last_reset = (f'{stream} stamp = {stamp_ns} ns jumped back by '
                           f'{(last - stamp_ns) * 1e-9:.6g} s: allowed > {last} ns; taken as a '
                           'restart of the streams (bag loop or clock reset)')
        return True

    def _reject(self, stream: str, stamp_ns: int, last: int) -> List[PairedSample]:
        self.rejected += 1
        self.last_reject = (f'{stream} stamp = {stamp_ns} ns is invalid: allowed > {last} ns '
                            '(the previous stamp of that stream)')
        return []

    def add_plunge(self, stamp_ns: int, h: float, hdot: float) -> List[PairedSample]:
        """Add a plunge sample; return the samples that became paired, in order."""
        if self._last_plunge is not None and stamp_ns <= self._last_plunge and \
                not self._restart('plunge', stamp_ns, self._last_plunge):
            return self._reject('plunge', stamp_ns, self._last_plunge)
        self._last_plunge = stamp_ns
        self._plunge.append((stamp_ns, h, hdot))
        return self._resolve()

    def add_pitch(self, stamp_ns: int, theta: float, thetadot: float) -> List[PairedSample]:
        """Add a pitch sample; return the samples that became paired, in order."""
        if self._pitch and stamp_ns <= self._pitch[-1][0] and \
                not self._restart('pitch', stamp_ns, self._pitch[-1][0]):
            return self._reject('pitch', stamp_ns, self._pitch[-1][0])
        self._pitch.append((stamp_ns, theta, thetadot))
        return self._resolve()

    def _resolve(self) -> List[PairedSample]:
        out = []
        pitch = self._pitch
        while self._plunge:
            stamp, h, hdot = self._plunge[0]
            if pitch and pitch[-1][0] >= stamp:
                stamps = [p[0] for p in pitch] if len(pitch) > 8 else None
                i = bisect_left(stamps, stamp) if stamps is not None else next(
                    j for j, p in enumerate(pitch) if p[0] >= stamp)
                after = pitch[i]
                before = pitch[i - 1] if i > 0 else None
                res = interpolate_pitch(stamp, before, after, self.tolerance_ns)
            elif self._last_plunge - stamp > self.max_wait_ns:
                res = None
            else:
                break
            self._plunge.popleft()
            if res is None:
                self.unpaired += 1
            else:
                self.paired += 1
                out.append(PairedSample(stamp, h, hdot, res[0], res[1]))
            while len(pitch) > 1 and pitch[1][0] <= stamp:
                pitch.popleft()
        # pitch samples older than every pending plunge stamp minus the tolerance are useless
        horizon = (self._plunge[0][0] if self._plunge else
                   (self._last_plunge if self._last_plunge is not None else None))
        while horizon is not None and len(pitch) > 1 and pitch[1][0] <= horizon:
            pitch.popleft()
        return out

    @property
    def pending(self) -> int:
        """Plunge samples waiting for pitch."""
        return len(self._plunge)
