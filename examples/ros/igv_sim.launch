<!-- The whole IGV ROS loop on one machine, headless: the simulator bridge plays the robot (camera,
     odometry, TF; executes cmd_vel lock-step) and the IGV node plays the workstation (perception,
     mapping, planning). Needs examples/ros on ROS_PACKAGE_PATH and the igv venv's bin/ on PATH:

       ROS_PACKAGE_PATH=$PWD/examples/ros PATH=$PWD/.venv/bin:$PATH roslaunch examples/ros/igv_sim.launch

     The episode defaults are the bundled demo (`igv demo`); the node's parameters are igv_node.yaml,
     whose sim: block must name the same episode (the simulated backends read that world). When the
     episode ends the bridge exits and, being required, takes the launch down; its result JSON is
     written to $(arg result) and published on /igv/episode_result. -->
<launch>
  <arg name="config" default="$(dirname)/igv_node.yaml"/>
  <arg name="index" default="0"/>
  <arg name="target" default="Book"/>
  <arg name="relocation" default="1.0"/>
  <arg name="seed" default="0"/>
  <arg name="max_steps" default="500"/>
  <arg name="result" default="$(env PWD)/outputs/ros/episode_result.json"/>

  <node name="igv_sim_bridge" pkg="igv_ros" type="sim_bridge" required="true" output="screen"
        args="--index $(arg index) --target $(arg target) --relocation $(arg relocation) --seed $(arg seed)
              --max-steps $(arg max_steps) --result $(arg result)"/>

  <node name="igv_node" pkg="igv_ros" type="igv_node" output="screen" args="--config $(arg config)"/>
</launch>
