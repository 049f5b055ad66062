"""Simulator speed: camera frames/s in a 6-room house and geodesic distance on a 400 x 400 grid.

The camera goal (issue 3) is >= 300 frames/s at 160 x 120 on one core. The reference measured in the same
run is the same C++ renderer with its acceleration grid disabled (every box tested per pixel), so the
printed ratio is the grid's speed-up. Houses: a seeded synthetic 6-room house (walls with doors, furniture,
small objects on furniture) and, when the data and H3's loader are present, the real ProcTHOR house with the
most rooms among the first dev houses.

    .venv/bin/python benchmarks/bench_sim.py --json outputs/bench/bench_sim.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
from pathlib import Path

import numpy as np

from igv import native_core
from igv.core.observation import CameraConfig
from igv.mapping.geodesic import geodesic_distance

sim = native_core().sim
REPO = Path(__file__).resolve().parents[1]
WALL_HEIGHT, WALL_THICKNESS, DOOR_WIDTH, DOOR_HEIGHT = 2.6, 0.1, 0.9, 2.1


def _wall_with_door(x0: float, y0: float, x1: float, y1: float, door: bool) -> list[list[float]]:
    """Boxes of one straight wall segment; with a door: left part, right part and the lintel above."""
    length = math.hypot(x1 - x0, y1 - y0)
    yaw = math.atan2(y1 - y0, x1 - x0)
    ux, uy = (x1 - x0) / length, (y1 - y0) / length

    def piece(s0: float, s1: float, z0: float, z1: float) -> list[float]:
        mid = 0.5 * (s0 + s1)
        return [x0 + ux * mid, y0 + uy * mid, 0.5 * (z0 + z1), s1 - s0, WALL_THICKNESS, z1 - z0, yaw]

    if not door:
        return [piece(0.0, length, 0.0, WALL_HEIGHT)]
    a, b = 0.5 * (length - DOOR_WIDTH), 0.5 * (length + DOOR_WIDTH)
    return [
        piece(0.0, a, 0.0, WALL_HEIGHT),
        piece(b, length, 0.0, WALL_HEIGHT),
        piece(a, b, DOOR_HEIGHT, WALL_HEIGHT),
    ]


def synthetic_house(seed: int = 0, rooms_x: int = 3, rooms_y: int = 2, room: float = 4.0):
    """A seeded grid of rooms: floor, outer walls, inner walls with doors, furniture and small objects."""
    rng = np.random.default_rng(seed)
    size_x, size_y = rooms_x * room, rooms_y * room
    boxes: list[list[float]] = [[0.5 * size_x, 0.5 * size_y, -0.05, size_x, size_y, 0.1, 0.0]]  # floor
    categories = [0]
    for x0, y0, x1, y1 in [
        (0, 0, size_x, 0),
        (0, size_y, size_x, size_y),
        (0, 0, 0, size_y),
        (size_x, 0, size_x, size_y),
    ]:
        walls = _wall_with_door(x0, y0, x1, y1, door=False)
        boxes += walls
        categories += [1] * len(walls)
    for i in range(1, rooms_x):  # inner walls between rooms, one door per room side
        for j in range(rooms_y):
            walls = _wall_with_door(i * room, j * room, i * room, (j + 1) * room, door=True)
            boxes += walls
            categories += [1] * len(walls)
    for j in range(1, rooms_y):
        for i in range(rooms_x):
            walls = _wall_with_door(i * room, j * room, (i + 1) * room, j * room, door=True)
            boxes += walls
            categories += [1] * len(walls)
    for i in range(rooms_x):
        for j in range(rooms_y):
            for _ in range(7):  # furniture against the walls or free-standing
                sx, sy, sz = rng.uniform(0.4, 1.8), rng.uniform(0.4, 1.0), rng.uniform(0.4, 2.0)
                cx = i * room + rng.uniform(0.6, room - 0.6)
                cy = j * room + rng.uniform(0.6, room - 0.6)
                yaw = rng.choice([0.0, 0.5 * math.pi]) + rng.normal(0.0, 0.1)
                boxes.append([cx, cy, 0.5 * sz, sx, sy, sz, yaw])
                categories.append(int(rng.integers(2, 12)))
                for _ in range(int(rng.integers(2, 5))):  # small objects on its top
                    s = rng.uniform(0.08, 0.35, size=3)
                    ox, oy = rng.uniform(-0.3, 0.3, size=2) * [sx, sy]
                    c, sn = math.cos(yaw), math.sin(yaw)
                    boxes.append(
                        [
                            cx + c * ox - sn * oy,
                            cy + sn * ox + c * oy,
                            sz + 0.5 * s[2],
                            *s,
                            rng.uniform(-math.pi, math.pi),
                        ]
                    )
                    categories.append(int(rng.integers(12, 40)))
    boxes_arr = np.asarray(boxes, dtype=np.float64)
    return boxes_arr, np.arange(len(boxes_arr), dtype=np.int32), np.asarray(categories, dtype=np.int32)


def procthor_house(max_index: int = 200):
    """The dev house with the most rooms, then objects, among the first ``max_index`` (ProcTHOR houses here
    have 2-3 rooms), or None without the data or H3's loader."""
    data = Path(os.environ.get("IGV_SHARED_DATA", REPO.parent / "shared" / "data")) / "procthor"
    houses = data / "houses_dev.jsonl.gz"
    try:
        from igv.sim.procthor import iter_house_lines, load_procthor
    except ImportError:
        return None
    if not houses.exists():
        return None
    sizes = []  # (rooms, top-level objects) per house; the data holds 2-3 room houses only
    for _, house in iter_house_lines(houses):
        sizes.append((len(house.get("rooms", [])), len(house.get("objects", []))))
        if len(sizes) == max_index:
            break
    index = max(range(len(sizes)), key=lambda i: sizes[i])
    world = load_procthor(houses, index)
    return f"procthor dev #{index} ({len(world.rooms)} rooms)", *world.box_arrays()


