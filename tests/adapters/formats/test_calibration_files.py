"""Calibration files: correspondence tables, board-pair folders, images, the range overlay."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from tests.core.calibration_scenes import BOARD, render_board

from lcfusion.adapters.formats.calibration_files import (
    detect_boards_in_files,
    find_board_pairs,
    load_board_pairs,
    load_correspondences,
    read_gray,
)
from lcfusion.adapters.render import draw_scan_overlay, range_colours
from lcfusion.core.types import CameraModel, Transform3D
from lcfusion.errors import FormatError, ImageError


def test_reads_a_correspondence_table(tmp_path: Path) -> None:
    path = tmp_path / "pairs.txt"
    path.write_text("# x y u v\n1.0 0.5 320 240\n\n2.0 -0.5 100.5 250  # far left\n")
    laser, pixels = load_correspondences(path)
    np.testing.assert_array_equal(laser, [[1.0, 0.5], [2.0, -0.5]])
    np.testing.assert_array_equal(pixels, [[320, 240], [100.5, 250]])


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("1 2 3\n", r"pairs.txt:1: expected 4 values"),
        ("1 2 3 4\n1 2 x 4\n", r"pairs.txt:2: expected numbers"),
        ("# nothing\n", "holds no"),
    ],
)
def test_malformed_tables_name_the_line(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "pairs.txt"
    path.write_text(text)
    with pytest.raises(FormatError, match=match):
        load_correspondences(path)


def test_missing_table_raises(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="cannot read correspondence file"):
        load_correspondences(tmp_path / "none.txt")


def _pose() -> Transform3D:
    return Transform3D.from_rpy(0.2, -0.15, 0.05, [-0.12, -0.08, 0.6], "board", "camera")


def test_unreadable_images_become_rejections(tmp_path: Path) -> None:
    camera = CameraModel.from_intrinsics(520, 520, 320, 240, 640, 480)
    good = tmp_path / "board.png"
    cv2.imwrite(str(good), render_board(BOARD, _pose(), camera))
    broken = tmp_path / "broken.png"
    broken.write_bytes(b"not a png")
    found = detect_boards_in_files([good, broken], BOARD)
    assert found[0].corners_px is not None
    assert found[1].corners_px is None
    assert found[1].reason == "unreadable image"
    with pytest.raises(ImageError, match=r"broken\.png"):
        read_gray(broken)


def _write_pcd(path: Path, points: np.ndarray) -> None:
    header = (
        "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
        f"WIDTH {len(points)}\nHEIGHT 1\nPOINTS {len(points)}\nDATA ascii\n"
    )
    path.write_text(header + "".join(f"{x} {y} {z}\n" for x, y, z in points))


def test_board_pairs_by_stem_and_by_stamp(tmp_path: Path) -> None:
    flat = tmp_path / "flat"
    flat.mkdir()
    for stem in ("a", "b"):
        (flat / f"{stem}.png").write_bytes(b"")
        _write_pcd(flat / f"{stem}.pcd", np.ones((2, 3)))
    (flat / "lonely.png").write_bytes(b"")
    assert [(p.image.name, p.scan.name) for p in find_board_pairs(flat)] == [
        ("a.png", "a.pcd"),
        ("b.png", "b.pcd"),
    ]
    nested = tmp_path / "nested"
    (nested / "images").mkdir(parents=True)
    (nested / "lasers").mkdir()
    for image_stamp, scan_stamp in ((100, 205), (200, 98)):
        (nested / "images" / f"{image_stamp}.png").write_bytes(b"")
        _write_pcd(nested / "lasers" / f"{scan_stamp}.pcd", np.ones((2, 3)))
    assert [(p.image.name, p.scan.name) for p in find_board_pairs(nested)] == [
        ("100.png", "98.pcd"),
        ("200.png", "205.pcd"),
    ]


def test_board_pair_folder_errors(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="does not exist"):
        find_board_pairs(tmp_path / "none")
    with pytest.raises(FormatError, match="holds no image \\+ scan pairs"):
        find_board_pairs(tmp_path)
    (tmp_path / "images").mkdir()
    (tmp_path / "lasers").mkdir()
    (tmp_path / "images" / "1.png").write_bytes(b"")
    with pytest.raises(FormatError, match="1 images but lasers/ holds 0 scans"):
        find_board_pairs(tmp_path)


def test_load_board_pairs_rejects_images_without_board_or_of_wrong_size(tmp_path: Path) -> None:
    camera = CameraModel.from_intrinsics(520, 520, 320, 240, 640, 480)
    cv2.imwrite(str(tmp_path / "good.png"), render_board(BOARD, _pose(), camera))
    cv2.imwrite(str(tmp_path / "blank.png"), np.full((480, 640), 128, np.uint8))
    cv2.imwrite(str(tmp_path / "small.png"), np.full((240, 320), 128, np.uint8))
    for stem in ("good", "blank", "small"):
        _write_pcd(tmp_path / f"{stem}.pcd", np.array([[1.0, 0.0, 0.0], [2.0, 1.0, 0.0]]))
    pairs, rejected = load_board_pairs(tmp_path, BOARD, camera)
    assert [p.name for p in pairs] == ["good.png"]
    np.testing.assert_allclose(pairs[0].board_pose.translation_m, _pose().translation_m, atol=2e-3)
    reasons = {r.file: r.reason for r in rejected}
    assert "no 9x6 chessboard found" in reasons["blank.png"]
    assert "320x240 but the camera is 640x480" in reasons["small.png"]


def test_overlay_draws_near_blue_and_far_red_inside_the_image() -> None:
    image = np.full((100, 200, 3), 255, np.uint8)
    uv = np.array([[20.0, 50.0], [180.0, 50.0], [np.nan, 10.0], [500.0, 50.0]])
    ranges = np.array([1.0, 5.0, 2.0, 3.0])
    out = draw_scan_overlay(image, uv, ranges, legend=False)
    assert out.shape == image.shape
    assert np.all(image == 255)  # input untouched
    near, far = out[50, 20].astype(int), out[50, 180].astype(int)
    assert near[2] > near[0]  # blue end of the map
    assert far[0] > far[2]  # red end
    assert np.all(out[:, 100] == 255)  # nothing drawn between the two dots


def test_range_colours_span_the_map() -> None:
    colours = range_colours(np.array([0.0, 10.0]), 0.0, 10.0)
    assert colours.shape == (2, 3)
    assert colours.dtype == np.uint8
    assert not np.array_equal(colours[0], colours[1])
