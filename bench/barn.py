"""BARN benchmark: the thesis' controller and lcfusion's, side by side, on the 300 BARN worlds.

Usage::

    python bench/barn.py [--worlds 0-299] [--json] [--noise] [--out out/barn] [--plots 0,1,299]
                         [--controllers thesis,lcfusion,lcfusion-reactive]
                         [--workers 2] [--ray-address ADDR] [--max-speed 1.0]

Each world runs in lcfusion's 2D kinematic simulator (Jackal-sized disc of radius 0.33 m,
270° laser with 0.5° beams and 10 m range; see ``lcfusion.adapters.sim.barn``), once per
controller, from the BARN start to within 1 m of the BARN goal, with BARN's 100 s timeout;
the first contact ends a run as a collision (``lcfusion.app.barn``, on the mission loop).
The controllers: ``thesis`` (the thesis' field), ``lcfusion`` (the map planner's subgoals for
lcfusion's field, the default) and ``lcfusion-reactive`` (lcfusion's field alone, its
default before the planner). ``--noise`` runs every world with a noisy laser (σ = 2 cm, 2 %
of beams dropped) and drifting odometry (1 % of distance, 0.5°/m), seeded by the world.
Prints a table, writes ``episodes.csv`` (one row per world and controller),
``success_by_difficulty.png`` (success against BARN's difficulty rank) and trajectory plots
of a few worlds to ``--out``, and with ``--json`` prints
``{"thesis": {"success", "collisions", "timeouts", "no_path", "metric"}, "lcfusion": {...},
"lcfusion-reactive": {...}, "worlds": N, "noise": bool}`` as its last line. The worlds are
independent tasks on lcfusion's worker pool
(:func:`lcfusion.app.bootstrap.worker_pool`): Ray actors for ``--workers`` > 1 (a local
instance, or the cluster of ``--ray-address``), this process for one; the figures do not
depend on the number of workers.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from lcfusion.adapters.render import plot_map, plot_success_by_difficulty
from lcfusion.adapters.sim.barn import (
    BARN_GOAL,
    BARN_ROBOT_RADIUS_M,
    BARN_START,
    BarnWorlds,
    barn_controllers,
)
from lcfusion.adapters.sim.maps import world2d_map
from lcfusion.app.barn import BarnEpisode, run_barn_episode
from lcfusion.app.bootstrap import worker_pool

DATA_DIR = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "barn"
CONTROLLERS = ("thesis", "lcfusion", "lcfusion-reactive")


def parse_worlds(text: str) -> list[int]:
    """``"0-299"``, ``"3"`` or ``"0-9,20,30-31"`` → sorted world indices."""
    indices: set[int] = set()
    for part in text.split(","):
        if "-" in part:
            low, high = part.split("-", 1)
            indices.update(range(int(low), int(high) + 1))
        elif part.strip():
            indices.add(int(part))
    return sorted(indices)


def _no_state() -> None:
    """A BARN worker needs no state of its own: each task loads its world."""


def _run_world(
    _state: None, task: tuple[Path, int, float, bool, bool, tuple[str, ...]]
) -> dict[str, BarnEpisode]:
    data_dir, index, max_speed, record, noisy, names = task
    worlds = BarnWorlds(data_dir)
    configs = barn_controllers(max_speed)
    return {
        name: run_barn_episode(worlds, index, configs[name], record, noisy=noisy) for name in names
    }


def summarise(episodes: list[BarnEpisode]) -> dict[str, Any]:
    """Success rate, collision and timeout counts, and the mean BARN metric."""
    n = max(len(episodes), 1)
    return {
        "success": round(sum(e.status == "success" for e in episodes) / n, 4),
        "collisions": sum(e.status == "collision" for e in episodes),
        "timeouts": sum(e.status == "timeout" for e in episodes),
        "no_path": sum(e.status == "no_path" for e in episodes),
        "metric": round(sum(e.metric for e in episodes) / n, 4),
    }


def _write_outputs(
    args: argparse.Namespace,
    names: tuple[str, ...],
    results: list[dict[str, BarnEpisode]],
    sensing: str,
    plotted: set[int],
) -> None:
    """``episodes.csv``, ``success_by_difficulty.png`` and the plotted worlds' paths."""
    args.out.mkdir(parents=True, exist_ok=True)
    data = BarnWorlds(args.data)
    difficulty = [data.difficulty(r[names[0]].world) for r in results]
    with (args.out / "episodes.csv").open("w", encoding="utf-8") as table:
        table.write("world,controller,status,time_s,path_length_m,metric,stalls,difficulty\n")
        for result, hardness in zip(results, difficulty, strict=True):
            for name in names:
                e = result[name]
                table.write(
                    f"{e.world},{name},{e.status},{e.time_s:.2f},{e.path_length_m:.3f},"
                    f"{e.metric:.4f},{e.stalls},{hardness:.4f}\n"
                )
    plot = plot_success_by_difficulty(
        args.out / "success_by_difficulty.png",
        difficulty,
        {name: [r[name].status == "success" for r in results] for name in names},
        "difficulty: 1 / mean clearance of the reference path (1/m)",
        title=f"BARN, {sensing}: success against difficulty ({len(results)} worlds)",
    )
    print(f"wrote {plot}")
    for result in results:
        index = result[names[0]].world
        if index not in plotted:
            continue
        path = plot_map(
            args.out / f"barn_world_{index:03d}.png",
            world2d_map(data.world(index)),
            {
                f"{name} ({result[name].status}, {result[name].time_s:.1f} s)": result[
                    name
                ].trajectory
                for name in names
            },
            BARN_START,
            BARN_GOAL,
            title=f"BARN world {index}",
            robot_radius_m=BARN_ROBOT_RADIUS_M,
        )
        print(f"wrote {path}")


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--worlds", default="0-299", help="world indices, e.g. 0-299 or 0,5,9")
    parser.add_argument("--json", action="store_true", help="print the JSON summary last")
    parser.add_argument("--out", type=Path, default=Path("out/barn"), help="plot folder")
    parser.add_argument("--plots", default="0,1,299", help="worlds whose paths are plotted")
    parser.add_argument("--workers", type=int, default=2, help="Ray workers (1: this process)")
    parser.add_argument("--ray-address", help="join a Ray cluster (auto, HOST:PORT, ray://...)")
    parser.add_argument("--max-speed", type=float, default=1.0, help="speed cap, m/s")
    parser.add_argument(
        "--noise", action="store_true", help="noisy laser and drifting odometry (seeded)"
    )
    parser.add_argument(
        "--controllers",
        default=",".join(CONTROLLERS),
        help=f"comma-separated, of {', '.join(CONTROLLERS)}",
    )
    parser.add_argument("--data", type=Path, default=DATA_DIR, help="BARN data folder")
    args = parser.parse_args(argv)

    names = tuple(name.strip() for name in args.controllers.split(",") if name.strip())
    unknown = sorted(set(names) - set(CONTROLLERS))
    if unknown or not names:
        print(
            f"error: --controllers: unknown {', '.join(unknown) or '(none given)'}; "
            f"choose from {', '.join(CONTROLLERS)}",
            file=sys.stderr,
        )
        return 2
    worlds = parse_worlds(args.worlds)
    plotted = set(parse_worlds(args.plots)) & set(worlds)
    BarnWorlds(args.data)  # fail early, in this process, when the data is missing
    tasks = [(args.data, i, args.max_speed, i in plotted, args.noise, names) for i in worlds]
    start = time.perf_counter()
    pool = worker_pool(_no_state, _run_world, args.workers, args.ray_address)
    try:
        outcomes = pool.run(tasks)
    finally:
        pool.close()
    wall = time.perf_counter() - start
    failed = [f"world {tasks[o.index][1]}: {o.error}" for o in outcomes if not o.ok]
    if failed:
        print(f"error: {len(failed)} worlds failed: {'; '.join(failed)}", file=sys.stderr)
        return 2
    results = [o.value for o in outcomes if o.value is not None]

    summary: dict[str, Any] = {name: summarise([r[name] for r in results]) for name in names}
    summary["worlds"] = len(worlds)
    summary["noise"] = args.noise
    sensing = "noisy sensing" if args.noise else "perfect sensing"
    print(f"BARN: {len(worlds)} worlds, {sensing}, {args.workers} workers, {wall:.1f} s wall")
    print(
        f"{'controller':<18} {'success':>8} {'collisions':>10} {'timeouts':>9} "
        f"{'no path':>8} {'metric':>7}"
    )
    for name in names:
        s = summary[name]
        print(
            f"{name:<18} {s['success']:>8.3f} {s['collisions']:>10d} {s['timeouts']:>9d} "
            f"{s['no_path']:>8d} {s['metric']:>7.4f}"
        )
    _write_outputs(args, names, results, sensing, plotted)
    if args.json:
        print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
