"""Force histories out of MCAP bags, aligned by plunge phase, for offline comparison.

A bag holds ``geometry_msgs/WrenchStamped`` forces in newtons in the wing
frame of ``docs/ros_interface.md`` (REP-103: x forward = −x of the model
frame, z up).  This module turns a wrench topic into a nondimensional
:class:`~npam_ros.io.force_history.ForceHistory` (``F̂ = F/(ρ U∞² c b)``,
``F̂x = −F_x,wing``) whose time ``t̂ = (t − t0) U∞/c`` starts at the
kinematics' time origin: ``t0`` is an upward zero crossing of the recorded
plunge ``h`` (``/plunge_state``), found by linear interpolation, so bags
recorded on a bench or in flight align by phase with a reference without any
shared clock.  The scale comes from the bag's ``npam_provenance`` metadata
record when present (bundled bags), else from the caller (defaults: the
bundled bags' scale, ``config/estimator.yaml``).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Optional, Tuple

import numpy as np

from npam_ros.core.units import Scale
from npam_ros.io.bag import BagReader
from npam_ros.io.cdr import parse_joint_state, parse_wrench_stamped
from npam_ros.io.force_history import ForceHistory, PERIOD_RTOL, upward_crossing_period
from npam_ros.core.kinematics import Kinematics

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


def _series(reader, topic: str, field: str) -> Tuple[np.ndarray, np.ndarray]:
    """Stamps [ns] and values of a topic (JointState position or Wrench force x/z).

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
                stamp, _, force, _ = parse_wrench_stamped(m.msg)
                values.append((force[0], force[2]))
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
    """Nondimensional force history of a wrench topic, time from the plunge origin."""
    reader = _reader(path)
    prov = reader.metadata_records().get('npam_provenance', {})
    scale = scale_from_provenance(prov, scale)
    if kin is None:    # a bag without them: the caller resolves metadata['case']
        kin = kinematics_from_provenance(prov)
    t0 = plunge_origin_ns(reader) if origin_ns is None else origin_ns
    stamps, f = _series(reader, reader.resolve_topic(topic), 'wrench')
    keep = np.concatenate(([True], np.diff(stamps) > 0))  # drop duplicate stamps
    t_hat = (stamps[keep] - t0).astype(float) * 1e-9 / scale.time_unit
    meta = {'source': f'{Path(path).name}:{topic}'}
    if prov.get('case'):
        meta['case'] = prov['case']
    return ForceHistory(t_hat, -f[keep, 0] / scale.force_unit, f[keep, 1] / scale.force_unit,
                        metadata=meta, kinematics=kin)


def reference_from_bag(path, scale: Optional[Scale] = None) -> ForceHistory:
    """The reference force ``dns/wrench`` of a bag (e.g. a bundled case bag)."""
    return wrench_history(path, REFERENCE_TOPIC, scale)


def model_from_bag(path, kin: Optional[Kinematics] = None,
                   scale: Optional[Scale] = None, topic: str = MODEL_TOPIC) -> ForceHistory:
    """The estimator's recorded ``wrench`` of a bag (or another of its wrench topics)."""
    return wrench_history(path, topic, scale, kin)
