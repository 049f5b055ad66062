"""One search episode end to end: the house at T and t, the prior, perception, the agent, the metrics.

``run_search`` is what ``igv search`` and ``make demo`` call. The prior (scene graph of time T) is
built by a prior exploration of the house as loaded (``igv.runs.prior.build_prior``) and cached as
JSON next to the results, so a rerun with the same house and seed reuses it. The agent, its planner and
its backends come from one :class:`~igv.config.RunConfig`, saved whole in ``config.json``.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from igv.config import RunConfig
from igv.core.observation import CameraConfig
from igv.planning.agent import IGVAgent
from igv.runs.agent import agent_from_prior, grid_covering

# The bundled default of `igv demo` / `make demo`: one episode at full relocation (the prior is stale).
DEMO_EPISODE = {"index": 0, "target": "Book", "relocation": 1.0, "seed": 0}


@dataclass
class SearchSetup:
    world_T: object
    world_t: object
    episode: object
    camera: CameraConfig


def make_setup(houses: str | None, index: int, target: str, relocation: float, seed: int) -> SearchSetup:
    """The house at T, one episode for ``target`` at time t (seeded relocation), and the camera."""
    from igv.sim.episodes import EpisodeError, apply_relocations, generate_episodes
    from igv.sim.procthor import load_procthor

    world_T = load_procthor(houses, index=index)
    camera = CameraConfig()
    present = [c for c in world_T.present_categories() if c.lower() == target.replace(" ", "").lower()]
    if not present:
        raise EpisodeError(
            f"house {world_T.name!r} has no {target!r}; present categories: {world_T.present_categories()}"
        )
    (episode,) = generate_episodes([world_T], 1, relocation, seed, categories=present, camera=camera)
    world_t = apply_relocations(world_T, episode.relocations)
    return SearchSetup(world_T, world_t, episode, camera)


def load_or_build_prior(setup: SearchSetup, cache: Path, seed: int, progress: bool = False):
    """The scene graph of time T: built by a prior exploration, cached at ``cache``."""
    from igv.scene_graph.graph import SceneGraph

    if cache.exists():
        return SceneGraph.load(cache)
    # Imported only to build: the builder pulls in scipy and the tour (~1 s of start-up on a cached run).
    from igv.runs.prior import PriorBuildConfig, build_prior
    from igv.sim.tour import TourConfig

    config = PriorBuildConfig(tour=TourConfig(seed=seed))
    graph, _ = build_prior(setup.world_T, config, progress=progress)
    cache.parent.mkdir(parents=True, exist_ok=True)
    graph.save(cache)
    return graph


def load_prior(path: Path, prior_transform: tuple[float, float, float] | None = None):
    """A scene-graph file validated on load (``docs/scene_graph.md``), moved by ``prior_transform``."""
    from igv.scene_graph.graph import SceneGraph

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"prior scene graph {path} does not exist")
    return apply_prior_transform(SceneGraph.load(path), prior_transform)


def apply_prior_transform(graph, prior_transform: tuple[float, float, float] | None):
    """``graph`` in the current map frame: moved by (x, y, yaw) when given (``SceneGraph.transformed``)."""
    if prior_transform is None:
        return graph
    return graph.transformed(*prior_transform)


def agent_grid(world_T, resolution: float, margin: float):
    """The robot's map grid: the prior map's extent (it has been in this house before) plus a margin."""
    return grid_covering(world_T.bounds(), resolution, margin)


def build_agent(
    setup: SearchSetup, graph, config: RunConfig, embedder=None, policy=None, updates_prior: bool = False
) -> IGVAgent:
    """The agent of ``config`` for the episode's target, its backends built from ``config.perception``
    (the simulator's read ``setup.world_t``).

    ``policy``: the exploration decision (default IGV-RRT with ``config.planner``); the benchmark passes
    its baselines here. ``updates_prior``: the search's evidence will update ``graph``, so the agent
    surveys the anchor vocabulary when ``perception.survey.enabled`` is ``auto`` (docs/lifelong.md)."""
    from igv.runs.backends import make_backends, make_embedder, make_survey

    embedder = embedder or make_embedder(config.perception.embedder)
    target = setup.episode.object_category
    perception = config.perception
    scorer, detector = make_backends(
        perception, target=target, camera=setup.camera, embedder=embedder, world_t=setup.world_t
    )
    survey = None
    if perception.survey.active(updates_prior):
        survey = make_survey(
            perception.survey,
            perception.detector,
            detector,
            target=target,
            graph=graph,
            camera=setup.camera,
            world_t=setup.world_t,
        )
    return agent_from_prior(
        target=target,
        graph=graph,
        grid=agent_grid(setup.world_T, config.maps.map_resolution, config.maps.map_margin),
        embedder=embedder,
        scorer=scorer,
        detector=detector,
        camera=setup.camera,
        config=config,
        policy=policy,
        survey=survey,
    )


def run_episode(
    setup: SearchSetup,
    agent: IGVAgent,
    progress: bool = False,
    max_steps: int = 500,
    on_step=None,
    cpu_origin: float = 0.0,
) -> dict:
    """Runs the episode to STOP or the step budget; returns the metrics dict (env + planner latency).

    ``on_step(step, obs, agent, action)``, when given, is called after the agent acted on each frame
    (e.g. ``RerunLogger.log_step``). ``startup_cpu_s`` is the process CPU time from ``cpu_origin`` to the
    first step: 0 counts from the process start (``igv search``: imports, prior, agent); a benchmark worker,
    which runs many pairs in one process, passes ``time.process_time()`` at the start of the pair."""
    from tqdm import tqdm

    from igv.sim.env import make_env

    env = make_env(setup.world_T, setup.world_t, setup.episode, camera=setup.camera, max_steps=max_steps)
    obs = env.reset()
    agent.reset()
    # CPU seconds of this process up to the first step (imports, prior, agent): start-up, load-free.
    startup_cpu = time.process_time() - cpu_origin
    start = time.perf_counter()
    info: dict = {}
    with tqdm(total=env.max_steps, desc="search", disable=not progress, leave=False) as bar:
        done = False
        while not done:
            action = agent.act(obs)
            if on_step is not None:
                on_step(obs.step, obs, agent, action)
            obs, done, info = env.step(action)
            bar.update(1)
    wall = time.perf_counter() - start
    metrics = dict(info["metrics"])
    metrics["wall_s"] = round(wall, 3)
    metrics["startup_cpu_s"] = round(startup_cpu, 3)
    metrics["planner_latency_ms"] = _percentiles(
        [t.planning_ms for t in agent.trace.timings if t.planning_ms > 0]
    )
    # Mean per step (stages that run only on some steps, like planning, count 0 elsewhere).
    metrics["step_breakdown_ms"] = {
        stage: round(float(np.mean([getattr(t, stage) for t in agent.trace.timings])), 3)
        for stage in ("perception_ms", "mapping_ms", "planning_ms", "control_ms", "survey_ms")
    }
    metrics["absences"] = len(agent.trace.absences)
    if agent.survey is not None:
        metrics["survey"] = survey_summary(agent)
    metrics["blacklisted_goals"] = len(agent.goals.blacklist)
    metrics["trajectory"] = np.asarray(env.positions).round(3).tolist()
    return metrics


def survey_summary(agent: IGVAgent) -> dict:
    """What the agent's survey did: its vocabulary size, steps surveyed, detections, seconds in total."""
    trace = agent.trace
    return {
        "categories": len(agent.survey.categories),
        "every": agent.survey.every,
        "steps": len(trace.survey_steps),
        "detections": len(trace.survey_detections),
        "seconds": round(sum(t.survey_ms for t in trace.timings) / 1e3, 3),
    }


def native_planner_settings(agent: IGVAgent) -> dict | None:
    """What the native planner actually runs with (read back from C++), or None for a baseline policy."""
    from igv.planning.planner_config import PlannerConfig

    planner = getattr(agent.policy, "planner", None)
    return None if planner is None else PlannerConfig.from_native(planner.config).model_dump(mode="json")


def _percentiles(values: list[float]) -> dict[str, float]:
    if not values:
        return {"p50": 0.0, "p90": 0.0, "p99": 0.0, "max": 0.0}
    v = np.asarray(values)
    return {k: round(float(np.percentile(v, q)), 3) for k, q in (("p50", 50), ("p90", 90), ("p99", 99))} | {
        "max": round(float(v.max()), 3)
    }


def save_evidence(agent, graph, out: Path, house: str, search_time: float | None, update_prior: Path | None):
    """The search's evidence (``evidence_from_agent``) saved as ``out/evidence.npz``; with ``update_prior``
    the graph updated by it is written there too. Returns the evidence."""
    from igv.scene_graph.update import EVIDENCE_FILE, evidence_from_agent, next_search_time, update_graph

    time_ = next_search_time(graph) if search_time is None else float(search_time)
    evidence = evidence_from_agent(agent, time=time_, source=str(out), house=house)
    evidence.save(out / EVIDENCE_FILE)
    if update_prior is not None:
        update_graph(graph, evidence).save(update_prior)
    return evidence


def run_search(
    houses: str | None,
    index: int,
    target: str,
    relocation: float,
    seed: int,
    out: Path,
    config: RunConfig | None = None,
    progress: bool = True,
    max_steps: int = 500,
    on_step=None,
    setup: SearchSetup | None = None,
    prior: Path | None = None,
    prior_transform: tuple[float, float, float] | None = None,
    update_prior: Path | None = None,
    search_time: float | None = None,
) -> dict:
    """Builds or loads the prior, runs one episode; writes metrics.json, config.json, episode.png and the
    search's evidence (evidence.npz, ``igv.scene_graph.update``; ``igv prior update`` reads it).

    ``on_step``: per-step hook passed to :func:`run_episode` (``igv search --rerun`` logs with it);
    ``setup``: the episode of these arguments when the caller already made it (``make_setup``);
    ``prior``: a scene-graph file to use instead of building the prior (e.g. one built from a bag);
    ``prior_transform``: (x, y, yaw) from the prior's map frame into the episode's
    (``SceneGraph.transformed``), applied to the loaded graph before the IGM is built;
    ``update_prior``: also write the prior updated by this search's evidence there (docs/lifelong.md; with a
    prior transform the updated graph is in the episode's map frame, the transform kept in its metadata);
    the agent then surveys the anchor vocabulary unless ``perception.survey.enabled`` is false;
    ``search_time``: the evidence's time (default: ``next_search_time`` of the prior, a sequence index)."""
    from igv.viz.episode_figure import episode_figure

    out = Path(out)
    config = config or RunConfig()
    # Bad input fails here, before anything is written.
    setup = setup or make_setup(houses, index, target, relocation, seed)
    given = load_prior(prior, prior_transform) if prior is not None else None
    out.mkdir(parents=True, exist_ok=True)
    if given is not None:
        graph = given
    else:
        cache = out / f"prior_{setup.world_T.name}_seed{seed}.json"
        graph = apply_prior_transform(load_or_build_prior(setup, cache, seed, progress), prior_transform)
    agent = build_agent(setup, graph, config, updates_prior=update_prior is not None)
    metrics = run_episode(setup, agent, progress=progress, max_steps=max_steps, on_step=on_step)
    metrics["episode"] = setup.episode.to_dict()
    evidence = save_evidence(agent, graph, out, setup.world_T.name, search_time, update_prior)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
    (out / "config.json").write_text(
        json.dumps(
            {
                "houses": houses or "bundled",
                "index": index,
                "target": target,
                "relocation": relocation,
                "seed": seed,
                "prior": str(prior) if prior is not None else "built (cached next to the results)",
                "prior_transform": None if prior_transform is None else list(prior_transform),
                "evidence": {"file": "evidence.npz", "id": evidence.evidence_id, "time": evidence.time},
                "update_prior": None if update_prior is None else str(update_prior),
                "run": config.model_dump(mode="json"),
                "planner_native": native_planner_settings(agent),
                "prompts": agent.prompts.prompts,
            },
            indent=2,
        )
    )
    episode_figure(setup, agent, metrics, out / "episode.png")
    return metrics
