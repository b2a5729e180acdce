"""lcfusion's values as Foxglove messages: hand-checked numbers, each valid against its schema."""

from __future__ import annotations

import base64
import json
import math

import cv2
import jsonschema
import numpy as np
import pytest

from lcfusion.adapters.foxglove import messages, schema_document
from lcfusion.core.frames import FrameResult
from lcfusion.core.types import BoxProposal, Cluster, Detection, LaserScan, Pose2D, Transform3D
from lcfusion.errors import FormatError


def _cluster(label: int, x_m: float, y_m: float, width_m: float) -> Cluster:
    points = np.array([[x_m, y_m - width_m / 2, 0.0], [x_m, y_m + width_m / 2, 0.0]])
    bearing = math.atan2(y_m, x_m)
    return Cluster(
        label=label,
        points_laser_m=points,
        points_camera_m=points,
        beam_index=np.arange(2, dtype=np.int64),
        centroid_laser_m=points.mean(axis=0),
        nearest_m=math.hypot(x_m, y_m),
        bearing_min_rad=bearing,
        bearing_max_rad=bearing,
        width_m=width_m,
    )


def _detection(cluster: Cluster, label: str, score: float, box: BoxProposal) -> Detection:
    return Detection(
        label, score, box, (box,), cluster.nearest_m, cluster.bearing_rad, cluster, "simple", score
    )


def _valid(message: messages.FoxgloveMessage, schema: str) -> messages.FoxgloveMessage:
    jsonschema.validate(message, schema_document(schema))
    return message


def test_timestamps_split_seconds_into_sec_and_nanoseconds() -> None:
    assert messages.timestamp(12.25) == {"sec": 12, "nsec": 250_000_000}
    assert messages.timestamp(1.9999999999) == {"sec": 2, "nsec": 0}  # rounding carries
    assert messages.nanoseconds(1000.1) == 1_000_100_000_000


@pytest.mark.parametrize("stamp_s", [-0.5, math.nan, math.inf])
def test_negative_or_non_finite_stamps_are_refused(stamp_s: float) -> None:
    with pytest.raises(FormatError, match=r"must be finite and >= 0 s"):
        messages.timestamp(stamp_s)


def test_scene_update_has_a_cube_and_label_per_cluster_in_the_laser_frame() -> None:
    near, far = _cluster(0, 2.0, 0.5, 0.4), _cluster(1, 4.0, -1.0, 0.0)
    carton = _detection(near, "carton", 0.8123, BoxProposal(10, 20, 60, 90, cluster_label=0))
    result = FrameResult(3.5, clusters=(near, far), detections=(carton,))
    update = _valid(messages.scene_update(result, "laser", 0.5), "foxglove.SceneUpdate")
    assert update["deletions"] == [
        {"timestamp": {"sec": 3, "nsec": 500_000_000}, "type": 1, "id": ""}
    ]
    first, second = update["entities"]  # type: ignore[misc]
    assert [first["id"], second["id"]] == ["cluster-0", "cluster-1"]
    assert first["frame_id"] == "laser"
    assert first["lifetime"] == {"sec": 0, "nsec": 500_000_000}
    (cube,) = first["cubes"]
    assert cube["pose"]["position"] == pytest.approx({"x": 2.0, "y": 0.5, "z": 0.0})
    assert cube["size"] == pytest.approx({"x": 0.4, "y": 0.4, "z": messages.BOX_HEIGHT_M})
    (text,) = first["texts"]
    assert text["text"] == "carton 0.81"
    assert text["pose"]["position"]["z"] > messages.BOX_HEIGHT_M / 2
    assert {m["key"]: m["value"] for m in first["metadata"]} == {
        "cluster": "0",
        "label": "carton",
        "score": "0.8123",
    }
    # A one-point-wide cluster still shows; without a detection it is named by its number.
    assert second["cubes"][0]["size"]["x"] > 0.0
    assert second["texts"][0]["text"] == "cluster 1"
    assert {m["key"] for m in second["metadata"]} == {"cluster"}


def test_a_frame_without_clusters_clears_the_scene() -> None:
    update = _valid(messages.scene_update(FrameResult(1.0), "laser", 1.0), "foxglove.SceneUpdate")
    assert update["entities"] == []
    assert update["deletions"] == [{"timestamp": {"sec": 1, "nsec": 0}, "type": 1, "id": ""}]


