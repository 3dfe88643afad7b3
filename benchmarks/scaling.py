"""How compute grows as the work grows: phases, obstacles, robot dofs.

Three curves, each a task of :mod:`~secmpc_casadi.benchmarks.scaling_tasks` grown along
one axis with everything else fixed:

- ``phases``: the point through K = 2, 4, 8, 16 corridors (no obstacles);
- ``obstacles``: the point through ``--obstacle-phases`` corridors with N = 0, 1, 4, 16
  sphere obstacles in the short path;
- ``dofs``: the reach task on the Panda (7 dofs), Baxter's two arms (14) and Talos'
  upper body (16), ``--robot-phases`` targets.

Every size is one trial: it builds the SecMPC controller with the default options in a
fresh solver cache, recording each generated solver's C source size and compile time,
then runs the cycle in a perfectly tracking world on the ideal clock (deterministic
paths) until the task is done, and reports, for each sub-problem and the whole cycle,
the median and p99 of the warm solves in phase 1, where every sub-problem has its full
size (the first five cycles excluded; ``run`` has the whole run's cycles), and the code
size and compile time of the largest solver of each sub-problem and of the whole
controller.

For each curve it fits the growth exponent b of t ≈ a·nᵇ (least squares on log-log,
sizes > 0) and flags a median time, code size or compile time that grows faster than
the problem's structure implies (by more than ``GROWTH_MARGIN``):

- phases: every sub-problem is block-banded in K (a waypoint couples only to its
  neighbours, the timing pieces likewise, and the short path carries each phase's rows),
  so solves, code and compile time of one solver should grow ~linearly (b ≈ 1); the
  controller as a whole compiles one waypoints NLP per phase count (1..K) and one timing
  problem per waypoint count, Σk ∝ K², so its totals may grow with b ≈ 2.
- obstacles: only the short path has obstacle rows (b ≤ 1; less while the fixed part
  dominates); the waypoints and the timing do not see them (b ≈ 0).
- dofs: kinematic derivatives and the dense nq×nq Hessian blocks per waypoint or step
  grow ~quadratically (b ≤ 2) for the waypoints and the short path; the timing problem
  is separable per dof (b ≈ 1).

The study measures compute time: by default one worker pinned to one core. Compilation
in a fresh cache is part of the measurement, so every run compiles every size (unless
``--reuse-cache``, the default of ``--quick``: solvers already in the disk cache are
loaded, and only the compile times of the others are measured).
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager, nullcontext

import numpy as np

import secmpc_casadi.codegen as codegen
from secmpc_casadi.benchmarks import report
from secmpc_casadi.benchmarks.scaling_tasks import REACH_ROBOTS, point_task, reach_task
from secmpc_casadi.benchmarks.timing_speed import measure_calibration
from secmpc_casadi.benchmarks.trials import pinned, run_trials
from secmpc_casadi.cycle import SecMPC
from secmpc_casadi.sims.harness import Clock, run_loop
from secmpc_casadi.sims.perfect_tracking import PerfectTrackingWorld

DESCRIPTION = "compute, code size and compile time against phases, obstacles and robot dofs"
AXES = ("phases", "obstacles", "dofs")
PHASES, OBSTACLES, ROBOTS = (2, 4, 8, 16), (0, 1, 4, 16), tuple(REACH_ROBOTS)
QUICK_PHASES, QUICK_OBSTACLES, QUICK_ROBOTS, QUICK_TASK_PHASES = (2, 4), (1, 4), ROBOTS[:2], 2
QUICK = (
    f"K in {QUICK_PHASES}, N in {QUICK_OBSTACLES} at K = {QUICK_TASK_PHASES}, robots "
    f"{', '.join(QUICK_ROBOTS)} at K = {QUICK_TASK_PHASES}, the disk cache reused"
)
FIGURES = ("scaling.png",)
PARALLEL = True
DEFAULT_WORKERS = 1
MEASURES_TIME = True
SUBPROBLEMS = ("waypoints", "timing", "short_path")
#: cycles at the start of a run left out of the warm statistics (cold starts, the
#: adoption of background results).
WARMUP_CYCLES = 5
#: simulated time allowed: a base and per phase (the run ends once the task holds) [s].
BASE_SECONDS, SECONDS_PER_PHASE = 4.0, 2.0
#: a measured exponent this far above the expected one is flagged.
GROWTH_MARGIN = 0.5
#: expected growth exponent per axis and curve (see the module docstring).
EXPECTED = {
    "phases": {"waypoints": 1.0, "timing": 1.0, "short_path": 1.0, "cycle": 1.0, "all": 2.0},
    "obstacles": {"waypoints": 0.0, "timing": 0.0, "short_path": 1.0, "cycle": 1.0, "all": 1.0},
    "dofs": {"waypoints": 2.0, "timing": 1.0, "short_path": 2.0, "cycle": 2.0, "all": 2.0},
}
#: name fragment of each sub-problem's generated solvers.
SOLVER_NAMES = {"waypoints": "_waypoints_", "timing": "timing_K", "short_path": "_short_path_"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the study."""
    parser.add_argument("--axes", nargs="+", choices=AXES, default=list(AXES))
    parser.add_argument("--phases", type=int, nargs="+", default=list(PHASES), help="K values")
    parser.add_argument(
        "--obstacles", type=int, nargs="+", default=list(OBSTACLES), help="obstacle counts N"
    )
    parser.add_argument(
        "--obstacle-phases", type=int, default=4, help="K of the obstacle curve (default 4)"
    )
    parser.add_argument("--robots", nargs="+", choices=ROBOTS, default=list(ROBOTS))
    parser.add_argument(
        "--robot-phases", type=int, default=4, help="K of the dof curve (default 4)"
    )
    parser.add_argument(
        "--reuse-cache",
        action="store_true",
        help="load solvers already in the disk cache instead of compiling every size in a "
        "fresh one (their compile times are then not measured; the default with --quick)",
    )
    report.add_out_argument(parser, FIGURES)


