"""Bags (``igv.runs.record``, ``igv.ros.bag_writer``, ``igv.ros.bag_reader``) and bag replay
(``igv.runs.replay``): a ROS 1 bag recorded from the bundled demo episode reads back to the simulator's
own observations, its replay builds the same maps as feeding those observations to MapState directly,
ROS 2 bags (sqlite3 and mcap, written here with rosbags) synchronise by stamp within a tolerance, and bad
bags fail with errors that name the problem."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags", reason="bag support needs the ros extra (pip install 'igv[ros]')")

from igv.config import RunConfig  # noqa: E402
from igv.core.motion import MAX_TURN, Action  # noqa: E402
from igv.core.observation import CameraConfig  # noqa: E402
from igv.mapping.state import MapConfig, MapState  # noqa: E402
from igv.ros.bag_reader import BagError, BagFrames, BagTopics, bag_topics, read_frames  # noqa: E402
from igv.ros.bag_writer import START_NS  # noqa: E402
from igv.runs.episode import DEMO_EPISODE, agent_grid, build_agent, load_or_build_prior, make_setup  # noqa: E402
from igv.runs.record import record_bag  # noqa: E402
from igv.sim.env import make_env  # noqa: E402
from igv.sim.observation import SimObservation  # noqa: E402

DEMO_FRAMES = 16  # the 12-step initial spin and 3 IGV-RRT steps
SYSTEM_PYTHON = Path("/usr/bin/python3")


@pytest.fixture(scope="module")
def embedder():
    from igv.knowledge.embeddings import MiniLMEmbedder

    return MiniLMEmbedder()


@pytest.fixture(scope="module")
def demo(tmp_path_factory, embedder):
    """The demo episode recorded for DEMO_FRAMES frames by the IGV-RRT agent, and its prior."""
    root = tmp_path_factory.mktemp("bag")
    setup = make_setup(None, **DEMO_EPISODE)
    prior = root / "prior.json"
    graph = load_or_build_prior(setup, prior, DEMO_EPISODE["seed"])
    agent = build_agent(setup, graph, RunConfig(), embedder=embedder)
    agent.reset()
    record = record_bag(None, **DEMO_EPISODE, out=root / "demo.bag", steps=DEMO_FRAMES, policy=agent.act)
    return {"root": root, "setup": setup, "graph": graph, "prior": prior, "record": record}


def _simulate(setup, actions: list[Action], frames: int) -> list:
    """The simulator's observations under ``actions`` (an independent re-run of the recorded episode)."""
    env = make_env(setup.world_T, setup.world_t, setup.episode, camera=setup.camera)
    observations = [env.reset()]
    for action in actions[: frames - 1]:
        observations.append(env.step(action)[0])
    return observations


@pytest.fixture(scope="module")
def demo_observations(demo):
    return _simulate(demo["setup"], demo["record"].actions, demo["record"].frames)


def test_recorded_bag_has_the_contract_topics_one_message_per_frame(demo):
    record = demo["record"]
    assert record.frames == DEMO_FRAMES and len(record.actions) == DEMO_FRAMES - 1
    assert record.stamps_ns == [START_NS + k * 500_000_000 for k in range(DEMO_FRAMES)]
    topics = bag_topics(record.path)
    t = BagTopics()
    for topic, msgtype in [
        (t.rgb, "sensor_msgs/msg/Image"),
        (t.depth, "sensor_msgs/msg/Image"),
        (t.camera_info, "sensor_msgs/msg/CameraInfo"),
        (t.instance, "sensor_msgs/msg/Image"),
        (t.category, "sensor_msgs/msg/Image"),
        (t.odom, "nav_msgs/msg/Odometry"),
        (t.tf, "tf2_msgs/msg/TFMessage"),
    ]:
        assert topics[topic] == (msgtype, DEMO_FRAMES)
    assert topics[t.cmd_vel] == ("geometry_msgs/msg/Twist", DEMO_FRAMES - 1)
    assert topics[t.target] == ("std_msgs/msg/String", 1)
    sim = json.loads(_first_string(record.path, t.sim_episode))
    assert sim == {"houses": None, "index": 0, "target": "Book", "relocation": 1.0, "seed": 0}


def _first_string(path: Path, topic: str) -> str:
    from igv.ros.bag_reader import read_latched_string

    return read_latched_string(path, topic)


