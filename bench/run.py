"""lcfusion against the reference thesis' pipeline: localisation, end to end, all objects.

    .venv/bin/python bench/run.py [--json] [--quick] [--output bench/results.json]

Both pipelines run in this one process, interleaved frame by frame, so their ratio holds on a
noisy machine. Inputs: a 361-beam SICK LMS200 scan (180°, 0.5°) of five cylinders in a hall,
640×480 and 1920×1080 images, and every real scan of ``../shared/data`` (CARMEN logs and ROS
bags, localisation only: they have no images).

* **baseline** — the thesis' steps written plainly (``thesis_baseline.py``): scikit-learn
  DBSCAN on (Y_cam, r), the closest cluster by its nearest range, ``cv2.projectPoints`` on that
  cluster only, three crops stretched to 256×256, torchvision ResNet18 (random weights) in
  torch eager, one crop per forward pass, cumulative voting. A heavier variant that summarises
  and projects every cluster (what lcfusion's ``localise`` returns) is timed on its own,
  labelled row and checks every cluster's summary; it is not the baseline of any ratio.
* **lcfusion** — the library's defaults: ``build_pipeline(camera, extrinsic)`` (the
  compiled localiser when numba is installed, else the numpy one: exact DBSCAN and cluster
  summaries either way; EfficientNet-Lite0 through OpenVINO f32, else ONNX Runtime, one
  batched forward pass per frame).

"All objects" is the default pipeline with ``selection="all"``; beside it, interleaved, run
the same with classification reuse on (static scene), with ``model.input_size: 160`` and,
where OpenVINO runs, with ``precision: int8`` and (on a CPU with native bf16) ``precision:
bf16`` (reported, not in the headline, which is the default's rate: the last three change some
answers). int8's accuracy is ``int8.py``'s: top-1 on the 36 photos and agreement with f32 on
1072 real crops.

"Localisation" is scan → clusters → boxes of the closest object (localise, select,
propose_boxes). "First detection" is ``first_detection.py``: seconds from starting ``lcfusion
demo`` and ``lcfusion detect-bag`` to their first record with numba's cache empty (3 runs
each, 1 with ``--quick``). Prints a table (median / p90 / p99 per stage) and, with ``--json``,
ends with one JSON line ``{"localisation_ms": …, "end_to_end_hz": …, "all_objects_hz": …,
"clusters_identical": …, "first_detection_s": …, "int8": {"all_objects_hz", "top1_photos",
"top1_photos_f32", "agreement_with_f32"}}`` (medians of this run; first detection: the slowest
command's median; int8's accuracy: shares, 0–1); the full figures go to ``--output``.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import os
import platform
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from first_detection import measure as measure_first_detection
from int8 import int8_accuracy
from thesis_baseline import (
    STAGES,
    ThesisLabels,
    ThesisResNet18,
    baseline_detect,
    baseline_localise,
    every_cluster_localise,
    nearest_first,
)
from timing_stats import summary

from lcfusion.adapters.classifiers import describe_classifier, imagenet_labels
from lcfusion.app.bootstrap import build_pipeline
from lcfusion.app.config import DetectorConfig, ModelConfig
from lcfusion.app.localisation import WarmingLocaliser, localise, localiser_for
from lcfusion.app.pipeline import DetectionPipeline, PipelineConfig, ReuseConfig
from lcfusion.core.clustering import (
    ClusteringConfig,
    cluster_features,
    cluster_labels,
    select_clusters,
    summarise_clusters,
)
from lcfusion.core.clustering import localise as numpy_localise
from lcfusion.core.geometry import laser_to_camera, project_points, scan_to_points
from lcfusion.core.ports import Localiser
from lcfusion.core.proposals import ProposalConfig, propose_boxes
from lcfusion.core.types import (
    BoxProposal,
    CameraModel,
    Cluster,
    Extrinsic,
    FloatArray,
    LaserScan,
    UInt8Image,
)

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO / ".." / "shared" / "data"

#: The thesis robot's translation-only extrinsic and projection equations.
EXTRINSIC = Extrinsic.thesis()
CAMERAS = {
    "640x480": CameraModel.from_intrinsics(525.0, 525.0, 319.5, 239.5, 640, 480),
    "1920x1080": CameraModel.from_intrinsics(1575.0, 1575.0, 959.5, 539.5, 1920, 1080),
}
#: (x, y, radius) of the five cylinders, metres, laser frame: all inside both cameras' view.
CYLINDERS = (
    (1.6, 0.0, 0.15),
    (2.4, -0.9, 0.2),
    (3.0, 1.3, 0.25),
    (4.2, -0.9, 0.2),
    (5.0, 0.8, 0.3),
)


def lms200_scan(seed: int = 0) -> LaserScan:
    """A SICK LMS200 scan (361 beams, −90°…+90°, 0.5°, 8 m range mode) in a 9 m wide hall.

    Five cylinders stand in front of the laser; the side walls (y = ±4.5 m) return only
    beyond ±34°, outside the cameras' view; straight ahead nothing is within 8 m.
    """
    bearings = -math.pi / 2 + math.radians(0.5) * np.arange(361)
    dx, dy = np.cos(bearings), np.sin(bearings)
    with np.errstate(divide="ignore"):
        ranges = np.where(np.abs(dy) > 1e-12, 4.5 / np.abs(dy), np.inf)
    for cx, cy, radius in CYLINDERS:
        along = dx * cx + dy * cy
        disc = along * along - (cx * cx + cy * cy - radius * radius)
        hit = np.where(disc >= 0.0, along - np.sqrt(np.maximum(disc, 0.0)), np.inf)
        ranges = np.minimum(ranges, np.where(hit > 0.0, hit, np.inf))
    ranges = ranges + np.random.default_rng(seed).normal(0.0, 0.01, 361)
    return LaserScan(0.0, "laser", -math.pi / 2, math.radians(0.5), 0.02, 8.0, ranges)


def frame_image(camera: CameraModel) -> UInt8Image:
    """A real photo (``../shared/data/objects``) stretched to the camera's size, else noise."""
    photo = SHARED_DATA / "objects" / "n03179701_desk.JPEG"
    bgr = cv2.imread(str(photo)) if photo.is_file() else None
    if bgr is None:
        rng = np.random.default_rng(0)
        return rng.integers(0, 256, (camera.height_px, camera.width_px, 3), dtype=np.uint8)
    resized = cv2.resize(bgr, (camera.width_px, camera.height_px))
    return np.ascontiguousarray(resized[:, :, ::-1])


