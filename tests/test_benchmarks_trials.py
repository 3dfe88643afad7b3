"""Parallel trials: order, pinning, the local pool and a local Ray instance."""

from __future__ import annotations

import os
import time

import pytest

from secmpc_casadi.benchmarks import runner
from secmpc_casadi.benchmarks.trials import Executor, pinned, run_trials
from secmpc_casadi.exceptions import InvalidOptionError

AFFINITY = hasattr(os, "sched_getaffinity")


def _slow_echo(argument: int) -> dict:
    """Later arguments finish first, so the results come back out of order."""
    time.sleep(0.05 * (4 - argument))
    cores = len(os.sched_getaffinity(0)) if AFFINITY else None
    return {"argument": argument, "cores": cores}


def test_results_keep_the_order_of_the_arguments():
    serial = run_trials(_slow_echo, range(4), workers=1)
    parallel = run_trials(_slow_echo, range(4), workers=2)
    assert [r["argument"] for r in serial] == [r["argument"] for r in parallel] == [0, 1, 2, 3]


@pytest.mark.skipif(not AFFINITY, reason="no CPU affinity on this platform")
def test_pinned_workers_run_on_one_core_each():
    for result in run_trials(_slow_echo, range(2), workers=2, pin=True):
        assert result["cores"] == 1
    before = os.sched_getaffinity(0)
    (result,) = run_trials(_slow_echo, [3], workers=1, pin=True)
    assert result["cores"] == 1 and os.sched_getaffinity(0) == before


@pytest.mark.skipif(not AFFINITY, reason="no CPU affinity on this platform")
def test_pinned_restores_the_affinity():
    before = os.sched_getaffinity(0)
    with pinned() as core:
        assert os.sched_getaffinity(0) == {core}
    assert os.sched_getaffinity(0) == before


@pytest.mark.parametrize(
    ("options", "message"),
    [({"workers": 0}, "--workers"), ({"executor": "slurm"}, "--executor")],
)
def test_bad_options_name_the_option(options, message):
    with pytest.raises(InvalidOptionError, match=message):
        run_trials(_slow_echo, [1], **options)


def _hunting_times(*options: str) -> dict:
    argv = ["--trials", "1", "--layout", "aligned", "--rate", "0", *options]
    result = runner.run("hunting", argv)
    return {name: case["full"]["times"] for name, case in result["cases"].items()}


def test_a_tiny_sweep_on_a_local_ray_instance(tmp_path):
    ray = pytest.importorskip("ray")
    try:
        on_ray = _hunting_times(
            "--executor", Executor.RAY.value, "--workers", "2", "--out", str(tmp_path)
        )
        assert ray.is_initialized()  # the trials ran as Ray tasks
    finally:
        ray.shutdown()
    assert on_ray == _hunting_times("--workers", "1", "--out", str(tmp_path))
