"""The torch adapter: real offline EfficientNet-Lite0, ResNet18 from a local state dict, errors."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

torch = pytest.importorskip("torch")
torchvision = pytest.importorskip("torchvision")

from lcfusion.adapters.classifiers.catalog import (  # noqa: E402
    efficientnet_lite0_weights_path,
    imagenet_labels,
    resnet18_cache_path,
)
from lcfusion.adapters.classifiers.torch_models import (  # noqa: E402
    TorchClassifier,
    build_efficientnet_lite0,
    build_resnet18,
    load_state_dict_file,
    load_torch_classifier,
    resolve_device,
)
from lcfusion.core.ports import Classifier  # noqa: E402
from lcfusion.core.preprocessing import Preprocessing, ResizePolicy  # noqa: E402
from lcfusion.errors import ClassifierError  # noqa: E402

pytestmark = pytest.mark.torch

CAT_CLASSES = {"tabby", "tiger cat", "Persian cat", "Siamese cat", "Egyptian cat"}


@pytest.fixture(scope="module")
def resnet18_random_weights(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A torchvision resnet18 state dict with random weights, saved like a user's file."""
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("weights") / "resnet18-random.pth"
    torch.save(torchvision.models.resnet18(weights=None).state_dict(), path)
    return path


@pytest.fixture(scope="module")
def resnet18(resnet18_random_weights: Path) -> TorchClassifier:
    return load_torch_classifier("resnet18", resnet18_random_weights, device="cpu")


def test_packaged_label_set_is_torchvisions_imagenet_categories() -> None:
    categories = torchvision.models.ResNet18_Weights.IMAGENET1K_V1.meta["categories"]
    assert imagenet_labels() == tuple(categories)
    assert len(imagenet_labels()) == 1000


def test_efficientnet_lite0_recognises_an_espresso(
    effnet_torch: TorchClassifier, photo_crops: list[np.ndarray]
) -> None:
    (prediction,) = effnet_torch.classify([photo_crops[0]])
    label, probability = prediction.top1
    assert label == "espresso"
    assert probability == pytest.approx(0.957, abs=0.01)


def test_efficientnet_lite0_recognises_a_cat(
    effnet_torch: TorchClassifier, photo_crops: list[np.ndarray]
) -> None:
    (prediction,) = effnet_torch.classify([photo_crops[1]], top_k=3)
    assert prediction.top1[0] in CAT_CLASSES
    assert len(prediction.top_k) == 3
    assert sum(p for label, p in prediction.top_k if label in CAT_CLASSES) > 0.7


def test_efficientnet_lite0_implements_the_classifier_port(
    effnet_torch: TorchClassifier,
) -> None:
    assert isinstance(effnet_torch, Classifier)
    assert effnet_torch.name == "efficientnet_lite0"
    pre = effnet_torch.spec.preprocessing
    assert (pre.mean, pre.std, pre.input_size) == ((0.5,) * 3, (0.5,) * 3, 224)
    assert pre.resize is ResizePolicy.SHORT_SIDE_CENTER_CROP


def test_packaged_checkpoint_maps_all_296_tensors_in_order() -> None:
    checkpoint = load_state_dict_file(efficientnet_lite0_weights_path())
    assert len(checkpoint) == 296
    model = build_efficientnet_lite0()
    state = model.state_dict()
    for (src, tensor), (dst, loaded) in zip(checkpoint.items(), state.items(), strict=True):
        assert torch.equal(tensor, loaded), (src, dst)


def test_efficientnet_checkpoint_with_a_reshaped_tensor_names_file_and_tensor(
    tmp_path: Path,
) -> None:
    checkpoint = load_state_dict_file(efficientnet_lite0_weights_path())
    checkpoint["_fc.weight"] = torch.zeros(10, 1280)
    path = tmp_path / "bad-lite0.pth"
    torch.save(checkpoint, path)
    with pytest.raises(
        ClassifierError,
        match=r"bad-lite0.pth: tensor 294 '_fc.weight' has shape \(10, 1280\).*"
        r"'classifier.weight' needs \(1000, 1280\)",
    ):
        build_efficientnet_lite0(path)


