"""Child processes of the tests: loopback-only ROS environment and logged start-up.

No ROS import, so the helpers that run as scripts in child processes can use it.
"""

from __future__ import annotations

import os
import subprocess
from typing import Dict, List

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def ros_env(domain: int) -> Dict[str, str]:
    """Environment of a child process: loopback discovery on ``domain``."""
    env = dict(os.environ)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(domain),
               PYTHONUNBUFFERED='1', AMENT_PREFIX_PATH=os.path.join(REPO, '.venv'))
    return env


def start(cmd: List[str], domain: int, log_path: str) -> subprocess.Popen:
    """Start ``cmd`` in the repository with stdout and stderr in ``log_path``."""
    log = open(log_path, 'w')
    return subprocess.Popen(cmd, env=ros_env(domain), stdout=log, stderr=subprocess.STDOUT,
                            cwd=REPO)
