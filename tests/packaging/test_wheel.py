"""The wheel a user installs: built warning-free, complete, and working outside the checkout.

The module builds the sdist and the wheel once (``python -m build``: the wheel is built from
the sdist, so a file the sdist forgets fails here too), installs the wheel with the
``[onnx,sim]`` extras into a fresh virtual environment in a temporary folder, and runs it
from there with no file of the checkout on ``sys.path``. The classifier is an ONNX export
made by the checkout's own environment, as a user with torch on a workstation would hand one
to a robot that has only ONNX Runtime. Marked ``wheel``: ``make test`` runs it as its own step
(it needs PyPI for the build backend and the dependencies, and takes minutes).
"""

from __future__ import annotations

import ast
import json
import os
import re
import subprocess
import sys
import tarfile
import venv
import zipfile
from dataclasses import dataclass
from pathlib import Path

import pytest
import tomllib

pytestmark = pytest.mark.wheel

REPO = Path(__file__).resolve().parents[2]
PACKAGE = REPO / "src" / "lcfusion"
EXAMPLE_FRAME = REPO / "examples" / "data" / "two_posters"
HERE = Path(__file__).resolve().parent
#: The extras installed in the fresh environment: what a user deploying to a robot picks.
EXTRAS = "onnx,sim"
#: The build backend's words for what it will stop accepting.
_DEPRECATION = re.compile(r"deprecat|SetuptoolsWarning|will no longer be supported", re.I)


@dataclass(frozen=True)
class Dists:
    """The built distributions and what the build printed."""

    sdist: Path
    wheel: Path
    log: str


@dataclass(frozen=True)
class InstalledEnv:
    """A fresh virtual environment holding the wheel, and a working folder outside the repo."""

    bin: Path
    work: Path
    env: dict[str, str]

    def run(self, *args: str, timeout: float = 300.0) -> subprocess.CompletedProcess[str]:
        """Run one of the environment's programs in its working folder."""
        return subprocess.run(
            [str(self.bin / args[0]), *args[1:]],
            cwd=self.work,
            env=self.env,
            capture_output=True,
            text=True,
            timeout=timeout,
            check=False,
        )


def _version() -> str:
    """The version as the checkout states it (``lcfusion.__version__``), read without importing."""
    tree = ast.parse((PACKAGE / "__init__.py").read_text("utf-8"))
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(
            isinstance(target, ast.Name) and target.id == "__version__" for target in node.targets
        ):
            value = ast.literal_eval(node.value)
            assert isinstance(value, str)
            return value
    raise AssertionError("src/lcfusion/__init__.py sets no __version__")


