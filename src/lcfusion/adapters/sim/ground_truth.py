"""Ground truth of the MuJoCo simulator's current frame, for scoring a detector against it.

:class:`GroundTruthRenderer` describes every solid of a :class:`MujocoSimulator`'s scenario
(each ``scenario.obstacles[i]`` as geom ``obstacle_{i}`` with :data:`NO_LABEL`, each
``scenario.objects[i]`` as geom ``object_{i}`` with its label) as an
:class:`~lcfusion.core.ground_truth.ObjectTruth`, from the simulator's state at the time of the
call (call it right after ``read()`` returned a frame with an image).

Geometry comes from MuJoCo's own geoms (their world poses and sizes) and the true robot pose:
footprints, ranges and bearings in the **laser frame** (the robot frame shifted to the laser
mount at ``(laser.x_m, 0, laser.height_m)``, X forward, Y left, metres, radians CCW from X).

Pixels come from MuJoCo's segmentation rendering (each geom drawn in its own id colour) of the
robot's camera, in a GL context of this class's own:

* one pass of the whole scene, as the RGB image shows it, gives each solid's **visible**
  pixels (the pixels where it is the nearest surface). The floor plane is left out of it: seen
  from a camera above it, it cannot hide anything standing on it (at most the pixels of a
  solid's bottom edge, where the two meet, change hands), and drawing it costs most of a
  software render;
* passes that draw only some solids give their **unoccluded** silhouettes. Only solids whose
  projected outline reaches the image are drawn (a projection test first), and solids whose
  projected outlines' pixel boxes do not overlap share a pass, since they cannot hide one
  another; only the pixels inside each outline's box are read back.

Occlusion is therefore exact to the pixel: ``visible_fraction`` = visible pixels / unoccluded
in-image silhouette pixels. ``in_frame_fraction`` needs the silhouette's part outside the
image, which no render shows: it is the area of the solid's projected outline (the convex
hull of its projected vertices, the solid clipped at the renderer's near plane first) outside
the image rectangle, added to the in-image pixel count. A solid wholly in frame gets exactly
1; otherwise the outside part is exact for a box and within 0.3 % for a cylinder (drawn as a
polygon of :data:`CYLINDER_VERTICES` sides circumscribing its circle), and the total carries
the in-image count's rasterisation error, under a pixel per pixel of outline crossing the
image border.
"""

from __future__ import annotations

import copy
import math
import os
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from lcfusion.adapters.sim.simulator import MujocoSimulator, import_mujoco
from lcfusion.adapters.sim.world import CAMERA_NAME
from lcfusion.core.geometry import laser_to_camera, project_points
from lcfusion.core.ground_truth import NO_LABEL, FrameTruth, ObjectTruth, footprint_distance_m
from lcfusion.core.types import FloatArray, Pose2D
from lcfusion.errors import SimulationError

__all__ = ["CYLINDER_VERTICES", "GroundTruthRenderer"]

#: Vertices of the regular polygon that stands for a cylinder's circle.
CYLINDER_VERTICES = 64

#: Pixels added around a projected outline's box before it is read back, so that the GL
#: rasteriser's float32 arithmetic cannot put a pixel of the solid outside it.
_READ_MARGIN_PX = 1

#: Geom groups of this class's model copy: the scene pass shows group 0 (what the camera
#: shows, less the floor plane), a silhouette pass shows only group 5, where the solids it
#: draws are moved.
_SHOWN_GROUP = 0
_HIDDEN_GROUP = 4
_ALONE_GROUP = 5

#: A pixel box (x0, y0, x1, y1), x1 and y1 exclusive.
_PixelBox = tuple[int, int, int, int]


@dataclass(frozen=True)
class _Solid:
    """A scenario solid: its geom, its id and label, and its shape."""

    geom_id: int
    object_id: str
    label: str
    cylinder: bool


@dataclass(frozen=True)
class _Outline:
    """A solid's projected outline: its area in and out of the image, and its pixel box."""

    outside_px2: float
    read_box: _PixelBox | None


