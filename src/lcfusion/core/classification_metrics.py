"""How well a classifier labels whole crops: accuracy, per-class precision/recall, confusion."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lcfusion.core.types import IntArray

__all__ = ["ClassificationScores", "score_classification"]


@dataclass(frozen=True, eq=False)
class ClassificationScores:
    """Scores of predicted against true labels.

    Attributes:
        labels: the true classes (rows of ``confusion``), in the model's order.
        predicted_labels: the columns of ``confusion``: ``labels`` and, when some crop got an
            answer outside them (``unknown``), those answers after, sorted.
        confusion: (len(labels), len(predicted_labels)) counts: truth × answer.
        accuracy: fraction of crops answered with their true label.
        precision: per class, the fraction of its answers that were right (``None`` when the
            class was never answered).
        recall: per class, the fraction of its crops answered right (``None`` without crops).
    """

    labels: tuple[str, ...]
    predicted_labels: tuple[str, ...]
    confusion: IntArray
    accuracy: float
    precision: dict[str, float | None]
    recall: dict[str, float | None]


def score_classification(
    labels: Sequence[str], truth: Sequence[str], answers: Sequence[str]
) -> ClassificationScores:
    """Score ``answers`` against ``truth`` (same length, truth within ``labels``).

    Preconditions: ``truth`` is not empty and every entry is one of ``labels``.
    """
    classes = tuple(labels)
    extra = tuple(sorted({a for a in answers if a not in classes}))
    columns = classes + extra
    column = {label: j for j, label in enumerate(columns)}
    confusion = np.zeros((len(classes), len(columns)), dtype=np.int64)
    for true, answer in zip(truth, answers, strict=True):
        confusion[column[true], column[answer]] += 1
    diagonal = np.diag(confusion[:, : len(classes)])
    answered = confusion[:, : len(classes)].sum(axis=0)
    actual = confusion.sum(axis=1)
    precision = {
        c: (float(diagonal[i] / answered[i]) if answered[i] else None)
        for i, c in enumerate(classes)
    }
    recall = {
        c: (float(diagonal[i] / actual[i]) if actual[i] else None) for i, c in enumerate(classes)
    }
    return ClassificationScores(
        labels=classes,
        predicted_labels=columns,
        confusion=confusion,
        accuracy=float(diagonal.sum() / max(1, len(truth))),
        precision=precision,
        recall=recall,
    )
