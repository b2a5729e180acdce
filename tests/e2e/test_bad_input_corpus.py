"""Bad input, every command: exit 2, one ``error: …`` line naming the file or field and the
problem, no traceback, and nothing an earlier run wrote is lost.

Each case builds its inputs in a fresh folder (good ones beside the one bad input) and
names a fragment the error line must hold. The good inputs alone run cleanly (the first
tests), so each case fails only for its own bad input.
"""

from __future__ import annotations

import json
import struct
import subprocess
import sys
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest
from tests.bag_scenes import CAMERA, EXTRINSIC, scene_image, scene_scan, write_scene_bag

from lcfusion.adapters.formats.camera_info import save_camera_info
from lcfusion.adapters.formats.extrinsic import save_extrinsic
from lcfusion.adapters.formats.scan_json import save_scan_json
from lcfusion.adapters.rosbag import BagWriter
from lcfusion.app.cli import main

#: A case: what it is called, the argv it runs (given the folder of its inputs) and the
#: fragments its error line must hold.
Argv = Callable[[Path], list[str]]


@dataclass(frozen=True)
class Case:
    name: str
    argv: Argv
    fragments: tuple[str, ...]


def _scan(d: Path, **override: object) -> Path:
    document = {
        "angle_min": -0.5,
        "angle_max": 0.5,
        "angle_increment": 0.5,
        "range_min": 0.1,
        "range_max": 10.0,
        "ranges": [1.0, 2.0, 3.0],
    }
    document.update(override)
    path = d / "scan.json"
    path.write_text(json.dumps(document))
    return path


def _text(d: Path, name: str, content: str | bytes) -> Path:
    path = d / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    return path


def _good_frame(d: Path) -> dict[str, Path]:
    """A scan, image, camera and extrinsic that ``lcfusion detect`` accepts."""
    scan = d / "good_scan.json"
    save_scan_json(scene_scan(1.0), scan)
    image = d / "good.png"
    cv2.imwrite(str(image), cv2.cvtColor(scene_image(), cv2.COLOR_RGB2BGR))
    camera = save_camera_info(CAMERA, d / "good_camera.yaml")
    extrinsic = save_extrinsic(EXTRINSIC, d / "good_extrinsic.yaml")
    return {"scan": scan, "image": image, "camera": camera, "extrinsic": extrinsic}


def _detect(d: Path, **bad: Path) -> list[str]:
    good = _good_frame(d)
    good.update(bad)
    return [
        "detect",
        "--scan",
        str(good["scan"]),
        "--image",
        str(good["image"]),
        "--camera",
        str(good["camera"]),
        "--extrinsic",
        str(good["extrinsic"]),
        "--model",
        "efficientnet_lite0",
        "--out",
        str(d / "out"),
    ]


def _png_claiming(width: int, height: int) -> bytes:
    def chunk(kind: bytes, body: bytes) -> bytes:
        crc = struct.pack(">I", zlib.crc32(kind + body))
        return struct.pack(">I", len(body)) + kind + body + crc

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IEND", b"")


_CAMERA_YAML = """image_width: 320
image_height: 240
camera_name: c
camera_matrix: {rows: 3, cols: 3, data: [500, 0, 160, 0, 500, 120, 0, 0, 1]}
distortion_model: plumb_bob
distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}
rectification_matrix: {rows: 3, cols: 3, data: [1, 0, 0, 0, 1, 0, 0, 0, 1]}
projection_matrix: {rows: 3, cols: 4, data: [500, 0, 160, 0, 0, 500, 120, 0, 0, 0, 1, 0]}
"""


def _camera(d: Path, text: str) -> list[str]:
    return _detect(d, camera=_text(d, "camera.yaml", text))


def _extrinsic(d: Path, text: str) -> list[str]:
    return _detect(d, extrinsic=_text(d, "extrinsic.yaml", text))


def _bag(d: Path) -> Path:
    return write_scene_bag(d / "good.bag", n_scans=4).path


def _detect_bag(d: Path, *extra: str, bag: Path | None = None) -> list[str]:
    path = bag if bag is not None else _bag(d)
    return ["detect-bag", str(path), "--quiet", "--no-frames", "--out", str(d / "out"), *extra]


