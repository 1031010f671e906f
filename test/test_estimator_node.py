"""The estimator node as a real process over real DDS (loopback, domain 32)."""

import math
import os
import signal
import subprocess
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from npam_ros.models.cases import thesis_case
from npam_ros.core.units import KinematicsSI, Scale
from npam_ros.estimator import (EstimatorConfig, EstimatorCore, SampleForce, StrokeMean,
                                UpdateApplied)
from npam_ros.models.npam import predict

from _estimator_support import config_params, diag_values, Driver, motion, ros_env, \
    start_estimator, stop, wait_until

pytestmark = pytest.mark.dds

DOMAIN = 32
N_SAMPLES = 1200  # 1.2 s at 1 kHz: 4.5 periods, 8 complete strokes


@pytest.fixture(scope='module')
def driver():
    d = Driver(DOMAIN)
    yield d
    d.close()


@pytest.fixture(scope='module')
def estimator(tmp_path_factory):
    log = tmp_path_factory.mktemp('estimator') / 'estimator.log'
    proc = start_estimator(DOMAIN, str(log))
    yield proc
    rc = stop(proc)
    text = log.read_text()
    assert rc == 0, text
    assert 'Traceback' not in text, text


def joint(name, stamp_ns, pos, vel):
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.name = [name]
    msg.position = [pos]
    msg.velocity = [vel]
    return msg


def stamp(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def double(name, value):
    return ParameterMsg(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                        double_value=value))


def string(name, value):
    return ParameterMsg(name=name, value=ParameterValue(type=ParameterType.PARAMETER_STRING,
                                                        string_value=value))


def get_params(driver, node, names):
    res = driver.call(GetParameters, f'/{node}/get_parameters', GetParameters.Request(
        names=names))
    return [v.double_value if v.type == ParameterType.PARAMETER_DOUBLE else v.string_value
            for v in res.values]


