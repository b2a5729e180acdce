"""The install path: rospy only when the ROS adapter is used, and a clear error without it."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from ros_helpers import REPO
from tests.test_architecture import ROS_PACKAGES

from lcfusion.adapters.ros import INSTALL_HINT


def _python(code: str, **env: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", code],
        env={**os.environ, **env},
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=60,
        check=False,
    )


def test_importing_the_ros_modules_does_not_import_rospy() -> None:
    result = _python(
        "import sys, lcfusion, lcfusion.adapters.ros, lcfusion.adapters.rosbag, "
        "lcfusion.app.ros_node, lcfusion.app.bootstrap, lcfusion.app.cli.ros; "
        f"print(sorted(m for m in sys.modules if m.split('.')[0] in {ROS_PACKAGES}))"
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"


def test_without_ros_the_cli_says_how_to_install_it() -> None:
    if "rospy" not in _python("import rospy").stderr:
        pytest.skip("rospy imports without Debian's dist-packages here: no fallback to test")
    code = "import sys; from lcfusion.app.cli import main; sys.exit(main(['ros', 'detect']))"
    result = _python(code, LCFUSION_ROS_DIST_PACKAGES="/nonexistent")
    assert result.returncode == 2
    assert "error: rospy is not importable (also looked in /nonexistent)" in result.stderr
    assert INSTALL_HINT in result.stderr
