"""The simulator's ground truth agrees with the rendered images, the laser and hand geometry."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest
from tests.sim_support import segmentation_of

from lcfusion.adapters.sim.scenario import Scenario
from lcfusion.adapters.sim.world import CAMERA_NAME
from lcfusion.core.geometry import laser_to_camera, project_points
from lcfusion.core.ground_truth import NO_LABEL, FrameTruth, ObjectTruth
from lcfusion.core.types import Pose2D, Twist
from lcfusion.errors import SimulationError

pytestmark = [pytest.mark.sim, pytest.mark.usefixtures("can_render")]

TruthOf = Callable[[Any], FrameTruth]


def _box(x: float, y: float, size: float = 0.4, height: float = 0.5, yaw: float = 0.0) -> Any:
    return {
        "position_m": [x, y],
        "yaw_deg": yaw,
        "geometry": {"shape": "box", "size_m": [size, size, height]},
    }


def _by_id(truth: FrameTruth) -> dict[str, ObjectTruth]:
    return {obj.object_id: obj for obj in truth.objects}


@pytest.fixture
def truth_of(mujoco_module: Any) -> Iterator[TruthOf]:
    """Ground truth of a simulator's current state (after one ``read()`` when none was made)."""
    from lcfusion.adapters.sim.ground_truth import GroundTruthRenderer

    renderers: dict[int, GroundTruthRenderer] = {}

    def truth(sim: Any) -> FrameTruth:
        if id(sim) not in renderers:
            renderers[id(sim)] = GroundTruthRenderer(sim)
        if sim.last_scan_geom_ids.size == 0:
            sim.read()
        return renderers[id(sim)].truth(sim.now())

    yield truth
    for renderer in renderers.values():
        renderer.close()


def test_projected_box_corners_bound_the_rendered_box_within_1px(
    empty_room: Callable[..., Scenario], make_sim: Callable[..., Any], truth_of: TruthOf
) -> None:
    scenario = empty_room(obstacles=[_box(2.3, 0.3, size=0.5, height=0.7, yaw=25.0)])
    sim = make_sim(scenario)
    obj = _by_id(truth_of(sim))["obstacle_0"]
    yaw = math.radians(25.0)
    local = np.array([[sx, sy] for sx in (-0.25, 0.25) for sy in (-0.25, 0.25)])
    rotated = local @ np.array([[math.cos(yaw), math.sin(yaw)], [-math.sin(yaw), math.cos(yaw)]])
    corners_world = np.array(
        [[2.3 + x, 0.3 + y, z] for x, y in rotated for z in (0.0, 0.7)], dtype=np.float64
    )
    laser = scenario.laser
    corners_laser = corners_world - np.array([laser.x_m, 0.0, laser.height_m])
    uv = project_points(laser_to_camera(corners_laser, sim.extrinsic), sim.camera_model).uv_px
    assert obj.box_xyxy is not None
    x0, y0, x1, y1 = obj.box_xyxy
    # Pixels are covered where their centres (integer coordinates) lie inside the hull.
    assert abs(x0 - uv[:, 0].min()) <= 1.0
    assert abs(y0 - uv[:, 1].min()) <= 1.0
    assert abs((x1 - 1) - uv[:, 0].max()) <= 1.0
    assert abs((y1 - 1) - uv[:, 1].max()) <= 1.0
    assert obj.in_view
    assert obj.visible_fraction == 1.0
    assert obj.in_frame_fraction == 1.0


def test_visible_pixels_and_boxes_equal_a_full_segmentation_render(
    empty_room: Callable[..., Scenario],
    make_sim: Callable[..., Any],
    truth_of: TruthOf,
    mujoco_module: Any,
) -> None:
    cylinder = {
        "position_m": [2.8, 0.7],
        "geometry": {"shape": "cylinder", "radius_m": 0.2, "height_m": 0.6},
    }
    obj = {
        "label": "cup",
        "position_m": [3.3, -0.4],
        "texture": {"skimage": "coffee"},
        "geometry": {"shape": "box", "size_m": [0.4, 0.4, 0.6]},
    }
    scenario = empty_room(
        obstacles=[_box(1.6, -0.2), _box(2.4, 0.1, yaw=30.0), cylinder, _box(1.3, 0.9)],
        objects=[obj],
    )
    sim = make_sim(scenario)
    truth = truth_of(sim)
    segmentation = segmentation_of(sim, mujoco_module)
    geom_type = int(mujoco_module.mjtObj.mjOBJ_GEOM)
    for obj_truth in truth.objects:
        geom = mujoco_module.mj_name2id(
            sim.mj_model, mujoco_module.mjtObj.mjOBJ_GEOM, obj_truth.object_id
        )
        mask = (segmentation[..., 0] == geom) & (segmentation[..., 1] == geom_type)
        rows, cols = np.nonzero(mask)
        expected = (
            (int(cols.min()), int(rows.min()), int(cols.max()) + 1, int(rows.max()) + 1)
            if rows.size
            else None
        )
        assert obj_truth.visible_pixels == rows.size, obj_truth.object_id
        assert obj_truth.box_xyxy == expected, obj_truth.object_id
    assert _by_id(truth)["object_0"].label == "cup"
    assert _by_id(truth)["obstacle_0"].label == NO_LABEL


