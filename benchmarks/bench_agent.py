"""Whole agent step (camera + mapping + perception + planning) and where its time goes.

Runs search episodes on bundled houses with the full IGV-RRT agent (caption scorer, sim detector)
and reports per-stage medians and means per step, the agent step against the simulator step
measured in the same run (render + env.step: the reference), and the projected 500-step episode
time. Target (issue 6): agent step <= 15 ms median, a 500-step episode <= 8 s.

    python benchmarks/bench_agent.py --json outputs/bench/bench_agent.json
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from igv.config import RunConfig
from igv.runs.episode import build_agent, load_or_build_prior, make_setup
from igv.sim.env import make_env

EPISODES = [(1, "HousePlant", 0), (0, "Vase", 0), (2, "Laptop", 0)]
STAGES = ("perception_ms", "mapping_ms", "planning_ms", "control_ms")


def run(index: int, target: str, seed: int, steps: int, cache: Path) -> dict:
    setup = make_setup(None, index, target, 1.0, seed)
    graph = load_or_build_prior(setup, cache / f"prior_{index}_{seed}.json", seed)
    agent = build_agent(setup, graph, RunConfig())
    env = make_env(setup.world_T, setup.world_t, setup.episode, camera=setup.camera, max_steps=steps)
    obs, done, env_ms, agent_ms = env.reset(), False, [], []
    agent.reset()
    while not done:
        t0 = time.perf_counter()
        action = agent.act(obs)
        t1 = time.perf_counter()
        obs, done, _ = env.step(action)
        env_ms.append((time.perf_counter() - t1) * 1e3)
        agent_ms.append((t1 - t0) * 1e3)
    timings = agent.trace.timings
    return {
        "episode": f"{setup.world_T.name}/{target}/seed{seed}",
        "steps": len(agent_ms),
        "agent_step_ms": {"median": float(np.median(agent_ms)), "mean": float(np.mean(agent_ms))},
        "sim_step_ms": {"median": float(np.median(env_ms)), "mean": float(np.mean(env_ms))},
        "stages_mean_ms": {s: float(np.mean([getattr(t, s) for t in timings])) for s in STAGES},
        "stages_median_ms": {s: float(np.median([getattr(t, s) for t in timings])) for s in STAGES},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--steps", type=int, default=200)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rows = [run(i, t, s, args.steps, Path(tmp)) for i, t, s in EPISODES]
    print(f"{'episode':34s} {'steps':>5s} {'agent med':>9s} {'sim med':>8s} {'ratio':>6s}  stage means (ms)")
    for r in rows:
        ratio = r["agent_step_ms"]["median"] / max(r["sim_step_ms"]["median"], 1e-9)
        stages = "  ".join(f"{k[:-3]} {v:.2f}" for k, v in r["stages_mean_ms"].items())
        print(
            f"{r['episode']:34s} {r['steps']:5d} {r['agent_step_ms']['median']:9.2f} "
            f"{r['sim_step_ms']['median']:8.2f} {ratio:6.1f}  {stages}"
        )
    all_agent = np.median([r["agent_step_ms"]["median"] for r in rows])
    all_sim = np.median([r["sim_step_ms"]["median"] for r in rows])
    projected = 500 * (all_agent + all_sim) / 1e3
    verdict = "meets" if all_agent <= 15.0 else "misses"
    print(
        f"agent step median {all_agent:.2f} ms ({verdict} <= 15 ms); "
        f"projected 500-step episode {projected:.1f} s"
    )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        summary = {"agent_step_median_ms": all_agent, "projected_episode_s": projected}
        args.json.write_text(json.dumps({"episodes": rows, "summary": summary}, indent=2))


if __name__ == "__main__":
    main()
