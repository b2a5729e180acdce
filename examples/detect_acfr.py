"""Run the detector on the real ACFR camera + 2D-lidar captures in ../shared/data.

Run: ``python examples/detect_acfr.py [--out out/examples/acfr] [--all] [--voted]
[--extrinsic FILE]``.

The five captures of ``laser_camera/acfr_rpg_camera_2d_lidar`` (640×480 PNG + 360° PCD scan,
a checkerboard on a board standing on the floor, a chair, lockers and a person) are read
with the intrinsics stated in that folder's SOURCE.md (the upstream ``cam_lidar_2d_icp.py``:
K and plumb_bob distortion). No laser→camera extrinsic is published for them, so unless
``--extrinsic`` names a calibrated YAML (``lcfusion calibrate extrinsic --board-pairs``)
this example uses a GUESS:

* the camera sits at the lidar's position (no offset) and looks along the lidar's x axis
  (no roll, pitch or yaw) — the rig is a small ground robot with both sensors at the front;
* the scan plane is 0.15 m above the floor (the images are taken from just above the floor),
  which places the box proposals' bottom edge.

With that guess the board's laser hits land on the board in the images to within a few
tens of pixels; the calibration of issue 4 refines it (its in-plane solution puts the camera
≈ 9 cm ahead of and 1.5 cm right of the lidar). ImageNet has no "checkerboard on a board"
class, so expect labels such as "crossword puzzle" or "chain mail" for it — the point is the
localisation, the boxes and the one batched forward pass per frame on real data.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from lcfusion.adapters.formats.extrinsic import load_extrinsic
from lcfusion.adapters.formats.image import load_image_rgb
from lcfusion.adapters.formats.scan_file import load_scan
from lcfusion.adapters.sim.synthetic_scene import LASER_TO_OPTICAL_ROTATION
from lcfusion.app.bootstrap import build_pipeline
from lcfusion.app.config import DetectorConfig
from lcfusion.app.detect_files import DetectInputs, write_detect_outputs
from lcfusion.core.types import CameraModel, Extrinsic, Transform3D

DATA = (
    Path(__file__).resolve().parents[1]
    / ".."
    / "shared"
    / "data"
    / "laser_camera"
    / "acfr_rpg_camera_2d_lidar"
)

#: SOURCE.md: camera_k and camera_dist of the upstream cam_lidar_2d_icp.py.
ACFR_CAMERA = CameraModel(
    K=np.array(
        [[519.26845842, 0.0, 331.11197675], [0.0, 518.89359517, 229.43433605], [0.0, 0.0, 1.0]]
    ),
    distortion=np.array([0.11418155, 0.19343114, -0.00268067, 0.00371577, -1.09539701]),
    width_px=640,
    height_px=480,
    frame_id="acfr_camera",
)

#: The guess (see the module docstring): camera at the lidar, looking along its x axis.
GUESSED_EXTRINSIC = Extrinsic(Transform3D(LASER_TO_OPTICAL_ROTATION, np.zeros(3)))
GUESSED_LASER_HEIGHT_M = 0.15


def pairs() -> list[tuple[Path, Path]]:
    """(image, scan) pairs: each image with the scan nearest in stamp (SOURCE.md's pairing)."""
    images = sorted((DATA / "images").glob("*.png"))
    scans = sorted((DATA / "lasers").glob("*.pcd"))
    stamps = np.array([int(p.stem) for p in scans])
    return [(image, scans[int(np.argmin(np.abs(stamps - int(image.stem))))]) for image in images]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/examples/acfr"))
    parser.add_argument("--all", action="store_true", help="every cluster in view")
    parser.add_argument("--extrinsic", type=Path, help="a calibrated extrinsic YAML")
    parser.add_argument("--model", default="efficientnet_lite0")
    parser.add_argument(
        "--voted",
        action="store_true",
        help="report the voted box of the three, not the refined one (proposals.mode: thesis)",
    )
    args = parser.parse_args()
    if not DATA.is_dir():
        raise SystemExit(f"ACFR data not found at {DATA}")

    extrinsic = load_extrinsic(args.extrinsic) if args.extrinsic else GUESSED_EXTRINSIC
    config = DetectorConfig.model_validate(
        {
            "model": {"name": args.model},
            "pipeline": {
                "selection": "all" if args.all else "closest",
                "proposals": {
                    "laser_height_m": GUESSED_LASER_HEIGHT_M,
                    "mode": "thesis" if args.voted else "refined",
                },
            },
        }
    )
    pipeline = build_pipeline(ACFR_CAMERA, extrinsic, config)
    for image_path, scan_path in pairs():
        scan = load_scan(scan_path)
        image = load_image_rgb(image_path)
        result = pipeline.detect(scan, image)
        print(
            f"{image_path.name}: {len(result.clusters)} clusters, "
            f"{len(result.selected)} selected, network {result.timing_ms['classify']:.0f} ms, "
            f"total {result.timing_ms['total']:.0f} ms"
        )
        for d in result.detections:
            print(
                f"    {d.label:<20} p={d.probability:.2f} {d.distance_m:.2f} m "
                f"{math.degrees(d.bearing_rad):+6.1f} deg box {d.box.as_xyxy()}"
            )
        outputs = write_detect_outputs(
            result, DetectInputs(scan, image, ACFR_CAMERA, extrinsic), args.out / image_path.stem
        )
        print(f"    wrote {outputs.annotated_png.parent}")


if __name__ == "__main__":
    main()
