"""Crops, resize policies, normalisation and top-k, with small hand-checked numbers."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from lcfusion.core.preprocessing import (
    IMAGENET_MEAN,
    IMAGENET_STD,
    ChannelOrder,
    Interpolation,
    ModelSpec,
    Preprocessing,
    ResizePolicy,
    crop_boxes,
    preprocess_batch,
    softmax,
    top_k_predictions,
)
from lcfusion.core.types import BoxProposal
from lcfusion.errors import ClassifierError, ImageError

HALF = (0.5, 0.5, 0.5)
IDENTITY = {"mean": (0.0, 0.0, 0.0), "std": (1.0, 1.0, 1.0)}


def coded_image(height: int, width: int) -> np.ndarray:
    """Pixel (v, u) holds R = 10·v + u, G = 100, B = 200 (unique R per pixel for small sizes)."""
    image = np.zeros((height, width, 3), dtype=np.uint8)
    v, u = np.mgrid[0:height, 0:width]
    image[..., 0] = 10 * v + u
    image[..., 1] = 100
    image[..., 2] = 200
    return image


def test_stretch_of_a_constant_crop_normalises_each_channel_with_half_mean_and_std() -> None:
    crop = np.empty((10, 20, 3), dtype=np.uint8)
    crop[...] = (255, 0, 51)
    spec = Preprocessing(input_size=4, resize=ResizePolicy.STRETCH, mean=HALF, std=HALF)
    batch = preprocess_batch([crop], spec)
    assert batch.shape == (1, 3, 4, 4)
    assert batch.dtype == np.float32
    # (255/255 − 0.5)/0.5 = 1, (0 − 0.5)/0.5 = −1, (51/255 − 0.5)/0.5 = 0.2·2 − 1 = −0.6
    np.testing.assert_allclose(batch[0, :, 0, 0], [1.0, -1.0, -0.6], atol=1e-6)
    np.testing.assert_allclose(batch[0], np.broadcast_to(batch[0, :, :1, :1], (3, 4, 4)))


def test_imagenet_normalisation_of_black_is_minus_mean_over_std() -> None:
    crop = np.zeros((8, 8, 3), dtype=np.uint8)
    batch = preprocess_batch([crop], Preprocessing.thesis(size=8))
    expected = [-m / s for m, s in zip(IMAGENET_MEAN, IMAGENET_STD, strict=True)]
    np.testing.assert_allclose(batch[0, :, 3, 3], expected, rtol=1e-6)
    assert expected[0] == pytest.approx(-2.1179, abs=1e-4)


def test_short_side_center_crop_cuts_the_central_square_after_resizing() -> None:
    # 4×8 crop, short side already 4 = resize_size: no resampling, then the central 2×2:
    # top = (4 − 2)/2 = 1, left = (8 − 2)/2 = 3 → rows 1..2, columns 3..4.
    crop = coded_image(4, 8)
    spec = Preprocessing(
        input_size=2, resize=ResizePolicy.SHORT_SIDE_CENTER_CROP, resize_size=4, **IDENTITY
    )
    red = preprocess_batch([crop], spec)[0, 0] * 255.0
    np.testing.assert_allclose(red, [[13, 14], [23, 24]], atol=1e-4)


def test_short_side_center_crop_keeps_the_aspect_ratio_where_stretch_does_not() -> None:
    # A 100×200 crop: left half black, right half white. Short-side policy (resize 50, crop 50)
    # sees the central 50×50 of a 50×100 image: columns 25..74, half black, half white.
    # Stretch squeezes the whole crop into 50×50: also half and half, but all of it.
    crop = np.zeros((100, 200, 3), dtype=np.uint8)
    crop[:, 100:] = 255
    crop[:, :10] = 255  # a white strip at the far left, cut away only by the centre crop
    identity = {"interpolation": Interpolation.AREA, **IDENTITY}
    short = Preprocessing(50, ResizePolicy.SHORT_SIDE_CENTER_CROP, resize_size=50, **identity)
    stretch = Preprocessing(50, ResizePolicy.STRETCH, **identity)
    short_row = preprocess_batch([crop], short)[0, 0, 25]
    stretch_row = preprocess_batch([crop], stretch)[0, 0, 25]
    assert short_row[:24].max() == 0.0  # strip cut away
    assert short_row[26:].min() == 1.0
    assert stretch_row[:2].min() == 1.0  # strip kept (10 of 200 px → 2.5 of 50 px)
    assert stretch_row[3:24].max() == 0.0


def test_short_side_resize_truncates_the_long_side_like_torchvision() -> None:
    # 3×10 with resize_size 4: torchvision gives 4 × int(4·10/3) = 4×13; the centre crop of
    # 4 columns then starts at round((13 − 4)/2) = round(4.5) = 4 (banker's rounding).
    crop = coded_image(3, 10)
    spec = Preprocessing(4, ResizePolicy.SHORT_SIDE_CENTER_CROP, resize_size=4, **IDENTITY)
    resized = cv2.resize(crop, (13, 4), interpolation=cv2.INTER_CUBIC)
    expected = resized[:, 4:8, 0].astype(np.float32) / 255.0
    np.testing.assert_allclose(preprocess_batch([crop], spec)[0, 0], expected, atol=1e-6)


def test_bgr_channel_order_reverses_channels_and_their_statistics() -> None:
    crop = np.empty((4, 4, 3), dtype=np.uint8)
    crop[...] = (10, 20, 30)
    spec = Preprocessing(
        2,
        ResizePolicy.STRETCH,
        mean=(0.1, 0.2, 0.3),
        std=(1.0, 1.0, 0.5),
        channel_order=ChannelOrder.BGR,
    )
    values = preprocess_batch([crop], spec)[0, :, 0, 0]
    np.testing.assert_allclose(
        values, [(30 / 255 - 0.3) / 0.5, 20 / 255 - 0.2, 10 / 255 - 0.1], rtol=1e-5
    )


def test_batch_stacks_crops_of_different_sizes_in_order() -> None:
    dark = np.full((30, 10, 3), 0, dtype=np.uint8)
    bright = np.full((7, 90, 3), 255, dtype=np.uint8)
    spec = Preprocessing(16, ResizePolicy.SHORT_SIDE_CENTER_CROP, resize_size=16, **IDENTITY)
    batch = preprocess_batch([dark, bright, dark], spec)
    assert batch.shape == (3, 3, 16, 16)
    np.testing.assert_array_equal(batch[:, 0, 8, 8], [0.0, 1.0, 0.0])


def test_empty_batch_has_zero_rows() -> None:
    assert preprocess_batch([], Preprocessing.imagenet()).shape == (0, 3, 224, 224)


def test_auto_interpolation_averages_when_shrinking_and_is_cubic_when_enlarging() -> None:
    assert Interpolation.AUTO.cv2_flag((100, 100), (50, 50)) == cv2.INTER_AREA
    assert Interpolation.AUTO.cv2_flag((10, 100), (50, 50)) == cv2.INTER_CUBIC
    assert Interpolation.LINEAR.cv2_flag((100, 100), (50, 50)) == cv2.INTER_LINEAR


def test_crop_boxes_returns_views_that_share_the_image_memory() -> None:
    image = coded_image(12, 16)
    boxes = [BoxProposal(2, 3, 6, 9), BoxProposal(0, 0, 16, 12, index=1)]
    crops = crop_boxes(image, boxes)
    assert [c.shape for c in crops] == [(6, 4, 3), (12, 16, 3)]
    assert all(np.shares_memory(c, image) for c in crops)
    assert crops[0][0, 0, 0] == 10 * 3 + 2
    assert not crops[0].flags.c_contiguous


def test_preprocessing_a_view_equals_preprocessing_its_copy() -> None:
    image = coded_image(20, 25)
    (view,) = crop_boxes(image, [BoxProposal(3, 2, 20, 17)])
    spec = Preprocessing(8, ResizePolicy.STRETCH)
    np.testing.assert_array_equal(
        preprocess_batch([view], spec), preprocess_batch([view.copy()], spec)
    )


@pytest.mark.parametrize(
    "box", [BoxProposal(0, 0, 17, 5), BoxProposal(-1, 0, 4, 4), BoxProposal(3, 3, 3, 8)]
)
def test_crop_boxes_rejects_empty_or_outside_boxes(box: BoxProposal) -> None:
    with pytest.raises(ImageError, match=r"outside the 16x12 image"):
        crop_boxes(coded_image(12, 16), [box])


def test_crops_must_be_uint8_rgb() -> None:
    with pytest.raises(ImageError, match=r"crop 1 must be a uint8 H×W×3 RGB array.*float64"):
        preprocess_batch([coded_image(4, 4), np.zeros((4, 4, 3))], Preprocessing.thesis())
    with pytest.raises(ImageError, match=r"crop 0 is empty"):
        preprocess_batch([np.zeros((0, 4, 3), np.uint8)], Preprocessing.thesis())


def test_preprocessing_validates_its_parameters() -> None:
    with pytest.raises(ClassifierError, match=r"resize_size=200, input_size=224"):
        Preprocessing(224, ResizePolicy.SHORT_SIDE_CENTER_CROP, resize_size=200)
    with pytest.raises(ClassifierError, match=r"std must be positive"):
        Preprocessing(224, std=(0.2, 0.0, 0.2))
    with pytest.raises(ClassifierError, match=r"input_size must be positive, got 0"):
        Preprocessing(0, ResizePolicy.STRETCH)


def test_named_policies_are_the_thesis_and_the_standard_one() -> None:
    thesis = Preprocessing.thesis()
    assert (thesis.resize, thesis.input_size) == (ResizePolicy.STRETCH, 256)
    standard = Preprocessing.imagenet()
    assert (standard.resize, standard.resize_size, standard.input_size) == (
        ResizePolicy.SHORT_SIDE_CENTER_CROP,
        256,
        224,
    )
    assert standard.with_resize("stretch").resize is ResizePolicy.STRETCH
    assert standard.with_resize("stretch").input_size == 224


def test_preprocessing_round_trips_through_its_dict() -> None:
    spec = Preprocessing(
        192,
        ResizePolicy.SHORT_SIDE_CENTER_CROP,
        220,
        HALF,
        HALF,
        ChannelOrder.BGR,
        Interpolation.LINEAR,
    )
    assert Preprocessing.from_dict(spec.to_dict()) == spec
    with pytest.raises(ClassifierError, match=r"malformed preprocessing"):
        Preprocessing.from_dict({"input_size": 224})


def test_model_spec_needs_labels() -> None:
    spec = ModelSpec("m", ("a", "b"), Preprocessing.thesis())
    assert spec.n_classes == 2
    with pytest.raises(ClassifierError, match=r"'empty' needs at least one label"):
        ModelSpec("empty", (), Preprocessing.thesis())


def test_softmax_of_zero_and_log3_is_a_quarter_and_three_quarters() -> None:
    np.testing.assert_allclose(softmax(np.array([[0.0, np.log(3.0)]])), [[0.25, 0.75]])
    np.testing.assert_allclose(softmax(np.array([[1000.0, 1000.0]])), [[0.5, 0.5]])


def test_top_k_orders_best_first_and_breaks_ties_by_class_index() -> None:
    probs = np.array([[0.1, 0.6, 0.3], [0.4, 0.2, 0.4]])
    first, second = top_k_predictions(probs, ["a", "b", "c"], k=2)
    assert first.top_k == (("b", 0.6), ("c", 0.3))
    assert second.top_k == (("a", 0.4), ("c", 0.4))
    assert len(top_k_predictions(probs, ["a", "b", "c"], k=10)[0].top_k) == 3


@settings(max_examples=300, deadline=None)
@given(
    arrays(
        np.float64,
        st.tuples(st.integers(1, 12), st.integers(1, 40)),
        elements=st.sampled_from([0.0, 0.1, 0.25, 0.5, 1.0]) | st.floats(0.0, 1.0),
    ),
    st.integers(1, 45),
)
def test_top_k_picks_what_a_full_stable_sort_picks_even_with_ties(
    probs: np.ndarray, k: int
) -> None:
    labels = [f"c{i}" for i in range(probs.shape[1])]
    expected = np.argsort(-probs, axis=1, kind="stable")[:, :k]
    got = top_k_predictions(probs, labels, k)
    assert [[labels.index(name) for name, _ in p.top_k] for p in got] == expected.tolist()


def test_top_k_rejects_a_label_count_that_does_not_match() -> None:
    with pytest.raises(ClassifierError, match=r"shape \(N, 2\), got \(1, 3\)"):
        top_k_predictions(np.ones((1, 3)) / 3, ["a", "b"], k=1)
    with pytest.raises(ClassifierError, match=r"top_k must be positive, got 0"):
        top_k_predictions(np.ones((1, 2)) / 2, ["a", "b"], k=0)
