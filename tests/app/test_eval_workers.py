"""Scenes as independent tasks: merged per-scene scores equal one serial pass, in any order."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Generic

import numpy as np
import pytest
from tests.app.test_evaluation import (
    BOX,
    MemoryRecorder,
    ScriptedDetector,
    on_object,
    preset,
    scene,
    sensor_frame,
    truth_object,
)
from tests.core.test_detection_metrics import PERIOD_S, detection, obj, perfect, result

from lcfusion.app.batch import SerialPool
from lcfusion.app.bootstrap import evaluate_sim
from lcfusion.app.config import DetectorConfig
from lcfusion.app.evaluation import (
    EvalResult,
    EvalSimOptions,
    Preset,
    SceneFrames,
    SceneScore,
    run_evaluation,
    run_scene_tasks,
    score_scene,
)
from lcfusion.core.batch import ResultT, StateT, TaskOutcome, TaskT
from lcfusion.core.detection_metrics import DetectionMetrics, DetectionScorer, MatchConfig
from lcfusion.core.frames import FrameResult, SensorFrame
from lcfusion.core.ground_truth import NO_LABEL, FrameTruth, TruthFrame
from lcfusion.core.types import CameraModel, Extrinsic
from lcfusion.errors import ConfigError, EvaluationError

#: One scored frame: what the scorer is given.
Scored = tuple[FrameTruth, FrameResult, float]

SHIFTED = (130, 60, 190, 200)


def figures(metrics: DetectionMetrics) -> dict[str, object]:
    """Every figure of ``metrics`` as plain values (the confusion matrix as lists)."""
    return {
        **metrics.headline(),
        "per_class": metrics.per_class,
        "confusion": (
            metrics.confusion.truth,
            metrics.confusion.predicted,
            metrics.confusion.counts.tolist(),
        ),
    }


def scored_scene(name: str, frames: int, offset: int) -> list[Scored]:
    """A scene whose frames hold every case: right and wrong labels (so label changes),
    misses, a false alarm on a wall, one on a distractor, an object that does not count,
    boxes of several overlaps and changing timings."""
    carton = obj("a", "carton", 2.0, 0.0)
    mug = obj("b", "coffee mug", 3.0, 1.0, box=(300, 120, 360, 240))
    hidden = obj("c", "carton", 4.0, -1.0, visible=0.1)
    distractor = obj("d", NO_LABEL, 1.5, -1.5)
    scored = []
    for i in range(frames):
        k = i + offset
        truth = FrameTruth(i * PERIOD_S, (carton, mug, hidden, distractor), scene=name)
        found = [perfect(carton, label="carton" if k % 3 else "crate")]
        if k % 2:
            found.append(perfect(mug))
        if k % 4 == 1:
            found.append(detection("wall", 1.0, 2.5, (0, 0, 40, 40)))
        if k % 5 == 2:
            found.append(perfect(distractor, label="carton"))
            found.append(perfect(hidden))
        if k % 3 == 2:
            found[0] = detection("carton", 1.75, 0.0, (110 + 7 * k, 100, 210 + 7 * k, 300))
        scored.append((truth, result(found, total_ms=5.0 + 1.3 * k), PERIOD_S * (1 + k % 2)))
    return scored


SCENES = (("s1", 7, 0), ("s2", 5, 3), ("s3", 9, 1), ("s4", 1, 2))


def test_merged_scene_scorers_equal_one_scorer_fed_every_frame() -> None:
    whole = DetectionScorer()
    merged = DetectionScorer()
    for name, frames, offset in SCENES:
        part = DetectionScorer()
        for truth, found, period_s in scored_scene(name, frames, offset):
            whole.add(truth, found, period_s)
            part.add(truth, found, period_s)
        merged.merge(part)
    assert whole.summary().label_changes_per_min is not None
    assert whole.summary().false_positives_on_distractors > 0
    assert figures(merged.summary()) == figures(whole.summary())
    assert merged.matched == whole.matched


def test_a_scene_split_between_two_scorers_counts_the_label_change_at_the_seam() -> None:
    frames = scored_scene("s1", 8, 0)
    whole, first, second = DetectionScorer(), DetectionScorer(), DetectionScorer()
    for index, (truth, found, period_s) in enumerate(frames):
        whole.add(truth, found, period_s)
        (first if index < 3 else second).add(truth, found, period_s)
    first.merge(second)
    split, expected = first.summary(), whole.summary()
    assert split.label_changes_per_min == pytest.approx(expected.label_changes_per_min)
    assert split.objects == expected.objects
    assert split.true_positives == expected.true_positives


def test_scorers_of_different_matching_settings_do_not_merge() -> None:
    with pytest.raises(EvaluationError, match="different settings"):
        DetectionScorer().merge(DetectionScorer(MatchConfig(tolerance_m=0.3)))


class CyclingDetector:
    """Right label and box, then the wrong label on a shifted box, then nothing (a miss)."""

    def __call__(self, frame: SensorFrame, /) -> FrameResult:
        k = round(frame.stamp_s / 0.1)
        if k % 3 == 2:
            return FrameResult(frame.stamp_s, [], [], [], {"total": 4.0})
        found = on_object("carton", BOX) if k % 3 == 0 else on_object("crate", SHIFTED)
        return FrameResult(frame.stamp_s, [], [], [found], {"total": 4.0 + k})


def cycling(_camera: CameraModel, _extrinsic: Extrinsic) -> CyclingDetector:
    return CyclingDetector()


def worker_presets() -> tuple[Preset, ...]:
    """A worker's state: the two presets, each building a fresh detector per scene."""
    return (
        Preset("cycling", DetectorConfig(), cycling),
        preset("bad", "crate", SHIFTED, []),
    )


