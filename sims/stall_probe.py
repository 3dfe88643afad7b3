"""Stalls of a core that no process of the guest could use, seen by a probe.

A cycle can be long on the wall *and* on its thread's CPU clock without computing: on a
virtual machine the host may hold the virtual CPU (the guest counts that as the
interrupted thread's CPU time), and only part of it shows up as ``steal`` in
``/proc/stat``, in 10 ms ticks (:mod:`~secmpc_casadi.sims.host`).

A **stall probe** is a small native process pinned to one core at real-time priority
(``SCHED_FIFO`` 1, where the user may set it) that sleeps to absolute deadlines every
``period_s`` (1 ms) and writes down each wakeup later than ``threshold_s`` (0.5 ms).
At real-time priority it preempts the controller's thread at once, so a wakeup due at
``T`` that came at ``T + L`` means that the core ran no user code of the guest during
``[T, T + L]``: the hypervisor held it, or the guest's kernel ran with preemption off.
That interval is a **stall**; the part of a cycle's wall time inside the stalls of its
core (:func:`overlap_s`) is time the controller could not have used, a lower bound
(the stall may have begun up to one period before ``T``). Without real-time priority
(:attr:`StallProbe.realtime_priority` false) a late wakeup can also be the controller
holding the core, and the stalls say less.

The probe costs one wakeup per period on each core, a few microseconds each. It is
compiled with the solvers' C compiler (``SECMPC_CC``, default ``cc``) into the solver
cache on first use.
"""

from __future__ import annotations

import hashlib
import signal
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from secmpc_casadi import cache, codegen
from secmpc_casadi.exceptions import CodegenError

#: Wakeup period and the lateness written down as a stall [s].
PERIOD_S, THRESHOLD_S = 1e-3, 0.5e-3

_SOURCE = r"""
#define _GNU_SOURCE
#include <sched.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/prctl.h>
#include <time.h>
/* secmpc stall probe: core period_ns threshold_ns output */
static volatile sig_atomic_t stop = 0;
static void on_signal(int s) { (void)s; stop = 1; }
static double seconds(const struct timespec *t) { return t->tv_sec + 1e-9 * t->tv_nsec; }
int main(int argc, char **argv) {
  if (argc != 5) return 2;
  int core = atoi(argv[1]);
  long period = atol(argv[2]);
  double threshold = 1e-9 * atol(argv[3]);
  FILE *out = fopen(argv[4], "w");
  if (!out || period <= 0) return 3;
  prctl(PR_SET_PDEATHSIG, SIGTERM);
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(core, &set);
  if (sched_setaffinity(0, sizeof set, &set) != 0) return 4;
  struct sched_param priority = {.sched_priority = 1};
  int realtime = sched_setscheduler(0, SCHED_FIFO, &priority) == 0;
  signal(SIGTERM, on_signal);
  signal(SIGINT, on_signal);
  fprintf(out, "start %d\n", realtime);
  fflush(out);
  struct timespec due, now;
  clock_gettime(CLOCK_MONOTONIC, &due);
  long wakeups = 0;
  while (!stop) {
    due.tv_nsec += period;
    while (due.tv_nsec >= 1000000000L) { due.tv_nsec -= 1000000000L; due.tv_sec++; }
    if (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &due, NULL) != 0) continue;
    clock_gettime(CLOCK_MONOTONIC, &now);
    double late = seconds(&now) - seconds(&due);
    wakeups++;
    if (late > threshold) { fprintf(out, "%.9f %.9f\n", seconds(&due), late); fflush(out); }
    if (late > 1e-9 * period) due = now;  /* skip the deadlines the stall covered */
  }
  fprintf(out, "end %ld\n", wakeups);
  fclose(out);
  return 0;
}
"""


def binary() -> Path:
    """The compiled probe in the solver cache, keyed by the hash of its source and the
    compiler command: built on first use, and like every library there run only while
    :func:`~secmpc_casadi.cache.verify` trusts it (rebuilt with a warning otherwise)."""
    command = codegen.compiler()
    digest = hashlib.sha256(f"{command}\n{_SOURCE}".encode()).hexdigest()[:16]
    path = cache.cache_dir() / f"stall-probe-{digest}"
    cache.build_once(path, lambda: _compile(command, path), stacklevel=3)
    return path


def _compile(command: str, path: Path) -> None:
    with tempfile.TemporaryDirectory(dir=path.parent) as work:
        source = Path(work) / "stall_probe.c"
        source.write_text(_SOURCE)
        built = Path(work) / "stall-probe"
        result = subprocess.run(
            [command, "-O2", "-o", str(built), str(source)], capture_output=True, text=True
        )
        if result.returncode != 0:
            raise CodegenError(f"the stall probe did not compile:\n{result.stderr}")
        cache.install(built, path, {"compiler": command, "flags": ["-O2"]})


