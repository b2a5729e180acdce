"""Evaluation figures (confusion, IoU, distance error, precision/recall) and gallery frames."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest

from lcfusion.adapters.render.eval_plots import (
    CHOSEN_BOX_COLOUR,
    GALLERY_BAND_PX,
    TRUTH_BOX_COLOUR,
    draw_gallery_frame,
    plot_class_precision_recall,
    plot_confusion,
    plot_distance_error,
    plot_iou_histogram,
)
from lcfusion.errors import EvaluationError, ImageError

#: matplotlib's colours, RGB.
TAB_BLUE = (31, 119, 180)
TAB_ORANGE = (255, 127, 14)
#: The top of matplotlib's ``Blues`` colour map: the confusion matrix's largest count.
DARKEST_BLUE = (8, 48, 107)
GREY = 90


def _read(path: Path) -> np.ndarray:
    assert path.stat().st_size > 0, path
    picture = cv2.imread(str(path))
    assert picture is not None, path
    return np.ascontiguousarray(picture[:, :, ::-1])


def _count(picture: np.ndarray, colour: tuple[int, ...], tolerance: int = 2) -> int:
    return int(np.all(np.abs(picture.astype(int) - colour) <= tolerance, axis=2).sum())


def _over_white(colour: tuple[int, int, int], alpha: float) -> tuple[int, ...]:
    return tuple(round(alpha * c + (1.0 - alpha) * 255) for c in colour)


def _largest_blob(picture: np.ndarray, colour: tuple[int, int, int]) -> tuple[int, int]:
    """Width and height, pixels, of the largest connected patch of exactly ``colour``."""
    mask = np.all(picture == colour, axis=2).astype(np.uint8)
    _, _, stats, _ = cv2.connectedComponentsWithStats(mask)
    largest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return int(stats[largest, cv2.CC_STAT_WIDTH]), int(stats[largest, cv2.CC_STAT_HEIGHT])


def test_a_confusion_matrix_is_a_heat_map_that_grows_with_its_classes(tmp_path: Path) -> None:
    counts = np.array([[5, 1, 0], [0, 7, 2], [1, 0, 9]])
    small = _read(plot_confusion(tmp_path / "small.png", list("abc"), list("abc"), counts, "t"))
    assert min(small.shape[:2]) > 250
    assert _count(small, DARKEST_BLUE) > 500  # the cell of 9 and the colour bar's top
    labels = [f"class {k:02d}" for k in range(30)]
    many = np.eye(30, 31, dtype=np.int64) * 4
    big = _read(plot_confusion(tmp_path / "big.png", labels, [*labels, "none"], many, "t"))
    assert big.shape[0] > 2.5 * small.shape[0]
    assert big.shape[1] > 2.5 * small.shape[1]


def test_confusion_counts_must_match_the_labels_and_be_counts(tmp_path: Path) -> None:
    path = tmp_path / "c.png"
    with pytest.raises(EvaluationError, match=r"shape \(2, 3\) .*got \(3, 2\)"):
        plot_confusion(path, ["a", "b"], ["a", "b", "c"], np.zeros((3, 2), np.int64), "t")
    with pytest.raises(EvaluationError, match="integers, got dtype float64"):
        plot_confusion(path, ["a"], ["a"], np.ones((1, 1)), "t")
    with pytest.raises(EvaluationError, match="non-negative, got -1"):
        plot_confusion(path, ["a"], ["a", "b"], np.array([[3, -1]]), "t")
    assert not path.exists()


def test_iou_histograms_overlay_the_presets_with_the_thresholds_marked(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    ious = {"thesis": rng.uniform(0.2, 1.0, 200).tolist(), "lcfusion": rng.beta(8, 2, 150)}
    picture = _read(plot_iou_histogram(tmp_path / "iou.png", ious))
    assert min(picture.shape[:2]) > 300
    assert _count(picture, TAB_BLUE) > 300  # each preset's outline
    assert _count(picture, TAB_ORANGE) > 300
    assert _count(picture, _over_white(TAB_BLUE, 0.25)) > 2000  # and its filled area
    assert _count(picture, (77, 77, 77), tolerance=6) > 150  # the dashed 0.5 and 0.7 lines


@pytest.mark.parametrize("bad", [1.2, -0.1, float("nan")])
def test_an_iou_outside_the_unit_interval_is_rejected(tmp_path: Path, bad: float) -> None:
    with pytest.raises(EvaluationError, match="IoUs of preset 'thesis' must be finite"):
        plot_iou_histogram(tmp_path / "iou.png", {"thesis": [0.5, bad]})


def test_distance_errors_scatter_per_preset_about_a_zero_line(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    ranges = rng.uniform(0.5, 6.0, 60).tolist()
    by_preset = {
        "thesis": (ranges, rng.uniform(0.5, 1.0, 60).tolist()),
        "lcfusion": (ranges, rng.uniform(0.2, 0.4, 60).tolist()),
    }
    picture = _read(plot_distance_error(tmp_path / "distance.png", by_preset))
    assert min(picture.shape[:2]) > 300
    assert _count(picture, _over_white(TAB_BLUE, 0.7), tolerance=3) > 300
    assert _count(picture, _over_white(TAB_ORANGE, 0.7), tolerance=3) > 300
    dark = np.all(picture < 60, axis=2)
    long_rows = np.flatnonzero(dark.sum(axis=1) > picture.shape[1] / 4)
    runs = 1 + int(np.count_nonzero(np.diff(long_rows) > 1))
    assert runs == 3  # the axes' top and bottom edges and, below all errors, the zero line


def test_distance_errors_need_one_error_per_true_range(tmp_path: Path) -> None:
    with pytest.raises(EvaluationError, match="'thesis' has 2 true ranges but 1 distance"):
        plot_distance_error(tmp_path / "d.png", {"thesis": ([1.0, 2.0], [0.1])})
    with pytest.raises(EvaluationError, match="distance errors of preset 'thesis' must be finite"):
        plot_distance_error(tmp_path / "d.png", {"thesis": ([1.0], [float("inf")])})


def test_precision_and_recall_bars_turn_horizontal_with_many_classes(tmp_path: Path) -> None:
    few = {"thesis": {"chair": (1.0, 1.0)}, "lcfusion": {"chair": (0.4, 0.4), "mug": (0.5, 0.5)}}
    upright = _read(plot_class_precision_recall(tmp_path / "few.png", few))
    width, height = _largest_blob(upright, TAB_BLUE)
    assert height > 2 * width
    classes = [f"class {k:02d}" for k in range(20)]
    many = {
        "thesis": dict.fromkeys(classes, (1.0, 1.0)),
        "lcfusion": dict.fromkeys(classes, (0.3, 0.3)),
    }
    lying = _read(plot_class_precision_recall(tmp_path / "many.png", many))
    width, height = _largest_blob(lying, TAB_BLUE)
    assert width > 5 * height
    assert lying.shape[0] > upright.shape[0]


def test_undefined_or_missing_scores_draw_no_bar(tmp_path: Path) -> None:
    by_preset = {
        "thesis": {"chair": (None, None)},  # and no "mug": undefined as well
        "lcfusion": {"chair": (0.5, 0.5), "mug": (0.5, 0.5)},
    }
    picture = _read(plot_class_precision_recall(tmp_path / "pr.png", by_preset))
    blue, orange = _count(picture, TAB_BLUE), _count(picture, TAB_ORANGE)
    assert 0 < blue < orange / 10  # crosses and the legend's patch only
    assert orange > 5000


def test_a_precision_outside_the_unit_interval_is_rejected(tmp_path: Path) -> None:
    with pytest.raises(EvaluationError, match="class 'chair' in preset 'thesis'"):
        plot_class_precision_recall(tmp_path / "pr.png", {"thesis": {"chair": (1.5, None)}})


@pytest.mark.parametrize(
    "plot",
    [
        lambda path: plot_confusion(path, [], [], np.zeros((0, 0), np.int64), "empty"),
        lambda path: plot_iou_histogram(path, {}),
        lambda path: plot_iou_histogram(path, {"thesis": [], "lcfusion": []}),
        lambda path: plot_distance_error(path, {"thesis": ([], [])}),
        lambda path: plot_class_precision_recall(path, {"thesis": {}}),
    ],
)
def test_empty_inputs_give_a_small_no_data_figure(
    tmp_path: Path, plot: Callable[[Path], Path]
) -> None:
    picture = _read(plot(tmp_path / "empty.png"))
    assert 100 < picture.shape[0] < 400
    assert 100 < picture.shape[1] < 600
    assert np.count_nonzero(np.all(picture < 100, axis=2)) > 100  # the title and "no data"
    assert _count(picture, TAB_BLUE, tolerance=30) == 0


def _grey(width: int = 160, height: int = 120) -> np.ndarray:
    return np.full((height, width, 3), GREY, np.uint8)


def _frame_part(drawn: np.ndarray) -> np.ndarray:
    return drawn[GALLERY_BAND_PX:]


def test_the_truth_box_is_solid_and_the_chosen_box_dashed_on_their_edges() -> None:
    image = _grey()
    drawn = draw_gallery_frame(image, (10, 10, 60, 50), (80, 30, 150, 100), "frame 3")
    assert np.array_equal(image, _grey())
    assert drawn.shape == (120 + GALLERY_BAND_PX, 160, 3)
    frame = _frame_part(drawn)
    for edge in (frame[10:50, 10], frame[10:50, 59], frame[10, 10:60], frame[49, 10:60]):
        assert np.all(edge == TRUTH_BOX_COLOUR)
    for corner in ((80, 30), (149, 30), (80, 99), (149, 99)):
        assert tuple(frame[corner[1], corner[0]]) == CHOSEN_BOX_COLOUR
    top = np.all(frame[30, 80:150] == CHOSEN_BOX_COLOUR, axis=1)
    assert 0.5 < top.mean() < 0.9  # dashes and gaps
    assert np.all(frame[14:46, 14:56] == GREY)
    assert np.all(frame[34:96, 84:146] == GREY)


def test_coinciding_boxes_show_the_truth_through_the_dashes() -> None:
    drawn = draw_gallery_frame(_grey(), (20, 20, 140, 100), (20, 20, 140, 100), "same")
    left_edge = _frame_part(drawn)[20:100, 20]
    assert np.any(np.all(left_edge == TRUTH_BOX_COLOUR, axis=1))
    assert np.any(np.all(left_edge == CHOSEN_BOX_COLOUR, axis=1))


def test_boxes_partly_outside_are_clamped_and_boxes_wholly_outside_skipped() -> None:
    drawn = draw_gallery_frame(_grey(), (100, 80, 400, 300), (-20, -10, 60, 40), "clamped")
    frame = _frame_part(drawn)
    assert np.all(frame[80:120, 159] == TRUTH_BOX_COLOUR)  # the right edge, at the image's
    assert np.all(frame[119, 100:160] == TRUTH_BOX_COLOUR)
    assert tuple(frame[0, 0]) == CHOSEN_BOX_COLOUR
    assert tuple(frame[39, 59]) == CHOSEN_BOX_COLOUR
    outside = draw_gallery_frame(_grey(), (200, 0, 300, 50), (0, -50, 100, -10), "outside")
    assert np.all(_frame_part(outside) == GREY)


def test_without_boxes_only_the_caption_is_added() -> None:
    image = _grey()
    drawn = draw_gallery_frame(image, None, None, "frame 7")
    assert np.array_equal(_frame_part(drawn), image)
    band = drawn[:GALLERY_BAND_PX]
    assert np.count_nonzero(np.all(band > 200, axis=2)) > 20  # the white caption
    assert np.all(band[:, 90:] == 0)  # and no legend


def test_the_legend_names_the_drawn_boxes_in_their_colours() -> None:
    drawn = draw_gallery_frame(_grey(320, 120), (10, 30, 60, 80), (20, 40, 70, 90), "f 1")
    band = drawn[:GALLERY_BAND_PX, 160:]
    assert _count(band, TRUTH_BOX_COLOUR, tolerance=25) > 5
    assert _count(band, CHOSEN_BOX_COLOUR, tolerance=25) > 5
    only_truth = draw_gallery_frame(_grey(320, 120), (10, 30, 60, 80), None, "f 1")
    assert _count(only_truth[:GALLERY_BAND_PX], CHOSEN_BOX_COLOUR, tolerance=25) == 0


def test_an_empty_box_or_a_non_rgb_image_is_rejected() -> None:
    with pytest.raises(EvaluationError, match=r"chosen box \(10, 10, 10, 20\) must have x1 > x0"):
        draw_gallery_frame(_grey(), None, (10, 10, 10, 20), "empty")
    with pytest.raises(ImageError, match="gallery frame must be a uint8"):
        draw_gallery_frame(np.zeros((8, 8)), None, None, "grey")
