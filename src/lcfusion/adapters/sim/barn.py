"""The BARN benchmark's 300 static worlds in the 2D kinematic simulator.

Data: ``barn_cylinders_xy.npz`` (the cylinder centres of every world, radius 0.075 m) and
``path_files/path_{i}.npy`` (reference paths) from the BARN challenge, described in
``shared/data/barn/SOURCE.md``. Frames and scoring follow the upstream ``run.py``:

* start (−2.25, 3) facing +y (yaw 1.57 rad), goal (−2.25, 13) — 10 m ahead;
* path cell (row, col) → x = 0.15·row − 4.575, y = 0.15·col + 5.075; the path length runs
  from the start through the cells to the goal;
* success = within 1 m of the goal within 100 s without a collision;
* metric = success · t_opt / clip(t, 2·t_opt, 8·t_opt) with t_opt = path length / 2 m/s.

The robot is a Jackal-sized disc (radius 0.33 m: half the diagonal of its 0.508 × 0.430 m
footprint) with a 270° laser (0.5° beams, 10 m), as the Jackal's Hokuyo UTM-30LX.
:func:`lcfusion.app.barn.run_barn_episode` drives an episode with the mission loop.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from lcfusion.adapters.sim.kinematic2d import Kinematic2DSim, LaserSpec, OdometryDrift, World2D
from lcfusion.core.geometry import arc_lengths
from lcfusion.core.navigation import CONTROLLERS, ControllerConfig, DiffDriveLimits
from lcfusion.core.types import FloatArray, Pose2D
from lcfusion.errors import FormatError

__all__ = [
    "BARN_GOAL",
    "BARN_LASER",
    "BARN_LIMITS",
    "BARN_NOISY_DRIFT",
    "BARN_NOISY_LASER",
    "BARN_ROBOT_RADIUS_M",
    "BARN_START",
    "BARN_SUCCESS_RADIUS_M",
    "BARN_TIMEOUT_S",
    "BarnWorlds",
    "barn_controllers",
    "barn_metric",
]

BARN_START = Pose2D(-2.25, 3.0, 1.57)
BARN_GOAL = Pose2D(-2.25, 13.0, 1.57)
BARN_CYLINDER_RADIUS_M = 0.075
BARN_ROBOT_RADIUS_M = 0.33
BARN_SUCCESS_RADIUS_M = 1.0
#: The controllers' own goal tolerance, metres: well inside the success radius, so the
#: episode (on the true pose) decides the success, also when the odometry drifts.
BARN_CONTROLLER_TOLERANCE_M = 0.25
BARN_TIMEOUT_S = 100.0
BARN_LASER = LaserSpec(fov_deg=270.0, resolution_deg=0.5, range_min_m=0.05, range_max_m=10.0)
#: The noisy-sensing column: σ = 2 cm range noise and 2 % of beams dropped, per scan.
BARN_NOISY_LASER = BARN_LASER.model_copy(update={"noise_std_m": 0.02, "dropout_fraction": 0.02})
#: … and odometry that drifts by 1 % of the distance and 0.5° per metre travelled.
BARN_NOISY_DRIFT = OdometryDrift(distance_fraction=0.01, heading_rad_per_m=math.radians(0.5))
#: Jackal-like base: 0.37 m track, 2 m/s, 4 rad/s (its ``jackal_control`` limits), with
#: gentler accelerations (2 m/s², 6 rad/s²) than the firmware's.
BARN_LIMITS = DiffDriveLimits(
    wheel_separation_m=0.37,
    max_wheel_speed_mps=2.0,
    max_linear_mps=2.0,
    max_angular_radps=4.0,
    max_linear_accel_mps2=2.0,
    max_angular_accel_radps2=6.0,
)


class BarnWorlds:
    """The BARN worlds stored in a data folder (``…/shared/data/barn``)."""

    def __init__(self, data_dir: Path) -> None:
        cylinders = data_dir / "barn_cylinders_xy.npz"
        if not cylinders.is_file():
            raise FormatError(f"BARN cylinder file not found: {cylinders}")
        with np.load(cylinders) as archive:
            self._cylinders = {key: np.asarray(archive[key]) for key in archive.files}
        self.data_dir = data_dir

    def __len__(self) -> int:
        return len(self._cylinders)

    def world(self, index: int) -> World2D:
        """World ``index`` as circles of radius 0.075 m."""
        key = f"world_{index}"
        if key not in self._cylinders:
            raise FormatError(f"no {key} in {self.data_dir}; it holds {len(self)} worlds")
        xy = self._cylinders[key]
        circles = np.column_stack([xy, np.full(len(xy), BARN_CYLINDER_RADIUS_M)])
        return World2D(circles)

    def simulator(self, index: int, noisy: bool = False) -> Kinematic2DSim:
        """World ``index`` in the 2D simulator, ready for an episode.

        The Jackal disc stands at the BARN start, with the BARN laser and limits; motion and
        contacts are integrated in 25 ms sub-steps. ``noisy`` gives the laser
        :data:`BARN_NOISY_LASER` and the odometry :data:`BARN_NOISY_DRIFT`, seeded with the
        world's index (so a noisy run is repeatable).
        """
        return Kinematic2DSim(
            self.world(index),
            start=BARN_START,
            robot_radius_m=BARN_ROBOT_RADIUS_M,
            laser=BARN_NOISY_LASER if noisy else BARN_LASER,
            limits=BARN_LIMITS,
            substep_s=0.025,
            seed=index,
            drift=BARN_NOISY_DRIFT if noisy else None,
        )

    def reference_path(self, index: int) -> FloatArray:
        """(K, 2) the reference path, start and goal included, world frame, metres."""
        path_file = self.data_dir / "path_files" / f"path_{index}.npy"
        if not path_file.is_file():
            raise FormatError(f"BARN path file not found: {path_file}")
        cells = np.load(path_file).astype(np.float64)
        xy = np.column_stack([0.15 * cells[:, 0] - 4.575, 0.15 * cells[:, 1] + 5.075])
        return np.vstack([[BARN_START.x_m, BARN_START.y_m], xy, [BARN_GOAL.x_m, BARN_GOAL.y_m]])

    def path_length_m(self, index: int) -> float:
        """Length of the reference path, start and goal included, metres (upstream run.py)."""
        return float(np.hypot(*np.diff(self.reference_path(index), axis=0).T).sum())

    def difficulty(self, index: int) -> float:
        """A difficulty index: 1 / the mean clearance along the reference path, 1/m.

        The clearance is the distance from the path (sampled every 5 cm, the obstacle field
        only: y from 5 m to 9.6 m) to the nearest cylinder's surface. This is the BARN
        paper's "distance to closest obstacle" metric, computed here because the dataset's
        own difficulty metrics are not published; tighter worlds score higher.
        """
        path = self.reference_path(index)
        along = arc_lengths(path)
        s = np.arange(0.0, along[-1], 0.05)
        samples = np.column_stack(
            [np.interp(s, along, path[:, 0]), np.interp(s, along, path[:, 1])]
        )
        field = samples[(samples[:, 1] >= 5.0) & (samples[:, 1] <= 9.6)]
        if field.shape[0] == 0:
            return 0.0
        clearance = self.world(index).clearance(field)
        return float(1.0 / max(float(np.mean(clearance)), 1e-3))


def barn_metric(success: bool, actual_time_s: float, path_length_m: float) -> float:
    """BARN's score: success · t_opt / clip(t, 2·t_opt, 8·t_opt), t_opt = length / 2 m/s."""
    optimal = path_length_m / 2.0
    return float(success) * optimal / float(np.clip(actual_time_s, 2.0 * optimal, 8.0 * optimal))


