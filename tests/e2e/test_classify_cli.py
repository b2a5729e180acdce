"""``lcfusion classify`` end to end: a model directory, the JSON contract, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("onnx")
pytest.importorskip("onnxruntime")

from tests.adapters.classifiers.test_model_dir import colour_model_dir

from lcfusion.adapters.formats.image import save_image_rgb
from lcfusion.app.cli import main


def solid_png(path: Path, rgb: tuple[int, int, int]) -> Path:
    save_image_rgb(np.full((20, 30, 3), rgb, dtype=np.uint8), path)
    return path


def test_json_results_follow_the_contract_in_the_order_given(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    model = colour_model_dir(tmp_path / "model")
    folder = tmp_path / "crops"
    folder.mkdir()
    solid_png(folder / "2.png", (0, 255, 0))
    solid_png(folder / "1.png", (255, 0, 0))
    blue = solid_png(tmp_path / "blue.png", (0, 0, 255))
    grey = solid_png(tmp_path / "grey.png", (90, 90, 90))
    argv = ["classify", str(blue), str(folder), str(grey), "--model", str(model)]
    assert main([*argv, "--top-k", "2", "--backend", "onnx", "--json"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    results = json.loads(last)["results"]
    assert [r["file"] for r in results] == [
        str(blue),
        str(folder / "1.png"),
        str(folder / "2.png"),
        str(grey),
    ]
    assert [r["top"][0][0] for r in results] == ["blue", "red", "green", "unknown"]
    assert all(len(r["top"]) == 2 for r in results)
    label, probability = results[0]["top"][0]
    assert isinstance(label, str)
    assert 0.4 < probability <= 1.0


def test_the_text_form_prints_one_line_per_image(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    model = colour_model_dir(tmp_path / "model")
    red = solid_png(tmp_path / "red.png", (255, 0, 0))
    assert main(["classify", str(red), "--model", str(model / "model.onnx"), "--top-k", "1"]) == 0
    assert capsys.readouterr().out.startswith(f"{red}: red 0.")


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda d: d, "holds no image files"),
        (lambda d: (d / "x.png").write_bytes(b"junk") and d / "x.png", "x.png"),
        (lambda d: d / "missing.png", "missing.png does not exist"),
    ],
)
def test_bad_images_are_an_error_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], make: object, message: str
) -> None:
    model = colour_model_dir(tmp_path / "model")
    empty = tmp_path / "in"
    empty.mkdir()
    target = make(empty)  # type: ignore[operator]
    assert main(["classify", str(target), "--model", str(model)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ")
    assert message in err


def test_a_model_directory_without_metadata_is_an_error_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    model = colour_model_dir(tmp_path / "model")
    (model / "model.json").unlink()
    red = solid_png(tmp_path / "red.png", (255, 0, 0))
    assert main(["classify", str(red), "--model", str(model)]) == 2
    assert "has no model.json metadata" in capsys.readouterr().err
