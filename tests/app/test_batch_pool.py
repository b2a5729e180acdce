"""The serial worker pool: state built once, outcomes in task order, one retry then a report."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from tests.batch_tasks import broken_setup, fail_first_time, square_or_fail, worker_state

from lcfusion.app.batch import SerialPool
from lcfusion.app.bootstrap import worker_pool
from lcfusion.core.batch import TaskOutcome
from lcfusion.errors import ConfigError


def test_the_serial_pool_builds_its_state_once_and_answers_in_task_order() -> None:
    built: list[int] = []

    def setup() -> dict[str, int]:
        built.append(1)
        return worker_state()

    pool = SerialPool(setup, square_or_fail)
    seen: list[int] = []
    first = pool.run([3, 1, 2], on_done=lambda outcome: seen.append(outcome.index))
    second = pool.run([4])
    assert [o.value for o in first] == [(os.getpid(), 9), (os.getpid(), 1), (os.getpid(), 4)]
    assert [o.value for o in second] == [(os.getpid(), 16)]
    assert seen == [0, 1, 2]
    assert built == [1]


def test_a_failing_task_is_run_twice_then_reported_and_the_batch_goes_on() -> None:
    outcomes = SerialPool(worker_state, square_or_fail).run([2, -1, 3])
    assert [o.ok for o in outcomes] == [True, False, True]
    assert outcomes[1] == TaskOutcome(1, None, "ValueError: task -1 is negative", 2)
    assert outcomes[2].value == (os.getpid(), 9)


def test_a_task_that_fails_once_succeeds_on_its_retry(tmp_path: Path) -> None:
    marker = str(tmp_path / "marker")
    (outcome,) = SerialPool(worker_state, fail_first_time).run([marker])
    assert outcome == TaskOutcome(0, marker, None, 2)


def test_one_worker_without_an_address_runs_in_this_process() -> None:
    pool = worker_pool(worker_state, square_or_fail, workers=1)
    assert isinstance(pool, SerialPool)
    assert pool.workers == 1


def test_fewer_than_one_worker_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="--workers must be >= 1, got 0"):
        worker_pool(worker_state, square_or_fail, workers=0)


def test_a_setup_that_fails_stops_the_serial_pool_before_any_task() -> None:
    ran: list[int] = []

    def work(_state: dict[str, int], task: int) -> int:
        ran.append(task)
        return task

    with pytest.raises(ValueError, match="no such model"):
        SerialPool(broken_setup, work).run([1])
    assert ran == []
