"""User-style tasks over random scenes: completion against the open-loop optimum, stalls.

Runs each task file of ``examples/tasks/`` (or the files given with ``--task``) as
``secmpc run PATH --kinematic`` would: the module's ``build()``, a scene from
``sample_parameters(rng)`` per seed 0..N−1, the robot at ``INITIAL_CONFIGURATION`` in a
perfect-tracking world, the module's controller options (``options()``, default
``SecMPCOptions()``). The ideal clock makes every run deterministic (compute is free, the
time budgets are off), so the document is the same for any number of workers; the cycle
times are still measured (with several workers, those of a shared machine: ``secmpc
bench cycle`` measures compute on one pinned core).

Reported per task, over its scenes:

- **completion**: the run's ``completion_time`` (when the final hold began) against the
  **open-loop optimum**: Σ τ of the timing problem (the controller's own costs) through
  the first feasible waypoints of the run, from the start at rest. The ratio shows a
  stall; re-planning that follows a better waypoint chain may also finish below 1;
- **stalls**: the longest time a phase waited with its waypoint constraint φ̂ within the
  waypoint tolerance θ̂ at the measured state (the log's ``extra_waypoint_violation``)
  without progressing, summed over the cycles of one visit of the phase;
- progressions, backtracks, missed waypoints, and the whole-cycle compute time (median,
  p99, max over all cycles of all scenes).

Targets: every scene finishes; median ratio ≤ 1.3 and worst ≤ 2; no wait over 1 s.
``--variants`` runs the same scenes under other controller options (the candidates of
issue 14, see :data:`VARIANTS`), each against its own open-loop optimum.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from secmpc_casadi.benchmarks import report
from secmpc_casadi.benchmarks.trials import run_trials
from secmpc_casadi.cycle import SecMPC, SecMPCOptions
from secmpc_casadi.exceptions import InvalidInputError
from secmpc_casadi.sims.harness import Clock, distribution
from secmpc_casadi.sims.scenario import run_scenario
from secmpc_casadi.sims.task_run import WAYPOINT_VIOLATION, task_scenario
from secmpc_casadi.task_module import load_task_module
from secmpc_casadi.timing import TimingProblem

DESCRIPTION = "user-style task files over random scenes: completion vs open-loop optimum, stalls"
#: the example task files, in the checkout
TASKS_DIR = Path(__file__).resolve().parents[1] / "examples" / "tasks"
QUICK_TASK, QUICK_SEEDS = "via_point", 1
QUICK = f"the {QUICK_TASK} task, {QUICK_SEEDS} scene"
PARALLEL = True
MEASURES_TIME = True

TARGET_MEDIAN_RATIO, TARGET_WORST_RATIO, TARGET_WAIT_S = 1.3, 2.0, 1.0


def _replace_waypoints(options: SecMPCOptions, **changes) -> SecMPCOptions:
    return dataclasses.replace(options, waypoints=dataclasses.replace(options.waypoints, **changes))


def _unheld(options: SecMPCOptions) -> SecMPCOptions:
    return dataclasses.replace(options, hold_reached_waypoint=False, hold_within_s=0.0)


#: controller variants of ``--variants``: name -> (options -> options). ``default`` is
#: the task's own options; ``no_hold`` is Algorithm 1 without the hold of the waypoints
#: (the default before issue 14), ``hold_by_time`` and ``hold_when_reached`` each of
#: its two triggers alone, and the other candidates of the issue are measured alone.
VARIANTS: dict[str, Callable[[SecMPCOptions], SecMPCOptions]] = {
    "default": lambda options: options,
    "no_hold": _unheld,
    "hold_by_time": lambda options: dataclasses.replace(options, hold_reached_waypoint=False),
    "hold_when_reached": lambda options: dataclasses.replace(options, hold_within_s=0.0),
    "progress_when_reached": lambda options: dataclasses.replace(
        _unheld(options), progress_when_reached=True
    ),
    "proximal_10": lambda options: _replace_waypoints(
        _unheld(options), waypoint_proximal_weight=10.0
    ),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the suite."""
    parser.add_argument(
        "--task",
        action="append",
        metavar="PATH.py",
        help=f"a task file (repeat for more; default: every file of {TASKS_DIR})",
    )
    parser.add_argument("--seeds", type=int, default=10, help="how many scenes N (default 10)")
    parser.add_argument(
        "--first-seed", type=int, default=0, help="the first scene S: scenes S..S+N−1 (default 0)"
    )
    parser.add_argument("--duration", type=float, default=30.0, help="time limit per run [s]")
    parser.add_argument(
        "--variants",
        default="default",
        help=f"comma-separated controller variants, of: {', '.join(VARIANTS)} (default "
        "%(default)s)",
    )


