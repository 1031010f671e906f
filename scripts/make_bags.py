#!/usr/bin/env python3
"""Generate the bundled MCAP bags of reference cases (``bags/case_<name>.mcap``).

Each bag holds, at 1 kHz for ``--periods`` (default 6) whole periods of the
case's motion at the physical scale below:

* ``/plunge_state``  sensor_msgs/msg/JointState, name ``plunge``:
  position ``h = c ĥ`` [m], velocity ``ḣ = U∞ dĥ/dt̂`` [m/s];
* ``/pitch_state``   sensor_msgs/msg/JointState, name ``pitch``:
  position ``θ`` [rad], velocity ``θ̇ = (U∞/c) dθ/dt̂`` [rad/s];
* ``/dns/wrench``    geometry_msgs/msg/WrenchStamped (only when the reference
  force history ``npam_ros/data/reference/<case>.csv`` exists): the force on
  the airfoil ``F = F̂ ρ U∞² c b`` [N] in the REP-103 ``wing`` frame
  (x forward = −x downstream of the model frame, y left, z up) and its
  pitching moment about the pivot as the torque
  ``τ = torque_to_wing_frame(M̂ ρ U∞² c² b) = (0, −M, 0)`` [N m] (a nose-up
  moment is a negative torque.y; zero when the reference has no ``m_hat``),
  linearly interpolated from the reference samples to the state stamps.

Scale: chord c = 0.03 m, U∞ = 0.5 m/s, air ν = 1.5e-5 m²/s → Re = 1000,
ρ = 1.2 kg/m³, span b = 0.1 m; k = 1.41 is f = k U∞ / (2π c) ≈ 3.74 Hz.
The kinematics are the reference file's when it states them (always for
the off-grid runs, e.g. ``1003-k0.8``: f ≈ 2.12 Hz), else the case's
(npam_ros.models.cases, table 3.1 of the thesis).

Stamps (header and MCAP log/publish time) are ``2025-01-01T00:00:00Z + t``
with ``t = t̂ c / U∞``: t̂ = 0 is the kinematics' time origin (mid-stroke
going up), so the phase can be read off any stamp.  The output is
deterministic; re-run after reference data land to regenerate::

    .venv/bin/python scripts/make_bags.py            # 0002 1003 2000 1003-k0.8 1003-a20
    .venv/bin/python scripts/make_bags.py --cases 1003 --periods 8

Maneuver bags (``bags/maneuver_<name>.mcap``, :func:`make_maneuver_bag`):
one per OpenFOAM maneuver reference ``npam_ros/data/reference/maneuvers/
<name>.csv`` present when the script runs (so rerunning it adds the bags
of maneuvers that arrived since; ``--maneuvers k-down k-up`` makes only
those, ``--maneuvers`` with no name none), the states from the motion in
the reference's metadata (a ramp: it does not repeat) over the whole run
from t̂ = 0, at the same rate and scale, ``/dns/wrench`` from the OpenFOAM
forces and moment.

The script also rewrites the generated tables in ``bags/README.md``.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
import sys
from typing import Dict, List, Optional

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from npam_ros.ros import rosbag as mcap_io  # noqa: E402
from npam_ros.models.cases import reference_path, thesis_case  # noqa: E402
from npam_ros.core.units import Scale  # noqa: E402
from npam_ros.io.force_history import (motion_from_metadata, read_force_history,  # noqa: E402
                                       whole_periods)
from npam_ros.core.kinematics import Kinematics  # noqa: E402
from npam_ros.core.motion import motion_dict  # noqa: E402
from npam_ros.core.resources import REFERENCE_DIR  # noqa: E402
from npam_ros.core.conventions import torque_to_wing_frame  # noqa: E402

DEFAULT_CASES = ('0002', '1003', '2000', '1003-k0.8', '1003-a20')
"""The three grid cases of issue 6's figures and two off-grid runs (k = 0.8; θ0 = 20°)."""
SCALE = Scale(chord=0.03, span=0.1, rho=1.2, u_inf=0.5)
NU_AIR = 1.5e-5
RATE_HZ = 1000
EPOCH_NS = 1_735_689_600 * 10**9  # 2025-01-01T00:00:00Z
FRAME_ID = 'wing'
STATE_QOS = {'history': 'keep_last', 'depth': 1000, 'reliability': 'reliable',
             'durability': 'volatile'}
