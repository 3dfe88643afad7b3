"""Timing-optimal 2D trajectories through two aligned waypoints (paper Fig. 5a).

The timing problem (K = 2, d = 2) is solved for waypoints x_1 = (0, 0), x_2 = (0, 1)
from start states x = (x_offset, y_offset), ẋ = (0, 1): moving straight up, slightly
beside the waypoints, at varied distances below x_1. Far below x_1 the optimum steers
through x_1 and on to x_2; close to x_1 steering would need large lateral
accelerations, and the optimum instead passes x_1, turns and comes back to it. The
switch between the two is discontinuous (paper, "Waypoint Transitioning under
Stochasticity"): the cost of the two branches crosses, and the total time jumps.

The problem is non-convex, so every start is solved from several initial guesses and
the lowest-cost converged solution is kept: the cold start of :class:`TimingProblem`,
a small grid of explicit guesses (τ_1 ∈ {distance/speed, 1 s, 2 s} × v_1 ∈ {0, the
speed along x_2 − x_1}, τ_2 the rest-to-rest optimum), and warm starts from the best
solutions of the neighbouring starts, swept in both directions until nothing improves.

``loops_back`` is True when, before reaching x_1 (t ∈ [0, τ_1]), the trajectory gets
ahead of x_1 along the initial direction of travel by more than ``--margin``:
max_t (ξ(t) − x_1)·ẋ/|ẋ| > margin. For this set-up that is "y exceeds 0 before the
first waypoint is reached". The switch offset is refined by bisection between the
last steering and the first looping start, to a bracket of ~1e-8; the switch counts as
discontinuous when the total time Σ τ jumps across that bracket. With the default
x offset 0.05 it does (≈ 2.2 s → 4.1 s); with a large x offset (e.g. 0.2) the overshoot
instead grows continuously from zero and the "switch" is only the margin crossing.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np

from secmpc_casadi.benchmarks import report
from secmpc_casadi.timing import TimingOptions, TimingProblem, TimingResult

DESCRIPTION = "timing-optimal 2D paths near a waypoint: steering through vs looping back"
QUICK_COUNT = 5
QUICK = f"{QUICK_COUNT} start offsets (the switch is still refined by bisection)"
FIGURES = ("timing_2d.png",)

WAYPOINTS = np.array([[0.0, 0.0], [0.0, 1.0]])
START_VELOCITY = np.array([0.0, 1.0])
SAMPLES_PER_TRAJECTORY = 400
BISECTION_STEPS = 30
MAX_SWEEPS = 4
JUMP_THRESHOLD_S = 1e-3  # total-time jump across the refined switch that counts as discontinuous


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the study."""
    parser.add_argument(
        "--x-offset",
        type=float,
        default=0.05,
        help="lateral start offset from the waypoints (default 0.05)",
    )
    parser.add_argument(
        "--y-min", type=float, default=-0.6, help="lowest start y offset (default -0.6)"
    )
    parser.add_argument(
        "--y-max", type=float, default=0.0, help="highest start y offset (default 0.0)"
    )
    parser.add_argument(
        "--count", type=int, default=13, help="number of start y offsets (default 13)"
    )
    parser.add_argument(
        "--ctrl-cost",
        type=float,
        default=1.0,
        help="α, weight of the squared acceleration (default 1)",
    )
    parser.add_argument(
        "--time-cost", type=float, default=1.0, help="weight of the total time (default 1)"
    )
    parser.add_argument(
        "--margin",
        type=float,
        default=0.01,
        help="overshoot past x_1 that counts as looping back (default 0.01)",
    )
    report.add_out_argument(parser, FIGURES, aliases=("--out-dir",))


@dataclass(frozen=True)
class StartSolution:
    """Best solution found for one start, and the best of each branch."""

    y_offset: float
    best: TimingResult
    overshoot: float
    loops_back: bool
    cost_steer: float | None
    cost_loop: float | None
    solves: int


def overshoot(result: TimingResult) -> float:
    """max over t ∈ [0, τ_1] of (ξ(t) − x_1)·ẋ/|ẋ|: how far the path gets past x_1."""
    spline = result.spline()
    times = np.linspace(0.0, result.tau[0], SAMPLES_PER_TRAJECTORY)
    direction = result.v0 / np.linalg.norm(result.v0)
    return float(np.max((spline.position(times) - result.waypoints[0]) @ direction))