def test_stream_gives_library_forces_strokes_and_diagnostics(driver, estimator):
    wrenches = driver.collect(WrenchStamped, 'wrench')
    strokes = driver.collect(WrenchStamped, 'stroke_wrench')
    powers = driver.collect(Vector3Stamped, 'stroke_power')
    diags = driver.collect(DiagnosticArray, 'diagnostics')
    pub_h = driver.publisher(JointState, 'plunge_state')
    pub_t = driver.publisher(JointState, 'pitch_state')
    assert wait_until(lambda: pub_h.get_subscription_count() >= 1
                      and pub_t.get_subscription_count() >= 1, 20), 'estimator not subscribed'

    def heartbeats():
        return [s for m in list(diags) for s in m.status if s.name == 'estimator: heartbeat']
    assert wait_until(lambda: heartbeats(), 10), 'no heartbeat diagnostics'
    hb = heartbeats()[0]  # (the start-up update may come first if we matched early)
    assert hb.message.startswith('no complete period yet: using the nominal kinematics')

    sent = [motion(i) for i in range(N_SAMPLES)]
    start = time.perf_counter()
    for i, (ns, h, hd, th, thd) in enumerate(sent):  # paced at 1 kHz
        while time.perf_counter() < start + i * 1e-3:
            time.sleep(0.0002)
        pub_h.publish(joint('plunge', ns, h, hd))
        pub_t.publish(joint('pitch', ns, th, thd))
    assert wait_until(lambda: len(wrenches) >= N_SAMPLES, 15)
    time.sleep(0.3)
    with driver.lock:
        got, got_strokes, got_powers = list(wrenches), list(strokes), list(powers)
        got_diags = [s for m in diags for s in m.status]

    # offline: the same samples through the library with the configured parameters
    cfg = EstimatorConfig().with_values(config_params())
    core = EstimatorCore(cfg)
    events = []
    for ns, h, hd, th, thd in sent:
        events += core.add_plunge(ns, h, hd) + core.add_pitch(ns, th, thd)
    expected = [e for e in events if isinstance(e, SampleForce)]
    assert len(got) == len(expected) == N_SAMPLES  # every paired sample, none dropped
    hist = list(core.history)
    for msg, (ns, h, hd, th, thd), e in zip(got, sent, expected):
        assert stamp(msg) == ns and msg.header.frame_id == 'wing'
        upd = [u for s, u in hist if s <= ns][-1]  # the update in effect at this stamp
        sc = upd.scale
        fx, fz, _ = upd.state.state.force(np.array([hd / sc.u_inf]), np.array([th]))
        f, t = msg.wrench.force, msg.wrench.torque
        assert f.x == pytest.approx(-fx[0] * sc.force_unit, rel=1e-9)  # thrust positive
        assert f.z == pytest.approx(fz[0] * sc.force_unit, rel=1e-9)
        assert f.y == 0.0 and (t.x, t.z) == (0.0, 0.0)
        assert t.y == pytest.approx(e.torque[1], rel=1e-9) and t.y != 0.0  # the moment

    # before the first update: the nominal case straight from the library
    scale = Scale(0.03, 0.1, 1.2, 0.5, 0.25)
    nominal = predict(KinematicsSI(0.03, 3.74, math.radians(10), math.radians(30),
                                   math.radians(90)).to_hat(scale),
                      thesis_case('1003').coefficients, option=2)
    first = next(e.stamp_ns for e in events if isinstance(e, UpdateApplied) and e.stamp_ns)
    early = [(m, s) for m, s in zip(got, sent) if s[0] < first]
    assert len(early) > 300
    fx, fz, _ = nominal.state.force(np.array([s[2] / 0.5 for _, s in early]),
                                    np.array([s[3] for _, s in early]))
    np.testing.assert_allclose([m.wrench.force.x for m, _ in early], -fx * scale.force_unit,
                               rtol=1e-9)
    np.testing.assert_allclose([m.wrench.force.z for m, _ in early], fz * scale.force_unit,
                               rtol=1e-9)

    # stroke means
    exp_strokes = [e for e in events if isinstance(e, StrokeMean)]
    assert len(got_strokes) == len(exp_strokes) == 8
    for m, e in zip(got_strokes, exp_strokes):
        assert stamp(m) == e.stamp_ns
        assert m.wrench.force.x == pytest.approx(e.force[0], rel=1e-9)
        assert m.wrench.force.z == pytest.approx(e.force[2], rel=1e-9)
        assert m.wrench.torque.y == pytest.approx(e.torque[1], rel=1e-9)
    assert len(got_powers) == len(exp_strokes)
    for m, e in zip(got_powers, exp_strokes):
        assert stamp(m) == e.stamp_ns and m.header.frame_id == 'wing'
        assert (m.vector.x, m.vector.y) == pytest.approx((e.power, e.force[0]), rel=1e-9)
        assert m.vector.x > 0.0          # the flapping wing costs power
        assert (math.isnan(m.vector.z) and math.isnan(e.efficiency)) or \
            m.vector.z == pytest.approx(e.efficiency, rel=1e-9)

    def stroke_power_beats():
        return [float(diag_values(s)['stroke_power_w']) for s in heartbeats()
                if diag_values(s).get('stroke_power_w', 'nan') != 'nan']
    last = exp_strokes[-1].power
    assert wait_until(lambda: stroke_power_beats()[-1:] == [pytest.approx(last, rel=1e-9)],
                      5), f'no heartbeat with the last stroke power {last}'

    # one diagnostics per update, with the identified kinematics
    updates = [diag_values(s) for s in got_diags if s.name == 'estimator: update'
               and diag_values(s).get('kinematics_source') == 'identified']
    exp_updates = [e for e in events if isinstance(e, UpdateApplied)
                   and e.update.source == 'identified']
    # 8 complete strokes; an update per stroke end from the 2nd on, in effect one stroke later
    assert len(updates) == len(exp_updates) == 6
    for kv in updates:
        assert kv['converged'] == 'true' and kv['in_envelope'] == 'true'
        assert int(kv['iterations']) >= 2
        assert float(kv['frequency_hz']) == pytest.approx(3.74, rel=1e-3)
        assert float(kv['k']) == pytest.approx(1.41, rel=1e-3)
        assert float(kv['h0_m']) == pytest.approx(0.03, rel=1e-3)
        assert float(kv['theta_m_rad']) == pytest.approx(math.radians(10), abs=1e-3)
        assert float(kv['theta0_rad']) == pytest.approx(math.radians(30), abs=1e-3)
        assert float(kv['phi_rad']) == pytest.approx(math.radians(90), abs=1e-3)
        assert float(kv['processing_time_ms']) > 0.0
        assert kv['coefficients'] == 'case:1003'
    assert estimator.poll() is None


