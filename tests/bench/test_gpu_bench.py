"""``bench/gpu.py``: the CPU path end to end at tiny settings, and the no-GPU exit."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "bench" / "gpu.py"
CASES = {
    "efficientnet_lite0 torch f32",
    "resnet18@256 torch f32 (thesis)",
    "efficientnet_lite0 onnx f32",
}


def _load_script(monkeypatch: pytest.MonkeyPatch) -> ModuleType:
    """Import the script as a module (it is no package); registered so dataclasses resolve."""
    pytest.importorskip("torch")
    pytest.importorskip("torchvision")
    spec = importlib.util.spec_from_file_location("bench_gpu", SCRIPT)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, module)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
@pytest.mark.torch
def test_cpu_run_prints_the_json_contract_last(tmp_path: Path) -> None:
    pytest.importorskip("onnxruntime")
    output = tmp_path / "gpu.json"
    run = subprocess.run(
        [
            *(sys.executable, str(SCRIPT), "--device", "cpu", "--batches", "1", "2"),
            *("--repeats", "1", "--warmup", "1", "--json", "--output", str(output)),
        ],
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
        # the ONNX export goes to a fresh cache, never the user's ~/.cache/lcfusion
        env={**os.environ, "LCFUSION_CACHE": str(tmp_path / "cache")},
    )
    short = json.loads(run.stdout.strip().splitlines()[-1])
    assert short["available"] is True
    assert short["device"] == "cpu"
    assert short["n_boxes"] == 3
    assert short["batches"] == [1, 2]
    assert set(short) >= {"device_name", "torch", "onnxruntime", "crops_per_s", "ms_per_batch"}
    for key in ("detections_per_s", "crops_per_s", "ms_per_batch"):
        assert set(short[key]) == CASES
        assert all(set(by_batch) == {"1", "2"} for by_batch in short[key].values())
    for case in CASES:
        for batch in ("1", "2"):
            crops = short["crops_per_s"][case][batch]
            assert crops > 0.0
            assert short["detections_per_s"][case][batch] == pytest.approx(crops / 3, rel=1e-2)
            ms = short["ms_per_batch"][case][batch]
            assert crops == pytest.approx(int(batch) * 1e3 / ms, rel=1e-3)
    full = json.loads(output.read_text(encoding="utf-8"))
    assert full["available"] is True
    assert full["settings"]["repeats"] == 1
    assert len(full["results"]) == 6
    row = next(r for r in full["results"] if r["case"].startswith("resnet18"))
    assert set(row["forward_ms"]) == {"median", "p90", "p99", "n"}
    assert row["network_ms"] is None  # resident timing only on CUDA
    assert row["input"][1:] == [3, 256, 256]


def test_no_gpu_exits_zero_with_available_false(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    gpu = _load_script(monkeypatch)
    monkeypatch.setattr(gpu.torch.cuda, "is_available", lambda: False)
    monkeypatch.setattr(gpu, "onnx_runtime_cuda", lambda: False)
    output = tmp_path / "gpu.json"
    assert gpu.main(["--json", "--output", str(output)]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0] == gpu.NO_CUDA
    short = json.loads(lines[-1])
    assert short["available"] is False
    assert short["torch_cuda_available"] is False
    assert set(short) >= {"torch", "onnxruntime", "reason"}
    assert json.loads(output.read_text(encoding="utf-8")) == short


def test_forced_cuda_without_a_gpu_is_a_usage_error(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    gpu = _load_script(monkeypatch)
    monkeypatch.setattr(gpu.torch.cuda, "is_available", lambda: False)
    monkeypatch.setattr(gpu, "onnx_runtime_cuda", lambda: False)
    with pytest.raises(SystemExit) as exit_info:
        gpu.main(["--device", "cuda"])
    assert exit_info.value.code == 2
    assert "neither torch nor ONNX Runtime sees a CUDA device" in capsys.readouterr().err