def real_scans() -> list[tuple[str, LaserScan]]:
    """Every scan of the CARMEN logs and ROS bags in ``../shared/data`` (empty without it)."""
    if not SHARED_DATA.is_dir():
        return []
    from lcfusion.adapters.formats.carmen import read_carmen_flaser
    from lcfusion.adapters.rosbag import BagReader, scan_from_msg

    scans: list[tuple[str, LaserScan]] = []
    for log in sorted((SHARED_DATA / "carmen").glob("*.log.gz")):
        scans += [(log.name, record.scan) for record in read_carmen_flaser(log)]
    for bag in sorted((SHARED_DATA / "bags").rglob("*.bag")):
        if bag.name == "demo.bag":  # broken index upstream; demo_indexfixed.bag has its scans
            continue
        with BagReader(bag) as reader:
            topics = [t.name for t in reader.topics() if t.msgtype == "sensor_msgs/msg/LaserScan"]
            scans += [(bag.name, scan_from_msg(m.decode())) for m in reader.messages(topics)]
    return scans


def timed(function: Callable[[], object]) -> float:
    """Milliseconds one call takes."""
    start = time.perf_counter()
    function()
    return (time.perf_counter() - start) * 1e3


def same_clusters(a: Sequence[Cluster], b: Sequence[Cluster]) -> bool:
    """Same clusters in the same order: members exactly, summaries to within rounding."""
    if len(a) != len(b):
        return False
    for x, y in zip(a, b, strict=True):
        if x.label != y.label or not np.array_equal(x.beam_index, y.beam_index):
            return False
        if (x.pixel_span_u is None) != (y.pixel_span_u is None):
            return False
        pairs = [(x.nearest_m, y.nearest_m), (x.width_m, y.width_m)]
        pairs += list(zip(x.centroid_laser_m.tolist(), y.centroid_laser_m.tolist(), strict=True))
        if x.pixel_span_u is not None and y.pixel_span_u is not None:
            pairs += list(zip(x.pixel_span_u, y.pixel_span_u, strict=True))
        if not all(math.isclose(p, q, rel_tol=1e-12, abs_tol=1e-12) for p, q in pairs):
            return False
    return True


def same_as_baseline(
    found: ThesisLabels, closest: Cluster | None, clusters: Sequence[Cluster]
) -> bool:
    """lcfusion's clusters are scikit-learn's (the same members, nearest first) and its
    closest cluster in view is the baseline's (members and summary)."""
    members = [found.points.beam_index[m] for m in nearest_first(found)]
    if len(members) != len(clusters) or not all(
        np.array_equal(m, c.beam_index) for m, c in zip(members, clusters, strict=True)
    ):
        return False
    chosen = select_clusters(clusters, "closest")
    return same_clusters([closest] if closest is not None else [], chosen)


