"""Default topic names, one place for the node, the simulator bridge and the bag tools (docs/robot.md)."""

RGB = "/camera/rgb/image_raw"
DEPTH = "/camera/depth/image_raw"
CAMERA_INFO = "/camera/rgb/camera_info"
INSTANCE = "/camera/semantic/instance"  # simulator only: the semantic camera the simulated backends read
CATEGORY = "/camera/semantic/category"
ODOM = "/odom"
TARGET = "/igv/target"
CMD_VEL = "/cmd_vel"
SUBGOAL = "/igv/subgoal"
STATUS = "/igv/status"
MAP_OCCUPANCY = "/igv/map/occupancy"
MAP_EXPLORED = "/igv/map/explored"
MAP_IGM = "/igv/map/igm"
MAP_VLM = "/igv/map/vlm"
MARKERS = "/igv/markers"
EPISODE_RESULT = "/igv/episode_result"  # bridge only: JSON metrics when the episode ends
SIM_EPISODE = "/igv/sim_episode"  # recorded bags: JSON naming the simulated world
TF = "/tf"
TF_STATIC = "/tf_static"
