"""The one factory of perception backends: the run config's names -> scorer, detector, text embedder.

Every command builds its backends here (search, bench, compare, demo, replay, the ROS node). The
simulator's backends (``caption``, ``oracle``, ``sim``) read its world at time t and the frames' ground
truth, so they need ``world_t``; the real ones (``blip2``, ``grounded-sam``) load local directories and
never download. ``none`` gives no VLM evidence (a constant score) / no detections. ``make_survey`` builds
the survey of the anchor vocabulary (``perception.survey``) that runs when a search updates its prior.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from igv.config import DetectorConfig, EmbedderConfig, PerceptionConfig, ScorerConfig, SurveyConfig
from igv.core.observation import CameraConfig
from igv.perception.base import Detection, Detector, VlmScorer


class NoScorer(VlmScorer):
    """``scorer: none``: every prompt scores 0 (the VLM-SM then carries no evidence)."""

    def scores(self, obs_or_image, prompts: list[str]) -> np.ndarray:
        return np.zeros(len(prompts), dtype=np.float32)


class NoDetector(Detector):
    """``detector: none``: nothing is ever detected (e.g. the oracle method, which STOPs by itself)."""

    def detect(self, obs, target: str) -> list[Detection]:
        return []


def _needs_world(kind: str, world_t: Any) -> None:
    if world_t is None:
        raise ValueError(
            f"backend {kind!r} is the simulator's (it reads the world at time t and the frames' ground "
            "truth); on a robot or a recorded bag use blip2 / grounded-sam (or none)"
        )


def make_embedder(config: EmbedderConfig, cache_dir=None):
    """The text embedder of the IGM (eq. 1) and the prompts."""
    from igv.knowledge.embeddings import make_embedder as by_name

    return by_name(
        config.kind,
        model_dir=config.model_dir,
        numberbatch_path=config.numberbatch_path,
        cache_dir=cache_dir,
        backend=config.backend,
    )


def make_scorer(config: ScorerConfig, *, target: str, embedder=None, world_t: Any = None) -> VlmScorer:
    """The VLM scorer of eq. 6 named by ``config.kind``."""
    if config.kind == "caption":
        from igv.sim.perception.caption import CaptionEmbeddingScorer

        _needs_world(config.kind, world_t)
        if embedder is None:
            raise ValueError("scorer 'caption' needs the text embedder")
        return CaptionEmbeddingScorer(world_t, embedder)
    if config.kind == "oracle":
        from igv.sim.perception.oracle import OracleScorer

        _needs_world(config.kind, world_t)
        return OracleScorer(world_t, target)
    if config.kind == "blip2":
        from igv.perception.blip2 import Blip2ItmScorer

        return Blip2ItmScorer(config.weights, mode=config.mode, device=config.device)
    return NoScorer()


def make_detector(config: DetectorConfig, *, camera: CameraConfig, world_t: Any = None) -> Detector:
    """The target detector named by ``config.kind``."""
    if config.kind == "sim":
        from igv.sim.perception.sim_detector import SimDetector

        _needs_world(config.kind, world_t)
        return SimDetector(world_t, camera)
    if config.kind == "grounded-sam":
        from igv.perception.grounded_sam import GroundingDinoSamDetector

        return GroundingDinoSamDetector(
            config.grounding_weights,
            config.sam_weights,
            camera=camera,
            box_threshold=config.box_threshold,
            text_threshold=config.text_threshold,
            device=config.device,
        )
    return NoDetector()


def make_backends(
    config: PerceptionConfig, *, target: str, camera: CameraConfig, embedder=None, world_t: Any = None
) -> tuple[VlmScorer, Detector]:
    """(scorer, detector) for one target; ``world_t`` only for the simulator's backends."""
    scorer = make_scorer(config.scorer, target=target, embedder=embedder, world_t=world_t)
    return scorer, make_detector(config.detector, camera=camera, world_t=world_t)


def make_survey(
    config: SurveyConfig,
    detector_config: DetectorConfig,
    detector: Detector,
    *,
    target: str,
    graph,
    camera: CameraConfig,
    world_t: Any = None,
):
    """The survey of ``config`` (``igv.planning.survey.Survey``) for a search of ``target`` with the prior
    ``graph``, or None when there is nothing to survey (``detector: none``, or a vocabulary with nothing
    but the target). Call it only when the run surveys (``config.active(updates_prior)``).

    The robot's detector is the search's own (its loaded models serve both; GroundingDINO surveys with a
    multi-phrase prompt); the simulator's is a second ``SimDetector`` on the same world whose stream is
    seeded by ``config.seed`` (its draws are its own: surveying never changes the search's)."""
    from igv.planning.survey import Survey, survey_vocabulary

    if detector_config.kind == "none":
        return None
    categories = survey_vocabulary(graph, config.vocabulary, target)
    if not categories:
        return None
    if detector_config.kind == "sim":
        from igv.sim.perception.sim_detector import SimDetector, SimDetectorParams

        _needs_world(detector_config.kind, world_t)
        detector = SimDetector(world_t, camera, SimDetectorParams(seed=config.seed))
    return Survey(detector, categories, every=config.every, target=target)
