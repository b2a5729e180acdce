"""A bag run in windows and merged writes exactly what the run of the whole bag writes."""

from __future__ import annotations

import json
import random
from pathlib import Path

import pytest
from tests.bag_scenes import write_messy_bag
from tests.fakes import FakeClassifier

from lcfusion.app.bag_run import BagRunOptions, IndexWindow
from lcfusion.app.bag_windows import (
    WINDOWS_DIR,
    merge_windows,
    split_candidates,
    window_count,
    window_folder,
)
from lcfusion.app.bootstrap import detect_bag, plan_bag_windows
from lcfusion.core.types import Prediction, UInt8Image
from lcfusion.errors import ConfigError

#: Summary keys that differ between any two runs (times) or by where they ran.
_RUN_KEYS = ("wall_s", "latency_ms", "out_dir", "frames_this_run")


def _by_brightness(crop: UInt8Image) -> Prediction:
    """A label that depends on the crop, so that a crop taken differently shows."""
    level = round(float(crop.mean()) / 8.0)
    return Prediction(((f"level {level}", 0.7), ("other", 0.2)))


def _records(folder: Path) -> list[dict[str, object]]:
    lines = (folder / "detections.jsonl").read_text(encoding="utf-8").splitlines()
    return [{k: v for k, v in json.loads(x).items() if k != "timing_ms"} for x in lines]


def _summary(folder: Path) -> dict[str, object]:
    document = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    return {k: v for k, v in document.items() if k not in _RUN_KEYS}


def _run(bag: Path, out: Path, window: IndexWindow | None = None, every: int = 1) -> None:
    options = BagRunOptions(out_dir=out, every=every)
    detect_bag(bag, options, classifier=FakeClassifier(_by_brightness), window=window)


def _run_windowed(bag: Path, bag_dir: Path, windows: list[IndexWindow], every: int = 1) -> None:
    for window in windows:
        _run(bag, window_folder(bag_dir, window), window, every)
    merge_windows(bag_dir, windows)


def _assert_same_run(whole: Path, merged: Path) -> None:
    assert _records(merged) == _records(whole)
    warnings = (whole / "warnings.jsonl").read_text(encoding="utf-8")
    assert (merged / "warnings.jsonl").read_text(encoding="utf-8") == warnings
    assert _summary(merged) == _summary(whole)
    assert sorted(p.name for p in (merged / "frames").iterdir()) == sorted(
        p.name for p in (whole / "frames").iterdir()
    )
    assert not (merged / WINDOWS_DIR).exists()


def _cuts(seed: int, candidates: int) -> list[IndexWindow]:
    """Random windows: cuts anywhere, windows of a single candidate included."""
    rng = random.Random(seed)
    cuts = sorted(rng.sample(range(1, candidates), rng.randint(1, 6)))
    stops: list[int | None] = [*cuts, None]
    return [IndexWindow(a, b) for a, b in zip([0, *cuts], stops, strict=True)]


