r"""The SecMPC cycle (paper Algorithm 1): waypoints, timing and short path every cycle.

:class:`SecMPC` keeps the phase :math:`\kappa`, the delta times :math:`\tau`, the
waypoints and the previous short path. One :meth:`SecMPC.step` call per control cycle,
with the measured robot state (q, q̇), the measured parameters and the real time:

1. :math:`\delta` = time since the last cycle, :math:`\tau_\kappa \gets \tau_\kappa -
   \delta`;
2. if :math:`\tau_\kappa < 0` (expected transition): progress the phase if
   :math:`\hat\phi_\kappa` holds within :math:`\hat\theta` at the measured state, else
   :math:`\tau_\kappa \gets \tau_\text{init}` (a missed waypoint);
3. while :math:`\bar\phi_\kappa` is violated by more than :math:`\bar\theta` and
   :math:`\kappa > 1`: backtrack (:math:`\kappa \gets` the backtracking table's entry,
   default :math:`\kappa - 1`; the re-entered :math:`\tau` restart at
   :math:`\tau_\text{init}`);
4. filter: the reference start state is the previous short path at this time, moved
   towards the measured state until it is at most :math:`r` away;
5. solve the waypoints problem; solve the timing problem unless :math:`\tau_\kappa \le
   \varepsilon` (cutoff); build the spline :math:`\xi^*`; solve the short path.

The manipulation dofs of the waypoints are read by the checks of steps 2–3 and by the
short path as parameters. A sub-problem failure never raises: the last valid result is
reused and reported (:class:`CycleEvent`), and with nothing valid yet the cycle returns
a hold-position path. Bad measurements (shapes, NaN, unknown names) raise
:class:`~secmpc_casadi.exceptions.InvalidInputError` before any solver runs.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import time as _time
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from secmpc_casadi.constraints import Scope
from secmpc_casadi.exceptions import InvalidInputError, InvalidOptionError
from secmpc_casadi.nlp import SolverStatus
from secmpc_casadi.problem import SequenceProblem
from secmpc_casadi.short_path import ShortPathOptions, ShortPathResult, ShortPathSolver
from secmpc_casadi.splines import CubicSpline
from secmpc_casadi.timing import TimingOptions
from secmpc_casadi.timing_mpc import TimingEvent, TimingMPC, TimingMPCOptions
from secmpc_casadi.waypoints import WaypointsOptions, WaypointsResult, WaypointsSolver


class CycleEvent(enum.Enum):
    """What happened in one cycle (several may happen at once)."""

    PROGRESSED = "progressed"
    MISSED = "missed"
    BACKTRACKED = "backtracked"
    CUTOFF = "cutoff"
    DONE = "done"
    WAYPOINTS_FALLBACK = "waypoints_fallback"
    TIMING_FALLBACK = "timing_fallback"
    SHORT_PATH_FALLBACK = "short_path_fallback"
    HOLD = "hold"


_TIMING_EVENTS = {
    TimingEvent.PROGRESSED: CycleEvent.PROGRESSED,
    TimingEvent.MISSED: CycleEvent.MISSED,
    TimingEvent.CUTOFF: CycleEvent.CUTOFF,
    TimingEvent.DONE: CycleEvent.DONE,
    TimingEvent.FALLBACK: CycleEvent.TIMING_FALLBACK,
}


def _default_timing() -> TimingMPCOptions:
    return TimingMPCOptions(timing=TimingOptions(time_cost=1.0, ctrl_cost=1.0), cutoff_s=0.1)


@dataclass(frozen=True)
class SecMPCOptions:
    """Options of the cycle; defaults from the paper where it gives them.

    Attributes:
        waypoints: the waypoints problem.
        timing: the timing loop (costs, ε = ``cutoff_s`` = 0.1 s, τ_init); its
            ``waypoint_tolerance`` is unused here (see ``waypoint_tolerance``).
        short_path: horizon H = 1 s in steps of 0.1 s, weights, solver.
        waypoint_tolerance: θ̂, largest violation of φ̂_κ at the measured state for which
            the waypoint counts as reached [constraint units, m for positions].
        running_tolerance: θ̄, violation of φ̄_κ at the measured state above which the
            phase backtracks.
        backtracking: optional table phase → phase to return to (default κ − 1).
        filter_radius: r, largest distance of the reference start state from the
            measured state [rad]; ``None`` starts from the measured state.
        cycle_period_s: the intended cycle period (30 ms in the paper) [s]; used by the
            simulators.
        recheck_done: once the sequence is done, keep checking the last waypoint's
            constraints and re-enter phase K when they fail by more than θ̂ (a placed
            object slid away, a push ended short). Not in the paper, whose runs end.
        cyclic_parameters: never-done mode: parameter name → block size of parameters
            holding one block per phase (e.g. ``{"gates": 4}``), given by the world in a
            fixed order; the cycle rolls them so the next waypoint's block comes first.
    """

    waypoints: WaypointsOptions = field(default_factory=WaypointsOptions)
    timing: TimingMPCOptions = field(default_factory=_default_timing)
    short_path: ShortPathOptions = field(default_factory=ShortPathOptions)
    waypoint_tolerance: float = 0.01
    running_tolerance: float = 0.02
    backtracking: Mapping[int, int] | None = None
    filter_radius: float | None = None
    cycle_period_s: float = 0.03
    recheck_done: bool = True
    cyclic_parameters: Mapping[str, int] | None = None

    def __post_init__(self) -> None:
        for name in ("waypoint_tolerance", "running_tolerance", "cycle_period_s"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise InvalidOptionError(f"{name} must be positive, got {value!r}")
        if self.filter_radius is not None and not (
            math.isfinite(self.filter_radius) and self.filter_radius >= 0
        ):
            raise InvalidOptionError(f"filter_radius must be None or ≥ 0, got {self.filter_radius}")
        if self.backtracking is not None:
            table = dict(self.backtracking)
            for source, target in table.items():
                if not (
                    isinstance(source, int) and isinstance(target, int) and 1 <= target < source
                ):
                    raise InvalidOptionError(
                        f"backtracking maps a phase to an earlier one, got {source} -> {target}"
                    )
            object.__setattr__(self, "backtracking", table)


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
    """

    time: float
    phase: int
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
        if self.backtracks:
            text += f"; running {self.running_worst}"
        result = self.waypoints_result
        if result is not None and not result.feasible:
            text += f"; waypoints {result.worst_constraint}: {result.worst_violation:.3g}"
        return text


