"""``igv ros``: the IGV ROS 1 node, the simulator bridge and bag recording.

Only typer is imported at module level, so ``igv --help`` works without ROS; each command makes
Debian's rospy importable (``igv.ros.system.ensure_rospy``) before it touches ROS. ``run`` and
``sim-bridge`` accept ROS remapping arguments (``name:=value``, ``__name:=...``, as roslaunch appends
them); rospy reads those from ``sys.argv`` itself.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from igv.cli_errors import CleanErrorsGroup, fail, output_file

ros_app = typer.Typer(
    help="ROS 1: the IGV node, the simulator as a ROS robot, bag recording.",
    no_args_is_help=True,
    cls=CleanErrorsGroup,
)

# The simulated episode, as `sim-bridge` serves it and `record` writes it (options named by their parameter).
HousesOption = Annotated[
    Path | None, typer.Option(help="ProcTHOR houses (.jsonl[.gz]); default: the bundled sample.")
]
IndexOption = Annotated[int, typer.Option(help="House index in the file.")]
RelocationOption = Annotated[float, typer.Option(help="Fraction of target instances moved since the prior.")]
DepthEncodingOption = Annotated[str, typer.Option(help="Depth image encoding: 32FC1 (m) or 16UC1 (mm).")]

# roslaunch appends remapping arguments (`__name:=x`, `__log:=y`) to every node's command line.
_ROS_ARGS = {"allow_extra_args": True, "ignore_unknown_options": True}


def _check_ros_args(ctx: typer.Context) -> None:
    """Extra command-line words must be ROS remappings; anything else is a typo worth reporting."""
    stray = [a for a in ctx.args if ":=" not in a]
    if stray:
        fail(f"unexpected argument(s) {stray} (only ROS remappings name:=value are passed on)")


def _ros_or_exit() -> None:
    from igv.ros.system import ensure_rospy

    try:
        ensure_rospy()
    except RuntimeError as exc:
        fail(exc, 3)


@ros_app.command("run", context_settings=_ROS_ARGS)
def run(
    ctx: typer.Context,
    config: Path = typer.Option(..., "--config", help="The node's YAML config (docs/robot.md)."),
    rerun: Path | None = typer.Option(
        None, "--rerun", help="Log every processed frame to this rerun recording (.rrd)."
    ),
) -> None:
    """The IGV node: camera + pose in, cmd_vel (or a sub-goal), map layers, markers and status out.

    The config (model directories included) is checked before ROS is touched; the prior and the models
    load before the node subscribes, so a bad one fails at once instead of after the first frames."""
    _check_ros_args(ctx)
    from igv.ros.config import load_node_config

    output_file(rerun, "--rerun")
    node_config = load_node_config(config)  # ConfigError (exit 2) names the file, the key and the path
    if rerun is not None:
        node_config = node_config.model_copy(update={"rerun": rerun.resolve()})
    _ros_or_exit()
    from igv.ros.node import run_node

    raise typer.Exit(run_node(node_config))  # a prior or weights that cannot be loaded: exit 2


@ros_app.command("sim-bridge", context_settings=_ROS_ARGS)
def sim_bridge(
    ctx: typer.Context,
    houses: HousesOption = None,
    index: IndexOption = 0,
    target: str = typer.Option("Vase", help="Object category to find (also published on /igv/target)."),
    relocation: RelocationOption = 1.0,
    seed: int = typer.Option(0, help="Seed of the episode and the change model."),
    result: Path | None = typer.Option(None, help="Also write the episode result JSON here."),
    max_steps: int = typer.Option(500, help="Step budget of the episode."),
    control_period: float = typer.Option(
        0.5, help="dt (s) of the Twist <-> action contract; the node's too."
    ),
    depth_encoding: DepthEncodingOption = "32FC1",
    cmd_timeout: float = typer.Option(
        5.0, help="Re-publish the current frame after this many s without cmd_vel."
    ),
    connect_timeout: float = typer.Option(120.0, help="Wait this many s for the node to connect."),
) -> None:
    """The simulator as a ROS robot: camera + odometry out, cmd_vel in (lock-step); scores the episode."""
    _check_ros_args(ctx)
    _ros_or_exit()
    from pydantic import ValidationError

    from igv.ros.bridge import BridgeConfig, run_sim_bridge

    try:
        config = BridgeConfig(
            houses=str(houses) if houses else None,
            index=index,
            target=target,
            relocation=relocation,
            seed=seed,
            result=result,
            max_steps=max_steps,
            control_period_s=control_period,
            depth_encoding=depth_encoding,
            cmd_timeout_s=cmd_timeout,
            connect_timeout_s=connect_timeout,
        )
        outcome = run_sim_bridge(config)
    except (ValidationError, TimeoutError) as exc:
        fail(exc)
    summary = {k: outcome[k] for k in ("success", "spl", "steps", "path_length", "failure_cause")}
    typer.echo(json.dumps(summary))


@ros_app.command("record")
def record(
    out: Path = typer.Option(..., "--out", help="The ROS 1 bag to write (.bag)."),
    houses: HousesOption = None,
    index: IndexOption = 0,
    target: str = typer.Option("Vase", help="Object category to find."),
    relocation: RelocationOption = 1.0,
    seed: int = typer.Option(0, help="Seed of the episode, the change model and the prior exploration."),
    steps: int | None = typer.Option(None, help="Frames to record (default: until STOP or the budget)."),
    policy: str = typer.Option(
        "igv", help="igv (the IGV-RRT agent, simulated backends) or spin (turn in place)."
    ),
    prior: Path | None = typer.Option(None, help="Scene-graph JSON of time T (built there when absent)."),
    depth_encoding: DepthEncodingOption = "32FC1",
    semantics: bool = typer.Option(True, help="Also record the simulator's semantic images (32SC1)."),
    tf: bool = typer.Option(True, help="Also record /tf and /tf_static."),
    control_period: float = typer.Option(0.5, help="dt (s): frame k is stamped k * dt after the start."),
    compress: bool = typer.Option(False, help="lz4-compress the bag's chunks."),
) -> None:
    """Drive one simulated episode and write it as a ROS 1 bag (rosbags; needs no ROS install)."""
    output_file(out)
    try:
        from igv.runs.record import record_bag
    except ImportError as exc:  # rosbags is the optional extra `igv[ros]`
        fail(f"{exc}; install the extra: pip install 'igv[ros]' (rosbags)", 3)

    written = record_bag(
        str(houses) if houses else None,
        index,
        target,
        relocation,
        seed,
        out,
        steps=steps,
        policy=policy,
        prior=prior,
        depth_encoding=depth_encoding,
        semantics=semantics,
        tf=tf,
        control_period_s=control_period,
        compress=compress,
        progress=True,
    )
    outcome = "" if written.metrics is None else f" (episode ended: success {written.metrics['success']})"
    typer.echo(f"wrote {written.path}: {written.frames} frames{outcome}")
