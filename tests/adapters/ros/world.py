"""A tiny ROS 1 sensor world: publishes real scans, images, camera_info, odometry and TF.

Run as a separate process by the live ROS tests and by ``bench/ros_latency.py``::

    python tests/adapters/ros/world.py --object 2.0 0.0 0.15 [--simulate] [--compressed]

The robot (laser at its origin, REP 103 axes) sees cylinders of the given world positions and
radii. Scans (181 beams over ±90°, 1° apart, like a SICK LMS200) are ray-cast at
``--scan-rate`` Hz; every ``scan_rate / image_rate``-th scan also gets a 320×240 RGB image
stamped with the same time, showing every cylinder as a red band (the fake classifier of the
tests calls red crops ``espresso``) on a grey background. A static TF gives the camera optical
frame 0.3 m above the laser. With ``--simulate`` the robot integrates the
``geometry_msgs/Twist`` commands it receives on ``--cmd-vel`` (a unicycle); its pose is
published as ``nav_msgs/Odometry`` on ``--odom``.

With ``--scene coffee`` the world is instead the static synthetic scene of the detector's
end-to-end tests: a poster of scikit-image's coffee photo 1.5 m ahead at 5° (640×480 camera
0.2 m above the laser), which the real EfficientNet-Lite0 calls ``espresso``.

Commands on stdin, one per line: ``stop scan``, ``stop image``, ``stop odom``,
``stop camera_info`` (and ``start …`` to resume; ``start tf`` publishes the static TF when
``--hold tf`` kept it back), ``garble`` (the next ticks also publish a malformed scan, an image
of an unknown encoding, an image whose size disagrees with camera_info, and a scan stamped
0.5 s in the past), ``camera wide`` / ``camera narrow`` (camera_info and images switch to
another focal length, the same size), ``quit``. ``--hold NAME …`` starts with those stopped.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import threading
import time
from typing import Any

import numpy as np

from lcfusion.adapters.ros import (
    RospyTypes,
    camera_to_msg,
    compressed_image_to_msg,
    image_to_msg,
    import_ros_module,
    import_rospy,
    odometry_to_msg,
    scan_to_msg,
    transform_to_msg,
)
from lcfusion.adapters.sim.synthetic_scene import Poster, SyntheticScene, make_scene
from lcfusion.core.geometry import laser_to_camera, project_points
from lcfusion.core.types import CameraModel, Extrinsic, LaserScan, Pose2D, Transform3D, Twist

CAMERA = CameraModel.from_intrinsics(250.0, 250.0, 160.0, 120.0, 320, 240, frame_id="camera")
#: The same camera zoomed out (``camera wide``): a camera_info change mid-run.
WIDE_CAMERA = CameraModel.from_intrinsics(180.0, 180.0, 160.0, 120.0, 320, 240, frame_id="camera")
#: laser (X forward, Y left, Z up) -> camera optical (Z forward, X right, Y down), camera 0.3 m
#: above the laser, so laser points appear 0.3 m below the optical axis (+Y).
EXTRINSIC = Extrinsic(
    Transform3D(
        np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]]),
        np.array([0.0, 0.3, 0.0]),
        "laser",
        "camera",
    )
)
N_BEAMS = 181
ANGLE_MIN = -math.pi / 2.0
ANGLE_INCREMENT = math.pi / 180.0
RANGE_MAX = 8.0
RED = np.array([200, 30, 30], dtype=np.uint8)


def ray_cast(pose: Pose2D, objects: list[tuple[float, float, float]]) -> np.ndarray:
    """Ranges (m) of every beam from ``pose`` to the nearest cylinder surface (inf: no hit)."""
    bearings = pose.theta_rad + ANGLE_MIN + ANGLE_INCREMENT * np.arange(N_BEAMS)
    directions = np.stack([np.cos(bearings), np.sin(bearings)], axis=1)
    ranges = np.full(N_BEAMS, np.inf)
    for x, y, radius in objects:
        offset = np.array([x - pose.x_m, y - pose.y_m])
        along = directions @ offset
        miss2 = offset @ offset - along**2
        hit = (miss2 <= radius**2) & (along > 0.0)
        distance = along - np.sqrt(np.maximum(radius**2 - miss2, 0.0))
        ranges = np.where(hit & (distance < ranges), distance, ranges)
    return np.where(ranges <= RANGE_MAX, ranges, np.inf)


def render(scan: LaserScan, camera: CameraModel = CAMERA) -> np.ndarray:
    """An RGB image in which every column that sees a laser return is painted red."""
    image = np.full((camera.height_px, camera.width_px, 3), 110, dtype=np.uint8)
    bearings = scan.bearings_rad()
    finite = np.isfinite(scan.ranges_m)
    if not finite.any():
        return image
    r = scan.ranges_m[finite]
    points = np.stack(
        [r * np.cos(bearings[finite]), r * np.sin(bearings[finite]), np.zeros(r.size)], axis=1
    )
    projection = project_points(laser_to_camera(points, EXTRINSIC), camera)
    columns = projection.uv_px[projection.in_image, 0]
    if columns.size:
        # Fill between the extreme columns of each run of hits, so an object is a solid band.
        order = np.sort(columns)
        gaps = np.flatnonzero(np.diff(order) > 8.0)
        starts = np.concatenate([[order[0]], order[gaps + 1]])
        ends = np.concatenate([order[gaps], [order[-1]]])
        for start, end in zip(starts, ends, strict=True):
            image[:, max(0, int(start) - 1) : min(camera.width_px, int(end) + 2)] = RED
    return image


def coffee_scene() -> SyntheticScene:
    """The coffee poster of ``tests/e2e/test_detect_cli.py`` (1.5 m ahead, 5° left)."""
    from skimage import data

    photo = data.coffee()
    side = min(photo.shape[:2])
    top, left = (photo.shape[0] - side) // 2, (photo.shape[1] - side) // 2
    square = np.ascontiguousarray(photo[top : top + side, left : left + side])
    return make_scene([Poster(square, 1.5, math.radians(5.0), 0.5, 0.5)])


class World:
    """The simulated robot and its publishers."""

    def __init__(self, args: argparse.Namespace) -> None:
        rospy = import_rospy()
        sensor_msgs = import_ros_module("sensor_msgs.msg")
        nav_msgs = import_ros_module("nav_msgs.msg")
        geometry_msgs = import_ros_module("geometry_msgs.msg")
        self.rospy = rospy
        self.types = RospyTypes()
        self.args = args
        self.objects: list[tuple[float, float, float]] = [tuple(o) for o in args.object]
        self.scene = coffee_scene() if args.scene == "coffee" else None
        self.camera = CAMERA if self.scene is None else self.scene.camera
        self.extrinsic = EXTRINSIC if self.scene is None else self.scene.extrinsic
        self.pose = Pose2D(*args.start)
        self.command = Twist()
        self.lock = threading.Lock()
        self.stopped: set[str] = set(args.hold)
        self.garble = False
        image_type = sensor_msgs.CompressedImage if args.compressed else sensor_msgs.Image
        image_topic = args.image + ("/compressed" if args.compressed else "")
        self.scan_pub = rospy.Publisher(args.scan, sensor_msgs.LaserScan, queue_size=10)
        self.image_pub = rospy.Publisher(image_topic, image_type, queue_size=10)
        self.info_pub = rospy.Publisher(args.camera_info, sensor_msgs.CameraInfo, queue_size=10)
        self.odom_pub = rospy.Publisher(args.odom, nav_msgs.Odometry, queue_size=10)
        if args.simulate:
            rospy.Subscriber(args.cmd_vel, geometry_msgs.Twist, self.on_command, queue_size=10)
        if "tf" not in self.stopped:
            self.publish_static_tf()

    def publish_static_tf(self) -> None:
        """The camera optical frame's pose in the laser frame (a latched /tf_static)."""
        tf2_ros = import_ros_module("tf2_ros")
        # camera → laser: the camera's pose in the laser frame (parent laser, child camera).
        camera_in_laser = self.extrinsic.laser_to_camera.inverse()
        msg = transform_to_msg(camera_in_laser, self.rospy.get_time(), self.types)
        self.tf_broadcaster = tf2_ros.StaticTransformBroadcaster()
        self.tf_broadcaster.sendTransform(msg)

    def on_command(self, msg: Any) -> None:
        """Remember the newest velocity command."""
        with self.lock:
            self.command = Twist(float(msg.linear.x), float(msg.angular.z))

    def step(self, dt: float) -> None:
        """Integrate the unicycle for ``dt`` seconds under the newest command."""
        with self.lock:
            v, w = self.command.linear_mps, self.command.angular_radps
            p = self.pose
            theta = p.theta_rad + 0.5 * w * dt
            self.pose = Pose2D(
                p.x_m + v * dt * math.cos(theta),
                p.y_m + v * dt * math.sin(theta),
                p.theta_rad + w * dt,
            )

    def run(self) -> None:
        """Publish at the sensor rates until ``quit`` or shutdown."""
        period = 1.0 / self.args.scan_rate
        image_every = max(1, round(self.args.scan_rate / self.args.image_rate))
        tick = 0
        next_time = time.monotonic()
        while not self.rospy.is_shutdown() and "quit" not in self.stopped:
            stamp = self.rospy.get_time()
            if self.args.simulate and tick > 0:
                self.step(period)
            with self.lock:
                pose, command = self.pose, self.command
            scan = self.scan(pose, stamp)
            if "odom" not in self.stopped:
                self.odom_pub.publish(odometry_to_msg(pose, command, stamp, self.types))
            if "scan" not in self.stopped:
                self.scan_pub.publish(scan_to_msg(scan, self.types))
            if tick % image_every == 0:
                if "camera_info" not in self.stopped:
                    self.info_pub.publish(camera_to_msg(self.camera, stamp, self.types))
                if "image" not in self.stopped:
                    image = render(scan, self.camera) if self.scene is None else self.scene.image
                    self.image_pub.publish(self.image_msg(image, stamp))
            if self.garble:
                self.publish_garbage(scan, stamp)
            tick += 1
            next_time += period
            time.sleep(max(0.0, next_time - time.monotonic()))

    def publish_garbage(self, scan: LaserScan, stamp: float) -> None:
        """A malformed scan, two unusable images and a scan from the past."""
        bad_scan = scan_to_msg(scan, self.types)
        bad_scan.angle_increment = float("nan")
        self.scan_pub.publish(bad_scan)
        image = render(scan, self.camera)
        unknown = image_to_msg(image, stamp, self.camera.frame_id, self.types)
        unknown.encoding = "32FC1"
        self.image_pub.publish(unknown)
        half = np.ascontiguousarray(image[::2, ::2])
        self.image_pub.publish(image_to_msg(half, stamp + 0.001, self.camera.frame_id, self.types))
        old = dataclasses.replace(scan, stamp_s=stamp - 0.5)
        self.scan_pub.publish(scan_to_msg(old, self.types))

    def scan(self, pose: Pose2D, stamp: float) -> LaserScan:
        """The scan seen from ``pose`` (or the static scene's scan), stamped ``stamp``."""
        if self.scene is not None:
            s = self.scene.scan
            return LaserScan(
                stamp,
                s.frame_id,
                s.angle_min_rad,
                s.angle_increment_rad,
                s.range_min_m,
                s.range_max_m,
                s.ranges_m,
            )
        return LaserScan(
            stamp,
            "laser",
            ANGLE_MIN,
            ANGLE_INCREMENT,
            0.05,
            RANGE_MAX,
            ray_cast(pose, self.objects),
        )

    def image_msg(self, rgb: np.ndarray, stamp: float) -> Any:
        """A raw or PNG-compressed image message."""
        if not self.args.compressed:
            return image_to_msg(rgb, stamp, self.camera.frame_id, self.types)
        return compressed_image_to_msg(rgb, stamp, self.camera.frame_id, self.types, "png")

    def read_commands(self) -> None:
        """Apply stdin commands (``stop scan`` …, ``quit``)."""
        for line in sys.stdin:
            words = line.split()
            if words[:1] == ["stop"] and len(words) == 2:
                self.stopped.add(words[1])
            elif words[:1] == ["start"] and len(words) == 2:
                if words[1] == "tf" and "tf" in self.stopped:
                    self.publish_static_tf()
                self.stopped.discard(words[1])
            elif words == ["garble"]:
                self.garble = True
            elif words[:1] == ["camera"] and len(words) == 2:
                self.camera = WIDE_CAMERA if words[1] == "wide" else CAMERA
            elif words == ["quit"]:
                self.stopped.add("quit")
            print(f"world: {line.strip()}", flush=True)


