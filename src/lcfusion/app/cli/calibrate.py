"""``lcfusion calibrate camera|extrinsic|check``: intrinsics, laser→camera extrinsic, overlay."""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from lcfusion.errors import CalibrationError

if TYPE_CHECKING:
    from lcfusion.core.calibration.extrinsic import BoardExtrinsicCalibration
    from lcfusion.core.calibration.zhang import Rejection
    from lcfusion.core.types import Extrinsic, Transform3D

__all__ = ["camera_command", "check_command", "extrinsic_command", "register"]


def register(subparsers: Any) -> None:
    """Add ``calibrate`` with its ``camera``, ``extrinsic`` and ``check`` sub-commands."""
    calibrate = subparsers.add_parser(
        "calibrate",
        help="camera intrinsics, laser→camera extrinsic, overlay check",
        description="Calibrate the camera and the laser→camera extrinsic, and check the result.",
    )
    commands = calibrate.add_subparsers(dest="calibrate_command", metavar="WHAT", required=True)

    camera = commands.add_parser(
        "camera",
        help="intrinsics from chessboard images (Zhang's method)",
        description=(
            "Detect a chessboard in each image, calibrate (OpenCV calibrateCamera or fisheye), "
            "report used/rejected images, RMS and coverage, and write ROS camera_info YAML."
        ),
    )
    camera.add_argument("images", nargs="+", type=Path, help="calibration images")
    camera.add_argument("--pattern", required=True, help="inner corners COLSxROWS, e.g. 9x6")
    camera.add_argument("--square", type=float, default=1.0, help="square size, metres")
    camera.add_argument("--model", choices=("pinhole", "fisheye"), default="pinhole")
    camera.add_argument("--camera-name", default="camera", help="camera_name in the YAML")
    camera.add_argument("--out", type=Path, help="camera_info YAML to write")
    camera.add_argument("--json", action="store_true", help="print one JSON object")
    camera.set_defaults(handler=camera_command)

    extrinsic = commands.add_parser(
        "extrinsic",
        help="laser→camera extrinsic: measured, from correspondences, or from a board",
        description=(
            "Exactly one of: --measured X Y Z (camera position in the laser frame, optional "
            "--rpy; or --thesis for the thesis' translation-only T), --pairs FILE (a table "
            "'x_laser y_laser u v', solved by PnP), or --board-pairs DIR (checkerboard image + "
            "scan pairs, point-to-plane least squares)."
        ),
    )
    source = extrinsic.add_mutually_exclusive_group(required=True)
    source.add_argument("--measured", type=float, nargs=3, metavar=("X", "Y", "Z"))
    source.add_argument("--pairs", type=Path, help="correspondence table x_laser y_laser u v")
    source.add_argument("--board-pairs", type=Path, help="folder of board image + scan pairs")
    extrinsic.add_argument(
        "--rpy",
        type=float,
        nargs=3,
        default=(0.0, 0.0, 0.0),
        metavar=("ROLL", "PITCH", "YAW"),
        help="with --measured: camera body orientation in the laser frame, radians",
    )
    extrinsic.add_argument(
        "--thesis",
        action="store_true",
        help="with --measured: X Y Z is the thesis' translation T (translation-only convention)",
    )
    extrinsic.add_argument("--camera", type=Path, help="ROS camera_info YAML")
    extrinsic.add_argument("--ransac", action="store_true", help="with --pairs: reject outliers")
    extrinsic.add_argument("--ransac-threshold", type=float, default=4.0, help="pixels")
    extrinsic.add_argument("--pattern", help="with --board-pairs: inner corners, e.g. 8x11")
    extrinsic.add_argument("--square", type=float, help="with --board-pairs: square size, m")
    extrinsic.add_argument(
        "--initial", type=Path, help="with --board-pairs: rough extrinsic YAML to start from"
    )
    extrinsic.add_argument(
        "--initial-position",
        type=float,
        nargs=3,
        default=(0.0, 0.0, 0.0),
        metavar=("X", "Y", "Z"),
        help="with --board-pairs: rough camera position in the laser frame, metres",
    )
    extrinsic.add_argument(
        "--initial-rpy",
        type=float,
        nargs=3,
        default=(0.0, 0.0, 0.0),
        metavar=("ROLL", "PITCH", "YAW"),
        help="with --board-pairs: rough camera orientation in the laser frame, radians",
    )
    extrinsic.add_argument(
        "--dof",
        choices=("auto", "full", "in_plane"),
        default="auto",
        help="with --board-pairs: parameters to solve (auto: in_plane for vertical boards)",
    )
    extrinsic.add_argument("--out", type=Path, help="extrinsic YAML to write")
    extrinsic.add_argument("--json", action="store_true", help="print one JSON object")
    extrinsic.set_defaults(handler=extrinsic_command)

    check = commands.add_parser(
        "check",
        help="draw the projected scan on its image",
        description="Project a scan onto an image with a calibration, coloured by range.",
    )
    check.add_argument("--scan", type=Path, required=True, help="scan (.json or .pcd)")
    check.add_argument("--image", type=Path, required=True, help="the image taken with it")
    check.add_argument("--camera", type=Path, required=True, help="ROS camera_info YAML")
    check.add_argument("--extrinsic", type=Path, required=True, help="extrinsic YAML")
    check.add_argument("--out", type=Path, default=Path("overlay.png"), help="PNG to write")
    check.add_argument("--json", action="store_true", help="print one JSON object")
    check.set_defaults(handler=check_command)


