"""Solves without a hard time bound, run off the control path by a background worker.

A cold start of the waypoints problem, an IPOPT retry after a failed warm solve, or a
re-seed from the home pose can take tens of milliseconds. The control cycle never waits
for them: it submits the job to a :class:`BackgroundWorker`, goes on with its last valid
solution (shifted), and adopts the job's result on a later cycle, once it is ready (and
after checking it against the measurement of that cycle).

The worker is one thread. Each job calls solver instances of its own (never the control
path's). The compiled solvers (``ctypes`` calls) release the GIL while they compute; a
CasADi IPOPT call does not all the time: a Python loop beside a background IPOPT solve
waited for the GIL about 40 % of the solve's time, in stretches of up to 5 ms. On Linux
the thread runs with ``SCHED_IDLE`` priority, so that on a shared core it only computes
while the control loop is idle; the simulations grant it the idle part of each period
(below), where no cycle waits for the GIL. A robot's control process would need the
worker in a process of its own to be free of it.

When is a result ready?

- **real time** (a robot): as soon as the job has finished;
- **emulated** (a simulation that does not run in real time): the simulation grants the
  controller its idle time each period (:meth:`BackgroundWorker.grant`), the period minus
  the cycle's compute; a job is ready once the idle time granted since its submission
  covers the CPU time the job took (times ``compute_scale`` when the simulation emulates
  a slower computer), as on one real-time core. A job submitted in emulated mode waits
  for the next :meth:`grant` to start, and :meth:`grant` waits for it to finish, so the
  job computes in the idle time it is credited with, never beside a cycle (where, in
  the same process, it took the GIL from the cycle: the cycles of pushing and
  pick-and-place that overlapped a job waited 1.6–1.9 ms for it, median), and the
  emulation does not depend on how fast the simulation runs. Granting ``math.inf`` (the
  ideal clock) makes every job ready at the next cycle.
"""

from __future__ import annotations

import enum
import math
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


class BackgroundMode(enum.Enum):
    """Where the solves without a hard time bound run.

    Attributes:
        THREAD: in the background worker; the cycle adopts their results later.
        INLINE: in the cycle itself, which then waits for them (no bound on the cycle's
            compute time; for offline scripts and debugging).
    """

    THREAD = "thread"
    INLINE = "inline"


@dataclass
class _Job:
    key: str
    function: Callable[[], Any]
    tag: Any
    submitted_at: float
    done: threading.Event
    result: Any = None
    error: BaseException | None = None
    cpu_s: float = 0.0
    credit_s: float = 0.0  # idle time granted since submission (emulated mode)
    released: bool = True  # the thread may start it (emulated mode: from the next grant on)


@dataclass(frozen=True)
class Finished:
    """A finished background job.

    Attributes:
        key: what the job was for (e.g. ``"waypoints"``).
        tag: what the submitter attached (e.g. the phase it was solved for).
        result: the job's return value (``None`` if it raised).
        error: the exception it raised, if any.
        submitted_at: controller time of the submission [s].
        cpu_s: CPU time the job took [s].
    """

    key: str
    tag: Any
    result: Any
    error: BaseException | None
    submitted_at: float
    cpu_s: float


class BackgroundWorker:
    """One worker thread with at most one pending job per key (see the module)."""

    def __init__(self) -> None:
        self._jobs: dict[str, _Job] = {}
        self._queue: list[_Job] = []
        self._condition = threading.Condition()
        self._thread: threading.Thread | None = None
        self._closed = False
        self.emulated = False
        #: emulated mode: a job needs this many times its CPU time of granted idle time
        #: (a computer that many times slower, see SecMPC.compute_scale)
        self.compute_scale = 1.0

    # -- the control path ---------------------------------------------------------------
    def submit(self, key: str, function: Callable[[], Any], tag: Any, time: float) -> bool:
        """Queue ``function`` for ``key`` unless a job for ``key`` is pending; returns
        whether it was queued."""
        with self._condition:
            if key in self._jobs or self._closed:
                return False
            job = _Job(key, function, tag, time, threading.Event(), released=not self.emulated)
            self._jobs[key] = job
            self._queue.append(job)
            self._start()
            self._condition.notify()
        return True

    def pending(self, key: str) -> bool:
        """A job for ``key`` was submitted and not yet taken."""
        return key in self._jobs

    def take(self, key: str) -> Finished | None:
        """The job for ``key`` if it is ready (see the module), else ``None``."""
        job = self._jobs.get(key)
        if job is None or not job.done.is_set():
            return None
        if self.emulated and job.credit_s < job.cpu_s * self.compute_scale:
            return None
        with self._condition:
            del self._jobs[key]
        return Finished(key, job.tag, job.result, job.error, job.submitted_at, job.cpu_s)

    def discard(self, key: str) -> None:
        """Forget the job for ``key`` (its result, when it comes, is dropped)."""
        with self._condition:
            job = self._jobs.pop(key, None)
            if job is not None and job in self._queue:
                self._queue.remove(job)

    # -- the simulation's clock ---------------------------------------------------------
    def grant(self, idle_s: float) -> None:
        """Emulated mode (from the first call on): the controller leaves ``idle_s`` of this
        period idle. Starts the jobs submitted since the last call, waits for every
        submitted job to finish, then credits them with the idle time."""
        self.emulated = True
        with self._condition:
            for job in self._queue:
                job.released = True
            self._condition.notify()
        for job in list(self._jobs.values()):
            job.done.wait()
            job.credit_s += idle_s if math.isfinite(idle_s) else math.inf

    def close(self) -> None:
        """Stop the thread (pending jobs are dropped)."""
        with self._condition:
            self._closed = True
            self._queue.clear()
            self._condition.notify()
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    # -- the thread -----------------------------------------------------------------------
    def _start(self) -> None:
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="secmpc-background", daemon=True)
            self._thread.start()

    def _run(self) -> None:
        _lower_priority()
        while True:
            with self._condition:
                while not self._closed and not (self._queue and self._queue[0].released):
                    self._condition.wait()
                if self._closed:
                    return
                job = self._queue.pop(0)
            start = time.thread_time()
            try:
                job.result = job.function()
            except BaseException as error:  # reported to the control path, never raised
                job.error = error
            job.cpu_s = time.thread_time() - start
            job.done.set()


def _lower_priority() -> None:
    """Let the worker compute only when the control loop does not (Linux SCHED_IDLE)."""
    try:
        os.sched_setscheduler(threading.get_native_id(), os.SCHED_IDLE, os.sched_param(0))
    except (AttributeError, OSError):
        pass  # another OS, or not permitted: the thread keeps the normal priority