@contextmanager
def recorded_compiles(fresh: bool = True) -> Iterator[list[dict]]:
    """A record of every solver built in the block: ``name``, ``bytes`` (of C source),
    ``compile_s`` and ``cached`` (loaded from the disk cache, not compiled: its compile
    time is ``None``). ``fresh``: build in an empty cache, so every solver compiles."""
    records: list[dict] = []
    saved = os.environ.get("SECMPC_CACHE_DIR")
    with tempfile.TemporaryDirectory(prefix="secmpc-scaling-") as folder:
        if fresh:
            os.environ["SECMPC_CACHE_DIR"] = folder
        try:
            with codegen.observe_builds() as builds:
                yield records
        finally:
            records.extend(
                {
                    "name": build.name,
                    "bytes": build.source_bytes,
                    "compile_s": build.seconds if build.compiled else None,
                    "cached": not build.compiled,
                }
                for build in builds
            )
            if saved is None:
                os.environ.pop("SECMPC_CACHE_DIR", None)
            else:
                os.environ["SECMPC_CACHE_DIR"] = saved


def _task(axis: str, size, settings: dict):
    if axis == "phases":
        return point_task(int(size))
    if axis == "obstacles":
        return point_task(settings["obstacle_phases"], int(size))
    return reach_task(str(size), settings["robot_phases"])


def _warm(values: Sequence[float]) -> dict:
    array = np.asarray(values, dtype=float)
    if array.size == 0:
        return {"median_ms": None, "p99_ms": None, "solves": 0}
    return {
        "median_ms": float(np.median(array)),
        "p99_ms": float(np.percentile(array, 99)),
        "solves": int(array.size),
    }


def trial(spec: tuple[str, object, dict]) -> dict:
    """One size ``(axis, size, settings)``: build in a fresh cache, run the cycle."""
    axis, size, settings = spec
    task = _task(axis, size, settings)
    with recorded_compiles(settings["fresh_cache"]) as records:
        start = time.perf_counter()
        mpc = SecMPC(task.problem)
        mpc.prepare()
        build_s = time.perf_counter() - start
    try:
        world = PerfectTrackingWorld(task.q0, task.parameters)
        duration = BASE_SECONDS + SECONDS_PER_PHASE * task.problem.num_phases
        outcome = run_loop(mpc, world, duration, clock=Clock(realtime=False))
    finally:
        mpc.close()
    # Phase-1 cycles: every sub-problem at its full size (all K waypoints ahead).
    log = outcome.log
    phase_before = np.concatenate([[1], log.column("phase")[:-1]])
    full_size = np.flatnonzero(phase_before == 1)[WARMUP_CYCLES:]
    curves = {}
    for name in SUBPROBLEMS:
        mine = [r for r in records if SOLVER_NAMES[name] in r["name"]]
        largest = max(mine, key=lambda r: r["bytes"], default=None)
        solved = log.column(f"{name}_status")[full_size] != "skipped"
        curves[name] = {
            **_warm(log.column(f"{name}_ms")[full_size][solved]),
            "code_bytes": None if largest is None else largest["bytes"],
            "compile_s": None if largest is None else largest["compile_s"],
            "solver": None if largest is None else largest["name"],
        }
    curves["cycle"] = {
        **_warm(log.column("compute_ms")[full_size]),
        "run": _warm(outcome.cycle_ms[WARMUP_CYCLES:]),
    }
    compiled = [r["compile_s"] for r in records if r["compile_s"] is not None]
    curves["all"] = {
        "code_bytes": sum(r["bytes"] for r in records),
        "compile_s": sum(compiled) if len(compiled) == len(records) else None,
        "solvers": len(records),
        "cached": sum(r["cached"] for r in records),
        "build_s": build_s,
    }
    return {
        "axis": axis,
        "size": size,
        "n": task.dofs if axis == "dofs" else int(size),
        "problem": task.problem.name,
        "phases": task.problem.num_phases,
        "success": outcome.success,
        "cycles": len(outcome.cycle_ms),
        "curves": curves,
    }


