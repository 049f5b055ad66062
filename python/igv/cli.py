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
def demo(out: Path = typer.Option(Path("outputs/demo"), help="Output folder for the figure.")) -> None:
    """Run the main demo on bundled data and write a figure."""
    from igv.demo import run_demo

    figure = run_demo(out)
    typer.echo(f"wrote {figure}")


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


def main() -> None:
    app()
