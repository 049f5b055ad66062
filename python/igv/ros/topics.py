"""Default topic names, one place for the node, the simulator bridge and the bag tools (docs/robot.md).

:class:`SensorTopics` is the part of the contract all three share: what a robot (or the bridge standing
in for one) publishes, the target, and the velocity command. Each tool's topic model extends it with
the topics only it uses, so a shared name is declared once.
"""

from pydantic import BaseModel, ConfigDict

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


class SensorTopics(BaseModel):
    """The robot side of the contract: camera, semantic camera (simulator), odometry, target, command."""

    model_config = ConfigDict(extra="forbid")

    rgb: str = RGB
    depth: str = DEPTH
    camera_info: str = CAMERA_INFO
    instance: str = INSTANCE
    category: str = CATEGORY
    odom: str = ODOM
    target: str = TARGET
    cmd_vel: str = CMD_VEL
