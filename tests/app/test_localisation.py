"""The app layer picks the localisation engine a configuration names."""

from __future__ import annotations

import logging
import sys
import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest
from tests.core.scenes import CAMERA, wall_segment_scan
from tests.fakes import FakeClassifier

import lcfusion
from lcfusion.app import localisation
from lcfusion.app.pipeline import DetectionPipeline, PipelineConfig
from lcfusion.core.clustering import ClusteringConfig
from lcfusion.core.clustering import localise as numpy_localise
from lcfusion.core.ports import Localiser
from lcfusion.core.types import Extrinsic
from lcfusion.errors import ClusteringError

SCAN = wall_segment_scan([(-0.4, -0.1, 1.5), (0.2, 0.5, 3.0)])


@pytest.fixture
def without_numba(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """numba (and the adapter built on it) cannot be imported while the test runs."""
    monkeypatch.setitem(sys.modules, "numba", None)
    for name in [m for m in sys.modules if m.startswith("lcfusion.adapters.numba_localise")]:
        monkeypatch.delitem(sys.modules, name)
    localisation.localiser_for.cache_clear()
    yield
    localisation.localiser_for.cache_clear()


def test_the_numpy_engine_is_cores_localise() -> None:
    assert localisation.localiser_for("numpy") is numpy_localise


def test_auto_and_numba_take_the_compiled_localiser_when_numba_is_installed() -> None:
    pytest.importorskip("numba", reason="the numba engine needs the [numba] extra")
    from lcfusion.adapters.numba_localise import compiled_localise

    assert localisation.localiser_for("numba") is compiled_localise
    auto = localisation.localiser_for("auto")
    assert isinstance(auto, localisation.WarmingLocaliser)
    assert auto.wait_ready(timeout_s=300.0)
    assert auto.engine is compiled_localise
    engine: Localiser = auto  # it implements the port
    assert engine(SCAN)


def _spy(calls: list[str], name: str) -> Localiser:
    def localise(
        scan: object,
        extrinsic: object = None,
        camera: object = None,
        config: object = None,
        z_m: float = 0.0,
    ) -> list[object]:
        calls.append(name)
        return numpy_localise(scan, extrinsic, camera, config, z_m)  # type: ignore[arg-type]

    return localise  # type: ignore[return-value]


def test_the_warming_localiser_answers_with_numpy_until_the_compiled_one_is_loaded(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    calls: list[str] = []
    release = threading.Event()
    monkeypatch.setattr(localisation, "numpy_localise", _spy(calls, "numpy"))

    def slow_load() -> Localiser:
        release.wait(timeout=30.0)
        return _spy(calls, "compiled")

    loads: list[str] = []

    def counted_load() -> Localiser:
        loads.append("load")
        return slow_load()

    warming = localisation.WarmingLocaliser(counted_load)
    reference = numpy_localise(SCAN, Extrinsic.thesis(), CAMERA)
    time.sleep(0.05)
    assert loads == []  # nothing is loaded before the first scan is localised
    before = warming(SCAN, Extrinsic.thesis(), CAMERA)
    assert not warming.wait_ready(timeout_s=0.01)
    assert loads == ["load"]
    release.set()
    assert warming.wait_ready(timeout_s=30.0)
    after = warming(SCAN, Extrinsic.thesis(), CAMERA)
    assert calls == ["numpy", "compiled"]
    for clusters in (before, after):
        assert [c.beam_index.tolist() for c in clusters] == [
            c.beam_index.tolist() for c in reference
        ]


def test_a_failing_warm_up_leaves_numpy_and_says_why(caplog: pytest.LogCaptureFixture) -> None:
    def broken() -> Localiser:
        raise RuntimeError("no LLVM here")

    with caplog.at_level(logging.WARNING, logger=localisation.__name__):
        warming = localisation.WarmingLocaliser(broken)
        assert not warming.wait_ready(timeout_s=30.0)
    assert warming.engine is numpy_localise
    assert "no LLVM here" in caplog.text
    assert warming(SCAN)


@pytest.mark.usefixtures("without_numba")
def test_without_numba_auto_falls_back_to_numpy_and_numba_is_a_clear_error() -> None:
    assert localisation.localiser_for("auto") is numpy_localise
    with pytest.raises(ClusteringError, match=r"pip install 'lcfusion\[numba\]'"):
        localisation.localiser_for("numba")
    with pytest.raises(ClusteringError, match=r"pip install 'lcfusion\[numba\]'"):
        DetectionPipeline(
            FakeClassifier([]),
            CAMERA,
            Extrinsic.thesis(),
            PipelineConfig(clustering=ClusteringConfig(engine="numba")),
        )


def test_an_unknown_engine_is_a_clustering_error() -> None:
    with pytest.raises(ClusteringError, match="unknown localisation engine 'gpu'"):
        localisation.localiser_for("gpu")


@pytest.mark.parametrize("engine", ["auto", "numpy", "numba"])
def test_public_localise_gives_the_same_clusters_with_every_engine(engine: str) -> None:
    if engine == "numba":
        pytest.importorskip("numba", reason="the numba engine needs the [numba] extra")
    extrinsic = Extrinsic.thesis()
    reference = numpy_localise(SCAN, extrinsic, CAMERA)
    clusters = lcfusion.localise(
        SCAN,
        extrinsic,
        CAMERA,
        ClusteringConfig(engine=engine),  # type: ignore[arg-type]
    )
    assert [c.nearest_m for c in clusters] == [c.nearest_m for c in reference]
    assert [c.pixel_span_u for c in clusters] == [c.pixel_span_u for c in reference]
    for ours, theirs in zip(clusters, reference, strict=True):
        np.testing.assert_array_equal(ours.beam_index, theirs.beam_index)
