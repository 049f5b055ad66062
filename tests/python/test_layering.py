"""The layering contract of DESIGN.md ("Layering"): the robot side runs without the simulator.

Every import in ``python/igv`` (module level and inside functions, since a lazy import is still a
dependency) is read with ``ast`` and checked against two rules:

1. Nothing outside the simulator (``igv.sim``), the benchmark (``igv.bench``), the runs (``igv.runs``),
   the simulator bridge (``igv.ros.bridge``) and command-line modules (``igv.cli``, ``igv.<pkg>.cli``)
   imports ``igv.sim``.
2. The robot-side layers import only downwards: core -> mapping, knowledge -> perception ->
   scene_graph -> planning -> config -> runs, ros -> bench -> cli; and ``viz`` and ``sim`` never import
   each other both ways.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "python" / "igv"

# Higher number = higher layer; a module may import its own layer or lower ones.
LAYERS = {
    "core": 0,
    "mapping": 1,
    "knowledge": 1,
    "perception": 2,
    "scene_graph": 3,
    "planning": 4,
    "config": 5,
    "runs": 6,
    "ros": 6,  # the node builds its agent through runs; replay reads bags with ros' readers
    "bench": 7,
    "cli": 8,
}
SIM_USERS = ("igv.sim", "igv.bench", "igv.runs", "igv.ros.bridge", "igv.cli")
# (importer, imported, why): the only exceptions, each with its reason.
ALLOWED = {
    (
        "igv.ros.convert",
        "igv.sim.observation",
        "the node's semantic-camera channel exists only with the simulator bridge; its frames carry "
        "the bridge's ground truth as a SimObservation for the simulator's backends",
    ),
}


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(path: Path, name: str) -> set[str]:
    """Absolute names of the igv modules ``path`` imports (relative imports resolved)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join([*anchor, base] if base else anchor)
            found.add(base)
            found.update(f"{base}.{alias.name}" for alias in node.names)
    return {m for m in found if m == "igv" or m.startswith("igv.")}


def _package_of(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


def _is_cli(module: str) -> bool:
    return module == "igv.cli" or module.endswith(".cli")


def _uses_sim_legally(module: str) -> bool:
    return _is_cli(module) or any(module == p or module.startswith(p + ".") for p in SIM_USERS)


def violations(root: Path) -> list[str]:
    """Every import in the package at ``root`` that breaks the contract, as readable lines."""
    graph = {module_name(p, root): imports_of(p, module_name(p, root)) for p in sorted(root.rglob("*.py"))}
    problems = []
    for module, imported in graph.items():
        for target in sorted(imported):
            if any(module == a and (target == b or target.startswith(b + ".")) for a, b, _ in ALLOWED):
                continue
            here, there = _package_of(module), _package_of(target)
            if there == "sim" and not _uses_sim_legally(module):
                problems.append(f"{module} imports {target}: only sim, bench, runs, the bridge and CLIs may")
            elif (
                here in LAYERS
                and there in LAYERS
                and LAYERS[there] > LAYERS[here]
                and not _is_cli(module)
                and here != there
            ):
                problems.append(f"{module} imports {target}: layer {here} may not import the higher {there}")
    packages = {(_package_of(m), _package_of(t)) for m, ts in graph.items() for t in ts}
    if ("viz", "sim") in packages and ("sim", "viz") in packages:
        problems.append("viz and sim import each other")
    return problems


def test_the_package_keeps_the_layering():
    assert violations(PACKAGE) == []


def _write(root: Path, relative: str, text: str) -> None:
    path = root / relative
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")


@pytest.fixture
def clean_package(tmp_path: Path) -> Path:
    root = tmp_path / "igv"
    _write(root, "__init__.py", "")
    _write(root, "core/__init__.py", "")
    _write(root, "sim/__init__.py", "from igv.core import observation\n")
    _write(root, "planning/agent.py", "from igv.core import motion\nfrom ..mapping import state\n")
    _write(root, "mapping/state.py", "import numpy\n")
    _write(root, "runs/episode.py", "from igv.sim import env\nfrom igv.planning import agent\n")
    _write(root, "sim/cli.py", "from igv.runs import episode\n")
    return root


def test_a_clean_package_passes(clean_package: Path):
    assert violations(clean_package) == []


def test_a_forbidden_sim_import_fails_even_inside_a_function(clean_package: Path):
    _write(clean_package, "planning/agent.py", "def f():\n    from igv.sim.env import make_env\n")
    assert violations(clean_package) == [
        "igv.planning.agent imports igv.sim.env: only sim, bench, runs, the bridge and CLIs may",
        "igv.planning.agent imports igv.sim.env.make_env: only sim, bench, runs, the bridge and CLIs may",
    ]


def test_a_relative_import_upwards_fails(clean_package: Path):
    _write(clean_package, "mapping/state.py", "from ..planning import agent\n")
    assert violations(clean_package) == [
        "igv.mapping.state imports igv.planning: layer mapping may not import the higher planning",
        "igv.mapping.state imports igv.planning.agent: layer mapping may not import the higher planning",
    ]


def test_viz_and_sim_importing_each_other_fails(clean_package: Path):
    _write(clean_package, "viz/figure.py", "from igv.sim import render\n")
    _write(clean_package, "sim/render.py", "from igv.viz import figure\n")
    assert "viz and sim import each other" in violations(clean_package)