def ready_localiser(engine: str) -> Localiser:
    """The localiser that ``engine`` settles on, after waiting for its warm-up.

    ``"auto"``'s :class:`WarmingLocaliser` answers with numpy until the compiled engine is
    ready; the benchmark times the engine a running robot settles on.
    """
    localiser = localiser_for(engine)
    if isinstance(localiser, WarmingLocaliser):
        localiser.wait_ready()
        return localiser.engine
    return localiser


def lcfusion_localisation(
    scan: LaserScan,
    camera: CameraModel,
    config: PipelineConfig,
    localiser: Localiser | None = None,
) -> list[BoxProposal]:
    """What the pipeline runs before cropping: localise, select, propose boxes.

    ``localiser`` defaults to ``config.clustering.engine``'s, resolved once per call here;
    ``DetectionPipeline`` resolves it once when built, which callers mirror by passing it.
    """
    localise_scan = localiser if localiser is not None else localiser_for(config.clustering.engine)
    clusters = localise_scan(scan, EXTRINSIC, camera, config.clustering, z_m=config.scan_z_m)
    selected = select_clusters(clusters, config.selection)
    return [b for c in selected for b in propose_boxes(c, camera, EXTRINSIC, config.proposals)]


def baseline_localisation(
    scan: LaserScan, camera: CameraModel, clustering: ClusteringConfig, proposals: ProposalConfig
) -> list[BoxProposal]:
    """The thesis' localisation: scikit-learn DBSCAN, the closest cluster projected, boxes."""
    _, chosen = baseline_localise(scan, EXTRINSIC, camera, clustering)
    return propose_boxes(chosen, camera, EXTRINSIC, proposals) if chosen else []


def every_cluster_localisation(
    scan: LaserScan, camera: CameraModel, clustering: ClusteringConfig, proposals: ProposalConfig
) -> list[BoxProposal]:
    """The heavier variant: every cluster projected and summarised, then closest, boxes."""
    closest = select_clusters(every_cluster_localise(scan, EXTRINSIC, camera, clustering))
    return propose_boxes(closest[0], camera, EXTRINSIC, proposals) if closest else []


def points_and_features(scan: LaserScan) -> FloatArray:
    """The first stages of ``localise``: points, camera frame, (Y_cam, r) features."""
    points = scan_to_points(scan)
    camera_points = laser_to_camera(points.xyz_m, EXTRINSIC)
    return cluster_features(points, camera_points, "thesis", EXTRINSIC.convention)


def bench_localisation(repeats: int, config: PipelineConfig) -> dict[str, Any]:
    """Localisation of the LMS200 scan, both pipelines interleaved, plus where the time goes."""
    scan, camera = lms200_scan(), CAMERAS["640x480"]
    clustering, proposals = config.clustering, config.proposals
    reference = ClusteringConfig(**{**clustering.model_dump(), "backend": "sklearn"})
    base = baseline_localisation(scan, camera, clustering, proposals)
    ours = lcfusion_localisation(scan, camera, config)
    points = scan_to_points(scan)
    points_camera = laser_to_camera(points.xyz_m, EXTRINSIC)
    features = cluster_features(points, points_camera, "thesis", EXTRINSIC.convention)
    labels = cluster_labels(features, clustering)
    clusters = localise(scan, EXTRINSIC, camera, clustering)
    closest = select_clusters(clusters, "closest")
    engine = ready_localiser(clustering.engine)
    stages: dict[str, Callable[[], object]] = {
        "baseline: localisation": lambda: baseline_localisation(
            scan, camera, clustering, proposals
        ),
        "baseline, heavier variant (every cluster summarised)": lambda: every_cluster_localisation(
            scan, camera, clustering, proposals
        ),
        "lcfusion: localisation": lambda: lcfusion_localisation(scan, camera, config, engine),
    }
    if engine is not numpy_localise:
        from lcfusion.adapters.numba_localise import compiled_labels

        stages["lcfusion: localisation, numpy engine"] = lambda: lcfusion_localisation(
            scan, camera, config, numpy_localise
        )
        stages["lcfusion: DBSCAN (compiled)"] = lambda: compiled_labels(
            features, clustering.eps_m, clustering.min_samples
        )
    stages |= {
        "baseline: DBSCAN (scikit-learn)": lambda: cluster_labels(features, reference),
        f"lcfusion: DBSCAN ({clustering.backend}, numpy)": lambda: cluster_labels(
            features, clustering
        ),
        "lcfusion: DBSCAN (breakpoint, not DBSCAN)": lambda: cluster_labels(
            features, ClusteringConfig(**{**clustering.model_dump(), "backend": "breakpoint"})
        ),
        "lcfusion: scan → points → features": lambda: points_and_features(scan),
        "lcfusion: projection of all points": lambda: project_points(
            points_camera, camera, EXTRINSIC.convention
        ),
        "lcfusion: summarise clusters (incl. projection)": lambda: summarise_clusters(
            points, points_camera, labels, camera, EXTRINSIC.convention
        ),
        "lcfusion: propose boxes (closest)": lambda: propose_boxes(
            closest[0], camera, EXTRINSIC, proposals
        ),
    }
    samples: dict[str, list[float]] = {name: [] for name in stages}
    for function in stages.values():  # warm-up
        function()
    for index in range(repeats):
        for name, function in stages.items():
            if name.startswith("baseline") and index % 4:
                continue  # the slow stages need fewer samples
            samples[name].append(timed(function))
    return {
        "engine": f"{engine.__module__}.{engine.__name__}",
        "valid_points": len(points),
        "clusters": len(clusters),
        "clusters_in_view": len(select_clusters(clusters, "all")),
        "same_boxes": [b.as_xyxy() for b in base] == [b.as_xyxy() for b in ours],
        "clusters_identical": same_clusters(
            every_cluster_localise(scan, EXTRINSIC, camera, clustering), clusters
        )
        and same_as_baseline(*baseline_localise(scan, EXTRINSIC, camera, clustering), clusters),
        "stages_ms": {name: summary(values) for name, values in samples.items()},
    }


