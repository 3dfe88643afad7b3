"""Solve time of the timing problem: generated-C SQP vs IPOPT on warm-started replays.

For each K (number of waypoints) and dimension d, a replay imitates an MPC loop: a
random problem (waypoints uniform in [−1, 1]^d, start at rest at the origin) is solved
cold, then ``--steps`` times the start state moves δ = 0.03 s along the previous
solution's spline and every waypoint jumps by N(0, 0.01²) per coordinate, each solve
warm-started from the previous one. ``--replays`` such sequences are run per
configuration. Only warm solves are counted; the first replay of each configuration
is a warm-up and is excluded. Target: median ≤ 0.15 ms for K = 5, d = 7 (generated SQP).
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from secmpc_casadi.options import NlpSolverOptions, SolverBackend
from secmpc_casadi.timing import TimingOptions, TimingProblem

DESCRIPTION = "timing-problem solve time vs K and dimension, generated SQP vs IPOPT"
TARGET_MEDIAN_MS = 0.15


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the benchmark."""
    parser.add_argument(
        "--ks",
        type=int,
        nargs="+",
        default=list(range(2, 11)),
        help="numbers of waypoints K (default 2..10)",
    )
    parser.add_argument(
        "--dims", type=int, nargs="+", default=[1, 3, 7], help="dimensions d (default 1 3 7)"
    )
    parser.add_argument(
        "--backends",
        nargs="+",
        default=["sqp-generated", "ipopt"],
        choices=[b.value for b in SolverBackend],
        help="solvers to compare",
    )
    parser.add_argument("--replays", type=int, default=6, help="sequences per configuration")
    parser.add_argument("--steps", type=int, default=40, help="warm solves per sequence")
    parser.add_argument("--seed", type=int, default=0)


def _replay(problem: TimingProblem, rng: np.random.Generator, steps: int):
    K, d = problem.num_waypoints, problem.dimension
    waypoints = rng.uniform(-1.0, 1.0, (K, d))
    x0, v0 = np.zeros(d), np.zeros(d)
    result = problem.solve(x0, v0, waypoints)
    times, iterations, statuses = [], [], []
    for _ in range(steps):
        spline = result.spline()
        shift = min(0.03, 0.5 * result.tau[0])
        x0, v0 = spline.position(shift), spline.velocity(shift)
        waypoints = waypoints + rng.normal(0.0, 0.01, waypoints.shape)
        result = problem.solve(x0, v0, waypoints, warm_start=_shifted(result, shift))
        times.append(result.solve_ms)
        iterations.append(result.iterations)
        statuses.append(result.status.value)
        if not np.all(np.isfinite(result.tau)) or np.any(result.tau <= 0):
            break  # counted as not solved; a new sequence starts
    return times, iterations, statuses


def calibration_ms(replays: int = 3, steps: int = 40, seed: int = 0) -> float:
    """The machine's speed as one figure: the median warm solve of the timing problem at
    K = 5, d = 7 (generated SQP) over ``replays`` replays after a warm-up [ms]. Machines
    of this project's kind measured 0.07 to 0.34 ms."""
    problem = TimingProblem(5, 7, TimingOptions())
    rng = np.random.default_rng((seed, 5, 7))
    _replay(problem, rng, steps)  # warm-up, excluded
    times: list[float] = []
    for _ in range(replays):
        times += _replay(problem, rng, steps)[0]
    return float(np.median(times))


def _shifted(result, shift: float):
    tau = result.tau.copy()
    tau[0] -= shift
    decision = result.decision.copy()
    decision[0] = tau[0]
    return replace(result, tau=tau, decision=decision)


def run(args: argparse.Namespace) -> dict:
    """Time every (backend, K, d); print a table; return the distributions' summaries."""
    rows = []
    for backend in args.backends:
        options = TimingOptions(solver=NlpSolverOptions(backend=SolverBackend(backend)))
        for d in args.dims:
            for K in args.ks:
                problem = TimingProblem(K, d, options)
                rng = np.random.default_rng((args.seed, K, d))
                _replay(problem, rng, args.steps)  # warm-up, excluded
                times, iterations, statuses = [], [], []
                for _ in range(args.replays):
                    t, i, s = _replay(problem, rng, args.steps)
                    times += t
                    iterations += i
                    statuses += s
                times = np.asarray(times)
                row = {
                    "backend": backend,
                    "K": K,
                    "dimension": d,
                    "median_ms": float(np.median(times)),
                    "p99_ms": float(np.percentile(times, 99)),
                    "max_ms": float(np.max(times)),
                    "median_iterations": float(np.median(iterations)),
                    "solved_fraction": float(np.mean([s == "solved" for s in statuses])),
                    "solves": int(times.size),
                }
                rows.append(row)
                print(
                    f"{backend:14s} K={K:2d} d={d}  median {row['median_ms']:7.3f} ms  "
                    f"p99 {row['p99_ms']:7.3f} ms  iterations {row['median_iterations']:4.1f}  "
                    f"solved {100 * row['solved_fraction']:5.1f}%"
                )
    target = next(
        (
            r
            for r in rows
            if r["backend"] == "sqp-generated" and r["K"] == 5 and r["dimension"] == 7
        ),
        None,
    )
    summary = {"rows": rows, "target_median_ms": TARGET_MEDIAN_MS}
    if target is not None:
        summary["target_met"] = target["median_ms"] <= TARGET_MEDIAN_MS
        print(
            f"target K=5 d=7 generated SQP: median {target['median_ms']:.3f} ms "
            f"(target ≤ {TARGET_MEDIAN_MS} ms): {'met' if summary['target_met'] else 'MISSED'}"
        )
    return summary
