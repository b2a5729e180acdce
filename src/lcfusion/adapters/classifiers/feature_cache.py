"""A disk cache of a frozen network's features, keyed by image content and augmentation.

Fine-tuning a head on frozen features spends nearly all its time in the network; run it
again on the same crops (another epoch count, one more class) and the cache answers instead.
One ``.npy`` file per (model, image, augmentation): the key hashes the model's identity
(its weights and preprocessing, :attr:`FeatureCache.model_key`), the decoded pixels (so a
re-encoded file still hits) and the augmentation's parameters. Files are written atomically;
an unreadable or mis-shaped entry counts as a miss and is computed again.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from lcfusion.core.augmentation import Augmentation
from lcfusion.core.types import UInt8Image
from lcfusion.errors import ClassifierError

__all__ = ["FeatureCache", "image_digest"]

#: Features of a batch of items: (N, D) float32.
Features = NDArray[np.float32]


def image_digest(image: UInt8Image) -> str:
    """SHA-256 of an image's shape and pixels (hex)."""
    digest = hashlib.sha256(repr(image.shape).encode())
    digest.update(np.ascontiguousarray(image).tobytes())
    return digest.hexdigest()


class FeatureCache:
    """Features of (image, augmentation) items under ``directory / model_key``.

    Args:
        directory: the cache's root folder (created on the first write).
        model_key: identifies the feature network; different keys never share entries.
        dim: the feature length D.

    Attributes:
        hits: items answered from disk so far.
        misses: items computed so far.
    """

    def __init__(self, directory: Path, model_key: str, dim: int) -> None:
        self._folder = directory / model_key
        self._dim = dim
        self.hits = 0
        self.misses = 0

    def key(self, digest: str, augmentation: Augmentation) -> str:
        """The entry name of an image (by :func:`image_digest`) under an augmentation."""
        text = json.dumps({"image": digest, "augmentation": augmentation.to_dict()}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:32]

    def _read(self, key: str) -> Features | None:
        path = self._folder / f"{key}.npy"
        try:
            vector = np.load(path, allow_pickle=False)
        except (OSError, ValueError):
            return None
        if vector.shape != (self._dim,) or vector.dtype != np.float32:
            return None
        result: Features = vector
        return result

    def _write(self, key: str, vector: Features) -> None:
        self._folder.mkdir(parents=True, exist_ok=True)
        path = self._folder / f"{key}.npy"
        partial = path.with_name(f".{key}.{os.getpid()}.partial.npy")
        np.save(partial, vector, allow_pickle=False)
        partial.replace(path)

    def features(
        self,
        items: Sequence[tuple[str, Augmentation]],
        compute: Callable[[Sequence[int]], Features],
    ) -> Features:
        """(N, D) features of ``items`` (``(image digest, augmentation)`` pairs), in order.

        ``compute(indices)`` returns the (len(indices), D) features of the items at those
        indices; it is called once, for the items the cache does not hold, and not at all
        when it holds every one.
        """
        keys = [self.key(digest, augmentation) for digest, augmentation in items]
        out = np.zeros((len(items), self._dim), dtype=np.float32)
        missing: list[int] = []
        for i, key in enumerate(keys):
            cached = self._read(key)
            if cached is None:
                missing.append(i)
            else:
                out[i] = cached
        self.hits += len(items) - len(missing)
        self.misses += len(missing)
        if missing:
            computed = np.asarray(compute(missing), dtype=np.float32)
            if computed.shape != (len(missing), self._dim):
                raise ClassifierError(
                    f"feature function returned {computed.shape}, expected "
                    f"({len(missing)}, {self._dim})"
                )
            for row, i in enumerate(missing):
                out[i] = computed[row]
                self._write(keys[i], computed[row])
        return out
