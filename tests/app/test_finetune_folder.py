"""The training folder: its classes and images, and every way it can be unusable."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lcfusion.adapters.formats.image import save_image_rgb
from lcfusion.app.finetune import FinetuneSettings, FinetuneTools, finetune, read_image_folder
from lcfusion.errors import ConfigError, DatasetError


def images(folder: Path, count: int) -> None:
    for n in range(count):
        save_image_rgb(np.full((6, 6, 3), n, np.uint8), folder / f"{n}.png")


def test_classes_are_the_sorted_folder_names_and_sidecars_are_ignored(tmp_path: Path) -> None:
    images(tmp_path / "pallet", 3)
    images(tmp_path / "dock", 2)
    (tmp_path / "dock" / "0.json").write_text("{}")
    folder = read_image_folder(tmp_path)
    assert folder.classes == ("dock", "pallet")
    assert folder.labels == (0, 0, 1, 1, 1)
    assert folder.files[0] == tmp_path / "dock" / "0.png"


def test_a_missing_folder_is_refused(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="does not exist or is not a folder"):
        read_image_folder(tmp_path / "nope")


def test_an_empty_folder_is_refused(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="has no class folders"):
        read_image_folder(tmp_path)


def test_loose_images_are_told_to_be_sorted(tmp_path: Path) -> None:
    images(tmp_path, 3)
    with pytest.raises(DatasetError, match="holds 3 loose images"):
        read_image_folder(tmp_path)


def test_one_class_needs_keep_imagenet(tmp_path: Path) -> None:
    images(tmp_path / "dock", 3)
    with pytest.raises(DatasetError, match="at least 2 are needed"):
        read_image_folder(tmp_path)
    assert read_image_folder(tmp_path, min_classes=1).classes == ("dock",)


@pytest.mark.parametrize("count", [0, 1])
def test_a_class_with_fewer_than_two_images_is_named(tmp_path: Path, count: int) -> None:
    images(tmp_path / "dock", 3)
    images(tmp_path / "pallet", count)
    (tmp_path / "pallet").mkdir(exist_ok=True)
    with pytest.raises(DatasetError, match=f"class 'pallet' .* has {count} image"):
        read_image_folder(tmp_path)


@pytest.mark.parametrize(
    ("settings", "match"),
    [
        (FinetuneSettings(epochs=0), "--epochs must be >= 1"),
        (FinetuneSettings(val_fraction=1.0), "--val-fraction must be in"),
        (FinetuneSettings(augmentations=-1), "augmentations must be >= 0"),
        (FinetuneSettings(unfreeze_blocks=-1), r"--unfreeze-blocks must be in 0…8 .*got -1"),
        (FinetuneSettings(unfreeze_blocks=9), r"--unfreeze-blocks must be in 0…8 .*got 9"),
        (FinetuneSettings(unfreeze_blocks=1, unfreeze_epochs=0), "--unfreeze-epochs must be"),
        (
            FinetuneSettings(keep_imagenet=True, unfreeze_blocks=1),
            r"--keep-imagenet needs a frozen backbone \(--unfreeze-blocks 0\)",
        ),
    ],
)
def test_settings_out_of_range_are_refused_before_any_work(
    tmp_path: Path, settings: FinetuneSettings, match: str
) -> None:
    with pytest.raises(ConfigError, match=match):
        finetune(tmp_path / "data", tmp_path / "model", fail_tools, settings)


def test_an_output_that_is_a_file_is_refused(tmp_path: Path) -> None:
    (tmp_path / "model").write_text("x")
    with pytest.raises(ConfigError, match="exists and is not a folder"):
        finetune(tmp_path / "data", tmp_path / "model", fail_tools)


def test_an_output_inside_the_training_folder_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="lies inside the training folder"):
        finetune(tmp_path, tmp_path / "model", fail_tools)


def fail_tools(cache: Path | None) -> FinetuneTools:
    """Bad input is refused before the feature network is asked for."""
    raise AssertionError("the tools were built")