def growth_exponent(sizes: Sequence[float], values: Sequence[float | None]) -> float | None:
    """b of ``value ≈ a · size**b``, least squares on log-log over the pairs with a
    positive size and value; ``None`` with fewer than two such pairs."""
    pairs = [(math.log(s), math.log(v)) for s, v in zip(sizes, values, strict=True) if s > 0 and v]
    if len({x for x, _ in pairs}) < 2:
        return None
    x, y = np.array(pairs).T
    return float(np.polyfit(x, y, 1)[0])


METRICS = ("median_ms", "p99_ms", "code_bytes", "compile_s")
#: metrics the structure predicts (p99 tails are not structure: reported, never flagged).
FLAGGED = ("median_ms", "code_bytes", "compile_s")


def fit(rows: list[dict]) -> list[dict]:
    """One fit per axis, curve and metric."""
    fits = []
    for axis in AXES:
        mine = sorted((r for r in rows if r["axis"] == axis), key=lambda r: r["n"])
        if not mine:
            continue
        sizes = [r["n"] for r in mine]
        for curve in (*SUBPROBLEMS, "cycle", "all"):
            for metric in METRICS:
                values = [r["curves"][curve].get(metric) for r in mine]
                if all(v is None for v in values):
                    continue
                exponent = growth_exponent(sizes, values)
                expected = EXPECTED[axis][curve]
                flagged = (
                    metric in FLAGGED
                    and exponent is not None
                    and exponent > expected + GROWTH_MARGIN
                )
                fits.append(
                    {
                        "axis": axis,
                        "curve": curve,
                        "metric": metric,
                        "sizes": sizes,
                        "values": values,
                        "exponent": exponent,
                        "expected": expected,
                        "flagged": flagged,
                    }
                )
    return fits


def _fit_table(fits: list[dict]) -> str:
    """One row per axis and curve, one column per metric's exponent."""
    keyed = {(f["axis"], f["curve"], f["metric"]): f for f in fits}
    rows = []
    for axis, curve in dict.fromkeys((f["axis"], f["curve"]) for f in fits):
        mine = [keyed.get((axis, curve, metric)) for metric in METRICS]
        flags = [f"{f['metric']}" for f in mine if f is not None and f["flagged"]]
        rows.append(
            [
                axis,
                curve,
                *(report.number(None if f is None else f["exponent"]) for f in mine),
                f"{EXPECTED[axis][curve]:g}",
                ("FASTER: " + ", ".join(flags)) if flags else "",
            ]
        )
    return report.markdown_table(
        ["axis", "curve", "b median", "b p99", "b C size", "b compile", "expected", "flag"], rows
    )


def _cell(value, metric: str) -> str:
    if value is None:
        return "-"
    if metric == "code_bytes":
        return f"{value / 1e3:.0f} kB"
    if metric == "compile_s":
        return f"{value:.1f} s"
    return f"{value:.3f}"


