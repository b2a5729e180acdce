"""The OpenVINO adapter: precision, dynamic batch, devices; the real model against ONNX Runtime.

The hand-built graphs need only onnx and openvino; the real EfficientNet-Lite0 tests use the
session's validated export (torch builds it once) and ONNX Runtime as the f32 reference.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np
import pytest

onnx = pytest.importorskip("onnx")
pytest.importorskip("openvino")

from tests.adapters.classifiers.onnx_models import (  # noqa: E402
    colour_metadata,
    mean_colour_model,
)
from tests.conftest import SHARED_DATA  # noqa: E402
from tests.e2e.test_detect_cli import coffee_and_cat_scene  # noqa: E402

from lcfusion.adapters.classifiers import openvino_runtime  # noqa: E402
from lcfusion.adapters.classifiers.openvino_runtime import (  # noqa: E402
    AUTO_PRECISION,
    HOT_AFTER,
    SHAPE_CACHE,
    OpenVinoClassifier,
    cpu_has_native_bf16,
)
from lcfusion.app.pipeline import DetectionPipeline, PipelineConfig  # noqa: E402
from lcfusion.core.ports import Classifier  # noqa: E402
from lcfusion.errors import ClassifierError  # noqa: E402

if TYPE_CHECKING:
    from lcfusion.adapters.classifiers.onnx_runtime import OnnxClassifier

needs_bf16 = pytest.mark.skipif(
    not cpu_has_native_bf16(), reason="this CPU has no native bf16 (OpenVINO lists no BF16)"
)


def solid(rgb: tuple[int, int, int], height: int = 20, width: int = 30) -> np.ndarray:
    crop = np.empty((height, width, 3), dtype=np.uint8)
    crop[...] = rgb
    return crop


@pytest.fixture
def colour_model(tmp_path: Path) -> Path:
    return mean_colour_model(tmp_path / "colours.onnx", metadata=colour_metadata())


def test_it_implements_the_port_and_reports_backend_device_and_precision(
    colour_model: Path,
) -> None:
    classifier = OpenVinoClassifier(colour_model, precision="f32")
    assert isinstance(classifier, Classifier)
    assert (classifier.backend, classifier.device, classifier.precision) == (
        "openvino",
        "cpu",
        "f32",
    )
    assert (classifier.path, classifier.threads) == (colour_model, 2)


def test_every_batch_size_runs_and_only_recurring_sizes_get_their_own_model(
    colour_model: Path,
) -> None:
    classifier = OpenVinoClassifier(colour_model, precision="f32")
    colours = [(255, 0, 0), (0, 255, 0), (0, 0, 255)]
    names = ["red", "green", "blue"]
    sizes = (1, 3, 15, 64, 3, 1, 2, 4, 5, 6, 7, 1)
    for size in sizes:
        crops = [solid(colours[i % 3], 10 + i % 7, 12 + i % 5) for i in range(size)]
        labels = [p.top1[0] for p in classifier.classify(crops)]
        assert labels == [names[i % 3] for i in range(size)]
    assert classifier.forward_calls == len(sizes)
    classifier.wait_for_compilation()
    # Only batch size 1 came HOT_AFTER (3) times; the others ran on the dynamic-batch model.
    assert HOT_AFTER == 3
    assert classifier.compiled_batch_sizes == (1,)


def test_a_static_model_gives_the_dynamic_models_logits(colour_model: Path) -> None:
    classifier = OpenVinoClassifier(colour_model, precision="f32")
    batch = np.random.default_rng(0).uniform(-1.0, 1.0, (5, 3, 8, 8)).astype(np.float32)
    on_dynamic = [classifier.forward(batch) for _ in range(HOT_AFTER - 1)]
    classifier.wait_for_compilation()
    assert classifier.compiled_batch_sizes == ()
    # The HOT_AFTER-th call still runs on the dynamic model and starts the compilation.
    on_dynamic.append(classifier.forward(batch))
    classifier.wait_for_compilation()
    assert classifier.compiled_batch_sizes == (5,)
    on_static = classifier.forward(batch)
    np.testing.assert_allclose(on_dynamic[-1], on_dynamic[0], rtol=0, atol=0)
    np.testing.assert_allclose(on_static, on_dynamic[0], rtol=1e-5, atol=1e-6)


def test_at_most_shape_cache_static_models_are_kept_the_most_frequent_sizes(
    colour_model: Path,
) -> None:
    classifier = OpenVinoClassifier(colour_model, precision="f32")
    rng = np.random.default_rng(1)

    def run(size: int, times: int) -> None:
        batch = rng.uniform(-1.0, 1.0, (size, 3, 8, 8)).astype(np.float32)
        for _ in range(times):
            assert classifier.forward(batch).shape == (size, classifier.spec.n_classes)
        classifier.wait_for_compilation()

    for size in range(1, SHAPE_CACHE + 1):
        run(size, HOT_AFTER + size)  # size 1 is the least frequent of these
    assert classifier.compiled_batch_sizes == tuple(range(1, SHAPE_CACHE + 1))
    run(20, HOT_AFTER)  # as frequent as size 1: no room is made for it
    assert 20 not in classifier.compiled_batch_sizes
    run(20, 2)  # now more frequent than size 1, which gives way
    assert classifier.compiled_batch_sizes == (*range(2, SHAPE_CACHE + 1), 20)


def test_a_file_with_a_fixed_batch_size_runs_other_batch_sizes(tmp_path: Path) -> None:
    path = mean_colour_model(tmp_path / "batch1.onnx", metadata=colour_metadata(), batch=1)
    classifier = OpenVinoClassifier(path, precision="f32")
    crops = [solid((0, 0, 255)), solid((255, 0, 0)), solid((0, 255, 0))]
    assert [p.top1[0] for p in classifier.classify(crops)] == ["blue", "red", "green"]
    (red,) = classifier.classify([solid((255, 0, 0))], top_k=1)
    assert red.top1[1] == pytest.approx(math.e / (math.e + 2.0 + math.exp(1.0 / 3.0)), rel=1e-5)


@needs_bf16
def test_bf16_is_used_when_asked_and_auto_stays_f32(colour_model: Path) -> None:
    classifier = OpenVinoClassifier(colour_model, precision="bf16")
    assert classifier.precision == "bf16"
    assert classifier.classify([solid((0, 255, 0))])[0].top1[0] == "green"
    assert OpenVinoClassifier(colour_model).precision == AUTO_PRECISION == "f32"


def test_bf16_is_refused_on_a_cpu_without_it(
    colour_model: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(openvino_runtime, "cpu_has_native_bf16", lambda _core=None: False)
    assert OpenVinoClassifier(colour_model).precision == "f32"
    with pytest.raises(ClassifierError, match=r"precision 'bf16' needs a CPU with native bf16"):
        OpenVinoClassifier(colour_model, precision="bf16")


def test_bad_precision_device_and_threads_are_classifier_errors(colour_model: Path) -> None:
    with pytest.raises(ClassifierError, match=r"precision must be one of .* got 'fp16'"):
        OpenVinoClassifier(colour_model, precision="fp16")
    for device in ("cuda", "gpu", "tpu"):
        with pytest.raises(ClassifierError, match=rf"'auto' or 'cpu' .* got '{device}'"):
            OpenVinoClassifier(colour_model, device=device)
    with pytest.raises(ClassifierError, match=r"threads must be positive, got -1"):
        OpenVinoClassifier(colour_model, threads=-1)
    assert OpenVinoClassifier(colour_model, threads=1, device="auto").threads == 1


def test_a_file_that_is_not_an_image_classifier_is_refused(tmp_path: Path) -> None:
    path = mean_colour_model(tmp_path / "grey.onnx", metadata=colour_metadata(), channels=1)
    with pytest.raises(ClassifierError, match=r"grey.onnx must have one \(N, 3, H, W\) input"):
        OpenVinoClassifier(path)


# -- the real model ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def effnet_f32(effnet_onnx_path: Path) -> OpenVinoClassifier:
    """The session's validated EfficientNet-Lite0 export, compiled by OpenVINO in f32."""
    return OpenVinoClassifier(effnet_onnx_path, precision="f32")


