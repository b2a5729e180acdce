"""Generated evaluation scenes: deterministic, valid, and laid out as the rules say."""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from lcfusion.adapters.sim.scenario import (
    CameraSpec,
    CylinderShape,
    ObjectSpec,
    ObstacleSpec,
    RobotSpec,
    Scenario,
    footprint_distance_m,
    load_scenario,
    parse_scenario,
)
from lcfusion.adapters.sim.scene_generator import (
    LIGHTINGS,
    CataloguePhoto,
    DriveSegment,
    EvalScene,
    SceneConfig,
    default_catalogue,
    default_catalogue_folder,
    drive_path,
    dump_scenario,
    fallback_catalogue,
    generate_scene,
    generate_scenes,
    horizontal_fov_rad,
    load_photo_catalogue,
)
from lcfusion.core.navigation.kinematics import integrate_pose, wrap_angle
from lcfusion.core.types import FloatArray, Pose2D, Twist
from lcfusion.errors import ScenarioError

#: The 36 real ImageNet photos: ``../shared/data/objects`` beside the repository root.
PHOTOS = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "objects"
needs_photos = pytest.mark.skipif(
    not PHOTOS.is_dir(), reason=f"no real ImageNet photos at {PHOTOS} on this machine"
)

N_SCENES = 30
ROBOT_RADIUS_M = RobotSpec().radius_m


@pytest.fixture(scope="module")
def catalogue() -> tuple[CataloguePhoto, ...]:
    """The real photos where this machine has them, else scikit-image's coffee photo."""
    return default_catalogue()


@pytest.fixture(scope="module")
def scenes(catalogue: tuple[CataloguePhoto, ...]) -> tuple[EvalScene, ...]:
    """Scenes 0-29 of seed 0."""
    return generate_scenes(N_SCENES, 0, catalogue)


def _outline(solid: ObstacleSpec) -> FloatArray:
    """Points along the footprint's boundary (world frame, metres), corners included."""
    cx, cy = solid.position_m
    if isinstance(solid.geometry, CylinderShape):
        angles = np.linspace(0.0, 2.0 * math.pi, 720, endpoint=False)
        radius = solid.geometry.radius_m
        return np.stack([cx + radius * np.cos(angles), cy + radius * np.sin(angles)], axis=1)
    half_x, half_y = solid.geometry.size_m[0] / 2, solid.geometry.size_m[1] / 2
    corners = np.array([[half_x, half_y], [-half_x, half_y], [-half_x, -half_y], [half_x, -half_y]])
    yaw = math.radians(solid.yaw_deg)
    rotation = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    corners = corners @ rotation.T + [cx, cy]
    t = np.linspace(0.0, 1.0, 60)[:, None]
    edges = [a + t * (b - a) for a, b in zip(corners, np.roll(corners, -1, axis=0), strict=True)]
    return np.concatenate(edges)


def _gap_m(a: ObstacleSpec, b: ObstacleSpec) -> float:
    pairs = ((b, _outline(a)), (a, _outline(b)))
    return min(footprint_distance_m(other, x, y) for other, outline in pairs for x, y in outline)


def _bearings(solid: ObstacleSpec, pose: Pose2D) -> FloatArray:
    """Bearings of the outline from ``pose`` relative to its heading, unwrapped around the
    centre's bearing (radians)."""
    points = _outline(solid)
    cx, cy = solid.position_m
    centre = wrap_angle(math.atan2(cy - pose.y_m, cx - pose.x_m) - pose.theta_rad)
    raw = np.arctan2(points[:, 1] - pose.y_m, points[:, 0] - pose.x_m) - pose.theta_rad
    return centre + (raw - centre + math.pi) % (2 * math.pi) - math.pi


def _ranges(solid: ObstacleSpec, pose: Pose2D) -> FloatArray:
    points = _outline(solid)
    return np.hypot(points[:, 0] - pose.x_m, points[:, 1] - pose.y_m)