def _print_json(record: dict[str, object]) -> None:
    print(json.dumps(record, indent=2, allow_nan=False))


def camera_command(args: argparse.Namespace) -> int:
    """Calibrate intrinsics from chessboard images; print the report, write the YAML."""
    from lcfusion.adapters.formats.camera_info import save_camera_info
    from lcfusion.app.calibration import calibrate_camera_files, camera_record
    from lcfusion.core.calibration.zhang import BoardSpec, parse_pattern

    cols, rows = parse_pattern(args.pattern)
    result = calibrate_camera_files(
        args.images, BoardSpec(cols, rows, args.square), args.model, args.camera_name
    )
    if args.out is not None:
        save_camera_info(result.camera, args.out, args.camera_name)
    record = camera_record(result)
    if args.json:
        _print_json({**record, "out": None if args.out is None else str(args.out)})
        return 0
    camera = result.camera
    print(f"images:    {len(result.used)} used, {len(result.rejected)} rejected")
    for rejection in result.rejected:
        print(f"  rejected {rejection.file}: {rejection.reason}")
    print(f"model:     {camera.distortion_model.value}, {camera.width_px}x{camera.height_px}")
    print(f"fx fy:     {camera.fx:.3f} {camera.fy:.3f} px")
    print(f"cx cy:     {camera.cx:.3f} {camera.cy:.3f} px")
    print(f"distortion {[round(float(v), 6) for v in camera.distortion]}")
    print(f"RMS:       {result.rms_px:.4f} px")
    worst = sorted(zip(result.per_image_rms_px, result.used, strict=True), reverse=True)
    for rms, name in worst:
        print(f"  {name:<32} {rms:.4f} px")
    cov = result.coverage
    print(f"coverage:  x {cov.x:.2f}  y {cov.y:.2f}  size {cov.size:.2f}  skew {cov.skew:.2f}")
    for warning in result.warnings:
        print(f"warning:   {warning}")
    if args.out is not None:
        print(f"wrote {args.out}")
    return 0


def _initial_transform(args: argparse.Namespace) -> Transform3D:
    from lcfusion.adapters.formats.extrinsic import load_extrinsic
    from lcfusion.core.calibration.extrinsic import measured_extrinsic
    from lcfusion.core.types import ProjectionConvention

    if args.initial is not None:
        initial = load_extrinsic(args.initial)
        if initial.convention is not ProjectionConvention.OPTICAL:
            raise CalibrationError(
                f"--initial {args.initial} must be an optical extrinsic (translation + rotation)"
            )
        return initial.laser_to_camera
    return measured_extrinsic(args.initial_position, args.initial_rpy).laser_to_camera


@dataclass
class _ExtrinsicOutcome:
    extrinsic: Extrinsic
    record: dict[str, object]
    rmse_px: float | None = None
    n: int = 0
    board_result: BoardExtrinsicCalibration | None = None
    rejected: list[Rejection] = field(default_factory=list)


