"""``secmpc bench long-run``: one long flight, and whether anything grows or drifts.

Flies the quadrotor through its gates (never done) for 10,000 cycles (5 minutes of
simulated time; ``--quick``: 1,500), kinematic by default (``--mujoco``: physics), on
the honest clock (``--ideal-clock``: free compute), with no per-cycle log kept. Every
``--sample-every`` cycles it samples the process:

- the resident memory (``/proc/self/statm``);
- the open file descriptors (``/proc/self/fd``);
- the mapped files, i.e. the loaded libraries (``/proc/self/maps``), and the threads.

It reports the compute time of the cycles per window of ``--window`` cycles (median,
p99, max; the drift is the last window's median over the second's: the first holds the
warm-up) and the resource growth after the warm-up (the first window): memory in MB,
descriptors, mapped files and threads (all three should not grow at all).
"""

from __future__ import annotations

import argparse
import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from secmpc_casadi.arguments import non_negative_int
from secmpc_casadi.benchmarks import report
from secmpc_casadi.sims import quadrotor_run
from secmpc_casadi.sims.harness import Clock, distribution, run_loop
from secmpc_casadi.sims.scenario import WorldRequest

DESCRIPTION = "a 10,000-cycle quadrotor flight: memory, descriptors, libraries, compute drift"
CYCLES, QUICK_CYCLES = 10_000, 1_500
QUICK = f"{QUICK_CYCLES} cycles"
#: Resident memory growth after the warm-up that the suite flags [MB].
MEMORY_BOUND_MB = 20.0
#: Last-window over second-window median compute time that the suite flags.
DRIFT_BOUND = 1.5


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the suite."""
    parser.add_argument(
        "--cycles", type=non_negative_int, default=CYCLES, help=f"cycles (default {CYCLES})"
    )
    parser.add_argument(
        "--window", type=non_negative_int, default=1000, help="cycles per window (default 1000)"
    )
    parser.add_argument(
        "--sample-every",
        type=non_negative_int,
        default=100,
        help="cycles between resource samples (default 100)",
    )
    parser.add_argument("--seed", type=non_negative_int, default=0, help="scene seed")
    parser.add_argument("--mujoco", action="store_true", help="MuJoCo physics (default kinematic)")
    parser.add_argument("--ideal-clock", action="store_true", help="free compute")


@dataclass
class ResourceSample:
    """The process at one cycle."""

    cycle: int
    rss_mb: float
    descriptors: int
    mapped_files: int
    threads: int


def sample_resources(cycle: int) -> ResourceSample:
    """Resident memory, open descriptors, mapped files and threads of this process
    (Linux ``/proc``)."""
    pages = int(Path("/proc/self/statm").read_text().split()[1])
    rss_mb = pages * os.sysconf("SC_PAGE_SIZE") / 2**20
    descriptors = len(os.listdir("/proc/self/fd"))
    mapped = set()
    for line in Path("/proc/self/maps").read_text().splitlines():
        parts = line.split(maxsplit=5)
        if len(parts) == 6 and parts[5].startswith("/"):
            mapped.add(parts[5])
    return ResourceSample(cycle, rss_mb, descriptors, len(mapped), threading.active_count())


@dataclass
class Sampler:
    """``run_loop``'s ``after_cycle`` hook: a sample every ``every`` cycles."""

    every: int
    samples: list[ResourceSample] = field(default_factory=list)

    def __call__(self, index: int, report) -> None:
        if index % self.every == 0:
            self.samples.append(sample_resources(index))


def long_run(
    cycles: int,
    *,
    sample_every: int = 100,
    seed: int = 0,
    kinematic: bool = True,
    realtime: bool = True,
    mpc=None,
) -> tuple[list[float], list[ResourceSample], dict]:
    """Fly ``cycles`` cycles; returns every cycle's compute time [ms], the resource
    samples and the run's summary."""
    scenario = quadrotor_run.SCENARIO
    if mpc is None:
        mpc = scenario.controller(kinematic)
        mpc.prepare()
    mpc.reset()
    rng = np.random.default_rng(seed)
    parameters = scenario.sample_parameters(rng)
    world = scenario.world(WorldRequest(parameters, (), rng, kinematic, 0.0, mpc))
    sampler = Sampler(max(1, sample_every))
    period = mpc.options.cycle_period_s
    outcome = run_loop(
        mpc,
        world,
        (cycles - 0.5) * period,  # exactly ``cycles`` cycles, unless some are late
        clock=Clock(realtime=realtime),
        observe=scenario.observe_run(),
        keep_log=False,
        after_cycle=sampler,
    )
    sampler.samples.append(sample_resources(len(outcome.cycle_ms)))
    summary = scenario.summarize(outcome, world)
    return list(outcome.cycle_ms), sampler.samples, summary


