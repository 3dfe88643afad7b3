"""The background worker: one job per key, results when ready, emulated idle time."""

from __future__ import annotations

import math
import threading
import time

import pytest

from secmpc_casadi.background import BackgroundWorker

WAIT_S = 10.0  # generous: the worker thread runs at idle priority on a shared machine


@pytest.fixture
def worker():
    worker = BackgroundWorker()
    yield worker
    worker.close()


def _taken(worker: BackgroundWorker, key: str):
    """Poll ``take`` until the job for ``key`` is ready (real-time mode)."""
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline:
        finished = worker.take(key)
        if finished is not None:
            return finished
        time.sleep(0.001)
    raise AssertionError(f"the job for {key!r} did not finish in {WAIT_S} s")


def _burn(seconds: float) -> float:
    """Spend about ``seconds`` of CPU time in this thread; returns it."""
    start = time.thread_time()
    while time.thread_time() - start < seconds:
        pass
    return time.thread_time() - start


def test_a_finished_job_is_taken_once_with_its_tag_and_submission_time(worker):
    assert worker.submit("waypoints", lambda: 42, tag=3, time=1.5)
    assert worker.pending("waypoints")
    finished = _taken(worker, "waypoints")
    assert (finished.key, finished.tag, finished.result, finished.error) == (
        "waypoints",
        3,
        42,
        None,
    )
    assert finished.submitted_at == 1.5 and finished.cpu_s >= 0.0
    assert not worker.pending("waypoints") and worker.take("waypoints") is None


def test_one_pending_job_per_key(worker):
    release = threading.Event()
    assert worker.submit("waypoints", release.wait, tag=None, time=0.0)
    assert not worker.submit("waypoints", lambda: 1, tag=None, time=0.0)  # still pending
    assert worker.submit("timing", lambda: 2, tag=None, time=0.0)  # another key
    release.set()
    assert _taken(worker, "waypoints").result is True  # Event.wait's return value
    assert _taken(worker, "timing").result == 2
    assert worker.submit("waypoints", lambda: 3, tag=None, time=0.0)  # free again


def test_a_job_that_raises_reports_its_error_instead_of_raising(worker):
    def failing():
        raise RuntimeError("solver crashed")

    worker.submit("waypoints", failing, tag=None, time=0.0)
    finished = _taken(worker, "waypoints")
    assert finished.result is None
    assert isinstance(finished.error, RuntimeError) and "crashed" in str(finished.error)


def test_emulated_a_result_is_ready_once_the_granted_idle_time_covers_its_cpu(worker):
    worker.submit("waypoints", lambda: _burn(0.02), tag=None, time=0.0)
    worker.grant(0.005)  # waits for the job; 5 ms of idle time granted so far
    assert worker.take("waypoints") is None
    worker.grant(0.005)
    assert worker.take("waypoints") is None  # 10 ms granted, the job took ≥ 20 ms
    worker.grant(1.0)
    finished = worker.take("waypoints")
    assert finished is not None and finished.result >= 0.02 and finished.cpu_s >= 0.02


def test_emulated_a_job_starts_in_the_next_granted_idle_time_not_beside_the_cycle(worker):
    worker.grant(0.0)  # emulated mode
    started = threading.Event()
    worker.submit("waypoints", started.set, tag=None, time=0.0)
    assert not started.wait(0.2)  # the cycle goes on alone
    worker.grant(0.03)
    assert started.is_set() and worker.take("waypoints") is not None


def test_emulated_on_a_slower_computer_a_job_needs_that_many_times_its_cpu(worker):
    worker.compute_scale = 4.0
    worker.submit("waypoints", lambda: _burn(0.02), tag=None, time=0.0)
    worker.grant(0.05)  # covers the ≥ 20 ms the job took here, not 4 × that
    cpu_s = worker._jobs["waypoints"].cpu_s
    if cpu_s * 4.0 > 0.05:
        assert worker.take("waypoints") is None
    worker.grant(4.0 * cpu_s)
    assert worker.take("waypoints") is not None


def test_the_ideal_clock_makes_every_job_ready_at_the_next_cycle(worker):
    worker.submit("waypoints", lambda: _burn(0.01), tag=None, time=0.0)
    worker.grant(math.inf)
    assert worker.take("waypoints") is not None


def test_a_discarded_job_is_forgotten(worker):
    release = threading.Event()
    worker.submit("waypoints", release.wait, tag=None, time=0.0)
    worker.discard("waypoints")
    assert not worker.pending("waypoints")
    release.set()
    time.sleep(0.01)
    assert worker.take("waypoints") is None
    assert worker.submit("waypoints", lambda: 1, tag=None, time=0.0)


def test_a_closed_worker_accepts_no_job():
    worker = BackgroundWorker()
    worker.submit("waypoints", lambda: 1, tag=None, time=0.0)
    _taken(worker, "waypoints")
    worker.close()
    assert not worker.submit("waypoints", lambda: 2, tag=None, time=0.0)
