"""ProcTHOR loading: frame conventions, walls with door holes, support relation, errors."""

from __future__ import annotations

import gzip
import json
import math

import numpy as np
import pytest
from scipy import ndimage

from igv.sim.geometry import box_footprint, footprints_overlap, make_box, points_in_polygon
from igv.sim.procthor import (
    ProcthorFormatError,
    bundled_houses_path,
    count_houses,
    iter_house_lines,
    load_assets,
    load_procthor,
)
from igv.sim.world import FLOOR, WALL
from sim_test_worlds import shared_data

PROCTHOR = shared_data() / "procthor"
needs_procthor = pytest.mark.skipif(
    not (PROCTHOR / "houses_dev.jsonl.gz").exists(), reason=f"ProcTHOR development data absent ({PROCTHOR})"
)


def test_bundled_sample_has_ten_houses_with_ids():
    assert count_houses(bundled_houses_path()) == 10
    world = load_procthor(house_id="procthor-dev-41")
    assert world.name == "procthor-dev-41"
    assert world.categories[:2] == [FLOOR, WALL]
    assert load_procthor(index=0).name == world.name


def test_floor_objects_stand_on_the_floor_and_children_rest_on_parents():
    for i in range(count_houses(bundled_houses_path())):
        world = load_procthor(index=i)
        for inst in world.instances:
            if inst.is_structure or inst.category == "Painting":
                continue
            bottom = inst.box[2] - 0.5 * inst.box[5]
            if inst.parent is None:
                assert bottom == pytest.approx(0.0, abs=1e-6), inst  # position is the box centre
            else:
                parent = world.instance(inst.parent).box
                top = parent[2] + 0.5 * parent[5]
                inside = points_in_polygon(box_footprint(parent), inst.box[None, :2])[0]
                # On its parent's top (lifted there when ProcTHOR had it inside, e.g. on a shelf).
                assert bottom >= top - 0.02 or not inside, inst


def test_every_room_reaches_every_other_room_through_door_gaps():
    for i in range(count_houses(bundled_houses_path())):
        world = load_procthor(index=i)
        # A cell of each room's largest free region (furniture may fence off small pockets); the geodesic
        # from the first room's must reach all of them.
        cells = []
        centres = world.cell_centres()
        for room in world.rooms:
            inside = room.contains(centres.reshape(-1, 2)).reshape(world.grid.shape) & world.navigable
            labels, n = ndimage.label(inside)
            assert n > 0, (world.name, room.id)
            largest = 1 + int(np.argmax(ndimage.sum(inside, labels, index=range(1, n + 1))))
            cells.append(np.argwhere(labels == largest)[0])
        field = world.geodesic_from_cells(np.array([cells[0]]))
        assert all(np.isfinite(field[r, c]) for r, c in cells), world.name


def test_door_leaves_a_gap_below_its_top_only():
    world = load_procthor(index=0)
    house = next(h for _, h in iter_house_lines(bundled_houses_path()))
    walls = {w["id"]: w["polygon"] for w in house["walls"]}
    for door in house["doors"]:
        poly = walls[door["wall0"]]
        p0, p1 = np.array([poly[0]["x"], poly[0]["z"]]), np.array([poly[1]["x"], poly[1]["z"]])
        s0, s1 = sorted(p["x"] for p in door["holePolygon"])
        top = max(p["y"] for p in door["holePolygon"])
        mid = p0 + (p1 - p0) / np.linalg.norm(p1 - p0) * 0.5 * (s0 + s1)
        covering = [
            b
            for w in world.instances
            if w.category == WALL
            for b in w.boxes
            if points_in_polygon(box_footprint(b), mid[None])[0]
        ]
        # Above the door: wall from exactly the door top; below it: nothing (the doorway is open).
        assert covering and all(b[2] - 0.5 * b[5] == pytest.approx(top) for b in covering), door["id"]
        assert world.is_navigable(mid), door["id"]


def _write_house(tmp_path, text: str):
    path = tmp_path / "houses.jsonl"
    path.write_text(text)
    return path


def test_malformed_line_names_file_and_line(tmp_path):
    good = gzip.open(bundled_houses_path(), "rt").readline()
    path = _write_house(tmp_path, good + "{not json\n")
    assets = bundled_houses_path().parent / "asset-database.json.gz"
    with pytest.raises(ProcthorFormatError, match=r"houses\.jsonl:2: not valid JSON"):
        load_procthor(path, 1, assets=assets)


