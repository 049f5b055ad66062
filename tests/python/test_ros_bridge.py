"""The sim bridge (``igv ros sim-bridge``) and ``igv.ros.system``.

ROS-free parts (intrinsics, the frame encoding, the episode bookkeeping) are checked against the
pinhole geometry and a plain ``ObjectNavEnv`` run; the bridge itself runs against a real ``rosmaster``
with a small rospy client standing in for the robot's controller: it checks that every frame's topics
share one stamp and decode to the simulator's images, and drives a scripted command sequence whose
outcome is compared with the same actions stepped directly in the environment.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from igv.core.motion import MAX_FORWARD, MAX_TURN, STOP, Action
from igv.core.observation import CameraConfig
from igv.ros.bridge import BridgeConfig, LockStepEpisode, frame_image_fields
from igv.ros.control import twist_from_action
from igv.ros.convert import camera_config_from_info, image_to_numpy
from igv.ros.messages import camera_info_fields
from igv.sim.env import make_env
from ros_fixtures import REPO, roscore  # noqa: F401  (pytest fixture)

DEMO = {"index": 0, "target": "Book", "relocation": 1.0, "seed": 0}


@pytest.fixture(scope="module")
def demo_setup():
    from igv.runs.episode import make_setup

    return make_setup(None, **DEMO)


# --- igv.ros.system ----------------------------------------------------------------------------------


def _python(code: str, **env: str) -> subprocess.CompletedProcess:
    full = dict(os.environ, **env)
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], env=full, capture_output=True, text=True, timeout=60
    )


def _venv_has_rospy() -> bool:
    probe = _python("import importlib.util, sys; sys.exit(0 if importlib.util.find_spec('rospy') else 1)")
    return probe.returncode == 0


def test_igv_and_its_cli_import_without_rospy() -> None:
    out = _python(
        """
        import sys
        import igv, igv.cli
        from typer.testing import CliRunner
        result = CliRunner().invoke(igv.cli.app, ["--help"])
        assert result.exit_code == 0, result.output
        assert "ros" in result.output
        ros = CliRunner().invoke(igv.cli.app, ["ros", "--help"])
        assert ros.exit_code == 0 and "sim-bridge" in ros.output, ros.output
        print(sorted(m for m in sys.modules if m.split(".")[0] in ("rospy", "rosgraph", "genpy", "tf2_ros")))
        """
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_ensure_rospy_appends_debian_dist_packages_last() -> None:
    if _venv_has_rospy():
        pytest.skip("rospy is importable from the venv itself: nothing to append")
    if not Path("/usr/lib/python3/dist-packages/rospy").is_dir():
        pytest.skip("Debian's python3-rospy is not installed")
    out = _python(
        """
        import sys
        from igv.ros.system import ensure_rospy
        before = list(sys.path)
        rospy = ensure_rospy()
        import numpy
        print(rospy.__file__)
        print(numpy.__file__)
        print(sys.path[len(before):], sys.path[: len(before)] == before)
        """,
        IGV_ROS_PYTHONPATH="/usr/lib/python3/dist-packages",
    )
    assert out.returncode == 0, out.stderr
    rospy_file, numpy_file, tail = out.stdout.strip().splitlines()
    assert rospy_file.startswith("/usr/lib/python3/dist-packages/rospy/")
    assert not numpy_file.startswith("/usr/lib/python3/"), "the venv's numpy must keep priority"
    assert tail == "['/usr/lib/python3/dist-packages'] True"


def test_ensure_rospy_names_the_apt_packages_when_missing(tmp_path: Path) -> None:
    if _venv_has_rospy():
        pytest.skip("rospy is importable from the venv itself")
    out = _python(
        """
        from igv.ros.system import ensure_rospy
        try:
            ensure_rospy()
        except RuntimeError as exc:
            print(exc)
        else:
            raise SystemExit("no error")
        """,
        IGV_ROS_PYTHONPATH=str(tmp_path),
    )
    assert out.returncode == 0, out.stderr
    message = out.stdout
    assert "'rospy'" in message and str(tmp_path) in message and "IGV_ROS_PYTHONPATH" in message
    for package in ("python3-rospy", "ros-core", "python3-sensor-msgs", "python3-tf2-ros"):
        assert package in message


# --- ROS-free pieces ------------------------------------------------------------------------------------


def test_camera_info_projects_the_fov_edge_onto_the_image_edge() -> None:
    camera = CameraConfig(width=160, height=120, hfov_deg=79.0)
    info = camera_info_fields(camera)
    k = np.array(info["K"]).reshape(3, 3)
    assert k[0, 0] == k[1, 1]
    # A ray at hfov/2 to the right lands on the right border of the last pixel column; pixel centres
    # are at integers in ROS, so that border is u = W - 0.5 (and the left one -0.5).
    for sign, border in ((1.0, camera.width - 0.5), (-1.0, -0.5)):
        ray = np.array([sign * math.tan(camera.hfov / 2.0), 0.0, 1.0])
        u = (k @ ray)[0]
        assert u == pytest.approx(border, abs=1e-9)
    assert k[1, 2] == pytest.approx((camera.height - 1) / 2.0)
    assert np.allclose(np.array(info["P"]).reshape(3, 4)[:, :3], k)


def test_camera_info_round_trips_through_the_nodes_reader() -> None:
    from types import SimpleNamespace

    camera = CameraConfig(width=160, height=120, hfov_deg=79.0)
    back = camera_config_from_info(
        SimpleNamespace(**camera_info_fields(camera)), CameraConfig(width=8, height=6)
    )
    assert (back.width, back.height) == (160, 120)
    assert back.hfov_deg == pytest.approx(79.0, abs=1e-9)


def test_frame_images_decode_to_the_simulator_frame(demo_setup) -> None:
    from types import SimpleNamespace

    env = make_env(demo_setup.world_T, demo_setup.world_t, demo_setup.episode, camera=demo_setup.camera)
    obs = env.reset()
    assert np.isnan(obs.depth).any(), "the demo frame should contain no-return pixels"
    images = {k: image_to_numpy(SimpleNamespace(**v)) for k, v in frame_image_fields(obs, "32FC1").items()}
    np.testing.assert_array_equal(images["rgb"], obs.rgb)
    np.testing.assert_array_equal(images["depth"], obs.depth)  # NaN == NaN in assert_array_equal
    np.testing.assert_array_equal(images["instance"], obs.instance)
    np.testing.assert_array_equal(images["category"], obs.category)
    mm = image_to_numpy(SimpleNamespace(**frame_image_fields(obs, "16UC1")["depth"]))
    valid = np.isfinite(obs.depth)
    np.testing.assert_array_equal(np.isfinite(mm), valid)
    assert np.max(np.abs(mm[valid] - obs.depth[valid])) <= 0.0005 + 1e-6  # millimetre rounding
    with pytest.raises(ValueError, match="16UC1"):
        frame_image_fields(obs, "16UC2")


def test_twist_round_trip_is_exact_for_the_default_period() -> None:
    from igv.ros.control import action_from_twist

    rng = np.random.default_rng(3)
    for forward, turn in zip(
        rng.uniform(0, MAX_FORWARD, 200), rng.uniform(-MAX_TURN, MAX_TURN, 200), strict=True
    ):
        linear, angular = twist_from_action(Action(forward, turn), 0.5, MAX_FORWARD / 0.5, MAX_TURN / 0.5)
        back = action_from_twist(linear, angular, 0.5)
        assert (back.forward, back.turn) == (forward, turn)  # dt = 2**-1: multiplication is exact


def test_yaw_quaternion_decodes_to_the_exact_heading() -> None:
    from igv.ros.bridge import yaw_exact_quaternion
    from igv.ros.convert import quaternion_from_yaw, yaw_from_quaternion

    headings = [float(y) for y in np.random.default_rng(7).uniform(-math.pi, math.pi, 2000)]
    plain = exact = 0
    for yaw in headings:
        q = yaw_exact_quaternion(yaw)
        assert q[0] == 0.0 and q[1] == 0.0  # a rotation about z only
        assert abs(sum(v * v for v in q) - 1.0) < 1e-12
        decoded = yaw_from_quaternion(*q)
        assert abs(decoded - yaw) <= abs(yaw_from_quaternion(*quaternion_from_yaw(yaw)) - yaw)
        exact += decoded == yaw
        plain += yaw_from_quaternion(*quaternion_from_yaw(yaw)) == yaw
    assert exact >= 0.99 * len(headings) and exact > plain


def test_cli_rejects_words_that_are_not_ros_remappings() -> None:
    from typer.testing import CliRunner

    from igv.cli import app

    result = CliRunner().invoke(app, ["ros", "sim-bridge", "--index", "0", "oops"])
    assert result.exit_code == 2
    assert "oops" in result.output and "name:=value" in result.output


def test_lockstep_episode_matches_stepping_the_env(demo_setup) -> None:
    actions = [Action(turn=0.4), Action(forward=0.2), Action(0.25, -0.3), STOP]
    episode = LockStepEpisode(demo_setup, max_steps=50)
    frames = [episode.apply(a, wait_ms=1.0) for a in actions]
    assert frames[-1] is None and all(f is not None for f in frames[:-1])
    env = make_env(demo_setup.world_T, demo_setup.world_t, demo_setup.episode, camera=demo_setup.camera)
    env.reset()
    for a in actions:
        _, done, info = env.step(a)
    result = episode.result(BridgeConfig(**DEMO))
    assert done and result["steps"] == len(actions) == info["metrics"]["steps"]
    assert result["final_pose"] == [float(v) for v in env.pose]
    assert result["trajectory"] == np.asarray(env.positions).round(3).tolist()
    assert result["failure_cause"] == info["metrics"]["failure_cause"]
    with pytest.raises(RuntimeError, match="ended"):
        episode.apply(STOP)


def test_aborted_episode_is_scored_as_not_stopped(demo_setup) -> None:
    episode = LockStepEpisode(demo_setup, max_steps=50)
    episode.apply(Action(turn=0.4))
    episode.abort("node status 'failed'")
    result = episode.result(BridgeConfig(**DEMO))
    assert result["aborted"] == "node status 'failed'"
    assert result["success"] is False and result["failure_cause"] != "wrong_stop"


# --- against a real master --------------------------------------------------------------------------------

# The robot's controller side of the contract, as a separate ROS process: it ignores the first frame (so
# the bridge must re-publish it), then answers each frame with the next scripted Twist; the last is a
# STOP (status 'found' + a zero Twist). It records every frame's stamps and decoded pose.
DRIVER = r"""
import json, sys, threading
from igv.ros.system import ensure_rospy
rospy = ensure_rospy()
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import String
from igv.ros.convert import image_to_numpy, pose_from_odometry

