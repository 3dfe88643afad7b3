"""Waypoint hunting: full-sequence timing MPC vs five successive 1-waypoint approaches.

A point mass tracks the MPC reference exactly and must pass K = 5 waypoints in R³
(time_cost = ctrl_cost = 1, MPC every 0.1 s, cutoff ε = 0.1 s, a waypoint counts when
passed within 1e-2 in the ∞-norm, else the MPC loops back). The waypoint being
approached jumps as a Poisson process (rate λ, Gaussian step σ per coordinate). The
full-sequence MPC sees all remaining waypoints; the baseline sees only the next one and
plans to stop there. Reported: total time per trial (60 s for a trial that does not
finish), mean ± std over trials, for the four cases {random, aligned} × {static,
perturbed}, or for one case chosen with --layout/--rate/--sigma.

Each trial (a case and a trial index: its waypoints and perturbations are seeded by
``(--seed, case, trial)``) runs both methods and is independent of every other, so the
trials fan out to ``--workers`` processes and the results do not depend on their number.
Writes ``hunting.png`` (total time per trial and method, every case) into ``--out``.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from secmpc_casadi.benchmarks import report
from secmpc_casadi.benchmarks.trials import run_trials
from secmpc_casadi.problems.hunting import Layout, sample_waypoints
from secmpc_casadi.sims.point_mass import run_hunting
from secmpc_casadi.timing_mpc import TimingMPC, TimingMPCOptions

DESCRIPTION = "full-sequence timing MPC vs 1-waypoint approaches through 5 perturbed waypoints"
QUICK_TRIALS = 2
QUICK = f"{QUICK_TRIALS} trials per case"
FIGURES = ("hunting.png",)
PARALLEL = True
METHODS = ("full", "one_phase")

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
    report.add_out_argument(parser, FIGURES)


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


def _summary(outcomes: list[dict]) -> dict:
    times = [outcome["total_time"] for outcome in outcomes]
    solve = np.concatenate([outcome["solve_ms"] for outcome in outcomes] or [np.zeros(0)])
    return {
        "times": times,
        "mean": float(np.mean(times)),
        "std": float(np.std(times)),
        "completed": int(sum(outcome["completed"] for outcome in outcomes)),
        "loop_backs_mean": float(np.mean([outcome["loop_backs"] for outcome in outcomes])),
        "solve_ms_median": float(np.median(solve)) if solve.size else None,
    }


def _methods(cutoff: float, tolerance: float) -> dict[str, TimingMPCOptions]:
    base = TimingMPCOptions(cutoff_s=cutoff, waypoint_tolerance=tolerance)
    return {"full": base, "one_phase": dataclasses.replace(base, lookahead=1)}


#: this process's controllers, one per (method, cutoff, tolerance): built (and compiled)
#: once, by the parent before the trials fan out and by each worker on its first trial.
_CONTROLLERS: dict[tuple, TimingMPC] = {}


def _controller(method: str, options: TimingMPCOptions, waypoints: np.ndarray) -> TimingMPC:
    key = (method, options.cutoff_s, options.waypoint_tolerance)
    if key not in _CONTROLLERS:
        mpc = TimingMPC(waypoints, options)
        mpc.prepare()
        _CONTROLLERS[key] = mpc
    return _CONTROLLERS[key]


def trial(spec: dict) -> dict:
    """One trial of one case, both methods on the same waypoints and perturbations.

    Args:
        spec: ``seed``, ``case_index``, ``trial``, ``layout``, ``rate``, ``sigma``,
            ``cutoff``, ``tolerance``, ``cycle``, ``time_limit``.

    Returns:
        Per method: ``total_time``, ``completed``, ``loop_backs``, ``solve_ms``.
    """
    seed = (spec["seed"], spec["case_index"], spec["trial"])
    waypoints = sample_waypoints(spec["layout"], np.random.default_rng(seed))
    outcomes = {}
    for method, options in _methods(spec["cutoff"], spec["tolerance"]).items():
        mpc = _controller(method, options, waypoints)
        mpc.reset()
        mpc.set_waypoints(waypoints)
        perturbation_rng = np.random.default_rng((*seed, 1))
        outcome = run_hunting(
            mpc,
            perturbation_rng,
            spec["rate"],
            spec["sigma"],
            spec["cycle"],
            spec["time_limit"],
        )
        outcomes[method] = {
            "total_time": outcome.total_time,
            "completed": outcome.completed,
            "loop_backs": outcome.loop_backs,
            "solve_ms": list(outcome.solve_ms),
        }
    return outcomes


def _plot(results: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cases = list(results)
    figure, axes = plt.subplots(figsize=(1.8 + 1.9 * len(cases), 4.2), layout="constrained")
    width = 0.36
    labels = {"full": "full sequence", "one_phase": "1-waypoint approaches"}
    for offset, method in zip((-width / 2, width / 2), METHODS, strict=True):
        means = [results[case][method]["mean"] for case in cases]
        stds = [results[case][method]["std"] for case in cases]
        positions = np.arange(len(cases)) + offset
        axes.bar(positions, means, width, yerr=stds, capsize=4, alpha=0.75, label=labels[method])
        for position, case in zip(positions, cases, strict=True):
            times = results[case][method]["times"]
            axes.plot(np.full(len(times), position), times, ".", color="black", markersize=4)
    axes.set_xticks(np.arange(len(cases)), cases)
    axes.set_ylabel("total time through 5 waypoints [s]")
    axes.set_title("waypoint hunting: mean ± std over trials (dots: trials)", fontsize=10)
    axes.grid(alpha=0.3, axis="y")
    axes.legend(fontsize=9)
    figure.savefig(path, dpi=120)
    plt.close(figure)


def run(args: argparse.Namespace) -> dict:
    """Run every case; both methods see the same waypoints and the same perturbations."""
    trials = QUICK_TRIALS if args.quick else args.trials
    cases = _cases(args)
    settings = {
        "seed": args.seed,
        "cutoff": args.cutoff,
        "tolerance": args.tolerance,
        "cycle": args.cycle,
        "time_limit": args.time_limit,
    }
    for method, options in _methods(args.cutoff, args.tolerance).items():
        first = next(iter(cases.values()))
        _controller(method, options, sample_waypoints(first[0], np.random.default_rng(0)))
    specs = [
        {
            **settings,
            "case_index": index,
            "trial": number,
            "layout": layout,
            "rate": rate,
            "sigma": sigma,
        }
        for index, (layout, rate, sigma) in enumerate(cases.values())
        for number in range(trials)
    ]
    outcomes = run_trials(
        trial, specs, workers=args.workers, executor=args.executor, description="hunting"
    )
    results, rows = {}, []
    for index, name in enumerate(cases):
        mine = outcomes[index * trials : (index + 1) * trials]
        results[name] = {method: _summary([o[method] for o in mine]) for method in METHODS}
        full, single = results[name]["full"], results[name]["one_phase"]
        change = 100.0 * (full["mean"] - single["mean"]) / single["mean"]
        results[name]["change_percent"] = change
        rows.append(
            [
                name,
                f"{full['mean']:.2f} ± {full['std']:.2f} s ({full['completed']}/{trials} done)",
                f"{single['mean']:.2f} ± {single['std']:.2f} s "
                f"({single['completed']}/{trials} done)",
                f"{change:+.0f} %",
            ]
        )
    table = report.markdown_table(
        ["case", "full sequence", "1-waypoint approaches", "change"], rows
    )
    print(table)
    figure = report.figure_path(args.out, FIGURES[0])
    _plot(results, figure)
    report.status(f"wrote {figure}")
    base = _methods(args.cutoff, args.tolerance)["full"]
    return {
        "cases": results,
        "settings": {
            "trials": trials,
            "seed": args.seed,
            "time_limit_s": args.time_limit,
            "cutoff_s": args.cutoff,
            "waypoint_tolerance": args.tolerance,
            "cycle_s": args.cycle,
            "time_cost": base.timing.time_cost,
            "ctrl_cost": base.timing.ctrl_cost,
            "workers": args.workers,
            "executor": str(args.executor),
        },
        "figure": figure,
        "markdown": table,
    }
