"""Solve time of the timing problem: generated-C SQP vs IPOPT on warm-started replays.

For each K (number of waypoints) and dimension d, a replay imitates an MPC loop: a
random problem (waypoints uniform in [−1, 1]^d, start at rest at the origin) is solved
cold, then ``--steps`` times the start state moves δ = 0.03 s along the previous
solution's spline and every waypoint jumps by N(0, 0.01²) per coordinate, each solve
warm-started from the previous one. ``--replays`` such sequences are run per
configuration. Only warm solves are counted; the first replay of each configuration
is a warm-up and is excluded. Target: median ≤ 0.15 ms for K = 5, d = 7 (generated SQP).

Every configuration is one trial. The suite measures compute time, so it runs on one
worker pinned to one core unless ``--workers`` says otherwise (trials that share cores
distort each other's times). Writes ``timing.png`` (median and p99 against K) into
``--out``.
"""

from __future__ import annotations

import argparse
import functools
from contextlib import nullcontext
from dataclasses import replace

import numpy as np

from secmpc_casadi.benchmarks import report
from secmpc_casadi.benchmarks.trials import pinned, run_trials
from secmpc_casadi.options import NlpSolverOptions, SolverBackend
from secmpc_casadi.timing import TimingOptions, TimingProblem

DESCRIPTION = "timing-problem solve time vs K and dimension, generated SQP vs IPOPT"
TARGET_MEDIAN_MS = 0.15
QUICK_KS, QUICK_DIMS, QUICK_REPLAYS, QUICK_STEPS = (2, 5), (7,), 2, 20
QUICK = (
    f"K in {QUICK_KS}, d in {QUICK_DIMS}, generated SQP only, {QUICK_REPLAYS} replays of "
    f"{QUICK_STEPS} steps"
)
FIGURES = ("timing.png",)
PARALLEL = True
DEFAULT_WORKERS = 1
MEASURES_TIME = True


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
    report.add_out_argument(parser, FIGURES)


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
    problem = _calibration_problem()
    rng = np.random.default_rng((seed, 5, 7))
    _replay(problem, rng, steps)  # warm-up, excluded
    times: list[float] = []
    for _ in range(replays):
        times += _replay(problem, rng, steps)[0]
    return float(np.median(times))


@functools.cache
def _calibration_problem() -> TimingProblem:
    """This process's calibration problem (built, or loaded from the cache, once)."""
    return TimingProblem(5, 7, TimingOptions())


def measure_calibration(quick: bool = False) -> float:
    """:func:`calibration_ms` as every suite that measures compute time reports it: one
    replay with ``quick``, three otherwise [ms]."""
    return calibration_ms(replays=1 if quick else 3)


def _shifted(result, shift: float):
    tau = result.tau.copy()
    tau[0] -= shift
    decision = result.decision.copy()
    decision[0] = tau[0]
    return replace(result, tau=tau, decision=decision)


#: this process's problems, one per (backend, K, d): built (and compiled) once.
_PROBLEMS: dict[tuple[str, int, int], TimingProblem] = {}


def _problem(backend: str, K: int, d: int) -> TimingProblem:
    if (backend, K, d) not in _PROBLEMS:
        options = TimingOptions(solver=NlpSolverOptions(backend=SolverBackend(backend)))
        _PROBLEMS[backend, K, d] = TimingProblem(K, d, options)
    return _PROBLEMS[backend, K, d]


