"""Maneuver bags through DDS: replay-test passes, every wrench is the offline twin's.

For every ``bags/maneuver_<name>.mcap`` (one per OpenFOAM maneuver,
scripts/make_bags.py): ``npam replay-test`` through the real nodes on
loopback DDS records one wrench per state sample, compares the recording
with the bag's ``/dns/wrench`` sample by sample in time after the first
period, and each recorded wrench equals the ROS-free estimator's offline run
of the same samples (``run_offline``) to float round-off — with the vortex
model time-marched (``vortex_path`` march) on every bag, and with the default
model (NPAM) on the start from rest and the fastest change (the stroke updates
on a changing motion, which both models go through, are covered on every bag
by the first).
"""

import json
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from npam_ros.estimator import EstimatorConfig, run_offline
from npam_ros.ros.rosbag import BagReader

from _process_support import ros_env

pytestmark = pytest.mark.dds

REPO = Path(__file__).resolve().parent.parent
BAGS = sorted((REPO / 'bags').glob('maneuver_*.mcap'))
MODELS = {'npam': (), 'vortex-march': ('--param', 'model:=vortex', '--param',
                                       'vortex_path:=march')}


def npam(*args, domain):
    return subprocess.run([sys.executable, '-m', 'npam_ros.cli', *args], env=ros_env(domain),
                          cwd=REPO, capture_output=True, text=True, timeout=600)


def _stamp(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def test_there_are_maneuver_bags():
    assert len(BAGS) >= 3 and sum(m == 'npam' for _, m in RUNS) == 2


RUNS = [(b, m) for b in BAGS for m in sorted(MODELS)
        if m == 'vortex-march' or b.stem in ('maneuver_from-rest', 'maneuver_k-thm-fast')]


@pytest.mark.parametrize('bag,model', RUNS, ids=[f'{b.stem}-{m}' for b, m in RUNS])
def test_replay_of_a_maneuver_bag_passes_and_equals_the_offline_twin(tmp_path, bag, model):
    domain = 40 + 2 * BAGS.index(bag) + sorted(MODELS).index(model)
    p = npam('replay-test', str(bag), *MODELS[model], '--strokes', '--out', str(tmp_path),
             '--json', domain=domain)
    assert p.returncode == 0, p.stdout + p.stderr
    d = json.loads(p.stdout)
    n = BagReader(bag).topics['/plunge_state'].message_count
    assert d['state_samples'] == d['wrench_messages'] == n and d['dropped'] == 0
    assert d['reference'] == f'{bag} (/dns/wrench)'
    cmp = d['comparison']
    assert cmp['method'].startswith('time domain, sample by sample after the first period')
    phases = {s['phase'] for s in cmp['strokes']}   # a start from rest has no stroke before
    assert {'during', 'after'} <= phases <= {'before', 'during', 'after'}
    assert np.isfinite(cmp['ct']['eps_avg']) and np.isfinite(cmp['during_over_after']['cz'])
    assert Path(d['plot']).is_file() and Path(d['stroke_plot']).is_file()
    # every recorded wrench is the offline twin's for the same state samples
    reader = BagReader(bag)
    samples = [(m.topic.strip('/').split('_')[0], _stamp(m.msg), m.msg.position[0],
                m.msg.velocity[0]) for m in reader.messages(['/plunge_state', '/pitch_state'])]
    cfg = EstimatorConfig() if model == 'npam' else EstimatorConfig(model='vortex',
                                                                    vortex_path='march')
    offline = run_offline(cfg, samples)
    rec = {_stamp(m.msg): m.msg.wrench
           for m in BagReader(tmp_path / 'recorded.mcap').messages(['/wrench'])}
    assert len(rec) == len(offline.stamps_ns) == n
    got = np.array([[rec[s].force.x, rec[s].force.y, rec[s].force.z]
                    for s in offline.stamps_ns])
    np.testing.assert_allclose(got, offline.forces, rtol=1e-9, atol=1e-15)
    tq = np.array([[rec[s].torque.x, rec[s].torque.y, rec[s].torque.z]
                   for s in offline.stamps_ns])
    np.testing.assert_allclose(tq, offline.torques, rtol=1e-9, atol=1e-18)
    assert np.abs(tq[:, 1]).max() > 0.0            # the moment is published
    diag = [m.msg for m in BagReader(tmp_path / 'recorded.mcap').messages(['/diagnostics'])]
    values = {kv.key: kv.value for m in diag for s in m.status for kv in s.values}
    assert values.get('model') == cfg.model
    if model != 'npam':
        assert values.get('model_path', '').startswith('vortex march')
        extended = run_offline(EstimatorConfig(model='extended'), samples)
        assert np.max(np.abs(offline.forces - extended.forces)) > 1e-4  # the march is in use