@pytest.fixture(scope="module")
def effnet_bf16(effnet_onnx_path: Path) -> OpenVinoClassifier:
    """The same export compiled in bf16 (skips on a CPU without native bf16)."""
    if not cpu_has_native_bf16():
        pytest.skip("this CPU has no native bf16 (OpenVINO lists no BF16)")
    return OpenVinoClassifier(effnet_onnx_path, precision="bf16")


@pytest.fixture(scope="module")
def real_crops(photo_crops: list[np.ndarray]) -> list[np.ndarray]:
    """scikit-image's photos, and the ImageNet-class photos of ../shared/data where present."""
    paths = sorted((SHARED_DATA / "objects").glob("*.JPEG"))
    photos = [cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB) for path in paths]
    return [*photo_crops, *photos]


@pytest.mark.torch
# bf16 keeps 8 bits of mantissa: probabilities move by up to a few hundredths.
@pytest.mark.parametrize(("precision", "tolerance"), [("f32", 1e-4), ("bf16", 0.1)])
def test_top1_and_probabilities_match_onnx_runtime_on_real_photos(
    precision: str,
    tolerance: float,
    request: pytest.FixtureRequest,
    effnet_onnx: OnnxClassifier,
    real_crops: list[np.ndarray],
) -> None:
    classifier: OpenVinoClassifier = request.getfixturevalue(f"effnet_{precision}")
    assert classifier.precision == precision
    reference = effnet_onnx.probabilities(real_crops)
    probabilities = classifier.probabilities(real_crops)
    np.testing.assert_array_equal(probabilities.argmax(axis=1), reference.argmax(axis=1))
    assert float(np.abs(probabilities - reference).max()) < tolerance
    (espresso,) = classifier.classify([real_crops[0]], top_k=1)
    assert espresso.top1 == ("espresso", pytest.approx(0.957, abs=0.01))


