"""Timing MPC: the timing sub-problem run in a receding-horizon loop over a waypoint sequence.

This is the timing-and-phase part of the paper's Algorithm 1 for a sequence of given
waypoints (the waypoints and short-path sub-problems are :mod:`secmpc_casadi.cycle`'s).
Each call of :meth:`TimingMPC.step` at real time t with measured state (x, ẋ):

1. shifts the timing by the real time δ since the last cycle, τ_κ ← τ_κ − δ;
2. on an expected transition (τ_κ < 0) progresses the phase κ if the waypoint was
   reached within ``waypoint_tolerance`` (∞-norm), else loops back, τ_κ ← τ_init;
3. re-optimizes τ_{κ:K}, v_{κ:K−1} warm-started from the shifted previous solution,
   unless τ_κ ≤ ε (the cutoff): then the previous timing is kept and the system keeps
   tracking the previous reference until the expected passage;
4. returns the cubic reference spline ξ* from the current state.

Phases are counted from 1 as in the paper: phase κ means waypoints x_{κ:K} remain.
Backtracking (κ ← κ − 1 with τ reinitialized) is exposed as :meth:`TimingMPC.backtrack`
for a caller that monitors running constraints. In "never done" mode the sequence is
cyclic: a passed waypoint is appended again at the end, so K waypoints always remain.

The phase is a :class:`~secmpc_casadi.phase_sequence.PhaseSequence` and the timing a
:class:`~secmpc_casadi.timing_plan.TimingPlan`, the same two pieces the SecMPC cycle
drives.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from secmpc_casadi.exceptions import InvalidInputError, InvalidOptionError
from secmpc_casadi.nlp import SolverStatus
from secmpc_casadi.phase_sequence import PhaseSequence, Transition
from secmpc_casadi.splines import CubicSpline
from secmpc_casadi.timing import TimingOptions, TimingProblem, checked_array
from secmpc_casadi.timing_plan import BacktrackTiming, CutoffReference, TimingPlan


class TimingEvent(enum.Enum):
    """What happened in one cycle (several may happen at once)."""

    PROGRESSED = "progressed"
    MISSED = "missed"
    BACKTRACKED = "backtracked"
    CUTOFF = "cutoff"
    DONE = "done"
    FALLBACK = "fallback"


@dataclass(frozen=True)
class TimingMPCOptions:
    """Options of the timing MPC loop.

    Attributes:
        timing: options of the timing problem (costs, limits, solver).
        cutoff_s: ε, no timing re-optimization when τ_κ ≤ ε [s].
        tau_init_s: τ_init, the delta time a missed or backtracked phase restarts with [s].
        waypoint_tolerance: θ̂, ∞-norm distance within which a waypoint counts as reached.
        lookahead: how many of the remaining waypoints the timing problem sees (None:
            all). ``lookahead=1`` gives a sequence of 1-waypoint approaches that each end
            at rest, the paper's baseline.
        never_done: cycle through the sequence indefinitely (e.g. gates).
        cutoff_reference: the reference under the cutoff (see
            :class:`~secmpc_casadi.timing_plan.CutoffReference`).
        backtrack_timing: what a backtrack resets (see
            :class:`~secmpc_casadi.timing_plan.BacktrackTiming`).
    """

    timing: TimingOptions = field(default_factory=TimingOptions)
    cutoff_s: float = 0.1
    tau_init_s: float = 1.0
    waypoint_tolerance: float = 1e-2
    lookahead: int | None = None
    never_done: bool = False
    cutoff_reference: CutoffReference = CutoffReference.KEEP
    backtrack_timing: BacktrackTiming = BacktrackTiming.PAPER

    def __post_init__(self) -> None:
        if not (math.isfinite(self.cutoff_s) and self.cutoff_s >= 0):
            raise InvalidOptionError(f"cutoff_s must be ≥ 0 [s], got {self.cutoff_s!r}")
        if not (math.isfinite(self.tau_init_s) and self.tau_init_s > self.timing.tau_min):
            raise InvalidOptionError(
                f"tau_init_s must exceed tau_min={self.timing.tau_min} [s], got {self.tau_init_s!r}"
            )
        if not (math.isfinite(self.waypoint_tolerance) and self.waypoint_tolerance > 0):
            raise InvalidOptionError(
                f"waypoint_tolerance must be positive, got {self.waypoint_tolerance!r}"
            )
        if self.lookahead is not None and (
            not isinstance(self.lookahead, int) or self.lookahead < 1
        ):
            raise InvalidOptionError(f"lookahead must be None or ≥ 1, got {self.lookahead!r}")
        for name, kind in (
            ("cutoff_reference", CutoffReference),
            ("backtrack_timing", BacktrackTiming),
        ):
            try:
                object.__setattr__(self, name, kind(getattr(self, name)))
            except ValueError:
                valid = ", ".join(repr(item.value) for item in kind)
                raise InvalidOptionError(
                    f"{name} must be one of {valid}, got {getattr(self, name)!r}"
                ) from None


@dataclass(frozen=True)
class TimingMPCReport:
    """Result of one timing-MPC cycle.

    Attributes:
        time: real time of the cycle [s].
        phase: κ after this cycle (1-based; K + 1 once done).
        passed: number of waypoints passed so far (grows past K in never-done mode).
        tau: τ_{κ:κ+L−1} of the L waypoints the timing problem sees [s].
        vels: v_{κ:κ+L−2}.
        waypoints: x_{κ:κ+L−1} used this cycle.
        spline: the reference ξ* from the current state, starting at ``time``.
        events: what happened this cycle.
        status: timing solver status (None when the cutoff skipped the solve).
        iterations: timing solver iterations (0 when skipped).
        solve_ms: timing solver time [ms].
    """

    time: float
    phase: int
    passed: int
    tau: np.ndarray
    vels: np.ndarray
    waypoints: np.ndarray
    spline: CubicSpline | None
    events: tuple[TimingEvent, ...]
    status: SolverStatus | None
    iterations: int
    solve_ms: float

    @property
    def done(self) -> bool:
        """True once the last waypoint was reached (never in never-done mode)."""
        return TimingEvent.DONE in self.events


class TimingMPC:
    """Receding-horizon timing over a sequence of K waypoints.

    Args:
        waypoints: the sequence x_{1:K}, shape (K, d); may be updated every cycle.
        options: loop options.
    """

    def __init__(self, waypoints: ArrayLike, options: TimingMPCOptions | None = None):
        waypoints = np.atleast_2d(np.asarray(waypoints, dtype=float))
        if waypoints.ndim != 2 or waypoints.shape[0] < 1:
            raise InvalidInputError(f"waypoints must have shape (K ≥ 1, d), got {waypoints.shape}")
        self.options = options or TimingMPCOptions()
        self.dimension = waypoints.shape[1]
        self._waypoints = checked_array("waypoints", waypoints, waypoints.shape)
        options = self.options
        self.sequence = PhaseSequence(waypoints.shape[0], options.never_done)
        self.timing_plan = TimingPlan(
            self.dimension,
            options.timing,
            options.cutoff_s,
            options.tau_init_s,
            options.cutoff_reference,
            options.backtrack_timing,
        )
        self.reset()

    # -- state ----------------------------------------------------------------------
    def reset(self) -> None:
        """Back to phase 1 with no timing (the next step cold-starts)."""
        self.sequence.reset()
        self.timing_plan.reset()
        self._last_time: float | None = None
        self._pending_events: list[TimingEvent] = []

    @property
    def phase(self) -> int:
        """κ (1-based; K + 1 once done)."""
        return self.sequence.phase

    @property
    def passed(self) -> int:
        """Waypoints passed so far (grows past K in never-done mode)."""
        return self.sequence.passed

    @property
    def num_waypoints(self) -> int:
        """K."""
        return self._waypoints.shape[0]

    @property
    def waypoints(self) -> np.ndarray:
        """The full sequence x_{1:K} (a copy)."""
        return self._waypoints.copy()

    @property
    def current_waypoint(self) -> np.ndarray:
        """x_κ, the waypoint being approached."""
        return self._waypoints[min(self.phase, self.num_waypoints) - 1].copy()

    def set_waypoints(self, waypoints: ArrayLike) -> None:
        """Replace x_{1:K} (same shape), e.g. after measuring moved objects."""
        self._waypoints = checked_array("waypoints", waypoints, self._waypoints.shape)

    def problem(self, num_waypoints: int) -> TimingProblem:
        """The timing problem for that many waypoints, built once and cached."""
        return self.timing_plan.problem(num_waypoints)

    def prepare(self) -> None:
        """Build (compile or load) every timing problem this loop can need, so that no
        cycle pays for it later."""
        largest = self.num_waypoints
        if self.options.lookahead is not None:
            largest = min(largest, self.options.lookahead)
        self.timing_plan.prepare(largest)

    def _visible(self) -> np.ndarray:
        if self.sequence.done:
            return self._waypoints[:0]
        remaining = self._waypoints[self.phase - 1 :]
        if self.options.lookahead is not None:
            remaining = remaining[: self.options.lookahead]
        return remaining

    def backtrack(self, to_phase: int | None = None) -> None:
        """Return to an earlier phase (default κ − 1); its τ restart from τ_init."""
        reentered = self.sequence.backtrack(to_phase)
        self.timing_plan.backtrack(reentered, len(self._visible()))
        self._pending_events.append(TimingEvent.BACKTRACKED)

    # -- the cycle --------------------------------------------------------------------
    def step(
        self,
        time: float,
        x: ArrayLike,
        v: ArrayLike,
        waypoints: ArrayLike | None = None,
        waypoint_distance: float | None = None,
    ) -> TimingMPCReport:
        """Run one cycle at real time ``time`` from measured state (x, ẋ):
        :meth:`advance` then :meth:`plan`.

        Args:
            time: real time [s], non-decreasing across calls.
            x, v: measured position and velocity, shape (d,).
            waypoints: updated x_{1:K} (optional).
            waypoint_distance: the closest ∞-norm distance to x_κ since the last cycle,
                when the caller tracks it (a simulator does); by default the distance
                of the current x is used for the waypoint check.
        """
        x = checked_array("x", x, (self.dimension,))
        v = checked_array("v", v, (self.dimension,))
        if waypoints is not None:
            self.set_waypoints(waypoints)
        if waypoint_distance is None:
            waypoint_distance = float(np.max(np.abs(x - self.current_waypoint)))
        self.advance(time, waypoint_distance)
        return self.plan(time, x, v)

    def advance(self, time: float, waypoint_error: float | Callable[[], float]) -> None:
        """Steps 1–2 of Algorithm 1: shift τ_κ by the elapsed time and, when τ_κ < 0,
        progress the phase if the waypoint is reached, else restart τ_κ at τ_init.

        Args:
            time: real time [s], non-decreasing across calls.
            waypoint_error: how far the state is from satisfying x_κ's waypoint
                constraints (compared with ``waypoint_tolerance``), or a callable
                evaluated only when a transition is expected.
        """
        if not math.isfinite(time):
            raise InvalidInputError(f"time must be finite, got {time!r}")
        if self._last_time is not None and time < self._last_time:
            raise InvalidInputError(f"time went backwards: {time} < {self._last_time}")
        delta = 0.0 if self._last_time is None else time - self._last_time
        self._last_time = time
        if self.sequence.done:
            return
        tau_current = self.timing_plan.shift(delta)
        if tau_current is None or tau_current >= 0:
            return
        error = waypoint_error() if callable(waypoint_error) else waypoint_error
        if float(error) <= self.options.waypoint_tolerance:
            transition = self.sequence.progress()
            if self.options.never_done:
                self._waypoints = np.roll(self._waypoints, -1, axis=0)
            self.timing_plan.progress(len(self._visible()))
            self._pending_events.append(TimingEvent.PROGRESSED)
            if transition is Transition.DONE:
                self._pending_events.append(TimingEvent.DONE)
        else:
            self.timing_plan.restart_first()
            self._pending_events.append(TimingEvent.MISSED)

    def plan(self, time: float, x: ArrayLike, v: ArrayLike) -> TimingMPCReport:
        """Step 5 (timing part) of Algorithm 1: re-optimize the timing of the visible
        waypoints from (x, ẋ), unless τ_κ ≤ ε (cutoff: keep the shifted timing).

        Call after :meth:`advance` (and any :meth:`backtrack`) of the same cycle.
        """
        d = self.dimension
        x = checked_array("x", x, (d,))
        v = checked_array("v", v, (d,))
        events, self._pending_events = self._pending_events, []
        report = self.timing_plan.plan(time, x, v, self._visible())
        if report.cutoff:
            events.append(TimingEvent.CUTOFF)
        if report.fallback:
            events.append(TimingEvent.FALLBACK)
        if self.sequence.done and TimingEvent.DONE not in events:
            events.append(TimingEvent.DONE)
        return TimingMPCReport(
            time,
            self.phase,
            self.passed,
            report.tau,
            report.vels,
            report.waypoints,
            report.spline,
            tuple(events),
            report.status,
            report.iterations,
            report.solve_ms,
        )
