"""Whole images through a classifier, each image one crop: what ``lcfusion classify`` does.

For checking a model by hand, e.g. on a folder of harvested crops::

    classifier = build_classifier(ModelConfig(name="out/dock-model"))
    for result in classify_images(classifier, expand_image_paths([Path("crops/")]), top_k=3):
        print(result.file, result.top)
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from lcfusion.adapters.formats.image import load_image_rgb
from lcfusion.core.ports import Classifier
from lcfusion.errors import ConfigError, ImageError

__all__ = ["BATCH_SIZE", "IMAGE_SUFFIXES", "ImageResult", "classify_images", "expand_image_paths"]

#: File name endings (lower case) taken as images when a folder is given.
IMAGE_SUFFIXES: tuple[str, ...] = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")
#: Images per forward pass (bounds the memory a large folder needs).
BATCH_SIZE = 16


@dataclass(frozen=True)
class ImageResult:
    """One image's answer: its file and the top-k ``(label, probability)`` pairs, best first."""

    file: Path
    top: tuple[tuple[str, float], ...]


def folder_images(folder: Path) -> list[Path]:
    """The image files directly inside ``folder`` (by :data:`IMAGE_SUFFIXES`), sorted by name."""
    return sorted(
        (p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES),
        key=lambda p: p.name,
    )


def expand_image_paths(paths: Sequence[Path]) -> list[Path]:
    """The images to classify: files in the order given, a folder's images sorted by name.

    Raises:
        ImageError: a path that does not exist, or a folder without image files.
    """
    files: list[Path] = []
    for path in paths:
        if path.is_dir():
            found = folder_images(path)
            if not found:
                raise ImageError(
                    f"folder {path} holds no image files ({', '.join(IMAGE_SUFFIXES)})"
                )
            files.extend(found)
        elif path.is_file():
            files.append(path)
        else:
            raise ImageError(f"image file {path} does not exist")
    return files


def _batches(files: Sequence[Path], size: int) -> Iterator[Sequence[Path]]:
    for start in range(0, len(files), size):
        yield files[start : start + size]


def classify_images(
    classifier: Classifier, files: Sequence[Path], top_k: int = 5, batch_size: int = BATCH_SIZE
) -> list[ImageResult]:
    """Classify every image whole, ``batch_size`` images per forward pass, in order.

    Raises:
        ConfigError: ``top_k`` or ``batch_size`` below 1.
        ImageError: an unreadable image (named).
    """
    if top_k < 1:
        raise ConfigError(f"--top-k must be >= 1, got {top_k}")
    if batch_size < 1:
        raise ConfigError(f"batch_size must be >= 1, got {batch_size}")
    results: list[ImageResult] = []
    for chunk in _batches(files, batch_size):
        images = [load_image_rgb(path) for path in chunk]
        for path, prediction in zip(chunk, classifier.classify(images, top_k), strict=True):
            results.append(ImageResult(file=path, top=prediction.top_k))
    return results