def _partly_hidden(front: ObstacleSpec, back: ObstacleSpec, pose: Pose2D) -> bool:
    """``front`` is wholly nearer than ``back`` and covers part, not all, of its bearings."""
    if _ranges(front, pose).max() >= _ranges(back, pose).min():
        return False
    fb, bb = _bearings(front, pose), _bearings(back, pose)
    overlap = min(fb.max(), bb.max()) - max(fb.min(), bb.min())
    return bool(0.0 < overlap < bb.max() - bb.min())


def _path(scene: EvalScene, dt_s: float = 0.01) -> list[Pose2D]:
    """The drive integrated independently of the generator, every ``dt_s`` seconds."""
    poses = [scene.poses[0]]
    for segment in scene.drive:
        steps = math.ceil(segment.duration_s / dt_s)
        for _ in range(steps):
            twist = Twist(segment.linear_mps, segment.angular_radps)
            poses.append(integrate_pose(poses[-1], twist, segment.duration_s / steps))
    return poses


def _robot_poses(scene: EvalScene) -> list[Pose2D]:
    return list(scene.poses) if scene.mode == "static" else _path(scene)


# --- the photo catalogue ------------------------------------------------------------------


@needs_photos
def test_catalogue_reads_the_36_real_photos_as_imagenet_classes_sorted_by_file_name() -> None:
    photos = load_photo_catalogue(PHOTOS)
    assert len(photos) == 36
    files = [Path(str(p.texture.file)) for p in photos]
    assert [f.name for f in files] == sorted(f.name for f in PHOTOS.glob("*.JPEG"))
    assert all(f.is_absolute() and f.is_file() for f in files)
    classes = set(
        (Path(__file__).parents[3] / "src/lcfusion/data/imagenet_classes.txt")
        .read_text(encoding="utf-8")
        .splitlines()
    )
    assert all(p.label in classes for p in photos)
    assert all(re.fullmatch(r"n\d{8}", p.wordnet_id) for p in photos)
    by_label = {p.label: p for p in photos}
    assert {"coffee mug", "espresso", "sports car", "traffic light", "file"} <= set(by_label)
    assert by_label["coffee mug"].wordnet_id == "n03063599"


@pytest.mark.parametrize(
    "bad_name", ["n01234567_not_a_class.JPEG", "espresso.JPEG", "n0123_espresso.jpg"]
)
def test_catalogue_rejects_a_photo_whose_name_maps_to_no_imagenet_class(
    tmp_path: Path, bad_name: str
) -> None:
    (tmp_path / "n07920052_espresso.JPEG").write_bytes(b"jpeg")
    (tmp_path / bad_name).write_bytes(b"jpeg")
    (tmp_path / "SOURCE.md").write_text("not a photo", encoding="utf-8")
    with pytest.raises(ScenarioError, match=re.escape(repr(bad_name))):
        load_photo_catalogue(tmp_path)


def test_catalogue_maps_underscores_to_spaces_and_ignores_other_files(tmp_path: Path) -> None:
    (tmp_path / "n03063599_coffee_mug.JPEG").write_bytes(b"jpeg")
    (tmp_path / "n02971356_carton.png").write_bytes(b"png")
    (tmp_path / "SOURCE.md").write_text("not a photo", encoding="utf-8")
    photos = load_photo_catalogue(tmp_path)
    assert [(p.label, p.wordnet_id) for p in photos] == [
        ("carton", "n02971356"),
        ("coffee mug", "n03063599"),
    ]


def test_catalogue_of_a_missing_or_empty_folder_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="is not a folder"):
        load_photo_catalogue(tmp_path / "nowhere")
    with pytest.raises(ScenarioError, match="holds no photo"):
        load_photo_catalogue(tmp_path)


def test_fallback_catalogue_is_the_bundled_scenarios_espresso_photo() -> None:
    (photo,) = fallback_catalogue()
    espresso = load_scenario("thesis_lab").objects[0]
    assert (photo.label, photo.texture) == (espresso.label, espresso.texture)


@needs_photos
def test_default_catalogue_folder_is_found_from_any_working_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    assert default_catalogue_folder() == PHOTOS
    monkeypatch.chdir(tmp_path)
    assert default_catalogue_folder() == PHOTOS
    assert len(default_catalogue()) == 36


# --- determinism ----------------------------------------------------------------------------


