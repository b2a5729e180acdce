"""Picklable setup and work functions for the worker-pool tests (Ray workers import them)."""

from __future__ import annotations

import os
from pathlib import Path


def worker_state() -> dict[str, int]:
    """A worker's state: the process it was built in, and a counter of its tasks."""
    return {"pid": os.getpid(), "tasks": 0}


def square_or_fail(state: dict[str, int], task: int) -> tuple[int, int]:
    """``(pid, task²)``; a negative task raises, so that its retries can be counted."""
    state["tasks"] += 1
    if task < 0:
        raise ValueError(f"task {task} is negative")
    return state["pid"], task * task


def fail_first_time(state: dict[str, int], task: str) -> str:
    """Fails once per marker file (the first attempt creates it), then succeeds."""
    marker = Path(task)
    if not marker.exists():
        marker.write_text("tried", encoding="utf-8")
        raise RuntimeError("first attempt fails")
    return task


def die_first_time(state: dict[str, int], task: str) -> int:
    """Kills its worker process on the first attempt per marker file, then answers its pid."""
    marker = Path(task)
    if not marker.exists():
        marker.write_text("died", encoding="utf-8")
        os._exit(1)
    return state["pid"]


def broken_setup() -> dict[str, int]:
    """A worker setup that fails, as a classifier that cannot load does."""
    raise ValueError("no such model")
