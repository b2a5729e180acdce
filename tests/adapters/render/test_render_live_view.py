"""The live window opens only where a display and a GUI backend exist."""

from __future__ import annotations

import pytest

from lcfusion.adapters.render import open_live_view


def test_no_display_gives_no_window(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert open_live_view() is None


def test_a_non_interactive_backend_gives_no_window(monkeypatch: pytest.MonkeyPatch) -> None:
    import matplotlib

    monkeypatch.setenv("DISPLAY", ":99")
    monkeypatch.setattr(matplotlib, "get_backend", lambda: "agg")
    assert open_live_view() is None
