"""Classifier input and output conventions: crops, resize policies, normalisation, top-k.

A model's preprocessing is data (:class:`Preprocessing`), part of its :class:`ModelSpec`, so
the pipeline never hard-codes an input size or a mean/std. Two resize policies exist:

* ``stretch`` — the thesis' policy: every crop is resized to ``input_size × input_size``
  regardless of its aspect ratio (the thesis fed ResNet18 256×256 crops).
* ``short_side_center_crop`` — the standard ImageNet evaluation policy: resize so that the
  short side is ``resize_size`` (aspect ratio kept), then cut the central
  ``input_size × input_size`` square (256 → 224 for most ImageNet models).

Images are uint8 RGB, H×W×3, pixel (0, 0) top-left; network inputs are float32 NCHW.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

import cv2
import numpy as np
from numpy.typing import NDArray

from lcfusion.core.types import BoxProposal, Prediction, UInt8Image, rgb_image
from lcfusion.errors import ClassifierError, ImageError

__all__ = [
    "IMAGENET_MEAN",
    "IMAGENET_STD",
    "ChannelOrder",
    "Float32Array",
    "Interpolation",
    "ModelSpec",
    "Preprocessing",
    "ResizePolicy",
    "crop_boxes",
    "preprocess_batch",
    "softmax",
    "top_k_predictions",
]

Float32Array = NDArray[np.float32]

#: ImageNet channel statistics (RGB, fraction of full scale), as torchvision uses them.
IMAGENET_MEAN: tuple[float, float, float] = (0.485, 0.456, 0.406)
IMAGENET_STD: tuple[float, float, float] = (0.229, 0.224, 0.225)


class ResizePolicy(str, Enum):
    """How a crop of any size becomes a square network input (see the module docstring)."""

    STRETCH = "stretch"
    SHORT_SIDE_CENTER_CROP = "short_side_center_crop"


class ChannelOrder(str, Enum):
    """The channel order the network expects; crops are always given as RGB."""

    RGB = "rgb"
    BGR = "bgr"


class Interpolation(str, Enum):
    """The OpenCV resampling used to resize crops.

    ``AUTO`` is ``AREA`` (an anti-aliased average, close to PIL's resampling that torchvision
    and timm models were evaluated with) when the crop shrinks along both axes, and ``CUBIC``
    otherwise (``AREA`` degenerates to nearest-neighbour when enlarging).
    """

    AUTO = "auto"
    LINEAR = "linear"
    CUBIC = "cubic"
    AREA = "area"

    def cv2_flag(self, src_hw: tuple[int, int], dst_hw: tuple[int, int]) -> int:
        """The ``cv2.INTER_*`` constant for resizing ``src_hw`` to ``dst_hw`` (pixels)."""
        if self is Interpolation.AUTO:
            shrinks = dst_hw[0] <= src_hw[0] and dst_hw[1] <= src_hw[1]
            return int(cv2.INTER_AREA if shrinks else cv2.INTER_CUBIC)
        return {
            Interpolation.LINEAR: int(cv2.INTER_LINEAR),
            Interpolation.CUBIC: int(cv2.INTER_CUBIC),
            Interpolation.AREA: int(cv2.INTER_AREA),
        }[self]


@dataclass(frozen=True)
class Preprocessing:
    """How a model turns an RGB uint8 crop into one float32 CHW input.

    The network input is ``(x / 255 − mean) / std`` per channel, with ``mean`` and ``std``
    given in the RGB order of the crop and as fractions of full scale (0..1).

    Attributes:
        input_size: side of the square network input, pixels.
        resize: the resize policy.
        resize_size: for ``short_side_center_crop``, the short side after resizing, pixels
            (≥ ``input_size``); ignored by ``stretch``, which resizes straight to
            ``input_size``.
        mean: per-channel mean (R, G, B), fraction of full scale.
        std: per-channel standard deviation (R, G, B), fraction of full scale, > 0.
        channel_order: the channel order the network expects.
        interpolation: the resampling used by the resize.
    """

    input_size: int
    resize: ResizePolicy = ResizePolicy.SHORT_SIDE_CENTER_CROP
    resize_size: int = 256
    mean: tuple[float, float, float] = IMAGENET_MEAN
    std: tuple[float, float, float] = IMAGENET_STD
    channel_order: ChannelOrder = ChannelOrder.RGB
    interpolation: Interpolation = Interpolation.AUTO

    def __post_init__(self) -> None:
        object.__setattr__(self, "resize", ResizePolicy(self.resize))
        object.__setattr__(self, "channel_order", ChannelOrder(self.channel_order))
        object.__setattr__(self, "interpolation", Interpolation(self.interpolation))
        object.__setattr__(self, "mean", tuple(float(m) for m in self.mean))
        object.__setattr__(self, "std", tuple(float(s) for s in self.std))
        if int(self.input_size) <= 0:
            raise ClassifierError(f"input_size must be positive, got {self.input_size}")
        if (
            self.resize is ResizePolicy.SHORT_SIDE_CENTER_CROP
            and self.resize_size < self.input_size
        ):
            raise ClassifierError(
                f"resize_size must be >= input_size for {self.resize.value}, got "
                f"resize_size={self.resize_size}, input_size={self.input_size}"
            )
        if len(self.mean) != 3 or len(self.std) != 3:
            raise ClassifierError(
                f"mean and std need 3 values each, got mean={self.mean}, std={self.std}"
            )
        if min(self.std) <= 0.0:
            raise ClassifierError(f"std must be positive, got {self.std}")

    @classmethod
    def thesis(cls, size: int = 256) -> Preprocessing:
        """The thesis' policy: stretch every crop to ``size × size``, ImageNet mean/std."""
        return cls(input_size=size, resize=ResizePolicy.STRETCH, resize_size=size)

    @classmethod
    def imagenet(cls, resize_size: int = 256, input_size: int = 224) -> Preprocessing:
        """The standard policy: short side to ``resize_size``, centre crop, ImageNet mean/std."""
        return cls(
            input_size=input_size,
            resize=ResizePolicy.SHORT_SIDE_CENTER_CROP,
            resize_size=resize_size,
        )

    def with_resize(self, policy: ResizePolicy | str) -> Preprocessing:
        """The same normalisation with another resize policy and the same network input size."""
        policy = ResizePolicy(policy)
        return Preprocessing(
            input_size=self.input_size,
            resize=policy,
            resize_size=self.resize_size,
            mean=self.mean,
            std=self.std,
            channel_order=self.channel_order,
            interpolation=self.interpolation,
        )

    def to_dict(self) -> dict[str, object]:
        """A JSON-ready description (the inverse of :meth:`from_dict`)."""
        return {
            "input_size": self.input_size,
            "resize": self.resize.value,
            "resize_size": self.resize_size,
            "mean": list(self.mean),
            "std": list(self.std),
            "channel_order": self.channel_order.value,
            "interpolation": self.interpolation.value,
        }

    @classmethod
    def from_dict(cls, data: dict[str, object]) -> Preprocessing:
        """Rebuild from :meth:`to_dict`'s output; raises ClassifierError when malformed."""
        try:
            mean = data["mean"]
            std = data["std"]
            if not isinstance(mean, list) or not isinstance(std, list):
                raise TypeError(f"mean and std must be lists, got {mean!r} and {std!r}")
            return cls(
                input_size=int(str(data["input_size"])),
                resize=ResizePolicy(data["resize"]),
                resize_size=int(str(data["resize_size"])),
                mean=(float(mean[0]), float(mean[1]), float(mean[2])),
                std=(float(std[0]), float(std[1]), float(std[2])),
                channel_order=ChannelOrder(data.get("channel_order", "rgb")),
                interpolation=Interpolation(data.get("interpolation", "auto")),
            )
        except (KeyError, TypeError, ValueError, IndexError) as err:
            raise ClassifierError(f"malformed preprocessing description {data!r}: {err}") from err


