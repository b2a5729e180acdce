"""Synthetic ground truth for calibration tests: board views, 3-D targets, board + scan pairs."""

from __future__ import annotations

import math

import cv2
import numpy as np

from lcfusion.core.calibration.extrinsic import BoardPair, measured_extrinsic
from lcfusion.core.calibration.zhang import BoardDetection, BoardSpec
from lcfusion.core.types import CameraModel, DistortionModel, FloatArray, Transform3D

#: A 640×480 camera with real-looking radial distortion.
PINHOLE = CameraModel(
    np.array([[520.0, 0.0, 322.5], [0.0, 518.0, 241.0], [0.0, 0.0, 1.0]]),
    np.array([-0.21, 0.07, 0.0008, -0.0005, -0.01]),
    640,
    480,
    "cam",
)
#: A fisheye camera (equidistant model).
FISHEYE = CameraModel(
    np.array([[300.0, 0.0, 318.0], [0.0, 301.0, 243.0], [0.0, 0.0, 1.0]]),
    np.array([0.05, -0.01, 0.003, -0.0008]),
    640,
    480,
    "fish",
    DistortionModel.EQUIDISTANT,
)
BOARD = BoardSpec(9, 6, 0.03)
#: The ACFR intrinsics stated in the upstream cam_lidar_2d_icp.py (see the data's SOURCE.md).
ACFR_STATED = CameraModel.from_intrinsics(
    519.26845842,
    518.89359517,
    331.11197675,
    229.43433605,
    640,
    480,
    [0.11418155, 0.19343114, -0.00268067, 0.00371577, -1.09539701],
    "acfr",
)


def project(camera: CameraModel, points_cam: FloatArray) -> FloatArray:
    """Pixels of camera-frame points through OpenCV (the reference model)."""
    zero = np.zeros(3)
    if camera.distortion_model is DistortionModel.EQUIDISTANT:
        uv, _ = cv2.fisheye.projectPoints(
            points_cam.reshape(-1, 1, 3), zero, zero, camera.K, camera.distortion
        )
    else:
        uv, _ = cv2.projectPoints(points_cam, zero, zero, camera.K, camera.distortion)
    result: FloatArray = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    return result


def board_views(
    camera: CameraModel, n_views: int = 14, seed: int = 0, distance_m: float = 0.6
) -> list[tuple[Transform3D, FloatArray]]:
    """Board poses (board → camera) spread over the image, with their exact corner pixels."""
    rng = np.random.default_rng(seed)
    objp = BOARD.object_points()
    centre = objp.mean(axis=0)
    views = []
    while len(views) < n_views:
        rotation = Transform3D.from_rpy(
            rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-0.3, 0.3), [0, 0, 0]
        ).rotation
        position = np.array(
            [rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.2), rng.uniform(0.8, 1.3) * distance_m]
        )
        pose = Transform3D(rotation, position - rotation @ centre, "board", camera.frame_id)
        uv = project(camera, pose.apply(objp))
        inside = (uv[:, 0] > 5) & (uv[:, 0] < camera.width_px - 5)
        inside &= (uv[:, 1] > 5) & (uv[:, 1] < camera.height_px - 5)
        if inside.all():
            views.append((pose, uv))
    return views


def detections(
    camera: CameraModel, views: list[tuple[Transform3D, FloatArray]], noise_px: float = 0.0
) -> list[BoardDetection]:
    """BoardDetections of the views, with optional Gaussian pixel noise."""
    rng = np.random.default_rng(1)
    return [
        BoardDetection(
            f"view{i}.png",
            (camera.width_px, camera.height_px),
            uv + rng.normal(0.0, noise_px, uv.shape) if noise_px else uv.copy(),
        )
        for i, (_, uv) in enumerate(views)
    ]


def render_board(board: BoardSpec, pose: Transform3D, camera: CameraModel) -> np.ndarray:
    """A grayscale image of a chessboard (with a white border) seen from ``pose`` (pinhole only)."""
    px_per_square = 40
    cols, rows = board.cols + 1, board.rows + 1  # squares
    border = px_per_square
    texture = np.full(
        (rows * px_per_square + 2 * border, cols * px_per_square + 2 * border), 255, np.uint8
    )
    for r in range(rows):
        for c in range(cols):
            if (r + c) % 2 == 0:
                y0, x0 = border + r * px_per_square, border + c * px_per_square
                texture[y0 : y0 + px_per_square, x0 : x0 + px_per_square] = 0
    # Texture pixel (x, y) ↔ board point: the first inner corner sits at texture
    # (border + px_per_square, border + px_per_square).
    scale = board.square_m / px_per_square
    origin = border + px_per_square
    tex_corners = (
        np.array(
            [
                [0, 0],
                [texture.shape[1], 0],
                [texture.shape[1], texture.shape[0]],
                [0, texture.shape[0]],
            ],
            dtype=np.float64,
        )
        - 0.5
    )
    board_pts = np.c_[(tex_corners - origin + 0.5) * scale, np.zeros(4)]
    img_pts = project(camera, pose.apply(board_pts))
    homography = cv2.getPerspectiveTransform(
        tex_corners.astype(np.float32), img_pts.astype(np.float32)
    )
    image = cv2.warpPerspective(
        texture,
        homography,
        (camera.width_px, camera.height_px),
        flags=cv2.INTER_AREA,
        borderValue=128,
    )
    return np.asarray(image, dtype=np.uint8)


