"""Accuracy, per-class precision/recall and the confusion of whole-crop answers."""

from __future__ import annotations

from lcfusion.core.classification_metrics import score_classification


def test_scores_by_hand() -> None:
    truth = ["a", "a", "a", "b", "b", "c"]
    answers = ["a", "a", "b", "b", "unknown", "a"]
    scores = score_classification(["a", "b", "c"], truth, answers)
    assert scores.predicted_labels == ("a", "b", "c", "unknown")
    assert scores.confusion.tolist() == [[2, 1, 0, 0], [0, 1, 0, 1], [1, 0, 0, 0]]
    assert scores.accuracy == 3 / 6
    assert scores.precision == {"a": 2 / 3, "b": 1 / 2, "c": None}
    assert scores.recall == {"a": 2 / 3, "b": 1 / 2, "c": 0.0}
