"""What a benchmark runs: its configuration, its episodes, and the (episode, method) pair tasks.

Everything here is plain data computed from a :class:`BenchConfig` and the output folder's path; reading
and writing that folder is ``igv.bench.store``'s job, running the tasks ``igv.bench.pairs``'.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from igv.config import RunConfig

# Fields that change what a pair computes: a rerun into the same folder must agree on them.
EXPERIMENT_FIELDS = ("houses", "max_steps", "prior_seed", "prior_tour_steps", "run", "sequence_start")
SEQUENCE_STARTS = ("seeded", "last")


class BenchError(ValueError):
    """A benchmark that cannot run as asked (the message says why and what to do)."""


class BenchConfig(BaseModel):
    """The effective benchmark configuration, saved as DIR/config.json."""

    model_config = ConfigDict(extra="forbid")

    houses: str = Field(
        "bundled",
        description="ProcTHOR houses (.jsonl[.gz]), Gibson semantic maps (.npz), or 'bundled' (sample)",
    )
    dataset: str = Field("auto", description="'auto' (from the houses file), 'procthor' or 'gibson'")
    episodes_file: str | None = None
    count: list[int] = Field(default_factory=lambda: [10], description="episodes per relocation level")
    relocation: list[float] = Field(default_factory=lambda: [1.0])
    episode_seed: int = 0
    max_houses: int | None = Field(None, ge=1, description="generate episodes on the first N houses only")
    methods: list[str] = Field(default_factory=lambda: ["igv-rrt"])
    workers: int = Field(1, ge=0)
    ray_address: str | None = None
    max_steps: int = Field(500, ge=1)
    prior_seed: int = 0
    prior_tour_steps: int = Field(1500, ge=1)
    torch_threads: int = Field(1, ge=0, description="per worker; 0 = torch default (oversubscribes 2 cores)")
    run: RunConfig = Field(default_factory=RunConfig, description="agent, maps, planner, perception")
    sequence: int | None = Field(
        None, ge=1, description="searches per sequence (multi-day protocol, igv.bench.sequence); None: pairs"
    )
    sequence_start: str = Field(
        "seeded", description="where search i > 1 of a sequence starts: 'seeded' or 'last' (where i-1 ended)"
    )

    @model_validator(mode="before")
    @classmethod
    def _stored_agent_section(cls, data: Any) -> Any:
        """Runs stored before the run config had only its agent section here (``"agent": {...}``)."""
        if isinstance(data, dict) and "agent" in data and "run" not in data:
            # Those runs embedded with torch: a rerun reproduces them with the same backend.
            stored = {"agent": data["agent"], "perception": {"embedder": {"backend": "torch"}}}
            data = {k: v for k, v in data.items() if k != "agent"} | {"run": stored}
        return data

    @field_validator("sequence_start")
    @classmethod
    def _known_start(cls, value: str) -> str:
        if value not in SEQUENCE_STARTS:
            raise ValueError(f"sequence_start must be one of {SEQUENCE_STARTS}, got {value!r}")
        return value

    @field_validator("count")
    @classmethod
    def _positive_counts(cls, value: list[int]) -> list[int]:
        if not value or any(c < 1 for c in value):
            raise ValueError(f"count: episodes per relocation level must be >= 1, got {value}")
        return value

    def houses_path(self) -> str | None:
        return None if self.houses == "bundled" else self.houses

    def dataset_name(self) -> str:
        """The dataset of the houses file (``bench.datasets.detect_dataset``)."""
        from igv.bench.datasets import detect_dataset

        return detect_dataset(self.houses_path(), self.dataset)

    def experiment(self) -> dict[str, Any]:
        data = self.model_dump(mode="json")
        return {k: data[k] for k in EXPERIMENT_FIELDS}

    def episode_spec(self) -> dict[str, Any]:
        return {
            "houses": self.houses,
            "episodes_file": self.episodes_file,
            "count": self.count,
            "relocation": self.relocation,
            "episode_seed": self.episode_seed,
            "max_houses": self.max_houses,
            "sequence": self.sequence,
        }

    def embed_cache(self, out: Path) -> str | None:
        """Where workers keep their text-embedding caches: none on Ray, whose nodes share no disk."""
        return str(out / "embeddings") if self.ray_address is None else None


@dataclass(frozen=True)
class PairTask:
    """One (episode, method) pair; plain data so that it pickles for the pool and for Ray."""

    key: str
    episode: dict[str, Any]
    method: str
    houses: str | None
    prior_path: str
    max_steps: int
    run: dict[str, Any]
    seed: int
    embed_cache: str | None
    dataset: str = "procthor"


def pair_key(episode: dict[str, Any], method: str) -> str:
    """Unique across relocation levels (episode ids repeat across levels: same house, seed, index)."""
    return f"r{float(episode['relocation_level']):g}/{episode['episode_id']}/{method}"


def prior_path(out: Path, house: str, seed: int, tour_steps: int) -> Path:
    return out / "priors" / f"{house}_seed{seed}_tour{tour_steps}.json"


def make_episodes(config: BenchConfig) -> list:
    """The episodes the config asks for (``igv.sim.episodes.Episode``): its episodes file, or generated
    from the houses; BenchError when two share a pair key (their results would overwrite each other)."""
    from igv.sim.episodes import load_episodes

    if config.episodes_file is None:
        episodes = _generate(config)
    else:
        episodes = load_episodes(config.episodes_file)
        check_episode_file(config, episodes)
    keys = [pair_key(e.to_dict(), "") for e in episodes]
    if len(set(keys)) != len(keys):
        dup = next(k for k in keys if keys.count(k) > 1)
        raise BenchError(f"duplicate episode (relocation, id) {dup!r} in the episodes")
    return episodes


def check_episode_file(config: BenchConfig, episodes: list) -> None:
    """EpisodeError (naming the file, the episode and the field) when an episode of ``--episodes`` cannot
    run in the config's houses: an unknown house or target category, a start off the map or not
    navigable, relocations of another house. Checked before any pair runs (a goal that cannot be reached
    is found by the pair: that check costs a goal-distance field per episode)."""
    from igv.bench.datasets import load_world
    from igv.sim.episodes import check_episodes

    dataset = config.dataset_name()
    houses = config.houses_path()
    if dataset == "procthor":
        from igv.sim.procthor import HouseIndexError, bundled_houses_path, load_houses_by_id

        path = houses or bundled_houses_path()
        found = load_houses_by_id(path, {e.house for e in episodes})

        def world_of(name: str):
            if name not in found:
                raise HouseIndexError(f"{path} holds no house with id {name!r}")
            return found[name]
    else:

        def world_of(name: str):
            return load_world(dataset, houses, name)

    check_episodes(episodes, world_of, source=str(config.episodes_file))


def _generate(config: BenchConfig) -> list:
    from igv.sim.episodes import generate_episodes

    if config.sequence is not None:  # the multi-day protocol draws whole sequences
        from igv.bench.sequence import sequence_episodes

        return sequence_episodes(config)
    levels, worlds, options = generation_inputs(config)
    episodes = []
    for level, count in levels:
        episodes += generate_episodes(worlds, count, level, config.episode_seed, **options.kwargs())
    return episodes


def generation_inputs(config: BenchConfig) -> tuple[list[tuple[float, int]], list, Any]:
    """What episode generation draws from: (relocation level, count) pairs, the houses that can host an
    episode and the dataset's episode options; BenchError for a --count that does not match the levels
    or houses without a target category. Shared by the pair protocol and the sequences."""
    from igv.bench.datasets import episode_options, generation_worlds

    if len(config.count) not in (1, len(config.relocation)):
        raise BenchError(
            f"--count has {len(config.count)} values for {len(config.relocation)} relocation levels"
        )
    counts = config.count * len(config.relocation) if len(config.count) == 1 else config.count
    dataset = config.dataset_name()
    worlds = generation_worlds(dataset, config.houses_path(), max(counts), config.max_houses)
    if not worlds:
        raise BenchError(f"{config.houses}: no house with a target category to search for")
    return list(zip(config.relocation, counts, strict=True)), worlds, episode_options(dataset)


def make_tasks(config: BenchConfig, out: Path, episodes: list[dict[str, Any]]) -> list[PairTask]:
    """All pairs, grouped by episode (so running SRs compare methods on the same episodes)."""
    tasks = []
    dataset = config.dataset_name()
    for ep in episodes:
        for method in config.methods:
            tasks.append(
                PairTask(
                    key=pair_key(ep, method),
                    episode=ep,
                    method=method,
                    houses=config.houses_path(),
                    prior_path=str(prior_path(out, ep["house"], config.prior_seed, config.prior_tour_steps)),
                    max_steps=config.max_steps,
                    run=config.run.model_dump(mode="json"),
                    seed=int(ep.get("seed", 0)),
                    embed_cache=config.embed_cache(out),
                    dataset=dataset,
                )
            )
    return tasks


def missing_priors(config: BenchConfig, out: Path, pending: Iterable[PairTask]) -> list[tuple]:
    """The arguments of ``pairs.build_prior_task`` for each house of ``pending`` whose prior is not
    built yet, one per house."""
    houses = dict.fromkeys(t.episode["house"] for t in pending)
    needed = []
    dataset = config.dataset_name()
    for house in houses:
        path = prior_path(out, house, config.prior_seed, config.prior_tour_steps)
        if not path.exists():
            needed.append(
                (
                    config.houses_path(),
                    house,
                    str(path),
                    config.prior_seed,
                    config.prior_tour_steps,
                    dataset,
                    config.embed_cache(out),
                )
            )
    return needed
