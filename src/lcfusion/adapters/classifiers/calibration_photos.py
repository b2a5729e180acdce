"""Real photos for calibrating a quantised classifier: scikit-image's bundled pictures.

:func:`photo_crops` gives each of :data:`PHOTOS` (files installed with scikit-image: nothing
is downloaded) and seeded random crops of it, so a quantised model sees the colours and
contrasts of real photographs besides the simulator's renderings. None of them is one of the
photos lcfusion's accuracy figures use (``../shared/data/objects``).
"""

from __future__ import annotations

import numpy as np

from lcfusion.adapters.formats.image import bundled_photo
from lcfusion.core.types import UInt8Image

__all__ = ["PHOTOS", "photo_crops"]

#: scikit-image's bundled colour photos (``skimage.data`` functions).
PHOTOS = (
    "astronaut",
    "coffee",
    "chelsea",
    "rocket",
    "immunohistochemistry",
    "retina",
    "colorwheel",
    "hubble_deep_field",
)


def photo_crops(per_photo: int = 40, seed: int = 0) -> list[UInt8Image]:
    """Each photo (RGB uint8) and ``per_photo`` random crops of it (20–100 % of each side)."""
    rng = np.random.default_rng(seed)
    crops: list[UInt8Image] = []
    for name in PHOTOS:
        photo = bundled_photo(name)
        height, width = photo.shape[:2]
        crops.append(photo)
        for _ in range(per_photo):
            w = int(rng.uniform(0.2, 1.0) * width)
            h = int(rng.uniform(0.2, 1.0) * height)
            x0 = int(rng.integers(0, width - w + 1))
            y0 = int(rng.integers(0, height - h + 1))
            crops.append(photo[y0 : y0 + h, x0 : x0 + w])
    return crops
