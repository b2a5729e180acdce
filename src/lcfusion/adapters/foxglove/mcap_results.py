"""A run's results as an MCAP file that Foxglove opens (``--mcap FILE``).

:class:`McapResultWriter` is a :class:`~lcfusion.core.ports.ResultRecorder`: per processed
frame it writes JSON messages (message encoding ``json``) of Foxglove's published schemas
(schema encoding ``jsonschema``, :mod:`lcfusion.adapters.foxglove.schemas`):

==================================  =============================  ============================
topic                               schema                         when
==================================  =============================  ============================
``/tf``                             ``foxglove.FrameTransform``    each known frame edge
``/odom_pose``                      ``foxglove.PoseInFrame``       the frame has a pose
``/scan``                           ``foxglove.LaserScan``         every frame
``/lcfusion/detections``            ``foxglove.SceneUpdate``       every frame
``/camera/image``                   ``foxglove.CompressedImage``   the frame has an image
``/lcfusion/image_annotations``     ``foxglove.ImageAnnotations``  the frame has an image
``/lcfusion/annotated_image``       ``foxglove.CompressedImage``   a picture was drawn
==================================  =============================  ============================

Every message of a frame is logged at the frame's scan stamp (nanoseconds; a stamp earlier
than the previous frame's is logged at the previous log time, so log times never decrease)
and carries its own stamp in ``timestamp``: the image's for the image, its annotations and
the picture (so Foxglove's image panel pairs them), the odometry's for the pose.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import IO

from mcap.writer import Writer

from lcfusion.adapters.formats.image import ImageFormat
from lcfusion.adapters.foxglove import messages
from lcfusion.adapters.foxglove.schemas import schema_bytes
from lcfusion.core.frames import FrameRecord, SensorFrame
from lcfusion.core.types import Transform3D, UInt8Image
from lcfusion.errors import FormatError

__all__ = [
    "ANNOTATED_IMAGE_TOPIC",
    "DETECTIONS_TOPIC",
    "IMAGE_ANNOTATIONS_TOPIC",
    "IMAGE_TOPIC",
    "ODOM_FRAME",
    "POSE_TOPIC",
    "SCAN_TOPIC",
    "TF_TOPIC",
    "McapResultWriter",
]

DETECTIONS_TOPIC = "/lcfusion/detections"
IMAGE_ANNOTATIONS_TOPIC = "/lcfusion/image_annotations"
ANNOTATED_IMAGE_TOPIC = "/lcfusion/annotated_image"
SCAN_TOPIC = "/scan"
IMAGE_TOPIC = "/camera/image"
POSE_TOPIC = "/odom_pose"
TF_TOPIC = "/tf"
#: The frame odometry poses are given in.
ODOM_FRAME = "odom"


class McapResultWriter:
    """Writes each processed frame's inputs and results into a new MCAP file.

    The file is a complete, indexed MCAP once :meth:`close` has run (the bag run and the demo
    close it on Ctrl-C and on errors too); its parent folders are created and an existing
    file is replaced.

    Args:
        path: the ``.mcap`` file.
        static_transforms: fixed sensor mounts (e.g. laser → base_link), written on ``/tf``
            with every frame so that Foxglove can place the laser under the odometry frame.
        base_frame: the robot's frame, the child of :data:`ODOM_FRAME` when a frame has a
            pose.
        image_format: how ``/camera/image`` and ``/lcfusion/annotated_image`` are encoded.
        entity_lifetime_s: seconds after which Foxglove removes a frame's entities when no
            newer update replaced them.

    Raises:
        FormatError: ``path`` cannot be opened for writing (a folder, an unwritable place);
            the message names it.
    """

    def __init__(
        self,
        path: str | Path,
        static_transforms: Sequence[Transform3D] = (),
        base_frame: str = "base_link",
        image_format: ImageFormat = "jpeg",
        entity_lifetime_s: float = 1.0,
    ) -> None:
        self.path = Path(path)
        self._static = tuple(static_transforms)
        self._base_frame = base_frame
        self._image_format: ImageFormat = image_format
        self._lifetime_s = entity_lifetime_s
        self._mounted_frames = {transform.source for transform in self._static}
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file: IO[bytes] | None = self.path.open("wb")
        except OSError as err:
            # A folder that cannot be made names the part of the path in the way.
            blocker = "" if err.filename in (None, str(self.path)) else f" ({err.filename})"
            raise FormatError(
                f"cannot open MCAP file {self.path} for writing: {err.strerror}{blocker}"
            ) from err
        self._writer = Writer(self._file)
        self._writer.start(profile="", library="lcfusion")
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._sequence = 0
        self._log_ns = 0

    def write(self, frame: SensorFrame, record: FrameRecord, picture: UInt8Image | None) -> None:
        """Write one frame's messages (see the module docstring), all at its scan stamp.

        Raises:
            FormatError: the writer is closed, or a stamp is negative or not finite.
            ImageError: an image cannot be encoded.
        """
        if self._file is None:
            raise FormatError(f"MCAP file {self.path} is closed")
        self._log_ns = max(messages.nanoseconds(frame.stamp_s), self._log_ns)
        odom_stamp = frame.stamp_s if frame.odom_stamp_s is None else frame.odom_stamp_s
        for transform, stamp in self._transforms(frame, odom_stamp):
            self._add(
                TF_TOPIC, "foxglove.FrameTransform", messages.frame_transform(transform, stamp)
            )
        if frame.pose is not None:
            pose = messages.pose_in_frame(frame.pose, odom_stamp, ODOM_FRAME)
            self._add(POSE_TOPIC, "foxglove.PoseInFrame", pose)
        self._add(SCAN_TOPIC, "foxglove.LaserScan", messages.laser_scan(frame.scan))
        scene = messages.scene_update(record.result, frame.scan.frame_id, self._lifetime_s)
        self._add(DETECTIONS_TOPIC, "foxglove.SceneUpdate", scene)
        image_stamp = frame.stamp_s if frame.image_stamp_s is None else frame.image_stamp_s
        camera_frame = frame.scan.frame_id if frame.camera is None else frame.camera.frame_id
        if frame.image is not None:
            image = messages.compressed_image(
                frame.image, image_stamp, camera_frame, self._image_format
            )
            self._add(IMAGE_TOPIC, "foxglove.CompressedImage", image)
            annotations = messages.image_annotations(record.result.detections, image_stamp)
            self._add(IMAGE_ANNOTATIONS_TOPIC, "foxglove.ImageAnnotations", annotations)
        if picture is not None:
            drawn = frame.image is not None
            annotated = messages.compressed_image(
                picture,
                image_stamp if drawn else frame.stamp_s,
                camera_frame if drawn else frame.scan.frame_id,
                self._image_format,
            )
            self._add(ANNOTATED_IMAGE_TOPIC, "foxglove.CompressedImage", annotated)

    def _transforms(
        self, frame: SensorFrame, odom_stamp_s: float
    ) -> list[tuple[Transform3D, float]]:
        """The frame edges known for ``frame``, each with its stamp (seconds).

        The mounts; odom → base from the pose (at ``odom_stamp_s``); the camera under the
        laser from the frame's extrinsic, unless a mount already places the camera.
        """
        edges = [(mount, frame.stamp_s) for mount in self._static]
        if frame.pose is not None:
            odom = frame.pose.as_transform(self._base_frame, ODOM_FRAME)
            edges.append((odom, odom_stamp_s))
        if frame.extrinsic is not None:
            camera_in_laser = frame.extrinsic.laser_to_camera.inverse()
            if camera_in_laser.source not in self._mounted_frames:
                edges.append((camera_in_laser, frame.stamp_s))
        return edges

    def _add(
        self,
        topic: str,
        schema: str,
        message: messages.FoxgloveMessage,
    ) -> None:
        """Log ``message`` on ``topic`` at the current log time, as strict JSON."""
        channel = self._channels.get(topic)
        if channel is None:
            schema_id = self._schemas.get(schema)
            if schema_id is None:
                schema_id = self._writer.register_schema(schema, "jsonschema", schema_bytes(schema))
                self._schemas[schema] = schema_id
            channel = self._writer.register_channel(topic, "json", schema_id)
            self._channels[topic] = channel
        try:
            data = json.dumps(message, allow_nan=False, separators=(",", ":")).encode("utf-8")
        except ValueError as err:
            raise FormatError(f"cannot write a {schema} message to {self.path}: {err}") from err
        self._writer.add_message(channel, self._log_ns, data, self._log_ns, self._sequence)
        self._sequence += 1

    def close(self) -> None:
        """Write the MCAP summary and footer and close the file (idempotent)."""
        if self._file is None:
            return
        handle, self._file = self._file, None
        try:
            self._writer.finish()  # type: ignore[no-untyped-call]  # mcap leaves it unannotated
        finally:
            handle.close()