def test_efficientnet_checkpoint_missing_a_tensor_is_rejected(tmp_path: Path) -> None:
    checkpoint = load_state_dict_file(efficientnet_lite0_weights_path())
    del checkpoint["_fc.bias"]
    path = tmp_path / "short.pth"
    torch.save(checkpoint, path)
    with pytest.raises(ClassifierError, match=r"short.pth has 295 tensors.*needs 296"):
        build_efficientnet_lite0(path)


def test_resnet18_loads_a_local_state_dict_with_the_thesis_preprocessing(
    resnet18: TorchClassifier, resnet18_random_weights: Path
) -> None:
    expected = torch.load(resnet18_random_weights, weights_only=True)
    for key, value in resnet18.module.state_dict().items():
        assert torch.equal(value, expected[key]), key
    assert resnet18.spec.preprocessing == Preprocessing.thesis()
    assert resnet18.spec.preprocessing.resize is ResizePolicy.STRETCH
    assert resnet18.spec.preprocessing.input_size == 256


def test_resnet18_classifies_a_batch_in_one_forward_pass_as_each_crop_alone(
    resnet18: TorchClassifier, photo_crops: list[np.ndarray]
) -> None:
    calls: list[tuple[int, ...]] = []
    handle = resnet18.module.register_forward_hook(
        lambda _m, inputs, _out: calls.append(tuple(inputs[0].shape))
    )
    crops = photo_crops[1:]
    try:
        batched = resnet18.probabilities(crops)
        assert calls == [(3, 3, 256, 256)]
        alone = np.vstack([resnet18.probabilities([crop]) for crop in crops[:2]])
    finally:
        handle.remove()
    np.testing.assert_allclose(batched[:2], alone, atol=1e-5)
    assert [len(p.top_k) for p in resnet18.classify(crops, top_k=2)] == [2, 2, 2]


def test_resnet18_input_is_each_crop_stretched_to_256_and_imagenet_normalised(
    resnet18: TorchClassifier, photo_crops: list[np.ndarray]
) -> None:
    from torchvision.transforms.functional import normalize

    crop = photo_crops[0]  # 400×600: shrinks on both axes, so area resampling
    resized = cv2.resize(crop, (256, 256), interpolation=cv2.INTER_AREA)
    tensor = torch.from_numpy(resized).permute(2, 0, 1).float().div(255.0)
    tensor = normalize(tensor, [0.485, 0.456, 0.406], [0.229, 0.224, 0.225])
    with torch.inference_mode():
        expected = resnet18.module(tensor[None]).softmax(dim=1).numpy()
    np.testing.assert_allclose(resnet18.probabilities([crop]), expected, atol=1e-5)


def test_resnet18_accepts_the_standard_policy_instead(resnet18_random_weights: Path) -> None:
    classifier = load_torch_classifier(
        "resnet18", resnet18_random_weights, device="cpu", preprocessing=Preprocessing.imagenet()
    )
    assert classifier.spec.preprocessing.input_size == 224
    assert classifier.probabilities([np.zeros((50, 80, 3), np.uint8)]).shape == (1, 1000)


def test_resnet18_with_another_head_names_the_mismatching_key(tmp_path: Path) -> None:
    path = tmp_path / "resnet18-10-classes.pth"
    torch.save(torchvision.models.resnet18(weights=None, num_classes=10).state_dict(), path)
    with pytest.raises(
        ClassifierError,
        match=r"resnet18-10-classes.pth: 'fc.weight' has shape \(10, 512\), "
        r"resnet18 needs \(1000, 512\)",
    ):
        build_resnet18(path)


def test_resnet18_with_foreign_keys_lists_missing_and_unexpected(tmp_path: Path) -> None:
    path = tmp_path / "other.pth"
    state = torchvision.models.resnet18(weights=None).state_dict()
    state["extra.weight"] = state.pop("fc.bias")
    torch.save(state, path)
    with pytest.raises(
        ClassifierError, match=r"missing keys \['fc.bias'\], unexpected keys \['extra.weight'\]"
    ):
        build_resnet18(path)


