"""Many bags at once (``lcfusion detect-bag BAG… [--workers N] [--window S]``): bag tasks.

Each bag is an independent task run by :func:`lcfusion.app.bootstrap.detect_bag` into
``OUT/<bag name>/``, exactly as a run of that bag alone writes it (``detections.jsonl``,
``warnings.jsonl``, ``summary.json``, frames), so the outputs do not depend on how many
workers ran them or in which order they finished. With ``--window`` a long bag is several
tasks, one per window of its candidates (:mod:`lcfusion.app.bag_windows`), merged into the
same folder once all have finished. A worker loads the classifier once for all its tasks.
With ``--resume`` a bag whose ``summary.json`` says ``complete`` is skipped, a finished
window too, and any other continues where it stopped.

This module holds the pure parts: expanding the command line's paths into bags, naming their
output folders, the tasks, the per-bag outcome of a bag's windows and the batch summary
(``--json``).
"""

from __future__ import annotations

import dataclasses
import glob
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from lcfusion.app.bag_run import (
    DETECTIONS_FILE,
    BagRunOptions,
    IndexWindow,
    check_out_dir,
    read_summary,
)
from lcfusion.app.bag_windows import WINDOWS_DIR, window_folder
from lcfusion.app.config import DetectorConfig
from lcfusion.core.batch import TaskOutcome
from lcfusion.errors import ConfigError, FormatError

__all__ = [
    "BagResult",
    "BagTask",
    "WindowPlan",
    "bag_outcomes",
    "bag_tasks",
    "batch_summary",
    "count_lines",
    "expand_bags",
    "is_complete",
    "names_many",
]

#: The windows of a bag's candidates (``--window``): ``plan(bag, options)``.
WindowPlan = Callable[[Path, BagRunOptions], list[IndexWindow]]

#: File suffixes of single-file bags found inside a folder of bags.
_BAG_SUFFIXES = (".bag", ".mcap", ".db3")


@dataclass(frozen=True)
class BagTask:
    """One bag of a batch, or one window of it, and how to run it.

    Attributes:
        bag: the bag (a ROS 1 file, a rosbag2 folder or storage file).
        options: the ``detect-bag`` options, ``out_dir`` set to the task's own folder (the
            bag's, or its window's inside it).
        config: the detector settings.
        bag_dir: the bag's output folder.
        window: the candidates this task processes; ``None`` for the whole bag.
    """

    bag: Path
    options: BagRunOptions
    config: DetectorConfig
    bag_dir: Path
    window: IndexWindow | None = None


@dataclass(frozen=True)
class BagResult:
    """What one bag's run left in its folder.

    Attributes:
        bag: the bag's path.
        out_dir: its output folder.
        status: the run's status (``complete``, ``truncated``, ``interrupted``, ``failed``).
        scans: LaserScan messages of the selected scan topic in the bag.
        lines: records in its ``detections.jsonl``.
        skipped: the bag was complete before this run (``--resume``) and was not run again.
    """

    bag: str
    out_dir: str
    status: str
    scans: int
    lines: int
    skipped: bool = False


def _is_bag(path: Path) -> bool:
    if path.is_dir():
        return (path / "metadata.yaml").is_file()
    return path.suffix.lower() in _BAG_SUFFIXES


def names_many(path: Path) -> bool:
    """Whether one command-line path stands for several bags: a glob pattern, or a folder
    that is not itself a rosbag2 bag (a folder of bags)."""
    return glob.has_magic(str(path)) or (path.is_dir() and not _is_bag(path))


def expand_bags(paths: Sequence[Path]) -> list[Path]:
    """The bags named by the command line, in the order given.

    A path is a bag (a ROS 1 file, a rosbag2 folder or its storage file), a folder of bags
    (its ``*.bag``, ``*.mcap``, ``*.db3`` files and rosbag2 folders, sorted by name, not
    recursing), or a glob pattern (``'runs/*.bag'``, matches sorted). A bag named twice is
    kept once.

    Raises:
        ConfigError: a path that is neither, or a folder or pattern with no bag.
    """
    found: list[Path] = []
    for path in paths:
        if not names_many(path):
            found.append(path)  # a bag, or a path the reader will name as missing
        elif glob.has_magic(str(path)):
            root = Path(path.anchor) if path.is_absolute() else Path()
            pattern = str(path.relative_to(root))
            matches = [m for m in sorted(root.glob(pattern)) if _is_bag(m)]
            if not matches:
                raise ConfigError(f"no bag matches {str(path)!r}")
            found.extend(matches)
        else:
            inside = sorted(p for p in path.iterdir() if _is_bag(p))
            if not inside:
                raise ConfigError(
                    f"{path} holds no bag (.bag, .mcap or .db3 files, or rosbag2 folders)"
                )
            found.extend(inside)
    seen: set[Path] = set()
    unique: list[Path] = []
    for bag in found:
        if bag.resolve() not in seen:
            seen.add(bag.resolve())
            unique.append(bag)
    return unique


def _out_name(bag: Path) -> str:
    """The folder a bag's output goes into: its name without a storage suffix."""
    return (bag.name if bag.is_dir() else bag.stem).removesuffix(".bag")


