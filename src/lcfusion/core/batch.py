"""Batch work as independent tasks: what one task's outcome is, whatever ran it.

A batch (bags, evaluation scenes, BARN worlds) is a list of independent tasks. A
:class:`~lcfusion.core.ports.WorkerPool` runs them — in this process one after the other, or
on Ray workers — and reports one :class:`TaskOutcome` per task, in task order, so that what
a batch writes does not depend on how many workers ran it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Generic, TypeVar

__all__ = ["ResultT", "StateT", "TaskOutcome", "TaskT", "describe_error"]

#: A task's input, its result, and the state a worker builds once for all its tasks.
TaskT = TypeVar("TaskT")
ResultT = TypeVar("ResultT")
StateT = TypeVar("StateT")


@dataclass(frozen=True)
class TaskOutcome(Generic[ResultT]):
    """How one task of a batch ended.

    Attributes:
        index: the task's position in the batch.
        value: its result, or ``None`` when it failed.
        error: ``None`` on success, else what the last attempt raised (``Type: message``).
        attempts: how many times it ran (a failed task is retried before it is reported).
    """

    index: int
    value: ResultT | None
    error: str | None
    attempts: int

    @property
    def ok(self) -> bool:
        """Whether the task succeeded."""
        return self.error is None


def describe_error(err: BaseException) -> str:
    """``Type: message`` of a task's exception, as an outcome reports it."""
    return f"{type(err).__name__}: {err}"