@pytest.fixture(scope="module")
def dists(tmp_path_factory: pytest.TempPathFactory) -> Dists:
    out = tmp_path_factory.mktemp("dist")
    build = subprocess.run(
        [sys.executable, "-m", "build", "--outdir", str(out), str(REPO)],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    log = build.stdout + build.stderr
    assert build.returncode == 0, log[-4000:]
    version = _version()
    return Dists(
        out / f"lcfusion-{version}.tar.gz", out / f"lcfusion-{version}-py3-none-any.whl", log
    )


@pytest.fixture(scope="module")
def onnx_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """EfficientNet-Lite0 as ONNX, exported (and checked against torch) by the checkout."""
    pytest.importorskip("torch", reason="the checkout exports the ONNX model with torch")
    from lcfusion.adapters.classifiers import cached_onnx_export

    return cached_onnx_export("efficientnet_lite0")


@pytest.fixture(scope="module")
def installed(dists: Dists, tmp_path_factory: pytest.TempPathFactory) -> InstalledEnv:
    root = tmp_path_factory.mktemp("wheel_env")
    assert REPO not in root.parents, "the environment must live outside the checkout"
    venv.create(root / "venv", with_pip=True)
    bin_dir = root / "venv" / "bin"
    env = {
        key: value
        for key, value in os.environ.items()
        if key not in ("PYTHONPATH", "VIRTUAL_ENV", "MYPYPATH", "PYTHONHOME")
    }
    env |= {
        "PATH": f"{bin_dir}{os.pathsep}{env.get('PATH', '')}",
        "VIRTUAL_ENV": str(root / "venv"),
        "LCFUSION_CACHE": str(root / "cache"),  # empty: nothing exported by the checkout
        "MUJOCO_GL": env.get("MUJOCO_GL", "egl"),
        "PYTHONNOUSERSITE": "1",
    }
    install = subprocess.run(
        [str(bin_dir / "python"), "-m", "pip", "install", "--quiet", f"{dists.wheel}[{EXTRAS}]"],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
        timeout=1200,
        check=False,
    )
    assert install.returncode == 0, (install.stdout + install.stderr)[-4000:]
    work = root / "work"
    work.mkdir()
    return InstalledEnv(bin_dir, work, env)


def _resource_paths() -> set[str]:
    """Every path under the package that the code opens through ``importlib.resources``.

    Walks each ``resources.files("lcfusion")`` chain in the source: ``.joinpath("a/b")`` and
    ``/ "a" / "b"`` with literal strings. A chain built from anything else fails the listing,
    so no resource can hide from this check.
    """
    found: set[str] = set()
    for module in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(module.read_text("utf-8"), filename=str(module))
        parents = {child: node for node in ast.walk(tree) for child in ast.iter_child_nodes(node)}
        for node in ast.walk(tree):
            if not (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Attribute)
                and node.func.attr == "files"
            ):
                continue
            where = f"{module.relative_to(REPO)}:{node.lineno}"
            assert [ast.literal_eval(a) for a in node.args] == ["lcfusion"], where
            parts: list[str] = []
            current: ast.AST = node
            while True:
                parent = parents[current]
                if isinstance(parent, ast.BinOp) and isinstance(parent.op, ast.Div):
                    parts.append(ast.literal_eval(parent.right))
                    current = parent
                elif isinstance(parent, ast.Attribute) and parent.attr == "joinpath":
                    call = parents[parent]
                    assert isinstance(call, ast.Call), where
                    parts.extend(ast.literal_eval(a) for a in call.args)
                    current = call
                else:
                    break
            assert parts, f"{where}: resources.files('lcfusion') is used without a path"
            found.add("/".join(parts))
    return found


def test_the_build_backend_prints_no_deprecation_warning(dists: Dists) -> None:
    flagged = [line for line in dists.log.splitlines() if _DEPRECATION.search(line)]
    assert flagged == []
    assert dists.sdist.is_file()
    assert dists.wheel.is_file()


def test_the_wheel_holds_every_file_the_code_opens_through_importlib_resources(
    dists: Dists,
) -> None:
    opened = _resource_paths()
    # The three readers of today: the class names (two users) and the bundled scenarios.
    assert {"data/imagenet_classes.txt", "data/scenarios"} <= opened
    names = set(zipfile.ZipFile(dists.wheel).namelist())
    for relative in sorted(opened):
        source = PACKAGE / relative
        files = (
            [source] if source.is_file() else sorted(p for p in source.rglob("*") if p.is_file())
        )
        assert files, f"{relative}: opened by the code but absent from the checkout"
        for file in files:
            assert f"lcfusion/{file.relative_to(PACKAGE).as_posix()}" in names


def test_the_wheel_ships_py_typed_and_every_data_file_of_the_package(dists: Dists) -> None:
    names = set(zipfile.ZipFile(dists.wheel).namelist())
    assert "lcfusion/py.typed" in names
    non_python = [
        p.relative_to(PACKAGE).as_posix()
        for p in PACKAGE.rglob("*")
        if p.is_file() and p.suffix not in (".py", ".pyc") and "__pycache__" not in p.parts
    ]
    assert non_python  # py.typed at least
    assert [n for n in non_python if f"lcfusion/{n}" not in names] == []


