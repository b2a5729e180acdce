"""Classifying less: reuse of an unmoved cluster's predictions (opt-in), identical boxes once."""

from __future__ import annotations

import dataclasses
import math

import pytest
from tests.fakes import BLUE, RED, FakeClassifier, by_colour

from lcfusion.adapters.sim.synthetic_scene import Poster, SyntheticScene, make_scene
from lcfusion.app.pipeline import DetectionPipeline, PipelineConfig, ReuseConfig
from lcfusion.core.box_refinement import refine_box
from lcfusion.core.frames import FrameResult
from lcfusion.core.types import LaserScan


def scene(red_distance_m: float = 1.5) -> SyntheticScene:
    return make_scene(
        [
            Poster(RED, red_distance_m, math.radians(15.0), 0.5, 0.5),
            Poster(BLUE, 2.5, math.radians(-12.0), 0.5, 0.5),
        ]
    )


@pytest.fixture(scope="module")
def still() -> SyntheticScene:
    return scene()


def at(scan: LaserScan, stamp_s: float) -> LaserScan:
    return dataclasses.replace(scan, stamp_s=stamp_s)


def pipeline(
    world: SyntheticScene, fake: FakeClassifier, reuse: bool, **config: object
) -> DetectionPipeline:
    settings = PipelineConfig.model_validate(
        {"selection": "all", "reuse": {"enabled": reuse, "max_age_s": 1.0}, **config}
    )
    return DetectionPipeline(fake, world.camera, world.extrinsic, settings)


def summary(result: FrameResult) -> list[tuple[str, float, list[int]]]:
    return [(d.label, d.score, d.box.as_xyxy()) for d in result.detections]


def test_reuse_is_off_by_default() -> None:
    assert PipelineConfig().reuse == ReuseConfig()
    assert not ReuseConfig().enabled


def test_without_reuse_every_frame_is_classified(still: SyntheticScene) -> None:
    fake = FakeClassifier(by_colour)
    detector = pipeline(still, fake, reuse=False)
    for k in range(3):
        assert detector.detect(at(still.scan, 0.1 * k), still.image).n_reused == 0
    assert len(fake.calls) == 3


def test_static_scene_is_classified_once_with_identical_detections(
    still: SyntheticScene,
) -> None:
    fake, reference = FakeClassifier(by_colour), FakeClassifier(by_colour)
    reusing = pipeline(still, fake, reuse=True)
    fresh = pipeline(still, reference, reuse=False)
    results = [reusing.detect(at(still.scan, 0.1 * k), still.image) for k in range(4)]
    assert len(fake.calls) == 1
    assert [r.n_forward_passes for r in results] == [1, 0, 0, 0]
    assert [r.n_reused for r in results] == [0, 2, 2, 2]
    expected = summary(fresh.detect(still.scan, still.image))
    assert len(expected) == 2
    assert all(summary(r) == expected for r in results)


@pytest.mark.parametrize(("classify", "refined_per_frame"), [("proposals", 0), ("both", 2)])
def test_a_reused_cluster_keeps_its_refined_box_unless_the_refined_crop_is_classified(
    still: SyntheticScene,
    monkeypatch: pytest.MonkeyPatch,
    classify: str,
    refined_per_frame: int,
) -> None:
    from lcfusion.app import pipeline as module

    calls: list[int] = []

    def counted(*args: object, **kwargs: object) -> object:
        calls.append(1)
        return refine_box(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(module, "refine_box", counted)
    detector = pipeline(
        still,
        FakeClassifier(by_colour),
        reuse=True,
        proposals={"refinement": {"classify": classify}},
    )
    first = detector.detect(at(still.scan, 0.0), still.image)
    assert len(calls) == 2  # one refined box per poster
    later = [detector.detect(at(still.scan, 0.1 * k), still.image) for k in (1, 2)]
    assert len(calls) == 2 + 2 * refined_per_frame
    assert all(r.n_reused == 2 for r in later)
    assert all(summary(r) == summary(first) for r in later)
    assert all(d.voted_box is not None for d in first.detections) == (classify == "proposals")


def test_a_moved_object_is_classified_again_and_only_it(still: SyntheticScene) -> None:
    fake = FakeClassifier(by_colour)
    detector = pipeline(still, fake, reuse=True)
    detector.detect(at(still.scan, 0.0), still.image)
    moved = scene(red_distance_m=1.7)
    result = detector.detect(at(moved.scan, 0.1), moved.image)
    assert len(fake.calls) == 2
    assert len(fake.calls[1]) == 3  # the red poster's three boxes; the blue one is reused
    assert result.n_reused == 1
    assert [d.label for d in result.detections] == ["red poster", "blue poster"]


def test_predictions_older_than_max_age_are_recomputed(still: SyntheticScene) -> None:
    fake = FakeClassifier(by_colour)
    detector = pipeline(still, fake, reuse=True)
    for stamp in (0.0, 0.5, 1.0, 1.5, 2.6):
        detector.detect(at(still.scan, stamp), still.image)
    # 0.0 classifies; 0.5 and 1.0 reuse (age ≤ 1 s); 1.5 is 1.5 s old: recomputed; 2.6 too.
    assert len(fake.calls) == 3


def test_a_stamp_going_backwards_is_not_a_hit(still: SyntheticScene) -> None:
    fake = FakeClassifier(by_colour)
    detector = pipeline(still, fake, reuse=True)
    detector.detect(at(still.scan, 5.0), still.image)
    detector.detect(at(still.scan, 4.0), still.image)
    assert len(fake.calls) == 2


def test_forgetting_the_cache_classifies_the_next_frame(still: SyntheticScene) -> None:
    fake = FakeClassifier(by_colour)
    detector = pipeline(still, fake, reuse=True)
    detector.detect(at(still.scan, 0.0), still.image)
    detector.forget_classifications()
    detector.detect(at(still.scan, 0.1), still.image)
    assert len(fake.calls) == 2


@pytest.mark.parametrize("bad", [{"max_motion_m": 0.0}, {"max_age_s": -1.0}, {"other": 1}])
def test_invalid_reuse_settings_are_rejected(bad: dict[str, float]) -> None:
    with pytest.raises(ValueError, match="reuse"):
        PipelineConfig.model_validate({"reuse": {"enabled": True, **bad}})


def test_reuse_settings_load_from_a_detector_file_mapping() -> None:
    config = PipelineConfig.model_validate({"reuse": {"enabled": True, "max_motion_m": 0.1}})
    assert config.reuse.enabled
    assert config.reuse.max_motion_m == 0.1


def test_identical_boxes_are_classified_once_and_each_gets_the_prediction(
    still: SyntheticScene,
) -> None:
    # Box heights far beyond the image: all three boxes clamp to the same rectangle.
    fake = FakeClassifier(by_colour)
    detector = pipeline(
        still, fake, reuse=False, selection="closest", proposals={"heights": [2e3, 3e3, 4e3]}
    )
    (detection,) = detector.detect(still.scan, still.image).detections
    assert len({tuple(box.as_xyxy()) for box in detection.proposals}) == 1
    assert len(detection.proposals) == 3
    assert [len(crops) for crops in fake.calls] == [1]
    assert detection.label == "red poster"
    assert detection.score == pytest.approx(3 * 0.8)
