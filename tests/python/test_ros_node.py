"""The IGV ROS node: config files, the Twist contract, the node's decisions and faults (NodeCore, no ROS),
and the node against a real ``rosmaster --core`` (frames in; cmd_vel, status and map layers out)."""

from __future__ import annotations

import json
import logging
import math
import subprocess
import sys
import textwrap
import xmlrpc.client
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from igv.core.motion import MAX_FORWARD, MAX_TURN, STOP, Action
from igv.perception.base import VlmScorer
from igv.planning.agent import AgentConfig
from igv.ros.config import ConfigError, NodeConfig, SimConfig, load_node_config
from igv.ros.control import action_end_pose, action_from_twist, subgoal_pose, twist_from_action
from igv.ros.node import NodeCore, SensorFrame, agent_factory
from igv.ros.publish import MARKER_NAMESPACES, layer_values, marker_specs
from igv.runs.episode import make_setup
from igv.sim.env import make_env
from ros_fixtures import roscore, sigint_restored, stop  # noqa: F401  (roscore is a pytest fixture)

DT = 0.5
SIM = {"index": 0, "target": "Book", "relocation": 1.0, "seed": 0}


# --- config ------------------------------------------------------------------------------------------------
def test_config_loads_yaml_and_resolves_paths_against_its_folder(tmp_path):
    cfg_file = tmp_path / "robot" / "igv.yaml"
    cfg_file.parent.mkdir()
    cfg_file.write_text(
        textwrap.dedent(
            """
            target: vase
            prior: maps/home.json
            output: subgoal
            max_linear: 0.3
            pose: {source: tf, camera_frame: cam}
            perception:
              scorer: {kind: blip2, weights: MODELS/blip2}
              detector: {kind: grounded-sam, grounding_weights: gd, sam_weights: MODELS/sam}
            agent: {initial_spin_steps: 4}
            planner: {max_nodes: 999}
            """
        ).replace("MODELS", str(tmp_path / "models"))
    )
    for folder in (tmp_path / "models" / "blip2", tmp_path / "models" / "sam", cfg_file.parent / "gd"):
        folder.mkdir(parents=True)
    cfg = load_node_config(cfg_file)
    assert cfg.prior == (cfg_file.parent / "maps/home.json").resolve()
    assert cfg.perception.scorer.weights == tmp_path / "models" / "blip2"
    assert Path(cfg.perception.detector.grounding_weights).resolve() == (cfg_file.parent / "gd").resolve()
    assert cfg.pose.source == "tf" and cfg.pose.camera_frame == "cam" and cfg.output == "subgoal"
    assert cfg.agent.initial_spin_steps == 4 and cfg.agent.verify_frames == AgentConfig().verify_frames
    assert cfg.planner.max_nodes == 999 and cfg.planner.to_native().max_nodes == 999
    assert not cfg.needs_semantics


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("target: vase\nprior: p.json\ncontrol_perod_s: 1\n", "unknown key 'control_perod_s'"),
        (
            "prior: p.json\nperception:\n  scorer: {kind: blip2, wieghts: x}\n",
            "unknown key 'perception.scorer.wieghts'",
        ),
        ("prior: p.json\nagent: {verify_frame: 2}\n", "unknown key 'agent.verify_frame'"),
        ("prior: p.json\nmaps: {robot_radious: 0.2}\n", "unknown key 'maps.robot_radious'"),
        ("prior: p.json\nplanner: {max_nodez: 5}\n", "unknown key 'planner.max_nodez'"),
        ("prior: p.json\nperception:\n  scorer: {kind: blip2}\n", "needs weights"),
        ("prior: p.json\nperception:\n  detector: {kind: grounded_sam}\n", "did you mean 'grounded-sam'"),
        (
            "prior: p.json\nperception:\n  scorer: {kind: blip2, weights: /no/such/blip2}\n",
            "perception.scorer.weights: model directory '/no/such/blip2' does not exist",
        ),
        ("prior: p.json\n", "need a sim: block"),
        (
            "target: vase\nperception:\n  scorer: {kind: none}\n  detector: {kind: none}\n",
            "prior",
        ),
        ("- a list\n", "must be a mapping"),
    ],
)
def test_bad_configs_name_the_file_and_the_key(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message) as info:
        load_node_config(path)
    assert str(path) in str(info.value)


