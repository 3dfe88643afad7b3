"""The run loop shared by the scenarios: SecMPC cycles against a :class:`~.world.World`.

The loop runs the controller every period of simulated time. On the **honest clock**
(the default) the world keeps moving while the controller computes: a cycle that starts
at :math:`t` and computes for :math:`c` seconds (its measured compute time, times
``compute_scale``) switches the command at :math:`t + c`; until then the robot tracks
the previous path (at the start, it holds still). A cycle with :math:`c` over the period
is *late*, and the next cycle starts at the first period boundary after :math:`t + c`;
every boundary skipped is a *deadline miss*. On the **ideal clock** compute is free:
every command switches at the cycle's own time, as in a debugger, and the sub-problems'
time budgets are off, so a run does not depend on how fast (or how loaded) the machine
is.

The controller's background worker computes in the idle rest of each period
(:meth:`~secmpc_casadi.cycle.SecMPC.grant`), as it would on one real-time core; on the
ideal clock its results are ready at the next cycle.
"""

from __future__ import annotations

import math
import time as wall_clock
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from secmpc_casadi.cycle import CycleReport, SecMPC
from secmpc_casadi.cycle_log import CycleInputs, CycleLog
from secmpc_casadi.cycle_report import FALLBACK_EVENTS, CycleEvent
from secmpc_casadi.exceptions import InvalidOptionError
from secmpc_casadi.heap import frozen_heap
from secmpc_casadi.sims.host import steal_s
from secmpc_casadi.sims.world import Command, Measurement, SensesContacts, World

HOLD_FOR_S = 1.0  # the task must hold this long to count as success [s]
COLLISION_EVENTS_KEPT = 20  # cycles with unintended contacts listed in the summary


@dataclass(frozen=True)
class Clock:
    """How controller compute time enters the simulation.

    Attributes:
        realtime: the honest clock (see the module docstring); ``False`` is the ideal
            clock, where compute is free.
        compute_scale: factor on every measured compute time, to emulate a slower
            (> 1) or faster (< 1) computer; the controller's time budgets and its
            background jobs are measured on that computer's clock too (see
            :attr:`~secmpc_casadi.cycle.SecMPC.compute_scale`).
        extra_delay: fault injection: ``time -> seconds`` added to the delay of the
            cycle that starts at ``time``, on either clock (a compute spike); ``None``:
            none.
    """

    realtime: bool = True
    compute_scale: float = 1.0
    extra_delay: Callable[[float], float] | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.compute_scale) and self.compute_scale > 0):
            raise InvalidOptionError(
                f"compute_scale must be positive and finite, got {self.compute_scale!r}"
            )

    def delay_s(self, compute_ms: float, time: float = 0.0) -> float:
        """How long after its start (at ``time``) a cycle's command takes effect [s]."""
        delay = self.compute_scale * compute_ms / 1e3 if self.realtime else 0.0
        if self.extra_delay is not None:
            delay += max(0.0, float(self.extra_delay(time)))
        return delay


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
    """What a run did; :meth:`summary` is the ``secmpc run`` JSON document.

    ``success`` means the task held for :data:`HOLD_FOR_S` once the sequence was done
    (``task_completed``) and no cycle had an unintended contact (``collisions`` = 0).
    ``min_clearance_m`` is the smallest clearance the world reported at the end of a
    cycle (``None`` for a world without contact sensing, see
    :class:`~secmpc_casadi.sims.world.SensesContacts`); ``collision_events`` lists the
    first :data:`COLLISION_EVENTS_KEPT` cycles with unintended contacts, with the pairs.
    ``cycle_ms`` are the cycles' wall times (what the honest clock charges), ``cpu_ms``
    their threads' CPU times: a cycle much longer on the wall than on its CPU waited
    for the processor. ``subproblem_ms`` holds the solve times of the cycles where a
    sub-problem ran; ``cycle_subproblem_ms`` the same, one entry per cycle (NaN where
    it did not run), aligned with ``cycle_ms``. ``cycle_steal_ms`` is the time the
    hypervisor took from the process's cores during each cycle (10 ms resolution, NaN
    where unknown; see :mod:`~secmpc_casadi.sims.host`), and ``cycle_span_s`` each
    cycle's call on the ``time.perf_counter`` clock, ``(start, end)`` [s], to place it
    among a :class:`~secmpc_casadi.sims.stall_probe.StallProbe`'s stalls.
    """

    success: bool = False
    task_completed: bool = False
    min_clearance_m: float | None = None
    collisions: int = 0
    collision_events: list[dict] = field(default_factory=list)
    completion_time: float | None = None
    backtracks: int = 0
    phase_progressions: int = 0
    missed_waypoints: int = 0
    interventions: list[dict] = field(default_factory=list)
    cycle_ms: list[float] = field(default_factory=list)
    cpu_ms: list[float] = field(default_factory=list)
    subproblem_ms: dict[str, list[float]] = field(
        default_factory=lambda: {"waypoints": [], "timing": [], "short_path": []}
    )
    subproblem_iterations: dict[str, list[int]] = field(
        default_factory=lambda: {"waypoints": [], "timing": [], "short_path": []}
    )
    cycle_subproblem_ms: dict[str, list[float]] = field(
        default_factory=lambda: {"waypoints": [], "timing": [], "short_path": []}
    )
    cycle_steal_ms: list[float] = field(default_factory=list)
    cycle_span_s: list[tuple[float, float]] = field(default_factory=list)
    fallbacks: int = 0
    realtime: bool = True
    deadline_misses: int = 0
    late_cycles: int = 0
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
            "cpu_ms": stats(self.cpu_ms),
            "subproblem_ms": {name: stats(v) for name, v in self.subproblem_ms.items()},
            "fallbacks": self.fallbacks,
            "realtime": self.realtime,
            "deadline_misses": self.deadline_misses,
            "late_cycles": self.late_cycles,
            "cycles": len(self.cycle_ms),
            "simulated_s": self.duration,
            "final_task_error": self.final_task_error,
            "task_completed": self.task_completed,
            "min_clearance_m": self.min_clearance_m,
            "collisions": self.collisions,
            "collision_events": self.collision_events,
        }


