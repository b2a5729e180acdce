"""``lcfusion eval sim`` and ``lcfusion eval bag``: detection quality against ground truth.

``eval sim`` renders generated scenes (and any scenario YAML) in the simulator, runs every
preset on the same frames and writes ``report.md``, ``metrics.json``, plots, the worst frames
and each scene's ``ground_truth.jsonl`` beside its detections into ``--out``; with ``--json``
the last line of stdout is ``{"presets": {NAME: {...}}}``. ``--workers N`` evaluates N scenes
at once on Ray workers (the same figures). ``eval bag`` scores the laser
clusters of a bag against labelled positions; with ``--json`` its last line is
``{"recall", "unlabelled_clusters_per_scan", "scans", ...}``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

__all__ = ["eval_bag_command", "eval_sim_command", "register"]


def register(subparsers: Any) -> None:
    """Add ``eval sim`` and ``eval bag``."""
    parser = subparsers.add_parser(
        "eval",
        help="measure detection quality against ground truth (simulated scenes, labelled bags)",
        description="Measure the detector against ground truth: `eval sim` or `eval bag`.",
    )
    groups = parser.add_subparsers(dest="eval_command", metavar="{sim,bag}")
    parser.set_defaults(handler=lambda _args: _usage(parser))

    sim = groups.add_parser(
        "sim",
        help="score detector presets on generated simulator scenes with ground truth",
        description=(
            "Generate seeded scenes (rooms of 3-10 textured objects and distractors, static "
            "poses or a driven path), add any scenario YAML, run each preset on the same "
            "frames and write report.md, metrics.json, plots and the worst frames to --out."
        ),
    )
    sim.add_argument(
        "--scenes", type=int, help="generated scenes (default 20, or 0 with --scenario)"
    )
    sim.add_argument("--seed", type=int, default=0, help="seed of the scene generator (0)")
    sim.add_argument(
        "--walkers",
        type=int,
        default=0,
        metavar="N",
        help="add N walkers (person-sized cylinders walking back and forth) to every "
        "generated scene, for the tracking figures (0)",
    )
    sim.add_argument(
        "--scenario",
        action="append",
        default=[],
        metavar="FILE",
        help="also evaluate this scenario YAML or bundled name (repeatable)",
    )
    sim.add_argument(
        "--preset",
        action="append",
        choices=("thesis", "lcfusion"),
        help="a named preset (repeatable; default: thesis and lcfusion)",
    )
    sim.add_argument(
        "--config",
        action="append",
        default=[],
        type=Path,
        metavar="YAML",
        help="a detector settings file as one more preset, named by its stem (repeatable)",
    )
    sim.add_argument(
        "--model",
        help="classifier (name, .onnx file or model directory) for every preset whose "
        "settings name none",
    )
    sim.add_argument(
        "--save-crops",
        type=Path,
        metavar="DIR",
        help="write each preset's chosen crops (PNG + JSON sidecar) to DIR/<scene>/<preset>/",
    )
    sim.add_argument(
        "--objects",
        type=Path,
        help="folder of <wnid>_<class>.JPEG photos (default: ../shared/data/objects if found)",
    )
    sim.add_argument("--out", type=Path, default=Path("out/eval"), help="output folder")
    sim.add_argument("--gallery", type=int, default=8, help="worst frames kept per preset (8)")
    sim.add_argument(
        "--mcap",
        action="store_true",
        help="also write scenes/<scene>/detections_<preset>.mcap for Foxglove",
    )
    sim.add_argument(
        "--workers",
        type=int,
        default=1,
        metavar="N",
        help=(
            "scenes evaluated at once (1: in this process; more: on Ray workers, "
            "pip install 'lcfusion[ray]'); the figures are the same"
        ),
    )
    sim.add_argument(
        "--ray-address",
        metavar="ADDR",
        help=(
            "Ray cluster for the workers: 'auto' (the one `ray start` made here), HOST:PORT or "
            "ray://HOST:PORT (default: a local Ray instance started and stopped for the command)"
        ),
    )
    sim.add_argument("--json", action="store_true", help="print the headline figures as JSON")
    sim.add_argument("--quiet", action="store_true", help="no progress lines")
    sim.set_defaults(handler=eval_sim_command)

    bag = groups.add_parser(
        "bag",
        help="score laser clusters against labelled positions in a ROS 1 or ROS 2 bag",
        description=(
            "Cluster every scan and match the clusters' centroids one-to-one to labelled "
            "positions (a PoseArray per scan, paired by order) within --radius; without "
            "--labels, count clusters per scan on every LaserScan topic."
        ),
    )
    bag.add_argument(
        "bag", type=Path, help="ROS 1 .bag, rosbag2 folder, metadata.yaml or .mcap file"
    )
    bag.add_argument("--labels", metavar="TOPIC", help="PoseArray topic of labelled positions")
    bag.add_argument("--scan-topic", help="LaserScan topic (default: the bag's only one)")
    bag.add_argument("--radius", type=float, default=0.15, help="match radius, metres (0.15)")
    bag.add_argument("--config", type=Path, help="detector settings YAML (its clustering)")
    bag.add_argument(
        "--preset",
        choices=("thesis", "lcfusion"),
        default="lcfusion",
        help="whose clustering (default lcfusion)",
    )
    bag.add_argument(
        "--tracks",
        action="store_true",
        help="also track the clusters (the tracking: section of --config) and score the "
        "tracks: labels covered by a confirmed track within --radius, id switches",
    )
    bag.add_argument("--json", action="store_true", help="print the figures as JSON")
    bag.set_defaults(handler=eval_bag_command)


def _usage(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return 1


def _progress(quiet: bool) -> Any:
    if quiet:
        return None

    def report(scene: str, done: int, total: int) -> None:
        line = f"scenes {done}/{total} (last: {scene})"
        print(f"\r{line:<60}", end="", file=sys.stderr, flush=True)

    return report


def _print_table(headline: dict[str, dict[str, Any]]) -> None:
    def cell(value: Any) -> str:
        return (
            "–" if value is None else (f"{value:.3f}" if isinstance(value, float) else str(value))
        )

    keys = ("precision", "recall", "f1", "label_accuracy", "box_iou_mean", "box_iou_ge_0_7")
    print(f"{'preset':<12}" + "".join(f"{k:>16}" for k in keys))
    for name, figures in headline.items():
        print(f"{name:<12}" + "".join(f"{cell(figures[k]):>16}" for k in keys))


def eval_sim_command(args: argparse.Namespace) -> int:
    """Run ``lcfusion eval sim``."""
    from lcfusion.app.bootstrap import evaluate_sim
    from lcfusion.app.evaluation import EvalSimOptions

    options = EvalSimOptions(
        scenes=args.scenes,
        walkers=args.walkers,
        seed=args.seed,
        scenarios=tuple(args.scenario),
        presets=tuple(args.preset or ("thesis", "lcfusion")),
        configs=tuple(args.config),
        model=args.model,
        objects=args.objects,
        out_dir=args.out,
        gallery_size=args.gallery,
        mcap=args.mcap,
        workers=args.workers,
        ray_address=args.ray_address,
    )
    result = evaluate_sim(
        options, progress=_progress(args.quiet or args.json), save_crops=args.save_crops
    )
    if not (args.quiet or args.json):
        print(file=sys.stderr)
    headline = result.headline()
    _print_table(headline)
    if not result.tracking:
        from lcfusion.adapters.mot import MOT_INSTALL_HINT

        print(
            f"note: no tracking figures: they need motmetrics, {MOT_INSTALL_HINT}", file=sys.stderr
        )
    print(f"report in {args.out / 'report.md'}")
    if args.json:
        print(json.dumps({"presets": headline}, allow_nan=False))
    return 0


def eval_bag_command(args: argparse.Namespace) -> int:
    """Run ``lcfusion eval bag``."""
    from lcfusion.app.bootstrap import evaluate_bag_preset

    result = evaluate_bag_preset(
        args.bag,
        labels_topic=args.labels,
        scan_topic=args.scan_topic,
        preset=args.preset,
        config_path=args.config,
        radius_m=args.radius,
        tracks=args.tracks,
    )
    document = result.as_json()
    recall = document.get("recall")
    print(
        f"scans: {document['scans']}   recall: {'–' if recall is None else f'{recall:.3f}'}   "
        f"unlabelled clusters per scan: {document['unlabelled_clusters_per_scan']:.2f}"
    )
    if result.tracks is not None:
        coverage = result.tracks.coverage
        print(
            f"tracks: coverage {'–' if coverage is None else f'{coverage:.3f}'} "
            f"({result.tracks.covered} of {result.tracks.labels} labels)   "
            f"id switches: {result.tracks.id_switches}   tracks: {result.tracks.tracks}"
        )
    if args.json:
        print(json.dumps(document, allow_nan=False))
    return 0