def main() -> None:
    """Parse the options and run the world."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--object",
        nargs=3,
        type=float,
        action="append",
        default=[],
        metavar=("X", "Y", "R"),
        help="cylinder in the world frame, metres",
    )
    parser.add_argument(
        "--start", nargs=3, type=float, default=[0.0, 0.0, 0.0], metavar=("X", "Y", "THETA")
    )
    parser.add_argument("--simulate", action="store_true", help="integrate cmd_vel")
    parser.add_argument("--scene", choices=("cylinders", "coffee"), default="cylinders")
    parser.add_argument("--compressed", action="store_true", help="publish PNG CompressedImage")
    parser.add_argument("--scan-rate", type=float, default=30.0)
    parser.add_argument("--image-rate", type=float, default=10.0)
    parser.add_argument("--scan", default="/scan")
    parser.add_argument("--image", default="/camera/image_raw")
    parser.add_argument("--camera-info", default="/camera/camera_info")
    parser.add_argument("--odom", default="/RosAria/pose")
    parser.add_argument("--cmd-vel", default="/RosAria/cmd_vel")
    parser.add_argument(
        "--hold", nargs="+", default=[], metavar="NAME", help="start with these stopped (tf …)"
    )
    args = parser.parse_args()
    rospy = import_rospy()
    rospy.init_node("lcfusion_world", anonymous=True, disable_signals=True)
    world = World(args)
    threading.Thread(target=world.read_commands, daemon=True).start()
    print("world: running", flush=True)
    try:
        world.run()
    except KeyboardInterrupt:
        print("world: interrupted", flush=True)
    finally:
        rospy.signal_shutdown("world finished")


if __name__ == "__main__":
    main()
