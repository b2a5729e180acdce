"""One version, stated once: the package, the CLI and the changelog agree."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import lcfusion
from lcfusion.app.cli import main

REPO = Path(__file__).resolve().parents[2]


def test_the_changelog_opens_with_the_packages_version() -> None:
    headings = re.findall(r"^## (\S+)", (REPO / "CHANGELOG.md").read_text("utf-8"), re.M)
    assert headings[0] == lcfusion.__version__


def test_lcfusion_version_prints_the_packages_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out.split() == ["lcfusion", lcfusion.__version__]
