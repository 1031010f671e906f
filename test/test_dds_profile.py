"""The high-rate Fast DDS profile of the recorder and replay (npam_ros.ros.dds_profile)."""

import os
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

import pytest

from npam_ros.ros import dds_profile
from npam_ros.cli.main import main

from _process_support import ros_env

NS = '{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}'


def descriptors(xml):
    root = ET.fromstring(xml)
    return {d.find(NS + 'transport_id').text: d for d in root.iter(NS + 'transport_descriptor')}


@pytest.mark.parametrize('loopback', [True, False])
def test_profile_is_valid_xml_with_the_stated_sizes(loopback):
    d = descriptors(dds_profile.profile_xml(loopback))
    shm, udp = d['npam_shm'], d['npam_udp']
    assert shm.find(NS + 'type').text == 'SHM' and udp.find(NS + 'type').text == 'UDPv4'
    assert int(shm.find(NS + 'segment_size').text) == 16 * 1024 * 1024
    assert int(shm.find(NS + 'port_queue_capacity').text) == 8192
    assert int(udp.find(NS + 'receiveBufferSize').text) == 8 * 1024 * 1024
    wl = udp.find(NS + 'interfaceWhiteList')
    if loopback:  # nothing may leave the loopback interface
        assert [a.text for a in wl] == ['127.0.0.1']
    else:
        assert wl is None
    root = ET.fromstring(dds_profile.profile_xml(loopback))
    part = next(root.iter(NS + 'participant'))
    assert part.get('is_default_profile') == 'true'
    assert part.find(f'{NS}rtps/{NS}useBuiltinTransports').text == 'false'


@pytest.mark.parametrize('env, loopback', [
    ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}, True),
    ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'localhost'}, True),
    ({'ROS_LOCALHOST_ONLY': '1'}, True),
    ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}, False),
    ({}, False),
])
def test_localhost_only_follows_ros_discovery_settings(env, loopback):
    assert dds_profile.localhost_only(env) is loopback


@pytest.mark.parametrize('env, reason', [
    ({'NPAM_FASTDDS_PROFILE': '0'}, 'NPAM_FASTDDS_PROFILE=0'),
    ({'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'}, 'RMW_IMPLEMENTATION=rmw_cyclonedds_cpp'),
    ({'FASTRTPS_DEFAULT_PROFILES_FILE': '/etc/mine.xml'}, 'FASTRTPS_DEFAULT_PROFILES_FILE'),
    ({'FASTDDS_DEFAULT_PROFILES_FILE': '/etc/mine.xml'}, 'FASTDDS_DEFAULT_PROFILES_FILE'),
])
def test_a_users_choice_is_never_overridden(env, reason):
    before = dict(env)
    msg = dds_profile.install(env)
    assert reason in msg and 'not installed' in msg and env == before


def test_install_writes_selects_and_remove_deletes():
    env = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp'}
    msg = dds_profile.install(env)
    path = env['FASTRTPS_DEFAULT_PROFILES_FILE']
    assert os.path.isfile(path) and path in msg and '127.0.0.1 only' in msg
    assert '<address>127.0.0.1</address>' in open(path).read()
    dds_profile.remove()
    assert not os.path.exists(path)


def test_cli_writes_the_profile(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    out = tmp_path / 'p.xml'
    assert main(['fastdds-profile', '--out', str(out)]) == 0
    assert 'FASTRTPS_DEFAULT_PROFILES_FILE=' in capsys.readouterr().out
    assert descriptors(out.read_text())['npam_udp'].find(NS + 'interfaceWhiteList') is not None


def _udp_local_addresses(pid):
    """``{local IPv4 address: sockets}`` of the UDP sockets a process holds (/proc, Linux)."""
    inodes = set()
    for fd in os.listdir(f'/proc/{pid}/fd'):
        try:
            link = os.readlink(f'/proc/{pid}/fd/{fd}')
        except OSError:
            continue
        if link.startswith('socket:['):
            inodes.add(link[8:-1])
    addrs = {}
    with open('/proc/net/udp') as fh:
        next(fh)
        for line in fh:
            parts = line.split()
            if parts[9] in inodes:
                hexip = parts[1].split(':')[0]
                ip = '.'.join(str(int(hexip[i:i + 2], 16)) for i in (6, 4, 2, 0))
                addrs[ip] = addrs.get(ip, 0) + 1
    return addrs


def _recorder_sockets(tmp_path, profile: bool):
    """(local UDP addresses with multiplicity, log text) of a recorder started with LOCALHOST."""
    env = dict(ros_env(71), NPAM_FASTDDS_PROFILE='1' if profile else '0')
    env.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
    log = tmp_path / f'rec_{profile}.log'
    with open(log, 'w') as out:
        proc = subprocess.Popen([sys.executable, '-m', 'npam_ros.ros.recorder', '--ros-args',
                                 '-p', f'output:={tmp_path / f"bag_{profile}"}',
                                 '-p', 'topics:=[x]'],
                                env=env, stdout=out, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 30
        while 'Fast DDS profile' not in log.read_text() and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(1.0)
        addrs = _udp_local_addresses(proc.pid)
    finally:
        proc.send_signal(2)
        proc.wait(30)
    assert proc.returncode == 0
    return addrs, log.read_text()


@pytest.mark.dds
def test_recorder_profile_listens_on_loopback_and_adds_no_outside_socket(tmp_path):
    """LOCALHOST discovery: with the profile the unicast sockets are on 127.0.0.1, and no
    socket on another interface appears that Fast DDS's own LOCALHOST set-up lacks."""
    with_p, text = _recorder_sockets(tmp_path, True)
    without, text0 = _recorder_sockets(tmp_path, False)
    assert 'UDP on 127.0.0.1 only' in text, text
    assert 'not installed (NPAM_FASTDDS_PROFILE=0)' in text0, text0
    outside = {a: n for a, n in with_p.items() if a not in ('127.0.0.1', '0.0.0.0')}
    outside0 = {a: n for a, n in without.items() if a not in ('127.0.0.1', '0.0.0.0')}
    assert with_p.get('127.0.0.1', 0) >= 2, with_p      # metatraffic + user unicast
    assert all(n <= outside0.get(a, 0) for a, n in outside.items()), (with_p, without)
