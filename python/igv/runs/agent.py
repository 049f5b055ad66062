"""Building the agent for one target from a prior scene graph and a run config.

The same construction serves the simulator (``igv.runs.episode.build_agent``), bag replay and the robot
(``RobotAgentFactory``, used by the ROS node): IGM from the prior (eqs. 1-5), offline prompts (eq. 6),
the backends of the run config (``igv.runs.backends``), the planner of the run config.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from igv.config import RunConfig
from igv.core.observation import CameraConfig
from igv.mapping.state import MapConfig
from igv.planning.agent import IGVAgent
from igv.planning.policy import IgvRrtPolicy


def grid_covering(bounds: tuple[float, float, float, float], resolution: float, margin: float):
    """A ``Grid2D`` over (x_min, y_min, x_max, y_max) grown by ``margin`` on every side."""
    from igv import native_core

    x0, y0, x1, y1 = bounds
    return native_core().mapping.Grid2D.covering(
        x0 - margin, y0 - margin, x1 - x0 + 2 * margin, y1 - y0 + 2 * margin, resolution
    )


def scene_graph_bounds(graph) -> tuple[float, float, float, float]:
    """(x_min, y_min, x_max, y_max) of a scene graph's rooms and anchor boxes (the prior map's extent)."""
    points = [r.polygon for r in graph.rooms]
    points += [np.array([a.box_min[:2], a.box_max[:2]]) for a in graph.anchors]
    if not points:
        raise ValueError("the scene graph has no rooms or anchors: set map_bounds in the config")
    xy = np.concatenate(points, axis=0)
    return float(xy[:, 0].min()), float(xy[:, 1].min()), float(xy[:, 0].max()), float(xy[:, 1].max())


def agent_from_prior(
    target: str,
    graph,
    grid,
    embedder,
    scorer,
    detector,
    camera: CameraConfig,
    config: RunConfig,
    policy=None,
    survey=None,
) -> IGVAgent:
    """The agent for ``target`` from a scene graph of time T on ``grid``, with any perception backends.

    ``policy``: the exploration decision; default IGV-RRT with ``config.planner``. The prior's
    strongest components are the locations whose absence the agent records. ``survey``: an
    ``igv.planning.survey.Survey`` (``igv.runs.backends.make_survey``) when the run updates its prior."""
    from igv.knowledge.prompts import build_prompt_set, derive_offline_knowledge
    from igv.scene_graph.igm import build_igm, igm_from_components, prior_components

    components = prior_components(graph, target, embedder)
    # No usable prior: build_igm warns and falls back to a uniform IGM (no prior locations to check).
    igm = (
        build_igm(graph, target, grid, embedder)
        if components is None
        else igm_from_components(components, grid)
    )
    knowledge = derive_offline_knowledge(target, embedder)
    prompts = build_prompt_set(target, knowledge, source=f"offline:{embedder.name}")
    prior_locations = None
    if components is not None:
        top = np.argsort(-components.phi)[:8]  # the strongest components: where the prior predicts the target
        prior_locations = components.mu[top]
    if policy is None:
        policy = IgvRrtPolicy(config.planner, lookahead=config.agent.lookahead)
    return IGVAgent(
        target=target,
        igm=igm,
        scorer=scorer,
        prompts=prompts,
        detector=detector,
        camera=camera,
        config=config.agent,
        policy=policy,
        prior_locations=prior_locations,
        maps=maps_for_target(config.maps, target, camera),
        survey=survey,
    )


def maps_for_target(maps: MapConfig, target: str, camera: CameraConfig) -> MapConfig:
    """The map settings of a search for ``target``: M_exp reaches only as far as the detector finds the
    target (``MapConfig.explore_range_by_target``; the detector's curve at its defaults, the simulated
    detector's, docs/config.md) and probes at the target's middle (``explore_probe_by_target``)."""
    from igv.perception.detection_model import DetectionModel, target_explore_range, target_probe_height

    update = {}
    if maps.explore_range_by_target:
        model = DetectionModel(
            hfov_deg=camera.hfov_deg, aspect=camera.height / camera.width, camera_height=camera.mount_height
        )
        update["explore_range"] = target_explore_range(target, model, cap=maps.explore_range)
    if maps.explore_probe_by_target:
        update["explore_probe_height"] = target_probe_height(target, default=maps.explore_probe_height)
    if all(getattr(maps, k) == v for k, v in update.items()):
        return maps
    return maps.model_copy(update=update)


class RobotAgentFactory:
    """Builds agents for a robot (or the simulator seen as one) from a prior file and a run config.

    Loads once: the prior scene graph, the text embedder, the map grid (``bounds`` or the graph's
    extent + ``maps.map_margin``). Per target and camera: the IGM, the prompts and the backends.
    ``world_t``: the simulated world for the simulator's backends (None on a robot);
    ``updates_prior``: the process writes the prior updated by its searches (the node's ``update_prior``),
    so the agents survey the anchor vocabulary when ``perception.survey.enabled`` is ``auto``."""

    def __init__(
        self,
        config: RunConfig,
        graph,
        bounds: tuple[float, float, float, float] | None = None,
        embedder=None,
        world_t: Any = None,
        updates_prior: bool = False,
    ) -> None:
        from igv.runs.backends import make_embedder

        self.config = config
        self.graph = graph
        self.world_t = world_t
        self.updates_prior = updates_prior
        self.embedder = embedder or make_embedder(config.perception.embedder)
        bounds = bounds or scene_graph_bounds(graph)
        self.grid = grid_covering(bounds, config.maps.map_resolution, config.maps.map_margin)

    def backends(self, target: str, camera: CameraConfig):
        from igv.runs.backends import make_backends

        return make_backends(
            self.config.perception, target=target, camera=camera, embedder=self.embedder, world_t=self.world_t
        )

    def __call__(self, target: str, camera: CameraConfig, wrap=None) -> IGVAgent:
        """``wrap(scorer, detector) -> (scorer, detector)``: e.g. the node's guards around the backends."""
        scorer, detector = self.backends(target, camera)
        if wrap is not None:
            scorer, detector = wrap(scorer, detector)
        survey = self.survey(target, camera, detector)
        return agent_from_prior(
            target=target,
            graph=self.graph,
            grid=self.grid,
            embedder=self.embedder,
            scorer=scorer,
            detector=detector,
            camera=camera,
            config=self.config,
            survey=survey,
        )

    def survey(self, target: str, camera: CameraConfig, detector):
        """The survey of the run config for one search (None when it does not survey); ``detector`` is the
        search's (wrapped) detector, which a robot's survey shares."""
        perception = self.config.perception
        if not perception.survey.active(self.updates_prior):
            return None
        from igv.runs.backends import make_survey

        return make_survey(
            perception.survey,
            perception.detector,
            detector,
            target=target,
            graph=self.graph,
            camera=camera,
            world_t=self.world_t,
        )
