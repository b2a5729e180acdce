"""The open-set rule (unknown below a threshold) and the threshold chosen on validation."""

from __future__ import annotations

import numpy as np
import pytest

from lcfusion.core.open_set import (
    MAX_THRESHOLD,
    UNKNOWN_LABEL,
    choose_unknown_threshold,
    open_set_predictions,
)
from lcfusion.errors import ClassifierError

LABELS = ("dock", "pallet", "robot")


def test_a_crop_below_the_threshold_is_unknown_and_keeps_its_class_scores_after() -> None:
    probs = np.array([[0.5, 0.3, 0.2], [0.9, 0.06, 0.04]])
    unsure, sure = open_set_predictions(probs, LABELS, k=3, threshold=0.6)
    assert unsure.top_k == ((UNKNOWN_LABEL, 0.6), ("dock", 0.5), ("pallet", 0.3))
    assert sure.top_k == (("dock", 0.9), (UNKNOWN_LABEL, 0.6), ("pallet", 0.06))


def test_a_class_scoring_exactly_the_threshold_is_kept() -> None:
    (prediction,) = open_set_predictions(np.array([[0.6, 0.4, 0.0]]), LABELS, 1, 0.6)
    assert prediction.top1 == ("dock", 0.6)


@pytest.mark.parametrize("threshold", [0.0, 1.0, -0.1, 1.5])
def test_a_threshold_outside_zero_one_is_refused(threshold: float) -> None:
    with pytest.raises(ClassifierError, match="unknown threshold must be in"):
        open_set_predictions(np.array([[1.0, 0.0, 0.0]]), LABELS, 1, threshold)


def test_the_threshold_rejects_at_most_the_given_fraction_of_correct_crops() -> None:
    top1 = np.linspace(0.5, 0.99, 100)
    correct = np.ones(100, dtype=bool)
    threshold = choose_unknown_threshold(top1, correct, n_classes=3, reject_fraction=0.05)
    assert np.count_nonzero(top1 < threshold) <= 5
    assert np.count_nonzero(top1 < threshold) >= 4  # the highest such threshold
    assert threshold in top1


def test_wrong_answers_do_not_move_the_threshold() -> None:
    top1 = np.array([0.9, 0.8, 0.95, 0.3, 0.2])
    correct = np.array([True, True, True, False, False])
    assert choose_unknown_threshold(top1, correct, n_classes=2, reject_fraction=0.0) == 0.8


def test_few_crops_give_their_smallest_correct_probability() -> None:
    top1 = np.array([0.97, 0.91, 0.99])
    assert choose_unknown_threshold(top1, np.ones(3, bool), n_classes=5) == 0.91


def test_the_threshold_stays_between_chance_and_below_a_saturated_softmax() -> None:
    assert choose_unknown_threshold(np.ones(10), np.ones(10, bool), 5) == MAX_THRESHOLD
    assert choose_unknown_threshold(np.full(10, 0.1), np.ones(10, bool), 4) == 0.25
    assert choose_unknown_threshold(np.full(3, 0.9), np.zeros(3, bool), 4) == 0.25


def test_threshold_inputs_are_checked() -> None:
    with pytest.raises(ClassifierError, match=">= 2 classes"):
        choose_unknown_threshold(np.ones(2), np.ones(2, bool), 1)
    with pytest.raises(ClassifierError, match="reject_fraction"):
        choose_unknown_threshold(np.ones(2), np.ones(2, bool), 2, reject_fraction=1.0)
    with pytest.raises(ClassifierError, match="must be"):
        choose_unknown_threshold(np.ones(2), np.ones(3, bool), 2)


@pytest.mark.parametrize("threshold", [0.0, 1.0])
def test_a_model_spec_refuses_a_threshold_outside_zero_one(threshold: float) -> None:
    from lcfusion.core.preprocessing import ModelSpec, Preprocessing

    with pytest.raises(ClassifierError, match="unknown_threshold must be in"):
        ModelSpec("m", LABELS, Preprocessing.imagenet(), unknown_threshold=threshold)
