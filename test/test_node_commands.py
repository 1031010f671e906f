"""The node commands before any node starts: ``--help`` and unusable parameters files.

Each command runs as a real process; none of these gets as far as
``rclpy.init``, so nothing here talks over DDS.
"""

import os
import subprocess
import sys

import pytest

from _process_support import REPO, ros_env

NODES = {'estimator': 'npam_ros.ros.estimator', 'recorder': 'npam_ros.ros.recorder'}


def node(name, *args, cwd):
    return subprocess.run([sys.executable, '-m', NODES[name], *args], cwd=cwd,
                          env=ros_env(88), capture_output=True, text=True, timeout=30)


@pytest.mark.slow
@pytest.mark.parametrize('name,flag', [('estimator', '-h'), ('recorder', '--help')])
def test_help_prints_usage_and_exits_0_without_starting_the_node(tmp_path, name, flag):
    p = node(name, flag, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert f'npam-{name}' in p.stdout or f'npam_ros {name}' in p.stdout
    assert 'usage' in p.stdout and '--ros-args' in p.stdout
    assert p.stderr == ''                             # no node: no ROS log line at all
    assert os.listdir(tmp_path) == []                 # the recorder wrote no npam_bag_*


@pytest.mark.slow
def test_estimator_help_lists_every_parameter_with_default_and_range(tmp_path):
    from npam_ros.estimator.parameters import PARAMETERS
    out = node('estimator', '--help', cwd=tmp_path).stdout
    for p in PARAMETERS:
        assert f'  {p.name} = ' in out, p.name
    assert 'u_inf = 0.5 m/s  ([1e-06, 1000] m/s)' in out
    assert "model = 'npam'  (npam | extended | vortex)" in out
    assert 'Without --params-file it loads ' + os.path.join(REPO, 'config', 'estimator.yaml') \
        in out


def test_a_parameters_summary_never_cuts_inside_parentheses():
    from npam_ros.estimator.parameters import ParamSpec, PARAMETERS
    spec = ParamSpec('f', '', "a file (JSON, see x: y); '' = the shipped one")
    assert spec.summary() == 'a file (JSON, see x: y)'
    assert ParamSpec('g', 1, 'plain: more').summary() == 'plain'
    for p in PARAMETERS:
        s = p.summary()
        assert s and s.count('(') == s.count(')'), (p.name, s)


@pytest.mark.parametrize('name,text,reason', [
    ('estimator', None, 'no such file'),
    ('recorder', None, 'no such file'),
    ('estimator', '/**:\n  ros__parameters:\n    u_inf: [1,\n', 'not valid YAML: '),
    ('recorder', 'u_inf: 1\n', "node 'u_inf' has no ros__parameters mapping"),
    ('estimator', '- 1\n- 2\n', 'list at the top is invalid'),
])
@pytest.mark.slow
def test_an_unusable_params_file_is_one_line_and_exit_2(tmp_path, name, text, reason):
    path = tmp_path / 'my.yaml'
    if text is not None:
        path.write_text(text)
    p = node(name, '--ros-args', '--params-file', str(path), cwd=tmp_path)
    assert p.returncode == 2
    assert p.stdout == ''
    assert p.stderr.startswith(f'npam-{name}: error: --params-file {path}: {reason}')
    assert p.stderr.count('\n') == 1 and 'Traceback' not in p.stderr


def test_params_file_helpers(tmp_path):
    from npam_ros.io.params_file import params_file_arguments, params_file_error
    path = tmp_path / 'my.yaml'
    path.write_text('/**:\n  ros__parameters:\n    u_inf: [1,\n')
    assert params_file_error(path).endswith('at line 4, column 1')
    path.write_text('/ns:\n  estimator:\n    ros__parameters:\n      u_inf: 1\n')
    assert params_file_error(path) is None          # rcl nests node names in namespaces
    from npam_ros.ros.command_line import rcl_error_line, wants_help
    assert params_file_arguments(['x', '--params-file', 'a', '--ros-args', '--params-file',
                                  'b', '-p', 'c:=1', '--params-file', 'd']) == ['b', 'd']
    assert wants_help(['x', '--help']) and wants_help(['x', '-h', '--ros-args'])
    assert not wants_help(['x', '--ros-args', '-p', 'a:=--help']) and not wants_help(['-h'])
    assert rcl_error_line(RuntimeError(
        "failed to initialize rcl: Couldn't parse params file: '--params-file x'. Error: "
        'Error parsing a event near line 3, at /project/src/parse.c:782, at '
        '/project/src/rcl/arguments.c:415')) == (
        "failed to initialize rcl: Couldn't parse params file: '--params-file x'. Error: "
        'Error parsing a event near line 3')
