"""The run loop shared by the scenarios: SecMPC cycles against a world, with a summary.

A *world* advances the robot and the objects between cycles and reports what the
controller measures. The kinematic worlds of this package track the short path
perfectly (the robot state after a cycle is the path at the next cycle's time) and
move objects with simple quasi-static models; the MuJoCo worlds simulate physics.

World protocol (duck-typed):
    ``measure(time) -> dict`` parameters as the controller sees them;
    ``advance(time, path, duration) -> (q, qdot)`` run the world for ``duration`` while the
    robot follows ``path`` (a :class:`~secmpc_casadi.short_path.ShortPathResult`);
    ``intervene(time, report) -> list[dict]`` scripted interventions applied now;
    ``task_error() -> float`` and ``task_holds() -> bool``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from secmpc_casadi.cycle import CycleReport, SecMPC
from secmpc_casadi.cycle_log import CycleLog
from secmpc_casadi.exceptions import InvalidInputError

HOLD_FOR_S = 1.0  # the task must hold this long to count as success [s]


def parse_interventions(
    value: str, available: tuple[str, ...], default: tuple[str, ...]
) -> tuple[str, ...]:
    """``none``, ``default``, ``all`` or a comma-separated list of names from
    ``available``; raises :class:`InvalidInputError` naming unknown ones."""
    if value == "none":
        return ()
    if value == "default":
        return default
    if value == "all":
        return available
    names = tuple(name.strip() for name in value.split(",") if name.strip())
    unknown = [name for name in names if name not in available]
    if unknown:
        raise InvalidInputError(
            f"unknown interventions {unknown}; choose none, default, all or from "
            f"{', '.join(available)}"
        )
    return names


def distribution(values) -> dict:
    """``{"median", "p99", "max"}`` of a list of numbers (``None`` entries when empty)."""
    array = np.asarray(values, dtype=float)
    if array.size == 0:
        return {"median": None, "p99": None, "max": None}
    return {
        "median": float(np.median(array)),
        "p99": float(np.percentile(array, 99)),
        "max": float(array.max()),
    }


@dataclass
class RunOutcome:
    """What a run did; :meth:`summary` is the ``secmpc run`` JSON document."""

    success: bool = False
    completion_time: float | None = None
    backtracks: int = 0
    phase_progressions: int = 0
    missed_waypoints: int = 0
    interventions: list[dict] = field(default_factory=list)
    cycle_ms: list[float] = field(default_factory=list)
    subproblem_ms: dict[str, list[float]] = field(
        default_factory=lambda: {"waypoints": [], "timing": [], "short_path": []}
    )
    fallbacks: int = 0
    frames: list = field(default_factory=list)
    duration: float = 0.0
    final_task_error: float = float("nan")
    log: CycleLog = field(default_factory=CycleLog)

    def summary(self) -> dict:
        stats = distribution
        return {
            "success": self.success,
            "completion_time": self.completion_time,
            "backtracks": self.backtracks,
            "phase_progressions": self.phase_progressions,
            "missed_waypoints": self.missed_waypoints,
            "interventions": self.interventions,
            "cycle_ms": stats(self.cycle_ms),
            "subproblem_ms": {name: stats(v) for name, v in self.subproblem_ms.items()},
            "fallbacks": self.fallbacks,
            "cycles": len(self.cycle_ms),
            "simulated_s": self.duration,
            "final_task_error": self.final_task_error,
        }


def run_loop(
    mpc: SecMPC,
    world,
    q0: np.ndarray,
    duration: float,
    period: float | None = None,
    verbose: bool = False,
    latency: bool = False,
    video_every: int = 0,
) -> RunOutcome:
    """Cycle ``mpc`` against ``world`` for up to ``duration`` seconds of world time.

    The run ends early once the task has held for :data:`HOLD_FOR_S` after the MPC
    finished its sequence. ``completion_time`` is when the final holding streak began.
    With ``latency``, each cycle's path reaches the world only after the cycle's measured
    compute time (until then the world follows the previous path). With ``video_every``
    = k, every k-th cycle the world's ``render()`` frame is kept in ``outcome.frames``.
    """
    period = mpc.options.cycle_period_s if period is None else period
    outcome = RunOutcome()
    q, qdot = np.asarray(q0, dtype=float), np.zeros_like(q0, dtype=float)
    time, held_since = 0.0, None
    previous_path, cycles = None, 0
    while time < duration - 1e-9:
        outcome.interventions.extend(world.intervene(time, mpc))
        report: CycleReport = mpc.step(time, q, qdot, world.measure(time))
        _count(outcome, report)
        outcome.log.append(report, q, qdot, {"task_error": world.task_error()})
        if verbose:
            print(report.summary())
        path = report.path
        if latency and previous_path is not None:
            path = DelayedPath(previous_path, report.path, time + report.compute_ms / 1e3)
        previous_path = report.path
        q, qdot = world.advance(time, path, period)
        cycles += 1
        if video_every and cycles % video_every == 0:
            outcome.frames.append(world.render())
        time += period
        if report.done and world.task_holds():
            held_since = time if held_since is None else held_since
            if time - held_since >= HOLD_FOR_S - 1e-9:
                outcome.success = True
                outcome.completion_time = held_since
                break
        else:
            held_since = None
    outcome.duration = time
    outcome.final_task_error = float(world.task_error())
    return outcome


def _count(outcome: RunOutcome, report: CycleReport) -> None:
    from secmpc_casadi.cycle import CycleEvent

    outcome.cycle_ms.append(report.compute_ms)
    for name in ("waypoints", "timing", "short_path"):
        sub = getattr(report, f"{name}_report")
        if sub.status is not None:
            outcome.subproblem_ms[name].append(sub.solve_ms)
    outcome.backtracks += len(report.backtracks)
    outcome.phase_progressions += CycleEvent.PROGRESSED in report.events
    outcome.missed_waypoints += CycleEvent.MISSED in report.events
    outcome.fallbacks += any(
        e in report.events
        for e in (
            CycleEvent.WAYPOINTS_FALLBACK,
            CycleEvent.TIMING_FALLBACK,
            CycleEvent.SHORT_PATH_FALLBACK,
        )
    )


class DelayedPath:
    """The previous cycle's path until ``switch_time``, then the new one (latency mode)."""

    def __init__(self, previous, current, switch_time: float) -> None:
        self.previous, self.current, self.switch_time = previous, current, switch_time

    def _pick(self, t: float):
        return self.previous if t < self.switch_time else self.current

    def position(self, t: float) -> np.ndarray:
        return self._pick(t).position(t)

    def velocity(self, t: float) -> np.ndarray:
        return self._pick(t).velocity(t)

    def acceleration(self, t: float) -> np.ndarray:
        return self._pick(t).acceleration(t)