@dataclass(frozen=True)
class ModelSpec:
    """What a classifier is: its name, its output label set and its preprocessing.

    Attributes:
        name: short model name, e.g. ``"efficientnet_lite0"``.
        labels: class names indexed by output unit.
        preprocessing: how crops become network inputs.
        unknown_threshold: the open-set threshold (a probability in (0, 1)): a crop whose
            top-1 probability falls below it is answered ``unknown``
            (:func:`lcfusion.core.open_set.open_set_predictions`); ``None`` (the built-in
            models) keeps the closed-set answer.
    """

    name: str
    labels: tuple[str, ...]
    preprocessing: Preprocessing
    unknown_threshold: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "labels", tuple(self.labels))
        if not self.labels:
            raise ClassifierError(f"model {self.name!r} needs at least one label")
        t = self.unknown_threshold
        if t is not None and not 0.0 < t < 1.0:
            raise ClassifierError(
                f"model {self.name!r}: unknown_threshold must be in (0, 1), got {t}"
            )

    @property
    def n_classes(self) -> int:
        """Number of output classes."""
        return len(self.labels)


def _check_image(image: UInt8Image, what: str) -> None:
    rgb_image(image, what)
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise ImageError(f"{what} is empty: shape {image.shape}")


def crop_boxes(image: UInt8Image, boxes: Sequence[BoxProposal]) -> list[UInt8Image]:
    """The pixels of every box as views into ``image`` (no copy), in the order of ``boxes``.

    ``image`` is uint8 RGB H×W×3; each box is in pixels with exclusive ``x1``/``y1`` and must
    be non-empty and inside the image (``BoxProposal`` is clamped by construction; anything
    else raises :class:`~lcfusion.errors.ImageError`).
    """
    _check_image(image, "image")
    height, width = image.shape[:2]
    crops: list[UInt8Image] = []
    for box in boxes:
        if not (0 <= box.x0 < box.x1 <= width and 0 <= box.y0 < box.y1 <= height):
            raise ImageError(
                f"box {box.as_xyxy()} (x0, y0, x1, y1) is empty or outside the "
                f"{width}x{height} image"
            )
        crops.append(image[box.y0 : box.y1, box.x0 : box.x1])
    return crops


