"""Stream pairing and stroke detection: the estimator's view of two stamped state streams.

* :class:`Pairer` / :func:`interpolate_pitch`: pairs the plunge and pitch
  streams by stamp, interpolating the pitch to the plunge stamp when both
  neighbouring pitch samples lie within a tolerance.  Each stream's stamps
  pass a :class:`StampGuard` first: a stamp far from the stream's cadence
  is held until the next sample says whether the stream really jumped (a
  pause, a bag loop) or that one stamp was wrong (a glitch, an uninitialised
  header); a wrong stamp is dropped alone and never becomes the reference.
  What a stream's stamps did is reported as typed events
  (:class:`StampRejected`, :class:`StampOutlier`, :class:`StreamsRestarted`).
* :class:`StrokeDetector` / :func:`reversal_indices` / :func:`reversal_times`:
  a stroke ends at each sign reversal of the plunge velocity (thesis section
  2.1: one period is a downstroke plus an upstroke), with a hysteresis band so
  that noise around ``ḣ = 0`` does not produce spurious strokes.

Stamps are integers in nanoseconds (message stamps).
"""

from __future__ import annotations

from bisect import bisect_left
from collections import deque
from dataclasses import dataclass
from typing import Deque, List, Optional, Sequence, Tuple

import numpy as np

from npam_ros.core.validation import check_range


@dataclass(frozen=True)
class StampEvent:
    """A stamp the pairer could not take as it came (stamps in ns).

    ``stamp_ns`` of ``stream`` arrived after that stream's ``last_ns``.
    """

    stream: str
    stamp_ns: int
    last_ns: int


class StampRejected(StampEvent):
    """A sample whose stamp is not newer than its stream's previous one (it is dropped)."""

    @property
    def message(self) -> str:
        """One line naming the stream, the stamp and what was allowed."""
        return (f'{self.stream} stamp = {self.stamp_ns} ns is invalid: allowed > '
                f'{self.last_ns} ns (the previous stamp of that stream)')


@dataclass(frozen=True)
class StampOutlier(StampEvent):
    """A stamp far from its stream's cadence that the next sample did not follow (dropped)."""

    next_ns: int = 0

    @property
    def message(self) -> str:
        """One line naming the stream, the stamp and the cadence it broke."""
        return (f'{self.stream} stamp = {self.stamp_ns} ns is invalid: allowed a stamp the '
                f'stream continues from (previous {self.last_ns} ns, next {self.next_ns} ns: '
                f'an outlier of {(self.stamp_ns - self.last_ns) * 1e-9:+.6g} s)')


class StreamsRestarted(StampEvent):
    """A stamp far older than its stream's previous one: both streams start again."""

    @property
    def message(self) -> str:
        """One line naming the stream, the jump and what it was taken for."""
        return (f'{self.stream} stamp = {self.stamp_ns} ns jumped back by '
                f'{(self.last_ns - self.stamp_ns) * 1e-9:.6g} s: allowed > {self.last_ns} ns; '
                'taken as a restart of the streams (bag loop or clock reset)')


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


OUTLIER_PERIODS = 50.0
"""A stamp more than this many sample periods past the previous one is held as suspect."""
OUTLIER_FLOOR_NS = 50_000_000
"""… and more than this (50 ms), so that a slow stream's ordinary cadence is never suspect."""
PERIOD_AVERAGING = 64
"""Samples over which a stream's sample period is averaged (exponentially)."""

Sample = Tuple[int, float, float]


class StampGuard:
    """One stream's stamp discipline: in order, and no single stamp off the cadence.

    A stamp newer than the previous one by at most the jump threshold
    ``max(OUTLIER_PERIODS × period, OUTLIER_FLOOR_NS)`` is accepted (a short
    dropout included).  A stamp not newer, but less than ``reset_ns`` older,
    is rejected (:class:`StampRejected`).  Any other stamp — far in the future
    (a pause, or a glitch) or far in the past (a bag loop, a clock reset, or
    an uninitialised header) — is held until the next one: if the stream
    continues from it, it is accepted (after a jump back: a
    :class:`StreamsRestarted`); if the stream continues from the previous
    stamp, it was an outlier and is dropped alone (:class:`StampOutlier`).
    Stamps in ns; the period is the stream's averaged sample interval.
    """

    def __init__(self, stream: str, reset_ns: int):
        """Guard ``stream``'s stamps; a jump back by more than ``reset_ns`` may restart it."""
        self.stream = stream
        self.reset_ns = int(reset_ns)
        self.last: Optional[int] = None
        self.period: Optional[float] = None
        self._held: Optional[Sample] = None

    def reset(self, keep_held: bool = False) -> None:
        """Forget the stream's history (after a restart of both streams).

        ``keep_held``: a held stamp stays to be decided by the next one (the
        other stream of a restart may already be on the new timeline).
        """
        self.last = None
        self.period = None
        if not keep_held:
            self._held = None

    def _jump_ns(self) -> float:
        return max(OUTLIER_PERIODS * self.period, OUTLIER_FLOOR_NS) if self.period else \
            OUTLIER_FLOOR_NS

    def _take(self, sample: Sample, out: List[Sample]) -> None:
        stamp = sample[0]
        if self.last is not None and stamp > self.last:
            dt = float(stamp - self.last)
            if self.period is None:
                self.period = dt
            elif dt <= 1.5 * self.period:   # the cadence, not a dropout or a pause
                self.period += (dt - self.period) / PERIOD_AVERAGING
        self.last = stamp
        out.append(sample)

    def _follows(self, stamp: int, ref: int) -> bool:
        return ref < stamp <= ref + self._jump_ns()

    def offer(self, sample: Sample, events: List[StampEvent]) -> Tuple[List[Sample], bool]:
        """The samples accepted by this arrival, in order, and whether the streams restart.

        ``events`` receives what the stamps did.
        """
        out: List[Sample] = []
        stamp, last, held = sample[0], self.last, self._held
        if held is not None:
            self._held = None
            if self._follows(stamp, held[0]):          # the stream really went there
                restart = last is not None and held[0] < last
                if restart:
                    events.append(StreamsRestarted(self.stream, held[0], last))
                    self.reset()
                self._take(held, out)
                self._take(sample, out)
                return out, restart
            events.append(StampOutlier(self.stream, held[0], last, stamp))
        if last is None or self._follows(stamp, last):
            self._take(sample, out)
        elif last - self.reset_ns <= stamp <= last:
            events.append(StampRejected(self.stream, stamp, last))
        else:
            self._held = sample                         # decided by the next stamp
        return out, False