@pytest.mark.torch
def test_a_crops_output_does_not_depend_on_its_batch(
    effnet_f32: OpenVinoClassifier, photo_crops: list[np.ndarray]
) -> None:
    crops = [photo_crops[i % len(photo_crops)] for i in range(64)]
    full = effnet_f32.probabilities(crops)
    for size in (1, 3, 15):
        np.testing.assert_allclose(effnet_f32.probabilities(crops[:size]), full[:size], atol=1e-5)


@pytest.mark.torch
def test_the_pipeline_finds_the_same_objects_in_f32_and_bf16(
    effnet_onnx: OnnxClassifier, effnet_f32: OpenVinoClassifier, effnet_bf16: OpenVinoClassifier
) -> None:
    scene = coffee_and_cat_scene()
    found = []
    for classifier in (effnet_onnx, effnet_f32, effnet_bf16):
        pipeline = DetectionPipeline(
            classifier, scene.camera, scene.extrinsic, PipelineConfig(selection="all")
        )
        result = pipeline.detect(scene.scan, scene.image)
        found.append([(d.label, d.box.as_xyxy()) for d in result.detections])
    reference, f32, bf16 = found
    assert f32 == reference
    assert reference[0][0] == "espresso"
    # bf16 keeps the labels here but may pick another of a cluster's boxes in the vote.
    assert [label for label, _ in bf16] == [label for label, _ in reference]


_EXIT_DURING_COMPILATION = """
import sys
from pathlib import Path

import numpy as np

from lcfusion.adapters.classifiers.openvino_runtime import HOT_AFTER, OpenVinoClassifier

classifier = OpenVinoClassifier(Path(sys.argv[1]), threads=1)
crop = np.zeros((64, 64, 3), dtype=np.uint8)
for _ in range(HOT_AFTER):  # the last call starts compiling a model for batches of two
    classifier.classify([crop, crop], top_k=1)
sys.exit(0)
"""


@pytest.mark.slow
def test_exiting_while_a_batch_size_compiles_is_a_clean_exit(effnet_onnx_path: Path) -> None:
    for _ in range(3):
        done = subprocess.run(
            [sys.executable, "-c", _EXIT_DURING_COMPILATION, str(effnet_onnx_path)],
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
        assert done.returncode == 0, done.stderr
        assert "terminate called" not in done.stderr
