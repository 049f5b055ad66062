"""What a simulated frame shows, and the seeded noise of the simulated perception backends.

The simulator's scorers and detector read the ground-truth instance / category layers of an
:class:`~igv.sim.observation.Observation` and the world's room polygons. Their noise is drawn from
generators keyed by the seed and the frame, either its pose and step (:func:`frame_rng`: the detector and
oracle, whose draws differ from frame to frame) or its visible content (:func:`content_rng`: the captioner,
which describes the same view the same way). Either way, scoring the same frame twice gives the same answer
(so a single-prompt and a multi-prompt query see the same caption).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from igv.knowledge.categories import normalise_category
from igv.sim.observation import SimObservation
from igv.sim.world import STRUCTURE_CATEGORIES, World


def frame_rng(seed: int, salt: str, obs: SimObservation) -> np.random.Generator:
    """Generator determined by the seed, a per-backend salt and the frame (step and camera pose)."""
    digest = hashlib.blake2b(digest_size=8)
    digest.update(salt.encode())
    digest.update(np.int64(obs.step).tobytes())
    digest.update(np.ascontiguousarray(obs.camera, dtype=np.float64).round(6).tobytes())
    return np.random.default_rng([int(seed) & 0xFFFFFFFF, int.from_bytes(digest.digest(), "little")])


def content_rng(seed: int, salt: str, content: list[str]) -> np.random.Generator:
    """Generator determined by the seed, a salt and a description of the frame's content."""
    digest = hashlib.blake2b(digest_size=8)
    digest.update(salt.encode())
    digest.update("\x1f".join(content).encode())
    return np.random.default_rng([int(seed) & 0xFFFFFFFF, int.from_bytes(digest.digest(), "little")])


@dataclass(frozen=True)
class VisibleInstance:
    """One instance seen in a frame: id, dataset category, pixel count and median depth (m, NaN if none)."""

    instance_id: int
    category: str
    pixels: int
    distance: float


def visible_instances(
    obs: SimObservation, world: World, include_structure: bool = False
) -> list[VisibleInstance]:
    """Instances with at least one pixel in the frame, largest first (ties by id).

    Categories come from the category layer (an index into ``world.categories``), so a world whose
    objects were relocated still names them correctly.
    """
    ids, category_ids, counts, medians = obs.instance_table
    result = []
    for iid, cid, count, distance in zip(
        ids.tolist(), category_ids.tolist(), counts.tolist(), medians.tolist(), strict=True
    ):
        if not 0 <= cid < len(world.categories):
            raise ValueError(
                f"obs.category id {cid} is outside world.categories (0..{len(world.categories) - 1})"
            )
        category = world.categories[cid]
        if not include_structure and category in STRUCTURE_CATEGORIES:
            continue
        result.append(VisibleInstance(iid, category, count, distance))
    result.sort(key=lambda v: (-v.pixels, v.instance_id))
    return result


def room_type_at_camera(obs: SimObservation, world: World) -> str | None:
    """Natural-language type of the room holding the camera ("living room"), None outside every room."""
    room_id = world.room_at(np.asarray(obs.camera, dtype=np.float64)[:2])
    return None if room_id is None else normalise_category(world.room(room_id).room_type)


def category_matches(category: str, target: str) -> bool:
    """Whether a dataset category names the target ("HousePlant" matches "house plant" and "HousePlant")."""
    return normalise_category(category) == normalise_category(target)
