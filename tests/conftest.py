"""Shared test fixtures: where the outside data lives, and a skip when it is absent."""

from __future__ import annotations

from pathlib import Path

import pytest

#: ../shared/data beside the checkout (present on developer machines and in CI, not in clones).
SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The ../shared/data folder; skips the test when this checkout has none beside it."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared data not found at {SHARED_DATA} (only CI and developers have it)")
    return SHARED_DATA