@dataclass
class CoreStalls:
    """What the probe of one core saw: ``stalls`` is an (n, 2) array of stall intervals
    ``[T, T + L]`` on the ``time.perf_counter`` clock (CLOCK_MONOTONIC) [s], sorted."""

    core: int
    realtime_priority: bool = False
    wakeups: int = 0
    stalls: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    def summary(self) -> dict:
        lengths = 1e3 * (self.stalls[:, 1] - self.stalls[:, 0])
        return {
            "core": self.core,
            "realtime_priority": self.realtime_priority,
            "wakeups": self.wakeups,
            "stalls": len(lengths),
            "stall_ms": float(lengths.sum()),
            "max_stall_ms": float(lengths.max()) if len(lengths) else 0.0,
            "stalls_over_10_ms": int((lengths > 10.0).sum()),
        }


def parse(text: str, core: int) -> CoreStalls:
    """A probe's output: ``start R``, then ``T L`` per late wakeup, then ``end N``."""
    result = CoreStalls(core)
    rows = []
    for line in text.splitlines():
        fields = line.split()
        if not fields:
            continue
        if fields[0] == "start":
            result.realtime_priority = fields[1] == "1"
        elif fields[0] == "end":
            result.wakeups = int(fields[1])
        else:
            due, late = float(fields[0]), float(fields[1])
            rows.append((due, due + late))
    if rows:
        result.stalls = np.array(sorted(rows))
    return result


def overlap_s(stalls: np.ndarray, spans: np.ndarray) -> np.ndarray:
    """The time of each span ``[start, end]`` (rows of ``spans``, sorted and disjoint, as
    a run's cycles are) inside the intervals ``stalls`` [s]."""
    spans = np.asarray(spans, dtype=float).reshape(-1, 2)
    inside = np.zeros(len(spans))
    if not len(spans):
        return inside
    for begin, end in np.asarray(stalls, dtype=float).reshape(-1, 2):
        first = np.searchsorted(spans[:, 1], begin, side="right")
        last = np.searchsorted(spans[:, 0], end, side="left")
        for index in range(first, last):
            start, stop = spans[index]
            inside[index] += max(0.0, min(stop, end) - max(start, begin))
    return inside


class StallProbe:
    """Probe ``cores`` while the block runs; afterwards ``self.cores[core]`` is each
    core's :class:`CoreStalls`::

        with StallProbe([0, 1]) as probe:
            ...  # the runs
        probe.cores[1].stalls
    """

    def __init__(self, cores, period_s: float = PERIOD_S, threshold_s: float = THRESHOLD_S) -> None:
        self.wanted = sorted(set(int(core) for core in cores))
        if not self.wanted:
            raise ValueError("StallProbe needs at least one core")
        if not 0 < threshold_s < period_s:
            raise ValueError(f"need 0 < threshold_s < period_s, got {threshold_s}, {period_s}")
        self.period_ns, self.threshold_ns = round(period_s * 1e9), round(threshold_s * 1e9)
        self.cores: dict[int, CoreStalls] = {}
        self._running: list[tuple[int, subprocess.Popen, Path]] = []
        self._folder: tempfile.TemporaryDirectory | None = None

    def __enter__(self) -> StallProbe:
        program = binary()
        self._folder = tempfile.TemporaryDirectory(prefix="secmpc-stall-probe-")
        for core in self.wanted:
            output = Path(self._folder.name) / f"core{core}.txt"
            arguments = [str(program), str(core), str(self.period_ns), str(self.threshold_ns)]
            process = subprocess.Popen([*arguments, str(output)])
            self._running.append((core, process, output))
        for core, process, output in self._running:  # each has its signal handler
            _wait_started(core, process, output)
        return self

    def __exit__(self, kind, error, trace) -> None:
        try:
            for _, process, _ in self._running:
                if process.poll() is None:
                    process.send_signal(signal.SIGTERM)
            for core, process, output in self._running:
                try:
                    process.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.wait()
                if process.returncode != 0 and kind is None:
                    raise RuntimeError(
                        f"the stall probe of core {core} exited with {process.returncode}"
                    )
                if output.exists():
                    self.cores[core] = parse(output.read_text(), core)
        finally:
            self._running.clear()
            if self._folder is not None:
                self._folder.cleanup()


def _wait_started(core: int, process: subprocess.Popen, output: Path, timeout_s: float = 5.0):
    """Wait for a probe's ``start`` line (raises if it exits or stays silent)."""
    deadline = time.monotonic() + timeout_s
    while not (output.exists() and output.read_text().startswith("start")):
        if process.poll() is not None:
            raise RuntimeError(f"the stall probe of core {core} exited with {process.returncode}")
        if time.monotonic() > deadline:
            process.kill()
            raise RuntimeError(f"the stall probe of core {core} did not start in {timeout_s} s")
        time.sleep(0.005)