def test_recorded_camera_info_is_the_bridges(demo):
    """The bag and the live bridge publish one CameraInfo of the simulator's camera (one K, one P)."""
    from rosbags.highlevel import AnyReader

    from igv.ros.messages import camera_info_fields

    expected = camera_info_fields(demo["setup"].camera)
    with AnyReader([demo["record"].path]) as reader:
        (connection,) = [c for c in reader.connections if c.topic == BagTopics().camera_info]
        _, _, raw = next(iter(reader.messages(connections=[connection])))
        info = reader.deserialize(raw, connection.msgtype)
    assert (info.width, info.height, info.distortion_model) == (160, 120, "plumb_bob")
    for name in ("D", "K", "R", "P"):
        np.testing.assert_array_equal(getattr(info, name), expected[name])


def _ros_python_has_rosbag() -> bool:
    if not SYSTEM_PYTHON.exists():
        return False
    return subprocess.run([str(SYSTEM_PYTHON), "-c", "import rosbag"], capture_output=True).returncode == 0


@pytest.mark.skipif(not _ros_python_has_rosbag(), reason="Debian's python3-rosbag is not installed")
def test_recorded_bag_reads_in_ros1_rosbag(demo):
    """ROS 1's own rosbag (Debian, system Python) reads the bag: types, md5 sums and fields are genuine."""
    script = (
        "import sys, rosbag\n"
        "bag = rosbag.Bag(sys.argv[1])\n"
        "info = bag.get_type_and_topic_info()\n"
        "print(info.topics['/camera/depth/image_raw'].message_count)\n"
        "_, m, t = next(bag.read_messages(topics=['/camera/depth/image_raw']))\n"
        "print(m.encoding, m.width, m.height, m.header.stamp.to_nsec(), t.to_nsec())\n"
        "_, o, _ = next(bag.read_messages(topics=['/odom']))\n"
        "print(o.header.frame_id, o.child_frame_id, o.pose.pose.position.x)\n"
    )
    run = subprocess.run(
        [str(SYSTEM_PYTHON), "-c", script, str(demo["record"].path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert run.returncode == 0, run.stderr
    count, image, odom = run.stdout.split("\n")[:3]
    assert int(count) == DEMO_FRAMES
    assert image.split() == ["32FC1", "160", "120", str(START_NS), str(START_NS)]
    frame, child, x = odom.split()
    start = demo["setup"].episode.start_position
    assert (frame, child) == ("map", "base_link") and float(x) == pytest.approx(start[0], abs=1e-12)


def test_bag_frames_are_the_simulator_observations(demo, demo_observations):
    frames = list(read_frames(demo["record"].path))
    assert [f.index for f in frames] == list(range(DEMO_FRAMES))
    assert [f.stamp_ns for f in frames] == demo["record"].stamps_ns
    for frame, obs in zip(frames, demo_observations, strict=True):
        replayed = frame.observation()
        np.testing.assert_array_equal(replayed.rgb, obs.rgb)
        np.testing.assert_array_equal(replayed.depth, obs.depth)  # NaN == NaN here: no-return pixels kept
        np.testing.assert_array_equal(replayed.instance, obs.instance)
        np.testing.assert_array_equal(replayed.category, obs.category)
        np.testing.assert_allclose(replayed.pose, obs.pose, rtol=0, atol=1e-12)  # yaw via a quaternion
        np.testing.assert_allclose(replayed.camera, obs.camera, rtol=0, atol=1e-12)
        assert replayed.step == obs.step
        assert frame.camera == demo["setup"].camera  # intrinsics from CameraInfo = the simulator's camera


def _direct_maps(setup, graph, observations, embedder, config: MapConfig) -> tuple[MapState, list[float]]:
    """Independent path: the IGM from the prior, prompts and the caption scorer, fed straight to MapState."""
    from igv.knowledge.prompts import build_prompt_set, derive_offline_knowledge
    from igv.scene_graph.igm import build_igm, igm_from_components, prior_components
    from igv.sim.perception.caption import CaptionEmbeddingScorer

    target = setup.episode.object_category
    grid = agent_grid(setup.world_T, config.map_resolution, config.map_margin)
    components = prior_components(graph, target, embedder)
    igm = (
        build_igm(graph, target, grid, embedder)
        if components is None
        else igm_from_components(components, grid)
    )
    prompts = build_prompt_set(target, derive_offline_knowledge(target, embedder), source="test")
    scorer = CaptionEmbeddingScorer(setup.world_t, embedder)
    maps = MapState(igm, setup.camera, config)
    values = []
    for obs in observations:
        v_obs = float(prompts.fuse(scorer.scores(obs, prompts.prompts)))
        maps.update(obs, v_obs)
        values.append(v_obs)
    return maps, values


def test_replay_builds_the_maps_of_the_same_observations_fed_directly(demo, demo_observations, embedder):
    """What a bag round trip guarantees: images, x and y come back bit for bit, the yaw within an ulp
    (sin / cos of yaw/2 into the quaternion, then 2 atan2(z, w), misses by one ulp for about 8% of all
    headings; measured on an AMD EPYC: frame 15 of this episode, 1.1e-16 rad).

    The discrete layers (occupancy, navigable, explored) and the IGM mass (the prior and the explored
    mask only) change under a 1e-16 rad yaw error only if a ray ended within ~1e-15 m of a cell border,
    and v_obs does not read the yaw: those stay exact. The VLM-SM stores a continuous function of the
    yaw (eq. 7) in float32, so that error flips the rounding of a few cells by one float32 ulp (seen:
    22 of 59,534 cells, 3e-8). Whether a frame is off depends on the headings the agent's
    floating-point decisions reach, which need not be the same on every CPU, so the VLM layers are
    compared with a tolerance far below any change a v_obs or a pose could make."""
    from igv.runs.replay import replay_bag

    out = demo["root"] / "replay"
    result = replay_bag(demo["record"].path, demo["prior"], out, embedder=embedder)
    assert (result.target, result.scorer, result.detector) == ("Book", "caption", "sim")  # from the bag
    config = RunConfig().maps
    maps, values = _direct_maps(demo["setup"], demo["graph"], demo_observations, embedder, config)
    saved = np.load(out / "maps.npz")
    np.testing.assert_array_equal(saved["occupancy"], maps.projection)
    np.testing.assert_array_equal(saved["navigable"], maps.navigable)
    np.testing.assert_array_equal(saved["explored"], maps.explored.mask())
    np.testing.assert_allclose(saved["vlm"], maps.vlm.value(), rtol=0, atol=1e-6)
    np.testing.assert_allclose(saved["vlm_confidence"], maps.vlm.confidence(), rtol=0, atol=1e-6)
    np.testing.assert_array_equal(saved["igm"], maps.igm.mass())
    np.testing.assert_array_equal(saved["v_obs"], values)
    assert saved["explored"].sum() > 500  # the spin saw a real part of the house (the floor its rays reached)
    np.testing.assert_allclose(saved["trajectory"], [o.pose for o in demo_observations], atol=1e-12)
    np.testing.assert_array_equal(saved["stamps_ns"], demo["record"].stamps_ns)
    grid = maps.grid
    np.testing.assert_array_equal(
        saved["grid"], [grid.origin_x, grid.origin_y, grid.resolution, grid.width, grid.height]
    )
    summary = json.loads((out / "replay.json").read_text())
    assert summary["frames"] == DEMO_FRAMES and summary["dropped"] == {}
    assert (out / "replay.png").stat().st_size > 20_000


def test_replay_logs_the_detectors_detections_on_each_frame(demo, embedder, tmp_path):
    """During an initial spin in house 0 some furniture comes into view: the replay logs what the sim
    detector finds, frame by frame (the category is the first one the detector sees at least twice)."""
    from igv.runs.replay import replay_bag
    from igv.sim.perception.sim_detector import SimDetector

    spin = lambda obs: Action(turn=MAX_TURN)  # noqa: E731
    for target in ("Bed", "Sofa", "DiningTable", "Television", "ArmChair", "Fridge", "Dresser"):
        setup = make_setup(None, 0, target, 0.0, 0)
        detector = SimDetector(setup.world_t, setup.camera)
        expected = [
            (obs.step, d.score, d.centroid)
            for obs in _simulate(setup, [Action(turn=MAX_TURN)] * 11, 12)
            for d in detector.detect(obs, target)
        ]
        if len(expected) >= 2:
            break
    record = record_bag(None, 0, target, 0.0, 0, tmp_path / "spin.bag", steps=12, policy=spin)
    result = replay_bag(record.path, demo["prior"], tmp_path / "out", embedder=embedder, figure=False)
    assert len(expected) >= 2  # the test is about something
    assert [d["step"] for d in result.detections] == [step for step, _, _ in expected]
    np.testing.assert_allclose([d["score"] for d in result.detections], [s for _, s, _ in expected])
    np.testing.assert_allclose([d["centroid"] for d in result.detections], [c for _, _, c in expected])
    saved = np.load(tmp_path / "out" / "maps.npz")
    np.testing.assert_allclose(saved["det_centroid"], [c for _, _, c in expected])


def test_16uc1_depth_is_millimetres_within_half_a_millimetre(tmp_path):
    spin = lambda obs: Action(turn=MAX_TURN)  # noqa: E731
    record = record_bag(
        None, **DEMO_EPISODE, out=tmp_path / "mm.bag", steps=3, policy=spin, depth_encoding="16UC1"
    )
    observations = _simulate(make_setup(None, **DEMO_EPISODE), record.actions, 3)
    for frame, obs in zip(read_frames(record.path), observations, strict=True):
        assert np.array_equal(np.isnan(frame.depth), np.isnan(obs.depth))
        valid = np.isfinite(obs.depth)
        assert np.abs(frame.depth[valid] - obs.depth[valid]).max() <= 0.0005 + 1e-6


# --- ROS 2 bags, written here with rosbags' own writer ------------------------------------------------------
def _spin_observations(n: int) -> list:
    setup = make_setup(None, **DEMO_EPISODE)
    return _simulate(setup, [Action(turn=MAX_TURN)] * (n - 1), n)


def _write_ros2_bag(path: Path, observations: list, storage: str, drop_last_rgb: bool = True) -> list[int]:
    """A ROS 2 bag as a real robot would record it: bgr8 colour 3 ms after the depth, 16UC1 depth,
    lower-case CameraInfo fields, odometry at twice the frame rate (10 ms before and 40 ms after each
    frame; the later one displaced by 1 m), an extra colour image without depth, the last frame's colour
    image missing. Encoded by hand (not with igv.ros.convert). Returns the depth stamps."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types
    plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}[storage]
    cam = CameraConfig()
    f = 0.5 * cam.width / math.tan(0.5 * cam.hfov)

    def header(ns: int, frame: str):
        stamp = T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
        return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    def image(ns: int, pixels: np.ndarray, encoding: str):
        data = np.frombuffer(np.ascontiguousarray(pixels).tobytes(), dtype=np.uint8)
        h, w = pixels.shape[:2]
        return T["sensor_msgs/msg/Image"](
            header=header(ns, "camera_link"),
            height=h,
            width=w,
            encoding=encoding,
            is_bigendian=0,
            step=len(data) // h,
            data=data,
        )

    def odom(ns: int, pose: np.ndarray):
        q = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(pose[2] / 2), w=math.cos(pose[2] / 2))
        p = T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=pose[0], y=pose[1], z=0.0), orientation=q
        )
        zero = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
        twist = T["geometry_msgs/msg/Twist"](linear=zero, angular=zero)
        return T["nav_msgs/msg/Odometry"](
            header=header(ns, "map"),
            child_frame_id="base_link",
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=p, covariance=np.zeros(36)),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)),
        )

    def info(ns: int):
        roi = T["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        )
        k = np.array([f, 0, (cam.width - 1) / 2, 0, f, (cam.height - 1) / 2, 0, 0, 1], dtype=np.float64)
        return T["sensor_msgs/msg/CameraInfo"](
            header=header(ns, "camera_link"),
            height=cam.height,
            width=cam.width,
            distortion_model="plumb_bob",
            d=np.zeros(5),
            k=k,
            r=np.eye(3).ravel(),
            p=np.zeros(12),
            binning_x=0,
            binning_y=0,
            roi=roi,
        )

    t = BagTopics()
    stamps = []
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        conns = {
            topic: writer.add_connection(topic, msgtype, typestore=store)
            for topic, msgtype in [
                (t.rgb, "sensor_msgs/msg/Image"),
                (t.depth, "sensor_msgs/msg/Image"),
                (t.camera_info, "sensor_msgs/msg/CameraInfo"),
                (t.odom, "nav_msgs/msg/Odometry"),
            ]
        }
        messages = []
        for k, obs in enumerate(observations):
            ns = 5 * 10**9 + k * 10**8  # 10 Hz
            stamps.append(ns)
            millimetres = np.where(np.isfinite(obs.depth), np.rint(obs.depth * 1000), 0).astype("<u2")
            messages.append((ns + 2_000_000, t.depth, image(ns, millimetres, "16UC1")))
            if not (drop_last_rgb and k == len(observations) - 1):
                messages.append((ns + 4_000_000, t.rgb, image(ns + 3_000_000, obs.rgb[:, :, ::-1], "bgr8")))
            messages.append((ns + 1_000_000, t.camera_info, info(ns)))
            messages.append((ns - 10_000_000, t.odom, odom(ns - 10_000_000, obs.pose)))
            messages.append((ns + 40_000_000, t.odom, odom(ns + 40_000_000, obs.pose + [1.0, 0.0, 0.0])))
        messages.append(
            (stamps[-1] + 60_000_000, t.rgb, image(stamps[-1] + 60_000_000, observations[0].rgb, "rgb8"))
        )
        for bag_ns, topic, msg in sorted(messages, key=lambda m: m[0]):
            msgtype = type(msg).__msgtype__
            writer.write(conns[topic], bag_ns, store.serialize_cdr(msg, msgtype))
    return stamps


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_ros2_bag_frames_pair_by_nearest_stamp_within_tolerance(tmp_path, storage):
    observations = _spin_observations(5)
    stamps = _write_ros2_bag(tmp_path / "ros2", observations, storage)
    reader = BagFrames(tmp_path / "ros2", tolerance_s=0.05)
    frames = list(reader)
    assert reader.dropped == {BagTopics().rgb: 1}  # the last frame has no colour image
    assert not reader.has_semantics
    assert [f.stamp_ns for f in frames] == stamps[:-1]
    for frame, obs in zip(frames, observations, strict=False):
        np.testing.assert_array_equal(frame.rgb, obs.rgb)  # bgr8 -> RGB
        np.testing.assert_allclose(frame.pose, obs.pose, atol=1e-12)  # the odometry 10 ms away, not 40 ms
        valid = np.isfinite(obs.depth)
        assert np.abs(frame.depth[valid] - obs.depth[valid]).max() <= 0.0005 + 1e-6
        assert frame.instance is None and frame.camera == CameraConfig()
        assert not isinstance(frame.observation(), SimObservation)  # a real camera has no ground truth
    # A tight tolerance drops every frame: colour is 3 ms off, the nearest odometry 10 ms.
    tight = BagFrames(tmp_path / "ros2", tolerance_s=0.002)
    assert list(tight) == [] and tight.dropped[BagTopics().rgb] == 5
    # The storage file itself opens the same bag.
    (storage_file,) = [p for p in (tmp_path / "ros2").iterdir() if p.suffix in (".db3", ".mcap")]
    assert len(list(read_frames(storage_file, tolerance_s=0.05))) == 4


def test_replay_of_a_real_style_bag_maps_geometry_without_simulated_backends(tmp_path, demo, embedder):
    """No /igv/sim_episode and no semantic images: auto picks no scorer / detector; the grid covers the
    prior and the trajectory."""
    from igv.runs.replay import replay_bag

    observations = _spin_observations(4)
    _write_ros2_bag(tmp_path / "ros2", observations, "sqlite3", drop_last_rgb=False)
    result = replay_bag(tmp_path / "ros2", demo["prior"], tmp_path / "out", target="book", embedder=embedder)
    assert (result.scorer, result.detector, result.frames) == ("none", "none", 4)
    assert np.all(result.v_obs == 0) and result.detections == []
    assert result.maps.explored.mask().sum() > 50
    assert result.maps.vlm.value().max() == 0.0  # no VLM evidence without a scorer
    with pytest.raises(ValueError, match="need the simulated world"):
        replay_bag(
            tmp_path / "ros2",
            demo["prior"],
            tmp_path / "o2",
            target="book",
            detector="sim",
            embedder=embedder,
        )


# --- bad input ----------------------------------------------------------------------------------------------
def test_missing_topic_names_it_and_lists_the_topics_present(demo):
    with pytest.raises(BagError, match=r"no depth topic '/nope'.*topics present: .*/camera/rgb/image_raw"):
        BagFrames(demo["record"].path, topics=BagTopics(depth="/nope"))
    with pytest.raises(BagError, match="is sensor_msgs/msg/Image, expected nav_msgs/msg/Odometry"):
        BagFrames(demo["record"].path, topics=BagTopics(odom="/camera/depth/image_raw"))


def test_simulated_backends_need_the_semantic_images(tmp_path, demo, embedder):
    from igv.runs.replay import replay_bag

    spin = lambda obs: Action(turn=MAX_TURN)  # noqa: E731
    record = record_bag(
        None, **DEMO_EPISODE, out=tmp_path / "plain.bag", steps=2, policy=spin, semantics=False
    )
    with pytest.raises(BagError, match="semantic"):
        replay_bag(record.path, demo["prior"], tmp_path / "out", embedder=embedder)
    with pytest.raises(BagError, match="no semantic instance topic"):
        BagFrames(record.path, semantics=True)


def test_corrupt_and_truncated_bags_raise_bag_errors(tmp_path, demo):
    garbage = tmp_path / "garbage.bag"
    garbage.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(BagError, match="cannot read bag"):
        BagFrames(garbage)
    truncated = tmp_path / "truncated.bag"
    truncated.write_bytes(demo["record"].path.read_bytes()[:1_000_000])
    with pytest.raises(BagError, match="cannot read bag"):
        list(read_frames(truncated))
    with pytest.raises(FileNotFoundError):
        BagFrames(tmp_path / "missing.bag")
    with pytest.raises(BagError, match="unknown bag format"):
        BagFrames(shutil.copy(garbage, tmp_path / "bag.txt"))


def _ros1_bag_with_depth(path: Path, encoding: str, msgtype: str = "sensor_msgs/msg/Image") -> None:
    """A one-frame ROS 1 bag whose depth topic carries ``encoding`` (or another message type)."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    T = store.types
    header = T["std_msgs/msg/Header"](
        seq=0, stamp=T["builtin_interfaces/msg/Time"](sec=1, nanosec=0), frame_id="c"
    )
    rgb = T["sensor_msgs/msg/Image"](
        header=header, height=2, width=2, encoding="rgb8", is_bigendian=0, step=6, data=np.zeros(12, np.uint8)
    )
    if msgtype == "sensor_msgs/msg/Image":
        depth = T[msgtype](
            header=header,
            height=2,
            width=2,
            encoding=encoding,
            is_bigendian=0,
            step=6,
            data=np.zeros(12, np.uint8),
        )
    else:
        depth = T[msgtype](header=header, format="png", data=np.zeros(4, np.uint8))
    q = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
    pose = T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0), orientation=q
    )
    zero = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
    odom = T["nav_msgs/msg/Odometry"](
        header=header,
        child_frame_id="base_link",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](
            twist=T["geometry_msgs/msg/Twist"](linear=zero, angular=zero), covariance=np.zeros(36)
        ),
    )
    t = BagTopics()
    with Writer(path) as writer:
        for topic, msg in [(t.rgb, rgb), (t.depth, depth), (t.odom, odom)]:
            msgtype_ = type(msg).__msgtype__
            conn = writer.add_connection(topic, msgtype_, typestore=store)
            writer.write(conn, 10**9, store.serialize_ros1(msg, msgtype_))


