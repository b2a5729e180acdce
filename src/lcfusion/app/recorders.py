"""Several :class:`~lcfusion.core.ports.ResultRecorder`\\ s as one (``--mcap`` and
``--save-crops`` together)."""

from __future__ import annotations

from collections.abc import Sequence

from lcfusion.core.frames import FrameRecord, SensorFrame
from lcfusion.core.ports import ResultRecorder
from lcfusion.core.types import UInt8Image

__all__ = ["RecorderGroup", "combine_recorders"]


class RecorderGroup:
    """Hands every frame to each recorder in turn; closes them all, the first error raised
    after the last one is closed."""

    def __init__(self, recorders: Sequence[ResultRecorder]) -> None:
        self._recorders = tuple(recorders)

    def write(self, frame: SensorFrame, record: FrameRecord, picture: UInt8Image | None) -> None:
        """Write the frame to every recorder."""
        for recorder in self._recorders:
            recorder.write(frame, record, picture)

    def close(self) -> None:
        """Close every recorder, even when one fails."""
        errors: list[BaseException] = []
        for recorder in self._recorders:
            try:
                recorder.close()
            except Exception as err:  # re-raised below, after the others are closed
                errors.append(err)
        if errors:
            raise errors[0]


def combine_recorders(*recorders: ResultRecorder | None) -> ResultRecorder | None:
    """The recorders given (``None`` left out) as one: ``None``, the only one, or a group."""
    present = [r for r in recorders if r is not None]
    if not present:
        return None
    if len(present) == 1:
        return present[0]
    return RecorderGroup(present)
