"""Maneuver bags (scripts/make_bags.py, bags/maneuver_<name>.mcap) and their time origin."""

import json
import math
from pathlib import Path
import sys

import numpy as np
import pytest

from npam_ros.analysis.replay import compare_recording
from npam_ros.core.kinematics import Kinematics
from npam_ros.core.motion import motion_dict, Ramp
from npam_ros.core.resources import REFERENCE_DIR
from npam_ros.io.bag import BagReader
from npam_ros.io.bag_forces import (bag_provenance, motion_from_provenance, reference_from_bag,
                                    time_origin_ns)
from npam_ros.io.cdr import parse_joint_state, parse_wrench_stamped
from npam_ros.io.force_history import (ForceHistory, motion_from_metadata, read_force_history,
                                       write_force_history)

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / 'scripts'))
import make_bags  # noqa: E402

MANEUVERS = sorted((REFERENCE_DIR / 'maneuvers').glob('*.csv'))
KIN = Kinematics.from_degrees(1.0, 1.41, 10, 30, 90)
C, U = make_bags.SCALE.chord, make_bags.SCALE.u_inf


def _messages(path, topic, parse):
    return [parse(m.msg) for m in BagReader(path).messages([topic], decode=False)]


def test_every_maneuver_reference_has_its_bag_with_the_motion_of_its_metadata():
    """One bag per OpenFOAM maneuver present (rerun scripts/make_bags.py when one arrives)."""
    assert len(MANEUVERS) >= 3
    for ref_path in MANEUVERS:
        bag = REPO / 'bags' / f'maneuver_{ref_path.stem}.mcap'
        assert bag.is_file(), f'{bag.name} missing: run scripts/make_bags.py'
        ref = read_force_history(ref_path)
        prov = bag_provenance(bag)
        assert motion_dict(motion_from_provenance(prov)) == motion_dict(
            motion_from_metadata(ref.metadata))
        assert int(prov['time_origin_ns']) == make_bags.EPOCH_NS
        assert not {'k', 'h0_over_c', 'theta_m_deg'} & set(prov)  # not a harmonic case
        topics = BagReader(bag).topics
        n = int(math.floor(ref.t_hat[-1] * C / U * 1000 + 1e-9)) + 1
        assert topics['/plunge_state'].message_count == topics['/pitch_state'].message_count == n
        covered = np.arange(n) * 1e-3 * U / C >= ref.t_hat[0]
        assert topics['/dns/wrench'].message_count == int(covered.sum())


def _decoded(path):
    """Every message of a bag decoded, per topic: stamps and names exact, values as arrays."""
    out = {}
    for topic in ('/plunge_state', '/pitch_state', '/dns/wrench'):
        parse = parse_wrench_stamped if topic == '/dns/wrench' else parse_joint_state
        msgs = _messages(path, topic, parse)
        out[topic] = ([(m[0], m[1]) for m in msgs],
                      np.array([np.concatenate([m[2], m[3]]) for m in msgs]))
    return out


@pytest.mark.slow
def test_the_shipped_maneuver_bags_are_what_the_script_makes_now(tmp_path):
    """Current: each regenerated bag decodes to the shipped one's messages and provenance.

    Stamps, names, frames and provenance are equal; the values to float round-off (the
    motion's sines differ in the last bit between CPUs' vectorised numpy).  Deterministic:
    made twice on one machine, a bag is the same byte for byte.
    """
    for i, ref_path in enumerate(MANEUVERS):
        row = make_bags.make_maneuver_bag(ref_path, tmp_path)
        made, shipped = tmp_path / row['file'], REPO / 'bags' / row['file']
        assert bag_provenance(made) == bag_provenance(shipped)
        new, old = _decoded(made), _decoded(shipped)
        for topic in new:
            assert new[topic][0] == old[topic][0], topic
            np.testing.assert_allclose(new[topic][1], old[topic][1], rtol=1e-12, atol=1e-12,
                                       err_msg=topic)
        if i == 0:
            again = make_bags.make_maneuver_bag(ref_path, tmp_path / 'again')
            assert (tmp_path / 'again' / again['file']).read_bytes() == made.read_bytes()


def _from_rest_reference(tmp_path) -> Path:
    """A start from rest (amplitudes 0 → case 1003's over the third period), 6 periods."""
    ramp = Ramp.from_rest(KIN, 2 * KIN.period, 3 * KIN.period)
    t = np.arange(1, 6 * 250 + 1) * KIN.period / 250
    hist = ForceHistory(t, 0.1 * np.sin(t), 0.4 + 0.2 * np.cos(0.5 * t),
                        h_hat=ramp.plunge(t), theta=ramp.pitch(t),
                        metadata={'motion': json.dumps(motion_dict(ramp)),
                                  'maneuver': 'start from rest', 'source': 'synthetic'})
    path = tmp_path / 'maneuvers' / 'from-rest.csv'
    write_force_history(path, hist)
    return path