def bench_real_scans(config: PipelineConfig, stride: int) -> dict[str, Any]:
    """Localisation of every ``stride``-th real scan, baseline and lcfusion, same process."""
    scans = real_scans()[::stride]
    if not scans:
        return {"scans": 0}
    camera = CAMERAS["640x480"]
    base_ms, ours_ms, identical = [], [], True
    for _, scan in scans:
        start = time.perf_counter()
        found, closest = baseline_localise(scan, EXTRINSIC, camera, config.clustering)
        middle = time.perf_counter()
        ours = localise(scan, EXTRINSIC, camera, config.clustering)
        end = time.perf_counter()
        base_ms.append((middle - start) * 1e3)
        ours_ms.append((end - middle) * 1e3)
        identical = identical and same_as_baseline(found, closest, ours)
    sizes = [len(scan_to_points(s)) for _, s in scans]
    return {
        "scans": len(scans),
        "points_median": float(np.median(sizes)),
        "points_max": int(max(sizes)),
        "baseline_localise_ms": summary(base_ms),
        "lcfusion_localise_ms": summary(ours_ms),
        "clusters_identical": identical,
    }


@contextlib.contextmanager
def forward_timer(classifier: object) -> Iterator[list[float]]:
    """Milliseconds of every ``forward`` call of ``classifier`` while the block runs.

    Wraps the instance's ``forward`` (a :class:`BatchClassifier`'s network pass) and restores
    it after; a classifier without one yields a list that stays empty.
    """
    laps: list[float] = []
    network = getattr(classifier, "forward", None)
    if network is None:
        yield laps
        return

    def timed_forward(batch: Any) -> Any:
        start = time.perf_counter()
        logits = network(batch)
        laps.append((time.perf_counter() - start) * 1e3)
        return logits

    classifier.forward = timed_forward  # type: ignore[attr-defined]
    try:
        yield laps
    finally:
        del classifier.forward  # type: ignore[attr-defined]