class SecMPC:
    """Sequence-of-Constraints MPC for one task.

    Args:
        problem: the task.
        options: cycle options.
    """

    def __init__(self, problem: SequenceProblem, options: SecMPCOptions | None = None):
        self.problem = problem
        self.options = options or SecMPCOptions()
        self.waypoints = WaypointsSolver(problem, self.options.waypoints)
        timing_options = dataclasses.replace(
            self.options.timing, waypoint_tolerance=self.options.waypoint_tolerance
        )
        self.timing = TimingMPC(np.tile(problem.home, (problem.num_phases, 1)), timing_options)
        self.short_path = ShortPathSolver(problem, self.options.short_path)
        self.reset()

    def reset(self) -> None:
        """Back to phase 1 with no warm starts."""
        self.waypoints.reset()
        self.timing.reset()
        self.short_path.reset()
        K = self.problem.num_phases
        # The waypoints the cycle acts on: the last valid (feasible or fallback) solution
        # of every phase, not the solver's warm start (which may be a failed iterate).
        self._q = np.tile(self.problem.home, (K, 1))
        self._dofs = np.tile(self.problem.dof_initial, (K, 1))
        self._last_time: float | None = None

    def prepare(self) -> None:
        """Build and compile every sub-problem this controller can need."""
        self.waypoints.prepare()
        self.timing.prepare()
        self.short_path.prepare()

    @property
    def phase(self) -> int:
        """κ (K + 1 once done)."""
        return self.timing.phase

    # -- checks at the measured state ------------------------------------------------
    def dofs_of_phase(self, k: int) -> np.ndarray:
        """Manipulation dofs of waypoint x_k the cycle currently acts on."""
        return self._dofs[min(k, self.problem.num_phases) - 1]

    def waypoint_error(self, k: int, q: np.ndarray, parameters: np.ndarray) -> float:
        """Violation of φ̂_k (monitor-only rows included) at configuration q with x_k's
        manipulation dofs."""
        function = self.problem.waypoint_function(k, monitored=True)
        rows = function(q, self.dofs_of_phase(k), parameters)
        max_eq, max_ineq, _, _ = self.problem.violations(k, "waypoint_monitor", rows)
        return max(max_eq, max_ineq)

    def running_error(
        self, k: int, q: np.ndarray, v: np.ndarray, parameters: np.ndarray
    ) -> tuple[float, str | None]:
        """Violation of φ̄_k (every monitored row) at the measured state, and the worst."""
        if not self.problem.row_labels(k, "running_monitor"):
            return 0.0, None
        function = self.problem.running_function(k, Scope.MONITOR)
        rows = function(q, v, self.dofs_of_phase(k), parameters)
        _, _, worst, value = self.problem.violations(k, "running_monitor", rows)
        return value, worst

    # -- the cycle ---------------------------------------------------------------------
    def step(
        self,
        time: float,
        q: npt.ArrayLike,
        qdot: npt.ArrayLike,
        parameters: Mapping[str, npt.ArrayLike],
        *,
        home: npt.ArrayLike | None = None,
    ) -> CycleReport:
        """Run one cycle of Algorithm 1 and return the short path to track.

        Args:
            time: real time [s], non-decreasing.
            q, qdot: measured robot configuration and velocity (nq,).
            parameters: measured parameters by name (object poses, obstacles, ...).
            home: home pose (default: the problem's).

        Raises:
            InvalidInputError: wrong shapes, NaN/inf, unknown or missing parameters, or
                time going backwards; nothing is solved then.
        """
        start = _time.perf_counter()
        problem = self.problem
        q = problem.check_configuration(q, "measured q")
        qdot = problem.check_configuration(qdot, "measured qdot")
        original_parameters = parameters
        passed_before = self.timing.passed
        parameters, parameter_vector = self._measured(parameters, passed_before)
        home = problem.home if home is None else problem.check_configuration(home, "home")
        if not math.isfinite(time):
            raise InvalidInputError(f"time must be finite, got {time!r}")
        if self._last_time is not None and time < self._last_time:
            raise InvalidInputError(f"time went backwards: {time} < {self._last_time}")
        self._last_time = time
        K = problem.num_phases

        # 1-2. shift τ_κ, progress or miss.
        phase_before = self.phase
        checked: list[float] = []

        def waypoint_error() -> float:  # evaluated only when a transition is expected
            checked.append(self.waypoint_error(phase_before, q, parameter_vector))
            return checked[-1]

        self.timing.advance(time, waypoint_error)
        if self.timing.passed != passed_before and self.options.timing.never_done:
            # Never-done passage: x_2..x_K become x_1..x_{K-1}, and the cyclic
            # parameters roll with them.
            self._q = np.roll(self._q, -1, axis=0)
            self._dofs = np.roll(self._dofs, -1, axis=0)
            self.waypoints.roll()
            parameters, parameter_vector = self._measured(original_parameters, self.timing.passed)

        # 3. backtrack while the running constraints of the current phase are violated.
        backtracks: list[tuple[int, int]] = []
        if self.options.recheck_done and self.phase == K + 1 and phase_before == K + 1:
            if self.waypoint_error(K, q, parameter_vector) > self.options.waypoint_tolerance:
                backtracks.append((K + 1, K))  # the result was undone: re-enter phase K
                self.timing.backtrack(K)
        running_error, running_worst = 0.0, None
        if self.phase <= K:
            running_error, running_worst = self.running_error(self.phase, q, qdot, parameter_vector)
            while self.phase > 1 and running_error > self.options.running_tolerance:
                table = self.options.backtracking or {}
                target = table.get(self.phase, self.phase - 1)
                backtracks.append((self.phase, target))
                self.timing.backtrack(target)
                running_error, running_worst = self.running_error(
                    self.phase, q, qdot, parameter_vector
                )

        # 4. reference filter.
        q_start, v_start = self._filtered_start(time, q, qdot)

        # 5. waypoints, timing (unless cutoff), spline, short path.
        events: list[CycleEvent] = []
        waypoints_report = SubProblemReport(None, 0, 0.0)
        result = None
        if self.phase <= K:
            result = self.waypoints.solve(self.phase, q_start, parameters, home=home)
            waypoints_report = SubProblemReport(result.status, result.iterations, result.solve_ms)
            if not result.feasible:
                events.append(CycleEvent.WAYPOINTS_FALLBACK)
            if result.feasible or result.fallback:  # else keep the cycle's last waypoints
                self._q[self.phase - 1 :] = result.q
                self._dofs[self.phase - 1 :] = result.dofs
            self.timing.set_waypoints(self._q)
        timing = self.timing.plan(time, q_start, v_start)
        events.extend(_TIMING_EVENTS[e] for e in timing.events if e in _TIMING_EVENTS)
        if backtracks:
            events.insert(0, CycleEvent.BACKTRACKED)
        timing_report = SubProblemReport(timing.status, timing.iterations, timing.solve_ms)

        spline = timing.spline
        if spline is None:  # done: hold the final waypoint
            final = self._q[-1]
            spline = CubicSpline([time, time + 1.0], [q_start, final], [v_start, np.zeros_like(q)])
        phases, step_dofs = self._step_phases(time, spline)
        path = self.short_path.solve(
            time, q_start, v_start, spline, phases, step_dofs, parameter_vector, home
        )
        if path.fallback:
            events.append(CycleEvent.SHORT_PATH_FALLBACK)
        if path.hold:
            events.append(CycleEvent.HOLD)
        short_path_report = SubProblemReport(path.status, path.iterations, path.solve_ms)

        remaining = slice(min(self.phase, K + 1) - 1, None)
        return CycleReport(
            time=time,
            phase=self.phase,
            tau=timing.tau.copy(),
            waypoints=self._q[remaining].copy(),
            waypoint_dofs=self._dofs[remaining].copy(),
            events=tuple(events),
            backtracks=tuple(backtracks),
            waypoint_error=checked[-1] if checked else math.nan,
            running_error=float(running_error),
            running_worst=running_worst,
            waypoints_report=waypoints_report,
            timing_report=timing_report,
            short_path_report=short_path_report,
            waypoints_result=result,
            path=path,
            spline=timing.spline,
            compute_ms=(_time.perf_counter() - start) * 1e3,
        )

    def _measured(
        self, parameters: Mapping[str, npt.ArrayLike], passed: int
    ) -> tuple[Mapping[str, npt.ArrayLike], np.ndarray]:
        """Validate and pack the measured parameters (raises naming a bad one), rolling
        the per-phase blocks of ``cyclic_parameters`` so the block of the next waypoint
        comes first (never-done mode: the world reports them in a fixed order)."""
        vector = self.problem.parameter_vector(parameters)
        if not self.options.cyclic_parameters:
            return parameters, vector
        parameters = dict(parameters)
        K = self.problem.num_phases
        for name, block in self.options.cyclic_parameters.items():
            values = np.asarray(parameters[name], dtype=float).reshape(K, block)
            parameters[name] = np.roll(values, -(passed % K), axis=0).ravel()
        return parameters, self.problem.parameter_vector(parameters)

    def _filtered_start(self, time: float, q: np.ndarray, qdot: np.ndarray):
        """Step 4: previous reference at ``time``, at most r from the measured state."""
        radius = self.options.filter_radius
        previous = self.short_path._previous
        if radius is None or previous is None or time > previous.times[-1]:
            return q, qdot
        q_reference, v_reference = previous.position(time), previous.velocity(time)
        distance = float(np.linalg.norm(q_reference - q))
        if distance <= radius:
            return q_reference, v_reference
        weight = radius / distance  # share of the way from measured to reference
        return q + weight * (q_reference - q), qdot + weight * (v_reference - qdot)

    def _step_phases(self, time: float, spline: CubicSpline) -> tuple[np.ndarray, np.ndarray]:
        """Phase k(t_i) active at each short-path step and its waypoint's dofs."""
        K = self.problem.num_phases
        times = time + self.short_path.step_times
        passed = np.searchsorted(spline.times[1:], times, side="left")
        phases = np.minimum(min(self.phase, K) + passed, K)
        dofs = np.array([self.dofs_of_phase(k) for k in phases]).reshape(len(times), -1)
        return phases.astype(int), dofs
