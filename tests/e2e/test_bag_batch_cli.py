"""``lcfusion detect-bag BAG… [--workers N]``: many bags, each as its own run writes it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from tests.bag_scenes import write_scene_bag

from lcfusion.app.cli import main

LOCALISE = ["--no-camera", "--no-frames", "--quiet"]


def _records(folder: Path) -> list[dict[str, object]]:
    lines = (folder / "detections.jsonl").read_text(encoding="utf-8").splitlines()
    return [
        {k: v for k, v in json.loads(line).items() if k != "timing_ms"} for line in lines if line
    ]


def _bags(folder: Path) -> list[Path]:
    """Three small bags of different lengths: ROS 1, ROS 2 SQLite and ROS 2 MCAP."""
    folder.mkdir()
    return [
        write_scene_bag(folder / "a.bag", n_scans=3).path,
        write_scene_bag(folder / "b", n_scans=5, bag_format="ros2-sqlite").path,
        write_scene_bag(folder / "c", n_scans=4, bag_format="ros2-mcap").path,
    ]


def _summary(capsys: pytest.CaptureFixture[str]) -> dict[str, object]:
    document = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert isinstance(document, dict)
    return document


def test_each_bag_of_a_batch_gets_the_folder_a_run_of_it_alone_writes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bags = _bags(tmp_path / "bags")
    out = tmp_path / "batch"
    assert main(["detect-bag", *map(str, bags), *LOCALISE, "--out", str(out), "--json"]) == 0
    summary = _summary(capsys)
    assert summary["workers"] == 1
    assert isinstance(summary["seconds"], float)
    rows = summary["bags"]
    assert isinstance(rows, list)
    assert [(r["bag"], r["scans"], r["lines"], r["errors"]) for r in rows] == [
        (str(bags[0]), 3, 3, []),
        (str(bags[1]), 5, 5, []),
        (str(bags[2]), 4, 4, []),
    ]
    for bag, name in zip(bags, ("a", "b", "c"), strict=True):
        alone = tmp_path / f"alone_{name}"
        assert main(["detect-bag", str(bag), *LOCALISE, "--out", str(alone)]) == 0
        assert _records(out / name) == _records(alone)
        assert json.loads((out / name / "summary.json").read_text())["status"] == "complete"


def test_a_folder_of_bags_is_the_batch_of_its_bags_in_name_order(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bags = _bags(tmp_path / "bags")
    (tmp_path / "bags" / "notes.txt").write_text("not a bag")
    assert (
        main(
            [
                "detect-bag",
                str(tmp_path / "bags"),
                *LOCALISE,
                "--out",
                str(tmp_path / "o"),
                "--json",
            ]
        )
        == 0
    )
    rows = _summary(capsys)["bags"]
    assert isinstance(rows, list)
    assert [r["bag"] for r in rows] == [str(b) for b in bags]


def test_resume_skips_finished_bags_and_continues_a_cut_one(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bags = _bags(tmp_path / "bags")
    out = tmp_path / "batch"
    # An earlier batch finished a/ and was interrupted in b/ after two records: what
    # Ctrl-C leaves (the records so far, and a summary saying "interrupted").
    assert main(["detect-bag", str(bags[0]), *LOCALISE, "--out", str(out / "a")]) == 0
    assert main(["detect-bag", str(bags[1]), *LOCALISE, "--out", str(out / "b")]) == 0
    records = out / "b" / "detections.jsonl"
    records.write_text("".join(records.read_text().splitlines(keepends=True)[:2]))
    summary = json.loads((out / "b" / "summary.json").read_text())
    (out / "b" / "summary.json").write_text(json.dumps({**summary, "status": "interrupted"}))
    before = (out / "a" / "detections.jsonl").read_bytes()
    argv = ["detect-bag", *map(str, bags), *LOCALISE, "--out", str(out), "--resume", "--json"]
    assert main(argv) == 0
    rows = _summary(capsys)["bags"]
    assert isinstance(rows, list)
    assert [(r["skipped"], r["lines"]) for r in rows] == [(True, 3), (False, 5), (False, 4)]
    assert (out / "a" / "detections.jsonl").read_bytes() == before
    assert [line["index"] for line in _records(out / "b")] == list(range(5))


def test_a_bad_bag_is_reported_by_name_and_the_others_complete(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bags = _bags(tmp_path / "bags")
    broken = tmp_path / "bags" / "broken.bag"
    broken.write_bytes(b"#ROSBAG V2.0\n" + b"\0" * 64)
    argv = ["detect-bag", str(bags[0]), str(broken), str(bags[2]), *LOCALISE]
    assert main([*argv, "--out", str(tmp_path / "o"), "--json"]) == 2
    captured = capsys.readouterr()
    rows = json.loads(captured.out.strip().splitlines()[-1])["bags"]
    assert [r["status"] for r in rows] == ["complete", "failed", "complete"]
    assert rows[1]["attempts"] == 2
    assert rows[1]["errors"][0].startswith("BagError: cannot read bag")
    assert captured.err.startswith("error: 1 of 3 bags failed: ")
    assert str(broken) in captured.err
    assert len(_records(tmp_path / "o" / "c")) == 4


def test_two_bags_with_one_output_name_are_refused_before_anything_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "x").mkdir()
    (tmp_path / "y").mkdir()
    first = write_scene_bag(tmp_path / "x" / "run.bag", n_scans=2).path
    second = write_scene_bag(tmp_path / "y" / "run", n_scans=2, bag_format="ros2-mcap").path
    out = tmp_path / "o"
    assert main(["detect-bag", str(first), str(second), *LOCALISE, "--out", str(out)]) == 2
    assert "would both write into" in capsys.readouterr().err
    assert not out.exists()


def test_mcap_results_are_for_one_bag_at_a_time(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bags = _bags(tmp_path / "bags")
    argv = ["detect-bag", *map(str, bags[:2]), *LOCALISE, "--mcap", str(tmp_path / "r.mcap")]
    assert main(argv) == 2
    assert "--mcap names one file" in capsys.readouterr().err


def test_two_workers_without_ray_say_how_to_install_it(tmp_path: Path) -> None:
    bags = _bags(tmp_path / "bags")
    code = (
        "import sys; sys.modules['ray'] = None\n"
        "from lcfusion.app.cli import main\n"
        "sys.exit(main(sys.argv[1:]))\n"
    )
    argv = [
        "detect-bag",
        *map(str, bags),
        *LOCALISE,
        "--workers",
        "2",
        "--out",
        str(tmp_path / "o"),
    ]
    result = subprocess.run(
        [sys.executable, "-c", code, *argv],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert "pip install 'lcfusion[ray]'" in result.stderr.strip().splitlines()[-1]


@pytest.mark.slow
def test_two_ray_workers_write_what_one_worker_writes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("ray", reason="Ray is not installed (pip install 'lcfusion[ray]')")
    bags = _bags(tmp_path / "bags")
    serial, parallel = tmp_path / "serial", tmp_path / "parallel"
    assert main(["detect-bag", *map(str, bags), *LOCALISE, "--out", str(serial)]) == 0
    argv = ["detect-bag", *map(str, bags), *LOCALISE, "--out", str(parallel), "--workers", "2"]
    assert main([*argv, "--json"]) == 0
    assert _summary(capsys)["workers"] == 2
    for name in ("a", "b", "c"):
        assert _records(parallel / name) == _records(serial / name)
    windowed = tmp_path / "windowed"  # and every bag cut in windows of two or three scans
    argv = ["detect-bag", *map(str, bags), *LOCALISE, "--workers", "2", "--window", "0.15"]
    assert main([*argv, "--out", str(windowed)]) == 0
    for name in ("a", "b", "c"):
        assert _records(windowed / name) == _records(serial / name)
