"""``lcfusion eval sim --workers N`` end to end: Ray workers give the serial run's report.

The scenes are real (rendered headless in MuJoCo); the classifier is a tiny ONNX file built
here (mean colour of the crop → one of three labels), so that every Ray worker — a process of
its own, out of reach of a monkeypatch — loads the same fast, deterministic model.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from tests.sim_support import require_rendering

from lcfusion.app.cli import main

REPO = Path(__file__).resolve().parents[2]

#: Per-frame timings: the only things a second run of the same scenes may change.
TIMING = ("wall_seconds", "workers", "timing_ms_median", "timing_ms_p95", "timing_ms")


def tiny_onnx(path: Path) -> Path:
    """An ONNX classifier of 32×32 crops (stretched): logits = the mean of each colour channel
    (red, green, blue), so a crop is named by its dominant colour."""
    onnx = pytest.importorskip("onnx")
    pytest.importorskip("onnxruntime")
    from onnx import TensorProto, helper

    from lcfusion.adapters.classifiers.onnx_file import SPEC_METADATA_KEY
    from lcfusion.core.preprocessing import Preprocessing, ResizePolicy

    graph = helper.make_graph(
        [helper.make_node("ReduceMean", ["input"], ["logits"], axes=[2, 3], keepdims=0)],
        "mean_colour",
        [helper.make_tensor_value_info("input", TensorProto.FLOAT, ["batch", 3, 32, 32])],
        [helper.make_tensor_value_info("logits", TensorProto.FLOAT, ["batch", 3])],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    entry = model.metadata_props.add()
    entry.key = SPEC_METADATA_KEY
    preprocessing = Preprocessing(input_size=32, resize=ResizePolicy.STRETCH, resize_size=32)
    entry.value = json.dumps(
        {
            "name": "mean_colour",
            "labels": ["red", "green", "blue"],
            "preprocessing": preprocessing.to_dict(),
        }
    )
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def _without_timing(value: object) -> object:
    if isinstance(value, dict):
        return {k: _without_timing(v) for k, v in value.items() if k not in TIMING}
    if isinstance(value, list):
        return [_without_timing(v) for v in value]
    return value


def _scene_files(out: Path) -> dict[str, object]:
    """Every file of ``out/scenes`` (JSON Lines without their timings, MCAP as written) and
    of the gallery, by path relative to ``out``."""
    files: dict[str, object] = {}
    for path in sorted((out / "scenes").rglob("*")):
        if path.suffix == ".jsonl":
            lines = path.read_text(encoding="utf-8").splitlines()
            files[str(path.relative_to(out))] = [_without_timing(json.loads(x)) for x in lines]
        elif path.is_file():
            files[str(path.relative_to(out))] = path.read_bytes()
    for path in sorted((out / "gallery").iterdir()):
        files[str(path.relative_to(out))] = path.read_bytes()
    return files


@pytest.mark.sim
@pytest.mark.slow
def test_two_ray_workers_write_the_report_and_scene_files_of_one(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    require_rendering()
    pytest.importorskip("ray")
    model = tiny_onnx(tmp_path / "mean_colour.onnx")
    runs = {}
    for workers in (1, 2):
        out = tmp_path / f"workers_{workers}"
        argv = ["eval", "sim", "--scenes", "2", "--seed", "0", "--model", str(model), "--mcap"]
        assert main([*argv, "--out", str(out), "--workers", str(workers), "--json"]) == 0
        headline = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
        runs[workers] = (out, headline)
    (one, one_json), (two, two_json) = runs[1], runs[2]
    serial = json.loads((one / "metrics.json").read_text())
    parallel = json.loads((two / "metrics.json").read_text())
    assert (serial["workers"], parallel["workers"]) == (1, 2)
    assert [s["name"] for s in parallel["scenes"]] == ["scene_000", "scene_001"]
    assert parallel["presets"]["lcfusion"]["true_positives"] > 0
    assert _without_timing(parallel) == _without_timing(serial)
    assert _without_timing(two_json) == _without_timing(one_json)
    assert "--workers" not in parallel["command"]
    files = _scene_files(two)
    assert "scenes/scene_001/detections_lcfusion.mcap" in files
    assert files == _scene_files(one)
    assert list((two / "gallery").glob("*.png"))


def test_more_than_one_worker_without_ray_is_a_one_line_error(tmp_path: Path) -> None:
    code = (
        "import sys\n"
        "sys.modules['ray'] = None\n"  # import ray raises ImportError, as without the package
        "from lcfusion.app.cli import main\n"
        "sys.exit(main(sys.argv[1:]))\n"
    )
    out = tmp_path / "eval"
    args = ["eval", "sim", "--scenes", "1", "--workers", "2", "--out", str(out), "--quiet"]
    done = subprocess.run(
        [sys.executable, "-c", code, *args],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    if "needs MuJoCo" in done.stderr:
        pytest.skip("MuJoCo is not installed")
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("error: more than one worker needs Ray: pip install 'lcfusion[ray]'")
    assert not out.exists()  # nothing written, nothing of an earlier run cleared