def bench_end_to_end(
    frames: int,
    pipeline: DetectionPipeline,
    thesis: ThesisResNet18,
    size: str,
    budget_s: float,
) -> dict[str, Any]:
    """Scan + image → labelled detection of the closest object, per stage, interleaved.

    The network's own time is the classifier's ``forward`` (:func:`forward_timer`):
    "overhead outside the network" is everything else of a frame, crop resizing and
    normalisation included; the overhead outside the pipeline's ``classify`` stage (which
    holds those) is reported beside it. Stops early (after at least 5 frames) once
    ``budget_s`` seconds have passed.
    """
    camera = CAMERAS[size]
    image, scan = frame_image(camera), lms200_scan()
    ours = DetectionPipeline(pipeline.classifier, camera, EXTRINSIC, pipeline.config)
    config = ours.config
    for _ in range(2):  # warm-up (first ONNX / torch calls allocate)
        ours.detect(scan, image)
        baseline_detect(scan, image, camera, EXTRINSIC, thesis, config.clustering, config.proposals)
    base_laps: dict[str, list[float]] = {stage: [] for stage in STAGES}
    our_laps: dict[str, list[float]] = {}
    detections = 0
    deadline = time.perf_counter() + budget_s
    with forward_timer(ours.classifier) as forward_ms:
        for index in range(frames):
            if index >= 5 and time.perf_counter() > deadline:
                frames = index
                break
            result = ours.detect(scan, image)
            detections += len(result.detections)
            for stage, ms in result.timing_ms.items():
                our_laps.setdefault(stage, []).append(ms)
            base = baseline_detect(
                scan, image, camera, EXTRINSIC, thesis, config.clustering, config.proposals
            )
            for stage, ms in base.timing_ms.items():
                base_laps[stage].append(ms)
    outside_classify = [t - c for t, c in zip(our_laps["total"], our_laps["classify"], strict=True)]
    figures: dict[str, Any] = {
        "frames": frames,
        "detections_per_frame": detections / frames,
        "baseline_ms": {stage: summary(v) for stage, v in base_laps.items()},
        "lcfusion_ms": {stage: summary(v) for stage, v in our_laps.items()},
        "lcfusion_overhead_outside_classify_ms": summary(outside_classify),
    }
    if len(forward_ms) == len(our_laps["total"]):  # one forward pass a frame
        figures["lcfusion_ms"]["network (forward pass)"] = summary(forward_ms)
        figures["lcfusion_overhead_outside_network_ms"] = summary(
            [t - f for t, f in zip(our_laps["total"], forward_ms, strict=True)]
        )
    return figures


#: Opt-in variants of the all-objects run: their settings, as the tables name them.
VARIANTS = {
    "input_160": "`model.input_size: 160`",
    "bf16": "`precision: bf16` (OpenVINO)",
    "int8": "`precision: int8` (OpenVINO)",
}


def bench_all_objects(
    frames: int,
    pipeline: DetectionPipeline,
    extra: dict[str, DetectionPipeline],
    budget_s: float,
) -> dict[str, Any]:
    """All five objects of the LMS200 scene recognised in one frame (640×480).

    The default pipeline (the headline), then the same with classification reuse on (the
    scene is static; scan stamps advance 0.1 s per frame, so with ``max_age_s`` 1 s one frame
    in 11 classifies), then the pipelines of ``extra`` (:data:`VARIANTS`: other classifiers,
    which may change answers), each for ``frames`` frames or its share of ``budget_s``
    (at least 5 frames).
    """
    camera = CAMERAS["640x480"]
    config = pipeline.config.model_copy(update={"selection": "all"})
    reuse = config.model_copy(update={"reuse": ReuseConfig(enabled=True, max_age_s=1.0)})
    runs = {
        "default": DetectionPipeline(pipeline.classifier, camera, EXTRINSIC, config),
        "reuse": DetectionPipeline(pipeline.classifier, camera, EXTRINSIC, reuse),
    }
    for name, variant in extra.items():
        runs[name] = DetectionPipeline(variant.classifier, camera, EXTRINSIC, config)
    image, scan = frame_image(camera), lms200_scan()
    first = {name: run.detect(scan, image) for name, run in runs.items()}
    runs["reuse"].forget_classifications()
    totals: dict[str, list[float]] = {name: [] for name in runs}
    passes = 0
    same = dict.fromkeys(runs, True)
    expected = [(d.label, d.score, d.box.as_xyxy()) for d in first["default"].detections]
    for name, run in runs.items():
        # One pipeline after the other: a robot runs one model, and switching models every
        # frame costs each the other's cache and thread wake-ups (≈ 15 % here).
        deadline = time.perf_counter() + budget_s / len(runs)
        index = 0
        while index < frames and (index < 5 or time.perf_counter() < deadline):
            result = run.detect(dataclasses.replace(scan, stamp_s=0.1 * index), image)
            totals[name].append(result.timing_ms["total"])
            if name == "reuse":
                passes += result.n_forward_passes
            if name not in extra:
                got = [(d.label, d.score, d.box.as_xyxy()) for d in result.detections]
                same[name] = same[name] and got == expected
            index += 1
    variants: dict[str, Any] = {
        "reuse": {
            "hz_median": 1e3 / float(np.median(totals["reuse"])),
            "hz_mean": 1e3 / float(np.mean(totals["reuse"])),
            "classify_calls_per_frame": passes / len(totals["reuse"]),
            "detections_identical_to_default": same["reuse"],
            "total_ms": summary(totals["reuse"]),
        }
    }
    default_labels = [d.label for d in first["default"].detections]
    for name in extra:
        variants[name] = {
            "hz": 1e3 / float(np.median(totals[name])),
            "labels_equal_default": [d.label for d in first[name].detections] == default_labels,
            "total_ms": summary(totals[name]),
        }
    return {
        "frames": len(totals["default"]),
        "objects_selected": len(first["default"].selected),
        "detections_per_frame": len(first["default"].detections),
        "distinct_boxes": len(
            {tuple(b.as_xyxy()) for d in first["default"].detections for b in d.proposals}
        ),
        "boxes": sum(len(d.proposals) for d in first["default"].detections),
        "total_ms": summary(totals["default"]),
        "hz": 1e3 / float(np.median(totals["default"])),
        "variants": variants,
    }