def bag_tasks(
    bags: Sequence[Path],
    options: BagRunOptions,
    config: DetectorConfig,
    windows: WindowPlan | None = None,
) -> list[BagTask]:
    """The tasks of a batch, each bag writing into ``options.out_dir / <bag name>``.

    One task per bag; with ``windows`` one per window of a bag that has several (into
    ``<bag name>/windows/FIRST-STOP``). With ``resume`` a bag that is complete, or holds the
    records of a run of it whole, is one task (skipped, or resumed whole).

    Raises:
        ConfigError: two bags whose outputs would share a folder (same name), ``--mcap``
            with several bags (one MCAP file cannot hold several runs), windows with
            ``--mcap`` or ``--video`` (one file per bag) or ``--tracks`` (a track runs through
            the bag), or, without ``resume``, a bag folder that holds an earlier run's
            records or windows.
    """
    if options.mcap_path is not None and len(bags) > 1:
        raise ConfigError("--mcap names one file: run one bag at a time to write MCAP results")
    if windows is not None and (options.mcap_path is not None or options.video_fps is not None):
        raise ConfigError(
            "--window cannot be combined with --mcap or --video (one file for the whole bag)"
        )
    if windows is not None and options.tracks:
        raise ConfigError(
            "--window cannot be combined with --tracks: a track runs through the whole bag"
        )
    by_name: dict[str, Path] = {}
    for bag in bags:
        name = _out_name(bag)
        if name in by_name:
            raise ConfigError(
                f"{by_name[name]} and {bag} would both write into {Path(options.out_dir) / name}; "
                "rename one, or run them into different --out folders"
            )
        by_name[name] = bag
    tasks: list[BagTask] = []
    for name, bag in by_name.items():
        bag_dir = Path(options.out_dir) / name
        whole = BagTask(bag, dataclasses.replace(options, out_dir=bag_dir), config, bag_dir)
        started_whole = count_lines(bag_dir / DETECTIONS_FILE) > 0 or is_complete(bag_dir)
        plan = (
            [] if windows is None or (options.resume and started_whole) else windows(bag, options)
        )
        if len(plan) <= 1:
            tasks.append(whole)
            continue
        if not options.resume:
            check_out_dir(bag_dir, resume=False)
            if (bag_dir / WINDOWS_DIR).is_dir() and any((bag_dir / WINDOWS_DIR).iterdir()):
                raise ConfigError(
                    f"{bag_dir / WINDOWS_DIR} holds the windows of an earlier run; pass "
                    "--resume to continue it or choose another --out"
                )
        for window in plan:
            folder = window_folder(bag_dir, window)
            tasks.append(
                BagTask(bag, dataclasses.replace(options, out_dir=folder), config, bag_dir, window)
            )
    return tasks


def is_complete(folder: Path) -> bool:
    """Whether ``folder`` holds a finished run (its ``summary.json`` says ``complete``)."""
    try:
        return read_summary(folder).status == "complete"
    except FormatError:
        return False


def count_lines(path: Path) -> int:
    """Non-empty lines of a text file (0 when it does not exist)."""
    if not path.is_file():
        return 0
    with path.open("rb") as handle:
        return sum(1 for line in handle if line.strip())


def bag_outcomes(
    tasks: Sequence[BagTask],
    outcomes: Sequence[TaskOutcome[BagResult]],
    merge: Callable[[BagTask, Sequence[IndexWindow]], BagResult],
) -> tuple[list[BagTask], list[TaskOutcome[BagResult]]]:
    """One task and outcome per bag, in batch order, from the outcomes of its tasks.

    A bag run whole keeps its own. A bag in windows is merged (``merge(bag task, windows)``,
    see :func:`lcfusion.app.bag_windows.merge_windows`) when every window succeeded; else
    its outcome is failed with each failed window's error (``window FIRST-STOP: …``), and the
    finished windows stay for ``--resume``.
    """
    groups: dict[Path, list[tuple[BagTask, TaskOutcome[BagResult]]]] = {}
    for task, outcome in zip(tasks, outcomes, strict=True):
        groups.setdefault(task.bag_dir, []).append((task, outcome))
    bag_list: list[BagTask] = []
    merged: list[TaskOutcome[BagResult]] = []
    for index, parts in enumerate(groups.values()):
        first = parts[0][0]
        attempts = max(outcome.attempts for _, outcome in parts)
        if first.window is None:
            bag_list.append(first)
            merged.append(dataclasses.replace(parts[0][1], index=index))
            continue
        whole = BagTask(
            first.bag,
            dataclasses.replace(first.options, out_dir=first.bag_dir),
            first.config,
            first.bag_dir,
        )
        bag_list.append(whole)
        errors = [
            f"window {task.window.name}: {outcome.error}"
            for task, outcome in parts
            if outcome.error is not None and task.window is not None
        ]
        if errors:
            merged.append(TaskOutcome(index, None, "; ".join(errors), attempts))
            continue
        windows = [task.window for task, _ in parts if task.window is not None]
        value = merge(whole, windows)
        skipped = all(outcome.value is not None and outcome.value.skipped for _, outcome in parts)
        merged.append(
            TaskOutcome(index, dataclasses.replace(value, skipped=skipped), None, attempts)
        )
    return bag_list, merged


def batch_summary(
    tasks: Sequence[BagTask],
    outcomes: Sequence[TaskOutcome[BagResult]],
    workers: int,
    seconds: float,
) -> dict[str, object]:
    """The ``--json`` summary: per bag its scans, lines and errors; the workers; wall time."""
    bags = []
    for task, outcome in zip(tasks, outcomes, strict=True):
        result = outcome.value
        bags.append(
            {
                "bag": str(task.bag),
                "out_dir": str(task.options.out_dir),
                "status": "failed" if result is None else result.status,
                "scans": 0 if result is None else result.scans,
                "lines": count_lines(Path(task.options.out_dir) / DETECTIONS_FILE),
                "skipped": False if result is None else result.skipped,
                "errors": [] if outcome.error is None else [outcome.error],
                "attempts": outcome.attempts,
            }
        )
    return {"bags": bags, "workers": workers, "seconds": seconds}