def test_wrong_depth_encoding_and_compressed_depth_are_named(tmp_path):
    _ros1_bag_with_depth(tmp_path / "rgb_depth.bag", "rgb8")
    with pytest.raises(BagError, match=r"/camera/depth/image_raw at t=1.000 has encoding 'rgb8'.*32FC1"):
        list(read_frames(tmp_path / "rgb_depth.bag"))
    _ros1_bag_with_depth(tmp_path / "short.bag", "32FC1")  # 2x2 float needs step 8, not 6
    with pytest.raises(BagError, match="step 6 is smaller"):
        list(read_frames(tmp_path / "short.bag"))
    _ros1_bag_with_depth(tmp_path / "compressed.bag", "", msgtype="sensor_msgs/msg/CompressedImage")
    with pytest.raises(BagError, match="CompressedImage.*decompress"):
        BagFrames(tmp_path / "compressed.bag")


def test_cli_replay_reports_bad_bags_with_exit_code_2(tmp_path, demo):
    from typer.testing import CliRunner

    from igv.cli import app

    missing = CliRunner().invoke(app, ["replay", str(tmp_path / "none.bag"), "--prior", str(demo["prior"])])
    assert missing.exit_code == 2 and "does not exist" in missing.output
    garbage = tmp_path / "garbage.bag"
    garbage.write_bytes(b"#ROSBAG V2.0\n" + bytes(100))
    broken = CliRunner().invoke(app, ["replay", str(garbage), "--prior", str(demo["prior"])])
    assert broken.exit_code == 2 and "cannot read bag" in broken.output
