"""Model directories (model.onnx + model.json) loaded through the classifier factory."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

onnx = pytest.importorskip("onnx")

from tests.adapters.classifiers.onnx_models import (  # noqa: E402
    COLOURS,
    IDENTITY_8,
    mean_colour_model,
)

from lcfusion.adapters.classifiers import load_classifier  # noqa: E402
from lcfusion.adapters.classifiers.model_dir import (  # noqa: E402
    METADATA_FILE,
    MODEL_FILE,
    read_model_dir,
    write_model_metadata,
)
from lcfusion.adapters.classifiers.onnx_file import (  # noqa: E402
    spec_from_metadata,
    spec_to_metadata,
)
from lcfusion.core.open_set import UNKNOWN_LABEL  # noqa: E402
from lcfusion.core.preprocessing import ModelSpec  # noqa: E402
from lcfusion.errors import ClassifierError  # noqa: E402

SPEC = ModelSpec("colours", COLOURS, IDENTITY_8, unknown_threshold=0.4)


def colour_model_dir(directory: Path, spec: ModelSpec = SPEC) -> Path:
    """A model directory whose network is the mean-colour model, its spec in both places."""
    directory.mkdir(parents=True, exist_ok=True)
    mean_colour_model(directory / MODEL_FILE, metadata=spec_to_metadata(spec))
    write_model_metadata(directory, spec, base="hand-built", keep_imagenet=False)
    return directory


def solid(rgb: tuple[int, int, int]) -> np.ndarray:
    return np.full((12, 16, 3), rgb, dtype=np.uint8)


def test_spec_metadata_round_trips_with_and_without_a_threshold() -> None:
    assert spec_from_metadata(spec_to_metadata(SPEC), "x") == SPEC
    closed = replace(SPEC, unknown_threshold=None)
    assert spec_from_metadata(spec_to_metadata(closed), "x") == closed


def test_metadata_without_a_threshold_key_is_a_closed_set_model() -> None:
    text = json.dumps({"name": "c", "labels": ["a"], "preprocessing": IDENTITY_8.to_dict()})
    assert spec_from_metadata(text, "x").unknown_threshold is None


def test_a_threshold_that_is_not_a_number_names_the_source() -> None:
    data = json.loads(spec_to_metadata(SPEC)) | {"unknown_threshold": "high"}
    with pytest.raises(ClassifierError, match=r"in model\.json: unknown_threshold"):
        spec_from_metadata(json.dumps(data), "model.json")


def test_model_dir_metadata_round_trips(tmp_path: Path) -> None:
    directory = colour_model_dir(tmp_path / "m")
    read = read_model_dir(directory)
    assert read.spec == SPEC
    assert read.onnx_path == directory / MODEL_FILE
    assert (read.base, read.keep_imagenet, read.unfrozen_blocks) == ("hand-built", False, 0)


def test_the_unfrozen_blocks_count_round_trips(tmp_path: Path) -> None:
    directory = colour_model_dir(tmp_path / "m")
    write_model_metadata(directory, SPEC, base="hand-built", keep_imagenet=False, unfrozen_blocks=2)
    assert json.loads((directory / METADATA_FILE).read_text())["unfrozen_blocks"] == 2
    assert read_model_dir(directory).unfrozen_blocks == 2


@pytest.mark.parametrize("value", ["two", -1, True, 1.5])
def test_an_unfrozen_blocks_value_that_is_not_a_count_names_the_field(
    tmp_path: Path, value: object
) -> None:
    directory = colour_model_dir(tmp_path / "m")
    data = json.loads((directory / METADATA_FILE).read_text()) | {"unfrozen_blocks": value}
    (directory / METADATA_FILE).write_text(json.dumps(data))
    with pytest.raises(ClassifierError, match="unfrozen_blocks must be a non-negative integer"):
        read_model_dir(directory)


@pytest.mark.parametrize("backend", ["onnx", "openvino"])
def test_a_model_dir_and_its_onnx_file_answer_alike_with_unknown_below_the_threshold(
    tmp_path: Path, backend: str
) -> None:
    pytest.importorskip("onnxruntime" if backend == "onnx" else "openvino")
    directory = colour_model_dir(tmp_path / "m")
    crops = [solid((255, 0, 0)), solid((90, 90, 90))]
    by_dir = load_classifier(directory, backend=backend).classify(crops, top_k=2)
    by_file = load_classifier(directory / MODEL_FILE, backend=backend).classify(crops, top_k=2)
    assert by_dir == by_file
    assert by_dir[0].top1[0] == "red"
    # A grey crop spreads its probability over the four colours: all below 0.4.
    assert by_dir[1].top1 == (UNKNOWN_LABEL, 0.4)


def test_the_directory_metadata_is_the_spec_that_runs(tmp_path: Path) -> None:
    pytest.importorskip("onnxruntime")
    directory = colour_model_dir(tmp_path / "m")
    renamed = replace(SPEC, labels=("r", "g", "b", "k"), unknown_threshold=None)
    write_model_metadata(directory, renamed, base="hand-built", keep_imagenet=False)
    classifier = load_classifier(directory, backend="onnx")
    assert classifier.labels == ("r", "g", "b", "k")
    assert classifier.classify([solid((0, 0, 255))], 1)[0].top1[0] == "b"


def test_a_directory_without_metadata_is_refused(tmp_path: Path) -> None:
    mean_colour_model(tmp_path / MODEL_FILE, metadata=spec_to_metadata(SPEC))
    with pytest.raises(ClassifierError, match=r"has no model\.json metadata"):
        load_classifier(tmp_path)


def test_a_directory_without_its_network_is_refused(tmp_path: Path) -> None:
    write_model_metadata(tmp_path, SPEC, base="x", keep_imagenet=False)
    with pytest.raises(ClassifierError, match=r"has no network file model\.onnx"):
        read_model_dir(tmp_path)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("{not json", r"cannot read .*model\.json"),
        ("[1, 2]", "must hold a JSON object"),
        ('{"format": 7}', "format must be 1, got 7"),
        ('{"format": 1, "model": "../x.onnx"}', "model must be a file name"),
    ],
)
def test_malformed_metadata_names_the_file_and_the_problem(
    tmp_path: Path, text: str, match: str
) -> None:
    (tmp_path / METADATA_FILE).write_text(text)
    with pytest.raises(ClassifierError, match=match):
        read_model_dir(tmp_path)


def test_metadata_missing_its_labels_names_the_field(tmp_path: Path) -> None:
    directory = colour_model_dir(tmp_path / "m")
    data = json.loads((directory / METADATA_FILE).read_text())
    del data["labels"]
    (directory / METADATA_FILE).write_text(json.dumps(data))
    with pytest.raises(ClassifierError, match=r"malformed .*'labels'"):
        read_model_dir(directory)
