"""The public package: light to import, and its API reachable from ``import lcfusion``."""

from __future__ import annotations

import subprocess
import sys

import lcfusion


def test_import_lcfusion_loads_no_heavy_framework() -> None:
    code = (
        "import sys, lcfusion; "
        "print(sorted(m for m in ('torch', 'onnxruntime', 'openvino', 'rospy', 'mujoco', 'timm',"
        " 'numba', 'sklearn', 'ray', 'mcap', 'scipy.sparse.csgraph', 'scipy.ndimage')"
        " if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_every_name_in_all_is_importable() -> None:
    for name in lcfusion.__all__:
        assert getattr(lcfusion, name) is not None, name
