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
  (x forward = −x downstream of the model frame, y left, z up), torque zero,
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

The script also rewrites the generated table in ``bags/README.md``.
"""

from __future__ import annotations

import argparse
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
from npam_ros.io.force_history import read_force_history, whole_periods  # noqa: E402
from npam_ros.core.kinematics import Kinematics  # noqa: E402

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

    def wrench(self, stamp_ns: int, fx: float, fz: float) -> bytes:
        msg = self.WrenchStamped(
            header=self.header(stamp_ns, FRAME_ID),
            wrench=self.Wrench(force=self.Vector3(x=fx, y=0.0, z=fz),
                               torque=self.Vector3(x=0.0, y=0.0, z=0.0)))
        return bytes(self.ts.serialize_cdr(msg, 'geometry_msgs/msg/WrenchStamped'))


def _display_path(path: Path) -> str:
    try:
        return str(Path(path).resolve().relative_to(REPO))
    except ValueError:
        return str(path)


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

    fx_n = fz_n = None
    covered = np.zeros(n, dtype=bool)
    if history is not None:
        covered = (t_hat >= history.t_hat[0]) & (t_hat <= history.t_hat[-1])
        fx_n = -SCALE.force_n(np.interp(t_hat, history.t_hat, history.fx_hat))  # wing x = -x
        fz_n = SCALE.force_n(np.interp(t_hat, history.t_hat, history.fz_hat))

    path = out_dir / f'case_{case}.mcap'
    ser = _Serializer()
    with mcap_io.BagWriter(path, overwrite=True, compression='zstd') as bag:
        bag.add_topic('/plunge_state', 'sensor_msgs/msg/JointState', [STATE_QOS])
        bag.add_topic('/pitch_state', 'sensor_msgs/msg/JointState', [STATE_QOS])
        if history is not None:
            bag.add_topic('/dns/wrench', 'geometry_msgs/msg/WrenchStamped', [STATE_QOS])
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
        bag.add_metadata('npam_provenance', provenance)
        for i in range(n):
            s = int(stamps[i])
            bag.write('/plunge_state', ser.joint_state(s, 'plunge', h[i], hdot[i]), s)
            bag.write('/pitch_state', ser.joint_state(s, 'pitch', theta[i], thetadot[i]), s)
            if history is not None and covered[i]:
                bag.write('/dns/wrench', ser.wrench(s, fx_n[i], fz_n[i]), s)
    return {'case': case, 'file': path.name, 'size': path.stat().st_size, 'samples': n,
            'wrench': int(covered.sum()), 'periods': periods, 'freq': 1.0 / period_s,
            'kin': kin, 'reference': provenance['reference'],
            'source': provenance['reference_source']}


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


def update_readme(readme: Path, rows: List[Dict[str, object]]) -> None:
    """Replace the generated table between the markers of ``readme`` (append if absent)."""
    text = readme.read_text(encoding='utf-8') if readme.is_file() else ''
    table = _table(rows)
    if BEGIN in text and END in text:
        head, rest = text.split(BEGIN, 1)
        tail = rest.split(END, 1)[1]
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
    if not opts.no_readme:
        update_readme(opts.out / 'README.md', rows)
    return 0


if __name__ == '__main__':
    sys.exit(main())
