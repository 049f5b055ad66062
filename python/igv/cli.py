"""The ``igv`` command line. Imports are lazy so that ``igv --help`` stays fast."""

from __future__ import annotations

from pathlib import Path

import typer

app = typer.Typer(help="IGV-RRT: object search in changing homes.", no_args_is_help=True)


def _version_callback(value: bool) -> None:
    if not value:
        return
    import igv

    core = igv.native_core()  # fails loudly when the extension is missing
    if core.__version__ != igv.__version__:
        typer.echo(f"igv {igv.__version__} but igv._core is {core.__version__}: rebuild", err=True)
        raise typer.Exit(1)
    typer.echo(f"igv {igv.__version__} (native core {core.__version__})")
    raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version_callback, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """IGV-RRT command line."""


@app.command()
def demo(
    out: Path = typer.Option(Path("outputs/demo"), help="Output folder."),
    mapping: bool = typer.Option(False, "--mapping", help="Run the mapping-only camera sweep instead."),
) -> None:
    """The main job on bundled data: one IGV-RRT search episode in a bundled house (episode.png)."""
    if mapping:
        from igv.demo import run_demo

        typer.echo(f"wrote {run_demo(out)}")
        return
    from igv.planning.search import DEMO_EPISODE, run_search

    typer.echo(
        f"demo: find {DEMO_EPISODE['target']} in bundled house {DEMO_EPISODE['index']} "
        f"(relocation {DEMO_EPISODE['relocation']}, seed {DEMO_EPISODE['seed']})"
    )
    metrics = run_search(None, out=out, **DEMO_EPISODE)
    _echo_outcome(metrics, out)


def _echo_outcome(metrics: dict, out: Path) -> None:
    outcome = "success" if metrics["success"] else f"failure ({metrics['failure_cause']})"
    typer.echo(
        f"{outcome}: SPL {metrics['spl']:.3f}, {metrics['steps']} steps, "
        f"path {metrics['path_length']:.2f} m, planner p50 {metrics['planner_latency_ms']['p50']:.2f} ms"
    )
    typer.echo(f"wrote {out / 'metrics.json'} and the figure {out / 'episode.png'}")


@app.command()
def search(
    houses: Path | None = typer.Option(
        None, help="ProcTHOR houses (.jsonl[.gz]); default: the bundled sample."
    ),
    index: int = typer.Option(0, help="House index in the file."),
    target: str = typer.Option("Vase", help="Object category to find (e.g. Vase, HousePlant, Laptop)."),
    relocation: float = typer.Option(
        1.0, help="Fraction of target instances moved since the prior (0, 0.5, 1)."
    ),
    seed: int = typer.Option(0, help="Seed of the episode, the change model and the prior exploration."),
    out: Path = typer.Option(Path("outputs/search"), help="Output folder (metrics.json, episode.png)."),
) -> None:
    """Run one IGV-RRT search episode and write metrics.json and episode.png."""
    from igv.planning.search import run_search
    from igv.sim.episodes import EpisodeError

    try:
        metrics = run_search(str(houses) if houses else None, index, target, relocation, seed, out)
    except (EpisodeError, ValueError, FileNotFoundError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from exc
    _echo_outcome(metrics, out)


def _add_prompts_app() -> None:
    # igv.knowledge.cli imports only typer at module level; models load inside its commands.
    from igv.knowledge.cli import prompts_app

    app.add_typer(prompts_app, name="prompts")


_add_prompts_app()


def _add_sim_app() -> None:
    # igv.sim.cli imports only typer at module level; numpy and the worlds load inside its commands.
    from igv.sim.cli import app as sim_app

    app.add_typer(sim_app, name="sim")


_add_sim_app()


def _add_prior_app() -> None:
    # igv.scene_graph.cli imports only typer at module level; the graph code loads inside its commands.
    from igv.scene_graph.cli import prior_app

    app.add_typer(prior_app, name="prior")


_add_prior_app()


def _add_bench_commands() -> None:
    # igv.bench.cli imports only typer at module level; the runner and the report load inside the commands.
    from igv.bench import cli as bench_cli

    app.command("bench")(bench_cli.bench)
    app.command("report")(bench_cli.report)


_add_bench_commands()


def main() -> None:
    app()