class GroundTruthRenderer:
    """The ground truth of a :class:`MujocoSimulator`'s current state, one frame at a time.

    Owns a GL context, a copy of the simulator's model (whose geom groups it changes between
    passes; the simulator's model is left untouched) and a segmentation scene of the camera's
    size; :meth:`close` (or leaving a ``with`` block) frees them.

    Args:
        simulator: the simulator to describe; its camera model and extrinsic are the ones
            its images are rendered with.

    Raises:
        SimulationError: a solid of the scenario has no geom in the model, or no GL context
            can be created.
    """

    def __init__(self, simulator: MujocoSimulator) -> None:
        self._mj = import_mujoco()
        mj = self._mj
        self._sim = simulator
        self._solids = _solids(simulator)
        camera = simulator.camera_model
        self._width, self._height = camera.width_px, camera.height_px
        self._model: Any = copy.copy(simulator.mj_model)
        # Multisampling would blend the id colours of neighbouring geoms at their edges.
        self._model.vis.quality.offsamples = 0
        self._scene_option: Any = mj.MjvOption()
        plane = self._model.geom_type == mj.mjtGeom.mjGEOM_PLANE
        shown = (np.asarray(self._scene_option.geomgroup)[self._model.geom_group] != 0) & ~plane
        self._model.geom_group[:] = np.where(shown, _SHOWN_GROUP, _HIDDEN_GROUP)
        self._alone_option: Any = mj.MjvOption()
        self._alone_option.geomgroup[:] = 0
        self._alone_option.geomgroup[_ALONE_GROUP] = 1
        self._alone_option.sitegroup[:] = 0
        self._camera: Any = mj.MjvCamera()
        self._camera.type = mj.mjtCamera.mjCAMERA_FIXED
        self._camera.fixedcamid = mj.mj_name2id(self._model, mj.mjtObj.mjOBJ_CAMERA, CAMERA_NAME)
        self._near_m = float(self._model.vis.map.znear * self._model.stat.extent)
        self._viewport: Any = mj.MjrRect(0, 0, self._width, self._height)
        try:
            self._gl: Any = mj.GLContext(self._width, self._height)
            self._gl.make_current()
            self._context: Any = mj.MjrContext(self._model, mj.mjtFontScale.mjFONTSCALE_150)
        except Exception as err:  # the GL backends raise assorted error types
            msg = (
                f"cannot create a GL context for segmentation with MUJOCO_GL="
                f"{os.environ.get('MUJOCO_GL')!r} ({type(err).__name__}: {err})"
            )
            raise SimulationError(msg) from err
        mj.mjr_setBuffer(mj.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._scene: Any = mj.MjvScene(self._model, maxgeom=max(100, 2 * self._model.ngeom))
        self._scene.flags[mj.mjtRndFlag.mjRND_SEGMENT] = True
        self._scene.flags[mj.mjtRndFlag.mjRND_IDCOLOR] = True

    def truth(self, stamp_s: float) -> FrameTruth:
        """Every solid of the scenario at the simulator's current state, stamped ``stamp_s``.

        ``stamp_s`` is the stamp of the frame described (seconds); ``laser_beams`` counts the
        beams of the simulator's last scan, so call this after the ``read()`` of that frame.

        Raises:
            SimulationError: the renderer was closed.
        """
        if self._context is None:
            msg = f"ground truth at {stamp_s} s asked of a closed GroundTruthRenderer"
            raise SimulationError(msg)
        pose = self._sim.true_pose
        laser = self._sim.scenario.laser
        geometry = [self._solid_geometry(solid, pose) for solid in self._solids]
        outlines = [self._outline(vertices) for _, vertices in geometry]
        boxes = {
            solid.geom_id: outline.read_box
            for solid, outline in zip(self._solids, outlines, strict=True)
            if outline.read_box is not None
        }
        self._gl.make_current()
        visible = {
            geom_id: _pixels(mask, boxes[geom_id])
            for geom_id, mask in self._render_masks(boxes, alone=False).items()
        }
        silhouette_px: dict[int, int] = {}
        for batch in _disjoint_batches(boxes):
            masks = self._render_masks({g: boxes[g] for g in batch}, alone=True)
            silhouette_px.update({g: int(np.count_nonzero(m)) for g, m in masks.items()})
        hits = self._sim.last_scan_geom_ids
        objects = []
        for solid, (footprint, _), outline in zip(self._solids, geometry, outlines, strict=True):
            shown, box_xyxy = visible.get(solid.geom_id, (0, None))
            alone = silhouette_px.get(solid.geom_id, 0)
            centre = self._sim.mj_data.geom_xpos[solid.geom_id]
            position = _world_to_laser(np.asarray(centre[None, :2]), pose, laser.x_m)[0]
            objects.append(
                ObjectTruth(
                    object_id=solid.object_id,
                    label=solid.label,
                    position_laser_m=(float(position[0]), float(position[1])),
                    footprint_laser_m=footprint,
                    range_m=self._range_m(solid, footprint, position),
                    bearing_span_rad=_bearing_span_rad(footprint, position),
                    in_view=alone > 0,
                    in_frame_fraction=alone / (alone + outline.outside_px2) if alone else 0.0,
                    visible_fraction=shown / alone if alone else 0.0,
                    visible_pixels=shown,
                    box_xyxy=box_xyxy,
                    laser_beams=int(np.count_nonzero(hits == solid.geom_id)),
                )
            )
        return FrameTruth(
            stamp_s=stamp_s, objects=tuple(objects), pose=pose, scene=self._sim.scenario.name
        )

    def close(self) -> None:
        """Free the GL context and the render resources (idempotent)."""
        if self._context is not None:
            with self._gl.as_current():
                self._context.free()
            self._gl.free()
            self._context = None

    def __enter__(self) -> GroundTruthRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _solid_geometry(self, solid: _Solid, pose: Pose2D) -> tuple[FloatArray, FloatArray]:
        """The footprint (K×2) and the outline vertices (N×3) of a solid, laser frame, metres.

        A box's footprint is its 4 bottom corners and its vertices its 8 corners; a
        cylinder's footprint is the polygon of :data:`CYLINDER_VERTICES` vertices inscribed
        in its circle, its vertices those of the polygons circumscribing its top and bottom.
        """
        data, model = self._sim.mj_data, self._sim.mj_model
        laser = self._sim.scenario.laser
        centre = np.asarray(data.geom_xpos[solid.geom_id], dtype=np.float64)
        rotation = np.asarray(data.geom_xmat[solid.geom_id], dtype=np.float64).reshape(3, 3)
        size = np.asarray(model.geom_size[solid.geom_id], dtype=np.float64)
        if solid.cylinder:
            angles = 2.0 * math.pi * np.arange(CYLINDER_VERTICES) / CYLINDER_VERTICES
            ring = np.stack([np.cos(angles), np.sin(angles)], axis=1) * size[0]
            half_height = size[1]
            outer = ring / math.cos(math.pi / CYLINDER_VERTICES)
        else:
            ring = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=np.float64) * size[:2]
            half_height = size[2]
            outer = ring
        bottom = np.column_stack([ring, np.full(len(ring), -half_height)])
        footprint_world = centre + bottom @ rotation.T
        local = np.concatenate(
            [np.column_stack([outer, np.full(len(outer), z)]) for z in (-half_height, half_height)]
        )
        vertices_world = centre + local @ rotation.T
        footprint = _world_to_laser(footprint_world[:, :2], pose, laser.x_m)
        vertices = np.column_stack(
            [
                _world_to_laser(vertices_world[:, :2], pose, laser.x_m),
                vertices_world[:, 2] - laser.height_m,
            ]
        )
        return footprint, vertices

    def _range_m(self, solid: _Solid, footprint: FloatArray, position: FloatArray) -> float:
        """Nearest distance from the laser origin to a solid's footprint, metres.

        Exact for a cylinder (its true circle), the polygon's for a box.
        """
        if solid.cylinder:
            radius = float(self._sim.mj_model.geom_size[solid.geom_id][0])
            return max(0.0, math.hypot(float(position[0]), float(position[1])) - radius)
        return footprint_distance_m(footprint, 0.0, 0.0)

    def _outline(self, vertices_laser_m: FloatArray) -> _Outline:
        """Project a convex solid's vertices (N×3, laser frame) and measure its outline.

        The solid is clipped at the renderer's near plane (the intersections of the segments
        joining vertices in front of it to those behind are exact for a convex solid); the
        outline is the convex hull of what remains, projected with the camera model.
        """
        points = laser_to_camera(vertices_laser_m, self._sim.extrinsic)
        front = points[:, 2] >= self._near_m
        if not np.any(front):
            return _Outline(0.0, None)
        ahead, behind = points[front], points[~front]
        if behind.shape[0]:
            t = (self._near_m - ahead[:, None, 2]) / (behind[None, :, 2] - ahead[:, None, 2])
            crossings = ahead[:, None, :] + t[..., None] * (behind[None, :, :] - ahead[:, None, :])
            ahead = np.concatenate([ahead, crossings.reshape(-1, 3)])
        uv = project_points(ahead, self._sim.camera_model).uv_px
        hull_index = cv2.convexHull(uv.astype(np.float32), returnPoints=False).reshape(-1)
        hull = uv[hull_index]
        in_image = _clip_to_rectangle(hull, self._width, self._height)
        inside_px2 = _polygon_area(in_image)
        outside_px2 = max(0.0, _polygon_area(hull) - inside_px2)
        if in_image.shape[0] < 3:
            return _Outline(outside_px2, None)
        low = np.floor(in_image.min(axis=0)).astype(int) - _READ_MARGIN_PX
        high = np.ceil(in_image.max(axis=0)).astype(int) + _READ_MARGIN_PX + 1
        x0, y0 = max(0, int(low[0])), max(0, int(low[1]))
        x1, y1 = min(self._width, int(high[0])), min(self._height, int(high[1]))
        return _Outline(outside_px2, (x0, y0, x1, y1))

    def _render_masks(
        self, boxes: dict[int, _PixelBox], alone: bool
    ) -> dict[int, npt.NDArray[np.bool_]]:
        """Render a segmentation pass and read, per geom, its pixels inside its box.

        ``alone=False`` renders the scene as the camera sees it; ``alone=True`` renders only
        the geoms of ``boxes`` (whose boxes must not overlap). Returns, per geom id, a mask
        of the box's pixels (rows top-down) that show that geom.
        """
        mj = self._mj
        ids = list(boxes)
        if alone:
            self._model.geom_group[ids] = _ALONE_GROUP
        try:
            option = self._alone_option if alone else self._scene_option
            mj.mjv_updateScene(
                self._model,
                self._sim.mj_data,
                option,
                None,
                self._camera,
                mj.mjtCatBit.mjCAT_ALL,
                self._scene,
            )
        finally:
            if alone:
                self._model.geom_group[ids] = _SHOWN_GROUP
        colour = {
            int(geom.objid): int(geom.segid) + 1
            for geom in self._scene.geoms[: self._scene.ngeom]
            if geom.objtype == mj.mjtObj.mjOBJ_GEOM
        }
        mj.mjr_render(self._viewport, self._scene, self._context)
        masks: dict[int, npt.NDArray[np.bool_]] = {}
        for geom_id, (x0, y0, x1, y1) in boxes.items():
            rgb = np.empty((y1 - y0, x1 - x0, 3), dtype=np.uint8)
            rect = mj.MjrRect(x0, self._height - y1, x1 - x0, y1 - y0)
            mj.mjr_readPixels(rgb, None, rect, self._context)
            channels = rgb[::-1].astype(np.int32)
            segment = channels[..., 0] | (channels[..., 1] << 8) | (channels[..., 2] << 16)
            masks[geom_id] = segment == colour.get(geom_id, -1)
        return masks