class PerfectTrackingWorld:
    """A world where the robot follows the short path exactly and nothing else moves
    unless ``intervention(time, mpc, parameters)`` changes the parameters in place (and
    returns a description dict, or ``None``)."""

    def __init__(self, parameters: dict, task_error=None, intervention=None) -> None:
        self.parameters = {name: np.array(value, dtype=float) for name, value in parameters.items()}
        self._task_error = task_error
        self._intervention = intervention

    def measure(self, time: float) -> dict:
        return {name: value.copy() for name, value in self.parameters.items()}

    def intervene(self, time: float, mpc: SecMPC) -> list[dict]:
        if self._intervention is None:
            return []
        applied = self._intervention(time, mpc, self.parameters)
        return [applied] if applied else []

    def advance(self, time: float, path, duration: float):
        end = time + duration
        return path.position(end), path.velocity(end)

    def task_error(self) -> float:
        return 0.0 if self._task_error is None else float(self._task_error(self.parameters))

    def task_holds(self) -> bool:
        return True


def add_run_arguments(
    parser, interventions: tuple[str, ...], duration: float, kinematic_help: str
) -> None:
    """The options every ``secmpc run`` of a SecMPC scenario shares."""
    parser.add_argument("--seed", type=int, default=0, help="scene and intervention seed")
    parser.add_argument(
        "--interventions",
        default="default",
        help="none, default, all, or a comma-separated list of: " + ", ".join(interventions),
    )
    parser.add_argument("--duration", type=float, default=duration, help="time limit [s]")
    parser.add_argument("--kinematic", action="store_true", help=kinematic_help)
    parser.add_argument("--plot", metavar="OUT.png", help="plot phase, τ, task error, compute")
    parser.add_argument("--log", metavar="OUT.npz", help="write the per-cycle log")
    parser.add_argument("--json", metavar="OUT.json", help="write the summary as JSON")
    parser.add_argument("--verbose", action="store_true", help="print every cycle")
    parser.add_argument(
        "--video", metavar="OUT.gif", help="render a video, .gif or .mp4 (MuJoCo mode)"
    )
    parser.add_argument(
        "--latency",
        action="store_true",
        help="delay each cycle's path by its measured compute time (MuJoCo mode)",
    )
    parser.add_argument(
        "--noise", type=float, default=0.0, help="std of measured object positions [m]"
    )


