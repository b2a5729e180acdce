"""Files for calibration: images, laser↔pixel correspondence tables, and board pair folders.

* Images are read with OpenCV (any format ``cv2.imread`` knows) and converted to grayscale.
* A correspondence table is whitespace-separated text, one correspondence per line:
  ``x_laser y_laser u v`` (metres in the laser frame, pixels); ``#`` starts a comment.
* A board-pair folder holds image + scan pairs of a checkerboard seen by both sensors, either
  as ``images/`` and ``lasers/`` sub-folders (the ACFR layout; files paired by the nearest
  numeric time stamp in their names, else by sorted order) or as files sharing a stem in one
  folder (``0001.png`` + ``0001.pcd``). Scans are PCD files (see
  :mod:`lcfusion.adapters.formats.pcd`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lcfusion.adapters.formats.image import load_image_rgb
from lcfusion.adapters.formats.pcd import load_pcd_points
from lcfusion.core.calibration.extrinsic import BoardPair, board_pose_from_corners
from lcfusion.core.calibration.zhang import BoardDetection, BoardSpec, Rejection, detect_board
from lcfusion.core.types import CameraModel, FloatArray, UInt8Image
from lcfusion.errors import CalibrationError, FormatError, ImageError

__all__ = [
    "IMAGE_SUFFIXES",
    "BoardPairFiles",
    "detect_boards_in_files",
    "find_board_pairs",
    "load_board_pairs",
    "load_correspondences",
    "read_gray",
]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
SCAN_SUFFIXES = (".pcd",)


def read_gray(path: str | Path) -> UInt8Image:
    """Read an image file as an H×W uint8 grayscale array (colour decoded, then converted,
    as OpenCV's calibration samples do).

    Raises:
        ImageError: the file is missing or not an image OpenCV can decode.
    """
    import cv2

    gray = cv2.cvtColor(load_image_rgb(path), cv2.COLOR_RGB2GRAY)
    result: UInt8Image = np.asarray(gray, dtype=np.uint8)
    return result


def detect_boards_in_files(
    paths: Sequence[str | Path], board: BoardSpec, subpix: bool = True
) -> list[BoardDetection]:
    """Detect the chessboard in each image file; unreadable files become rejections.

    Raises:
        FormatError: a named file does not exist (a typo is not a rejected image).
    """
    missing = [str(p) for p in paths if not Path(p).is_file()]
    if missing:
        raise FormatError(
            f"calibration image {missing[0]} does not exist"
            + (f" (nor {len(missing) - 1} more)" if len(missing) > 1 else "")
        )
    detections = []
    for path in paths:
        file = Path(path)
        try:
            gray = read_gray(file)
        except ImageError:
            detections.append(BoardDetection(file.name, (0, 0), None, "unreadable image"))
            continue
        detections.append(detect_board(gray, board, file.name, subpix))
    return detections


def load_correspondences(path: str | Path) -> tuple[FloatArray, FloatArray]:
    """Read a ``x_laser y_laser u v`` table: (N, 2) laser points (metres), (N, 2) pixels.

    Raises:
        FormatError: missing file, a line without 4 numbers (the line number is named).
    """
    file = Path(path)
    try:
        lines = file.read_text(encoding="utf-8").splitlines()
    except OSError as err:
        raise FormatError(f"cannot read correspondence file {file}: {err.strerror}") from err
    rows = []
    for number, line in enumerate(lines, start=1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        parts = text.split()
        try:
            values = [float(p) for p in parts]
        except ValueError as err:
            raise FormatError(f"{file}:{number}: expected numbers 'x y u v', got {text!r}") from err
        if len(values) != 4:
            raise FormatError(
                f"{file}:{number}: expected 4 values 'x_laser y_laser u v', got {len(values)}"
            )
        rows.append(values)
    if not rows:
        raise FormatError(f"correspondence file {file} holds no 'x_laser y_laser u v' rows")
    table = np.asarray(rows, dtype=np.float64)
    return table[:, :2].copy(), table[:, 2:].copy()


@dataclass(frozen=True)
class BoardPairFiles:
    """One image file and the scan file paired with it."""

    image: Path
    scan: Path


def _stamp(path: Path) -> int | None:
    return int(path.stem) if path.stem.isdigit() else None


def find_board_pairs(directory: str | Path) -> list[BoardPairFiles]:
    """Pair the image and scan files of a board-pair folder (see the module docstring).

    Raises:
        FormatError: the folder is missing, or holds no pairs, or unequal numbers of images
            and scans in ``images/`` and ``lasers/``.
    """
    root = Path(directory)
    if not root.is_dir():
        raise FormatError(f"board-pair folder {root} does not exist")
    if (root / "images").is_dir() and (root / "lasers").is_dir():
        images = sorted(
            p for p in (root / "images").iterdir() if p.suffix.lower() in IMAGE_SUFFIXES
        )
        scans = sorted(p for p in (root / "lasers").iterdir() if p.suffix.lower() in SCAN_SUFFIXES)
        if len(images) != len(scans) or not images:
            raise FormatError(
                f"{root}: images/ holds {len(images)} images but lasers/ holds {len(scans)} scans"
            )
        image_stamps = [_stamp(p) for p in images]
        scan_stamps = [_stamp(p) for p in scans]
        if all(s is not None for s in image_stamps + scan_stamps):
            pairs = []
            for image, stamp in zip(images, image_stamps, strict=True):
                assert stamp is not None
                nearest = min(scans, key=lambda s: abs((_stamp(s) or 0) - stamp))
                pairs.append(BoardPairFiles(image, nearest))
            return pairs
        return [BoardPairFiles(i, s) for i, s in zip(images, scans, strict=True)]
    by_stem = {p.stem: p for p in root.iterdir() if p.suffix.lower() in SCAN_SUFFIXES}
    pairs = [
        BoardPairFiles(p, by_stem[p.stem])
        for p in sorted(root.iterdir())
        if p.suffix.lower() in IMAGE_SUFFIXES and p.stem in by_stem
    ]
    if not pairs:
        raise FormatError(
            f"{root} holds no image + scan pairs (images/ + lasers/, or NAME.png + NAME.pcd)"
        )
    return pairs


def load_board_pairs(
    directory: str | Path, board: BoardSpec, camera: CameraModel
) -> tuple[list[BoardPair], list[Rejection]]:
    """Read every pair of a board-pair folder: board pose from the image, points from the scan.

    Pairs whose image has no board (or a different size from the camera) are returned as
    rejections.

    Raises:
        FormatError: see :func:`find_board_pairs`; malformed scans.
    """
    pairs: list[BoardPair] = []
    rejected: list[Rejection] = []
    for files in find_board_pairs(directory):
        gray = read_gray(files.image)
        if gray.shape != (camera.height_px, camera.width_px):
            rejected.append(
                Rejection(
                    files.image.name,
                    f"image is {gray.shape[1]}x{gray.shape[0]} but the camera is "
                    f"{camera.width_px}x{camera.height_px}",
                )
            )
            continue
        detection = detect_board(gray, board, files.image.name)
        if detection.corners_px is None:
            rejected.append(Rejection(files.image.name, detection.reason or "no board"))
            continue
        try:
            pose = board_pose_from_corners(detection.corners_px, board, camera)
        except CalibrationError as err:
            rejected.append(Rejection(files.image.name, str(err)))
            continue
        points = load_pcd_points(files.scan)
        pairs.append(BoardPair(files.image.name, pose, points, detection.corners_px))
    return pairs, rejected
