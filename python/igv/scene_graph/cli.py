"""``igv prior ...``: prior knowledge at time T (scene graph; IGM commands join here later).

Only typer is imported at module level so that ``igv --help`` stays fast.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from igv.cli_errors import CleanErrorsGroup, fail, output_file
from igv.scene_graph.igm import DEFAULT_TEMPERATURE

prior_app = typer.Typer(
    help="Prior knowledge at time T: scene graph and IGM.", no_args_is_help=True, cls=CleanErrorsGroup
)

# The simulator's prior tour, as `build --index` runs it and `record` writes it (the same tour either way).
CoverageOption = Annotated[
    float, typer.Option("--coverage", help="Stop at this explored navigable fraction.")
]
MaxStepsOption = Annotated[int, typer.Option("--max-steps", help="Step budget.")]
ExploreRangeOption = Annotated[float, typer.Option("--explore-range", help="Range (m) of the tour's M_exp.")]
CameraHeightOption = Annotated[float, typer.Option("--camera-height", help="Camera height (m); robot: 0.88.")]
ProgressOption = Annotated[bool, typer.Option("--progress/--no-progress", help="Show a progress bar.")]


def _tour_config(coverage: float, max_steps: int, explore_range: float, seed: int):
    from igv.sim.tour import TourConfig

    return TourConfig(coverage_target=coverage, max_steps=max_steps, explore_range=explore_range, seed=seed)


@prior_app.command("show")
def show(
    graph: Path = typer.Argument(..., help="Scene graph JSON (written by SceneGraph.save)."),
    out: Path = typer.Option(..., "--out", help="Output PNG."),
    before: Path = typer.Option(
        None,
        "--before",
        help="An earlier version of the graph (e.g. the prior of time T): draw what changed since "
        "(moved, appeared, lost belief; docs/lifelong.md).",
    ),
) -> None:
    """Draw a scene graph top-down: rooms by type, anchor boxes by category, support edges; with --before,
    the change between the two versions."""
    output_file(out)
    from igv.scene_graph.graph import SceneGraph
    from igv.scene_graph.plot import plot_graph_change, plot_scene_graph

    sg = SceneGraph.load(graph)
    if before is not None:
        figure = plot_graph_change(SceneGraph.load(before), sg, out)
        typer.echo(f"wrote {figure} (the change from {before} to {graph})")
        return
    figure = plot_scene_graph(sg, out)
    typer.echo(f"wrote {figure} ({len(sg.rooms)} rooms, {len(sg.anchors)} anchors)")


@prior_app.command("build")
def build(
    houses: Path = typer.Option(None, "--houses", help="ProcTHOR houses JSONL(.gz); default: bundled."),
    index: int = typer.Option(
        None,
        "--index",
        help="Source: tour house I of --houses (default 0); with --bag/--frames: the house "
        "the simulator's labeller reads (default: the source's sim_episode).",
    ),
    bag: Path = typer.Option(
        None, "--bag", help="Source: a ROS 1 .bag / ROS 2 bag (topics of docs/robot.md)."
    ),
    frames: Path = typer.Option(None, "--frames", help="Source: a frames folder (layout: docs/prior.md)."),
    out: Path = typer.Option(..., "--out", help="Output scene graph JSON."),
    seed: int = typer.Option(0, "--seed", help="Seed of the tour's start pose and of the label noise."),
    rooms: str = typer.Option(
        None, "--rooms", help="dataset (privileged polygons; --index only, its default) or segmented."
    ),
    fusion: str = typer.Option("map", "--fusion", help="map (fused voxels) or merger (frame-to-frame)."),
    every: int = typer.Option(1, "--every", min=1, help="Label every k-th frame (all feed the occupancy)."),
    labeller: str = typer.Option(
        "auto",
        "--labeller",
        help="auto, sim (the simulator's ground truth), grounded-sam (GroundingDINO+SAM).",
    ),
    grounding_model: Path = typer.Option(None, "--grounding-model", help="Local GroundingDINO directory."),
    sam_model: Path = typer.Option(None, "--sam-model", help="Local SAM / MobileSAM directory."),
    device: str = typer.Option(None, "--device", help="Device of the models: auto, cpu, cuda[:N]."),
    config: Path = typer.Option(
        None,
        "--config",
        help="Run or node config YAML: its perception.detector gives model dirs, thresholds.",
    ),
    vocabulary: str = typer.Option(
        None,
        "--vocabulary",
        help="Anchor categories (grounded-sam): FILE (one a line, or JSON list) or a,b,c.",
    ),
    tolerance: float = typer.Option(0.05, "--tolerance", help="Bag: seconds images and pose may differ."),
    strict: bool = typer.Option(False, "--strict", help="Fail on the first skipped frame (nothing written)."),
    label_dropout: float = typer.Option(0.0, "--label-dropout", help="P(a visible instance is unlabelled)."),
    label_noise: float = typer.Option(0.0, "--label-noise", help="P(a label names a look-alike category)."),
    score_jitter: float = typer.Option(0.0, "--score-jitter", help="Score = 1 - jitter * U(0, 1)."),
    visibility_model: bool = typer.Option(False, "--visibility-model", help="SimDetector recall model."),
    coverage: CoverageOption = 0.9,
    max_steps: MaxStepsOption = 1500,
    explore_range: ExploreRangeOption = 1.5,
    camera_height: CameraHeightOption = 0.88,
    label_range: float = typer.Option(4.0, "--label-range", help="No labels beyond this depth (m)."),
    progress: ProgressOption = True,
) -> None:
    """Build the scene graph of time T from a simulator tour (--index), a bag (--bag) or a frames folder
    (--frames), and write it as JSON (docs/scene_graph.md)."""
    output_file(out)
    from igv.core.observation import CameraConfig
    from igv.runs.prior import PriorBuildConfig
    from igv.sim.labeller import LabelNoise

    if bag is not None and frames is not None:
        fail("give one source: --bag or --frames (or --index for the simulator's tour)")
    from_data = bag is not None or frames is not None
    rooms = rooms or ("segmented" if from_data else "dataset")
    if from_data and rooms != "segmented":
        fail(f"--rooms {rooms}: a bag or frames folder has no room polygons; rooms are segmented")
    config_ = PriorBuildConfig(
        tour=_tour_config(coverage, max_steps, explore_range, seed),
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
        frame_stride=every,
        camera=CameraConfig(mount_height=camera_height),
    )
    if from_data:
        _build_from_data(
            bag,
            frames,
            out,
            config_,
            houses,
            index,
            labeller,
            grounding_model,
            sam_model,
            device,
            config,
            vocabulary,
            tolerance,
            strict,
            progress,
        )
        return
    if labeller not in ("auto", "sim"):
        fail(
            f"--labeller {labeller}: the simulator's tour is labelled by the simulator (sim); record it "
            "with 'igv prior record' and build from the bag or frames to use another labeller"
        )
    _build_from_index(houses, 0 if index is None else index, out, config_, rooms, coverage, progress)


def _build_from_index(
    houses, index: int, out: Path, config, rooms: str, coverage: float, progress: bool
) -> None:
    from igv.runs.prior import build_prior
    from igv.sim.procthor import bundled_houses_path, load_procthor

    path = houses or bundled_houses_path()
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


def _build_from_data(
    bag,
    frames,
    out,
    config,
    houses,
    index,
    labeller,
    grounding_model,
    sam_model,
    device,
    run_config,
    vocabulary,
    tolerance,
    strict,
    progress,
) -> None:
    from igv.config import ConfigError, load_run_config

    try:
        from igv.runs.prior_from_data import build_prior_from_data, open_source, read_vocabulary
    except ImportError as exc:  # rosbags is the optional extra igv[ros]
        fail(exc, 3)
    detector = None
    if run_config is not None:
        try:
            detector = load_run_config(run_config).perception.detector
        except ConfigError as exc:
            try:  # the robot's node config (a run config plus the node's keys) serves as well
                from igv.ros.config import load_node_config

                detector = load_node_config(run_config).perception.detector
            except ConfigError:
                fail(exc)
    detector = _detector_config(detector, grounding_model, sam_model, device, labeller)
    words = read_vocabulary(vocabulary)
    source = open_source(bag=bag, frames=frames, camera=config.camera, tolerance_s=tolerance)
    from igv.knowledge.embeddings import MiniLMEmbedder

    graph, report = build_prior_from_data(
        source,
        labeller=labeller,
        detector=detector,
        vocabulary=words,
        config=config,
        houses=None if houses is None else str(houses),
        index=index,
        embedder=MiniLMEmbedder(),
        strict=strict,
        progress=progress,
    )
    graph.save(out)
    skipped = (
        f"skipped {report.frames_skipped} frame(s) {report.skipped}"
        if report.frames_skipped
        else "none skipped"
    )
    typer.echo(
        f"wrote {out}: {len(graph.anchors)} anchors, {len(graph.rooms)} rooms from {report.frames_read} "
        f"frames of {report.location} ({report.frames_used} labelled by {report.labeller}; {skipped})"
    )


def _detector_config(base, grounding_model, sam_model, device, labeller: str):
    """The run config's detector with the command-line model directories; None when neither gives
    GroundingDINO + SAM models."""
    from pydantic import ValidationError

    from igv.config import DetectorConfig, describe_validation_error

    fields = base.model_dump() if base is not None and base.kind == "grounded-sam" else {}
    if grounding_model is not None:
        fields["grounding_weights"] = grounding_model
    if sam_model is not None:
        fields["sam_weights"] = sam_model
    if device is not None:
        fields["device"] = device
    if not (fields.get("grounding_weights") or fields.get("sam_weights")):
        if labeller == "grounded-sam":
            fail("--labeller grounded-sam needs --grounding-model DIR and --sam-model DIR (or a --config)")
        return None
    if labeller == "sim":
        return None
    fields["kind"] = "grounded-sam"
    try:
        return DetectorConfig.model_validate(fields)
    except ValidationError as exc:
        fail(describe_validation_error(exc, "the GroundingDINO + SAM options"))


@prior_app.command("record")
def record(
    houses: Path = typer.Option(None, "--houses", help="ProcTHOR houses JSONL(.gz); default: bundled."),
    index: int = typer.Option(0, "--index", help="0-based house index in the file."),
    bag: Path = typer.Option(None, "--bag", help="Write the tour as a ROS 1 bag (with semantic images)."),
    frames: Path = typer.Option(None, "--frames", help="Write the tour as a frames folder (docs/prior.md)."),
    depth: str = typer.Option(
        "png", "--depth", help="Frames folder depth: png (16-bit mm) or npy (float32 m)."
    ),
    seed: int = typer.Option(0, "--seed", help="Seed of the tour's start pose (as igv prior build)."),
    coverage: CoverageOption = 0.9,
    max_steps: MaxStepsOption = 1500,
    explore_range: ExploreRangeOption = 1.5,
    camera_height: CameraHeightOption = 0.88,
    progress: ProgressOption = True,
) -> None:
    """Record the simulator's prior tour of a house (the frames 'igv prior build --index' labels) as a
    bag and / or a frames folder, to build the prior from them with --bag / --frames."""
    from igv.cli_errors import output_dir

    if bag is None and frames is None:
        fail("give --bag FILE.bag, --frames DIR or both")
    output_file(bag, "--bag")
    output_dir(frames, "--frames")
    if depth not in ("png", "npy"):
        fail(f"--depth must be png or npy, got {depth!r}")
    from igv.core.observation import CameraConfig
    from igv.runs.prior import PriorBuildConfig

    try:
        from igv.runs.prior_from_data import record_tour
    except ImportError as exc:
        fail(exc, 3)
    config = PriorBuildConfig(
        tour=_tour_config(coverage, max_steps, explore_range, seed),
        camera=CameraConfig(mount_height=camera_height),
    )
    rec = record_tour(
        None if houses is None else str(houses),
        index,
        bag=bag,
        frames_dir=frames,
        config=config,
        depth_format=depth,
        progress=progress,
    )
    written = " and ".join(str(p) for p in (rec.bag, rec.frames_dir) if p is not None)
    typer.echo(
        f"wrote {written}: {rec.frames} frames of the tour of house {index}, coverage {rec.tour.coverage:.3f}"
    )


@prior_app.command("update")
def update(
    graph: Path = typer.Argument(..., help="Scene graph JSON to update (any format version)."),
    sources: list[Path] = typer.Option(
        ...,
        "--from",
        help="A search's RUN_DIR (its evidence.npz) or an evidence .npz; repeat to apply several in order.",
    ),
    out: Path = typer.Option(..., "--out", help="Output scene graph JSON (format version 3)."),
    force: bool = typer.Option(False, "--force", help="Allow --out to be the input graph (overwrite it)."),
    figure: Path = typer.Option(None, "--figure", help="Also draw the change (PNG): moved, appeared, lost."),
) -> None:
    """Update a scene graph from the evidence of searches (docs/lifelong.md): confirm anchors seen again,
    add detected objects, lower the belief of anchors that were well observed but not seen."""
    output_file(out)
    output_file(figure, "--figure")
    if out.resolve() == graph.resolve() and not force:
        fail(f"--out {out} is the input graph; give another path, or --force to overwrite it")
    from igv.scene_graph.graph import SceneGraph
    from igv.scene_graph.update import EVIDENCE_FILE, SearchEvidence, changes_of, update_graph

    evidence = [SearchEvidence.load(s / EVIDENCE_FILE if s.is_dir() else s) for s in sources]  # all, first
    before = SceneGraph.load(graph)
    after = before
    for ev in evidence:
        applied = after.history.applied(ev.evidence_id)
        after = update_graph(after, ev)
        typer.echo(_update_line(ev, changes_of(after, ev.evidence_id), applied))
    after.save(out)
    typer.echo(f"wrote {out}: {len(after.anchors)} anchors ({len(after.anchors) - len(before.anchors)} new)")
    if figure is not None:
        from igv.scene_graph.plot import plot_graph_change

        plot_graph_change(before, after, figure)
        typer.echo(f"wrote {figure}")


def _update_line(evidence, changes, already: bool) -> str:
    where = f"evidence {evidence.evidence_id} of {evidence.source} (time {evidence.time:g})"
    if already:
        return f"{where}: already applied, nothing changed"
    counts = {k: sum(c.kind == k for c in changes) for k in ("confirm", "move", "add", "lose_belief")}
    return f"{where}: " + ", ".join(f"{v} {k}" for k, v in counts.items())


@prior_app.command("schema")
def schema(
    out: Path = typer.Option(None, "--out", help="Write the JSON Schema here (default: print it)."),
) -> None:
    """The JSON Schema of the scene-graph file written (docs/scene_graph.md)."""
    import json

    from igv.scene_graph.schema import scene_graph_json_schema

    output_file(out)
    text = json.dumps(scene_graph_json_schema(), indent=1) + "\n"
    if out is None:
        typer.echo(text, nl=False)
        return
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    typer.echo(f"wrote {out}")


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