VIDEO_EVERY = 2  # cycles per video frame (60 ms at the 30 ms period)


def run_options(args) -> dict:
    """The keyword arguments every scenario's run function takes from the options of
    :func:`add_run_arguments`; ``--video`` and ``--latency`` need the physics simulation."""
    if args.kinematic and (args.video or args.latency):
        raise InvalidInputError(
            "--video and --latency need the MuJoCo simulation (drop --kinematic)"
        )
    return {
        "verbose": args.verbose,
        "latency": args.latency,
        "noise": args.noise,
        "video_every": VIDEO_EVERY if args.video else 0,
    }


def write_outputs(args, summary: dict, outcome: RunOutcome, task_error: str | None) -> None:
    """Print the summary and write the plot, log, video and JSON the options asked for."""
    import json
    from pathlib import Path

    print_summary(summary)
    if getattr(args, "video", None):
        from sims.mujoco_scene import save_video

        frame_s = VIDEO_EVERY * summary.get("cycle_period_s", 0.03)
        print(f"wrote {save_video(outcome.frames, args.video, frame_s)}")
    if args.plot:
        title = f"{summary['scenario']}, seed {summary['seed']}"
        outcome.log.plot(args.plot, title=title, task_error=task_error)
        print(f"wrote {args.plot}")
    if args.log:
        print(f"wrote {outcome.log.save(args.log)}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(summary, indent=2) + "\n")
        print(f"wrote {args.json}")


def print_summary(summary: dict) -> None:
    """The one-screen summary of a ``secmpc run`` of a manipulation scenario."""
    verdict = "SUCCESS" if summary["success"] else "FAILED"
    done = summary["completion_time"]
    print(
        f"{summary['scenario']} (seed {summary['seed']}, "
        f"{'kinematic' if summary['kinematic'] else 'MuJoCo'}):"
        f" {verdict}" + (f" at {done:.2f} s" if done is not None else "")
    )
    print(
        f"  progressions {summary['phase_progressions']}, backtracks {summary['backtracks']}, "
        f"missed waypoints {summary['missed_waypoints']}, fallbacks {summary['fallbacks']}"
    )
    if "gates_passed" in summary:
        print(f"  gates passed {summary['gates_passed']}, missed {summary['gate_misses']}")
    for item in summary["interventions"]:
        print(f"  intervention {item['kind']} at {item['time']:.2f} s")
    cycle = summary["cycle_ms"]
    print(
        f"  cycle {cycle['median']:.2f} ms median, {cycle['p99']:.2f} p99, {cycle['max']:.1f} max"
        f" over {summary['cycles']} cycles; final task error {summary['final_task_error']:.3g}"
    )
    for name, stats in summary["subproblem_ms"].items():
        if stats["median"] is not None:
            print(f"    {name:>10}: {stats['median']:.2f} ms median, {stats['p99']:.2f} p99")
