"""Estimator + recorder: ``ros2 launch npam_ros npam_pipeline.launch.py``.

Arguments:

* ``params_file`` — estimator parameters (default: the installed
  ``share/npam_ros/config/estimator.yaml``);
* ``bag`` — recorder output bag directory (default: the recorder's
  timestamped ``npam_bag_…`` name in the working directory);
* ``namespace`` — namespace of both nodes (default: none).

Feed it with a sensor driver, or with ``ros2 bag play`` / ``npam-replay`` on a
bundled bag (``share/npam_ros/bags/case_1003.mcap``).

Not tested in the development environment: ``launch_ros`` cannot be
installed there (see ``docs/ros_interface.md``).  Written against the ROS 2
Jazzy launch API.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    """Estimator with its parameters file, and the recorder beside it."""
    share = get_package_share_directory('npam_ros')
    params_file = LaunchConfiguration('params_file')
    bag = LaunchConfiguration('bag')
    namespace = LaunchConfiguration('namespace')
    return LaunchDescription([
        DeclareLaunchArgument(
            'params_file', default_value=os.path.join(share, 'config', 'estimator.yaml'),
            description='estimator parameters (YAML, ros__parameters under /** or estimator)'),
        DeclareLaunchArgument('bag', default_value='',
                              description='recorder output directory ("" = timestamped)'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of both nodes'),
        Node(package='npam_ros', executable='estimator', name='estimator',
             namespace=namespace, parameters=[params_file], output='screen',
             emulate_tty=True),
        Node(package='npam_ros', executable='recorder', name='npam_recorder',
             namespace=namespace, parameters=[{'output': bag}], output='screen',
             emulate_tty=True),
    ])
