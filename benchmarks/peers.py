"""What a user would pick instead, in the same run on the same machine, as ratios.

1. **The timing problem with velocity and acceleration limits against TOPP-RA.** N
   random problems (K = 5 waypoints uniform in [−1, 1]⁷, start at rest at the origin,
   |v| ≤ V, |a| ≤ A per dof, a small control cost α). TOPP-RA (``toppra``) runs along a
   cubic spline through the same waypoints (path parameter 0, 1/K, …, 1, clamped ends,
   ``ParametrizeConstAccel``): time-optimal along that fixed path. Ours, with m cubic
   pieces per interval, also chooses the path's shape (the waypoint velocities and the
   inner knots). Compared: total time, the largest limit excess on the densely sampled
   trajectory (both), and the compute time of a cold solve (ours also warm: a
   re-solve after the waypoints moved by 1 mm, as in a control cycle).
2. **Against ruckig**, chaining state-to-state motions that stop at every waypoint (the
   usual workaround without intermediate waypoints, which need ruckig Pro), with the
   same V and A: with a jerk limit far above what V and A reach (J = 1000 A/V; ours,
   for each m, without a jerk limit), and with the same finite jerk limit J on both
   (``--max-jerk``, ours with m = 1; not in ``--quick``).
3. **Plain CasADi + IPOPT on the same NLPs**, as a user would first write them: the
   warm solves of each sub-problem recorded in this run (waypoints and short path
   during a kinematic run of each task in ``--tasks``; timing on replays of slowly
   moving waypoints, with the default options and with the limits and α above) are
   solved again, from the same
   initial guesses and multipliers, by IPOPT on the library's own transcription (the
   same ``NlpFamily``) and by the default solver. Ratio: IPOPT / ours, per call.

All ratios are per problem or per call, then summarized (median, min, max or p99).
Absolute times are in the JSON with the machine they were measured on.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import importlib
import importlib.metadata
import io
import logging
import sys
import time
from collections.abc import Callable

import numpy as np

from secmpc_casadi.benchmarks import report
from secmpc_casadi.benchmarks.timing_speed import measure_calibration
from secmpc_casadi.nlp import NlpSolver
from secmpc_casadi.options import NlpSolverOptions, SolverBackend
from secmpc_casadi.timing import TimingOptions, TimingProblem, TimingResult

DESCRIPTION = "timing vs TOPP-RA and ruckig, every sub-problem vs plain CasADi + IPOPT (ratios)"
QUICK = "3 problems, m ∈ {1, 2}, point_sequence only, 60 calls replayed"
#: The result carries ``calibration_ms``, which the runner copies into the environment.
MEASURES_TIME = True

NUM_WAYPOINTS, DIMENSION = 5, 7
DENSE_SAMPLES = 20001
PEERS = ("toppra", "ruckig")
INSTALL_HINT = "pip install 'secmpc-casadi[peers]'"
#: Ours at m > 1 (IPOPT): stop at this optimality error (the limits still to 1e-8).
#: Measured (m = 3, the 20 default problems): 12 IPOPT iterations instead of 17, the same
#: total times to 3 digits, no excess.
OPTIMALITY_TOLERANCE = 1e-4
_LARGE_JERK_FACTOR = 1000.0  # J = factor · A / V: a jerk limit V and A never let matter


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the benchmark."""
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--problems", type=int, default=20, help="random timing problems")
    parser.add_argument(
        "--pieces", type=int, nargs="+", default=[1, 2, 3, 4], help="pieces per interval m"
    )
    parser.add_argument("--ctrl-cost", type=float, default=1e-4, help="α of our timing")
    parser.add_argument("--max-velocity", type=float, default=1.0, help="V [unit/s]")
    parser.add_argument("--max-acceleration", type=float, default=2.0, help="A [unit/s²]")
    parser.add_argument(
        "--max-jerk", type=float, default=20.0, help="J of the jerk-limited ruckig comparison"
    )
    parser.add_argument(
        "--optimality-tolerance",
        type=float,
        default=OPTIMALITY_TOLERANCE,
        help="IPOPT's optimality tolerance of ours at m > 1 (TimingOptions.optimality_tolerance;"
        " 0: the solver's own tolerance, 1e-8)",
    )
    parser.add_argument(
        "--tasks",
        nargs="+",
        default=["point_sequence", "pushing"],
        choices=["point_sequence", "pushing"],
        help="tasks whose waypoints and short-path solves are replayed with IPOPT",
    )
    parser.add_argument("--duration", type=float, default=12.0, help="kinematic run per task [s]")
    parser.add_argument(
        "--max-calls", type=int, default=300, help="recorded calls replayed per sub-problem"
    )
    parser.add_argument("--replays", type=int, default=4, help="timing replays per setting")
    parser.add_argument("--steps", type=int, default=30, help="warm solves per timing replay")