def test_the_same_seed_and_index_give_the_same_scene(catalogue: tuple[CataloguePhoto, ...]) -> None:
    assert generate_scene(7, 3, catalogue) == generate_scene(7, 3, catalogue)


def test_scene_i_does_not_depend_on_how_many_scenes_are_generated(
    catalogue: tuple[CataloguePhoto, ...], scenes: tuple[EvalScene, ...]
) -> None:
    assert generate_scenes(5, 0, catalogue)[3] == generate_scene(3, 0, catalogue)
    assert scenes[3] == generate_scene(3, 0, catalogue)


def test_different_seeds_or_indices_give_different_scenes(
    catalogue: tuple[CataloguePhoto, ...],
) -> None:
    first = generate_scene(2, 0, catalogue)
    assert generate_scene(2, 1, catalogue).scenario.solids != first.scenario.solids
    assert generate_scene(4, 0, catalogue).scenario.solids != first.scenario.solids
    assert generate_scene(4, 0, catalogue).poses != first.poses


# --- the layout rules, over 30 scenes -----------------------------------------------------


def test_scenes_are_named_by_index_and_start_and_end_at_their_first_pose(
    scenes: tuple[EvalScene, ...],
) -> None:
    for index, scene in enumerate(scenes):
        scenario = scene.scenario
        assert scenario.name == f"scene_{index:03d}"
        start, goal = scenario.robot.start, scenario.mission.goal
        first = scene.poses[0]
        assert (start.x_m, start.y_m, start.theta_rad) == (first.x_m, first.y_m, first.theta_rad)
        assert (goal.x_m, goal.y_m, goal.theta_deg) == (start.x_m, start.y_m, start.theta_deg)
    assert len({scene.scenario.seed for scene in scenes}) == N_SCENES


def test_half_the_scenes_are_static_with_3_or_4_poses_and_half_drive(
    scenes: tuple[EvalScene, ...],
) -> None:
    static = [s for s in scenes if s.mode == "static"]
    drive = [s for s in scenes if s.mode == "drive"]
    assert len(static) == len(drive) == N_SCENES // 2
    assert all(3 <= len(s.poses) <= 4 and s.drive == () for s in static)
    assert all(s.frames_per_pose == 5 for s in static)
    assert all(len(s.poses) == 1 and s.drive for s in drive)


def test_every_scene_has_3_to_10_solids_with_photo_boxes_and_some_distractors(
    scenes: tuple[EvalScene, ...], catalogue: tuple[CataloguePhoto, ...]
) -> None:
    labels = {photo.label: photo.texture for photo in catalogue}
    for scene in scenes:
        scenario = scene.scenario
        assert 3 <= len(scenario.solids) <= 10
        assert scenario.objects
        for obj in scenario.objects:
            assert labels[obj.label] == obj.texture
            assert obj.texture.file is None or Path(obj.texture.file).is_absolute()
        assert all(o.texture is None and not isinstance(o, ObjectSpec) for o in scenario.obstacles)
        assert all(0.4 <= s.height_m <= 1.2 for s in scenario.solids)
    share = sum(len(s.scenario.obstacles) for s in scenes) / sum(
        len(s.scenario.solids) for s in scenes
    )
    assert 0.15 < share < 0.5
    shapes = {type(o.geometry).__name__ for s in scenes for o in s.scenario.obstacles}
    assert shapes == {"BoxShape", "CylinderShape"}


def test_no_two_solids_come_within_10_cm_and_all_stand_inside_the_room(
    scenes: tuple[EvalScene, ...],
) -> None:
    for scene in scenes:
        room = scene.scenario.room
        solids = scene.scenario.solids
        for i, a in enumerate(solids):
            outline = _outline(a)
            assert outline[:, 0].min() >= room.x_min_m + 0.1 - 1e-9
            assert outline[:, 0].max() <= room.x_max_m - 0.1 + 1e-9
            assert outline[:, 1].min() >= room.y_min_m + 0.1 - 1e-9
            assert outline[:, 1].max() <= room.y_max_m - 0.1 + 1e-9
            for b in solids[i + 1 :]:
                assert _gap_m(a, b) >= 0.1 - 1e-3, (scene.scenario.name, a.name, b.name)