@pytest.fixture(scope="module")
def messy(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("messy")
    bag = write_messy_bag(folder / "messy.bag")
    whole = folder / "whole"
    _run(bag, whole)
    return bag, whole


def test_the_messy_bag_exercises_every_kind_of_state_at_the_cuts(messy: tuple[Path, Path]) -> None:
    _, whole = messy
    summary = json.loads((whole / "summary.json").read_text(encoding="utf-8"))
    assert summary["warnings"] == {"bad_image": 2, "bad_scan": 2}
    sync = summary["sync"]
    assert sync["pairs"] == len(_records(whole)) + 2  # the two corrupt images are no record
    assert sync["scans_dropped"]["no_match"] > 0  # more scans than images: pairing matters


@pytest.mark.parametrize("parts", [2, 3, 5])
def test_windows_of_equal_share_merge_into_the_whole_run(
    messy: tuple[Path, Path], tmp_path: Path, parts: int
) -> None:
    bag, whole = messy
    windows = plan_bag_windows(bag, BagRunOptions(out_dir=tmp_path), 3.0 / parts)
    assert len(windows) == parts
    _run_windowed(bag, tmp_path / "merged", windows)
    _assert_same_run(whole, tmp_path / "merged")


@pytest.mark.parametrize("seed", range(6))
def test_windows_cut_anywhere_merge_into_the_whole_run(
    messy: tuple[Path, Path], tmp_path: Path, seed: int
) -> None:
    bag, whole = messy
    _run_windowed(bag, tmp_path / "merged", _cuts(seed, len(_records(whole)) + 2))
    _assert_same_run(whole, tmp_path / "merged")


def test_windows_keep_the_every_nth_numbering_of_the_whole_run(
    messy: tuple[Path, Path], tmp_path: Path
) -> None:
    bag, _ = messy
    _run(bag, tmp_path / "whole", every=3)
    _run_windowed(
        bag, tmp_path / "merged", [IndexWindow(0, 10), IndexWindow(10, 11), IndexWindow(11)], 3
    )
    _assert_same_run(tmp_path / "whole", tmp_path / "merged")
    assert [r["index"] for r in _records(tmp_path / "merged")][:4] == [0, 3, 6, 12]


def test_a_window_beyond_the_last_candidate_is_complete_and_empty(
    messy: tuple[Path, Path], tmp_path: Path
) -> None:
    bag, whole = messy
    windows = [IndexWindow(0, 30), IndexWindow(30, 500), IndexWindow(500)]
    _run_windowed(bag, tmp_path / "merged", windows)
    _assert_same_run(whole, tmp_path / "merged")


def test_merging_an_unfinished_window_is_refused_and_keeps_the_windows(
    messy: tuple[Path, Path], tmp_path: Path
) -> None:
    bag, _ = messy
    bag_dir = tmp_path / "merged"
    windows = [IndexWindow(0, 20), IndexWindow(20)]
    _run(bag, window_folder(bag_dir, windows[0]), windows[0])
    with pytest.raises(ConfigError, match="not the summary of a finished window"):
        merge_windows(bag_dir, windows)
    summary = window_folder(bag_dir, windows[1]) / "summary.json"
    summary.parent.mkdir(parents=True)
    document = json.loads((window_folder(bag_dir, windows[0]) / "summary.json").read_text())
    summary.write_text(json.dumps({**document, "status": "interrupted"}))
    with pytest.raises(ConfigError, match=r"windows \['000020-end'\] .* are not finished"):
        merge_windows(bag_dir, windows)
    assert window_folder(bag_dir, windows[0]).is_dir()
    assert not (bag_dir / "detections.jsonl").exists()


def test_split_candidates_cuts_equal_shares_and_leaves_the_last_window_open() -> None:
    assert split_candidates(10, 3) == [IndexWindow(0, 3), IndexWindow(3, 7), IndexWindow(7)]
    assert split_candidates(2, 5) == [IndexWindow(0, 1), IndexWindow(1)]
    assert split_candidates(0, 4) == [IndexWindow(0)]


def test_window_count_covers_the_span() -> None:
    assert window_count(60.0, 20.0) == 3
    assert window_count(61.0, 20.0) == 4
    assert window_count(0.0, 20.0) == 1
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ConfigError, match="--window must be a positive number"):
            window_count(60.0, bad)


def test_an_index_window_names_its_range_and_refuses_an_empty_one() -> None:
    window = IndexWindow(12, 40)
    assert window.name == "000012-000040"
    assert IndexWindow(40).name == "000040-end"
    assert [window.holds(i) for i in (11, 12, 39, 40)] == [False, True, True, False]
    assert window.ended(40)
    assert not window.ended(39)
    assert not IndexWindow(3).ended(10**6)
    for first, stop in ((5, 5), (-1, 3), (4, 2)):
        with pytest.raises(ConfigError, match="0 <= first < stop"):
            IndexWindow(first, stop)
