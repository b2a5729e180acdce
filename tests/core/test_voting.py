"""Voting: the thesis' Table 3.5 → 3.6 example and the tie rules."""

from __future__ import annotations

import pytest

from lcfusion.core.types import Prediction
from lcfusion.core.voting import VotingScheme, cumulative_scores, vote
from lcfusion.errors import VotingError

#: Thesis Table 3.5: the top-5 (percent) of the three boxes proposed for one cluster.
TABLE_3_5 = [
    Prediction(
        (
            ("traffic light", 64.87),
            ("loudspeaker", 23.44),
            ("oscilloscope", 1.94),
            ("digital clock", 0.96),
            ("cassette player", 0.74),
        )
    ),
    Prediction(
        (
            ("loudspeaker", 72.32),
            ("traffic light", 5.04),
            ("switch", 4.05),
            ("face powder", 2.13),
            ("lipstick", 1.99),
        )
    ),
    Prediction(
        (
            ("traffic light", 71.67),
            ("loudspeaker", 13.30),
            ("spotlight", 1.57),
            ("switch", 1.14),
            ("knee pad", 0.77),
        )
    ),
]


def test_cumulative_scores_reproduce_thesis_table_3_6() -> None:
    scores = cumulative_scores(TABLE_3_5)
    assert scores["traffic light"] == pytest.approx(141.58)
    assert scores["loudspeaker"] == pytest.approx(109.06)
    assert scores["switch"] == pytest.approx(5.19)
    assert scores["oscilloscope"] == pytest.approx(1.94)
    assert len(scores) == 10


def test_cumulative_vote_picks_traffic_light_in_box_3() -> None:
    result = vote(TABLE_3_5, VotingScheme.CUMULATIVE)
    assert result.label == "traffic light"
    assert result.score == pytest.approx(141.58)
    assert result.box_index == 2
    assert result.probability == pytest.approx(71.67)


def test_simple_vote_picks_loudspeaker_in_box_2() -> None:
    result = vote(TABLE_3_5, "simple")
    assert (result.label, result.box_index) == ("loudspeaker", 1)
    assert result.score == pytest.approx(72.32)


def test_cumulative_tie_goes_to_the_higher_single_probability() -> None:
    boxes = [Prediction((("a", 0.5), ("b", 0.3))), Prediction((("b", 0.4), ("a", 0.2)))]
    # a: 0.7 (best 0.5), b: 0.7 (best 0.4) → a.
    assert vote(boxes).label == "a"


def test_cumulative_full_tie_goes_to_the_earlier_box_then_the_label() -> None:
    boxes = [Prediction((("zebra", 0.5),)), Prediction((("ant", 0.5),))]
    assert vote(boxes).label == "zebra"
    same_box = [Prediction((("zebra", 0.5), ("ant", 0.5)))]
    assert vote(same_box).label == "ant"


def test_simple_tie_goes_to_the_earliest_box() -> None:
    boxes = [Prediction((("a", 0.6),)), Prediction((("b", 0.6),))]
    assert vote(boxes, "simple").box_index == 0


@pytest.mark.parametrize(
    ("predictions", "message"),
    [
        ([], "at least one box prediction"),
        ([Prediction(())], "empty top-k"),
        ([Prediction((("a", -0.1),))], "must be finite and >= 0"),
        ([Prediction((("a", float("nan")),))], "must be finite and >= 0"),
    ],
)
def test_invalid_predictions_raise(predictions: list[Prediction], message: str) -> None:
    with pytest.raises(VotingError, match=message):
        vote(predictions)


def test_unknown_scheme_raises() -> None:
    with pytest.raises(VotingError, match="unknown voting scheme 'majority'"):
        vote(TABLE_3_5, "majority")