# -- environment and peers ---------------------------------------------------------------
def peer_versions() -> dict[str, str | None]:
    """The installed version of each peer (``None``: not installed)."""
    versions = {}
    for distribution in PEERS:
        try:
            versions[distribution] = importlib.metadata.version(distribution)
        except importlib.metadata.PackageNotFoundError:
            versions[distribution] = None
    return versions


class _Tee(io.TextIOBase):
    """Writes to ``stream`` and keeps a copy (the printed tables go on the results page)."""

    def __init__(self, stream) -> None:
        self.stream = stream
        self.copy = io.StringIO()

    def write(self, text: str) -> int:
        self.copy.write(text)
        return self.stream.write(text)

    def flush(self) -> None:
        self.stream.flush()


def _tables(printed: str) -> str:
    """The markdown headings and tables of the printed text."""
    lines = [line for line in printed.splitlines() if line.startswith(("###", "|"))]
    blocks, previous = [], ""
    for line in lines:
        if line.startswith("###") and previous:
            blocks.append("")
        blocks.append(line)
        if line.startswith("###"):
            blocks.append("")
        previous = line
    return "\n".join(blocks)


def peer_modules() -> dict[str, object | None]:
    """The importable peers; prints one line for each missing one."""
    modules = {}
    for name in PEERS:
        try:
            modules[name] = importlib.import_module(name)
        except ImportError:
            modules[name] = None
            print(f"peers: {name} is not installed ({INSTALL_HINT}); its comparison is skipped")
    return modules


# -- trajectories and their limits --------------------------------------------------------
def timing_problems(seed: int, count: int) -> list[np.ndarray]:
    """``count`` waypoint sets, shape (K, d), uniform in [−1, 1]^d (start: the origin)."""
    rng = np.random.default_rng(seed)
    return [rng.uniform(-1.0, 1.0, (NUM_WAYPOINTS, DIMENSION)) for _ in range(count)]


def limit_excess(
    velocity: Callable, acceleration: Callable, duration: float, max_velocity, max_acceleration
) -> float:
    """Largest excess of |velocity| over V and |acceleration| over A on DENSE_SAMPLES
    evenly spaced times of [0, duration] (0 when both hold)."""
    t = np.linspace(0.0, duration, DENSE_SAMPLES)
    excess = max(
        float(np.max(np.abs(velocity(t)) - max_velocity)),
        float(np.max(np.abs(acceleration(t)) - max_acceleration)),
    )
    return max(excess, 0.0)


def _timing_options(args, pieces: int = 1, jerk: float | None = None) -> TimingOptions:
    return TimingOptions(
        ctrl_cost=args.ctrl_cost,
        max_velocity=args.max_velocity,
        max_acceleration=args.max_acceleration,
        max_jerk=jerk,
        pieces_per_interval=pieces,
        optimality_tolerance=getattr(args, "optimality_tolerance", None) or None,
    )


def ours(problem: TimingProblem, waypoints: np.ndarray, args) -> dict:
    """Our cold solve, its limit excess, and a warm re-solve after a 1 mm move.

    ``compute_ms`` and ``warm_ms`` are the wall time of the whole ``solve`` call (the
    cold start, the checks and the Python around the solver), as TOPP-RA's figure is its
    whole pipeline; ``solver_ms`` and ``warm_solver_ms`` the solver's own time."""
    start = np.zeros(DIMENSION)
    started = time.perf_counter()
    result = problem.solve(start, start, waypoints)
    cold_ms = (time.perf_counter() - started) * 1e3
    spline = result.spline()
    excess = limit_excess(
        spline.velocity,
        spline.acceleration,
        spline.duration,
        args.max_velocity,
        args.max_acceleration,
    )
    moved = waypoints + 1e-3
    started = time.perf_counter()
    warm = problem.solve(start, start, moved, warm_start=result)
    warm_ms = (time.perf_counter() - started) * 1e3
    return {
        "total_s": float(np.sum(result.tau)),
        "excess": excess,
        "compute_ms": cold_ms,
        "warm_ms": warm_ms,
        "solver_ms": result.solve_ms,
        "warm_solver_ms": warm.solve_ms,
        "status": result.status.value,
        "usable": result.usable,
        "iterations": result.iterations,
    }


