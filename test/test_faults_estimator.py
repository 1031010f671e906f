"""Fault catalogue (issue 5), items 1–9: the estimator node over loopback DDS, and its core.

Each node test runs a real estimator process (domain 90) and plays a scripted
stream of faults into it; the same stream goes through
:class:`~npam_ros.estimator.core.EstimatorCore` offline, and every ``wrench``
and ``stroke_wrench`` the node publishes must equal the offline one (stamps
exact, forces to 1e-9) — so the node stayed up, lost nothing and resumed
correct estimates once the input was sane again.  The fault diagnostics must
name the field, the value and the allowed range, at level WARN or ERROR.
"""

from __future__ import annotations

import math
import random
import time
from typing import Dict, List, Optional, Tuple

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParametersAtomically
from sensor_msgs.msg import JointState

from npam_ros.models.cases import thesis_case
from npam_ros.models.coefficients import Coefficients
from npam_ros.core.units import KinematicsSI, Scale
from npam_ros.estimator import (check_parameter, EstimatorConfig, EstimatorCore, Fault,
                                joint_values, run_offline, SampleForce, StrokeMean, UpdateApplied)
from npam_ros.models.npam import predict

from _estimator_support import config_params, diag_values, Driver, motion, PERIOD_NS, \
    start_estimator, stop, T0_NS, wait_until

DOMAIN = 90
WARN, ERROR = b'\x01', b'\x02'


# --------------------------------------------------------------------------- helpers


def joint(name, stamp_ns: int, pos, vel) -> JointState:
    """A JointState with one joint (``pos``/``vel`` lists are used as given)."""
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.name = name if isinstance(name, list) else [name]
    msg.position = pos if isinstance(pos, list) else [pos]
    msg.velocity = vel if isinstance(vel, list) else [vel]
    return msg


def stamp(msg) -> int:
    """Stamp of a message in ns."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


class Session:
    """A running estimator, its offline twin, and the scripted stream between them."""

    def __init__(self, driver: Driver, proc, ns: str, config: EstimatorConfig):
        """Subscribe to the node's outputs in namespace ``ns``."""
        self.driver, self.proc, self.ns = driver, proc, ns
        self.wrenches = driver.collect(WrenchStamped, f'{ns}/wrench')
        self.strokes = driver.collect(WrenchStamped, f'{ns}/stroke_wrench')
        self.diags = driver.collect(DiagnosticArray, f'{ns}/diagnostics')
        self.pub = {'plunge': driver.publisher(JointState, f'{ns}/plunge_state'),
                    'pitch': driver.publisher(JointState, f'{ns}/pitch_state')}
        self.core = EstimatorCore(config)
        self.events: List = list(self.core.startup_events)
        self.add = {'plunge': self.core.add_plunge, 'pitch': self.core.add_pitch}

    def wait_matched(self) -> None:
        """Until the node subscribes and its diagnostics arrive."""
        assert wait_until(lambda: all(p.get_subscription_count() >= 1
                                      for p in self.pub.values()), 20), 'not subscribed'
        assert wait_until(lambda: len(self.diags) >= 1, 10), 'no diagnostics'

    def send(self, stream: str, msg: JointState, core: Optional[Tuple] = None) -> None:
        """Publish ``msg``; ``core`` = (stamp, pos, vel) if it reaches the core."""
        self.pub[stream].publish(msg)
        if core is not None:
            self.events += self.add[stream](*core)

    def play(self, indices, paced: bool = True, streams=('plunge', 'pitch'), drop=None,
             **kw) -> None:
        """Send samples ``motion(i, **kw)`` (1 kHz) on ``streams``; ``drop(i, stream)``."""
        start = time.perf_counter()
        for k, i in enumerate(indices):
            if paced:
                while time.perf_counter() < start + k * 1e-3:
                    time.sleep(0.0002)
            ns, h, hd, th, thd = motion(i, **kw)
            for stream, pos, vel in (('plunge', h, hd), ('pitch', th, thd)):
                if stream in streams and not (drop and drop(i, stream)):
                    self.send(stream, joint(stream, ns, pos, vel), (ns, pos, vel))

    def expected(self):
        """SampleForce and StrokeMean events of the offline twin so far."""
        return ([e for e in self.events if isinstance(e, SampleForce)],
                [e for e in self.events if isinstance(e, StrokeMean)])

    def sync(self, timeout: float = 20.0) -> None:
        """Until the node has published every wrench the offline twin has."""
        n = len(self.expected()[0])
        assert wait_until(lambda: len(self.wrenches) >= n, timeout), \
            f'{len(self.wrenches)} of {n} wrenches'
        time.sleep(0.15)

    def set_parameters(self, **values) -> List[Tuple[bool, str]]:
        """Set parameters on the node as one change; if accepted, on the offline twin too."""
        params = []
        for name, value in values.items():
            v = ParameterValue()
            if isinstance(value, bool):
                v.type, v.bool_value = ParameterType.PARAMETER_BOOL, value
            elif isinstance(value, int):
                v.type, v.integer_value = ParameterType.PARAMETER_INTEGER, value
            elif isinstance(value, float):
                v.type, v.double_value = ParameterType.PARAMETER_DOUBLE, value
            else:
                v.type, v.string_value = ParameterType.PARAMETER_STRING, value
            params.append(ParameterMsg(name=name, value=v))
        # atomically: SetParameters would apply (and re-run the update for) one at a time
        before = len(self.statuses('update'))
        res = self.driver.call(SetParametersAtomically,
                               f'/{self.ns}/estimator/set_parameters_atomically',
                               SetParametersAtomically.Request(parameters=params))
        out = [(res.result.successful, res.result.reason)]
        if res.result.successful:
            self.events += self.core.set_config(self.core.config.with_values(values))
            # the node computes the new update off its sample path and then applies it:
            # its update diagnostic says when, so the twin switches at the same sample
            assert wait_until(lambda: len(self.statuses('update')) > before, 20)
        return out

    def statuses(self, name: str) -> list:
        """Received DiagnosticStatus of ``estimator: <name>``."""
        with self.driver.lock:
            return [s for m in self.diags for s in m.status if s.name == f'estimator: {name}']

    def fault(self, fragment: str, level: bytes = WARN):
        """The first fault diagnostic containing ``fragment`` (asserted present, level)."""
        found = [s for s in self.statuses('fault') if fragment in s.message]
        assert found, f'no fault with {fragment!r}; got ' + ' | '.join(
            s.message for s in self.statuses('fault'))
        assert found[0].level == level, (found[0].level, found[0].message)
        return found[0]

    def check_outputs(self) -> None:
        """Every wrench and stroke_wrench equals the offline twin's; nothing lost or extra."""
        forces, strokes = self.expected()
        self.sync()
        with self.driver.lock:
            got, got_strokes = list(self.wrenches), list(self.strokes)
        assert [stamp(m) for m in got] == [e.stamp_ns for e in forces]
        np.testing.assert_allclose([(m.wrench.force.x, m.wrench.force.z) for m in got],
                                   [(e.force[0], e.force[2]) for e in forces], rtol=1e-9,
                                   atol=1e-15)
        assert [stamp(m) for m in got_strokes] == [e.stamp_ns for e in strokes]
        np.testing.assert_allclose([(m.wrench.force.x, m.wrench.force.z) for m in got_strokes],
                                   [(e.force[0], e.force[2]) for e in strokes], rtol=1e-9,
                                   atol=1e-15)
        assert self.proc.poll() is None

    def last_update(self) -> Dict[str, str]:
        """Key/values of the last ``estimator: update`` diagnostic."""
        return diag_values(self.statuses('update')[-1])