#: A task: a scene's name, frames and first frame number k (the worker builds the frames).
Task = tuple[str, int, int]
TASKS: dict[str, Task] = {
    task[0]: task for task in (("a", 2, 0), ("b", 6, 0), ("c", 2, 2), ("d", 4, 1))
}
GALLERY = 2


def shifted_scene(name: str, frames: int, first: int) -> SceneFrames:
    """Frames k = first … first + frames − 1 at k × 0.1 s of the one-object scene."""
    return SceneFrames(
        name,
        "static",
        (
            TruthFrame(
                sensor_frame(k * 0.1), FrameTruth(k * 0.1, (truth_object(),), scene=name), 0.1
            )
            for k in range(first, first + frames)
        ),
    )


def score_task(presets: tuple[Preset, ...], task: Task) -> SceneScore:
    return score_scene(shifted_scene(*task), presets, gallery_size=GALLERY)


class ReversedPool(Generic[StateT, TaskT, ResultT]):
    """A WorkerPool whose tasks finish last first, as if later scenes ran on faster workers."""

    def __init__(
        self, setup: Callable[[], StateT], work: Callable[[StateT, TaskT], ResultT]
    ) -> None:
        self._setup, self._work = setup, work

    @property
    def workers(self) -> int:
        return 3

    def run(
        self,
        tasks: Sequence[TaskT],
        on_done: Callable[[TaskOutcome[ResultT]], None] | None = None,
    ) -> list[TaskOutcome[ResultT]]:
        state = self._setup()
        outcomes: dict[int, TaskOutcome[ResultT]] = {}
        for index in reversed(range(len(tasks))):
            outcomes[index] = TaskOutcome(index, self._work(state, tasks[index]), None, 1)
            if on_done is not None:
                on_done(outcomes[index])
        return [outcomes[index] for index in range(len(tasks))]

    def close(self) -> None:
        pass


def everything(result: EvalResult) -> dict[str, object]:
    """What a report shows of ``result``, but its wall time and workers."""
    return {
        "metrics": {name: figures(m) for name, m in result.metrics.items()},
        "matched": result.matched,
        "gallery": {
            name: [
                (i.scene, i.stamp_s, i.object_id, i.badness, i.truth_box, i.chosen_box, i.caption)
                for i in items
            ]
            for name, items in result.gallery.items()
        },
        "scenes": result.scenes,
        "presets": [(p.name, p.config) for p in result.presets],
    }