def toppra_solve(toppra, waypoints: np.ndarray, args) -> dict:
    """TOPP-RA along a clamped cubic spline through the start and the waypoints."""
    from toppra import algorithm, constraint

    positions = np.vstack([np.zeros(DIMENSION), waypoints])
    velocity_bounds = np.tile([-args.max_velocity, args.max_velocity], (DIMENSION, 1))
    acceleration_bounds = np.tile([-args.max_acceleration, args.max_acceleration], (DIMENSION, 1))
    started = time.perf_counter()
    path = toppra.SplineInterpolator(
        np.linspace(0.0, 1.0, len(positions)), positions, bc_type="clamped"
    )
    solver = algorithm.TOPPRA(
        [
            constraint.JointVelocityConstraint(velocity_bounds),
            constraint.JointAccelerationConstraint(acceleration_bounds),
        ],
        path,
        parametrizer="ParametrizeConstAccel",
    )
    trajectory = solver.compute_trajectory(0.0, 0.0)
    compute_ms = (time.perf_counter() - started) * 1e3
    if trajectory is None:
        return {"total_s": None, "excess": None, "compute_ms": compute_ms, "failed": True}
    duration = float(trajectory.duration)
    excess = limit_excess(
        lambda t: trajectory(t, 1),
        lambda t: trajectory(t, 2),
        duration,
        args.max_velocity,
        args.max_acceleration,
    )
    return {"total_s": duration, "excess": excess, "compute_ms": compute_ms, "failed": False}


def ruckig_chain(ruckig, waypoints: np.ndarray, args, jerk: float) -> dict:
    """Rest-to-rest ruckig motions start → x_1 → … → x_K, time-synchronized per motion."""
    generator = ruckig.Ruckig(DIMENSION)
    total, compute_ms, excess = 0.0, 0.0, 0.0
    current = np.zeros(DIMENSION)
    for target in waypoints:
        parameters = ruckig.InputParameter(DIMENSION)
        parameters.current_position = current.tolist()
        parameters.current_velocity = [0.0] * DIMENSION
        parameters.current_acceleration = [0.0] * DIMENSION
        parameters.target_position = target.tolist()
        parameters.target_velocity = [0.0] * DIMENSION
        parameters.target_acceleration = [0.0] * DIMENSION
        parameters.max_velocity = [args.max_velocity] * DIMENSION
        parameters.max_acceleration = [args.max_acceleration] * DIMENSION
        parameters.max_jerk = [jerk] * DIMENSION
        trajectory = ruckig.Trajectory(DIMENSION)
        started = time.perf_counter()
        outcome = generator.calculate(parameters, trajectory)
        compute_ms += (time.perf_counter() - started) * 1e3
        if outcome not in (ruckig.Result.Working, ruckig.Result.Finished):
            return {"total_s": None, "compute_ms": compute_ms, "excess": None, "failed": True}
        samples = np.linspace(0.0, trajectory.duration, 2001)
        states = [trajectory.at_time(t) for t in samples]
        velocity = np.array([state[1] for state in states])
        acceleration = np.array([state[2] for state in states])
        excess = max(
            excess,
            float(np.max(np.abs(velocity) - args.max_velocity)),
            float(np.max(np.abs(acceleration) - args.max_acceleration)),
        )
        total += trajectory.duration
        current = target
    return {"total_s": total, "compute_ms": compute_ms, "excess": max(excess, 0.0), "failed": False}


def _ratios(numerators: list, denominators: list) -> dict:
    pairs = [(n, d) for n, d in zip(numerators, denominators, strict=True) if n is not None and d]
    if not pairs:
        return {"median": None, "min": None, "max": None, "count": 0}
    values = np.array([n / d for n, d in pairs])
    return {
        "median": float(np.median(values)),
        "min": float(values.min()),
        "max": float(values.max()),
        "count": len(values),
    }


def _fmt(summary: dict, digits: int = 2) -> str:
    if summary["median"] is None:
        return "-"
    return (
        f"{summary['median']:.{digits}f} [{summary['min']:.{digits}f}, {summary['max']:.{digits}f}]"
    )


