"""Which topics the recorder subscribes to, and with which QoS (loopback DDS, domain 114).

As rosbag2 does, a topic is subscribed only once a publisher appears, with
a QoS chosen from its publishers: a name that only has subscribers (the
estimator's inputs before a driver starts) is waited for, so a best-effort
driver that starts later is recorded; a publisher whose QoS is incompatible
with the subscription is reported on ``/diagnostics`` and, with
``qos_reliability = auto``, the topic is subscribed again to match it.
"""

from __future__ import annotations

import os
import re
import signal
import sys
import time

import pytest
import yaml

from npam_ros.ros import rosbag as mcap_io

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _io_support import finish, start, wait_for_line  # noqa: E402
from test_recorder import COUNTS, publisher_cmd, recorder_cmd, \
    SUPPORT as SUPPORT_SCRIPT  # noqa: E402

pytestmark = pytest.mark.dds

DOMAIN = 114
WARN_LEVEL = b'\x01'
TOPICS = '[plunge_state,wrench,diagnostics]'


def recorder_warnings(msgs: dict) -> list:
    return [s for m in msgs.get('/diagnostics', []) for s in m.msg.status
            if s.name == 'npam_recorder' and s.level == WARN_LEVEL]


def test_a_best_effort_driver_that_starts_late_is_recorded(tmp_path):
    bag = tmp_path / 'bag'
    # the estimator's side first: best-effort subscriptions and no publisher
    inputs = start([sys.executable, SUPPORT_SCRIPT, 'subscribe', '--best-effort', '--out',
                    str(tmp_path / 'inputs.json'), '--timeout', '60',
                    '/plunge_state:sensor_msgs/msg/JointState',
                    '/wrench:geometry_msgs/msg/WrenchStamped'], DOMAIN, str(tmp_path / 'in.log'))
    rec = start(recorder_cmd(bag, TOPICS), DOMAIN, str(tmp_path / 'rec.log'))
    pub = None
    try:
        wait_for_line(str(tmp_path / 'in.log'), r'ready', 30, inputs)
        wait_for_line(str(tmp_path / 'rec.log'), r'recording /diagnostics', 30, rec)
        time.sleep(1.0)   # ten discovery periods with only subscribers on the state topics
        assert 'recording /plunge_state [' not in (tmp_path / 'rec.log').read_text()
        listed = yaml.safe_load((bag / 'metadata.yaml').read_text())[
            'rosbag2_bagfile_information']['topics_with_message_count']
        assert [t['topic_metadata']['name'] for t in listed] == ['/diagnostics']
        # a sensor driver: best effort, started late; it waits for both subscribers
        pub = start(publisher_cmd(2000, rate=1000.0, extra=['--best-effort',
                                                            '--subscribers', '2']),
                    DOMAIN, str(tmp_path / 'pub.log'))
        wait_for_line(str(tmp_path / 'pub.log'), r'done 2000', 40, pub)
        rc = finish(rec)
    finally:
        if pub is not None:
            finish(pub)
        finish(inputs)
        finish(rec, timeout=5)
    log = (tmp_path / 'rec.log').read_text()
    assert rc == 0 and 'Traceback' not in log, log
    assert re.search(r'recording /plunge_state \[sensor_msgs/msg/JointState\] from 1 '
                     r'publisher\(s\), best_effort', log), log
    received, written = map(int, COUNTS.search(log).groups())
    assert received == written
    reader = mcap_io.BagReader(bag)
    msgs = reader.read_all()
    plunge = [int(m.msg.effort[0]) for m in msgs['/plunge_state']]
    assert plunge == sorted(set(plunge)) and len(plunge) >= 1900   # best effort: nearly all
    assert reader.topics['/plunge_state'].offered_qos_profiles[0]['reliability'] == 'best_effort'
    print(f'late best-effort driver: {len(plunge)} of 2000 samples recorded')


def test_an_incompatible_publisher_is_reported_and_recorded_after_resubscribing(tmp_path):
    bag = tmp_path / 'bag'
    rec = start(recorder_cmd(bag, TOPICS), DOMAIN, str(tmp_path / 'rec.log'))
    reliable = start(publisher_cmd(6000, rate=1000.0), DOMAIN, str(tmp_path / 'p1.log'))
    late = None
    try:
        wait_for_line(str(tmp_path / 'p1.log'), r'published 1000', 30, reliable)
        assert re.search(r'recording /plunge_state .* reliable depth',
                         (tmp_path / 'rec.log').read_text())
        late = start(publisher_cmd(1000, rate=1000.0, extra=['--best-effort', '--start-index',
                                                             '100000']),
                     DOMAIN, str(tmp_path / 'p2.log'))
        wait_for_line(str(tmp_path / 'p2.log'), r'done 1000', 40, late)
        wait_for_line(str(tmp_path / 'p1.log'), r'done 6000', 40, reliable)
        rc = finish(rec)
    finally:
        for p in (late, reliable):
            if p is not None:
                finish(p)
        finish(rec, timeout=5)
    log = (tmp_path / 'rec.log').read_text()
    assert rc == 0 and 'Traceback' not in log, log
    assert re.search(r'WARN.*/plunge_state: 1 publisher\(s\) offer a QoS incompatible with '
                     r"the recorder's reliable / volatile subscription \(policy reliability\); "
                     r'subscribed again best_effort / volatile, which matches all 2 '
                     r'publisher\(s\)', log), log
    msgs = mcap_io.BagReader(bag).read_all()
    plunge = [int(m.msg.effort[0]) for m in msgs['/plunge_state']]
    first = [i for i in plunge if i < 100000]
    second = [i for i in plunge if i >= 100000]
    assert first == sorted(set(first)) and len(first) >= 5000   # a gap at the switch at most
    assert second == sorted(set(second)) and len(second) >= 950
    warns = recorder_warnings(msgs)
    assert any('/plunge_state: 1 publisher(s) offer a QoS incompatible' in s.message
               for s in warns)
    print(f'reliable publisher: {len(first)} of 6000, late best-effort one: {len(second)} of '
          '1000 recorded')


@pytest.mark.slow
def test_with_reliable_forced_an_incompatible_publisher_is_reported_not_recorded(tmp_path):
    bag = tmp_path / 'bag'
    rec = start(recorder_cmd(bag, TOPICS, extra=['-p', 'qos_reliability:=reliable']), DOMAIN,
                str(tmp_path / 'rec.log'))
    wait_for_line(str(tmp_path / 'rec.log'), r'recording /diagnostics', 30, rec)
    pub = start(publisher_cmd(5000, rate=1000.0, extra=['--best-effort', '--subscribers', '0']),
                DOMAIN, str(tmp_path / 'pub.log'))
    try:
        wait_for_line(str(tmp_path / 'rec.log'), r'WARN.*/plunge_state: 1 publisher\(s\) offer '
                      r'a QoS incompatible .*their messages are not recorded \(qos_reliability '
                      r'= reliable\)', 30, rec)
        time.sleep(1.2)   # one 1 Hz status with the warning
        rc = finish(rec, sig=signal.SIGTERM)
    finally:
        finish(pub)
        finish(rec, timeout=5)
    log = (tmp_path / 'rec.log').read_text()
    assert rc == 0 and 'Traceback' not in log, log
    msgs = mcap_io.BagReader(bag).read_all()
    assert not msgs.get('/plunge_state')
    assert any('their messages are not recorded' in s.message for s in recorder_warnings(msgs))