class HoldPath:
    """Hold a configuration: the command before the first cycle's path is ready."""

    def __init__(self, q: np.ndarray) -> None:
        self._q = np.asarray(q, dtype=float).copy()

    def position(self, t: float) -> np.ndarray:
        return self._q.copy()

    def velocity(self, t: float) -> np.ndarray:
        return np.zeros_like(self._q)

    def acceleration(self, t: float) -> np.ndarray:
        return np.zeros_like(self._q)


class DelayedPath:
    """The previous command's path until ``switch_time``, then the new one."""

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


def run_loop(
    mpc: SecMPC,
    world: World,
    duration: float,
    *,
    period: float | None = None,
    clock: Clock | None = None,
    verbose: bool = False,
    video_every: int = 0,
    observe: Callable[[Mapping[str, np.ndarray]], Mapping[str, np.ndarray]] | None = None,
    log_extra: Callable[[CycleReport, Measurement], Mapping[str, float]] | None = None,
    keep_log: bool = True,
    after_cycle: Callable[[int, CycleReport], None] | None = None,
) -> RunOutcome:
    """Cycle ``mpc`` against ``world`` for up to ``duration`` seconds of world time.

    Args:
        mpc: the controller (prepare it first, or the first cycles compile).
        world: anything with the :class:`~secmpc_casadi.sims.world.World` calls.
        duration: time limit [s] of world time.
        period: the cycle period [s] (default: ``mpc.options.cycle_period_s``).
        clock: the honest clock (default) or the ideal one, see :class:`Clock`.
        verbose: print every cycle's report summary.
        video_every: keep every k-th cycle's ``world.render()`` frame in
            ``outcome.frames`` (0: none).
        observe: maps what the world measures to the task's parameters (default: they
            are the same).
        log_extra: ``(report, measurement) -> {name: value}``, more columns of the
            cycle log (stored as ``extra_<name>``, beside ``extra_task_error``).
        keep_log: keep the per-cycle log (``False`` for long runs).
        after_cycle: ``(index, report)``, called after every cycle.

    Returns:
        The :class:`RunOutcome`. The run ends early once the task has held for
        :data:`HOLD_FOR_S` after the MPC finished its sequence; ``completion_time`` is
        when the final holding streak began. See the module docstring for the clock.
    """
    period = mpc.options.cycle_period_s if period is None else period
    clock = clock or Clock()
    with _controller_for(mpc, clock):
        outcome = RunOutcome(realtime=clock.realtime)
        time, held_since = 0.0, None
        report: CycleReport | None = None
        tracked = None  # the path the robot tracks when the next cycle starts
        cycles = 0
        while time < duration - 1e-9:
            outcome.interventions.extend(world.intervene(time, report))
            measurement = world.measure(time)
            parameters = measurement.parameters
            if observe is not None:
                parameters = observe(parameters)
            measured_at = measurement.measured_at
            stolen, started = steal_s(), wall_clock.perf_counter()
            report = mpc.step(
                time, measurement.q, measurement.qdot, parameters, measured_at=measured_at
            )
            outcome.cycle_span_s.append((started, wall_clock.perf_counter()))
            outcome.cycle_steal_ms.append(1e3 * (steal_s() - stolen))
            _count(outcome, report)
            if keep_log:
                extra = {"task_error": world.task_error()}
                if log_extra is not None:
                    extra.update(log_extra(report, measurement))
                inputs = CycleInputs(time, measurement.q, measurement.qdot, parameters, measured_at)
                outcome.log.append(report, extra=extra, inputs=inputs)
            if verbose:
                print(report.summary())
            delay = clock.delay_s(report.compute_ms, time)
            if tracked is None:  # until the first command takes effect, hold where it starts
                tracked = HoldPath(report.path.position(time))
            path = report.path if delay <= 0 else DelayedPath(tracked, report.path, time + delay)
            world.apply(Command(path, report.gripper, time + delay))
            tracked = report.path
            boundaries = max(1, math.ceil(delay / period - 1e-9)) if delay > 0 else 1
            outcome.late_cycles += delay > period
            outcome.deadline_misses += boundaries - 1
            step = boundaries * period
            world.step(time, step)
            _sense_contacts(outcome, world, time)
            # The controller is idle for the rest of the period: its background worker's time.
            mpc.grant(step - delay if clock.realtime else math.inf)
            cycles += 1
            if video_every and cycles % video_every == 0:
                outcome.frames.append(world.render())
            time += step
            if after_cycle is not None:
                after_cycle(cycles - 1, report)
            if report.done and world.task_holds():
                held_since = time if held_since is None else held_since
                if time - held_since >= HOLD_FOR_S - 1e-9:
                    outcome.task_completed = True
                    outcome.success = outcome.collisions == 0
                    outcome.completion_time = held_since
                    break
            else:
                held_since = None
        outcome.duration = time
        outcome.final_task_error = float(world.task_error())
        return outcome


