"""``igv prior ...``: prior knowledge at time T (scene graph; IGM commands join here later).

Only typer is imported at module level so that ``igv --help`` stays fast.
"""

from __future__ import annotations

from pathlib import Path

import typer

from igv.cli_errors import CleanErrorsGroup, fail, output_file
from igv.scene_graph.igm import DEFAULT_TEMPERATURE

prior_app = typer.Typer(
    help="Prior knowledge at time T: scene graph and IGM.", no_args_is_help=True, cls=CleanErrorsGroup
)


@prior_app.command("show")
def show(
    graph: Path = typer.Argument(..., help="Scene graph JSON (written by SceneGraph.save)."),
    out: Path = typer.Option(..., "--out", help="Output PNG."),
) -> None:
    """Draw a scene graph top-down: rooms by type, anchor boxes by category, support edges."""
    output_file(out)
    from igv.scene_graph.graph import SceneGraph
    from igv.scene_graph.plot import plot_scene_graph

    sg = SceneGraph.load(graph)
    figure = plot_scene_graph(sg, out)
    typer.echo(f"wrote {figure} ({len(sg.rooms)} rooms, {len(sg.anchors)} anchors)")


@prior_app.command("build")
def build(
    houses: Path = typer.Option(None, "--houses", help="ProcTHOR houses JSONL(.gz); default: bundled."),
    index: int = typer.Option(0, "--index", help="0-based house index in the file."),
    out: Path = typer.Option(..., "--out", help="Output scene graph JSON."),
    seed: int = typer.Option(0, "--seed", help="Seed of the tour's start pose and of the label noise."),
    rooms: str = typer.Option("dataset", "--rooms", help="dataset (privileged polygons) or segmented."),
    fusion: str = typer.Option("map", "--fusion", help="map (fused voxels) or merger (frame-to-frame)."),
    label_dropout: float = typer.Option(0.0, "--label-dropout", help="P(a visible instance is unlabelled)."),
    label_noise: float = typer.Option(0.0, "--label-noise", help="P(a label names a look-alike category)."),
    score_jitter: float = typer.Option(0.0, "--score-jitter", help="Score = 1 - jitter * U(0, 1)."),
    visibility_model: bool = typer.Option(False, "--visibility-model", help="SimDetector recall model."),
    coverage: float = typer.Option(0.9, "--coverage", help="Stop at this explored navigable fraction."),
    max_steps: int = typer.Option(1500, "--max-steps", help="Step budget."),
    explore_range: float = typer.Option(1.5, "--explore-range", help="Range (m) of the tour's M_exp."),
    camera_height: float = typer.Option(0.88, "--camera-height", help="Camera height (m); robot: 0.88."),
    label_range: float = typer.Option(4.0, "--label-range", help="No labels beyond this depth (m)."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Show a progress bar."),
) -> None:
    """Tour a house at time T, label and cluster its frames, and write the scene graph JSON."""
    output_file(out)
    from igv.core.observation import CameraConfig
    from igv.runs.prior import PriorBuildConfig, build_prior
    from igv.sim.labeller import LabelNoise
    from igv.sim.procthor import bundled_houses_path, load_procthor
    from igv.sim.tour import TourConfig

    path = houses or bundled_houses_path()
    config = PriorBuildConfig(
        tour=TourConfig(
            coverage_target=coverage, max_steps=max_steps, explore_range=explore_range, seed=seed
        ),
        noise=LabelNoise(
            dropout=label_dropout,
            confusion=label_noise,
            score_jitter=score_jitter,
            visibility_model=visibility_model,
            seed=seed,
        ),
        rooms=rooms,
        fusion=fusion,
        label_range=label_range,
        camera=CameraConfig(mount_height=camera_height),
    )
    world = load_procthor(path, index=index)
    embedder = None
    if rooms == "segmented":
        from igv.knowledge.embeddings import MiniLMEmbedder

        embedder = MiniLMEmbedder()
    graph, tour = build_prior(
        world, config, progress=progress, embedder=embedder, house_source=f"{path}#{index}"
    )
    graph.metadata["house_index"] = index
    graph.save(out)
    status = "" if tour.reached_target else f" (coverage target {coverage} NOT reached)"
    typer.echo(
        f"wrote {out}: {world.name}, {len(graph.anchors)} anchors, {len(graph.rooms)} rooms, "
        f"coverage {tour.coverage:.3f} after {tour.steps} steps{status}"
    )


@prior_app.command("eval")
def evaluate(
    graphs: list[Path] = typer.Argument(..., help="Scene graph JSON file(s) written by 'igv prior build'."),
    houses: Path = typer.Option(None, "--houses", help="The houses file the graphs were built from."),
    index: int = typer.Option(None, "--index", help="House index (default: from metadata)."),
    igm: bool = typer.Option(False, "--igm/--no-igm", help="Also evaluate the IGM (P@1m, mode rank)."),
    temperature: float = typer.Option(
        DEFAULT_TEMPERATURE,
        "--temperature",
        help=f"IGM score temperature (1 = eq. 2 exactly; {DEFAULT_TEMPERATURE} = the MiniLM default).",
    ),
    relocation_seed: int = typer.Option(0, "--relocation-seed", help="Seed of the relocation-1.0 check."),
    min_visible_pixels: int = typer.Option(
        1, "--min-visible-pixels", help="k: 'visible' recall counts instances with >= k pixels in a frame."
    ),
    json_out: Path = typer.Option(None, "--json", help="Write the full report as JSON."),
) -> None:
    """Instance precision / recall per group and centroid error against the world at T (and the IGM)."""
    import json

    from igv.scene_graph.graph import SceneGraph, SceneGraphFormatError
    from igv.sim.prior_eval import (
        GroupScore,
        evaluate_igm,
        evaluate_instances,
        small_object_targets,
        summarise_igm,
    )
    from igv.sim.procthor import bundled_houses_path, load_procthor

    output_file(json_out, "--json")
    if index is not None and len(graphs) != 1:
        fail("--index applies to a single graph")
    from igv.scene_graph.igm import IgmParams

    params = IgmParams(temperature=temperature)
    path = houses or bundled_houses_path()
    embedder = None
    totals = {"furniture": GroupScore(), "small": GroupScore()}
    reports, igm_scores = [], []
    for graph_path in graphs:
        graph = SceneGraph.load(graph_path)
        house_index = index if index is not None else graph.metadata.get("house_index")
        if house_index is None:
            raise SceneGraphFormatError(f"{graph_path}: metadata has no house_index; pass --index")
        world = load_procthor(path, index=int(house_index))
        if graph.metadata.get("house") not in (None, world.name):
            fail(
                f"{graph_path} was built for {graph.metadata['house']}, index {house_index} of "
                f"{path} is {world.name}"
            )
        report = evaluate_instances(graph, world, min_seen_pixels=min_visible_pixels)
        for g, score in report.groups.items():
            totals[g].merge(score)
        reports.append(report.to_dict())
        typer.echo(_instance_line(world.name, report.groups))
        if igm:
            if embedder is None:
                from igv.knowledge.embeddings import MiniLMEmbedder

                embedder = MiniLMEmbedder()
            for target in small_object_targets(world):
                igm_scores.append(
                    evaluate_igm(
                        graph, world, target, embedder, params=params, relocation_seed=relocation_seed
                    )
                )
    if len(graphs) > 1:
        typer.echo(_instance_line("ALL", totals))
    summary = {
        "instances": {g: s.to_dict() for g, s in totals.items()},
        "min_visible_pixels": min_visible_pixels,
        # Every instance stays in the headline recall; this says which misses were never visible.
        "missed_not_visible": _missed_not_visible(reports, min_visible_pixels),
        "houses": reports,
    }
    if igm:
        summary["igm"] = {"temperature": temperature, **summarise_igm(igm_scores)}
        summary["igm_pairs"] = [s.to_dict() for s in igm_scores]
        typer.echo("IGM: " + json.dumps(summary["igm"]))
    if json_out is not None:
        json_out.parent.mkdir(parents=True, exist_ok=True)
        json_out.write_text(json.dumps(summary, indent=1))
        typer.echo(f"wrote {json_out}")


def _missed_not_visible(reports: list[dict], k: int) -> dict[str, dict[str, int]]:
    """Per group, per category: missed instances that showed fewer than k pixels in every frame."""
    out: dict[str, dict[str, int]] = {}
    for report in reports:
        for m in report["missed"]:
            if m["seen_pixels"] < k:
                group = out.setdefault(m["group"], {})
                group[m["category"]] = group.get(m["category"], 0) + 1
    return {g: dict(sorted(c.items(), key=lambda kv: -kv[1])) for g, c in sorted(out.items())}


def _instance_line(name: str, groups) -> str:
    parts = [name]
    for g, s in groups.items():
        d = s.to_dict()
        parts.append(
            f"{g}: P={d['precision']} R={d['recall']} (visible R={d['seen_recall']}, "
            f"{s.matched}/{s.instances}) err2d={d['centroid_error_2d']}"
        )
    return " | ".join(parts)