script = json.loads(sys.argv[1])  # [[linear.x, angular.z] | "stop", ...]
out_path = sys.argv[2]
rospy.init_node("igv_test_driver")
cmd = rospy.Publisher("/cmd_vel", Twist, queue_size=10)
status = rospy.Publisher("/igv/status", String, queue_size=10, latch=True)
lock = threading.Lock()
parts, frames, answered, ignored = {}, [], set(), [False]
topics = {"rgb": ("/camera/rgb/image_raw", Image), "depth": ("/camera/depth/image_raw", Image),
          "info": ("/camera/rgb/camera_info", CameraInfo), "odom": ("/odom", Odometry),
          "instance": ("/camera/semantic/instance", Image), "category": ("/camera/semantic/category", Image)}
target = []
rospy.Subscriber("/igv/target", String, lambda m: target.append(m.data))

def on(name, msg):
    with lock:
        stamp = msg.header.stamp.to_nsec()
        parts.setdefault(stamp, {})[name] = msg
        if len(parts[stamp]) < len(topics):
            return
        frame = parts.pop(stamp)
        frames.append({"stamp": stamp, "pose": pose_from_odometry(frame["odom"]).tolist(),
                       "rgb_shape": list(image_to_numpy(frame["rgb"]).shape),
                       "depth_nan": int(sum(1 for v in image_to_numpy(frame["depth"]).ravel() if v != v)),
                       "frame_ids": sorted({m.header.frame_id for m in frame.values()})})
        if not ignored[0]:
            ignored[0] = True  # pretend we started late: the bridge re-publishes this frame
            return
        if stamp in answered:
            return
        answered.add(stamp)
        step = script[len(answered) - 1]
        if step == "stop":
            status.publish(String(data="found"))
            cmd.publish(Twist())
        else:
            t = Twist(); t.linear.x, t.angular.z = step
            cmd.publish(t)