def test_burst_of_1000_samples_loses_nothing(driver, tmp_path):
    # A reliable reader: with best effort (the default, for sensor drivers) DDS gives
    # no delivery guarantee, and a burst can overflow the transport's buffers while
    # the node is descheduled on a loaded machine; reliable retransmits.  The burst spans
    # 1 s of stamps, and one stream's callbacks may run far ahead of the other's on a
    # starved core: a plunge sample waits for its pitch up to pairing_max_wait of stamps.
    ns_ = 'burst'
    wrenches = driver.collect(WrenchStamped, f'{ns_}/wrench')
    pub_h = driver.publisher(JointState, f'{ns_}/plunge_state')
    pub_t = driver.publisher(JointState, f'{ns_}/pitch_state')
    proc = start_estimator(DOMAIN, str(tmp_path / 'burst.log'), [
        '-r', '__node:=burst_estimator', '-r', f'__ns:=/{ns_}',
        '-p', 'qos_reliability:=reliable', '-p', 'pairing_max_wait:=10.0'])
    try:
        assert wait_until(lambda: pub_h.get_subscription_count() >= 1
                          and pub_t.get_subscription_count() >= 1, 20)
        time.sleep(0.5)
        for i in range(1000):  # unpaced: the whole burst in well under a second
            ns, h, hd, th, thd = motion(i)
            pub_h.publish(joint('plunge', ns, h, hd))
            pub_t.publish(joint('pitch', ns, th, thd))
        assert wait_until(lambda: len(wrenches) >= 1000, 15), f'{len(wrenches)} of 1000'
        time.sleep(0.2)
        assert [stamp(m) for m in list(wrenches)] == [motion(i)[0] for i in range(1000)]
        assert proc.poll() is None
    finally:
        assert stop(proc) == 0


