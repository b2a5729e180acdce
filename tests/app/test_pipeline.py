"""DetectionPipeline with the fake classifier: wiring, voting, filters, timing, errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from tests.fakes import BLUE, RED, FakeClassifier, by_colour

from lcfusion.adapters.formats.records import frame_json
from lcfusion.adapters.sim.synthetic_scene import Poster, SyntheticScene, make_scene
from lcfusion.app.pipeline import TIMING_STAGES, DetectionPipeline, PipelineConfig
from lcfusion.core.detection_metrics import box_iou
from lcfusion.core.frames import SensorFrame
from lcfusion.core.types import Prediction
from lcfusion.errors import ConfigError, ImageError


@pytest.fixture(scope="module")
def two_posters() -> SyntheticScene:
    """A red poster 1.5 m ahead-left and a blue one 2.5 m ahead-right."""
    return make_scene(
        [
            Poster(RED, 1.5, math.radians(15.0), 0.5, 0.5),
            Poster(BLUE, 2.5, math.radians(-12.0), 0.5, 0.5),
        ]
    )


def pipeline(scene: SyntheticScene, fake: FakeClassifier, **config: object) -> DetectionPipeline:
    return DetectionPipeline(
        fake, scene.camera, scene.extrinsic, PipelineConfig.model_validate(config)
    )


def test_closest_mode_recognises_only_the_nearest_poster(two_posters: SyntheticScene) -> None:
    fake = FakeClassifier(by_colour)
    result = pipeline(two_posters, fake).detect(two_posters.scan, two_posters.image)
    assert len(result.clusters) == 2
    (detection,) = result.detections
    truth = two_posters.truths[0]
    assert detection.label == "red poster"
    assert detection.distance_m == pytest.approx(truth.nearest_m, abs=1e-9)
    assert detection.distance_m == pytest.approx(1.5, abs=0.01)
    assert detection.bearing_rad == pytest.approx(math.radians(15.0), abs=math.radians(0.5))
    assert detection.cluster is result.selected[0]
    assert fake.n_crops == 3


def test_boxes_span_the_poster_and_stand_on_its_floor_line(two_posters: SyntheticScene) -> None:
    fake = FakeClassifier(by_colour)
    result = pipeline(two_posters, fake, selection="all").detect(
        two_posters.scan, two_posters.image
    )
    for detection, truth in zip(result.detections, two_posters.truths, strict=True):
        x0, _, x1, y1 = truth.box_xyxy
        width = x1 - x0
        assert len(detection.proposals) == 3
        heights = [box.height for box in detection.proposals]
        assert heights == sorted(heights)
        for box in detection.proposals:
            assert abs(box.x0 - x0) <= 0.1 * width
            assert abs(box.x1 - x1) <= 0.1 * width
            assert abs(box.y1 - y1) <= 2


def test_all_mode_sends_every_box_of_every_cluster_in_one_classify_call(
    two_posters: SyntheticScene,
) -> None:
    fake = FakeClassifier(by_colour)
    result = pipeline(two_posters, fake, selection="all").detect(
        two_posters.scan, two_posters.image
    )
    assert len(fake.calls) == 1
    assert len(fake.calls[0]) == 6
    assert result.n_forward_passes == 1
    assert [d.label for d in result.detections] == ["red poster", "blue poster"]
    assert [d.distance_m for d in result.detections] == pytest.approx([1.5, 2.5], abs=0.01)


def test_crops_are_views_into_the_image_not_copies(two_posters: SyntheticScene) -> None:
    fake = FakeClassifier(by_colour)
    pipeline(two_posters, fake).detect(two_posters.scan, two_posters.image)
    assert all(np.shares_memory(crop, two_posters.image) for crop in fake.calls[0])


SCRIPTED = [
    Prediction((("mug", 0.6), ("vase", 0.4))),
    Prediction((("vase", 0.5), ("mug", 0.1))),
    Prediction((("vase", 0.5), ("mug", 0.2))),
]


#: The thesis' mode: the voted box is the reported one.
VOTED = {"mode": "thesis"}


def test_cumulative_voting_sums_over_boxes_and_picks_the_labels_best_box(
    two_posters: SyntheticScene,
) -> None:
    result = pipeline(two_posters, FakeClassifier(SCRIPTED), proposals=VOTED).detect(
        two_posters.scan, two_posters.image
    )
    (detection,) = result.detections
    assert detection.label == "vase"
    assert detection.score == pytest.approx(1.4)
    assert detection.probability == pytest.approx(0.5)
    assert detection.box == detection.proposals[1]
    assert detection.scheme == "cumulative"


def test_simple_voting_takes_the_highest_top1(two_posters: SyntheticScene) -> None:
    result = pipeline(
        two_posters, FakeClassifier(SCRIPTED), voting="simple", proposals=VOTED
    ).detect(two_posters.scan, two_posters.image)
    (detection,) = result.detections
    assert (detection.label, detection.score, detection.box) == (
        "mug",
        pytest.approx(0.6),
        detection.proposals[0],
    )
    assert detection.scheme == "simple"


def test_top_k_setting_reaches_the_classifier(two_posters: SyntheticScene) -> None:
    fake = FakeClassifier(by_colour)
    pipeline(two_posters, fake, top_k=2).detect(two_posters.scan, two_posters.image)
    assert fake.top_ks == [2]


def test_interest_labels_keep_only_the_objects_of_interest(two_posters: SyntheticScene) -> None:
    fake = FakeClassifier(by_colour, labels=("red poster", "blue poster"))
    result = pipeline(two_posters, fake, selection="all", interest_labels=["blue poster"]).detect(
        two_posters.scan, two_posters.image
    )
    assert [d.label for d in result.detections] == ["blue poster"]
    assert len(result.selected) == 2


def test_unknown_interest_label_is_a_config_error(two_posters: SyntheticScene) -> None:
    fake = FakeClassifier(by_colour, labels=("red poster", "blue poster"))
    with pytest.raises(ConfigError, match="green poster"):
        pipeline(two_posters, fake, interest_labels=["green poster"])


def test_min_score_drops_detections_scoring_below_it(two_posters: SyntheticScene) -> None:
    fake = FakeClassifier(by_colour)
    kept = pipeline(two_posters, fake, min_score=2.4).detect(two_posters.scan, two_posters.image)
    dropped = pipeline(two_posters, fake, min_score=2.41).detect(
        two_posters.scan, two_posters.image
    )
    assert [d.score for d in kept.detections] == [pytest.approx(2.4)]
    assert dropped.detections == []


def test_timing_reports_every_stage_in_milliseconds(two_posters: SyntheticScene) -> None:
    result = pipeline(two_posters, FakeClassifier(by_colour)).detect(
        two_posters.scan, two_posters.image
    )
    assert tuple(result.timing_ms) == TIMING_STAGES
    assert all(ms >= 0.0 for ms in result.timing_ms.values())
    stages = sum(ms for stage, ms in result.timing_ms.items() if stage != "total")
    assert stages <= result.timing_ms["total"] + 1e-6
    assert result.timing_ms["total"] < 5_000.0


def test_image_of_another_size_than_the_camera_is_an_image_error(
    two_posters: SyntheticScene,
) -> None:
    small = two_posters.image[:240, :320]
    with pytest.raises(ImageError, match=r"320x240 px but the camera model is 640x480"):
        pipeline(two_posters, FakeClassifier(by_colour)).detect(two_posters.scan, small)


def test_non_rgb_image_is_an_image_error(two_posters: SyntheticScene) -> None:
    grey = two_posters.image[..., 0]
    with pytest.raises(ImageError, match="uint8 H×W×3"):
        pipeline(two_posters, FakeClassifier(by_colour)).detect(two_posters.scan, grey)


def test_objects_outside_the_camera_view_are_never_classified() -> None:
    scene = make_scene([Poster(RED, 2.0, math.radians(60.0), 0.5, 0.5)])
    fake = FakeClassifier(by_colour)
    result = pipeline(scene, fake, selection="all").detect(scene.scan, scene.image)
    assert len(result.clusters) == 1
    assert result.detections == []
    assert fake.calls == []
    assert result.n_forward_passes == 0


def test_without_an_image_only_the_localisation_runs(two_posters: SyntheticScene) -> None:
    fake = FakeClassifier(by_colour)
    result = pipeline(two_posters, fake)(SensorFrame(0.0, two_posters.scan))
    assert len(result.clusters) == 2
    assert result.clusters[0].pixel_span_u is not None
    assert (result.selected, result.detections, fake.calls) == ([], [], [])


def test_json_record_follows_the_detect_contract(two_posters: SyntheticScene) -> None:
    result = pipeline(two_posters, FakeClassifier(by_colour), selection="all").detect(
        two_posters.scan, two_posters.image
    )
    record = json.loads(frame_json(result))
    assert set(record) == {"stamp", "clusters", "detections", "timing_ms"}
    first = record["detections"][0]
    assert {"label", "score", "distance_m", "bearing_rad", "box_xyxy", "proposals"} <= set(first)
    assert first["label"] == "red poster"
    assert first["box_xyxy"] == result.detections[0].box.as_xyxy()
    assert len(first["proposals"]) == 3
    assert all(len(box) == 4 and all(isinstance(v, int) for v in box) for box in first["proposals"])
    cluster = record["clusters"][0]
    assert {"centroid", "nearest_m", "n_points"} <= set(cluster)
    assert cluster["centroid"] == pytest.approx(result.clusters[0].centroid_laser_m[:2].tolist())
    assert cluster["n_points"] == result.clusters[0].n_points


def test_refined_mode_reports_a_box_fitting_the_poster_labelled_by_the_voted_boxes(
    two_posters: SyntheticScene,
) -> None:
    fake = FakeClassifier(by_colour)
    result = pipeline(two_posters, fake, selection="all").detect(
        two_posters.scan, two_posters.image
    )
    default = pipeline(
        two_posters, FakeClassifier(by_colour), selection="all", proposals=VOTED
    ).detect(two_posters.scan, two_posters.image)
    assert fake.n_crops == 6  # the three default boxes of each poster, as without refinement
    for refined, plain, truth in zip(
        result.detections, default.detections, two_posters.truths, strict=True
    ):
        assert refined.label == plain.label
        assert refined.proposals == plain.proposals
        assert refined.box not in refined.proposals
        assert box_iou(refined.box.as_xyxy(), truth.box_xyxy) > box_iou(
            plain.box.as_xyxy(), truth.box_xyxy
        )
        assert box_iou(refined.box.as_xyxy(), truth.box_xyxy) >= 0.8
        assert refined.classified_box == plain.box  # the crop the label was voted on
        assert plain.voted_box is None


@pytest.mark.parametrize("mode", ["refined", "thesis"])
def test_a_cluster_whose_boxes_all_fall_outside_the_image_has_no_detection(
    two_posters: SyntheticScene, mode: str
) -> None:
    fake = FakeClassifier(by_colour)
    # The floor 5 m below the scan plane puts every floor-standing box below the image.
    config = {"selection": "all", "proposals": {"mode": mode, "laser_height_m": 5.0}}
    result = pipeline(two_posters, fake, **config).detect(two_posters.scan, two_posters.image)
    assert result.clusters
    assert result.detections == []
    assert fake.n_crops == 0


@pytest.mark.parametrize(("classify", "crops"), [("refined", 1), ("both", 4)])
def test_refinement_classify_chooses_the_crops_of_the_vote(
    two_posters: SyntheticScene, classify: str, crops: int
) -> None:
    fake = FakeClassifier(by_colour)
    config = {"proposals": {"mode": "refined", "refinement": {"classify": classify}}}
    (detection,) = (
        pipeline(two_posters, fake, **config).detect(two_posters.scan, two_posters.image).detections
    )
    assert fake.n_crops == crops
    assert detection.label == "red poster"
    assert detection.box == detection.proposals[0]
