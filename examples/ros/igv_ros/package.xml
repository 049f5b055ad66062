<?xml version="1.0"?>
<!-- A tiny ROS 1 package so that roslaunch (which starts nodes by pkg/type) can run `igv ros ...`:
     put examples/ros on ROS_PACKAGE_PATH and the igv virtualenv's bin/ on PATH (or set IGV_BIN). -->
<package format="2">
  <name>igv_ros</name>
  <version>0.1.0</version>
  <description>roslaunch entry points for the IGV node and the IGV simulator bridge (igv ros run / sim-bridge).</description>
  <maintainer email="igv@example.org">IGV developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rospy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>tf2_ros</exec_depend>
</package>