def _solids(simulator: MujocoSimulator) -> tuple[_Solid, ...]:
    mj = import_mujoco()
    model = simulator.mj_model
    scenario = simulator.scenario
    named = [(f"obstacle_{i}", NO_LABEL) for i in range(len(scenario.obstacles))]
    named += [(f"object_{i}", obj.label) for i, obj in enumerate(scenario.objects)]
    solids = []
    for name, label in named:
        geom_id = int(mj.mj_name2id(model, mj.mjtObj.mjOBJ_GEOM, name))
        if geom_id < 0:
            msg = f"scenario {scenario.name!r} has a solid {name!r} with no geom in the model"
            raise SimulationError(msg)
        cylinder = int(model.geom_type[geom_id]) == int(mj.mjtGeom.mjGEOM_CYLINDER)
        solids.append(_Solid(geom_id, name, label, cylinder))
    return tuple(solids)


def _world_to_laser(points_world_m: FloatArray, pose: Pose2D, laser_x_m: float) -> FloatArray:
    """World-frame (N, 2) floor points → laser frame (metres) for a robot at ``pose``."""
    c, s = math.cos(pose.theta_rad), math.sin(pose.theta_rad)
    dx = points_world_m[:, 0] - pose.x_m
    dy = points_world_m[:, 1] - pose.y_m
    return np.stack([c * dx + s * dy - laser_x_m, -s * dx + c * dy], axis=1)