def test_the_robot_clears_every_solid_at_every_pose_and_along_every_drive(
    scenes: tuple[EvalScene, ...],
) -> None:
    for scene in scenes:
        for pose in _robot_poses(scene):
            for solid in scene.scenario.solids:
                gap = footprint_distance_m(solid, pose.x_m, pose.y_m)
                assert gap >= ROBOT_RADIUS_M + 0.1 - 1e-3, (scene.scenario.name, solid.name)


def test_drives_last_6_to_10_s_at_up_to_0_4_m_s_inside_the_room(
    scenes: tuple[EvalScene, ...],
) -> None:
    for scene in (s for s in scenes if s.mode == "drive"):
        assert 6.0 <= sum(seg.duration_s for seg in scene.drive) <= 10.0
        assert all(0.0 < seg.linear_mps <= 0.4 for seg in scene.drive)
        room = scene.scenario.room
        margin = ROBOT_RADIUS_M + 0.1
        for pose in _path(scene):
            assert room.x_min_m + margin <= pose.x_m <= room.x_max_m - margin
            assert room.y_min_m + margin <= pose.y_m <= room.y_max_m - margin


def test_each_solid_stands_0_5_to_6_m_from_a_robot_pose(scenes: tuple[EvalScene, ...]) -> None:
    for scene in scenes:
        poses = _robot_poses(scene)
        for solid in scene.scenario.solids:
            distances = [math.dist(solid.position_m, (p.x_m, p.y_m)) for p in poses]
            assert any(0.5 - 1e-3 <= d <= 6.0 + 1e-3 for d in distances), solid.name


def test_static_poses_and_drive_starts_each_head_at_a_solid_within_20_degrees(
    scenes: tuple[EvalScene, ...],
) -> None:
    for scene in scenes:
        for pose in scene.poses:
            offsets = [
                abs(wrap_angle(math.atan2(y - pose.y_m, x - pose.x_m) - pose.theta_rad))
                for x, y in (s.position_m for s in scene.scenario.solids)
            ]
            assert min(offsets) <= math.radians(20.0) + 1e-3


def test_every_scene_has_a_solid_wholly_outside_the_camera_view_from_a_pose(
    scenes: tuple[EvalScene, ...],
) -> None:
    half_fov = math.atan(320 / (240 / math.tan(math.radians(22.5))))
    assert horizontal_fov_rad(CameraSpec()) == pytest.approx(2 * half_fov)
    assert math.degrees(2 * half_fov) == pytest.approx(57.8, abs=0.1)
    for scene in scenes:
        assert any(
            np.all(np.abs(_bearings(solid, pose)) > half_fov)
            for solid in scene.scenario.solids
            for pose in scene.poses
        ), scene.scenario.name


def test_many_scenes_have_a_solid_partly_hidden_behind_another(
    scenes: tuple[EvalScene, ...],
) -> None:
    occluded = [
        scene.scenario.name
        for scene in scenes
        if any(
            _partly_hidden(front, back, pose)
            for pose in scene.poses
            for front in scene.scenario.solids
            for back in scene.scenario.solids
            if front is not back
        )
    ]
    assert len(occluded) >= N_SCENES // 5


def test_scenes_draw_their_lighting_from_the_named_settings(scenes: tuple[EvalScene, ...]) -> None:
    assert all(scene.scenario.lighting == LIGHTINGS[scene.lighting_name] for scene in scenes)
    assert {scene.lighting_name for scene in scenes} == set(LIGHTINGS)
    assert LIGHTINGS["default"] == load_scenario("thesis_lab").lighting


def test_drive_path_samples_every_step_and_ends_where_the_segments_do() -> None:
    start = Pose2D(1.0, 2.0, 0.5)
    drive = (DriveSegment(0.3, 0.0, 1.0), DriveSegment(0.2, 0.4, 0.55))
    path = drive_path(start, drive, 0.1)
    assert path[0] == start
    assert len(path) == 1 + 10 + 6
    assert math.dist((path[10].x_m, path[10].y_m), (1.0, 2.0)) == pytest.approx(0.3)
    end = integrate_pose(integrate_pose(start, drive[0].twist, 1.0), drive[1].twist, 0.55)
    assert (path[-1].x_m, path[-1].y_m, path[-1].theta_rad) == pytest.approx(
        (end.x_m, end.y_m, end.theta_rad)
    )
    with pytest.raises(ScenarioError, match=r"step_s must be positive, got 0\.0"):
        drive_path(start, drive, 0.0)