BEGIN, END = '<!-- BEGIN GENERATED (scripts/make_bags.py) -->', '<!-- END GENERATED -->'
BEGIN_MANEUVERS = '<!-- BEGIN GENERATED MANEUVERS (scripts/make_bags.py) -->'
END_MANEUVERS = '<!-- END GENERATED MANEUVERS -->'
MANEUVER_DIR = REFERENCE_DIR / 'maneuvers'
"""Where the OpenFOAM maneuver references are (one bag each, ``maneuver_<name>.mcap``)."""


def _typestore():
    from rosbags.typesys import get_typestore, Stores
    return get_typestore(Stores.ROS2_JAZZY)


class _Serializer:
    """CDR via rosbags (plain XCDR1, no trailing pad after an empty last sequence).

    rclpy with Fast DDS pads a JointState whose trailing ``effort`` array is
    empty by 4 bytes that rosbags' size check rejects; both decode these.
    """

    def __init__(self):
        self.ts = _typestore()
        t = self.ts.types
        self.Time, self.Header = t['builtin_interfaces/msg/Time'], t['std_msgs/msg/Header']
        self.JointState = t['sensor_msgs/msg/JointState']
        self.Vector3, self.Wrench = t['geometry_msgs/msg/Vector3'], t['geometry_msgs/msg/Wrench']
        self.WrenchStamped = t['geometry_msgs/msg/WrenchStamped']

    def header(self, stamp_ns: int, frame_id: str = ''):
        sec, nsec = divmod(int(stamp_ns), 10**9)
        return self.Header(stamp=self.Time(sec=sec, nanosec=nsec), frame_id=frame_id)

    def joint_state(self, stamp_ns: int, name: str, position: float, velocity: float) -> bytes:
        msg = self.JointState(header=self.header(stamp_ns), name=[name],
                              position=np.array([position]), velocity=np.array([velocity]),
                              effort=np.array([], dtype=np.float64))
        return bytes(self.ts.serialize_cdr(msg, 'sensor_msgs/msg/JointState'))

    def wrench(self, stamp_ns: int, fx: float, fz: float, moment: float = 0.0) -> bytes:
        """Wing-frame force ``(fx, 0, fz)`` [N] and the torque of ``moment`` [N m, nose up]."""
        tx, ty, tz = torque_to_wing_frame(moment)
        msg = self.WrenchStamped(
            header=self.header(stamp_ns, FRAME_ID),
            wrench=self.Wrench(force=self.Vector3(x=fx, y=0.0, z=fz),
                               torque=self.Vector3(x=tx, y=ty, z=tz)))
        return bytes(self.ts.serialize_cdr(msg, 'geometry_msgs/msg/WrenchStamped'))


def _display_path(path: Path) -> str:
    try:
        return str(Path(path).resolve().relative_to(REPO))
    except ValueError:
        return str(path)


def _write_bag(path: Path, stamps, states, wrench, provenance: Dict[str, str]) -> None:
    """One bag: the two state topics at ``stamps`` [ns] and, when given, ``/dns/wrench``.

    ``states = (h [m], ḣ [m/s], θ [rad], θ̇ [rad/s])`` per stamp; ``wrench =
    (force.x [N], force.z [N], M [N m, nose up > 0], covered)``, force in the
    wing frame, written (the moment as torque ``(0, −M, 0)``) at the stamps
    where ``covered``.
    """
    h, hdot, theta, thetadot = states
    ser = _Serializer()
    with mcap_io.BagWriter(path, overwrite=True, compression='zstd') as bag:
        bag.add_topic('/plunge_state', 'sensor_msgs/msg/JointState', [STATE_QOS])
        bag.add_topic('/pitch_state', 'sensor_msgs/msg/JointState', [STATE_QOS])
        if wrench is not None:
            bag.add_topic('/dns/wrench', 'geometry_msgs/msg/WrenchStamped', [STATE_QOS])
            fx_n, fz_n, m_nm, covered = wrench
        bag.add_metadata('npam_provenance', provenance)
        for i in range(len(stamps)):
            s = int(stamps[i])
            bag.write('/plunge_state', ser.joint_state(s, 'plunge', h[i], hdot[i]), s)
            bag.write('/pitch_state', ser.joint_state(s, 'pitch', theta[i], thetadot[i]), s)
            if wrench is not None and covered[i]:
                bag.write('/dns/wrench', ser.wrench(s, fx_n[i], fz_n[i], m_nm[i]), s)