def _plot(rows: list[dict], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    axes_present = [axis for axis in AXES if any(r["axis"] == axis for r in rows)]
    figure, grid = plt.subplots(
        2,
        len(axes_present),
        figsize=(4.2 * len(axes_present), 7.0),
        layout="constrained",
        squeeze=False,
    )
    labels = {"phases": "phases K", "obstacles": "obstacles N", "dofs": "robot dofs nq"}
    for column, axis in enumerate(axes_present):
        mine = sorted((r for r in rows if r["axis"] == axis), key=lambda r: r["n"])
        sizes = np.array([r["n"] for r in mine], dtype=float)
        shown = np.where(sizes > 0, sizes, np.nan) if axis == "obstacles" else sizes
        timing_axes, code_axes = grid[0, column], grid[1, column]
        for curve in (*SUBPROBLEMS, "cycle"):
            medians = [r["curves"][curve]["median_ms"] for r in mine]
            values = np.array([np.nan if v is None else v for v in medians])
            timing_axes.loglog(shown, values, "o-", label=curve)
        for curve in (*SUBPROBLEMS, "all"):
            values = [r["curves"][curve]["code_bytes"] for r in mine]
            values = np.array([np.nan if v is None else v / 1e3 for v in values])
            code_axes.loglog(shown, values, "s-", label=curve)
        timing_axes.set_title(f"warm median against {labels[axis]}", fontsize=10)
        timing_axes.set_ylabel("solve / cycle [ms]")
        code_axes.set_ylabel("generated C [kB]")
        code_axes.set_xlabel(labels[axis] + (" (N = 0 not shown)" if axis == "obstacles" else ""))
        ticks = [size for size in sizes if size > 0]
        for axes in (timing_axes, code_axes):
            axes.set_xticks(ticks, [f"{size:g}" for size in ticks])
            axes.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
            axes.grid(alpha=0.3, which="both")
            axes.legend(fontsize=8)
    figure.savefig(path, dpi=120)
    plt.close(figure)


def run(args: argparse.Namespace) -> dict:
    """Every size of every axis, the fits, the tables and scaling.png."""
    quick = args.quick
    settings = {
        "obstacle_phases": QUICK_TASK_PHASES if quick else args.obstacle_phases,
        "robot_phases": QUICK_TASK_PHASES if quick else args.robot_phases,
        "fresh_cache": not (quick or args.reuse_cache),
    }
    sizes = {
        "phases": list(QUICK_PHASES) if quick else args.phases,
        "obstacles": list(QUICK_OBSTACLES) if quick else args.obstacles,
        "dofs": list(QUICK_ROBOTS) if quick else args.robots,
    }
    specs = [(axis, size, settings) for axis in args.axes for size in sizes[axis]]
    one_pinned = args.workers == 1 and args.executor == "local"
    with pinned() if one_pinned else nullcontext():
        calibration = measure_calibration(quick)
        rows = run_trials(
            trial,
            specs,
            workers=args.workers,
            executor=args.executor,
            pin=True,
            description="sizes",
        )
    table = report.markdown_table(
        [
            "axis",
            "size",
            "n",
            "cycle median / p99 [ms]",
            *(f"{name} median / p99 [ms]" for name in SUBPROBLEMS),
            *(f"{name} C / compile" for name in SUBPROBLEMS),
            "controller C / compile",
            "done",
        ],
        [
            [
                row["axis"],
                row["size"],
                row["n"],
                *(
                    f"{_cell(row['curves'][c]['median_ms'], 'ms')} / "
                    f"{_cell(row['curves'][c]['p99_ms'], 'ms')}"
                    for c in ("cycle", *SUBPROBLEMS)
                ),
                *(
                    f"{_cell(row['curves'][c]['code_bytes'], 'code_bytes')} / "
                    f"{_cell(row['curves'][c]['compile_s'], 'compile_s')}"
                    for c in (*SUBPROBLEMS, "all")
                ),
                "yes" if row["success"] else "no",
            ]
            for row in rows
        ],
    )
    fits = fit(rows)
    fit_table = _fit_table(fits)
    print(f"calibration {calibration:.3f} ms; {len(rows)} sizes")
    print(table)
    print(f"\ngrowth exponents b of t ≈ a·nᵇ (flagged: b > expected + {GROWTH_MARGIN})\n")
    print(fit_table)
    flagged = [item for item in fits if item["flagged"]]
    for item in flagged:
        print(
            f"\nFLAG {item['axis']}/{item['curve']}/{item['metric']}: b = "
            f"{item['exponent']:.2f}, expected ≤ {item['expected'] + GROWTH_MARGIN:g}"
        )
    figure = report.figure_path(args.out, FIGURES[0])
    _plot(rows, figure)
    report.status(f"wrote {figure}")
    return {
        "calibration_ms": calibration,
        "rows": rows,
        "fits": fits,
        "flagged": [f"{i['axis']}/{i['curve']}/{i['metric']}" for i in flagged],
        "settings": {**settings, "sizes": sizes, "warmup_cycles": WARMUP_CYCLES},
        "workers": args.workers,
        "figure": figure,
        "markdown": table + "\n\n" + fit_table,
    }
