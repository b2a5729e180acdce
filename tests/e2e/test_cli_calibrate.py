"""``lcfusion calibrate camera|extrinsic|check`` end to end: files in, YAML/JSON/PNG out."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from tests.core.calibration_scenes import (
    ACFR_STATED,
    BOARD,
    PINHOLE,
    TRUE_EXTRINSIC,
    board_views,
    project,
    render_board,
)

from lcfusion.adapters.formats.camera_info import load_camera_info, save_camera_info
from lcfusion.adapters.formats.extrinsic import load_extrinsic
from lcfusion.app.cli import main
from lcfusion.core.types import CameraModel, ProjectionConvention


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.fixture(scope="module")
def board_images(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    folder = tmp_path_factory.mktemp("boards")
    camera = CameraModel.from_intrinsics(520.0, 520.0, 320.0, 240.0, 640, 480)
    paths = []
    for i, (pose, _) in enumerate(board_views(camera, n_views=8, seed=7)):
        path = folder / f"view{i:02d}.png"
        cv2.imwrite(str(path), render_board(BOARD, pose, camera))
        paths.append(path)
    blank = folder / "blank.png"
    cv2.imwrite(str(blank), np.full((480, 640), 90, np.uint8))
    return [*paths, blank]


def test_camera_json_contract_and_yaml(
    board_images: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "camera.yaml"
    argv = ["calibrate", "camera", *map(str, board_images), "--pattern", "9x6"]
    code, stdout, _ = _run([*argv, "--square", "0.03", "--out", str(out), "--json"], capsys)
    assert code == 0
    record = json.loads(stdout)
    for key in ("fx", "fy", "cx", "cy", "distortion", "distortion_model", "rms_px"):
        assert key in record
    assert record["image_size"] == [640, 480]
    assert record["rejected"] == [{"file": "blank.png", "reason": record["rejected"][0]["reason"]}]
    assert "blank.png" not in record["used"]
    assert len(record["used"]) == 8
    assert abs(record["fx"] - 520.0) < 2.0
    assert record["rms_px"] < 0.2
    camera = load_camera_info(out)
    assert camera.fx == record["fx"]
    assert list(camera.distortion) == record["distortion"]


def test_camera_report_lists_images_and_coverage(
    board_images: list[Path], capsys: pytest.CaptureFixture[str]
) -> None:
    code, stdout, _ = _run(
        ["calibrate", "camera", *map(str, board_images), "--pattern", "9x6"], capsys
    )
    assert code == 0
    assert "8 used, 1 rejected" in stdout
    assert "rejected blank.png" in stdout
    assert "coverage:" in stdout
    assert "warning:   only 8 usable images" in stdout


def test_extrinsic_from_pairs_json_contract(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    camera_file = save_camera_info(PINHOLE, tmp_path / "cam.yaml")
    rng = np.random.default_rng(0)
    laser = np.c_[rng.uniform(1.5, 5.0, 12), rng.uniform(-1.0, 1.0, 12), np.zeros(12)]
    pixels = project(PINHOLE, TRUE_EXTRINSIC.apply(laser))
    table = tmp_path / "pairs.txt"
    table.write_text(
        "# x_laser y_laser u v\n"
        + "".join(
            f"{float(x)!r} {float(y)!r} {float(u)!r} {float(v)!r}\n"
            for (x, y, _), (u, v) in zip(laser, pixels, strict=False)
        )
    )
    out = tmp_path / "extrinsic.yaml"
    code, stdout, _ = _run(
        [
            "calibrate",
            "extrinsic",
            "--pairs",
            str(table),
            "--camera",
            str(camera_file),
            "--out",
            str(out),
            "--json",
        ],
        capsys,
    )
    assert code == 0
    record = json.loads(stdout)
    np.testing.assert_allclose(record["translation"], TRUE_EXTRINSIC.translation_m, atol=1e-6)
    np.testing.assert_allclose(record["rotation"], TRUE_EXTRINSIC.as_quaternion(), atol=1e-6)
    assert record["n"] == 12
    assert record["rmse_px"] < 1e-5
    saved = load_extrinsic(out).laser_to_camera
    np.testing.assert_allclose(saved.rotation, TRUE_EXTRINSIC.rotation, atol=1e-6)


def test_measured_thesis_extrinsic_writes_the_thesis_form(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "thesis.yaml"
    code, stdout, _ = _run(
        [
            "calibrate",
            "extrinsic",
            "--measured",
            "0",
            "0.015",
            "0.591",
            "--thesis",
            "--out",
            str(out),
        ],
        capsys,
    )
    assert code == 0
    assert "thesis convention" in stdout
    extrinsic = load_extrinsic(out)
    assert extrinsic.convention is ProjectionConvention.THESIS
    np.testing.assert_allclose(extrinsic.laser_to_camera.translation_m, [0, 0.015, 0.591])


@pytest.fixture(scope="module")
def acfr(shared_data: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    folder = shared_data / "laser_camera" / "acfr_rpg_camera_2d_lidar"
    if not folder.is_dir():
        pytest.skip("ACFR laser-camera data not found")
    return folder, save_camera_info(ACFR_STATED, tmp_path_factory.mktemp("acfr") / "cam.yaml")


def test_board_extrinsic_and_overlay_on_acfr(
    acfr: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder, camera_file = acfr
    extrinsic_file = tmp_path / "extrinsic.yaml"
    code, stdout, _ = _run(
        [
            "calibrate",
            "extrinsic",
            "--board-pairs",
            str(folder),
            "--camera",
            str(camera_file),
            "--pattern",
            "8x11",
            "--square",
            "0.019",
            "--initial-position",
            "0.1",
            "0",
            "0",
            "--out",
            str(extrinsic_file),
            "--json",
        ],
        capsys,
    )
    assert code == 0
    record = json.loads(stdout)
    assert set(record) >= {"translation", "rotation", "rmse_px", "n"}
    assert record["dof"] == "in_plane"
    assert record["n"] > 150
    assert 0.0 < record["rmse_px"] < 3.0
    overlay = tmp_path / "overlay.png"
    code, stdout, _ = _run(
        [
            "calibrate",
            "check",
            "--scan",
            str(next((folder / "lasers").glob("*.pcd"))),
            "--image",
            str(next((folder / "images").glob("*.png"))),
            "--camera",
            str(camera_file),
            "--extrinsic",
            str(extrinsic_file),
            "--out",
            str(overlay),
            "--json",
        ],
        capsys,
    )
    assert code == 0
    check = json.loads(stdout)
    assert check["n_in_image"] > 30
    image = cv2.imread(str(overlay))
    assert image is not None
    assert image.shape == (480, 640, 3)


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["calibrate", "camera", "missing.png", "--pattern", "9x6"], "missing.png does not exist"),
        (["calibrate", "camera", "a.png", "--pattern", "nine"], "pattern must be COLSxROWS"),
        (["calibrate", "extrinsic", "--pairs", "p.txt"], "need --camera"),
        (
            ["calibrate", "extrinsic", "--pairs", "p.txt", "--camera", "none.yaml"],
            "cannot read camera_info file",
        ),
    ],
)
def test_bad_input_exits_2_with_one_line(
    argv: list[str],
    match: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.chdir(tmp_path)
    code, _stdout, stderr = _run(argv, capsys)
    assert code == 2
    assert stderr.startswith("error: ")
    assert match in stderr
    assert "Traceback" not in stderr


def test_check_refuses_an_image_of_the_wrong_size(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    camera_file = save_camera_info(PINHOLE, tmp_path / "cam.yaml")
    image = tmp_path / "small.png"
    cv2.imwrite(str(image), np.zeros((100, 100, 3), np.uint8))
    scan = tmp_path / "scan.pcd"
    scan.write_text(
        "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\n"
        "POINTS 2\nDATA ascii\n1 0 0\n1 0.1 0\n"
    )
    extrinsic = tmp_path / "e.yaml"
    extrinsic.write_text("translation: [0, 0, 0]\nrotation: [-0.5, 0.5, -0.5, 0.5]\n")
    code, _, stderr = _run(
        [
            "calibrate",
            "check",
            "--scan",
            str(scan),
            "--image",
            str(image),
            "--camera",
            str(camera_file),
            "--extrinsic",
            str(extrinsic),
            "--out",
            str(tmp_path / "o.png"),
        ],
        capsys,
    )
    assert code == 2
    assert "is 100x100 but the camera is 640x480" in stderr
