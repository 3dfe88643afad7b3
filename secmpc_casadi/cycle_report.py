"""What one SecMPC cycle reports: its status, its events and each sub-problem's outcome."""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from secmpc_casadi.nlp import SolverStatus
from secmpc_casadi.problem import GripperAction
from secmpc_casadi.short_path import ShortPathResult
from secmpc_casadi.splines import CubicSpline
from secmpc_casadi.waypoints import WaypointsResult


class CycleEvent(enum.Enum):
    """What happened in one cycle (several may happen at once).

    ``ADOPTED``: a background solve's result became a sub-problem's warm start.
    ``CAPPED``: a sub-problem stopped at its iteration cap or time budget and the cycle
    used its best iterate. ``REJECTED``: some measured field was invalid and its last
    valid value was used (``rejected`` says which and why). ``STALE_MEASUREMENT``: the
    data was missing or too old to plan on: the cycle held the robot still.
    """

    PROGRESSED = "progressed"
    MISSED = "missed"
    BACKTRACKED = "backtracked"
    CUTOFF = "cutoff"
    DONE = "done"
    WAYPOINTS_FALLBACK = "waypoints_fallback"
    TIMING_FALLBACK = "timing_fallback"
    SHORT_PATH_FALLBACK = "short_path_fallback"
    HOLD = "hold"
    ADOPTED = "adopted"
    CAPPED = "capped"
    REJECTED = "rejected"
    STALE_MEASUREMENT = "stale_measurement"


#: Events that mean a sub-problem's own solution was not used this cycle.
FALLBACK_EVENTS = frozenset(
    {CycleEvent.WAYPOINTS_FALLBACK, CycleEvent.TIMING_FALLBACK, CycleEvent.SHORT_PATH_FALLBACK}
)


class CycleStatus(enum.Enum):
    """The overall verdict of a cycle, beside its events (ruckig's ``Result``).

    Attributes:
        OK: every sub-problem that ran gave a usable solution of its own.
        DEGRADED: the command is valid, but some sub-problem fell back to an earlier
            solution (see the events and ``stale_s``).
        FAILED: no valid path existed: the command holds the start position.
    """

    OK = "ok"
    DEGRADED = "degraded"
    FAILED = "failed"


@dataclass(frozen=True)
class SubProblemReport:
    """Status, iterations and time of one sub-problem in one cycle (``None``: skipped)."""

    status: SolverStatus | None
    iterations: int
    solve_ms: float


@dataclass(frozen=True)
class CycleReport:
    """Result of one cycle.

    Attributes:
        time: real time of the cycle [s].
        phase: κ after this cycle (1-based; K + 1 once done).
        passed: waypoints passed so far (grows past K in never-done mode).
        status: the overall verdict, see :class:`CycleStatus`.
        tau: τ of the remaining waypoints [s].
        waypoints: robot dofs of x_{κ:K} used this cycle.
        waypoint_dofs: manipulation dofs of x_{κ:K}.
        events: what happened.
        backtracks: (from, to) phase pairs of this cycle's backtracks.
        waypoint_error: violation of φ̂_κ at the measured state in step 2 (NaN when no
            transition was expected, so nothing was checked).
        running_error: violation of φ̄_κ at the measured state (step 3's check).
        running_worst: label of the worst running row.
        waypoints_report, timing_report, short_path_report: per sub-problem.
        waypoints_result: the waypoints solve (feasibility, worst constraint).
        path: the short path to track.
        spline: ξ*, the timing spline from the reference start state.
        compute_ms: wall time of the whole cycle [ms].
        cpu_ms: CPU time of the cycle in its own thread [ms]: its compute without the
            time the thread waited for the processor (e.g. another process on its
            core); NaN where the platform has no thread clock. In a virtual machine,
            time the host takes from the virtual CPU still counts as CPU time.
        stale_s: the sub-problems (``"waypoints"``, ``"timing"``, ``"short_path"``) that
            ran on an earlier solution this cycle, with how long ago their last own valid
            solution was [s].
        background: the sub-problems with a background solve pending after this cycle.
        gripper: the gripper command of the current phase (``None``: no gripper).
        rejected: the measured fields replaced by their last valid value, with why.
    """

    time: float
    phase: int
    passed: int
    status: CycleStatus
    tau: np.ndarray
    waypoints: np.ndarray
    waypoint_dofs: np.ndarray
    events: tuple[CycleEvent, ...]
    backtracks: tuple[tuple[int, int], ...]
    waypoint_error: float
    running_error: float
    running_worst: str | None
    waypoints_report: SubProblemReport
    timing_report: SubProblemReport
    short_path_report: SubProblemReport
    waypoints_result: WaypointsResult | None
    path: ShortPathResult
    spline: CubicSpline | None
    compute_ms: float
    stale_s: Mapping[str, float] = field(default_factory=dict)
    background: tuple[str, ...] = ()
    gripper: GripperAction | None = None
    rejected: tuple[str, ...] = ()
    cpu_ms: float = math.nan

    @property
    def done(self) -> bool:
        return CycleEvent.DONE in self.events

    def summary(self) -> str:
        events = ",".join(e.value for e in self.events) or "-"
        tau = np.array2string(self.tau, precision=2) if self.tau.size else "[]"
        text = (
            f"t={self.time:6.2f} phase {self.phase} tau {tau} events {events} "
            f"({self.compute_ms:.1f} ms)"
        )
        if self.status is not CycleStatus.OK:
            text += f" [{self.status.value}]"
        if self.stale_s:
            text += " stale " + ", ".join(f"{k} {v:.2f} s" for k, v in self.stale_s.items())
        if self.backtracks:
            text += f"; running {self.running_worst}"
        result = self.waypoints_result
        if result is not None and not result.feasible:
            text += f"; waypoints {result.worst_constraint}: {result.worst_violation:.3g}"
        return text


def cycle_status(events: tuple[CycleEvent, ...], stale: bool = False) -> CycleStatus:
    """The verdict of a cycle with these events (``stale``: some sub-problem ran on an
    earlier solution)."""
    if CycleEvent.HOLD in events:
        return CycleStatus.FAILED
    if stale or CycleEvent.REJECTED in events or FALLBACK_EVENTS.intersection(events):
        return CycleStatus.DEGRADED
    return CycleStatus.OK


NOT_CHECKED = math.nan
"""``waypoint_error`` of a cycle that expected no transition."""
