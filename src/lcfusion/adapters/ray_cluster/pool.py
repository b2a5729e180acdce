"""A :class:`~lcfusion.core.ports.WorkerPool` of Ray actors, local or on a cluster.

**Where it runs.** With no address, the pool starts a local Ray instance with ``workers``
CPUs for itself and shuts it down on :meth:`RayWorkerPool.close`. With an address
(``auto``: the cluster ``ray start`` made on this machine; ``HOST:PORT`` of a head node;
``ray://HOST:PORT`` through Ray Client) it joins that cluster, starts its actors there and
disconnects on close, leaving the cluster running.

**How tasks run.** One actor per worker (``num_cpus=1`` each) builds the worker's state once
(the pool's *setup*: e.g. loading a classifier) and then runs tasks with it. The pool keeps
every actor busy with one task at a time, so tasks go to whichever worker frees first. A task
that raises runs once more (on any worker) and is then reported as failed in its outcome; a
worker that dies (its process killed) is replaced and its task rerun the same way. Tasks and
results travel through Ray's object store, so a task names its input (a file path on a
filesystem every node shares) and returns a small result; what a task writes goes where its
path says.

**Stopping.** Ctrl-C (``KeyboardInterrupt``) in :meth:`RayWorkerPool.run` kills the actors at
once and re-raises: a task cut short leaves what it had written (lcfusion's outputs are
resumable), finished tasks are complete.
"""

from __future__ import annotations

import importlib.util
import logging
import socket
from collections import deque
from collections.abc import Callable, Sequence
from types import ModuleType
from typing import Any, Generic

from lcfusion.core.batch import ResultT, StateT, TaskOutcome, TaskT, describe_error
from lcfusion.errors import WorkerError

__all__ = ["RayWorkerPool", "ray_available"]

#: The one-line fix printed when Ray is missing.
INSTALL_HINT = "pip install 'lcfusion[ray]'"


def ray_available() -> bool:
    """True when ``ray`` can be imported (without importing it)."""
    return importlib.util.find_spec("ray") is not None


def _import_ray() -> ModuleType:
    try:
        import ray
    except ImportError as err:
        raise WorkerError(f"more than one worker needs Ray: {INSTALL_HINT} ({err})") from err
    return ray


def _check_reachable(address: str, timeout_s: float = 3.0) -> None:
    """Fail fast when a ``HOST:PORT`` (or ``ray://HOST:PORT``) address does not answer.

    ``ray.init`` would retry an unreachable head for minutes; ``auto`` (the cluster that
    ``ray start`` recorded on this machine) is left to Ray.

    Raises:
        WorkerError: the address is not ``auto``/``HOST:PORT`` or nothing listens there.
    """
    if address == "auto":
        return
    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        raise WorkerError(
            f"--ray-address must be auto, HOST:PORT or ray://HOST:PORT, got {address!r}"
        )
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as err:
        raise WorkerError(f"cannot reach the Ray cluster at {address}: {err}") from err


class _Worker:
    """The body of one Ray actor: the worker's state, built once, and the work function.

    A setup that raises does not kill the actor (Ray would then report only its own
    traceback): the error is kept, :meth:`ready` returns it and :meth:`run` raises it.
    """

    def __init__(self, setup: Callable[[], Any], work: Callable[[Any, Any], Any]) -> None:
        self._work = work
        self._setup_error: str | None = None
        try:
            self._state = setup()
        except Exception as err:  # reported by ready(), for one clean message
            self._state, self._setup_error = None, describe_error(err)

    def ready(self) -> str | None:
        """``None`` once set up, else why the setup failed (``Type: message``)."""
        return self._setup_error

    def run(self, task: Any) -> Any:
        """One task with this worker's state."""
        if self._setup_error is not None:
            raise WorkerError(f"the worker could not set up: {self._setup_error}")
        return self._work(self._state, task)