def _explicit_guesses(problem: TimingProblem, x0, v0, waypoints, ctrl_cost, time_cost):
    """τ_1 ∈ {distance/speed, 1, 2} s × v_1 ∈ {0, |ẋ| (x_2 − x_1)/|x_2 − x_1|}."""
    speed = max(float(np.linalg.norm(v0)), 1e-3)
    distance = float(np.linalg.norm(waypoints[0] - x0))
    segment = waypoints[1] - waypoints[0]
    rest_to_rest = (36.0 * ctrl_cost * float(segment @ segment) / time_cost) ** 0.25
    tau_2 = max(rest_to_rest, 10 * problem.options.tau_min)
    along = speed * segment / np.linalg.norm(segment)
    for tau_1 in (max(distance / speed, 10 * problem.options.tau_min), 1.0, 2.0):
        for velocity in (np.zeros(2), along):
            yield problem.guess(x0, v0, waypoints, [tau_1, tau_2], velocity)


class _Study:
    """Multi-start solves of one start offset, each kept per branch."""

    def __init__(
        self,
        problem: TimingProblem,
        x_offset: float,
        margin: float,
        ctrl_cost: float,
        time_cost: float,
    ):
        self.problem = problem
        self.x_offset = x_offset
        self.margin = margin
        self.ctrl_cost = ctrl_cost
        self.time_cost = time_cost

    def start(self, y_offset: float) -> np.ndarray:
        return np.array([self.x_offset, y_offset])

    def solve(self, y_offset: float, warm_starts=()) -> StartSolution:
        x0 = self.start(y_offset)
        guesses = [
            None,
            *_explicit_guesses(
                self.problem, x0, START_VELOCITY, WAYPOINTS, self.ctrl_cost, self.time_cost
            ),
            *warm_starts,
        ]
        solution = self._best(y_offset, guesses)
        if solution is None:
            raise RuntimeError(f"no initial guess converged for start y offset {y_offset}")
        return solution

    def improve(self, solution: StartSolution, warm_start: TimingResult) -> StartSolution:
        """``solution`` merged with the solve warm-started from a neighbour's result."""
        candidate = self._best(solution.y_offset, [warm_start])
        if candidate is None:
            return solution
        merged_steer = _min_or_none(solution.cost_steer, candidate.cost_steer)
        merged_loop = _min_or_none(solution.cost_loop, candidate.cost_loop)
        best = solution if solution.best.cost <= candidate.best.cost else candidate
        return StartSolution(
            solution.y_offset,
            best.best,
            best.overshoot,
            best.loops_back,
            merged_steer,
            merged_loop,
            solution.solves + candidate.solves,
        )

    def _best(self, y_offset: float, guesses) -> StartSolution | None:
        """The lowest-cost converged solve over ``guesses``; None if none converged.

        Some warm starts fail (NaN): the generated SQP uses the exact, indefinite
        Hessian, and its QP can step to τ < 0. Such solves are skipped.
        """
        x0 = self.start(y_offset)
        branches: dict[bool, tuple[TimingResult, float]] = {}
        solves = 0
        for guess in guesses:
            result = self.problem.solve(
                x0,
                START_VELOCITY,
                WAYPOINTS,
                warm_start=guess,
                ctrl_cost=self.ctrl_cost,
                time_cost=self.time_cost,
            )
            solves += 1
            if not result.ok or not np.isfinite(result.cost):
                continue
            amount = overshoot(result)
            loops = amount > self.margin
            if loops not in branches or result.cost < branches[loops][0].cost:
                branches[loops] = (result, amount)
        if not branches:
            return None
        loops_back = min(branches, key=lambda key: branches[key][0].cost)
        best, amount = branches[loops_back]
        costs = {key: value[0].cost for key, value in branches.items()}
        return StartSolution(
            y_offset, best, amount, loops_back, costs.get(False), costs.get(True), solves
        )


def _min_or_none(a: float | None, b: float | None) -> float | None:
    values = [value for value in (a, b) if value is not None]
    return min(values) if values else None


def _sweep(study: _Study, offsets: np.ndarray) -> list[StartSolution]:
    """Multi-start every offset, then pass neighbours' best solutions up and down."""
    solutions = [study.solve(y) for y in offsets]
    for _ in range(MAX_SWEEPS):
        before = [solution.best.cost for solution in solutions]
        for index in range(1, len(solutions)):
            solutions[index] = study.improve(solutions[index], solutions[index - 1].best)
        for index in range(len(solutions) - 2, -1, -1):
            solutions[index] = study.improve(solutions[index], solutions[index + 1].best)
        after = [solution.best.cost for solution in solutions]
        if np.allclose(before, after, rtol=1e-9, atol=1e-12):
            break
    return solutions


