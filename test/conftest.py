"""Pytest configuration shared by all tests.

DDS discovery must stay on loopback in every process any test starts, so the
environment is fixed here, before any test imports rclpy; the domain ID is the
one the environment names (42 by default) on pytest-xdist's first worker, 100
more on the second (``_process_support.worker_domain``).  ``NPAM_SKIP_OPENFOAM=1``
deselects the tests marked ``openfoam`` (as ``scripts/setup.sh`` then skips installing it).
"""

import os

from _process_support import worker_domain

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
# the domain the environment named, kept for pytest runs the tests start themselves
os.environ.setdefault('NPAM_TEST_DOMAIN', os.environ.get('ROS_DOMAIN_ID', '42'))
os.environ['ROS_DOMAIN_ID'] = str(worker_domain(int(os.environ['NPAM_TEST_DOMAIN'])))
os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
os.environ.setdefault('MPLBACKEND', 'Agg')


OPT_OUTS = {'openfoam': 'NPAM_SKIP_OPENFOAM', 'ros2cli': 'NPAM_SKIP_ROS2CLI'}
"""Markers whose tests an explicit variable deselects (``=1``), for a machine without the tool."""


def pytest_collection_modifyitems(config, items):
    """``NPAM_SKIP_OPENFOAM=1`` / ``NPAM_SKIP_ROS2CLI=1``: deselect those tests (reported).

    The explicit opt-outs ``scripts/test.sh`` sets, saying so, on a machine
    where the tool could not be installed; otherwise a missing tool fails its
    tests.
    """
    off = [m for m, var in OPT_OUTS.items() if os.environ.get(var) == '1']
    dropped = [i for i in items if any(i.get_closest_marker(m) is not None for m in off)]
    if dropped:
        config.hook.pytest_deselected(items=dropped)
        items[:] = [i for i in items if i not in dropped]
