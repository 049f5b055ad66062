"""``igv bench`` and ``igv report``. Only typer is imported at module level; the work loads lazily."""

from __future__ import annotations

from pathlib import Path

import typer


def _floats(text: str, option: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError as exc:
        raise typer.BadParameter(
            f"{text!r} is not a comma-separated list of numbers", param_hint=option
        ) from exc
    if not values:
        raise typer.BadParameter("give at least one value", param_hint=option)
    return values


def bench(
    houses: Path | None = typer.Option(
        None,
        "--houses",
        help="ProcTHOR houses (.jsonl[.gz]) or Gibson semantic maps (.npz); default: bundled ProcTHOR.",
    ),
    dataset: str = typer.Option(
        "auto", "--dataset", help="auto (detected from --houses), procthor or gibson."
    ),
    episodes: Path | None = typer.Option(None, "--episodes", help="Episodes JSON (igv sim episodes)."),
    count: str = typer.Option(
        "10", "--count", help="Episodes per relocation level (one value or one per level)."
    ),
    relocation: str = typer.Option(
        "1.0", "--relocation", help="Relocation levels for --count, e.g. 0,0.5,1.0."
    ),
    seed: int = typer.Option(0, "--seed", help="Episode-generation seed."),
    max_houses: int | None = typer.Option(None, "--max-houses", min=1, help="Use only the first N houses."),
    methods: str = typer.Option("all", "--methods", help="Comma-separated method names, or 'all'."),
    workers: int = typer.Option(1, "--workers", min=0, help="Local worker processes (1 = in this process)."),
    ray_address: str | None = typer.Option(None, "--ray-address", help="Run on Ray: 'auto' or host:port."),
    max_steps: int = typer.Option(500, "--max-steps", min=1, help="Step budget per episode."),
    prior_tour_steps: int = typer.Option(1500, "--prior-tour-steps", min=1, help="Prior exploration length."),
    out: Path | None = typer.Option(None, "--out", help="Output folder (results.jsonl, config.json, ...)."),
    list_methods: bool = typer.Option(False, "--list-methods", help="List the methods and exit."),
    no_progress: bool = typer.Option(False, "--no-progress", help="No progress bar."),
    retry_errors: bool = typer.Option(False, "--retry-errors", help="Run pairs recorded as errors again."),
    config_file: Path | None = typer.Option(
        None, "--config", help="Run config YAML (agent, maps, planner, perception; docs/config.md)."
    ),
) -> None:
    """Run every (episode, method) pair; resumable (finished pairs in OUT/results.jsonl are skipped).

    The methods' planner switches (Table II) apply on top of the run config's planner."""
    from igv.bench.methods import available_methods, parse_methods

    if list_methods:
        for m in available_methods():
            flags = " [privileged]" if m.privileged else (" [prior]" if m.uses_prior else "")
            typer.echo(f"{m.name:14s} {m.description}{flags}")
        raise typer.Exit()
    if out is None:
        raise typer.BadParameter("--out is required", param_hint="--out")
    from igv.bench.runner import run_bench
    from igv.bench.tasks import BenchConfig, BenchError
    from igv.cli import load_config_or_exit
    from igv.sim.episodes import EpisodeError

    run_config = load_config_or_exit(config_file)

    try:
        counts = [int(c) for c in count.split(",") if c.strip()]
    except ValueError as exc:
        raise typer.BadParameter(f"{count!r} is not a list of integers", param_hint="--count") from exc
    try:
        config = BenchConfig(
            houses=str(houses) if houses else "bundled",
            dataset=dataset,
            episodes_file=str(episodes) if episodes else None,
            count=counts,
            relocation=_floats(relocation, "--relocation"),
            episode_seed=seed,
            max_houses=max_houses,
            methods=parse_methods(methods),
            workers=workers,
            ray_address=ray_address,
            max_steps=max_steps,
            prior_tour_steps=prior_tour_steps,
            run=run_config,
        )
        summary = run_bench(config, out, progress=not no_progress, retry_errors=retry_errors)
    except (BenchError, EpisodeError, KeyError, ValueError, FileNotFoundError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from exc
    typer.echo(
        f"{summary['ran']} pairs run, {summary['skipped']} already done, {summary['pairs']} in all, "
        f"{summary['wall_s']:.0f} s; results in {out / 'results.jsonl'}"
    )


def report(
    out: Path = typer.Argument(..., help="A benchmark folder written by igv bench."),
    reference: str = typer.Option("igv-rrt", "--reference", help="Method the paired tests compare against."),
    resamples: int = typer.Option(10000, "--resamples", min=100, help="Bootstrap resamples."),
    seed: int = typer.Option(0, "--seed", help="Bootstrap seed."),
) -> None:
    """Write OUT/report.md, OUT/summary.json and the plots from OUT/results.jsonl."""
    from igv.bench.report import write_report
    from igv.bench.tasks import BenchError

    try:
        paths = write_report(out, reference=reference, resamples=resamples, seed=seed)
    except (BenchError, FileNotFoundError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from exc
    typer.echo("wrote " + ", ".join(str(p) for p in paths))


def compare(
    out: Path = typer.Argument(..., help="A benchmark folder written by igv bench."),
    episode: str = typer.Option(..., "--episode", help="Episode id (as in results.jsonl / episodes.json)."),
    methods: str = typer.Option("all", "--methods", help="Comma-separated methods of the run, or 'all'."),
    relocation: float | None = typer.Option(None, help="Relocation level, if the id exists at several."),
    figure: Path = typer.Option(None, "--figure", help="PNG to write (default OUT/compare/EPISODE.png)."),
) -> None:
    """Rerun one episode's pairs and draw every method's path on the house (checks the rerun matches)."""
    from igv.bench.compare import compare_episode
    from igv.bench.tasks import BenchError

    figure = figure or out / "compare" / f"{episode}.png"
    names = None if methods == "all" else [m.strip() for m in methods.split(",") if m.strip()]
    try:
        result = compare_episode(out, episode, names, relocation, figure)
    except (BenchError, FileNotFoundError, ValueError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from exc
    for run in result.runs:
        r = run.record
        check = {True: "reproduces the run", False: "DIFFERS from the run", None: "not in the run"}
        typer.echo(
            f"{run.method:14s} {'found' if r['success'] else r['failure_cause']:10s} SPL {r['spl']:.3f} "
            f"{r['path_length']:6.1f} m {r['steps']:4d} steps  {check[run.reproduced]}"
        )
    typer.echo(f"wrote {result.figure}")