def compare_path_peers(args, peers: dict, problems: list[np.ndarray]) -> dict:
    """Sections 1 and 2: ours for each m against TOPP-RA, and against ruckig."""
    report: dict = {"ours": {}, "toppra": None, "ruckig": {}}
    for m in args.pieces:
        problem = TimingProblem(NUM_WAYPOINTS, DIMENSION, _timing_options(args, m))
        ours(problem, problems[0], args)  # warm-up (and the first compile), excluded
        report["ours"][m] = [ours(problem, waypoints, args) for waypoints in problems]
        print(f"  ours m={m}: {len(problems)} problems")
    if peers["toppra"] is not None:
        logging.getLogger("toppra").setLevel(logging.WARNING)
        toppra_solve(peers["toppra"], problems[0], args)  # warm-up
        report["toppra"] = [toppra_solve(peers["toppra"], w, args) for w in problems]
    if peers["ruckig"] is not None:
        large = _LARGE_JERK_FACTOR * args.max_acceleration / args.max_velocity
        chained = [ruckig_chain(peers["ruckig"], w, args, large) for w in problems]
        for m, rows in report["ours"].items():
            report["ruckig"][f"m={m}, no jerk limit"] = {
                "jerk": large,
                "ruckig": chained,
                "ours": rows,
            }
        if not args.quick:
            jerk = args.max_jerk
            chained = [ruckig_chain(peers["ruckig"], w, args, jerk) for w in problems]
            problem = TimingProblem(NUM_WAYPOINTS, DIMENSION, _timing_options(args, 1, jerk))
            ours(problem, problems[0], args)  # warm-up (and the compile), excluded
            rows = [ours(problem, w, args) for w in problems]
            report["ruckig"]["m=1, the same jerk limit"] = {
                "jerk": jerk,
                "ruckig": chained,
                "ours": rows,
            }
    return report


def summarize_path_peers(report: dict) -> dict:
    """Ratios ours / peer per problem, summarized, and the markdown tables."""
    summary: dict = {"toppra": {}, "ruckig": {}}
    toppra = report["toppra"]
    print("\n### Timing with velocity and acceleration limits against TOPP-RA (ours / TOPP-RA)\n")
    print(
        "| m | total time | cold compute | warm compute | our max excess | TOPP-RA max excess "
        "| ours usable |"
    )
    print("|---|---|---|---|---|---|---|")
    for m, rows in report["ours"].items():
        usable = sum(row["usable"] for row in rows)
        entry = {
            "our_max_excess": max(row["excess"] for row in rows),
            "usable": usable,
            "problems": len(rows),
            "our_total_s": [row["total_s"] for row in rows],
            "our_compute_ms": [row["compute_ms"] for row in rows],
            "our_warm_ms": [row["warm_ms"] for row in rows],
        }
        if toppra is not None:
            peer_total = [row["total_s"] for row in toppra]
            peer_compute = [row["compute_ms"] for row in toppra]
            entry.update(
                total_ratio=_ratios(entry["our_total_s"], peer_total),
                compute_ratio=_ratios(entry["our_compute_ms"], peer_compute),
                warm_compute_ratio=_ratios(entry["our_warm_ms"], peer_compute),
                toppra_max_excess=max((r["excess"] or 0.0) for r in toppra),
                toppra_total_s=peer_total,
                toppra_compute_ms=peer_compute,
                shorter_or_equal=sum(
                    o <= p + 1e-9
                    for o, p in zip(entry["our_total_s"], peer_total, strict=True)
                    if p is not None
                ),
            )
            print(
                f"| {m} | {_fmt(entry['total_ratio'], 3)} | {_fmt(entry['compute_ratio'])} | "
                f"{_fmt(entry['warm_compute_ratio'])} | {entry['our_max_excess']:.1e} | "
                f"{entry['toppra_max_excess']:.1e} | {usable}/{len(rows)} |"
            )
        else:
            print(f"| {m} | - | - | - | {entry['our_max_excess']:.1e} | - | {usable}/{len(rows)} |")
        summary["toppra"][m] = entry
    if report["ruckig"]:
        print("\n### Against ruckig, rest-to-rest motions chained (ratios ours / ruckig)\n")
        print("| variant | J | total time | compute | ruckig max excess |")
        print("|---|---|---|---|---|")
    for name, block in report["ruckig"].items():
        peer_total = [row["total_s"] for row in block["ruckig"]]
        peer_compute = [row["compute_ms"] for row in block["ruckig"]]
        our_total = [row["total_s"] for row in block["ours"]]
        our_compute = [row["compute_ms"] for row in block["ours"]]
        entry = {
            "jerk": block["jerk"],
            "total_ratio": _ratios(our_total, peer_total),
            "compute_ratio": _ratios(our_compute, peer_compute),
            "ruckig_max_excess": max((r["excess"] or 0.0) for r in block["ruckig"]),
            "ruckig_total_s": peer_total,
            "ruckig_compute_ms": peer_compute,
            "our_total_s": our_total,
            "our_compute_ms": our_compute,
        }
        summary["ruckig"][name] = entry
        print(
            f"| ours {name} | {block['jerk']:g} | {_fmt(entry['total_ratio'], 3)} | "
            f"{_fmt(entry['compute_ratio'])} | {entry['ruckig_max_excess']:.1e} |"
        )
    return summary


