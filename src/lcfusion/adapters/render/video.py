"""The MP4 writer of every video lcfusion makes (OpenCV, ``mp4v`` codec, RGB frames)."""

from __future__ import annotations

from pathlib import Path
from types import TracebackType
from typing import Any

import cv2
import numpy as np

from lcfusion.core.types import UInt8Image, rgb_image
from lcfusion.errors import ImageError

__all__ = ["VideoWriter"]


class VideoWriter:
    """Appends RGB frames (uint8, H×W×3) to an MP4 file.

    The file opens at the first frame, at ``size_px`` when given and else at that frame's
    size; a frame of any other size is resized to the video's (a camera whose resolution
    changes part-way through a bag does not end the video). Parents of ``path`` are created.
    Use it as a context manager, or call :meth:`close`.

    Raises:
        ImageError: OpenCV cannot open an ``mp4v`` writer for ``path``, a frame is not
            uint8 H×W×3, or the writer is closed (each names the path).
    """

    def __init__(self, path: str | Path, fps: float, size_px: tuple[int, int] | None = None):
        """``fps``: frames per second (> 0); ``size_px``: ``(width, height)`` or ``None``."""
        if not fps > 0.0:
            raise ImageError(f"video {path}: frames per second must be positive, got {fps}")
        if size_px is not None and min(size_px) < 1:
            raise ImageError(f"video {path}: size must be positive, got {size_px}")
        self.path = Path(path)
        self.fps = float(fps)
        self.size_px = size_px
        self.frames = 0
        self._writer: Any = None  # cv2.VideoWriter, opened with the first frame
        self._closed = False

    def write(self, frame_rgb: UInt8Image) -> None:
        """Append one RGB frame (resized to the video's size if it differs)."""
        frame = rgb_image(frame_rgb, f"a frame of video {self.path}")
        if self._closed:
            raise ImageError(f"video {self.path} is closed")
        height, width = frame.shape[:2]
        if self._writer is None:
            self._open(self.size_px or (width, height))
        assert self.size_px is not None
        if (width, height) != self.size_px:
            frame = np.asarray(
                cv2.resize(frame, self.size_px, interpolation=cv2.INTER_AREA), dtype=np.uint8
            )
        self._writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
        self.frames += 1

    def _open(self, size_px: tuple[int, int]) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter.fourcc(*"mp4v"), self.fps, size_px)
        if not writer.isOpened():
            raise ImageError(f"OpenCV cannot write an mp4v video to {self.path}")
        self._writer = writer
        self.size_px = size_px

    def close(self) -> None:
        """Finish the file (nothing is written when no frame came)."""
        self._closed = True
        if self._writer is not None:
            self._writer.release()
            self._writer = None

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()
