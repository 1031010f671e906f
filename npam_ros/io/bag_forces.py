"""Force histories out of MCAP bags, aligned by plunge phase, for offline comparison.

A bag holds ``geometry_msgs/WrenchStamped`` forces in newtons in the wing
frame of ``docs/ros_interface.md`` (REP-103: x forward = −x of the model
frame, z up) and the pitching moment about the pivot as torque in N m
(``τ = (0, −M, 0)``, :func:`npam_ros.core.conventions.torque_to_wing_frame`).
This module turns a wrench topic into a nondimensional
:class:`~npam_ros.io.force_history.ForceHistory` (``F̂ = F/(ρ U∞² c b)``,
``F̂x = −F_x,wing``, and ``M̂ = −τ_y / (ρ U∞² c² b)``, nose up > 0, in
``m_hat``) whose time ``t̂ = (t − t0) U∞/c`` starts at the
kinematics' time origin: ``t0`` is an upward zero crossing of the recorded
plunge ``h`` (``/plunge_state``), found by linear interpolation, so bags
recorded on a bench or in flight align by phase with a reference without any
shared clock.  A motion that does not repeat (a maneuver bag: provenance
``motion``, :func:`motion_from_provenance`) has no phase to align by: its
time origin is the provenance's ``time_origin_ns`` (the stamp of t̂ = 0),
and for a recording without provenance the first upward crossing of its
plunge is put where the motion's own first upward crossing is
(:func:`motion_origin_ns`).  The scale comes from the bag's
``npam_provenance`` metadata record when present (bundled bags), else from
the caller (defaults: the bundled bags' scale, ``config/estimator.yaml``).

The torque is data like the force: a wrench topic whose torque is
identically zero (an estimator that publishes no moment, a bag made from a
reference without ``m_hat``) gives ``m_hat`` = 0, not an absent moment.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Optional, Tuple

import numpy as np

from npam_ros.core.units import Scale
from npam_ros.io.bag import BagReader
from npam_ros.io.cdr import parse_joint_state, parse_wrench_stamped
from npam_ros.io.force_history import ForceHistory, PERIOD_RTOL
from npam_ros.core.kinematics import Kinematics
from npam_ros.core.motion import Motion, motion_from_dict, upward_crossing_period

PLUNGE_TOPIC = '/plunge_state'
REFERENCE_TOPIC = '/dns/wrench'
MODEL_TOPIC = '/wrench'
JOINT_STATE = 'sensor_msgs/msg/JointState'
WRENCH_STAMPED = 'geometry_msgs/msg/WrenchStamped'
FIELD_TYPES = {'position': JOINT_STATE, 'wrench': WRENCH_STAMPED}
"""The message type each kind of series is read from."""


def _reader(path) -> BagReader:
    return BagReader(path)


def bag_provenance(path) -> dict:
    """The ``npam_provenance`` metadata record of a bag, or ``{}``."""
    return _reader(path).metadata_records().get('npam_provenance', {})


def scale_from_provenance(prov: dict, default: Optional[Scale] = None) -> Scale:
    """Scale recorded in a bag's provenance, else ``default`` (else :class:`Scale`)."""
    if 'chord_m' not in prov:
        return default or Scale()
    return Scale(chord=float(prov['chord_m']), span=float(prov['span_m']),
                 rho=float(prov['rho_kg_m3']), u_inf=float(prov['u_inf_m_s']))


def kinematics_from_provenance(prov: dict) -> Optional[Kinematics]:
    """Kinematics recorded in a bag's provenance, or None."""
    keys = ('h0_over_c', 'k', 'theta_m_deg', 'theta0_deg', 'phi_deg')
    if not all(k in prov for k in keys):
        return None
    return Kinematics.from_degrees(float(prov['h0_over_c']), float(prov['k']),
                                   float(prov['theta_m_deg']), float(prov['theta0_deg']),
                                   float(prov['phi_deg']))


def motion_from_provenance(prov: dict, source: str = 'bag') -> Optional[Motion]:
    """The maneuver a bag's provenance describes (key ``motion``, JSON), or None.

    ValueError (one line, naming ``source``) when the description is malformed.
    """
    if 'motion' not in prov:
        return None
    try:
        return motion_from_dict(json.loads(prov['motion']))
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f'{source}: provenance motion is invalid: {exc} (allowed '
                         'npam_ros.core.motion.motion_dict JSON)') from None