# -- plain CasADi + IPOPT on the same NLPs ------------------------------------------------
class Recorder:
    """Records the calls of one solver's ``solve`` (arguments copied), while passing
    them on; :meth:`close` restores the solver."""

    def __init__(self, solver: NlpSolver) -> None:
        self.solver = solver
        self.calls: list[tuple[tuple, dict]] = []
        self._original = solver.solve

        def recording(*arguments, **keywords):
            copied = tuple(None if a is None else np.array(a, dtype=float) for a in arguments)
            self.calls.append((copied, dict(keywords)))
            return self._original(*arguments, **keywords)

        solver.solve = recording

    def close(self) -> None:
        self.solver.solve = self._original


def _ipopt_twin(options: NlpSolverOptions) -> NlpSolverOptions:
    """IPOPT with the same tolerance, as a user would first configure it."""
    return NlpSolverOptions(
        backend=SolverBackend.IPOPT, max_iterations=1000, tolerance=options.tolerance
    )


def _replay_calls(calls, ours_solver: NlpSolver, ipopt_solver: NlpSolver, limit: int) -> dict:
    """Recorded calls again on both solvers (at most ``limit``, evenly spread; the first
    one a warm-up)."""
    rows = []
    if len(calls) > limit:
        calls = [calls[i] for i in np.linspace(0, len(calls) - 1, limit).astype(int)]
    for index, (arguments, keywords) in enumerate(calls):
        mine = ours_solver.solve(*arguments, **keywords)
        theirs = ipopt_solver.solve(*arguments)
        if index == 0:
            continue
        rows.append(
            {
                "ours_ms": mine.solve_ms,
                "ipopt_ms": theirs.solve_ms,
                "ours_status": mine.status.value,
                "ipopt_status": theirs.status.value,
                "ours_iterations": mine.iterations,
                "ipopt_iterations": theirs.iterations,
                "ours_violation": mine.primal_infeasibility,
                "ipopt_violation": theirs.primal_infeasibility,
                "objective_difference": float(theirs.f - mine.f),
            }
        )
    return _call_summary(rows)


def _call_summary(rows: list[dict]) -> dict:
    if not rows:
        return {"calls": 0}
    ours_ms = np.array([row["ours_ms"] for row in rows])
    ipopt_ms = np.array([row["ipopt_ms"] for row in rows])
    ratio = ipopt_ms / np.maximum(ours_ms, 1e-9)
    return {
        "calls": len(rows),
        "ratio_median": float(np.median(ratio)),
        "ratio_p99": float(np.percentile(ratio, 99)),
        "ratio_of_p99": float(np.percentile(ipopt_ms, 99) / np.percentile(ours_ms, 99)),
        "ours_median_ms": float(np.median(ours_ms)),
        "ipopt_median_ms": float(np.median(ipopt_ms)),
        "ours_solved": float(np.mean([row["ours_status"] == "solved" for row in rows])),
        "ipopt_solved": float(np.mean([row["ipopt_status"] == "solved" for row in rows])),
        "ours_iterations_median": float(np.median([row["ours_iterations"] for row in rows])),
        "ipopt_iterations_median": float(np.median([row["ipopt_iterations"] for row in rows])),
        "objective_difference_median": float(
            np.median([row["objective_difference"] for row in rows])
        ),
    }


