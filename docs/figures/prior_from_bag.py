"""The figure of docs/prior.md "Three sources": a prior built from a bag beside the one built from the index.

Run from the repository root::

    .venv/bin/python docs/figures/prior_from_bag.py --build   # record the tour, build the three graphs
    .venv/bin/python docs/figures/prior_from_bag.py           # redraw from the JSON files only

``--build`` records the simulator's prior tour of bundled house ``--index`` (default 7) as a ROS 1 bag
and as a frames folder (``igv prior record``, in a temporary folder), builds the scene graph from the
simulator (``igv prior build --index I --rooms segmented``), from the bag (``--bag``) and from the frames
folder (``--frames``), all with the simulator's labeller, and keeps the three JSON files in
``docs/figures/prior_from_bag/``. The figure is drawn from those files with the project's plot code
(``igv.scene_graph.plot.plot_scene_graphs``).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
DATA = HERE / "prior_from_bag"
SOURCES = ("index", "bag", "frames")


def igv(*args: str) -> None:
    print("igv", " ".join(args), flush=True)
    subprocess.run([sys.executable, "-m", "igv", *args], check=True)


def build(index: int) -> None:
    DATA.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        bag, frames = Path(tmp) / "tour.bag", Path(tmp) / "frames"
        igv(
            "prior",
            "record",
            "--index",
            str(index),
            "--bag",
            str(bag),
            "--frames",
            str(frames),
            "--no-progress",
        )
        common = ("--no-progress",)
        igv(
            "prior",
            "build",
            "--index",
            str(index),
            "--rooms",
            "segmented",
            "--out",
            str(DATA / "index.json"),
            *common,
        )
        igv("prior", "build", "--bag", str(bag), "--out", str(DATA / "bag.json"), *common)
        igv("prior", "build", "--frames", str(frames), "--out", str(DATA / "frames.json"), *common)
    repo = str(HERE.parents[1]) + "/"
    for source in SOURCES:  # temporary and machine paths say nothing once the folder is gone
        path = DATA / f"{source}.json"
        path.write_text(path.read_text().replace(tmp, "<tmp>").replace(repo, ""))


def draw(out: Path) -> Path:
    from igv.scene_graph.graph import SceneGraph
    from igv.scene_graph.plot import plot_scene_graphs

    graphs = [SceneGraph.load(DATA / f"{s}.json") for s in SOURCES]
    house = graphs[0].metadata.get("house", "?")
    titles = []
    for source, g in zip(SOURCES, graphs, strict=True):
        p = g.provenance
        frames = f"{p.frames.used}/{p.frames.seen} frames" if p is not None else ""
        titles.append(
            f"from {source} ({p.labeller if p else '?'}, {frames}): "
            f"{len(g.anchors)} anchors, {len(g.rooms)} rooms"
        )
    suptitle = f"{house}: the prior built from the simulator's tour, a bag of it and a frames folder of it"
    return plot_scene_graphs(graphs, out, titles, suptitle=suptitle, dpi=80)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--build", action="store_true", help="record the tour and build the graphs first")
    parser.add_argument("--index", type=int, default=7, help="bundled house index (default 7)")
    parser.add_argument("--out", type=Path, default=HERE / "prior_from_bag.png")
    args = parser.parse_args()
    if args.build:
        build(args.index)
    print(f"wrote {draw(args.out)}")


if __name__ == "__main__":
    main()
