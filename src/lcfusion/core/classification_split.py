"""Stratified train/validation splits of a labelled image set."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from lcfusion.core.types import IntArray
from lcfusion.errors import ConfigError

__all__ = ["stratified_split"]


def stratified_split(
    labels: Sequence[int], val_fraction: float, seed: int = 0
) -> tuple[IntArray, IntArray]:
    """Indices of the training and validation items, the same fraction of every class held out.

    Each class with n items gives ``round(n · val_fraction)`` of them to validation, at least
    one and at most n − 1 (so every class is both trained on and checked), drawn at random
    with ``seed``. Both index arrays are sorted.

    Preconditions: every class has at least two items (the caller says which has not).

    Raises:
        ConfigError: ``val_fraction`` not in (0, 1).
    """
    if not 0.0 < val_fraction < 1.0:
        raise ConfigError(f"--val-fraction must be in (0, 1), got {val_fraction}")
    rng = np.random.default_rng(seed)
    items = np.asarray(labels, dtype=np.int64)
    val: list[int] = []
    for label in np.unique(items):
        members = np.flatnonzero(items == label)
        n_val = min(max(1, round(len(members) * val_fraction)), len(members) - 1)
        val.extend(int(i) for i in rng.permutation(members)[:n_val])
    val_idx = np.sort(np.asarray(val, dtype=np.int64))
    train_idx = np.setdiff1d(np.arange(len(items), dtype=np.int64), val_idx)
    return train_idx, val_idx
