"""Ports: the interfaces between lcfusion's pure core and the outside world.

Each port is a :class:`typing.Protocol`, so an adapter implements it structurally (no
inheritance). Every port has at least two implementations exercised by the tests (a real
adapter and a fake, or two real adapters).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Protocol, TypeVar, runtime_checkable

from lcfusion.core.batch import ResultT, TaskOutcome
from lcfusion.core.frames import FrameRecord, FrameResult, SensorFrame
from lcfusion.core.types import (
    CameraModel,
    Cluster,
    Extrinsic,
    LaserScan,
    Prediction,
    Twist,
    UInt8Image,
)

if TYPE_CHECKING:
    from lcfusion.core.clustering import ClusteringConfig
    from lcfusion.core.tracking import Measurement, Track

__all__ = [
    "Classifier",
    "Clock",
    "DetectionSink",
    "FrameDetector",
    "Localiser",
    "ResultRecorder",
    "RobotBase",
    "SensorSource",
    "Tracker",
    "WorkerPool",
]


@runtime_checkable
class Classifier(Protocol):
    """An image classifier over a named label set.

    ``classify`` takes a batch of RGB crops (uint8, H×W×3, any sizes) and returns one
    :class:`Prediction` (top-k ``(label, probability)`` pairs, best first) per crop, from a
    single forward pass. Preprocessing (resize policy, input size, mean/std) belongs to the
    model, not to the caller.
    """

    @property
    def name(self) -> str:
        """A short model name, e.g. ``"efficientnet_lite0"``."""
        ...

    @property
    def labels(self) -> Sequence[str]:
        """The class names, indexed by output unit."""
        ...

    def classify(self, crops: Sequence[UInt8Image], top_k: int = 5) -> list[Prediction]:
        """Classify every crop in one batch; ``len(result) == len(crops)``."""
        ...


class Localiser(Protocol):
    """Scan → clusters: DBSCAN clusters of a scan's points with their summaries, nearest first.

    :func:`lcfusion.core.clustering.localise` (numpy) and the compiled localiser of
    :mod:`lcfusion.adapters.numba_localise` implement it, with the same results.
    """

    def __call__(
        self,
        scan: LaserScan,
        extrinsic: Extrinsic | None = None,
        camera: CameraModel | None = None,
        config: ClusteringConfig | None = None,
        z_m: float = 0.0,
    ) -> list[Cluster]:
        """The clusters of ``scan`` (pixel spans when ``camera`` is given)."""
        ...


class FrameDetector(Protocol):
    """One sensor frame in, what was found in it out.

    :class:`~lcfusion.app.pipeline.DetectionPipeline` (localise → propose → classify → vote),
    :class:`~lcfusion.app.pipeline.LocalisationDetector` (clusters only), the 2D simulator's
    oracle and the tests' fakes implement it; the bag runner, the missions and the ROS node
    call it.
    """

    def __call__(self, frame: SensorFrame, /) -> FrameResult:
        """Detect in ``frame`` (its scan, and its image when it has one)."""
        ...


@runtime_checkable
class SensorSource(Protocol):
    """Delivers synchronised sensor frames: a bag, a live robot, or the simulator."""

    def read(self) -> SensorFrame | None:
        """The next frame, or ``None`` when the source has ended."""
        ...


@runtime_checkable
class RobotBase(Protocol):
    """Something that executes velocity commands: a real base, the simulator, a fake."""

    def send(self, command: Twist) -> None:
        """Command a body-frame velocity (m/s forward, rad/s CCW) until the next command."""
        ...


@runtime_checkable
class Clock(Protocol):
    """A time source: simulation time or wall time, seconds."""

    def now(self) -> float:
        """Current time, seconds."""
        ...

    def sleep(self, seconds: float) -> None:
        """Let ``seconds`` of this clock's time pass (advances a simulator)."""
        ...


@runtime_checkable
class DetectionSink(Protocol):
    """Receives one :class:`~lcfusion.core.frames.FrameRecord` per processed frame.

    :class:`~lcfusion.adapters.formats.jsonl.JsonlDetectionSink` appends each record as one
    JSON line (flushed per line, so a crash loses nothing written; ``fsync`` on close), and
    :class:`~lcfusion.adapters.ros.sink.RosDetectionSink` publishes it as JSON and RViz
    markers; the tests collect records in a list.
    """

    def write(self, record: FrameRecord) -> None:
        """Store or publish one record; records written before a crash are not lost."""
        ...

    def close(self) -> None:
        """Flush and release resources."""
        ...


class ResultRecorder(Protocol):
    """Records each processed frame with its result and the picture the run drew of it.

    :class:`~lcfusion.adapters.foxglove.McapResultWriter` writes every call as messages of an
    MCAP file for Foxglove (``--mcap``); the tests keep the calls in a list. The bag run and
    the demo call :meth:`write` right after their :class:`DetectionSink` took the record, and
    :meth:`close` where they close their other outputs (also on Ctrl-C or an error).
    """

    def write(self, frame: SensorFrame, record: FrameRecord, picture: UInt8Image | None) -> None:
        """Record one processed frame: its sensor data, the record written for it, and the
        annotated picture (RGB, H×W×3; ``None`` when the run drew none)."""
        ...

    def close(self) -> None:
        """Finish the recording (it must be complete and readable afterwards); idempotent."""
        ...


@runtime_checkable
class Tracker(Protocol):
    """Follows objects across frames: persistent ids, velocities and a vote per track.

    ``update`` takes a frame's stamp (seconds, non-decreasing) and its objects' positions (in
    one fixed frame: odometry/world when known, else the laser's) and returns every live
    track. :class:`~lcfusion.core.tracking.MultiObjectTracker` is the implementation.
    """

    def update(self, stamp_s: float, measurements: Sequence[Measurement], /) -> Sequence[Track]:
        """Advance to ``stamp_s``, match the measurements, return the live tracks."""
        ...


#: A pool's task type (only taken in, hence contravariant).
TaskT_contra = TypeVar("TaskT_contra", contravariant=True)


class WorkerPool(Protocol[TaskT_contra, ResultT]):
    """Runs a batch of independent tasks on its workers, each worker set up once.

    A pool is built with a *setup* (what a worker builds once, e.g. its classifier) and a
    *work* function (one task, given the worker's state). :class:`~lcfusion.app.batch.SerialPool`
    runs the tasks in this process; :class:`~lcfusion.adapters.ray_cluster.RayWorkerPool` on
    Ray actors, locally or on a cluster. A task that raises is run once more and then
    reported in its outcome; the others go on.
    """

    @property
    def workers(self) -> int:
        """How many tasks run at once."""
        ...

    def run(
        self,
        tasks: Sequence[TaskT_contra],
        on_done: Callable[[TaskOutcome[ResultT]], None] | None = None,
    ) -> list[TaskOutcome[ResultT]]:
        """Run every task; one outcome per task, in task order. ``on_done`` is called as each
        task ends (in completion order), for progress."""
        ...

    def close(self) -> None:
        """Stop the workers and release what the pool started (idempotent)."""
        ...