def _bearing_span_rad(footprint: FloatArray, position: FloatArray) -> tuple[float, float]:
    """Smallest and largest bearing of a convex footprint seen from the laser origin, radians.

    Taken about the bearing of its centre, so the span is the interval that holds the
    footprint even behind the laser: its middle lies in [−π, π], its ends may pass ±π. A
    footprint around the origin spans (−π, π).
    """
    if footprint_distance_m(footprint, 0.0, 0.0) == 0.0:
        return (-math.pi, math.pi)
    centre = math.atan2(float(position[1]), float(position[0]))
    relative = np.angle(np.exp(1j * (np.arctan2(footprint[:, 1], footprint[:, 0]) - centre)))
    low, high = centre + float(relative.min()), centre + float(relative.max())
    middle = (low + high) / 2.0
    shift = 2.0 * math.pi * round(middle / (2.0 * math.pi))
    return (low - shift, high - shift)


def _clip_to_rectangle(polygon: FloatArray, width_px: int, height_px: int) -> FloatArray:
    """A convex pixel polygon (K×2) cut to the image, −0.5 ≤ u ≤ W − 0.5, −0.5 ≤ v ≤ H − 0.5."""
    edges = (
        (np.array([-1.0, 0.0]), 0.5),
        (np.array([1.0, 0.0]), width_px - 0.5),
        (np.array([0.0, -1.0]), 0.5),
        (np.array([0.0, 1.0]), height_px - 0.5),
    )
    for normal, offset in edges:
        if polygon.shape[0] == 0:
            break
        distance = polygon @ normal - offset
        following = np.roll(polygon, -1, axis=0)
        distance_next = np.roll(distance, -1)
        keep = distance <= 0.0
        crossing = keep != (distance_next <= 0.0)
        t = distance / np.where(crossing, distance - distance_next, 1.0)
        cut = polygon + t[:, None] * (following - polygon)
        polygon = np.stack([polygon, cut], axis=1).reshape(-1, 2)[
            np.stack([keep, crossing], axis=1).reshape(-1)
        ]
    return polygon


