"""The hexagonal layering holds: core ← adapters ← app, heavy frameworks only in adapters."""

from __future__ import annotations

import ast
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
        ("openvino", {"adapters/classifiers/openvino_runtime.py"}),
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
    importers = {
        str(path.relative_to(SRC))
        for path in SRC.rglob("*.py")
        if any(name == engine or name.startswith(engine + ".") for name in _imports(path))
    }
    assert importers <= allowed