def dlt_target(n: int = 40, seed: int = 0) -> FloatArray:
    """(n, 3) points filling a 1 m box 2–3 m in front of the origin (world = laser-like frame)."""
    rng = np.random.default_rng(seed)
    return np.c_[rng.uniform(-0.5, 0.5, n), rng.uniform(-0.5, 0.5, n), rng.uniform(2.0, 3.0, n)]


#: The laser → camera ground truth of the extrinsic tests: camera 0.3 m above the laser and
#: 5 cm ahead, pitched 0.1 rad down and yawed 0.05 rad.
TRUE_EXTRINSIC = measured_extrinsic([0.05, 0.02, 0.3], [0.01, 0.1, 0.05]).laser_to_camera


def scan_points(
    boards_laser: list[tuple[Transform3D, tuple[float, float]]],
    n_beams: int = 541,
    wall_x_m: float = 6.0,
) -> FloatArray:
    """Ray-cast a 270° planar scan (z = 0) against board rectangles and a wall at x = wall_x_m.

    Each board is (board → laser transform, (width_m, height_m)) with the rectangle spanning
    [−w/2, w/2] × [−h/2, h/2] around the board frame's origin.
    """
    bearings = np.linspace(-math.radians(135), math.radians(135), n_beams)
    directions = np.c_[np.cos(bearings), np.sin(bearings), np.zeros(n_beams)]
    best = np.full(n_beams, np.inf)
    forward = directions[:, 0] > 1e-6
    best[forward] = wall_x_m / directions[forward, 0]
    for pose, (width, height) in boards_laser:
        normal = pose.rotation[:, 2]
        offset = float(normal @ pose.translation_m)
        denom = directions @ normal
        with np.errstate(divide="ignore", invalid="ignore"):
            t = offset / denom
        hit = directions * t[:, None]
        local = pose.inverse().apply(hit)
        ok = (t > 0) & (np.abs(local[:, 0]) <= width / 2) & (np.abs(local[:, 1]) <= height / 2)
        best = np.where(ok & (t < best), t, best)
    valid = np.isfinite(best)
    result: FloatArray = directions[valid] * best[valid, None]
    return result


def board_pairs(
    tilts_rad: list[tuple[float, float]],
    transform: Transform3D = TRUE_EXTRINSIC,
    board: BoardSpec = BOARD,
    noise_m: float = 0.0,
    seed: int = 0,
) -> list[BoardPair]:
    """One board + scan pair per (yaw, pitch) of the board, 2 m ahead of the laser.

    The physical board is the pattern plus a 10 cm margin; its centre is at the scan's height
    so the scan crosses it. Board poses are expressed in the camera frame of ``transform``.
    """
    rng = np.random.default_rng(seed)
    objp = board.object_points()
    pattern_centre = objp.mean(axis=0)
    width = float(objp[:, 0].max()) + 2 * board.square_m + 0.2
    height = float(objp[:, 1].max()) + 2 * board.square_m + 0.2
    pairs = []
    for i, (yaw, pitch) in enumerate(tilts_rad):
        # Board axes in the laser frame: z (normal) away from the laser, x horizontal, y down.
        facing = Transform3D.from_rpy(0.0, pitch, yaw, [0, 0, 0]).rotation
        normal = facing @ np.array([1.0, 0.0, 0.0])
        x_axis = facing @ np.array([0.0, -1.0, 0.0])
        y_axis = np.cross(normal, x_axis)
        rotation = np.c_[x_axis, y_axis, normal]
        centre = np.array([2.0 + 0.2 * i, 0.4 * math.sin(2.0 * i), 0.0])
        rect = Transform3D(rotation, centre, "board_centre", "laser")
        points = scan_points([(rect, (width, height))])
        points = points + rng.normal(0.0, noise_m, points.shape) * [1, 1, 0] if noise_m else points
        board_to_laser = Transform3D(rotation, centre - rotation @ pattern_centre, "board", "laser")
        board_to_camera = Transform3D(
            transform.rotation @ board_to_laser.rotation,
            transform.rotation @ board_to_laser.translation_m + transform.translation_m,
            "board",
            "cam",
        )
        pairs.append(BoardPair(f"pair{i}", board_to_camera, points))
    return pairs
