<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>npam_ros</name>
  <version>0.1.0</version>
  <description>
    Onboard real-time estimation of the aerodynamic force of a plunging and
    pitching flapping-wing MAV airfoil with NPAM (New Predicted Aerodynamic
    Model): a ROS-free model library, estimator / recorder / replay nodes and
    offline comparison tools against 2-D Navier-Stokes reference data.
  </description>
  <maintainer email="npam-ros@example.org">npam_ros developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