def test_an_object_behind_another_is_in_view_but_mostly_occluded(
    empty_room: Callable[..., Scenario], make_sim: Callable[..., Any], truth_of: TruthOf
) -> None:
    scenario = empty_room(obstacles=[_box(1.8, 0.0, size=0.5, height=0.6), _box(3.2, 0.0)])
    objects = _by_id(truth_of(make_sim(scenario)))
    front, back = objects["obstacle_0"], objects["obstacle_1"]
    assert front.visible_fraction == pytest.approx(1.0)
    assert back.in_view
    assert back.in_frame_fraction == 1.0
    assert 0.0 < back.visible_fraction < 0.5
    assert back.visible_pixels > 0
    assert back.laser_beams == 0  # the scan plane is hidden behind the front box
    assert front.range_m < back.range_m


def test_objects_behind_the_robot_or_beside_the_view_are_out_of_view(
    empty_room: Callable[..., Scenario], make_sim: Callable[..., Any], truth_of: TruthOf
) -> None:
    scenario = empty_room(obstacles=[_box(-0.7, 0.0, size=0.3), _box(0.3, 1.5), _box(2.5, 0.0)])
    objects = _by_id(truth_of(make_sim(scenario)))
    for name in ("obstacle_0", "obstacle_1"):
        hidden = objects[name]
        assert not hidden.in_view, name
        assert hidden.box_xyxy is None, name
        assert hidden.visible_fraction == 0.0, name
        assert hidden.in_frame_fraction == 0.0, name
        assert hidden.visible_pixels == 0, name
    assert objects["obstacle_2"].in_view


def test_footprint_range_and_bearings_match_hand_geometry_at_the_origin(
    empty_room: Callable[..., Scenario], make_sim: Callable[..., Any], truth_of: TruthOf
) -> None:
    scenario = empty_room(obstacles=[_box(3.0, 0.0, size=0.5)])
    box = _by_id(truth_of(make_sim(scenario)))["obstacle_0"]
    laser_x = scenario.laser.x_m
    assert box.position_laser_m == pytest.approx((3.0 - laser_x, 0.0))
    expected = {(3.0 - laser_x + dx, dy) for dx in (-0.25, 0.25) for dy in (-0.25, 0.25)}
    got = {(round(x, 9), round(y, 9)) for x, y in box.footprint_laser_m}
    assert got == {(round(x, 9), round(y, 9)) for x, y in expected}
    assert box.range_m == pytest.approx(3.0 - 0.25 - laser_x)
    half_span = math.atan2(0.25, 3.0 - 0.25 - laser_x)
    assert box.bearing_span_rad == pytest.approx((-half_span, half_span))


def test_geometry_follows_the_robot_pose_and_cylinders_are_exact(
    empty_room: Callable[..., Scenario], make_sim: Callable[..., Any], truth_of: TruthOf
) -> None:
    cylinder = {
        "position_m": [-0.5, 1.0],
        "geometry": {"shape": "cylinder", "radius_m": 0.2, "height_m": 0.5},
    }
    scenario = empty_room(obstacles=[_box(1.0, 1.9, size=0.2), cylinder])
    sim = make_sim(scenario)
    sim.place(Pose2D(1.0, -1.0, math.pi / 2))  # facing +Y: the box 2.9 m ahead
    truth = truth_of(sim)
    box, pillar = _by_id(truth)["obstacle_0"], _by_id(truth)["obstacle_1"]
    laser_x = scenario.laser.x_m
    assert truth.pose == Pose2D(1.0, -1.0, math.pi / 2)
    assert box.position_laser_m == pytest.approx((2.9 - laser_x, 0.0), abs=1e-9)
    assert box.range_m == pytest.approx(2.9 - 0.1 - laser_x)
    # The pillar, 2 m ahead and 1.5 m to the left of the robot centre.
    centre = (2.0 - laser_x, 1.5)
    assert pillar.position_laser_m == pytest.approx(centre, abs=1e-9)
    assert pillar.range_m == pytest.approx(math.hypot(*centre) - 0.2)
    assert pillar.footprint_laser_m.shape == (64, 2)
    radii = np.hypot(*(pillar.footprint_laser_m - np.array(centre)).T)
    np.testing.assert_allclose(radii, 0.2)
    half_span = math.asin(0.2 / math.hypot(*centre))
    middle = math.atan2(centre[1], centre[0])
    low, high = pillar.bearing_span_rad
    assert low == pytest.approx(middle - half_span, abs=1e-3)
    assert high == pytest.approx(middle + half_span, abs=1e-3)