def _unusable_bag(d: Path) -> list[str]:
    bag = write_scene_bag(d / "unusable.bag", n_scans=4, image_size=(64, 48)).path
    return _detect_bag(d, bag=bag)


def _bag_without_scans(d: Path) -> list[str]:
    path = d / "noscan.bag"
    with BagWriter(path) as writer:
        writer.write_camera_info(CAMERA, 1.0)
    return ["detect-bag", str(path), "--quiet", "--out", str(d / "out")]


def _truncated_bag(d: Path) -> list[str]:
    good = write_scene_bag(d / "whole.bag", n_scans=6).path
    cut = _text(d, "cut.bag", good.read_bytes()[: good.stat().st_size // 2])
    return ["bag-info", str(cut)]


def _nested(depth: int) -> str:
    return "[" * depth + "]" * depth


def _world(d: Path, text: str) -> list[str]:
    world = _text(d, "world.yaml", text)
    return ["navigate-2d", "--world", str(world), "--out", str(d / "nav")]


def _resume_other_bag(d: Path) -> list[str]:
    first = write_scene_bag(d / "first.bag", n_scans=4).path
    assert main(["detect-bag", str(first), "--no-camera", "--quiet", "--out", str(d / "o")]) == 0
    second = write_scene_bag(d / "second.bag", n_scans=4, t0_s=5.0).path
    return ["detect-bag", str(second), "--no-camera", "--quiet", "--out", str(d / "o"), "--resume"]


def _resume_damaged(d: Path) -> list[str]:
    bag = write_scene_bag(d / "b.bag", n_scans=6).path
    argv = ["detect-bag", str(bag), "--no-camera", "--quiet", "--out", str(d / "o")]
    assert main([*argv, "--end", "0.25"]) == 0
    records = d / "o" / "detections.jsonl"
    lines = records.read_bytes().splitlines(keepends=True)
    records.write_bytes(lines[0] + b"garbage\n" + b"".join(lines[1:]))
    return [*argv, "--resume"]


def _calibration(d: Path, *images: str) -> list[str]:
    return ["calibrate", "camera", *images, "--pattern", "9x6", "--out", str(d / "c.yaml")]


S = _scan
CASES = [
    # scans: localise --scan
    Case(
        "scan: boolean range",
        lambda d: ["localise", "--scan", str(S(d, ranges=[True, 2, 3]))],
        ("scan.json", "ranges.0", "valid number"),
    ),
    Case(
        "scan: string range",
        lambda d: ["localise", "--scan", str(S(d, ranges=["1", 2, 3]))],
        ("scan.json", "ranges.0"),
    ),
    Case(
        "scan: nested range",
        lambda d: ["localise", "--scan", str(S(d, ranges=[[1], 2, 3]))],
        ("scan.json", "ranges.0"),
    ),
    Case(
        "scan: empty ranges",
        lambda d: ["localise", "--scan", str(S(d, ranges=[]))],
        ("scan.json", "'ranges' is empty"),
    ),
    Case(
        "scan: zero increment",
        lambda d: ["localise", "--scan", str(S(d, angle_increment=0.0))],
        (
            "scan.json",
            "angle_increment",
        ),
    ),
    Case(
        "scan: angle_max disagrees",
        lambda d: ["localise", "--scan", str(S(d, angle_max=2.0))],
        ("scan.json", "angle_max", "disagrees"),
    ),
    Case(
        "scan: missing angle_min",
        lambda d: [
            "localise",
            "--scan",
            str(
                _text(
                    d,
                    "s.json",
                    json.dumps(
                        {"angle_max": 1, "angle_increment": 1, "range_min": 0, "range_max": 5}
                    ),
                )
            ),
        ],
        ("s.json", "angle_min"),
    ),
    Case(
        "scan: NaN angle",
        lambda d: [
            "localise",
            "--scan",
            str(
                _text(
                    d,
                    "s.json",
                    '{"angle_min": NaN, "angle_max": 0.5, "angle_increment": 0.5, '
                    '"range_min": 0.1, "range_max": 5, "ranges": [1, 2]}',
                )
            ),
        ],
        ("s.json", "angle_min"),
    ),
    Case(
        "scan: boolean angle",
        lambda d: ["localise", "--scan", str(S(d, angle_min=True))],
        ("scan.json", "angle_min"),
    ),
    Case(
        "scan: intensities mismatch",
        lambda d: ["localise", "--scan", str(S(d, intensities=[1.0]))],
        ("scan.json", "intensities"),
    ),
    Case(
        "scan: range_min above range_max",
        lambda d: ["localise", "--scan", str(S(d, range_min=20.0))],
        ("scan.json", "range"),
    ),
    Case(
        "scan: stamp a string",
        lambda d: ["localise", "--scan", str(S(d, header={"stamp": "noon"}))],
        ("scan.json", "header"),
    ),
    Case(
        "scan: not JSON",
        lambda d: ["localise", "--scan", str(_text(d, "s.json", "ranges: [1, 2]"))],
        ("s.json",),
    ),
    Case(
        "scan: a JSON list",
        lambda d: ["localise", "--scan", str(_text(d, "s.json", "[1, 2, 3]"))],
        ("s.json", "JSON object"),
    ),
    Case(
        "scan: empty file",
        lambda d: ["localise", "--scan", str(_text(d, "s.json", ""))],
        ("s.json",),
    ),
    Case(
        "scan: deeply nested JSON",
        lambda d: ["localise", "--scan", str(_text(d, "s.json", _nested(100_000)))],
        ("s.json",),
    ),
    Case(
        "scan: missing file",
        lambda d: ["localise", "--scan", str(d / "absent.json")],
        ("absent.json",),
    ),
    Case("scan: a folder", lambda d: ["localise", "--scan", str(_folder(d))], ("scans_dir",)),
    Case(
        "scan: bad PCD",
        lambda d: [
            "localise",
            "--scan",
            str(_text(d, "s.pcd", "VERSION .7\nFIELDS x y\nDATA ascii\n1 2\n")),
        ],
        ("s.pcd",),
    ),
    # images: detect --image
    Case(
        "image: missing",
        lambda d: _detect(d, image=d / "absent.png"),
        ("absent.png", "does not exist"),
    ),
    Case(
        "image: random bytes",
        lambda d: _detect(d, image=_text(d, "x.png", bytes(range(256)) * 4)),
        ("x.png", "cannot decode"),
    ),
    Case("image: empty file", lambda d: _detect(d, image=_text(d, "x.jpg", b"")), ("x.jpg",)),
    Case(
        "image: header claims 100000x100000",
        lambda d: _detect(d, image=_text(d, "huge.png", _png_claiming(100_000, 100_000))),
        ("huge.png", "100000x100000", "40 MP"),
    ),
    Case(
        "image: float TIFF",
        lambda d: _detect(d, image=_float_tiff(d)),
        ("f.tiff", "floating-point"),
    ),
    Case(
        "image: text named .png", lambda d: _detect(d, image=_text(d, "t.png", "hello")), ("t.png",)
    ),
    Case(
        "image: size disagrees with camera",
        lambda d: _detect(d, image=_small_png(d)),
        ("small.png", "64x48"),
    ),
    # camera_info YAML: detect --camera
    Case("camera: missing", lambda d: _detect(d, camera=d / "absent.yaml"), ("absent.yaml",)),
    Case("camera: not YAML", lambda d: _camera(d, "image_width: [320\n"), ("camera.yaml",)),
    Case("camera: a YAML list", lambda d: _camera(d, "- 1\n- 2\n"), ("camera.yaml",)),
    Case(
        "camera: no camera_matrix",
        lambda d: _camera(d, "image_width: 320\nimage_height: 240\n"),
        ("camera.yaml", "camera_matrix"),
    ),
    Case(
        "camera: fx zero",
        lambda d: _camera(d, _CAMERA_YAML.replace("[500, 0, 160", "[0, 0, 160")),
        ("camera.yaml", "focal"),
    ),
    Case(
        "camera: k1 = 50",
        lambda d: _camera(d, _CAMERA_YAML.replace("[0, 0, 0, 0, 0]", "[50, 0, 0, 0, 0]")),
        ("camera.yaml", "scales the image's corners"),
    ),
    Case(
        "camera: 3 coefficients",
        lambda d: _camera(
            d, _CAMERA_YAML.replace("cols: 5, data: [0, 0, 0, 0, 0]", "cols: 3, data: [0, 0, 0]")
        ),
        ("camera.yaml", "coefficients"),
    ),
    Case(
        "camera: negative width",
        lambda d: _camera(d, _CAMERA_YAML.replace("image_width: 320", "image_width: -320")),
        ("camera.yaml", "image size must be positive"),
    ),
    Case(
        "camera: matrix of 8",
        lambda d: _camera(
            d,
            _CAMERA_YAML.replace(
                "data: [500, 0, 160, 0, 500, 120, 0, 0, 1]",
                "data: [500, 0, 160, 0, 500, 120, 0, 0]",
            ),
        ),
        ("camera.yaml", "camera_matrix"),
    ),
    # extrinsic YAML: detect --extrinsic
    Case("extrinsic: missing", lambda d: _detect(d, extrinsic=d / "absent.yaml"), ("absent.yaml",)),
    Case(
        "extrinsic: 3-value rotation",
        lambda d: _extrinsic(d, "translation: [0, 0, 0.1]\nrotation: [0, 0, 0]\n"),
        ("extrinsic.yaml", "rotation"),
    ),
    Case(
        "extrinsic: zero quaternion",
        lambda d: _extrinsic(d, "translation: [0, 0, 0.1]\nrotation: [0, 0, 0, 0]\n"),
        ("extrinsic.yaml",),
    ),
    Case(
        "extrinsic: string translation",
        lambda d: _extrinsic(d, "translation: [a, b, c]\nrotation: [0, 0, 0, 1]\n"),
        ("extrinsic.yaml", "translation"),
    ),
    Case(
        "extrinsic: unknown convention",
        lambda d: _extrinsic(d, "translation: [0, 0, 0.1]\nconvention: sideways\n"),
        ("extrinsic.yaml", "convention"),
    ),
    Case(
        "extrinsic: NaN translation",
        lambda d: _extrinsic(d, "translation: [.nan, 0, 0]\nrotation: [0, 0, 0, 1]\n"),
        ("extrinsic.yaml",),
    ),
    # bags: bag-info / detect-bag
    Case("bag: empty file", lambda d: ["bag-info", str(_text(d, "e.bag", b""))], ("e.bag",)),
    Case(
        "bag: random bytes",
        lambda d: ["bag-info", str(_text(d, "r.bag", bytes(range(256)) * 16))],
        ("r.bag",),
    ),
    Case("bag: truncated", _truncated_bag, ("cut.bag", "truncated")),
    Case(
        "bag: ROS 1.2",
        lambda d: ["bag-info", str(_text(d, "old.bag", b"#ROSRECORD V1.2\nxxxx"))],
        ("old.bag", "1.2"),
    ),
    Case(
        "bag: a ROS 1 bag named .mcap",
        lambda d: ["bag-info", str(_renamed(_bag(d), "fake.mcap"))],
        ("fake.mcap",),
    ),
    Case("bag: folder without metadata.yaml", lambda d: ["bag-info", str(d)], ("metadata.yaml",)),
    Case(
        "bag: missing",
        lambda d: ["detect-bag", str(d / "absent.bag"), "--out", str(d / "o")],
        ("absent.bag", "not found"),
    ),
    Case("bag: no LaserScan", _bag_without_scans, ("noscan.bag", "LaserScan")),
    Case(
        "bag: every image unusable",
        _unusable_bag,
        ("unusable.bag", "not one frame", "image_size_mismatch"),
    ),
    Case("detect-bag: --every 0", lambda d: _detect_bag(d, "--every", "0"), ("--every",)),
    Case("detect-bag: --start nan", lambda d: _detect_bag(d, "--start", "nan"), ("--start",)),
    Case(
        "detect-bag: --end before --start",
        lambda d: _detect_bag(d, "--start", "2", "--end", "1"),
        ("--end",),
    ),
    Case("detect-bag: --window 0", lambda d: _detect_bag(d, "--window", "0"), ("--window",)),
    Case("detect-bag: --video 0", lambda d: _detect_bag(d, "--video", "0"), ("--video",)),
    Case(
        "detect-bag: --mcap with --resume",
        lambda d: _detect_bag(d, "--resume", "--mcap", str(d / "r.mcap")),
        ("--mcap", "--resume"),
    ),
    Case(
        "detect-bag: --out a file",
        lambda d: _detect_bag(d, "--out", str(_text(d, "file.txt", "x"))),
        ("file.txt",),
    ),
    Case(
        "detect-bag: --config unknown key",
        lambda d: _detect_bag(d, "--config", str(_text(d, "c.yaml", "pipline: {}\n"))),
        ("c.yaml", "pipline"),
    ),
    Case(
        "detect-bag: --config not YAML",
        lambda d: _detect_bag(d, "--config", str(_text(d, "c.yaml", "model: [\n"))),
        ("c.yaml",),
    ),
    Case("detect-bag: --resume another bag", _resume_other_bag, ("another bag", "second.bag")),
    Case(
        "detect-bag: --resume damaged records",
        _resume_damaged,
        ("detections.jsonl", "line 2 is damaged"),
    ),
    # navigate-2d
    Case(
        "navigate-2d: goal in an obstacle",
        lambda d: ["navigate-2d", "--goal", "3.0", "2.2", "0", "--out", str(d / "n")],
        ("--goal", "object 'carton'"),
    ),
    Case(
        "navigate-2d: goal outside the room",
        lambda d: ["navigate-2d", "--goal", "20", "0", "0", "--out", str(d / "n")],
        ("--goal", "outside the room"),
    ),
    Case(
        "navigate-2d: goal nan",
        lambda d: ["navigate-2d", "--goal", "nan", "0", "0", "--out", str(d / "n")],
        ("--goal",),
    ),
    Case(
        "navigate-2d: --timeout nan",
        lambda d: ["navigate-2d", "--timeout", "nan", "--out", str(d / "n")],
        ("--timeout",),
    ),
    Case("navigate-2d: world not YAML", lambda d: _world(d, "room: [0, 0\n"), ("world.yaml",)),
    Case(
        "navigate-2d: world unknown field",
        lambda d: _world(d, "rooms: [0, 0, 5, 5]\n"),
        ("world.yaml", "rooms"),
    ),
    Case(
        "navigate-2d: world negative radius",
        lambda d: _world(d, "robot_radius_m: -1\n"),
        ("world.yaml", "robot_radius_m"),
    ),
    Case(
        "navigate-2d: --out a file",
        lambda d: ["navigate-2d", "--out", str(_text(d, "f.txt", "x"))],
        ("f.txt",),
    ),
    # demo, eval, calibrate, export-onnx
    Case(
        "demo: unknown scenario",
        lambda d: ["demo", "no_such_place", "--out", str(d / "demo"), "--headless"],
        ("no_such_place",),
    ),
    Case(
        "demo: scenario not YAML",
        lambda d: [
            "demo",
            str(_text(d, "s.yaml", "objects: [\n")),
            "--out",
            str(d / "demo"),
            "--headless",
        ],
        ("s.yaml",),
    ),
    Case(
        "demo: scenario unknown field",
        lambda d: [
            "demo",
            str(_text(d, "s.yaml", "obejcts: []\n")),
            "--out",
            str(d / "demo"),
            "--headless",
        ],
        ("s.yaml", "obejcts"),
    ),
    Case(
        "demo: a laser finer than 0.01 degrees",
        lambda d: [
            "demo",
            str(_text(d, "s.yaml", "robot:\n  laser:\n    resolution_deg: 0.0001\n")),
            "--out",
            str(d / "demo"),
            "--headless",
        ],
        ("s.yaml", "resolution_deg"),
    ),
    Case(
        "eval bag: missing bag", lambda d: ["eval", "bag", str(d / "absent.bag")], ("absent.bag",)
    ),
    Case(
        "eval sim: --out a file",
        lambda d: ["eval", "sim", "--scenes", "1", "--out", str(_text(d, "f.txt", "x"))],
        ("f.txt",),
    ),
    Case(
        "calibrate camera: missing image",
        lambda d: _calibration(d, str(d / "absent.png")),
        ("absent.png", "does not exist"),
    ),
    Case(
        "calibrate camera: bad pattern",
        lambda d: ["calibrate", "camera", str(_text(d, "i.png", b"")), "--pattern", "9by6"],
        ("9by6",),
    ),
    Case(
        "calibrate extrinsic: missing pairs",
        lambda d: [
            "calibrate",
            "extrinsic",
            "--pairs",
            str(d / "absent.txt"),
            "--camera",
            str(_good_frame(d)["camera"]),
        ],
        ("absent.txt",),
    ),
    Case(
        "export-onnx: negative tolerance",
        lambda d: [
            "export-onnx",
            "efficientnet_lite0",
            "--out",
            str(d / "m.onnx"),
            "--tolerance",
            "-1",
        ],
        ("--tolerance",),
    ),
    Case(
        "export-onnx: unknown model",
        lambda d: ["export-onnx", "resnet9000", "--out", str(d / "m.onnx")],
        ("resnet9000",),
    ),
]


def _float_tiff(d: Path) -> Path:
    path = d / "f.tiff"
    cv2.imwrite(str(path), np.random.default_rng(0).random((40, 60, 3)).astype(np.float32))
    return path


def _small_png(d: Path) -> Path:
    path = d / "small.png"
    cv2.imwrite(str(path), np.zeros((48, 64, 3), np.uint8))
    return path


def _folder(d: Path) -> Path:
    (d / "scans_dir").mkdir()
    return d / "scans_dir"


def _renamed(path: Path, name: str) -> Path:
    return path.rename(path.with_name(name))


def test_the_corpus_covers_every_command_with_at_least_sixty_cases() -> None:
    assert len(CASES) >= 60
    assert len({case.name for case in CASES}) == len(CASES)
    commands = {case.name.split(":")[0].split()[0] for case in CASES}
    assert {"scan", "image", "camera", "extrinsic", "bag", "detect-bag", "navigate-2d"} <= commands
    assert {"demo", "eval", "calibrate", "export-onnx"} <= commands


def test_the_good_inputs_alone_are_accepted(tmp_path: Path) -> None:
    assert main(["localise", "--scan", str(_scan(tmp_path))]) == 0
    assert main(_detect_bag(tmp_path, "--no-camera")) == 0


@pytest.mark.parametrize("case", CASES, ids=[case.name for case in CASES])
def test_bad_input_is_one_error_line_and_exit_2(
    case: Case, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = case.argv(tmp_path)
    before = _snapshot(tmp_path)
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("error: "), err
    for fragment in case.fragments:
        assert fragment in lines[0], lines[0]
    after = _snapshot(tmp_path)
    changed = [name for name, data in before.items() if after.get(name) != data]
    assert not changed, f"{changed} were changed or removed"


def _snapshot(folder: Path) -> dict[str, bytes]:
    """Every file's bytes below ``folder`` (what a refused run must leave alone)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


#: Runs ``lcfusion`` with the given arguments, then prints its peak memory (MiB) and exit code.
#: The peak is the process's own (``VmHWM``, reset by ``exec``), not ``ru_maxrss``, which
#: keeps the forking parent's size across ``exec``.
_PEAK = """
import re, sys
from pathlib import Path
from lcfusion.app.cli import main
code = main(sys.argv[1:])
kib = re.search(r"VmHWM:\\s*(\\d+) kB", Path("/proc/self/status").read_text()).group(1)
print(int(kib) // 1024, code)
"""

#: The rejected inputs that would cost the most if they were decoded before being judged.
_HEAVY = (
    "scan: deeply nested JSON",
    "image: header claims 100000x100000",
    "image: float TIFF",
    "bag: every image unusable",
)


@pytest.mark.slow
@pytest.mark.parametrize("name", _HEAVY)
def test_a_rejected_input_costs_at_most_200_mib(name: str, tmp_path: Path) -> None:
    case = next(case for case in CASES if case.name == name)
    result = subprocess.run(
        [sys.executable, "-c", _PEAK, *case.argv(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    peak_mib, code = (int(v) for v in result.stdout.split()[-2:])
    assert code == 2, result.stderr
    assert peak_mib <= 200
