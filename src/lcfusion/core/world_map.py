"""A neutral top-down description of a world: what a map picture draws.

Simulators describe their worlds in their own terms (a MuJoCo scenario of boxes and cylinders,
a 2D kinematic world of circles and wall segments); both convert to a :class:`WorldMap`, so one
drawing serves them all; :class:`MapMarker` places what a run adds to the map. World frame,
metres. Malformed values raise :class:`~lcfusion.errors.NavigationError`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from lcfusion.core.types import FloatArray
from lcfusion.errors import NavigationError

__all__ = ["MapMarker", "MapObject", "WorldMap"]


def _finite(name: str, values: FloatArray) -> None:
    if not np.all(np.isfinite(values)):
        raise NavigationError(f"{name} must be finite, got {values.tolist()}")


@dataclass(frozen=True)
class MapMarker:
    """A labelled point on a map (world frame, metres): a stop, a detected object; ``text``
    may be empty."""

    x_m: float
    y_m: float
    text: str = ""


@dataclass(frozen=True, eq=False)
class MapObject:
    """A labelled object of interest: its footprint and the label a detector should report.

    Attributes:
        label: the expected class name.
        x_m, y_m: where the label is written (the object's centre), metres.
        radius_m: the footprint is a circle of this radius about (x_m, y_m), or ``None``.
        corners_m: the footprint is this (K, 2) polygon, or ``None``; exactly one of
            ``radius_m`` and ``corners_m`` is given.
    """

    label: str
    x_m: float
    y_m: float
    radius_m: float | None = None
    corners_m: FloatArray | None = None

    def __post_init__(self) -> None:
        if (self.radius_m is None) == (self.corners_m is None):
            raise NavigationError(f"object {self.label!r} needs exactly one of radius_m, corners_m")
        if self.radius_m is not None and not self.radius_m > 0.0:
            raise NavigationError(f"object {self.label!r} radius must be positive: {self.radius_m}")
        if self.corners_m is not None:
            corners = np.asarray(self.corners_m, dtype=np.float64).reshape(-1, 2)
            _finite(f"object {self.label!r} corners", corners)
            object.__setattr__(self, "corners_m", corners)


@dataclass(frozen=True, eq=False)
class WorldMap:
    """Static obstacles, objects of interest and the extent of a world, seen from above.

    Attributes:
        circles_m: (N, 3) circular obstacles ``x, y, r``, metres.
        polygons_m: obstacle footprints, each a (K, 2) polygon, metres.
        segments_m: (M, 4) walls ``x0, y0, x1, y1``, metres.
        objects: the objects of interest (drawn apart from the obstacles, labelled).
        bounds_m: ``(x_min, y_min, x_max, y_max)`` a picture should show, metres, or ``None``
            to fit whatever is drawn.
    """

    circles_m: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    polygons_m: Sequence[FloatArray] = ()
    segments_m: FloatArray = field(default_factory=lambda: np.zeros((0, 4)))
    objects: Sequence[MapObject] = ()
    bounds_m: tuple[float, float, float, float] | None = None

    def __post_init__(self) -> None:
        circles = np.asarray(self.circles_m, dtype=np.float64).reshape(-1, 3)
        segments = np.asarray(self.segments_m, dtype=np.float64).reshape(-1, 4)
        polygons = tuple(np.asarray(p, dtype=np.float64).reshape(-1, 2) for p in self.polygons_m)
        _finite("circles", circles)
        _finite("segments", segments)
        for polygon in polygons:
            _finite("polygon corners", polygon)
        if np.any(circles[:, 2] <= 0.0):
            raise NavigationError(f"circle radii must be positive, got {circles[:, 2].tolist()}")
        if self.bounds_m is not None:
            x_min, y_min, x_max, y_max = self.bounds_m
            if not (x_max > x_min and y_max > y_min):
                msg = f"bounds must be (x_min, y_min, x_max, y_max), got {self.bounds_m}"
                raise NavigationError(msg)
        object.__setattr__(self, "circles_m", circles)
        object.__setattr__(self, "segments_m", segments)
        object.__setattr__(self, "polygons_m", polygons)
        object.__setattr__(self, "objects", tuple(self.objects))
