"""The trajectory log of a run: one sample per control step, for CSV files and plots."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lcfusion.core.types import FloatArray

__all__ = ["TRAJECTORY_COLUMNS", "TrajectorySample", "trajectory_arrays"]

#: Column names of a trajectory table, in order (``trajectory.csv``'s header).
TRAJECTORY_COLUMNS: tuple[str, ...] = (
    "t_s",
    "x_m",
    "y_m",
    "theta_rad",
    "v_mps",
    "omega_radps",
    "mode",
)


@dataclass(frozen=True)
class TrajectorySample:
    """The robot at one control step.

    Attributes:
        t_s: time on the mission's clock, seconds.
        x_m, y_m, theta_rad: odometry pose, world frame (metres, radians CCW).
        v_mps, omega_radps: the command sent in this step (m/s, rad/s).
        mode: the controller or mission mode that produced the command.
    """

    t_s: float
    x_m: float
    y_m: float
    theta_rad: float
    v_mps: float
    omega_radps: float
    mode: str


def trajectory_arrays(samples: Sequence[TrajectorySample]) -> dict[str, FloatArray]:
    """The numeric columns of ``samples`` as (N,) float64 arrays keyed by column name."""
    return {
        name: np.array([getattr(s, name) for s in samples], dtype=np.float64)
        for name in TRAJECTORY_COLUMNS
        if name != "mode"
    }
