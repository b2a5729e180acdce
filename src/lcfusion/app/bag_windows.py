"""Long bags in windows (``lcfusion detect-bag BAG --window SECONDS``): split, then merged.

A bag's candidates (scan/image pairs, or scans without a camera) are numbered in bag order.
:func:`split_candidates` cuts that numbering into :class:`~lcfusion.app.bag_run.IndexWindow`
s of about equal size; each window is an independent task that runs the bag in
``OUT/<bag>/windows/FIRST-STOP/`` processing only its own candidates. A window reads the bag
from its start, as the whole run does (reading without detecting costs a few percent of
detecting), so the camera model, the TF tree, the synchroniser's pending messages and the
candidate numbering are exactly the whole run's when the window begins: nothing is
approximated at the cuts, and state that lives longer than a window (a latched camera_info,
``/tf_static`` at the start) is there. :func:`merge_windows` then writes ``OUT/<bag>/`` as a
run of the whole bag writes it: the records and warnings of the windows in order, their
frames, and ``summary.json``.
"""

from __future__ import annotations

import math
import os
import shutil
from collections.abc import Sequence
from pathlib import Path

from lcfusion.app.bag_run import (
    DETECTIONS_FILE,
    FRAMES_DIR,
    SUMMARY_FILE,
    WARNINGS_FILE,
    BagRunSummary,
    IndexWindow,
    count_records,
    read_summary,
    write_summary,
)
from lcfusion.errors import ConfigError, FormatError

__all__ = [
    "WINDOWS_DIR",
    "merge_windows",
    "split_candidates",
    "window_count",
    "window_folder",
]

#: The folder of a bag's output that holds its windows until they are merged.
WINDOWS_DIR = "windows"


def window_count(span_s: float, window_s: float) -> int:
    """How many windows of about ``window_s`` seconds cover ``span_s`` seconds (at least one).

    Raises:
        ConfigError: ``window_s`` not a positive finite number.
    """
    if not (math.isfinite(window_s) and window_s > 0.0):
        raise ConfigError(f"--window must be a positive number of seconds, got {window_s}")
    return max(1, math.ceil(span_s / window_s)) if math.isfinite(span_s) else 1


def split_candidates(expected: int, parts: int) -> list[IndexWindow]:
    """``parts`` windows of about ``expected / parts`` candidates each, the last to the end.

    ``expected`` is an estimate (the bag index's message counts): the last window takes
    whatever lies beyond it. Fewer windows when there are fewer candidates than ``parts``.
    """
    parts = max(1, min(parts, expected))
    bounds = [round(k * expected / parts) for k in range(parts)]
    stops: list[int | None] = [*bounds[1:], None]
    return [IndexWindow(first, stop) for first, stop in zip(bounds, stops, strict=True)]


def window_folder(bag_dir: Path, window: IndexWindow) -> Path:
    """Where ``window`` of the bag written into ``bag_dir`` runs."""
    return bag_dir / WINDOWS_DIR / window.name


def _concatenate(sources: Sequence[Path], target: Path) -> None:
    """Write ``sources`` one after the other into ``target`` (replaced whole, atomically)."""
    partial = target.with_name(target.name + ".partial")
    with partial.open("wb") as out:
        for source in sources:
            if source.is_file():
                with source.open("rb") as handle:
                    shutil.copyfileobj(handle, out)
        out.flush()
        os.fsync(out.fileno())
    partial.replace(target)


def _summary(folder: Path) -> BagRunSummary:
    try:
        return read_summary(folder)
    except FormatError as err:
        raise ConfigError(f"{folder / SUMMARY_FILE}: not the summary of a finished window") from err


def merge_windows(bag_dir: Path, windows: Sequence[IndexWindow]) -> BagRunSummary:
    """Write ``bag_dir`` from its finished windows, as a run of the whole bag writes it.

    ``detections.jsonl`` and ``warnings.jsonl`` are the windows' files in window order (each
    replaced atomically), frames move into ``bag_dir/frames``, and ``summary.json`` is
    written last: the reading counts (messages, synchronisation) are the last window's, which
    read the whole bag; the record counts are taken over the merged records; ``wall_s`` is
    the windows' time summed. The window folders are removed after the summary. A merge cut
    short runs again whole on ``--resume``.

    Raises:
        ConfigError: a window without a readable summary, or one that did not end
            ``complete`` or ``truncated``.
    """
    folders = [window_folder(bag_dir, window) for window in windows]
    summaries = [_summary(folder) for folder in folders]
    statuses = [summary.status for summary in summaries]
    unfinished = [f.name for f, s in zip(folders, statuses, strict=True) if s not in _FINISHED]
    if unfinished:
        raise ConfigError(f"windows {unfinished} of {bag_dir} are not finished")
    bag_dir.mkdir(parents=True, exist_ok=True)
    _concatenate([f / DETECTIONS_FILE for f in folders], bag_dir / DETECTIONS_FILE)
    _concatenate([f / WARNINGS_FILE for f in folders], bag_dir / WARNINGS_FILE)
    for folder in folders:
        frames = folder / FRAMES_DIR
        if frames.is_dir():
            (bag_dir / FRAMES_DIR).mkdir(exist_ok=True)
            for picture in sorted(frames.iterdir()):
                picture.replace(bag_dir / FRAMES_DIR / picture.name)
    counts = count_records(bag_dir)
    last = summaries[-1]
    summary = BagRunSummary(
        status="truncated" if "truncated" in statuses else "complete",
        mode=last.mode,
        bag=last.bag,
        selected=last.selected,
        frames_processed=counts.frames,
        frames_this_run=sum(s.frames_this_run for s in summaries),
        messages_read=last.messages_read,
        label_counts=counts.labels,
        clusters_total=counts.clusters,
        latency_ms=counts.latency_ms,
        warnings=counts.warnings,
        sync=last.sync,
        wall_s=sum(s.wall_s for s in summaries),
        out_dir=str(bag_dir),
    )
    write_summary(bag_dir, summary)
    shutil.rmtree(bag_dir / WINDOWS_DIR, ignore_errors=True)
    return summary


_FINISHED = ("complete", "truncated")
