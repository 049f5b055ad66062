"""Simulator speed: camera frames/s on ProcTHOR houses (level and pitched at -0.3 rad) and geodesic distance.

The camera goal (issues 3 and 17) is >= 300 frames/s at 160 x 120 on one core, level and pitched at
-0.3 rad, on the ProcTHOR houses. Every frame is timed (wall and thread CPU); a house's figure is the
median frame, with p10-p90. The reference measured in the same run is the same C++ renderer with its
acceleration disabled (every box tested per pixel) on the first frames of the same poses, so the printed
ratio is the acceleration's speed-up; those frames are also compared pixel for pixel (they must be
identical). Houses: a seeded synthetic 6-room house and, when the data is present, the first --houses
ProcTHOR dev houses plus the one with the most rooms among the first 200. --quick: 2 ProcTHOR houses, fewer
frames (a check, not a measurement).

    .venv/bin/python benchmarks/bench_sim.py --json benchmarks/results/bench_sim.json
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from igv import native_core
from igv.core.observation import CameraConfig
from igv.mapping.geodesic import geodesic_distance

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _emit import command_line, emit, machine, readme_row, spread  # noqa: E402

sim = native_core().sim
REPO = Path(__file__).resolve().parents[1]
TARGET_FPS = 300
PITCHES = (0.0, -0.3)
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


def procthor_houses(first: int, max_index: int = 200) -> list[tuple]:
    """(name, boxes, instance ids, category ids) of the first ``first`` dev houses and of the one with the
    most rooms, then objects, among the first ``max_index``; [] without the data."""
    data = Path(os.environ.get("IGV_SHARED_DATA", REPO.parent / "shared" / "data")) / "procthor"
    houses = data / "houses_dev.jsonl.gz"
    try:
        from igv.sim.procthor import iter_house_lines, load_procthor
    except ImportError:
        return []
    if not houses.exists():
        return []
    sizes = []  # (rooms, top-level objects) per house; the data holds 2-3 room houses only
    for _, house in iter_house_lines(houses):
        sizes.append((len(house.get("rooms", [])), len(house.get("objects", []))))
        if len(sizes) == max_index:
            break
    largest = max(range(len(sizes)), key=lambda i: sizes[i])
    out = []
    for index in [*range(min(first, len(sizes))), largest] if largest >= first else range(first):
        world = load_procthor(houses, index)
        out.append((f"procthor dev #{index} ({len(world.rooms)} rooms)", *world.box_arrays()))
    return out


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


def time_frames(world, poses: np.ndarray, cfg: CameraConfig, accelerated: bool) -> tuple[list, list, list]:
    """Per-frame wall and thread-CPU seconds rendering each pose into preallocated buffers, and the
    instance images of the first 20 frames (for the comparison with the reference)."""
    depth = np.empty((cfg.height, cfg.width), np.float32)
    inst, cat = np.empty_like(depth, dtype=np.int32), np.empty_like(depth, dtype=np.int32)
    wall, cpu, images = [], [], []
    for pose in poses:
        t0, c0 = time.perf_counter(), time.thread_time()
        world.render_into(
            pose, cfg.hfov, cfg.min_depth, cfg.max_depth, depth, inst, cat, accelerated=accelerated
        )
        wall.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
        if len(images) < 20:
            images.append((depth.copy(), inst.copy()))
    return wall, cpu, images


def bench_camera(name: str, boxes, inst, cat, frames: int, reference_frames: int, pitch: float) -> dict:
    """Level poses (pitch 0, the robot's camera) take the renderer's column path, pitched ones its
    direction bins (box_world.hpp). Both are compared with the brute-force renderer on the same poses."""
    cfg = CameraConfig()
    world = sim.BoxWorld(boxes, inst, cat)
    poses = free_camera_poses(world, boxes, frames, cfg.mount_height, seed=1)
    poses[:, 4] = pitch
    time_frames(world, poses[:20], cfg, True)  # warm-up
    wall, cpu, fast_images = time_frames(world, poses, cfg, True)
    ref_wall, ref_cpu, ref_images = time_frames(world, poses[:reference_frames], cfg, False)
    identical = all(
        np.array_equal(a[1], b[1]) and np.array_equal(a[0], b[0], equal_nan=True)
        for a, b in zip(fast_images, ref_images, strict=False)
    )
    frame_ms = spread([1e3 * t for t in wall])
    cpu_ms = spread([1e3 * t for t in cpu])
    ref_cpu_ms = spread([1e3 * t for t in ref_cpu])
    return {
        "house": name,
        "pitch": pitch,
        "boxes": int(len(boxes)),
        "resolution": f"{cfg.width}x{cfg.height}",
        "frames": len(poses),
        "frame_ms": frame_ms,
        "frame_cpu_ms": cpu_ms,
        "fps": 1e3 / frame_ms["median"],
        "fps_cpu": 1e3 / cpu_ms["median"],
        "fps_brute_force_cpu": 1e3 / ref_cpu_ms["median"],
        "brute_force_frames": len(ref_wall),
        "speedup_cpu": ref_cpu_ms["median"] / cpu_ms["median"],
        "identical_to_brute_force": bool(identical),
        "target_fps": TARGET_FPS,
        "meets_target": bool(1e3 / frame_ms["median"] >= TARGET_FPS),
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
        out[f"geodesic_400x400_{name}_ms"] = round(1e3 * statistics.median(times), 1)  # median of repeats
    return out


def camera_rows(camera: list[dict]) -> list[dict]:
    """README rows: per pitch, the ProcTHOR houses' median-frame fps (the worst and best house as spread)."""
    rows = []
    for pitch in PITCHES:
        runs = [r for r in camera if r["pitch"] == pitch and r["house"].startswith("procthor")]
        if not runs:
            continue
        fps = [r["fps"] for r in runs]
        brute = statistics.median(r["fps_brute_force_cpu"] for r in runs)
        rows.append(
            readme_row(
                f"camera 160x120, {'level' if pitch == 0 else f'pitched {pitch:g} rad'}, "
                f"{len(runs)} ProcTHOR houses (median house; range over houses)",
                statistics.median(fps),
                "frames/s",
                low=min(fps),
                high=max(fps),
                cpu=statistics.median(r["fps_cpu"] for r in runs),
                reference=f"faster than testing every box per pixel ({brute:.0f} frames/CPU-s)",
                ratio=statistics.median(r["speedup_cpu"] for r in runs),
                target=f">= {TARGET_FPS} frames/s in every house",
                met=min(fps) >= TARGET_FPS,
            )
        )
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, default=None, help="write the results here")
    parser.add_argument("--quick", action="store_true", help="a short check run (not for the README)")
    parser.add_argument("--frames", type=int, default=None, help="timed frames per house and pitch (300)")
    parser.add_argument("--reference-frames", type=int, default=None, help="brute-force frames (20)")
    parser.add_argument("--houses", type=int, default=None, help="first ProcTHOR dev houses (8)")
    args = parser.parse_args()
    frames = args.frames or (60 if args.quick else 300)
    reference_frames = args.reference_frames or (5 if args.quick else 20)
    houses = [("synthetic 6-room house (seed 0)", *synthetic_house(seed=0))]
    houses += procthor_houses(args.houses or (2 if args.quick else 8))
    camera = [
        bench_camera(*h, frames=frames, reference_frames=reference_frames, pitch=pitch)
        for h in houses
        for pitch in PITCHES
    ]
    geodesic = bench_geodesic(repeats=3)

    print(
        f"{'house':34s} {'pitch':>5s} {'boxes':>5s} {'fps':>7s} {'[p10':>6s} {'p90]':>6s} {'CPU fps':>8s}"
        f" {'brute':>6s} {'speed-up':>8s}"
    )
    for r in camera:
        target = "met" if r["meets_target"] else "NOT met"
        lo, hi = 1e3 / r["frame_ms"]["p90"], 1e3 / r["frame_ms"]["p10"]
        same = "" if r["identical_to_brute_force"] else "  DIFFERS FROM BRUTE FORCE"
        print(
            f"{r['house']:34s} {r['pitch']:5.1f} {r['boxes']:5d} {r['fps']:7.0f} {lo:6.0f} {hi:6.0f}"
            f" {r['fps_cpu']:8.0f} {r['fps_brute_force_cpu']:6.0f} {r['speedup_cpu']:7.1f}x  "
            f"(>= {TARGET_FPS}: {target}){same}"
        )
    for k, v in geodesic.items():
        print(f"{k}: {v} ms")
    result = {
        "benchmark": "bench_sim",
        "command": command_line(sys.argv),
        "quick": args.quick,
        "machine": machine(),
        "threads": 1,
        "camera": camera,
        "geodesic": geodesic,
        "readme": camera_rows(camera),
    }
    emit(result, args.json, quiet=True)
    return 0 if all(r["identical_to_brute_force"] for r in camera) else 1


if __name__ == "__main__":
    sys.exit(main())