def _resized_square(crop: UInt8Image, spec: Preprocessing) -> UInt8Image:
    """Resize (and centre-crop) one crop to ``input_size × input_size`` uint8 RGB."""
    size = spec.input_size
    height, width = crop.shape[:2]
    if spec.resize is ResizePolicy.STRETCH:
        flag = spec.interpolation.cv2_flag((height, width), (size, size))
        return np.asarray(cv2.resize(crop, (size, size), interpolation=flag), dtype=np.uint8)
    # torchvision's Resize(int): the short side becomes resize_size, the long side is
    # truncated (not rounded); CenterCrop then rounds the offsets.
    if height <= width:
        new_h, new_w = spec.resize_size, int(spec.resize_size * width / height)
    else:
        new_h, new_w = int(spec.resize_size * height / width), spec.resize_size
    flag = spec.interpolation.cv2_flag((height, width), (new_h, new_w))
    resized = np.asarray(cv2.resize(crop, (new_w, new_h), interpolation=flag), dtype=np.uint8)
    top = round((new_h - size) / 2.0)
    left = round((new_w - size) / 2.0)
    return resized[top : top + size, left : left + size]


def preprocess_batch(crops: Sequence[UInt8Image], spec: Preprocessing) -> Float32Array:
    """Turn RGB uint8 crops (H×W×3, any sizes) into one float32 NCHW network input.

    Output shape is ``(len(crops), 3, input_size, input_size)``, channels in
    ``spec.channel_order``, values ``(x / 255 − mean) / std``. Crops may be non-contiguous
    views (e.g. from :func:`crop_boxes`); only the resized pixels are copied.
    """
    size = spec.input_size
    pixels = np.empty((len(crops), 3, size, size), dtype=np.uint8)
    step = -1 if spec.channel_order is ChannelOrder.BGR else 1
    mean = np.asarray(spec.mean, dtype=np.float32)[::step].reshape(3, 1, 1)
    std = np.asarray(spec.std, dtype=np.float32)[::step].reshape(3, 1, 1)
    scale = np.float32(1.0 / 255.0) / std
    offset = -mean / std
    for i, crop in enumerate(crops):
        _check_image(crop, f"crop {i}")
        pixels[i] = _resized_square(crop, spec).transpose(2, 0, 1)[::step]
    # One pass over the whole batch: x · (1/255)/std − mean/std, in float32.
    batch: Float32Array = np.multiply(pixels, scale, dtype=np.float32)
    batch += offset
    return batch


def softmax(logits: NDArray[np.floating], axis: int = -1) -> NDArray[np.float64]:
    """Numerically stable softmax along ``axis`` (the max is subtracted first), float64."""
    shifted = np.asarray(logits, dtype=np.float64)
    shifted = shifted - shifted.max(axis=axis, keepdims=True)
    exp = np.exp(shifted)
    result: NDArray[np.float64] = exp / exp.sum(axis=axis, keepdims=True)
    return result


def _top_k_indices(probs: NDArray[np.float64], k: int) -> NDArray[np.intp]:
    """Per row, the indices of the ``k`` largest values, largest first, ties by lower index.

    The same as ``np.argsort(-probs, axis=1, kind="stable")[:, :k]``: a partition finds each
    row's ``k`` largest (sorted by index, then by value, stably); rows where values equal to
    the ``k``-th largest reach past it, the only case a partition may choose differently,
    are sorted in full. For 1000 classes that is ≈ 5× cheaper than sorting every row.
    """
    if k >= probs.shape[1]:
        full: NDArray[np.intp] = np.argsort(-probs, axis=1, kind="stable")[:, :k]
        return full
    chosen = np.argpartition(-probs, k - 1, axis=1)[:, :k]
    chosen.sort(axis=1)
    values = np.take_along_axis(probs, chosen, axis=1)
    order: NDArray[np.intp] = np.take_along_axis(
        chosen, np.argsort(-values, axis=1, kind="stable"), axis=1
    )
    kth = np.minimum.reduce(values, axis=1)
    tied = np.count_nonzero(probs >= kth[:, None], axis=1) > k
    if tied.any():
        order[tied] = np.argsort(-probs[tied], axis=1, kind="stable")[:, :k]
    return order


def top_k_predictions(
    probabilities: NDArray[np.floating], labels: Sequence[str], k: int
) -> list[Prediction]:
    """One :class:`Prediction` per row of ``probabilities`` (N, C): the ``k`` best, best first.

    Ties keep the lower class index first. ``k`` is clipped to the number of classes.
    """
    probs = np.asarray(probabilities, dtype=np.float64)
    if probs.ndim != 2 or probs.shape[1] != len(labels):
        raise ClassifierError(
            f"expected probabilities of shape (N, {len(labels)}), got {probs.shape}"
        )
    if k <= 0:
        raise ClassifierError(f"top_k must be positive, got {k}")
    k = min(k, probs.shape[1])
    order = _top_k_indices(probs, k)
    return [
        Prediction(tuple((labels[int(j)], float(row[j])) for j in idx))
        for row, idx in zip(probs, order, strict=True)
    ]
