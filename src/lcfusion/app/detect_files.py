"""One detection from files: read a (scan, image, camera, extrinsic) set, write the outputs.

What ``lcfusion detect`` does besides parsing and printing, reachable from Python::

    inputs = load_detect_inputs("scan.json", "image.png", "camera.yaml", "extrinsic.yaml")
    pipeline = build_pipeline(inputs.camera, inputs.extrinsic)
    result = pipeline.detect(inputs.scan, inputs.image)
    outputs = write_detect_outputs(result, inputs, "out/detect")

Outputs in the folder: ``detections.json`` (the frame record of
:mod:`lcfusion.adapters.formats.records`), ``annotated.png`` (boxes, label, probability,
distance) and ``topdown.png`` (the clustered scan from above, selected clusters circled; both
drawn by :mod:`lcfusion.adapters.render`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from lcfusion.adapters.formats.image import load_image_rgb, save_image_rgb
from lcfusion.adapters.formats.records import frame_json
from lcfusion.adapters.formats.scan_file import load_scan
from lcfusion.adapters.render import annotate_detections, draw_topdown
from lcfusion.app.bootstrap import load_calibration
from lcfusion.core.frames import FrameResult
from lcfusion.core.types import CameraModel, Extrinsic, LaserScan, UInt8Image
from lcfusion.errors import FormatError, ImageError

__all__ = [
    "ANNOTATED_FILE",
    "DETECTIONS_FILE",
    "TOPDOWN_FILE",
    "DetectInputs",
    "DetectOutputs",
    "load_detect_inputs",
    "write_detect_outputs",
]

DETECTIONS_FILE = "detections.json"
ANNOTATED_FILE = "annotated.png"
TOPDOWN_FILE = "topdown.png"


@dataclass(frozen=True, eq=False)
class DetectInputs:
    """A scan, its RGB image and the rig's calibration, checked to agree in image size."""

    scan: LaserScan
    image: UInt8Image
    camera: CameraModel
    extrinsic: Extrinsic


@dataclass(frozen=True)
class DetectOutputs:
    """The files :func:`write_detect_outputs` wrote."""

    detections_json: Path
    annotated_png: Path
    topdown_png: Path


def load_detect_inputs(
    scan_path: str | Path,
    image_path: str | Path,
    camera_path: str | Path,
    extrinsic_path: str | Path,
) -> DetectInputs:
    """Read the four inputs of one detection (scan ``.json``/``.pcd``, image, two YAMLs).

    Raises:
        FormatError / CameraModelError: a missing or malformed scan, camera or extrinsic file.
        ImageError: a missing or unreadable image, or one whose size is not the camera's.
    """
    camera, extrinsic = load_calibration(camera_path, extrinsic_path)
    scan = load_scan(scan_path)
    image = load_image_rgb(image_path)
    height, width = image.shape[:2]
    if (width, height) != (camera.width_px, camera.height_px):
        raise ImageError(
            f"image {image_path} is {width}x{height} px but camera_info {camera_path} says "
            f"{camera.width_px}x{camera.height_px} px"
        )
    return DetectInputs(scan, image, camera, extrinsic)


def write_detect_outputs(
    result: FrameResult, inputs: DetectInputs, out_dir: str | Path
) -> DetectOutputs:
    """Write ``detections.json``, ``annotated.png`` and ``topdown.png`` into ``out_dir``.

    Raises:
        FormatError: the folder or ``detections.json`` cannot be written.
        ImageError: a PNG cannot be written.
    """
    folder = Path(out_dir)
    json_path = folder / DETECTIONS_FILE
    try:
        folder.mkdir(parents=True, exist_ok=True)
        json_path.write_text(frame_json(result, indent=2) + "\n", encoding="utf-8")
    except OSError as err:
        raise FormatError(f"cannot write {json_path}: {err.strerror}") from err
    annotated = save_image_rgb(
        annotate_detections(inputs.image, result.detections), folder / ANNOTATED_FILE
    )
    topdown = save_image_rgb(
        draw_topdown(
            inputs.scan,
            result.clusters,
            selected=[c.label for c in result.selected],
            detections=result.detections,
        ),
        folder / TOPDOWN_FILE,
    )
    return DetectOutputs(json_path, annotated, topdown)