def _polygon_area(polygon: FloatArray) -> float:
    """Area of a simple polygon (K×2), in its units squared; 0 for fewer than 3 vertices."""
    if polygon.shape[0] < 3:
        return 0.0
    x, y = polygon[:, 0], polygon[:, 1]
    return abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))) / 2.0


def _disjoint_batches(boxes: dict[int, _PixelBox]) -> list[list[int]]:
    """Group geoms so that no two boxes of a group overlap (first fit, in the given order)."""
    batches: list[list[int]] = []
    for geom_id, box in boxes.items():
        for batch in batches:
            if not any(_overlap(box, boxes[other]) for other in batch):
                batch.append(geom_id)
                break
        else:
            batches.append([geom_id])
    return batches


def _overlap(a: _PixelBox, b: _PixelBox) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def _pixels(mask: npt.NDArray[np.bool_], box: _PixelBox) -> tuple[int, _PixelBox | None]:
    """Pixel count of a mask read from ``box``, and its extent in the image (``None`` if empty).

    The extent is (x0, y0, x1, y1) in image pixels, x1 and y1 exclusive.
    """
    count = int(np.count_nonzero(mask))
    if count == 0:
        return 0, None
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    extent = (
        box[0] + int(cols[0]),
        box[1] + int(rows[0]),
        box[0] + int(cols[-1]) + 1,
        box[1] + int(rows[-1]) + 1,
    )
    return count, extent
