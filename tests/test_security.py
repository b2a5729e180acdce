"""Loading input never runs code from it, and runs never write outside their output folder.

The source is read as a syntax tree: every YAML load is ``safe_load``, every ``torch.load``
passes ``weights_only=True``, no ``np.load`` allows pickles, and nothing calls ``pickle``,
``marshal``, ``eval`` or ``exec``. Then the same properties are tried on hostile files.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from lcfusion.app.cli import main
from tests.bag_scenes import write_scene_bag

SRC = Path(__file__).resolve().parents[1] / "src" / "lcfusion"


def _calls() -> list[tuple[str, int, ast.Call]]:
    found = []
    for path in sorted(SRC.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Call):
                found.append((str(path.relative_to(SRC)), node.lineno, node))
    return found


def _name(call: ast.Call) -> str:
    func = call.func
    parts = []
    while isinstance(func, ast.Attribute):
        parts.append(func.attr)
        func = func.value
    if isinstance(func, ast.Name):
        parts.append(func.id)
    return ".".join(reversed(parts))


def _keyword(call: ast.Call, name: str) -> object:
    for keyword in call.keywords:
        if keyword.arg == name and isinstance(keyword.value, ast.Constant):
            return keyword.value.value
    return None


def test_yaml_is_only_ever_loaded_safely() -> None:
    loads = [(f, n, _name(c)) for f, n, c in _calls() if _name(c).startswith("yaml.")]
    unsafe = [x for x in loads if "load" in x[2] and x[2] not in ("yaml.safe_load",)]
    assert not unsafe
    assert any(x[2] == "yaml.safe_load" for x in loads)


def test_weights_are_loaded_without_unpickling_code() -> None:
    torch_loads = [(f, n, c) for f, n, c in _calls() if _name(c) == "torch.load"]
    assert torch_loads
    assert all(_keyword(c, "weights_only") is True for _, _, c in torch_loads)
    numpy_loads = [(f, n, c) for f, n, c in _calls() if _name(c) == "np.load"]
    assert all(_keyword(c, "allow_pickle") in (None, False) for _, _, c in numpy_loads)


def test_no_pickle_marshal_eval_or_exec() -> None:
    banned = {"pickle.load", "pickle.loads", "marshal.loads", "eval", "exec", "dill.load"}
    assert not [(f, n, _name(c)) for f, n, c in _calls() if _name(c) in banned]


def test_a_yaml_file_asking_to_run_a_command_is_an_error_and_runs_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    marker = tmp_path / "pwned"
    config = tmp_path / "evil.yaml"
    config.write_text(f'model: !!python/object/apply:os.system ["touch {marker}"]\n')
    bag = write_scene_bag(tmp_path / "b.bag", n_scans=2).path
    argv = ["detect-bag", str(bag), "--config", str(config), "--out", str(tmp_path / "o")]
    assert main([*argv, "--quiet"]) == 2
    assert "evil.yaml" in capsys.readouterr().err
    assert not marker.exists()


def test_a_weights_file_with_pickled_code_is_refused_and_runs_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    torch = pytest.importorskip("torch", reason="needs torch ([torch] extra)")
    marker = tmp_path / "pwned"

    class Payload:
        def __reduce__(self) -> tuple[object, tuple[str]]:
            import os

            return (os.system, (f"touch {marker}",))

    weights = tmp_path / "evil.pt"
    torch.save({"state": Payload()}, weights)
    from lcfusion.adapters.classifiers.torch_models import load_torch_classifier
    from lcfusion.errors import ClassifierError

    with pytest.raises(ClassifierError, match=r"evil\.pt"):
        load_torch_classifier("efficientnet_lite0", weights, device="cpu")
    assert not marker.exists()


@pytest.mark.parametrize("name", ["detections.jsonl", "warnings.jsonl", "summary.json", "frames"])
def test_a_resumed_folder_whose_outputs_link_outside_it_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str
) -> None:
    bag = write_scene_bag(tmp_path / "b.bag", n_scans=4).path
    out = tmp_path / "out"
    argv = ["detect-bag", str(bag), "--no-camera", "--quiet", "--out", str(out)]
    assert main([*argv, "--end", "0.15"]) == 0
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    target = outside / name
    link = out / name
    if link.exists():
        link.rename(target)
    else:
        target.write_text("")
    link.symlink_to(target)
    before = {p.name: p.read_bytes() for p in outside.rglob("*") if p.is_file()}
    capsys.readouterr()
    assert main([*argv, "--resume"]) == 2
    assert "outside" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in outside.rglob("*") if p.is_file()} == before