def _controller_and_run(name: str, duration: float, seed: int):
    """(controller, run(mpc) -> outcome) of a task, on the ideal clock, kinematic."""
    from secmpc_casadi.sims.harness import Clock, run_loop

    clock = Clock(realtime=False)
    if name == "pushing":
        from secmpc_casadi.sims import pushing_run
        from secmpc_casadi.sims.scenario import run_scenario

        scenario = pushing_run.SCENARIO

        def run_pushing(mpc):
            return run_scenario(scenario, seed, (), duration, True, mpc, clock=clock)[0]

        return scenario.controller(True), run_pushing
    from secmpc_casadi.cycle import SecMPC
    from secmpc_casadi.problems import point_sequence
    from secmpc_casadi.sims.perfect_tracking import PerfectTrackingWorld

    parameters = {"targets": point_sequence.DEFAULT_TARGETS.ravel()}

    def run_points(mpc):
        mpc.reset()
        world = PerfectTrackingWorld(point_sequence.INITIAL_CONFIGURATION, parameters)
        return run_loop(mpc, world, duration, clock=clock)

    return SecMPC(point_sequence.build()), run_points


def replay_task(name: str, duration: float, seed: int, limit: int) -> dict:
    """The warm waypoints and short-path solves of a kinematic run, again with IPOPT."""
    mpc, run_task = _controller_and_run(name, duration, seed)
    mpc.prepare()
    options = mpc.options
    waypoints = [
        Recorder(mpc.waypoints.nlp(phase).solver(options.waypoints.solver))
        for phase in range(1, mpc.problem.num_phases + 1)
    ]
    # With a row screen the cycle's short-path NLP is the screened one (the full NLP
    # only re-solves a result that breaks a left-out row): record and replay that one.
    screen = mpc.short_path.screen
    family = screen.family if screen is not None else mpc.short_path.family
    short_path = Recorder(family.solver(options.short_path.solver))
    try:
        outcome = run_task(mpc)
    finally:
        for recorder in (*waypoints, short_path):
            recorder.close()
    summaries = []
    for phase, recorder in enumerate(waypoints, start=1):
        twin = mpc.waypoints.nlp(phase).solver(_ipopt_twin(options.waypoints.solver), "peers")
        summaries.append(_replay_calls(recorder.calls, recorder.solver, twin, limit))
    twin = family.solver(_ipopt_twin(options.short_path.solver), "peers")
    result = {
        "success": bool(outcome.success),
        "cycles": len(outcome.cycle_ms),
        "waypoints": _merge(summaries),
        "short_path": _replay_calls(short_path.calls, short_path.solver, twin, limit),
    }
    mpc.close()
    return result


def _merge(summaries: list[dict]) -> dict:
    """Call-weighted merge of per-phase summaries (medians weighted by calls)."""
    summaries = [s for s in summaries if s.get("calls")]
    if not summaries:
        return {"calls": 0}
    weights = np.array([s["calls"] for s in summaries], dtype=float)
    merged = {"calls": int(weights.sum())}
    for key in summaries[0]:
        if key != "calls":
            merged[key] = float(np.average([s[key] for s in summaries], weights=weights))
    merged["merged_from_phases"] = len(summaries)
    return merged


def replay_timing(args, limits: bool) -> dict:
    """Timing replays (waypoints moving by N(0, 0.01²) per solve, the start moving along
    the last spline), the same calls by the generated SQP and by IPOPT."""
    # Without limits: the library's default timing (as ``secmpc bench timing``).
    base = _timing_options(args) if limits else TimingOptions()
    mine = TimingProblem(NUM_WAYPOINTS, DIMENSION, base)
    theirs = TimingProblem(
        NUM_WAYPOINTS,
        DIMENSION,
        dataclasses.replace(base, solver=_ipopt_twin(base.solver)),
    )
    rng = np.random.default_rng((args.seed, 1 + limits))
    rows = []
    for replay in range(args.replays + 1):  # the first replay is a warm-up
        waypoints = rng.uniform(-1.0, 1.0, (NUM_WAYPOINTS, DIMENSION))
        x0 = v0 = np.zeros(DIMENSION)
        result = mine.solve(x0, v0, waypoints)
        for _ in range(args.steps):
            shift = min(0.03, 0.5 * float(result.tau[0]))
            spline = result.spline()
            x0, v0 = spline.position(shift), spline.velocity(shift)
            waypoints = waypoints + rng.normal(0.0, 0.01, waypoints.shape)
            warm = _shifted(result, shift)
            result = mine.solve(x0, v0, waypoints, warm_start=warm)
            reference = theirs.solve(x0, v0, waypoints, warm_start=warm)
            if replay:
                rows.append(
                    {
                        "ours_ms": result.solve_ms,
                        "ipopt_ms": reference.solve_ms,
                        "ours_status": result.status.value,
                        "ipopt_status": reference.status.value,
                        "ours_iterations": result.iterations,
                        "ipopt_iterations": reference.iterations,
                        "ours_violation": result.limit_violation,
                        "ipopt_violation": reference.limit_violation,
                        "objective_difference": float(reference.cost - result.cost),
                    }
                )
            if not result.usable:
                break
    return _call_summary(rows)


