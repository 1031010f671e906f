"""A plain, non-editable ``pip install`` of the package, as a newcomer would make it.

The package is built once into a wheel (pip's isolated build fetches
setuptools and wheel from PyPI) and installed into a fresh virtual
environment with ``--no-deps``: only the package's own files matter here.
"""

import os
from pathlib import Path
import subprocess
import sys

import pytest

from _process_support import REPO

pytestmark = pytest.mark.slow

COMMANDS = {'npam', 'npam-estimator', 'npam-recorder', 'npam-replay'}
ROS_RUN_NAMES = {'estimator', 'recorder', 'replay'}
FIND = ('from npam_ros.core.resources import bundled_bag, config_file; '
        'print(config_file()); print(bundled_bag())')


def _run(cmd, **kw):
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=600,
                          **kw)


@pytest.fixture(scope='module')
def wheel_and_venv(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('pip')
    venv = tmp / 'venv'
    assert _run([sys.executable, '-m', 'venv', venv]).returncode == 0
    py = venv / 'bin' / 'python'
    built = _run([py, '-m', 'pip', 'wheel', '-q', '--no-deps', '-w', tmp / 'dist', REPO],
                 cwd=tmp)
    assert built.returncode == 0, built.stdout + built.stderr     # (needs PyPI's setuptools)
    (wheel,) = (tmp / 'dist').glob('npam_ros-*.whl')
    return tmp, py, wheel


def _clean_env():
    env = {k: v for k, v in os.environ.items()
           if k not in ('AMENT_PREFIX_PATH', 'PYTHONPATH', 'VIRTUAL_ENV')}
    env['PYTHONNOUSERSITE'] = '1'
    return env


def test_a_prefix_install_finds_its_config_with_nothing_sourced(wheel_and_venv):
    """``pip install --prefix P``: the data files are under P/share, not sys.prefix."""
    tmp, py, wheel = wheel_and_venv
    prefix = tmp / 'prefix'
    got = _run([py, '-m', 'pip', 'install', '-q', '--no-deps', '--prefix', prefix, wheel])
    assert got.returncode == 0, got.stderr
    env = dict(_clean_env(), PYTHONPATH=str(next(prefix.glob('lib/python*/site-packages'))))
    found = _run([py, '-c', FIND], cwd=tmp, env=env)
    assert found.returncode == 0, found.stderr
    config, bag = found.stdout.split()
    assert Path(config) == prefix / 'share' / 'npam_ros' / 'config' / 'estimator.yaml'
    assert Path(bag) == prefix / 'share' / 'npam_ros' / 'bags' / 'case_1003.mcap'
    assert {p.name for p in (prefix / 'bin').iterdir()} == COMMANDS


def test_a_venv_install_finds_its_config_and_puts_only_the_npam_commands_on_path(
        wheel_and_venv):
    tmp, py, wheel = wheel_and_venv
    got = _run([py, '-m', 'pip', 'install', '-q', '--no-deps', wheel])
    assert got.returncode == 0, got.stderr
    found = _run([py, '-c', FIND], cwd=tmp, env=_clean_env())
    assert found.returncode == 0, found.stderr
    share = py.parent.parent / 'share' / 'npam_ros'
    assert found.stdout.split() == [str(share / 'config' / 'estimator.yaml'),
                                    str(share / 'bags' / 'case_1003.mcap')]
    scripts = {p.name for p in py.parent.iterdir()}
    assert COMMANDS <= scripts and not (ROS_RUN_NAMES & scripts)
    assert (share / 'config' / 'estimator.yaml').read_text() == \
        (Path(REPO) / 'config' / 'estimator.yaml').read_text()