def test_the_bearing_span_of_an_object_behind_holds_it_across_the_rear(
    empty_room: Callable[..., Scenario], make_sim: Callable[..., Any], truth_of: TruthOf
) -> None:
    scenario = empty_room(obstacles=[_box(-0.7, 0.0, size=0.3)])
    behind = _by_id(truth_of(make_sim(scenario)))["obstacle_0"]
    low, high = behind.bearing_span_rad
    near_x = 0.7 - 0.15 + scenario.laser.x_m
    assert high - low == pytest.approx(2.0 * math.atan2(0.15, near_x))
    assert math.cos(behind.bearing_rad) == pytest.approx(-1.0)


def test_laser_beams_count_the_scan_hits_of_each_object(
    empty_room: Callable[..., Scenario], make_sim: Callable[..., Any], truth_of: TruthOf
) -> None:
    scenario = empty_room(obstacles=[_box(2.0, 0.0), _box(-0.7, 0.0, size=0.3)])
    sim = make_sim(scenario, render=False)
    objects = _by_id(truth_of(sim))
    assert objects["obstacle_1"].laser_beams == 0
    # The front face, 0.4 m wide at 1.7 m from the laser: about 13.5° of 0.5° beams.
    assert objects["obstacle_0"].laser_beams == pytest.approx(27, abs=2)
    assert sim.last_scan_geom_ids.size == scenario.laser.n_beams
    assert not sim.last_scan_geom_ids.flags.writeable


def test_a_box_half_out_of_the_image_is_partly_in_frame(
    empty_room: Callable[..., Scenario], make_sim: Callable[..., Any], truth_of: TruthOf
) -> None:
    scenario = empty_room(obstacles=[_box(2.5, 1.4, size=0.5, height=0.6)])
    sim = make_sim(scenario)
    edge = _by_id(truth_of(sim))["obstacle_0"]
    assert edge.in_view
    assert 0.2 < edge.in_frame_fraction < 0.8
    assert edge.visible_fraction == 1.0
    assert edge.box_xyxy is not None
    assert edge.box_xyxy[0] == 0
    assert edge.laser_beams > 0


@pytest.mark.parametrize(
    "solid",
    [
        _box(2.5, 1.65, size=0.5, height=0.6, yaw=20.0),
        {
            "position_m": [2.5, 1.5],
            "geometry": {"shape": "cylinder", "radius_m": 0.25, "height_m": 0.6},
        },
    ],
    ids=["box", "cylinder"],
)
def test_in_frame_fraction_is_the_share_a_wider_camera_sees_in_the_narrow_ones_crop(
    empty_room: Callable[..., Scenario],
    make_sim: Callable[..., Any],
    truth_of: TruthOf,
    mujoco_module: Any,
    solid: Any,
) -> None:
    narrow = make_sim(empty_room(obstacles=[solid]))
    edge = _by_id(truth_of(narrow))["obstacle_0"]
    # Same pose and focal length, twice the size: the 320×240 image is its centre crop.
    focal = narrow.camera_model.fy
    wide_fovy = 2.0 * math.degrees(math.atan(240.0 / focal))
    camera = {"width_px": 640, "height_px": 480, "fovy_deg": wide_fovy}
    wide = make_sim(empty_room(obstacles=[solid], camera=camera), render=False)
    renderer = mujoco_module.Renderer(wide.mj_model, 480, 640)
    renderer.enable_segmentation_rendering()
    renderer.update_scene(wide.mj_data, camera=CAMERA_NAME)
    segmentation = np.array(renderer.render())
    renderer.close()
    geom = mujoco_module.mj_name2id(wide.mj_model, mujoco_module.mjtObj.mjOBJ_GEOM, "obstacle_0")
    mask = segmentation[..., 0] == geom
    border = np.concatenate([mask[0], mask[-1], mask[:, 0], mask[:, -1]])
    assert not border.any()  # the wide camera sees the whole solid
    crop = mask[120:360, 160:480]
    assert edge.visible_pixels == np.count_nonzero(crop)
    assert edge.in_frame_fraction == pytest.approx(np.count_nonzero(crop) / mask.sum(), rel=0.01)


