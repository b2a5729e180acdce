"""The files of one evaluated scene: its ground truth beside each preset's detections.

In the scene's folder: ``ground_truth.jsonl`` (one :func:`~lcfusion.adapters.formats.records.
truth_record` per camera frame) and ``detections_<preset>.jsonl`` (one
:func:`~lcfusion.adapters.formats.records.record_document` per frame, same stamps and the
same frame ``index``), each line flushed as it is written; optionally one more recording per
preset (a :class:`~lcfusion.core.ports.ResultRecorder`, e.g. ``detections_<preset>.mcap``).
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path

from lcfusion.adapters.formats.jsonl import JsonlDetectionSink, JsonLinesFile
from lcfusion.adapters.formats.records import truth_record
from lcfusion.core.frames import FrameRecord, SensorFrame
from lcfusion.core.ground_truth import FrameTruth
from lcfusion.core.ports import ResultRecorder

__all__ = ["EVAL_FOLDERS", "SceneFiles", "clear_previous_evaluation"]

#: The folders an evaluation writes into its output folder (besides report.md, metrics.json).
EVAL_FOLDERS = ("scenes", "plots", "gallery")


def clear_previous_evaluation(out_dir: Path) -> None:
    """Remove an earlier evaluation's scene, plot and gallery folders from ``out_dir``.

    Only a folder holding an evaluation's ``metrics.json`` is touched, so a rerun into the
    same folder leaves no stale scene or picture of the earlier run behind.
    """
    if not (out_dir / "metrics.json").is_file():
        return
    for name in EVAL_FOLDERS:
        folder = out_dir / name
        if folder.is_dir():
            shutil.rmtree(folder)


class SceneFiles:
    """Writes one scene's ``ground_truth.jsonl`` and ``detections_<preset>.jsonl``.

    Args:
        folder: the scene's folder (created; files in it are replaced).
        recorder_for: opens one more recording of a preset's frames and records, by preset
            name, on its first record (``None``: none).
    """

    def __init__(
        self, folder: Path, recorder_for: Callable[[str], ResultRecorder] | None = None
    ) -> None:
        self._folder = folder
        self._truth = JsonLinesFile(folder / "ground_truth.jsonl", "replace")
        self._sinks: dict[str, JsonlDetectionSink] = {}
        self._recorder_for = recorder_for
        self._recorders: dict[str, ResultRecorder] = {}

    @property
    def folder(self) -> Path:
        """The scene's folder."""
        return self._folder

    def truth(self, truth: FrameTruth) -> None:
        """Append one frame's ground truth."""
        self._truth.write(truth_record(truth))

    def detections(self, preset: str, frame: SensorFrame, record: FrameRecord) -> None:
        """Append one frame's record of ``preset`` (its files opened on first use)."""
        sink = self._sinks.get(preset)
        if sink is None:
            sink = JsonlDetectionSink(self._folder / f"detections_{preset}.jsonl")
            self._sinks[preset] = sink
        sink.write(record)
        if self._recorder_for is not None:
            recorder = self._recorders.get(preset)
            if recorder is None:
                recorder = self._recorders[preset] = self._recorder_for(preset)
            recorder.write(frame, record, None)

    def close(self) -> None:
        """Flush and close every file."""
        self._truth.close()
        for sink in self._sinks.values():
            sink.close()
        for recorder in self._recorders.values():
            recorder.close()
