"""The MuJoCo simulator: a kinematic differential-drive robot with a laser and a camera.

:class:`MujocoSimulator` implements three ports at once — :class:`~lcfusion.core.ports.SensorSource`
(``read``), :class:`~lcfusion.core.ports.RobotBase` (``send``) and
:class:`~lcfusion.core.ports.Clock` (``now``/``sleep`` in simulation seconds) — so the app layer
cannot tell it from a robot.

Time only moves when the caller lets it: ``sleep(dt)`` drives the robot with the last command
for ``dt`` sim seconds, and ``read()`` advances to the next laser tick that has not been read
yet (ticks at ``laser.rate_hz``) and returns that scan, with a freshly rendered image on the
ticks where the camera (``camera.rate_hz``) fires and ``image=None`` otherwise. Ticks passed
over by a long ``sleep`` are skipped, as a live sensor's messages would be. ``place(pose)``
teleports the robot without moving time, to hold it at chosen static poses.

The robot is kinematic: its pose follows the commanded (v, ω) exactly, integrated about the
instantaneous centre of curvature (:func:`lcfusion.core.navigation.kinematics.integrate_pose`)
and written into the robot's free joint; MuJoCo's collision detection then reports contacts
with walls, obstacles and objects, and a step into contact is undone (the robot stops at the
obstacle, as a bumper would stop it). Odometry (``SensorFrame.pose``) equals the ground truth
(no slip is simulated). Each frame also carries ``ground_truth`` (the true pose), ``collisions``
(events so far) and, with an image, the ``camera`` model and laser→camera ``extrinsic``; the
geom each beam of the last scan hit first is kept as ``last_scan_geom_ids``.
"""

from __future__ import annotations

import ctypes.util
import importlib
import math
import os
from types import ModuleType
from typing import Any

import numpy as np
import numpy.typing as npt

from lcfusion.adapters.sim.scenario import ObstacleSpec, Scenario
from lcfusion.adapters.sim.world import (
    CAMERA_NAME,
    LASER_SITE,
    MOVER_PREFIX,
    ROBOT_BODY,
    ROBOT_COLLIDER,
    build_world,
    laser_to_camera_extrinsic,
)
from lcfusion.core.frames import SensorFrame
from lcfusion.core.navigation.kinematics import integrate_pose
from lcfusion.core.types import (
    CameraModel,
    Extrinsic,
    FloatArray,
    LaserScan,
    Pose2D,
    Twist,
    UInt8Image,
)
from lcfusion.errors import SimulationError

__all__ = ["MujocoSimulator", "camera_model_for", "import_mujoco"]

#: Tolerance when comparing sim times, seconds (ticks are computed from integer counts).
_TIME_EPS_S = 1e-9


def import_mujoco() -> ModuleType:
    """Import MuJoCo with a headless OpenGL backend chosen first (EGL, else OSMesa).

    ``MUJOCO_GL`` must be set before ``mujoco`` is imported; an explicit user setting wins.
    """
    if "MUJOCO_GL" not in os.environ:
        use_osmesa = ctypes.util.find_library("EGL") is None and ctypes.util.find_library("OSMesa")
        os.environ["MUJOCO_GL"] = "osmesa" if use_osmesa else "egl"
    try:
        module = importlib.import_module("mujoco")
    except ImportError as err:
        msg = "the simulator needs MuJoCo: pip install 'lcfusion[sim]'"
        raise SimulationError(msg) from err
    return module


def camera_model_for(width_px: int, height_px: int, fovy_deg: float, frame_id: str) -> CameraModel:
    """The pinhole model of a MuJoCo camera: fy from the vertical field of view, square pixels.

    fy = fx = (H / 2) / tan(fovy / 2); the principal point is the image centre in OpenCV's
    pixel-centre convention, ((W − 1) / 2, (H − 1) / 2). No distortion.
    """
    focal = (height_px / 2.0) / math.tan(math.radians(fovy_deg) / 2.0)
    return CameraModel.from_intrinsics(
        focal,
        focal,
        (width_px - 1) / 2.0,
        (height_px - 1) / 2.0,
        width_px,
        height_px,
        frame_id=frame_id,
    )


