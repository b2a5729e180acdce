"""Golden records of ``detect-bag`` on the real bags of ``../shared/data/bags``.

A golden file holds, per bag, the outcome of ``lcfusion detect-bag BAG --no-frames``: the exit
code, the first line of stderr when it failed, and one digest per line of
``detections.jsonl`` (SHA-256 of the record without ``timing_ms``, keys sorted), so a change
that alters any cluster, stamp or index of any frame is caught without storing megabytes.

Record a new golden file (only when a change of output is intended and explained)::

    python -m tests.e2e.golden_bags tests/e2e/golden/detect_bag_shared.json
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import sys
from pathlib import Path

from tests.conftest import SHARED_DATA

from lcfusion.app.cli import main

#: Keys of a record that vary from run to run (wall-clock timings).
VOLATILE_KEYS = ("timing_ms",)


def record_digest(record: dict[str, object]) -> str:
    """The digest of one ``detections.jsonl`` record, volatile keys left out."""
    stable = {key: value for key, value in record.items() if key not in VOLATILE_KEYS}
    text = json.dumps(stable, sort_keys=True, allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def shared_bags(data: Path = SHARED_DATA) -> list[Path]:
    """Every ``.bag`` below ``data/bags``, sorted by path."""
    return sorted((data / "bags").rglob("*.bag"))


def run_detect_bag(bag: Path, out: Path, window_s: float | None = None) -> dict[str, object]:
    """Run ``detect-bag`` on ``bag`` into ``out`` (with ``window_s``: in windows of that many
    seconds, into ``out/<bag name>``); its exit code, error line and line digests."""
    stderr = io.StringIO()
    argv = ["detect-bag", str(bag), "--out", str(out), "--no-frames", "--quiet"]
    if window_s is not None:
        argv += ["--window", str(window_s)]
        out = out / bag.stem
    with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO()):
        code = main(argv)
    errors = [
        line.replace(str(SHARED_DATA), "<shared>")
        for line in stderr.getvalue().splitlines()
        if line.startswith("error:")
    ]
    detections = out / "detections.jsonl"
    lines = detections.read_text(encoding="utf-8").splitlines() if detections.exists() else []
    return {
        "exit_code": code,
        "error": errors[0] if errors else None,
        "digests": [record_digest(json.loads(line)) for line in lines],
    }


def ros2_twin(bag: Path, folder: Path, storage: str) -> Path:
    """``bag`` converted to rosbag2 (``sqlite3`` or ``mcap`` storage) by rosbags' converter."""
    from rosbags.convert import convert
    from rosbags.typesys import Stores, get_typestore

    ros2 = get_typestore(Stores.ROS2_HUMBLE)
    convert([bag], folder, storage, 9, None, "file", None, ros2, [], [], [], [])
    return folder


def record(path: Path, work: Path) -> None:
    """Write the golden file ``path`` for every shared bag (outputs go under ``work``)."""
    golden = {
        str(bag.relative_to(SHARED_DATA)): run_detect_bag(bag, work / bag.stem)
        for bag in shared_bags()
    }
    path.write_text(json.dumps(golden, indent=1) + "\n", encoding="utf-8")


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        record(Path(sys.argv[1]), Path(folder))
