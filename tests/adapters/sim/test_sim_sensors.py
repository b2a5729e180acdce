"""The simulated laser and camera agree with the world's geometry."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from tests.sim_support import segmentation_of

from lcfusion.adapters.sim.scenario import Scenario
from lcfusion.core.geometry import laser_to_camera, project_points

pytestmark = pytest.mark.sim


def test_laser_measures_a_wall_at_a_known_distance_within_1cm(
    empty_room: Callable[..., Scenario], make_sim: Callable[..., Any]
) -> None:
    sim = make_sim(empty_room(), render=False)
    scan = sim.scan()
    # East wall inner face at x = 4.0; the laser sits 0.1 m ahead of the robot centre at x = 0.
    bearings = scan.bearings_rad()
    ahead = np.abs(bearings) < math.radians(20.0)
    expected = 3.9 / np.cos(bearings[ahead])
    assert np.max(np.abs(scan.ranges_m[ahead] - expected)) < 0.01
    assert scan.ranges_m[180] == pytest.approx(3.9, abs=1e-6)
    # Straight left and right: the side walls at y = ±2.
    assert scan.ranges_m[0] == pytest.approx(2.0, abs=0.01)
    assert scan.ranges_m[-1] == pytest.approx(2.0, abs=0.01)


def test_laser_is_an_lms200_half_degree_half_circle(
    empty_room: Callable[..., Scenario], make_sim: Callable[..., Any]
) -> None:
    scan = make_sim(empty_room(), render=False).scan()
    assert scan.n_beams == 361
    assert scan.angle_min_rad == pytest.approx(-math.pi / 2)
    assert scan.angle_max_rad == pytest.approx(math.pi / 2)
    assert scan.angle_increment_rad == pytest.approx(math.radians(0.5))


def test_laser_sees_a_box_and_not_the_robot_itself(
    empty_room: Callable[..., Scenario], make_sim: Callable[..., Any]
) -> None:
    box = {"position_m": [2.0, 0.0], "geometry": {"shape": "box", "size_m": [0.4, 0.4, 0.5]}}
    scan = make_sim(empty_room(obstacles=[box]), render=False).scan()
    # Box front face at x = 1.8, laser at x = 0.1.
    assert scan.ranges_m[180] == pytest.approx(1.7, abs=0.01)
    assert np.min(scan.ranges_m) > 1.0


def test_laser_reports_inf_beyond_its_range(
    empty_room: Callable[..., Scenario], make_sim: Callable[..., Any]
) -> None:
    scan = make_sim(empty_room(laser={"range_max_m": 3.0}), render=False).scan()
    assert np.isinf(scan.ranges_m[180])
    assert scan.ranges_m[0] == pytest.approx(2.0, abs=0.01)


def test_laser_noise_has_the_configured_spread_and_follows_the_seed(
    empty_room: Callable[..., Scenario], make_sim: Callable[..., Any]
) -> None:
    scenario = empty_room(laser={"noise_std_m": 0.02})
    first = make_sim(scenario, render=False, seed=3).scan().ranges_m
    again = make_sim(scenario, render=False, seed=3).scan().ranges_m
    other = make_sim(scenario, render=False, seed=4).scan().ranges_m
    clean = make_sim(empty_room(), render=False).scan().ranges_m
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)
    assert np.std(first - clean) == pytest.approx(0.02, rel=0.2)


@pytest.mark.usefixtures("can_render")
@pytest.mark.parametrize("pitch_deg", [0.0, 12.0])
def test_camera_model_projects_a_box_corner_onto_its_rendered_pixel(
    empty_room: Callable[..., Scenario],
    make_sim: Callable[..., Any],
    mujoco_module: Any,
    pitch_deg: float,
) -> None:
    # A tall box up and to the left of the optical axis: the top-left corner of its front face
    # (x = 2.0, y = 0.9, z = 1.1 in the world) is the top-left extreme of its silhouette.
    box = {"position_m": [2.3, 0.6], "geometry": {"shape": "box", "size_m": [0.6, 0.6, 1.1]}}
    scenario = empty_room(
        obstacles=[box], camera={"width_px": 320, "height_px": 240, "pitch_down_deg": pitch_deg}
    )
    sim = make_sim(scenario)
    segmentation = segmentation_of(sim, mujoco_module)
    box_id = mujoco_module.mj_name2id(sim.mj_model, mujoco_module.mjtObj.mjOBJ_GEOM, "obstacle_0")
    rows, cols = np.nonzero(segmentation[..., 0] == box_id)
    laser_height = scenario.laser.height_m
    corner_laser = np.array([[2.0 - scenario.laser.x_m, 0.9, 1.1 - laser_height]])
    projection = project_points(laser_to_camera(corner_laser, sim.extrinsic), sim.camera_model)
    u, v = projection.uv_px[0]
    assert projection.in_image[0]
    if pitch_deg == 0.0:
        # Front face square on: the silhouette's bounding box starts at the corner.
        assert abs(cols.min() - u) <= 1.0
        assert abs(rows.min() - v) <= 1.0
    # Around the projected corner, only the quadrant below-right of it is box.
    mask = segmentation[..., 0] == box_id
    offsets = {(1.5, 1.5): True, (-1.5, -1.5): False, (-1.5, 1.5): False, (1.5, -1.5): False}
    for (du, dv), inside in offsets.items():
        assert mask[round(v + dv), round(u + du)] == inside, (du, dv)


@pytest.mark.usefixtures("can_render")
@pytest.mark.parametrize("side_deg", [0.0, 90.0, 180.0, 270.0])
def test_a_photo_looks_upright_and_unmirrored_from_every_side(
    empty_room: Callable[..., Scenario],
    make_sim: Callable[..., Any],
    tmp_path: Path,
    side_deg: float,
) -> None:
    # Quadrants: red top-left, green top-right, blue bottom-left, white bottom-right.
    photo = np.zeros((200, 200, 3), dtype=np.uint8)
    photo[:100, :100] = (255, 0, 0)
    photo[:100, 100:] = (0, 255, 0)
    photo[100:, :100] = (0, 0, 255)
    photo[100:, 100:] = (255, 255, 255)
    cv2.imwrite(str(tmp_path / "quadrants.png"), cv2.cvtColor(photo, cv2.COLOR_RGB2BGR))
    # The robot stands 2.1 m from the box centre on the given side, facing it; the box is
    # taller than the camera is high, so every quadrant is in view.
    side = math.radians(side_deg)
    start = {"x_m": 2.1 * math.cos(side), "y_m": 2.1 * math.sin(side), "theta_deg": side_deg + 180}
    obj = {
        "label": "quadrants",
        "position_m": [0.0, 0.0],
        "texture": {"file": str(tmp_path / "quadrants.png")},
        "geometry": {"shape": "box", "size_m": [0.6, 0.6, 1.2]},
        "color": [0.0, 0.0, 0.0],
    }
    scenario = empty_room(
        room={"x_min_m": -2.5, "x_max_m": 2.5, "y_min_m": -2.5, "y_max_m": 2.5},
        objects=[obj],
        robot={"start": start},
        camera={"width_px": 320, "height_px": 240, "pitch_down_deg": 0.0},
        mission={"goal": {"x_m": 2.0, "y_m": 2.0}},
    )
    image = make_sim(scenario).render().astype(np.int64)
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    masks = {
        "red": (r > 100) & (g < 60) & (b < 60),
        "green": (g > 100) & (r < 60) & (b < 60),
        "blue": (b > 100) & (r < 60) & (g < 60),
    }
    centres = {}
    for name, mask in masks.items():
        rows, cols = np.nonzero(mask)
        assert rows.size > 100, name
        centres[name] = (cols.mean(), rows.mean())
    assert centres["red"][0] < centres["green"][0] - 20  # red left of green: not mirrored
    assert centres["red"][1] < centres["blue"][1] - 20  # red above blue: upright
    assert abs(centres["red"][0] - centres["blue"][0]) < 10
