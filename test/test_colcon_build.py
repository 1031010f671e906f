"""``colcon build`` of the package and its installed estimator (loopback, domain 34)."""

import os
import subprocess
import sys

from diagnostic_msgs.msg import DiagnosticArray
import pytest

from _estimator_support import diag_values, Driver, REPO, ros_env, stop, wait_until

pytestmark = [pytest.mark.dds, pytest.mark.slow]

DOMAIN = 34
PY = f'python{sys.version_info.major}.{sys.version_info.minor}'


@pytest.fixture(scope='module')
def install(tmp_path_factory):
    ws = tmp_path_factory.mktemp('colcon_ws')
    colcon = os.path.join(os.path.dirname(sys.executable), 'colcon')
    res = subprocess.run([colcon, '--log-base', str(ws / 'log'), 'build', '--base-paths', REPO,
                          '--packages-select', 'npam_ros', '--build-base', str(ws / 'build'),
                          '--install-base', str(ws / 'install')],
                         cwd=ws, env=ros_env(DOMAIN), capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    assert 'Summary: 1 package finished' in res.stdout
    return ws / 'install' / 'npam_ros'


def installed_env(prefix):
    """What sourcing ``install/setup.bash`` would set, for the venv's python."""
    env = ros_env(DOMAIN)
    env['PYTHONPATH'] = str(prefix / 'lib' / PY / 'site-packages')
    env['AMENT_PREFIX_PATH'] = f'{prefix}{os.pathsep}{env["AMENT_PREFIX_PATH"]}'
    return env


def test_install_layout(install):
    lib = install / 'lib' / 'npam_ros'
    for exe in ('estimator', 'recorder', 'replay', 'npam-estimator', 'npam-recorder'):
        assert os.access(lib / exe, os.X_OK), exe
    share = install / 'share' / 'npam_ros'
    assert (share / 'package.xml').read_text() == (
        open(os.path.join(REPO, 'package.xml')).read())
    assert (share / 'config' / 'estimator.yaml').read_text() == (
        open(os.path.join(REPO, 'config', 'estimator.yaml')).read())
    assert (install / 'share' / 'ament_index' / 'resource_index' / 'packages'
            / 'npam_ros').is_file()
    assert (install / 'lib' / PY / 'site-packages' / 'npam_ros' / 'ros'
            / 'estimator.py').is_file()


@pytest.mark.parametrize('with_params_file', [True, False])
def test_installed_estimator_starts_and_answers(install, tmp_path, with_params_file):
    share_cfg = install / 'share' / 'npam_ros' / 'config' / 'estimator.yaml'
    cmd = [str(install / 'lib' / 'npam_ros' / 'estimator'), '--ros-args']
    if with_params_file:
        cmd += ['--params-file', str(share_cfg)]
    # no state is published here: a long health timeout keeps the first heartbeat OK (with
    # the default 1 s it says WARN, "plunge stream never received", once a second has passed)
    cmd += ['-p', 'health_timeout:=60.0']
    driver = Driver(DOMAIN, 'colcon_probe')
    diags = driver.collect(DiagnosticArray, 'diagnostics')
    log = tmp_path / 'installed.log'
    proc = subprocess.Popen(cmd, env=installed_env(install), stdout=open(log, 'w'),
                            stderr=subprocess.STDOUT, cwd=tmp_path)
    try:
        def heartbeats():
            return [s for m in list(diags) for s in m.status
                    if s.name == 'estimator: heartbeat']
        assert wait_until(lambda: heartbeats(), 20), log.read_text()
        status = heartbeats()[0]
        assert status.level == b'\x00'
        kv = diag_values(status)
        assert kv['kinematics_source'] == 'nominal' and kv['coefficients'] == 'case:1003'
        assert float(kv['frequency_hz']) == 3.74 and float(kv['h0_m']) == 0.03
        assert proc.poll() is None
    finally:
        rc = stop(proc)
        driver.close()
    text = log.read_text()
    assert rc == 0 and 'Traceback' not in text, text
    # the installed package ran, not the source tree
    assert f'npam_ros from {install / "lib" / PY / "site-packages" / "npam_ros"}' in text
    if not with_params_file:  # found through the ament index
        assert f'default parameters file {share_cfg}' in text


ROS2 = os.path.join(os.path.dirname(sys.executable), 'ros2')


@pytest.mark.ros2cli
@pytest.mark.parametrize('name', ['estimator', 'recorder', 'replay'])
def test_ros2_run_finds_the_short_names(install, tmp_path, name):
    """``ros2 run npam_ros <name>`` of the colcon install (``--help``: no node starts)."""
    run = subprocess.run([ROS2, 'run', 'npam_ros', name, '--help'], env=installed_env(install),
                         cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr
    assert 'usage' in run.stdout and os.listdir(tmp_path) == []
