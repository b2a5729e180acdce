"""The hexagonal layering holds: core ← adapters ← app, heavy frameworks only in adapters."""

from __future__ import annotations

import ast
import importlib
import inspect
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "lcfusion"
HEAVY = (
    "torch",
    "torchvision",
    "timm",
    "onnxruntime",
    "onnx",
    "openvino",
    "rospy",
    "rosbags",
    "mujoco",
    "numba",
    "mcap",
    "ray",
)


def _imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def _modules(layer: str) -> list[Path]:
    return sorted((SRC / layer).rglob("*.py"))


@pytest.mark.parametrize(
    ("layer", "forbidden"),
    [
        ("core", ("lcfusion.adapters", "lcfusion.app", *HEAVY)),
        ("adapters", ("lcfusion.app",)),
        ("app", HEAVY),
    ],
)
def test_layer_imports_only_from_itself_or_below(layer: str, forbidden: tuple[str, ...]) -> None:
    offenders = [
        f"{path.relative_to(SRC)} imports {name}"
        for path in _modules(layer)
        for name in _imports(path)
        if any(name == f or name.startswith(f + ".") for f in forbidden)
    ]
    assert offenders == []


@pytest.mark.parametrize(
    ("engine", "allowed"),
    [
        (
            "openvino",
            {"adapters/classifiers/openvino_runtime.py", "adapters/classifiers/openvino_int8.py"},
        ),
        ("nncf", {"adapters/classifiers/openvino_int8.py"}),
        ("numba", {"adapters/numba_localise/kernels.py"}),
        (
            "onnxruntime",
            # __init__ asks ONNX Runtime for a CUDA provider inside a function.
            {"adapters/classifiers/onnx_runtime.py", "adapters/classifiers/__init__.py"},
        ),
    ],
)
def test_each_inference_engine_is_imported_by_its_own_adapter_only(
    engine: str, allowed: set[str]
) -> None:
    assert _importers((engine,)) <= allowed


#: ROS 1's Python packages (Debian's); ``rosbags``, the pure-Python bag library, is not one.
ROS_PACKAGES = (
    "genpy",
    "geometry_msgs",
    "nav_msgs",
    "rosbag",
    "rosgraph",
    "roslib",
    "rospy",
    "sensor_msgs",
    "std_msgs",
    "tf2_msgs",
    "tf2_ros",
    "visualization_msgs",
)
#: Functions that import the module named by their first (string) argument.
_IMPORTING_CALLS = ("import_module", "import_ros_module", "__import__")


def _dynamic_imports(path: Path) -> set[str]:
    """Module names passed as string constants to the functions of ``_IMPORTING_CALLS``."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if not isinstance(node, ast.Call) or not node.args:
            continue
        func = node.func
        called = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
        first = node.args[0]
        if called in _IMPORTING_CALLS and isinstance(first, ast.Constant):
            names.add(str(first.value))
    return names


def _importers(packages: tuple[str, ...]) -> set[str]:
    return {
        str(path.relative_to(SRC))
        for path in SRC.rglob("*.py")
        if any(
            name == p or name.startswith(p + ".")
            for name in _imports(path) | _dynamic_imports(path)
            for p in packages
        )
    }


def test_only_the_ros_adapter_imports_rospy_and_the_ros_packages() -> None:
    assert "adapters/ros/source.py" in _importers(ROS_PACKAGES)  # the check sees the adapter
    assert {
        name for name in _importers(ROS_PACKAGES) if not name.startswith("adapters/ros/")
    } == set()


def test_only_the_foxglove_adapter_imports_mcap() -> None:
    assert "adapters/foxglove/mcap_results.py" in _importers(("mcap",))
    assert {n for n in _importers(("mcap",)) if not n.startswith("adapters/foxglove/")} == set()


def test_only_the_ray_adapter_imports_ray() -> None:
    assert _importers(("ray",)) == {"adapters/ray_cluster/pool.py"}


def test_only_the_render_package_imports_matplotlib() -> None:
    outside = {n for n in _importers(("matplotlib",)) if not n.startswith("adapters/render/")}
    assert outside == set()


def _adapter_classes_constructed(path: Path) -> list[str]:
    """``Name(...)`` calls of classes the module imports from ``lcfusion.adapters``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    imported: dict[str, tuple[str, str]] = {}
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.ImportFrom)
            and node.module
            and node.level == 0
            and node.module.startswith("lcfusion.adapters")
        ):
            for alias in node.names:
                imported[alias.asname or alias.name] = (node.module, alias.name)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            target = imported.get(node.func.id)
            if target is None:
                continue
            value = getattr(importlib.import_module(target[0]), target[1])
            if inspect.isclass(value):
                found.append(f"{path.relative_to(SRC)}:{node.lineno} builds {target[1]}")
    return found


def test_services_and_the_cli_receive_adapters_from_the_composition_root() -> None:
    offenders = [
        line
        for path in _modules("app")
        if path.name != "bootstrap.py"
        for line in _adapter_classes_constructed(path)
    ]
    assert offenders == []