@contextmanager
def _controller_for(mpc: SecMPC, clock: Clock) -> Iterator[None]:
    """``mpc`` set up for a run on ``clock``: its time budgets on only with the honest
    clock (with free compute they would only add noise) and measured on the emulated
    computer's clock (:attr:`SecMPC.compute_scale <secmpc_casadi.cycle.SecMPC.compute_scale>`),
    both restored afterwards, and the heap frozen (a full collection of the controller's
    objects took 22–37 ms inside a cycle, see :mod:`secmpc_casadi.heap`; frozen,
    0.3–0.6 ms)."""
    budgets, scale = mpc.time_budgets, mpc.compute_scale
    mpc.time_budgets = clock.realtime
    mpc.compute_scale = clock.compute_scale
    mpc.grant(0.0)  # emulated from the first cycle on: jobs compute in the idle time granted
    try:
        with frozen_heap():
            yield
    finally:
        mpc.time_budgets = budgets
        mpc.compute_scale = scale


def _sense_contacts(outcome: RunOutcome, world: World, time: float) -> None:
    """Clearance and unintended contacts of the step just simulated."""
    if not isinstance(world, SensesContacts):
        return
    clearance = world.clearance()
    if clearance is not None:
        previous = outcome.min_clearance_m
        outcome.min_clearance_m = clearance if previous is None else min(previous, clearance)
    contacts = world.unintended_contacts()
    if contacts:
        outcome.collisions += 1
        if len(outcome.collision_events) < COLLISION_EVENTS_KEPT:
            outcome.collision_events.append({"time": time, "contacts": list(contacts)})


def _count(outcome: RunOutcome, report: CycleReport) -> None:
    outcome.cycle_ms.append(report.compute_ms)
    outcome.cpu_ms.append(report.cpu_ms)
    for name in ("waypoints", "timing", "short_path"):
        sub = getattr(report, f"{name}_report")
        ran = sub.status is not None
        outcome.cycle_subproblem_ms[name].append(sub.solve_ms if ran else math.nan)
        if ran:
            outcome.subproblem_ms[name].append(sub.solve_ms)
            outcome.subproblem_iterations[name].append(sub.iterations)
    outcome.backtracks += len(report.backtracks)
    outcome.phase_progressions += CycleEvent.PROGRESSED in report.events
    outcome.missed_waypoints += CycleEvent.MISSED in report.events
    outcome.fallbacks += bool(FALLBACK_EVENTS.intersection(report.events))
