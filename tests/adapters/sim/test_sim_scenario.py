"""Scenario files: the bundled ones load, and bad ones fail naming the offending field."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

from lcfusion.adapters.sim.scenario import (
    DEFAULT_SCENARIO,
    footprint_distance_m,
    list_scenarios,
    load_scenario,
    parse_scenario,
)
from lcfusion.errors import ScenarioError


def _minimal(**extra: Any) -> dict[str, Any]:
    data: dict[str, Any] = {"name": "t", "mission": {"goal": {"x_m": 3.0, "y_m": 3.0}}}
    data.update(extra)
    return data


def test_bundled_scenarios_include_the_thesis_lab_corridor_and_cluttered_room() -> None:
    assert {"thesis_lab", "corridor", "cluttered_room"} <= set(list_scenarios())
    for name in list_scenarios():
        assert load_scenario(name).name == name


def test_default_scenario_is_the_thesis_lab_run() -> None:
    scenario = load_scenario()
    assert DEFAULT_SCENARIO == scenario.name == "thesis_lab"
    start, goal = scenario.robot.start, scenario.mission.goal
    assert (start.x_m, start.y_m, start.theta_deg) == (0.0, 0.0, 0.0)
    assert (goal.x_m, goal.y_m, goal.theta_deg) == (5.0, 5.2, 15.0)
    assert scenario.interest_labels == ("espresso",)
    assert len(scenario.obstacles) >= 3
    assert scenario.laser.n_beams == 361


def test_unknown_key_is_rejected_naming_its_path() -> None:
    data = _minimal(
        obstacles=[
            {
                "position_m": [1, 1],
                "colour": [1, 0, 0],
                "geometry": {"shape": "box", "size_m": [1, 1, 1]},
            }
        ]
    )
    with pytest.raises(
        ScenarioError, match=r"field 'obstacles\.0\.colour': unknown key \(got \[1, 0, 0\]\)"
    ):
        parse_scenario(data)


def test_wrong_type_names_the_field() -> None:
    with pytest.raises(ScenarioError, match=r"laser\.range_max_m"):
        parse_scenario(_minimal(laser={"range_max_m": -1.0}))


def test_missing_texture_file_names_the_field(tmp_path: Path) -> None:
    obj = {
        "label": "espresso",
        "position_m": [2, 2],
        "texture": {"file": "nope.png"},
        "geometry": {"shape": "box", "size_m": [0.5, 0.5, 0.5]},
    }
    with pytest.raises(ScenarioError, match=r"objects\.0\.texture\.file: no image file 'nope.png'"):
        parse_scenario(_minimal(objects=[obj]), base_dir=tmp_path)


def test_texture_needs_exactly_one_source() -> None:
    obj = {
        "label": "x",
        "position_m": [2, 2],
        "texture": {"skimage": "coffee", "file": "a.png"},
        "geometry": {"shape": "box", "size_m": [0.5, 0.5, 0.5]},
    }
    with pytest.raises(ScenarioError, match=r"objects\.0\.texture.*exactly one"):
        parse_scenario(_minimal(objects=[obj]))


def test_texture_file_resolves_relative_to_the_scenario_file(tmp_path: Path) -> None:
    (tmp_path / "photo.png").write_bytes(b"not checked here")
    (tmp_path / "s.yaml").write_text(
        "name: s\nmission: {goal: {x_m: 3, y_m: 3}}\nobjects:\n"
        "  - {label: cup, position_m: [2, 2], texture: {file: photo.png},\n"
        "     geometry: {shape: box, size_m: [0.5, 0.5, 0.5]}}\n"
    )
    assert load_scenario(tmp_path / "s.yaml").objects[0].label == "cup"


def test_start_overlapping_an_obstacle_is_rejected() -> None:
    near = {
        "name": "crate",
        "position_m": [0.3, 0.0],
        "geometry": {"shape": "box", "size_m": [0.2, 0.2, 0.5]},
    }
    with pytest.raises(ScenarioError, match=r"robot\.start: .*overlaps obstacles\.0 'crate'"):
        parse_scenario(_minimal(obstacles=[near]))


def test_start_overlapping_an_object_is_rejected() -> None:
    obj = {
        "label": "cup",
        "position_m": [0.0, 0.4],
        "texture": {"skimage": "coffee"},
        "geometry": {"shape": "box", "size_m": [0.3, 0.3, 0.5]},
    }
    with pytest.raises(ScenarioError, match=r"robot\.start: .*overlaps objects\.0"):
        parse_scenario(_minimal(objects=[obj]))


def test_a_photo_on_a_cylinder_is_rejected() -> None:
    obj = {
        "label": "cup",
        "position_m": [2.0, 2.0],
        "texture": {"skimage": "coffee"},
        "geometry": {"shape": "cylinder", "radius_m": 0.2, "height_m": 0.5},
    }
    with pytest.raises(
        ScenarioError, match=r"field 'objects\.0': .*photos go on the side faces of a box"
    ):
        parse_scenario(_minimal(objects=[obj]))


def test_goal_outside_the_room_is_rejected() -> None:
    with pytest.raises(
        ScenarioError, match=r"mission\.goal: \(30\.0, 3\.0\) m is outside the room"
    ):
        parse_scenario({"name": "t", "mission": {"goal": {"x_m": 30.0, "y_m": 3.0}}})


def test_empty_room_is_rejected() -> None:
    with pytest.raises(ScenarioError, match=r"field 'room': .*x_max_m > x_min_m"):
        parse_scenario(_minimal(room={"x_min_m": 2.0, "x_max_m": 1.0}))


def test_missing_mission_is_named() -> None:
    with pytest.raises(ScenarioError, match=r"^<data>: field 'mission': Field required$"):
        parse_scenario({"name": "t"})


def test_unknown_scenario_name_lists_the_bundled_ones() -> None:
    with pytest.raises(
        ScenarioError, match=r"'moon_base' is neither a bundled scenario \(.*thesis_lab"
    ):
        load_scenario("moon_base")


def test_non_mapping_and_invalid_yaml_are_rejected(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="must be a mapping"):
        parse_scenario([1, 2])
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(bad)


def test_footprint_distance_of_a_rotated_box_and_a_cylinder() -> None:
    scenario = parse_scenario(
        _minimal(
            obstacles=[
                {
                    "position_m": [2.0, 0.0],
                    "yaw_deg": 45.0,
                    "geometry": {"shape": "box", "size_m": [1, 1, 1]},
                },
                {
                    "position_m": [0.0, 2.0],
                    "geometry": {"shape": "cylinder", "radius_m": 0.5, "height_m": 1},
                },
            ]
        )
    )
    box, cylinder = scenario.obstacles
    # The 45°-rotated unit square reaches √2/2 along the world X axis from its centre.
    assert footprint_distance_m(box, 0.0, 0.0) == pytest.approx(2.0 - math.sqrt(0.5))
    assert footprint_distance_m(box, 2.0, 0.1) == 0.0
    assert footprint_distance_m(cylinder, 0.0, 0.0) == pytest.approx(1.5)


def test_lighting_defaults_to_the_original_headlight_and_ceiling_light() -> None:
    lighting = parse_scenario(_minimal()).lighting
    assert (lighting.headlight_ambient, lighting.headlight_diffuse) == (0.5, 0.4)
    assert (lighting.ceiling_diffuse, lighting.ceiling_direction) == (0.4, (0.0, 0.0, -1.0))
    assert all(load_scenario(name).lighting == lighting for name in list_scenarios())


def test_lighting_levels_outside_0_to_1_are_rejected_naming_the_field() -> None:
    with pytest.raises(
        ScenarioError, match=r"field 'lighting\.headlight_ambient': .*less than or equal to 1"
    ):
        parse_scenario(_minimal(lighting={"headlight_ambient": 1.5}))
    with pytest.raises(ScenarioError, match=r"field 'lighting\.ceiling_diffuse': .*\(got -0\.1\)"):
        parse_scenario(_minimal(lighting={"ceiling_diffuse": -0.1}))
    with pytest.raises(ScenarioError, match=r"field 'lighting\.ambient': unknown key"):
        parse_scenario(_minimal(lighting={"ambient": 0.5}))


def test_a_ceiling_light_that_does_not_shine_down_is_rejected() -> None:
    with pytest.raises(
        ScenarioError, match=r"point downwards \(negative Z\), got \[1\.0, 0\.0, 0\.0\]"
    ):
        parse_scenario(_minimal(lighting={"ceiling_direction": [1.0, 0.0, 0.0]}))
    with pytest.raises(ScenarioError, match=r"must be finite.*got \[nan, 0\.0, -1\.0\]"):
        parse_scenario(_minimal(lighting={"ceiling_direction": [math.nan, 0.0, -1.0]}))


def test_a_solid_on_a_path_walks_it_back_and_forth_at_its_speed() -> None:
    from lcfusion.adapters.sim.scenario import ObstacleSpec

    walker = ObstacleSpec.model_validate(
        {
            "position_m": [0.0, 0.0],
            "geometry": {"shape": "cylinder", "radius_m": 0.2, "height_m": 1.7},
            "path": {"waypoints_m": [[2.0, 0.0], [2.0, 1.0]], "speed_mps": 1.0},
        }
    )
    assert walker.position_at(0.0) == (0.0, 0.0)
    assert walker.position_at(1.5) == pytest.approx((1.5, 0.0))
    assert walker.position_at(2.5) == pytest.approx((2.0, 0.5))
    assert walker.position_at(3.0) == pytest.approx((2.0, 1.0))  # the end: it turns
    assert walker.position_at(4.0) == pytest.approx((2.0, 0.0))
    assert walker.position_at(6.0) == pytest.approx((0.0, 0.0))  # back at its start
    assert walker.position_at(7.0) == pytest.approx((1.0, 0.0))
    still = walker.model_copy(update={"path": None})
    assert still.position_at(5.0) == (0.0, 0.0)
