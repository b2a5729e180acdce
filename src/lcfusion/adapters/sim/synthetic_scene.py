"""Synthetic laser + camera scenes: flat "posters" showing real photos, seen by both sensors.

Each :class:`Poster` is a vertical rectangle standing on the floor, facing the laser: centred
at ``bearing_rad`` and ``distance_m`` (laser frame, in the scan plane) and perpendicular to
that ray. The scan is ray-cast against the posters exactly (noise optional); the image is a
plain background with each poster's photo warped onto the poster's projected corners (the
core's :func:`~lcfusion.core.geometry.project_points`, so the camera model and the extrinsic
are those the detector uses). Nearer posters are painted last, so they occlude.

The default rig: a 640×480 camera (f = 500 px, principal point at the centre, no
distortion) 0.2 m above the laser, looking along the laser's X axis; the laser 0.3 m above
the floor (:attr:`SceneRig.laser_height_m`, matching ``ProposalConfig.laser_height_m``).

Used by the tests, the examples and the benchmarks: a scene's ground truth
(:attr:`SyntheticScene.truths`) states each poster's pixel rectangle and nearest range.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from lcfusion.core.geometry import laser_to_camera, project_points
from lcfusion.core.types import (
    CameraModel,
    Extrinsic,
    FloatArray,
    LaserScan,
    Transform3D,
    UInt8Image,
)
from lcfusion.errors import ScanError

__all__ = [
    "LASER_TO_OPTICAL_ROTATION",
    "Poster",
    "PosterTruth",
    "SceneFiles",
    "SceneRig",
    "SyntheticScene",
    "make_scene",
]

#: Rotation taking laser axes (X fwd, Y left, Z up) to optical axes (Z fwd, X right, Y down).
LASER_TO_OPTICAL_ROTATION: FloatArray = np.array(
    [[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]]
)


@dataclass(frozen=True, eq=False)
class Poster:
    """A flat photo standing on the floor, facing the laser.

    Attributes:
        photo: the RGB uint8 picture printed on it (stretched to the poster's size).
        distance_m: range from the laser to the poster's centre line, metres.
        bearing_rad: bearing of the centre line in the laser frame, radians (CCW from X).
        width_m: poster width, metres.
        height_m: poster height above the floor, metres (must exceed the laser's height so
            the scan plane meets it).
    """

    photo: UInt8Image
    distance_m: float
    bearing_rad: float
    width_m: float
    height_m: float


@dataclass(frozen=True)
class SceneRig:
    """The sensors of a synthetic scene.

    Attributes:
        camera: the camera model.
        camera_above_laser_m: height of the camera's centre above the laser, metres.
        laser_height_m: height of the scan plane above the floor, metres.
        angle_min_rad: bearing of the first beam, radians.
        angle_increment_rad: beam spacing, radians.
        n_beams: number of beams.
        range_max_m: the laser's maximum range, metres (beams that hit nothing return NaN).
    """

    camera: CameraModel = field(
        default_factory=lambda: CameraModel.from_intrinsics(500.0, 500.0, 319.5, 239.5, 640, 480)
    )
    camera_above_laser_m: float = 0.2
    laser_height_m: float = 0.3
    angle_min_rad: float = -math.pi / 2
    angle_increment_rad: float = math.radians(0.5)
    n_beams: int = 361
    range_max_m: float = 30.0

    @property
    def extrinsic(self) -> Extrinsic:
        """Laser → camera optical frame: camera ``camera_above_laser_m`` above, same heading."""
        camera_in_laser = np.array([0.0, 0.0, self.camera_above_laser_m])
        translation = -LASER_TO_OPTICAL_ROTATION @ camera_in_laser
        return Extrinsic(Transform3D(LASER_TO_OPTICAL_ROTATION, translation, "laser", "camera"))


@dataclass(frozen=True, eq=False)
class PosterTruth:
    """Ground truth of one poster.

    Attributes:
        box_xyxy: bounding rectangle of the projected poster, pixels [x0, y0, x1, y1]
            (x1/y1 exclusive, clamped to the image).
        corners_uv_px: (4, 2) projected corners: top-left, top-right, bottom-right, bottom-left.
        nearest_m: smallest range of the poster along the beams that hit it, metres.
        bearing_rad: the poster's bearing, radians.
    """

    box_xyxy: tuple[int, int, int, int]
    corners_uv_px: FloatArray
    nearest_m: float
    bearing_rad: float


@dataclass(frozen=True)
class SceneFiles:
    """Where :meth:`SyntheticScene.save` wrote a scene: the four inputs of ``lcfusion detect``."""

    scan: Path
    image: Path
    camera: Path
    extrinsic: Path


@dataclass(frozen=True, eq=False)
class SyntheticScene:
    """A consistent scan + image + calibration, and the ground truth of every poster."""

    scan: LaserScan
    image: UInt8Image
    camera: CameraModel
    extrinsic: Extrinsic
    truths: tuple[PosterTruth, ...]

    def save(self, folder: str | Path) -> SceneFiles:
        """Write ``scan.json``, ``image.png``, ``camera.yaml`` and ``extrinsic.yaml``.

        Raises:
            FormatError / ImageError: a file cannot be written.
        """
        from lcfusion.adapters.formats.camera_info import save_camera_info
        from lcfusion.adapters.formats.extrinsic import save_extrinsic
        from lcfusion.adapters.formats.image import save_image_rgb
        from lcfusion.adapters.formats.scan_json import save_scan_json

        root = Path(folder)
        return SceneFiles(
            scan=save_scan_json(self.scan, root / "scan.json"),
            image=save_image_rgb(self.image, root / "image.png"),
            camera=save_camera_info(self.camera, root / "camera.yaml"),
            extrinsic=save_extrinsic(self.extrinsic, root / "extrinsic.yaml"),
        )


def _corners_laser(poster: Poster, laser_height_m: float) -> FloatArray:
    """(4, 3) corners in the laser frame: top-left, top-right, bottom-right, bottom-left."""
    c, s = math.cos(poster.bearing_rad), math.sin(poster.bearing_rad)
    centre = np.array([poster.distance_m * c, poster.distance_m * s])
    left = np.array([-s, c]) * (poster.width_m / 2)  # towards +Y: the image's left
    bottom, top = -laser_height_m, poster.height_m - laser_height_m
    return np.array(
        [
            [*(centre + left), top],
            [*(centre - left), top],
            [*(centre - left), bottom],
            [*(centre + left), bottom],
        ]
    )


def _ray_cast(posters: Sequence[Poster], bearings: FloatArray) -> FloatArray:
    """Range of each beam to the nearest poster (NaN when it hits none), metres."""
    ranges = np.full(bearings.shape, np.inf)
    for poster in posters:
        offset = bearings - poster.bearing_rad
        cos = np.cos(offset)
        with np.errstate(divide="ignore"):
            r = np.where(cos > 1e-9, poster.distance_m / cos, np.inf)
        lateral = np.abs(r * np.sin(offset))
        hit = lateral <= poster.width_m / 2
        ranges = np.where(hit, np.minimum(ranges, r), ranges)
    ranges[np.isinf(ranges)] = np.nan
    return ranges


def make_scene(
    posters: Sequence[Poster],
    rig: SceneRig | None = None,
    background: tuple[int, int, int] | UInt8Image = (128, 128, 128),
    range_noise_m: float = 0.0,
    seed: int = 0,
    stamp_s: float = 0.0,
) -> SyntheticScene:
    """Build the scan, the image and the ground truth of ``posters`` seen by ``rig``.

    Args:
        posters: the objects; each must be fully in front of the camera.
        rig: the sensors (default :class:`SceneRig`).
        background: an RGB colour, or an RGB uint8 image of the camera's size, shown where
            no poster is.
        range_noise_m: standard deviation of Gaussian range noise, metres.
        seed: seed of the range noise.
        stamp_s: the scan's stamp, seconds.

    Raises:
        ScanError: a poster behind the camera, or no beam hitting a poster.
    """
    rig = rig if rig is not None else SceneRig()
    camera, extrinsic = rig.camera, rig.extrinsic
    bearings: FloatArray = rig.angle_min_rad + rig.angle_increment_rad * np.arange(
        rig.n_beams, dtype=np.float64
    )
    ranges = _ray_cast(posters, bearings)
    if range_noise_m > 0.0:
        ranges = ranges + np.random.default_rng(seed).normal(0.0, range_noise_m, ranges.shape)
    scan = LaserScan(
        stamp_s, "laser", rig.angle_min_rad, rig.angle_increment_rad, 0.02, rig.range_max_m, ranges
    )
    image = np.empty((camera.height_px, camera.width_px, 3), dtype=np.uint8)
    backdrop = np.asarray(background, dtype=np.uint8)
    if backdrop.ndim == 3 and backdrop.shape != image.shape:
        raise ScanError(
            f"background image must be {camera.height_px}x{camera.width_px}x3, got {backdrop.shape}"
        )
    image[:] = backdrop
    order = sorted(range(len(posters)), key=lambda i: -posters[i].distance_m)
    painted: dict[int, PosterTruth] = {}
    for index in order:
        poster = posters[index]
        own = _ray_cast([poster], bearings)
        if not np.any(np.isfinite(own)):
            raise ScanError(
                f"no beam hits poster {index} (bearing {poster.bearing_rad:.3f} rad, width "
                f"{poster.width_m} m at {poster.distance_m} m)"
            )
        corners = _corners_laser(poster, rig.laser_height_m)
        projection = project_points(
            laser_to_camera(corners, extrinsic), camera, extrinsic.convention
        )
        if not np.all(projection.in_front):
            raise ScanError(f"poster {index} is not in front of the camera")
        uv = projection.uv_px
        photo = np.ascontiguousarray(poster.photo)
        h, w = photo.shape[:2]
        source = np.array([[0, 0], [w, 0], [w, h], [0, h]], dtype=np.float32) - 0.5
        homography = cv2.getPerspectiveTransform(source, uv.astype(np.float32))
        size = (camera.width_px, camera.height_px)
        warped = cv2.warpPerspective(photo, homography, size, flags=cv2.INTER_AREA)
        mask = cv2.warpPerspective(np.full((h, w), 255, np.uint8), homography, size)
        image[mask > 127] = warped[mask > 127]
        x0 = int(np.clip(math.floor(uv[:, 0].min() + 0.5), 0, camera.width_px))
        x1 = int(np.clip(math.ceil(uv[:, 0].max() + 0.5), 0, camera.width_px))
        y0 = int(np.clip(math.floor(uv[:, 1].min() + 0.5), 0, camera.height_px))
        y1 = int(np.clip(math.ceil(uv[:, 1].max() + 0.5), 0, camera.height_px))
        painted[index] = PosterTruth(
            (x0, y0, x1, y1), uv, float(np.nanmin(own)), poster.bearing_rad
        )
    truths = [painted[i] for i in range(len(posters))]
    return SyntheticScene(scan, image, camera, extrinsic, tuple(truths))