def test_a_detection_whose_cluster_is_not_listed_still_gets_its_entity() -> None:
    cluster = _cluster(4, 1.0, 0.0, 0.2)
    detection = _detection(cluster, "crate", 0.5, BoxProposal(0, 0, 5, 5, cluster_label=4))
    update = messages.scene_update(FrameResult(0.0, detections=(detection,)), "laser", 1.0)
    (entity,) = update["entities"]  # type: ignore[misc]
    assert entity["id"] == "cluster-4"
    assert entity["texts"][0]["text"] == "crate 0.50"


def test_image_annotations_draw_each_chosen_box_as_a_closed_outline_with_its_label() -> None:
    cluster = _cluster(2, 2.0, 0.0, 0.4)
    box = BoxProposal(107, 114, 214, 221, cluster_label=2)
    detection = _detection(cluster, "carton", 0.75, box)
    annotations = _valid(messages.image_annotations([detection], 7.01), "foxglove.ImageAnnotations")
    (outline,) = annotations["points"]  # type: ignore[misc]
    assert outline["type"] == 2  # LINE_LOOP: the last corner joins the first
    corners = [(p["x"], p["y"]) for p in outline["points"]]
    assert corners == [(107, 114), (214, 114), (214, 221), (107, 221)]
    assert outline["timestamp"] == {"sec": 7, "nsec": 10_000_000}
    (text,) = annotations["texts"]  # type: ignore[misc]
    assert text["text"] == "carton 0.75"
    assert text["position"] == {"x": 107.0, "y": 114.0}
    empty = _valid(messages.image_annotations([], 7.01), "foxglove.ImageAnnotations")
    assert empty == {"circles": [], "points": [], "texts": []}


def test_laser_scan_keeps_every_beam_and_writes_dropped_ones_as_zero_in_strict_json() -> None:
    ranges = np.array([1.0, math.nan, math.inf, 2.5, 0.01, 12.0])
    intensities = np.array([1, 2, 3, 4.0, math.nan, 6])
    scan = LaserScan(4.0, "base_scan", -0.3, 0.12, 0.05, 10.0, ranges, intensities)
    message = _valid(messages.laser_scan(scan), "foxglove.LaserScan")
    assert message["frame_id"] == "base_scan"
    assert message["start_angle"] == pytest.approx(-0.3)
    assert message["end_angle"] == pytest.approx(0.3)
    text = json.dumps(message, allow_nan=False)  # strict JSON: raises on NaN or infinity
    decoded = json.loads(text)
    # NaN, inf, below range_min and above range_max are the beams lcfusion drops.
    assert decoded["ranges"] == [1.0, 0.0, 0.0, 2.5, 0.0, 0.0]
    assert decoded["intensities"] == [1.0, 2.0, 3.0, 4.0, 0.0, 6.0]


def test_compressed_images_decode_back_to_the_pixels() -> None:
    image = np.zeros((12, 16, 3), np.uint8)
    image[2:5, 3:9] = (250, 20, 30)
    message = _valid(
        messages.compressed_image(image, 2.0, "camera_optical", "png"), "foxglove.CompressedImage"
    )
    assert message["format"] == "png"
    data = np.frombuffer(base64.b64decode(str(message["data"])), np.uint8)
    decoded = cv2.cvtColor(cv2.imdecode(data, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    np.testing.assert_array_equal(decoded, image)


def test_a_frame_transform_places_the_source_frame_in_its_target_frame() -> None:
    laser_in_base = Transform3D.from_rpy(0.0, 0.0, math.pi / 2, [0.1, 0.0, 0.3], "laser", "base")
    message = _valid(messages.frame_transform(laser_in_base, 5.0), "foxglove.FrameTransform")
    assert (message["parent_frame_id"], message["child_frame_id"]) == ("base", "laser")
    assert message["translation"] == pytest.approx({"x": 0.1, "y": 0.0, "z": 0.3})
    half = math.sqrt(0.5)
    assert message["rotation"] == pytest.approx({"x": 0.0, "y": 0.0, "z": half, "w": half})


def test_a_pose_in_the_odometry_frame_turns_its_yaw_into_a_quaternion() -> None:
    message = _valid(
        messages.pose_in_frame(Pose2D(1.0, -2.0, math.pi), 9.0, "odom"), "foxglove.PoseInFrame"
    )
    assert message["frame_id"] == "odom"
    pose = message["pose"]
    assert pose["position"] == pytest.approx({"x": 1.0, "y": -2.0, "z": 0.0})  # type: ignore[index]
    assert pose["orientation"] == pytest.approx({"x": 0.0, "y": 0.0, "z": 1.0, "w": 0.0})  # type: ignore[index]
