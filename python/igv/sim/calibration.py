"""Statistics of how objects move between two points in time, from the AI2-THOR rearrangement episodes.

Each episode lists ~12 pickupable objects with a starting and a target pose; an object moved when its
position differs by more than ``MOVE_TOLERANCE`` (unmoved ones jitter by ~1e-5 m). The change model
(``change.py``) uses: how many objects move per room, which categories move (per-category move rate),
how far (2D) and whether they change receptacle (a height change above ``RECEPTACLE_DZ``). iTHOR scenes
are single rooms, so the data cannot say how often objects leave their room: that rate is a parameter
of the change model, not a calibrated value. ``igv sim calibrate`` recomputes everything.
"""

from __future__ import annotations

import gzip
import json
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

MOVE_TOLERANCE = 0.05  # metres
RECEPTACLE_DZ = 0.10  # metres of height change that means "put on another surface"


def _category(name: str) -> str:
    return name.split("_")[0]


def rearrangement_statistics(paths: list[Path]) -> dict[str, Any]:
    """Move statistics pooled over rearrangement JSON(.gz) files ({scene: [episode, ...]})."""
    moved_per_episode: list[int] = []
    listed_per_episode: list[int] = []
    distances: list[float] = []
    dz: list[float] = []
    moved = Counter()
    listed = Counter()
    for path in paths:
        opener = gzip.open if path.suffix == ".gz" else open
        with opener(path, "rt", encoding="utf-8") as f:
            data = json.load(f)
        for scene, episodes in data.items():
            for k, episode in enumerate(episodes):
                where = f"{path}: {scene}[{k}]"
                try:
                    target = {p["name"]: p["position"] for p in episode["target_poses"]}
                    count = 0
                    for pose in episode["starting_poses"]:
                        cat = _category(pose["name"])
                        listed[cat] += 1
                        a = np.array([pose["position"][c] for c in "xyz"])
                        b = np.array([target[pose["name"]][c] for c in "xyz"])
                        if np.linalg.norm(a - b) > MOVE_TOLERANCE:
                            count += 1
                            moved[cat] += 1
                            distances.append(float(np.hypot(a[0] - b[0], a[2] - b[2])))
                            dz.append(float(abs(a[1] - b[1])))
                except (KeyError, TypeError) as exc:
                    raise ValueError(f"{where}: malformed episode ({exc!r})") from exc
                moved_per_episode.append(count)
                listed_per_episode.append(len(episode["starting_poses"]))
    if not moved_per_episode:
        raise ValueError(f"no rearrangement episodes in {[str(p) for p in paths]}")
    hist = np.bincount(moved_per_episode)
    dist = np.array(distances)
    return {
        "files": [p.name for p in paths],
        "episodes": len(moved_per_episode),
        "listed_per_episode_mean": float(np.mean(listed_per_episode)),
        "moved_per_episode_mean": float(np.mean(moved_per_episode)),
        "moved_per_episode_histogram": (hist / hist.sum()).round(4).tolist(),
        "moved_fraction_of_listed": float(np.sum(moved_per_episode) / np.sum(listed_per_episode)),
        "move_distance_m": {
            "mean": float(dist.mean()),
            **{f"p{q}": float(np.percentile(dist, q)) for q in (10, 25, 50, 75, 90)},
        },
        "changes_receptacle_fraction": float(np.mean(np.array(dz) > RECEPTACLE_DZ)),
        "category_move_rate": {c: round(moved[c] / listed[c], 4) for c in sorted(listed) if listed[c] >= 20},
        "category_move_count": dict(moved.most_common()),
    }