def test_runtime_parameters_validated_with_reasons(driver, estimator):
    diags = driver.collect(DiagnosticArray, 'diagnostics')
    bad = [(double('chord', -1.0), 'chord'), (double('tolerance', 0.0), 'tolerance'),
           (string('e_model', 'linear'),
            "e_model = 'linear' is invalid: allowed one of constant, parabolic"),
           (string('case', '9999'), "case = '9999' is invalid: allowed one of 0000"),
           (string('plunge_joint', 'z'), 'read-only')]
    for param, reason in bad:
        res = driver.call(SetParameters, '/estimator/set_parameters',
                          SetParameters.Request(parameters=[param]))
        assert not res.results[0].successful
        assert reason in res.results[0].reason
    res = driver.call(SetParameters, '/estimator/set_parameters', SetParameters.Request(
        parameters=[double('chord', -1.0)])).results[0].reason
    # the node's own words for a range, not rclpy's: field, value, range, unit
    assert res == 'chord = -1 m is invalid: allowed [1e-06, 100] m'
    res = driver.call(SetParameters, '/estimator/set_parameters', SetParameters.Request(
        parameters=[string('rho', 'heavy')])).results[0].reason
    assert res == "rho = 'heavy' is invalid: allowed a value of type float"
    ok = driver.call(SetParameters, '/estimator/set_parameters',
                     SetParameters.Request(parameters=[double('rho', 1.0)]))
    assert ok.results[0].successful
    assert get_params(driver, 'estimator', ['rho', 'chord', 'e_model', 'case']) == \
        [1.0, 0.03, 'constant', '1003']
    # every rejection, range and type ones included, is also published as a fault
    for text in ("e_model = 'linear'", 'chord = -1 m is invalid', "rho = 'heavy' is invalid"):
        assert wait_until(lambda: any(
            text in s.message for m in list(diags) for s in m.status), 5), text
    # the accepted change re-ran the update: mean forces scale with rho (1.0 / 1.2); the
    # parameters' defaults are the nominal update's mean forces at rho 1.2
    from npam_ros.estimator.parameters import SPECS
    want = [SPECS[f'mean_force_{a}'].default / 1.2 for a in 'xz']

    def rescaled(s):
        v = diag_values(s)
        return s.name == 'estimator: update' and all(
            abs(float(v.get(f'mean_force_{a}_n', 'nan')) / w - 1.0) < 1e-6
            for a, w in zip('xz', want))
    assert wait_until(lambda: any(rescaled(s) for m in list(diags) for s in m.status), 5)
    assert estimator.poll() is None


def test_u_inf_from_topic(driver, estimator):
    diags = driver.collect(DiagnosticArray, 'diagnostics')
    pub = driver.publisher(Float64, 'u_inf', 10)
    assert wait_until(lambda: pub.get_subscription_count() >= 1, 10)

    def statuses():
        return [s for m in list(diags) for s in m.status]
    # the topic stays fresh (u_inf_timeout 1 s) until the update has used it, however slow
    fresh = threading.Event()

    def feed():
        while not fresh.is_set():
            pub.publish(Float64(data=0.6))
            time.sleep(0.05)
    feeder = threading.Thread(target=feed, daemon=True)
    feeder.start()
    try:
        time.sleep(0.25)                                    # the first readings arrive
        res = driver.call(SetParameters, '/estimator/set_parameters',
                          SetParameters.Request(parameters=[string('u_inf_source', 'topic')]))
        assert res.results[0].successful
        # the accepted change re-runs the update with the topic's U_inf: k = 2 pi f c / U
        assert wait_until(lambda: any(s.name == 'estimator: update'
                                      and diag_values(s).get('u_inf_mps') == '0.6'
                                      for s in statuses()), 5)
    finally:
        fresh.set()
        feeder.join()
    upd = [diag_values(s) for s in statuses() if s.name == 'estimator: update'
           and diag_values(s).get('u_inf_mps') == '0.6'][0]
    assert upd['u_inf_source'] == 'topic'
    assert float(upd['k']) == pytest.approx(2 * math.pi * 3.74 * 0.03 / 0.6, rel=1e-12)
    pub.publish(Float64(data=-1.0))
    assert wait_until(lambda: any('u_inf (topic) = -1.0 m/s is invalid: allowed [1e-06, 1000]'
                                  in s.message and s.level == b'\x01' for s in statuses()), 5)
    # silent for longer than u_inf_timeout (1 s): the heartbeat falls back to the parameter
    time.sleep(1.2)
    n = len(statuses())
    assert wait_until(lambda: any(s.name == 'estimator: heartbeat' and diag_values(s).get(
        'u_inf_source') == 'parameter (u_inf topic silent)' for s in statuses()[n:]), 3)
    hb = [s for s in statuses()[n:] if s.name == 'estimator: heartbeat'][-1]
    assert hb.level == b'\x01' and 'u_inf topic silent for more than u_inf_timeout = 1 s: ' \
        'using the parameter u_inf = 0.5 m/s' in hb.message
    driver.call(SetParameters, '/estimator/set_parameters',
                SetParameters.Request(parameters=[string('u_inf_source', 'parameter')]))
    assert estimator.poll() is None


