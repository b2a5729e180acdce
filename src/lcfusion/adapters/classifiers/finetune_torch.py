"""Fine-tuning EfficientNet-Lite0 in torch: frozen features, a trained linear head, optionally
the last stages unfrozen, the export.

torch and timm are imported only here (and in :mod:`.torch_models`, :mod:`.export`).

* :class:`Lite0Features` — the frozen network's last feature map (1280 × 7 × 7) averaged
  over a 2 × 2 grid: 5120 features that keep where in the crop a pattern sits, which a
  printed marker's identity needs (global pooling alone misclassified clearly more
  held-out marker views). The feature network is exported once to ONNX (cached beside the
  model exports, checked against torch) and runs through ONNX Runtime.
* :func:`train_head` — a linear head on those features, full-batch Adam with weight decay.
  With ``base`` (the ImageNet head, kept frozen) the new classes are trained as extra outputs
  beside the 1000: their crops' cross-entropy over all 1000 + K outputs, plus, on
  ``negatives`` (photos of other things), the cross-entropy against the base model's own
  answer, which keeps the new outputs low where they do not belong.
* :func:`tune_last_blocks` — the last stages of a copy of the network
  (:data:`~.catalog.EFFICIENTNET_LITE0_STAGES`) trained with the head, starting from the head
  trained on frozen features; gives :class:`TunedFeatures`, the same grid features through
  the changed network (torch).
* :func:`export_finetuned` — the network with the head as one module, exported to ONNX and
  checked against torch by :func:`~.export.export_onnx`.
"""

from __future__ import annotations

import copy
import hashlib
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch
from numpy.typing import NDArray

from lcfusion.adapters.classifiers.catalog import (
    EFFICIENTNET_LITE0_STAGES,
    cache_dir,
    efficientnet_lite0_spec,
    efficientnet_lite0_weights_path,
)
from lcfusion.adapters.classifiers.export import ExportReport, check_crops, export_onnx
from lcfusion.adapters.classifiers.onnx_runtime import OnnxClassifier
from lcfusion.adapters.classifiers.torch_models import TorchClassifier, build_efficientnet_lite0
from lcfusion.adapters.formats.image import bundled_photo
from lcfusion.core.open_set import prototype_similarity
from lcfusion.core.preprocessing import Float32Array, ModelSpec, Preprocessing, preprocess_batch
from lcfusion.core.types import UInt8Image
from lcfusion.errors import ClassifierError

__all__ = [
    "FEATURE_DIM",
    "GridFeatureNetwork",
    "HeadWeights",
    "Lite0Features",
    "TunedFeatures",
    "export_finetuned",
    "negative_photos",
    "train_head",
    "tune_last_blocks",
]

#: Side of the grid the last feature map is averaged over.
GRID = 2
#: EfficientNet-Lite0's channels in its last feature map.
CHANNELS = 1280
#: Length of the features: channels × grid cells (channel-major: index c · GRID² + cell).
FEATURE_DIM = CHANNELS * GRID * GRID
#: Logit drop per unit of similarity below the gate (large: the gate is nearly a step).
GATE_SCALE = 1000.0
#: Largest |feature_torch − feature_onnx| accepted for the feature network's export.
FEATURE_TOLERANCE = 1e-3
_BATCH = 32
#: Adam's learning rate of the head while the last stages are fine-tuned.
TUNE_HEAD_LR = 1e-3
#: The unfrozen stages' learning rate as a fraction of the head's: they start trained.
BACKBONE_LR_RATIO = 0.1
#: Bytes of the frozen part's outputs kept in memory while the last stages are fine-tuned;
#: above it the frozen part runs again for every batch of every epoch (about 15–25 × slower
#: per epoch with one or two stages unfrozen).
ACTIVATION_BUDGET_BYTES = 1 << 30
#: scikit-image's bundled photos (no download) used as negatives for ``--keep-imagenet``.
_NEGATIVE_PHOTOS = (
    "astronaut",
    "coffee",
    "chelsea",
    "rocket",
    "cat",
    "camera",
    "coins",
    "page",
    "text",
    "moon",
    "horse",
    "clock",
    "immunohistochemistry",
    "hubble_deep_field",
    "retina",
    "brick",
    "grass",
    "gravel",
    "colorwheel",
    "logo",
)