def free_camera_poses(world, boxes: np.ndarray, count: int, height: float, seed: int) -> np.ndarray:
    """Seeded camera poses inside the house footprint, outside every box, looking level."""
    rng = np.random.default_rng(seed)
    lo, hi = boxes[:, :2].min(axis=0), boxes[:, :2].max(axis=0)
    poses = []
    while len(poses) < count:
        p = np.array([*rng.uniform(lo, hi), height])
        t, _ = world.raycast(p[None], np.array([[0.0, 0.0, 1.0]]), 1e-3)
        if not t[0] == 0.0:  # t = 0: the point is inside a box
            poses.append([*p, rng.uniform(-math.pi, math.pi), 0.0])
    return np.asarray(poses)


def time_frames(world, poses: np.ndarray, cfg: CameraConfig, accelerated: bool) -> float:
    """Frames per second rendering the poses once each into preallocated buffers."""
    depth = np.empty((cfg.height, cfg.width), np.float32)
    inst, cat = np.empty_like(depth, dtype=np.int32), np.empty_like(depth, dtype=np.int32)
    start = time.perf_counter()
    for pose in poses:
        world.render_into(
            pose, cfg.hfov, cfg.min_depth, cfg.max_depth, depth, inst, cat, accelerated=accelerated
        )
    return len(poses) / (time.perf_counter() - start)


def bench_camera(name: str, boxes, inst, cat, frames: int, reference_frames: int, pitch: float) -> dict:
    """Level poses (pitch 0, the robot's camera) take the renderer's column fast path; pitched ones the
    general per-pixel grid traversal. Both are compared with the brute-force renderer on the same poses."""
    cfg = CameraConfig()
    world = sim.BoxWorld(boxes, inst, cat)
    poses = free_camera_poses(world, boxes, frames, cfg.mount_height, seed=1)
    poses[:, 4] = pitch
    time_frames(world, poses[:20], cfg, True)  # warm-up
    fast = time_frames(world, poses, cfg, True)
    slow = time_frames(world, poses[:reference_frames], cfg, False)
    return {
        "house": name,
        "pitch": pitch,
        "boxes": int(len(boxes)),
        "resolution": f"{cfg.width}x{cfg.height}",
        "grid_cell_m": round(world.cell_size, 3),
        "fps": round(fast, 1),
        "fps_brute_force": round(slow, 1),
        "speedup": round(fast / slow, 1),
        "target_fps": 300,
        "meets_target": bool(fast >= 300),
    }


def bench_geodesic(repeats: int) -> dict:
    """400 x 400 cells (20 m at 0.05 m): open space and a seeded maze of wall segments."""
    rng = np.random.default_rng(2)
    free = np.ones((400, 400), dtype=bool)
    for _ in range(40):
        r, c = rng.integers(0, 400, size=2)
        if rng.random() < 0.5:
            free[r : r + 3, max(c - 60, 0) : c + 60] = False
        else:
            free[max(r - 60, 0) : r + 60, c : c + 3] = False
    free[200, 200] = True
    out = {}
    for name, grid in (("open", np.ones_like(free)), ("walls", free)):
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            geodesic_distance(grid, [[200, 200]], 0.05)
            times.append(time.perf_counter() - start)
        out[f"geodesic_400x400_{name}_ms"] = round(1e3 * min(times), 1)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, default=None, help="write the results here")
    parser.add_argument("--frames", type=int, default=600)
    parser.add_argument("--reference-frames", type=int, default=20)
    args = parser.parse_args()

    houses = [("synthetic 6-room house (seed 0)", *synthetic_house(seed=0))]
    real = procthor_house()
    if real is not None:
        houses.append(real)
    camera = [
        bench_camera(*h, frames=args.frames, reference_frames=args.reference_frames, pitch=pitch)
        for h in houses
        for pitch in (0.0, -0.3)
    ]
    geodesic = bench_geodesic(repeats=3)

    print(f"{'house':42s} {'pitch':>5s} {'boxes':>5s} {'fps':>8s} {'brute fps':>10s} {'speed-up':>8s}")
    for r in camera:
        target = "met" if r["meets_target"] else "NOT met"
        print(
            f"{r['house']:42s} {r['pitch']:5.1f} {r['boxes']:5d} {r['fps']:8.1f} {r['fps_brute_force']:10.1f}"
            f" {r['speedup']:7.1f}x  (target >= 300 fps: {target})"
        )
    for k, v in geodesic.items():
        print(f"{k}: {v} ms")
    result = {
        "camera": camera,
        "geodesic": geodesic,
        "machine": platform.processor() or platform.machine(),
        "threads": 1,
    }
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