@pytest.fixture(scope='module')
def driver():
    """The test-side node (module scope)."""
    d = Driver(DOMAIN, 'faults_driver')
    yield d
    d.close()


@pytest.fixture
def session(driver, tmp_path, request):
    """A fresh reliable-input estimator in its own namespace, checked at the end."""
    ns = request.node.name.split('[')[0][5:25]
    log = tmp_path / 'estimator.log'
    proc = start_estimator(DOMAIN, str(log), ['-r', f'__ns:=/{ns}',
                                              '-p', 'qos_reliability:=reliable'])
    s = Session(driver, proc, ns, EstimatorConfig().with_values(
        dict(config_params(), qos_reliability='reliable')))
    try:
        s.wait_matched()
        yield s
    finally:
        rc = stop(proc)
        text = log.read_text()
        assert rc == 0, text
        assert 'Traceback' not in text, text


# --------------------------------------------------------------------------- node, items 1-5


@pytest.mark.dds
def test_bad_samples_stamps_missing_streams_and_dropouts_over_dds(session):
    s = session
    s.play(range(0, 900))                                       # clean: identified updates
    # 4. pitch stream stops for 0.4 s, then the plunge stream for 0.6 s
    s.play(range(900, 1300), streams=('plunge',))
    s.play(range(1300, 1900))
    s.play(range(1900, 2500), streams=('pitch',))
    s.play(range(2500, 3100))
    # 1. NaN / inf in either joint, 2. a message without the joint, mismatched arrays,
    # 3. a duplicate and an out-of-order stamp on each stream
    glitch = {3110: ('plunge', 'position', math.nan), 3115: ('plunge', 'velocity', math.inf),
              3120: ('pitch', 'position', -math.inf), 3125: ('pitch', 'velocity', math.nan)}
    for i in range(3100, 3200):
        ns, h, hd, th, thd = motion(i)
        vals = {'plunge': [h, hd], 'pitch': [th, thd]}
        if i in glitch:
            stream, field, bad = glitch[i]
            vals[stream][0 if field == 'position' else 1] = bad
        if i == 3130:
            s.send('plunge', joint(['heave'], ns, h, hd))
        elif i == 3140:
            s.send('plunge', joint('plunge', ns, [h], []))
        elif i == 3153:
            pass  # sent late, after 3155
        else:
            s.send('plunge', joint('plunge', ns, *vals['plunge']), (ns, *vals['plunge']))
        if i == 3135:
            s.send('pitch', joint('pitch', ns, [th, th], [thd]))
        else:
            s.send('pitch', joint('pitch', ns, *vals['pitch']), (ns, *vals['pitch']))
        if i == 3149:  # the same stamp again
            s.send('plunge', joint('plunge', ns, h, hd), (ns, h, hd))
        if i == 3160:
            s.send('pitch', joint('pitch', ns, th, thd), (ns, th, thd))
        if i == 3155:
            late = motion(3153)
            s.send('plunge', joint('plunge', late[0], late[1], late[2]), late[:3])
        time.sleep(0.001)
    # 3. forward jump (a 3 s pause), then back (a bag loop) once everything is through
    s.play(range(6200, 7000))
    s.sync()
    s.play(range(100, 1000))
    # 5. 10 % of the messages lost at random, then a burst of 1000 samples at once
    rng = random.Random(5)
    lost = {(i, st) for i in range(1000, 1900) for st in ('plunge', 'pitch')
            if rng.random() < 0.1}
    s.play(range(1000, 1900), drop=lambda i, st: (i, st) in lost)
    s.play(range(1900, 2900), paced=False)
    s.play(range(2900, 3500))
    s.check_outputs()

    t = {i: motion(i)[0] for i in (3149, 3160, 3199, 6200, 6999, 100)}
    s.fault('plunge.position = nan is invalid: allowed a finite number; sample dropped')
    s.fault('plunge.velocity = inf is invalid: allowed a finite number')
    s.fault('pitch.position = -inf is invalid: allowed a finite number')
    s.fault('pitch.velocity = nan is invalid: allowed a finite number')
    s.fault("plunge_state.name = ['heave'] is invalid: allowed a list containing 'plunge' "
            "(the configured joint name); message dropped")
    s.fault("pitch_state.position length = 2 is invalid: allowed len(name) = 1 entries")
    s.fault('plunge_state.velocity length = 0 is invalid: allowed len(name) = 1 entries')
    s.fault(f'plunge stamp = {t[3149]} ns is invalid: allowed > {t[3149]} ns (the previous '
            'stamp of that stream); sample dropped')
    s.fault(f'pitch stamp = {t[3160]} ns is invalid: allowed > {t[3160]} ns')
    s.fault('pitch stream silent: its newest stamp is 0.251 s behind the plunge stamp')
    s.fault('plunge stream silent: its newest stamp is 0.251 s behind the pitch stamp')
    s.fault('plunge sample(s) unpaired')
    s.fault('no pitch sample within pairing_tolerance = 0.002 s of their stamps, allowed '
            '|pitch stamp - plunge stamp| <= 0.002 s; dropped')
    s.fault('pitch stamp gap = 401 ms is invalid: allowed <= 1.5 x the sample period 1 ms; '
            '400 sample(s) lost')
    s.fault('plunge stamp gap = 601 ms is invalid: allowed <= 1.5 x the sample period 1 ms; '
            '600 sample(s) lost')
    s.fault(f'paired stamp = {t[6200]} ns jumped forward by 3.001 s: allowed <= 1 s between '
            'samples; strokes restarted')
    s.fault(f'stamp = {t[100]} ns jumped back by 6.899 s: allowed > {t[6999]} ns; taken as a '
            'restart of the streams')
    # every fault carries its key and count; the last heartbeat has the offline counters
    assert all(s_.level in (WARN, ERROR) and diag_values(s_)['key'] for s_ in
               s.statuses('fault'))
    pairer = s.core.pairer
    assert wait_until(lambda: any(diag_values(h).get('paired') == str(pairer.paired)
                                  for h in s.statuses('heartbeat')), 5)
    hb = [diag_values(h) for h in s.statuses('heartbeat')
          if diag_values(h).get('paired') == str(pairer.paired)][-1]
    assert (hb['unpaired'], hb['rejected_stamps'], hb['lost_plunge'], hb['lost_pitch']) == (
        str(pairer.unpaired), str(pairer.rejected), str(s.core.lost['plunge']),
        str(s.core.lost['pitch']))
    assert pairer.rejected == 3 and s.core.lost['plunge'] >= 600 + 60
    forces, strokes = s.expected()
    print(f'items 1-5: {len(forces)} wrenches and {len(strokes)} stroke means equal to the '
          f'offline core; paired {pairer.paired}, unpaired {pairer.unpaired}, rejected '
          f'{pairer.rejected}, lost plunge/pitch {s.core.lost["plunge"]}/{s.core.lost["pitch"]}, '
          f'{len(s.statuses("fault"))} fault diagnostics of '
          f'{len({diag_values(f)["key"] for f in s.statuses("fault")})} kinds')
    # estimates resumed: the last update is identified with the true kinematics
    last = s.last_update()
    assert last['kinematics_source'] == 'identified' and last['converged'] == 'true'
    assert float(last['frequency_hz']) == pytest.approx(3.74, rel=1e-6)
    assert float(last['h0_m']) == pytest.approx(0.03, rel=1e-6)