def _solve_extrinsic(args: argparse.Namespace) -> _ExtrinsicOutcome:
    from lcfusion.adapters.formats.camera_info import load_camera_info
    from lcfusion.app.calibration import (
        board_extrinsic_record,
        correspondence_extrinsic_record,
        extrinsic_from_board_folder,
        extrinsic_from_pair_file,
        extrinsic_record,
    )
    from lcfusion.core.calibration.extrinsic import DegreesOfFreedom, measured_extrinsic
    from lcfusion.core.calibration.zhang import BoardSpec, parse_pattern
    from lcfusion.core.types import Extrinsic

    if args.measured is not None:
        if args.thesis:
            extrinsic = Extrinsic.thesis(tuple(args.measured))
        else:
            extrinsic = measured_extrinsic(args.measured, args.rpy)
        record = {**extrinsic_record(extrinsic), "rmse_px": None, "n": 0, "method": "measured"}
        return _ExtrinsicOutcome(extrinsic, record)
    if args.camera is None:
        raise CalibrationError("--pairs and --board-pairs need --camera CAMERA_INFO.yaml")
    camera = load_camera_info(args.camera)
    if args.pairs is not None:
        pnp = extrinsic_from_pair_file(args.pairs, camera, args.ransac, args.ransac_threshold)
        record = correspondence_extrinsic_record(pnp)
        return _ExtrinsicOutcome(pnp.extrinsic, record, pnp.rmse_px, pnp.n)
    if args.pattern is None or args.square is None:
        raise CalibrationError("--board-pairs needs --pattern COLSxROWS and --square M")
    cols, rows = parse_pattern(args.pattern)
    result, rejected = extrinsic_from_board_folder(
        args.board_pairs,
        BoardSpec(cols, rows, args.square),
        camera,
        _initial_transform(args),
        DegreesOfFreedom(args.dof),
    )
    record = board_extrinsic_record(result, rejected)
    return _ExtrinsicOutcome(result.extrinsic, record, result.rmse_px, result.n, result, rejected)


def extrinsic_command(args: argparse.Namespace) -> int:
    """Compute the laser→camera extrinsic one of three ways; print it, write the YAML."""
    from lcfusion.adapters.formats.extrinsic import save_extrinsic

    outcome = _solve_extrinsic(args)
    if args.out is not None:
        save_extrinsic(outcome.extrinsic, args.out)
    if args.json:
        _print_json({**outcome.record, "out": None if args.out is None else str(args.out)})
        return 0
    transform = outcome.extrinsic.laser_to_camera
    convention = outcome.extrinsic.convention.value
    print(f"method:      {outcome.record['method']}  ({convention} convention)")
    print(f"translation: {[round(float(v), 5) for v in transform.translation_m]} m")
    print(f"rotation:    {[round(float(v), 6) for v in transform.as_quaternion()]} (x, y, z, w)")
    position = [round(float(v), 4) for v in transform.inverse().translation_m]
    print(f"camera position in the laser frame: {position} m")
    if outcome.rmse_px is not None:
        print(f"RMSE:        {outcome.rmse_px:.3f} px over n = {outcome.n}")
    board = outcome.board_result
    if board is not None:
        print(f"point-to-plane RMSE: {board.rmse_m * 1000:.2f} mm (solved: {board.dof.value})")
        for pair in board.pairs:
            print(f"  {pair.name:<32} {pair.n_points:>4} hits  {pair.rms_m * 1000:6.2f} mm")
        for warning in board.warnings:
            print(f"warning:     {warning}")
    for rejection in outcome.rejected:
        print(f"  rejected {rejection.file}: {rejection.reason}")
    if args.out is not None:
        print(f"wrote {args.out}")
    return 0


def check_command(args: argparse.Namespace) -> int:
    """Draw the projected scan on the image and write the PNG."""
    from lcfusion.adapters.formats.camera_info import load_camera_info
    from lcfusion.adapters.formats.extrinsic import load_extrinsic
    from lcfusion.adapters.formats.image import save_image_rgb
    from lcfusion.app.calibration import check_overlay

    result = check_overlay(
        args.scan, args.image, load_camera_info(args.camera), load_extrinsic(args.extrinsic)
    )
    save_image_rgb(result.image, args.out)
    record = {
        "out": str(args.out),
        "n_points": result.n_points,
        "n_in_front": result.n_in_front,
        "n_in_image": result.n_in_image,
        "range_min_m": result.range_min_m,
        "range_max_m": result.range_max_m,
    }
    if args.json:
        _print_json(record)
        return 0
    print(
        f"{result.n_in_image} of {result.n_points} scan points project into the image "
        f"({result.n_in_front} in front of the camera)"
    )
    if result.range_min_m is not None and result.range_max_m is not None:
        print(f"ranges shown: {result.range_min_m:.2f} .. {result.range_max_m:.2f} m")
    print(f"wrote {args.out}")
    return 0