for name, (topic, kind) in topics.items():
    rospy.Subscriber(topic, kind, lambda m, n=name: on(n, m), queue_size=10)
result = []
rospy.Subscriber("/igv/episode_result", String, lambda m: result.append(json.loads(m.data)))
deadline = rospy.Time.now() + rospy.Duration(90)
while not rospy.is_shutdown() and not result and rospy.Time.now() < deadline:
    rospy.sleep(0.05)
json.dump({"frames": frames, "result": result[:1], "target": target[:1]}, open(out_path, "w"))
"""


def test_bridge_serves_a_scripted_controller_over_ros(roscore, tmp_path: Path, demo_setup) -> None:  # noqa: F811
    script: list = [[0.0, 0.8], [0.4, 0.0], [0.5, -0.4], "stop"]
    driver_out, result_file = tmp_path / "driver.json", tmp_path / "result.json"
    driver = subprocess.Popen(
        [sys.executable, "-c", DRIVER, json.dumps(script), str(driver_out)],
        env=roscore.env,
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        bridge = roscore.igv_ros(
            "sim-bridge",
            *("--index", "0", "--target", "Book", "--relocation", "1.0", "--seed", "0"),
            *("--result", str(result_file), "--max-steps", "20", "--cmd-timeout", "1.0"),
            "__name:=scripted_bridge",  # a roslaunch-style remapping is accepted and applied
            timeout=120,
        )
        driver_log, _ = driver.communicate(timeout=60)
    finally:
        if driver.poll() is None:
            driver.kill()
    assert bridge.returncode == 0, bridge.stdout + bridge.stderr
    assert driver.returncode == 0, driver_log
    seen = json.loads(driver_out.read_text())
    result = json.loads(result_file.read_text())
    assert seen["result"] == [result]  # the published JSON is the written one
    assert seen["target"] == ["Book"]

    # The same actions stepped directly: forward = linear.x * 0.5 s, turn = angular.z * 0.5 s.
    env = make_env(demo_setup.world_T, demo_setup.world_t, demo_setup.episode, camera=demo_setup.camera)
    poses = [env.reset().pose.tolist()]
    for step in script:
        obs, done, info = env.step(STOP if step == "stop" else Action(step[0] * 0.5, step[1] * 0.5))
        poses.append(obs.pose.tolist())
    assert done
    assert result["steps"] == len(script) and result["failure_cause"] == info["metrics"]["failure_cause"]
    assert result["final_pose"] == poses[-1]
    assert result["republished_frames"] >= 1

    frames = seen["frames"]
    stamps = [f["stamp"] for f in frames]
    assert stamps[0] == stamps[1], "the unanswered first frame is re-published with its stamp"
    unique = sorted(set(stamps))
    assert stamps == sorted(stamps) and len(unique) == len(script)
    for frame, pose in zip([f for i, f in enumerate(frames) if i != 1], poses, strict=False):
        assert frame["pose"] == pytest.approx(pose, abs=1e-12)
        assert frame["rgb_shape"] == [demo_setup.camera.height, demo_setup.camera.width, 3]
        assert frame["frame_ids"] == ["camera_link", "map"]
    assert frames[0]["depth_nan"] > 0  # no-return pixels travel as NaN in 32FC1