def test_drive_path_samples_uniform_times_across_segment_ends_and_holds_the_end() -> None:
    # 0.25 s straight at 1 m/s, then a quarter turn on the spot in 0.25 s, sampled at 0.2 s.
    drive = (DriveSegment(1.0, 0.0, 0.25), DriveSegment(0.0, 2 * math.pi, 0.25))
    path = drive_path(Pose2D(0.0, 0.0, 0.0), drive, 0.2)
    assert len(path) == 4  # t = 0, 0.2, 0.4 and 0.6 (the end, 0.5 s, held)
    assert (path[1].x_m, path[1].theta_rad) == pytest.approx((0.2, 0.0))
    assert (path[2].x_m, path[2].theta_rad) == pytest.approx((0.25, 2 * math.pi * 0.15))
    assert (path[3].x_m, path[3].theta_rad) == pytest.approx((0.25, math.pi / 2))
    assert drive_path(Pose2D(1.0, 2.0, 0.0), (), 0.1) == (Pose2D(1.0, 2.0, 0.0),)


# --- configuration and errors ------------------------------------------------------------


def test_scene_config_rejects_an_inverted_range_an_unknown_lighting_and_unknown_keys() -> None:
    with pytest.raises(ValueError, match=r"distance_m must be \(min, max\).*got \(6.0, 0.5\)"):
        SceneConfig(distance_m=(6.0, 0.5))
    with pytest.raises(ValueError, match=r"lightings must name some of .*'disco'"):
        SceneConfig(lightings=("dim", "disco"))
    with pytest.raises(ValueError, match="above the laser plane"):
        SceneConfig(height_m=(0.2, 1.0))
    with pytest.raises(ValueError, match="solid_count"):
        SceneConfig.model_validate({"solid_count": 4})


def test_a_config_can_restrict_solids_lighting_and_frames(
    catalogue: tuple[CataloguePhoto, ...],
) -> None:
    config = SceneConfig(solids=(4, 4), lightings=("dim",), frames_per_pose=2)
    scene = generate_scene(0, 5, catalogue, config)
    assert len(scene.scenario.solids) == 4
    assert (scene.lighting_name, scene.frames_per_pose) == ("dim", 2)


def test_negative_indices_and_an_empty_catalogue_are_errors(
    catalogue: tuple[CataloguePhoto, ...],
) -> None:
    with pytest.raises(ScenarioError, match="got index=-1, seed=0"):
        generate_scene(-1, 0, catalogue)
    with pytest.raises(ScenarioError, match="catalogue is empty"):
        generate_scene(0, 0, ())
    with pytest.raises(ScenarioError, match="got -2"):
        generate_scenes(-2, 0, catalogue)


def test_an_impossible_config_is_a_scenario_error_naming_the_scene(
    catalogue: tuple[CataloguePhoto, ...],
) -> None:
    cramped = SceneConfig(room_size_m=(3.0, 3.0), solids=(10, 10))
    with pytest.raises(ScenarioError, match="scene 0, seed 0"):
        generate_scene(0, 0, catalogue, cramped)


# --- the YAML round trip ------------------------------------------------------------------


def test_a_dumped_scenario_reads_back_equal(scenes: tuple[EvalScene, ...], tmp_path: Path) -> None:
    import yaml

    for scenario in (scenes[0].scenario, scenes[1].scenario, load_scenario("cluttered_room")):
        text = dump_scenario(scenario)
        assert parse_scenario(yaml.safe_load(text), base_dir=scenario.base_dir) == scenario
        path = tmp_path / f"{scenario.name}.yaml"
        path.write_text(text, encoding="utf-8")
        loaded = load_scenario(path)
        assert loaded.base_dir == str(tmp_path.resolve())
        assert loaded.model_copy(update={"base_dir": scenario.base_dir}) == scenario