def trial(spec: tuple[str, int, int, int, int, int]) -> dict:
    """One configuration ``(backend, K, d, seed, replays, steps)``: a warm-up replay, then
    ``replays`` timed ones; returns its row."""
    backend, K, d, seed, replays, steps = spec
    problem = _problem(backend, K, d)
    rng = np.random.default_rng((seed, K, d))
    _replay(problem, rng, steps)  # warm-up, excluded
    times, iterations, statuses = [], [], []
    for _ in range(replays):
        t, i, s = _replay(problem, rng, steps)
        times += t
        iterations += i
        statuses += s
    times = np.asarray(times)
    return {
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


def _plot(rows: list[dict], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(6.5, 4.2), layout="constrained")
    for backend in dict.fromkeys(row["backend"] for row in rows):
        for d in sorted({row["dimension"] for row in rows}):
            mine = sorted(
                (r for r in rows if r["backend"] == backend and r["dimension"] == d),
                key=lambda r: r["K"],
            )
            if not mine:
                continue
            ks = [r["K"] for r in mine]
            (line,) = axes.semilogy(
                ks, [r["median_ms"] for r in mine], "o-", label=f"{backend}, d={d} (median)"
            )
            axes.semilogy(ks, [r["p99_ms"] for r in mine], ":", color=line.get_color())
    axes.axhline(TARGET_MEDIAN_MS, color="gray", linewidth=0.8, linestyle="--")
    axes.set_xlabel("waypoints K")
    axes.set_ylabel("warm solve [ms] (dotted: p99)")
    axes.set_title(f"timing problem, warm replays (dashed: target {TARGET_MEDIAN_MS} ms)")
    axes.grid(alpha=0.3, which="both")
    axes.legend(fontsize=8)
    figure.savefig(path, dpi=120)
    plt.close(figure)


def run(args: argparse.Namespace) -> dict:
    """Time every (backend, K, d); print a table; return the distributions' summaries."""
    quick = args.quick
    backends = ["sqp-generated"] if quick else args.backends
    dims = list(QUICK_DIMS) if quick else args.dims
    ks = list(QUICK_KS) if quick else args.ks
    replays = QUICK_REPLAYS if quick else args.replays
    steps = QUICK_STEPS if quick else args.steps
    specs = [(b, K, d, args.seed, replays, steps) for b in backends for d in dims for K in ks]
    if args.workers > 1 or args.executor != "local":
        for backend, K, d, *_ in report.progress(specs, description="building"):
            _problem(backend, K, d)  # compiled once, before the workers load it
    pinned_run = args.workers == 1 and args.executor == "local"
    print(
        f"{'one worker pinned to one core' if pinned_run else f'{args.workers} workers'} "
        f"({args.executor}); warm solves only, the first replay of each configuration excluded"
    )
    with pinned() if pinned_run else nullcontext():
        calibration = measure_calibration(quick)
        rows = run_trials(
            trial,
            specs,
            workers=args.workers,
            executor=args.executor,
            pin=True,
            description="timing",
        )
    table = report.markdown_table(
        ["backend", "K", "d", "median [ms]", "p99 [ms]", "max [ms]", "iterations", "solved"],
        [
            [
                r["backend"],
                r["K"],
                r["dimension"],
                f"{r['median_ms']:.3f}",
                f"{r['p99_ms']:.3f}",
                f"{r['max_ms']:.3f}",
                f"{r['median_iterations']:.1f}",
                f"{100 * r['solved_fraction']:.1f} %",
            ]
            for r in rows
        ],
    )
    print(table)
    target = next(
        (
            r
            for r in rows
            if r["backend"] == "sqp-generated" and r["K"] == 5 and r["dimension"] == 7
        ),
        None,
    )
    summary = {"rows": rows, "target_median_ms": TARGET_MEDIAN_MS, "calibration_ms": calibration}
    if target is not None:
        summary["target_met"] = target["median_ms"] <= TARGET_MEDIAN_MS
        print(
            f"\ntarget K=5 d=7 generated SQP: median {target['median_ms']:.3f} ms "
            f"(target ≤ {TARGET_MEDIAN_MS} ms): {'met' if summary['target_met'] else 'MISSED'}; "
            f"calibration {calibration:.3f} ms"
        )
    figure = report.figure_path(args.out, FIGURES[0])
    _plot(rows, figure)
    report.status(f"wrote {figure}")
    summary.update(figure=figure, markdown=table, workers=args.workers)
    return summary
