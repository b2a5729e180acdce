"""The feature cache: keyed by pixels and augmentation, computed once, robust to damage."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

from lcfusion.adapters.classifiers.feature_cache import FeatureCache, image_digest
from lcfusion.core.augmentation import IDENTITY, Augmentation
from lcfusion.errors import ClassifierError

FLIPPED = Augmentation(rotation_deg=5.0)


class Counting:
    """Features = the row index + 10 · call count, recording which rows were asked for."""

    def __init__(self) -> None:
        self.asked: list[list[int]] = []

    def __call__(self, rows: Sequence[int]) -> np.ndarray:
        self.asked.append(list(rows))
        return np.array([[r, len(self.asked)] for r in rows], dtype=np.float32)


def test_a_second_lookup_computes_nothing(tmp_path: Path) -> None:
    items = [("img-a", IDENTITY), ("img-a", FLIPPED), ("img-b", IDENTITY)]
    compute = Counting()
    first = FeatureCache(tmp_path, "model", dim=2).features(items, compute)
    again = FeatureCache(tmp_path, "model", dim=2)
    second = again.features(items, compute)
    assert compute.asked == [[0, 1, 2]]
    np.testing.assert_array_equal(first, second)
    assert (again.hits, again.misses) == (3, 0)


def test_only_the_new_items_are_computed(tmp_path: Path) -> None:
    cache = FeatureCache(tmp_path, "model", dim=2)
    compute = Counting()
    cache.features([("img-a", IDENTITY)], compute)
    out = cache.features([("img-c", IDENTITY), ("img-a", IDENTITY), ("img-a", FLIPPED)], compute)
    assert compute.asked == [[0], [0, 2]]
    assert out[1].tolist() == [0, 1]  # from the first call, read back from disk
    assert (cache.hits, cache.misses) == (1, 3)


def test_the_key_changes_with_the_image_the_augmentation_and_the_model(tmp_path: Path) -> None:
    cache = FeatureCache(tmp_path, "model", dim=2)
    keys = {cache.key("a", IDENTITY), cache.key("b", IDENTITY), cache.key("a", FLIPPED)}
    assert len(keys) == 3
    compute = Counting()
    cache.features([("a", IDENTITY)], compute)
    FeatureCache(tmp_path, "other-model", dim=2).features([("a", IDENTITY)], compute)
    assert len(compute.asked) == 2


def test_the_digest_is_of_the_pixels() -> None:
    image = np.zeros((4, 5, 3), np.uint8)
    assert image_digest(image) == image_digest(image.copy())
    other = image.copy()
    other[0, 0, 0] = 1
    assert image_digest(other) != image_digest(image)
    assert image_digest(np.zeros((5, 4, 3), np.uint8)) != image_digest(image)


def test_a_damaged_entry_is_computed_again(tmp_path: Path) -> None:
    cache = FeatureCache(tmp_path, "model", dim=2)
    compute = Counting()
    cache.features([("a", IDENTITY)], compute)
    (tmp_path / "model" / f"{cache.key('a', IDENTITY)}.npy").write_bytes(b"garbage")
    cache.features([("a", IDENTITY)], compute)
    assert compute.asked == [[0], [0]]


def test_a_feature_function_of_the_wrong_shape_is_refused(tmp_path: Path) -> None:
    cache = FeatureCache(tmp_path, "model", dim=3)
    with pytest.raises(ClassifierError, match=r"returned \(1, 2\), expected \(1, 3\)"):
        cache.features([("a", IDENTITY)], Counting())