def test_invalid_startup_parameters_rejected_node_runs(driver, tmp_path):
    diags = driver.collect(DiagnosticArray, 'bad/diagnostics')
    proc = start_estimator(DOMAIN, str(tmp_path / 'bad.log'), [
        '-r', '__node:=bad_estimator', '-r', 'diagnostics:=bad/diagnostics',
        '-r', 'wrench:=bad/wrench', '-r', 'stroke_wrench:=bad/stroke_wrench',
        '-r', 'plunge_state:=bad/plunge_state', '-r', 'pitch_state:=bad/pitch_state',
        '-p', 'chord:=-1.0', '-p', 'case:=9999', '-p', 'e_model:=linear',
        '-p', 'tolerance:=0.0', '-p', 'rho:=-2.0'])
    try:
        assert wait_until(lambda: any(s.name == 'estimator: heartbeat'
                                      for m in list(diags) for s in m.status), 20)
        hb = [s for m in list(diags) for s in m.status if s.name == 'estimator: heartbeat'][0]
        for reason in ('chord = -1 m is invalid: allowed [1e-06, 100] m',
                       "case = '9999' is invalid: allowed one of",
                       "e_model = 'linear' is invalid: allowed one of constant, parabolic",
                       'tolerance = 0 is invalid: allowed [1e-14, 0.01]',
                       'rho = -2 kg/m^3 is invalid: allowed [1e-06, 2000] kg/m^3'):
            assert reason in hb.message
        assert hb.level == b'\x01'  # WARN: running on defaults for the rejected ones
        assert get_params(driver, 'bad_estimator', ['chord', 'case', 'e_model', 'tolerance',
                                                    'rho']) == \
            [0.03, '1003', 'constant', 1e-8, 1.2]
        assert proc.poll() is None
    finally:
        assert stop(proc, sig=signal.SIGTERM) == 0  # SIGTERM ends it as cleanly as SIGINT
    assert 'Traceback' not in (tmp_path / 'bad.log').read_text()


def test_joint_states_mode_and_bad_samples(driver, tmp_path):
    ns_ = 'js'
    wrenches = driver.collect(WrenchStamped, f'{ns_}/wrench')
    diags = driver.collect(DiagnosticArray, f'{ns_}/diagnostics')
    pub = driver.publisher(JointState, f'{ns_}/joint_states')
    proc = start_estimator(DOMAIN, str(tmp_path / 'js.log'), [
        '-r', '__node:=js_estimator', '-r', f'__ns:=/{ns_}', '-p', 'use_joint_states:=true'])
    try:
        assert wait_until(lambda: pub.get_subscription_count() >= 1, 20)
        assert wait_until(lambda: len(diags) >= 1, 10)
        sent = [motion(i) for i in range(400)]
        start = time.perf_counter()
        for i, (ns, h, hd, th, thd) in enumerate(sent):
            while time.perf_counter() < start + i * 1e-3:
                time.sleep(0.0002)
            msg = joint('pitch', ns, th, thd)
            msg.name = ['pitch', 'plunge']
            msg.position, msg.velocity = [th, h], [thd, hd]
            if i == 200:  # a glitch: NaN plunge velocity, then a message without the joint
                msg.velocity = [thd, math.nan]
            if i == 201:
                msg.name = ['pitch', 'heave']
            pub.publish(msg)
        assert wait_until(lambda: len(wrenches) >= 398, 10)
        time.sleep(0.3)
        core = EstimatorCore(EstimatorConfig().with_values(
            dict(config_params(), use_joint_states=True)))
        events = []
        for i, (ns, h, hd, th, thd) in enumerate(sent):
            if i not in (200, 201):
                events += core.add_joints(ns, h, hd, th, thd)
        expected = [e for e in events if isinstance(e, SampleForce)]
        got = list(wrenches)
        assert len(got) == len(expected) == 398
        for m, e in zip(got, expected):
            assert stamp(m) == e.stamp_ns
            assert m.wrench.force.x == pytest.approx(e.force[0], rel=1e-9)
            assert m.wrench.force.z == pytest.approx(e.force[2], rel=1e-9)
        faults = [s for m in list(diags) for s in m.status if s.name == 'estimator: fault']
        messages = ' | '.join(s.message for s in faults)
        assert 'plunge.velocity = nan is invalid: allowed a finite number' in messages
        assert "joint_states.name = ['pitch', 'heave'] is invalid: allowed a list containing " \
            "'plunge'" in messages
        assert all(s.level == b'\x01' for s in faults)
        assert proc.poll() is None
    finally:
        assert stop(proc) == 0
    assert 'Traceback' not in (tmp_path / 'js.log').read_text()


