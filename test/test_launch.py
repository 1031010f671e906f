"""``ros2 launch npam_ros npam_pipeline.launch.py`` of a colcon install (loopback, domain 116).

The upstream ``ros2 launch`` (``../shared/ros2-pytools``) starts the
estimator and the recorder from the installed launch file: a bag name that
YAML would read as a number stays a string, and a parameters file reaches
an estimator pushed into a namespace under ``/**/estimator``, as the
launch argument's help says.
"""

import os
import signal
import subprocess
import sys

from diagnostic_msgs.msg import DiagnosticArray
import pytest

from _estimator_support import diag_values, Driver, REPO, ros_env, stop, wait_until
from npam_ros.ros import rosbag as mcap_io

ROS2 = os.path.join(os.path.dirname(sys.executable), 'ros2')
pytestmark = [pytest.mark.dds, pytest.mark.slow, pytest.mark.ros2cli]
# the ros2 command-line tools: bash ../shared/ros2-pytools/install.sh .venv (scripts/setup.sh)

DOMAIN = 116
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
    return ws / 'install' / 'npam_ros'


def installed_env(prefix):
    """What sourcing ``install/setup.bash`` would set, for the venv's python."""
    env = ros_env(DOMAIN)
    env['PYTHONPATH'] = str(prefix / 'lib' / PY / 'site-packages')
    env['AMENT_PREFIX_PATH'] = f'{prefix}{os.pathsep}{env["AMENT_PREFIX_PATH"]}'
    return env


def default_sigint() -> None:
    """In the child: Python's own SIGINT handler (a background job would ignore SIGINT)."""
    signal.signal(signal.SIGINT, signal.default_int_handler)


def test_numeric_bag_name_and_namespaced_parameters(install, tmp_path):
    params = tmp_path / 'namespaced.yaml'
    params.write_text('/**/estimator:\n  ros__parameters:\n    frame_id: launched_wing\n')
    driver = Driver(DOMAIN, 'launch_probe')
    diags = driver.collect(DiagnosticArray, '/probe/diagnostics')
    log = tmp_path / 'launch.log'
    proc = subprocess.Popen([ROS2, 'launch', 'npam_ros', 'npam_pipeline.launch.py',
                             'bag:=20250101', 'namespace:=probe', f'params_file:={params}'],
                            env=installed_env(install), cwd=tmp_path, stdout=open(log, 'w'),
                            stderr=subprocess.STDOUT, preexec_fn=default_sigint)
    try:
        def statuses(name):
            return [s for m in list(diags) for s in m.status if s.name == name]
        assert wait_until(lambda: statuses('estimator: heartbeat')
                          and statuses('npam_recorder'), 60), log.read_text()
        heartbeat = statuses('estimator: heartbeat')[-1]
        assert heartbeat.hardware_id == 'launched_wing'    # the file reached /probe/estimator
        assert statuses('npam_recorder')[-1].hardware_id == '20250101'
        assert diag_values(statuses('npam_recorder')[-1])['recording']
        assert proc.poll() is None
    finally:
        rc = stop(proc, timeout=30)
        driver.close()
    text = log.read_text()
    assert rc == 0 and 'Traceback' not in text, text
    assert text.count('process has finished cleanly') == 2, text
    bag = tmp_path / '20250101'
    assert (bag / 'metadata.yaml').is_file()
    assert '/probe/diagnostics' in mcap_io.BagReader(bag).topics


def test_launch_arguments_say_where_a_namespaced_estimator_takes_its_parameters(install):
    run = subprocess.run([ROS2, 'launch', 'npam_ros', 'npam_pipeline.launch.py', '--show-args'],
                         env=installed_env(install), capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr
    assert 'ros__parameters under /** or /**/estimator' in run.stdout
    assert 'taken as a string' in run.stdout
