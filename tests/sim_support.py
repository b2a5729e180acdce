"""Skips for the tests that need MuJoCo and a headless OpenGL context (EGL or OSMesa)."""

from __future__ import annotations

import importlib.util
from typing import Any

import numpy as np
import pytest

__all__ = ["require_mujoco", "require_rendering", "segmentation_of"]


def require_mujoco() -> Any:
    """The mujoco module (imported with a headless GL backend), or a skip with the reason."""
    # Not pytest.importorskip: importing mujoco before import_mujoco picks the headless GL
    # backend would leave MuJoCo without one.
    if importlib.util.find_spec("mujoco") is None:
        pytest.skip("MuJoCo is not installed (pip install 'lcfusion[sim]')")
    from lcfusion.adapters.sim.simulator import import_mujoco

    return import_mujoco()


def require_rendering() -> Any:
    """Like :func:`require_mujoco`, and skip unless MuJoCo can create an offscreen renderer."""
    mujoco = require_mujoco()
    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
    try:
        renderer = mujoco.Renderer(model, 8, 8)
    except Exception as err:  # the GL backends raise assorted error types
        pytest.skip(f"no headless OpenGL for MuJoCo ({type(err).__name__}: {err})")
    renderer.close()
    return mujoco


def segmentation_of(sim: Any, mujoco_module: Any) -> np.ndarray:  # type: ignore[type-arg]
    """A fresh full-scene MuJoCo segmentation render of ``sim``'s camera (H×W×2: id, type)."""
    from lcfusion.adapters.sim.world import CAMERA_NAME

    renderer = mujoco_module.Renderer(
        sim.mj_model, sim.camera_model.height_px, sim.camera_model.width_px
    )
    renderer.enable_segmentation_rendering()
    renderer.update_scene(sim.mj_data, camera=CAMERA_NAME)
    segmentation = np.array(renderer.render())
    renderer.close()
    return segmentation