def test_a_maneuver_bag_holds_the_motion_and_the_reference_force(tmp_path):
    path = _from_rest_reference(tmp_path)
    ref = read_force_history(path)
    ramp = motion_from_metadata(ref.metadata)
    row = make_bags.make_maneuver_bag(path, tmp_path)
    bag = tmp_path / 'maneuver_from-rest.mcap'
    assert row['file'] == bag.name and row['maneuver'] == 'start from rest'
    plunge = _messages(bag, '/plunge_state', parse_joint_state)
    pitch = _messages(bag, '/pitch_state', parse_joint_state)
    stamps = np.array([p[0] for p in plunge])
    assert stamps[0] == make_bags.EPOCH_NS and np.all(np.diff(stamps) == 1_000_000)
    t_hat = (stamps - make_bags.EPOCH_NS) * 1e-9 * U / C
    assert t_hat[-1] <= ref.t_hat[-1] < t_hat[-1] + 1e-3 * U / C
    h = np.array([p[2][0] for p in plunge])
    hdot = np.array([p[3][0] for p in plunge])
    th = np.array([p[2][0] for p in pitch])
    thdot = np.array([p[3][0] for p in pitch])
    np.testing.assert_allclose(h, C * ramp.plunge(t_hat), rtol=0, atol=1e-15)
    np.testing.assert_allclose(hdot, U * ramp.plunge_rate(t_hat), rtol=0, atol=1e-15)
    np.testing.assert_allclose(th, ramp.pitch(t_hat), rtol=0, atol=1e-15)
    np.testing.assert_allclose(thdot, ramp.pitch_rate(t_hat) * U / C, rtol=0, atol=1e-12)
    assert np.all(h[t_hat < ramp.t_a] == 0.0)     # at rest before the change
    wrench = _messages(bag, '/dns/wrench', parse_wrench_stamped)
    tw = (np.array([w[0] for w in wrench]) - make_bags.EPOCH_NS) * 1e-9 * U / C
    unit = make_bags.SCALE.force_unit
    np.testing.assert_allclose([-w[2][0] / unit for w in wrench],
                               np.interp(tw, ref.t_hat, ref.fx_hat), rtol=0, atol=1e-15)
    np.testing.assert_allclose([w[2][2] / unit for w in wrench],
                               np.interp(tw, ref.t_hat, ref.fz_hat), rtol=0, atol=1e-15)
    assert tw[0] >= ref.t_hat[0] and len(wrench) == int(np.sum(t_hat >= ref.t_hat[0]))
    # read back: the reference on the motion's t̂ (origin from the provenance), motion kept
    back = reference_from_bag(bag)
    np.testing.assert_allclose(back.t_hat, tw, rtol=0, atol=1e-12)
    assert motion_dict(motion_from_metadata(back.metadata)) == motion_dict(ramp)
    # a harmonic reference is not a maneuver
    harmonic = tmp_path / 'harmonic.csv'
    write_force_history(harmonic, ForceHistory(ref.t_hat, ref.fx_hat, ref.fz_hat,
                                               kinematics=KIN))
    with pytest.raises(ValueError, match='metadata motion is invalid: allowed a maneuver'):
        make_bags.make_maneuver_bag(harmonic, tmp_path)
    with pytest.raises(ValueError, match=r'--maneuvers nope is invalid: allowed one of'):
        make_bags.maneuver_references(['nope'])


def test_a_recording_without_provenance_is_put_on_the_motion_s_time(tmp_path):
    """The origin of a recording that has no time_origin_ns: its first upward plunge
    crossing at the motion's own — exact for a motion starting mid-upstroke, within one
    sample for a start from rest (the wing at rest has h = 0)."""
    ramp = Ramp.from_rest(KIN, 2 * KIN.period, 3 * KIN.period)
    k_down = motion_from_metadata(read_force_history(
        REFERENCE_DIR / 'maneuvers' / 'k-down.csv').metadata)
    for motion, tol_ns in ((k_down, 0), (ramp, 1_000_000)):
        offset = 123_456_789_000  # the recording's clock: any epoch
        stamps = offset + np.arange(2000, dtype=np.int64) * 1_000_000
        t_hat = (stamps - offset) * 1e-9 * U / C
        states = (C * motion.plunge(t_hat), U * motion.plunge_rate(t_hat),
                  motion.pitch(t_hat), motion.pitch_rate(t_hat) * U / C)
        bag = tmp_path / 'recording.mcap'
        make_bags._write_bag(bag, stamps, states, None, {'generator': 'test'})
        assert abs(time_origin_ns(bag, motion) - offset) <= tol_ns


def test_the_replay_comparison_of_a_maneuver_bag_is_in_time_after_the_first_period(tmp_path):
    """A maneuver bag's own /dns/wrench as the 'recording' scores 0, sample by sample in time
    after the first period (no folding), with a figure in time and one per stroke."""
    bag = REPO / 'bags' / 'maneuver_k-down.mcap'
    run = compare_recording(bag, bag, topic='/dns/wrench', label='self')
    comp = run.comparison
    assert comp.ct.eps_max == 0.0 and comp.cz.eps_max == 0.0
    assert comp.method.startswith('time domain, sample by sample after the first period')
    period = motion_from_provenance(bag_provenance(bag)).period
    assert comp.t_hat[0] >= period and comp.t_hat[0] < period + 1e-3 * U / C
    # a settle time the run cannot give is refused in one line
    with pytest.raises(ValueError, match=r'--settle-periods = 9 is invalid: allowed 0 to'):
        compare_recording(bag, bag, topic='/dns/wrench', settle_periods=9)


@pytest.mark.slow
def test_the_replay_comparison_of_a_maneuver_draws_it_in_time_and_per_stroke(tmp_path):
    bag = REPO / 'bags' / 'maneuver_k-down.mcap'
    plot = tmp_path / 'ct_cz.png'
    run = compare_recording(bag, bag, plot=str(plot), topic='/dns/wrench', label='self')
    assert run.plot == str(plot) and plot.read_bytes()[:4] == b'\x89PNG'
    assert Path(run.stroke_plot).name == 'ct_cz_strokes.png'
    assert Path(run.stroke_plot).read_bytes()[:4] == b'\x89PNG'