def reference_wrench(history, t_hat, covered):
    """``(force.x [N], force.z [N], M [N m], covered)`` of a reference at ``t_hat`` [c/U∞].

    Linear interpolation of the reference's ``F̂x, F̂z`` and ``M̂`` (``m_hat``;
    zero when the reference has none) at :data:`SCALE`: wing ``force.x =
    −F̂x ρ U∞² c b``, ``force.z = F̂z ρ U∞² c b``, ``M = M̂ ρ U∞² c² b``
    (nose up > 0; written as torque.y = −M).
    """
    fx_n = -SCALE.force_n(np.interp(t_hat, history.t_hat, history.fx_hat))  # wing x = -x
    fz_n = SCALE.force_n(np.interp(t_hat, history.t_hat, history.fz_hat))
    m_hat = history.m_hat if history.m_hat is not None else np.zeros_like(history.t_hat)
    m_nm = SCALE.moment_nm(np.interp(t_hat, history.t_hat, m_hat))
    return fx_n, fz_n, m_nm, covered


def make_bag(case: str, out_dir: Path, periods: int = 6,
             reference: Optional[Path] = None) -> Dict[str, object]:
    """Write ``out_dir/case_<case>.mcap``; return a summary for the README table."""
    history = read_force_history(reference) if reference is not None else None
    if history is not None and history.kinematics is not None:
        kin: Kinematics = history.kinematics
    else:                       # an off-grid case has no thesis entry: its file must say
        kin = thesis_case(case).kinematics
    period_hat = kin.period
    period_s = period_hat * SCALE.time_unit
    if history is not None:
        m0, m1 = whole_periods(history, period_hat)
        end_period = max(m1, periods)
    else:
        end_period = periods
    start_hat = (end_period - periods) * period_hat
    start_ns = EPOCH_NS + round(start_hat * SCALE.time_unit * 1e9)
    n = int(math.floor(periods * period_s * RATE_HZ)) + 1
    stamps = start_ns + np.arange(n, dtype=np.int64) * (10**9 // RATE_HZ)
    t_hat = (stamps - EPOCH_NS).astype(float) * 1e-9 / SCALE.time_unit

    h = SCALE.chord * kin.plunge(t_hat)
    hdot = SCALE.u_inf * kin.plunge_rate(t_hat)
    theta = kin.pitch(t_hat)
    thetadot = kin.pitch_rate(t_hat) / SCALE.time_unit

    covered = np.zeros(n, dtype=bool)
    if history is not None:
        covered = (t_hat >= history.t_hat[0]) & (t_hat <= history.t_hat[-1])

    path = out_dir / f'case_{case}.mcap'
    provenance = {
        'generator': 'scripts/make_bags.py', 'case': case,
        'chord_m': repr(SCALE.chord), 'span_m': repr(SCALE.span),
        'rho_kg_m3': repr(SCALE.rho),
        'u_inf_m_s': repr(SCALE.u_inf), 'nu_m2_s': repr(NU_AIR),
        'reynolds': f'{SCALE.reynolds(NU_AIR):.6g}', 'k': repr(kin.k),
        'h0_over_c': repr(kin.h0),
        'theta_m_deg': f'{math.degrees(kin.theta_m):.6g}',
        'theta0_deg': f'{math.degrees(kin.theta0):.6g}',
        'phi_deg': f'{math.degrees(kin.phi):.6g}', 'frequency_hz': f'{1.0 / period_s:.9g}',
        'rate_hz': str(RATE_HZ), 'periods': str(periods), 'wrench_frame': FRAME_ID,
        'reference': (_display_path(reference) if reference is not None
                      else 'none (kinematics only)'),
        'reference_source': (history.metadata.get('source', '') if history is not None
                             else ''),
    }
    _write_bag(path, stamps, (h, hdot, theta, thetadot),
               reference_wrench(history, t_hat, covered) if history is not None else None,
               provenance)
    return {'case': case, 'file': path.name, 'size': path.stat().st_size, 'samples': n,
            'wrench': int(covered.sum()), 'periods': periods, 'freq': 1.0 / period_s,
            'kin': kin, 'reference': provenance['reference'],
            'source': provenance['reference_source']}


def maneuver_references(names: Optional[List[str]] = None) -> List[Path]:
    """The maneuver references to make bags of: ``names``, or every one present.

    Every ``npam_ros/data/reference/maneuvers/<name>.csv`` (the OpenFOAM
    maneuvers, written by ``npam study cfd`` as their runs finish), so a rerun
    adds the bags of maneuvers that arrived since.  ValueError (one line) for
    a named maneuver without its reference.
    """
    present = {p.stem: p for p in sorted(MANEUVER_DIR.glob('*.csv'))}
    if names is None:
        return list(present.values())
    missing = [n for n in names if n not in present]
    if missing:
        raise ValueError(f'--maneuvers {missing[0]} is invalid: allowed one of '
                         f'{", ".join(present) or "(none present)"} (references in '
                         f'{_display_path(MANEUVER_DIR)})')
    return [present[n] for n in names]


def make_maneuver_bag(reference: Path, out_dir: Path) -> Dict[str, object]:
    """Write ``out_dir/maneuver_<name>.mcap`` from a maneuver reference; return a summary.

    The states are the reference metadata's motion (``motion``, a ramp of
    npam_ros.core.motion) at :data:`RATE_HZ` from t̂ = 0 (stamp
    :data:`EPOCH_NS`) to the reference's last sample: ``h = c ĥ(t̂)``,
    ``ḣ = U∞ dĥ/dt̂``, ``θ``, ``θ̇ = (U∞/c) dθ/dt̂`` at ``t̂ = t U∞/c``.
    ``/dns/wrench`` is the OpenFOAM force ``F = F̂ ρ U∞² c b`` (wing frame:
    ``force.x = −F̂x ρ U∞² c b``) and moment (torque.y ``= −M̂ ρ U∞² c² b``,
    :func:`reference_wrench`) linearly interpolated to the stamps the
    reference covers.  The provenance records the motion (JSON of
    ``motion_dict``) and ``time_origin_ns``, the stamp of t̂ = 0 (a maneuver
    has no phase to align by), and no harmonic kinematics keys.
    """
    history = read_force_history(reference)
    motion = motion_from_metadata(history.metadata, str(reference))
    if motion is None or isinstance(motion, Kinematics):
        raise ValueError(f'{_display_path(reference)}: metadata motion is invalid: allowed a '
                         'maneuver (a ramp of npam_ros.core.motion)')
    name = Path(reference).stem
    end_s = float(history.t_hat[-1]) * SCALE.time_unit
    n = int(math.floor(end_s * RATE_HZ + 1e-9)) + 1
    stamps = EPOCH_NS + np.arange(n, dtype=np.int64) * (10**9 // RATE_HZ)
    t_hat = (stamps - EPOCH_NS).astype(float) * 1e-9 / SCALE.time_unit
    states = (SCALE.chord * motion.plunge(t_hat), SCALE.u_inf * motion.plunge_rate(t_hat),
              motion.pitch(t_hat), motion.pitch_rate(t_hat) / SCALE.time_unit)
    covered = (t_hat >= history.t_hat[0]) & (t_hat <= history.t_hat[-1])
    path = out_dir / f'maneuver_{name}.mcap'
    provenance = {
        'generator': 'scripts/make_bags.py', 'case': name,
        'maneuver': history.metadata.get('maneuver', ''),
        'motion': json.dumps(motion_dict(motion), sort_keys=True),
        'time_origin_ns': str(EPOCH_NS),
        'chord_m': repr(SCALE.chord), 'span_m': repr(SCALE.span),
        'rho_kg_m3': repr(SCALE.rho), 'u_inf_m_s': repr(SCALE.u_inf),
        'nu_m2_s': repr(NU_AIR), 'reynolds': f'{SCALE.reynolds(NU_AIR):.6g}',
        'period_hat': repr(motion.period), 'duration_s': f'{(n - 1) / RATE_HZ:.3f}',
        'rate_hz': str(RATE_HZ), 'wrench_frame': FRAME_ID,
        'reference': _display_path(reference),
        'reference_source': history.metadata.get('source', ''),
    }
    _write_bag(path, stamps, states, reference_wrench(history, t_hat, covered), provenance)
    return {'case': name, 'file': path.name, 'size': path.stat().st_size, 'samples': n,
            'wrench': int(covered.sum()), 'motion': motion,
            'maneuver': provenance['maneuver'], 'duration': (n - 1) / RATE_HZ,
            'reference': provenance['reference'], 'source': provenance['reference_source']}


def _maneuver_table(rows: List[Dict[str, object]]) -> str:
    lines = [BEGIN_MANEUVERS, '',
             '| bag | maneuver | start → end (k, h0/c, θm [°], θ0 [°], φ [°]) | change '
             't U∞/c | duration [s] | samples per state topic | `dns/wrench` | size | '
             'reference |',
             '|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        m = r['motion']

        def setting(st):
            return (f'{st.k:g}, {st.h0:g}, {math.degrees(st.theta_m):g}, '
                    f'{math.degrees(st.theta0):g}, {math.degrees(st.phi):g}')
        ref = r['reference'] + (f' ({r["source"]})' if r['source'] else '')
        lines.append(f'| `{r["file"]}` | {r["maneuver"]} | {setting(m.start)} → '
                     f'{setting(m.end)} | {m.t_a:.3f}–{m.t_b:.3f} | {r["duration"]:.3f} | '
                     f'{r["samples"]} | {r["wrench"]} | {r["size"] / 1024:.0f} KiB | {ref} |')
    lines += ['', END_MANEUVERS]
    return '\n'.join(lines)


def _table(rows: List[Dict[str, object]]) -> str:
    lines = [BEGIN, '',
             '| bag | k | h0/c | θ0 [°] | θm [°] | φ [°] | f [Hz] | periods | '
             'samples per state topic | `dns/wrench` | size | reference |',
             '|---|---|---|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        kin = r['kin']
        ref = r['reference'] + (f' ({r["source"]})' if r['source'] else '')
        lines.append(
            f'| `{r["file"]}` | {kin.k:g} | {kin.h0:g} | {math.degrees(kin.theta0):g} | '
            f'{math.degrees(kin.theta_m):g} | {math.degrees(kin.phi):g} | '
            f'{r["freq"]:.4f} | {r["periods"]} | {r["samples"]} | '
            f'{r["wrench"] or "absent"} | {r["size"] / 1024:.0f} KiB | {ref} |')
    lines += ['', END]
    return '\n'.join(lines)


def update_readme(readme: Path, rows: List[Dict[str, object]],
                  maneuver_rows: Optional[List[Dict[str, object]]] = None) -> None:
    """Replace the generated tables between their markers of ``readme`` (append if absent).

    The maneuvers' table is rewritten only when ``maneuver_rows`` is given.
    """
    text = readme.read_text(encoding='utf-8') if readme.is_file() else ''
    pairs = [(BEGIN, END, _table(rows))]
    if maneuver_rows is not None:
        pairs.append((BEGIN_MANEUVERS, END_MANEUVERS, _maneuver_table(maneuver_rows)))
    for begin, end, table in pairs:
        if begin in text and end in text:
            head, rest = text.split(begin, 1)
            tail = rest.split(end, 1)[1]
            text = head + table + tail
        else:
            text = text.rstrip('\n') + '\n\n' + table + '\n'
    readme.write_text(text, encoding='utf-8')


def main(argv: Optional[List[str]] = None) -> int:
    """Generate the bags; print one line per bag."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--cases', nargs='+', default=list(DEFAULT_CASES))
    parser.add_argument('--periods', type=int, default=6, help='whole periods (>= 5)')
    parser.add_argument('--out', type=Path, default=REPO / 'bags')
    parser.add_argument('--maneuvers', nargs='*', default=None, metavar='NAME',
                        help='maneuver bags to make (default: one per reference in '
                             'npam_ros/data/reference/maneuvers; none when given no name)')
    parser.add_argument('--no-readme', action='store_true', help='do not touch README.md')
    opts = parser.parse_args(argv)
    if opts.periods < 5:
        parser.error('--periods must be >= 5')
    opts.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for case in opts.cases:
        try:
            ref = reference_path(case)
            row = make_bag(case, opts.out, opts.periods, Path(str(ref)) if ref else None)
        except ValueError as exc:
            print(f'make_bags: case {case}: {exc}', file=sys.stderr)
            return 1
        rows.append(row)
        print(f'{opts.out / row["file"]}: {row["samples"]} samples x 2 state topics, '
              f'dns/wrench {row["wrench"] or "absent"}, {row["size"]} bytes')
    maneuver_rows = []
    try:
        references = maneuver_references(opts.maneuvers)
        for ref in references:
            row = make_maneuver_bag(ref, opts.out)
            maneuver_rows.append(row)
            print(f'{opts.out / row["file"]}: {row["samples"]} samples x 2 state topics, '
                  f'dns/wrench {row["wrench"]}, {row["size"]} bytes ({row["maneuver"]})')
    except ValueError as exc:
        print(f'make_bags: {exc}', file=sys.stderr)
        return 1
    if not opts.no_readme:
        update_readme(opts.out / 'README.md', rows,
                      maneuver_rows if opts.maneuvers != [] else None)
    return 0


if __name__ == '__main__':
    sys.exit(main())