def analyse(cycle_ms: list[float], samples: list[ResourceSample], window: int) -> dict:
    """Compute-time windows, drift, and resource growth after the first window."""
    window = max(1, window)
    windows = []
    for start in range(0, len(cycle_ms), window):
        values = cycle_ms[start : start + window]
        windows.append({"first_cycle": start, "cycles": len(values), **distribution(values)})
    full = [w for w in windows if w["cycles"] == window] or windows
    reference = full[1] if len(full) > 1 else full[0]
    drift = full[-1]["median"] / reference["median"] if reference["median"] else None
    after = [s for s in samples if s.cycle >= window] or samples[-1:]
    first, last = after[0], samples[-1]
    growth = {
        "rss_mb": last.rss_mb - first.rss_mb,
        "rss_max_mb": max(s.rss_mb for s in after) - first.rss_mb,
        "descriptors": last.descriptors - first.descriptors,
        "mapped_files": last.mapped_files - first.mapped_files,
        "threads": last.threads - first.threads,
    }
    return {
        "windows": windows,
        "drift": drift,
        "growth_after_warmup": growth,
        "warmup_cycles": window,
        "samples": [s.__dict__ for s in samples],
    }


def run(args: argparse.Namespace) -> dict:
    """The flight, the window table and the growth table."""
    cycles = QUICK_CYCLES if args.quick else args.cycles
    kinematic, realtime = not args.mujoco, not args.ideal_clock
    report.status("building the quadrotor controller (compiled once, then cached)")
    mpc = quadrotor_run.SCENARIO.controller(kinematic)
    mpc.prepare()
    start = time.perf_counter()
    cycle_ms, samples, summary = long_run(
        cycles,
        sample_every=args.sample_every,
        seed=args.seed,
        kinematic=kinematic,
        realtime=realtime,
        mpc=mpc,
    )
    wall_s = time.perf_counter() - start
    window = min(args.window, max(1, cycles // 3))
    result = analyse(cycle_ms, samples, window)
    rows = [
        [
            f"{w['first_cycle']}–{w['first_cycle'] + w['cycles'] - 1}",
            report.number(w["median"]),
            report.number(w["p99"]),
            report.number(w["max"], 1),
        ]
        for w in result["windows"]
    ]
    windows_table = report.markdown_table(["cycles", "median [ms]", "p99 [ms]", "max [ms]"], rows)
    growth = result["growth_after_warmup"]
    memory_ok = growth["rss_max_mb"] <= MEMORY_BOUND_MB
    handles_ok = growth["descriptors"] <= 0 and growth["mapped_files"] <= 0
    threads_ok = growth["threads"] <= 0
    drift_ok = result["drift"] is not None and result["drift"] <= DRIFT_BOUND
    growth_table = report.markdown_table(
        ["quantity", f"growth after cycle {window}", "verdict"],
        [
            ["resident memory (max) [MB]", f"{growth['rss_max_mb']:.1f}", _ok(memory_ok)],
            ["resident memory (end) [MB]", f"{growth['rss_mb']:.1f}", ""],
            ["open descriptors", growth["descriptors"], _ok(handles_ok)],
            ["mapped files (libraries)", growth["mapped_files"], _ok(handles_ok)],
            ["threads", growth["threads"], _ok(threads_ok)],
            ["median compute, last / second window", report.number(result["drift"]), _ok(drift_ok)],
        ],
    )
    world = "kinematic" if kinematic else "MuJoCo"
    clock = "honest" if realtime else "ideal"
    print(
        f"long run: quadrotor_gates ({world}, {clock} clock), {len(cycle_ms)} cycles "
        f"({len(cycle_ms) * mpc.options.cycle_period_s:.0f} s simulated) in {wall_s:.0f} s; "
        f"gates passed {summary['gates_passed']}, missed {summary['gate_misses']}"
    )
    print(windows_table)
    print()
    print(growth_table)
    mpc.close()
    return {
        "cycles": len(cycle_ms),
        "kinematic": kinematic,
        "realtime": realtime,
        "wall_s": wall_s,
        "gates_passed": summary["gates_passed"],
        "gate_misses": summary["gate_misses"],
        "deadline_misses": summary["deadline_misses"],
        "memory_ok": memory_ok,
        "handles_ok": handles_ok,
        "threads_ok": threads_ok,
        "drift_ok": drift_ok,
        **result,
        "markdown": windows_table + "\n\n" + growth_table,
    }


def _ok(value: bool) -> str:
    return "ok" if value else "**grows**"
