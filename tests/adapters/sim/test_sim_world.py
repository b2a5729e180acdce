"""The MJCF world and the true extrinsic, checked without MuJoCo."""

from __future__ import annotations

import math
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import cv2
import numpy as np
import pytest

from lcfusion.adapters.sim.scenario import (
    LightingSpec,
    Scenario,
    TextureSpec,
    list_scenarios,
    load_scenario,
    parse_scenario,
)
from lcfusion.adapters.sim.world import (
    CAMERA_NAME,
    ROBOT_BODY,
    build_world,
    laser_to_camera_extrinsic,
    load_texture_image,
)
from lcfusion.errors import ScenarioError


def test_extrinsic_puts_the_camera_above_the_laser_looking_forward_and_down() -> None:
    camera = load_scenario("thesis_lab").camera
    transform = laser_to_camera_extrinsic(camera).laser_to_camera
    pitch = math.radians(camera.pitch_down_deg)
    # The optical axis (camera Z) seen from the laser frame: forward, tilted down by the pitch.
    np.testing.assert_allclose(transform.rotation[2], [math.cos(pitch), 0.0, -math.sin(pitch)])
    # Camera X (right) is the laser's −Y.
    np.testing.assert_allclose(transform.rotation[0], [0.0, -1.0, 0.0])
    # The camera centre maps to the optical origin.
    centre = np.array([camera.offset_from_laser_m])
    np.testing.assert_allclose(transform.apply(centre), [[0.0, 0.0, 0.0]], atol=1e-12)
    assert (transform.source, transform.target) == ("laser", "camera_optical")


def test_world_has_walls_solids_robot_and_a_photo_on_every_side_face() -> None:
    scenario = load_scenario("thesis_lab")
    world = build_world(scenario)
    root = ET.fromstring(world.xml)
    geoms = {g.get("name") for g in root.iter("geom")}
    assert {"floor", "wall_north", "wall_south", "wall_east", "wall_west"} <= geoms
    assert {f"obstacle_{i}" for i in range(len(scenario.obstacles))} <= geoms
    assert "object_0" in geoms
    (body,) = [b for b in root.iter("body") if b.get("name") == ROBOT_BODY]
    assert body.find("freejoint") is not None
    assert [c.get("name") for c in body.iter("camera")] == [CAMERA_NAME]
    (texture,) = [t for t in root.iter("texture") if t.get("name") == "object_0"]
    faces = ("right", "left", "up", "down", "front", "back")
    assert all(texture.get(f"file{face}") in world.assets for face in faces)
    assert all(data.startswith(b"\x89PNG") for data in world.assets.values())
    quality = root.find("visual/quality")
    assert quality is not None
    assert quality.get("shadowsize") == "0"


def test_default_lighting_writes_exactly_the_original_light_lines() -> None:
    headlight = '  <headlight ambient="0.5 0.5 0.5" diffuse="0.4 0.4 0.4" specular="0 0 0"/>\n'
    for name in list_scenarios():
        scenario = load_scenario(name)
        room = scenario.room
        centre = f"{(room.x_min_m + room.x_max_m) / 2:.6g} {(room.y_min_m + room.y_max_m) / 2:.6g}"
        ceiling = (
            f'  <light name="ceiling" pos="{centre} {room.wall_height_m + 2.0:.6g}" dir="0 0 -1" '
            'directional="true"\n         castshadow="false" diffuse="0.4 0.4 0.4"/>\n'
        )
        xml = build_world(scenario).xml
        assert xml.count("<headlight") == xml.count("<light") == 1
        assert headlight in xml
        assert ceiling in xml


def test_lighting_sets_the_headlight_and_the_ceiling_light() -> None:
    lighting = LightingSpec(
        headlight_ambient=0.2,
        headlight_diffuse=0.3,
        ceiling_diffuse=0.75,
        ceiling_direction=(1.0, 0.0, -1.0),
    )
    scenario = load_scenario("thesis_lab").model_copy(update={"lighting": lighting})
    root = ET.fromstring(build_world(scenario).xml)
    headlight = root.find("visual/headlight")
    ceiling = root.find("worldbody/light")
    assert headlight is not None
    assert ceiling is not None
    assert (headlight.get("ambient"), headlight.get("diffuse")) == ("0.2 0.2 0.2", "0.3 0.3 0.3")
    assert (ceiling.get("diffuse"), ceiling.get("dir")) == ("0.75 0.75 0.75", "1 0 -1")


def _scenario_with_photo(folder: Path, filename: str) -> Scenario:
    obj = {
        "label": "thing",
        "position_m": [2.0, 0.0],
        "texture": {"file": filename},
        "geometry": {"shape": "box", "size_m": [0.6, 0.6, 0.4]},
    }
    data = {"name": "t", "objects": [obj], "mission": {"goal": {"x_m": 3.0, "y_m": 3.0}}}
    return parse_scenario(data, base_dir=folder)


def test_a_photo_file_becomes_the_upright_texture_of_the_down_face(tmp_path: Path) -> None:
    photo = np.zeros((60, 90, 3), dtype=np.uint8)
    photo[:30] = (255, 0, 0)  # top half red, bottom half blue (RGB)
    photo[30:] = (0, 0, 255)
    cv2.imwrite(str(tmp_path / "photo.png"), cv2.cvtColor(photo, cv2.COLOR_RGB2BGR))
    world = build_world(_scenario_with_photo(tmp_path, "photo.png"))
    face = cv2.imdecode(np.frombuffer(world.assets["object_0_down.png"], np.uint8), 1)
    rgb = cv2.cvtColor(face, cv2.COLOR_BGR2RGB)
    assert rgb.shape == (512, 512, 3)
    np.testing.assert_array_equal(rgb[10, 256], [255, 0, 0])
    np.testing.assert_array_equal(rgb[500, 256], [0, 0, 255])


def test_an_unreadable_photo_file_is_a_scenario_error(tmp_path: Path) -> None:
    (tmp_path / "broken.png").write_bytes(b"not an image")
    scenario = _scenario_with_photo(tmp_path, "broken.png")
    with pytest.raises(ScenarioError, match=r"broken\.png is not a readable image"):
        build_world(scenario)


def test_importing_the_sim_adapter_does_not_import_mujoco() -> None:
    code = (
        "import sys, lcfusion.adapters.sim, lcfusion.app.cli.demo; print('mujoco' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize("photo", ["coffee", "chelsea", "astronaut", "rocket", "cat"])
def test_a_skimage_photo_has_skimages_own_pixels(photo: str) -> None:
    from skimage import data

    texture = TextureSpec(skimage=photo)  # type: ignore[arg-type]
    image = load_texture_image(load_scenario("thesis_lab"), texture)
    expected = np.asarray(getattr(data, photo)(), dtype=np.uint8)
    np.testing.assert_array_equal(image, expected)


def test_building_a_bundled_world_does_not_import_skimage_io() -> None:
    code = (
        "import sys; from lcfusion.adapters.sim.scenario import load_scenario; "
        "from lcfusion.adapters.sim.world import build_world; "
        "build_world(load_scenario('thesis_lab')); print('skimage.io' in sys.modules)"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert run.stdout.strip() == "False"
