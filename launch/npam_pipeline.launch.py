"""Estimator + recorder: ``ros2 launch npam_ros npam_pipeline.launch.py``.

It takes three launch arguments:

* ``params_file`` — estimator parameters (default: the installed
  ``share/npam_ros/config/estimator.yaml``);
* ``bag`` — recorder output bag directory (default: the recorder's
  timestamped ``npam_bag_…`` name in the working directory); always a
  string, so ``bag:=20250101`` names a directory ``20250101``;
* ``namespace`` — namespace of both nodes (default: none).  The estimator is
  then ``/<namespace>/estimator``: a parameters file reaches it under
  ``/**`` or ``/**/estimator`` (plain ``estimator`` only matches it without a
  namespace).

Feed it with a sensor driver, or with ``ros2 bag play`` / ``npam-replay`` on a
bundled bag (``share/npam_ros/bags/case_1003.mcap``).  Tested with the
upstream ``ros2 launch`` against a colcon install
(``test/test_colcon_build.py``).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description():
    """Estimator with its parameters file, and the recorder beside it."""
    share = get_package_share_directory('npam_ros')
    params_file = LaunchConfiguration('params_file')
    bag = LaunchConfiguration('bag')
    namespace = LaunchConfiguration('namespace')
    return LaunchDescription([
        DeclareLaunchArgument(
            'params_file', default_value=os.path.join(share, 'config', 'estimator.yaml'),
            description='estimator parameters (YAML: ros__parameters under /** or '
                        '/**/estimator; plain "estimator" only without a namespace)'),
        DeclareLaunchArgument('bag', default_value='',
                              description='recorder output directory, taken as a string '
                                          '("" = timestamped npam_bag_<date-time>)'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of both nodes (the estimator is then '
                                          '/<namespace>/estimator)'),
        Node(package='npam_ros', executable='estimator', name='estimator',
             namespace=namespace, parameters=[params_file], output='screen',
             emulate_tty=True),
        # ParameterValue with value_type=str: launch would otherwise read bag:=20250101 as
        # YAML, an integer, which the recorder's string parameter "output" refuses
        Node(package='npam_ros', executable='recorder', name='npam_recorder',
             namespace=namespace, parameters=[{'output': ParameterValue(bag, value_type=str)}],
             output='screen', emulate_tty=True),
    ])