# --------------------------------------------------------------------------- node, items 6-8


@pytest.mark.dds
def test_kinematics_outside_the_domain_failed_updates_and_bad_parameters_over_dds(session):
    s = session
    s.play(range(0, 900))
    # 6. no plunge motion (h0 -> 0): no reversal for > 5 nominal periods
    s.play(range(900, 2400), h0=1e-5)
    s.play(range(2400, 3000))
    # 6. pitch beyond +-90 deg: the identification is rejected, the previous one stays
    s.play(range(3000, 3900), theta_m=math.radians(70), theta0=math.radians(40))
    s.play(range(3900, 4500))
    s.sync()
    assert s.last_update()['kinematics_source'] == 'identified'
    # 7. Option 2 does not converge (max_iterations = 1): the previous update stays
    assert s.set_parameters(max_iterations=1) == [(True, '')]
    s.play(range(4500, 5100))
    s.sync()
    assert s.set_parameters(max_iterations=200) == [(True, '')]
    time.sleep(1.1)  # a fault key is published at most once a second
    # 7. Option 1 mean forces with no momentum-theory solution (strong drag)
    assert s.set_parameters(option=1, mean_force_x=-5e-3, mean_force_z=0.0) == [(True, '')]
    s.play(range(5100, 5700))
    s.sync()
    assert s.set_parameters(option=2) == [(True, '')]
    # 6. k -> 0: U_inf = 100 m/s gives k = 0.007, far outside the thesis's database
    assert s.set_parameters(u_inf=100.0) == [(True, '')]
    s.play(range(5700, 6300))
    s.sync()
    # 8. invalid runtime values: rejected with the reason, estimates unchanged
    for name, value, reason in (
            ('e_model', 'linear', "e_model = 'linear' is invalid: allowed one of constant, "
                                  'parabolic'),
            ('case', '9999', "case = '9999' is invalid: allowed one of 0000, 0001"),
            ('coefficient_source', 'guess', "coefficient_source = 'guess' is invalid: allowed "
                                            'one of case, explicit, table')):
        ((ok, why),) = s.set_parameters(**{name: value})
        assert not ok and reason in why
    ((ok, why),) = s.set_parameters(tolerance=0.0)
    assert not ok and 'tolerance' in why
    assert s.set_parameters(u_inf=0.5) == [(True, '')]
    s.play(range(6300, 7200))
    s.check_outputs()

    s.fault('stroke duration = 1.337 s without a plunge reversal is invalid: allowed <= '
            '1.3369 s (5 nominal periods')
    s.fault('rad is invalid: allowed [0, 1.5708) rad (pitch beyond 90 deg)')
    assert s.fault('identification: max |theta| = |theta_m| + theta0 = ').message
    s.fault('ConvergenceError: Option 2 did not converge: residual max|dF|', ERROR)
    s.fault('after 1 iterations, allowed < tol = 1e-08; keeping the previous update', ERROR)
    s.fault('MomentumDomainError: mean force (Fx, Fz) = (5.55556, 0) is invalid: allowed '
            '|F| <= 1 for this drag-dominated direction', ERROR)
    s.fault('k = 0.00704973 is outside the thesis database: allowed [1.269, 1.551]')
    s.fault("e_model = 'linear' is invalid: allowed one of constant, parabolic; change "
            'rejected')
    updates = [diag_values(u) for u in s.statuses('update')]
    failed = [u for u in updates if u.get('error', '').startswith('ConvergenceError')]
    assert failed and all(u['converged'] == 'false' for u in failed)
    # the fallbacks: during the failures the wrench kept the last good update
    assert any(u['kinematics_source'] == 'previous' for u in updates)
    forces, strokes = s.expected()
    print(f'items 6-8: {len(forces)} wrenches and {len(strokes)} stroke means equal to the '
          f'offline core; {len(failed)} failed updates (previous kept), '
          f'{len(s.statuses("fault"))} fault diagnostics of '
          f'{len({diag_values(f)["key"] for f in s.statuses("fault")})} kinds')
    last = s.last_update()
    assert last['kinematics_source'] == 'identified' and last['option'] == '2'
    assert float(last['k']) == pytest.approx(1.41, rel=1e-3)