def _series(reader, topic: str, field: str) -> Tuple[np.ndarray, np.ndarray]:
    """Stamps [ns] and values of a topic (JointState position, or Wrench force x, z, torque y).

    ValueError (one line) when the topic holds another message type.
    """
    reader.require_types({topic: FIELD_TYPES['position' if field == 'position' else 'wrench']})
    stamps, values = [], []
    for m in reader.messages([topic], decode=False):
        try:
            if field == 'position':
                stamp, _, position, _ = parse_joint_state(m.msg)
                values.append(position[0] if len(position) else math.nan)
            else:
                stamp, _, force, torque = parse_wrench_stamped(m.msg)
                values.append((force[0], force[2], torque[1]))
        except ValueError as exc:
            raise ValueError(f'{reader.path}: topic {topic!r}: message at log time '
                             f'{m.log_time_ns}: {exc}') from None
        stamps.append(stamp)
    if not stamps:
        raise ValueError(f'{reader.path}: topic {topic} has no messages: allowed a bag '
                         f'that records {topic}')
    order = np.argsort(np.asarray(stamps, dtype=np.int64), kind='stable')
    return np.asarray(stamps, dtype=np.int64)[order], np.asarray(values, dtype=float)[order]


def plunge_origin_ns(reader, topic: str = PLUNGE_TOPIC) -> int:
    """Stamp [ns] of the first upward zero crossing of the plunge position."""
    stamps, h = _series(reader, reader.resolve_topic(topic), 'position')
    ok = np.isfinite(h)
    stamps, h = stamps[ok], h[ok]
    up = np.flatnonzero((h[:-1] <= 0.0) & (h[1:] > 0.0))
    if up.size == 0:
        raise ValueError(f'{reader.path}: {topic} never crosses h = 0 upward: allowed a bag '
                         'with at least one upstroke through mid-stroke')
    i = int(up[0])
    frac = -h[i] / (h[i + 1] - h[i])
    return int(stamps[i] + round(frac * (stamps[i + 1] - stamps[i])))


def _first_up_crossing(t, h) -> Optional[float]:
    """Time of the first upward crossing of ``h = 0`` (``h[i] <= 0 < h[i+1]``), linear."""
    up = np.flatnonzero((h[:-1] <= 0.0) & (h[1:] > 0.0))
    if up.size == 0:
        return None
    i = int(up[0])
    return float(t[i] + (t[i + 1] - t[i]) * (-h[i] / (h[i + 1] - h[i])))


CROSSING_STEPS = 20000
"""Samples per reference period at which a motion's first upward crossing is located."""


def motion_origin_ns(reader, motion: Motion, scale: Scale, topic: str = PLUNGE_TOPIC) -> int:
    """Stamp [ns] of the motion's t̂ = 0 in a recording of it without a recorded origin.

    The recording's first upward plunge crossing (:func:`plunge_origin_ns`) is
    put at the motion's own first upward crossing of ``ĥ = 0`` (located at
    ``T̂/20000`` steps): 0 for a motion that starts mid-stroke going up, the
    end of the rest for a start from rest (exact to one sample there: the
    wing at rest has ``ĥ = 0``).
    """
    step = motion.period / CROSSING_STEPS
    t_end = float(getattr(motion, 't_b', 0.0)) + 2.0 * motion.period
    t = np.arange(int(math.ceil(t_end / step)) + 1) * step
    t_cross = _first_up_crossing(t, motion.plunge(t))
    if t_cross is None:
        raise ValueError(f'motion = {type(motion).__name__} never crosses h = 0 upward by '
                         f't_hat {t_end:.4g}: allowed a motion with an upstroke through '
                         'mid-stroke')
    return plunge_origin_ns(reader, topic) - int(round(t_cross * scale.time_unit * 1e9))


def time_origin_ns(path, motion: Optional[Motion] = None, scale: Optional[Scale] = None,
                   topic: str = PLUNGE_TOPIC) -> int:
    """Stamp [ns] of a bag's t̂ = 0: provenance ``time_origin_ns``, else from the plunge.

    Without the provenance key: the first upward plunge crossing for a
    harmonic motion (or none given), :func:`motion_origin_ns` for a maneuver.
    """
    reader = _reader(path)
    prov = reader.metadata_records().get('npam_provenance', {})
    if 'time_origin_ns' in prov:
        return int(prov['time_origin_ns'])
    if motion is None or isinstance(motion, Kinematics):
        return plunge_origin_ns(reader, topic)
    return motion_origin_ns(reader, motion, scale_from_provenance(prov, scale), topic)


