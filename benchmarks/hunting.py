"""Waypoint hunting: full-sequence timing MPC vs five successive 1-waypoint approaches.

A point mass tracks the MPC reference exactly and must pass K = 5 waypoints in R³
(time_cost = ctrl_cost = 1, MPC every 0.1 s, cutoff ε = 0.1 s, a waypoint counts when
passed within 1e-2 in the ∞-norm, else the MPC loops back). The waypoint being
approached jumps as a Poisson process (rate λ, Gaussian step σ per coordinate). The
full-sequence MPC sees all remaining waypoints; the baseline sees only the next one and
plans to stop there. Reported: total time per trial (60 s for a trial that does not
finish), mean ± std over trials, for the four cases {random, aligned} × {static,
perturbed}, or for one case chosen with --layout/--rate/--sigma.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from secmpc_casadi.problems.hunting import Layout, sample_waypoints
from secmpc_casadi.sims.point_mass import run_hunting
from secmpc_casadi.timing_mpc import TimingMPC, TimingMPCOptions

DESCRIPTION = "full-sequence timing MPC vs 1-waypoint approaches through 5 perturbed waypoints"

PERTURBED_RATE_HZ = 10.0
PERTURBED_SIGMA = 0.02


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the study."""
    parser.add_argument("--trials", type=int, default=20, help="trials per case (default 20)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument(
        "--layout",
        choices=[item.value for item in Layout],
        default=None,
        help="run only this layout (default: both)",
    )
    parser.add_argument(
        "--rate",
        type=float,
        default=None,
        help=f"perturbation rate λ [1/s]; runs one case (default {PERTURBED_RATE_HZ})",
    )
    parser.add_argument(
        "--sigma",
        type=float,
        default=None,
        help=f"perturbation step σ per coordinate (default {PERTURBED_SIGMA})",
    )
    parser.add_argument("--time-limit", type=float, default=60.0, help="seconds per trial")
    parser.add_argument("--cutoff", type=float, default=0.1, help="timing cutoff ε [s]")
    parser.add_argument("--tolerance", type=float, default=1e-2, help="waypoint tolerance")
    parser.add_argument("--cycle", type=float, default=0.1, help="MPC period [s]")


def _cases(args: argparse.Namespace) -> dict[str, tuple[str, float, float]]:
    layouts = [args.layout] if args.layout else [item.value for item in Layout]
    if args.rate is not None or args.sigma is not None:
        rate = PERTURBED_RATE_HZ if args.rate is None else args.rate
        sigma = PERTURBED_SIGMA if args.sigma is None else args.sigma
        kind = "static" if rate == 0 or sigma == 0 else "perturbed"
        return {f"{layout}-{kind}": (layout, rate, sigma) for layout in layouts}
    cases = {}
    for layout in layouts:
        cases[f"{layout}-static"] = (layout, 0.0, 0.0)
        cases[f"{layout}-perturbed"] = (layout, PERTURBED_RATE_HZ, PERTURBED_SIGMA)
    return cases


def _summary(outcomes: list) -> dict:
    times = [outcome.total_time for outcome in outcomes]
    solve = np.concatenate([outcome.solve_ms for outcome in outcomes] or [np.zeros(0)])
    return {
        "times": times,
        "mean": float(np.mean(times)),
        "std": float(np.std(times)),
        "completed": int(sum(outcome.completed for outcome in outcomes)),
        "loop_backs_mean": float(np.mean([outcome.loop_backs for outcome in outcomes])),
        "solve_ms_median": float(np.median(solve)) if solve.size else None,
    }


def run(args: argparse.Namespace) -> dict:
    """Run every case; both methods see the same waypoints and the same perturbations."""
    base = TimingMPCOptions(cutoff_s=args.cutoff, waypoint_tolerance=args.tolerance)
    methods = {"full": base, "one_phase": dataclasses.replace(base, lookahead=1)}
    controllers: dict[str, TimingMPC] = {}
    results = {}
    for case_index, (name, (layout, rate, sigma)) in enumerate(_cases(args).items()):
        outcomes: dict[str, list] = {method: [] for method in methods}
        for trial in range(args.trials):
            seed = (args.seed, case_index, trial)
            waypoints = sample_waypoints(layout, np.random.default_rng(seed))
            for method, options in methods.items():
                mpc = controllers.get(method)
                if mpc is None:  # one controller per method: its solvers are built once
                    mpc = controllers[method] = TimingMPC(waypoints, options)
                    mpc.prepare()
                mpc.reset()
                mpc.set_waypoints(waypoints)
                perturbation_rng = np.random.default_rng((*seed, 1))
                outcomes[method].append(
                    run_hunting(mpc, perturbation_rng, rate, sigma, args.cycle, args.time_limit)
                )
        results[name] = {method: _summary(outcomes[method]) for method in methods}
        full, single = results[name]["full"], results[name]["one_phase"]
        change = 100.0 * (full["mean"] - single["mean"]) / single["mean"]
        results[name]["change_percent"] = change
        print(
            f"{name:18s} full {full['mean']:6.2f} ± {full['std']:4.2f} s "
            f"({full['completed']}/{args.trials} done)   one-phase {single['mean']:6.2f} ± "
            f"{single['std']:4.2f} s ({single['completed']}/{args.trials} done)   {change:+.0f}%"
        )
    return {
        "cases": results,
        "settings": {
            "trials": args.trials,
            "seed": args.seed,
            "time_limit_s": args.time_limit,
            "cutoff_s": args.cutoff,
            "waypoint_tolerance": args.tolerance,
            "cycle_s": args.cycle,
            "time_cost": base.timing.time_cost,
            "ctrl_cost": base.timing.ctrl_cost,
        },
    }
