"""The stratified train/validation split."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lcfusion.core.classification_split import stratified_split
from lcfusion.errors import ConfigError


def test_each_class_gives_its_share_to_validation() -> None:
    labels = [0] * 50 + [1] * 10 + [2] * 3
    train, val = stratified_split(labels, 0.2, seed=0)
    counts = np.bincount(np.asarray(labels)[val], minlength=3)
    assert counts.tolist() == [10, 2, 1]
    assert len(train) + len(val) == len(labels)


@given(
    sizes=st.lists(st.integers(2, 30), min_size=1, max_size=6),
    fraction=st.floats(0.01, 0.99),
    seed=st.integers(0, 100),
)
def test_every_class_is_on_both_sides_and_nothing_is_lost(
    sizes: list[int], fraction: float, seed: int
) -> None:
    labels = np.repeat(np.arange(len(sizes)), sizes)
    train, val = stratified_split(labels.tolist(), fraction, seed)
    assert sorted(np.concatenate([train, val]).tolist()) == list(range(len(labels)))
    for c in range(len(sizes)):
        assert np.any(labels[train] == c)
        assert np.any(labels[val] == c)
    assert np.all(np.diff(val) > 0)


def test_the_split_depends_on_the_seed_only() -> None:
    labels = [0] * 20 + [1] * 20
    a = stratified_split(labels, 0.3, seed=1)[1]
    assert np.array_equal(a, stratified_split(labels, 0.3, seed=1)[1])
    assert not np.array_equal(a, stratified_split(labels, 0.3, seed=2)[1])


@pytest.mark.parametrize("fraction", [0.0, 1.0, -0.2])
def test_a_fraction_outside_zero_one_is_refused(fraction: float) -> None:
    with pytest.raises(ConfigError, match="--val-fraction must be in"):
        stratified_split([0, 0, 1, 1], fraction)
