"""Scenario runs over many seeds: success rate, completion time, backtracks, compute.

Runs ``secmpc run SCENARIO`` (MuJoCo physics, or ``--kinematic``) for seeds S..S+N−1
(``--first-seed S --seeds N``, default 0..9) under each intervention set, on the honest
clock (``--ideal-clock``: free compute) with measurement noise ``--noise SIGMA``, with
one controller whose solvers are built (and compiled) before the first run, so cycle
times exclude compilation. Reports, per intervention set: the success rate, completion
time (mean ± std over successful runs), backtracks per run, the unintended collisions
(summed over runs, and the runs with any), the smallest clearance, the deadline misses,
for the quadrotor the gates passed and missed, the runs without a miss and the crashes,
and the distribution over all cycles of the whole-cycle and per-sub-problem compute
times (median, p99, max).

Every (intervention set, seed) is one trial. This is a success-rate study: the trials
fan out to all cores by default, and its cycle times are then those of a shared machine
(``secmpc bench cycle`` measures compute on one pinned core).
"""

from __future__ import annotations

import argparse

import numpy as np

from secmpc_casadi import arguments
from secmpc_casadi.benchmarks import report
from secmpc_casadi.benchmarks.timing_speed import measure_calibration
from secmpc_casadi.benchmarks.trials import run_trials
from secmpc_casadi.sims import pick_place_run, pushing_run, quadrotor_run
from secmpc_casadi.sims.harness import Clock, distribution
from secmpc_casadi.sims.scenario import run_scenario

DESCRIPTION = "scenarios over seeds: success rate, completion time, backtracks, cycle times"
QUICK_SEEDS, QUICK_INTERVENTIONS, QUICK_DURATION_S = 2, "none", 10.0
QUICK = (
    f"{QUICK_SEEDS} seeds, interventions {QUICK_INTERVENTIONS!r} only, {QUICK_DURATION_S:g} s runs"
)
PARALLEL = True
MEASURES_TIME = True
SUBPROBLEMS = ("waypoints", "timing", "short_path")

