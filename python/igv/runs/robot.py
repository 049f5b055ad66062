"""The agent factory of a robot-facing process (the ROS node): a prior file, or the simulator's house.

On a robot the prior is a scene-graph file and the backends are real. With the simulator bridge the
node may use the simulator's backends; they read the same world at time t as the bridge
(``igv.runs.episode.make_setup`` with the same house, target, relocation and seed), and the prior is
built from that house (and cached at ``prior``) when the file does not exist yet.
"""

from __future__ import annotations

from pathlib import Path

from igv.config import RunConfig, SimConfig
from igv.runs.agent import RobotAgentFactory


def robot_agent_factory(
    config: RunConfig,
    prior: Path | None,
    sim: SimConfig | None = None,
    target: str | None = None,
    bounds: tuple[float, float, float, float] | None = None,
    embedder=None,
) -> RobotAgentFactory:
    """A :class:`RobotAgentFactory` for ``config``; ``sim`` (with ``target`` as its default target) gives
    the simulated world that the simulator's backends read and the house a missing prior is built from."""
    from igv.scene_graph.graph import SceneGraph

    setup = None
    if sim is not None:
        sim_target = sim.target or target
        if sim_target is None:
            raise ValueError(
                "the sim: block needs a target (sim.target or target): the world at t depends on it"
            )
        from igv.runs.episode import load_or_build_prior, make_setup

        setup = make_setup(sim.houses, sim.index, sim_target, sim.relocation, sim.seed)
    if prior is not None and Path(prior).exists():
        graph = SceneGraph.load(prior)
    elif setup is not None:
        cache = (
            Path(prior)
            if prior is not None
            else Path.cwd() / f"prior_{setup.world_T.name}_seed{sim.seed}.json"
        )
        graph = load_or_build_prior(setup, cache, sim.seed)
    else:
        raise FileNotFoundError(f"prior scene graph {prior} does not exist")
    # The prior lives in the frame of its exploration; the node's config says how it sits in this map.
    transform = getattr(config, "prior_transform", None)
    if transform is not None:
        graph = graph.transformed(*transform)
    world_t = setup.world_t if setup is not None else None
    return RobotAgentFactory(config, graph, bounds=bounds, embedder=embedder, world_t=world_t)
