"""2D world files: the defaults, the build into a World2D, errors naming the file and field."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from lcfusion.adapters.sim.world2d_spec import World2DSpec, load_world_spec
from lcfusion.core.types import Pose2D
from lcfusion.errors import ConfigError


def test_an_empty_file_is_the_thesis_room(tmp_path: Path) -> None:
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    spec = load_world_spec(empty)
    assert spec == World2DSpec()
    world = spec.build()
    assert [o.label for o in world.objects] == ["carton"]
    assert spec.start_pose() == Pose2D(0.0, 0.0, 0.0)


def test_start_yaw_is_read_in_degrees(tmp_path: Path) -> None:
    file = tmp_path / "world.yaml"
    file.write_text("room: null\nboxes: []\nobjects: []\nstart: [1, 2, 90]\n")
    assert load_world_spec(file).start_pose() == Pose2D(1.0, 2.0, math.pi / 2)


def test_errors_name_the_file_and_every_field(tmp_path: Path) -> None:
    bad = tmp_path / "world.yaml"
    bad.write_text("boxes: [[1, 2, 3]]\nrobot_radius: 0.3\n")
    with pytest.raises(
        ConfigError, match=r"invalid world file .*world\.yaml: field 'boxes\.0\.3': Field required"
    ) as info:
        load_world_spec(bad)
    assert "field 'robot_radius': unknown key (got 0.3)" in str(info.value)
    with pytest.raises(ConfigError, match="cannot read world file"):
        load_world_spec(tmp_path / "missing.yaml")