@pytest.mark.dds
def test_model_switched_at_runtime_and_bad_model_files_over_dds(session, tmp_path):
    """model npam -> extended -> npam while streaming: every wrench is the offline twin's.

    Each switch waits until the node has answered every sample sent before it
    (``sync``), so node and twin switch at the same sample: without it the
    last samples in flight could be estimated with the new model (seen once
    in CI: sample 899 of 900).
    """
    s = session
    s.play(range(0, 900))
    s.sync()
    assert s.set_parameters(model='extended') == [(True, '')]
    s.play(range(900, 1800))
    s.sync()
    assert s.last_update()['model'] == 'extended'
    bad = tmp_path / 'bad.json'
    bad.write_text('{"terms": {"wagner": "none"}, "constants": {"cl_x": 1}}')
    for name, value, reason in (
            ('model', 'npam3', "model = 'npam3' is invalid: allowed one of npam, extended"),
            ('extended_file', str(bad), 'constants.cl_x is invalid: allowed keys'),
            ('extended_file', '/nonexistent.json', "extended_file = '/nonexistent.json' is "
                                                   'invalid')):
        ((ok, why),) = s.set_parameters(**{name: value})
        assert not ok and reason in why, why
    s.play(range(1800, 2400))
    s.sync()
    assert s.set_parameters(model='npam') == [(True, '')]
    s.play(range(2400, 3000))
    s.check_outputs()
    models = [diag_values(u)['model'] for u in s.statuses('update')]
    assert models[0] == 'npam' and 'extended' in models and models[-1] == 'npam'


