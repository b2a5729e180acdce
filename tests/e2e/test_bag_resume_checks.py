"""``detect-bag --resume`` continues only the run it finds: the same bag, the same settings,
records that are whole; anything else is one error line and the folder is left as it was."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from tests.bag_scenes import write_scene_bag

from lcfusion.adapters.rosbag.fingerprint import SPAN_BYTES, bag_fingerprint
from lcfusion.app.cli import main

LOCALISE = ["--no-camera", "--no-frames", "--quiet"]


def _run(bag: Path, out: Path, *extra: str) -> int:
    return main(["detect-bag", str(bag), *LOCALISE, "--out", str(out), *extra])


def _indices(out: Path) -> list[int]:
    lines = (out / "detections.jsonl").read_text(encoding="utf-8").splitlines()
    return [int(json.loads(line)["index"]) for line in lines]


@pytest.fixture
def bag(tmp_path: Path) -> Path:
    return write_scene_bag(tmp_path / "a.bag", n_scans=8).path


@pytest.fixture
def cut(tmp_path: Path, bag: Path) -> Path:
    """A run of ``bag`` stopped after three records (``--end``), as a resume finds it."""
    out = tmp_path / "out"
    assert _run(bag, out, "--end", "0.25") == 0
    assert _indices(out) == [0, 1, 2]
    return out


def _refused(capsys: pytest.CaptureFixture[str], out: Path, before: bytes, *fragments: str) -> None:
    err = capsys.readouterr().err
    assert err.startswith("error: ")
    assert err.count("\n") == 1
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in err
    assert (out / "detections.jsonl").read_bytes() == before


def test_resume_carries_a_run_on_to_the_end_of_its_bag(cut: Path, bag: Path) -> None:
    assert _run(bag, cut, "--resume") == 0
    assert _indices(cut) == list(range(8))
    run = json.loads((cut / "run.json").read_text())
    assert run["bag"] == bag_fingerprint(bag).as_dict()
    assert run["settings"]["no_camera"] is True


def test_a_bag_that_moved_is_the_same_bag(cut: Path, bag: Path, tmp_path: Path) -> None:
    moved = tmp_path / "elsewhere" / "renamed.bag"
    moved.parent.mkdir()
    shutil.copy(bag, moved)
    assert _run(moved, cut, "--resume") == 0
    assert _indices(cut) == list(range(8))


def test_resume_into_a_run_of_another_bag_is_refused(
    cut: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    other = write_scene_bag(tmp_path / "b.bag", n_scans=8, t0_s=2000.0).path
    before = (cut / "detections.jsonl").read_bytes()
    capsys.readouterr()
    assert _run(other, cut, "--resume") == 2
    _refused(capsys, cut, before, "holds a run of another bag", "a.bag", "b.bag")


@pytest.mark.parametrize(
    ("extra", "named"),
    [
        (["--every", "2"], "every: 1 then, 2 now"),
        (["--slop", "0.02"], "sync.slop_s: 0.05 then, 0.02 now"),
        (["--scan-topic", "/scan"], "scan_topic: None then, '/scan' now"),
        (["--end", "0.1"], "--end 0.1, before the earlier run's end (--end 0.25)"),
    ],
)
def test_resume_with_other_settings_is_refused_naming_them(
    cut: Path,
    bag: Path,
    capsys: pytest.CaptureFixture[str],
    extra: list[str],
    named: str,
) -> None:
    before = (cut / "detections.jsonl").read_bytes()
    capsys.readouterr()
    assert _run(bag, cut, "--resume", *extra) == 2
    _refused(capsys, cut, before, named)


def test_records_without_a_run_file_are_not_resumed(
    cut: Path, bag: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (cut / "run.json").unlink()
    before = (cut / "detections.jsonl").read_bytes()
    capsys.readouterr()
    assert _run(bag, cut, "--resume") == 2
    _refused(capsys, cut, before, "holds records but no run.json")


def test_a_record_beyond_the_bag_is_reported_not_taken_for_the_end(
    cut: Path, bag: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with (cut / "detections.jsonl").open("a") as handle:
        handle.write('{"index": 99999}\n')
    capsys.readouterr()
    assert _run(bag, cut, "--resume") == 2
    err = capsys.readouterr().err
    assert "holds records up to index 99999, but this run has only 8 candidates" in err
    assert json.loads((cut / "summary.json").read_text())["status"] == "failed"


@pytest.mark.parametrize(
    ("damage", "reason"),
    [
        (b"not json at all\n", "line 2 is damaged (not a JSON object) and 2 more lines"),
        (b'{"stamp": 1.0}\n', "line 2 is damaged (not a record of this file)"),
        (b'{"index": 0}\n', "line 2 is damaged (not a record of this file)"),
    ],
)
def test_damage_before_the_last_line_is_reported_not_dropped(
    cut: Path, bag: Path, capsys: pytest.CaptureFixture[str], damage: bytes, reason: str
) -> None:
    records = cut / "detections.jsonl"
    lines = records.read_bytes().splitlines(keepends=True)
    records.write_bytes(lines[0] + damage + b"".join(lines[1:]))
    before = records.read_bytes()
    capsys.readouterr()
    assert _run(bag, cut, "--resume") == 2
    _refused(capsys, cut, before, reason, "repairs only a damaged last line")


def test_a_file_of_random_bytes_is_not_overwritten(
    cut: Path, bag: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    records = cut / "detections.jsonl"
    records.write_bytes(bytes(range(256)) * 8)
    before = records.read_bytes()
    capsys.readouterr()
    assert _run(bag, cut, "--resume") == 2
    _refused(capsys, cut, before, "line 1 is damaged")


def test_a_half_written_last_line_is_repaired(cut: Path, bag: Path) -> None:
    with (cut / "detections.jsonl").open("a") as handle:
        handle.write('{"index": 3, "stamp": 1000.3, "clus')
    assert _run(bag, cut, "--resume") == 0
    assert _indices(cut) == list(range(8))


def test_a_complete_folder_of_another_bag_is_not_skipped_in_a_batch(
    tmp_path: Path, bag: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "batch"
    (tmp_path / "x").mkdir()
    other = write_scene_bag(tmp_path / "x" / "a.bag", n_scans=5, t0_s=50.0).path
    assert main(["detect-bag", str(other), *LOCALISE, "--out", str(out), "--window", "9"]) == 0
    capsys.readouterr()
    # out/a holds the other a.bag's complete run: resuming with this a.bag must not skip it
    argv = ["detect-bag", str(bag), *LOCALISE, "--out", str(out), "--resume", "--json"]
    assert main([*argv, "--window", "9"]) == 2
    captured = capsys.readouterr()
    row = json.loads(captured.out.strip().splitlines()[-1])["bags"][0]
    assert row["status"] == "failed"
    assert "holds a run of another bag" in row["errors"][0]


def test_the_fingerprint_sees_a_changed_end_and_a_changed_size(tmp_path: Path) -> None:
    big = tmp_path / "big.bag"
    write_scene_bag(big, n_scans=120, image_size=(640, 480))
    assert big.stat().st_size > 2 * SPAN_BYTES
    first = bag_fingerprint(big)
    assert bag_fingerprint(big) == first
    data = bytearray(big.read_bytes())
    data[-10] ^= 0xFF
    big.write_bytes(bytes(data))
    assert bag_fingerprint(big).sha256 != first.sha256
    big.write_bytes(bytes(data) + b"\0")
    assert bag_fingerprint(big).size == first.size + 1


def test_the_fingerprint_of_a_rosbag2_folder_covers_its_metadata(tmp_path: Path) -> None:
    folder = write_scene_bag(tmp_path / "r2", n_scans=3, bag_format="ros2-sqlite").path
    first = bag_fingerprint(folder)
    assert bag_fingerprint(folder / "metadata.yaml") == first
    metadata = folder / "metadata.yaml"
    metadata.write_text(metadata.read_text() + "\n# touched\n")
    assert bag_fingerprint(folder).sha256 != first.sha256
