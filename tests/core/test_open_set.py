"""The open-set rule (unknown below a threshold) and the threshold chosen on validation."""

from __future__ import annotations

import numpy as np
import pytest

from lcfusion.core.open_set import (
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


def test_the_threshold_is_halfway_between_chance_and_the_validation_quantile() -> None:
    top1 = np.linspace(0.5, 0.99, 100)
    correct = np.ones(100, dtype=bool)
    threshold = choose_unknown_threshold(top1, correct, n_classes=4, reject_fraction=0.05)
    quantile = top1[4]  # five of the hundred lie at or below it
    assert threshold == pytest.approx((quantile + 0.25) / 2)
    assert np.count_nonzero(top1 < threshold) == 0


def test_wrong_answers_do_not_move_the_threshold() -> None:
    top1 = np.array([0.9, 0.8, 0.95, 0.3, 0.2])
    correct = np.array([True, True, True, False, False])
    threshold = choose_unknown_threshold(top1, correct, n_classes=2, reject_fraction=0.0)
    assert threshold == pytest.approx((0.8 + 0.5) / 2)


def test_few_crops_take_their_smallest_correct_probability() -> None:
    top1 = np.array([0.97, 0.91, 0.99])
    assert choose_unknown_threshold(top1, np.ones(3, bool), n_classes=5) == pytest.approx(0.555)


def test_the_threshold_stays_between_chance_and_below_a_saturated_softmax() -> None:
    assert choose_unknown_threshold(np.ones(10), np.ones(10, bool), 2) == 0.75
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


def test_prototypes_are_unit_mean_directions_and_similarity_is_the_best_cosine() -> None:
    from lcfusion.core.open_set import class_prototypes, prototype_similarity

    features = np.array([[2.0, 0.0], [4.0, 0.0], [0.0, 3.0]])
    prototypes = class_prototypes(features, np.array([0, 0, 1]), 2)
    np.testing.assert_allclose(prototypes, [[1.0, 0.0], [0.0, 1.0]])
    similarity = prototype_similarity(np.array([[1.0, 1.0], [5.0, 0.0], [-1.0, 0.0]]), prototypes)
    np.testing.assert_allclose(similarity, [np.sqrt(0.5), 1.0, 0.0])


def test_the_novelty_gate_sits_between_negatives_and_validation_crops() -> None:
    from lcfusion.core.open_set import choose_novelty_gate

    validation = np.linspace(0.6, 0.9, 100)
    gate = choose_novelty_gate(validation, np.array([0.1, 0.3]), reject_fraction=0.0)
    assert gate == pytest.approx((0.6 + 0.3) / 2)
    # Overlapping negatives: the validation crops keep their recall.
    assert choose_novelty_gate(validation, np.array([0.95]), reject_fraction=0.0) == 0.6