# --------------------------------------------------------------------------- library


def feed(core: EstimatorCore, indices, drop=None, **kw) -> list:
    """Feed ``motion(i)`` samples into ``core``; return the events."""
    events = []
    for i in indices:
        ns, h, hd, th, thd = motion(i, **kw)
        if not (drop and drop(i, 'plunge')):
            events += core.add_plunge(ns, h, hd)
        if not (drop and drop(i, 'pitch')):
            events += core.add_pitch(ns, th, thd)
    return events


@pytest.mark.parametrize('joint_name, field, value', [
    ('plunge', 'position', math.inf), ('plunge', 'velocity', -math.inf),
    ('pitch', 'position', math.nan), ('pitch', 'velocity', math.inf)])
def test_core_non_finite_sample_is_one_fault_and_nothing_else_changes(joint_name, field, value):
    clean = EstimatorCore(EstimatorConfig())
    core = EstimatorCore(EstimatorConfig())
    a = feed(clean, range(0, 900))
    b = feed(core, range(0, 450))
    ns, h, hd, th, thd = motion(450)
    args = {'plunge': [h, hd], 'pitch': [th, thd]}[joint_name]
    args[0 if field == 'position' else 1] = value
    if joint_name == 'pitch':
        core.add_plunge(ns, h, hd)
    bad = (core.add_plunge if joint_name == 'plunge' else core.add_pitch)(ns, *args)
    if joint_name == 'plunge':
        core.add_pitch(ns, th, thd)
    assert bad == [Fault(f'{joint_name}.{field}', f'{joint_name}.{field} = {value!r} is '
                         'invalid: allowed a finite number; sample dropped')]
    b += feed(core, range(451, 900))
    fa = {e.stamp_ns: e.force for e in a if isinstance(e, SampleForce)}
    fb = {e.stamp_ns: e.force for e in b if isinstance(e, SampleForce)}
    assert set(fa) - set(fb) == ({ns} if joint_name == 'plunge' else set())
    # a lost pitch sample is interpolated from its neighbours: the estimate barely moves
    assert max(abs(fa[t][2] - fb[t][2]) for t in fb) < 1e-6
    assert core.active.source == clean.active.source == 'identified'


def test_core_joint_state_arrays_must_match_the_names():
    with pytest.raises(ValueError, match=r"s.position length = 3 is invalid: allowed "
                       r"len\(name\) = 2 entries \(joint 'plunge' at 1\)"):
        joint_values(['pitch', 'plunge'], [0.1, 0.2, 0.3], [1.0, 2.0], 'plunge', 's')
    with pytest.raises(ValueError, match=r"s.name = \[\] is invalid"):
        joint_values([], [], [], 'plunge', 's')


def test_core_random_loss_counts_the_lost_samples_and_matches_the_kept_stream():
    rng = random.Random(1)
    lost = {(i, st) for i in range(1, 2999) for st in ('plunge', 'pitch') if rng.random() < 0.1}
    core = EstimatorCore(EstimatorConfig())
    events = feed(core, range(3000), drop=lambda i, st: (i, st) in lost)
    # isolated and consecutive losses are all counted from the stamp gaps
    for st in ('plunge', 'pitch'):
        assert core.lost[st] == sum(1 for _, s_ in lost if s_ == st)
    faults = [e for e in events if isinstance(e, Fault)]
    keys = {f.key for f in faults}
    dropouts = {'plunge.dropout', 'pitch.dropout'}
    assert dropouts <= keys <= dropouts | {'pairing'}
    # a lost pitch sample is interpolated (1 kHz, tolerance 2 ms): only lost plunge samples
    # and plunge samples with two pitch neighbours gone miss a wrench
    forces = [e for e in events if isinstance(e, SampleForce)]
    kept_plunge = 3000 - core.lost['plunge']
    assert kept_plunge - core.pairer.unpaired == len(forces)
    assert core.pairer.unpaired <= 20  # two or more pitch samples in a row lost
    # the run_offline reference of the kept stream is the same thing
    stream = []
    for i in range(3000):
        ns, h, hd, th, thd = motion(i)
        if (i, 'plunge') not in lost:
            stream.append(('plunge', ns, h, hd))
        if (i, 'pitch') not in lost:
            stream.append(('pitch', ns, th, thd))
    run = run_offline(EstimatorConfig(), stream)
    np.testing.assert_array_equal(run.forces, np.array([e.force for e in forces]))
    assert core.active.source == 'identified'
    assert core.active.kinematics.frequency == pytest.approx(3.74, rel=1e-6)


def _stream_by_stream(core: EstimatorCore, n: int = 1000):
    """All ``n`` plunge samples first, then all ``n`` pitch samples: ``(events, pending)``
    (``pending``: plunge samples waiting for pitch after the plunge half)."""
    events = []
    for i in range(n):
        ns, h, hd, _, _ = motion(i)
        events += core.add_plunge(ns, h, hd)
    pending = core.pairer.pending
    for i in range(n):
        ns, _, _, th, thd = motion(i)
        events += core.add_pitch(ns, th, thd)
    return events, pending


