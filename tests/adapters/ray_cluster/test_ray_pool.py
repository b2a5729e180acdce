"""The Ray worker pool: a local instance, and a real cluster started with ``ray start --head``.

Slow (each test starts Ray: about 3 s here); skipped where Ray is not installed.
"""

from __future__ import annotations

import os
import re
import socket
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest
from tests.batch_tasks import (
    broken_setup,
    die_first_time,
    fail_first_time,
    square_or_fail,
    worker_state,
)

from lcfusion.adapters.ray_cluster import RayWorkerPool
from lcfusion.app.bootstrap import worker_pool
from lcfusion.errors import WorkerError

ray = pytest.importorskip("ray", reason="Ray is not installed (pip install 'lcfusion[ray]')")
pytestmark = pytest.mark.slow
REPO = Path(__file__).resolve().parents[3]
RAY_CLI = Path(sys.executable).with_name("ray")


def test_tasks_run_on_two_worker_processes_each_set_up_once_with_outcomes_in_order() -> None:
    pool = worker_pool(worker_state, square_or_fail, workers=2)
    assert isinstance(pool, RayWorkerPool)
    try:
        outcomes = pool.run(list(range(8)))
    finally:
        pool.close()
    values = [o.value for o in outcomes]
    assert [v[1] for v in values if v is not None] == [i * i for i in range(8)]
    pids = {v[0] for v in values if v is not None}
    assert len(pids) == 2
    assert os.getpid() not in pids
    assert not ray.is_initialized()  # the pool started Ray, and stopped it


def test_a_failing_task_is_retried_once_then_reported_without_losing_the_others() -> None:
    pool = RayWorkerPool(worker_state, square_or_fail, workers=2)
    try:
        outcomes = pool.run([1, -2, 3])
    finally:
        pool.close()
    assert [o.ok for o in outcomes] == [True, False, True]
    assert outcomes[1].attempts == 2
    assert outcomes[1].error == "ValueError: task -2 is negative"


def test_a_task_that_fails_once_succeeds_on_its_retry(tmp_path: Path) -> None:
    pool = RayWorkerPool(worker_state, fail_first_time, workers=2)
    try:
        (outcome,) = pool.run([str(tmp_path / "marker")])
    finally:
        pool.close()
    assert outcome.ok
    assert outcome.attempts == 2


def test_a_worker_that_dies_is_replaced_and_its_task_rerun(tmp_path: Path) -> None:
    pool = RayWorkerPool(worker_state, die_first_time, workers=1)
    try:
        (outcome,) = pool.run([str(tmp_path / "marker")])
        (after,) = pool.run([str(tmp_path / "marker")])
    finally:
        pool.close()
    assert outcome.ok
    assert outcome.attempts == 2
    assert after.value == outcome.value  # the replacement worker serves later tasks too


def test_a_setup_that_fails_is_one_error_naming_its_cause_and_stops_ray() -> None:
    with pytest.raises(WorkerError, match=r"^a Ray worker could not set up: ValueError: no such"):
        RayWorkerPool(broken_setup, square_or_fail, workers=2)
    assert not ray.is_initialized()


def test_ctrl_c_while_running_stops_the_workers_and_ray_then_re_raises() -> None:
    pool = RayWorkerPool(worker_state, square_or_fail, workers=2)
    done: list[int] = []

    def interrupt_after_the_first(outcome: object) -> None:
        done.append(1)
        raise KeyboardInterrupt  # what Ctrl-C raises in the driver while it waits

    with pytest.raises(KeyboardInterrupt):
        pool.run(list(range(6)), on_done=interrupt_after_the_first)
    assert done == [1]
    assert not ray.is_initialized()
    pool.close()  # idempotent after the interrupt


@pytest.mark.parametrize(
    ("address", "message"),
    [
        ("127.0.0.1:1", "cannot reach the Ray cluster at 127.0.0.1:1"),
        ("ray://127.0.0.1:1", "cannot reach the Ray cluster at ray://127.0.0.1:1"),
        ("nonsense", "--ray-address must be auto, HOST:PORT or ray://HOST:PORT"),
    ],
)
def test_an_address_without_a_cluster_is_an_error_at_once(address: str, message: str) -> None:
    with pytest.raises(WorkerError, match=re.escape(message)):
        RayWorkerPool(worker_state, square_or_fail, workers=1, address=address)
    assert not ray.is_initialized()


@pytest.fixture
def ray_head() -> Iterator[str]:
    """A Ray head node started as its own process (``ray start --head``); its address.

    Its workers import the tests' task module through ``PYTHONPATH``, as a cluster's nodes
    import lcfusion from their own install. Its temporary folder is short (Ray's sockets
    live in it, and a Unix socket path holds at most 107 bytes). Its teardown runs
    ``ray stop --force``, which stops every Ray instance on the machine: do not run this test
    beside a Ray cluster of your own, nor beside another run of the suite.
    """
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    env = {**os.environ, "PYTHONPATH": str(REPO), "RAY_USAGE_STATS_ENABLED": "0"}
    with tempfile.TemporaryDirectory(prefix="ray", dir="/tmp") as temp:
        command = [str(RAY_CLI), "start", "--head", f"--port={port}", "--num-cpus=2"]
        command += ["--node-ip-address=127.0.0.1", "--include-dashboard=false"]
        command += [f"--temp-dir={temp}"]
        started = subprocess.run(command, env=env, check=False, capture_output=True, timeout=120)
        assert started.returncode == 0, started.stdout + started.stderr
        try:
            yield f"127.0.0.1:{port}"
        finally:
            stop = [str(RAY_CLI), "stop", "--force"]
            subprocess.run(stop, check=False, capture_output=True, timeout=120)


def test_a_pool_joins_a_cluster_started_by_ray_start_and_leaves_it_running(
    ray_head: str,
) -> None:
    pool = worker_pool(worker_state, square_or_fail, workers=2, address=ray_head)
    try:
        outcomes = pool.run([2, 3, 4])
    finally:
        pool.close()
    assert [o.value[1] for o in outcomes if o.value is not None] == [4, 9, 16]
    status = subprocess.run(
        [str(RAY_CLI), "status", f"--address={ray_head}"],
        check=False,
        capture_output=True,
        timeout=60,
    )
    assert status.returncode == 0  # the cluster outlives the pool
