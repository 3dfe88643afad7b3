r"""The short receding-horizon path (paper eq. ShortPathP), compiled and warm-started.

Over the horizon :math:`[0, H]` in :math:`N = H/\Delta` steps, solve for the robot
configurations :math:`q_{1:N}` at :math:`t_i = i\Delta`:

.. math::

    \min_{q_{1:N}} \Delta \sum_{i=0}^{N-1} \alpha \|a_i - a^*_i\|^2
        + \Delta \sum_{i=1}^{N} \|q_i - \xi^*(t_i)\|^2 + w_h \|q_i - q_\text{home}\|^2
    \quad\text{s.t.}\quad \bar\phi_{k(t_i)}(q_i, v_i) \le 0,\; q_i \in [q_l, q_u],

with :math:`q_0 = x`, backward velocities :math:`v_i = (q_i - q_{i-1})/\Delta`, and
accelerations :math:`a_i = (q_{i+1} - 2 q_i + q_{i-1})/\Delta^2` where the virtual
:math:`q_{-1} = x - \Delta \dot x` imposes :math:`\dot\xi(0) = \dot x`. :math:`k(t_i)` is
the phase active at :math:`t_i` (the horizon may cross waypoints): rows of every phase
are transcribed at every step and only the active phase's rows get finite bounds.

By default :math:`a^*_i` are the same finite differences of the reference, so that
without active running constraints the optimum reproduces :math:`\xi^*` (up to the
small home term); ``reference_acceleration=False`` gives the paper's plain
:math:`\alpha\|a_i\|^2`. The manipulation dofs of the active phase's waypoint are
parameters of each step.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import numpy.typing as npt

from secmpc_casadi.budgets import BudgetedSolver, TimeBudgets
from secmpc_casadi.constraints import Scope
from secmpc_casadi.exceptions import InvalidOptionError
from secmpc_casadi.nlp import (
    GeneratedFunction,
    NlpFamily,
    NlpInputs,
    NlpResult,
    NlpSolver,
    SolverStatus,
    parallel_builds,
    register_build,
)
from secmpc_casadi.numeric import NumericFunction
from secmpc_casadi.options import NlpSolverOptions, SolverBackend, check_positive_or_none
from secmpc_casadi.problem import EVERY_PHASE, RowLabel, SequenceProblem, row_violations
from secmpc_casadi.row_screen import PhaseRows, RowScreen
from secmpc_casadi.splines import CubicSpline
from secmpc_casadi.symbols import Role
from secmpc_casadi.vector_layout import VectorLayout, stack


def _default_solver() -> NlpSolverOptions:
    return NlpSolverOptions(
        max_iterations=6, tolerance=1e-8, qp_max_iterations=30, objective_hessian=True
    )


def _default_retry_solver() -> NlpSolverOptions:
    return NlpSolverOptions(backend=SolverBackend.IPOPT, max_iterations=30, tolerance=1e-8)


@dataclass(frozen=True)
class ShortPathOptions:
    """Options of the short-path problem.

    Attributes:
        horizon_s: H, horizon length [s].
        step_s: Δ, time step [s]; H must be a whole number of steps.
        acceleration_weight: α [s⁴] (accelerations against unit tracking weight).
        home_weight: w_h, home-pose regularization weight.
        reference_acceleration: penalize accelerations relative to the reference's, so
            the unconstrained optimum is ξ* itself (see the module docstring).
        solver: backend and caps of the warm-started solve (SQP with the objective's
            Hessian by default: the cost is least squares and the running constraints'
            curvature made ``qrqp`` stall on indefinite QPs; 35% faster per cycle).
        retry_solver: backend of the retry after a failed solve (``None``: no retry).
        warm_multipliers: start each solve from the last solve's multipliers (the rows
            inactive now at zero); ``False`` starts from zero multipliers.
        max_acceleration: hard bounds |a_ij| ≤ ā_j on the path's
            accelerations (the virtual start's included), one number for every dof or
            one per dof (``inf``: none) [rad/s² or m/s²], as rows of every phase
            (±a_ij − ā_j) Δ² ≤ 0 (the offset one step of
            excess acceleration makes [m or rad]). ``None``: no bound (the default; the
            arm tasks are bounded by their reference). A vehicle whose controller
            follows the commanded acceleration needs them: a path pulled back to a
            jittering reference asked 30–180 m/s² of the quadrotor and flipped it.
        reference_guess: start the solve from ξ* at the steps, instead of the previous
            path, whenever ξ* keeps every active row (and the bounds): the optimum is
            then ξ* or near it. After a progression or a moved waypoint the previous path
            heads elsewhere, and from it the capped SQP stopped 0.1 m off ξ* with
            30–50 m/s² of feed-forward on the quadrotor.
        cull_margin: drop from the first attempt the inequality rows that the last path
            satisfied, row for row, by more than this margin [constraint units, m for
            distances] (far collision pairs); they are still checked on the result, and
            a result that breaks one is solved again with every row. ``None``: no
            culling.
        screened_rows: S, solve first with only the S rows of each step, among the
            problem's inequality rows of every phase (the collision pairs), that are
            closest to violation at the initial guess (see :class:`RowScreen`); the
            result is checked on every row and solved again with all of them when it
            breaks one. The same solve keeps, of the rows of each phase, only those of
            the phase active at each step (the others are free). ``None``: every row in
            every solve.
        acceptable_violation: largest constraint violation [constraint units, m] of a
            usable path: the best iterate of the capped SQP within it is tracked rather
            than paying for the retry. The caps (6 SQP iterations of at most 30 QP
            iterations, retry 30) bound a cycle when an obstacle appears; tasks that need
            sharper paths (the quadrotor's gates) raise them.
    """

    horizon_s: float = 1.0
    step_s: float = 0.1
    acceleration_weight: float = 1e-2
    home_weight: float = 1e-4
    reference_acceleration: bool = True
    solver: NlpSolverOptions = field(default_factory=_default_solver)
    retry_solver: NlpSolverOptions | None = field(default_factory=_default_retry_solver)
    acceptable_violation: float = 1e-3
    warm_multipliers: bool = True
    cull_margin: float | None = None
    max_acceleration: float | tuple[float, ...] | None = None
    reference_guess: bool = True
    screened_rows: int | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.step_s) and self.step_s > 0):
            raise InvalidOptionError(f"step_s must be positive [s], got {self.step_s!r}")
        if not (math.isfinite(self.horizon_s) and self.horizon_s >= self.step_s):
            raise InvalidOptionError(
                f"horizon_s must be ≥ step_s={self.step_s} [s], got {self.horizon_s!r}"
            )
        steps = self.horizon_s / self.step_s
        if abs(steps - round(steps)) > 1e-9:
            raise InvalidOptionError(
                f"horizon_s={self.horizon_s} must be a multiple of step_s={self.step_s}"
            )
        check_positive_or_none("cull_margin", self.cull_margin)
        if self.screened_rows is not None and not (
            isinstance(self.screened_rows, int)
            and not isinstance(self.screened_rows, bool)
            and self.screened_rows >= 1
        ):
            raise InvalidOptionError(
                f"screened_rows must be a positive int or None, got {self.screened_rows!r}"
            )
        if self.max_acceleration is not None:
            bounds = np.atleast_1d(np.asarray(self.max_acceleration, dtype=float))
            if (
                bounds.ndim != 1
                or bounds.size == 0
                or np.any(np.isnan(bounds))
                or np.any(bounds <= 0)
            ):
                raise InvalidOptionError(
                    "max_acceleration must be a positive number or one per dof (inf: none), "
                    f"got {self.max_acceleration!r}"
                )
        for name in ("acceleration_weight", "home_weight"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InvalidOptionError(f"{name} must be finite and ≥ 0, got {value!r}")

    @property
    def num_steps(self) -> int:
        """N = H / Δ."""
        return round(self.horizon_s / self.step_s)


@dataclass(frozen=True)
class ShortPathResult:
    """A time-stamped reference for the low-level controller.

    Attributes:
        times: absolute times t_0..t_N [s] (t_0 the cycle's time).
        positions: q_0..q_N, shape (N + 1, nq) (q_0 the start state).
        velocities: central-difference velocities, v_0 the start velocity, (N + 1, nq).
        phases: phase k(t_i) of each step 1..N.
        status: solver status (``None`` for a hold path).
        iterations: solver iterations (all attempts).
        solve_ms: solver time (all attempts) [ms].
        max_violation: largest violation of the active running constraints and bounds
            (a path counts as usable up to ``acceptable_violation``).
        worst_constraint: label of the worst row, or ``None``.
        fallback: the path is the previous valid one shifted in time, or a hold path.
        hold: no valid path existed: hold the start position.
        reference: ξ* of the cycle (``None`` for a hold path).
        deviation: cubic Hermite spline of the deviations q_i − ξ*(t_i) (zero at t_0).

    Between the steps, :meth:`position` and :meth:`velocity` return ξ*(t) plus the
    interpolated deviation: with no active running constraints the robot then follows ξ*
    exactly, which keeps consecutive cycles consistent even for motions much shorter
    than the 0.1 s steps (near a waypoint).
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    phases: np.ndarray
    status: SolverStatus | None
    iterations: int
    solve_ms: float
    max_violation: float
    worst_constraint: str | None
    fallback: bool = False
    hold: bool = False
    reference: CubicSpline | None = None
    deviation: CubicSpline | None = None

    def position(self, t: npt.ArrayLike) -> np.ndarray:
        """Commanded position at absolute time(s) t (held after the horizon)."""
        if self.reference is None or self.deviation is None:
            return self.spline().position(t)
        return self.reference.position(t) + self.deviation.position(t)

    def velocity(self, t: npt.ArrayLike) -> np.ndarray:
        """Commanded velocity at absolute time(s) t (zero after the horizon)."""
        if self.reference is None or self.deviation is None:
            return self.spline().velocity(t)
        t_array = np.asarray(t, dtype=float)
        inside = (t_array >= self.times[0]) & (t_array <= self.times[-1])
        value = self.reference.velocity(t) + self.deviation.velocity(t)
        return np.where(inside[..., None] if value.ndim > 1 else inside, value, 0.0)

    def state(self, t: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """(:meth:`position`, :meth:`velocity`) at t, each spline's pieces looked up once
        (the reference filter asks for both every cycle)."""
        if self.reference is None or self.deviation is None:
            return self.spline().state(t)
        reference_position, reference_velocity = self.reference.state(t)
        deviation_position, deviation_velocity = self.deviation.state(t)
        velocity = reference_velocity + deviation_velocity
        # Zero outside the horizon, as velocity(t)'s np.where, in place (the reference
        # filter's one time without an array set-up).
        if isinstance(t, float):
            if not self.times[0] <= t <= self.times[-1]:
                velocity[:] = 0.0
        else:
            t_array = np.asarray(t, dtype=float)
            velocity[~((t_array >= self.times[0]) & (t_array <= self.times[-1]))] = 0.0
        return reference_position + deviation_position, velocity

    def acceleration(self, t: npt.ArrayLike) -> np.ndarray:
        """Commanded acceleration (feed-forward for a tracking controller)."""
        if self.reference is None or self.deviation is None:
            return self.spline().evaluate(t, 2)
        return self.reference.evaluate(t, 2) + self.deviation.evaluate(t, 2)

    def spline(self) -> CubicSpline:
        """Cubic Hermite interpolation through the step knots (for export)."""
        return CubicSpline(self.times, self.positions, self.velocities)


def step_phases(
    time: float, step_times: np.ndarray, knot_times: np.ndarray, phase: int, num_phases: int
) -> np.ndarray:
    """The phase k(t_i) active at each step ``time + step_times``: ``phase`` until the
    reference passes its next knot (``knot_times``: the spline's end times of x_κ, x_{κ+1},
    ...; those already passed are ignored), one more after each, at most K."""
    times = time + np.asarray(step_times, dtype=float)
    knots = np.asarray(knot_times, dtype=float)
    upcoming = knots[knots >= time]  # a kept ξ* (cutoff) still has passed knots
    passed = np.searchsorted(upcoming, times, side="left")
    return np.minimum(min(phase, num_phases) + passed, num_phases).astype(int, copy=False)


#: statuses of a solve that stopped before convergence and returned its best iterate
_STOPPED_EARLY = (
    SolverStatus.ITERATION_LIMIT,
    SolverStatus.TIME_LIMIT,
    SolverStatus.STEP_TOO_SMALL,
)


class ShortPathSolver(BudgetedSolver):
    """The short-path NLP of a problem, built once for all phases.

    Args:
        problem: the task (its running constraints with scopes BOTH and SHORT_PATH).
        options: horizon, weights and solver settings.
        build_solver: build (and compile) ``options.solver`` now; ``False`` leaves that
            to the first solve, e.g. for an inspection or a C export.
    """

    def __init__(
        self,
        problem: SequenceProblem,
        options: ShortPathOptions | None = None,
        *,
        build_solver: bool = True,
    ):
        self.problem = problem
        self.options = options or ShortPathOptions()
        options = self.options
        nq, ndof, N, dt = problem.nq, problem.ndof, options.num_steps, options.step_s
        q = ca.MX.sym("q", nq, N)
        q_start = ca.MX.sym("q_start", nq)
        v_start = ca.MX.sym("v_start", nq)
        reference = ca.MX.sym("reference", nq, N)
        home = ca.MX.sym("home", nq)
        dofs = ca.MX.sym("dofs", ndof, N)
        parameters = ca.MX.sym("parameters", problem.nparam)

        virtual = q_start - dt * v_start
        path = ca.horzcat(virtual, q_start, q)
        acceleration = (path[:, 2:] - 2 * path[:, 1:-1] + path[:, :-2]) / dt**2
        cost = 0
        if options.reference_acceleration:
            reference_path = ca.horzcat(virtual, q_start, reference)
            acceleration = (
                acceleration
                - (reference_path[:, 2:] - 2 * reference_path[:, 1:-1] + reference_path[:, :-2])
                / dt**2
            )
        cost += dt * options.acceleration_weight * ca.sumsqr(acceleration)
        cost += dt * ca.sumsqr(q - reference)
        cost += dt * options.home_weight * ca.sumsqr(q - ca.repmat(home, 1, N))
        velocity = (q - ca.horzcat(q_start, q[:, :-1])) / dt

        blocks, labels, row_phase, row_step = [], [], [], []
        common_rows, common_start = None, 0
        phase_indices, phase_of_column = [], []  # the phase rows of each step (row screen)
        for k in range(1, problem.num_phases + 1):
            block_labels = problem.row_labels(k, Role.RUNNING_SHORT_PATH)
            if not block_labels:
                continue
            start, count = sum(block.numel() for block in blocks), len(block_labels)
            phase_indices.append(start + count * np.arange(N)[:, None] + np.arange(count))
            phase_of_column.extend([k] * count)
            function = problem.running_function(k, Scope.SHORT_PATH).map(N)
            rows = function(q, velocity, dofs, ca.repmat(parameters, 1, N))  # (r_k, N)
            blocks.append(ca.vec(rows * ca.DM([label.scale for label in block_labels])))
            # vec() is column-major: the r_k rows of step 0, then of step 1, ...
            labels.extend(block_labels * N)
            row_phase.extend([k] * (len(block_labels) * N))
            row_step.extend(np.repeat(np.arange(N), len(block_labels)))
        common_labels = problem.row_labels(0, Role.COMMON_SHORT_PATH)
        if common_labels:  # every phase: transcribed once per step, always active
            function = problem.common_running_function().map(N)
            rows = function(q, velocity, dofs, ca.repmat(parameters, 1, N))
            common_rows = rows * ca.DM([label.scale for label in common_labels])
            common_start = sum(block.numel() for block in blocks)
            blocks.append(ca.vec(common_rows))
            labels.extend(common_labels * N)
            row_phase.extend([0] * (len(common_labels) * N))
            row_step.extend(np.repeat(np.arange(N), len(common_labels)))
        limits = self._acceleration_limits(problem.nq)
        if limits is not None:  # every phase: ±a_ij − ā_j ≤ 0 on the limited dofs
            limited = np.flatnonzero(np.isfinite(limits))
            absolute = (path[:, 2:] - 2 * path[:, 1:-1] + path[:, :-2]) / dt**2
            bound = ca.repmat(ca.DM(limits[limited]), 1, N)
            chosen = absolute[limited.tolist(), :]
            rows = ca.vertcat(chosen - bound, -chosen - bound) * dt**2  # (2 m, N)
            blocks.append(ca.vec(rows))
            label = RowLabel(0, EVERY_PHASE, Role.COMMON_SHORT_PATH, "max_acceleration", False, 1.0)
            labels.extend([label] * (2 * limited.size * N))
            row_phase.extend([0] * (2 * limited.size * N))
            row_step.extend(np.repeat(np.arange(N), 2 * limited.size))
        self._row_phase = np.array(row_phase, dtype=int)
        self._row_step = np.array(row_step, dtype=int)
        scales = [label.scale for label in labels]
        self._labels: tuple[RowLabel, ...] = tuple(labels)
        self._scales = np.array(scales)
        self._equality = np.array([label.equality for label in labels], dtype=bool)
        #: lbg of every row where it is active (0 for an equality, −inf for an inequality)
        self._active_lower = np.where(self._equality, 0.0, -np.inf)
        g = ca.vertcat(*blocks) if blocks else ca.MX(0, 1)
        z, self._decision_layout = stack(
            [("q", q, "q_i, robot configuration at t_i = iΔ, one row per step i = 1..N", (N, nq))]
        )
        p, self._parameter_layout = stack(
            [
                ("q_start", q_start, "q_0 = x, the (filtered) start configuration"),
                ("v_start", v_start, "ẋ, the start velocity (virtual q_{−1} = x − Δ ẋ)"),
                (
                    "reference",
                    reference,
                    "ξ*(t_i), the timing spline, one row per step",
                    (N, nq),
                ),
                ("home", home, "q_home of the home term w_h ‖q_i − q_home‖²"),
                (
                    "dofs",
                    dofs,
                    "manipulation dofs of the waypoint of the phase active at each step, "
                    "one row per step",
                    (N, ndof),
                ),
                ("parameters", parameters, "the task's measured parameters, packed"),
            ]
        )
        self.lbx = np.tile(problem.q_lower, N)
        self.ubx = np.tile(problem.q_upper, N)
        self.name = f"{problem.name}_short_path_{N}"
        self._family = NlpFamily(self.name, z, p, cost, g)
        self.screen: RowScreen | None = None
        if options.screened_rows is not None:
            phase_rows = None
            if phase_indices:
                phase_rows = PhaseRows(np.hstack(phase_indices), np.array(phase_of_column))
            self.screen = RowScreen.build(
                self.name,
                z,
                p,
                cost,
                g,
                common_rows,
                common_start,
                common_labels,
                options.screened_rows,
                phase_rows,
            )
        #: g(z, p) and the cost, evaluated two or three times per solve (the guess, the
        #: row screen's choice, the screened result's full rows)
        rows = ca.Function(f"{self.name}_rows", [z, p], [g, cost])
        self._rows = NumericFunction(rows.expand())  # the virtual machine runs SX faster
        self._last_evaluation: tuple | None = None  # (z, p, g, cost) of _evaluate
        # With generated solvers, the rows are compiled too (4× faster than CasADi's
        # virtual machine); until then they run in the machine. The library is generated
        # from the MX graph, whose map over the steps holds one copy of a step's rows:
        # expanded, pick-and-place's was 180 kB of machine code, and a call after the
        # solvers had run took 30 µs instead of 25 µs.
        self._rows_library: GeneratedFunction | None = None
        if options.solver.backend is SolverBackend.SQP_GENERATED:
            self._rows_library = GeneratedFunction(
                rows, self._rows.use_library, options.solver.optimization
            )
        self._rows_registered = False
        if build_solver:
            self.solver(options.solver)
            if self.screen is not None:
                self.screen.family.solver(options.solver)
            self._register_rows()
        self._lam_x = np.zeros(z.numel())
        self._lam_g = np.zeros(g.numel())
        self._previous: ShortPathResult | None = None
        self._last_rows: np.ndarray | None = None  # unscaled rows of the last path
        #: whether its solves keep their time budgets, on whose clock (the cycle's own)
        self.budgets = TimeBudgets()
        #: the duration of one iteration of each kind of attempt when it last ran [ms]
        #: (see :meth:`_no_room_for`)
        self._iteration_ms: dict[tuple, float] = {}
        #: how long a fallback's hold brakes (see :meth:`hold`; the cycle sets its own)
        self.brake_s: float | None = None

    def _acceleration_limits(self, nq: int) -> np.ndarray | None:
        """ā per dof (inf: none), or ``None`` without any bound."""
        if self.options.max_acceleration is None:
            return None
        limits = np.atleast_1d(np.asarray(self.options.max_acceleration, dtype=float))
        if limits.size == 1:
            limits = np.full(nq, limits[0])
        if limits.size != nq:
            raise InvalidOptionError(
                f"max_acceleration has {limits.size} entries; the problem has {nq} dofs"
            )
        return None if not np.isfinite(limits).any() else limits

    def solver(self, options: NlpSolverOptions) -> NlpSolver:
        """The NLP solver for ``options``, built (and compiled) on first use."""
        return self._family.solver(options)

    def prepare(self) -> None:
        """Build (and compile) the solver, the retry solver and the compiled rows now,
        in parallel."""
        with parallel_builds():
            self.solver(self.options.solver)
            if self.screen is not None:
                self.screen.family.solver(self.options.solver)
            if self.options.retry_solver is not None:
                self.solver(self.options.retry_solver)
            self._register_rows()

    def _register_rows(self) -> None:
        """Build the compiled rows with the solvers (once)."""
        if self._rows_library is not None and not self._rows_registered:
            self._rows_registered = True
            register_build(self._rows_library)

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
    def labels(self) -> tuple[RowLabel, ...]:
        """Label of each row of g."""
        return self._labels

    @property
    def row_phases(self) -> np.ndarray:
        """Phase of each row of g (0: the problem's rows of every phase, always active)."""
        return self._row_phase.copy()

    @property
    def row_steps(self) -> np.ndarray:
        """Step (0-based, the row constrains q_{i+1}) of each row of g."""
        return self._row_step.copy()

    @property
    def row_scales(self) -> np.ndarray:
        """Scale of each row of g (g holds scale × φ)."""
        return self._scales.copy()

    def constraint_bounds(self, phases: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(lbg, ubg, active)`` for the phases k(t_i) of the steps: the rows of the
        active phase (and of every phase) get ``φ ≤ 0`` (``= 0`` for equalities), the
        others are free (±inf)."""
        phases = np.asarray(phases, dtype=int)
        active = (phases[self._row_step] == self._row_phase) | (self._row_phase == 0)
        lbg = np.where(active, self._active_lower, -np.inf)
        ubg = np.where(active, 0.0, np.inf)
        return lbg, ubg, active

    def solver_inputs(
        self,
        time: float,
        q: np.ndarray,
        v: np.ndarray,
        reference: CubicSpline,
        phases: np.ndarray,
        dofs: np.ndarray,
        parameters: np.ndarray,
        home: np.ndarray | None = None,
        *,
        warm: bool = True,
    ) -> NlpInputs:
        """What :meth:`solve` passes the first solver (arguments as there): the guess is
        the previous path at the step times (the reference beyond it or without one),
        clipped to the bounds; ``warm`` passes the last multipliers, zero for the rows
        inactive now."""
        inputs, _, _ = self._inputs(time, q, v, reference, phases, dofs, parameters, home, warm)
        return inputs

    def _inputs(
        self, time, q, v, reference: CubicSpline, phases, dofs, parameters, home, warm: bool
    ) -> tuple[NlpInputs, np.ndarray, np.ndarray]:
        """:meth:`solver_inputs`, with what :meth:`solve` reuses from them: which rows are
        active, and (t_0..t_N, ξ*, ξ̇* there, shape (N + 1, nq) each)."""
        home = self.problem.home if home is None else home
        N, dt = self.options.num_steps, self.options.step_s
        # t_0..t_N; t_1..t_N equal time + step_times exactly (the same products). The
        # velocities are those of the result (see :meth:`_result`).
        knot_times = time + dt * np.arange(N + 1)
        reference_at_knots = (knot_times, *reference.state(knot_times))
        reference_q = reference_at_knots[1][1:]  # (N, nq)
        p = self._parameter_layout.pack(
            {
                "q_start": q,
                "v_start": v,
                "reference": reference_q,
                "home": home,
                "dofs": dofs,
                "parameters": parameters,
            }
        )
        lbg, ubg, active = self.constraint_bounds(phases)
        guess = reference_q
        # ξ* is the guess whenever it keeps the rows: the previous path is needed only when
        # it does not (and there is one).
        if not self._starts_at_reference() and not self._keeps_rows(reference_q, p, lbg, ubg):
            guess = self._warm_guess(time + self.step_times, reference_q)
        z0 = guess.ravel().clip(self.lbx, self.ubx)
        # Rows whose phase is not active at their step are free: their multipliers must
        # start at zero, or the QP of the first iteration is built on stale activity.
        lam_x = self._lam_x.copy() if warm else np.zeros(self.lbx.size)
        lam_g = np.where(active, self._lam_g, 0.0) if warm else np.zeros(lbg.size)
        inputs = NlpInputs(z0, p, self.lbx, self.ubx, lbg, ubg, lam_x, lam_g)
        return inputs, active, reference_at_knots

    def _evaluate(self, z: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, float]:
        """g(z, p), the scaled rows, and the cost at the decision vector ``z`` (the last
        evaluation is remembered: the guess check and the row screen ask for the same)."""
        last = self._last_evaluation
        # p by identity: one solve packs one parameter vector and never writes to it (the
        # entry keeps it alive, so no later array can take its id).
        if last is not None and last[1] is p and np.array_equal(last[0], z):
            return last[2].copy(), last[3]
        g, cost = self._rows(z, p)
        self._last_evaluation = (np.array(z, dtype=float), p, g.copy(), float(cost[0]))
        return g, float(cost[0])

    def _excess(self, g: np.ndarray, lbg, ubg) -> float:
        """The largest violation of an active row among the scaled rows ``g``
        [constraint units] (0 if none; inf if a row is not finite)."""
        if not len(g):
            return 0.0
        if not np.isfinite(g).all():
            return math.inf
        return max(float((np.maximum(g - ubg, lbg - g) / self._scales).max()), 0.0)

    def _within_bounds(self, z: np.ndarray) -> bool:
        return not ((z < self.lbx).any() or (z > self.ubx).any())

    def _keeps_rows(self, positions: np.ndarray, p: np.ndarray, lbg, ubg) -> bool:
        """Whether ``positions`` (N, nq) keep the bounds and every active row
        (``reference_guess``; always ``False`` when that option is off)."""
        if not self.options.reference_guess:
            return False
        z = positions.ravel()
        if not self._within_bounds(z):
            return False
        if not len(lbg):
            return True
        g, _ = self._evaluate(z, p)
        return bool(np.isfinite(g).all() and (g <= ubg).all() and (g >= lbg - 1e-9).all())

    def _no_worse_than_guess(self, result: NlpResult, z0, p, lbg, ubg) -> NlpResult:
        """A solve stopped early (cap, budget, small step) returns its best iterate;
        when the initial guess keeps every row within the acceptable violation at a
        lower cost, the guess is the better path (``reference_guess``: the capped SQP
        near the quadrotor's gates returned feasible paths 0.1 m off ξ* asking
        60–90 m/s², where the guess cost less)."""
        if not self.options.reference_guess or result.status not in _STOPPED_EARLY:
            return result
        if not self._within_bounds(z0):
            return result
        g, cost = self._evaluate(z0, p)
        if self._excess(g, lbg, ubg) > self.options.acceptable_violation:
            return result
        if cost >= float(result.f):
            return result
        return dataclasses.replace(result, x=np.asarray(z0, dtype=float).copy(), f=cost, g=g)

    def culled_rows(self, active: np.ndarray) -> np.ndarray:
        """The active inequality rows the first attempt drops (``cull_margin``): those the
        last path satisfied by more than the margin (none without a last path)."""
        margin = self.options.cull_margin
        if margin is None or self._last_rows is None:
            return np.zeros(active.shape, dtype=bool)
        return active & ~self._equality & (self._last_rows < -margin)

    def reset(self) -> None:
        """Forget the previous path (the next solve starts from the reference)."""
        self._previous = None
        self._last_rows = None
        self._lam_x[:] = 0
        self._lam_g[:] = 0

    @property
    def previous(self) -> ShortPathResult | None:
        """The last valid path (``None`` before the first, or after :meth:`reset`)."""
        return self._previous

    @property
    def step_times(self) -> np.ndarray:
        """t_1..t_N relative to the cycle's time [s]."""
        return self.options.step_s * np.arange(1, self.options.num_steps + 1)

    def solve(
        self,
        time: float,
        q: np.ndarray,
        v: np.ndarray,
        reference: CubicSpline,
        phases: np.ndarray,
        dofs: np.ndarray,
        parameters: np.ndarray,
        home: np.ndarray | None = None,
    ) -> ShortPathResult:
        """Solve from the (filtered) start state (q, v) at absolute time ``time``.

        Args:
            time: cycle time t_0 [s].
            q, v: start state (nq,) each, already validated.
            reference: ξ*, evaluated at ``time + step_times`` (held after its end).
            phases: active phase k(t_i) of each step, (N,) ints in 1..K.
            dofs: manipulation dofs of each step's phase, (N, ndof).
            parameters: packed measured parameters (``problem.parameter_vector``).
            home: home pose (default: the problem's).

        Returns the solved path when it keeps the active rows within
        ``acceptable_violation``; otherwise a fallback: the previous path re-sampled
        (``fallback``), or, where that path breaks the rows now (an obstacle appeared
        on it) by more than a hold braking from (q, v) would, or there is none, that
        hold (``hold``).
        """
        inputs, active, reference_at_knots = self._inputs(
            time, q, v, reference, phases, dofs, parameters, home, True
        )
        z0, p, lbx, ubx, lbg, ubg, lam_x, lam_g = inputs.values()
        first = (self.options.solver, self.options.warm_multipliers)
        attempts = [(*first, ubg, False)]
        culling = self.options.cull_margin is not None
        culled = self.culled_rows(active) if culling else None
        if culling and culled.any():
            attempts = [(*first, np.where(culled, np.inf, ubg), False), (*first, ubg, False)]
        if self.screen is not None:
            attempts.insert(0, (*first, ubg, True))
        if self.options.retry_solver is not None:
            attempts.append((self.options.retry_solver, False, ubg, False))
        iterations, solve_ms = 0, 0.0
        for number, (options, warm, upper, screened) in enumerate(attempts):
            kind = (screened, upper is ubg, options is first[0])
            if number and self._no_room_for(kind, options, solve_ms):
                continue
            arguments = (
                z0,
                p,
                lbx,
                ubx,
                lbg,
                upper,
                lam_x if warm else None,
                lam_g if warm else None,
            )
            keywords = {
                # Iterates feasible within the acceptable violation compare by cost.
                "best_tolerance": self.options.acceptable_violation,
                "time_budget_s": self._budget(options, solve_ms),
            }
            if screened:
                solver = self.screen.family.solver(options)
                rows = lambda z: self._evaluate(z, p)[0]  # noqa: E731 (z ↦ g(z, p))
                result = self.screen.solve(
                    solver, rows, self._scales, phases, *arguments, **keywords
                )
            else:
                result = self.solver(options).solve(*arguments, **keywords)
            iterations += result.iterations
            solve_ms += result.solve_ms
            self._iteration_ms[kind] = result.solve_ms / max(result.iterations, 1)
            result = self._no_worse_than_guess(result, z0, p, lbg, ubg)
            violation, worst = self._violation(result, active, lbg, ubg)
            # A feasible iterate is usable whatever the SQP said about the dual: a stalled
            # step (STEP_TOO_SMALL) near the optimum is as good as it gets this cycle.
            usable = result.status is not SolverStatus.INFEASIBLE
            acceptable = self.options.acceptable_violation
            if usable and np.isfinite(result.x).all() and violation <= acceptable:
                if warm:
                    self._lam_x, self._lam_g = result.lam_x, result.lam_g
                else:
                    self._lam_x[:], self._lam_g[:] = 0, 0
                if culling:  # the rows the next cycle's culling compares with its margin
                    self._last_rows = np.asarray(result.g, dtype=float).ravel() / self._scales
                path = self._result(
                    time,
                    q,
                    v,
                    result,
                    phases,
                    iterations,
                    solve_ms,
                    reference,
                    reference_at_knots,
                    (violation, worst),
                )
                self._previous = path
                return path
        self._lam_x[:], self._lam_g[:] = 0, 0
        self._last_rows = None
        path = self._fallback(
            time, q, v, phases, result.status, iterations, solve_ms, violation, worst
        )
        kept = self._row_excess(path, p, lbg, ubg) if not path.hold else 0.0
        if kept > self.options.acceptable_violation:
            # The previous path runs through what the rows now forbid (an obstacle put
            # on it): brake to a hold instead, unless that breaks them more.
            brake = self.hold(time, q, v, self.brake_s)
            if self._row_excess(brake, p, lbg, ubg) < kept:
                return dataclasses.replace(
                    brake,
                    phases=phases.copy(),
                    status=result.status,
                    iterations=iterations,
                    solve_ms=solve_ms,
                    max_violation=violation,
                    worst_constraint=worst,
                )
        return path

    def _no_room_for(self, kind: tuple, options: NlpSolverOptions, spent_ms: float) -> bool:
        """Whether a later attempt of ``kind`` is skipped: with ``time_budgets``, when what
        the earlier attempts left of the budget is shorter than one iteration of that
        kind took when it last ran (its first iteration always runs). Pushing and
        pick-and-place with every intervention on a slow host (six runs, 213 cycles
        with a second attempt): the screened attempt spent the 4 ms budget, the full
        NLP then ran one iteration of 2.4–4.7 ms on what was left, and every one of
        those cycles fell back to the previous path all the same."""
        budget_s = self.budgets.total_s(options)
        if budget_s is None:
            return False
        last = self._iteration_ms.get(kind)
        return last is not None and last >= 1e3 * budget_s - spent_ms

    def _budget(self, options: NlpSolverOptions, spent_ms: float) -> float | None:
        """The time budget of the next attempt [s]: the options' (``None``; divided by
        :attr:`compute_scale`), less what the cycle's earlier attempts spent but at least
        a quarter of it; none (``inf``) without ``time_budgets``."""
        budget = self.budgets.total_s(options)
        if spent_ms <= 0 or budget is None:
            return self.budgets.call_s(options)
        return max(budget - spent_ms * 1e-3, 0.25 * budget)

    def _row_excess(self, path: ShortPathResult, p, lbg, ubg) -> float:
        """The largest violation of an active row by ``path`` at its knots (see
        :meth:`_excess`)."""
        if not len(lbg):
            return 0.0
        return self._excess(self._evaluate(path.positions[1:].ravel(), p)[0], lbg, ubg)

    def hold(
        self,
        time: float,
        q: np.ndarray,
        velocity: np.ndarray | None = None,
        brake_s: float | None = None,
    ) -> ShortPathResult:
        r"""A path that holds still from ``time`` on (no solve; nothing valid to track).

        From ``(q, velocity)`` it brakes at a constant rate to rest within ``brake_s``
        (default: one step Δ; rounded up to whole steps, T), along
        :math:`q + v t - v t^2 / (2T)`, and holds :math:`q + vT/2` (within the joint
        limits) from then on; without a velocity (or at rest) it holds ``q``."""
        N, dt = self.options.num_steps, self.options.step_s
        brake = dt if brake_s is None else max(float(brake_s), dt)
        brake = min(dt * math.ceil(brake / dt - 1e-9), dt * N)
        q = np.asarray(q, dtype=float)
        v = np.zeros_like(q) if velocity is None else np.asarray(velocity, dtype=float)
        if not np.all(np.isfinite(v)):
            v = np.zeros_like(q)
        stop = np.clip(q + 0.5 * brake * v, self.problem.q_lower, self.problem.q_upper)
        stop = np.where(np.isfinite(stop), stop, q)
        v = (stop - q) * 2.0 / brake  # v, unless a joint limit is that close
        offsets = np.minimum(dt * np.arange(N + 1), brake)[:, None]
        positions = q + v * offsets - v * offsets**2 / (2 * brake)
        velocities = v * (1.0 - offsets / brake)
        return ShortPathResult(
            time + dt * np.arange(N + 1),
            positions,
            velocities,
            np.ones(N, dtype=int),
            None,
            0,
            0.0,
            0.0,
            None,
            fallback=True,
            hold=True,
        )

    def _starts_at_reference(self) -> bool:
        """Whether the guess is ξ* whatever the rows say (no previous path to start
        from)."""
        return self._previous is None or self._previous.hold

    def _warm_guess(self, times: np.ndarray, reference_q: np.ndarray) -> np.ndarray:
        """The previous path at the step times (ξ* beyond its end, or without one)."""
        previous = self._previous
        if previous is None or previous.hold:
            return reference_q
        guess = previous.position(times)
        beyond = times > previous.times[-1]
        guess[beyond] = reference_q[beyond]
        return guess

    def _violation(self, result: NlpResult, active, lbg, ubg) -> tuple[float, str | None]:
        x = np.asarray(result.x, dtype=float)
        bound = np.maximum(np.maximum(self.lbx - x, x - self.ubx), 0.0)
        worst_bound = float(bound.max()) if bound.size else 0.0
        if not np.isfinite(x).all():
            return math.inf, "solver returned NaN"
        if not len(self._labels):
            return worst_bound, ("bounds (joint limits)" if worst_bound > 1e-4 else None)
        rows = np.asarray(result.g, dtype=float).ravel() / self._scales
        rows = np.where(active, rows, 0.0)  # inactive rows hold by definition
        _, _, worst, worst_value = row_violations(self._labels, rows, self._equality)
        if worst_bound > worst_value:
            worst, worst_value = "bounds (joint limits)", worst_bound
        return worst_value, (worst if worst_value > 1e-4 else None)

    def _result(
        self,
        time,
        q,
        v,
        result,
        phases,
        iterations,
        solve_ms,
        reference: CubicSpline,
        reference_at_knots: tuple[np.ndarray, np.ndarray, np.ndarray],
        violation: tuple[float, str | None] = (0.0, None),
    ) -> ShortPathResult:
        """The path of a solve (``reference_at_knots``: t_0..t_N, ξ* and ξ̇* there;
        ``violation``: its largest violation and the worst row)."""
        N, dt = self.options.num_steps, self.options.step_s
        positions = np.empty((N + 1, q.size))  # [q; x], filled rather than stacked
        positions[0] = q
        positions[1:] = np.asarray(result.x).reshape(N, -1)
        times, reference_position, reference_velocity = reference_at_knots
        offsets = positions - reference_position
        rates = np.empty_like(offsets)  # every row is set below
        # At t_0 the path is at the start state with its velocity. A ξ* planned from this
        # state starts there (zero offset and rate); a ξ* kept from an earlier cycle (the
        # cutoff) does not, and the offset carries the difference.
        rates[0] = v - reference_velocity[0]
        rates[1:-1] = (offsets[2:] - offsets[:-2]) / (2 * dt)
        rates[-1] = (offsets[-1] - offsets[-2]) / dt
        deviation = CubicSpline(times, offsets, rates)
        velocities = reference_velocity + rates
        velocities[0] = v
        return ShortPathResult(
            times,
            positions,
            velocities,
            phases.copy(),
            result.status,
            iterations,
            solve_ms,
            *violation,
            reference=reference,
            deviation=deviation,
        )

    def _fallback(
        self, time, q, v, phases, status, iterations, solve_ms, violation, worst
    ) -> ShortPathResult:
        """The previous valid path re-sampled from ``time``, or hold the position (see
        :meth:`solve`: a previous path that breaks the rows now brakes to a hold)."""
        N, dt = self.options.num_steps, self.options.step_s
        times = time + dt * np.arange(N + 1)
        previous = self._previous
        if previous is not None and not previous.hold and time < previous.times[-1]:
            return dataclasses.replace(
                previous,
                times=times,
                positions=previous.position(times),
                velocities=previous.velocity(times),
                phases=phases.copy(),
                status=status,
                iterations=iterations,
                solve_ms=solve_ms,
                max_violation=violation,
                worst_constraint=worst,
                fallback=True,
            )
        positions = np.tile(q, (N + 1, 1))
        return ShortPathResult(
            times,
            positions,
            np.zeros_like(positions),
            phases.copy(),
            status,
            iterations,
            solve_ms,
            violation,
            worst,
            fallback=True,
            hold=True,
        )
