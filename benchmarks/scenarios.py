"""Scenario runs over many seeds: success rate, completion time, backtracks, compute.

Runs ``secmpc run SCENARIO`` (MuJoCo physics, or ``--kinematic``) for seeds 0..N−1 under
each intervention set, with one controller whose solvers are built (and compiled) before
the first run, so cycle times exclude compilation. Reports, per intervention set: the
success rate, completion time (mean ± std over successful runs), backtracks per run, for
the quadrotor the gates passed and missed, and the distribution over all cycles of the
whole-cycle and per-sub-problem compute times (median, p99, max).
"""

from __future__ import annotations

import argparse

import numpy as np

from secmpc_casadi.sims import pick_place_run, pushing_run, quadrotor_run
from secmpc_casadi.sims.harness import distribution
from secmpc_casadi.sims.scenario import run_scenario

DESCRIPTION = "scenarios over seeds: success rate, completion time, backtracks, cycle times"

SCENARIOS = {
    scenario.name: scenario
    for scenario in (pushing_run.SCENARIO, pick_place_run.SCENARIO, quadrotor_run.SCENARIO)
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the study."""
    parser.add_argument("--scenario", choices=list(SCENARIOS), default="pushing")
    parser.add_argument("--seeds", type=int, default=10, help="seeds 0..N−1 (default 10)")
    parser.add_argument(
        "--interventions",
        default="none;default;all",
        help="';'-separated intervention sets, each as for secmpc run (default %(default)s)",
    )
    parser.add_argument("--duration", type=float, default=30.0, help="time limit per run [s]")
    parser.add_argument(
        "--kinematic", action="store_true", help="perfect tracking instead of MuJoCo physics"
    )


def run(args: argparse.Namespace) -> dict:
    """Run every intervention set over the seeds and print one line per set."""
    scenario = SCENARIOS[args.scenario]
    mpc = scenario.controller(args.kinematic)
    mpc.prepare()
    results = {}
    for label in args.interventions.split(";"):
        interventions = scenario.parse_interventions(label)
        runs, cycles = [], []
        sub = {"waypoints": [], "timing": [], "short_path": []}
        for seed in range(args.seeds):
            outcome, _, world = run_scenario(
                scenario, seed, interventions, args.duration, args.kinematic, mpc
            )
            summary = scenario.summarize(outcome, world)
            runs.append(summary)
            cycles.extend(outcome.cycle_ms)
            for name, values in outcome.subproblem_ms.items():
                sub[name].extend(values)
        times = [r["completion_time"] for r in runs if r["success"]]
        item = {
            "success_rate": sum(r["success"] for r in runs) / len(runs),
            "completion_time_mean": float(np.mean(times)) if times else None,
            "completion_time_std": float(np.std(times)) if times else None,
            "backtracks_mean": float(np.mean([r["backtracks"] for r in runs])),
            "cycle_ms": distribution(cycles),
            "subproblem_ms": {name: distribution(values) for name, values in sub.items()},
            "runs": runs,
        }
        if args.scenario == "quadrotor_gates":
            item["gates_passed_mean"] = float(np.mean([r["gates_passed"] for r in runs]))
            item["gate_misses_total"] = int(sum(r["gate_misses"] for r in runs))
        results[label] = item
        time_text = (
            f"{item['completion_time_mean']:.2f} ± {item['completion_time_std']:.2f} s"
            if times
            else "-"
        )
        extra = (
            f", gates {item['gates_passed_mean']:.1f}/run, misses {item['gate_misses_total']}"
            if "gates_passed_mean" in item
            else ""
        )
        print(
            f"{label:>8}: success {item['success_rate'] * 100:.0f}% ({len(runs)} seeds), "
            f"completion {time_text}, backtracks {item['backtracks_mean']:.1f}/run{extra}, "
            f"cycle {item['cycle_ms']['median']:.2f} ms median, "
            f"{item['cycle_ms']['p99']:.1f} p99"
        )
        for name, stats in item["subproblem_ms"].items():
            if stats["median"] is not None:
                print(
                    f"          {name:>10}: {stats['median']:.2f} ms median, {stats['p99']:.2f} p99"
                )
    return {
        "scenario": args.scenario,
        "seeds": args.seeds,
        "kinematic": args.kinematic,
        "results": results,
    }