def test_default_params_file_and_descriptors():
    # pure helpers of the node module (no DDS)
    from npam_ros.estimator import SPECS
    from npam_ros.ros.estimator import default_params_file, descriptor, with_default_params
    path = default_params_file()
    assert path is not None and path.endswith('config/estimator.yaml')
    assert with_default_params(['estimator']) == ['estimator', '--ros-args', '--params-file',
                                                  path]
    assert with_default_params(['e', '--ros-args', '-p', 'rho:=1.0']) == \
        ['e', '--ros-args', '--params-file', path, '-p', 'rho:=1.0']  # -p still wins
    given = ['e', '--ros-args', '--params-file', '/x.yaml']
    assert with_default_params(given) == given
    d = descriptor(SPECS['chord'])
    # type and range are in the description and checked by the node (its words, a fault)
    assert 'allowed [1e-06, 100] m' in d.description and '(double)' in d.description
    assert '[m]' in d.description and not d.read_only and d.dynamic_typing
    assert not d.floating_point_range and not d.integer_range
    d = descriptor(SPECS['option'])
    assert 'allowed [1, 2]' in d.description and '(integer)' in d.description
    d = descriptor(SPECS['qos_reliability'])
    assert d.read_only and 'best_effort, reliable' in d.description
    assert descriptor(SPECS['case']).dynamic_typing


def test_the_update_worker_leaves_a_real_time_policy_inherited_from_the_node():
    """``chrt -f`` on the estimator must not put its ~4 ms stroke updates at that priority."""
    import subprocess
    import sys
    code = ('import os; from npam_ros.ros.estimator import drop_realtime as d; '
            'before = os.sched_getscheduler(0); changed = d(); '
            'print(before == os.SCHED_FIFO, changed, os.sched_getscheduler(0) == os.SCHED_OTHER,'
            ' d())')
    run = subprocess.run(['chrt', '-f', '1', sys.executable, '-c', code], capture_output=True,
                         text=True, timeout=60)
    assert run.returncode == 0, run.stderr     # SCHED_FIFO needs CAP_SYS_NICE (root here)
    assert run.stdout.split() == ['True', 'True', 'True', 'False']   # dropped once, then no-op


def integer(name, value):
    return ParameterMsg(name=name, value=ParameterValue(type=ParameterType.PARAMETER_INTEGER,
                                                        integer_value=value))


@pytest.fixture(scope='module')
def typed(driver, tmp_path_factory):
    """An estimator given integers for doubles and misspelt names, from a file and ``-p``."""
    tmp = tmp_path_factory.mktemp('typed')
    params = tmp / 'typed.yaml'
    params.write_text('/**:\n  ros__parameters:\n    span: 1\n    rhoo: 1.0\n')
    diags = driver.collect(DiagnosticArray, 'typed/diagnostics')
    log = tmp / 'typed.log'
    proc = start_estimator(DOMAIN, str(log), [
        '--params-file', str(params), '-r', '__node:=typed_estimator',
        '-r', 'diagnostics:=typed/diagnostics', '-r', 'wrench:=typed/wrench',
        '-r', 'stroke_wrench:=typed/stroke_wrench', '-r', 'plunge_state:=typed/plunge_state',
        '-r', 'pitch_state:=typed/pitch_state', '-p', 'u_inf:=1', '-p', 'nominal_h0:=0',
        '-p', 'u_inff:=2.0'])
    assert wait_until(lambda: any(s.name == 'estimator: heartbeat'
                                  for m in list(diags) for s in m.status), 20), log.read_text()
    yield proc, diags, log
    assert stop(proc) == 0
    assert 'Traceback' not in log.read_text()