def test_core_a_burst_with_one_stream_far_ahead_drops_the_oldest_and_says_so():
    # a plunge sample waits for its pitch only while the plunge stream is less than
    # 0.5 s ahead (bounded memory)
    core = EstimatorCore(EstimatorConfig())
    events, _ = _stream_by_stream(core)
    burst = [e for e in events if isinstance(e, SampleForce)]
    ref = [e for e in feed(EstimatorCore(EstimatorConfig()), range(1000))
           if isinstance(e, SampleForce)]
    # the plunge stream outran the pitch by more than the 0.5 s a sample may wait
    assert core.pairer.unpaired == 499 and len(burst) == 501
    pairing = [f for f in events if isinstance(f, Fault) and f.key == 'pairing']
    assert pairing[0].message.startswith('1 plunge sample(s) unpaired (total 1): no pitch '
                                         'sample within pairing_tolerance = 0.002 s')
    assert [e.stamp_ns for e in burst] == [e.stamp_ns for e in ref][499:]


def test_core_a_longer_pairing_wait_pairs_a_whole_burst_delivered_stream_by_stream():
    # the same burst with pairing_max_wait = 1.5 s (as a replay sets it): every plunge sample
    # waits for its pitch, and the estimates are those of the interleaved stream, in order
    core = EstimatorCore(EstimatorConfig(pairing_max_wait=1.5))
    events, pending = _stream_by_stream(core)
    assert pending == 1000
    burst = [e for e in events if isinstance(e, SampleForce)]
    ref = [e for e in feed(EstimatorCore(EstimatorConfig()), range(1000))
           if isinstance(e, SampleForce)]
    assert core.pairer.unpaired == 0 and core.pairer.pending == 0
    assert not [f for f in events if isinstance(f, Fault) and f.key == 'pairing']
    assert [(e.stamp_ns, e.force, e.torque) for e in burst] == [
        (e.stamp_ns, e.force, e.torque) for e in ref]
    # reconfigured back to the default, the next such burst drops as before
    core.adopt_config(*core.prepare_config(EstimatorConfig()))
    assert core.pairer.max_wait_ns == 500_000_000


def test_pairing_max_wait_names_its_range():
    assert check_parameter('pairing_max_wait', 0.0) == (
        'pairing_max_wait = 0 s is invalid: allowed [0.001, 60] s')
    assert check_parameter('pairing_max_wait', 10.0) is None


@pytest.mark.slow
@pytest.mark.parametrize('update_at', ['next_stroke', 'delay'])
def test_core_stroke_that_never_reverses_then_motion_returns(update_at):
    core = EstimatorCore(EstimatorConfig(update_at=update_at))
    feed(core, range(900))
    events = feed(core, range(900, 3000), h0=1e-5)
    good = core.active
    # delay: only the update pending at the last reversal is applied (50 ms later), then
    # none; next_stroke: that update waits for a stroke end that does not come
    assert [e.stamp_ns < motion(1000)[0] for e in events if isinstance(e, UpdateApplied)] \
        == ([True] if update_at == 'delay' else [])
    faults = [e for e in events if isinstance(e, Fault)]
    assert [f.key for f in faults] == ['stroke.no_reversal']  # once per stroke
    assert faults[0].message.startswith('stroke duration = 1.337 s without a plunge reversal '
                                        'is invalid: allowed <= 1.3369 s (5 nominal periods')
    assert good.source == 'identified'  # estimates go on with the last good update
    forces = [e for e in events if isinstance(e, SampleForce)]
    assert len(forces) == 2100
    events = feed(core, range(3000, 4200))
    assert [e.update.source for e in events if isinstance(e, UpdateApplied)][-1] == \
        'identified'


def test_core_k_to_zero_computes_and_warns_extrapolation():
    # f = 0.3 Hz at U = 0.5 m/s: k = 0.113; the model still has its fixed point
    core = EstimatorCore(EstimatorConfig())
    events = feed(core, range(9000), freq=0.3)
    ups = [e.update for e in events if isinstance(e, UpdateApplied)]
    assert ups and ups[-1].source == 'identified' and ups[-1].converged
    assert ups[-1].k == pytest.approx(2 * math.pi * 0.3 * 0.03 / 0.5, rel=1e-6)
    warn = [e for e in events if isinstance(e, Fault) and e.key == 'kinematics.extrapolated']
    assert warn[0].message.startswith('k = 0.113097 is outside the thesis database: '
                                      'allowed [1.269, 1.551] (identified kinematics)')
    # the per-sample force is the library's with the identified kinematics
    upd = ups[-1]
    scale = Scale(0.03, 0.1, 1.2, 0.5, 0.25)
    res = predict(upd.kinematics.to_hat(scale), thesis_case('1003').coefficients, option=2,
                  n=64)
    ns, h, hd, th, thd = motion(8999, freq=0.3)
    fx, fz = res.state.force_scalar(hd / 0.5, th)
    last = [e for e in events if isinstance(e, SampleForce)][-1]
    assert last.force[0] == pytest.approx(-fx * scale.force_unit, rel=1e-9)
    assert last.force[2] == pytest.approx(fz * scale.force_unit, rel=1e-9)


