"""``lcfusion navigate-2d``: the navigate-and-interact mission in the 2D kinematic simulator."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from lcfusion.core.navigation.controller import CONTROLLERS

__all__ = ["navigate_2d_command", "register"]


def register(subparsers: Any) -> None:
    """Add the ``navigate-2d`` command."""
    parser = subparsers.add_parser(
        "navigate-2d",
        help="drive to a goal in the 2D simulator, stopping at objects of interest",
        description=(
            "Run the potential-field mission in lcfusion's 2D kinematic simulator (the thesis' "
            "proof-of-concept room unless --world is given) and write trajectory.csv, "
            "path.png, pose_vs_time.png, velocity_vs_time.png, stop_<k>.png and summary.json."
        ),
    )
    parser.add_argument(
        "--goal",
        nargs=3,
        type=float,
        metavar=("X", "Y", "THETA_DEG"),
        default=(5.0, 5.2, 15.0),
        help="goal pose: metres, metres, degrees (default 5 5.2 15)",
    )
    parser.add_argument("--world", type=Path, help="world YAML (room, boxes, objects, start)")
    parser.add_argument("--out", type=Path, default=Path("out/navigate"), help="output folder")
    parser.add_argument(
        "--controller",
        choices=CONTROLLERS,
        default="lcfusion",
        help="lcfusion: the map planner's subgoals for the potential field (default); "
        "lcfusion-reactive: the field alone; thesis: the thesis' 3-sector field",
    )
    parser.add_argument("--dwell", type=float, default=10.0, help="stop duration, s (10)")
    parser.add_argument("--labels", nargs="*", default=(), help="labels of interest (all)")
    parser.add_argument("--timeout", type=float, default=300.0, help="mission limit, s (300)")
    parser.set_defaults(handler=navigate_2d_command)


def navigate_2d_command(args: argparse.Namespace) -> int:
    """Run the mission; exit code 0 when the goal was reached, 1 otherwise."""
    from lcfusion.app.bootstrap import build_oracle_2d, build_sim_2d, world_2d_spec
    from lcfusion.app.mission import InterestConfig
    from lcfusion.app.navigate2d import run_navigate_2d
    from lcfusion.errors import ConfigError

    if not (0.0 <= args.dwell < math.inf and 0.0 < args.timeout < math.inf):
        raise ConfigError(
            f"need a finite --dwell >= 0 and --timeout > 0, got {args.dwell}, {args.timeout}"
        )
    spec = world_2d_spec(args.world)
    x, y, theta_deg = args.goal
    if not all(math.isfinite(v) for v in args.goal):
        raise ConfigError(f"--goal must be three finite numbers, got {args.goal}")
    blocked = spec.blocked_at(x, y)
    if blocked is not None:
        world = args.world if args.world is not None else "the default world"
        raise ConfigError(f"--goal ({x}, {y}) is {blocked} in {world}: the robot cannot reach it")
    sim = build_sim_2d(spec)
    result = run_navigate_2d(
        args.out,
        sim,
        build_oracle_2d(sim),
        goal=(x, y, math.radians(theta_deg)),
        controller=args.controller,
        interest=InterestConfig(labels=tuple(args.labels), dwell_s=args.dwell),
        timeout_s=args.timeout,
    )
    pose = result.final_pose
    where = (
        "unknown"
        if pose is None
        else f"({pose.x_m:.2f}, {pose.y_m:.2f}, {math.degrees(pose.theta_rad):.1f}°)"
    )
    print(
        f"{result.end_reason}: final pose {where} after {result.sim_seconds:.1f} s, "
        f"{len(result.stops)} stop(s), {result.collisions} collision(s)"
    )
    for stop in result.stops:
        print(
            f"  stop: {stop.label} at {stop.distance_m:.2f} m, "
            f"t {stop.t_start:.1f}-{stop.t_end:.1f} s"
        )
    print(f"wrote {args.out}")
    return 0 if result.goal_reached else 1
