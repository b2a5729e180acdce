"""Shared test fixtures: where the outside data lives, and a skip when it is absent."""

from __future__ import annotations

from pathlib import Path

import pytest

from lcfusion.adapters.sim.barn import BarnWorlds

#: ../shared/data beside the checkout (present on developer machines and in CI, not in clones).
SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The ../shared/data folder; skips the test when this checkout has none beside it."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared data not found at {SHARED_DATA} (only CI and developers have it)")
    return SHARED_DATA


@pytest.fixture(scope="session")
def leg_tracker(shared_data: Path) -> Path:
    """The leg_tracker bags of ../shared/data/bags (labelled leg positions, a negative bag)."""
    folder = shared_data / "bags" / "leg_tracker"
    if not folder.is_dir():
        pytest.skip(f"leg_tracker bags not found at {folder}")
    return folder


@pytest.fixture(scope="session")
def barn_worlds(shared_data: Path) -> BarnWorlds:
    """The 300 BARN worlds of ../shared/data/barn."""
    return BarnWorlds(shared_data / "barn")
