"""Augmentations of robot crops: partial crop, scale, small rotation, brightness/contrast, blur.

A laser-placed box frames its object loosely and the robot sees it from many ranges, under
changing light and with motion blur; these are the variations an :class:`Augmentation`
applies, in this order:

1. **partial crop** — keep the window ``(x0, y0, x0 + w, y0 + h)`` given as fractions of the
   image's width and height (a box that cuts part of the object off);
2. **scale and rotation** — one affine warp about the window's centre (``scale`` > 1 zooms
   in), rotating counter-clockwise by ``rotation_deg`` in the image (y down), borders
   reflected so no black corners appear;
3. **blur** — a Gaussian of ``blur_sigma_px`` pixels (0: none);
4. **brightness and contrast** — ``out = (in − mean) · contrast + mean + brightness · 255``,
   clipped to [0, 255], the mean taken over the whole crop.

Every parameter is data, so an augmentation is reproducible and can key a feature cache.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from lcfusion.core.types import UInt8Image, rgb_image

__all__ = ["IDENTITY", "Augmentation", "augment", "sample_augmentation"]


@dataclass(frozen=True)
class Augmentation:
    """One augmentation of a crop (see the module docstring for the order).

    Attributes:
        crop: the kept window ``(x0, y0, w, h)``, fractions of the width and height in [0, 1].
        scale: zoom factor of the warp (1: none).
        rotation_deg: rotation of the warp, degrees, counter-clockwise in the image.
        blur_sigma_px: Gaussian blur standard deviation, pixels (0: none).
        brightness: offset added after the contrast change, a fraction of full scale.
        contrast: gain about the crop's mean (1: none).
    """

    crop: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 1.0)
    scale: float = 1.0
    rotation_deg: float = 0.0
    blur_sigma_px: float = 0.0
    brightness: float = 0.0
    contrast: float = 1.0

    def to_dict(self) -> dict[str, object]:
        """The parameters as plain JSON-ready data (a cache key's part)."""
        return asdict(self)


#: The augmentation that changes nothing.
IDENTITY = Augmentation()


def sample_augmentation(rng: np.random.Generator) -> Augmentation:
    """A random augmentation within the ranges robot crops vary over.

    Partial crop keeping 70–100 % of each side; scale 0.85–1.2; rotation ±10°; blur σ up to
    1.5 px on half of the draws; brightness ±0.15; contrast 0.7–1.3. Values are rounded to
    four decimals so that their JSON form is stable.
    """
    w, h = rng.uniform(0.7, 1.0, size=2)
    x0, y0 = rng.uniform(0.0, 1.0 - w), rng.uniform(0.0, 1.0 - h)
    blur = float(rng.uniform(0.5, 1.5)) if rng.random() < 0.5 else 0.0

    def r(value: float) -> float:
        return round(float(value), 4)

    return Augmentation(
        crop=(r(x0), r(y0), r(w), r(h)),
        scale=r(rng.uniform(0.85, 1.2)),
        rotation_deg=r(rng.uniform(-10.0, 10.0)),
        blur_sigma_px=r(blur),
        brightness=r(rng.uniform(-0.15, 0.15)),
        contrast=r(rng.uniform(0.7, 1.3)),
    )


def augment(image: UInt8Image, augmentation: Augmentation) -> UInt8Image:
    """``image`` (RGB uint8 H×W×3) with ``augmentation`` applied; a new array.

    The partial-crop window keeps at least one pixel on each axis.
    """
    rgb_image(image, "image")
    height, width = image.shape[:2]
    x0, y0, w, h = augmentation.crop
    left, top = min(width - 1, round(x0 * width)), min(height - 1, round(y0 * height))
    right = max(left + 1, min(width, round((x0 + w) * width)))
    bottom = max(top + 1, min(height, round((y0 + h) * height)))
    window = image[top:bottom, left:right].copy()
    out: NDArray[np.integer | np.floating] = window
    if augmentation.scale != 1.0 or augmentation.rotation_deg != 0.0:
        rows, cols = window.shape[:2]
        matrix = cv2.getRotationMatrix2D(
            ((cols - 1) / 2.0, (rows - 1) / 2.0), augmentation.rotation_deg, augmentation.scale
        )
        out = cv2.warpAffine(
            window, matrix, (cols, rows), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT
        )
    if augmentation.blur_sigma_px > 0.0:
        out = cv2.GaussianBlur(out, (0, 0), augmentation.blur_sigma_px)
    if augmentation.brightness != 0.0 or augmentation.contrast != 1.0:
        pixels = out.astype(np.float32)
        mean = float(pixels.mean())
        pixels = (pixels - mean) * augmentation.contrast + mean + augmentation.brightness * 255.0
        out = np.clip(np.rint(pixels), 0, 255).astype(np.uint8)
    result: UInt8Image = np.ascontiguousarray(out, dtype=np.uint8)
    return result
