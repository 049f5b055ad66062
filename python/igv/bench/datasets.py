"""The benchmark's house datasets: ProcTHOR (``.jsonl[.gz]`` houses) and Gibson (``.npz`` semantic maps).

The runner asks this module, not a loader, for worlds, episodes and the prior's settings, so that one
``igv bench --houses FILE`` works for both. The dataset is detected from the file (``detect_dataset``)
or named with ``--dataset``. What differs between them:

========== ====================================== =============================================
           ProcTHOR                               Gibson
========== ====================================== =============================================
worlds     ``procthor.load_procthor``             ``gibson.load_gibson`` (one world per floor)
targets    ``episodes.TARGET_CATEGORIES``         ``gibson_change.GIBSON_TARGET_CATEGORIES``
change     ``change.relocate`` (calibrated)       the same code with Gibson rules (``gibson_change``)
prior      rooms from the dataset (privileged)    rooms segmented from the tour's explored map
========== ====================================== =============================================
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

DATASETS = ("procthor", "gibson")
AUTO = "auto"


def detect_dataset(houses: str | None, dataset: str = AUTO) -> str:
    """The dataset of a houses file: ``dataset`` when given (checked), else from the file (an ``.npz``
    of ``*__sem_map`` arrays is Gibson; ``.jsonl``/``.jsonl.gz`` or the bundled sample is ProcTHOR)."""
    if dataset != AUTO and dataset not in DATASETS:
        raise ValueError(f"dataset must be one of {(AUTO, *DATASETS)}, got {dataset!r}")
    if houses is None:
        if dataset == "gibson":
            raise ValueError("dataset 'gibson' needs --houses (the Gibson semantic maps are not bundled)")
        return "procthor"
    from igv.sim.gibson import is_gibson_file

    path = Path(houses)
    if not path.exists():
        raise FileNotFoundError(f"houses file {path} does not exist")
    gibson = is_gibson_file(path)
    if dataset == AUTO:
        if gibson:
            return "gibson"
        if path.name.endswith((".jsonl", ".jsonl.gz")):
            return "procthor"
        raise ValueError(
            f"cannot tell the dataset of {path}: expected ProcTHOR houses (.jsonl[.gz]) or Gibson "
            "semantic maps (.npz with *__sem_map arrays); name it with --dataset"
        )
    if (dataset == "gibson") != gibson:
        kind = "a" if gibson else "not a"
        raise ValueError(f"{path} is {kind} Gibson semantic-map file, but --dataset is {dataset!r}")
    return dataset


def load_world(dataset: str, houses: str | None, name: str):
    """The house at T named ``name`` (``World.name``)."""
    if dataset == "gibson":
        from igv.sim.gibson import load_gibson_world

        if houses is None:
            raise ValueError("Gibson worlds need the semantic-map file")
        return load_gibson_world(houses, name)
    from igv.sim.procthor import load_procthor

    return load_procthor(houses, house_id=name)


def generation_worlds(dataset: str, houses: str | None, count: int, max_houses: int | None) -> list:
    """The worlds episodes are generated on. ProcTHOR: the first min(count, houses, max_houses) houses.
    Gibson: every floor (in key order) with at least one movable target instance, the first
    ``max_houses`` of them (floors without targets cannot hold an episode)."""
    import math

    if dataset == "gibson":
        from igv.sim.change import movable_instances
        from igv.sim.gibson import gibson_keys, load_gibson
        from igv.sim.gibson_change import GIBSON_TARGET_CATEGORIES

        worlds = []
        for scene, floor in gibson_keys(houses):
            world = load_gibson(houses, scene, floor)
            if any(movable_instances(world, c) for c in GIBSON_TARGET_CATEGORIES):
                worlds.append(world)
            if max_houses is not None and len(worlds) >= max_houses:
                break
        return worlds
    from igv.sim.procthor import bundled_houses_path, count_houses, load_houses

    path = houses or bundled_houses_path()
    return load_houses(path, range(int(min(count, count_houses(path), max_houses or math.inf))))


@dataclass(frozen=True)
class EpisodeOptions:
    """The dataset-specific arguments of ``episodes.generate_episodes``."""

    categories: tuple[str, ...]
    model: Any = None
    rules: Any = None

    def kwargs(self) -> dict[str, Any]:
        return {"categories": self.categories, "model": self.model, "rules": self.rules}


def episode_options(dataset: str) -> EpisodeOptions:
    if dataset == "gibson":
        from igv.sim.gibson_change import (
            GIBSON_CHANGE_MODEL,
            GIBSON_TARGET_CATEGORIES,
            gibson_placement_rules,
        )

        return EpisodeOptions(GIBSON_TARGET_CATEGORIES, GIBSON_CHANGE_MODEL, gibson_placement_rules())
    from igv.sim.episodes import TARGET_CATEGORIES

    return EpisodeOptions(TARGET_CATEGORIES)


def prior_config(dataset: str, seed: int, tour_steps: int):
    """The prior build settings. Gibson has no room labels: rooms are segmented from the free space the
    tour observed (``scene_graph.rooms``), not read from the dataset, and named from their anchors."""
    from igv.runs.prior import PriorBuildConfig, TourConfig

    rooms = "segmented" if dataset == "gibson" else "dataset"
    return PriorBuildConfig(tour=TourConfig(seed=seed, max_steps=tour_steps), rooms=rooms)
