"""A Fast DDS participant profile for high-rate publishers and readers (recorder, replay).

Fast DDS delivers same-host samples through shared memory.  With its
default transports a reliable publisher of small messages at a high rate
overruns them; samples are then dropped and re-sent after NACKs, and the
repair traffic costs the reader more than the data.  The limit sits on the
publisher's side, so both ends take the profile;
``benchmarks/bench_recorder.py`` prints the recorder's CPU per message and
the losses with and without it.

:func:`profile_xml` builds a profile with a larger shared-memory segment and
port queue and an explicit UDPv4 transport; when discovery is restricted to
the host (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` or the older
``ROS_LOCALHOST_ONLY=1``) the UDP transport is whitelisted to 127.0.0.1, so
nothing leaves the loopback interface, exactly as without the profile.
:func:`install` writes it to a temporary file and points
``FASTRTPS_DEFAULT_PROFILES_FILE`` at it, unless the user already chose a
profile file, another RMW, or disabled it with ``NPAM_FASTDDS_PROFILE=0``.
It must run before ``rclpy.init``.  No ROS import here.
"""

from __future__ import annotations

import os
import tempfile
from typing import List, Mapping, MutableMapping, Optional

SEGMENT_BYTES = 16 * 1024 * 1024
"""Shared-memory segment per participant [bytes] (Fast DDS default 512 KiB)."""
PORT_QUEUE = 8192
"""Messages a shared-memory port holds before the sender drops (default 512)."""
SOCKET_BYTES = 8 * 1024 * 1024
"""UDP send and receive buffers [bytes] (default: the system's)."""
PROFILE_VARS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
_installed: List[str] = []


def localhost_only(env: Mapping[str, str]) -> bool:
    """Whether ROS discovery is restricted to this host (Jazzy's variable or the older one)."""
    return (env.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '').upper() == 'LOCALHOST'
            or env.get('ROS_LOCALHOST_ONLY', '') == '1')


def profile_xml(loopback_only: bool, segment: int = SEGMENT_BYTES, queue: int = PORT_QUEUE,
                sockets: int = SOCKET_BYTES) -> str:
    """The XML of a default participant profile with the larger transports."""
    whitelist = ('      <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>\n'
                 if loopback_only else '')
    return (
        '<?xml version="1.0" encoding="UTF-8" ?>\n'
        '<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">\n'
        '  <transport_descriptors>\n'
        '    <transport_descriptor>\n'
        '      <transport_id>npam_shm</transport_id>\n'
        '      <type>SHM</type>\n'
        f'      <segment_size>{int(segment)}</segment_size>\n'
        f'      <port_queue_capacity>{int(queue)}</port_queue_capacity>\n'
        '    </transport_descriptor>\n'
        '    <transport_descriptor>\n'
        '      <transport_id>npam_udp</transport_id>\n'
        '      <type>UDPv4</type>\n'
        f'      <sendBufferSize>{int(sockets)}</sendBufferSize>\n'
        f'      <receiveBufferSize>{int(sockets)}</receiveBufferSize>\n'
        f'{whitelist}'
        '    </transport_descriptor>\n'
        '  </transport_descriptors>\n'
        '  <participant profile_name="npam_high_rate_reader" is_default_profile="true">\n'
        '    <rtps>\n'
        '      <userTransports>\n'
        '        <transport_id>npam_shm</transport_id>\n'
        '        <transport_id>npam_udp</transport_id>\n'
        '      </userTransports>\n'
        '      <useBuiltinTransports>false</useBuiltinTransports>\n'
        '    </rtps>\n'
        '  </participant>\n'
        '</profiles>\n')


def applies(env: Mapping[str, str]) -> Optional[str]:
    """``None`` if the profile should be installed, else why not (for the log)."""
    if env.get('NPAM_FASTDDS_PROFILE', '1') == '0':
        return 'NPAM_FASTDDS_PROFILE=0'
    rmw = env.get('RMW_IMPLEMENTATION', '')
    if rmw not in ('', 'rmw_fastrtps_cpp'):
        return f'RMW_IMPLEMENTATION={rmw}'
    for var in PROFILE_VARS:
        if env.get(var):
            return f'{var} is set by the user'
    return None


def install(env: MutableMapping[str, str] = os.environ) -> str:
    """Write the profile and select it in ``env``; returns a line for the log."""
    reason = applies(env)
    if reason is not None:
        return f'Fast DDS profile not installed ({reason})'
    fd, path = tempfile.mkstemp(prefix='npam_fastdds_', suffix='.xml')
    with os.fdopen(fd, 'w', encoding='utf-8') as fh:
        fh.write(profile_xml(localhost_only(env)))
    env['FASTRTPS_DEFAULT_PROFILES_FILE'] = path
    _installed.append(path)
    return (f'Fast DDS profile {path}: shared-memory segment {SEGMENT_BYTES >> 20} MiB, '
            f'port queue {PORT_QUEUE}, UDP buffers {SOCKET_BYTES >> 20} MiB'
            + (', UDP on 127.0.0.1 only' if localhost_only(env) else ''))


def remove() -> None:
    """Delete the profile files :func:`install` wrote in this process."""
    while _installed:
        try:
            os.unlink(_installed.pop())
        except OSError:
            pass


__all__ = ['SEGMENT_BYTES', 'PORT_QUEUE', 'SOCKET_BYTES', 'localhost_only', 'profile_xml',
           'applies', 'install', 'remove']