# --- control -----------------------------------------------------------------------------------------------
def test_twist_contract_round_trips_and_clips_to_the_limits():
    action = Action(forward=0.2, turn=-0.3)
    linear, angular = twist_from_action(action, DT, max_linear=1.0, max_angular=1.0)
    assert (linear, angular) == pytest.approx((0.4, -0.6))
    back = action_from_twist(linear, angular, DT)
    assert (back.forward, back.turn) == pytest.approx((0.2, -0.3))
    assert twist_from_action(Action(forward=0.25, turn=MAX_TURN), DT, 0.3, 0.5) == pytest.approx((0.3, 0.5))
    assert twist_from_action(STOP, DT, 1.0, 1.0) == (0.0, 0.0)
    with pytest.raises(ValueError, match="dt"):
        twist_from_action(action, 0.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="finite"):
        action_from_twist(float("nan"), 0.0, DT)


def test_action_end_pose_turns_then_drives():
    end = action_end_pose(np.array([1.0, 1.0, 0.0]), Action(forward=0.2, turn=math.pi / 2))
    np.testing.assert_allclose(end, [1.0, 1.2, math.pi / 2], atol=1e-12)


# --- NodeCore on the bundled house ---------------------------------------------------------------------
@pytest.fixture(scope="module")
def factory(tmp_path_factory) -> NodeAgents:
    """The node's agent factory for the bundled episode (prior built once into a temp dir)."""
    prior = tmp_path_factory.mktemp("node") / "prior.json"
    config = NodeConfig(
        target="Book", prior=prior, sim=SimConfig(**SIM), agent=AgentConfig(initial_spin_steps=2)
    )
    made = NodeAgents(config, agent_factory(config), make_setup(None, 0, "Book", 1.0, 0))
    assert prior.exists()  # built from the sim house and cached where the config says
    return made


@dataclass
class NodeAgents:
    """The node's agent builder with the config and the simulator episode the tests drive it with."""

    config: NodeConfig
    build: Callable
    setup: object

    def __call__(self, target, camera):
        return self.build(target, camera)


def _core(factory: NodeAgents, **overrides) -> NodeCore:
    config = factory.config.model_copy(update=overrides)
    return NodeCore(config, factory, target="Book", camera=factory.setup.camera)


def _env(factory: NodeAgents):
    s = factory.setup
    return make_env(s.world_T, s.world_t, s.episode, camera=s.camera)


def _frame(obs, stamp: float = 0.0, pose=None, depth=None) -> SensorFrame:
    return SensorFrame(
        rgb=obs.rgb,
        depth=obs.depth if depth is None else depth,
        pose=obs.pose if pose is None else np.asarray(pose, dtype=np.float64),
        stamp=stamp,
        instance=obs.instance,
        category=obs.category,
    )


def _drive(core: NodeCore, env, obs, steps: int, t0: float = 0.0):
    """Runs the node loop on the simulator: frame -> command -> (contract inverse) -> env.step."""
    commands = []
    for i in range(steps):
        command = core.on_frame(_frame(obs, t0 + i * DT), now=t0 + i * DT)
        commands.append(command)
        obs, _, _ = env.step(action_from_twist(command.linear, command.angular, DT))
    return commands, obs


def test_node_commands_are_the_agents_actions(factory):
    core = _core(factory)
    env = _env(factory)
    obs = env.reset()
    commands, _ = _drive(core, env, obs, 5)
    # The same frames given to a fresh agent directly: the node must not alter the decisions.
    reference = factory("Book", factory.setup.camera)
    env2 = _env(factory)
    obs2 = env2.reset()
    for command in commands:
        action = reference.act(obs2)
        assert (command.linear * DT, command.angular * DT) == pytest.approx((action.forward, action.turn))
        obs2, _, _ = env2.step(action)
    assert commands[0].angular == pytest.approx(MAX_TURN / DT)  # the initial look-around
    assert all(c.status in ("searching", "approaching") for c in commands)
    assert core.counters.frames == 5 and len(core.counters.processing_ms) == 5


def test_camera_timeout_stops_the_robot_once_and_frames_resume_it(factory):
    core = _core(factory, camera_timeout_s=1.0)
    env = _env(factory)
    obs = env.reset()
    assert core.on_tick(100.0) is None  # never had a frame: nothing to stop
    commands, obs = _drive(core, env, obs, 3)
    last = 2 * DT
    assert core.on_tick(last + 0.5) is None  # within the timeout
    halt = core.on_tick(last + 1.2)
    assert halt is not None and halt.is_zero and halt.status == "waiting" and core.status == "waiting"
    assert core.on_tick(last + 3.0) is None  # one stop, not a stream of them
    assert core.counters.camera_timeouts == 1
    resumed = core.on_frame(_frame(obs, 10.0), now=10.0)
    assert resumed.status == "searching" and core.agent.steps == 4


