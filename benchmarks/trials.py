"""Independent trials of a suite in worker processes, locally or on a Ray cluster.

A trial is a picklable unit: a module-level function of the suite and one picklable
argument (a tuple or dict: the seed, the case, the settings), returning a
JSON-serializable dict. :func:`run_trials` returns the results in the order of the
arguments, whatever order they finish in, so a suite aggregates them exactly as it
would a serial loop, and a deterministic suite gives the same document for any number
of workers.

- ``workers = 1`` on the local executor runs the trials in this process, one after the
  other (the controllers the suite built beforehand are reused).
- ``Executor.LOCAL`` with more workers: a :class:`concurrent.futures.ProcessPoolExecutor`
  of freshly *spawned* processes (the parent may hold solver threads, which ``fork``
  would copy mid-state).
- ``Executor.RAY``: the same trials as Ray tasks (``pip install 'secmpc-casadi[ray]'``)
  on the cluster ``RAY_ADDRESS`` names, else on a running local cluster
  (``ray.init(address="auto")``), else on a local instance started for this run; at
  most ``workers`` trials run at once.

Solvers compile into the disk cache (``SECMPC_CACHE_DIR``): a suite builds its
controllers once in the parent before fanning out, so the workers only load the
compiled libraries; MuJoCo worlds are created inside the trials. With ``pin``, each
local worker (or this process) is pinned to a core of its own, as suites that measure
compute time need; trials that share cores distort each other's times.
"""

from __future__ import annotations

import enum
import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager, nullcontext
from typing import Any

from secmpc_casadi.benchmarks.report import progress, usable_cores
from secmpc_casadi.exceptions import InvalidOptionError

#: the extra that installs Ray.
RAY_EXTRA = "pip install 'secmpc-casadi[ray]'"


class Executor(enum.StrEnum):
    """Where the trials run.

    Attributes:
        LOCAL: worker processes on this machine (the default).
        RAY: tasks on a Ray cluster (an existing one, or a local instance).
    """

    LOCAL = "local"
    RAY = "ray"


def default_workers() -> int:
    """All the cores this process may use."""
    return len(usable_cores())


def check_workers(workers: int) -> int:
    """``workers`` if it is a positive integer; raises InvalidOptionError otherwise."""
    if not isinstance(workers, int) or workers < 1:
        raise InvalidOptionError(f"--workers must be a positive integer, got {workers!r}")
    return workers


@contextmanager
def pinned(core: int | None = None) -> Iterator[int | None]:
    """Pin this process to one core for the block (default: the last usable one), and
    restore its affinity afterwards; yields the core (``None`` where affinity is not
    supported)."""
    if not hasattr(os, "sched_setaffinity"):
        yield None
        return
    saved = os.sched_getaffinity(0)
    cores = sorted(saved)
    chosen = cores[-1] if core is None else core
    os.sched_setaffinity(0, {chosen})
    try:
        yield chosen
    finally:
        os.sched_setaffinity(0, saved)


def _pin_worker(counter, cores: Sequence[int]) -> None:
    """Pool initializer: worker i is pinned to ``cores[i % len(cores)]``."""
    with counter.get_lock():
        index = counter.value
        counter.value += 1
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {cores[index % len(cores)]})


def run_trials(
    trial: Callable[[Any], dict],
    arguments: Sequence[Any],
    *,
    workers: int = 1,
    executor: Executor | str = Executor.LOCAL,
    pin: bool = False,
    description: str = "trials",
) -> list[dict]:
    """``[trial(argument) for argument in arguments]``, in worker processes.

    Args:
        trial: a module-level function (pickled by reference).
        arguments: one picklable argument per trial.
        workers: at most this many trials at once.
        executor: :class:`Executor` (or its value).
        pin: pin each local worker to a core of its own (the cores in reverse order,
            so one worker takes the same core as :func:`pinned`); with one worker this
            process is pinned for the duration of the trials.
        description: the progress bar's label.

    Returns:
        The results, in the order of ``arguments``.
    """
    workers = check_workers(workers)
    try:
        executor = Executor(executor)
    except ValueError:
        valid = ", ".join(item.value for item in Executor)
        raise InvalidOptionError(f"--executor must be one of {valid}, got {executor!r}") from None
    arguments = list(arguments)
    if executor is Executor.RAY:
        return _run_ray(trial, arguments, workers, description)
    if workers == 1 or len(arguments) <= 1:
        with pinned() if pin else nullcontext():
            return [trial(argument) for argument in progress(arguments, description=description)]
    return _run_pool(trial, arguments, workers, pin, description)


def _run_pool(
    trial: Callable[[Any], dict], arguments: list, workers: int, pin: bool, description: str
) -> list[dict]:
    context = multiprocessing.get_context("spawn")
    initializer, initargs = None, ()
    if pin:
        initializer = _pin_worker
        initargs = (context.Value("i", 0), list(reversed(usable_cores())))
    results: list[Any] = [None] * len(arguments)
    with ProcessPoolExecutor(
        max_workers=min(workers, len(arguments)),
        mp_context=context,
        initializer=initializer,
        initargs=initargs,
    ) as pool:
        futures = {pool.submit(trial, argument): i for i, argument in enumerate(arguments)}
        with progress(total=len(futures), description=description) as bar:
            for future in as_completed(futures):
                results[futures[future]] = future.result()
                bar.update()
    return results


def _run_ray(
    trial: Callable[[Any], dict], arguments: list, workers: int, description: str
) -> list[dict]:
    try:
        import ray
    except ImportError:
        raise InvalidOptionError(f"--executor ray needs Ray: {RAY_EXTRA}") from None
    if not ray.is_initialized():
        _connect(ray, workers)
    remote = ray.remote(num_cpus=1)(trial)
    results: list[Any] = [None] * len(arguments)
    pending: dict[Any, int] = {}
    queue = list(enumerate(arguments))
    with progress(total=len(arguments), description=description) as bar:
        while queue or pending:
            while queue and len(pending) < workers:
                index, argument = queue.pop(0)
                pending[remote.remote(argument)] = index
            done, _ = ray.wait(list(pending), num_returns=1)
            for reference in done:
                results[pending.pop(reference)] = ray.get(reference)
                bar.update()
    return results


def _connect(ray, workers: int) -> None:
    """The cluster of ``RAY_ADDRESS``, else a running one, else a local instance with
    ``workers`` CPUs; the workers see this process's cache and rendering settings."""
    keep = ("SECMPC_CACHE_DIR", "SECMPC_CC", "MUJOCO_GL", "OMP_NUM_THREADS")
    runtime_env = {"env_vars": {name: os.environ[name] for name in keep if name in os.environ}}
    settings = {"runtime_env": runtime_env, "log_to_driver": False, "logging_level": "warning"}
    if os.environ.get("RAY_ADDRESS"):
        ray.init(**settings)
        return
    try:
        ray.init(address="auto", **settings)
    except ConnectionError:
        ray.init(num_cpus=workers, include_dashboard=False, **settings)
