"""A bag as a stream of sensor frames: scans paired with images, with the calibration of each.

:class:`BagFrames` reads the selected topics of an open :class:`BagReader` once, in recording
order, and yields one :class:`FrameCandidate` per scan/image pair made by the core
synchroniser (:class:`~lcfusion.core.sync.StreamSynchronizer`) — or per scan when it runs
without a camera. A candidate's image stays undecoded until :meth:`BagFrames.frame` turns the
candidate into a :class:`~lcfusion.core.frames.SensorFrame`, so candidates that a run skips
(``--every``, resume) cost no decoding. The frame carries the camera model of the newest
``camera_info`` (or the one given) and the laser→camera extrinsic (the one given, or looked
up in the bag's TF tree at the scan's and camera's frames). With ``odometry`` (tracking in
the odometry frame) it also reads the odometry topic and TF: each frame carries the robot's
pose at its scan's stamp (interpolated, :class:`~lcfusion.core.pose_history.PoseHistory`;
the newest before it where the odometry of that stamp comes later in the bag, as it may
without a camera, where a scan's frame is made as soon as it is read), and
:meth:`BagFrames.laser_mount` gives the laser's pose on the base from the TF tree.

Nothing about a single message stops the stream: a message that cannot be used (a bad scan,
an undecodable image, no camera_info yet, an image whose size disagrees with it, no TF path)
is reported to the ``on_warning`` callback with a kind and a message, and skipped. Damage
part-way through the bag ends the stream early, reported as ``bag_corrupt``, with
:attr:`BagFrames.truncated` set. Memory is bounded: messages are read one at a time and the
synchroniser holds at most ``SyncConfig.max_pending`` messages per stream.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

from lcfusion.adapters.ros.messages import (
    camera_from_msg,
    compressed_image_from_msg,
    compressed_image_size,
    image_from_msg,
    odometry_from_msg,
    scan_from_msg,
    stamp_of,
    transforms_from_msg,
)
from lcfusion.adapters.rosbag.info import TopicSelection
from lcfusion.adapters.rosbag.reader import COMPRESSED_IMAGE_TYPE, BagMessage, BagReader
from lcfusion.core.frames import SensorFrame
from lcfusion.core.pose_history import PoseHistory
from lcfusion.core.sync import StreamSynchronizer, SyncConfig, SyncReport
from lcfusion.core.tf_tree import TfTree
from lcfusion.core.types import CameraModel, Extrinsic, LaserScan, Pose2D
from lcfusion.errors import BagError, LcfusionError

__all__ = ["BagFrames", "FrameCandidate", "WarningCallback"]

#: ``on_warning(kind, message, stamp_s, topic)``: one message or frame that could not be used.
WarningCallback = Callable[[str, str, "float | None", "str | None"], None]


@dataclass(frozen=True, eq=False)
class FrameCandidate:
    """A scan and, in camera mode, its paired (still undecoded) image message.

    Attributes:
        scan: the scan (laser frame).
        image: the image message paired with it, or ``None`` without a camera.
        image_stamp_s: the image's header stamp, seconds, or ``None``.
    """

    scan: LaserScan
    image: BagMessage | None = None
    image_stamp_s: float | None = None


class BagFrames:
    """The frames of one pass over a bag (see the module docstring).

    Args:
        reader: the open bag.
        selection: which topics hold scans, images, camera_info and TF.
        camera_mode: pair scans with images (else: one candidate per scan, no image).
        sync: pairing parameters (slop, offset, out-of-order tolerance).
        on_warning: receives every message or frame that could not be used.
        camera: the camera model; ``None`` takes it from the bag's camera_info messages.
        extrinsic: the laser→camera extrinsic; ``None`` looks it up in the bag's TF tree.
        start_s / end_s: read only messages recorded in this window (seconds since the
            epoch, the bag's log time), or ``None`` for the bag's start / end.
        odometry: read the odometry topic (and TF) too: frames carry the robot's pose.
    """

    def __init__(
        self,
        reader: BagReader,
        selection: TopicSelection,
        camera_mode: bool,
        sync: SyncConfig,
        on_warning: WarningCallback,
        camera: CameraModel | None = None,
        extrinsic: Extrinsic | None = None,
        start_s: float | None = None,
        end_s: float | None = None,
        odometry: bool = False,
    ) -> None:
        if selection.scan is None:
            raise BagError(f"no sensor_msgs/LaserScan topic selected in {reader.path}")
        self.reader = reader
        self.selection = selection
        self.camera_mode = camera_mode
        self.camera = camera
        self.truncated = False
        self.messages_read = 0
        self._scan_topic = selection.scan
        self._given_camera = camera is not None
        self._extrinsic = extrinsic
        self._warn = on_warning
        self._window = (start_s, end_s)
        self._tf = TfTree()
        self._sync: StreamSynchronizer[LaserScan, BagMessage] = StreamSynchronizer(sync)
        self._odometry_topic = selection.odometry if odometry else None
        self._poses = PoseHistory()
        #: The odometry's child frame (the robot base), once an odometry message came.
        self.base_frame: str | None = None

    @property
    def topics(self) -> list[str]:
        """The topics this pass reads."""
        topics = [self._scan_topic]
        selection = self.selection
        if self.camera_mode:
            topics += [t for t in (selection.image, selection.camera_info) if t is not None]
        if self._odometry_topic is not None:
            topics.append(self._odometry_topic)
        if self.camera_mode or self._odometry_topic is not None:
            topics += list(selection.tf)
        return topics

    @property
    def sync_report(self) -> SyncReport:
        """The synchroniser's counts (scans/images seen, paired, dropped and why)."""
        return self._sync.report

    def count(self) -> int:
        """How many messages this pass will read (for a progress bar)."""
        return self.reader.count(self.topics, *self._window)

    def candidates(self, on_message: Callable[[], None] | None = None) -> Iterator[FrameCandidate]:
        """Every candidate in recording order; the synchroniser is flushed at the end.

        ``on_message`` is called once per message read (a progress bar).
        """
        messages = self.reader.messages(self.topics, *self._window)
        while True:
            try:
                message = next(messages)
            except StopIteration:
                break
            except BagError as err:
                # Damage part-way through the bag: keep what was read and end cleanly.
                self._warn("bag_corrupt", str(err), None, None)
                self.truncated = True
                break
            self.messages_read += 1
            if on_message is not None:
                on_message()
            yield from self._handle(message)
        if self.camera_mode:
            for pair in self._sync.flush():
                yield FrameCandidate(pair.scan, pair.image, pair.image_stamp_s)

    def _handle(self, message: BagMessage) -> Iterator[FrameCandidate]:
        topic = message.topic
        selection = self.selection
        if topic in selection.tf:
            self._handle_tf(message)
        elif topic == self._odometry_topic:
            self._handle_odometry(message)
        elif topic == selection.camera_info and not self._given_camera:
            try:
                self.camera = camera_from_msg(message.decode())
            except (LcfusionError, ValueError) as err:
                self._warn("bad_camera_info", str(err), message.log_time_s, topic)
        elif topic == self._scan_topic:
            scan = self._decode_scan(message)
            if scan is None:
                return
            if not self.camera_mode:
                yield FrameCandidate(scan)
                return
            for pair in self._sync.push_scan(scan.stamp_s, scan):
                yield FrameCandidate(pair.scan, pair.image, pair.image_stamp_s)
        elif topic == selection.image and self.camera_mode:
            try:
                stamp = _header_stamp(message)
            except BagError as err:
                self._warn("bad_image", str(err), message.log_time_s, topic)
                return
            for pair in self._sync.push_image(stamp, message):
                yield FrameCandidate(pair.scan, pair.image, pair.image_stamp_s)

    def _handle_tf(self, message: BagMessage) -> None:
        try:
            for edge in transforms_from_msg(message.decode()):
                self._tf.set_transform(
                    edge.parent,
                    edge.child,
                    edge.child_to_parent,
                    edge.stamp_s,
                    static=message.topic.endswith("tf_static"),
                )
        except LcfusionError as err:
            self._warn("bad_tf", str(err), message.log_time_s, message.topic)

    def _handle_odometry(self, message: BagMessage) -> None:
        try:
            msg = message.decode()
            pose, _ = odometry_from_msg(msg)
            self._poses.add(stamp_of(msg), pose)
            self.base_frame = str(msg.child_frame_id) or self.base_frame
        except (LcfusionError, AttributeError, ValueError) as err:
            self._warn("bad_odometry", str(err), message.log_time_s, message.topic)

    def laser_mount(self, laser_frame: str) -> Pose2D | None:
        """The laser's planar pose on the robot base (the odometry's child frame) from the
        bag's TF tree so far: x, y (metres), yaw (radians); ``None`` when no TF path joins
        them (or no odometry came yet)."""
        if self.base_frame is None:
            return None
        try:
            return Pose2D.from_transform(self._tf.lookup(laser_frame, self.base_frame))
        except LcfusionError:
            return None

    def _decode_scan(self, message: BagMessage) -> LaserScan | None:
        try:
            return scan_from_msg(message.decode())
        except LcfusionError as err:
            self._warn("bad_scan", str(err), message.log_time_s, message.topic)
            return None

    def frame(self, candidate: FrameCandidate) -> SensorFrame | None:
        """The candidate as a frame: image decoded, camera and extrinsic attached.

        Without a camera a frame of the scan alone (with the extrinsic given, if any).
        ``None`` (and a warning) when the image cannot be decoded, no camera_info came yet,
        the image's size disagrees with it, or no extrinsic is known.
        """
        scan, message = candidate.scan, candidate.image
        pose = self._poses.at(scan.stamp_s) if self._odometry_topic is not None else None
        if message is None:
            return SensorFrame(scan.stamp_s, scan, pose=pose, extrinsic=self._extrinsic)
        stamp = candidate.image_stamp_s
        try:
            decoded = message.decode()
            if message.msgtype == COMPRESSED_IMAGE_TYPE:
                # Its header gives the size before decoding: a mismatch costs no decoding.
                size = compressed_image_size(decoded)
                if size is not None and self._checked_camera(size, stamp, message.topic) is None:
                    return None
                image = compressed_image_from_msg(decoded)
            else:
                image = image_from_msg(decoded)
        except LcfusionError as err:
            self._warn("bad_image", str(err), stamp, message.topic)
            return None
        camera = self._checked_camera((image.shape[1], image.shape[0]), stamp, message.topic)
        if camera is None:
            return None
        extrinsic = self._extrinsic
        if extrinsic is None:
            try:
                extrinsic = Extrinsic(self._tf.lookup(scan.frame_id, camera.frame_id))
            except LcfusionError as err:
                self._warn("no_extrinsic", str(err), stamp, message.topic)
                return None
        return SensorFrame(
            scan.stamp_s, scan, image, stamp, pose, camera=camera, extrinsic=extrinsic
        )

    def _checked_camera(
        self, size: tuple[int, int], stamp_s: float | None, topic: str
    ) -> CameraModel | None:
        """The camera model if it is known and ``size`` (width, height) is its size, else a
        warning and ``None``."""
        camera = self.camera
        if camera is None:
            self._warn("no_camera_info", "no camera_info received yet", stamp_s, topic)
            return None
        if size != (camera.width_px, camera.height_px):
            self._warn(
                "image_size_mismatch",
                f"image is {size[0]}x{size[1]} but camera_info says "
                f"{camera.width_px}x{camera.height_px}",
                stamp_s,
                topic,
            )
            return None
        return camera


def _header_stamp(message: BagMessage) -> float:
    try:
        return stamp_of(message.decode())
    except AttributeError as err:
        raise BagError(f"{message.msgtype} on {message.topic} has no header stamp") from err