def plunge_period_hat(path, scale: Optional[Scale] = None,
                      topic: str = PLUNGE_TOPIC) -> Optional[float]:
    """Period of the recorded plunge (upward zero crossings), in c/U∞; None if < 2."""
    reader = _reader(path)
    scale = scale_from_provenance(reader.metadata_records().get('npam_provenance', {}), scale)
    stamps, h = _series(reader, reader.resolve_topic(topic), 'position')
    ok = np.isfinite(h)
    t = (stamps[ok] - stamps[0]).astype(float) * 1e-9
    period = upward_crossing_period(t, h[ok])
    return None if period is None else period / scale.time_unit


def check_bag_period(path, kin: Kinematics, scale: Optional[Scale] = None) -> None:
    """Raise ValueError when the bag's plunge period differs from ``kin``'s by > 2 %."""
    period = plunge_period_hat(path, scale)
    if period is not None and abs(period / kin.period - 1.0) > PERIOD_RTOL:
        raise ValueError(f'{path}: plunge period = {period:.6g} (t U_inf / c) is invalid: '
                         f'allowed the compared kinematics\' T_hat = 2 pi / k = '
                         f'{kin.period:.6g} +- {100 * PERIOD_RTOL:g} % (the reference is for '
                         'another motion)')


def wrench_history(path, topic: str, scale: Optional[Scale] = None,
                   kin: Optional[Kinematics] = None,
                   origin_ns: Optional[int] = None) -> ForceHistory:
    """Nondimensional force and moment history of a wrench topic, time from the plunge origin.

    ``fx_hat = −force.x / (ρ U∞² c b)``, ``fz_hat = force.z / (ρ U∞² c b)``,
    ``m_hat = −torque.y / (ρ U∞² c² b)`` (nose up > 0, about the pivot;
    :attr:`npam_ros.core.units.Scale.moment_unit`); ``t̂ = (stamp − t0) U∞/c``.
    """
    reader = _reader(path)
    prov = reader.metadata_records().get('npam_provenance', {})
    scale = scale_from_provenance(prov, scale)
    if kin is None:    # a bag without them: the caller resolves metadata['case']
        kin = kinematics_from_provenance(prov)
    if origin_ns is not None:
        t0 = origin_ns
    elif 'time_origin_ns' in prov:      # a maneuver bag: t_hat = 0 recorded
        t0 = int(prov['time_origin_ns'])
    else:
        t0 = plunge_origin_ns(reader)
    stamps, f = _series(reader, reader.resolve_topic(topic), 'wrench')
    keep = np.concatenate(([True], np.diff(stamps) > 0))  # drop duplicate stamps
    t_hat = (stamps[keep] - t0).astype(float) * 1e-9 / scale.time_unit
    meta = {'source': f'{Path(path).name}:{topic}'}
    for key in ('case', 'motion', 'maneuver'):
        if prov.get(key):
            meta[key] = prov[key]
    return ForceHistory(t_hat, -f[keep, 0] / scale.force_unit, f[keep, 1] / scale.force_unit,
                        metadata=meta, kinematics=kin, m_hat=-f[keep, 2] / scale.moment_unit)


def reference_from_bag(path, scale: Optional[Scale] = None) -> ForceHistory:
    """The reference force and moment ``dns/wrench`` of a bag (a bundled case or maneuver bag).

    A maneuver bag's history carries the provenance's ``motion`` in its
    metadata (:func:`npam_ros.io.force_history.motion_from_metadata` reads it).
    """
    return wrench_history(path, REFERENCE_TOPIC, scale)


def model_from_bag(path, kin: Optional[Kinematics] = None,
                   scale: Optional[Scale] = None, topic: str = MODEL_TOPIC,
                   origin_ns: Optional[int] = None) -> ForceHistory:
    """The estimator's recorded ``wrench`` (force and moment) of a bag, or another wrench topic.

    ``origin_ns``: the stamp of t̂ = 0 (:func:`time_origin_ns`); default the
    bag's own (provenance, else its first upward plunge crossing).
    """
    return wrench_history(path, topic, scale, kin, origin_ns)
