"""``lcfusion localise``: cluster one scan (and propose boxes when a camera is given)."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from lcfusion.app.localisation import ENGINES

__all__ = ["localise_command", "register"]


def register(subparsers: Any) -> None:
    """Add the ``localise`` command."""
    parser = subparsers.add_parser(
        "localise",
        help="cluster one laser scan into objects (no camera image needed)",
        description=(
            "Drop invalid beams, run DBSCAN on the chosen features and print every cluster "
            "(nearest first). With --camera and --extrinsic, clusters get pixel spans and the "
            "selected ones get box proposals."
        ),
    )
    parser.add_argument("--scan", type=Path, required=True, help="scan .json or .pcd")
    parser.add_argument("--camera", type=Path, help="ROS camera_info YAML")
    parser.add_argument("--extrinsic", type=Path, help="laser→camera YAML")
    parser.add_argument("--eps", type=float, default=0.1, help="DBSCAN eps, metres (0.1)")
    parser.add_argument("--min-samples", type=int, default=3, help="DBSCAN min_samples (3)")
    parser.add_argument("--features", choices=("thesis", "xy"), default="thesis")
    parser.add_argument(
        "--engine",
        choices=ENGINES,
        default="numpy",
        help="localisation engine (numpy: one scan does not repay numba's load time)",
    )
    parser.add_argument("--all", action="store_true", help="propose boxes for every cluster")
    parser.add_argument("--plot", type=Path, help="write a top-down PNG of the clusters here")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    parser.set_defaults(handler=localise_command)


def localise_command(args: argparse.Namespace) -> int:
    """Run the localisation stage on one scan file and print the clusters."""
    from pydantic import ValidationError

    from lcfusion.adapters.formats.records import cluster_record
    from lcfusion.adapters.formats.scan_file import load_scan
    from lcfusion.app.localisation import localise
    from lcfusion.core.clustering import ClusteringConfig, select_clusters
    from lcfusion.core.proposals import propose_boxes
    from lcfusion.errors import ConfigError, describe_validation_error

    try:
        config = ClusteringConfig(
            eps_m=args.eps, min_samples=args.min_samples, features=args.features, engine=args.engine
        )
    except ValidationError as err:
        raise ConfigError(f"invalid clustering options: {describe_validation_error(err)}") from err
    if (args.camera is None) != (args.extrinsic is None):
        raise ConfigError("--camera and --extrinsic go together: give both or neither")
    scan = load_scan(args.scan)
    camera = extrinsic = None
    if args.camera is not None:
        from lcfusion.app.bootstrap import load_calibration

        camera, extrinsic = load_calibration(args.camera, args.extrinsic)
    clusters = localise(scan, extrinsic, camera, config)
    records: list[dict[str, object]] = []
    selected = (
        {c.label for c in select_clusters(clusters, "all" if args.all else "closest")}
        if camera is not None
        else set()
    )
    for cluster in clusters:
        record = cluster_record(cluster)
        record["width_m"] = cluster.width_m
        record["pixel_span_u"] = list(cluster.pixel_span_u) if cluster.pixel_span_u else None
        if camera is not None and extrinsic is not None and cluster.label in selected:
            record["proposals"] = [
                box.as_xyxy() for box in propose_boxes(cluster, camera, extrinsic)
            ]
        records.append(record)
    if args.plot is not None:
        from lcfusion.adapters.formats.image import save_image_rgb
        from lcfusion.adapters.render import draw_topdown

        save_image_rgb(draw_topdown(scan, clusters, selected=sorted(selected)), args.plot)
    if args.json:
        print(json.dumps({"clusters": records}))
        return 0
    print(f"{len(clusters)} clusters in {args.scan}")
    for cluster, record in zip(clusters, records, strict=True):
        boxes = record.get("proposals")
        bearing_deg = math.degrees(cluster.bearing_rad)
        print(
            f"  {cluster.label:2d}: {cluster.n_points:4d} points"
            f"  nearest {cluster.nearest_m:6.2f} m  bearing {bearing_deg:+7.1f} deg"
            f"  width {cluster.width_m:5.2f} m" + (f"  boxes {boxes}" if boxes else "")
        )
    return 0
