"""``bench/first_detection.py``: seconds to a process's first record, and its failures."""

from __future__ import annotations

import importlib
import os
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import pytest

BENCH = Path(__file__).resolve().parents[2] / "bench"


@pytest.fixture(scope="module")
def bench() -> Iterator[ModuleType]:
    sys.path.insert(0, str(BENCH))
    try:
        yield importlib.import_module("first_detection")
    finally:
        sys.path.remove(str(BENCH))


def _writer(records: Path, delay_s: float, then_sleep_s: float) -> list[str]:
    code = (
        "import json, sys, time; time.sleep(float(sys.argv[2])); "
        "f = open(sys.argv[1], 'w'); f.write(json.dumps({'timing_ms': {'localise': 1.5}}));"
        "f.flush(); time.sleep(0.2); f.write('\\n'); f.flush(); time.sleep(float(sys.argv[3]))"
    )
    return [sys.executable, "-c", code, str(records), str(delay_s), str(then_sleep_s)]


def test_the_time_is_to_the_first_complete_line_and_the_process_is_stopped(
    bench: ModuleType, tmp_path: Path
) -> None:
    records = tmp_path / "detections.jsonl"
    start = time.perf_counter()
    result = bench.first_record(_writer(records, 0.3, 60.0), records, dict(os.environ))
    assert time.perf_counter() - start < 30.0  # not the writer's 60 s: it was stopped
    assert 0.5 <= result["seconds"] < 30.0  # 0.3 s, then the line ends 0.2 s later
    assert result["timing_ms"] == {"localise": 1.5}


def test_a_process_that_ends_without_a_record_is_an_error(
    bench: ModuleType, tmp_path: Path
) -> None:
    command = [sys.executable, "-c", "import sys; sys.exit('no scans')", "demo"]
    with pytest.raises(RuntimeError, match="ended"):
        bench.first_record(command, tmp_path / "none.jsonl", dict(os.environ))
