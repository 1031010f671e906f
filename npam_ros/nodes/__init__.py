"""ROS 2 nodes of npam_ros (thin adapters over the ROS-free library)."""
