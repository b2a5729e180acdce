"""Every scene generator: the embedded MuJoCo simulator (scenarios, the MJCF world, the
simulated robot, its ground truth for evaluation — ``ground_truth`` from segmentation
renders, ``truth_frames`` placing the robot at given poses, ``scene_generator`` the seeded
evaluation scenes), the 2D kinematic simulator and its world files (``kinematic2d``,
``world2d_spec``), the BARN worlds (``barn``) and the synthetic laser + camera scenes
(``synthetic_scene``).

``scenario`` and ``world`` are pure Python (no MuJoCo import); MuJoCo is imported when a
:class:`~lcfusion.adapters.sim.simulator.MujocoSimulator` is created, with a headless GL
backend (``MUJOCO_GL=egl``, OSMesa as a fallback) chosen before the import.

Who imports it: the composition root (which builds the simulators), the services that read
scenarios or worlds (demo, BARN, navigate-2d), benchmarks, examples and tests; it imports
only ``lcfusion.core``.
"""

from __future__ import annotations

from lcfusion.adapters.sim.ground_truth import GroundTruthRenderer
from lcfusion.adapters.sim.scenario import (
    DEFAULT_SCENARIO,
    Scenario,
    list_scenarios,
    load_scenario,
    parse_scenario,
)
from lcfusion.adapters.sim.scene_generator import (
    EvalScene,
    SceneConfig,
    generate_scene,
    generate_scenes,
    load_photo_catalogue,
)
from lcfusion.adapters.sim.simulator import MujocoSimulator, camera_model_for
from lcfusion.adapters.sim.truth_frames import truth_frames
from lcfusion.adapters.sim.world import build_world, laser_to_camera_extrinsic

__all__ = [
    "DEFAULT_SCENARIO",
    "EvalScene",
    "GroundTruthRenderer",
    "MujocoSimulator",
    "Scenario",
    "SceneConfig",
    "build_world",
    "camera_model_for",
    "generate_scene",
    "generate_scenes",
    "laser_to_camera_extrinsic",
    "list_scenarios",
    "load_photo_catalogue",
    "load_scenario",
    "parse_scenario",
    "truth_frames",
]
