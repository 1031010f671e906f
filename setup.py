"""Setup for npam_ros: an ament_python package that also installs with pip."""

from glob import glob
import os
import sys

from setuptools import find_packages, setup

package_name = 'npam_ros'

COMMANDS = [
    'npam = npam_ros.cli.main:main',
    'npam-estimator = npam_ros.ros.estimator:main',
    'npam-recorder = npam_ros.ros.recorder:main',
    'npam-replay = npam_ros.ros.replay:main',
]
"""Console scripts of every install: pip puts them on PATH."""
ROS_RUN_NAMES = [
    'estimator = npam_ros.ros.estimator:main',
    'recorder = npam_ros.ros.recorder:main',
    'replay = npam_ros.ros.replay:main',
]
"""The short names of `ros2 run npam_ros <name>`: a colcon build only, into lib/npam_ros."""


def _files(pattern):
    return [f for f in glob(pattern) if os.path.isfile(f)]


def _colcon_build():
    """Whether colcon (ament_python) runs this: it calls `setup.py ... install|develop`.

    pip builds a wheel (`bdist_wheel`, `editable_wheel`), whose scripts land on
    PATH, where generic names such as `estimator` do not belong; colcon puts
    the scripts in lib/npam_ros (setup.cfg), where `ros2 run` looks.
    """
    return bool({'install', 'develop'} & set(sys.argv[1:]))


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={'npam_ros': ['data/*.csv', 'data/*.json', 'data/reference/*',
                               'data/reference/offgrid/*', 'data/reference/calibration/*',
                               'data/reference/viscous/*', 'data/reference/offgrid/viscous/*',
                               'data/reference/calibration/viscous/*']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', _files('config/*.yaml')),
        ('share/' + package_name + '/launch', _files('launch/*.py')),
        ('share/' + package_name + '/bags', _files('bags/*')),
        ('share/' + package_name + '/sweeps', _files('sweeps/*.yaml')),
    ],
    python_requires='>=3.10',
    install_requires=[
        'ros-jazzy-rclpy[fastrtps]',
        'ros-jazzy-common-interfaces',
        'numpy',
        'scipy',
        'mcap',
        'matplotlib',
        'PyYAML',
        'tqdm',
        # the time-marched vortex model onboard (vortex_path march): one compiled step,
        # imported only when that path is configured, its machine code cached on disk
        'numba>=0.59',
        # the CFD sweep engine (npam sweep, npam calibrate): Dask's distributed scheduler, its
        # Slurm/PBS clusters and the dashboard (bokeh); off-board only, never imported onboard
        'dask>=2024.1',
        'distributed>=2024.1',
        'dask-jobqueue>=0.8',
        'bokeh>=3.1',
    ],
    extras_require={
        'test': [
            'pytest',
            'pytest-xdist',
            'hypothesis',
            'flake8',
            'flake8-docstrings',
            'mcap-ros2-support',
            'rosbags',
            'colcon-common-extensions',
        ],
    },
    zip_safe=True,
    maintainer='npam_ros developers',
    maintainer_email='npam-ros@example.org',
    description='NPAM flapping-wing aerodynamic force estimator for ROS 2 Jazzy.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': COMMANDS + (ROS_RUN_NAMES if _colcon_build() else []),
    },
)
