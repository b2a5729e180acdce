"""The :class:`~lcfusion.core.ports.SensorSource` of a ROS robot: live scan, image, odometry.

Scans and images are paired with the core :class:`~lcfusion.core.sync.StreamSynchronizer`,
exactly as bag processing pairs them (not ``message_filters``).
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from lcfusion.adapters.ros.environment import import_ros_module, import_rospy
from lcfusion.adapters.ros.messages import (
    RosMessage,
    camera_from_msg,
    compressed_image_from_msg,
    image_from_msg,
    odometry_from_msg,
    scan_from_msg,
    stamp_of,
)
from lcfusion.adapters.ros.waiting import WaitPolicy, wait_for
from lcfusion.core.frames import SensorFrame
from lcfusion.core.sync import Pair, StreamSynchronizer, SyncConfig, SyncReport
from lcfusion.core.types import CameraModel, LaserScan, Pose2D, Twist, UInt8Image
from lcfusion.errors import CameraModelError, ImageError, ScanError

__all__ = ["RosSensorSource"]

#: What the synchroniser pairs: a scan with its arrival time, an image with its camera model.
_ScanItem = tuple[LaserScan, float]
_ImageItem = tuple[UInt8Image, CameraModel]
#: The shortest interval between two warnings about dropped messages, seconds.
_DROP_WARNING_PERIOD_S = 5.0


@dataclass(frozen=True)
class _Odometry:
    pose: Pose2D
    twist: Twist
    stamp_s: float


class RosSensorSource:
    """Frames from live scan, image, camera_info and odometry topics.

    Two ways to deliver frames (``mode``):

    * ``"pairs"`` (detection): one frame per scan/image pair made by the core synchroniser,
      in stamp order, the newest first when the consumer falls behind (older pairs are
      dropped and counted in :attr:`frames_skipped`). Scans without a partner image are never
      delivered.
    * ``"scans"`` (mission): one frame per scan, as soon as it arrives, so the controller
      reacts at the laser's rate. The newest pair not yet delivered rides along in
      :attr:`SensorFrame.paired` (a frame of the paired scan and image), so the detector still
      sees the scan that was really taken with the image.

    Every frame carries the newest odometry (``pose``, ``twist``, ``odom_stamp_s``) and
    ``arrival_s`` (wall time, ``time.time()``, when its scan arrived); a frame with an image
    carries ``camera``, the newest ``camera_info`` when the image arrived. Images are used
    only once a ``camera_info`` arrived, and only when their size agrees with it. With
    ``odom_timeout_s`` set, a frame whose newest odometry is older than that (relative to the
    scan's stamp, seconds) carries ``pose=None``, which the navigation controller's watchdog
    treats as missing odometry: the robot stops. When no new frame arrives within
    ``frame_timeout_s``, :meth:`read` hands back the newest frame again with ``stale=True``
    (``mode="scans"`` only), its stamps unchanged and without image or pair, so the mission's
    watchdog sees the data go stale and stops the robot. :meth:`read` returns ``None`` once ROS
    shuts down or :meth:`close` or :meth:`request_stop` is called.

    Messages that cannot be converted (a bad encoding, a malformed scan, an image whose size
    disagrees with camera_info) are dropped, counted in :attr:`errors` by exception class
    name, and named with their reason in a warning on the ROS log (at most one every 5 s).
    """

    def __init__(
        self,
        scan_topic: str,
        odom_topic: str,
        image_topic: str | None = None,
        camera_info_topic: str = "/camera/camera_info",
        *,
        compressed: bool = False,
        sync: SyncConfig | None = None,
        mode: Literal["pairs", "scans"] = "pairs",
        odom_timeout_s: float | None = None,
        frame_timeout_s: float = 0.1,
        wait: WaitPolicy | None = None,
    ) -> None:
        """Subscribe to the topics (``init_node`` must have been called).

        Args:
            scan_topic: ``sensor_msgs/LaserScan`` topic.
            odom_topic: ``nav_msgs/Odometry`` topic.
            image_topic: image topic, or ``None`` for scans and odometry only.
            camera_info_topic: ``sensor_msgs/CameraInfo`` topic of the image.
            compressed: the image topic carries ``sensor_msgs/CompressedImage``.
            sync: scan/image pairing parameters (default :class:`SyncConfig`).
            mode: ``"pairs"`` or ``"scans"`` (see the class docstring).
            odom_timeout_s: odometry older than this makes a frame's pose ``None``, seconds.
            frame_timeout_s: how long :meth:`read` waits before a stale frame, seconds.
            wait: how :meth:`wait_for_camera` waits (default :class:`WaitPolicy`: until the
                first camera_info comes, warning every 5 s).
        """
        rospy = import_rospy()
        sensor_msgs = import_ros_module("sensor_msgs.msg")
        nav_msgs = import_ros_module("nav_msgs.msg")
        self._scan_topic = scan_topic
        self._image_topic = image_topic or ""
        self._camera_info_topic = camera_info_topic
        self._mode = mode
        self._with_image = image_topic is not None
        self._odom_timeout_s = odom_timeout_s
        self._frame_timeout_s = frame_timeout_s
        self._wait = wait if wait is not None else WaitPolicy()
        self._sync: StreamSynchronizer[_ScanItem, _ImageItem] = StreamSynchronizer(
            sync if sync is not None else SyncConfig()
        )
        self._cond = threading.Condition()
        self._pairs: deque[SensorFrame] = deque()
        self._scan_frames: deque[SensorFrame] = deque(maxlen=1)
        self._newest: SensorFrame | None = None
        self._odom: _Odometry | None = None
        self._camera: CameraModel | None = None
        self._closed = False
        self._stop_requested = False
        self.frames_skipped = 0
        self.errors: dict[str, int] = {}
        # A scan subscriber's queue of 1 would drop scans while a callback runs; keep a few.
        self._subscribers = [
            rospy.Subscriber(scan_topic, sensor_msgs.LaserScan, self._on_scan, queue_size=5),
            rospy.Subscriber(odom_topic, nav_msgs.Odometry, self._on_odom, queue_size=5),
        ]
        if image_topic is not None:
            image_type = sensor_msgs.CompressedImage if compressed else sensor_msgs.Image
            self._decode: Callable[[RosMessage], UInt8Image] = (
                compressed_image_from_msg if compressed else image_from_msg
            )
            self._subscribers += [
                # buff_size: a raw VGA image is ~1 MB; rospy's default 64 kB buffer adds latency.
                rospy.Subscriber(
                    image_topic, image_type, self._on_image, queue_size=2, buff_size=2**24
                ),
                rospy.Subscriber(
                    camera_info_topic, sensor_msgs.CameraInfo, self._on_camera_info, queue_size=1
                ),
            ]

    @property
    def sync_report(self) -> SyncReport:
        """The synchroniser's counts: scans/images seen, paired, dropped (and why)."""
        with self._cond:
            return self._sync.report

    @property
    def stop_requested(self) -> bool:
        """Whether :meth:`request_stop` or :meth:`close` was called, or ROS shut down."""
        return self._stop_requested or self._closed or import_rospy().is_shutdown()

    def wait_for_camera(self, timeout_s: float | None = None) -> CameraModel | None:
        """Block until a ``camera_info`` arrived; returns its camera model.

        Waits as the source's :class:`WaitPolicy` says (by default until one comes, with a
        warning on the ROS log every few seconds); ``timeout_s`` replaces its timeout (``0``:
        none). Returns ``None`` when :meth:`request_stop` or :meth:`close` ends the wait.

        Raises:
            RosError: none arrived within the timeout.
        """
        policy = self._wait
        if timeout_s is not None:
            policy = dataclasses.replace(policy, timeout_s=timeout_s)

        def poll(seconds: float) -> CameraModel | None:
            with self._cond:
                self._cond.wait_for(lambda: self._camera is not None or self._closed, seconds)
                return self._camera

        rospy = import_rospy()
        return wait_for(
            poll,
            f"camera_info on {self._camera_info_topic}",
            policy,
            lambda: self.stop_requested,
            rospy.logwarn,
        )

    def _drop(self, topic: str, err: Exception) -> None:
        """Count a message that cannot be used, and say why on the ROS log (at most every 5 s)."""
        name = type(err).__name__
        with self._cond:
            self.errors[name] = self.errors.get(name, 0) + 1
        import_rospy().logwarn_throttle(_DROP_WARNING_PERIOD_S, f"dropped {topic}: {err}")

    def _frame(
        self,
        scan: LaserScan,
        arrival_s: float | None,
        image: _ImageItem | None = None,
        image_stamp_s: float | None = None,
        stale: bool = False,
    ) -> SensorFrame:
        """A frame of ``scan`` with the newest odometry (``pose=None`` when too old)."""
        odom = self._odom
        fresh = odom is not None and (
            self._odom_timeout_s is None or scan.stamp_s - odom.stamp_s <= self._odom_timeout_s
        )
        return SensorFrame(
            stamp_s=scan.stamp_s,
            scan=scan,
            image=None if image is None else image[0],
            image_stamp_s=image_stamp_s,
            pose=odom.pose if fresh and odom is not None else None,
            twist=odom.twist if fresh and odom is not None else None,
            camera=None if image is None else image[1],
            arrival_s=arrival_s,
            odom_stamp_s=None if odom is None else odom.stamp_s,
            stale=stale,
        )

    def _accept_pairs(self, pairs: list[Pair[_ScanItem, _ImageItem]]) -> None:
        for pair in pairs:
            scan, arrival = pair.scan
            if self._mode == "scans":
                self._pairs.clear()  # only the newest pair rides along
            self._pairs.append(self._frame(scan, arrival, pair.image, pair.image_stamp_s))

    def _on_scan(self, msg: RosMessage) -> None:
        arrival = time.time()
        try:
            scan = scan_from_msg(msg)
        except ScanError as err:
            self._drop(self._scan_topic, err)
            return
        with self._cond:
            if self._with_image:
                self._accept_pairs(self._sync.push_scan(scan.stamp_s, (scan, arrival)))
            if self._mode == "scans":
                self._scan_frames.append(self._frame(scan, arrival))
            self._cond.notify_all()

    def _on_image(self, msg: RosMessage) -> None:
        try:
            image = self._decode(msg)
        except ImageError as err:
            self._drop(self._image_topic, err)
            return
        stamp = stamp_of(msg)
        with self._cond:
            camera = self._camera
            if camera is None:
                return  # not usable before its calibration; camera_info comes with each image
            size_error = None
            if image.shape[:2] != (camera.height_px, camera.width_px):
                size_error = ImageError(
                    f"image is {image.shape[1]}x{image.shape[0]} px but camera_info says "
                    f"{camera.width_px}x{camera.height_px} px"
                )
            else:
                self._accept_pairs(self._sync.push_image(stamp, (image, camera)))
                self._cond.notify_all()
        if size_error is not None:
            self._drop(self._image_topic, size_error)

    def _on_camera_info(self, msg: RosMessage) -> None:
        try:
            camera = camera_from_msg(msg)
        except CameraModelError as err:
            self._drop(self._camera_info_topic, err)
            return
        with self._cond:
            self._camera = camera
            self._cond.notify_all()

    def _on_odom(self, msg: RosMessage) -> None:
        pose, twist = odometry_from_msg(msg)
        with self._cond:
            self._odom = _Odometry(pose, twist, stamp_of(msg))

    def _take(self) -> SensorFrame | None:
        if self._mode == "pairs":
            if not self._pairs:
                return None
            # Keep latency bounded: if the consumer fell behind, jump to the newest pair.
            self.frames_skipped += len(self._pairs) - 1
            frame = self._pairs[-1]
            self._pairs.clear()
            return frame
        if not self._scan_frames:
            return None
        frame = self._scan_frames.popleft()
        if not self._pairs:
            return frame
        return dataclasses.replace(frame, paired=self._pairs.popleft())

    def read(self) -> SensorFrame | None:
        """The next frame (see the class docstring), or ``None`` after shutdown or close."""
        rospy = import_rospy()
        while True:
            with self._cond:
                self._cond.wait_for(
                    lambda: (
                        self._closed
                        or bool(self._pairs if self._mode == "pairs" else self._scan_frames)
                    ),
                    self._frame_timeout_s,
                )
                if self._closed or self._stop_requested or rospy.is_shutdown():
                    return None
                frame = self._take()
                if frame is not None:
                    self._newest = frame
                    return frame
                if self._mode == "scans" and self._newest is not None:
                    # The stale frame repeats the scan only: its pair was already delivered.
                    newest = self._newest
                    return self._frame(newest.scan, newest.arrival_s, stale=True)

    def request_stop(self) -> None:
        """Make :meth:`read` return ``None`` within ``frame_timeout_s``; safe in a signal handler.

        Takes no lock (a signal handler may interrupt a thread that holds one): it only sets a
        flag that :meth:`read` checks every ``frame_timeout_s``.
        """
        self._stop_requested = True

    def close(self) -> None:
        """Unsubscribe from every topic; a pending :meth:`read` returns ``None``."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        for subscriber in self._subscribers:
            subscriber.unregister()
