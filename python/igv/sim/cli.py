"""``igv sim ...``: episodes, figures, calibration and the bundled sample. Imports are lazy."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from igv.cli_errors import CleanErrorsGroup, fail, output_dir, output_file

app = typer.Typer(
    help="Benchmark worlds: ProcTHOR/Gibson houses, temporal change, episodes.",
    no_args_is_help=True,
    cls=CleanErrorsGroup,
)


def _houses_option() -> Path | None:
    return typer.Option(
        None, "--houses", help="ProcTHOR JSONL(.gz) houses file (default: the bundled sample)."
    )


@app.command()
def episodes(
    houses: Path | None = _houses_option(),
    count: int = typer.Option(10, "--count", min=1, help="Number of episodes."),
    relocation: float = typer.Option(
        0.0, "--relocation", min=0.0, max=1.0, help="Fraction of targets moved."
    ),
    seed: int = typer.Option(0, "--seed", help="Random seed."),
    index: list[int] | None = typer.Option(None, "--index", help="House indices to use (default: all)."),
    no_distractors: bool = typer.Option(False, "--no-distractors", help="Move target objects only."),
    out: Path = typer.Option(..., "--out", help="Episodes JSON file to write."),
) -> None:
    """Generate seeded ObjectNav episodes with temporal change."""
    output_file(out)
    from igv.sim.change import ChangeModel
    from igv.sim.episodes import generate_episodes, save_episodes
    from igv.sim.procthor import bundled_houses_path, load_houses

    path = houses or bundled_houses_path()
    worlds = load_houses(path, index or None, progress=True)
    result = generate_episodes(
        worlds, count, relocation, seed, model=ChangeModel(distractors=not no_distractors)
    )
    save_episodes(result, out, houses=str(path))
    typer.echo(f"wrote {len(result)} episodes to {out}")


@app.command()
def render(
    houses: Path | None = _houses_option(),
    index: int = typer.Option(0, "--index", min=0, help="House index in the file."),
    episode: Path | None = typer.Option(
        None, "--episode", help="Episodes JSON; the first one for the house."
    ),
    out: Path = typer.Option(..., "--out", help="PNG to write."),
) -> None:
    """Top-down map of a house (and an episode) with camera frames from the start pose."""
    output_file(out)
    from igv.sim.episodes import apply_relocations, check_episodes, load_episodes
    from igv.sim.procthor import bundled_houses_path, load_procthor
    from igv.sim.render import render_topdown

    world = load_procthor(houses or bundled_houses_path(), index)
    chosen = None
    if episode is not None:
        matching = [e for e in load_episodes(episode) if e.house == world.name]
        if not matching:
            fail(f"{episode} has no episode for house {world.name!r} (index {index} of the houses file)")
        check_episodes(matching, {world.name: world}.__getitem__, str(episode))
        chosen = matching[0]
    world_t = apply_relocations(world, chosen.relocations) if chosen else None
    typer.echo(f"wrote {render_topdown(world, out, chosen, world_t)}")


@app.command()
def calibrate(
    data: Path = typer.Option(..., "--data", help="Folder with rearrangement_*.json.gz."),
    out: Path | None = typer.Option(None, "--out", help="JSON to write (default: print)."),
) -> None:
    """Recompute the temporal-change statistics from the AI2-THOR rearrangement episodes."""
    from igv.sim.calibration import rearrangement_statistics

    output_file(out)
    files = sorted(data.glob("rearrangement_*.json*"))
    if not files:
        raise typer.BadParameter(f"no rearrangement_*.json(.gz) in {data}", param_hint="--data")
    text = json.dumps(rearrangement_statistics(files), indent=1, sort_keys=True) + "\n"
    if out is None:
        typer.echo(text)
    else:
        out.write_text(text)
        typer.echo(f"wrote {out}")


@app.command("make-sample")
def make_sample(
    houses: Path = typer.Option(..., "--houses", help="houses_dev.jsonl.gz (asset-database.json beside it)."),
    out: Path = typer.Option(..., "--out", help="Output folder (python/igv/data/procthor)."),
    count: int = typer.Option(10, "--count", min=1),
) -> None:
    """Rebuild the bundled ProcTHOR sample."""
    output_dir(out)
    from igv.sim.sample_data import write_sample

    typer.echo("\n".join(write_sample(houses, out, count)))