def _refine_switch(study: _Study, low: StartSolution, high: StartSolution):
    """Bisection on the y offset between two starts of different branches."""
    for _ in range(BISECTION_STEPS):
        middle = study.solve(0.5 * (low.y_offset + high.y_offset), (low.best, high.best))
        if middle.loops_back == low.loops_back:
            low = middle
        else:
            high = middle
    return low, high


def _plot(solutions: list[StartSolution], switch: float | None, args, path: str) -> None:
    """Overview (equal aspect) and a zoom around x_1, where the two behaviours differ."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    offsets = np.array([solution.y_offset for solution in solutions])
    norm = matplotlib.colors.Normalize(offsets.min(), offsets.max())
    colormap = matplotlib.colormaps["viridis"]
    figure, (overview, zoom) = plt.subplots(
        1, 2, figsize=(11.5, 5.8), layout="constrained", width_ratios=[1.0, 1.25]
    )
    zoom_points = []
    for solution in solutions:
        spline = solution.best.spline()
        times = np.linspace(0.0, spline.duration, SAMPLES_PER_TRAJECTORY)
        path_points = spline.position(times)
        zoom_points.append(path_points[path_points[:, 1] < 0.5 * WAYPOINTS[1, 1]])
        color = colormap(norm(solution.y_offset))
        for axes in (overview, zoom):
            axes.plot(
                path_points[:, 0],
                path_points[:, 1],
                color=color,
                linewidth=1.4,
                linestyle="--" if solution.loops_back else "-",
            )
            axes.plot(
                *solution.best.x0,
                marker="^",
                color=color,
                markersize=8,
                markeredgecolor="black",
                markeredgewidth=0.5,
                linestyle="none",
            )
    for axes in (overview, zoom):
        axes.plot(
            WAYPOINTS[:, 0],
            WAYPOINTS[:, 1],
            "o",
            color="crimson",
            markersize=9,
            markeredgecolor="black",
            zorder=5,
        )
        for index, waypoint in enumerate(WAYPOINTS, start=1):
            axes.annotate(
                f"$x_{index}$",
                waypoint,
                xytext=(-22, 2),
                textcoords="offset points",
                fontsize=13,
                color="crimson",
            )
        axes.set_xlabel("x")
        axes.set_ylabel("y")
        axes.grid(alpha=0.3)
    overview.set_aspect("equal", adjustable="datalim")
    overview.set_title("all trajectories (equal axes)", fontsize=11)
    near = np.vstack(zoom_points)
    low, high = near.min(axis=0), near.max(axis=0)
    pad = 0.08 * (high - low)
    zoom.set_xlim(low[0] - pad[0], high[0] + pad[0])
    zoom.set_ylim(low[1] - pad[1], high[1] + pad[1])
    zoom.set_title("near $x_1$ (stretched x axis)", fontsize=11)
    if switch is not None:
        zoom.axhline(switch, color="gray", linewidth=0.8, linestyle=":")
        zoom.annotate(
            f"switch, y = {switch:.3f}",
            (low[0] - 0.5 * pad[0], switch),
            xytext=(0, 4),
            textcoords="offset points",
            fontsize=9,
            color="gray",
        )
    colorbar = figure.colorbar(matplotlib.cm.ScalarMappable(norm, colormap), ax=zoom, shrink=0.85)
    colorbar.set_label("start y offset")
    legend = [
        Line2D([], [], color="gray", linestyle="-", label="steers through $x_1$"),
        Line2D([], [], color="gray", linestyle="--", label="passes $x_1$, loops back"),
        Line2D(
            [],
            [],
            color="gray",
            marker="^",
            linestyle="none",
            markeredgecolor="black",
            label=r"start, $\dot x=(0,1)$",
        ),
        Line2D(
            [],
            [],
            color="crimson",
            marker="o",
            linestyle="none",
            markeredgecolor="black",
            label="waypoints",
        ),
    ]
    overview.legend(handles=legend, loc="lower left", fontsize=9)
    figure.suptitle(
        f"Timing-optimal paths through $x_1$=(0,0), $x_2$=(0,1) from x offset "
        f"{args.x_offset:g} (α = {args.ctrl_cost:g}, time cost {args.time_cost:g})",
        fontsize=12,
    )
    figure.savefig(path, dpi=120)
    plt.close(figure)


def run(args: argparse.Namespace) -> dict:
    """Solve every start, find the switch, print a table and write timing_2d.png."""
    count = QUICK_COUNT if args.quick else args.count
    if count < 2:
        raise ValueError(f"--count must be at least 2, got {count}")
    if not args.y_min < args.y_max:
        raise ValueError(f"--y-min must be below --y-max, got {args.y_min} and {args.y_max}")
    options = TimingOptions(time_cost=args.time_cost, ctrl_cost=args.ctrl_cost)
    problem = TimingProblem(len(WAYPOINTS), WAYPOINTS.shape[1], options)
    study = _Study(problem, args.x_offset, args.margin, args.ctrl_cost, args.time_cost)
    offsets = np.linspace(args.y_min, args.y_max, count)
    solutions = _sweep(study, offsets)

    switches = []
    for low, high in zip(solutions[:-1], solutions[1:], strict=True):
        if low.loops_back != high.loops_back:
            refined_low, refined_high = _refine_switch(study, low, high)
            switches.append(
                {
                    "y_offset": float(0.5 * (refined_low.y_offset + refined_high.y_offset)),
                    "bracket": [float(refined_low.y_offset), float(refined_high.y_offset)],
                    "from_loops_back": low.loops_back,
                    "total_time_below": float(np.sum(refined_low.best.tau)),
                    "total_time_above": float(np.sum(refined_high.best.tau)),
                    "cost": float(0.5 * (refined_low.best.cost + refined_high.best.cost)),
                }
            )
            jump = abs(switches[-1]["total_time_above"] - switches[-1]["total_time_below"])
            switches[-1]["total_time_jump"] = jump
            switches[-1]["discontinuous"] = bool(jump > JUMP_THRESHOLD_S)
    switch = switches[0]["y_offset"] if switches else None

    table = report.markdown_table(
        [
            "y offset",
            "τ_1",
            "τ_2",
            "total [s]",
            "cost",
            "steer cost",
            "loop cost",
            "overshoot",
            "loops back",
        ],
        [
            [
                f"{solution.y_offset:.3f}",
                f"{solution.best.tau[0]:.3f}",
                f"{solution.best.tau[1]:.3f}",
                f"{np.sum(solution.best.tau):.3f}",
                f"{solution.best.cost:.3f}",
                report.number(solution.cost_steer, 3),
                report.number(solution.cost_loop, 3),
                f"{solution.overshoot:.3f}",
                "yes" if solution.loops_back else "no",
            ]
            for solution in solutions
        ],
    )
    print(table)
    for item in switches:
        kind = "discontinuous" if item["discontinuous"] else "continuous"
        print(
            f"\nswitch at y offset {item['y_offset']:.4f} ({kind}): total time "
            f"{item['total_time_below']:.3f} s -> {item['total_time_above']:.3f} s"
        )
    if not switches:
        print("\nno switch between steering and looping back in this range")

    figure_path = report.figure_path(args.out, FIGURES[0])
    _plot(solutions, switch, args, figure_path)
    report.status(f"wrote {figure_path}")
    return {
        "starts": [
            {
                "y_offset": float(solution.y_offset),
                "x_offset": float(args.x_offset),
                "tau": solution.best.tau.tolist(),
                "vels": solution.best.vels.tolist(),
                "cost": float(solution.best.cost),
                "total_time": float(np.sum(solution.best.tau)),
                "loops_back": bool(solution.loops_back),
                "overshoot": solution.overshoot,
                "cost_steer": solution.cost_steer,
                "cost_loop": solution.cost_loop,
                "solves": solution.solves,
            }
            for solution in solutions
        ],
        "switch_y_offset": switch,
        "switches": switches,
        "figure": figure_path,
        "markdown": table,
        "settings": {
            "waypoints": WAYPOINTS.tolist(),
            "start_velocity": START_VELOCITY.tolist(),
            "x_offset": args.x_offset,
            "y_min": args.y_min,
            "y_max": args.y_max,
            "count": count,
            "ctrl_cost": args.ctrl_cost,
            "time_cost": args.time_cost,
            "margin": args.margin,
            "tau_min": options.tau_min,
        },
    }
