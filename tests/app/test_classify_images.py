"""Whole images through a classifier: file order, folders, batching and bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from tests.fakes import FakeClassifier

from lcfusion.adapters.formats.image import save_image_rgb
from lcfusion.app.classify_images import classify_images, expand_image_paths
from lcfusion.core.types import Prediction, UInt8Image
from lcfusion.errors import ConfigError, ImageError


def by_width(crop: UInt8Image) -> Prediction:
    """Labels each image by its width, so the answer shows which image it was."""
    return Prediction(((f"w{crop.shape[1]}", 0.9), ("other", 0.1)))


def image(path: Path, width: int) -> Path:
    save_image_rgb(np.zeros((4, width, 3), dtype=np.uint8), path)
    return path


def test_files_keep_the_order_given_and_a_folder_is_sorted_by_name(tmp_path: Path) -> None:
    folder = tmp_path / "crops"
    folder.mkdir()
    image(folder / "b.png", 12)
    image(folder / "a.jpg", 11)
    (folder / "a.json").write_text("{}")  # a harvest sidecar: not an image
    first = image(tmp_path / "z.png", 10)
    files = expand_image_paths([first, folder])
    assert files == [first, folder / "a.jpg", folder / "b.png"]
    results = classify_images(FakeClassifier(by_width), files, top_k=1)
    assert [(r.file, r.top) for r in results] == [
        (first, (("w10", 0.9),)),
        (folder / "a.jpg", (("w11", 0.9),)),
        (folder / "b.png", (("w12", 0.9),)),
    ]


def test_images_go_through_the_classifier_in_bounded_batches(tmp_path: Path) -> None:
    files = [image(tmp_path / f"{i}.png", 5 + i) for i in range(5)]
    fake = FakeClassifier(by_width)
    results = classify_images(fake, files, top_k=2, batch_size=2)
    assert [len(call) for call in fake.calls] == [2, 2, 1]
    assert fake.top_ks == [2, 2, 2]
    assert [r.top[0][0] for r in results] == [f"w{5 + i}" for i in range(5)]


def test_a_folder_without_images_is_refused(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(ImageError, match=f"folder {tmp_path} holds no image files"):
        expand_image_paths([tmp_path])


def test_a_missing_path_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ImageError, match=r"nope\.png does not exist"):
        expand_image_paths([tmp_path / "nope.png"])


def test_an_unreadable_image_is_named(tmp_path: Path) -> None:
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not a png")
    with pytest.raises(ImageError, match=r"bad\.png"):
        classify_images(FakeClassifier(by_width), [bad])


def test_top_k_below_one_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="--top-k must be >= 1"):
        classify_images(FakeClassifier(by_width), [image(tmp_path / "a.png", 3)], top_k=0)
