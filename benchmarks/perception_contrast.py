"""Fig. 3 measurement: does the multi-prompt set separate relevant from other frames better than one prompt?

The paper claims (Sec. II-B, Fig. 3) that a single prompt gives v_obs with weak contrast between regions
that hold the target and regions that do not, while the multi-prompt set (eq. 6) gives stronger contrast.
Here the claim is measured on frames: along seeded random walks through houses, each frame is labelled

* ``target``: a target instance covers at least ``min_fraction`` of the image;
* ``context``: no target in view, but the receptacle a target instance rests on does (its likely context);
* ``other``: neither.

and v_obs is computed with the single-prompt set and with the multi-prompt set on the same captions.
Contrast is reported two ways, per (house, target) and pooled: Cohen's d between relevant (target or
context) and other frames, using v_obs standardised within the (house, target) so prompt sets with
different score scales compare fairly, and the AUC (probability that a relevant frame outscores an
other frame; 0.5 = no contrast), which is scale-free.

An experiment on the simulator (ground-truth instance layers label the frames), so it lives beside the
benchmarks rather than in the installed package:

    .venv/bin/python benchmarks/perception_contrast.py --houses PATH --json outputs/bench/contrast.json
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from igv.knowledge.categories import normalise_category
from igv.knowledge.embeddings import TextEmbedder
from igv.knowledge.prompts import PromptSet
from igv.perception.base import VlmScorer
from igv.sim.observation import SimObservation
from igv.sim.perception.frames import category_matches
from igv.sim.world import World

LABELS = ("target", "context", "other")

# Commonsense answers of the kind the LLM stage gives (written by hand, not taken from the ProcTHOR
# generator's placement statistics), so that the multi-prompt set can also be measured with knowledge
# better than the offline embedding ranking; reported separately as "multi_handwritten".
HANDWRITTEN_KNOWLEDGE: dict[str, dict[str, list[str]]] = {
    "vase": {
        "rooms": ["living room", "kitchen"],
        "furniture": ["side table", "coffee table"],
        "objects": ["house plant", "candle", "statue"],
    },
    "house plant": {
        "rooms": ["living room", "bedroom"],
        "furniture": ["side table", "shelving unit"],
        "objects": ["vase", "floor lamp", "book"],
    },
    "laptop": {
        "rooms": ["bedroom", "living room"],
        "furniture": ["desk", "bed"],
        "objects": ["cell phone", "mug", "book"],
    },
    "alarm clock": {
        "rooms": ["bedroom", "living room"],
        "furniture": ["side table", "dresser"],
        "objects": ["desk lamp", "book", "cell phone"],
    },
    "book": {
        "rooms": ["living room", "bedroom"],
        "furniture": ["shelving unit", "coffee table"],
        "objects": ["newspaper", "pen", "desk lamp"],
    },
    "television": {
        "rooms": ["living room", "bedroom"],
        "furniture": ["tv stand", "dresser"],
        "objects": ["remote control", "floor lamp", "house plant"],
    },
}


def label_frame(obs: SimObservation, world: World, target: str, min_fraction: float = 0.002) -> str:
    """``target`` / ``context`` / ``other`` for one frame (module docstring)."""
    ids, counts = np.unique(obs.instance[obs.instance >= 0], return_counts=True)
    visible = {int(i) for i, c in zip(ids, counts, strict=True) if c >= min_fraction * obs.instance.size}
    targets = [inst for inst in world.instances if category_matches(inst.category, target)]
    if any(inst.id in visible for inst in targets):
        return "target"
    if any(inst.parent is not None and inst.parent in visible for inst in targets):
        return "context"
    return "other"


def auc(positive: np.ndarray, negative: np.ndarray) -> float:
    """P(a random positive scores above a random negative), ties counting one half (Mann-Whitney U)."""
    if len(positive) == 0 or len(negative) == 0:
        return float("nan")
    diff = positive[:, None] - negative[None, :]
    return float(((diff > 0).sum() + 0.5 * (diff == 0).sum()) / diff.size)


def cohens_d(positive: np.ndarray, negative: np.ndarray) -> float:
    """(mean_pos - mean_neg) / pooled standard deviation; NaN when a group has < 2 frames."""
    if len(positive) < 2 or len(negative) < 2:
        return float("nan")
    pooled = math.sqrt(0.5 * (positive.var(ddof=1) + negative.var(ddof=1)))
    return float((positive.mean() - negative.mean()) / pooled) if pooled > 0 else float("nan")


@dataclass
class ContrastRecord:
    """v_obs of every frame for one (house, target) under each prompt set, with the frame labels."""

    house: str
    target: str
    labels: list[str]
    v_obs: dict[str, np.ndarray]

    def summary(self) -> dict:
        labels = np.asarray(self.labels)
        relevant = labels != "other"
        out: dict = {
            "house": self.house,
            "target": self.target,
            "frames": {name: int((labels == name).sum()) for name in LABELS},
        }
        for name, values in self.v_obs.items():
            z = (values - values.mean()) / (values.std() or 1.0)
            out[name] = {
                "auc_relevant_vs_other": auc(values[relevant], values[~relevant]),
                "auc_target_vs_other": auc(values[labels == "target"], values[labels == "other"]),
                "d_relevant_vs_other": cohens_d(z[relevant], z[~relevant]),
                "mean_by_label": {
                    n: float(values[labels == n].mean()) if (labels == n).any() else None for n in LABELS
                },
            }
        return out


def measure(
    world: World,
    frames: Sequence[SimObservation],
    target: str,
    scorer: VlmScorer,
    prompt_sets: dict[str, PromptSet],
) -> ContrastRecord:
    """Score every frame with every prompt set (eq. 6 via ``PromptSet.fuse_many``) and label it."""
    labels = [label_frame(f, world, target) for f in frames]
    v_obs = {}
    for name, prompt_set in prompt_sets.items():
        sims = np.stack([scorer.scores(f, list(prompt_set.prompts)) for f in frames])
        v_obs[name] = prompt_set.fuse_many(sims)
    return ContrastRecord(world.name, normalise_category(target), labels, v_obs)


def pooled(records: Sequence[ContrastRecord], names: Sequence[str]) -> dict:
    """Contrast over all (house, target) records: z-scored v_obs pooled, plus the mean per-record AUC."""
    out = {}
    for name in names:
        zs, rel, aucs = [], [], []
        for r in records:
            labels = np.asarray(r.labels)
            if name not in r.v_obs or (labels == "other").all() or (labels != "other").all():
                continue  # no contrast defined without both kinds of frame
            v = r.v_obs[name]
            zs.append((v - v.mean()) / (v.std() or 1.0))
            rel.append(labels != "other")
            aucs.append(auc(v[labels != "other"], v[labels == "other"]))
        if not zs:
            out[name] = None
            continue
        z, relevant = np.concatenate(zs), np.concatenate(rel)
        out[name] = {
            "records": len(zs),
            "auc_relevant_vs_other_pooled": auc(z[relevant], z[~relevant]),
            "auc_relevant_vs_other_mean": float(np.mean(aucs)),
            "d_relevant_vs_other_pooled": cohens_d(z[relevant], z[~relevant]),
        }
    return out


def run(
    houses_path: Path,
    n_houses: int,
    targets: Sequence[str],
    steps: int,
    seed: int,
    embedder: TextEmbedder,
) -> dict:
    """Measure single vs multi-prompt contrast over ``n_houses`` houses and the targets each contains."""
    from igv.knowledge.prompts import ContextKnowledge, build_prompt_set, derive_offline_knowledge
    from igv.sim.perception.caption import CaptionEmbeddingScorer
    from igv.sim.perception.frame_sampler import random_walk_frames
    from igv.sim.procthor import load_procthor

    prompt_sets = {}
    for t in targets:
        knowledge = derive_offline_knowledge(t, embedder)
        prompt_sets[t] = {
            "single": PromptSet.single(t),
            "multi_offline": build_prompt_set(t, knowledge, embedder.name),
        }
        handwritten = HANDWRITTEN_KNOWLEDGE.get(normalise_category(t))
        if handwritten is not None:
            known = ContextKnowledge.from_dict(handwritten, t, where=f"handwritten knowledge for {t}")
            prompt_sets[t]["multi_handwritten"] = build_prompt_set(t, known, "handwritten")
    records = []
    for h in range(n_houses):
        world = load_procthor(houses_path, index=h)
        frames = list(random_walk_frames(world, steps, seed=seed + h))
        scorer = CaptionEmbeddingScorer(world, embedder)
        for t in targets:
            if any(category_matches(i.category, t) for i in world.instances):
                records.append(measure(world, frames, t, scorer, prompt_sets[t]))
    return {
        "houses": str(houses_path),
        "n_houses": n_houses,
        "steps_per_house": steps,
        "seed": seed,
        "scorer": "CaptionEmbeddingScorer(default CaptionNoise) + " + embedder.name,
        "prompt_sets": {t: {k: list(v.prompts) for k, v in ps.items()} for t, ps in prompt_sets.items()},
        "pooled": pooled(records, ["single", "multi_offline", "multi_handwritten"]),
        "records": [r.summary() for r in records],
    }


def main(argv: Sequence[str] | None = None) -> None:
    """``benchmarks/perception_contrast.py --houses PATH --json OUT``: the Fig. 3 numbers as JSON."""
    parser = argparse.ArgumentParser(description="Fig. 3: single vs multi-prompt v_obs contrast")
    parser.add_argument("--houses", type=Path, required=True, help="ProcTHOR houses .jsonl(.gz)")
    parser.add_argument("--n-houses", type=int, default=5)
    parser.add_argument("--targets", default="Vase,HousePlant,Laptop,AlarmClock,Book,Television")
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    from igv.knowledge.embeddings import MiniLMEmbedder

    result = run(args.houses, args.n_houses, args.targets.split(","), args.steps, args.seed, MiniLMEmbedder())
    text = json.dumps(result, indent=2, allow_nan=True)
    print(json.dumps(result["pooled"], indent=2))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(text + "\n")


if __name__ == "__main__":
    main()