def test_pose_jump_resets_the_planner_tree_without_a_bump(factory, caplog):
    core = _core(factory, pose_jump_m=0.5)
    env = _env(factory)
    obs = env.reset()
    commands, obs = _drive(core, env, obs, 5)  # 2 spin steps, then planning
    core.on_frame(_frame(obs, 9.5), now=9.5)  # the frame whose pose the jump is measured from
    planner = core.agent.policy.planner
    assert planner.cycles >= 3
    bumped_before = int(core.agent.maps.bumped.sum())
    with caplog.at_level(logging.WARNING, logger="igv.ros.node"):
        jumped = obs.pose + np.array([0.8, 0.0, 0.0])  # relocalised 0.8 m away
        command = core.on_frame(_frame(obs, 10.0, pose=jumped), now=10.0)
    assert core.counters.pose_jumps == 1
    assert any("pose jumped 0.80 m" in r.getMessage() for r in caplog.records)
    assert planner.cycles == 1  # reset, then this frame's planning cycle
    assert int(core.agent.maps.bumped.sum()) == bumped_before  # the jump is not read as a blocked move
    assert command.status == "searching"


def test_all_nan_depth_warns_and_still_goes_to_the_agent(factory, caplog):
    core = _core(factory)
    env = _env(factory)
    obs = env.reset()
    _, obs = _drive(core, env, obs, 2)
    agent = core.agent
    steps_before = agent.steps
    blind = np.full(obs.depth.shape, np.nan, dtype=np.float32)
    with caplog.at_level(logging.WARNING, logger="igv.ros.node"):
        command = core.on_frame(_frame(obs, 5.0, depth=blind), now=5.0)
    assert core.counters.blind_frames == 1 and any(
        "no valid return" in r.getMessage() for r in caplog.records
    )
    # As in igv search: the agent takes the frame (one more step) and decides.
    assert agent.steps == steps_before + 1
    assert command.action is not None and command.mode == agent.trace.modes[-1]
    # The same stamp again (a lock-step bridge re-publishing) is ignored.
    assert core.on_frame(_frame(obs, 5.0, depth=blind), now=5.2) is None
    assert agent.steps == steps_before + 1 and core.counters.repeated_frames == 1
    # A frame with half its rows NaN is an ordinary frame.
    partial = obs.depth.copy()
    partial[: partial.shape[0] // 2] = np.nan
    core.on_frame(_frame(obs, 5.5, depth=partial), now=5.5)
    assert agent.steps == steps_before + 2 and core.counters.blind_frames == 1


class DyingScorer(VlmScorer):
    """A scorer that works, then dies like a GPU that fell off the bus (fault injection)."""

    def __init__(self, scorer, calls_before_dying: int) -> None:
        self.scorer = scorer
        self.left = calls_before_dying

    def scores(self, obs, prompts):
        if self.left == 0:
            raise RuntimeError("CUDA error: an illegal memory access was encountered")
        self.left -= 1
        return self.scorer.scores(obs, prompts)


def test_a_dead_backend_stops_the_robot_names_the_backend_and_ends_the_node(factory, caplog):
    def build_dying(target, camera):
        agent = factory(target, camera)
        agent.scorer.scorer = DyingScorer(agent.scorer.scorer, calls_before_dying=2)  # inside the guard
        return agent

    core = NodeCore(factory.config, build_dying, target="Book", camera=factory.setup.camera)
    env = _env(factory)
    obs = env.reset()
    with caplog.at_level(logging.ERROR, logger="igv.ros.node"):
        commands, obs = _drive(core, env, obs, 3)
    assert [c.status for c in commands[:2]] == ["searching", "searching"]
    failed = commands[2]
    assert failed.is_zero and failed.status == "failed" and core.done
    assert "scorer backend 'caption' failed: RuntimeError: CUDA error" in core.error
    assert any(
        "scorer backend 'caption'" in r.getMessage() for r in caplog.records if r.levelno == logging.ERROR
    )
    after = core.on_frame(_frame(obs, 9.0), now=9.0)
    assert after.is_zero and after.status == "failed"
    assert core.on_tick(100.0) is None


def test_subgoal_output_and_layers_and_markers(factory):
    core = _core(factory, output="subgoal")
    env = _env(factory)
    obs = env.reset()
    commands, obs = _drive(core, env, obs, 4)
    spin = commands[0]
    start = np.array([*env.episode.start_position[:2], env.episode.start_yaw])
    np.testing.assert_allclose(spin.subgoal, action_end_pose(start, spin.action), atol=1e-9)
    planned = commands[-1]
    if planned.mode in ("local", "global_fallback", "escape"):
        np.testing.assert_allclose(planned.subgoal, core.agent.policy.last_plan.sub_goal)
    np.testing.assert_allclose(
        subgoal_pose(core.agent, obs.pose, STOP, "goal"), action_end_pose(obs.pose, STOP)
    )
    maps = core.agent.maps
    occupancy = layer_values(maps, "occupancy")
    projection = np.asarray(maps.projection)
    assert ((occupancy == 100) == (projection > 0)).all() and ((occupancy == -1) == (projection < 0)).all()
    explored = layer_values(maps, "explored")
    assert set(np.unique(explored)) <= {0, 100} and (explored == 100).sum() == maps.explored.explored_count()
    igm = layer_values(maps, "igm")
    mass = np.asarray(maps.igm.mass())
    assert igm.max() == 100 and igm.flat[int(np.argmax(mass))] == 100
    vlm = layer_values(maps, "vlm")
    assert ((vlm == -1) == (np.asarray(maps.vlm.confidence()) <= 0)).all()
    specs = {s.namespace: s for s in marker_specs(core.agent)}
    assert tuple(specs) == MARKER_NAMESPACES
    tree = core.agent.policy.planner.tree()
    assert len(specs["tree"].points) == 2 * int((np.asarray(tree["parent"]) >= 0).sum())


# --- against a real master ------------------------------------------------------------------------------
# The node runs on ROS time (rospy.get_time()), so the robot below drives it with /use_sim_time and its own
# /clock, as a simulator does: the clock stands still while the robot steps in lock-step (however slowly a
# loaded machine renders and decides, no camera timeout can fire), and the camera "stops" by moving the
# clock past camera_timeout_s without a frame. Wall-clock waits are only upper bounds on events that come
# within milliseconds (generous, so a busy machine only makes the test slower, never wrong).
T0 = 1.0  # the robot's clock while it steps (the node may still see 0 before the first /clock: < timeout)
CAMERA_TIMEOUT_S = 5.0
SILENT_UNTIL = T0 + 100.0  # the clock when the camera has been silent far longer than the timeout

ROBOT = r"""
import json, sys, time
import numpy as np
from igv.ros.system import ensure_ros_modules
rospy, = ensure_ros_modules(["rospy"])
from geometry_msgs.msg import Twist
from nav_msgs.msg import OccupancyGrid, Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import String
from igv.perception.geometry import focal_length
from igv.runs.episode import make_setup
from igv.ros.control import action_from_twist
from igv.ros.convert import numpy_to_image_fields, quaternion_from_yaw
from igv.sim.env import make_env

DT, T0, SILENT_UNTIL = (float(a) for a in sys.argv[1:4])
WAIT_S = 120.0  # upper bound on an event that takes milliseconds; a miss is a failure, not a retry
setup = make_setup(None, 0, "Book", 1.0, 0)
env = make_env(setup.world_T, setup.world_t, setup.episode, camera=setup.camera)
cam = setup.camera
rospy.init_node("robot", disable_signals=True)
clock_pub = rospy.Publisher("/clock", Clock, queue_size=10)
pubs = {n: rospy.Publisher(t, Image, queue_size=2) for n, t in [("rgb", "/camera/rgb/image_raw"),
        ("depth", "/camera/depth/image_raw"), ("instance", "/camera/semantic/instance"),
        ("category", "/camera/semantic/category")]}
info_pub = rospy.Publisher("/camera/rgb/camera_info", CameraInfo, queue_size=2)
odom_pub = rospy.Publisher("/odom", Odometry, queue_size=2)
got = {"cmd": [], "status": [], "grids": {}}
def on_cmd(m): got["cmd"].append((time.monotonic(), m.linear.x, m.angular.z))
def on_status(m): got["status"].append((time.monotonic(), m.data))
def on_grid(m, name): got["grids"][name] = (m.info.width, m.info.height, len(m.data), max(m.data))
rospy.Subscriber("/cmd_vel", Twist, on_cmd)
rospy.Subscriber("/igv/status", String, on_status)
for layer in ("occupancy", "explored", "igm", "vlm"):
    rospy.Subscriber("/igv/map/" + layer, OccupancyGrid, on_grid, callback_args=layer)

def set_clock(t):
    clock_pub.publish(Clock(clock=rospy.Time.from_sec(t)))

def publish_info(t):
    f = focal_length(cam.width, cam.hfov)
    info = CameraInfo(width=cam.width, height=cam.height, K=[f, 0, (cam.width - 1) / 2, 0, f,
                      (cam.height - 1) / 2, 0, 0, 1]); info.header.stamp = rospy.Time.from_sec(t)
    info_pub.publish(info)

def publish(obs, t):
    stamp = rospy.Time.from_sec(t)
    def image(array, encoding):
        m = Image(**numpy_to_image_fields(array, encoding)); m.header.stamp = stamp
        m.header.frame_id = "camera_link"; return m
    publish_info(t)
    pubs["rgb"].publish(image(obs.rgb, "bgr8"))
    pubs["depth"].publish(image(obs.depth, "16UC1"))
    pubs["instance"].publish(image(obs.instance, "32SC1"))
    pubs["category"].publish(image(obs.category, "32SC1"))
    odom = Odometry(); odom.header.stamp = stamp; odom.header.frame_id = "map"
    odom.pose.pose.position.x, odom.pose.pose.position.y = float(obs.pose[0]), float(obs.pose[1])
    q = odom.pose.pose.orientation; q.x, q.y, q.z, q.w = quaternion_from_yaw(float(obs.pose[2]))
    odom_pub.publish(odom)

def wait_for(cond, what, every=None):
    end = time.monotonic() + WAIT_S
    while time.monotonic() < end and not cond():
        if every is not None: every()
        time.sleep(0.05 if every is not None else 0.01)
    if not cond():
        print("FAILED waiting for", what, json.dumps(got["status"][-5:]), flush=True)
        sys.exit(1)

def statuses_after(mark): return [s for t, s in got["status"] if t > mark]
def cmds_after(mark): return [[lin, ang] for t, lin, ang in got["cmd"] if t > mark]

wait_for(lambda: info_pub.get_num_connections() > 0 and clock_pub.get_num_connections() > 0, "the node")
obs = env.reset()
# The node builds its agent once it knows the camera; the clock stands at T0 from here to the silence.
wait_for(lambda: "searching" in statuses_after(0), "status 'searching'",
         every=lambda: (set_clock(T0), publish_info(T0)))
steps = []
for i in range(4):  # lock-step, as the sim bridge: a frame, then wait for its cmd_vel
    n = len(got["cmd"])
    publish(obs, T0 + (i + 1) * 0.01)  # distinct stamps (a repeated stamp is ignored); the clock stays
    wait_for(lambda: len(got["cmd"]) > n, f"the command for frame {i}")
    _, lin, ang = got["cmd"][n]
    steps.append((lin, ang))
    obs, _, _ = env.step(action_from_twist(lin, ang, DT))
silence = time.monotonic()
set_clock(SILENT_UNTIL)  # the camera stops: no frame while the clock moves far past camera_timeout_s
wait_for(lambda: "waiting" in statuses_after(silence) and cmds_after(silence), "the camera timeout")
resume = time.monotonic()
n = len(got["cmd"])
publish(obs, SILENT_UNTIL + 0.01)  # the camera is back
wait_for(lambda: len(got["cmd"]) > n and statuses_after(resume), "the command after the timeout")
timeout_cmds = cmds_after(silence)[:-1]  # in order on the one cmd_vel connection: all before the resumed one
resumed = statuses_after(resume)[0]
print("READY", flush=True)
sys.stdin.readline()
mark = time.monotonic()
print("MARKED", flush=True)  # the test stops the node now
wait_for(lambda: cmds_after(mark), "the zero Twist on shutdown")
print(json.dumps({"steps": steps, "timeout_cmds": timeout_cmds, "resumed": resumed, "final": cmds_after(mark),
                  "grids": got["grids"], "statuses": [s for _, s in got["status"]]}), flush=True)
"""


def test_node_against_a_real_master(roscore, tmp_path, factory):  # noqa: F811  (fixture)
    config = tmp_path / "node.yaml"
    config.write_text(  # the prior the factory fixture built: the node loads it instead of building it
        textwrap.dedent(
            f"""
            target: Book
            prior: {factory.config.prior}
            camera_timeout_s: {CAMERA_TIMEOUT_S}
            map_period_s: 0.0
            sim: {json.dumps(SIM)}
            agent: {{initial_spin_steps: 2}}
            """
        )
    )
    # Both processes read /use_sim_time when they init: the node's clock is the robot's /clock.
    code, message, _ = xmlrpc.client.ServerProxy(roscore.uri).setParam("/test", "/use_sim_time", True)
    assert code == 1, message
    python = sys.executable
    node_code = (
        "import sys; from igv.ros.config import load_node_config; from igv.ros.node import run_node; "
        f"sys.exit(run_node(load_node_config({str(config)!r})))"
    )
    node_log = (tmp_path / "node.log").open("w")
    node = subprocess.Popen(
        [python, "-c", node_code],
        env=roscore.env,
        stdout=node_log,
        stderr=subprocess.STDOUT,
        preexec_fn=sigint_restored,
    )
    robot = subprocess.Popen(
        [python, "-c", ROBOT, str(DT), str(T0), str(SILENT_UNTIL)],
        env=roscore.env,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        ready = robot.stdout.readline()
        assert ready.strip() == "READY", (ready, (tmp_path / "node.log").read_text()[-3000:])
        robot.stdin.write("\n")
        robot.stdin.flush()
        assert robot.stdout.readline().strip() == "MARKED"
        stop(node, timeout=120.0)  # SIGINT: rospy's shutdown hook must publish a zero Twist
        line = robot.stdout.readline()
        robot.wait(timeout=120)
    finally:
        for process in (robot, node):
            if process.poll() is None:
                process.kill()
                process.wait()
        node_log.close()
    log = (tmp_path / "node.log").read_text()
    assert not line.startswith("FAILED"), (line, log[-3000:])
    result = json.loads(line)
    assert node.returncode == 0, log[-3000:]
    assert "no camera frame for 100.00 s" in log  # the node's warnings reach the ROS log (console here)
    assert log.count("no camera frame for") == 1
    first, second = result["steps"][:2]
    assert first == pytest.approx([0.0, MAX_TURN / DT]) and second == pytest.approx([0.0, MAX_TURN / DT])
    assert all(0.0 <= lin <= MAX_FORWARD / DT + 1e-9 for lin, _ in result["steps"])
    assert result["timeout_cmds"] == [[0.0, 0.0]]  # one zero Twist after camera_timeout_s
    assert result["resumed"] == "searching"
    assert result["final"] and result["final"][-1] == [0.0, 0.0]
    assert "waiting" in result["statuses"] and "searching" in result["statuses"]
    assert set(result["grids"]) == {"occupancy", "explored", "igm", "vlm"}
    for width, height, cells, peak in result["grids"].values():
        assert cells == width * height > 0 and peak <= 100
    assert result["grids"]["explored"][3] == 100 and result["grids"]["igm"][3] == 100


def test_node_logs_every_processed_frame_to_rerun(factory, tmp_path):
    """``rerun:`` in the config (or ``igv ros run --rerun``): one step per processed frame, read back with
    rerun's own reader; a repeated stamp is not logged twice."""
    pytest.importorskip("rerun", reason="rerun logs need the viz extra")
    rerun_chunk = pytest.importorskip("rerun.chunk", reason="reading .rrd files back needs rerun-sdk >= 0.41")
    from igv.viz.rerun_log import RerunLogger

    path = tmp_path / "node.rrd"
    logger = RerunLogger(path, application_id="igv-ros")
    core = NodeCore(factory.config, factory, target="Book", camera=factory.setup.camera, logger=logger)
    env = _env(factory)
    obs = env.reset()
    _, obs = _drive(core, env, obs, 3)
    core.on_frame(_frame(obs, 1.0), now=1.0)  # the stamp of the last driven frame again: ignored
    logger.close()
    (recording,) = rerun_chunk.RrdReader(path).recordings()
    steps = [
        value
        for chunk in rerun_chunk.RrdReader(path).stream(store=recording).to_chunks()
        if not chunk.is_static and chunk.entity_path == "/camera/rgb"
        for value in chunk.to_record_batch().column("step").to_pylist()
    ]
    assert sorted(steps) == [0, 1, 2] and core.agent.steps == 3