def test_an_integer_for_a_double_is_taken_as_that_float_at_start_up(driver, typed):
    """``-p u_inf:=1`` and ``span: 1`` in a params file: 1.0, not a rejection and the default."""
    proc, diags, log = typed
    got = driver.call(GetParameters, '/typed_estimator/get_parameters',
                      GetParameters.Request(names=['u_inf', 'span', 'nominal_h0'])).values
    assert [(v.type, v.double_value) for v in got] == [(ParameterType.PARAMETER_DOUBLE, 1.0)] * 2 \
        + [(ParameterType.PARAMETER_DOUBLE, 0.03)]   # 0 is out of range: rejected, default
    text = log.read_text()
    assert 'U_inf 1.0 m/s' in text and 'rejected at start-up: nominal_h0 = 0 m is invalid' in text
    assert 'u_inf = ' not in text and 'span = ' not in text   # neither was rejected


def test_misspelt_names_get_one_warn_line_with_the_closest_name(typed):
    proc, diags, log = typed
    lines = log.read_text().splitlines()
    for wrong, right in (('rhoo', 'rho'), ('u_inff', 'u_inf')):
        warns = [ln for ln in lines if f'{wrong} is invalid' in ln]
        assert len(warns) == 1 and warns[0].startswith('[WARN]'), lines
        assert f'not a parameter of the estimator (did you mean {right}?); ignored' in warns[0]
    hb = [s for m in list(diags) for s in m.status if s.name == 'estimator: heartbeat'][0]
    kv = diag_values(hb)
    assert 'did you mean rho?' in kv['parameter.rhoo'] and 'did you mean u_inf?' in \
        kv['parameter.u_inff'] and 'nominal_h0 = 0 m is invalid' in kv['parameter.nominal_h0']
    assert hb.level == b'\x01' and 'unknown parameters: rhoo is invalid' in hb.message


def test_an_integer_set_at_runtime_for_a_double_is_taken(driver, typed):
    res = driver.call(SetParameters, '/typed_estimator/set_parameters',
                      SetParameters.Request(parameters=[integer('rho', 2), integer('option', 1),
                                                        integer('chord', -1)]))
    assert [r.successful for r in res.results] == [True, True, False]
    assert 'chord = -1 m is invalid' in res.results[2].reason or 'range' in res.results[2].reason
    assert get_params(driver, 'typed_estimator', ['rho', 'chord']) == [2.0, 0.03]
    res = driver.call(SetParameters, '/typed_estimator/set_parameters',
                      SetParameters.Request(parameters=[double('option', 2.0)]))
    assert not res.results[0].successful   # a float for an integer stays refused


ROS2 = os.path.join(os.path.dirname(sys.executable), 'ros2')


@pytest.mark.slow
@pytest.mark.ros2cli
def test_ros2_param_set_of_an_integer_for_a_double(driver, typed):
    """The real ``ros2 param set /node u_inf 1`` (ros2cli types ``1`` as an integer)."""
    env = ros_env(DOMAIN)
    run = subprocess.run([ROS2, 'param', 'set', '--no-daemon', '--spin-time', '3',
                          '/typed_estimator', 'u_inf', '2'], env=env, capture_output=True,
                         text=True, timeout=60)
    assert run.returncode == 0 and 'Set parameter successful' in run.stdout, \
        run.stdout + run.stderr
    assert get_params(driver, 'typed_estimator', ['u_inf']) == [2.0]
