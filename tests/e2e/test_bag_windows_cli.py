"""``lcfusion detect-bag BAG --window SECONDS``: a long bag in windows, merged as one run."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from tests.bag_scenes import write_messy_bag, write_scene_bag

from lcfusion.app import bootstrap
from lcfusion.app.cli import main

QUIET = ["--quiet"]


def _records(folder: Path) -> list[dict[str, object]]:
    lines = (folder / "detections.jsonl").read_text(encoding="utf-8").splitlines()
    return [{k: v for k, v in json.loads(x).items() if k != "timing_ms"} for x in lines if x]


def _rows(capsys: pytest.CaptureFixture[str]) -> list[dict[str, Any]]:
    rows = json.loads(capsys.readouterr().out.strip().splitlines()[-1])["bags"]
    assert isinstance(rows, list)
    return rows


def _assert_same_output(alone: Path, merged: Path) -> None:
    assert _records(merged) == _records(alone)
    assert (merged / "warnings.jsonl").read_text() == (alone / "warnings.jsonl").read_text()
    assert sorted(p.name for p in (merged / "frames").iterdir()) == sorted(
        p.name for p in (alone / "frames").iterdir()
    )
    assert not (merged / "windows").exists()


@pytest.fixture
def bags(tmp_path: Path) -> list[Path]:
    """The messy camera bag (3 s) and a plain 6 s scene bag."""
    (tmp_path / "bags").mkdir()
    return [
        write_messy_bag(tmp_path / "bags" / "messy.bag"),
        write_scene_bag(tmp_path / "bags" / "plain.bag", n_scans=60, compressed=True).path,
    ]


def test_windows_of_a_batch_write_what_each_bag_alone_writes(
    tmp_path: Path, bags: list[Path], capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    argv = ["detect-bag", *map(str, bags), "--window", "0.7", "--out", str(out), "--json"]
    assert main([*argv, *QUIET]) == 0
    rows = _rows(capsys)
    assert [(r["bag"], r["status"], r["lines"], r["errors"]) for r in rows] == [
        (str(bags[0]), "complete", len(_records(out / "messy")), []),
        (str(bags[1]), "complete", 60, []),
    ]
    for bag in bags:
        alone = tmp_path / f"alone_{bag.stem}"
        assert main(["detect-bag", str(bag), "--out", str(alone), *QUIET]) == 0
        _assert_same_output(alone, out / bag.stem)


@pytest.mark.parametrize(("extra", "frames"), [([], 15), (["--start", "1.05", "--end", "4.0"], 8)])
def test_windows_without_a_camera_write_what_the_bag_alone_writes(
    tmp_path: Path, bags: list[Path], extra: list[str], frames: int
) -> None:
    out, alone = tmp_path / "out", tmp_path / "alone"
    argv = ["detect-bag", str(bags[1]), "--no-camera", "--every", "4", *extra, *QUIET]
    assert main([*argv, "--window", "1.0", "--out", str(out)]) == 0
    assert main([*argv, "--out", str(alone)]) == 0
    _assert_same_output(alone, out / "plain")
    summary = json.loads((out / "plain" / "summary.json").read_text())
    assert (summary["status"], summary["frames_processed"]) == ("complete", frames)


def test_a_failed_window_is_named_and_resume_runs_only_what_is_missing(
    tmp_path: Path,
    bags: list[Path],
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    real = bootstrap.detect_bag
    runs: list[str] = []

    def failing(*args: Any, **kwargs: Any) -> Any:
        window = kwargs["window"]
        runs.append(window.name)
        if window.first > 0 and window.stop is not None:
            raise RuntimeError("disk on fire")
        return real(*args, **kwargs)

    monkeypatch.setattr(bootstrap, "detect_bag", failing)
    out = tmp_path / "out"
    argv = ["detect-bag", str(bags[0]), "--window", "1.0", "--out", str(out), *QUIET, "--json"]
    assert main(argv) == 2
    captured = capsys.readouterr()
    rows = json.loads(captured.out.strip().splitlines()[-1])["bags"]
    assert rows[0]["status"] == "failed"
    assert rows[0]["errors"] == ["window 000015-000030: RuntimeError: disk on fire"]
    assert "messy.bag: window 000015-000030: RuntimeError: disk on fire" in captured.err
    assert runs == ["000000-000015", "000015-000030", "000015-000030", "000030-end"]
    assert sorted(p.name for p in (out / "messy" / "windows").iterdir()) == [
        "000000-000015",
        "000030-end",
    ]
    assert not (out / "messy" / "detections.jsonl").exists()

    assert main(argv[:-1]) == 2  # without --resume an earlier run's windows are not touched
    assert "holds the windows of an earlier run; pass --resume" in capsys.readouterr().err

    runs.clear()

    def counted(*args: Any, **kwargs: Any) -> Any:
        runs.append(kwargs["window"].name)
        return real(*args, **kwargs)

    monkeypatch.setattr(bootstrap, "detect_bag", counted)
    assert main([*argv, "--resume"]) == 0
    assert runs == ["000015-000030"]  # the two finished windows were skipped
    monkeypatch.undo()
    alone = tmp_path / "alone"
    assert main(["detect-bag", str(bags[0]), "--out", str(alone), *QUIET]) == 0
    _assert_same_output(alone, out / "messy")


def test_a_complete_bag_is_skipped_on_resume_and_a_rerun_is_refused(
    tmp_path: Path, bags: list[Path], capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    argv = ["detect-bag", str(bags[0]), "--window", "1.0", "--out", str(out), *QUIET]
    assert main(argv) == 0
    before = (out / "messy" / "detections.jsonl").read_bytes()
    assert main([*argv, "--resume", "--json"]) == 0
    assert _rows(capsys)[0]["skipped"] is True
    assert (out / "messy" / "detections.jsonl").read_bytes() == before
    assert main(argv) == 2
    assert "already exists; pass --resume" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--window", "0"], "--window must be a positive number of seconds, got 0.0"),
        (["--window", "nan"], "--window must be a positive number of seconds, got nan"),
        (
            ["--window", "1", "--video", "10"],
            "--window cannot be combined with --mcap or --video (one file for the whole bag)",
        ),
        (
            ["--window", "1", "--mcap", "r.mcap"],
            "--window cannot be combined with --mcap or --video (one file for the whole bag)",
        ),
    ],
)
def test_bad_window_options_are_one_error_line(
    tmp_path: Path,
    bags: list[Path],
    capsys: pytest.CaptureFixture[str],
    extra: list[str],
    message: str,
) -> None:
    out = tmp_path / "out"
    assert main(["detect-bag", str(bags[0]), "--out", str(out), *extra, *QUIET]) == 2
    err = capsys.readouterr().err
    assert err == f"error: {message}\n"
    assert not (out / "messy").exists()
