"""Timing MPC: the timing sub-problem run in a receding-horizon loop over a waypoint sequence.

This is the timing-and-phase part of the paper's Algorithm 1 (the waypoints and short-path
sub-problems are left to :mod:`secmpc_casadi.cycle`). Each call of :meth:`TimingMPC.step`
at real time t with measured state (x, ẋ):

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
from secmpc_casadi.splines import CubicSpline
from secmpc_casadi.timing import (
    TimingOptions,
    TimingProblem,
    TimingResult,
    _checked,
    central_velocities,
)

_MIN_PIECE_S = 1e-9  # shortest piece the kept reference may have [s]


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
    """

    timing: TimingOptions = field(default_factory=TimingOptions)
    cutoff_s: float = 0.1
    tau_init_s: float = 1.0
    waypoint_tolerance: float = 1e-2
    lookahead: int | None = None
    never_done: bool = False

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
        self._waypoints = _checked("waypoints", waypoints, waypoints.shape)
        self._problems: dict[int, TimingProblem] = {}
        self.reset()

    # -- state ----------------------------------------------------------------------
    def reset(self) -> None:
        """Back to phase 1 with no timing (the next step cold-starts)."""
        self.phase = 1
        self.passed = 0
        self._done = False
        self._last_time: float | None = None
        self._solution: TimingResult | None = None
        self._tau_override: np.ndarray | None = None
        self._planned: tuple[np.ndarray | None, np.ndarray | None] = (None, None)
        self._pending_events: list[TimingEvent] = []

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
        self._waypoints = _checked("waypoints", waypoints, self._waypoints.shape)

    def problem(self, num_waypoints: int) -> TimingProblem:
        """The timing problem for that many waypoints, built once and cached."""
        if num_waypoints not in self._problems:
            self._problems[num_waypoints] = TimingProblem(
                num_waypoints, self.dimension, self.options.timing
            )
        return self._problems[num_waypoints]

    def prepare(self) -> None:
        """Build (compile or load) every timing problem this loop can need, so that no
        cycle pays for it later."""
        largest = self.num_waypoints
        if self.options.lookahead is not None:
            largest = min(largest, self.options.lookahead)
        for count in range(1, largest + 1):
            self.problem(count)

    def _visible(self) -> np.ndarray:
        remaining = self._waypoints[self.phase - 1 :]
        if self.options.lookahead is not None:
            remaining = remaining[: self.options.lookahead]
        return remaining

    def backtrack(self, to_phase: int | None = None) -> None:
        """Return to an earlier phase (default κ − 1); its τ restart from τ_init."""
        target = self.phase - 1 if to_phase is None else int(to_phase)
        if not 1 <= target <= self.phase:
            raise InvalidInputError(f"cannot backtrack from phase {self.phase} to {to_phase}")
        self.phase = target
        self._done = False
        self._solution = None
        self._tau_override = np.full(len(self._visible()), self.options.tau_init_s)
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
        x = _checked("x", x, (self.dimension,))
        v = _checked("v", v, (self.dimension,))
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
        if self._done:
            self._planned = (None, None)
            return
        delta = 0.0 if self._last_time is None else time - self._last_time
        self._last_time = time
        tau, vels = self._shifted_timing(delta)
        if tau is not None and tau[0] < 0:  # expected transition
            error = waypoint_error() if callable(waypoint_error) else waypoint_error
            if float(error) <= self.options.waypoint_tolerance:
                self._pending_events.append(TimingEvent.PROGRESSED)
                tau, vels = self._progress(tau, vels)
                if self._done:
                    self._pending_events.append(TimingEvent.DONE)
            else:
                self._pending_events.append(TimingEvent.MISSED)
                tau = tau.copy()
                tau[0] = self.options.tau_init_s
        self._planned = (tau, vels)

    def plan(self, time: float, x: ArrayLike, v: ArrayLike) -> TimingMPCReport:
        """Step 5 (timing part) of Algorithm 1: re-optimize the timing of the visible
        waypoints from (x, ẋ), unless τ_κ ≤ ε (cutoff: keep the shifted timing).

        Call after :meth:`advance` (and any :meth:`backtrack`) of the same cycle.
        """
        d = self.dimension
        x = _checked("x", x, (d,))
        v = _checked("v", v, (d,))
        events, self._pending_events = self._pending_events, []
        if self._done:
            if TimingEvent.DONE not in events:
                events.append(TimingEvent.DONE)
            return self._report(time, x, v, None, tuple(events), None, 0, 0.0)
        tau, vels = self._planned
        self._planned = (None, None)
        if self._tau_override is not None:  # backtracked after advance()
            tau, vels, self._tau_override = self._tau_override, None, None

        visible = self._visible()
        L = len(visible)
        if tau is not None and (len(tau) != L):
            tau, vels = None, None
        warm = self._warm_start(tau, vels, x, v, visible)
        status, iterations, solve_ms = None, 0, 0.0
        if warm is not None and warm.tau[0] <= self.options.cutoff_s:
            events.append(TimingEvent.CUTOFF)
            solution = warm
        else:
            problem = self.problem(L)
            solution = problem.solve(x, v, visible, warm_start=warm)
            status, iterations, solve_ms = solution.status, solution.iterations, solution.solve_ms
            usable = solution.status in (SolverStatus.SOLVED, SolverStatus.ITERATION_LIMIT)
            if not (usable and np.all(np.isfinite(solution.decision))):
                events.append(TimingEvent.FALLBACK)
                solution = warm if warm is not None else _hold(x, v, visible, self.options)
        self._solution = solution
        return self._report(time, x, v, solution, tuple(events), status, iterations, solve_ms)

    def _shifted_timing(self, delta: float):
        if self._tau_override is not None:
            tau, self._tau_override = self._tau_override, None
            return tau, None
        if self._solution is None:
            return None, None
        tau = self._solution.tau.copy()
        tau[0] -= delta
        return tau, self._solution.vels.copy()

    def _progress(self, tau: np.ndarray, vels: np.ndarray | None):
        """Phase κ → κ + 1; the overshoot −τ_κ is already spent in the next piece."""
        overshoot = tau[0]
        self.passed += 1
        if self.options.never_done:
            self._waypoints = np.roll(self._waypoints, -1, axis=0)
        elif self.phase == self.num_waypoints:
            self.phase += 1
            self._done = True
            return None, None
        else:
            self.phase += 1
        tau = tau[1:]
        if len(tau) < len(self._visible()):  # a waypoint came into view: start it at τ_init
            tau = np.append(tau, self.options.tau_init_s)
        tau[0] += overshoot
        if vels is not None:
            vels = vels[1:]
            missing = len(tau) - 1 - len(vels)
            vels = np.vstack([vels, np.zeros((max(missing, 0), self.dimension))])
        return tau, vels

    def _warm_start(self, tau, vels, x, v, visible) -> TimingResult | None:
        """The previous solution shifted to this cycle, as a TimingResult."""
        if tau is None:
            return None
        L = len(visible)
        # Under the cutoff this is the reference kept as it is: no τ_min clamp here (the
        # solver clamps its initial guess itself), only a positive duration for the spline.
        tau = np.maximum(tau, _MIN_PIECE_S)
        previous = self._solution
        if vels is None or vels.shape != (L - 1, self.dimension):
            vels = central_velocities(x, visible, tau)
        problem = self.problem(L)
        # Same problem and real multipliers (a hold fallback has none): reuse them.
        same_layout = (
            previous is not None
            and previous.num_waypoints == L
            and previous.lam_x.size == previous.decision.size
        )
        if not same_layout:
            return problem.guess(x, v, visible.copy(), tau, vels)
        return problem.guess(x, v, visible.copy(), tau, vels, previous.lam_x, previous.lam_g)

    def _report(self, time, x, v, solution, events, status, iterations, solve_ms):
        if solution is None:
            empty = np.zeros(0)
            return TimingMPCReport(
                time,
                self.phase,
                self.passed,
                empty,
                np.zeros((0, self.dimension)),
                np.zeros((0, self.dimension)),
                None,
                events,
                status,
                iterations,
                solve_ms,
            )
        spline = CubicSpline.from_timing(
            x, v, solution.waypoints, solution.tau, solution.vels, start_time=time
        )
        return TimingMPCReport(
            time,
            self.phase,
            self.passed,
            solution.tau.copy(),
            solution.vels.copy(),
            solution.waypoints.copy(),
            spline,
            events,
            status,
            iterations,
            solve_ms,
        )


def _hold(x, v, waypoints, options: TimingMPCOptions) -> TimingResult:
    """Fallback with no valid solution yet: τ_init for every piece, central velocities."""
    tau = np.full(len(waypoints), options.tau_init_s)
    vels = central_velocities(x, waypoints, tau)
    return TimingResult(
        x,
        v,
        waypoints.copy(),
        tau,
        vels,
        float("nan"),
        SolverStatus.FAILED,
        0,
        0.0,
        np.concatenate([tau, vels.ravel()]),
        np.zeros(0),
        np.zeros(0),
    )