def cpu_bf16() -> bool:
    """True when OpenVINO (installed: the default pipeline runs on it) can run bf16 here."""
    from lcfusion.adapters.classifiers.openvino_runtime import cpu_has_native_bf16

    return cpu_has_native_bf16()


def default_dbscan_row(stages: dict[str, Any]) -> str:
    """The stage row of the DBSCAN the default localiser runs (the first lcfusion one)."""
    return next(k for k in stages if k.startswith("lcfusion: DBSCAN (") and "breakpoint" not in k)


def _row(name: str, stats: dict[str, float]) -> str:
    return f"  {name:<48s} {stats['median']:10.3f} {stats['p90']:10.3f} {stats['p99']:10.3f}"


def print_table(results: dict[str, Any]) -> None:
    """The human-readable table (milliseconds)."""
    print(
        f"machine: {results['machine']}; 1-min load average {results['load_average_at_start']:.1f}"
        f" at start, {results['load_average_at_end']:.1f} at end (other jobs share the CPUs)"
    )
    print(f"  {'stage':<48s} {'median':>10s} {'p90':>10s} {'p99':>10s}   (ms)")
    local = results["localisation"]
    print(
        f"LMS200 scan: {local['valid_points']} valid points, {local['clusters']} clusters, "
        f"{local['clusters_in_view']} in view; identical clusters: {local['clusters_identical']}"
        f"; engine {local['engine']}"
    )
    for name, stats in local["stages_ms"].items():
        print(_row(name, stats))
    real = results["real_scans"]
    if real["scans"]:
        print(
            f"real scans: {real['scans']} (median {real['points_median']:.0f} points, max "
            f"{real['points_max']}); identical clusters: {real['clusters_identical']}"
        )
        print(_row("baseline: localise", real["baseline_localise_ms"]))
        print(_row("lcfusion: localise", real["lcfusion_localise_ms"]))
    for size, e2e in results["end_to_end"].items():
        print(f"end to end, closest object, {size} ({e2e['frames']} frames):")
        for stage in STAGES:
            print(_row(f"baseline: {stage}", e2e["baseline_ms"][stage]))
        for stage, stats in e2e["lcfusion_ms"].items():
            print(_row(f"lcfusion: {stage}", stats))
        print(_row("lcfusion: total − classify", e2e["lcfusion_overhead_outside_classify_ms"]))
        if "lcfusion_overhead_outside_network_ms" in e2e:
            print(_row("lcfusion: total − network", e2e["lcfusion_overhead_outside_network_ms"]))
    every = results["all_objects"]
    print(
        f"all objects: {every['objects_selected']} clusters, {every['boxes']} boxes "
        f"({every['distinct_boxes']} distinct) → {every['hz']:.1f} Hz "
        f"(median {every['total_ms']['median']:.1f} ms)"
    )
    reuse = every["variants"]["reuse"]
    print(
        f"  with reuse (static scene, 10 Hz stamps, max age 1 s): {reuse['hz_mean']:.1f} Hz "
        f"mean, {reuse['hz_median']:.1f} Hz median, {reuse['classify_calls_per_frame']:.2f} "
        f"classify calls per frame, detections identical: "
        f"{reuse['detections_identical_to_default']}"
    )
    for name, setting in VARIANTS.items():
        if name in every["variants"]:
            variant = every["variants"][name]
            print(
                f"  with {setting}: {variant['hz']:.1f} Hz; same labels as the default here: "
                f"{variant['labels_equal_default']}"
            )
    if "int8" in results:
        top1, agree = results["int8"]["top1_photos"], results["int8"]["agreement_with_f32"]
        print(
            f"int8: top-1 on the {top1['n']} photos {top1['int8']:.1%} (f32 {top1['f32']:.1%}); "
            f"top-1 agreement with f32 on {agree['n']} real crops {agree['top1_agreement']:.1%}"
        )
    first = results["first_detection"]["seconds"]
    print(
        "first detection after the process starts, numba's cache empty (min–max): "
        + ", ".join(f"{name} {f['min']:.2f}–{f['max']:.2f} s" for name, f in first.items())
    )
    headline = results["headline"]
    print("headline (medians):")
    for key, value in headline.items():
        print(f"  {key}: {value}")


