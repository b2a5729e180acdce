"""The committed example frame is what its script writes, so it can be regenerated."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from lcfusion.adapters.formats.image import load_image_rgb

REPO = Path(__file__).resolve().parents[2]
FRAME = REPO / "examples" / "data" / "two_posters"


def test_the_example_frame_is_what_detect_synthetic_writes(tmp_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, str(REPO / "examples" / "detect_synthetic.py"), "--inputs-only",
         "--inputs", str(tmp_path), "--out", str(tmp_path / "unused")],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in tmp_path.iterdir() if p.is_file()) == sorted(
        p.name for p in FRAME.iterdir()
    )
    assert not (tmp_path / "unused").exists()  # --inputs-only runs no detector
    for name in ("camera.yaml", "extrinsic.yaml"):
        assert (tmp_path / name).read_text("utf-8") == (FRAME / name).read_text("utf-8")
    written = json.loads((tmp_path / "scan.json").read_text("utf-8"))
    committed = json.loads((FRAME / "scan.json").read_text("utf-8"))
    ranges = written.pop("ranges"), committed.pop("ranges")
    assert written == committed
    np.testing.assert_allclose(
        np.array(ranges[0], dtype=float), np.array(ranges[1], dtype=float), atol=1e-9
    )
    np.testing.assert_array_equal(
        load_image_rgb(tmp_path / "image.png"), load_image_rgb(FRAME / "image.png")
    )
