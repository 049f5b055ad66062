"""Rerun logs (igv.viz.rerun_log): a short ``run_search`` with the logger hook, and ``igv replay --rerun``,
written to .rrd files and read back with rerun's own reader (entity paths, steps, logged content)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

rr = pytest.importorskip("rerun", reason="rerun logs need the viz extra (pip install 'igv[viz]')")
rerun_chunk = pytest.importorskip("rerun.chunk", reason="reading .rrd files back needs rerun-sdk >= 0.41")

from igv.runs.episode import DEMO_EPISODE, make_setup, run_search  # noqa: E402
from igv.sim.env import make_env  # noqa: E402
from igv.viz.rerun_log import RerunLogger, to_pixels  # noqa: E402

STEPS = 16  # the 12-step initial spin, then IGV-RRT planning
MAP_EVERY = 4


def _read_rrd(path: Path) -> dict[str, list]:
    """entity path -> its non-static record batches, via rerun's own RrdReader."""
    (recording,) = rerun_chunk.RrdReader(path).recordings()
    entities: dict[str, list] = {}
    for chunk in rerun_chunk.RrdReader(path).stream(store=recording).to_chunks():
        if not chunk.is_static:
            entities.setdefault(chunk.entity_path, []).append(chunk.to_record_batch())
    return entities


def _column(batches: list, name: str) -> list:
    """One value per row; a component column's row is its list of instances."""
    return [value for batch in batches for value in batch.column(name).to_pylist()]


def _text(batches: list) -> list[str]:
    return [row[0] for row in _column(batches, "TextLog:text")]


@pytest.fixture(scope="module")
def search_log(tmp_path_factory):
    root = tmp_path_factory.mktemp("rerun")
    path = root / "search.rrd"
    with RerunLogger(path, map_every=MAP_EVERY) as logger:
        metrics = run_search(
            None, **DEMO_EPISODE, out=root, progress=False, max_steps=STEPS, on_step=logger.log_step
        )
    prior = root / f"prior_{make_setup(None, **DEMO_EPISODE).world_T.name}_seed{DEMO_EPISODE['seed']}.json"
    return {"path": path, "metrics": metrics, "entities": _read_rrd(path), "prior": prior}


def test_search_log_has_every_entity_on_the_step_timeline(search_log):
    entities = search_log["entities"]
    expected = {
        "/camera/rgb",
        "/camera/depth",
        "/camera/rgb/detections",
        "/map/occupancy",
        "/map/explored",
        "/map/vlm",
        "/map/igm",
        "/map/trajectory",
        "/map/robot",
        "/map/tree",
        "/map/path",
        "/map/graph/edges",
        "/map/graph/vertices",
        "/map/detections",
        "/map/goal",
        "/status",
        "/metrics/v_obs",
    }
    assert expected <= set(entities)
    assert search_log["metrics"]["steps"] == STEPS
    for entity in ("/camera/rgb", "/camera/depth", "/map/robot", "/status", "/metrics/v_obs"):
        assert sorted(_column(entities[entity], "step")) == list(range(STEPS)), entity
    # The large map layers every MAP_EVERY steps; the trajectory once there are two positions.
    assert sorted(_column(entities["/map/igm"], "step")) == list(range(0, STEPS, MAP_EVERY))
    assert sorted(_column(entities["/map/trajectory"], "step")) == list(range(1, STEPS))


def test_search_log_tree_appears_exactly_on_planning_steps(search_log):
    entities = search_log["entities"]
    status = dict(zip(_column(entities["/status"], "step"), _text(entities["/status"]), strict=True))
    planning = sorted(s for s, text in status.items() if not text.endswith(("(spin)", "(goal)")))
    assert planning == list(range(12, STEPS))  # after the 360-degree initial spin
    assert sorted(_column(entities["/map/tree"], "step")) == planning
    assert all(status[s] == "searching (spin)" for s in range(12))


def test_search_log_camera_image_is_the_episode_first_frame(search_log):
    setup = make_setup(None, **DEMO_EPISODE)
    first = make_env(setup.world_T, setup.world_t, setup.episode, camera=setup.camera).reset()
    batches = search_log["entities"]["/camera/rgb"]
    steps = _column(batches, "step")
    buffers = _column(batches, "Image:buffer")
    logged = np.asarray(buffers[steps.index(0)][0], dtype=np.uint8)
    np.testing.assert_array_equal(logged, first.rgb.ravel())
    # The robot arrow at step 0 starts at the episode start, in map pixels.
    robot = search_log["entities"]["/map/robot"]
    origins = _column(robot, "Arrows2D:origins")[_column(robot, "step").index(0)]
    from igv.mapping.state import MapConfig
    from igv.runs.episode import agent_grid

    grid = agent_grid(setup.world_T, MapConfig().map_resolution, MapConfig().map_margin)
    np.testing.assert_allclose(origins[0], to_pixels(grid, first.pose[:2])[0], rtol=1e-6)


def test_to_pixels_flips_rows_so_north_is_up():
    class Grid:
        origin_x, origin_y, resolution, width, height = -1.0, 2.0, 0.5, 10, 8

    np.testing.assert_allclose(to_pixels(Grid, np.array([[-1.0, 2.0], [0.0, 5.0]])), [[0.0, 8.0], [2.0, 2.0]])


def test_replay_cli_writes_a_rerun_log_on_the_bag_stamps(tmp_path, search_log):
    pytest.importorskip("rosbags", reason="bag replay needs the ros extra")
    from typer.testing import CliRunner

    from igv.cli import app
    from igv.core.motion import MAX_TURN, Action
    from igv.runs.record import record_bag

    prior = search_log["prior"]  # the scene graph run_search built and cached
    assert prior.exists()
    record = record_bag(
        None, **DEMO_EPISODE, out=tmp_path / "b.bag", steps=4, policy=lambda obs: Action(turn=MAX_TURN)
    )
    rrd = tmp_path / "replay.rrd"
    args = [
        "replay",
        str(record.path),
        "--prior",
        str(prior),
        "--out",
        str(tmp_path / "out"),
        "--rerun",
        str(rrd),
    ]
    run = CliRunner().invoke(app, args)
    assert run.exit_code == 0, run.output
    assert json.loads((tmp_path / "out" / "replay.json").read_text())["frames"] == 4
    entities = _read_rrd(rrd)
    rgb = entities["/camera/rgb"]
    assert sorted(_column(rgb, "step")) == [0, 1, 2, 3]
    stamps = sorted(int(np.datetime64(s, "ns").astype(np.int64)) for s in _column(rgb, "stamp"))
    assert stamps == record.stamps_ns
    assert {"/map/occupancy", "/map/explored", "/map/vlm", "/map/igm", "/map/trajectory"} <= set(entities)


def test_logger_rejects_a_path_that_is_not_rrd(tmp_path):
    with pytest.raises(ValueError, match=r"must end in \.rrd"):
        RerunLogger(tmp_path / "log.txt")
    with pytest.raises(ValueError, match="map_every"):
        RerunLogger(tmp_path / "log.rrd", map_every=0)