def _shifted(result: TimingResult, shift: float) -> TimingResult:
    tau = result.tau.copy()
    tau[0] -= shift
    decision = result.decision.copy()
    decision[0] = tau[0]
    return dataclasses.replace(result, tau=tau, decision=decision)


def compare_ipopt(args) -> dict:
    """Section 3 and its markdown table."""
    report = {
        "timing": replay_timing(args, limits=False),
        "timing_limits": replay_timing(args, limits=True),
    }
    for task in args.tasks:
        print(f"  replaying the {task} task's solves")
        report[task] = replay_task(task, args.duration, args.seed, args.max_calls)
    print("\n### The same NLPs with plain CasADi + IPOPT (ratios IPOPT / ours, warm solves)\n")
    print("| sub-problem | calls | per-call ratio median | p99 | ours solved | IPOPT solved |")
    print("|---|---|---|---|---|---|")
    rows = [("timing", report["timing"]), ("timing with V, A limits", report["timing_limits"])]
    for task in args.tasks:
        rows += [
            (f"waypoints ({task})", report[task]["waypoints"]),
            (f"short path ({task})", report[task]["short_path"]),
        ]
    for label, entry in rows:
        if not entry.get("calls"):
            print(f"| {label} | 0 | - | - | - | - |")
            continue
        print(
            f"| {label} | {entry['calls']} | {entry['ratio_median']:.2f} | "
            f"{entry['ratio_p99']:.2f} | {100 * entry['ours_solved']:.0f}% | "
            f"{100 * entry['ipopt_solved']:.0f}% |"
        )
    return report


def run(args: argparse.Namespace) -> dict:
    """Run the three comparisons; print markdown tables; return the JSON document (with
    the tables as ``markdown``)."""
    tee = _Tee(sys.stdout)
    with contextlib.redirect_stdout(tee):
        document = _run(args)
    document["markdown"] = _tables(tee.copy.getvalue())
    return document


def _run(args: argparse.Namespace) -> dict:
    if args.quick:
        args.problems = min(args.problems, 3)
        args.pieces = [m for m in args.pieces if m <= 2] or [1]
        args.tasks = ["point_sequence"]
        args.replays, args.steps, args.max_calls = 1, 10, 60
    env = report.environment()
    print(
        f"machine: {env['cpu_model']}, {env['cores']} cores, load {env['load_average_1min']}; "
        "every ratio below was measured in this run"
    )
    peers = peer_modules()
    calibration = measure_calibration(args.quick)
    print(f"calibration: warm timing solve K=5 d=7 median {calibration:.3f} ms")
    problems = timing_problems(args.seed, args.problems)
    print(
        f"timing against the path peers ({len(problems)} problems, "
        f"K={NUM_WAYPOINTS}, d={DIMENSION})"
    )
    path_report = compare_path_peers(args, peers, problems)
    summary = summarize_path_peers(path_report)
    print("\nsolver comparisons against IPOPT")
    ipopt = compare_ipopt(args)
    return {
        "calibration_ms": calibration,
        "peer_versions": peer_versions(),
        "settings": {
            "seed": args.seed,
            "problems": args.problems,
            "pieces": list(args.pieces),
            "ctrl_cost": args.ctrl_cost,
            "max_velocity": args.max_velocity,
            "max_acceleration": args.max_acceleration,
            "max_jerk": args.max_jerk,
            "optimality_tolerance": args.optimality_tolerance or None,
            "tasks": list(args.tasks),
            "quick": bool(args.quick),
        },
        "peers_available": {name: module is not None for name, module in peers.items()},
        "toppra": summary["toppra"] if peers["toppra"] is not None else None,
        "ours": {m: rows for m, rows in path_report["ours"].items()},
        "ruckig": summary["ruckig"] if peers["ruckig"] is not None else None,
        "ipopt": ipopt,
    }