class Pairer:
    """Pair a plunge stream and a pitch stream by stamp.

    Plunge samples wait until a pitch sample at or after their stamp arrives
    (or until the plunge stream has run ``max_wait_ns`` past them); they are
    then paired by :func:`interpolate_pitch` or dropped as unpaired.  Each
    stream's stamps go through a :class:`StampGuard` first (``rejected``
    counts the samples it dropped, ``resets`` the restarts); :meth:`drain_events`
    returns what they did, :attr:`accepted` the stamps each call let through.
    Memory is bounded: the pitch buffer keeps only what pending plunge samples
    may still need.
    """

    def __init__(self, tolerance_ns: int, max_wait_ns: int = 500_000_000,
                 reset_ns: int = 1_000_000_000):
        """``tolerance_ns`` > 0: largest stamp distance of an interpolating neighbour.

        A stream whose stamps continue from one more than ``reset_ns`` older
        than its previous one restarted (bag loop, clock reset): both streams
        are reset (``resets`` counts them).
        """
        self.tolerance_ns = int(check_range('pairing_tolerance [ns]', tolerance_ns, 0.0, None,
                                            low_open=True))
        self.max_wait_ns = int(max_wait_ns)
        self._pitch: Deque[Sample] = deque(maxlen=4096)
        self._plunge: Deque[Sample] = deque()
        self._last_plunge: Optional[int] = None
        self.guards = {'plunge': StampGuard('plunge', reset_ns),
                       'pitch': StampGuard('pitch', reset_ns)}
        self.paired = 0
        self.unpaired = 0
        self.rejected = 0
        self.resets = 0
        self.events: List[StampEvent] = []
        self.accepted: List[int] = []
        """Stamps [ns] the last call accepted, in order."""

    @property
    def last_reject(self) -> Optional[StampEvent]:
        """The newest dropped stamp's event (:class:`StampRejected` or :class:`StampOutlier`)."""
        drops = [e for e in self.events if not isinstance(e, StreamsRestarted)]
        return drops[-1] if drops else None

    @property
    def last_reset(self) -> Optional[StreamsRestarted]:
        """The newest restart among the undrained events."""
        resets = [e for e in self.events if isinstance(e, StreamsRestarted)]
        return resets[-1] if resets else None

    def drain_events(self) -> List[StampEvent]:
        """The stamp events since the last call, in order."""
        out, self.events = self.events, []
        return out

    def reset(self) -> None:
        """Forget both streams (pending plunge samples are dropped as unpaired)."""
        self.unpaired += len(self._plunge)
        self._plunge.clear()
        self._pitch.clear()
        self._last_plunge = None

    def _offer(self, stream: str, sample: Sample) -> List[Sample]:
        before = len(self.events)
        accepted, restart = self.guards[stream].offer(sample, self.events)
        self.rejected += sum(1 for e in self.events[before:]
                             if not isinstance(e, StreamsRestarted))
        if restart:
            self.reset()
            other = 'pitch' if stream == 'plunge' else 'plunge'
            self.guards[other].reset(keep_held=True)
            self.resets += 1
        self.accepted = [a[0] for a in accepted]
        return accepted

    def add_plunge(self, stamp_ns: int, h: float, hdot: float) -> List[PairedSample]:
        """Add a plunge sample; return the samples that became paired, in order."""
        for sample in self._offer('plunge', (stamp_ns, h, hdot)):
            self._last_plunge = sample[0]
            self._plunge.append(sample)
        return self._resolve()

    def add_pitch(self, stamp_ns: int, theta: float, thetadot: float) -> List[PairedSample]:
        """Add a pitch sample; return the samples that became paired, in order."""
        self._pitch.extend(self._offer('pitch', (stamp_ns, theta, thetadot)))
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
        # pitch samples older than every pending plunge stamp (or the last one) are useless
        horizon = (self._plunge[0][0] if self._plunge else
                   (self._last_plunge if self._last_plunge is not None else None))
        while horizon is not None and len(pitch) > 1 and pitch[1][0] <= horizon:
            pitch.popleft()
        return out

    @property
    def pending(self) -> int:
        """Plunge samples waiting for pitch."""
        return len(self._plunge)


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
