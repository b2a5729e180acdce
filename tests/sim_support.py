"""Skips for the tests that need MuJoCo and a headless OpenGL context (EGL or OSMesa)."""

from __future__ import annotations

from typing import Any

import pytest

__all__ = ["require_mujoco", "require_rendering"]


def require_mujoco() -> Any:
    """The mujoco module (imported with a headless GL backend), or a skip with the reason."""
    pytest.importorskip("mujoco", reason="MuJoCo is not installed (pip install 'lcfusion[sim]')")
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
