"""Killing a run part-way (the fault tests of detect-bag and demo): SIGKILL once its records
file holds a given number of lines."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path


def lines_in(path: Path) -> int:
    """Complete lines in ``path`` so far (0 while it does not exist)."""
    try:
        return path.read_bytes().count(b"\n")
    except FileNotFoundError:
        return 0


def kill_after(
    argv: list[str],
    records: Path,
    lines: int,
    env: dict[str, str] | None = None,
    cwd: Path | None = None,
    timeout_s: float = 300.0,
) -> None:
    """Start ``argv`` and SIGKILL it once ``records`` holds ``lines`` lines (or it ends)."""
    process = subprocess.Popen(
        argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, cwd=cwd
    )
    deadline = time.monotonic() + timeout_s
    while process.poll() is None and time.monotonic() < deadline:
        if lines_in(records) >= lines:
            os.kill(process.pid, signal.SIGKILL)
            break
        time.sleep(0.001)
    process.wait(timeout=30)
