"""Child processes of the tests: loopback-only ROS environment and logged start-up.

No ROS import, so the helpers that run as scripts in child processes can use it.
"""

from __future__ import annotations

import os
import subprocess
from typing import Dict, List

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


DOMAIN_OFFSET = 100 * int(os.environ.get('PYTEST_XDIST_WORKER', 'gw0')[2:])
"""Added to every domain ID a test names: 0 on pytest-xdist's first worker (or without
xdist), 100 on the second, so two workers' DDS tests never share a domain (IDs ≤ 232)."""


def load_script(name: str):
    """The module ``scripts/<name>.py`` (the scripts are not a package)."""
    import importlib.util
    spec = importlib.util.spec_from_file_location(name, os.path.join(REPO, 'scripts',
                                                                     f'{name}.py'))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def worker_domain(domain: int) -> int:
    """The DDS domain ID this pytest worker uses for the domain a test names."""
    d = domain + DOMAIN_OFFSET
    if not 0 <= d <= 232:
        raise ValueError(f'ROS_DOMAIN_ID = {d} is invalid: allowed [0, 232] '
                         f'(test domain {domain}, worker offset {DOMAIN_OFFSET})')
    return d


def ros_env(domain: int) -> Dict[str, str]:
    """Environment of a child process: loopback discovery on ``worker_domain(domain)``."""
    env = dict(os.environ)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(worker_domain(domain)),
               PYTHONUNBUFFERED='1', AMENT_PREFIX_PATH=os.path.join(REPO, '.venv'))
    return env


def start(cmd: List[str], domain: int, log_path: str) -> subprocess.Popen:
    """Start ``cmd`` in the repository with stdout and stderr in ``log_path``."""
    log = open(log_path, 'w')
    return subprocess.Popen(cmd, env=ros_env(domain), stdout=log, stderr=subprocess.STDOUT,
                            cwd=REPO)
