r"""The timing of the remaining waypoints, carried from cycle to cycle (Algorithm 1).

A :class:`TimingPlan` holds the delta times :math:`\tau_{\kappa:K}` and waypoint velocities
:math:`v_{\kappa:K-1}` of the remaining waypoints between cycles, and the last reference
spline :math:`\xi^*`. Each cycle:

1. :meth:`TimingPlan.shift` subtracts the real time :math:`\delta` since the last cycle,
   :math:`\tau_\kappa \gets \tau_\kappa - \delta`;
2. on a phase transition the owner of the phase calls :meth:`~TimingPlan.progress`
   (drop the passed piece; its overshoot :math:`-\tau_\kappa` is already spent in the
   next one), :meth:`~TimingPlan.restart_first` (a missed waypoint:
   :math:`\tau_\kappa \gets \tau_\text{init}`) or :meth:`~TimingPlan.backtrack`;
3. :meth:`TimingPlan.plan` re-optimizes the timing problem (eq. TimingP) warm-started
   from the shifted plan, unless :math:`\tau_\kappa \le \varepsilon` (the cutoff): then no
   timing is solved, and the reference is the last :math:`\xi^*`
   (:attr:`CutoffReference.KEEP`, the paper's rule) or that timing rebuilt from the
   measured state through the current waypoints (:attr:`CutoffReference.REBUILD`).

The plan knows nothing of phases: :class:`~secmpc_casadi.phase_sequence.PhaseSequence`
holds :math:`\kappa`, and the timing MPC and the SecMPC cycle drive both.

With a background ``worker``, a failed solve is not retried with IPOPT in the cycle
(it has no hard time bound): the cycle falls back to the shifted plan, the worker runs
the IPOPT solve, and its result, shifted to the time of the cycle that takes it, is the
warm start of that cycle.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from secmpc_casadi.background import BackgroundWorker
from secmpc_casadi.budgets import BudgetedSolver, TimeBudgets
from secmpc_casadi.exceptions import InvalidInputError
from secmpc_casadi.nlp import SolverStatus, parallel_builds
from secmpc_casadi.splines import CubicSpline
from secmpc_casadi.timing import TimingOptions, TimingProblem, TimingResult, central_velocities

_MIN_PIECE_S = 1e-9  # shortest piece the kept reference may have [s]


class CutoffReference(enum.Enum):
    """The reference ξ* of a cycle under the cutoff (τ_κ ≤ ε, no timing solve).

    Attributes:
        KEEP: keep tracking the last cycle's ξ* (paper, Sec. "Waypoint Transitioning").
        REBUILD: the kept timing, rebuilt from the measured state through the current
            waypoints (follows moved waypoints, but a waypoint that jumps inside the
            cutoff window gives a stiff reference).
    """

    KEEP = "keep"
    REBUILD = "rebuild"


class BacktrackTiming(enum.Enum):
    """What a backtrack from κ to κ' < κ does to the timing.

    Attributes:
        PAPER: τ_{κ'}, …, τ_κ restart at τ_init (Algorithm 1 resets τ_{κ−1} and τ_κ at
            each step); the timing of the later waypoints and their velocities are kept.
        ALL: every remaining τ restarts at τ_init and the velocities are dropped.
    """

    PAPER = "paper"
    ALL = "all"


@dataclass(frozen=True)
class TimingPlanReport:
    """The timing of one cycle.

    Attributes:
        tau: τ of the visible waypoints [s] (empty once done).
        vels: their velocities v (one fewer than τ).
        waypoints: the waypoints the timing was planned through.
        spline: the reference ξ* (absolute time), ``None`` once done.
        cutoff: the cutoff skipped the timing solve.
        fallback: the solve failed and the shifted plan (or a hold) was used instead.
        adopted: the warm start was a background solve's result.
        status: timing solver status (``None`` when skipped).
        iterations: timing solver iterations (0 when skipped).
        solve_ms: timing solver time [ms].
    """

    tau: np.ndarray
    vels: np.ndarray
    waypoints: np.ndarray
    spline: CubicSpline | None
    cutoff: bool
    fallback: bool
    status: SolverStatus | None
    iterations: int
    solve_ms: float
    adopted: bool = False


class TimingPlan(BudgetedSolver):
    """τ and v of the remaining waypoints between cycles, re-optimized each cycle.

    Args:
        dimension: d, the number of dofs the timing moves.
        timing: options of the timing problem (costs, limits, solver).
        cutoff_s: ε, no timing re-optimization when τ_κ ≤ ε [s].
        tau_init_s: τ_init, the delta time of a missed or re-entered waypoint [s].
        cutoff_reference: the reference under the cutoff.
        backtrack_timing: what a backtrack resets.
        worker: runs the IPOPT retries off the control path (``None``: inline).
    """

    KEY = "timing"

    def __init__(
        self,
        dimension: int,
        timing: TimingOptions,
        cutoff_s: float,
        tau_init_s: float,
        cutoff_reference: CutoffReference = CutoffReference.KEEP,
        backtrack_timing: BacktrackTiming = BacktrackTiming.PAPER,
        worker: BackgroundWorker | None = None,
    ) -> None:
        self.worker = worker
        #: whether its solves keep their time budgets, on whose clock (the cycle's own)
        self.budgets = TimeBudgets()
        self.dimension = dimension
        self.timing = timing
        self.cutoff_s = cutoff_s
        self.tau_init_s = tau_init_s
        self.cutoff_reference = CutoffReference(cutoff_reference)
        self.backtrack_timing = BacktrackTiming(backtrack_timing)
        self._problems: dict[int, TimingProblem] = {}
        self.reset()

    def reset(self) -> None:
        """Forget the plan: the next :meth:`plan` cold-starts."""
        self._tau: np.ndarray | None = None
        self._vels: np.ndarray | None = None
        self._solution: TimingResult | None = None  # for the multipliers of a warm start
        self._spline: CubicSpline | None = None
        if self.worker is not None:
            self.worker.discard(self.KEY)

    def problem(self, num_waypoints: int) -> TimingProblem:
        """The timing problem for that many waypoints, built once and cached."""
        if num_waypoints not in self._problems:
            self._problems[num_waypoints] = TimingProblem(
                num_waypoints, self.dimension, self.timing
            )
        return self._problems[num_waypoints]

    def prepare(self, largest: int) -> None:
        """Build (compile or load) the problems of 1..``largest`` waypoints now (the
        sources first, then the libraries compiled in parallel)."""
        with parallel_builds():
            for count in range(1, largest + 1):
                problem = self.problem(count)
                if self.worker is not None:
                    problem.prepare_robust()

    @property
    def tau(self) -> np.ndarray | None:
        """The current τ of the visible waypoints (``None`` before the first plan)."""
        return None if self._tau is None else self._tau.copy()

    @property
    def spline(self) -> CubicSpline | None:
        """The last reference ξ* (absolute time)."""
        return self._spline

    # -- between two plans ------------------------------------------------------------
    def shift(self, delta: float) -> float | None:
        """τ_κ ← τ_κ − δ; returns the shifted τ_κ (``None`` with no plan yet)."""
        if self._tau is None or not self._tau.size:
            return None
        self._tau[0] -= delta
        return float(self._tau[0])

    def progress(self, visible: int) -> None:
        """x_κ was passed: drop its piece, carrying the overshoot into the next one.

        Args:
            visible: how many waypoints the next plan sees (0 once done); a waypoint
                that comes into view starts at τ_init.
        """
        if self._tau is None:
            return
        if visible == 0:
            self._tau, self._vels = np.zeros(0), None
            return
        overshoot = self._tau[0]
        tau = self._tau[1:]
        if len(tau) < visible:
            tau = np.append(tau, self.tau_init_s)
        tau[0] += overshoot
        self._tau = tau
        if self._vels is not None:
            vels = self._vels[1:]
            missing = len(tau) - 1 - len(vels)
            self._vels = np.vstack([vels, np.zeros((max(missing, 0), self.dimension))])

    def restart_first(self) -> None:
        """x_κ was missed: τ_κ ← τ_init (the reference loops back to it)."""
        if self._tau is not None and self._tau.size:
            self._tau[0] = self.tau_init_s

    def backtrack(self, reentered: int, visible: int) -> None:
        """The phase went back by ``reentered`` phases; the next plan sees ``visible``
        waypoints (see :class:`BacktrackTiming`)."""
        tau, vels = self._tau, self._vels
        kept = visible - reentered - 1  # waypoints after the one the backtrack left
        self._solution = None  # the multipliers belong to another layout
        if (
            self.backtrack_timing is BacktrackTiming.ALL
            or tau is None
            or kept < 0
            or len(tau) != kept + 1
        ):
            self._tau, self._vels = np.full(visible, self.tau_init_s), None
            return
        self._tau = np.concatenate([np.full(reentered + 1, self.tau_init_s), tau[1:]])
        if vels is not None and len(vels) == kept:
            # v_κ..v_{K−1} stay; the re-entered knots (NaN) get central velocities.
            unknown = np.full((reentered, self.dimension), np.nan)
            self._vels = np.vstack([unknown, vels])
        else:
            self._vels = None

    # -- one plan -----------------------------------------------------------------------
    def plan(self, time: float, x: np.ndarray, v: np.ndarray, waypoints: np.ndarray):
        """Re-optimize the timing through ``waypoints`` from (x, ẋ) at ``time``, unless
        the cutoff applies; returns a :class:`TimingPlanReport`."""
        L = len(waypoints)
        if L == 0:
            self._tau, self._vels, self._spline = np.zeros(0), None, None
            return self.idle()
        adopted = self._adopt_background(time, L)
        warm = self._warm_start(x, v, waypoints)
        status, iterations, solve_ms = None, 0, 0.0
        cutoff = fallback = False
        if warm is not None and warm.tau[0] <= self.cutoff_s:
            cutoff = True
            solution = warm
        else:
            problem = self.problem(L)
            inline = self.worker is None
            solution = problem.solve(
                x,
                v,
                waypoints,
                warm_start=warm,
                robust_retry=inline,
                time_budget_s=self.budgets.call_s(self.timing.solver),
            )
            status, iterations, solve_ms = solution.status, solution.iterations, solution.solve_ms
            if not usable(solution):
                fallback = True
                if not inline:
                    self._submit(problem, x, v, waypoints, warm, time)
                solution = warm if warm is not None else _hold(x, v, waypoints, self.tau_init_s)
        if cutoff and self.cutoff_reference is CutoffReference.KEEP and self._spline is not None:
            spline = self._spline
        else:  # from (x, v): every solution here was solved or built from them
            spline = _spline_or_none(solution, time)
            if spline is None:  # its knot times do not increase in floating point
                fallback = True
                solution = _hold(x, v, waypoints, self.tau_init_s)
                spline = solution.spline(start_time=time)
        self._solution, self._spline = solution, spline
        self._tau, self._vels = solution.tau.copy(), solution.vels.copy()
        return TimingPlanReport(
            solution.tau.copy(),
            solution.vels.copy(),
            solution.waypoints.copy(),
            spline,
            cutoff,
            fallback,
            status,
            iterations,
            solve_ms,
            adopted,
        )

    def idle(self) -> TimingPlanReport:
        """The report of a cycle that planned no timing (no waypoints to time)."""
        empty = np.zeros((0, self.dimension))
        return TimingPlanReport(np.zeros(0), empty, empty, None, False, False, None, 0, 0.0)

    def _submit(self, problem: TimingProblem, x, v, waypoints, warm, time: float) -> None:
        x, v, waypoints = np.array(x), np.array(v), np.array(waypoints)

        def job() -> TimingResult:
            return problem.solve(x, v, waypoints, warm_start=warm, robust_only=True)

        self.worker.submit(self.KEY, job, (len(waypoints), time), time)

    def _adopt_background(self, time: float, visible: int) -> bool:
        """A finished background solve for as many waypoints becomes the plan, shifted
        by the time since it was submitted; returns whether one did."""
        if self.worker is None:
            return False
        finished = self.worker.take(self.KEY)
        if finished is None or finished.result is None or not usable(finished.result):
            return False
        count, submitted_at = finished.tag
        if count != visible:
            return False
        self._tau = finished.result.tau.copy()
        self._tau[0] -= time - submitted_at
        self._vels = finished.result.vels.copy()
        self._solution = finished.result
        return True

    def _warm_start(self, x, v, waypoints) -> TimingResult | None:
        """The shifted plan as a TimingResult (``None`` with no plan of this length)."""
        tau, vels = self._tau, self._vels
        L = len(waypoints)
        if tau is None or len(tau) != L:
            return None
        # Under the cutoff this is the reference kept as it is: no τ_min clamp here (the
        # solver clamps its initial guess itself), only a positive duration for the spline.
        tau = np.maximum(tau, _MIN_PIECE_S)
        if vels is None or vels.shape != (L - 1, self.dimension):
            vels = central_velocities(x, waypoints, tau)
        elif np.isnan(vels).any():  # knots re-entered by a backtrack
            vels = np.where(np.isnan(vels), central_velocities(x, waypoints, tau), vels)
        problem = self.problem(L)
        previous = self._solution
        # Same problem and real multipliers (a hold fallback has none): reuse them.
        same_layout = (
            previous is not None
            and previous.num_waypoints == L
            and previous.lam_x.size == previous.decision.size
        )
        if not same_layout:
            return problem.guess(x, v, waypoints.copy(), tau, vels)
        return problem.guess(x, v, waypoints.copy(), tau, vels, previous.lam_x, previous.lam_g)


def usable(solution: TimingResult) -> bool:
    """A timing solution the cycle may act on: converged (or capped), finite, and within
    the hard limits (:attr:`TimingResult.usable`)."""
    return solution.usable


def _spline_or_none(solution: TimingResult, time: float) -> CubicSpline | None:
    """ξ* of ``solution`` from ``time``, or ``None`` where its knot times are not strictly
    increasing once summed in floating point (a finite τ_1 of 1e75 s with τ_2 = 0.01 s
    puts t_1 and t_2 on the same double: a measurement of 1e150 did)."""
    try:
        return solution.spline(start_time=time)
    except InvalidInputError:
        return None


def _hold(x, v, waypoints, tau_init_s: float) -> TimingResult:
    """Fallback with no valid solution yet: τ_init for every piece, central velocities."""
    tau = np.full(len(waypoints), tau_init_s)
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