def markdown_table(results: dict[str, Any]) -> str:
    """The headline figures and the per-stage medians as a Markdown table."""
    local = results["localisation"]["stages_ms"]
    e2e = results["end_to_end"]
    lines = [
        f"Machine: {results['machine']}; 1-min load average "
        f"{results['load_average_at_start']:.1f} at start, "
        f"{results['load_average_at_end']:.1f} at end. Command: `{results['command']}`.",
        "",
        "| measure | baseline (thesis) | lcfusion | ratio |",
        "|---|---:|---:|---:|",
    ]

    def add(name: str, base: float, ours: float, unit: str, higher_is_better: bool) -> None:
        ratio = ours / base if higher_is_better else base / ours
        lines.append(f"| {name} | {base:.3f} {unit} | {ours:.3f} {unit} | {ratio:.1f}× |")

    add(
        "localisation, 361-beam scan → boxes (median)",
        local["baseline: localisation"]["median"],
        local["lcfusion: localisation"]["median"],
        "ms",
        higher_is_better=False,
    )
    dbscan = default_dbscan_row(local)
    add(
        "DBSCAN only, same features (median)",
        local["baseline: DBSCAN (scikit-learn)"]["median"],
        local[dbscan]["median"],
        "ms",
        higher_is_better=False,
    )
    real = results["real_scans"]
    if real["scans"]:
        add(
            f"localise, {real['scans']} real scans (median per scan)",
            real["baseline_localise_ms"]["median"],
            real["lcfusion_localise_ms"]["median"],
            "ms",
            higher_is_better=False,
        )
    for size, figures in e2e.items():
        add(
            f"end to end, closest object, {size} (median rate)",
            1e3 / figures["baseline_ms"]["total"]["median"],
            1e3 / figures["lcfusion_ms"]["total"]["median"],
            "Hz",
            higher_is_better=True,
        )
    every = results["all_objects"]
    lines.append(
        f"| all objects ({every['objects_selected']} clusters), 640x480 | – | "
        f"{every['hz']:.1f} Hz | – |"
    )
    reuse = every["variants"]["reuse"]
    lines.append(
        f"| all objects, reuse on, static scene (mean rate) | – | {reuse['hz_mean']:.1f} Hz | – |"
    )
    for name, setting in VARIANTS.items():
        if name in every["variants"]:
            lines.append(
                f"| all objects, {setting} | – | {every['variants'][name]['hz']:.1f} Hz | – |"
            )
    if "int8" in results:
        top1, agree = results["int8"]["top1_photos"], results["int8"]["agreement_with_f32"]
        lines.append(
            f"| top-1 on the {top1['n']} photos, f32 / int8 | – | {top1['f32']:.1%} / "
            f"{top1['int8']:.1%} | – |"
        )
        lines.append(
            f"| int8: top-1 agreement with f32, {agree['n']} real crops | – | "
            f"{agree['top1_agreement']:.1%} | – |"
        )
    for name, first in results["first_detection"]["seconds"].items():
        lines.append(
            f"| first detection, `lcfusion {name}`, numba's cache empty (min–max) | – | "
            f"{first['min']:.2f}–{first['max']:.2f} s | – |"
        )
    lines += ["", "| stage (ms) | median | p90 | p99 |", "|---|---:|---:|---:|"]
    rows = list(local.items())
    for size, figures in e2e.items():
        rows += [(f"{size} baseline: {k}", v) for k, v in figures["baseline_ms"].items()]
        rows += [(f"{size} lcfusion: {k}", v) for k, v in figures["lcfusion_ms"].items()]
        rows.append(
            (f"{size} lcfusion: total − classify", figures["lcfusion_overhead_outside_classify_ms"])
        )
        if "lcfusion_overhead_outside_network_ms" in figures:
            rows.append(
                (
                    f"{size} lcfusion: total − network",
                    figures["lcfusion_overhead_outside_network_ms"],
                )
            )
    for name, stats in rows:
        lines.append(
            f"| {name} | {stats['median']:.3f} | {stats['p90']:.3f} | {stats['p99']:.3f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark; see the module docstring."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="end with one JSON summary line")
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (smoke test)")
    parser.add_argument("--threads", type=int, default=2, help="inference threads (default 2)")
    parser.add_argument("--output", type=Path, default=REPO / "bench" / "results.json")
    parser.add_argument("--markdown", type=Path, help="also write the tables as Markdown here")
    args = parser.parse_args(argv)

    started = time.perf_counter()
    pipeline = build_pipeline(
        CAMERAS["640x480"],
        EXTRINSIC,
        DetectorConfig(model=ModelConfig(threads=args.threads)),
    )
    thesis = ThesisResNet18(imagenet_labels(), threads=args.threads)
    extra = {}
    if pipeline.classifier.name == "efficientnet_lite0":
        models = {"input_160": ModelConfig(threads=args.threads, input_size=160)}
        if getattr(pipeline.classifier, "backend", "") == "openvino":
            models["int8"] = ModelConfig(threads=args.threads, precision="int8")
            if cpu_bf16():
                models["bf16"] = ModelConfig(threads=args.threads, precision="bf16")
        extra = {
            name: build_pipeline(CAMERAS["640x480"], EXTRINSIC, DetectorConfig(model=model))
            for name, model in models.items()
        }
    config = pipeline.config
    frames = 10 if args.quick else 40
    results: dict[str, Any] = {
        "command": "python bench/run.py" + (" --quick" if args.quick else ""),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
        f"Python {platform.python_version()}",
        "load_average_at_start": os.getloadavg()[0],
        "threads": args.threads,
        "lcfusion_classifier": describe_classifier(pipeline.classifier),
        "baseline_classifier": "resnet18 (torch eager, random weights, 256x256, 1 crop/pass)",
        "clustering": config.clustering.model_dump(),
        "localisation": bench_localisation(200 if args.quick else 2000, config),
        "real_scans": bench_real_scans(config, stride=50 if args.quick else 1),
        "end_to_end": {
            size: bench_end_to_end(
                frames if size == "640x480" else frames // 2,
                pipeline,
                thesis,
                size,
                budget_s=(10.0 if args.quick else 45.0) * (1.0 if size == "640x480" else 0.6),
            )
            for size in CAMERAS
        },
        "all_objects": bench_all_objects(frames, pipeline, extra, 10.0 if args.quick else 30.0),
    }
    local = results["localisation"]["stages_ms"]
    e2e = results["end_to_end"]["640x480"]
    real = results["real_scans"]
    identical = bool(results["localisation"]["clusters_identical"]) and bool(
        real.get("clusters_identical", True)
    )
    headline = {
        "localisation_ms": {
            "baseline": local["baseline: localisation"]["median"],
            "lcfusion": local["lcfusion: localisation"]["median"],
        },
        "end_to_end_hz": {
            "baseline": 1e3 / e2e["baseline_ms"]["total"]["median"],
            "lcfusion": 1e3 / e2e["lcfusion_ms"]["total"]["median"],
        },
        "all_objects_hz": results["all_objects"]["hz"],
        "clusters_identical": identical,
    }
    if "int8" in extra:
        results["int8"] = int8_accuracy(pipeline.classifier, extra["int8"].classifier)
        headline["int8"] = {
            "all_objects_hz": results["all_objects"]["variants"]["int8"]["hz"],
            "top1_photos": results["int8"]["top1_photos"]["int8"],
            "top1_photos_f32": results["int8"]["top1_photos"]["f32"],
            "agreement_with_f32": results["int8"]["agreement_with_f32"]["top1_agreement"],
        }
    results["first_detection"] = measure_first_detection(runs=1 if args.quick else 3)
    headline["first_detection_s"] = results["first_detection"]["first_detection_s"]
    results["headline"] = headline
    results["ratios"] = {
        "localisation_speedup": headline["localisation_ms"]["baseline"]
        / headline["localisation_ms"]["lcfusion"],
        "dbscan_speedup": local["baseline: DBSCAN (scikit-learn)"]["median"]
        / local[default_dbscan_row(local)]["median"],
        "end_to_end_speedup": headline["end_to_end_hz"]["lcfusion"]
        / headline["end_to_end_hz"]["baseline"],
        "overhead_outside_classify_frac": e2e["lcfusion_overhead_outside_classify_ms"]["median"]
        / e2e["lcfusion_ms"]["classify"]["median"],
    }
    if "lcfusion_overhead_outside_network_ms" in e2e:
        results["ratios"]["overhead_outside_network_frac"] = (
            e2e["lcfusion_overhead_outside_network_ms"]["median"]
            / e2e["lcfusion_ms"]["network (forward pass)"]["median"]
        )
    results["wall_s"] = time.perf_counter() - started
    results["load_average_at_end"] = os.getloadavg()[0]
    print_table(results)
    print("ratios:", json.dumps({k: round(v, 3) for k, v in results["ratios"].items()}))
    print(f"wall time: {results['wall_s']:.1f} s")
    args.output.write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
    if args.markdown is not None:
        args.markdown.write_text(markdown_table(results), encoding="utf-8")
    if args.json:
        print(json.dumps(headline))
    return 0


if __name__ == "__main__":
    sys.exit(main())
