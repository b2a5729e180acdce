"""Several result recorders as one."""

from __future__ import annotations

import pytest

from lcfusion.app.recorders import RecorderGroup, combine_recorders
from lcfusion.core.frames import FrameRecord, SensorFrame
from lcfusion.core.types import UInt8Image


class Recorder:
    def __init__(self, fail_close: bool = False) -> None:
        self.frames: list[float] = []
        self.closed = False
        self.fail_close = fail_close

    def write(self, frame: SensorFrame, record: FrameRecord, picture: UInt8Image | None) -> None:
        self.frames.append(frame.stamp_s)

    def close(self) -> None:
        self.closed = True
        if self.fail_close:
            raise OSError("disk full")


def test_none_one_or_a_group() -> None:
    only = Recorder()
    assert combine_recorders(None, None) is None
    assert combine_recorders(None, only) is only
    assert isinstance(combine_recorders(only, Recorder()), RecorderGroup)


def test_every_recorder_is_closed_when_one_fails() -> None:
    failing, other = Recorder(fail_close=True), Recorder()
    group = RecorderGroup([failing, other])
    with pytest.raises(OSError, match="disk full"):
        group.close()
    assert failing.closed
    assert other.closed
