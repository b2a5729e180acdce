"""``--save-crops``: the demo, detect-bag and eval sim harvest their detections' crops."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from lcfusion.app.cli import main

SHORT_LAB = Path(__file__).resolve().parent / "short_lab.yaml"


@pytest.mark.sim
@pytest.mark.torch
@pytest.mark.slow
@pytest.mark.usefixtures("sim_ready")
def test_the_demo_harvests_each_tracked_detection(tmp_path: Path) -> None:
    crops = tmp_path / "crops"
    argv = ["demo", str(SHORT_LAB), "--out", str(tmp_path / "out"), "--headless", "--quiet"]
    main([*argv, "--seconds", "6", "--no-video", "--save-crops", str(crops)])
    records = [
        json.loads(line)
        for line in (tmp_path / "out" / "detections.jsonl").read_text().splitlines()
    ]
    tracked = [d for r in records for d in r["detections"] if d.get("track_id") is not None]
    assert tracked, "the run should detect something"
    pngs = sorted(crops.glob("*/*.png"))
    sidecars = [json.loads(p.with_suffix(".json").read_text()) for p in pngs]
    assert len(pngs) == sum(len(r["detections"]) for r in records)
    for png, sidecar in zip(pngs, sidecars, strict=True):
        group = png.parent.name
        if sidecar["track_id"] is None:
            assert group.startswith("label-")
        else:
            assert group == f"track-{sidecar['track_id']:04d}"
        assert set(sidecar) >= {"stamp_s", "track_id", "distance_m", "bearing_rad", "label"}


def test_save_crops_is_refused_with_a_batch_of_bags(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["detect-bag", str(tmp_path / "a.bag"), str(tmp_path / "b.bag")]
    assert main([*argv, "--out", str(tmp_path / "o"), "--save-crops", str(tmp_path / "c")]) == 2
    assert "--save-crops takes one bag run serially" in capsys.readouterr().err


@pytest.mark.sim
@pytest.mark.torch
@pytest.mark.slow
@pytest.mark.usefixtures("sim_ready")
def test_eval_sim_harvests_each_presets_crops_by_scene(tmp_path: Path) -> None:
    crops = tmp_path / "crops"
    argv = ["eval", "sim", "--scenes", "1", "--out", str(tmp_path / "eval"), "--quiet"]
    assert main([*argv, "--save-crops", str(crops)]) == 0
    for preset in ("thesis", "lcfusion"):
        records = [
            json.loads(line)
            for line in (tmp_path / "eval" / "scenes" / "scene_000" / f"detections_{preset}.jsonl")
            .read_text()
            .splitlines()
        ]
        pngs = list((crops / "scene_000" / preset).glob("*/*.png"))
        assert len(pngs) == sum(len(r["detections"]) for r in records) > 0