class RayWorkerPool(Generic[StateT, TaskT, ResultT]):
    """Runs tasks on ``workers`` Ray actors (see the module docstring).

    Args:
        setup: builds a worker's state, once per actor. Must be picklable (a module-level
            function or a :func:`functools.partial` of one): the actors unpickle it.
        work: runs one task with a worker's state (picklable likewise).
        workers: how many actors, each taking one CPU.
        address: a Ray cluster to join (``auto``, ``HOST:PORT``, ``ray://HOST:PORT``), or
            ``None`` to start a local instance for this pool.
        retries: how many more times a failed task is run before it is reported.

    Raises:
        WorkerError: Ray is not installed, ``workers`` < 1, the cluster cannot be joined, or
            a worker's setup raised (the message gives its error).
    """

    def __init__(
        self,
        setup: Callable[[], StateT],
        work: Callable[[StateT, TaskT], ResultT],
        workers: int,
        address: str | None = None,
        retries: int = 1,
    ) -> None:
        if workers < 1:
            raise WorkerError(f"--workers must be >= 1, got {workers}")
        self._ray = ray = _import_ray()
        self._workers = workers
        self._retries = retries
        self._setup, self._work = setup, work
        self._owns_ray = not ray.is_initialized()
        if self._owns_ray:
            options: dict[str, Any] = {
                "include_dashboard": False,
                "log_to_driver": False,
                "logging_level": logging.ERROR,
            }
            try:
                if address is None:
                    ray.init(num_cpus=workers, **options)
                else:
                    _check_reachable(address)
                    ray.init(address=address, **options)
            except (ConnectionError, RuntimeError, ValueError) as err:
                where = "a local Ray instance" if address is None else f"Ray at {address!r}"
                raise WorkerError(f"cannot start {where}: {err}") from err
        self._actor_class = ray.remote(num_cpus=1, max_restarts=0)(_Worker)
        self._actors: list[Any] = [self._new_actor() for _ in range(workers)]
        failed = [error for error in ray.get([a.ready.remote() for a in self._actors]) if error]
        if failed:
            self.close()
            raise WorkerError(f"a Ray worker could not set up: {failed[0]}")

    def _new_actor(self) -> Any:
        return self._actor_class.remote(self._setup, self._work)

    @property
    def workers(self) -> int:
        """How many actors run tasks at once."""
        return self._workers

    def run(
        self,
        tasks: Sequence[TaskT],
        on_done: Callable[[TaskOutcome[ResultT]], None] | None = None,
    ) -> list[TaskOutcome[ResultT]]:
        """Run every task on the actors; see :class:`~lcfusion.core.ports.WorkerPool`.

        Raises:
            WorkerError: the pool was closed.
            KeyboardInterrupt: re-raised after the actors were killed.
        """
        if not self._actors:
            raise WorkerError("the Ray worker pool is closed")
        ray = self._ray
        queue: deque[tuple[int, int]] = deque((index, 1) for index in range(len(tasks)))
        idle = list(self._actors)
        pending: dict[Any, tuple[int, int, Any]] = {}
        outcomes: dict[int, TaskOutcome[ResultT]] = {}
        try:
            while queue or pending:
                while queue and idle:
                    index, attempt = queue.popleft()
                    actor = idle.pop()
                    pending[actor.run.remote(tasks[index])] = (index, attempt, actor)
                (ready,), _ = ray.wait(list(pending), num_returns=1)
                index, attempt, actor = pending.pop(ready)
                try:
                    outcome = TaskOutcome(index, ray.get(ready), None, attempt)
                except ray.exceptions.RayActorError as err:
                    # The worker died (its process killed): replace it, count the attempt.
                    self._actors.remove(actor)
                    actor = self._new_actor()
                    self._actors.append(actor)
                    outcome = TaskOutcome(index, None, f"worker lost: {err}", attempt)
                except ray.exceptions.RayTaskError as err:
                    cause = err.cause if err.cause is not None else err
                    outcome = TaskOutcome(index, None, describe_error(cause), attempt)
                idle.append(actor)
                if not outcome.ok and attempt <= self._retries:
                    queue.append((index, attempt + 1))
                    continue
                outcomes[index] = outcome
                if on_done is not None:
                    on_done(outcome)
        except KeyboardInterrupt:
            self.close()
            raise
        return [outcomes[index] for index in range(len(tasks))]

    def close(self) -> None:
        """Kill the actors; shut Ray down (or disconnect from the cluster) if this pool
        started it (idempotent)."""
        ray = self._ray
        for actor in self._actors:
            ray.kill(actor)
        self._actors = []
        if self._owns_ray and ray.is_initialized():
            ray.shutdown()