SCENARIOS = {
    scenario.name: scenario
    for scenario in (pushing_run.SCENARIO, pick_place_run.SCENARIO, quadrotor_run.SCENARIO)
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the study."""
    parser.add_argument("--scenario", choices=list(SCENARIOS), default="pushing")
    parser.add_argument(
        "--seeds", type=arguments.positive_int, default=10, help="how many seeds N (default 10)"
    )
    parser.add_argument(
        "--first-seed",
        type=arguments.non_negative_int,
        default=0,
        help="the first seed S: seeds S..S+N−1 (default 0)",
    )
    parser.add_argument(
        "--noise",
        type=arguments.non_negative_float,
        default=0.0,
        help="measurement noise σ, as for secmpc run (default 0)",
    )
    parser.add_argument(
        "--ideal-clock", action="store_true", help="free compute (default: the honest clock)"
    )
    parser.add_argument(
        "--interventions",
        default="none;default;all",
        help="';'-separated intervention sets, each as for secmpc run (default %(default)s)",
    )
    parser.add_argument("--duration", type=float, default=30.0, help="time limit per run [s]")
    parser.add_argument(
        "--kinematic", action="store_true", help="perfect tracking instead of MuJoCo physics"
    )


#: this process's controllers, one per (scenario, kinematic), built and compiled once.
_CONTROLLERS: dict[tuple[str, bool], object] = {}


def controller(name: str, kinematic: bool):
    """The prepared controller of scenario ``name`` in this process (built on first use)."""
    if (name, kinematic) not in _CONTROLLERS:
        mpc = SCENARIOS[name].controller(kinematic)
        mpc.prepare()
        _CONTROLLERS[name, kinematic] = mpc
    return _CONTROLLERS[name, kinematic]


def trial(spec: tuple[str, str, int, float, bool, float, bool]) -> dict:
    """One run ``(scenario, interventions, seed, duration, kinematic, noise, ideal)``:
    its summary and the compute time of every cycle and sub-problem solve."""
    name, label, seed, duration, kinematic, noise, ideal = spec
    scenario = SCENARIOS[name]
    mpc = controller(name, kinematic)
    interventions = scenario.parse_interventions(label)
    clock = Clock(realtime=not ideal)
    outcome, _, world = run_scenario(
        scenario, seed, interventions, duration, kinematic, mpc, clock=clock, noise=noise
    )
    return {
        "summary": scenario.summarize(outcome, world),
        "cycle_ms": list(outcome.cycle_ms),
        "subproblem_ms": {key: list(outcome.subproblem_ms[key]) for key in SUBPROBLEMS},
    }


def run(args: argparse.Namespace) -> dict:
    """Run every intervention set over the seeds and print one row per set."""
    seeds = QUICK_SEEDS if args.quick else args.seeds
    labels = (QUICK_INTERVENTIONS if args.quick else args.interventions).split(";")
    duration = QUICK_DURATION_S if args.quick else args.duration
    scenario = SCENARIOS[args.scenario]
    for label in labels:
        scenario.parse_interventions(label)  # a bad set fails before any run
    report.status(f"building the {args.scenario} controller (compiled once, then cached)")
    controller(args.scenario, args.kinematic)
    calibration = measure_calibration(args.quick)
    first = 0 if args.quick else args.first_seed
    noise = 0.0 if args.quick else args.noise
    specs = [
        (args.scenario, label, seed, duration, args.kinematic, noise, args.ideal_clock)
        for label in labels
        for seed in range(first, first + seeds)
    ]
    outcomes = run_trials(
        trial, specs, workers=args.workers, executor=args.executor, description=args.scenario
    )
    results, rows = {}, []
    for index, label in enumerate(labels):
        mine = outcomes[index * seeds : (index + 1) * seeds]
        runs = [outcome["summary"] for outcome in mine]
        cycles = [value for outcome in mine for value in outcome["cycle_ms"]]
        sub = {key: [v for o in mine for v in o["subproblem_ms"][key]] for key in SUBPROBLEMS}
        times = [r["completion_time"] for r in runs if r["success"]]
        item = {
            "success_rate": sum(r["success"] for r in runs) / len(runs),
            "completion_time_mean": float(np.mean(times)) if times else None,
            "completion_time_std": float(np.std(times)) if times else None,
            "backtracks_mean": float(np.mean([r["backtracks"] for r in runs])),
            "collisions_total": int(sum(r.get("collisions", 0) for r in runs)),
            "runs_with_collisions": int(sum(r.get("collisions", 0) > 0 for r in runs)),
            "min_clearance_m": _smallest(r.get("min_clearance_m") for r in runs),
            "deadline_misses_total": int(sum(r.get("deadline_misses", 0) for r in runs)),
            "cycle_ms": distribution(cycles),
            "subproblem_ms": {name: distribution(values) for name, values in sub.items()},
            "runs": runs,
        }
        if args.scenario == "quadrotor_gates":
            item["gates_passed_mean"] = float(np.mean([r["gates_passed"] for r in runs]))
            item["gate_misses_total"] = int(sum(r["gate_misses"] for r in runs))
            item["runs_without_miss"] = int(sum(r["gate_misses"] == 0 for r in runs))
            item["crashes"] = int(sum(bool(r.get("crashed")) for r in runs))
        results[label] = item
        time_text = (
            f"{item['completion_time_mean']:.2f} ± {item['completion_time_std']:.2f}"
            if times
            else "-"
        )
        gates = (
            f"{item['gates_passed_mean']:.1f} / {item['gate_misses_total']} / "
            f"{item['runs_without_miss']} / {item['crashes']}"
            if "gates_passed_mean" in item
            else "-"
        )
        clearance = item["min_clearance_m"]
        cycle = item["cycle_ms"]
        rows.append(
            [
                label,
                f"{sum(r['success'] for r in runs)}/{len(runs)}",
                time_text,
                f"{item['backtracks_mean']:.1f}",
                f"{item['collisions_total']} / {item['runs_with_collisions']}",
                "-" if clearance is None else f"{1000 * clearance:.1f}",
                str(item["deadline_misses_total"]),
                gates,
                f"{report.number(cycle['median'])} / {report.number(cycle['p99'], 1)} / "
                f"{report.number(cycle['max'], 1)}",
                *(
                    f"{report.number(item['subproblem_ms'][key]['median'])} / "
                    f"{report.number(item['subproblem_ms'][key]['p99'])}"
                    for key in SUBPROBLEMS
                ),
            ]
        )
    table = report.markdown_table(
        [
            "interventions",
            "success",
            "completion [s]",
            "backtracks/run",
            "collisions / runs with",
            "min clearance [mm]",
            "deadline misses",
            "gates/run / misses / runs without miss / crashes",
            "cycle median / p99 / max [ms]",
            "waypoints median / p99",
            "timing median / p99",
            "short path median / p99",
        ],
        rows,
    )
    world = "kinematic" if args.kinematic else "MuJoCo"
    clock_text = "ideal clock" if args.ideal_clock else "honest clock"
    print(
        f"{args.scenario} ({world}, {clock_text}, noise {noise:g}), seeds {first}–"
        f"{first + seeds - 1}, {duration:g} s per run, "
        f"{args.workers} worker(s): cycle times of a shared machine when workers > 1"
    )
    print(table)
    return {
        "scenario": args.scenario,
        "seeds": seeds,
        "first_seed": first,
        "noise": noise,
        "realtime": not args.ideal_clock,
        "kinematic": args.kinematic,
        "duration_s": duration,
        "workers": args.workers,
        "calibration_ms": calibration,
        "results": results,
        "markdown": table,
    }


def _smallest(values) -> float | None:
    """The smallest of the values that are numbers (None when there is none)."""
    numbers = [float(value) for value in values if value is not None]
    return min(numbers) if numbers else None
