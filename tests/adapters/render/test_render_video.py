"""The MP4 writer: what OpenCV reads back, the one size rule, and its errors."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from lcfusion.adapters.render import VideoWriter
from lcfusion.errors import ImageError


def _read_back(path: Path) -> list[np.ndarray]:
    capture = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(frame[:, :, ::-1])  # BGR → RGB
    capture.release()
    return frames


def _frame(width: int, height: int, rgb: tuple[int, int, int]) -> np.ndarray:
    return np.full((height, width, 3), rgb, np.uint8)


def test_frames_read_back_in_number_size_and_colour(tmp_path: Path) -> None:
    path = tmp_path / "deep" / "video.mp4"
    with VideoWriter(path, 10.0) as video:
        for k in range(6):
            video.write(_frame(64, 48, (220, 30, 30) if k % 2 == 0 else (30, 30, 220)))
    assert video.frames == 6
    frames = _read_back(path)
    assert len(frames) == 6
    assert all(f.shape == (48, 64, 3) for f in frames)
    red, blue = frames[0].mean(axis=(0, 1)), frames[1].mean(axis=(0, 1))
    # RGB in, RGB out: no channel swap.
    assert red[0] > 180
    assert blue[2] > 180
    assert red[2] < 60
    assert blue[0] < 60


def test_a_frame_of_another_size_is_resized_to_the_video(tmp_path: Path) -> None:
    path = tmp_path / "mixed.mp4"
    with VideoWriter(path, 5.0) as video:
        video.write(_frame(64, 48, (0, 200, 0)))
        video.write(_frame(128, 80, (0, 200, 0)))
    frames = _read_back(path)
    assert [f.shape for f in frames] == [(48, 64, 3)] * 2


def test_a_given_size_applies_from_the_first_frame(tmp_path: Path) -> None:
    path = tmp_path / "sized.mp4"
    with VideoWriter(path, 5.0, size_px=(96, 64)) as video:
        video.write(_frame(64, 48, (0, 0, 200)))
    assert [f.shape for f in _read_back(path)] == [(64, 96, 3)]


def test_nothing_is_written_without_frames(tmp_path: Path) -> None:
    VideoWriter(tmp_path / "none.mp4", 5.0).close()
    assert not (tmp_path / "none.mp4").exists()


def test_errors_name_the_video(tmp_path: Path) -> None:
    folder = tmp_path / "taken.mp4"
    folder.mkdir()
    with pytest.raises(ImageError, match=r"cannot write an mp4v video to .*taken\.mp4"):
        VideoWriter(folder, 5.0).write(_frame(8, 8, (0, 0, 0)))
    video = VideoWriter(tmp_path / "v.mp4", 5.0)
    with pytest.raises(ImageError, match=r"frame of video .*v\.mp4 must be a uint8 H×W×3.*float64"):
        video.write(np.zeros((8, 8, 3)))
    with pytest.raises(ImageError, match=r"v\.mp4 must be a uint8 H×W×3.*shape \(8, 8\)"):
        video.write(np.zeros((8, 8), np.uint8))
    video.close()
    with pytest.raises(ImageError, match=r"v\.mp4 is closed"):
        video.write(_frame(8, 8, (0, 0, 0)))
    with pytest.raises(ImageError, match="frames per second must be positive, got 0"):
        VideoWriter(tmp_path / "w.mp4", 0.0)
