"""The composition root: builds every part from settings and hands it to the services.

Classifiers, localisers, pipelines (and their rebuild for a new calibration), calibrations,
sources, sinks, robot bases and clocks are constructed here and nowhere else in
``lcfusion.app``: the services (the bag run, the demo, the ROS node, the missions) receive
them, so tests hand them fakes, and a change of default (model, backend, device) happens in
one place. The module holds one concern, composition, in sections per service.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np
import yaml

from lcfusion.adapters.classifiers import BUILTIN_MODELS, load_classifier
from lcfusion.adapters.classifiers.catalog import builtin_spec
from lcfusion.adapters.formats.camera_info import load_camera_info
from lcfusion.adapters.formats.extrinsic import load_extrinsic as read_extrinsic
from lcfusion.adapters.formats.folders import output_folder
from lcfusion.app.config import (
    DetectorConfig,
    ModelConfig,
    RosNodeConfig,
    RosSettings,
    load_node_config,
)
from lcfusion.app.pipeline import DetectionPipeline, LocalisationDetector
from lcfusion.core.batch import ResultT, StateT, TaskOutcome, TaskT
from lcfusion.core.ports import (
    Classifier,
    DetectionSink,
    FrameDetector,
    ResultRecorder,
    WorkerPool,
)
from lcfusion.core.preprocessing import Preprocessing
from lcfusion.core.types import CameraModel, Extrinsic, Pose2D, Transform3D, UInt8Image
from lcfusion.errors import ConfigError

if TYPE_CHECKING:
    # The parts of one service each: imported where they are built, so that importing this
    # module (and ``lcfusion``, whose public ``build_pipeline`` lives here) stays light.
    from lcfusion.adapters.foxglove import McapResultWriter
    from lcfusion.adapters.ros import RosClock, RosDetectionSink, RosRobotBase, RosSensorSource
    from lcfusion.adapters.ros.waiting import WaitPolicy
    from lcfusion.adapters.sim.kinematic2d import Kinematic2DSim
    from lcfusion.adapters.sim.oracle import OracleDetector
    from lcfusion.adapters.sim.scenario import Scenario
    from lcfusion.adapters.sim.world2d_spec import World2DSpec
    from lcfusion.app.bag_batch import BagResult, BagTask
    from lcfusion.app.bag_eval import BagEvalResult
    from lcfusion.app.bag_run import BagRunOptions, BagRunSummary, DetectorFactory, IndexWindow
    from lcfusion.app.demo import DemoOptions, DemoResult
    from lcfusion.app.evaluation import (
        EvalResult,
        EvalSimOptions,
        Preset,
        PresetSettings,
        SceneRecorder,
        SceneScore,
    )
    from lcfusion.app.finetune import FinetuneTools
    from lcfusion.app.ros_node import LivePorts
    from lcfusion.app.tracking import FrameTracker
    from lcfusion.core.clustering import ClusteringConfig
    from lcfusion.core.detection_metrics import MatchConfig
    from lcfusion.core.navigation.trajectory import TrajectorySample
    from lcfusion.core.tracking import TrackerConfig
    from lcfusion.core.tracking_metrics import TrackingAccumulator

__all__ = [
    "DetectorCache",
    "build_classifier",
    "build_oracle_2d",
    "build_pipeline",
    "build_ros_base",
    "build_ros_detect",
    "build_ros_navigate",
    "build_ros_sink",
    "build_ros_source",
    "build_sim_2d",
    "describe_bag",
    "detect_bag",
    "evaluate_bag",
    "evaluate_bag_preset",
    "evaluate_sim",
    "finetune_tools",
    "load_calibration",
    "load_camera",
    "load_extrinsic",
    "model_preprocessing",
    "resolve_ros_extrinsic",
    "run_demo",
    "start_ros_node",
    "start_ros_tracking",
]


def build_classifier(config: ModelConfig | None = None) -> Classifier:
    """The classifier ``config`` names (default: EfficientNet-Lite0, backend auto).

    Raises:
        ClassifierError: unknown model, missing or mismatched weights, unusable backend,
            device or precision (bf16 without OpenVINO or native bf16; int8 without
            OpenVINO or nncf).
        SimulationError: int8's first build needs the simulator, and MuJoCo is unavailable.
    """
    config = config if config is not None else ModelConfig()
    _prepare_model(config)
    return load_classifier(
        config.name,
        device=config.device,
        backend=config.backend,
        precision=config.precision,
        threads=config.threads,
        weights=config.weights,
        preprocessing=model_preprocessing(config),
    )


def build_classifier_in_background(config: ModelConfig | None = None) -> Future[Classifier]:
    """:func:`build_classifier` with the loading on a thread of its own, for start-ups that
    have other work to do meanwhile (the demo starts the simulator).

    OpenVINO and ONNX Runtime read and compile the network outside the GIL, so on a
    multi-core CPU the two overlap. An int8 model's first build (it renders the simulator's
    missions for its calibration crops) happens before this returns, in the caller's thread.
    The future's ``result()`` is the classifier or raises what :func:`build_classifier` raises.
    """
    config = config if config is not None else ModelConfig()
    _prepare_model(config)  # so that the thread's build finds it built
    future: Future[Classifier] = Future()

    def load() -> None:
        try:
            future.set_result(build_classifier(config))
        except BaseException as error:  # handed to the caller by future.result()
            future.set_exception(error)

    threading.Thread(target=load, name="lcfusion-classifier", daemon=True).start()
    return future


def _prepare_model(config: ModelConfig) -> None:
    """Build what the model needs on disk before it can be loaded (int8's quantised copy)."""
    if config.precision == "int8" and config.name in BUILTIN_MODELS:
        from lcfusion.app.int8_model import ensure_int8_model

        ensure_int8_model(config)  # built once, from the f32 export (about a minute)


def finetune_tools(cache: Path | None = None) -> FinetuneTools:
    """EfficientNet-Lite0's frozen feature network and its feature cache (``cache``, default
    ``$LCFUSION_CACHE/features``), for :func:`lcfusion.app.finetune.finetune`.

    Raises:
        ClassifierError: torch, timm or the weights are missing.
    """
    from lcfusion.adapters.classifiers.catalog import cache_dir
    from lcfusion.adapters.classifiers.feature_cache import FeatureCache
    from lcfusion.app.finetune import FinetuneTools
    from lcfusion.errors import ClassifierError

    try:
        from lcfusion.adapters.classifiers.finetune_torch import FEATURE_DIM, Lite0Features
    except ImportError as err:
        raise ClassifierError(
            f"finetune needs torch, timm and onnx (pip install 'lcfusion[torch,onnx]'): {err}"
        ) from err
    features = Lite0Features()
    folder = cache if cache is not None else cache_dir() / "features"
    return FinetuneTools(features, FeatureCache(folder, features.model_key, FEATURE_DIM))


def model_preprocessing(config: ModelConfig) -> Preprocessing | None:
    """The preprocessing ``config.input_size`` asks for, or ``None`` for the model's own.

    The built-in model's policy with the crop side ``input_size`` and the short side before
    the crop scaled in proportion (256/224 → round(input_size · 256 / 224)).

    Raises:
        ConfigError: ``input_size`` with a model that is not built in (an ``.onnx`` file's
            input size is fixed by the file).
    """
    if config.input_size is None:
        return None
    if config.name not in BUILTIN_MODELS:
        raise ConfigError(
            f"model.input_size applies to the built-in models {BUILTIN_MODELS}, "
            f"not to {config.name!r}"
        )
    default = builtin_spec(config.name).preprocessing
    scale = default.resize_size / default.input_size
    return dataclasses.replace(
        default, input_size=config.input_size, resize_size=round(config.input_size * scale)
    )


def load_camera(path: str | Path) -> CameraModel:
    """Read a ROS ``camera_info`` YAML.

    Raises:
        FormatError / CameraModelError: a missing or malformed file (named in the message).
    """
    return load_camera_info(path)


def load_extrinsic(path: str | Path) -> Extrinsic:
    """Read an extrinsic YAML (laser → camera).

    Raises:
        FormatError: a missing or malformed file (named in the message).
    """
    return read_extrinsic(path)


def load_calibration(
    camera_path: str | Path, extrinsic_path: str | Path
) -> tuple[CameraModel, Extrinsic]:
    """Read a ROS ``camera_info`` YAML and an extrinsic YAML.

    Raises:
        FormatError / CameraModelError: a missing or malformed file (named in the message).
    """
    return load_camera(camera_path), load_extrinsic(extrinsic_path)


def build_pipeline(
    camera: CameraModel,
    extrinsic: Extrinsic,
    config: DetectorConfig | None = None,
    classifier: Classifier | None = None,
) -> DetectionPipeline:
    """A :class:`DetectionPipeline` for one rig.

    Args:
        camera: the camera model.
        extrinsic: the laser→camera extrinsic.
        config: the detector settings (default :class:`DetectorConfig`).
        classifier: an already built classifier (shared between pipelines, or a fake in
            tests); built from ``config.model`` when ``None``.
    """
    config = config if config is not None else DetectorConfig()
    if classifier is None:
        classifier = build_classifier(config.model)
    return DetectionPipeline(classifier, camera, extrinsic, config.pipeline)


class DetectorCache:
    """The detector of a rig, rebuilt only when its calibration changes.

    The one path to a pipeline for a new camera (a new ``camera_info``, a TF change): the bag
    run and the ROS node ask :meth:`detector_for` with each frame's camera model and
    extrinsic, and get the same :class:`DetectionPipeline` back until either changes (K,
    distortion, size, distortion model, extrinsic matrix or convention). Every pipeline shares
    one classifier, built from ``config.model`` on the first call (so a run that never sees a
    calibrated image never loads a network), unless ``classifier`` is given.
    """

    def __init__(
        self, config: DetectorConfig | None = None, classifier: Classifier | None = None
    ) -> None:
        self.config = config if config is not None else DetectorConfig()
        self._classifier = classifier
        self._pipeline: DetectionPipeline | None = None
        self._key: tuple[object, ...] | None = None
        self.builds = 0

    def detector_for(self, camera: CameraModel, extrinsic: Extrinsic) -> DetectionPipeline:
        """The pipeline for ``camera`` and ``extrinsic`` (the previous one if they are the same)."""
        key = _calibration_key(camera, extrinsic)
        if self._pipeline is None or key != self._key:
            if self._classifier is None:
                self._classifier = build_classifier(self.config.model)
            self._pipeline = build_pipeline(camera, extrinsic, self.config, self._classifier)
            self._key = key
            self.builds += 1
        return self._pipeline


def _calibration_key(camera: CameraModel, extrinsic: Extrinsic) -> tuple[object, ...]:
    return (
        camera.K.tobytes(),
        camera.distortion.tobytes(),
        camera.distortion_model,
        camera.width_px,
        camera.height_px,
        extrinsic.laser_to_camera.as_matrix().tobytes(),
        extrinsic.convention,
    )


# --- batch work ------------------------------------------------------------------------------


def worker_pool(
    setup: Callable[[], StateT],
    work: Callable[[StateT, TaskT], ResultT],
    workers: int = 1,
    address: str | None = None,
) -> WorkerPool[TaskT, ResultT]:
    """The pool that runs a batch: in this process for one worker and no cluster address,
    else on Ray (:class:`~lcfusion.adapters.ray_cluster.RayWorkerPool`: a local instance for
    the pool, or the cluster at ``address``).

    ``setup`` builds each worker's state once (a classifier); ``work`` runs one task with it.
    Both must be picklable for Ray (module-level functions, or partials of them).

    Raises:
        ConfigError: ``workers`` < 1.
        WorkerError: more than one worker (or an address) without Ray installed, or a
            cluster that cannot be joined.
    """
    if workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    if workers == 1 and address is None:
        from lcfusion.app.batch import SerialPool

        return SerialPool(setup, work)
    from lcfusion.adapters.ray_cluster import RayWorkerPool

    return RayWorkerPool(setup, work, workers, address)


# --- bag runs ---------------------------------------------------------------------------------


def describe_bag(bag_path: str | Path) -> dict[str, object]:
    """What a bag holds (``lcfusion bag-info``): topics, counts, rates, span, topic choice.

    Raises:
        BagError: the bag cannot be read.
    """
    from lcfusion.adapters.rosbag.info import bag_info
    from lcfusion.adapters.rosbag.reader import BagReader

    with BagReader(bag_path) as reader:
        return bag_info(reader)


def _increasing_index() -> Callable[[dict[str, object]], bool]:
    """A record check for a resumed ``detections.jsonl``: an integer ``index`` above the one
    of the line before (a line failing it is damage)."""
    previous = -1

    def check(document: dict[str, object]) -> bool:
        nonlocal previous
        index = document.get("index")
        if not isinstance(index, int) or isinstance(index, bool) or index <= previous:
            return False
        previous = index
        return True

    return check


def _mcap_writer(
    path: Path | None, static_transforms: Sequence[Transform3D] = ()
) -> McapResultWriter | None:
    """The ``--mcap`` results file of a run (Foxglove), or ``None`` without a path.

    Raises:
        FormatError: ``path`` cannot be opened for writing.
    """
    if path is None:
        return None
    from lcfusion.adapters.foxglove import McapResultWriter

    return McapResultWriter(path, static_transforms)


def _with_crops(recorder: ResultRecorder | None, folder: Path | None) -> ResultRecorder | None:
    """``recorder`` and, with ``folder``, the crop harvest (``--save-crops``) beside it."""
    if folder is None:
        return recorder
    from lcfusion.adapters.formats.crop_harvest import CropHarvester
    from lcfusion.app.recorders import combine_recorders

    return combine_recorders(recorder, CropHarvester(folder))


@contextlib.contextmanager
def _closed_on_error(recorder: ResultRecorder | None) -> Iterator[None]:
    """Close ``recorder`` (finishing its file) when building the rest of a run fails."""
    try:
        yield
    except BaseException:
        if recorder is not None:
            recorder.close()
        raise


def detect_bag(
    bag_path: str | Path,
    options: BagRunOptions,
    config: DetectorConfig | None = None,
    classifier: Classifier | None = None,
    detectors: DetectorFactory | None = None,
    localiser: FrameDetector | None = None,
    progress: bool = False,
    recorder: ResultRecorder | None = None,
    window: IndexWindow | None = None,
    save_crops: Path | None = None,
) -> BagRunSummary:
    """Run the detector over a bag (``lcfusion detect-bag``): build the parts, then run them.

    Opens the bag, selects its topics, opens the ``options.mcap_path`` MCAP file (before
    anything else is written, so a bad path costs nothing), records the run in ``run.json``
    (with ``options.resume``: checks that the folder holds a run of this bag with these
    settings, :mod:`lcfusion.app.run_identity`), opens ``detections.jsonl`` and
    ``warnings.jsonl`` in ``options.out_dir`` (appending after the complete records with
    ``options.resume``) and hands them with the bag's frames to
    :func:`lcfusion.app.bag_run.run_bag`.

    Args:
        bag_path: the bag file.
        options: the ``detect-bag`` options.
        config: detector settings for the camera pipeline (default :class:`DetectorConfig`).
        classifier: an already built classifier (a fake in tests) instead of ``config.model``.
        detectors: replaces the :class:`DetectorCache` (camera mode) entirely.
        localiser: replaces the localisation-only detector (runs without a camera).
        progress: show a progress bar on stderr.
        recorder: replaces the MCAP file of ``options.mcap_path`` (a fake in tests).
        window: process only these candidates (:class:`~lcfusion.app.bag_run.IndexWindow`,
            one window of a long bag); ``None`` for the whole bag.
        save_crops: write each detection's chosen crop and sidecar there (``--save-crops``,
            :mod:`lcfusion.adapters.formats.crop_harvest`).

    Raises:
        BagError: an unreadable bag, no LaserScan topic, images without camera_info.
        ConfigError: bad options, an output folder holding a run without ``resume``, or
            with ``resume`` one of another bag or other settings, or records beyond the bag.
        FormatError: the MCAP file cannot be opened for writing; with ``resume``, damage in
            the records before their last line.
    """
    from lcfusion.adapters.formats.jsonl import JsonlDetectionSink, OpenMode, WarningLog
    from lcfusion.adapters.render.video import VideoWriter
    from lcfusion.adapters.rosbag.fingerprint import bag_fingerprint
    from lcfusion.adapters.rosbag.frames import BagFrames
    from lcfusion.adapters.rosbag.info import select_topics
    from lcfusion.adapters.rosbag.reader import BagReader
    from lcfusion.app import bag_run
    from lcfusion.app.run_identity import claim_out_dir, run_settings

    out = Path(options.out_dir)
    with BagReader(bag_path) as reader:
        selection = select_topics(
            reader, options.scan_topic, options.image_topic, options.camera_info_topic
        )
        camera_mode = bag_run.camera_mode(reader, selection, options)
        bag_run.check_out_dir(out, options.resume)
        if recorder is None:
            recorder = _mcap_writer(options.mcap_path)
        recorder = _with_crops(recorder, save_crops)
        with _closed_on_error(recorder):
            settings = run_settings(options, config, window)
            claim_out_dir(
                out, "bag", bag_fingerprint(reader.path).as_dict(), settings, options.resume
            )
            mode: OpenMode = "append" if options.resume else "replace"
            sink = JsonlDetectionSink(
                out / bag_run.DETECTIONS_FILE, mode, check=_increasing_index()
            )
            last = sink.last_kept
            resume_after = -1 if last is None else int(last["index"])
            warnings = WarningLog(out / bag_run.WARNINGS_FILE, mode, through_index=resume_after)
            gate = bag_run.WindowGate(
                window if window is not None else bag_run.IndexWindow(), resume_after
            )
            frames = BagFrames(
                reader,
                selection,
                camera_mode,
                options.sync,
                gate.guard(warnings.warn),
                camera=options.camera,
                extrinsic=options.extrinsic,
                start_s=None if options.start_s is None else reader.start_s + options.start_s,
                end_s=None if options.end_s is None else reader.start_s + options.end_s,
                odometry=options.tracks,
            )
            if detectors is None and camera_mode:
                detectors = DetectorCache(config, classifier).detector_for
            parts = bag_run.BagRunParts(
                frames=frames,
                sink=sink,
                warnings=warnings,
                localiser=(
                    localiser
                    if localiser is not None
                    else LocalisationDetector(options.clustering, options.extrinsic)
                ),
                detectors=detectors,
                video=(
                    None
                    if options.video_fps is None
                    else VideoWriter(out / f"video_{resume_after + 1:06d}.mp4", options.video_fps)
                ),
                recorder=recorder,
                gate=gate,
            )
        return bag_run.run_bag(parts, options, progress)


def _bag_worker_state(model: ModelConfig | None) -> Classifier | None:
    """A bag worker's state: the classifier, built once (``None`` for localisation only)."""
    return None if model is None else build_classifier(model)


def _run_bag_task(classifier: Classifier | None, task: BagTask) -> BagResult:
    """Run one bag of a batch, or one window of it, into its folder (or find it complete,
    with ``--resume``)."""
    from lcfusion.adapters.rosbag.fingerprint import bag_fingerprint
    from lcfusion.app.bag_batch import BagResult, count_lines, is_complete
    from lcfusion.app.bag_run import DETECTIONS_FILE
    from lcfusion.app.run_identity import run_settings, verify_run

    folder = Path(task.options.out_dir)
    skipped = task.options.resume and is_complete(folder)
    status = "complete"
    if skipped:  # a complete folder of another bag or other settings is no reason to skip
        settings = run_settings(task.options, task.config, task.window)
        verify_run(folder, "bag", bag_fingerprint(task.bag).as_dict(), settings)
    else:
        status = detect_bag(
            task.bag, task.options, task.config, classifier=classifier, window=task.window
        ).status
    lines = count_lines(folder / DETECTIONS_FILE)
    return BagResult(str(task.bag), str(folder), status, _scan_count(task), lines, skipped)


def plan_bag_windows(bag: Path, options: BagRunOptions, window_s: float) -> list[IndexWindow]:
    """The windows of about ``window_s`` seconds of ``bag`` (``detect-bag --window``).

    As many windows as ``window_s`` goes into the part of the bag that is read
    (``--start``/``--end``), cut at equal shares of the candidates the bag's index promises:
    its scans, or without ``--no-camera`` the fewer of its scans and images (a pair needs one
    of each). A window holds at least one candidate.

    Raises:
        BagError: the bag cannot be read, or has no LaserScan topic.
        ConfigError: ``window_s`` not a positive number.
    """
    from lcfusion.adapters.rosbag.info import select_topics
    from lcfusion.adapters.rosbag.reader import BagReader
    from lcfusion.app import bag_run
    from lcfusion.app.bag_windows import split_candidates, window_count

    with BagReader(bag) as reader:
        selection = select_topics(
            reader, options.scan_topic, options.image_topic, options.camera_info_topic
        )
        camera = bag_run.camera_mode(reader, selection, options)
        start = reader.start_s + (options.start_s or 0.0)
        end = reader.end_s if options.end_s is None else reader.start_s + options.end_s
        window = (
            None if options.start_s is None else start,
            None if options.end_s is None else end,
        )
        streams = [t for t in (selection.scan, selection.image if camera else None) if t]
        expected = min(reader.count([topic], *window) for topic in streams)
    return split_candidates(expected, window_count(max(0.0, end - start), window_s))


def _merge_bag(task: BagTask, windows: Sequence[IndexWindow]) -> BagResult:
    """Merge a bag's finished windows into its folder (``bag_windows.merge_windows``)."""
    from lcfusion.adapters.rosbag.fingerprint import bag_fingerprint
    from lcfusion.app.bag_batch import BagResult, count_lines
    from lcfusion.app.bag_run import DETECTIONS_FILE
    from lcfusion.app.bag_windows import merge_windows
    from lcfusion.app.run_identity import claim_out_dir, run_settings

    settings = run_settings(task.options, task.config, None)
    claim_out_dir(task.bag_dir, "bag", bag_fingerprint(task.bag).as_dict(), settings, resume=False)
    summary = merge_windows(task.bag_dir, windows)
    lines = count_lines(task.bag_dir / DETECTIONS_FILE)
    return BagResult(str(task.bag), str(task.bag_dir), summary.status, _scan_count(task), lines)


def _scan_count(task: BagTask) -> int:
    """LaserScan messages of the task's scan topic in its bag."""
    from lcfusion.adapters.rosbag.info import select_topics
    from lcfusion.adapters.rosbag.reader import BagReader

    with BagReader(task.bag) as reader:
        scan = select_topics(reader, task.options.scan_topic).scan
        return 0 if scan is None else reader.count([scan])


def detect_bags(
    bags: Sequence[Path],
    options: BagRunOptions,
    config: DetectorConfig | None = None,
    workers: int = 1,
    address: str | None = None,
    progress: bool = False,
    window_s: float | None = None,
) -> tuple[list[BagTask], list[TaskOutcome[BagResult]], float]:
    """Run ``detect-bag`` over many bags (:mod:`lcfusion.app.bag_batch`): one task per bag,
    or with ``window_s`` per window of about that many seconds of a longer bag
    (:func:`plan_bag_windows`, merged when its windows are done), on :func:`worker_pool`
    (``workers`` Ray actors, or this process for one).

    Each bag's output goes into ``options.out_dir / <bag name>`` as a run of that bag alone
    writes it; each worker builds the classifier of ``config`` once. Returns one task per
    bag, their outcomes (in bag order; a bag that failed — a window of it twice — carries
    the error) and the wall time, s.

    Raises:
        ConfigError: a path that names no bag, two bags with one output name, bad options.
        BagError: with ``window_s``, a bag that cannot be read to plan its windows.
        WorkerError: more than one worker without Ray, or a cluster that cannot be joined.
    """
    from tqdm import tqdm

    from lcfusion.app.bag_batch import bag_outcomes, bag_tasks, expand_bags

    config = config if config is not None else DetectorConfig()
    plan = None if window_s is None else functools.partial(plan_bag_windows, window_s=window_s)
    tasks = bag_tasks(expand_bags(bags), options, config, plan)
    start = time.perf_counter()
    setup = functools.partial(_bag_worker_state, None if options.no_camera else config.model)
    pool: WorkerPool[BagTask, BagResult] = worker_pool(setup, _run_bag_task, workers, address)
    with tqdm(total=len(tasks), unit="task", disable=not progress, dynamic_ncols=True) as bar:
        try:
            outcomes = pool.run(tasks, on_done=lambda _outcome: bar.update(1))
        finally:
            pool.close()
    per_bag, bag_results = bag_outcomes(tasks, outcomes, _merge_bag)
    return per_bag, bag_results, time.perf_counter() - start


def evaluate_bag(
    bag_path: str | Path,
    labels_topic: str | None,
    scan_topic: str | None = None,
    clustering: ClusteringConfig | None = None,
    radius_m: float | None = None,
    engine: str | None = None,
    tracking: TrackerConfig | None = None,
) -> BagEvalResult:
    """Score the laser localisation on a bag against its labelled positions.

    Opens the bag, checks its topics (:func:`lcfusion.adapters.rosbag.labels.select_eval_topics`:
    with ``labels_topic``, that PoseArray topic and ``scan_topic`` or the bag's only LaserScan
    topic, paired by order; without, ``scan_topic`` or every LaserScan topic) and hands the
    samples and the localiser to :func:`lcfusion.app.bag_eval.run_bag_eval`.

    Args:
        bag_path: the bag file.
        labels_topic: the ``geometry_msgs/PoseArray`` topic of labelled positions (laser
            frame), or ``None`` for a bag without labels (recall ``None``).
        scan_topic: the LaserScan topic to evaluate (default: see above).
        clustering: the clustering settings (default :class:`ClusteringConfig`).
        radius_m: the match radius, metres (default
            :data:`lcfusion.core.position_recall.DEFAULT_RADIUS_M`, 0.15 m).
        engine: the localisation engine (``"auto"``, ``"numpy"``, ``"numba"``), replacing
            ``clustering.engine`` when given.
        tracking: also track the clusters with these settings (laser frame) and score the
            tracks against the labels, or ``None``.

    Raises:
        BagError: a missing or unreadable bag, a named topic that is not in it (the message
            lists the topics present) or has the wrong message type, no LaserScan topic,
            several LaserScan topics with labels but no ``scan_topic``, label and scan
            counts that differ.
        ConfigError: ``tracking`` with several LaserScan topics (tracks follow one laser).
        ClusteringError: an unknown engine, or ``"numba"`` without numba installed.
        EvaluationError: a radius that is not a positive finite distance.
    """
    from lcfusion.adapters.rosbag.labels import eval_samples, select_eval_topics
    from lcfusion.adapters.rosbag.reader import BagReader
    from lcfusion.app.bag_eval import run_bag_eval
    from lcfusion.app.localisation import localiser_for
    from lcfusion.core.clustering import ClusteringConfig
    from lcfusion.core.position_recall import DEFAULT_RADIUS_M

    config = clustering if clustering is not None else ClusteringConfig()
    localiser = localiser_for(engine if engine is not None else config.engine)
    if engine is not None:
        config = config.model_copy(update={"engine": engine})
    with BagReader(bag_path) as reader:
        topics = select_eval_topics(reader, labels_topic, scan_topic)
        tracker = None
        if tracking is not None:
            if len(topics.scan_topics) > 1:
                msg = (
                    f"--tracks follows one laser, but {reader.path} has the LaserScan topics "
                    f"{list(topics.scan_topics)}: pass --scan-topic"
                )
                raise ConfigError(msg)
            from lcfusion.core.tracking import MultiObjectTracker

            tracker = MultiObjectTracker(tracking, frame="laser")
        return run_bag_eval(
            eval_samples(reader, topics),
            localiser,
            config,
            topics.scan_topics,
            topics.labels_topic,
            DEFAULT_RADIUS_M if radius_m is None else radius_m,
            tracker,
        )


# --- 2D simulation ----------------------------------------------------------------------------


def world_2d_spec(path: Path | None = None) -> World2DSpec:
    """The 2D world of a YAML file, or the default one (the thesis' proof-of-concept room).

    Raises:
        ConfigError: the file cannot be read or is not a valid world.
    """
    from lcfusion.adapters.sim.world2d_spec import World2DSpec, load_world_spec

    return load_world_spec(path) if path is not None else World2DSpec()


def build_sim_2d(spec: World2DSpec | None = None) -> Kinematic2DSim:
    """The 2D kinematic simulator of ``spec`` (default: the thesis' proof-of-concept room).

    The robot is ``spec``'s disc at its start pose, with the default laser (range-noise seed
    0, so a run is deterministic).
    """
    from lcfusion.adapters.sim.kinematic2d import Kinematic2DSim, LaserSpec
    from lcfusion.adapters.sim.world2d_spec import World2DSpec

    spec = spec if spec is not None else World2DSpec()
    return Kinematic2DSim(
        spec.build(),
        start=spec.start_pose(),
        robot_radius_m=spec.robot_radius_m,
        laser=LaserSpec(),
        seed=0,
    )


def build_oracle_2d(sim: Kinematic2DSim) -> OracleDetector:
    """The perfect detector of ``sim``'s labelled objects (navigate-2d's FrameDetector)."""
    from lcfusion.adapters.sim.oracle import OracleDetector

    return OracleDetector(sim)


# --- the simulated demo -----------------------------------------------------------------------


def _sensor_mounts(scenario: Scenario, extrinsic: Extrinsic) -> list[Transform3D]:
    """The laser → base_link and camera_optical → base_link edges of the simulated robot."""
    laser = scenario.laser
    laser_to_base = Transform3D(
        np.eye(3), np.array([laser.x_m, 0.0, laser.height_m]), "laser", "base_link"
    )
    return [laser_to_base, laser_to_base.compose(extrinsic.laser_to_camera.inverse())]


def _write_bag_sidecar(bag: Path, scenario: Scenario, config: DetectorConfig) -> None:
    """Write ``<bag>.detector.yaml``: the demo's detector settings, for ``detect-bag``."""
    data = config.model_dump(mode="json", exclude_none=True)
    header = (
        f"# Detector settings of the simulated run of scenario {scenario.name!r}:\n"
        "# (the lcfusion.app.config.DetectorConfig schema)\n"
    )
    path = bag.with_name(bag.name + ".detector.yaml")
    path.write_text(header + yaml.safe_dump(data, sort_keys=False))


def _demo_sink(path: Path, resume: bool) -> DetectionSink:
    """``detections.jsonl`` of a demo: new, or resumed (its kept records checked, see
    :class:`lcfusion.app.demo.resume.ReproducingSink`).

    Raises:
        FormatError: the file cannot be written, or (resume) a line before the last is
            damaged (named).
    """
    from lcfusion.adapters.formats.jsonl import JsonlDetectionSink, read_json_lines
    from lcfusion.app.demo.resume import ReproducingSink, is_record

    if not resume:
        return JsonlDetectionSink(path)
    sink = JsonlDetectionSink(path, "append", check=is_record)
    return ReproducingSink(list(read_json_lines(path)), sink)


def _demo_tracking(scenario: Scenario, config: DetectorConfig) -> FrameTracker:
    """The demo's tracker: odometry frame, the laser ``scenario.laser.x_m`` ahead of the base."""
    from lcfusion.app.tracking import FrameTracker
    from lcfusion.core.tracking import MultiObjectTracker

    return FrameTracker(
        lambda name: MultiObjectTracker(config.tracking, frame=name),
        mount=Pose2D(scenario.laser.x_m, 0.0, 0.0),
        in_world=True,
    )


def run_demo(
    options: DemoOptions,
    classifier: Classifier | None = None,
    on_frame: Callable[[UInt8Image], None] | None = None,
    save_crops: Path | None = None,
) -> DemoResult:
    """Run a scenario's mission in the simulator, score it and write its report.

    Builds the parts — the scenario, :class:`MujocoSimulator` (sensor source, robot base and
    clock at once), the pipeline with the real classifier (or ``classifier``), and the
    recorders (the MCAP file of ``options.mcap_path`` first, so that a bad path costs nothing,
    ``detections.jsonl``, ``camera.mp4``, the bag of ``options.bag_path`` with its
    ``.detector.yaml`` sidecar) — then runs :func:`lcfusion.app.demo.run_scenario`, scores the
    run (:func:`lcfusion.app.demo.score_run`) and writes the report
    (:func:`lcfusion.app.demo.write_report`) when ``options.out_dir`` is set.

    Args:
        options: scenario, output folder, limits, recording.
        classifier: the classifier to use (default: ``options.model``).
        on_frame: called with every annotated camera frame (a live view).
        save_crops: write each detection's chosen crop and sidecar there (``--save-crops``,
            :mod:`lcfusion.adapters.formats.crop_harvest`).

    Raises:
        ScenarioError: the scenario is invalid.
        SimulationError: MuJoCo or its renderer is unavailable.
        ClassifierError: the classifier cannot be built.
        ConfigError: ``options.seconds`` is not positive.
        FormatError: the MCAP file cannot be opened for writing, or the output folder cannot
            be created.
    """
    from lcfusion.adapters.render.video import VideoWriter
    from lcfusion.adapters.rosbag.recorder import FrameBagRecorder
    from lcfusion.adapters.sim.scenario import load_scenario
    from lcfusion.adapters.sim.simulator import MujocoSimulator
    from lcfusion.app.demo import (
        DemoParts,
        DemoResult,
        detector_config_for,
        mission_config_for,
        report_json,
        run_scenario,
        score_run,
        write_report,
    )
    from lcfusion.app.demo.resume import ReproducingSink, demo_settings, scenario_identity
    from lcfusion.app.run_identity import claim_out_dir

    wall_start = time.perf_counter()
    scenario = load_scenario(options.scenario)
    if options.controller is not None:
        mission = scenario.mission.model_copy(update={"controller": options.controller})
        scenario = scenario.model_copy(update={"mission": mission})
    if options.seconds is not None and not options.seconds > 0.0:
        raise ConfigError(f"--seconds must be positive, got {options.seconds}")
    mission_config = mission_config_for(scenario, options.seconds)
    detector_config = detector_config_for(scenario, options.model)
    pending = (
        build_classifier_in_background(
            detector_config.model.model_copy(update={"threads": options.threads})
        )
        if classifier is None
        else None
    )
    out = options.out_dir
    with MujocoSimulator(scenario, duration_s=mission_config.timeout_s + 1.0) as sim:
        if pending is not None:
            classifier = pending.result()
        camera = sim.camera_model
        pipeline = build_pipeline(camera, sim.extrinsic, detector_config, classifier)
        mounts = _sensor_mounts(scenario, sim.extrinsic)
        recorder = _with_crops(_mcap_writer(options.mcap_path, mounts), save_crops)
        with _closed_on_error(recorder):
            if out is not None:
                output_folder(out)
                settings = demo_settings(
                    options.seconds,
                    options.parallel,
                    options.video,
                    options.tracks,
                    detector_config,
                )
                identity = scenario_identity(options.scenario, scenario)
                claim_out_dir(out, "scenario", identity, settings, options.resume)
            parts = DemoParts(
                scenario=scenario,
                sim=sim,
                pipeline=pipeline,
                sink=None if out is None else _demo_sink(out / "detections.jsonl", options.resume),
                video=(
                    VideoWriter(
                        out / "camera.mp4",
                        scenario.camera.rate_hz,
                        (camera.width_px, camera.height_px),
                    )
                    if out is not None and options.video
                    else None
                ),
                bag=(
                    None
                    if options.bag_path is None
                    else FrameBagRecorder(options.bag_path, mounts, format=options.bag_format)
                ),
                out_dir=out,
                recorder=recorder,
                tracking=_demo_tracking(scenario, detector_config) if options.tracks else None,
            )
        run = run_scenario(parts, mission_config, options.parallel, options.progress, on_frame)
    if isinstance(parts.sink, ReproducingSink):
        parts.sink.verify_complete()
    if options.bag_path is not None:
        _write_bag_sidecar(options.bag_path, scenario, detector_config)
    score = score_run(scenario, run)
    result = DemoResult(
        report_json(run.mission, time.perf_counter() - wall_start), run, score, list(run.files)
    )
    if out is not None:
        result.report["wall_seconds"] = time.perf_counter() - wall_start
        result.files += write_report(out, scenario, result, options.video)
    return result


# --- the live ROS node ------------------------------------------------------------------------


def start_ros_node(
    name: str, params_path: str | Path | None, argv: Sequence[str] | None = None
) -> RosNodeConfig:
    """Register with the ROS master as ``name`` and load the settings: the defaults, the YAML
    file at ``params_path`` (if any), then the node's private ``~`` parameters.

    Raises:
        RosError: rospy missing or no master reachable.
        ConfigError: invalid settings.
    """
    from lcfusion.adapters.ros import init_node, read_private_params

    init_node(name, argv)
    return load_node_config(params_path, read_private_params())


def _wait_policy(settings: RosSettings) -> WaitPolicy:
    """How the node waits for its first camera_info and TF transform."""
    from lcfusion.adapters.ros.waiting import WaitPolicy

    return WaitPolicy(timeout_s=settings.wait_timeout_s, warn_every_s=settings.wait_warn_s)


def build_ros_source(
    settings: RosSettings,
    mode: Literal["pairs", "scans"],
    odom_timeout_s: float | None = None,
) -> RosSensorSource:
    """The live source over ``settings.topics`` (``init_node`` first; modes: see the class)."""
    from lcfusion.adapters.ros import RosSensorSource

    topics = settings.topics
    return RosSensorSource(
        topics.scan,
        topics.odom,
        topics.image,
        topics.camera_info,
        compressed=settings.compressed(),
        sync=settings.sync_config(),
        mode=mode,
        odom_timeout_s=odom_timeout_s,
        frame_timeout_s=settings.frame_timeout_s,
        wait=_wait_policy(settings),
    )


def build_ros_sink(settings: RosSettings, laser_frame: str) -> RosDetectionSink:
    """The live sink; markers in ``settings.laser_frame``, else in the scans' ``laser_frame``."""
    from lcfusion.adapters.ros import RosDetectionSink

    topics = settings.topics
    return RosDetectionSink(
        topics.detections,
        topics.markers,
        topics.annotated_image,
        settings.laser_frame or laser_frame,
    )


def build_ros_base(settings: RosSettings) -> RosRobotBase:
    """The robot base publishing on ``settings.topics.cmd_vel`` (``init_node`` first)."""
    from lcfusion.adapters.ros import RosRobotBase

    return RosRobotBase(settings.topics.cmd_vel, settings.command_timeout_s)


def resolve_ros_extrinsic(
    settings: RosSettings, laser_frame: str, camera_frame: str, stopped: Callable[[], bool]
) -> Extrinsic | None:
    """The extrinsic from ``settings.extrinsic_yaml`` when set, else from TF (``None``: the
    wait for it ended by ``stopped()``).

    ``settings.laser_frame`` / ``settings.camera_frame`` override the frame names taken from
    the messages (``laser_frame`` from the scan header, ``camera_frame`` from camera_info).
    TF is waited for as ``settings.wait_timeout_s`` / ``wait_warn_s`` say.

    Raises:
        FormatError: the YAML file is missing or malformed.
        RosError: the TF transform is not available within ``settings.wait_timeout_s`` (set).
    """
    from lcfusion.adapters.ros import lookup_extrinsic

    if settings.extrinsic_yaml:
        return load_extrinsic(settings.extrinsic_yaml)
    return lookup_extrinsic(
        settings.laser_frame or laser_frame,
        settings.camera_frame or camera_frame,
        _wait_policy(settings),
        stopped,
    )


def start_ros_tracking(
    config: RosNodeConfig, laser_frame: str, stopped: Callable[[], bool]
) -> FrameTracker:
    """The live node's tracker (``detector.tracking`` settings): in the odometry frame when the
    frames carry odometry, the laser's mount on ``ros.base_frame`` looked up in TF (the tree
    is there by now, as the extrinsic was found in it: half a second's wait; without the
    mount the laser is taken to be at the base's origin)."""
    from lcfusion.adapters.ros import lookup_mount
    from lcfusion.adapters.ros.waiting import WaitPolicy
    from lcfusion.app.tracking import FrameTracker
    from lcfusion.core.tracking import MultiObjectTracker

    settings = config.ros
    laser = settings.laser_frame or laser_frame
    mount = lookup_mount(settings.base_frame, laser, WaitPolicy(timeout_s=0.5), stopped)
    return FrameTracker(
        lambda name: MultiObjectTracker(config.detector.tracking, frame=name), mount=mount
    )


def _live_ports(
    config: RosNodeConfig, source: RosSensorSource, classifier: Classifier | None
) -> LivePorts:
    from lcfusion.app.ros_node import LivePorts

    return LivePorts(
        source=source,
        detectors=DetectorCache(config.detector, classifier),
        open_sink=functools.partial(build_ros_sink, config.ros),
        resolve_extrinsic=functools.partial(resolve_ros_extrinsic, config.ros),
        start_tracking=(
            functools.partial(start_ros_tracking, config) if config.ros.tracks else None
        ),
    )


def build_ros_detect(config: RosNodeConfig, classifier: Classifier | None = None) -> LivePorts:
    """The ports of ``ros detect``: a pairs-mode source, the detector cache (``classifier``
    replaces ``config.detector.model``), the sink and the extrinsic (``init_node`` first)."""
    return _live_ports(config, build_ros_source(config.ros, "pairs"), classifier)


def build_ros_navigate(
    config: RosNodeConfig, classifier: Classifier | None = None
) -> tuple[LivePorts, RosRobotBase, RosClock]:
    """The ports of ``ros navigate``: a scans-mode source (odometry older than the watchdog's
    ``odom_timeout_s`` counts as missing), the detector cache, sink and extrinsic, the robot
    base and the ROS clock (``init_node`` first)."""
    from lcfusion.adapters.ros import RosClock

    watchdog = config.navigation.controller.watchdog
    source = build_ros_source(
        config.ros, "scans", watchdog.odom_timeout_s if watchdog.enabled else None
    )
    try:
        base = build_ros_base(config.ros)
    except BaseException:
        source.close()  # no subscriptions left behind when the base cannot be advertised
        raise
    return _live_ports(config, source, classifier), base, RosClock()


# --- evaluation against ground truth ----------------------------------------------------------


def _preset_configs(options: EvalSimOptions) -> list[tuple[str, DetectorConfig]]:
    """(name, settings) of every preset of ``options``; ``--model`` fills unnamed models."""
    from lcfusion.app.config import load_detector_config
    from lcfusion.app.evaluation import PRESETS

    named: list[tuple[str, DetectorConfig, bool]] = [
        (name, PRESETS[name], False) for name in options.presets
    ]
    for path in options.configs:
        config = load_detector_config(path)
        named.append((Path(path).stem, config, "model" in config.model_fields_set))
    model = options.model
    return [
        (
            name,
            config
            if model is None or names_model
            else config.model_copy(
                update={"model": config.model.model_copy(update={"name": model})}
            ),
        )
        for name, config, names_model in named
    ]


def _eval_scenes(
    options: EvalSimOptions,
) -> tuple[list[tuple[str, str, Scenario, tuple[Pose2D, ...]]], str]:
    """The scenes to evaluate (name, kind, scenario, robot poses) and the catalogue used."""
    from lcfusion.adapters.sim import scene_generator
    from lcfusion.adapters.sim.scenario import load_scenario

    folder = (
        options.objects
        if options.objects is not None
        else (scene_generator.default_catalogue_folder())
    )
    if folder is None:
        catalogue = scene_generator.fallback_catalogue()
        described = "scikit-image's coffee photo (no photo folder found)"
    else:
        catalogue = scene_generator.load_photo_catalogue(folder)
        described = f"{len(catalogue)} photos in {folder}"
    if options.walkers < 0:
        raise ConfigError(f"--walkers must be 0 or more, got {options.walkers}")
    plans: list[tuple[str, str, Scenario, tuple[Pose2D, ...]]] = []
    for index in range(options.n_generated):
        walkers = (options.walkers, options.walkers)
        config = scene_generator.SceneConfig(walkers=walkers)
        scene = scene_generator.generate_scene(index, options.seed, catalogue, config)
        scenario = scene.scenario
        period = 1.0 / scenario.camera.rate_hz
        if scene.mode == "static":
            poses = tuple(p for p in scene.poses for _ in range(scene.frames_per_pose))
        else:
            poses = scene_generator.drive_path(scene.poses[0], scene.drive, period)
        plans.append((scenario.name, scene.mode, scenario, poses))
    taken = {name for name, *_ in plans}
    for name in options.scenarios:
        scenario = load_scenario(name, goal_optional=True)
        unique, copy = scenario.name, 2
        while unique in taken:  # each scene's files and objects stay apart
            unique, copy = f"{scenario.name}_{copy}", copy + 1
        taken.add(unique)
        if unique != scenario.name:
            scenario = scenario.model_copy(update={"name": unique})
        plans.append((unique, *_scenario_path(scenario)))
    return plans, described


def _scenario_path(scenario: Scenario) -> tuple[str, Scenario, tuple[Pose2D, ...]]:
    """A scenario's evaluation path: its mission driven without stops, or its start held.

    With a goal, the robot drives the mission with the potential-field controller and no
    detector (so it never stops and every preset sees the same frames) and the poses are taken
    once per camera period; without one it stays at its start for one second of frames.
    """
    from lcfusion.adapters.sim.simulator import MujocoSimulator
    from lcfusion.app.demo import mission_config_for
    from lcfusion.app.mission import run_mission

    start = scenario.robot.start
    period = 1.0 / scenario.camera.rate_hz
    if not scenario.goal_given:
        held = Pose2D(start.x_m, start.y_m, start.theta_rad)
        return "held", scenario, (held,) * max(1, round(1.0 / period))
    config = mission_config_for(scenario)
    poses: list[Pose2D] = []
    next_t = 0.0

    def sample(step: TrajectorySample) -> None:
        nonlocal next_t
        if step.t_s >= next_t - 1e-9:
            poses.append(Pose2D(step.x_m, step.y_m, step.theta_rad))
            next_t += period

    with MujocoSimulator(scenario, render=False, duration_s=config.timeout_s + 1.0) as sim:
        run_mission(sim, sim, sim, config, detector=None, on_step=sample)
    return "mission", scenario, tuple(poses)


def evaluate_sim(
    options: EvalSimOptions,
    classifier: Classifier | None = None,
    progress: Callable[[str, int, int], None] | None = None,
    save_crops: Path | None = None,
) -> EvalResult:
    """Run ``lcfusion eval sim``: scenes, presets, scoring and the report.

    With ``save_crops`` (``--save-crops``, needs ``options.out_dir``) every preset's chosen
    crops go to ``save_crops/<scene>/<preset>/`` (:mod:`lcfusion.adapters.formats.crop_harvest`).

    Builds the scene plans (generated, then the scenario files) and writes each scene's
    ``scenario.yaml``, then evaluates every scene as one task on ``options.workers`` workers
    (:func:`worker_pool`: this process for one, Ray workers for more or with
    ``options.ray_address``). Each worker builds one classifier per distinct model once (or
    uses ``classifier`` for every preset: with Ray it is pickled to every worker), and for
    each of its scenes one fresh pipeline per preset and the scene files
    (``scenes/<name>/ground_truth.jsonl``, ``detections_<preset>.jsonl``, with ``mcap`` the
    ``.mcap`` files). :func:`lcfusion.app.evaluation.run_scene_tasks` merges the scenes in
    order, so the figures do not depend on the workers; the report
    (:func:`lcfusion.app.eval_report.write_eval_report`) goes into ``options.out_dir``.
    ``progress`` is called with (scene name, scenes done, scenes in all) as each scene ends.

    Raises:
        ConfigError: a settings file is invalid, or the options are.
        ScenarioError: a scenario file or the photo catalogue is invalid.
        SimulationError: MuJoCo or its renderer is unavailable.
        ClassifierError: a classifier cannot be built.
        WorkerError: more than one worker without Ray, or a Ray cluster that cannot be joined.
        EvaluationError: a scene failed (after its retry); the others' files are written.
        FormatError: the output folder cannot be created (``--out`` names a file).
    """
    from lcfusion.adapters.formats.eval_files import clear_previous_evaluation
    from lcfusion.adapters.sim.scene_generator import dump_scenario
    from lcfusion.adapters.sim.simulator import import_mujoco
    from lcfusion.app.eval_report import write_eval_report
    from lcfusion.app.evaluation import PresetSettings, run_scene_tasks
    from lcfusion.core.detection_metrics import MatchConfig

    if options.n_generated < 0:
        raise ConfigError(f"--scenes must be >= 0, got {options.n_generated}")
    if options.gallery_size < 0:
        raise ConfigError(f"--gallery must be >= 0, got {options.gallery_size}")
    if options.mcap and options.out_dir is None:
        raise ConfigError("--mcap needs an output folder (--out)")
    if save_crops is not None and options.out_dir is None:
        raise ConfigError("--save-crops needs an output folder (--out)")
    if options.workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {options.workers}")
    presets = tuple(PresetSettings(name, config) for name, config in _preset_configs(options))
    plans, catalogue = _eval_scenes(options)
    if not plans:
        raise ConfigError("nothing to evaluate: --scenes 0 and no --scenario")
    import_mujoco()  # without MuJoCo, fail before a previous evaluation in --out is cleared
    out = options.out_dir
    scenes_dir = None if out is None else out / "scenes"
    match = MatchConfig()
    pool = worker_pool(  # without Ray (or its cluster), fail before --out is cleared too
        functools.partial(_eval_worker_presets, presets, classifier),
        functools.partial(
            _eval_scene, scenes_dir, options.mcap, match, options.gallery_size, crops=save_crops
        ),
        options.workers,
        options.ray_address,
    )
    try:
        if out is not None:
            clear_previous_evaluation(output_folder(out))
        if scenes_dir is not None:
            for name, _kind, scenario, _poses in plans:
                output_folder(scenes_dir / name)
                (scenes_dir / name / "scenario.yaml").write_text(
                    dump_scenario(scenario), encoding="utf-8"
                )
        tasks = {plan[0]: plan for plan in plans}
        result = run_scene_tasks(tasks, pool, presets, match, options.gallery_size, progress)
    finally:
        pool.close()
    if out is not None:
        write_eval_report(out, result, match, options.command(), catalogue)
    return result


def _eval_worker_presets(
    presets: tuple[PresetSettings, ...], classifier: Classifier | None
) -> tuple[Preset, ...]:
    """An evaluation worker's state: its presets, one classifier per distinct model built once
    (or ``classifier`` for all), each preset building a fresh pipeline per scene."""
    from lcfusion.app.evaluation import Preset

    classifiers: dict[ModelConfig, Classifier] = {}
    for preset in presets:
        model = preset.config.model
        if model not in classifiers:
            classifiers[model] = classifier if classifier is not None else build_classifier(model)
    return tuple(
        Preset(
            preset.name,
            preset.config,
            functools.partial(
                build_pipeline, config=preset.config, classifier=classifiers[preset.config.model]
            ),
        )
        for preset in presets
    )


def _eval_scene(
    scenes_dir: Path | None,
    mcap: bool,
    match: MatchConfig,
    gallery_size: int,
    presets: tuple[Preset, ...],
    plan: tuple[str, str, Scenario, tuple[Pose2D, ...]],
    crops: Path | None = None,
) -> SceneScore:
    """One evaluation task: the scene of ``plan`` rendered, scored by every preset and, with
    ``scenes_dir``, written into ``scenes_dir/<scene>/`` (with ``mcap``, the ``.mcap`` too)."""
    from lcfusion.adapters.sim.truth_frames import truth_frames
    from lcfusion.app.evaluation import SceneFrames, score_scene

    name, kind, scenario, poses = plan
    recorder_for = None
    if scenes_dir is not None:
        recorder_for = functools.partial(_eval_scene_files, scenes_dir, mcap, crops=crops)
    room = scenario.room
    scene = SceneFrames(
        name,
        kind,
        truth_frames(scenario, poses),
        laser_x_m=scenario.laser.x_m,
        room_m=(room.x_min_m, room.x_max_m, room.y_min_m, room.y_max_m),
    )
    return score_scene(
        scene, presets, match, recorder_for, gallery_size, tracking=_mot_accumulator()
    )


def _mot_accumulator() -> Callable[[], TrackingAccumulator] | None:
    """What counts an evaluation's tracks (``motmetrics``), or ``None`` where it is not
    installed (the tracking figures are then ``null``, and ``eval sim`` says why)."""
    import importlib.util

    if importlib.util.find_spec("motmetrics") is None:
        return None
    from lcfusion.adapters.mot import MotAccumulator

    return MotAccumulator


def _eval_scene_files(
    scenes_dir: Path, mcap: bool, name: str, crops: Path | None = None
) -> SceneRecorder:
    """The files of the scene ``name``: its JSON Lines, with ``mcap`` one MCAP per preset,
    with ``crops`` each preset's harvested crops in ``crops/<name>/<preset>/``."""
    from lcfusion.adapters.formats.eval_files import SceneFiles

    folder = scenes_dir / name
    if not mcap and crops is None:
        return SceneFiles(folder, None)
    return SceneFiles(
        folder,
        functools.partial(
            _eval_recorder, folder if mcap else None, None if crops is None else crops / name
        ),
    )


def _eval_recorder(mcap_folder: Path | None, crops: Path | None, preset: str) -> ResultRecorder:
    """A preset's recordings of a scene: its MCAP in ``mcap_folder`` and its crops in
    ``crops/<preset>/``, each where given (at least one is)."""
    recorder = _with_crops(
        None if mcap_folder is None else _eval_mcap(mcap_folder, preset),
        None if crops is None else crops / preset,
    )
    assert recorder is not None  # one of the two is given
    return recorder


def _eval_mcap(folder: Path, preset: str) -> ResultRecorder:
    """A preset's ``detections_<preset>.mcap`` in a scene's folder."""
    from lcfusion.adapters.foxglove import McapResultWriter

    return McapResultWriter(folder / f"detections_{preset}.mcap")


def evaluate_bag_preset(
    bag_path: str | Path,
    labels_topic: str | None,
    scan_topic: str | None = None,
    preset: str = "lcfusion",
    config_path: str | Path | None = None,
    radius_m: float = 0.15,
    tracks: bool = False,
) -> BagEvalResult:
    """Run ``lcfusion eval bag`` with a preset's clustering (or a settings file's); with
    ``tracks``, its tracker settings too (the ``tracking:`` section).

    Raises:
        ConfigError: an unknown preset or an invalid settings file.
        BagError: see :func:`evaluate_bag`.
    """
    from lcfusion.app.config import load_detector_config
    from lcfusion.app.evaluation import PRESETS

    if config_path is not None:
        config = load_detector_config(config_path)
    elif preset in PRESETS:
        config = PRESETS[preset]
    else:
        raise ConfigError(f"unknown preset {preset!r}; choose one of {sorted(PRESETS)}")
    clustering = config.pipeline.clustering
    return evaluate_bag(
        bag_path,
        labels_topic,
        scan_topic,
        clustering,
        radius_m,
        engine=clustering.engine,
        tracking=config.tracking if tracks else None,
    )
