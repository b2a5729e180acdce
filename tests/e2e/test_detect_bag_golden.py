"""``detect-bag`` on every real bag writes the records it wrote before the architecture change.

The golden file was recorded by :mod:`tests.e2e.golden_bags` from the code before the
message layer, the sink and the bag runner were reshaped; every line of every bag's
``detections.jsonl`` (timings aside) and every exit code and error line must still match.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from tests.e2e.golden_bags import ros2_twin, run_detect_bag, shared_bags

from lcfusion.app.bag_run import BagRunOptions
from lcfusion.app.bootstrap import describe_bag, plan_bag_windows

GOLDEN = Path(__file__).with_name("golden") / "detect_bag_shared.json"


@pytest.mark.slow
def test_detect_bag_writes_the_golden_records_for_every_shared_bag(
    shared_data: Path, tmp_path: Path
) -> None:
    golden: dict[str, dict[str, object]] = json.loads(GOLDEN.read_text(encoding="utf-8"))
    bags = {str(bag.relative_to(shared_data)): bag for bag in shared_bags(shared_data)}
    assert sorted(bags) == sorted(golden)
    for name, bag in bags.items():
        got = run_detect_bag(bag, tmp_path / bag.stem)
        want = golden[name]
        assert (got["exit_code"], got["error"]) == (want["exit_code"], want["error"]), name
        digests, expected = got["digests"], want["digests"]
        assert isinstance(digests, list)
        assert isinstance(expected, list)
        assert len(digests) == len(expected), name
        pairs = enumerate(zip(digests, expected, strict=True))
        first_diff = next((i for i, (a, b) in pairs if a != b), None)
        assert first_diff is None, f"{name}: record {first_diff} differs from the golden one"


@pytest.mark.slow
def test_detect_bag_in_windows_writes_the_golden_records_for_every_shared_bag(
    shared_data: Path, tmp_path: Path
) -> None:
    golden: dict[str, dict[str, object]] = json.loads(GOLDEN.read_text(encoding="utf-8"))
    split = 0
    for bag in shared_bags(shared_data):
        want = golden[str(bag.relative_to(shared_data))]
        window_s = 1.0  # demo.bag cannot be read: the same error either way
        if want["exit_code"] == 0:
            window_s = float(describe_bag(bag)["duration_s"]) / 4.0  # type: ignore[arg-type]
            options = BagRunOptions(out_dir=tmp_path)
            split += len(plan_bag_windows(bag, options, window_s)) == 4
        got = run_detect_bag(bag, tmp_path / bag.stem, window_s=window_s)
        assert (got["exit_code"], got["error"]) == (want["exit_code"], want["error"]), bag.name
        assert got["digests"] == want["digests"], bag.name
    assert split == 7


@pytest.mark.slow
@pytest.mark.parametrize(("storage", "opened"), [("sqlite3", "folder"), ("mcap", "mcap file")])
def test_detect_bag_writes_the_golden_records_for_the_ros2_twin_of_every_shared_bag(
    shared_data: Path, tmp_path: Path, storage: str, opened: str
) -> None:
    golden: dict[str, dict[str, object]] = json.loads(GOLDEN.read_text(encoding="utf-8"))
    twins = 0
    for bag in shared_bags(shared_data):
        want = golden[str(bag.relative_to(shared_data))]
        if want["exit_code"] != 0 or bag.name == "demo_indexfixed.bag":
            # rosbags cannot convert a bag it cannot read (demo.bag's broken index) nor one
            # whose definitions predate its ROS 1 reader (demo_indexfixed.bag, 2010).
            continue
        folder = ros2_twin(bag, tmp_path / f"{bag.stem}_{storage}", storage)
        path = folder if opened == "folder" else next(folder.glob("*.mcap"))
        got = run_detect_bag(path, tmp_path / f"out_{bag.stem}_{storage}")
        assert (got["exit_code"], got["error"]) == (0, None), bag.name
        assert got["digests"] == want["digests"], bag.name
        twins += 1
    assert twins == 6
