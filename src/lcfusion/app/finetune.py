"""Teach the classifier new objects: an image folder in, a model directory out.

What ``lcfusion finetune DATA_DIR --out MODEL_DIR`` does, reachable from Python::

    result = finetune(Path("crops-sorted"), Path("models/dock"), finetune_tools)
    print(result.val_accuracy, result.unknown_threshold)
    classifier = build_classifier(ModelConfig(name="models/dock"))

``DATA_DIR`` holds one folder per class (the folder's name is the label) of image files;
other files (a harvest's JSON sidecars) are ignored. The steps:

1. a stratified split: ``val_fraction`` of each class's images held out (at least one, and
   at least one left to train on) — :func:`~lcfusion.core.classification_split.stratified_split`;
2. EfficientNet-Lite0's frozen features (its last feature map averaged over a 2 × 2 grid)
   of each training image and of ``augmentations`` augmented copies of it (partial crop,
   scale, rotation, blur, light — :mod:`lcfusion.core.augmentation`), and of each
   validation image as it is; features are cached on disk keyed by the pixels and the
   augmentation (:mod:`~lcfusion.adapters.classifiers.feature_cache`, under
   ``$LCFUSION_CACHE/features``);
3. a linear head trained on them (:mod:`~lcfusion.adapters.classifiers.finetune_torch`);
   with ``keep_imagenet`` the new classes are outputs beside the 1000 ImageNet ones, whose
   head stays as it was; with ``unfreeze_blocks`` N > 0 the network's last N stages are then
   fine-tuned with that head on the same augmented crops
   (:func:`~lcfusion.adapters.classifiers.finetune_torch.tune_last_blocks`), and the
   validation features come from the changed network;
4. the open-set threshold chosen on the validation split
   (:func:`~lcfusion.core.open_set.choose_unknown_threshold`; not with ``keep_imagenet``,
   where the ImageNet classes answer for everything else);
5. the network and head exported to ``MODEL_DIR/model.onnx``, checked against torch on
   validation crops and the standard check batch (a disagreement keeps no model), then
   ``report.json``, ``report.md``, ``confusion.png``, ``precision_recall.png`` and, last,
   ``model.json`` (:mod:`~lcfusion.adapters.classifiers.model_dir`).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import NDArray

from lcfusion.adapters.classifiers.catalog import EFFICIENTNET_LITE0_STAGES, imagenet_labels
from lcfusion.adapters.classifiers.feature_cache import image_digest
from lcfusion.adapters.classifiers.model_dir import (
    METADATA_FILE,
    MODEL_FILE,
    write_model_metadata,
)
from lcfusion.adapters.formats.image import load_image_rgb
from lcfusion.app.classify_images import folder_images
from lcfusion.core.augmentation import IDENTITY, Augmentation, augment, sample_augmentation
from lcfusion.core.classification_metrics import ClassificationScores, score_classification
from lcfusion.core.classification_split import stratified_split
from lcfusion.core.open_set import (
    DEFAULT_REJECT_FRACTION,
    choose_novelty_gate,
    choose_unknown_threshold,
    class_prototypes,
    open_set_predictions,
    prototype_similarity,
)
from lcfusion.core.preprocessing import ModelSpec, softmax
from lcfusion.core.types import UInt8Image
from lcfusion.errors import ConfigError, DatasetError

if TYPE_CHECKING:
    from lcfusion.adapters.classifiers.feature_cache import FeatureCache
    from lcfusion.adapters.classifiers.finetune_torch import GridFeatureNetwork, Lite0Features

__all__ = [
    "FinetuneResult",
    "FinetuneSettings",
    "FinetuneTools",
    "ImageFolder",
    "finetune",
    "read_image_folder",
]

#: The report files written into the model directory.
REPORT_JSON, REPORT_MD = "report.json", "report.md"
CONFUSION_PNG, PRECISION_RECALL_PNG = "confusion.png", "precision_recall.png"
#: Augmented copies of each negative photo (``keep_imagenet``).
_NEGATIVE_COPIES = 16
#: Validation crops added to the export check.
_CHECK_CROPS = 8


class FinetuneTools(NamedTuple):
    """The adapters :func:`finetune` receives: the frozen feature network and its cache."""

    features: Lite0Features
    cache: FeatureCache


@dataclass(frozen=True)
class FinetuneSettings:
    """How :func:`finetune` trains.

    Attributes:
        epochs: full-batch optimisation steps of the head (≥ 1).
        val_fraction: share of each class held out for validation, in (0, 1).
        keep_imagenet: keep the 1000 ImageNet classes beside the new ones.
        augmentations: augmented copies of each training image (≥ 0).
        seed: the split, the augmentations and the head's initial weights.
        reject_fraction: share of correct validation answers the open-set threshold may
            turn into ``unknown``.
        cache: the feature cache's folder (default ``$LCFUSION_CACHE/features``).
        unfreeze_blocks: EfficientNet-Lite0's stages fine-tuned after the head, counted
            from the network's end (0 … ``EFFICIENTNET_LITE0_STAGES`` = 8): 0 keeps the
            backbone frozen, 1 the final 1 × 1 convolution (``conv_head``), 2 also the last
            MBConv stage (``blocks.6``) …, 8 everything after the stem. Not with
            ``keep_imagenet``.
        unfreeze_epochs: passes over the augmented training crops while those stages are
            fine-tuned (≥ 1; used only with ``unfreeze_blocks`` > 0).
    """

    epochs: int = 1000
    val_fraction: float = 0.2
    keep_imagenet: bool = False
    augmentations: int = 4
    seed: int = 0
    reject_fraction: float = DEFAULT_REJECT_FRACTION
    cache: Path | None = None
    unfreeze_blocks: int = 0
    unfreeze_epochs: int = 5


@dataclass(frozen=True)
class ImageFolder:
    """A training set in the image-folder layout.

    Attributes:
        root: the folder.
        classes: the class folders' names, sorted (the labels).
        files: every image, class by class, each class's sorted by name.
        labels: each file's index into ``classes``.
    """

    root: Path
    classes: tuple[str, ...]
    files: tuple[Path, ...]
    labels: tuple[int, ...]


@dataclass(frozen=True, eq=False)
class FinetuneResult:
    """What :func:`finetune` made.

    Attributes:
        classes: the new classes, in output order (after ImageNet's with ``keep_imagenet``).
        val_accuracy: top-1 accuracy on the validation split, closed set (the argmax over
            the model's classes).
        open_set_accuracy: the same with the open-set rule (``unknown`` counts as wrong).
        train_images, val_images: images on each side of the split (before augmentation).
        seconds: wall time of the whole run.
        model_dir: the model directory written.
        unknown_threshold: the open-set threshold, or ``None`` (``keep_imagenet``).
        novelty_gate: with ``keep_imagenet``, the prototype similarity below which a crop
            gets none of the new classes (:func:`~lcfusion.core.open_set.choose_novelty_gate`),
            else ``None``.
        scores: per-class precision/recall and the confusion of the open-set answers.
        export_max_abs_prob_diff: the export check's largest |p_torch − p_onnx|.
        cache_hits, cache_misses: feature-cache lookups answered from disk / computed.
        unfrozen: the fine-tuned stages' names (``("blocks.6", "conv_head")``), in forward
            order; empty with a frozen backbone.
    """

    classes: tuple[str, ...]
    val_accuracy: float
    open_set_accuracy: float
    train_images: int
    val_images: int
    seconds: float
    model_dir: Path
    unknown_threshold: float | None
    novelty_gate: float | None
    scores: ClassificationScores
    export_max_abs_prob_diff: float
    cache_hits: int
    cache_misses: int
    unfrozen: tuple[str, ...] = ()

    def summary(self) -> dict[str, object]:
        """The CLI's JSON line: classes, val_accuracy, train/val images, seconds, model."""
        return {
            "classes": list(self.classes),
            "val_accuracy": self.val_accuracy,
            "train_images": self.train_images,
            "val_images": self.val_images,
            "seconds": round(self.seconds, 3),
            "model": str(self.model_dir),
        }


def read_image_folder(root: Path, min_classes: int = 2) -> ImageFolder:
    """The classes and images of ``root`` (one sub-folder of images per class).

    Raises:
        DatasetError: ``root`` is not a folder, holds fewer than ``min_classes`` class
            folders, or a class folder holds fewer than two images (one to train on, one to
            validate with); the message names the folder.
    """
    if not root.is_dir():
        raise DatasetError(f"training folder {root} does not exist or is not a folder")
    class_dirs = sorted((p for p in root.iterdir() if p.is_dir()), key=lambda p: p.name)
    if not class_dirs:
        loose = folder_images(root)
        hint = f" (it holds {len(loose)} loose images: sort them into them)" if loose else ""
        raise DatasetError(f"training folder {root} has no class folders{hint}")
    if len(class_dirs) < min_classes:
        raise DatasetError(
            f"training folder {root} has {len(class_dirs)} class folder(s) "
            f"({', '.join(p.name for p in class_dirs)}); at least {min_classes} are needed "
            "(or --keep-imagenet, which keeps the ImageNet classes beside one new class)"
        )
    files: list[Path] = []
    labels: list[int] = []
    for index, folder in enumerate(class_dirs):
        found = folder_images(folder)
        if len(found) < 2:
            raise DatasetError(
                f"class {folder.name!r} ({folder}) has {len(found)} image(s); each class needs "
                "at least 2 (one to train on, one to validate with)"
            )
        files.extend(found)
        labels.extend([index] * len(found))
    return ImageFolder(root, tuple(p.name for p in class_dirs), tuple(files), tuple(labels))


def _augmentations(digest: str, count: int, seed: int) -> list[Augmentation]:
    """The identity and ``count`` augmentations drawn for one image (by its content)."""
    rng = np.random.default_rng([seed, int(digest[:15], 16)])
    return [IDENTITY, *(sample_augmentation(rng) for _ in range(count))]


@dataclass(frozen=True, eq=False)
class _AugmentedSet:
    """Images, each as it is and augmented: one row per (image, augmentation).

    Attributes:
        sources: the images.
        items: per row, the image's digest and the augmentation (the feature cache's key).
        owner: per row, the index of its image in ``sources``.
    """

    sources: Sequence[UInt8Image]
    items: tuple[tuple[str, Augmentation], ...]
    owner: tuple[int, ...]

    def crops(self, rows: Sequence[int]) -> list[UInt8Image]:
        """The augmented crops of ``rows``."""
        return [augment(self.sources[self.owner[r]], self.items[r][1]) for r in rows]


def _augmented(sources: Sequence[UInt8Image], copies: int, seed: int) -> _AugmentedSet:
    """Each of ``sources`` and ``copies`` augmented copies of it, drawn from its content."""
    items: list[tuple[str, Augmentation]] = []
    owner: list[int] = []
    for i, image in enumerate(sources):
        digest = image_digest(image)
        for aug in _augmentations(digest, copies, seed):
            items.append((digest, aug))
            owner.append(i)
    return _AugmentedSet(sources, tuple(items), tuple(owner))


def _check_settings(settings: FinetuneSettings, out: Path, data_dir: Path) -> None:
    if settings.epochs < 1:
        raise ConfigError(f"--epochs must be >= 1, got {settings.epochs}")
    if not 0.0 < settings.val_fraction < 1.0:
        raise ConfigError(f"--val-fraction must be in (0, 1), got {settings.val_fraction}")
    if settings.augmentations < 0:
        raise ConfigError(f"augmentations must be >= 0, got {settings.augmentations}")
    if not 0 <= settings.unfreeze_blocks <= EFFICIENTNET_LITE0_STAGES:
        raise ConfigError(
            f"--unfreeze-blocks must be in 0…{EFFICIENTNET_LITE0_STAGES} (0: frozen backbone, "
            f"1: the final convolution, {EFFICIENTNET_LITE0_STAGES}: every stage after the "
            f"stem), got {settings.unfreeze_blocks}"
        )
    if settings.unfreeze_epochs < 1:
        raise ConfigError(f"--unfreeze-epochs must be >= 1, got {settings.unfreeze_epochs}")
    if settings.keep_imagenet and settings.unfreeze_blocks:
        raise ConfigError(
            "--keep-imagenet needs a frozen backbone (--unfreeze-blocks 0): the kept ImageNet "
            "head would see the fine-tuned stages' changed features and change its answers"
        )
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out} exists and is not a folder")
    if out.resolve().is_relative_to(data_dir.resolve()):
        raise ConfigError(
            f"--out {out} lies inside the training folder {data_dir}: its files would be "
            "taken for a class next time"
        )


def finetune(
    data_dir: Path,
    out: Path,
    tools: Callable[[Path | None], FinetuneTools],
    settings: FinetuneSettings | None = None,
) -> FinetuneResult:
    """Train a head for the classes of ``data_dir`` and write the model directory ``out``.

    ``tools(settings.cache)`` gives the feature network and its cache
    (:func:`lcfusion.app.bootstrap.finetune_tools`); it is called once the settings and the
    training folder have been checked, so bad input fails before torch is imported.

    Raises:
        DatasetError: an unusable training folder (see :func:`read_image_folder`).
        ImageError: an unreadable image (named).
        ConfigError: a setting out of range, ``out`` an existing file or inside ``data_dir``.
        ClassifierError: torch or the weights are missing, or the export disagrees with torch.
    """
    settings = settings if settings is not None else FinetuneSettings()
    start = time.perf_counter()
    _check_settings(settings, out, data_dir)
    folder = read_image_folder(data_dir, min_classes=1 if settings.keep_imagenet else 2)
    images = [load_image_rgb(path) for path in folder.files]
    labels = np.asarray(folder.labels, dtype=np.int64)
    train_idx, val_idx = stratified_split(folder.labels, settings.val_fraction, settings.seed)
    extractor, cache = tools(settings.cache)
    # Importable once the tools are built (they need torch too).
    from lcfusion.adapters.classifiers.finetune_torch import (
        export_finetuned,
        negative_photos,
        train_head,
        tune_last_blocks,
    )

    def features_of(rows: _AugmentedSet) -> NDArray[np.float32]:
        """The frozen network's features of each row, through the cache."""
        return cache.features(rows.items, lambda missing: extractor(rows.crops(missing)))

    train_set = _augmented([images[i] for i in train_idx], settings.augmentations, settings.seed)
    train_feats = features_of(train_set)
    train_labels = labels[train_idx][list(train_set.owner)]
    val_images = [images[i] for i in val_idx]
    val_feats = features_of(_augmented(val_images, 0, settings.seed))
    base = negatives = None
    if settings.keep_imagenet:
        base = extractor.base_head()
        negatives = features_of(_augmented(negative_photos(), _NEGATIVE_COPIES, settings.seed))
    head = train_head(
        train_feats,
        train_labels,
        len(folder.classes),
        settings.epochs,
        settings.seed,
        base=base,
        negatives=negatives,
    )
    if negatives is not None:
        prototypes = class_prototypes(train_feats, train_labels, len(folder.classes))
        gate = choose_novelty_gate(
            prototype_similarity(val_feats, prototypes),
            prototype_similarity(negatives, prototypes),
            settings.reject_fraction,
        )
        head = replace(head, prototypes=prototypes, gate=gate)
    network: GridFeatureNetwork = extractor
    unfrozen: tuple[str, ...] = ()
    if settings.unfreeze_blocks:
        tuned, head = tune_last_blocks(
            extractor,
            train_set.crops,
            train_labels,
            head,
            settings.unfreeze_blocks,
            settings.unfreeze_epochs,
            settings.seed,
        )
        network, unfrozen = tuned, tuned.unfrozen
        val_feats = tuned(val_images)

    all_labels = folder.classes if base is None else (*imagenet_labels(), *folder.classes)
    probs = softmax(head.logits(val_feats), axis=1)
    val_accuracy, threshold, scores = _validate(
        probs, labels[val_idx], folder.classes, all_labels, settings
    )
    spec = ModelSpec(
        name=out.resolve().name or "finetuned",
        labels=tuple(all_labels),
        preprocessing=extractor.spec.preprocessing,
        unknown_threshold=threshold,
    )

    out.mkdir(parents=True, exist_ok=True)
    (out / METADATA_FILE).unlink(missing_ok=True)  # the directory is a model only once done
    report = export_finetuned(network, head, spec, out / MODEL_FILE, val_images[:_CHECK_CROPS])
    result = FinetuneResult(
        classes=folder.classes,
        val_accuracy=val_accuracy,
        open_set_accuracy=scores.accuracy,
        train_images=len(train_idx),
        val_images=len(val_idx),
        seconds=time.perf_counter() - start,
        model_dir=out,
        unknown_threshold=threshold,
        novelty_gate=head.gate,
        scores=scores,
        export_max_abs_prob_diff=float(report.max_abs_prob_diff or 0.0),
        cache_hits=cache.hits,
        cache_misses=cache.misses,
        unfrozen=unfrozen,
    )
    _write_report(out, result, settings, data_dir)
    write_model_metadata(
        out,
        spec,
        base=extractor.spec.name,
        keep_imagenet=settings.keep_imagenet,
        unfrozen_blocks=settings.unfreeze_blocks,
    )
    return result


def _validate(
    probs: NDArray[np.float64],
    truth: NDArray[np.int64],
    classes: tuple[str, ...],
    all_labels: Sequence[str],
    settings: FinetuneSettings,
) -> tuple[float, float | None, ClassificationScores]:
    """Closed-set accuracy, the open-set threshold (``None`` with ImageNet's classes kept) and
    the scores of the answers the model will give, on the validation split.

    ``probs`` are (N, len(all_labels)); the new classes are the last ``len(classes)`` labels.
    """
    offset = len(all_labels) - len(classes)
    closed = probs.argmax(axis=1)
    correct = closed == truth + offset
    threshold = None
    if settings.keep_imagenet:
        answers = [all_labels[int(j)] for j in closed]
    else:
        threshold = choose_unknown_threshold(
            probs.max(axis=1), correct, len(classes), settings.reject_fraction
        )
        answers = [p.top1[0] for p in open_set_predictions(probs, all_labels, 1, threshold)]
    truth_names = [classes[int(t)] for t in truth]
    return float(np.mean(correct)), threshold, score_classification(classes, truth_names, answers)


def _write_report(
    out: Path, result: FinetuneResult, settings: FinetuneSettings, data_dir: Path
) -> None:
    """``report.json``, ``report.md`` and the two figures in the model directory."""
    from lcfusion.adapters.render import plot_class_precision_recall, plot_confusion

    scores = result.scores
    plot_confusion(
        out / CONFUSION_PNG,
        scores.labels,
        scores.predicted_labels,
        scores.confusion,
        f"validation: {result.val_images} crops (open-set answers)",
    )
    plot_class_precision_recall(
        out / PRECISION_RECALL_PNG,
        {"validation": {c: (scores.precision[c], scores.recall[c]) for c in scores.labels}},
    )
    payload = {
        **result.summary(),
        "open_set_accuracy": result.open_set_accuracy,
        "unknown_threshold": result.unknown_threshold,
        "novelty_gate": result.novelty_gate,
        "per_class": {
            c: {"precision": scores.precision[c], "recall": scores.recall[c]} for c in scores.labels
        },
        "confusion": {
            "truth": list(scores.labels),
            "answers": list(scores.predicted_labels),
            "counts": scores.confusion.tolist(),
        },
        "export_max_abs_prob_diff": result.export_max_abs_prob_diff,
        "feature_cache": {"hits": result.cache_hits, "misses": result.cache_misses},
        "unfrozen": list(result.unfrozen),
        "data": str(data_dir),
        "settings": {
            "epochs": settings.epochs,
            "val_fraction": settings.val_fraction,
            "keep_imagenet": settings.keep_imagenet,
            "augmentations": settings.augmentations,
            "seed": settings.seed,
            "reject_fraction": settings.reject_fraction,
            "unfreeze_blocks": settings.unfreeze_blocks,
            "unfreeze_epochs": settings.unfreeze_epochs,
        },
    }
    (out / REPORT_JSON).write_text(json.dumps(payload, indent=1) + "\n", encoding="utf-8")
    (out / REPORT_MD).write_text(_report_markdown(result, settings), encoding="utf-8")


def _fraction(value: float | None) -> str:
    return "—" if value is None else f"{value:.3f}"


def _backbone_line(result: FinetuneResult, settings: FinetuneSettings) -> str:
    """The report's line on the backbone: frozen, or which stages were fine-tuned and how."""
    if not result.unfrozen:
        return "unfrozen blocks: 0 (the backbone is EfficientNet-Lite0's, unchanged)"
    return (
        f"unfrozen blocks: {settings.unfreeze_blocks} ({', '.join(result.unfrozen)}), "
        f"fine-tuned with the head for {settings.unfreeze_epochs} epochs after it, at a "
        "smaller learning rate, BatchNorm statistics frozen"
    )


def _report_markdown(result: FinetuneResult, settings: FinetuneSettings) -> str:
    scores = result.scores
    if result.unknown_threshold is None:
        open_set = (
            "Open set: the 1000 ImageNet classes stay beside the new ones (--keep-imagenet) "
            "and answer for everything else; a crop whose features are less similar (cosine) "
            f"than **{result.novelty_gate:.3f}** to every new class's prototype gets none of "
            "the new classes (halfway between the most similar negative photo and the "
            f"{settings.reject_fraction:.0%} quantile of the validation crops)."
        )
    else:
        open_set = (
            f"Open set: `unknown` when the top probability is below "
            f"**{result.unknown_threshold:.3f}**: halfway between chance and the "
            f"{settings.reject_fraction:.0%} quantile of the correct validation answers' top "
            "probability (a margin for views unlike the few validation crops); validation "
            f"accuracy with it: {result.open_set_accuracy:.3f}."
        )
    lines = [
        f"# Fine-tuned model `{result.model_dir.name}`",
        "",
        f"- classes: {', '.join(result.classes)}",
        f"- images: {result.train_images} to train on (each with {settings.augmentations} "
        f"augmented copies), {result.val_images} to validate with",
        f"- validation accuracy (top-1, closed set): **{result.val_accuracy:.3f}**",
        f"- {open_set}",
        f"- head: {settings.epochs} epochs on frozen EfficientNet-Lite0 features "
        f"({result.cache_hits} cached, {result.cache_misses} computed); {result.seconds:.1f} s",
        f"- {_backbone_line(result, settings)}",
        f"- ONNX export checked against torch: max |Δp| = {result.export_max_abs_prob_diff:.2g}",
        "",
        "| class | precision | recall |",
        "|---|---:|---:|",
        *(
            f"| {c} | {_fraction(scores.precision[c])} | {_fraction(scores.recall[c])} |"
            for c in scores.labels
        ),
        "",
        f"Confusion matrix of the validation answers: [{CONFUSION_PNG}]({CONFUSION_PNG}).",
        "",
    ]
    return "\n".join(lines)