def test_ground_truth_leaves_the_simulator_model_and_images_unchanged(
    empty_room: Callable[..., Scenario], make_sim: Callable[..., Any], truth_of: TruthOf
) -> None:
    sim = make_sim(empty_room(obstacles=[_box(2.0, 0.3), _box(3.0, -0.2)]))
    groups = np.array(sim.mj_model.geom_group)
    before = sim.render()
    truth_of(sim)
    np.testing.assert_array_equal(sim.mj_model.geom_group, groups)
    np.testing.assert_array_equal(sim.render(), before)


def test_a_closed_renderer_refuses_to_give_ground_truth(
    empty_room: Callable[..., Scenario], make_sim: Callable[..., Any]
) -> None:
    from lcfusion.adapters.sim.ground_truth import GroundTruthRenderer

    with GroundTruthRenderer(make_sim(empty_room())) as renderer:
        assert renderer.truth(0.0).scene == "test_room"
    with pytest.raises(SimulationError, match="closed"):
        renderer.truth(0.0)


def test_place_moves_the_robot_keeps_time_and_commands(
    empty_room: Callable[..., Scenario], make_sim: Callable[..., Any]
) -> None:
    sim = make_sim(empty_room(), render=False)
    sim.read()
    sim.send(Twist(linear_mps=0.5))
    now = sim.now()
    sim.place(Pose2D(1.0, 0.5, math.pi / 2))
    assert sim.now() == now
    assert sim.true_pose == Pose2D(1.0, 0.5, math.pi / 2)
    frame = sim.read()
    assert frame is not None
    # The command kept driving the robot, now along +Y, from the new pose.
    assert frame.ground_truth is not None
    assert frame.ground_truth.x_m == pytest.approx(1.0)
    assert frame.ground_truth.y_m == pytest.approx(0.5 + 0.5 * (frame.stamp_s - now))


def test_place_holds_a_still_robot_at_the_pose_over_frames(
    empty_room: Callable[..., Scenario], make_sim: Callable[..., Any]
) -> None:
    sim = make_sim(empty_room(), render=False)
    sim.place(Pose2D(2.0, -1.0, 1.0))
    frames = [sim.read() for _ in range(3)]
    assert all(f is not None and f.ground_truth == Pose2D(2.0, -1.0, 1.0) for f in frames)


def test_place_rejects_a_pose_inside_an_obstacle_and_stays_put(
    empty_room: Callable[..., Scenario], make_sim: Callable[..., Any]
) -> None:
    sim = make_sim(empty_room(obstacles=[_box(2.0, 0.0)]), render=False)
    start = sim.true_pose
    with pytest.raises(SimulationError, match=r"x=2\.1 m.*obstacle_0"):
        sim.place(Pose2D(2.1, 0.0, 0.0))
    assert sim.true_pose == start
    assert sim.collisions == 0
    assert sim.contact_geoms == frozenset()
    with pytest.raises(SimulationError, match="non-finite"):
        sim.place(Pose2D(math.nan, 0.0, 0.0))


def _walker(speed_mps: float = 0.8) -> Any:
    return {
        "name": "walker",
        "position_m": [2.5, -1.2],
        "geometry": {"shape": "cylinder", "radius_m": 0.2, "height_m": 1.7},
        "path": {"waypoints_m": [[2.5, 1.2]], "speed_mps": speed_mps},
    }


def test_a_walker_moves_along_its_path_in_the_scan_and_the_ground_truth(
    empty_room: Callable[..., Scenario], make_sim: Callable[..., Any], truth_of: TruthOf
) -> None:
    sim = make_sim(empty_room(obstacles=[_walker()]))
    sim.send(Twist())
    seen = []
    for _ in range(8):
        frame = sim.read()
        assert frame is not None
        walker = _by_id(truth_of(sim))["obstacle_0"]
        seen.append((frame.stamp_s, walker))
        sim.sleep(0.5)
    for stamp, walker in seen:
        # Back and forth on a 2.4 m line at 0.8 m/s: at y = -1.2 + 0.8 t until t = 3 s.
        along = 0.8 * stamp % 4.8
        y = -1.2 + (along if along <= 2.4 else 4.8 - along)
        x_laser = 2.5 - 0.1  # the laser is 0.1 m ahead of the base at the origin
        assert walker.position_laser_m == pytest.approx((x_laser, y), abs=1e-6)
        assert walker.laser_beams > 0
        assert walker.label == NO_LABEL
    # The scan sees it where the truth says: the beam towards its centre hits its surface.
    frame = sim.read()
    walker = _by_id(truth_of(sim))["obstacle_0"]
    x, y = walker.position_laser_m
    beam = int(np.argmin(np.abs(frame.scan.bearings_rad() - math.atan2(y, x))))
    assert frame.scan.ranges_m[beam] == pytest.approx(math.hypot(x, y) - 0.2, abs=0.02)
