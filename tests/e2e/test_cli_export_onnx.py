"""``lcfusion export-onnx`` end to end: a checked export, a failed check, a bad model name."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from lcfusion.app import cli


@pytest.fixture(autouse=True)
def only_this_command(monkeypatch: pytest.MonkeyPatch) -> None:
    """Register just export-onnx, so the test does not depend on the other command groups."""
    monkeypatch.setattr(cli, "COMMAND_MODULES", ("lcfusion.app.cli.export_onnx",))


@pytest.mark.torch
@pytest.mark.slow
def test_export_with_check_writes_a_working_model_and_reports_the_difference(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("torch")
    pytest.importorskip("onnxruntime")
    out = tmp_path / "lite0.onnx"
    assert cli.main(["export-onnx", "efficientnet_lite0", "--out", str(out), "--check"]) == 0
    text = capsys.readouterr().out
    assert f"wrote {out} (efficientnet_lite0, opset 17)" in text
    assert "check on 4 crops: max |Δp| = " in text
    assert "passed" in text
    from lcfusion.adapters.classifiers import load_classifier

    assert load_classifier(out, device="cpu").name == "efficientnet_lite0"


@pytest.mark.torch
@pytest.mark.slow
def test_a_check_held_to_an_impossible_tolerance_fails_with_exit_1(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("torch")
    pytest.importorskip("onnxruntime")
    out = tmp_path / "stretch.onnx"
    argv = ["export-onnx", "efficientnet_lite0", "--out", str(out), "--check", "--json"]
    assert cli.main([*argv, "--resize", "stretch", "--tolerance", "1e-12"]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["passed"] is False
    assert 1e-12 < report["max_abs_prob_diff"] < 1e-4
    assert report["top1_agree"] is True


def test_an_unknown_model_is_an_error_message_not_a_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli.main(["export-onnx", "vgg16", "--out", str(tmp_path / "v.onnx")]) == 2
    assert "error: unknown model 'vgg16'" in capsys.readouterr().err
