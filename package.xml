<?xml version="1.0"?>
<package format="3">
  <name>igv</name>
  <version>0.1.0</version>
  <description>IGV-RRT core: map layers (OctoMap), scene-graph clustering (PCL), planner, simulator camera.</description>
  <maintainer email="igv@example.org">IGV developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>cmake</buildtool_depend>
  <depend>eigen</depend>
  <depend>liboctomap-dev</depend>
  <depend>libompl-dev</depend>
  <depend>libpcl-all-dev</depend>
  <test_depend>gtest</test_depend>

  <export>
    <build_type>cmake</build_type>
  </export>
</package>
