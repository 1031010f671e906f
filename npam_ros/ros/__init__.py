"""ROS 2 adapters: the estimator, recorder and replay nodes, bags with rclpy messages, DDS.

The only layer that imports rclpy; private rclpy API is used in
:mod:`npam_ros.ros.pump` alone.  Imports :mod:`npam_ros.core`,
:mod:`npam_ros.models`, :mod:`npam_ros.estimator` and :mod:`npam_ros.io`
(docs/architecture.md).
"""