def test_core_without_any_valid_update_tracks_strokes_and_recovers():
    # nominal kinematics the model cannot solve (max_iterations = 1): no estimate at first
    core = EstimatorCore(EstimatorConfig(max_iterations=1))
    assert core.active is None
    assert core.startup_events[1].level == 'ERROR' and core.startup_events[1].message.startswith(
        'nominal update failed: ConvergenceError: Option 2 did not converge')
    events = feed(core, range(600))
    assert not [e for e in events if isinstance(e, (SampleForce, StrokeMean))]
    faults = [e for e in events if isinstance(e, Fault)]
    assert faults and faults[0].message.endswith('; no update in use: no estimates until one '
                                                 'succeeds')
    # a sane iteration limit: the strokes already seen give an identified update at once
    events = core.set_config(core.config.with_values({'max_iterations': 200}))
    events += feed(core, range(600, 1200))
    ups = [e.update for e in events if isinstance(e, UpdateApplied)]
    assert ups[0].source == 'nominal' and ups[-1].source == 'identified'
    assert len([e for e in events if isinstance(e, SampleForce)]) == 600


def test_core_option1_means_outside_momentum_theory_keep_the_previous_update():
    core = EstimatorCore(EstimatorConfig())
    feed(core, range(900))
    good = core.active
    events = core.set_config(core.config.with_values(
        {'option': 1, 'mean_force_x': -5e-3, 'mean_force_z': 0.0}))
    assert events[1] == Fault('model.MomentumDomainError', events[1].message, 'ERROR')
    assert 'MomentumDomainError' in events[1].message and \
        events[1].message.endswith('keeping the previous update')
    assert core.active is good
    events = feed(core, range(900, 1500))
    ups = [e.update for e in events if isinstance(e, UpdateApplied)]
    assert len(ups) >= 3 and all(u.state is None for u in ups if u.option == 1)
    good = core.active
    assert good.option == 2 and good.source == 'identified'
    ns, h, hd, th, thd = motion(1499)
    fx, fz = good.state.state.force_scalar(hd / 0.5, th)
    last = [e for e in events if isinstance(e, SampleForce)][-1]
    assert last.force == pytest.approx((-fx * good.scale.force_unit, 0.0,
                                        fz * good.scale.force_unit), rel=1e-12)


@pytest.mark.parametrize('call, name', [
    (lambda: Scale(chord=-0.03), 'chord'),
    (lambda: Scale(rho=-1.2), 'rho'),
    (lambda: thesis_case('9999'), 'case'),
    (lambda: predict(thesis_case('1003').kinematics, thesis_case('1003').coefficients, 2,
                     'linear'), 'e_model'),
    (lambda: predict(thesis_case('1003').kinematics, thesis_case('1003').coefficients, 2,
                     'constant', tol=0.0), 'tol'),
    (lambda: predict(thesis_case('1003').kinematics, thesis_case('1003').coefficients, 2,
                     'constant', tol=-1e-8), 'tol'),
    (lambda: KinematicsSI(0.03, 0.0, 0.1, 0.5, 1.5), 'frequency'),
    (lambda: Coefficients(0.0, -0.4, 0.08, 3.0, 0.8, 0.2), 'cl_pos'),
    (lambda: EstimatorConfig(chord=-1.0).validate(), 'chord'),
    (lambda: EstimatorConfig(rho=0.0).validate(), 'rho'),
    (lambda: EstimatorConfig(case='9999').validate(), 'case'),
    (lambda: EstimatorConfig(e_model='linear').validate(), 'e_model'),
    (lambda: EstimatorConfig(tolerance=0.0).validate(), 'tolerance'),
    (lambda: EstimatorConfig(tolerance=-1e-9).validate(), 'tolerance'),
])
def test_library_invalid_parameters_raise_valueerror_naming_them(call, name):
    with pytest.raises(ValueError) as exc:
        call()
    assert str(exc.value).startswith(name), str(exc.value)
    assert 'invalid' in str(exc.value) and 'allowed' in str(exc.value)


def test_core_u_inf_topic_bad_silent_and_back():
    now = [0.0]
    core = EstimatorCore(EstimatorConfig(u_inf_source='topic'), clock=lambda: now[0])
    assert core.set_u_inf(0.6) == []
    for bad in (0.0, -1.0, math.nan, math.inf, 5000.0, 1):
        (f,) = core.set_u_inf(bad)
        assert f.key == 'u_inf' and f.message == (
            f'u_inf (topic) = {bad!r} m/s is invalid: allowed [1e-06, 1000] m/s; keeping the '
            'previous value')
    assert core.current_u_inf() == (0.6, 'topic')  # the bad readings changed nothing
    events = feed(core, range(900))
    ups = [e.update for e in events if isinstance(e, UpdateApplied)]
    assert ups[-1].scale.u_inf == 0.6
    assert ups[-1].k == pytest.approx(2 * math.pi * 3.74 * 0.03 / 0.6, rel=1e-6)
    now[0] = 2.0  # silent for longer than u_inf_timeout
    assert core.current_u_inf() == (0.5, 'parameter (u_inf topic silent)')
    events = feed(core, range(900, 1200))
    assert [e.update for e in events if isinstance(e, UpdateApplied)][-1].scale.u_inf == 0.5
    assert core.set_u_inf(0.55) == [] and core.current_u_inf() == (0.55, 'topic')
    events = feed(core, range(1200, 1500))
    assert [e.update for e in events if isinstance(e, UpdateApplied)][-1].scale.u_inf == 0.55