def barn_controllers(max_speed_mps: float = 1.0) -> dict[str, ControllerConfig]:
    """The controllers compared on BARN, sized for the Jackal disc and its limits.

    All get the same speed caps (``max_speed_mps`` in the field and the P-controller), the
    same robot radius and limits, a goal tolerance of :data:`BARN_CONTROLLER_TOLERANCE_M` and
    no final yaw rotation (BARN scores position only);
    everything else is their own: ``thesis`` is :meth:`ControllerConfig.thesis`,
    ``lcfusion`` the default :class:`ControllerConfig` (the map planner on),
    ``lcfusion-reactive`` :meth:`ControllerConfig.reactive` (without it).
    """
    configs: dict[str, ControllerConfig] = {}
    for name in CONTROLLERS:
        base = ControllerConfig.preset(name, BARN_LIMITS)
        configs[name] = base.model_copy(
            update={
                "potential": base.potential.model_copy(
                    update={"robot_radius_m": BARN_ROBOT_RADIUS_M, "max_linear_mps": max_speed_mps}
                ),
                "p_control": base.p_control.model_copy(update={"max_linear_mps": max_speed_mps}),
                "goal": base.goal.model_copy(
                    update={"xy_tolerance_m": BARN_CONTROLLER_TOLERANCE_M, "rotate_to_yaw": False}
                ),
            }
        )
    return configs
