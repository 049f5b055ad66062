"""End to end through ROS: a real master, the sim bridge and the IGV node as separate processes.

The bundled demo episode (``igv demo``: find a Book in procthor-dev-41, all books moved) runs with the
simulated backends, the node seeing the simulator only through ROS topics (images, CameraInfo,
odometry, the target) and the simulator executing only the node's ``cmd_vel``. Lock-step makes the run
deterministic, so it must reproduce the non-ROS ``igv search`` episode step for step: the same number
of steps, the same trajectory and path length, the same success and SPL. It also checks that the
example launch file resolves (roslaunch) and that the example node config validates.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from igv.runs.episode import DEMO_EPISODE
from ros_fixtures import REPO, roscore, stop  # noqa: F401  (pytest fixture)

EXAMPLES = REPO / "examples" / "ros"


@pytest.fixture(scope="module")
def demo_reference(tmp_path_factory) -> dict:
    """The prior scene graph of the demo house (built once, cached) and the non-ROS episode on it."""
    from igv.config import RunConfig
    from igv.runs.episode import build_agent, load_or_build_prior, make_setup, run_episode
    from igv.scene_graph.graph import SceneGraph

    folder = tmp_path_factory.mktemp("ros_demo")
    setup = make_setup(None, **DEMO_EPISODE)
    prior = folder / f"prior_{setup.world_T.name}_seed{DEMO_EPISODE['seed']}.json"
    load_or_build_prior(setup, prior, DEMO_EPISODE["seed"])
    # What `igv search` does once its prior cache exists: load the JSON, build the agent, run.
    graph = SceneGraph.load(prior)
    metrics = run_episode(setup, build_agent(setup, graph, RunConfig()))
    return {"prior": prior, "bounds": list(setup.world_T.bounds()), "metrics": metrics, "folder": folder}


def _node_config(path: Path, prior: Path, bounds: list[float]) -> Path:
    config = yaml.safe_load((EXAMPLES / "igv_node.yaml").read_text())
    config.update({"prior": str(prior), "map_bounds": bounds})
    path.write_text(yaml.safe_dump(config))
    return path


def test_demo_episode_through_ros_matches_igv_search(roscore, tmp_path: Path, demo_reference) -> None:  # noqa: F811
    reference = demo_reference["metrics"]
    assert reference["success"], (
        f"igv search itself fails the demo episode ({reference['steps']} steps, "
        f"{reference['failure_cause']}): the planner or the prior changed, not the ROS path"
    )
    config = _node_config(tmp_path / "node.yaml", demo_reference["prior"], demo_reference["bounds"])
    result_file = tmp_path / "result.json"
    node = roscore.start_igv_ros("run", "--config", str(config), log=tmp_path / "node.log")
    started = time.perf_counter()
    try:
        bridge = roscore.igv_ros(
            "sim-bridge",
            *("--index", str(DEMO_EPISODE["index"]), "--target", DEMO_EPISODE["target"]),
            *("--relocation", str(DEMO_EPISODE["relocation"]), "--seed", str(DEMO_EPISODE["seed"])),
            *("--result", str(result_file)),
            timeout=240,
        )
        wall = time.perf_counter() - started
    finally:
        stop(node)
    node_log = (tmp_path / "node.log").read_text()
    assert bridge.returncode == 0, bridge.stdout + bridge.stderr + "\n--- node ---\n" + node_log[-4000:]
    assert node.returncode == 0, node_log[-4000:]
    result = json.loads(result_file.read_text())
    latency = result["node_step_ms"]
    print(
        f"\nROS demo episode: {result['steps']} steps in {wall:.1f} s wall (both processes' start-up "
        f"included); node answer per frame p50 {latency['p50']:.1f} ms, p90 {latency['p90']:.1f} ms, "
        f"max {latency['max']:.1f} ms; whole lock-step cycle p50 {result['cycle_ms']['p50']:.1f} ms; "
        f"igv search episode wall {reference['wall_s']:.1f} s"
    )

    assert result["aborted"] is None
    # Deterministic lock-step: the ROS run is the `igv search` run, position for position.
    ros, sim = result["trajectory"], reference["trajectory"]
    first = next(
        (i for i, (a, b) in enumerate(zip(ros, sim, strict=False)) if a != b), min(len(ros), len(sim))
    )
    assert ros == sim, (
        f"the ROS run left the igv search trajectory at step {first} of {len(sim) - 1}: "
        f"ROS {ros[first : first + 3]} vs igv search {sim[first : first + 3]} "
        f"(ROS: {result['steps']} steps, success {result['success']})"
    )
    assert result["steps"] == reference["steps"]
    assert result["success"] is True and result["spl"] > 0
    assert result["path_length"] == reference["path_length"]
    assert result["spl"] == reference["spl"]
    assert result["failure_cause"] == reference["failure_cause"] == "none"
    # Every frame was answered by an action; none needed re-publishing after the first one.
    assert result["republished_frames"] <= 2


def test_example_node_config_validates() -> None:
    from igv.ros.config import load_node_config

    config = load_node_config(EXAMPLES / "igv_node.yaml")
    assert config.sim is not None and config.sim.target == DEMO_EPISODE["target"]
    assert config.control_period_s == 0.5 and config.output == "twist"
    assert config.prior == (REPO / "outputs" / "ros" / "prior_procthor-dev-41_seed0.json").resolve()


def test_example_launch_resolves_both_nodes(tmp_path: Path) -> None:
    roslaunch = shutil.which("roslaunch")
    if roslaunch is None:
        pytest.skip("roslaunch not installed (apt-get install python3-roslaunch)")
    import os

    env = dict(os.environ, ROS_PACKAGE_PATH=str(EXAMPLES), ROS_HOME=str(tmp_path))
    launch = str(EXAMPLES / "igv_sim.launch")

    def run(*args: str) -> str:
        out = subprocess.run([roslaunch, *args], env=env, capture_output=True, text=True, timeout=60)
        assert out.returncode == 0, out.stdout + out.stderr
        return out.stdout

    assert run("--nodes", launch).split() == ["/igv_sim_bridge", "/igv_node"]
    bridge = run("--args", "/igv_sim_bridge", launch, "index:=3", "target:=Vase").split()
    node = run("--args", "/igv_node", launch).split()
    # roslaunch found the package's executables, and the launch arguments reach the command lines.
    assert bridge[1] == str(EXAMPLES / "igv_ros" / "scripts" / "sim_bridge")
    assert node[1] == str(EXAMPLES / "igv_ros" / "scripts" / "igv_node")
    assert bridge[bridge.index("--index") + 1] == "3" and bridge[bridge.index("--target") + 1] == "Vase"
    assert node[node.index("--config") + 1] == str(EXAMPLES / "igv_node.yaml")
    files = run("--files", launch).split()
    assert launch in files
    assert np.all([Path(p).exists() for p in files])


def test_example_launch_runs_an_episode(roscore, tmp_path: Path, demo_reference) -> None:  # noqa: F811
    """roslaunch itself starts both nodes from the example launch; the required bridge ends the launch."""
    roslaunch = shutil.which("roslaunch")
    if roslaunch is None:
        pytest.skip("roslaunch not installed (apt-get install python3-roslaunch)")
    from ros_fixtures import IGV

    config = _node_config(tmp_path / "node.yaml", demo_reference["prior"], demo_reference["bounds"])
    result_file = tmp_path / "launch_result.json"
    env = dict(roscore.env, ROS_PACKAGE_PATH=str(EXAMPLES), IGV_BIN=str(IGV))
    args = [f"config:={config}", "max_steps:=15", f"result:={result_file}"]
    launch = subprocess.run(
        [roslaunch, str(EXAMPLES / "igv_sim.launch"), *args],
        env=env,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert result_file.exists(), launch.stdout[-3000:] + launch.stderr[-3000:]
    result = json.loads(result_file.read_text())
    assert result["steps"] == 15 and result["aborted"] is None
    # The same first 15 steps as igv search (the initial look-around and the first planned moves).
    assert result["trajectory"] == demo_reference["metrics"]["trajectory"][:16]


def test_tf_pose_source_drives_the_same_first_steps(roscore, tmp_path: Path, demo_reference) -> None:  # noqa: F811
    """``pose.source: tf``: the node looks up map -> camera_link (the bridge's TF tree) at each image stamp
    instead of reading /odom; the first 15 steps follow igv search's (to rounding of the TF quaternion)."""
    config = yaml.safe_load(
        _node_config(tmp_path / "n.yaml", demo_reference["prior"], demo_reference["bounds"]).read_text()
    )
    config["pose"] = {"source": "tf", "tf_timeout_s": 1.0}
    (tmp_path / "node.yaml").write_text(yaml.safe_dump(config))
    result_file = tmp_path / "tf_result.json"
    node = roscore.start_igv_ros("run", "--config", str(tmp_path / "node.yaml"), log=tmp_path / "node.log")
    try:
        bridge = roscore.igv_ros(
            "sim-bridge",
            *("--index", str(DEMO_EPISODE["index"]), "--target", DEMO_EPISODE["target"]),
            *("--relocation", str(DEMO_EPISODE["relocation"]), "--seed", str(DEMO_EPISODE["seed"])),
            *("--result", str(result_file), "--max-steps", "15"),
            timeout=180,
        )
    finally:
        stop(node)
    node_log = (tmp_path / "node.log").read_text()
    assert bridge.returncode == 0, bridge.stdout + bridge.stderr + "\n--- node ---\n" + node_log[-4000:]
    result = json.loads(result_file.read_text())
    assert result["steps"] == 15 and result["aborted"] is None
    np.testing.assert_allclose(result["trajectory"], demo_reference["metrics"]["trajectory"][:16], atol=1e-6)