def test_the_wheel_metadata_states_version_license_and_every_extra(dists: Dists) -> None:
    with zipfile.ZipFile(dists.wheel) as wheel:
        info = f"lcfusion-{_version()}.dist-info"
        metadata = wheel.read(f"{info}/METADATA").decode("utf-8")
        assert f"{info}/licenses/LICENSE" in wheel.namelist()
        entry_points = wheel.read(f"{info}/entry_points.txt").decode("utf-8")
    headers = [line for line in metadata.split("\n\n", 1)[0].splitlines() if ": " in line]
    fields: dict[str, list[str]] = {}
    for line in headers:
        key, value = line.split(": ", 1)
        fields.setdefault(key, []).append(value)
    assert fields["Version"] == [_version()]
    assert fields["License-Expression"] == ["MIT"]
    assert "License" not in fields  # the deprecated free-text field
    declared = tomllib.loads((REPO / "pyproject.toml").read_text("utf-8"))["project"]
    assert set(fields["Provides-Extra"]) == set(declared["optional-dependencies"])
    assert "lcfusion = lcfusion.app.cli:main" in entry_points


def test_the_sdist_carries_the_changelog_licence_docs_examples_and_tests(dists: Dists) -> None:
    with tarfile.open(dists.sdist) as sdist:
        names = {name.split("/", 1)[1] for name in sdist.getnames() if "/" in name}
    wanted = {
        "CHANGELOG.md",
        "LICENSE",
        "README.md",
        "docs/evaluation.md",
        "examples/data/two_posters/image.png",
        "tests/conftest.py",
    }
    assert wanted <= names
    assert not [name for name in names if "__pycache__" in name]


def test_import_outside_the_checkout_uses_the_installed_wheel(installed: InstalledEnv) -> None:
    code = (
        "import json, sys, lcfusion; "
        "print(json.dumps({'file': lcfusion.__file__, 'version': lcfusion.__version__, "
        "'path': sys.path}))"
    )
    result = installed.run("python", "-c", code)
    assert result.returncode == 0, result.stderr
    seen = json.loads(result.stdout)
    assert Path(seen["file"]).is_relative_to(installed.bin.parent)
    assert seen["version"] == _version()
    assert [p for p in seen["path"] if p and Path(p).resolve().is_relative_to(REPO)] == []


def test_the_installed_cli_answers_help_version_and_lists_its_scenarios(
    installed: InstalledEnv,
) -> None:
    assert installed.run("lcfusion", "--help").returncode == 0
    version = installed.run("lcfusion", "--version")
    assert version.stdout.split() == ["lcfusion", _version()]
    listed = installed.run("lcfusion", "demo", "--list")
    assert listed.returncode == 0, listed.stderr
    assert {"thesis_lab", "corridor", "cluttered_room"} <= set(listed.stdout.split())