def test_a_dumped_scene_reloads_with_its_photo_files_from_another_folder(tmp_path: Path) -> None:
    photos = tmp_path / "photos"
    photos.mkdir()
    photo = np.zeros((40, 60, 3), dtype=np.uint8)
    photo[:, :30] = (40, 90, 200)
    cv2.imwrite(str(photos / "n03063599_coffee_mug.png"), photo)
    scene = generate_scene(0, 0, load_photo_catalogue(photos))
    path = tmp_path / "elsewhere" / "scene.yaml"
    path.parent.mkdir()
    path.write_text(dump_scenario(scene.scenario), encoding="utf-8")
    objects = load_scenario(path).objects
    assert objects == scene.scenario.objects
    assert {obj.texture.file for obj in objects} == {str(photos / "n03063599_coffee_mug.png")}


# --- MuJoCo ---------------------------------------------------------------------------------


@pytest.mark.sim
def test_a_generated_scene_compiles_and_renders_in_mujoco(
    scenes: tuple[EvalScene, ...], make_sim: Callable[..., Any], can_render: None
) -> None:
    scene = max(scenes, key=lambda s: len(s.scenario.solids))
    sim = make_sim(scene.scenario)
    assert sim.mj_model.ngeom >= len(scene.scenario.solids) + 5
    frame = sim.read()
    assert frame is not None
    assert frame.image is not None
    assert frame.image.shape == (480, 640, 3)
    assert np.isfinite(frame.scan.ranges_m).sum() > 100
    assert frame.image.std() > 10.0


@pytest.mark.sim
def test_dim_lighting_renders_darker_than_default_and_bright(
    empty_room: Callable[..., Scenario], make_sim: Callable[..., Any], can_render: None
) -> None:
    box = {
        "label": "espresso",
        "position_m": [2.0, 0.0],
        "geometry": {"shape": "box", "size_m": [0.6, 0.6, 0.6]},
        "texture": {"skimage": "coffee"},
    }
    means = {}
    for name in ("dim", "default", "bright"):
        lighting = LIGHTINGS[name].model_dump()
        means[name] = float(make_sim(empty_room(objects=[box], lighting=lighting)).render().mean())
    assert means["dim"] < means["default"] < means["bright"]


def _robot_path(scene: EvalScene, step_s: float) -> list[tuple[float, Pose2D]]:
    """(time, pose) of the robot through a scene's frames, as the generator plans them."""
    if scene.mode == "drive":
        path = drive_path(scene.poses[0], scene.drive, step_s)
        return [(k * step_s, pose) for k, pose in enumerate(path)]
    dwell = scene.frames_per_pose / scene.scenario.camera.rate_hz
    return [(j * dwell + t, pose) for j, pose in enumerate(scene.poses) for t in (0.0, dwell)]


def test_walkers_join_a_scene_unchanged_and_never_come_near_the_robot_or_a_solid(
    catalogue: tuple[CataloguePhoto, ...],
) -> None:
    config = SceneConfig(walkers=(1, 1))
    for index in range(8):
        plain = generate_scene(index, 3, catalogue)
        walked = generate_scene(index, 3, catalogue, config)
        n = len(plain.scenario.obstacles)
        assert walked.scenario.obstacles[:n] == plain.scenario.obstacles
        assert walked.scenario.objects == plain.scenario.objects
        assert walked.poses == plain.poses
        [walker] = walked.scenario.obstacles[n:]
        assert walker.path is not None
        radius = walker.geometry.radius_m
        assert 0.4 <= walker.path.speed_mps <= 1.0
        for t, pose in _robot_path(walked, config.path_step_s):
            x, y = walker.position_at(t)
            gap = math.hypot(x - pose.x_m, y - pose.y_m) - radius - ROBOT_RADIUS_M
            assert gap >= config.clearance_m - 1e-9, (index, t)
            for solid in plain.scenario.obstacles + plain.scenario.objects:
                sx, sy = solid.position_m
                assert math.hypot(x - sx, y - sy) > radius
