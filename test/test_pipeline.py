"""The main job and the user replay test: real processes over loopback DDS."""

import json
import os
from pathlib import Path
import subprocess
import sys

import numpy as np

from npam_ros.cases import thesis_case
from npam_ros.force_history import ForceHistory, write_force_history
from npam_ros.force_model import option2

REPO = Path(__file__).resolve().parent.parent
CASE_0002 = ('--param', "case:='0002'", '--param', 'nominal_theta_m:=0.0', '--param',
             'nominal_phi:=1.2217304763960306')  # estimator configured for case 0002


def npam(*args, domain):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(domain))
    return subprocess.run([sys.executable, '-m', 'npam_ros.cli', *args], env=env, cwd=REPO,
                          capture_output=True, text=True, timeout=240)


def test_demo_runs_the_whole_pipeline_with_no_drops(tmp_path):
    p = npam('demo', '--out', str(tmp_path), '--json', domain=61)
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert d['state_samples'] == 1605 and d['wrench_messages'] == 1605 and d['dropped'] == 0
    assert (tmp_path / 'recorded.mcap').stat().st_size > 10000
    assert (tmp_path / 'ct_cz.png').read_bytes()[:4] == b'\x89PNG'
    # online estimate equals the offline library prediction away from the alpha jumps
    assert d['comparison']['ct']['eps_avg'] < 0.02 and d['comparison']['cz']['eps_avg'] < 0.03


def test_replay_test_fails_past_threshold_against_a_wrong_reference(tmp_path):
    case = thesis_case('0002')
    r = option2(case.kinematics, case.coefficients)
    ref = tmp_path / 'shifted.csv'
    write_force_history(ref, ForceHistory(r.t, r.fx - 0.25, r.fz, kinematics=case.kinematics,
                                          metadata={'case': '0002'}))
    p = npam('replay-test', str(REPO / 'bags' / 'case_0002.mcap'), '--reference', str(ref),
             '--max-eps-ct', '0.3', '--out', str(tmp_path / 'run'), '--json', *CASE_0002,
             domain=62)
    assert p.returncode == 1, p.stdout + p.stderr
    d = json.loads(p.stdout)
    assert d['dropped'] == 0
    assert abs(d['comparison']['ct']['eps_avg'] - 0.5) < 0.05  # the 2 * 0.25 shift in Ct
    assert 'Ct eps_avg' in p.stderr and 'FAIL' in p.stderr


def test_replay_test_passes_and_compare_reads_the_recording(tmp_path):
    p = npam('replay-test', str(REPO / 'bags' / 'case_0002.mcap'), '--max-eps-ct', '0.05',
             '--max-eps-cz', '0.05', '--out', str(tmp_path), *CASE_0002, domain=63)
    assert p.returncode == 0, p.stdout + p.stderr
    assert 'npam: PASS' in p.stdout and '0 dropped' in p.stdout
    # offline compare of the recorded bag with the library: the same numbers
    case = thesis_case('0002')
    r = option2(case.kinematics, case.coefficients)
    ref = tmp_path / 'offline.csv'
    write_force_history(ref, ForceHistory(r.t, r.fx, r.fz, kinematics=case.kinematics,
                                          metadata={'case': '0002'}))
    q = npam('compare', '--bag', str(tmp_path / 'recorded.mcap'), '--reference', str(ref),
             '--json', domain=64)
    assert q.returncode == 0, q.stderr
    d = json.loads(q.stdout)
    assert d['comparison']['ct']['eps_avg'] < 0.05
    assert np.isfinite(d['comparison']['cz']['sigma'])
