r"""The SecMPC cycle (paper Algorithm 1): waypoints, timing and short path every cycle.

:class:`SecMPC` owns the phase :math:`\kappa` (a
:class:`~secmpc_casadi.phase_sequence.PhaseSequence`), the timing of the remaining
waypoints (a :class:`~secmpc_casadi.timing_plan.TimingPlan`), the waypoints and the last
short path. One :meth:`SecMPC.step` call per control cycle, with the measured robot state
(q, q̇), the measured parameters and the real time:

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
5. solve the waypoints problem (held, see below, once :math:`\tau_\kappa \le
   \tau_\text{hold}` or :math:`\hat\phi_\kappa` holds within :math:`\hat\theta` at the
   measured state); solve the timing problem unless :math:`\tau_\kappa \le
   \varepsilon` (cutoff); build the spline :math:`\xi^*`; solve the short path.

**Holding the waypoints near a transition** (``hold_within_s``, ``hold_reached_waypoint``;
not in the paper). A redundant robot satisfies :math:`\hat\phi_\kappa` on a whole
manifold, and the waypoints problem's optimum on it depends on the measured q: it slides
through the null space ahead of a robot that approaches it
(:mod:`secmpc_casadi.waypoints`). The robot chased it with its tool within millimetres of
the target while τ_κ was re-planned to 0.13–0.24 s every cycle, above the cutoff ε, and
never reached zero: a Panda touching three points took 13–17 s instead of 6–8 s in 4
of 10 scenes (issue 14). As the cutoff stops re-planning τ_κ once τ_κ ≤ ε, the cycle
holds the waypoints' null-space part (a held solve, w_hold for w_q) once τ_κ ≤
τ_hold, or once the robot already satisfies φ̂_κ within θ̂ (a chase whose τ_κ stays
above τ_hold); the constraints still move the waypoints where they must. The robot
arrives at x_κ, and the phase progresses at τ_κ < 0 as in Algorithm 1.

The manipulation dofs of the waypoints are read by the checks of steps 2–3 and by the
short path as parameters. A sub-problem failure never raises: the last valid result is
reused and reported (:class:`CycleEvent`, :class:`CycleStatus`, ``stale_s``), and with
nothing valid yet (no feasible waypoints since the start) the cycle returns a
hold-position path. Bad measurements (shapes, NaN, unknown names) raise
:class:`~secmpc_casadi.exceptions.InvalidInputError` before any solver runs, or, with
``measurements=MeasurementPolicy.REJECT``, are replaced by their last valid values
(:mod:`~secmpc_casadi.measurement`; the robot state by the command it tracks), and stale
data holds the robot, braking from the commanded state.

**Bounded compute.** Every solve on the control path has an iteration cap compiled into
its generated solver and a time budget (``time_budget_s`` of each sub-problem's solver
options; the defaults keep a cycle within 10 ms). The solves without a hard time bound,
the waypoints' cold start, retry and re-seed and the timing's IPOPT retry, run in a
:class:`~secmpc_casadi.background.BackgroundWorker`; the cycle goes on with its last
valid solutions and adopts the worker's results on a later cycle
(``background=BackgroundMode.INLINE`` runs them in the cycle instead). A simulation that
does not run in real time hands the controller its idle time with :meth:`SecMPC.grant`.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import time as _time
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from secmpc_casadi.background import BackgroundMode, BackgroundWorker
from secmpc_casadi.budgets import BudgetedSolver, TimeBudgets
from secmpc_casadi.cycle_report import (
    NOT_CHECKED,
    CycleEvent,
    CycleReport,
    CycleStatus,
    SubProblemReport,
    cycle_status,
)
from secmpc_casadi.exceptions import InvalidOptionError
from secmpc_casadi.measurement import CheckedMeasurement, MeasurementGate, MeasurementPolicy
from secmpc_casadi.nlp import SolverStatus, deferred_builds, parallel_builds
from secmpc_casadi.options import NlpSolverOptions, QpSolver, check_positive_or_none
from secmpc_casadi.phase_sequence import PhaseSequence, Transition
from secmpc_casadi.problem import SequenceProblem
from secmpc_casadi.short_path import (
    ShortPathOptions,
    ShortPathResult,
    ShortPathSolver,
    step_phases,
)
from secmpc_casadi.splines import CubicSpline
from secmpc_casadi.symbols import Role
from secmpc_casadi.timing import TimingOptions
from secmpc_casadi.timing_plan import (
    BacktrackTiming,
    CutoffReference,
    TimingPlan,
    TimingPlanReport,
)
from secmpc_casadi.waypoints import WaypointsOptions, WaypointsResult, WaypointsSolver

#: CPU time of the calling thread [s], for :attr:`CycleReport.cpu_ms` (NaN without one).
_thread_time = getattr(_time, "thread_time", lambda: math.nan)

__all__ = [
    "CycleEvent",
    "CycleReport",
    "CycleStatus",
    "SecMPC",
    "SecMPCOptions",
    "SubProblemReport",
]


#: Time budgets of the cycle's default sub-problem solvers [s]: with the cycle's own
#: bookkeeping (about 0.5 ms) they keep a cycle within 10 ms.
WAYPOINTS_BUDGET_S, TIMING_BUDGET_S, SHORT_PATH_BUDGET_S = 0.003, 0.0015, 0.004
#: S of the default short path's row screen (``ShortPathOptions.screened_rows``).
SCREENED_ROWS = 8
#: QP iterations per SQP iteration of the default waypoints solver.
WAYPOINTS_QP_ITERATIONS = 10
#: QP iterations per SQP iteration of the default timing solver. Its budget is checked
#: between SQP iterations, and with the solver's default cap (1000) one qrqp QP of the
#: warm solve after a backtrack took 10.4 ms (pushing `default`, seed 9, honest clock:
#: a 21.8 ms cycle, 21.6 ms of it on the CPU). Replaying that run and ideal-clock runs
#: of pushing, pick-and-place (every intervention) and the quadrotor, 50 gave the same
#: statuses (those three replays bit-identical to their logs: no QP reached 50) and
#: took the largest timing solve from 10.7 to 0.87 ms.
TIMING_QP_ITERATIONS = 50
#: The tolerance of :meth:`SecMPCOptions.with_warm_tolerance` (the default solvers stop
#: at 1e-8), which the pushing and pick-and-place scenarios use:
#:
#: - pick-and-place, replaying the warm solves of a MuJoCo run with the box stolen from
#:   the hand (seed 0): one SQP step from the previous cycle's solution leaves the four
#:   waypoints of phase 1 within 4e-8 rad of the converged ones (median; p90 2e-3) with
#:   the dual infeasibility at 3e-6, and the short paths that took three iterations near
#:   the grasp within 8e-6 rad; seeds 0–19 and 40–59 with `default` and `all`
#:   interventions all succeeded;
#: - pushing, seeds 0–29 on the honest clock (MuJoCo, 2 workers): `default` 28/30 →
#:   30/30, `all` 25/30 → 26/30, cycle median 2.08 → 1.75 and 3.09 → 2.21 ms.
WARM_SOLVER_TOLERANCE = 1e-5


def _default_waypoints() -> WaypointsOptions:
    # At most 10 QP iterations per SQP iteration: a qrqp QP of up to 50 iterations took
    # up to 8 ms, past a budget checked between SQP iterations. Replaying 1290 warm
    # solves of pushing with every intervention, each solved by every variant in turn
    # (3 ms budget): QP cap 50 median 0.52 / p99 4.85 / max 8.09 ms, 20: 0.52 / 3.98 /
    # 5.64, 10: 0.51 / 3.61 / 4.64, 5: 0.52 / 3.37 / 3.81; feasible 1247, 1250, 1250,
    # 1246 times. DAQP on the objective's Hessian was faster in a replay but stalled
    # infeasible after the box moved in closed loop. Expanded to SX (see
    # NlpSolverOptions.expand): replaying pick-and-place with every intervention, the
    # median waypoints solve went from 0.35 to 0.20 ms (pushing 0.23 → 0.14 ms).
    return WaypointsOptions(
        solver=NlpSolverOptions(
            max_iterations=25,
            tolerance=1e-8,
            qp_max_iterations=WAYPOINTS_QP_ITERATIONS,
            time_budget_s=WAYPOINTS_BUDGET_S,
            expand=True,
        )
    )


def _default_timing() -> TimingOptions:
    solver = NlpSolverOptions(qp_max_iterations=TIMING_QP_ITERATIONS, time_budget_s=TIMING_BUDGET_S)
    return TimingOptions(time_cost=1.0, ctrl_cost=1.0, solver=solver)


def _default_short_path() -> ShortPathOptions:
    # DAQP: one qrqp QP of pushing's 660 collision rows took up to 65 ms, beyond any
    # budget checked between SQP iterations (pushing with every intervention, 5 seeds:
    # short path p99 77 ms and 846 deadline misses with qrqp, 5.8 ms and none with DAQP).
    return ShortPathOptions(
        solver=NlpSolverOptions(
            max_iterations=6,
            tolerance=1e-8,
            qp_max_iterations=30,
            objective_hessian=True,
            time_budget_s=SHORT_PATH_BUDGET_S,
            qp_solver=QpSolver.DAQP,
        ),
        retry_solver=None,
        # 8 of pushing's 58 collision rows per step: the replay of 1145 short paths of
        # pushing with every intervention took median 1.18 → 0.69 ms, p99 5.00 → 3.12,
        # with 34 → 9 fallbacks (cheaper iterations fit the budget); S = 4: 0.62 ms
        # but 22 fallbacks, S = 16: 0.84 ms.
        screened_rows=SCREENED_ROWS,
    )


@dataclass(frozen=True)
class SecMPCOptions:
    """Options of the cycle; defaults from the paper where it gives them.

    Attributes:
        waypoints: the waypoints problem (default: a 3 ms budget per warm solve).
        timing: the timing problem (costs α, limits, solver; default: 1.5 ms budget,
            50 QP iterations per SQP iteration).
        short_path: horizon H = 1 s in steps of 0.1 s, weights, solver (default: a 4 ms
            budget and no retry, which would have no hard time bound).
        cutoff_s: ε, no timing re-optimization when τ_κ ≤ ε [s].
        tau_init_s: τ_init, the delta time a missed or re-entered waypoint restarts
            with [s].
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
        never_done: cycle through the sequence indefinitely (e.g. gates).
        cyclic_parameters: never-done mode: parameter name → block size of parameters
            holding one block per phase (e.g. ``{"gates": 4}``), given by the world in a
            fixed order; the cycle rolls them so the next waypoint's block comes first.
        cutoff_reference: the reference under the cutoff, see
            :class:`~secmpc_casadi.timing_plan.CutoffReference`.
        backtrack_timing: what a backtrack resets, see
            :class:`~secmpc_casadi.timing_plan.BacktrackTiming`.
        background: where the solves without a hard time bound run, see
            :class:`~secmpc_casadi.background.BackgroundMode`.
        hold_within_s: τ_hold, solve the waypoints held
            (``WaypointsOptions.held_proximal_weight`` instead of w_q) once τ_κ ≤ τ_hold:
            their null-space part stays still and a redundant robot arrives at x_κ
            instead of chasing it (see the module docstring); 0 never holds by time.
            Not in the paper [s].
        hold_reached_waypoint: also hold them once φ̂_κ holds within θ̂ at the measured
            state (whatever τ_κ).
        progress_when_reached: also progress before the expected transition
            (τ_κ ≥ 0) when φ̂_κ already holds within θ̂ at the measured state. Algorithm 1
            checks only once τ_κ < 0, which stalls when the robot satisfies the waypoint
            constraint elsewhere than at the planned waypoint (a redundant arm's null
            space, a vehicle deflected around a gate's bar): τ_κ is re-planned each cycle
            and never reaches zero.
        progress_after_s: progress (or finish) once φ̂_κ has held within θ̂ at the
            measured state for this long [s], whatever τ_κ (``None``: never). A phase
            whose waypoint constraint holds but whose τ_κ is re-planned without reaching
            zero is a stall: pushing's last phase, the cubes touching within 6 mm,
            re-planned τ_κ ≈ 0.45 s for 15 s while the arm pressed the box on by a
            millimetre; the run never finished. Longer than the time a phase takes
            from within θ̂ of its waypoint to it, so it never cuts a phase short.
        measurements: what a bad measurement does, see
            :class:`~secmpc_casadi.measurement.MeasurementPolicy`: raise (the default) or
            reject it and go on with the last valid values.
        stale_after_s: under ``REJECT``, measurements older than this make the cycle
            hold the robot still [s].
        hold_brake_s: how long a hold takes to brake from the commanded velocity to rest
            (rounded up to whole short-path steps; default one step) [s]: within what the
            robot can follow (a vehicle needs longer than an arm).
    """

    waypoints: WaypointsOptions = field(default_factory=_default_waypoints)
    timing: TimingOptions = field(default_factory=_default_timing)
    short_path: ShortPathOptions = field(default_factory=_default_short_path)
    cutoff_s: float = 0.1
    tau_init_s: float = 1.0
    waypoint_tolerance: float = 0.01
    running_tolerance: float = 0.02
    backtracking: Mapping[int, int] | None = None
    filter_radius: float | None = None
    cycle_period_s: float = 0.03
    recheck_done: bool = True
    never_done: bool = False
    cyclic_parameters: Mapping[str, int] | None = None
    cutoff_reference: CutoffReference = CutoffReference.KEEP
    backtrack_timing: BacktrackTiming = BacktrackTiming.PAPER
    background: BackgroundMode = BackgroundMode.THREAD
    hold_within_s: float = 0.3
    hold_reached_waypoint: bool = True
    progress_when_reached: bool = False
    progress_after_s: float | None = 1.0
    measurements: MeasurementPolicy = MeasurementPolicy.RAISE
    stale_after_s: float = 0.1
    hold_brake_s: float | None = None

    def __post_init__(self) -> None:
        for name in ("waypoint_tolerance", "running_tolerance", "cycle_period_s", "stale_after_s"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise InvalidOptionError(f"{name} must be positive, got {value!r}")
        check_positive_or_none("progress_after_s", self.progress_after_s, " [s]")
        for name in ("cutoff_s", "hold_within_s"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise InvalidOptionError(f"{name} must be ≥ 0 [s], got {value!r}")
        if not (math.isfinite(self.tau_init_s) and self.tau_init_s > self.timing.tau_min):
            raise InvalidOptionError(
                f"tau_init_s must exceed tau_min={self.timing.tau_min} [s], got {self.tau_init_s!r}"
            )
        if self.filter_radius is not None and not (
            math.isfinite(self.filter_radius) and self.filter_radius >= 0
        ):
            raise InvalidOptionError(f"filter_radius must be None or ≥ 0, got {self.filter_radius}")
        if self.hold_brake_s is not None and not (
            isinstance(self.hold_brake_s, int | float)
            and math.isfinite(self.hold_brake_s)
            and 0 < self.hold_brake_s <= self.short_path.horizon_s
        ):
            raise InvalidOptionError(
                f"hold_brake_s must be None or in (0, horizon_s={self.short_path.horizon_s}] "
                f"[s], got {self.hold_brake_s!r}"
            )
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
        for name, kind in (
            ("cutoff_reference", CutoffReference),
            ("backtrack_timing", BacktrackTiming),
            ("background", BackgroundMode),
            ("measurements", MeasurementPolicy),
        ):
            try:
                object.__setattr__(self, name, kind(getattr(self, name)))
            except ValueError:
                valid = ", ".join(repr(item.value) for item in kind)
                raise InvalidOptionError(
                    f"{name} must be one of {valid}, got {getattr(self, name)!r}"
                ) from None

    def with_warm_tolerance(self, tolerance: float = WARM_SOLVER_TOLERANCE) -> SecMPCOptions:
        """These options with the warm waypoints and short path SQPs stopping at
        ``tolerance`` (primal and dual, in the solvers' scaled units) instead of theirs.

        Each cycle starts these solves from the last cycle's solution, so one SQP step
        usually lands within far less than the waypoint tolerance θ̂ and the short path's
        acceptable violation of the converged answer, and what is left is solved the
        next cycle; a tight tolerance then only buys iterations. The cold and retry
        solvers (IPOPT) keep theirs."""
        waypoints, short_path = self.waypoints, self.short_path
        return dataclasses.replace(
            self,
            waypoints=dataclasses.replace(
                waypoints, solver=dataclasses.replace(waypoints.solver, tolerance=tolerance)
            ),
            short_path=dataclasses.replace(
                short_path, solver=dataclasses.replace(short_path.solver, tolerance=tolerance)
            ),
        )


_CAPPED = (SolverStatus.ITERATION_LIMIT, SolverStatus.TIME_LIMIT)


#: the fallback event of each sub-problem
_FALLBACKS = {
    "waypoints": CycleEvent.WAYPOINTS_FALLBACK,
    "timing": CycleEvent.TIMING_FALLBACK,
    "short_path": CycleEvent.SHORT_PATH_FALLBACK,
}


@dataclass(frozen=True)
class _Measurement:
    """One cycle's validated input."""

    time: float
    q: np.ndarray
    qdot: np.ndarray
    raw_parameters: Mapping[str, npt.ArrayLike]
    parameters: Mapping[str, npt.ArrayLike]  # cyclic blocks rolled to the current phase
    vector: np.ndarray  # ``parameters`` packed
    home: np.ndarray


class SecMPC(BudgetedSolver):
    """Sequence-of-Constraints MPC for one task.

    Args:
        problem: the task.
        options: cycle options.
    """

    def __init__(self, problem: SequenceProblem, options: SecMPCOptions | None = None):
        self.problem = problem
        self.options = options or SecMPCOptions()
        options = self.options
        self.sequence = PhaseSequence(problem.num_phases, options.never_done)
        threaded = options.background is BackgroundMode.THREAD
        self.worker = BackgroundWorker() if threaded else None
        # Solvers built here compile in prepare(), in parallel with the rest (or on
        # their first solve if prepare() is never called).
        with deferred_builds() as self._unbuilt:
            self.waypoints = WaypointsSolver(problem, options.waypoints, self.worker)
            self.timing_plan = TimingPlan(
                problem.nq,
                options.timing,
                options.cutoff_s,
                options.tau_init_s,
                options.cutoff_reference,
                options.backtrack_timing,
                self.worker,
            )
            self.short_path = ShortPathSolver(problem, options.short_path)
            self.short_path.brake_s = options.hold_brake_s
        #: the three sub-problems' budgets: one switch and one clock for every solve
        self.budgets = TimeBudgets()
        for solver in (self.waypoints, self.timing_plan, self.short_path):
            solver.budgets = self.budgets
        self.gate = MeasurementGate(problem, options.measurements, options.stale_after_s)
        self.reset()

    def reset(self) -> None:
        """Back to phase 1 with no warm starts."""
        self.sequence.reset()
        self.waypoints.reset()
        self.timing_plan.reset()
        self.short_path.reset()
        self.gate.reset()
        K = self.problem.num_phases
        # The waypoints the cycle acts on: the last valid (feasible or fallback) solution
        # of every phase, not the solver's warm start (which may be a failed iterate).
        self._q = np.tile(self.problem.home, (K, 1))
        self._dofs = np.tile(self.problem.dof_initial, (K, 1))
        self._last_time: float | None = None
        self._valid_since: dict[str, float] = {}  # sub-problem → time of its last own solution
        self._commanded: ShortPathResult | None = None  # the last cycle's path
        self._reached_since: float | None = None  # φ̂_κ within θ̂ since (progress_after_s)
        #: (k, measurement, error) of the last waypoint check (see _waypoint_error)
        self._waypoint_check: tuple[int, _Measurement, float] | None = None

    def prepare(self) -> None:
        """Build every sub-problem this controller can need: generate all the solvers'
        C sources, then compile the missing libraries in parallel and load them.
        Progress (each solver, cached or compiled, and its seconds) goes to the
        ``secmpc_casadi.codegen`` logger."""
        with parallel_builds(self._unbuilt):
            self.waypoints.prepare()
            self.timing_plan.prepare(self.problem.num_phases)
            self.short_path.prepare()
        self._unbuilt = []

    @property
    def compute_scale(self) -> float:
        """How many times slower than this machine the controller's computer is taken to
        be (1: this one). A simulation that emulates a slower computer
        (:attr:`~secmpc_casadi.sims.harness.Clock.compute_scale`) sets it, so that the
        emulated computer's cycles are bounded as its own would be: each sub-problem's
        time budget is that many times shorter on this machine's clock, and a background
        job needs that many times its CPU time of the idle time granted (:meth:`grant`).
        A robot leaves it at 1."""
        return self.budgets.compute_scale

    @compute_scale.setter
    def compute_scale(self, scale: float) -> None:
        if not (isinstance(scale, numbers.Real) and math.isfinite(scale) and scale > 0):
            raise InvalidOptionError(f"compute_scale must be positive and finite, got {scale!r}")
        self.budgets.compute_scale = float(scale)
        if self.worker is not None:
            self.worker.compute_scale = self.budgets.compute_scale

    def grant(self, idle_s: float) -> None:
        """A simulation's clock: the controller left ``idle_s`` of this period idle, the
        time the background worker computes in (``math.inf``: the ideal clock). A robot,
        which runs in real time, never calls this."""
        if self.worker is not None:
            self.worker.grant(idle_s)

    def close(self) -> None:
        """Stop the background worker."""
        if self.worker is not None:
            self.worker.close()

    @property
    def phase(self) -> int:
        """κ (K + 1 once done)."""
        return self.sequence.phase

    # -- checks at the measured state ------------------------------------------------
    def dofs_of_phase(self, k: int) -> np.ndarray:
        """Manipulation dofs of waypoint x_k the cycle currently acts on."""
        return self._dofs[min(k, self.problem.num_phases) - 1]

    def waypoint_error(self, k: int, q: np.ndarray, parameters: np.ndarray) -> float:
        """Violation of φ̂_k (monitor-only rows included) at configuration q with x_k's
        manipulation dofs."""
        function = self.problem.numeric_function(k, Role.WAYPOINT_CHECK)
        (rows,) = function(q, self.dofs_of_phase(k), parameters)
        return self.problem.largest_violation(k, Role.WAYPOINT_CHECK, rows)

    def _waypoint_error(self, k: int, measured: _Measurement) -> float:
        """:meth:`waypoint_error` at this cycle's measurement, checked once per phase: the
        transition check and the hold check ask for the same. (A measurement object
        belongs to one cycle; the dofs of x_k change within one only with the cyclic roll,
        which makes a new measurement.)"""
        check = self._waypoint_check
        if check is not None and check[0] == k and check[1] is measured:
            return check[2]
        error = self.waypoint_error(k, measured.q, measured.vector)
        self._waypoint_check = (k, measured, error)
        return error

    def running_error(
        self, k: int, q: np.ndarray, v: np.ndarray, parameters: np.ndarray
    ) -> tuple[float, str | None]:
        """Violation of φ̄_k (every monitored row) at the measured state, and the worst."""
        if not self.problem.row_labels(k, Role.RUNNING_CHECK):
            return 0.0, None
        function = self.problem.numeric_function(k, Role.RUNNING_CHECK)
        (rows,) = function(q, v, self.dofs_of_phase(k), parameters)
        _, _, worst, value = self.problem.violations(k, Role.RUNNING_CHECK, rows)
        return value, worst

    # -- the cycle ---------------------------------------------------------------------
    def step(
        self,
        time: float,
        q: npt.ArrayLike | None,
        qdot: npt.ArrayLike | None,
        parameters: Mapping[str, npt.ArrayLike] | None,
        *,
        home: npt.ArrayLike | None = None,
        measured_at: float | None = None,
    ) -> CycleReport:
        """Run one cycle of Algorithm 1 and return the short path to track.

        Args:
            time: real time [s], non-decreasing.
            q, qdot: measured robot configuration and velocity (nq,); ``None``: no new
                measurement (``REJECT`` policy only).
            parameters: measured parameters by name (object poses, obstacles, ...).
            home: home pose (default: the problem's).
            measured_at: when the measurement was taken [s] (default: ``time``); data
                older than ``stale_after_s`` makes a ``REJECT`` cycle hold still.

        Raises:
            InvalidInputError: under the ``RAISE`` policy (the default), wrong shapes,
                NaN/inf, unknown or missing parameters, or time going backwards; nothing
                is solved then. Under ``REJECT`` the cycle never raises for its input.
        """
        start, cpu_start = _time.perf_counter(), _thread_time()
        checked = self._estimated(self.gate.check(time, q, qdot, parameters, measured_at))
        time = checked.time
        events: list[CycleEvent] = [CycleEvent.REJECTED] if checked.rejected else []
        if not checked.complete or checked.age_s > self.options.stale_after_s:
            return self._hold_cycle((start, cpu_start), checked, events)
        measured = self._measurement(checked, home)
        delta = 0.0 if self._last_time is None else time - self._last_time  # line 1
        self._last_time = time
        measured, waypoint_error = self._shift_and_transit(delta, measured, events)  # 2–8
        backtracks, running = self._backtrack(measured, events)  # lines 9–11
        q_start, v_start = self.filtered_start(time, measured.q, measured.qdot)  # line 12
        hold = self._holds(measured)
        result, waypoints_report = self._solve_waypoints(q_start, measured, events, hold)  # 13
        if self.sequence.done or self.waypoints.has_solution:
            timing = self._solve_timing(time, q_start, v_start, events)  # lines 14–17
            path = self._solve_short_path(time, q_start, v_start, timing, measured, events)
        else:  # no feasible waypoints yet: hold still rather than drive anywhere
            timing = self.timing_plan.idle()
            path = self.short_path.hold(time, q_start, v_start, self.options.hold_brake_s)
            events.append(CycleEvent.HOLD)
        stale = self._stale(time, events)
        remaining = slice(min(self.phase, self.problem.num_phases + 1) - 1, None)
        events = tuple(events)
        self._commanded = path
        return CycleReport(
            time=time,
            phase=self.phase,
            passed=self.sequence.passed,
            status=cycle_status(events, bool(stale)),
            tau=timing.tau,  # the plan's report holds a copy of its own
            waypoints=self._q[remaining].copy(),
            waypoint_dofs=self._dofs[remaining].copy(),
            events=events,
            backtracks=tuple(backtracks),
            waypoint_error=waypoint_error,
            running_error=float(running[0]),
            running_worst=running[1],
            waypoints_report=waypoints_report,
            timing_report=SubProblemReport(timing.status, timing.iterations, timing.solve_ms),
            short_path_report=SubProblemReport(path.status, path.iterations, path.solve_ms),
            waypoints_result=result,
            path=path,
            spline=timing.spline,
            compute_ms=(_time.perf_counter() - start) * 1e3,
            cpu_ms=(_thread_time() - cpu_start) * 1e3,
            stale_s=stale,
            background=self._pending(),
            gripper=self.problem.gripper(self.phase),
            rejected=checked.rejected,
        )

    def _hold_cycle(
        self, start: tuple[float, float], checked: CheckedMeasurement, events: list[CycleEvent]
    ) -> CycleReport:
        """A cycle without usable measurements: brake and hold still, from the state the
        last command puts the robot in now (else the last valid q). The plan is left as
        it is (the next valid cycle shifts it by the time that passed), but the path is
        forgotten, so the filter does not pull the robot back to it. ``start``: the
        cycle's start on the wall clock and on its thread's CPU clock [s]."""
        events += [CycleEvent.STALE_MEASUREMENT, CycleEvent.HOLD]
        self.short_path.reset()
        q, qdot = checked.q, checked.qdot
        stale_state = checked.ages_s.get("q", math.inf) > self.options.stale_after_s
        if self._commanded is not None and stale_state:  # the commanded state is newer
            q, qdot = self._commanded_state(checked.time)
        path = self.short_path.hold(checked.time, q, qdot, self.options.hold_brake_s)
        self._commanded = path
        remaining = slice(min(self.phase, self.problem.num_phases + 1) - 1, None)
        idle = SubProblemReport(None, 0, 0.0)
        tau = self.timing_plan.tau
        events = tuple(events)
        return CycleReport(
            time=checked.time,
            phase=self.phase,
            passed=self.sequence.passed,
            status=cycle_status(events),
            tau=np.zeros(0) if tau is None else tau,
            waypoints=self._q[remaining].copy(),
            waypoint_dofs=self._dofs[remaining].copy(),
            events=events,
            backtracks=(),
            waypoint_error=NOT_CHECKED,
            running_error=0.0,
            running_worst=None,
            waypoints_report=idle,
            timing_report=idle,
            short_path_report=idle,
            waypoints_result=None,
            path=path,
            spline=None,
            compute_ms=(_time.perf_counter() - start[0]) * 1e3,
            cpu_ms=(_thread_time() - start[1]) * 1e3,
            background=self._pending(),
            gripper=self.problem.gripper(self.phase),
            rejected=checked.rejected,
        )

    def _commanded_state(self, time: float) -> tuple[np.ndarray, np.ndarray]:
        """Where the last command puts a tracking robot at ``time``: the estimate of its
        state when the measured one is not this cycle's (within the joint limits)."""
        command = self._commanded
        q = np.clip(command.position(time), self.problem.q_lower, self.problem.q_upper)
        return q, np.asarray(command.velocity(time), dtype=float)

    def _estimated(self, checked: CheckedMeasurement) -> CheckedMeasurement:
        """The checked input with a robot state that was rejected or did not arrive
        replaced by the commanded state (the last valid one is older: the robot moved
        on since, and a path planned from it would jump back)."""
        stale = {"q", "qdot"} & checked.replaced
        if not stale or self._commanded is None:
            return checked
        q, qdot = self._commanded_state(checked.time)
        return dataclasses.replace(
            checked,
            q=q if "q" in stale else checked.q,
            qdot=qdot if "qdot" in stale else checked.qdot,
        )

    def _stale(self, time: float, events: list[CycleEvent]) -> dict[str, float]:
        """The sub-problems that ran on an earlier solution this cycle, with how long ago
        their last own valid solution was."""
        stale = {}
        for name, event in _FALLBACKS.items():
            if event in events or (name != "waypoints" and CycleEvent.HOLD in events):
                stale[name] = time - self._valid_since.get(name, 0.0)
            else:
                self._valid_since[name] = time
        return stale

    def _pending(self) -> tuple[str, ...]:
        if self.worker is None:
            return ()
        keys = (WaypointsSolver.KEY, TimingPlan.KEY)
        return tuple(key for key in keys if self.worker.pending(key))

    def _measurement(self, checked: CheckedMeasurement, home) -> _Measurement:
        """The cycle's input with the cyclic parameters rolled to the current phase."""
        problem = self.problem
        parameters = checked.parameters
        rolled, vector = self._rolled(parameters, self.sequence.passed, checked.parameter_vector)
        home = problem.home if home is None else problem.check_configuration(home, "home")
        return _Measurement(checked.time, checked.q, checked.qdot, parameters, rolled, vector, home)

    def _shift_and_transit(
        self, delta: float, measured: _Measurement, events: list[CycleEvent]
    ) -> tuple[_Measurement, float]:
        """Lines 2–8: τ_κ ← τ_κ − δ; on τ_κ < 0 progress if φ̂_κ holds, else miss.

        Returns the measurement (with cyclic parameters rolled after a never-done
        passage) and the waypoint error checked (NaN when no transition was expected).
        """
        if self.sequence.done:
            return measured, NOT_CHECKED
        tau_current = self.timing_plan.shift(delta)
        if tau_current is None:
            return measured, NOT_CHECKED
        expected = tau_current < 0  # the waypoint's expected transition has come
        watched = self.options.progress_after_s is not None
        if not (expected or self.options.progress_when_reached or watched):
            return measured, NOT_CHECKED
        error = self._waypoint_error(self.phase, measured)
        reached = error <= self.options.waypoint_tolerance
        stalled = watched and self._reached_long_enough(measured.time, reached)
        early = self.options.progress_when_reached or stalled
        if not expected and not (reached and early):
            return measured, (error if self.options.progress_when_reached else NOT_CHECKED)
        if not reached:
            self.timing_plan.restart_first()
            events.append(CycleEvent.MISSED)
            return measured, error
        transition = self.sequence.progress()
        self._reached_since = None
        events.append(CycleEvent.PROGRESSED)
        if transition is Transition.DONE:
            events.append(CycleEvent.DONE)
        if self.options.never_done:
            # x_2..x_K become x_1..x_{K-1}, and the cyclic parameters roll with them.
            self._q = np.roll(self._q, -1, axis=0)
            self._dofs = np.roll(self._dofs, -1, axis=0)
            self.waypoints.roll()
            rolled, vector = self._rolled(measured.raw_parameters, self.sequence.passed)
            measured = _Measurement(
                measured.time,
                measured.q,
                measured.qdot,
                measured.raw_parameters,
                rolled,
                vector,
                measured.home,
            )
        self.timing_plan.progress(self.sequence.remaining)
        return measured, error

    def _backtrack(
        self, measured: _Measurement, events: list[CycleEvent]
    ) -> tuple[list[tuple[int, int]], tuple[float, str | None]]:
        """Lines 9–11: while φ̄_κ fails at the measured state and κ > 1, go back a phase
        (the backtracking table's entry); with ``recheck_done``, a done sequence whose
        last waypoint no longer holds re-enters phase K."""
        K = self.problem.num_phases
        backtracks: list[tuple[int, int]] = []
        was_done = self.sequence.done and CycleEvent.DONE not in events
        if self.options.recheck_done and was_done:
            if self._waypoint_error(K, measured) > self.options.waypoint_tolerance:
                backtracks.append((K + 1, K))  # the result was undone: re-enter phase K
                self._go_back(K)
        running: tuple[float, str | None] = (0.0, None)
        if self.phase <= K:
            running = self.running_error(self.phase, measured.q, measured.qdot, measured.vector)
            while self.phase > 1 and running[0] > self.options.running_tolerance:
                target = (self.options.backtracking or {}).get(self.phase, self.phase - 1)
                backtracks.append((self.phase, target))
                self._go_back(target)
                running = self.running_error(self.phase, measured.q, measured.qdot, measured.vector)
        if backtracks:
            events.insert(0, CycleEvent.BACKTRACKED)
        return backtracks, running

    def _reached_long_enough(self, time: float, reached: bool) -> bool:
        """Whether φ̂_κ has held within θ̂ for ``progress_after_s`` (``reached`` is this
        cycle's check; a cycle where it fails starts the count again)."""
        if not reached:
            self._reached_since = None
            return False
        if self._reached_since is None:
            self._reached_since = time
        return time - self._reached_since >= self.options.progress_after_s - 1e-9

    def _go_back(self, target: int) -> None:
        self._reached_since = None
        reentered = self.sequence.backtrack(target)
        self.timing_plan.backtrack(reentered, self.sequence.remaining)

    def filtered_start(
        self, time: float, q: np.ndarray, qdot: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Line 12, the reference filter: the start state of this cycle's reference is
        the previous short path at ``time``, moved towards the measured (q, q̇) until it
        is at most r (``filter_radius``) away; the measured state when r is ``None``.

        The previous short path is the one last commanded, a fallback or a hold
        included: the robot tracks that one. Filtering towards the last *solved* path
        instead kept a braking arm on its old course (into an obstacle put on it) at
        0.3–0.4 rad/s for half a second of holds."""
        radius = self.options.filter_radius
        previous = self._commanded if self._commanded is not None else self.short_path.previous
        if radius is None or previous is None or time > previous.times[-1]:
            return q, qdot
        q_reference, v_reference = previous.state(time)
        offset = q_reference - q
        distance = math.sqrt(offset.dot(offset))  # np.linalg.norm's sum, without its checks
        if distance <= radius:
            return q_reference, v_reference
        weight = radius / distance  # share of the way from measured to reference
        return q + weight * (q_reference - q), qdot + weight * (v_reference - qdot)

    def _holds(self, measured: _Measurement) -> bool:
        """Whether this cycle holds the waypoints: τ_κ ≤ τ_hold, or (with
        ``hold_reached_waypoint``) φ̂_κ within θ̂ at the measured state."""
        if self.sequence.done:
            return False
        tau = self.timing_plan.tau
        if tau is not None and tau.size and tau[0] <= self.options.hold_within_s:
            return True
        if not self.options.hold_reached_waypoint:
            return False
        return self._waypoint_error(self.phase, measured) <= self.options.waypoint_tolerance

    def _solve_waypoints(
        self,
        q_start: np.ndarray,
        measured: _Measurement,
        events: list[CycleEvent],
        hold: bool = False,
    ) -> tuple[WaypointsResult | None, SubProblemReport]:
        """Line 13: x_{κ:K} (held when ``hold``); the cycle keeps its last valid
        waypoints on a failure."""
        if self.sequence.done:
            return None, SubProblemReport(None, 0, 0.0)
        result = self.waypoints.solve(
            self.phase,
            q_start,
            measured.parameters,
            home=measured.home,
            hold=hold,
            parameter_vector=measured.vector,
        )
        if not result.feasible:
            events.append(CycleEvent.WAYPOINTS_FALLBACK)
        if result.feasible or result.fallback:  # else keep the cycle's last waypoints
            self._q[self.phase - 1 :] = result.q
            self._dofs[self.phase - 1 :] = result.dofs
        return result, SubProblemReport(result.status, result.iterations, result.solve_ms)

    def _solve_timing(
        self, time: float, q_start: np.ndarray, v_start: np.ndarray, events: list[CycleEvent]
    ) -> TimingPlanReport:
        """Lines 14–17: the timing of x_{κ:K} unless τ_κ ≤ ε (cutoff), and ξ*."""
        if self.sequence.done:
            if CycleEvent.DONE not in events:
                events.append(CycleEvent.DONE)
            remaining = self._q[:0]
        else:
            remaining = self._q[self.phase - 1 :]
        timing = self.timing_plan.plan(time, q_start, v_start, remaining)
        if timing.adopted and CycleEvent.ADOPTED not in events:
            events.append(CycleEvent.ADOPTED)
        if timing.cutoff:
            events.append(CycleEvent.CUTOFF)
        if timing.fallback:
            events.append(CycleEvent.TIMING_FALLBACK)
        elif timing.status in _CAPPED and CycleEvent.CAPPED not in events:
            events.append(CycleEvent.CAPPED)
        return timing

    def _solve_short_path(
        self,
        time: float,
        q_start: np.ndarray,
        v_start: np.ndarray,
        timing: TimingPlanReport,
        measured: _Measurement,
        events: list[CycleEvent],
    ) -> ShortPathResult:
        """Line 18: the short path ξ^H tracking ξ* under the running constraints (done:
        towards the final waypoint, at rest)."""
        spline = timing.spline
        if spline is None:  # done: hold the final waypoint
            final = self._q[-1]
            spline = CubicSpline(
                [time, time + 1.0], [q_start, final], [v_start, np.zeros_like(q_start)]
            )
        phases, step_dofs = self._step_phases(time, spline)
        path = self.short_path.solve(
            time, q_start, v_start, spline, phases, step_dofs, measured.vector, measured.home
        )
        if path.fallback:
            events.append(CycleEvent.SHORT_PATH_FALLBACK)
        elif path.status in _CAPPED and CycleEvent.CAPPED not in events:
            events.append(CycleEvent.CAPPED)
        if path.hold:
            events.append(CycleEvent.HOLD)
        return path

    def _rolled(
        self,
        parameters: Mapping[str, npt.ArrayLike],
        passed: int,
        vector: np.ndarray | None = None,
    ) -> tuple[Mapping[str, npt.ArrayLike], np.ndarray]:
        """Validate and pack the measured parameters (raises naming a bad one), rolling
        the per-phase blocks of ``cyclic_parameters`` so the block of the next waypoint
        comes first (never-done mode: the world reports them in a fixed order).
        ``vector``: ``parameters`` already packed by the measurement gate."""
        if vector is None:
            vector = self.problem.parameter_vector(parameters)
        if not self.options.cyclic_parameters:
            return parameters, vector
        parameters = dict(parameters)
        K = self.problem.num_phases
        for name, block in self.options.cyclic_parameters.items():
            values = np.asarray(parameters[name], dtype=float).reshape(K, block)
            parameters[name] = np.roll(values, -(passed % K), axis=0).ravel()
        return parameters, self.problem.parameter_vector(parameters)

    def _step_phases(self, time: float, spline: CubicSpline) -> tuple[np.ndarray, np.ndarray]:
        """Phase k(t_i) active at each short-path step and its waypoint's dofs."""
        steps = self.short_path.step_times
        K = self.problem.num_phases
        phases = step_phases(time, steps, spline.times[1:], self.phase, K)
        dofs = self._dofs[phases - 1]  # dofs_of_phase(k) of every step (k ≤ K)
        return phases, dofs
