<?xml version="1.0"?>
<!-- A minimal ROS 1 package so that roslaunch can start lcfusion: add examples/ros to
     ROS_PACKAGE_PATH (see docs/ros.md). It builds nothing; nodes/lcfusion_node runs the
     lcfusion console script. -->
<package format="2">
  <name>lcfusion_ros</name>
  <version>0.1.0</version>
  <description>Launch files for the lcfusion laser-camera detection and navigation node.</description>
  <maintainer email="lcfusion@example.org">lcfusion developers</maintainer>
  <license>MIT</license>
  <buildtool_depend>catkin</buildtool_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>tf2_ros</exec_depend>
</package>