def test_scene_tasks_finishing_in_any_order_give_the_serial_figures_and_gallery() -> None:
    presets = worker_presets()
    serial = run_evaluation(
        [shifted_scene(*task) for task in TASKS.values()], presets, gallery_size=GALLERY
    )
    one_worker = run_scene_tasks(
        TASKS, SerialPool(worker_presets, score_task), presets, gallery_size=GALLERY
    )
    ended: list[tuple[str, int, int]] = []
    reversed_ = run_scene_tasks(
        TASKS,
        ReversedPool(worker_presets, score_task),
        presets,
        gallery_size=GALLERY,
        progress=lambda name, done, total: ended.append((name, done, total)),
    )
    assert ended == [("d", 1, 4), ("c", 2, 4), ("b", 3, 4), ("a", 4, 4)]
    assert everything(one_worker) == everything(serial)
    assert everything(reversed_) == everything(serial)
    assert (reversed_.workers, one_worker.workers) == (3, 1)
    # Every kept frame ties with the later scenes' (a miss, or the same wrong box): the earlier
    # scene wins, whichever finished first, though c's miss is its first offer and b's its
    # second.
    assert [(i.scene, i.stamp_s) for i in reversed_.gallery["cycling"]] == [
        ("b", pytest.approx(0.2)),
        ("c", pytest.approx(0.2)),
    ]
    assert [(i.scene, i.stamp_s) for i in reversed_.gallery["bad"]] == [
        ("a", 0.0),
        ("b", 0.0),
    ]
    for merged, alone in zip(reversed_.gallery["cycling"], serial.gallery["cycling"], strict=True):
        assert np.array_equal(merged.image, alone.image)
    cycling_figures = serial.metrics["cycling"]
    assert cycling_figures.misses > 0
    assert cycling_figures.label_accuracy is not None
    assert 0.0 < cycling_figures.label_accuracy < 1.0


def test_a_failed_scene_fails_the_evaluation_after_every_other_scene_is_written() -> None:
    log: list[tuple[str, str, float]] = []

    def score_or_fail(presets: tuple[Preset, ...], task: Task) -> SceneScore:
        name, frames = task
        return score_scene(
            scene(name, frames, image=name != "b"),
            presets,
            recorder_for=lambda scene_name: MemoryRecorder(log, scene_name),
        )

    def one_preset() -> tuple[Preset, ...]:
        return (preset("p", "carton", BOX, []),)

    tasks = {"a": ("a", 2), "b": ("b", 2), "c": ("c", 3)}
    with pytest.raises(EvaluationError, match=r"1 of 3 scenes failed .*'b': EvaluationError: "):
        run_scene_tasks(tasks, SerialPool(one_preset, score_or_fail), one_preset())
    closed = [name for name, kind, _ in log if kind == "closed"]
    assert closed == ["a", "b", "b", "c"]  # b ran twice (its retry); a and c complete
    assert [k for name, k, _ in log if name == "c"] == ["truth", "p"] * 3 + ["closed"]


def test_fewer_than_one_worker_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="--workers must be >= 1, got 0"):
        evaluate_sim(EvalSimOptions(scenes=1, out_dir=None, workers=0))


def test_workers_do_not_change_the_command_that_reproduces_the_figures() -> None:
    options = EvalSimOptions(scenes=3, seed=2, presets=("thesis",))
    assert EvalSimOptions(scenes=3, seed=2, presets=("thesis",), workers=4).command() == (
        options.command()
    )
    assert "--workers" not in options.command()


def test_one_scene_is_scored_alone_with_its_worst_frame_per_object() -> None:
    seen: list[float] = []
    presets = (Preset("p", DetectorConfig(), lambda _c, _e: ScriptedDetector("crate", BOX, seen)),)
    alone = score_scene(scene("a", 3), presets)
    assert (alone.name, alone.kind, alone.frames) == ("a", "static", 3)
    assert alone.scorers["p"].summary().label_accuracy == 0.0
    assert [item.stamp_s for _, item in alone.gallery["p"]] == [0.0]
    assert seen == pytest.approx([0.0, 0.1, 0.2])