def _start(index: int, size: int) -> int:
    return (index * size) // GRID


def _end(index: int, size: int) -> int:
    return -((-(index + 1) * size) // GRID)


def _grid_pool(maps: torch.Tensor) -> torch.Tensor:
    """(N, C · GRID²) means of (N, C, H, W) maps over a GRID × GRID grid, channel-major."""
    # adaptive_avg_pool2d(maps, GRID).flatten(1) written out with static windows (the
    # exporter cannot take it): cell i spans [floor(i·S/G), ceil((i+1)·S/G)), overlapping
    # when G does not divide the map's side S (7 → [0, 4) and [3, 7)).
    height, width = int(maps.shape[2]), int(maps.shape[3])
    cells = [
        maps[:, :, _start(i, height) : _end(i, height), _start(j, width) : _end(j, width)].mean(
            dim=(2, 3)
        )
        for i in range(GRID)
        for j in range(GRID)
    ]
    return torch.stack(cells, dim=2).flatten(1)


class _GridFeatures(torch.nn.Module):
    """The backbone's last feature map averaged over a GRID × GRID grid, flattened."""

    def __init__(self, backbone: Any) -> None:
        super().__init__()
        self.backbone = backbone

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return _grid_pool(self.backbone.forward_features(x))


class _Finetuned(torch.nn.Module):
    """Grid features then the head (with its gate, :class:`HeadWeights`): the network."""

    def __init__(self, backbone: Any, head: HeadWeights) -> None:
        super().__init__()
        self.features = _GridFeatures(backbone)
        n_out, dim = head.weight.shape
        self.head = torch.nn.Linear(dim, n_out)
        with torch.no_grad():
            self.head.weight.copy_(torch.from_numpy(head.weight))
            self.head.bias.copy_(torch.from_numpy(head.bias))
        self.gate = head.gate
        prototypes = head.prototypes if head.prototypes is not None else np.zeros((0, dim))
        self.prototypes = torch.nn.Buffer(torch.from_numpy(prototypes.astype(np.float32)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        features = self.features(x)
        logits: torch.Tensor = self.head(features)
        if self.gate is None:
            return logits
        prototypes = self.prototypes
        unit = features / features.norm(dim=1, keepdim=True).clamp_min(1e-12)
        similarity = (unit @ prototypes.T).max(dim=1).values
        drop = GATE_SCALE * torch.relu(self.gate - similarity)
        k = prototypes.shape[0]
        return torch.cat([logits[:, :-k], logits[:, -k:] - drop[:, None]], dim=1)


@dataclass(frozen=True, eq=False)
class HeadWeights:
    """A linear head, logits = features @ weight.T + bias, its last K outputs optionally gated.

    The gate (``--keep-imagenet``): the last ``len(prototypes)`` logits drop by
    ``GATE_SCALE · max(0, gate − s)``, s the features' largest cosine similarity to the
    prototypes (:func:`~lcfusion.core.open_set.prototype_similarity`), so a crop unlike
    every new class gets none of them.

    Attributes:
        weight: (C, D) float32.
        bias: (C,) float32.
        prototypes: (K, D) unit rows, or ``None`` (no gate).
        gate: the similarity gate, or ``None``.
    """

    weight: NDArray[np.float32]
    bias: NDArray[np.float32]
    prototypes: NDArray[np.float32] | None = None
    gate: float | None = None

    def logits(self, features: NDArray[np.float32]) -> NDArray[np.float64]:
        """(N, C) logits of (N, D) features."""
        out = np.asarray(features, np.float64) @ self.weight.T.astype(np.float64) + self.bias
        if self.prototypes is not None and self.gate is not None:
            similarity = prototype_similarity(features, self.prototypes)
            drop = GATE_SCALE * np.maximum(0.0, self.gate - similarity)
            out[:, -len(self.prototypes) :] -= drop[:, None]
        return out


def _feature_spec(spec: ModelSpec) -> ModelSpec:
    """The grid feature network's spec: one label per feature, the base model's preprocessing."""
    labels = tuple(f"f{i}" for i in range(FEATURE_DIM))
    return ModelSpec(f"{spec.name}-grid-features", labels, spec.preprocessing)


def _batched_features(
    images: Sequence[UInt8Image],
    preprocessing: Preprocessing,
    forward: Callable[[Float32Array], NDArray[np.floating]],
) -> NDArray[np.float32]:
    """(N, FEATURE_DIM) features of RGB uint8 crops, ``_BATCH`` crops per forward pass."""
    out = np.zeros((len(images), FEATURE_DIM), dtype=np.float32)
    for start in range(0, len(images), _BATCH):
        batch = preprocess_batch(images[start : start + _BATCH], preprocessing)
        out[start : start + len(batch)] = forward(batch)
    return out


def _classifier(backbone: Any, head: HeadWeights, spec: ModelSpec) -> TorchClassifier:
    """The grid features of ``backbone`` with ``head`` on top, as a torch classifier."""
    return TorchClassifier(_Finetuned(backbone, head), spec, device="cpu")


class GridFeatureNetwork(Protocol):
    """Grid features of crops, and the classifier those features and a head make."""

    def __call__(self, images: Sequence[UInt8Image]) -> NDArray[np.float32]:
        """(N, FEATURE_DIM) features of RGB uint8 crops."""
        ...

    def classifier(self, head: HeadWeights, spec: ModelSpec) -> TorchClassifier:
        """The network with ``head`` on top, as a torch classifier (for the export)."""
        ...


class Lite0Features:
    """EfficientNet-Lite0's frozen grid features, computed by ONNX Runtime on the CPU.

    Args:
        weights: the checkpoint (default: the packaged ImageNet weights).
        threads: ONNX Runtime's intra-op threads (default 2).

    Attributes:
        spec: the base model's spec (its preprocessing is the features').
        calls: forward passes run so far.
    """

    def __init__(self, weights: Path | None = None, threads: int | None = None) -> None:
        self._weights_path = weights if weights is not None else efficientnet_lite0_weights_path()
        # timm's EfficientNet (untyped): forward_features, classifier.
        self._module: Any = build_efficientnet_lite0(self._weights_path)
        self.spec = efficientnet_lite0_spec()
        self._threads = threads
        self._key = self._model_key()
        self._runner: OnnxClassifier | None = None
        self.calls = 0

    def _model_key(self) -> str:
        digest = hashlib.sha256(self._weights_path.read_bytes())
        digest.update(repr(sorted(self.spec.preprocessing.to_dict().items())).encode())
        return f"{self.spec.name}-grid{GRID}-{digest.hexdigest()[:16]}"

    @property
    def model_key(self) -> str:
        """Identifies these features: the checkpoint's bytes, the preprocessing, the grid."""
        return self._key

    @property
    def module(self) -> Any:
        """The torch network (timm's EfficientNet); :func:`tune_last_blocks` trains a copy."""
        return self._module

    def base_head(self) -> HeadWeights:
        """The ImageNet classifier layer, acting on grid features (1000 × 5120).

        Global average pooling is the mean of the grid cells, so each weight of the
        1280-input layer is spread evenly over its channel's cells: the same logits.
        """
        layer = self._module.classifier
        weight = layer.weight.detach().numpy().astype(np.float32)
        return HeadWeights(
            weight=(np.repeat(weight, GRID * GRID, axis=1) / (GRID * GRID)).astype(np.float32),
            bias=layer.bias.detach().numpy().astype(np.float32),
        )

    def _feature_network(self) -> OnnxClassifier:
        """The ONNX feature network, exported into the cache and checked on first use."""
        if self._runner is not None:
            return self._runner
        path = cache_dir() / f"{self._key}.onnx"
        spec = _feature_spec(self.spec)
        network = TorchClassifier(_GridFeatures(self._module), spec, device="cpu")
        if not path.is_file():
            export_onnx(network, path, check=False)
            batch = preprocess_batch(check_crops(), spec.preprocessing)
            runner = OnnxClassifier(path, device="cpu", threads=self._threads)
            diff = float(np.max(np.abs(network.forward(batch) - runner.forward(batch))))
            if diff > FEATURE_TOLERANCE:
                path.unlink(missing_ok=True)
                raise ClassifierError(
                    f"the ONNX feature network disagrees with torch: max |Δ| = {diff:.3g} "
                    f"(tolerance {FEATURE_TOLERANCE:g})"
                )
        self._runner = OnnxClassifier(path, device="cpu", threads=self._threads)
        return self._runner

    def __call__(self, images: Sequence[UInt8Image]) -> NDArray[np.float32]:
        """(N, 5120) features of RGB uint8 crops, ``_BATCH`` crops per forward pass."""
        runner = self._feature_network()
        self.calls += math.ceil(len(images) / _BATCH)
        return _batched_features(images, self.spec.preprocessing, runner.forward)

    def classifier(self, head: HeadWeights, spec: ModelSpec) -> TorchClassifier:
        """The grid features with ``head`` on top, as a torch classifier."""
        return _classifier(self._module, head, spec)


class TunedFeatures:
    """Grid features of EfficientNet-Lite0 with its last stages fine-tuned, computed by torch
    on the CPU (made by :func:`tune_last_blocks`).

    Attributes:
        spec: the base model's spec (its preprocessing is the features').
        unfrozen: the fine-tuned stages' names in timm's network, in forward order
            (``("blocks.6", "conv_head")`` for two).
    """

    def __init__(self, module: Any, spec: ModelSpec, unfrozen: tuple[str, ...]) -> None:
        self._module = module
        self.spec = spec
        self.unfrozen = unfrozen
        self._network = TorchClassifier(_GridFeatures(module), _feature_spec(spec), device="cpu")

    @property
    def module(self) -> Any:
        """The fine-tuned torch network (timm's EfficientNet)."""
        return self._module

    def __call__(self, images: Sequence[UInt8Image]) -> NDArray[np.float32]:
        """(N, 5120) features of RGB uint8 crops, ``_BATCH`` crops per forward pass."""
        return _batched_features(images, self.spec.preprocessing, self._network.forward)

    def classifier(self, head: HeadWeights, spec: ModelSpec) -> TorchClassifier:
        """The fine-tuned grid features with ``head`` on top, as a torch classifier."""
        return _classifier(self._module, head, spec)


def train_head(
    features: NDArray[np.float32],
    labels: NDArray[np.int64],
    n_classes: int,
    epochs: int,
    seed: int = 0,
    base: HeadWeights | None = None,
    negatives: NDArray[np.float32] | None = None,
    learning_rate: float = 0.01,
    weight_decay: float = 1e-4,
) -> HeadWeights:
    """Train a linear head on frozen features (one full-batch Adam step per epoch).

    Args:
        features: (N, D) training features.
        labels: (N,) class indices in [0, n_classes).
        n_classes: number of new classes K.
        epochs: optimisation steps (≥ 1).
        seed: initialises the new weights.
        base: a frozen head whose outputs come first (C0 of them): the result then has
            C0 + K outputs and ``labels`` index the new ones after them.
        negatives: (M, D) features of other things, used only with ``base``: trained to
            keep the base head's answer (its softmax as the target).
        learning_rate, weight_decay: Adam's settings for the new weights.
    """
    if epochs < 1:
        raise ClassifierError(f"--epochs must be >= 1, got {epochs}")
    generator = torch.Generator().manual_seed(seed)
    x = torch.from_numpy(np.ascontiguousarray(features, dtype=np.float32))
    dim = x.shape[1]
    weight = torch.nn.Parameter(torch.randn(n_classes, dim, generator=generator) * 0.01)
    bias = torch.nn.Parameter(torch.zeros(n_classes))
    optimiser = torch.optim.Adam([weight, bias], lr=learning_rate, weight_decay=weight_decay)
    y = torch.from_numpy(np.asarray(labels, dtype=np.int64))
    # The frozen base outputs are constants, so only their log-sum-exp enters each step:
    # log Σ_all exp = logaddexp(lse_base, lse_new). A positive's cross-entropy over all
    # 1000 + K outputs is lse_all − new[y]; a negative's against the base softmax (zero on
    # the new outputs) is lse_all − Σ p_base · base, whose second term is constant.
    lse_x = lse_neg = neg = None
    if base is not None:
        base_w, base_b = torch.from_numpy(base.weight), torch.from_numpy(base.bias)
        lse_x = torch.logsumexp(x @ base_w.T + base_b, dim=1)
        if negatives is not None and len(negatives):
            neg = torch.from_numpy(np.ascontiguousarray(negatives, dtype=np.float32))
            lse_neg = torch.logsumexp(neg @ base_w.T + base_b, dim=1)

    for _ in range(epochs):
        optimiser.zero_grad()
        new_x = x @ weight.T + bias
        if lse_x is None:
            loss = torch.nn.functional.cross_entropy(new_x, y)
        else:
            lse_all = torch.logaddexp(lse_x, torch.logsumexp(new_x, dim=1))
            loss = (lse_all - new_x.gather(1, y[:, None])[:, 0]).mean()
            if neg is not None and lse_neg is not None:
                new_neg = torch.logsumexp(neg @ weight.T + bias, dim=1)
                loss = loss + torch.logaddexp(lse_neg, new_neg).mean()
        loss.backward()  # type: ignore[no-untyped-call]
        optimiser.step()
    new_w = weight.detach().numpy().astype(np.float32)
    new_b = bias.detach().numpy().astype(np.float32)
    if base is None:
        return HeadWeights(new_w, new_b)
    return HeadWeights(
        np.concatenate([base.weight, new_w]).astype(np.float32),
        np.concatenate([base.bias, new_b]).astype(np.float32),
    )


def _stages(module: Any) -> list[tuple[str, torch.nn.Module]]:
    """The stages ``blocks`` of :func:`tune_last_blocks` counts, in forward order, by name:
    timm's seven ``blocks`` stages, then the final 1 × 1 convolution with its BatchNorm."""
    stages: list[tuple[str, torch.nn.Module]] = [
        (f"blocks.{i}", stage) for i, stage in enumerate(module.blocks)
    ]
    stages.append(("conv_head", torch.nn.Sequential(module.conv_head, module.bn2)))
    if len(stages) != EFFICIENTNET_LITE0_STAGES:
        raise ClassifierError(
            f"the network has {len(stages)} stages, EfficientNet-Lite0 has "
            f"{EFFICIENTNET_LITE0_STAGES}"
        )
    return stages


def tune_last_blocks(
    features: Lite0Features,
    crops: Callable[[Sequence[int]], Sequence[UInt8Image]],
    labels: NDArray[np.int64],
    head: HeadWeights,
    blocks: int,
    epochs: int,
    seed: int = 0,
    learning_rate: float = TUNE_HEAD_LR,
    weight_decay: float = 1e-4,
    activation_budget_bytes: int = ACTIVATION_BUDGET_BYTES,
) -> tuple[TunedFeatures, HeadWeights]:
    """Fine-tune the last ``blocks`` stages of a copy of the network together with ``head``.

    The stages are counted from the end (:func:`_stages`: 1 = ``conv_head``, 2 = also
    ``blocks.6`` …, 8 = everything after the stem); ``features``' own network stays as it
    was. ``head`` is the head trained on the frozen features (:func:`train_head`, without a
    gate): starting from a random head, its large first gradients would undo the pretrained
    stages. Each epoch is one pass over the N crops in shuffled batches of ``_BATCH``:
    cross-entropy of the head's logits on the grid features, Adam with the head at
    ``learning_rate`` (and ``weight_decay``), the stages at ``BACKBONE_LR_RATIO`` of it
    (no decay: they start from trained weights). BatchNorm stays in eval mode: its running
    statistics stay ImageNet's rather than being re-estimated from batches of a few crops;
    its scale and shift are trained with their stage. The frozen part's output for each crop
    is computed once (no gradient) and kept in memory when all of them fit
    ``activation_budget_bytes``, else computed again for every batch.

    Args:
        crops: ``crops(rows)`` gives the RGB uint8 training crops at those indices.
        labels: (N,) class indices into ``head``'s K outputs.
        epochs: passes over the crops (≥ 1).
        seed: the batches' order.

    Returns:
        The fine-tuned features and head.

    Raises:
        ClassifierError: ``blocks`` outside 1…8 or ``epochs`` below 1.
    """
    if not 1 <= blocks <= EFFICIENTNET_LITE0_STAGES:
        raise ClassifierError(
            f"--unfreeze-blocks must be in 1…{EFFICIENTNET_LITE0_STAGES} here, got {blocks}"
        )
    if epochs < 1:
        raise ClassifierError(f"--unfreeze-epochs must be >= 1, got {epochs}")
    module = copy.deepcopy(features.module)
    module.eval()
    stages = _stages(module)
    cut = len(stages) - blocks
    frozen = torch.nn.Sequential(module.conv_stem, module.bn1, *(s for _, s in stages[:cut]))
    tuned = torch.nn.Sequential(*(s for _, s in stages[cut:]))
    module.requires_grad_(False)
    tuned.requires_grad_(True)
    preprocessing = features.spec.preprocessing

    def frozen_output(rows: Sequence[int]) -> torch.Tensor:
        with torch.no_grad():
            out: torch.Tensor = frozen(
                torch.from_numpy(preprocess_batch(crops(rows), preprocessing))
            )
        return out

    count = len(labels)
    with torch.no_grad():
        size = preprocessing.input_size
        shape = frozen(torch.zeros((1, 3, size, size))).shape[1:]
    kept: torch.Tensor | None = None
    if count * math.prod(shape) * 4 <= activation_budget_bytes:  # float32
        kept = torch.empty((count, *shape))
        for start in range(0, count, _BATCH):
            stop = min(start + _BATCH, count)
            kept[start:stop] = frozen_output(range(start, stop))

    weight = torch.nn.Parameter(torch.from_numpy(head.weight.copy()))
    bias = torch.nn.Parameter(torch.from_numpy(head.bias.copy()))
    optimiser = torch.optim.Adam(
        [
            {"params": [weight, bias], "lr": learning_rate, "weight_decay": weight_decay},
            {
                "params": list(tuned.parameters()),
                "lr": learning_rate * BACKBONE_LR_RATIO,
                "weight_decay": 0.0,
            },
        ]
    )
    generator = torch.Generator().manual_seed(seed)
    y = torch.from_numpy(np.asarray(labels, dtype=np.int64))
    for _ in range(epochs):
        order = torch.randperm(count, generator=generator)
        for start in range(0, count, _BATCH):
            batch = order[start : start + _BATCH]
            x = kept[batch] if kept is not None else frozen_output(batch.tolist())
            logits = _grid_pool(tuned(x)) @ weight.T + bias
            loss = torch.nn.functional.cross_entropy(logits, y[batch])
            optimiser.zero_grad()
            loss.backward()  # type: ignore[no-untyped-call]
            optimiser.step()
    module.requires_grad_(False)
    names = tuple(name for name, _ in stages[cut:])
    tuned_head = HeadWeights(
        weight.detach().numpy().astype(np.float32), bias.detach().numpy().astype(np.float32)
    )
    return TunedFeatures(module, features.spec, names), tuned_head


def negative_photos() -> list[UInt8Image]:
    """Photos of everyday things (scikit-image's bundled ones), RGB: negatives for
    ``--keep-imagenet``."""
    return [bundled_photo(name) for name in _NEGATIVE_PHOTOS]


def export_finetuned(
    features: GridFeatureNetwork,
    head: HeadWeights,
    spec: ModelSpec,
    out: Path,
    crops: Sequence[UInt8Image],
) -> ExportReport:
    """Export the network with ``head`` to ``out`` and check ONNX Runtime against torch on
    ``crops`` plus the default check batch (the file is removed when they disagree).

    Raises:
        ClassifierError: the export fails or disagrees with torch.
    """
    classifier = features.classifier(head, spec)
    report = export_onnx(classifier, out, check=True, crops=[*crops, *check_crops()])
    if not report.passed:
        out.unlink(missing_ok=True)
        raise ClassifierError(
            f"the ONNX export of {spec.name} disagrees with torch: max |Δp| = "
            f"{report.max_abs_prob_diff:.3g} (tolerance {report.tolerance:.1g}), "
            f"top-1 equal: {report.top1_agree}"
        )
    return report