class MujocoSimulator:
    """A scenario running in MuJoCo, behind the SensorSource, RobotBase and Clock ports.

    Args:
        scenario: the validated scenario.
        seed: seed of the laser noise; defaults to the scenario's ``seed``.
        render: render camera images (needs an OpenGL backend); ``False`` gives laser-only
            frames, which works without any GL.
        duration_s: ``read()`` returns ``None`` once sim time passes this many seconds
            (default: the scenario's mission time limit).

    Raises:
        SimulationError: MuJoCo is missing, the world does not compile, or no renderer can
            be created.
    """

    def __init__(
        self,
        scenario: Scenario,
        seed: int | None = None,
        render: bool = True,
        duration_s: float | None = None,
    ) -> None:
        self._mj = import_mujoco()
        mj = self._mj
        self.scenario = scenario
        world = build_world(scenario)
        try:
            self._model = mj.MjModel.from_xml_string(world.xml, world.assets)
        except ValueError as err:
            msg = f"scenario {scenario.name!r} does not compile in MuJoCo: {err}"
            raise SimulationError(msg) from err
        self._data = mj.MjData(self._model)
        self._rng = np.random.default_rng(scenario.seed if seed is None else seed)
        self._duration_s = scenario.mission.time_limit_s if duration_s is None else duration_s
        self._robot_body = mj.mj_name2id(self._model, mj.mjtObj.mjOBJ_BODY, ROBOT_BODY)
        self._collider = mj.mj_name2id(self._model, mj.mjtObj.mjOBJ_GEOM, ROBOT_COLLIDER)
        self._laser_site = mj.mj_name2id(self._model, mj.mjtObj.mjOBJ_SITE, LASER_SITE)
        self._geom_names = [
            mj.mj_id2name(self._model, mj.mjtObj.mjOBJ_GEOM, i) or f"geom_{i}"
            for i in range(self._model.ngeom)
        ]
        laser = scenario.laser
        self._bearings = np.radians(
            -laser.fov_deg / 2.0 + laser.resolution_deg * np.arange(laser.n_beams)
        )
        self._laser_dt = 1.0 / laser.rate_hz
        self._camera_dt = 1.0 / scenario.camera.rate_hz
        self._camera = camera_model_for(
            scenario.camera.width_px,
            scenario.camera.height_px,
            scenario.camera.fovy_deg,
            "camera_optical",
        )
        self._extrinsic = laser_to_camera_extrinsic(scenario.camera)
        self._renderer: Any = None
        if render:
            try:
                self._renderer = mj.Renderer(
                    self._model, scenario.camera.height_px, scenario.camera.width_px
                )
            except Exception as err:  # the GL backends raise assorted error types
                msg = (
                    f"cannot create a MuJoCo renderer with MUJOCO_GL={os.environ['MUJOCO_GL']!r}"
                    f" ({type(err).__name__}: {err}); try MUJOCO_GL=egl or MUJOCO_GL=osmesa, or "
                    "run without the camera"
                )
                raise SimulationError(msg) from err
        start = scenario.robot.start
        self._pose = Pose2D(start.x_m, start.y_m, start.theta_rad)
        self._command = Twist()
        self._time_s = 0.0
        self._next_laser_tick = 0
        self._next_camera_time_s = 0.0
        self._blocked = False
        self._collisions = 0
        self._contact_geoms: set[str] = set()
        self._last_scan_geom_ids: npt.NDArray[np.int32] = np.empty(0, dtype=np.int32)
        self._last_scan_geom_ids.setflags(write=False)
        self._movers = self._mover_bodies()
        self._contact_geoms.update(self._apply_pose())

    @property
    def camera_model(self) -> CameraModel:
        """Intrinsics of the rendered images (exact: derived from the MuJoCo camera)."""
        return self._camera

    @property
    def extrinsic(self) -> Extrinsic:
        """The true laser→camera-optical extrinsic of the simulated robot."""
        return self._extrinsic

    @property
    def true_pose(self) -> Pose2D:
        """Ground-truth robot pose in the world frame (metres, radians)."""
        return self._pose

    @property
    def collisions(self) -> int:
        """Number of collision events so far (a contact that starts counts once)."""
        return self._collisions

    @property
    def blocked(self) -> bool:
        """Whether the last motion step was stopped by a collision."""
        return self._blocked

    @property
    def contact_geoms(self) -> frozenset[str]:
        """Names of every geom the robot has touched so far."""
        return frozenset(self._contact_geoms)

    @property
    def mj_model(self) -> Any:
        """The compiled ``mujoco.MjModel`` (for tests and advanced use; do not edit it)."""
        return self._model

    @property
    def mj_data(self) -> Any:
        """The ``mujoco.MjData`` holding the current state."""
        return self._data

    @property
    def last_scan_geom_ids(self) -> npt.NDArray[np.int32]:
        """MuJoCo geom id each beam of the last ``scan()`` hit first, −1 for no hit (read-only).

        One entry per beam, in beam order; empty before the first scan. A geom's name is
        ``mj_id2name(mj_model, mjOBJ_GEOM, id)`` (``obstacle_{i}``, ``object_{i}``, walls).
        """
        return self._last_scan_geom_ids

    @property
    def laser_period_s(self) -> float:
        """Time between laser ticks, seconds."""
        return self._laser_dt

    def now(self) -> float:
        """Current simulation time, seconds since the start."""
        return self._time_s

    def sleep(self, seconds: float) -> None:
        """Drive the robot with the current command for ``seconds`` sim seconds."""
        if seconds < 0.0 or not math.isfinite(seconds):
            msg = f"sleep needs a finite non-negative duration, got {seconds} s"
            raise SimulationError(msg)
        self._advance_to(self._time_s + seconds)

    def send(self, command: Twist) -> None:
        """Command a body-frame velocity (m/s forward, rad/s CCW) until the next command."""
        if not (math.isfinite(command.linear_mps) and math.isfinite(command.angular_radps)):
            msg = f"velocity command must be finite, got {command}"
            raise SimulationError(msg)
        self._command = command

    def place(self, pose: Pose2D) -> None:
        """Teleport the robot to ``pose`` (world frame, metres, radians) without moving time.

        Not a motion: no collision is counted, the robot is no longer ``blocked``, and the
        command sent before keeps driving it from ``pose`` on the next ``sleep`` or ``read``
        (send a zero :class:`~lcfusion.core.types.Twist` to hold it there).

        Raises:
            SimulationError: the pose is not finite, or the robot there would touch a solid or
                a wall (MuJoCo's collision detection reports a contact); the robot then stays
                where it was.
        """
        if not all(math.isfinite(v) for v in (pose.x_m, pose.y_m, pose.theta_rad)):
            msg = f"cannot place the robot at a non-finite pose {pose}"
            raise SimulationError(msg)
        previous = self._pose
        self._pose = pose
        touched = self._apply_pose()
        if touched:
            self._pose = previous
            self._apply_pose()
            msg = (
                f"cannot place the robot at (x={pose.x_m} m, y={pose.y_m} m, "
                f"theta={pose.theta_rad} rad): it would touch {', '.join(sorted(touched))}"
            )
            raise SimulationError(msg)
        self._blocked = False

    def read(self) -> SensorFrame | None:
        """The next laser tick's frame (with an image when the camera fires), or ``None``.

        ``None`` once sim time would pass the run's duration.
        """
        tick_time = self._next_laser_tick * self._laser_dt
        if tick_time < self._time_s - _TIME_EPS_S:
            self._next_laser_tick = math.ceil(self._time_s / self._laser_dt - 1e-6)
            tick_time = self._next_laser_tick * self._laser_dt
        if tick_time > self._duration_s + _TIME_EPS_S:
            return None
        self._advance_to(tick_time)
        self._next_laser_tick += 1
        scan = self.scan()
        image: UInt8Image | None = None
        if self._renderer is not None and tick_time >= self._next_camera_time_s - _TIME_EPS_S:
            image = self.render()
            periods = math.floor((tick_time + _TIME_EPS_S) / self._camera_dt) + 1
            self._next_camera_time_s = periods * self._camera_dt
        return self._frame(tick_time, scan, image)

    def snapshot(self) -> SensorFrame:
        """A scan and an image at the current pose and time, without advancing time.

        For holding the robot at poses set with :meth:`place` (evaluation frames).

        Raises:
            SimulationError: the simulator was created with ``render=False``.
        """
        scan = self.scan()
        return self._frame(self._time_s, scan, self.render())

    def _frame(self, stamp_s: float, scan: LaserScan, image: UInt8Image | None) -> SensorFrame:
        """The frame of ``scan`` (and ``image``, stamped alike) at the current state."""
        return SensorFrame(
            stamp_s=stamp_s,
            scan=scan,
            image=image,
            image_stamp_s=stamp_s if image is not None else None,
            pose=self._pose,
            twist=self._command,
            camera=self._camera if image is not None else None,
            extrinsic=self._extrinsic if image is not None else None,
            ground_truth=self._pose,
            collisions=self._collisions,
        )

    def scan(self) -> LaserScan:
        """A laser scan at the current pose and time (one ray per beam, with noise)."""
        mj = self._mj
        laser = self.scenario.laser
        origin = np.array(self._data.site_xpos[self._laser_site], dtype=np.float64)
        angles = self._pose.theta_rad + self._bearings
        directions = np.zeros((angles.size, 3))
        directions[:, 0] = np.cos(angles)
        directions[:, 1] = np.sin(angles)
        geom_ids = np.full(angles.size, -1, dtype=np.int32)
        distances = np.full(angles.size, -1.0)
        mj.mj_multiRay(
            self._model,
            self._data,
            origin,
            directions.reshape(-1),
            None,
            1,
            self._robot_body,
            geom_ids,
            distances,
            None,
            angles.size,
            laser.range_max_m,
        )
        geom_ids.setflags(write=False)
        self._last_scan_geom_ids = geom_ids
        ranges: FloatArray = np.where(
            (distances >= 0.0) & (distances <= laser.range_max_m), distances, np.inf
        )
        if laser.noise_std_m > 0.0:
            ranges = ranges + self._rng.normal(0.0, laser.noise_std_m, ranges.size)
        return LaserScan(
            stamp_s=self._time_s,
            frame_id="laser",
            angle_min_rad=float(self._bearings[0]),
            angle_increment_rad=math.radians(laser.resolution_deg),
            range_min_m=laser.range_min_m,
            range_max_m=laser.range_max_m,
            ranges_m=ranges,
        )

    def render(self) -> UInt8Image:
        """The camera image at the current pose (RGB, uint8, H×W×3)."""
        if self._renderer is None:
            msg = "this simulator was created with render=False"
            raise SimulationError(msg)
        self._renderer.update_scene(self._data, camera=CAMERA_NAME)
        image: UInt8Image = np.array(self._renderer.render(), dtype=np.uint8)
        return image

    def close(self) -> None:
        """Release the renderer's GL context."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def _advance_to(self, target_s: float) -> None:
        # Sub-steps no longer than a laser period keep collision checks from tunnelling. A
        # sub-step that would make the robot touch something is undone: the robot is blocked
        # (as a bumper would stop it) and one collision event is counted until it moves freely.
        while self._time_s < target_s - _TIME_EPS_S:
            dt = min(self._laser_dt, target_s - self._time_s)
            previous = self._pose
            self._pose = integrate_pose(self._pose, self._command, dt)
            self._time_s += dt
            touched = self._apply_pose()
            if touched:
                self._contact_geoms.update(touched)
                if not self._blocked:
                    self._collisions += 1
                self._blocked = True
                self._pose = previous
                self._apply_pose()
            else:
                self._blocked = False
        self._time_s = max(self._time_s, target_s)

    def _mover_bodies(self) -> list[tuple[int, ObstacleSpec]]:
        """(mocap index, solid) of every solid with a path."""
        mj = self._mj
        groups = (("obstacle", self.scenario.obstacles), ("object", self.scenario.objects))
        movers = []
        for group, solids in groups:
            for index, solid in enumerate(solids):
                if solid.path is None:
                    continue
                name = f"{MOVER_PREFIX}{group}_{index}"
                body = mj.mj_name2id(self._model, mj.mjtObj.mjOBJ_BODY, name)
                movers.append((int(self._model.body_mocapid[body]), solid))
        return movers

    def _apply_pose(self) -> set[str]:
        """Write the pose (and the moving solids' positions at the current sim time) into
        MuJoCo and run collision detection; names of the geoms touched."""
        mj = self._mj
        for mocap, solid in self._movers:
            x, y = solid.position_at(self._time_s)
            self._data.mocap_pos[mocap] = (x, y, 0.0)
        half = self._pose.theta_rad / 2.0
        self._data.qpos[:7] = [
            self._pose.x_m,
            self._pose.y_m,
            0.0,
            math.cos(half),
            0.0,
            0.0,
            math.sin(half),
        ]
        self._data.qvel[:] = 0.0
        mj.mj_forward(self._model, self._data)
        touched: set[str] = set()
        for contact in self._data.contact[: self._data.ncon]:
            pair = (int(contact.geom1), int(contact.geom2))
            if self._collider in pair and contact.dist < 0.0:
                other = pair[1] if pair[0] == self._collider else pair[0]
                touched.add(self._geom_names[other])
        return touched

    def __enter__(self) -> MujocoSimulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