def test_corrupt_weights_file_is_a_classifier_error_naming_it(tmp_path: Path) -> None:
    path = tmp_path / "corrupt.pth"
    path.write_bytes(b"this is not a torch checkpoint")
    with pytest.raises(ClassifierError, match=r"cannot read weights file .*corrupt.pth"):
        load_torch_classifier("resnet18", path, device="cpu")


def test_pickled_objects_are_refused_because_only_weights_are_loaded(tmp_path: Path) -> None:
    path = tmp_path / "pickled.pth"
    torch.save({"model": Path("/etc/passwd")}, path)
    with pytest.raises(ClassifierError, match=r"cannot read weights file .*pickled.pth"):
        load_state_dict_file(path)


def test_a_file_without_a_state_dict_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / "list.pth"
    torch.save([torch.zeros(2)], path)
    with pytest.raises(ClassifierError, match=r"list.pth does not hold a state dict.*list"):
        load_state_dict_file(path)


def test_missing_weights_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(ClassifierError, match=r"weights file .*nowhere.pth does not exist"):
        load_torch_classifier("efficientnet_lite0", tmp_path / "nowhere.pth", device="cpu")


def test_resnet18_without_cached_weights_says_where_and_does_not_download(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("TORCH_HOME", str(tmp_path))
    with pytest.raises(ClassifierError, match=r"no ResNet18 weights: .*resnet18-f37072fd.pth"):
        build_resnet18()
    assert not any(tmp_path.rglob("*.pth"))


def test_resnet18_cache_path_agrees_with_torch_hub(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("TORCH_HOME", str(tmp_path / "th"))
    assert resnet18_cache_path().parent == Path(torch.hub.get_dir()) / "checkpoints"
    monkeypatch.delenv("TORCH_HOME")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert resnet18_cache_path().parent == Path(torch.hub.get_dir()) / "checkpoints"


def test_resnet18_uses_torchvisions_cache_when_no_file_is_given(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, resnet18_random_weights: Path
) -> None:
    monkeypatch.setenv("TORCH_HOME", str(tmp_path))
    cached = resnet18_cache_path()
    cached.parent.mkdir(parents=True)
    cached.write_bytes(resnet18_random_weights.read_bytes())
    model = build_resnet18()
    expected = torch.load(resnet18_random_weights, weights_only=True)
    assert torch.equal(model.state_dict()["fc.bias"], expected["fc.bias"])


def test_device_names_are_checked() -> None:
    assert resolve_device("cpu") == "cpu"
    assert resolve_device("auto") == ("cuda" if torch.cuda.is_available() else "cpu")
    with pytest.raises(ClassifierError, match=r"got 'tpu'"):
        resolve_device("tpu")
    if not torch.cuda.is_available():
        with pytest.raises(ClassifierError, match=r"torch sees no CUDA GPU"):
            resolve_device("cuda")


def test_unknown_model_name_lists_the_known_ones() -> None:
    with pytest.raises(ClassifierError, match=r"unknown model 'vgg16'.*efficientnet_lite0"):
        load_torch_classifier("vgg16")


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA GPU")
def test_cuda_and_cpu_agree(effnet_torch: TorchClassifier, photo_crops: list[np.ndarray]) -> None:
    gpu = TorchClassifier(build_efficientnet_lite0(), effnet_torch.spec, device="cuda")
    assert gpu.device == "cuda"
    np.testing.assert_allclose(
        gpu.probabilities(photo_crops), effnet_torch.probabilities(photo_crops), atol=1e-3
    )


def test_thread_count_must_be_positive(resnet18: TorchClassifier) -> None:
    with pytest.raises(ClassifierError, match=r"threads must be positive, got 0"):
        TorchClassifier(resnet18.module, resnet18.spec, device="cpu", threads=0)
