"""Settings of the live ROS node: defaults < YAML file < private ROS params < CLI flags."""

from __future__ import annotations

from pathlib import Path

import pytest

from lcfusion.app.config import (
    RosNodeConfig,
    RosSettings,
    RosTopics,
    load_node_config,
    merge_node_config,
)
from lcfusion.core.types import Pose2D
from lcfusion.errors import ConfigError

EXAMPLE = Path(__file__).resolve().parents[2] / "examples/ros/lcfusion_ros/config/pioneer.yaml"


def test_the_pioneer_example_file_is_a_valid_node_config() -> None:
    config = load_node_config(EXAMPLE)
    assert config.ros.topics.odom == "/RosAria/pose"
    assert config.ros.topics.cmd_vel == "/RosAria/cmd_vel"
    assert config.ros.camera_frame == "camera_optical"


def test_private_params_override_the_file_key_for_key(tmp_path: Path) -> None:
    path = tmp_path / "node.yaml"
    path.write_text("ros:\n  slop_s: 0.03\n  topics: {scan: /front}\n", encoding="utf-8")
    params = {"ros": {"topics": {"image": "/cam/compressed"}}, "navigation": {"timeout_s": 9.0}}
    config = load_node_config(path, params)
    assert config.ros.slop_s == 0.03
    assert config.ros.topics.scan == "/front"
    assert config.ros.topics.image == "/cam/compressed"
    assert config.ros.compressed()
    assert config.navigation.timeout_s == 9.0


def test_partial_controller_limits_keep_the_other_defaults() -> None:
    config = load_node_config(
        None, {"navigation": {"controller": {"limits": {"max_linear_mps": 0.4}}}}
    )
    limits = config.navigation.controller.limits
    assert limits.max_linear_mps == 0.4
    assert (
        limits.wheel_separation_m == RosNodeConfig().navigation.controller.limits.wheel_separation_m
    )


def test_an_invalid_param_names_its_source_and_field() -> None:
    with pytest.raises(ConfigError, match=r"private ROS parameters: field 'ros\.slop_s'"):
        load_node_config(None, {"ros": {"slop_s": 0.0}})


def test_command_line_overrides_win_and_build_the_mission() -> None:
    config = merge_node_config(
        load_node_config(None, {"navigation": {"interest": {"dwell_s": 3.0}}}),
        {"navigation": {"interest": {"labels": ["espresso"]}}},
    )
    mission = config.navigation.mission(Pose2D(5.0, 5.2, 0.26))
    assert mission.goal == (5.0, 5.2, 0.26)
    assert mission.interest.labels == ("espresso",)
    assert mission.interest.dwell_s == 3.0


def test_an_invalid_command_line_override_names_the_command_line() -> None:
    with pytest.raises(ConfigError, match=r"command-line options: field 'ros\.slop_s'"):
        merge_node_config(RosNodeConfig(), {"ros": {"slop_s": -1.0}})


def test_settings_pick_compressed_transport_from_the_topic_name() -> None:
    assert RosSettings(topics=RosTopics(image="/camera/image_raw/compressed")).compressed()
    assert not RosSettings().compressed()
    assert RosSettings(image_transport="compressed").compressed()
    assert not RosSettings(
        topics=RosTopics(image="/camera/image_raw/compressed"), image_transport="raw"
    ).compressed()


def test_sync_settings_become_the_core_sync_config() -> None:
    sync = RosSettings(slop_s=0.03, image_offset_s=-0.01, max_delay_s=0.2).sync_config()
    assert (sync.slop_s, sync.offset_s, sync.max_delay_s) == (0.03, -0.01, 0.2)


def test_ros_navigate_plans_on_a_map_by_default_and_the_file_can_turn_it_off(
    tmp_path: Path,
) -> None:
    goal = Pose2D(3.0, 1.0, 0.0)
    assert RosNodeConfig().navigation.mission(goal).controller.planner.enabled
    path = tmp_path / "node.yaml"
    path.write_text(
        "navigation:\n  controller: {planner: {enabled: false, lookahead_m: 1.5}}\n",
        encoding="utf-8",
    )
    planner = load_node_config(path).navigation.mission(goal).controller.planner
    assert (planner.enabled, planner.lookahead_m) == (False, 1.5)
    path.write_text("navigation:\n  controller: {planner: {lookahead: 1.5}}\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="lookahead"):
        load_node_config(path)
