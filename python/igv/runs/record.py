"""Bag recording (``igv ros record``): one simulated episode, driven by a policy, written as a ROS 1 bag.

The simulator's observations go to :class:`igv.ros.bag_writer.FrameBagWriter` frame by frame, with the
command taken on each frame on ``/cmd_vel``. The bag also carries ``/igv/sim_episode`` (JSON: houses,
index, target, relocation, seed), so that a replay with the simulated perception backends can rebuild
the same world.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from igv.config import RunConfig
from igv.core.motion import MAX_STEPS, MAX_TURN, Action
from igv.core.observation import Observation
from igv.ros.bag_reader import BagTopics
from igv.ros.bag_writer import START_NS, FrameBagWriter
from igv.ros.sync import seconds_to_ns


@dataclass
class RecordResult:
    """What :func:`record_bag` wrote: the bag, the frame stamps and the actions taken on each frame."""

    path: Path
    frames: int
    stamps_ns: list[int]
    actions: list[Action]  # the action issued on frame k (the last frame may have none)
    episode: dict
    prior: Path | None = None
    metrics: dict | None = None  # the episode's metrics when it ended (STOP or step budget)
    topics: dict[str, str] = field(default_factory=dict)  # topic -> message type


def _make_policy(policy, setup, prior: Path | None, out: Path, seed: int, config: RunConfig, progress: bool):
    """(decide(obs) -> Action, prior path) for "igv" (the IGV-RRT agent), "spin" or a callable."""
    if callable(policy):
        return policy, None
    if policy == "spin":
        return (lambda obs: Action(turn=MAX_TURN)), None
    if policy != "igv":
        raise ValueError(f"policy must be 'igv', 'spin' or a callable obs -> Action, got {policy!r}")
    from igv.runs.episode import build_agent, load_or_build_prior

    prior = Path(prior) if prior else out.parent / f"prior_{setup.world_T.name}_seed{seed}.json"
    graph = load_or_build_prior(setup, prior, seed, progress)
    agent = build_agent(setup, graph, config)
    agent.reset()
    return agent.act, prior


def record_bag(
    houses: str | None,
    index: int,
    target: str,
    relocation: float,
    seed: int,
    out: Path,
    *,
    steps: int | None = None,
    policy: str | Callable[[Observation], Action] = "igv",
    prior: Path | None = None,
    config: RunConfig | None = None,
    depth_encoding: str = "32FC1",
    semantics: bool = True,
    tf: bool = True,
    control_period_s: float = 0.5,
    topics: BagTopics = BagTopics(),
    compress: bool = False,
    progress: bool = False,
) -> RecordResult:
    """Drives one simulated episode and writes it as a ROS 1 bag at ``out``.

    The world and episode are ``igv.runs.episode.make_setup(houses, index, target, relocation, seed)``
    (``houses`` None: the bundled sample), exactly what ``igv search`` and the sim bridge use. Frame k is
    the observation after k actions, stamped ``START_NS + k * control_period_s``; the action taken on it
    goes to ``/cmd_vel`` with the same stamp (``forward / dt``, ``turn / dt``, as the node publishes).
    ``policy``: "igv" (the IGV-RRT agent of ``config``, default :class:`RunConfig` with the simulated
    backends; its prior scene graph is loaded from or built into ``prior``, default next to the bag),
    "spin" (30-degree turns in place, no prior), or a callable obs -> Action. ``steps``: frames to record
    (None: until STOP or the 500-step budget). ``depth_encoding``: "32FC1" metres (lossless) or "16UC1"
    millimetres."""
    from igv.runs.episode import make_setup
    from igv.sim.env import make_env

    if steps is not None and steps < 1:
        raise ValueError(f"steps must be >= 1 (frames to record) or None, got {steps}")
    if not control_period_s > 0:
        raise ValueError(f"control_period_s must be > 0, got {control_period_s}")
    out = Path(out)
    setup = make_setup(houses, index, target, relocation, seed)
    decide, prior_path = _make_policy(policy, setup, prior, out, seed, config or RunConfig(), progress)
    budget = MAX_STEPS if steps is None else max(steps - 1, 1)
    env = make_env(setup.world_T, setup.world_t, setup.episode, camera=setup.camera, max_steps=budget)
    category = setup.episode.object_category
    sim = {"houses": houses, "index": index, "target": category, "relocation": relocation, "seed": seed}
    with FrameBagWriter(out, setup.camera, topics, depth_encoding, semantics, tf, compress) as writer:
        writer.write_latched(topics.target, category)
        writer.write_latched(topics.sim_episode, json.dumps(sim))
        limit = steps or MAX_STEPS + 1
        stamps, actions, metrics = _drive(env, decide, writer, limit, control_period_s, progress)
        types = dict(writer.types)
    return RecordResult(
        out, len(stamps), stamps, actions, setup.episode.to_dict(), prior_path, metrics, types
    )


def _drive(env, decide, writer: FrameBagWriter, limit: int, control_period_s: float, progress: bool):
    """Writes frames and the commands taken on them until ``limit`` frames, STOP or the episode's end;
    returns (stamps, actions, metrics or None when the recording stopped first)."""
    from tqdm import tqdm

    dt_ns = seconds_to_ns(control_period_s)
    stamps, actions, metrics = [], [], None
    obs, done = env.reset(), False
    with tqdm(total=limit, desc="record", disable=not progress, leave=False) as bar:
        while True:
            ns = START_NS + len(stamps) * dt_ns
            writer.write_frame(obs, ns)
            stamps.append(ns)
            bar.update(1)
            if done or len(stamps) >= limit:
                break
            action = decide(obs)
            actions.append(action)
            writer.write_command(ns, action.forward / control_period_s, action.turn / control_period_s)
            obs, done, info = env.step(action)
            if action.stop:
                metrics = info["metrics"]
                break
            if done:
                metrics = info["metrics"]
    return stamps, actions, metrics