def test_the_installed_cli_detects_both_posters_of_the_example_frame(
    installed: InstalledEnv, onnx_model: Path
) -> None:
    frame = {
        name: str(EXAMPLE_FRAME / f"{name}{suffix}")
        for name, suffix in (
            ("scan", ".json"),
            ("image", ".png"),
            ("camera", ".yaml"),
            ("extrinsic", ".yaml"),
        )
    }
    result = installed.run(
        "lcfusion", "detect", "--all", "--json", "--model", str(onnx_model),
        "--scan", frame["scan"], "--image", frame["image"], "--camera", frame["camera"],
        "--extrinsic", frame["extrinsic"], "--out", str(installed.work / "detect"),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    labels = [d["label"] for d in json.loads(result.stdout)["detections"]]
    assert labels == ["espresso", "Egyptian cat"]
    assert (installed.work / "detect" / "annotated.png").is_file()


def test_a_short_headless_demo_runs_and_writes_its_report(
    installed: InstalledEnv, onnx_model: Path
) -> None:
    out = installed.work / "demo"
    result = installed.run(
        "lcfusion", "demo", "--seconds", "5", "--headless", "--quiet", "--model", str(onnx_model),
        "--out", str(out),
    )  # fmt: skip
    # 5 s of sim time is too short to reach the goal: the report's checks fail (exit 1).
    assert result.returncode in (0, 1), result.stderr
    assert "Traceback" not in result.stderr
    report = json.loads((out / "report.json").read_text("utf-8"))
    assert report["goal_reached"] is (result.returncode == 0)
    assert report["sim_seconds"] == pytest.approx(5.0, abs=0.2)
    assert (out / "detections.jsonl").read_text("utf-8").strip()
    assert (out / "camera.mp4").stat().st_size > 0


@pytest.mark.parametrize(
    ("args", "extra"),
    [
        (("detect", "--scan", "scan.json", "--image", "image.png", "--camera", "camera.yaml",
          "--extrinsic", "extrinsic.yaml"), "torch"),
        (("detect", "--backend", "openvino", "--scan", "scan.json", "--image", "image.png",
          "--camera", "camera.yaml", "--extrinsic", "extrinsic.yaml"), "openvino"),
        (("localise", "--scan", "scan.json", "--engine", "numba"), "numba"),
        (("export-onnx", "efficientnet_lite0", "--out", "model.onnx"), "torch,onnx"),
    ],
    ids=["detect-default-model", "detect-openvino", "localise-numba", "export-onnx"],
)  # fmt: skip
def test_a_command_whose_extra_is_not_installed_says_which_to_install(
    installed: InstalledEnv, args: tuple[str, ...], extra: str
) -> None:
    for name in ("scan.json", "image.png", "camera.yaml", "extrinsic.yaml"):
        target = installed.work / name
        if not target.exists():
            target.write_bytes((EXAMPLE_FRAME / name).read_bytes())
    result = installed.run("lcfusion", *args)
    assert result.returncode == 2, result.stdout + result.stderr
    assert "Traceback" not in result.stderr
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("error: ")
    assert f"lcfusion[{extra}]" in last


def _user_script(installed: InstalledEnv, name: str) -> Path:
    """A copy of ``tests/packaging/<name>`` in the environment's working folder."""
    copy = installed.work / name
    copy.write_text((HERE / name).read_text("utf-8"), "utf-8")
    return copy


def test_a_user_script_type_checks_strictly_against_the_installed_wheel(
    installed: InstalledEnv, tmp_path: Path
) -> None:
    (tmp_path / "empty.ini").write_text("[mypy]\n", "utf-8")

    def mypy(script: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "mypy", "--strict", "--config-file", "empty.ini",
             "--cache-dir", str(tmp_path / "cache"), "--python-executable",
             str(installed.bin / "python"), str(_user_script(installed, script))],
            cwd=tmp_path, env=installed.env, capture_output=True, text=True, timeout=600,
            check=False,
        )  # fmt: skip

    good = mypy("typed_usage.py")
    assert good.returncode == 0, good.stdout + good.stderr
    # The types come from the wheel: the same checker rejects a misuse of them.
    bad = mypy("typed_misuse.py")
    assert bad.returncode == 1, bad.stdout + bad.stderr
    assert '"scan_to_points" has incompatible type "float"' in bad.stdout
    assert '"CameraModel" has no attribute "width"' in bad.stdout


def test_the_user_script_runs_against_the_installed_wheel(
    installed: InstalledEnv, onnx_model: Path
) -> None:
    script = _user_script(installed, "typed_usage.py")
    result = installed.run("python", str(script), str(EXAMPLE_FRAME), str(onnx_model))
    assert result.returncode == 0, result.stderr
    labels = [line.rsplit(" ", 1)[0] for line in result.stdout.splitlines()]
    assert labels == ["espresso", "Egyptian cat"]