def test_missing_field_and_unknown_asset_are_named(tmp_path):
    house = json.loads(gzip.open(bundled_houses_path(), "rt").readline())
    assets = bundled_houses_path().parent / "asset-database.json.gz"
    broken = json.loads(json.dumps(house))
    del broken["objects"][2]["position"]["x"]
    path = _write_house(tmp_path, json.dumps(broken) + "\n")
    with pytest.raises(
        ProcthorFormatError, match=r"houses\.jsonl:1 objects\[2\]\.position: missing field 'x'"
    ):
        load_procthor(path, assets=assets)
    broken = json.loads(json.dumps(house))
    broken["objects"][1]["assetId"] = "No_Such_Asset_7"
    path = _write_house(tmp_path, json.dumps(broken) + "\n")
    with pytest.raises(
        ProcthorFormatError, match=r"objects\[1\]\.assetId: unknown assetId 'No_Such_Asset_7'"
    ):
        load_procthor(path, assets=assets)
    with pytest.raises(IndexError, match="no house with index 3"):
        load_procthor(path, 3, assets=assets)


@needs_procthor
def test_yaw_sign_chairs_face_their_tables():
    """ProcTHOR turns chairs by odd angles to face round tables. With yaw = -radians(rotation.y) the
    chair's local +z (Unity forward = our box's local +y) points at the nearest table; with the opposite
    sign it points at random."""
    db = load_assets(PROCTHOR / "asset-database.json")
    ours, flipped = [], []
    for index in range(30):
        world = load_procthor(PROCTHOR / "houses_dev.jsonl.gz", index, assets=db)
        tables = [i for i in world.instances if i.category in ("DiningTable", "Desk", "CoffeeTable")]
        for chair in world.instances_of("Chair"):
            yaw = chair.box[6]
            if not tables or abs(yaw / (math.pi / 2) - round(yaw / (math.pi / 2))) < 1e-3:
                continue
            table = min(tables, key=lambda t: np.linalg.norm(t.box[:2] - chair.box[:2]))
            to_table = (table.box[:2] - chair.box[:2]) / np.linalg.norm(table.box[:2] - chair.box[:2])
            ours.append(np.dot([-math.sin(yaw), math.cos(yaw)], to_table))
            flipped.append(np.dot([math.sin(yaw), math.cos(yaw)], to_table))
    assert len(ours) >= 20
    assert np.median(ours) > 0.9 and np.percentile(ours, 10) > 0.5
    assert np.median(flipped) < 0.7


@needs_procthor
def test_door_holes_are_measured_from_the_walls_first_vertex():
    """ProcTHOR keeps floor objects out of doorways: with holes measured from the wall's first vertex
    few objects stand in them; measured from the other end, many would."""
    db = load_assets(PROCTHOR / "asset-database.json")
    in_doorway = {"first": 0, "last": 0}
    for index, (_, house) in enumerate(iter_house_lines(PROCTHOR / "houses_dev.jsonl.gz")):
        if index >= 50:
            break
        world = load_procthor(PROCTHOR / "houses_dev.jsonl.gz", index, assets=db)
        objects = [
            i for i in world.instances if not i.is_structure and i.parent is None and i.category != "Painting"
        ]
        walls = {w["id"]: w["polygon"] for w in house["walls"]}
        for door in house["doors"]:
            poly = walls[door["wall0"]]
            p0, p1 = np.array([poly[0]["x"], poly[0]["z"]]), np.array([poly[1]["x"], poly[1]["z"]])
            length = np.linalg.norm(p1 - p0)
            u = (p1 - p0) / length
            s0, s1 = sorted(p["x"] for p in door["holePolygon"])
            for key, mid in (("first", p0 + u * 0.5 * (s0 + s1)), ("last", p1 - u * 0.5 * (s0 + s1))):
                area = make_box(mid[0], mid[1], 0.5, s1 - s0, 1.2, 1.0, math.atan2(u[1], u[0]))
                in_doorway[key] += sum(footprints_overlap(area, o.box) for o in objects)
    assert in_doorway["first"] * 4 < in_doorway["last"]


def _inside_box(points: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Points (N, 3) strictly inside an oriented box (cx, cy, cz, sx, sy, sz, yaw)."""
    c, s = math.cos(box[6]), math.sin(box[6])
    d = points - box[:3]
    local = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]], axis=1)
    return np.all(np.abs(local) < 0.5 * box[3:6] - 1e-6, axis=1)


def test_paintings_hang_in_front_of_the_wall_boxes_not_inside_them():
    """ProcTHOR hangs paintings 0.5-4 cm in front of a wall plane; a 0.1 m wall box must not swallow them."""
    grid = np.stack(np.meshgrid(*[np.linspace(-0.45, 0.45, 7)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    paintings = 0
    for i in range(10):
        world = load_procthor(index=i)
        panels = np.concatenate([w.boxes for w in world.instances if w.category == WALL])
        for inst in world.instances_of("Painting"):
            box = inst.boxes[0]
            c, s = math.cos(box[6]), math.sin(box[6])
            local = grid * box[3:6]
            points = box[:3] + np.stack(
                [c * local[:, 0] - s * local[:, 1], s * local[:, 0] + c * local[:, 1], local[:, 2]], axis=1
            )
            assert not any(_inside_box(points, p).any() for p in panels), (world.name, inst.id)
            paintings += 1
    assert paintings >= 30
