"""The FakeClassifier used by app-layer tests implements the Classifier port faithfully."""

from __future__ import annotations

import numpy as np
import pytest
from tests.fakes import FakeClassifier

from lcfusion.core.ports import Classifier
from lcfusion.core.types import Prediction

CUP = Prediction((("cup", 0.7), ("espresso", 0.2), ("bowl", 0.1)))
CAT = Prediction((("tabby", 0.9), ("cup", 0.1)))


def crop(value: int) -> np.ndarray:
    return np.full((4, 5, 3), value, dtype=np.uint8)


def test_scripted_predictions_are_handed_out_one_per_crop_across_calls() -> None:
    fake = FakeClassifier([CUP, CAT, CUP])
    assert isinstance(fake, Classifier)
    assert fake.classify([crop(0), crop(1)]) == [CUP, CAT]
    assert fake.classify([crop(2)], top_k=1) == [Prediction((("cup", 0.7),))]
    assert len(fake.calls) == 2
    assert fake.n_crops == 3
    assert fake.top_ks == [5, 1]
    assert tuple(fake.labels) == ("cup", "espresso", "bowl", "tabby")
    with pytest.raises(AssertionError, match=r"scripted 3 predictions, but crop number 4"):
        fake.classify([crop(3)])


def test_a_response_function_sees_each_crop() -> None:
    fake = FakeClassifier(lambda c: CAT if c[0, 0, 0] > 100 else CUP, labels=["cup", "tabby"])
    dark, bright = crop(0), crop(200)
    assert [p.top1[0] for p in fake.classify([dark, bright, dark])] == ["cup", "tabby", "cup"]
    assert fake.calls[0][1] is bright
    assert fake.name == "fake"
