"""Cycle compute on the honest clock: every scenario × intervention set × seed.

Runs ``pushing``, ``pick_place`` and ``quadrotor_gates`` (MuJoCo physics, or
``--kinematic``) under each intervention set for seeds 0..N−1, on the honest clock (the
world moves while the controller computes; a cycle over the 30 ms period is late and
skipped boundaries are deadline misses), pinned to one core. One controller per
scenario is built and compiled before its first run, so cycle times exclude
compilation.

Reports per scenario and intervention set: the whole-cycle compute (median, p99, max),
late cycles, deadline misses, the success rate, and per sub-problem the solve time
(median, p99, max) and the median iterations. Every report states the machine's speed,
measured in the same run: the median warm timing solve at K = 5, d = 7
(``calibration_ms``; the targets assume 0.1 ms). Targets, per scenario and set: cycle
median ≤ 2 ms and p99 ≤ 10 ms at that calibration (scaled on a slower machine), max ≤
30 ms and zero deadline misses on any machine.
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from secmpc_casadi.benchmarks.timing_speed import calibration_ms
from secmpc_casadi.sims import pick_place_run, pushing_run, quadrotor_run
from secmpc_casadi.sims.harness import Clock, distribution
from secmpc_casadi.sims.scenario import run_scenario

DESCRIPTION = "cycle compute on the honest clock: scenarios × interventions × seeds"

SCENARIOS = {
    scenario.name: scenario
    for scenario in (pushing_run.SCENARIO, pick_place_run.SCENARIO, quadrotor_run.SCENARIO)
}
INTERVENTION_SETS = ("none", "default", "all")
#: targets at a calibration of CALIBRATION_REFERENCE_MS (median and p99 scale with it).
TARGET_MEDIAN_MS, TARGET_P99_MS, TARGET_MAX_MS = 2.0, 10.0, 30.0
CALIBRATION_REFERENCE_MS = 0.1


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the benchmark."""
    parser.add_argument("--scenarios", nargs="+", choices=list(SCENARIOS), default=list(SCENARIOS))
    parser.add_argument("--seeds", type=int, default=10, help="seeds 0..N−1 (default 10)")
    parser.add_argument(
        "--interventions",
        default=";".join(INTERVENTION_SETS),
        help="';'-separated intervention sets (default %(default)s)",
    )
    parser.add_argument(
        "--duration", type=float, help="time limit per run [s] (default: the scenario's)"
    )
    parser.add_argument(
        "--kinematic", action="store_true", help="perfect tracking instead of MuJoCo"
    )
    parser.add_argument(
        "--compute-scale", type=float, default=1.0, help="factor on measured compute times"
    )
    parser.add_argument(
        "--core", type=int, default=None, help="the core to pin to (default: the last one)"
    )
    parser.add_argument("--no-pin", action="store_true", help="do not pin to one core")
    parser.add_argument(
        "--quick", action="store_true", help="CI size: 1 seed, 6 s runs, a short calibration"
    )


def _pin(core: int | None) -> int | None:
    """Pin this process to one core; returns it (``None`` where affinity is unsupported)."""
    if not hasattr(os, "sched_setaffinity"):
        return None
    cores = sorted(os.sched_getaffinity(0))
    chosen = cores[-1] if core is None else core
    os.sched_setaffinity(0, {chosen})
    return chosen


def _subproblem(times: list[float], iterations: list[int]) -> dict:
    stats = distribution(times)
    return {
        "median_ms": stats["median"],
        "p99_ms": stats["p99"],
        "max_ms": stats["max"],
        "iterations_median": float(np.median(iterations)) if iterations else None,
    }


def run(args: argparse.Namespace) -> dict:
    """Run the grid, print a markdown table, return the JSON document."""
    seeds = 1 if args.quick else args.seeds
    duration = args.duration if args.duration is not None else (6.0 if args.quick else None)
    core = None if args.no_pin else _pin(args.core)
    calibration = calibration_ms(replays=1 if args.quick else 3)
    clock = Clock(realtime=True, compute_scale=args.compute_scale)
    scale = max(calibration / CALIBRATION_REFERENCE_MS, 1.0)
    results: dict[str, dict] = {}
    print(f"calibration: warm timing solve K=5 d=7 median {calibration:.3f} ms; core {core}")
    print(
        "| scenario | interventions | success | cycle median / p99 / max [ms] | late | misses "
        "| waypoints p99 | timing p99 | short path p99 |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for name in args.scenarios:
        scenario = SCENARIOS[name]
        mpc = scenario.controller(args.kinematic)
        mpc.prepare()
        results[name] = {}
        for label in args.interventions.split(";"):
            interventions = scenario.parse_interventions(label)
            cycles, late, misses, successes = [], 0, 0, 0
            times = {"waypoints": [], "timing": [], "short_path": []}
            iterations = {"waypoints": [], "timing": [], "short_path": []}
            for seed in range(seeds):
                outcome, _, world = run_scenario(
                    scenario, seed, interventions, duration, args.kinematic, mpc, clock=clock
                )
                summary = scenario.summarize(outcome, world)
                successes += bool(summary["success"])
                cycles += outcome.cycle_ms
                late += outcome.late_cycles
                misses += outcome.deadline_misses
                for key in times:
                    times[key] += outcome.subproblem_ms[key]
                    iterations[key] += outcome.subproblem_iterations[key]
            cycle = distribution(cycles)
            entry = {
                "cycle_ms": cycle,
                "deadline_misses": misses,
                "late_cycles": late,
                "success": successes / seeds,
                "successes": successes,
                "runs": seeds,
                "cycles": len(cycles),
                "calibration_ms": calibration,
                "targets_met": {
                    "median": cycle["median"] <= TARGET_MEDIAN_MS * scale,
                    "p99": cycle["p99"] <= TARGET_P99_MS * scale,
                    "max": cycle["max"] <= TARGET_MAX_MS,
                    "deadline_misses": misses == 0,
                },
                "subproblems": {key: _subproblem(times[key], iterations[key]) for key in times},
            }
            results[name][label] = entry
            sub = entry["subproblems"]
            print(
                f"| {name} | {label} | {successes}/{seeds} | {cycle['median']:.2f} / "
                f"{cycle['p99']:.2f} / {cycle['max']:.1f} | {late} | {misses} | "
                + " | ".join(
                    f"{sub[key]['p99_ms']:.2f}" if sub[key]["p99_ms"] is not None else "-"
                    for key in ("waypoints", "timing", "short_path")
                )
                + " |"
            )
    return {
        "calibration_ms": calibration,
        "core": core,
        "seeds": seeds,
        "kinematic": args.kinematic,
        "compute_scale": args.compute_scale,
        "targets": {
            "median_ms": TARGET_MEDIAN_MS,
            "p99_ms": TARGET_P99_MS,
            "max_ms": TARGET_MAX_MS,
            "at_calibration_ms": CALIBRATION_REFERENCE_MS,
        },
        "scenarios": results,
    }
