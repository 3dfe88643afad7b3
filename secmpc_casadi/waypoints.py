r"""The waypoints sub-problem (paper eq. WaypointP), compiled and warm-started.

For the current phase :math:`\kappa` and fixed timing, solve for the remaining
waypoints :math:`x_{\kappa:K}`, :math:`x_k = (q_k, d_k)`:

.. math::

    \min_{x_{\kappa:K}} \sum_{k=\kappa}^{K} \|q_k - q_{k-1}\|^2
        + w_h \|q_k - q_\text{home}\|^2 + w_q \|q_k - \bar q_k\|^2
        + w_d \|d_k - \bar d_k\|^2 + c_k(x_k)
    \quad\text{s.t.}\quad \hat\phi_k(x_k) \le 0,\;
        \bar\phi_k(x_{k-1}, x_k) \le 0,\; q_k \in [q_l, q_u],\; d_k \in [d_l, d_u],

with :math:`x_{\kappa-1} = (q, d_{\kappa-1})` the measured robot configuration and the
previous phase's manipulation dofs, :math:`\bar q, \bar d` the previous solution, and
:math:`c_k = \sum_c w_c \|r_c(x_k)\|^2` the task's own costs of phase k
(:class:`~secmpc_casadi.constraints.Cost`, none by default).
The proximal terms keep what the constraints leave free temporally consistent: without
:math:`w_q`, a waypoint's null-space part follows the robot (the step cost pulls it to the
measured q), and the robot can chase a waypoint that recedes as fast as it approaches;
:math:`w_d` keeps e.g. a placement on a circle in place. :math:`w_q` is off on cold
starts. Shared manipulation dofs are one variable for all waypoints.

**Holding the waypoints.** The proximal term slows the null-space part down, but it does
not move its optimum, and that optimum depends on the measured q: with squared steps the
best :math:`q_\kappa` on the manifold :math:`\hat\phi_\kappa = 0` lies between the
robot and :math:`q_{\kappa+1}`, so it slides ahead of a robot that approaches it and a
redundant arm can chase it for seconds with its tool millimetres from the target. A
*held* solve (``hold=True``; the cycle asks for it once the robot satisfies
:math:`\hat\phi_\kappa` within θ̂) uses the much larger weight
:math:`w_\text{hold}` (``held_proximal_weight``) instead of :math:`w_q`: the
constraints still move the waypoints where they must (a moved target), the null space
stays where it was, and the robot arrives.

One NLP is built per phase count :math:`K - \kappa + 1`; every measured quantity is a
parameter, and the phase functions of :class:`~secmpc_casadi.problem.SequenceProblem`
are called (not inlined), so the generated code holds each phase's kinematics once.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import numpy.typing as npt

from secmpc_casadi.background import BackgroundWorker
from secmpc_casadi.budgets import BudgetedSolver, TimeBudgets
from secmpc_casadi.constraints import Scope
from secmpc_casadi.exceptions import InvalidOptionError
from secmpc_casadi.nlp import (
    NlpFamily,
    NlpInputs,
    NlpResult,
    NlpSolver,
    SolverStatus,
    parallel_builds,
)
from secmpc_casadi.options import NlpSolverOptions, SolverBackend
from secmpc_casadi.problem import RowLabel, SequenceProblem, row_violations
from secmpc_casadi.symbols import Role
from secmpc_casadi.vector_layout import VectorLayout, stack


def _default_solver() -> NlpSolverOptions:
    # Expanded: the generated library is a third of the MX graph's (NlpSolverOptions.expand).
    return NlpSolverOptions(max_iterations=25, tolerance=1e-8, qp_max_iterations=50, expand=True)


def _default_cold_solver() -> NlpSolverOptions:
    # IPOPT needs 38–43 iterations (median) on a pick-and-place cold start: a cap of 50
    # failed 4–8 of 40 scenes, 100 none (the median time is the same).
    return NlpSolverOptions(backend=SolverBackend.IPOPT, max_iterations=100, tolerance=1e-8)


@dataclass(frozen=True)
class WaypointsOptions:
    """Options of the waypoints problem.

    Attributes:
        solver: NLP backend and caps of warm-started solves (generated SQP with the exact
            Hessian, from the expanded NLP: 1–5 iterations, 0.1–0.2 ms each, for the
            Panda tasks).
        cold_solver: backend of cold starts (no feasible solution yet, or a re-seed)
            and of the retry after a failed warm solve. IPOPT by default: ``qrqp`` fails
            on the indefinite QPs far from a solution. A phase change is warm (from the
            previous solution's tail). ``None`` uses ``solver`` for everything.
        home_weight: w_h, weight of the home-pose regularization [1/rad²]. Keep it
            small: it moves each waypoint's null-space part towards home by a share
            ∝ w_h per cycle, and the robot follows a waypoint that keeps moving (with
            1e-2 the Panda's final push crept on for 5 s instead of 0.7 s).
        waypoint_proximal_weight: w_q, weight of the proximal term on the robot dofs of
            warm-started solves.
        held_proximal_weight: w_hold, the weight that replaces w_q in a held solve
            (see the module docstring); a waypoint's null-space part then moves by a
            share ∝ 1/w_hold of its pull per cycle.
        dof_proximal_weight: w_d, weight of the proximal term on manipulation dofs
            (a :class:`~secmpc_casadi.problem.ManipulationDof` may set its own).
        feasibility_tolerance: largest constraint violation (in the constraints' own
            units) for which a solution counts as feasible.
        reseed_after: consecutive failures after which the next solve starts from the
            home pose instead of the last iterate (as the reference implementation);
            the dofs of x_{κ:K} restart from their guess, the passed waypoints' stay.
    """

    solver: NlpSolverOptions = field(default_factory=_default_solver)
    cold_solver: NlpSolverOptions | None = field(default_factory=_default_cold_solver)
    home_weight: float = 1e-3
    waypoint_proximal_weight: float = 1.0
    held_proximal_weight: float = 1e3
    dof_proximal_weight: float = 1e-3
    feasibility_tolerance: float = 1e-4
    reseed_after: int = 3

    def __post_init__(self) -> None:
        for name in (
            "home_weight",
            "waypoint_proximal_weight",
            "held_proximal_weight",
            "dof_proximal_weight",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InvalidOptionError(f"{name} must be finite and ≥ 0, got {value!r}")
        if not (math.isfinite(self.feasibility_tolerance) and self.feasibility_tolerance > 0):
            raise InvalidOptionError(
                f"feasibility_tolerance must be positive, got {self.feasibility_tolerance!r}"
            )
        if not isinstance(self.reseed_after, int) or self.reseed_after < 1:
            raise InvalidOptionError(f"reseed_after must be ≥ 1, got {self.reseed_after!r}")


@dataclass(frozen=True)
class WaypointsResult:
    """Waypoints x_{κ:K} of one solve.

    Attributes:
        phase: κ, the first phase solved for (1-based).
        q: robot dofs of the waypoints, shape (K − κ + 1, nq).
        dofs: manipulation dofs of the waypoints, shape (K − κ + 1, ndof).
        feasible: all constraints hold within the feasibility tolerance.
        max_eq_violation, max_ineq_violation: worst |φ| of equalities and max(φ, 0) of
            inequalities, in the constraints' units (bounds included in ``ineq``).
        worst_constraint: label of the worst row, e.g. ``"phase 3 waypoint: touch"``
            (``None`` when nothing is violated).
        worst_violation: its violation.
        status: solver status of this call.
        iterations: SQP iterations of this call.
        solve_ms: solver time [ms].
        fallback: the returned waypoints are the last feasible ones, not this call's.
        reseeded: this call started from the home pose after repeated failures.
        cold: this call used ``cold_solver`` (cold start, re-seed or retry) itself.
        solved_q, solved_dofs: this call's own iterate. ``q``/``dofs`` are what the
            caller should act on: the same arrays, unless ``fallback`` (then the last
            feasible waypoints, while ``solved_*`` hold the failed iterate).
        adopted: this call started from a background solve's result (see
            :mod:`secmpc_casadi.background`).
        background: a background solve for this problem is pending after this call.
        held: this call held the waypoints' null-space part (w_hold instead of w_q).
    """

    phase: int
    q: np.ndarray
    dofs: np.ndarray
    feasible: bool
    max_eq_violation: float
    max_ineq_violation: float
    worst_constraint: str | None
    worst_violation: float
    status: SolverStatus
    iterations: int
    solve_ms: float
    fallback: bool = False
    reseeded: bool = False
    cold: bool = False
    solved_q: np.ndarray | None = None
    solved_dofs: np.ndarray | None = None
    adopted: bool = False
    background: bool = False
    held: bool = False

    def dof(self, problem: SequenceProblem, name: str) -> np.ndarray:
        """Values of dof block ``name``, shape (K − κ + 1, size)."""
        return self.dofs[:, problem.dof_slice(name)]

    def summary(self) -> str:
        """One line: the verdict first, then the violations, then how the solver ended.

        The verdict is about the constraints only: ``feasible`` means every row holds
        within the feasibility tolerance, whatever the solver's status (a solver that
        stopped early, e.g. ``step_too_small``, can leave feasible waypoints that are
        not optimal; the cycle acts on them). ``INFEASIBLE`` names the worst row.
        """
        violations = f"max eq {self.max_eq_violation:.2e}, max ineq {self.max_ineq_violation:.2e}"
        if self.feasible:
            verdict = f"feasible: every constraint holds ({violations})"
        else:
            worst = self.worst_constraint or "a constraint"
            verdict = (
                f"INFEASIBLE: {worst} is violated by {self.worst_violation:.3g} ({violations})"
            )
        ending = _SOLVER_ENDINGS[self.status]
        line = (
            f"{verdict}; the solver {ending} after {self.iterations} iterations, "
            f"{self.solve_ms:.2f} ms"
        )
        if self.fallback:
            line += "; the caller keeps the last feasible waypoints"
        return line


#: how :meth:`WaypointsResult.summary` words each solver status.
_SOLVER_ENDINGS = {
    SolverStatus.SOLVED: "converged",
    SolverStatus.ITERATION_LIMIT: "stopped at its iteration cap",
    SolverStatus.TIME_LIMIT: "stopped at its time budget",
    SolverStatus.STEP_TOO_SMALL: "stopped early (step_too_small: no further progress)",
    SolverStatus.INFEASIBLE: "reported local infeasibility",
    SolverStatus.FAILED: "failed",
}


class WaypointsNlp:
    """The transcribed NLP for phases κ..K (built once, solved many times).

    Args:
        problem: the task.
        phase: κ, the first phase solved for.
        options: costs and solvers.
        build_solver: build (and compile) ``options.solver`` now; ``False`` leaves that
            to the first solve, e.g. for an inspection or a C export.
    """

    def __init__(
        self,
        problem: SequenceProblem,
        phase: int,
        options: WaypointsOptions,
        *,
        build_solver: bool = True,
    ) -> None:
        self.problem = problem
        self.phase = phase
        count = problem.num_phases - phase + 1
        self.count = count
        nq, ndof = problem.nq, problem.ndof
        shared = problem.shared_dof_mask
        self._shared = np.flatnonzero(shared)
        self._local = np.flatnonzero(~shared)
        n_shared, n_local = self._shared.size, self._local.size

        q = ca.MX.sym("q", nq, count)
        shared_dofs = ca.MX.sym("shared_dofs", n_shared)
        local_dofs = ca.MX.sym("local_dofs", n_local, count)
        q_start = ca.MX.sym("q_start", nq)
        dofs_start = ca.MX.sym("dofs_start", ndof)
        home = ca.MX.sym("home", nq)
        dofs_reference = ca.MX.sym("dofs_reference", ndof, count)
        q_reference = ca.MX.sym("q_reference", nq, count)
        q_proximal_weight = ca.MX.sym("q_proximal_weight")
        parameters = ca.MX.sym("parameters", problem.nparam)

        def dofs_of(j: int) -> ca.MX:
            entries = [None] * ndof
            for i, index in enumerate(self._shared):
                entries[index] = shared_dofs[i]
            for i, index in enumerate(self._local):
                entries[index] = local_dofs[i, j]
            return ca.vertcat(*entries) if ndof else ca.MX(0, 1)

        rows, scales, labels = [], [], []
        cost = 0
        proximal_scale = ca.DM(np.sqrt(problem.dof_proximal_weights(options.dof_proximal_weight)))
        previous_q, previous_dofs = q_start, dofs_start
        for j in range(count):
            k = phase + j
            dofs_k = dofs_of(j)
            step = q[:, j] - previous_q
            cost += ca.sumsqr(step) + options.home_weight * ca.sumsqr(q[:, j] - home)
            cost += ca.sumsqr(proximal_scale * (dofs_k - dofs_reference[:, j]))
            cost += q_proximal_weight * ca.sumsqr(q[:, j] - q_reference[:, j])
            task_cost = problem.waypoint_cost_function(k)
            if task_cost is not None:
                cost += task_cost(q[:, j], dofs_k, parameters)
            blocks = (
                (
                    problem.waypoint_function(k),
                    [q[:, j], dofs_k, parameters],
                    problem.row_labels(k, Role.WAYPOINT),
                ),
                (
                    problem.running_function(k, Scope.WAYPOINTS),
                    [previous_q, previous_dofs, q[:, j], dofs_k, parameters],
                    problem.row_labels(k, Role.RUNNING_WAYPOINTS),
                ),
            )
            for function, arguments, block_labels in blocks:
                if not block_labels:
                    continue
                rows.append(function(*arguments))
                scales.extend(label.scale for label in block_labels)
                labels.extend(block_labels)
            previous_q, previous_dofs = q[:, j], dofs_k
        self.labels: tuple[RowLabel, ...] = tuple(labels)
        self._scales = np.array(scales)
        g = ca.vertcat(*rows) * ca.DM(self._scales) if rows else ca.MX(0, 1)
        equality = np.array([label.equality for label in labels], dtype=bool)
        self._equality = equality
        self.lbg = np.where(equality, 0.0, -np.inf)
        self.ubg = np.zeros(len(labels))

        z, self._decision_layout = stack(
            [
                ("q", q, "q_k, robot dofs of waypoints κ..K, one row per waypoint", (count, nq)),
                (
                    "shared_dofs",
                    shared_dofs,
                    "manipulation dof entries shared by all waypoints (one variable each)",
                ),
                (
                    "local_dofs",
                    local_dofs,
                    "per-waypoint manipulation dof entries, one row per waypoint",
                    (count, n_local),
                ),
            ]
        )
        p, self._parameter_layout = stack(
            [
                ("q_start", q_start, "q of x_{κ−1}: the measured robot configuration"),
                (
                    "dofs_start",
                    dofs_start,
                    "d of x_{κ−1}: the manipulation dofs of waypoint κ−1 (κ = 1: those "
                    "of waypoint 1's guess)",
                ),
                ("home", home, "q_home of the home term w_h ‖q_k − q_home‖²"),
                (
                    "dofs_reference",
                    dofs_reference,
                    "d̄_k of the proximal term w_d ‖d_k − d̄_k‖²: the previous solution "
                    "(the guess), one row per waypoint",
                    (count, ndof),
                ),
                (
                    "q_reference",
                    q_reference,
                    "q̄_k of the proximal term w_q ‖q_k − q̄_k‖²: the previous solution "
                    "(the guess), one row per waypoint",
                    (count, nq),
                ),
                (
                    "q_proximal_weight",
                    q_proximal_weight,
                    "w_q: 0 on a cold start, held_proximal_weight in a held solve, "
                    "waypoint_proximal_weight otherwise",
                ),
                ("parameters", parameters, "the task's measured parameters, packed"),
            ]
        )
        self._q_proximal_weight = options.waypoint_proximal_weight
        self._held_proximal_weight = options.held_proximal_weight
        self.lbx = np.concatenate(
            [
                np.tile(problem.q_lower, count),
                problem.dof_lower[self._shared],
                np.tile(problem.dof_lower[self._local], count),
            ]
        )
        self.ubx = np.concatenate(
            [
                np.tile(problem.q_upper, count),
                problem.dof_upper[self._shared],
                np.tile(problem.dof_upper[self._local], count),
            ]
        )
        self.name = f"{problem.name}_waypoints_{count}"
        self._family = NlpFamily(self.name, z, p, cost, g)
        if build_solver:
            self.solver(options.solver)
        self.lam_x = np.zeros(z.numel())
        self.lam_g = np.zeros(g.numel())

    def forget_multipliers(self) -> None:
        """Drop the multipliers the next warm solve would start from."""
        self.lam_x = np.zeros_like(self.lam_x)
        self.lam_g = np.zeros_like(self.lam_g)

    def solver(self, options: NlpSolverOptions, owner: str = "control") -> NlpSolver:
        """The NLP solver for ``options`` and ``owner``, built (and compiled) on first use."""
        return self._family.solver(options, owner)

    @property
    def family(self) -> NlpFamily:
        """The transcription (for its C source, see :mod:`secmpc_casadi.export`)."""
        return self._family

    def parameter_layout(self, task_parameters: bool = True) -> VectorLayout:
        """Blocks of the packed parameter vector p; with ``task_parameters`` the block
        ``parameters`` is split into the task's named :class:`~secmpc_casadi.problem.Parameter`."""
        if not task_parameters:
            return self._parameter_layout
        return self._parameter_layout.expand("parameters", self.problem.parameter_layout())

    def decision_layout(self) -> VectorLayout:
        """Blocks of the decision vector z."""
        return self._decision_layout

    @property
    def shared_dof_indices(self) -> np.ndarray:
        """Entries of the manipulation dofs held by ``shared_dofs``, in order."""
        return self._shared.copy()

    @property
    def local_dof_indices(self) -> np.ndarray:
        """Entries of the manipulation dofs held by each row of ``local_dofs``."""
        return self._local.copy()

    @property
    def row_scales(self) -> np.ndarray:
        """Scale of each row of g (g holds scale × φ)."""
        return self._scales.copy()

    def pack(self, q: np.ndarray, dofs: np.ndarray) -> np.ndarray:
        """Decision vector from waypoints q (count, nq) and dofs (count, ndof)."""
        return np.concatenate([q.ravel(), dofs[0, self._shared], dofs[:, self._local].ravel()])

    def unpack(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        nq, count = self.problem.nq, self.count
        q = z[: nq * count].reshape(count, nq)
        rest = z[nq * count :]
        dofs = np.zeros((count, self.problem.ndof))
        dofs[:, self._shared] = rest[: self._shared.size]
        dofs[:, self._local] = rest[self._shared.size :].reshape(count, self._local.size)
        return q, dofs

    def solve(
        self,
        q_guess: np.ndarray,
        dofs_guess: np.ndarray,
        q_start: np.ndarray,
        dofs_start: np.ndarray,
        home: np.ndarray,
        parameters: np.ndarray,
        warm_multipliers: bool,
        options: NlpSolverOptions,
        cold: bool = False,
        owner: str = "control",
        time_budget_s: float | None = None,
        hold: bool = False,
    ) -> NlpResult:
        """One solve from the guess; ``cold`` turns the proximal term on q off, ``hold``
        weights it with w_hold.

        The control path (``owner="control"``) warm-starts from and keeps the last
        multipliers; any other owner (the background worker) uses its own solver
        instance and leaves this object's state alone.
        """
        control = owner == "control"
        inputs = self.solver_inputs(
            q_guess,
            dofs_guess,
            q_start,
            dofs_start,
            home,
            parameters,
            warm_multipliers=warm_multipliers and control,
            cold=cold,
            hold=hold,
        )
        result = self.solver(options, owner).solve(*inputs.values(), time_budget_s=time_budget_s)
        finite = np.isfinite(result.lam_x).all() and np.isfinite(result.lam_g).all()
        if control and finite:
            self.lam_x, self.lam_g = result.lam_x, result.lam_g
        return result

    def solver_inputs(
        self,
        q_guess: np.ndarray,
        dofs_guess: np.ndarray,
        q_start: np.ndarray,
        dofs_start: np.ndarray,
        home: np.ndarray,
        parameters: np.ndarray,
        *,
        warm_multipliers: bool = False,
        cold: bool = False,
        hold: bool = False,
    ) -> NlpInputs:
        """What :meth:`solve` passes the solver: the guess (clipped to the bounds) is
        also the proximal reference, ``cold`` turns w_q off, ``hold`` replaces it by
        w_hold, and ``warm_multipliers`` passes the last call's multipliers (zeros
        otherwise)."""
        weight = self._held_proximal_weight if hold else self._q_proximal_weight
        p = self._parameter_layout.pack(
            {
                "q_start": q_start,
                "dofs_start": dofs_start,
                "home": home,
                "dofs_reference": dofs_guess,
                "q_reference": q_guess,
                "q_proximal_weight": 0.0 if cold else weight,
                "parameters": parameters,
            }
        )
        return NlpInputs(
            np.clip(self.pack(q_guess, dofs_guess), self.lbx, self.ubx),
            p,
            self.lbx,
            self.ubx,
            self.lbg,
            self.ubg,
            self.lam_x if warm_multipliers else np.zeros(self.lbx.size),
            self.lam_g if warm_multipliers else np.zeros(self.lbg.size),
        )

    def violations(self, result: NlpResult) -> tuple[float, float, str | None, float]:
        """Unscaled violations of the constraint rows and the bounds of ``result``."""
        rows = np.asarray(result.g, dtype=float).ravel() / self._scales
        max_eq, max_ineq, worst, worst_value = row_violations(self.labels, rows, self._equality)
        x = np.asarray(result.x, dtype=float)
        bound = np.maximum(np.maximum(self.lbx - x, x - self.ubx), 0.0)
        bound = np.where(np.isfinite(bound), bound, np.inf)
        worst_bound = float(bound.max()) if bound.size else -math.inf
        if worst_bound > max_ineq:
            max_ineq = worst_bound
            if max_ineq > worst_value:
                worst, worst_value = "bounds (joint or dof limits)", max_ineq
        return max_eq, max_ineq, worst, worst_value


class WaypointsSolver(BudgetedSolver):
    """Warm-started waypoints problem over the phases of a sequence.

    The solver keeps the last waypoints of every phase, so when the phase advances the
    warm start of x_{κ:K} is the previous solution's tail (and backtracking reuses the
    previous solution of the re-entered phase).

    Each call runs the warm-started ``solver`` (bounded by its iteration cap and time
    budget). The solves without a hard time bound, with ``cold_solver``: the cold start,
    the retry after a failed warm solve and the re-seed from home, run in the background
    ``worker`` when there is one, and their result is the warm start of a later call
    (which checks it: it is adopted when that warm solve is feasible). Without a worker
    they run in the call itself.

    Args:
        problem: the task.
        options: costs, tolerances and solver settings.
        worker: runs the unbounded solves off the control path (``None``: inline).
    """

    KEY = "waypoints"

    def __init__(
        self,
        problem: SequenceProblem,
        options: WaypointsOptions | None = None,
        worker: BackgroundWorker | None = None,
    ):
        self.problem = problem
        self.options = options or WaypointsOptions()
        self.worker = worker
        #: whether its solves keep their time budgets, on whose clock (the cycle's own)
        self.budgets = TimeBudgets()
        self._nlps: dict[int, WaypointsNlp] = {}
        self.reset()

    def reset(self) -> None:
        """Forget all warm starts: every waypoint starts at the home pose, and no NLP
        keeps the multipliers of an earlier run (a run does not depend on the ones
        before it)."""
        for nlp in self._nlps.values():
            nlp.forget_multipliers()
        K = self.problem.num_phases
        self._q = np.tile(self.problem.home, (K, 1))
        self._dofs = np.tile(self.problem.dof_initial, (K, 1))
        self._feasible: dict[int, WaypointsResult] = {}
        self._failures = 0
        self._warm_multipliers = False
        self._cold = True
        if self.worker is not None:
            self.worker.discard(self.KEY)

    def nlp(self, phase: int) -> WaypointsNlp:
        """The NLP for phases κ..K, built (and compiled) on first use."""
        phase = self.problem.check_phase(phase)
        if phase not in self._nlps:
            self._nlps[phase] = WaypointsNlp(self.problem, phase, self.options)
        return self._nlps[phase]

    def prepare(self) -> None:
        """Build every phase count now, so no cycle pays for compilation (the sources
        first, then the libraries compiled in parallel)."""
        with parallel_builds():
            for phase in range(1, self.problem.num_phases + 1):
                nlp = self.nlp(phase)
                if self.options.cold_solver is not None:
                    owner = "control" if self.worker is None else "background"
                    nlp.solver(self.options.cold_solver, owner)

    @property
    def waypoints(self) -> np.ndarray:
        """Current warm start of all K waypoints' robot dofs, (K, nq)."""
        return self._q.copy()

    @property
    def waypoint_dofs(self) -> np.ndarray:
        """Current warm start of all K waypoints' manipulation dofs, (K, ndof)."""
        return self._dofs.copy()

    @property
    def has_solution(self) -> bool:
        """Some phase has been solved feasibly (since the last reset)."""
        return bool(self._feasible)

    def roll(self) -> None:
        """Never-done passage of x_1: the warm starts of x_2..x_K move up one place and
        x_1's becomes x_K's."""
        self._q = np.roll(self._q, -1, axis=0)
        self._dofs = np.roll(self._dofs, -1, axis=0)
        self._warm_multipliers = False
        if self.worker is not None:
            self.worker.discard(self.KEY)  # solved for the waypoints before the roll

    def seed(self, q: npt.ArrayLike | None = None, dofs: npt.ArrayLike | None = None) -> None:
        """Set the warm start of all waypoints (e.g. from an offline solution)."""
        if q is not None:
            q = np.asarray(q, dtype=float)
            if q.shape != self._q.shape:
                raise InvalidOptionError(f"seed q must have shape {self._q.shape}, got {q.shape}")
            self._q = q.copy()
        if dofs is not None:
            dofs = np.asarray(dofs, dtype=float)
            if dofs.shape != self._dofs.shape:
                raise InvalidOptionError(
                    f"seed dofs must have shape {self._dofs.shape}, got {dofs.shape}"
                )
            self._dofs = dofs.copy()

    def solve(
        self,
        phase: int,
        q: npt.ArrayLike,
        parameters: Mapping[str, npt.ArrayLike],
        *,
        home: npt.ArrayLike | None = None,
        dofs_start: npt.ArrayLike | None = None,
        time: float = 0.0,
        hold: bool = False,
        parameter_vector: np.ndarray | None = None,
    ) -> WaypointsResult:
        """Solve for x_{κ:K} from the measured configuration.

        Args:
            phase: κ (1-based), the first waypoint still to reach.
            q: measured robot configuration, the fixed x_{κ−1} robot part.
            parameters: measured parameters by name.
            home: home pose (default: the problem's).
            dofs_start: manipulation dofs of x_{κ−1} (default: the stored waypoint
                κ−1, or the dofs' initial values for κ = 1).
            time: the caller's clock [s], recorded with a background submission.
            hold: hold the waypoints' null-space part (w_hold instead of w_q, see the
                module docstring); ignored without a feasible solution to hold.
            parameter_vector: ``parameters`` as ``problem.parameter_vector`` packed them,
                when the caller has (the cycle, whose measurement gate checked them):
                they are not checked and packed again.

        Raises:
            InvalidInputError: wrong shapes, NaN/inf or unknown names, before any solve.
        """
        problem = self.problem
        phase = problem.check_phase(phase)
        q = problem.check_configuration(q, "measured q")
        if parameter_vector is None:
            parameter_vector = problem.parameter_vector(parameters)
        home = problem.home if home is None else problem.check_configuration(home, "home")
        rows = slice(phase - 1, None)
        adopted = self._adopt_background(phase)
        reseeded = self._failures >= self.options.reseed_after
        if self._cold:
            self._dofs[:] = problem.guess_dofs(parameter_vector)
            self._cold = False
        elif reseeded:
            # Only the waypoints still ahead: a passed waypoint's dofs are x_{κ−1}'s,
            # the state (a grasp held since then), not a guess to restart from.
            self._dofs[rows] = problem.guess_dofs(parameter_vector)
        if reseeded:
            self._q[rows] = home
            self._failures = 0
        if dofs_start is None:
            dofs_start = self._dofs[phase - 2] if phase > 1 else self._dofs[0]
        else:
            dofs_start = problem.dof_vector(dofs_start)
        nlp = self.nlp(phase)
        arguments = (q, dofs_start, home, parameter_vector)
        cold_solver = self.options.cold_solver
        inline = self.worker is None
        starting = reseeded or not self._feasible  # no feasible solution to start from
        guess = (self._q[rows].copy(), self._dofs[rows].copy())
        use_cold = inline and cold_solver is not None and starting
        options = cold_solver if use_cold else self.options.solver
        warm = self._warm_multipliers and not use_cold and adopted is None
        budget = self.budgets.call_s(options)
        hold = hold and not starting
        result = nlp.solve(
            *guess, *arguments, warm, options, cold=starting, time_budget_s=budget, hold=hold
        )
        iterations, solve_ms = result.iterations, result.solve_ms
        verdict = self._verdict(nlp, result)
        if not verdict[0] and cold_solver is not None and not use_cold:
            if inline:
                use_cold = True
                result = nlp.solve(*guess, *arguments, False, cold_solver, cold=True)
                iterations, solve_ms = iterations + result.iterations, solve_ms + result.solve_ms
                verdict = self._verdict(nlp, result)
            else:
                self._submit(nlp, guess, arguments, starting, time)
        feasible, max_eq, max_ineq, worst, worst_value, finite = verdict
        solved_q, solved_dofs = nlp.unpack(np.asarray(result.x, dtype=float))
        if finite:
            self._q[rows], self._dofs[rows] = solved_q, solved_dofs
        # IPOPT multipliers upset qrqp, and so do those of a solve that stopped short
        # after a failed QP: a qrqp QP cycling on a degenerate active set (enforce a
        # row, drop it for regularity, ...) returns multipliers that start the next
        # cycle's QP on the same cycle, and the warm solve stalled at the same point.
        stalled = result.failed_qps > 0 and result.status is not SolverStatus.SOLVED
        self._warm_multipliers = feasible and not use_cold and not stalled
        outcome = WaypointsResult(
            phase,
            solved_q,
            solved_dofs,
            feasible,
            max_eq,
            max_ineq,
            worst,
            worst_value,
            result.status,
            iterations,
            solve_ms,
            reseeded=reseeded,
            cold=use_cold,
            solved_q=solved_q,
            solved_dofs=solved_dofs,
            adopted=adopted is not None,
            background=not inline and self.worker.pending(self.KEY),
            held=hold,
        )
        if feasible:
            self._failures = 0
            self._feasible[phase] = outcome
            return outcome
        self._failures += 1
        last = self._feasible.get(phase)
        if last is None:
            return outcome
        return dataclasses.replace(outcome, q=last.q, dofs=last.dofs, fallback=True)

    def _submit(self, nlp: WaypointsNlp, guess, arguments, cold: bool, time: float) -> None:
        """Queue the cold solver's solve from this guess on the worker (one at a time)."""
        cold_solver = self.options.cold_solver
        guess = tuple(np.array(item) for item in guess)
        arguments = tuple(np.array(item) for item in arguments)

        def job() -> NlpResult:
            return nlp.solve(*guess, *arguments, False, cold_solver, cold=True, owner="background")

        self.worker.submit(self.KEY, job, nlp.phase, time)

    def _adopt_background(self, phase: int):
        """A finished background solve becomes the warm start of the waypoints it solved
        (the tail of them after a progression, the later ones after a backtrack)."""
        if self.worker is None:
            return None
        finished = self.worker.take(self.KEY)
        if finished is None or finished.error is not None or finished.result is None:
            return None
        x = np.asarray(finished.result.x, dtype=float)
        if not np.all(np.isfinite(x)):
            return None
        solved_phase = finished.tag
        q, dofs = self.nlp(solved_phase).unpack(x)
        first = max(phase, solved_phase)
        self._q[first - 1 :] = q[first - solved_phase :]
        self._dofs[first - 1 :] = dofs[first - solved_phase :]
        return finished

    def _verdict(self, nlp: WaypointsNlp, result: NlpResult):
        """(feasible, max_eq, max_ineq, worst label or None, worst value, whether x is
        finite)."""
        max_eq, max_ineq, worst, worst_value = nlp.violations(result)
        tolerance = self.options.feasibility_tolerance
        finite = bool(np.isfinite(result.x).all())
        feasible = finite and max(max_eq, max_ineq) <= tolerance
        if not finite:
            worst, worst_value = "solver returned NaN", math.inf
        elif worst_value <= tolerance:
            worst = None
        return feasible, max_eq, max_ineq, worst, worst_value, finite