def task_files(args: argparse.Namespace) -> list[str]:
    """The task files to run (``--quick``: one)."""
    if args.task:
        return list(args.task)
    if args.quick:
        return [str(TASKS_DIR / f"{QUICK_TASK}.py")]
    files = sorted(str(path) for path in TASKS_DIR.glob("*.py"))
    if not files:
        raise InvalidInputError(
            f"no task files in {TASKS_DIR} (the examples of a source checkout); give --task PATH"
        )
    return files


#: this process's controllers, one per (task file, variant), built and compiled once.
_CONTROLLERS: dict[tuple[str, str], tuple] = {}


def controller(path: str, variant: str):
    """The (scenario, prepared controller) of a task file under a variant."""
    key = (path, variant)
    if key not in _CONTROLLERS:
        scenario = task_scenario(load_task_module(path))
        mpc = scenario.controller(True)
        options = VARIANTS[variant](mpc.options)
        if options != mpc.options:
            mpc.close()
            mpc = SecMPC(mpc.problem, options)
        mpc.prepare()
        _CONTROLLERS[key] = (scenario, mpc)
    return _CONTROLLERS[key]


def open_loop_s(mpc: SecMPC, q0: np.ndarray, waypoints: np.ndarray) -> float:
    """Σ τ of the timing problem through ``waypoints`` from ``q0`` at rest (the
    controller's timing options, no time budget)."""
    problem = TimingProblem(len(waypoints), mpc.problem.nq, mpc.options.timing)
    result = problem.solve(q0, np.zeros_like(q0), waypoints, time_budget_s=math.inf)
    return float(np.sum(result.tau))


def longest_wait_s(phases: np.ndarray, violations: np.ndarray, tolerance: float, period: float):
    """(longest wait [s], its phase): per visit of a phase, the time its waypoint
    constraint held within ``tolerance`` before the phase changed."""
    longest, where = 0.0, None
    start = 0
    for end in range(1, len(phases) + 1):
        if end == len(phases) or phases[end] != phases[start]:
            held = np.asarray(violations[start:end]) <= tolerance
            wait = float(np.count_nonzero(held)) * period
            if wait > longest:
                longest, where = wait, int(phases[start])
            start = end
    return longest, where


def _recording(scenario, first: list):
    """The scenario, also keeping the first feasible phase-1 waypoints in ``first``."""
    inner = scenario.log_extra

    def log_extra(mpc: SecMPC):
        columns = inner(mpc) if inner is not None else None

        def record(report, measurement) -> dict:
            result = report.waypoints_result
            if not first and report.phase == 1 and result is not None and result.feasible:
                first.append(report.waypoints.copy())
            return columns(report, measurement) if columns is not None else {}

        return record

    return dataclasses.replace(scenario, log_extra=log_extra)


def trial(spec: tuple[str, str, int, float]) -> dict:
    """One run ``(task file, variant, seed, duration)``: its summary and the metrics."""
    path, variant, seed, duration = spec
    scenario, mpc = controller(path, variant)
    first: list[np.ndarray] = []
    outcome, _, _ = run_scenario(
        _recording(scenario, first), seed, (), duration, True, mpc, clock=Clock(realtime=False)
    )
    q0 = load_task_module(path).initial_configuration(mpc.problem)
    optimum = open_loop_s(mpc, q0, first[0]) if first else None
    log = outcome.log
    phases = log.column("phase")
    violations = log.column(f"extra_{WAYPOINT_VIOLATION}")
    active = phases <= mpc.problem.num_phases
    wait, wait_phase = longest_wait_s(
        phases[active],
        violations[active],
        mpc.options.waypoint_tolerance,
        mpc.options.cycle_period_s,
    )
    summary = outcome.summary()
    done = summary["completion_time"]
    return {
        "task": Path(path).stem,
        "variant": variant,
        "seed": seed,
        "success": summary["success"],
        "completion_s": done,
        "open_loop_s": optimum,
        "ratio": done / optimum if done is not None and optimum else None,
        "longest_wait_s": wait,
        "longest_wait_phase": wait_phase,
        "phase_progressions": summary["phase_progressions"],
        "backtracks": summary["backtracks"],
        "missed_waypoints": summary["missed_waypoints"],
        "fallbacks": summary["fallbacks"],
        "cycle_ms": list(outcome.cycle_ms),
    }


