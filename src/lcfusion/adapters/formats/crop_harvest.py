"""Harvested crops: each detection's voted crop as a PNG with a JSON sidecar (``--save-crops``).

New classes are taught from crops the robot collected itself: ``detect-bag``, ``demo`` and
``eval sim`` with ``--save-crops DIR`` hand every processed camera frame to a
:class:`CropHarvester` (a :class:`~lcfusion.core.ports.ResultRecorder`), which writes::

    DIR/track-0007/000123_00.png     the voted crop of detection 0 of frame 123 (RGB)
    DIR/track-0007/000123_00.json    its sidecar
    DIR/label-espresso/000130_01.png a detection without a track, by its current label

One folder per track when the run tracks (a track is one object: sorting is renaming or
merging folders into ``DATA_DIR/<class>/``), else one per current label. The sidecar holds
``stamp_s`` (the scan's), ``image_stamp_s``, ``frame`` (the record's index), ``detection``,
``cluster`` (its id within the scan), ``track_id``, ``distance_m``, ``bearing_rad`` (laser
frame), ``label``, ``score``, ``probability``, ``box_px`` (the crop's box, [x0, y0, x1, y1],
exclusive ends) and ``reported_box_px`` (the detection's reported box: the refined one in
``proposals.mode: refined``), and for a tracked detection ``track_position_m`` ([x, y],
metres) in ``track_frame`` (the odometry frame where the run knows the pose).
``lcfusion finetune`` and ``lcfusion classify`` skip the ``.json`` files.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from lcfusion.adapters.formats.folders import output_folder
from lcfusion.adapters.formats.image import save_image_rgb
from lcfusion.core.frames import FrameRecord, SensorFrame
from lcfusion.core.types import Detection, UInt8Image

__all__ = ["CropHarvester", "crop_group"]

_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


def crop_group(detection: Detection) -> str:
    """The folder of a detection's crop: ``track-NNNN`` when tracked, else ``label-<label>``
    (characters other than letters, digits, ``.``, ``_`` and ``-`` become ``_``)."""
    if detection.track_id is not None:
        return f"track-{detection.track_id:04d}"
    return "label-" + (_UNSAFE.sub("_", detection.label).strip("_") or "none")


class CropHarvester:
    """Writes every detection's chosen crop and sidecar under ``folder`` (see the module).

    Args:
        folder: the harvest folder (created; a file there is a ``FormatError``).

    Attributes:
        written: crops written so far.
    """

    def __init__(self, folder: Path) -> None:
        self._folder = output_folder(folder)
        self._frames = 0
        self.written = 0

    def write(
        self,
        frame: SensorFrame,
        record: FrameRecord,
        picture: UInt8Image | None,  # noqa: ARG002 - the port's; crops come from the raw image
    ) -> None:
        """Write the crops of ``record``'s detections, cut from ``frame``'s image (not from
        the annotated ``picture``)."""
        index = record.index if record.index is not None else self._frames
        self._frames += 1
        image = frame.image
        if image is None:
            return
        tracks = {t.id: t for t in record.tracks or () if t.id is not None}
        for n, detection in enumerate(record.result.detections):
            # The crop the label came from: what the classifier sees, hence what a model
            # fine-tuned on these crops should learn from.
            box = detection.classified_box
            crop = image[box.y0 : box.y1, box.x0 : box.x1]
            if crop.size == 0:
                continue
            stem = self._folder / crop_group(detection) / f"{index:06d}_{n:02d}"
            save_image_rgb(crop, stem.with_suffix(".png"))
            sidecar: dict[str, object] = {
                "stamp_s": record.result.stamp_s,
                "image_stamp_s": record.image_stamp_s,
                "frame": index,
                "detection": n,
                "cluster": detection.cluster.label,
                "track_id": detection.track_id,
                "distance_m": detection.distance_m,
                "bearing_rad": detection.bearing_rad,
                "label": detection.label,
                "score": detection.score,
                "probability": detection.probability,
                "box_px": box.as_xyxy(),
                "reported_box_px": detection.box.as_xyxy(),
            }
            track = None if detection.track_id is None else tracks.get(detection.track_id)
            if track is not None:
                sidecar["track_position_m"] = list(track.position_m)
                sidecar["track_frame"] = track.frame
            stem.with_suffix(".json").write_text(json.dumps(sidecar) + "\n", encoding="utf-8")
            self.written += 1

    def close(self) -> None:
        """Nothing to finish: every crop is complete when written."""
