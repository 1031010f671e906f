"""``scripts/setup.sh`` in a stand-in checkout: what it says before it installs OpenFOAM.

The checkout has the real ``setup.sh``, ``setup.py``, ``setup.cfg`` and
``package.xml`` and a ``.venv`` already set up (its stamp matches), so only the
OpenFOAM step can act; ``apt-get`` and ``id`` are stubs on a PATH without
``pimpleFoam``.  Nothing is installed.
"""

import hashlib
import os
from pathlib import Path
import shutil
import subprocess
import sys

import pytest

from _process_support import REPO

TOOLS = ('cat', 'sha256sum', 'cut', 'dirname', 'env')


@pytest.fixture
def checkout(tmp_path):
    repo = tmp_path / 'repo'
    (repo / 'scripts').mkdir(parents=True)
    shutil.copy(Path(REPO) / 'scripts' / 'setup.sh', repo / 'scripts')
    text = b''
    for f in ('setup.py', 'setup.cfg', 'package.xml'):
        shutil.copy(Path(REPO) / f, repo / f)
        text += (Path(REPO) / f).read_bytes()
    venv = repo / '.venv' / 'bin'
    venv.mkdir(parents=True)
    for exe in ('python', 'ros2'):
        (venv / exe).write_text('#!/bin/sh\nexit 0\n')
        (venv / exe).chmod(0o755)
    (repo / '.venv' / '.npam_setup_stamp').write_text(hashlib.sha256(text).hexdigest()[:16])
    stubs = tmp_path / 'stubs'
    stubs.mkdir()
    log = tmp_path / 'apt.log'
    (stubs / 'apt-get').write_text(f'#!/bin/sh\necho "apt-get $*" >> {log}\necho APT "$@"\n')
    (stubs / 'id').write_text('#!/bin/sh\necho 0\n')
    for exe in ('apt-get', 'id'):
        (stubs / exe).chmod(0o755)
    for tool in TOOLS:
        os.symlink(shutil.which(tool), stubs / tool)
    return repo, stubs, log


def _setup(repo, stubs, **env):
    return subprocess.run(['/bin/bash', str(repo / 'scripts' / 'setup.sh')], capture_output=True,
                          text=True, timeout=60, env=dict(PATH=str(stubs), HOME=str(repo), **env))


def test_setup_says_it_installs_openfoam_before_it_does(checkout):
    repo, stubs, log = checkout
    p = _setup(repo, stubs)
    assert p.returncode == 0, p.stderr
    assert log.read_text().splitlines() == ['apt-get update -qq',
                                            'apt-get install -y -qq openfoam']
    notice = [i for i, ln in enumerate(p.stdout.splitlines()) if 'openfoam' in ln]
    first_apt = p.stdout.splitlines().index('APT update -qq')
    assert notice and notice[0] < first_apt, p.stdout
    line = p.stdout.splitlines()[notice[0]]
    assert '490 MiB' in line and 'NPAM_SKIP_OPENFOAM=1' in line


def test_npam_skip_openfoam_installs_nothing(checkout):
    repo, stubs, log = checkout
    p = _setup(repo, stubs, NPAM_SKIP_OPENFOAM='1')
    assert p.returncode == 0, p.stderr
    assert not log.exists() and 'openfoam' not in p.stdout.lower()


@pytest.mark.slow
def test_npam_skip_openfoam_deselects_the_openfoam_tests(tmp_path):
    (tmp_path / 'test_foam.py').write_text(
        'import pytest\n\n\n@pytest.mark.openfoam\ndef test_foam():\n    assert False\n\n\n'
        '@pytest.mark.ros2cli\ndef test_cli():\n    assert False\n\n\n'
        'def test_other():\n    pass\n')
    env = dict(os.environ, NPAM_SKIP_OPENFOAM='1', NPAM_SKIP_ROS2CLI='1',
               PYTHONPATH=os.path.join(REPO, 'test'))
    p = subprocess.run([sys.executable, '-m', 'pytest', '-q',
                        '-c', os.path.join(REPO, 'setup.cfg'), '-p', 'conftest',
                        '--rootdir', str(tmp_path), str(tmp_path / 'test_foam.py')],
                       capture_output=True, text=True, timeout=120, env=env, cwd=tmp_path)
    assert '1 passed, 2 deselected' in p.stdout and 'skipped' not in p.stdout, \
        p.stdout + p.stderr
