"""Files: force histories, rosbag2-layout MCAP bags, their CDR messages, forces out of bags.

No ROS code is imported here: message objects come from
:mod:`npam_ros.ros.rosbag`.  Imports :mod:`npam_ros.core` only
(docs/architecture.md).
"""
