"""Augmentations of robot crops: each parameter does what it says, and nothing else."""

from __future__ import annotations

import numpy as np
import pytest

from lcfusion.core.augmentation import IDENTITY, Augmentation, augment, sample_augmentation


def ramp(height: int = 40, width: int = 60) -> np.ndarray:
    x = np.linspace(0, 255, width)[None, :, None]
    return np.broadcast_to(x, (height, width, 3)).astype(np.uint8).copy()


def test_the_identity_returns_the_same_pixels_as_a_new_array() -> None:
    image = ramp()
    out = augment(image, IDENTITY)
    np.testing.assert_array_equal(out, image)
    assert not np.shares_memory(out, image)


def test_a_partial_crop_keeps_the_window_of_the_given_fractions() -> None:
    image = ramp(40, 60)
    out = augment(image, Augmentation(crop=(0.5, 0.25, 0.5, 0.5)))
    np.testing.assert_array_equal(out, image[10:30, 30:60])


def test_a_crop_window_at_the_edge_keeps_one_pixel() -> None:
    out = augment(ramp(10, 10), Augmentation(crop=(1.0, 1.0, 0.0, 0.0)))
    assert out.shape == (1, 1, 3)


def test_brightness_and_contrast_act_about_the_mean() -> None:
    image = np.full((4, 4, 3), 100, dtype=np.uint8)
    image[0, 0] = 140  # mean = 100 + 40 / 16 = 102.5
    out = augment(image, Augmentation(contrast=2.0, brightness=0.1))
    assert out[0, 0, 0] == round((140 - 102.5) * 2 + 102.5 + 25.5)
    assert out[1, 1, 0] == round((100 - 102.5) * 2 + 102.5 + 25.5)


def test_blur_smooths_without_shifting_the_mean() -> None:
    rng = np.random.default_rng(0)
    image = rng.integers(0, 256, (32, 32, 3), dtype=np.uint8)
    out = augment(image, Augmentation(blur_sigma_px=1.5))
    assert out.std() < image.std() * 0.6
    assert abs(float(out.mean()) - float(image.mean())) < 2.0


def test_a_rotation_keeps_the_size_and_moves_the_pixels() -> None:
    image = ramp(41, 41)
    out = augment(image, Augmentation(rotation_deg=90.0))
    assert out.shape == image.shape
    # The horizontal ramp becomes a vertical one (counter-clockwise: bright at the top).
    assert out[2, 20, 0] > 200
    assert out[38, 20, 0] < 55


def test_sampling_is_reproducible_and_within_the_documented_ranges() -> None:
    a = [sample_augmentation(np.random.default_rng(3)) for _ in range(2)]
    assert a[0] == a[1]
    rng = np.random.default_rng(1)
    for _ in range(200):
        aug = sample_augmentation(rng)
        x0, y0, w, h = aug.crop
        assert 0.7 <= w <= 1.0
        assert 0.7 <= h <= 1.0
        assert x0 + w <= 1.0 + 1e-4
        assert y0 + h <= 1.0 + 1e-4
        assert 0.85 <= aug.scale <= 1.2
        assert abs(aug.rotation_deg) <= 10.0
        assert 0.0 <= aug.blur_sigma_px <= 1.5
        assert abs(aug.brightness) <= 0.15
        assert 0.7 <= aug.contrast <= 1.3


def test_the_parameters_are_plain_data_for_a_cache_key() -> None:
    aug = Augmentation(crop=(0.1, 0.2, 0.7, 0.8), scale=1.1)
    assert aug.to_dict()["crop"] == (0.1, 0.2, 0.7, 0.8)
    assert aug.to_dict()["scale"] == pytest.approx(1.1)
