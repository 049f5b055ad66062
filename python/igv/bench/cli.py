"""``igv bench`` and ``igv report``. Only typer is imported at module level; the work loads lazily."""

from __future__ import annotations

import contextlib
from pathlib import Path

import typer

from igv.cli_errors import fail, output_dir, output_file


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
    workers: int = typer.Option(
        1, "--workers", help="Worker processes: 1 = in this process, K > 1 = a pool of K spawned processes."
    ),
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
    sequence: int | None = typer.Option(
        None,
        "--sequence",
        min=1,
        help="Multi-day protocol: --count sequences of K searches per house and level; before each "
        "search every movable object of the house's target categories moves with probability LEVEL "
        "(--relocation), the changes accumulating (igv.bench.sequence).",
    ),
    sequence_start: str = typer.Option(
        "seeded",
        "--sequence-start",
        help="With --sequence: search i > 1 starts at its seeded start ('seeded', keeps the methods "
        "paired) or where the method's search i-1 ended ('last').",
    ),
) -> None:
    """Run every (episode, method) pair; resumable (finished pairs in OUT/results.jsonl are skipped).
    With --sequence K: every (sequence, method), one record per search (finished sequences are skipped).

    The methods' planner switches (Table II) apply on top of the run config's planner."""
    from igv.bench.methods import available_methods, parse_methods

    if list_methods:
        for m in available_methods():
            flags = " [privileged]" if m.privileged else (" [prior]" if m.uses_prior else "")
            flags += " [updates its prior: --sequence only]" if m.updates_prior else ""
            typer.echo(f"{m.name:15s} {m.description}{flags}")
        raise typer.Exit()
    if out is None:
        raise typer.BadParameter("--out is required", param_hint="--out")
    output_dir(out)
    try:
        counts = [int(c) for c in count.split(",") if c.strip()]
    except ValueError:
        fail(f"--count {count!r} is not an integer or a comma-separated list of integers")
    if not counts or any(c < 1 for c in counts):
        fail(f"--count must be >= 1 (episodes per relocation level), got {count!r}")
    if sequence_start not in ("seeded", "last"):
        fail(f"--sequence-start must be 'seeded' or 'last', got {sequence_start!r}")
    if workers < 1:
        fail(f"--workers must be >= 1 (1 = in this process, K > 1 = K spawned processes), got {workers}")
    from igv.bench.runner import run_bench
    from igv.bench.tasks import BenchConfig
    from igv.cli import load_config_or_exit

    run_config = load_config_or_exit(config_file)
    created = not out.exists()
    try:
        config = BenchConfig(
            houses=str(houses) if houses else "bundled",
            dataset=dataset,
            episodes_file=str(episodes) if episodes else None,
            count=counts,
            relocation=_floats(relocation, "--relocation"),
            episode_seed=seed,
            max_houses=max_houses,
            methods=parse_methods(methods, sequence=sequence is not None),
            workers=workers,
            ray_address=ray_address,
            max_steps=max_steps,
            prior_tour_steps=prior_tour_steps,
            run=run_config,
            sequence=sequence,
            sequence_start=sequence_start,
        )
        summary = run_bench(config, out, progress=not no_progress, retry_errors=retry_errors)
    except KeyError as exc:  # an unknown method name (the other bad input is mapped by igv.cli_errors)
        _remove_if_empty(out, created)
        fail(exc)
    except Exception:
        _remove_if_empty(out, created)  # refused input (e.g. a bad --episodes) leaves no new empty folder
        raise
    if sequence is not None:
        typer.echo(
            f"{summary['ran']} sequences run, {summary['skipped']} already done, {summary['sequences']} in "
            f"all ({summary['searches']} searches), {summary['wall_s']:.0f} s; results in "
            f"{out / 'results.jsonl'}"
        )
        return
    typer.echo(
        f"{summary['ran']} pairs run, {summary['skipped']} already done, {summary['pairs']} in all, "
        f"{summary['wall_s']:.0f} s; results in {out / 'results.jsonl'}"
    )


def _remove_if_empty(folder: Path, created: bool) -> None:
    if created:
        with contextlib.suppress(OSError):  # not empty (or gone): keep it
            folder.rmdir()


def report(
    out: Path = typer.Argument(..., help="A benchmark folder written by igv bench."),
    reference: str = typer.Option("igv-rrt", "--reference", help="Method the paired tests compare against."),
    resamples: int = typer.Option(10000, "--resamples", min=100, help="Bootstrap resamples."),
    seed: int = typer.Option(0, "--seed", help="Bootstrap seed."),
) -> None:
    """Write OUT/report.md, OUT/summary.json and the plots from OUT/results.jsonl."""
    from igv.bench.report import write_report

    if out.exists() and not out.is_dir():
        fail(f"{out} is a file; give a benchmark folder written by igv bench")
    paths = write_report(out, reference=reference, resamples=resamples, seed=seed)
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

    if out.exists() and not out.is_dir():
        fail(f"{out} is a file; give a benchmark folder written by igv bench")
    figure = output_file(figure or out / "compare" / f"{episode}.png", "--figure")
    names = None if methods == "all" else [m.strip() for m in methods.split(",") if m.strip()]
    try:
        result = compare_episode(out, episode, names, relocation, figure)
    except KeyError as exc:  # an unknown method name
        fail(exc)
    for run in result.runs:
        r = run.record
        check = {True: "reproduces the run", False: "DIFFERS from the run", None: "not in the run"}
        typer.echo(
            f"{run.method:14s} {'found' if r['success'] else r['failure_cause']:10s} SPL {r['spl']:.3f} "
            f"{r['path_length']:6.1f} m {r['steps']:4d} steps  {check[run.reproduced]}"
        )
    typer.echo(f"wrote {result.figure}")