def test_check_parameter_names_every_rejected_start_up_value():
    for name, value, reason in (
            ('chord', -0.03, 'chord = -0.03 m is invalid: allowed [1e-06, 100] m'),
            ('rho', -1.0, 'rho = -1 kg/m^3 is invalid: allowed [1e-06, 2000] kg/m^3'),
            ('case', 'ABCD', "case = 'ABCD' is invalid: allowed one of 0000"),
            ('e_model', 'cubic', "e_model = 'cubic' is invalid: allowed one of constant"),
            ('tolerance', -1e-8, 'tolerance = -1e-08 is invalid: allowed [1e-14, 0.01]'),
            ('max_iterations', 0, 'max_iterations = 0 is invalid: allowed [1, 10000]')):
        assert check_parameter(name, value).startswith(reason)
    assert PERIOD_NS == 1_000_000 and T0_NS > 0


def test_core_stamp_jitter_is_not_a_loss_but_a_gap_is():
    # +-0.2 ms of stamp jitter at 1 kHz: no sample counted lost; then one sample missing
    rng = random.Random(3)
    core = EstimatorCore(EstimatorConfig())
    events = []
    for i in range(2000):
        if i == 1500:
            continue
        ns, h, hd, th, thd = motion(i)
        ns += int(rng.uniform(-2e5, 2e5))
        events += core.add_plunge(ns, h, hd) + core.add_pitch(ns, th, thd)
    faults = [e for e in events if isinstance(e, Fault)]
    assert [f.key for f in faults] == ['plunge.dropout', 'pitch.dropout']
    assert core.lost == {'plunge': 1, 'pitch': 1}
    assert 'sample(s) lost (total 1)' in faults[0].message


@pytest.mark.parametrize('field, value', [('hdot', 1e30), ('hdot', 1e200), ('hdot', 1e3),
                                          ('theta', 1e154), ('h', -50.0)])
def test_core_implausible_samples_are_rejected_and_nothing_absurd_is_published(field, value):
    """An encoder glitch (ḣ = 1e3 m/s), overflowing values, an absurd pitch: the sample is
    one ``.implausible`` fault naming field, value and envelope, and everything else is
    what the stream without that message gives (identification included)."""
    cfg = EstimatorConfig()
    core, ref = EstimatorCore(cfg), EstimatorCore(cfg)
    events, clean = [], []
    for i in range(2000):
        ns, h, hd, th, thd = motion(i)
        bad = {'h': (value, hd, th, thd), 'hdot': (h, value, th, thd),
               'theta': (h, hd, value, thd)}[field] if i == 1000 else (h, hd, th, thd)
        events += core.add_plunge(ns, bad[0], bad[1]) + core.add_pitch(ns, bad[2], bad[3])
        if i != 1000 or field == 'theta':
            clean += ref.add_plunge(ns, h, hd)
        if i != 1000 or field != 'theta':
            clean += ref.add_pitch(ns, th, thd)
    faults = [e for e in events if isinstance(e, Fault) and 'implausible' in e.key]
    joint = 'pitch' if field == 'theta' else 'plunge'
    what = 'velocity' if field == 'hdot' else 'position'
    assert [f.key for f in faults] == [f'{joint}.{what}.implausible']
    assert f'{joint}.{what} = {value:.6g}' in faults[0].message
    assert 'allowed [' in faults[0].message and core.rejected_samples == 1

    def outputs(evs):
        return ([e for e in evs if isinstance(e, (SampleForce, StrokeMean))],
                [(e.stamp_ns, e.update.kinematics) for e in evs if isinstance(e, UpdateApplied)])
    assert outputs(events) == outputs(clean)
    limit = cfg.envelope.force
    assert all(abs(c) <= limit for e in events if isinstance(e, SampleForce) for c in e.force)
    assert core.active.source == 'identified'


def test_core_an_implausible_wrench_is_not_published():
    """A tight envelope (factor 2) and a plunge rate near its limit: the model's force
    exceeds F² ρ v² c b / 2, so that wrench is withheld with a fault, never published."""
    cfg = EstimatorConfig(plausibility_factor=2.0)
    core = EstimatorCore(cfg)
    env = cfg.envelope
    events = []
    for i in range(200):
        ns = T0_NS + i * PERIOD_NS
        events += core.add_plunge(ns, 0.0, -0.95 * env.plunge_rate) + core.add_pitch(
            ns, 0.2, 0.0)
    faults = [e for e in events if isinstance(e, Fault) and e.key == 'wrench.implausible']
    assert faults and core.implausible_wrenches == len(faults)
    assert 'not published' in faults[0].message and 'allowed finite, force within' in \
        faults[0].message
    assert all(abs(c) <= env.force for e in events if isinstance(e, SampleForce)
               for c in e.force)