def _aggregate(runs: list[dict]) -> dict:
    ratios = [run["ratio"] for run in runs if run["ratio"] is not None]
    times = [run["completion_s"] for run in runs if run["success"]]
    cycles = [value for run in runs for value in run["cycle_ms"]]
    return {
        "scenes": len(runs),
        "finished": sum(run["success"] for run in runs),
        "completion_s_median": float(np.median(times)) if times else None,
        "open_loop_s_median": float(np.median([r["open_loop_s"] for r in runs if r["open_loop_s"]]))
        if any(r["open_loop_s"] for r in runs)
        else None,
        "ratio_median": float(np.median(ratios)) if ratios else None,
        "ratio_worst": float(np.max(ratios)) if ratios else None,
        "longest_wait_s": float(max(run["longest_wait_s"] for run in runs)),
        "progressions_mean": float(np.mean([run["phase_progressions"] for run in runs])),
        "backtracks_total": int(sum(run["backtracks"] for run in runs)),
        "missed_total": int(sum(run["missed_waypoints"] for run in runs)),
        "cycle_ms": distribution(cycles),
    }


def _targets(item: dict) -> dict:
    finished = item["finished"] == item["scenes"]
    median, worst = item["ratio_median"], item["ratio_worst"]
    return {
        "all_finish": finished,
        "median_ratio": median is not None and median <= TARGET_MEDIAN_RATIO,
        "worst_ratio": worst is not None and worst <= TARGET_WORST_RATIO,
        "no_wait": item["longest_wait_s"] <= TARGET_WAIT_S,
    }


def run(args: argparse.Namespace) -> dict:
    """Every task under every variant over the seeds; one table row per (task, variant)."""
    files = task_files(args)
    variants = [name.strip() for name in args.variants.split(",") if name.strip()]
    unknown = [name for name in variants if name not in VARIANTS]
    if unknown:
        raise InvalidInputError(f"unknown variants {unknown}; choose from {', '.join(VARIANTS)}")
    seeds = QUICK_SEEDS if args.quick else args.seeds
    first = 0 if args.quick else args.first_seed
    for path in files:  # a bad task file fails before any run, and every solver compiles once
        for variant in variants:
            report.status(f"building {Path(path).stem} ({variant}): compiled once, then cached")
            controller(path, variant)
    specs = [
        (path, variant, seed, args.duration)
        for path in files
        for variant in variants
        for seed in range(first, first + seeds)
    ]
    outcomes = run_trials(
        trial, specs, workers=args.workers, executor=args.executor, description="tasks"
    )
    results: dict[str, dict] = {}
    rows = []
    for path in files:
        name = Path(path).stem
        results[name] = {}
        for variant in variants:
            runs = [o for o in outcomes if o["task"] == name and o["variant"] == variant]
            item = _aggregate(runs)
            item["targets"] = _targets(item)
            item["runs"] = [{k: v for k, v in run.items() if k != "cycle_ms"} for run in runs]
            results[name][variant] = item
            cycle = item["cycle_ms"]
            rows.append(
                [
                    name,
                    variant,
                    f"{item['finished']}/{item['scenes']}",
                    report.number(item["completion_s_median"]),
                    report.number(item["open_loop_s_median"]),
                    f"{report.number(item['ratio_median'])} / {report.number(item['ratio_worst'])}",
                    report.number(item["longest_wait_s"]),
                    f"{item['progressions_mean']:.1f}",
                    str(item["backtracks_total"]),
                    f"{report.number(cycle['median'])} / {report.number(cycle['p99'], 1)} / "
                    f"{report.number(cycle['max'], 1)}",
                    "met"
                    if all(item["targets"].values())
                    else "MISSED: "
                    + ", ".join(key for key, ok in item["targets"].items() if not ok),
                ]
            )
    table = report.markdown_table(
        [
            "task",
            "variant",
            "finished",
            "completion median [s]",
            "open-loop median [s]",
            "ratio median / worst",
            "longest wait [s]",
            "progressions/run",
            "backtracks",
            "cycle median / p99 / max [ms]",
            "targets",
        ],
        rows,
    )
    print(
        f"{len(files)} task(s), {seeds} scene(s) each, ideal clock, {args.duration:g} s limit; "
        f"targets: all finish, ratio median ≤ {TARGET_MEDIAN_RATIO}, worst ≤ "
        f"{TARGET_WORST_RATIO}, wait ≤ {TARGET_WAIT_S} s"
    )
    print(table)
    return {
        "tasks": [Path(path).stem for path in files],
        "variants": variants,
        "seeds": seeds,
        "first_seed": first,
        "duration_s": args.duration,
        "targets": {
            "median_ratio": TARGET_MEDIAN_RATIO,
            "worst_ratio": TARGET_WORST_RATIO,
            "wait_s": TARGET_WAIT_S,
        },
        "results": results,
        "markdown": table,
    }
