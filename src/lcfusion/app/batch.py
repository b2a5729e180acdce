"""The serial :class:`~lcfusion.core.ports.WorkerPool`: a batch run in this process, in order.

What ``--workers 1`` (the default) uses, with or without Ray installed: one worker state built
once, then every task in turn. A task that raises a :class:`~lcfusion.errors.LcfusionError`
or any other ``Exception`` is run once more, then reported in its outcome; the batch goes on.
``KeyboardInterrupt`` is not caught.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Generic

from lcfusion.core.batch import ResultT, StateT, TaskOutcome, TaskT, describe_error

__all__ = ["SerialPool"]


class SerialPool(Generic[StateT, TaskT, ResultT]):
    """Runs tasks one after the other in this process (one worker).

    Args:
        setup: builds the worker's state once, when the pool is built (e.g. a classifier).
        work: runs one task with the worker's state.
        retries: how many more times a failed task is run before it is reported.
    """

    def __init__(
        self,
        setup: Callable[[], StateT],
        work: Callable[[StateT, TaskT], ResultT],
        retries: int = 1,
    ) -> None:
        self._setup = setup
        self._work = work
        self._retries = retries
        # Built now, as each Ray worker builds its own before the first task: a setup that
        # fails (a classifier that cannot load) stops the batch before anything is written.
        self._state: tuple[StateT] | None = (setup(),)

    @property
    def workers(self) -> int:
        """One."""
        return 1

    def run(
        self,
        tasks: Sequence[TaskT],
        on_done: Callable[[TaskOutcome[ResultT]], None] | None = None,
    ) -> list[TaskOutcome[ResultT]]:
        """Run every task in order; see :class:`~lcfusion.core.ports.WorkerPool`."""
        if self._state is None:
            self._state = (self._setup(),)
        state = self._state[0]
        outcomes = []
        for index, task in enumerate(tasks):
            outcome: TaskOutcome[ResultT] | None = None
            for attempt in range(1, self._retries + 2):
                try:
                    value = self._work(state, task)
                except Exception as err:  # reported in the outcome: the batch goes on
                    outcome = TaskOutcome(index, None, describe_error(err), attempt)
                else:
                    outcome = TaskOutcome(index, value, None, attempt)
                    break
            assert outcome is not None
            outcomes.append(outcome)
            if on_done is not None:
                on_done(outcome)
        return outcomes

    def close(self) -> None:
        """Drop the worker's state (idempotent)."""
        self._state = None
