"""The timing sub-problem: optimal delta times and waypoint velocities of a cubic spline.

Paper eq. (TimingP). Given the start state (x, ẋ) and fixed waypoints x_{1:K},

    min_{τ_{1:K}, v_{1:K−1}}  time_cost · Σ_k τ_k
                              + ctrl_cost · Σ_k ψ(x_{k−1}, v_{k−1}, x_k, v_k, τ_k)
    s.t.                      τ_k ≥ tau_min,

with x_0 = x, v_0 = ẋ, v_K = 0 and ψ the cubic piece cost of :mod:`secmpc_casadi.splines`.
``ctrl_cost`` is the paper's α. Names: ``tau`` (τ), ``vels`` (v_{1:K−1}).

Options beyond the paper (off by default):

- hard per-dof limits on |ξ̇|, |ξ̈| and |d³ξ/dt³| over the whole spline, as the rows of
  :mod:`secmpc_casadi.timing_limits` (in the limits' units; the velocity rows a
  sufficient condition on Bernstein control points). With limits, the SQP runs the QP
  solver DAQP on a Hessian convexified block by block
  (:mod:`secmpc_casadi.convexify`), a cold solve starts from a feasible timing, and
  every result is checked on the spline itself: one that breaks a limit by more than
  :data:`LIMIT_TOLERANCE` has status ``CONSTRAINT_VIOLATION`` and is not usable;
- "tangent" velocities: v_k = s_k · t̂_k along the unit direction
  t̂_k = (x_{k+1} − x_{k−1}) / |x_{k+1} − x_{k−1}|, only the magnitudes s_k optimized;
- m cubic pieces per waypoint interval (``pieces_per_interval``): the m − 1 knots
  inside interval k have free positions and velocities and split τ_k evenly, each
  piece lasting h_k = τ_k/m. Without limits this changes nothing (one cubic is the
  optimum of ∫|ξ̈|² between two knots); with limits the spline can bend inside an
  interval, closer to the bang-bang profiles of time-optimal motion.

One solver is built per (K, d, options) with the start state, waypoints, costs and
limit values as parameters, so one compiled solver serves every cycle. The K = 1
problem without limits has a single decision variable τ₁, on which CasADi's
``sqpmethod`` + ``qrqp`` corrupts the heap (see ``docs/solvers.md``): it is solved in
closed form instead, as the best positive root of a quartic.

Decision vector: τ (K), then the waypoint velocities (or speeds), knot-major, then for
each interval the inner knots' positions and velocities, knot-major;
:meth:`TimingProblem.decision_layout` and :meth:`TimingProblem.parameter_layout` name
every block (:mod:`secmpc_casadi.vector_layout`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

import secmpc_casadi.timing_limits as timing_limits
from secmpc_casadi.convexify import HessianBlock, convexified_hessian
from secmpc_casadi.exceptions import InvalidInputError, InvalidOptionError
from secmpc_casadi.nlp import NlpFamily, NlpInputs, NlpResult, NlpSolver, SolverStatus
from secmpc_casadi.options import (
    NlpSolverOptions,
    QpSolver,
    SolverBackend,
    check_positive_or_none,
)
from secmpc_casadi.splines import (
    CubicSpline,
    cubic_piece_coefficients,
    cubic_piece_cost_features,
    cubic_piece_cost_function,
)
from secmpc_casadi.vector_layout import VectorLayout, stack

_TANGENT_EPSILON = 1e-9  # regularizes |x_{k+1} − x_{k−1}| for coinciding waypoints
#: Largest excess over a hard limit [limit unit] that a usable result may have.
LIMIT_TOLERANCE = 1e-6
#: Pieces per interval allowed (more makes big, slowly compiled solvers).
MAX_PIECES_PER_INTERVAL = 8
_HESSIAN_MARGIN = 1e-8  # smallest eigenvalue of each convexified Hessian block
_USABLE = (SolverStatus.SOLVED, SolverStatus.ITERATION_LIMIT, SolverStatus.TIME_LIMIT)
#: IPOPT settings of the problems solved by IPOPT (limits, m > 1), under the options' raw
#: ones. Leave each barrier problem at 100 μ (default 10): measured on the peers problems
#: (m = 3, K = 5, d = 7, cold), 339 iterations instead of 370 over 20 problems, the same
#: optima. The rest make each iteration cheaper on this small KKT system, which IPOPT's
#: own bookkeeping dominates (the same iterates and optima on those 20 problems, m = 3
#: and 4; 24 % less IPOPT time per solve together): no residual check of the search
#: direction (``fast_step_computation``) and no forced iterative refinement of it, no
#: MUMPS scaling (the rows are in the limits' units, the KKT matrix well scaled) and no
#: gradient-based scaling of the NLP.
_IPOPT_SETTINGS = {
    "ipopt.barrier_tol_factor": 100.0,
    "ipopt.fast_step_computation": "yes",
    "ipopt.min_refinement_steps": 0,
    "ipopt.mumps_scaling": 0,
    "ipopt.mumps_permuting_scaling": 0,
    "ipopt.nlp_scaling_method": "none",
}
#: IPOPT settings of a warm solve solved by IPOPT (limits, m > 1): start at the previous
#: primal-dual point with the barrier near zero. Measured on the peers problems (m = 3,
#: waypoints moved by 1 mm): 6–9 iterations instead of 18–23, the same optima to 1e-7.
_WARM_IPOPT = {
    "ipopt.warm_start_init_point": "yes",
    "ipopt.mu_init": 1e-6,
    "ipopt.warm_start_bound_push": 1e-9,
    "ipopt.warm_start_slack_bound_push": 1e-9,
    "ipopt.warm_start_mult_bound_push": 1e-9,
}


def _limit_tuple(name: str, value) -> tuple[float, ...] | None:
    if value is None:
        return None
    values = tuple(float(v) for v in np.atleast_1d(np.asarray(value, dtype=float)).ravel())
    if not values or not all(math.isfinite(v) and v > 0 for v in values):
        raise InvalidOptionError(f"{name} must be positive and finite, got {value!r}")
    return values


@dataclass(frozen=True)
class TimingOptions:
    """Options of the timing problem.

    Attributes:
        time_cost: weight of the total time Σ τ [1/s].
        ctrl_cost: α, weight of the squared-acceleration cost Σ ψ [s³/unit²].
        tau_min: lower bound of every τ_k [s].
        max_velocity: per-dof (or scalar) hard limit of |ξ̇| on the spline [unit/s], or None.
        max_acceleration: per-dof (or scalar) limit of |ξ̈| [unit/s²], or None.
        max_jerk: per-dof (or scalar) limit of |d³ξ/dt³| [unit/s³], or None.
        tangent_velocities: optimize only the magnitude of each waypoint velocity along
            the direction x_{k+1} − x_{k−1} (the reference implementation's tangent mode).
        pieces_per_interval: m ≥ 1 cubic pieces per waypoint interval, see the module.
        optimality_tolerance: IPOPT's overall optimality tolerance (``ipopt.tol``) for
            the problems it solves (limits with m > 1), the constraint tolerance staying
            at ``solver.tolerance``; ``None``: ``solver.tolerance``. IPOPT's iterates keep
            the inequality rows from the feasible cold start on, so a looser value stops
            earlier at a feasible, slightly longer timing (measured on the peers problems,
            m = 3: 1e-4 takes 12 iterations instead of 17, the cost within 2e-5
            relative). Ignored by the SQP backends.
        solver: backend, iteration cap and tolerance (with limits, the SQP backends use
            the QP solver DAQP whatever ``solver.qp_solver`` says).
    """

    time_cost: float = 1.0
    ctrl_cost: float = 1.0
    tau_min: float = 0.01
    max_velocity: tuple[float, ...] | float | None = None
    max_acceleration: tuple[float, ...] | float | None = None
    max_jerk: tuple[float, ...] | float | None = None
    tangent_velocities: bool = False
    pieces_per_interval: int = 1
    optimality_tolerance: float | None = None
    solver: NlpSolverOptions = field(default_factory=NlpSolverOptions)

    def __post_init__(self) -> None:
        _check_costs(self.time_cost, self.ctrl_cost, self.tau_min)
        check_positive_or_none("optimality_tolerance", self.optimality_tolerance)
        m = self.pieces_per_interval
        if not isinstance(m, int | np.integer) or not 1 <= m <= MAX_PIECES_PER_INTERVAL:
            raise InvalidOptionError(
                f"pieces_per_interval must be an integer in 1..{MAX_PIECES_PER_INTERVAL}, got {m!r}"
            )
        object.__setattr__(self, "pieces_per_interval", int(m))
        for name in ("max_velocity", "max_acceleration", "max_jerk"):
            object.__setattr__(self, name, _limit_tuple(name, getattr(self, name)))

    @property
    def has_limits(self) -> bool:
        """True when any hard limit is on."""
        return any(
            limit is not None for limit in (self.max_velocity, self.max_acceleration, self.max_jerk)
        )

    def limits(self, dimension: int) -> dict[str, np.ndarray]:
        """The limits that are on, name → per-dof values of shape (d,)."""
        return {
            name: np.broadcast_to(np.asarray(getattr(self, name), dtype=float), (dimension,))
            for name in timing_limits.LIMIT_ORDERS
            if getattr(self, name) is not None
        }

    def structure_key(self) -> tuple:
        """What changes the NLP's structure (not the parameter values)."""
        return (
            self.max_velocity is not None,
            self.max_acceleration is not None,
            self.max_jerk is not None,
            self.tangent_velocities,
            self.pieces_per_interval,
            self.optimality_tolerance,
            self.solver.cache_key(),
        )


def _check_costs(time_cost: float, ctrl_cost: float, tau_min: float) -> None:
    if not (math.isfinite(time_cost) and time_cost > 0):
        raise InvalidOptionError(
            f"time_cost must be positive (with zero time cost the optimal timing is "
            f"unbounded), got {time_cost!r}"
        )
    if not (math.isfinite(ctrl_cost) and ctrl_cost >= 0):
        raise InvalidOptionError(f"ctrl_cost must be non-negative, got {ctrl_cost!r}")
    if not (math.isfinite(tau_min) and tau_min > 0):
        raise InvalidOptionError(f"tau_min must be positive [s], got {tau_min!r}")


@dataclass(frozen=True)
class TimingResult:
    """A timing solution and what is needed to warm-start the next solve.

    Attributes:
        x0, v0: start state the problem was solved for, shape (d,).
        waypoints: x_{1:K}, shape (K, d).
        tau: delta timings τ_{1:K} [s], shape (K,).
        vels: waypoint velocities v_{1:K−1}, shape (K−1, d); v_K = 0.
        cost: time_cost · Σ τ + ctrl_cost · Σ ψ.
        status: solver status of this solve; ``CONSTRAINT_VIOLATION`` when the spline
            breaks a hard limit by more than :data:`LIMIT_TOLERANCE` (whatever the
            solver said).
        iterations: solver iterations (0 for the closed-form K = 1 case), over all attempts.
        solve_ms: in-process solver time [ms], over all attempts.
        decision: raw NLP decision vector, and its multipliers, for warm starts.
        retries: 0 normally; the number of further attempts when the first solve was
            not usable (a cold start, then IPOPT; see :meth:`TimingProblem.solve`).
        limit_violation: the largest excess of the spline over a hard limit [limit
            unit], from the exact maxima of its pieces (0 without limits).
        inner_positions, inner_velocities: the knots inside each interval, shape
            (K, m − 1, d) (``None`` with one piece per interval).
    """

    x0: np.ndarray
    v0: np.ndarray
    waypoints: np.ndarray
    tau: np.ndarray
    vels: np.ndarray
    cost: float
    status: SolverStatus
    iterations: int
    solve_ms: float
    decision: np.ndarray = field(repr=False)
    lam_x: np.ndarray = field(repr=False)
    lam_g: np.ndarray = field(repr=False)
    retries: int = 0
    limit_violation: float = 0.0
    inner_positions: np.ndarray | None = field(default=None, repr=False)
    inner_velocities: np.ndarray | None = field(default=None, repr=False)

    @property
    def num_waypoints(self) -> int:
        """K."""
        return len(self.tau)

    @property
    def pieces_per_interval(self) -> int:
        """m."""
        return 1 if self.inner_positions is None else self.inner_positions.shape[1] + 1

    @property
    def ok(self) -> bool:
        """True when the solver converged (and the spline keeps the limits)."""
        return self.status is SolverStatus.SOLVED

    @property
    def usable(self) -> bool:
        """May a controller act on it: converged or capped (``SOLVED``,
        ``ITERATION_LIMIT``, ``TIME_LIMIT``), finite, and within every hard limit up to
        :data:`LIMIT_TOLERANCE`. A capped result is usable but says so in ``status``."""
        return (
            self.status in _USABLE
            and self.limit_violation <= LIMIT_TOLERANCE
            and bool(np.isfinite(self.decision).all())
        )

    def knot_velocities(self) -> np.ndarray:
        """v_{1:K} including the final zero velocity, shape (K, d)."""
        return np.vstack([self.vels, np.zeros((1, self.waypoints.shape[1]))])

    def spline(self, start_time: float = 0.0) -> CubicSpline:
        """The piece-wise cubic reference ξ* of this solution, starting at ``start_time``."""
        if self.inner_positions is None:
            return CubicSpline.from_timing(
                self.x0, self.v0, self.waypoints, self.tau, self.vels, start_time
            )
        m, d = self.pieces_per_interval, self.waypoints.shape[1]
        positions = np.concatenate([self.inner_positions, self.waypoints[:, None, :]], axis=1)
        ends = self.knot_velocities()[:, None, :]
        velocities = np.concatenate([self.inner_velocities, ends], axis=1)
        durations = np.repeat(np.asarray(self.tau, dtype=float) / m, m)
        times = start_time + np.concatenate([[0.0], np.cumsum(durations)])
        return CubicSpline(
            times,
            np.vstack([np.reshape(self.x0, (1, d)), positions.reshape(-1, d)]),
            np.vstack([np.reshape(self.v0, (1, d)), velocities.reshape(-1, d)]),
        )

    def drop_first_piece(self) -> TimingResult:
        """This solution without its first interval: the warm start after passing x_1.

        Requires K ≥ 2. The new start state is (x_1, v_1).
        """
        if self.num_waypoints < 2:
            raise InvalidInputError("cannot drop the only piece of a one-waypoint solution")
        K, d, m = self.num_waypoints, self.waypoints.shape[1], self.pieces_per_interval
        inner = 2 * (m - 1) * d  # decisions of one interval's inner knots
        per_knot = (len(self.decision) - K - K * inner) // (K - 1)
        rows_per_interval = len(self.lam_g) // K
        knots_end = K + (K - 1) * per_knot
        keep_x = np.r_[1:K, K + per_knot : knots_end, knots_end + inner : len(self.decision)]
        inner_kept = {}
        if self.inner_positions is not None:
            inner_kept = {
                "inner_positions": self.inner_positions[1:].copy(),
                "inner_velocities": self.inner_velocities[1:].copy(),
            }
        return replace(
            self,
            x0=self.waypoints[0].copy(),
            v0=self.vels[0].copy(),
            waypoints=self.waypoints[1:].copy(),
            tau=self.tau[1:].copy(),
            vels=self.vels[1:].copy(),
            decision=self.decision[keep_x],
            lam_x=self.lam_x[keep_x],
            lam_g=self.lam_g[rows_per_interval:],
            **inner_kept,
        )


class TimingProblem:
    """The timing NLP for K remaining waypoints in d dofs, built once.

    Args:
        num_waypoints: K ≥ 1.
        dimension: d ≥ 1.
        options: costs, limits, tangent mode, pieces per interval and solver settings.
        build_solver: build (and compile) the solver now; ``False`` leaves that to the
            first solve, e.g. for an inspection or a C export.
    """

    def __init__(
        self,
        num_waypoints: int,
        dimension: int,
        options: TimingOptions | None = None,
        *,
        build_solver: bool = True,
    ):
        if not isinstance(num_waypoints, int | np.integer) or num_waypoints < 1:
            raise InvalidInputError(f"the number of waypoints K must be ≥ 1, got {num_waypoints!r}")
        if not isinstance(dimension, int | np.integer) or dimension < 1:
            raise InvalidInputError(f"the dimension d must be ≥ 1, got {dimension!r}")
        self.num_waypoints = int(num_waypoints)
        self.dimension = int(dimension)
        self.options = options or TimingOptions()
        for name in timing_limits.LIMIT_ORDERS:
            value = getattr(self.options, name)
            if value is not None and len(value) not in (1, self.dimension):
                raise InvalidInputError(
                    f"{name} has {len(value)} entries; give 1 or d={self.dimension}: {value}"
                )
        self.limits = self.options.limits(self.dimension)
        self.pieces_per_interval = self.options.pieces_per_interval
        self._segments = timing_limits.velocity_segments(self.pieces_per_interval)
        self._closed_form = self.num_waypoints == 1 and not self.limits
        self._solver: NlpSolver | None = None
        self._ipopt: NlpSolver | None = None
        self._warm_ipopt: NlpSolver | None = None
        self._per_knot = 1 if self.options.tangent_velocities else self.dimension
        self._seed: TimingProblem | None = None
        self._fixed_bounds: tuple | None = None  # (τ_min, bounds) without limits: _bounds
        if self.limits and self.pieces_per_interval > 1:
            # A cold solve that fails is retried from the one-cubic optimum: near-optimal,
            # and where m divides 4 a feasible point (the same velocity control points).
            single = replace(self.options, pieces_per_interval=1)
            self._seed = TimingProblem(
                self.num_waypoints, self.dimension, single, build_solver=False
            )
        self._build()
        if build_solver:
            self.prepare()

    # -- construction ---------------------------------------------------------------
    def _build(self) -> None:
        K, d, m, options = (
            self.num_waypoints,
            self.dimension,
            self.pieces_per_interval,
            self.options,
        )
        tangent = options.tangent_velocities
        tau = ca.SX.sym("tau", K)
        knot_decisions = ca.SX.sym("s" if tangent else "v", self._per_knot, K - 1)
        inner_positions = [ca.SX.sym(f"inner_positions_{k + 1}", d, m - 1) for k in range(K)]
        inner_velocities = [ca.SX.sym(f"inner_velocities_{k + 1}", d, m - 1) for k in range(K)]
        x0, v0 = ca.SX.sym("x0", d), ca.SX.sym("v0", d)
        waypoints = ca.SX.sym("waypoints", d, K)
        time_cost, ctrl_cost = ca.SX.sym("time_cost"), ca.SX.sym("ctrl_cost")
        limit_symbols = {name: ca.SX.sym(name, d) for name in self.limits}
        positions = ca.horzcat(x0, waypoints)
        if tangent:
            tangents = [_unit(positions[:, k + 1] - positions[:, k - 1]) for k in range(1, K)]
            knot_velocities = [knot_decisions[0, k - 1] * tangents[k - 1] for k in range(1, K)]
        else:
            knot_velocities = [knot_decisions[:, k] for k in range(K - 1)]
        velocities = [v0, *knot_velocities, ca.SX.zeros(d)]
        velocity_meaning = (
            "s_k, speeds of v_k = s_k t̂_k along the tangents, k = 1..K−1"
            if tangent
            else "v_k, waypoint velocities, one row per waypoint k = 1..K−1 (v_K = 0)"
        )
        inner_blocks = []
        for k in range(K if m > 1 else 0):
            where = f"the {m - 1} knots inside interval {k + 1} (x_{k} → x_{k + 1}), one row each"
            inner_blocks += [
                (f"inner_positions_{k + 1}", inner_positions[k], f"positions of {where}"),
                (f"inner_velocities_{k + 1}", inner_velocities[k], f"velocities of {where}"),
            ]
        decision, self._decision_layout = stack(
            [
                ("tau", tau, "τ_k, delta time of interval k (from x_{k−1} to x_k) [s]", (K,)),
                (
                    "s" if tangent else "v",
                    knot_decisions,
                    velocity_meaning,
                    (K - 1,) if tangent else (K - 1, d),
                ),
                *((name, symbol, meaning, (m - 1, d)) for name, symbol, meaning in inner_blocks),
            ]
        )
        limit_meaning = {
            "max_velocity": "per-dof limit of |ξ̇| [unit/s]",
            "max_acceleration": "per-dof limit of |ξ̈| [unit/s²]",
            "max_jerk": "per-dof limit of |d³ξ/dt³| [unit/s³]",
        }
        parameters, self._parameter_layout = stack(
            [
                ("x0", x0, "x, the start position (the measured or filtered state)"),
                ("v0", v0, "ẋ, the start velocity"),
                ("waypoints", waypoints, "x_{1:K}, one row per waypoint", (K, d)),
                ("time_cost", time_cost, "weight of the total time Σ τ [1/s]"),
                ("ctrl_cost", ctrl_cost, "α, weight of the squared accelerations Σ ψ"),
                *((name, symbol, limit_meaning[name]) for name, symbol in limit_symbols.items()),
            ]
        )
        # p with the limits (fixed per problem) packed once; each solve copies it and
        # writes the start state, waypoints and costs into their blocks (_parameters).
        layout = self._parameter_layout
        self._parameter_template = layout.pack(
            {block.name: np.zeros(block.size) for block in layout} | self.limits
        )
        self._parameter_slices = tuple(
            layout.block(name).slice for name in ("x0", "v0", "waypoints", "time_cost", "ctrl_cost")
        )
        # IPOPT gets each limited quantity once as a two-sided row (numeric bounds, see
        # _bounds): half the slacks and multipliers of ±q − L ≤ 0, measured 1.7× faster.
        two_sided = self.solved_by_ipopt
        #: What each block of d rows of g per piece limits (the same for every piece):
        #: "quantity − limit" (g ≤ 0), or with IPOPT the quantity itself (|g| ≤ limit).
        self.limit_row_names = (
            timing_limits.limit_range_names if two_sided else timing_limits.limit_row_names
        )(limit_symbols, self._segments)
        piece_cost = cubic_piece_cost_function(d)
        objective = time_cost * ca.sum1(tau)
        constraints = []
        pieces = []  # (interval, start x, start v, end x, end v) of every piece
        for k in range(K):
            xs = [
                positions[:, k],
                *(inner_positions[k][:, j] for j in range(m - 1)),
                positions[:, k + 1],
            ]
            vs = [
                velocities[k],
                *(inner_velocities[k][:, j] for j in range(m - 1)),
                velocities[k + 1],
            ]
            for j in range(m):
                piece = (xs[j], vs[j], xs[j + 1], vs[j + 1], tau[k] / m)
                objective += ctrl_cost * piece_cost(*piece)
                bounds = limit_symbols
                if k == 0 and j == 0 and "max_velocity" in bounds:
                    # A measured v₀ above the limit: the first piece may not do better.
                    allowed = ca.fmax(bounds["max_velocity"], ca.fabs(v0))
                    bounds = {**bounds, "max_velocity": allowed}
                if two_sided:
                    constraints += timing_limits.limit_ranges(*piece, bounds, self._segments)
                else:
                    constraints += timing_limits.limit_rows(*piece, bounds, self._segments)
                pieces.append((k, *piece[:4]))
        g = ca.vertcat(*constraints) if constraints else None
        solver_options, hessian = options.solver, None
        if self.solved_by_ipopt:
            # Measured: the SQP with DAQP needs ~10 ms per iteration here (DAQP's dense
            # setup is rows × n²) and does not converge in 50; IPOPT does in ~20.
            tolerance = options.optimality_tolerance
            tolerance = {} if tolerance is None else {"ipopt.tol": float(tolerance)}
            raw = {**_IPOPT_SETTINGS, **tolerance, **solver_options.raw_options}
            solver_options = replace(solver_options, backend=SolverBackend.IPOPT, raw_options=raw)
        if limit_symbols and solver_options.backend is not SolverBackend.IPOPT:
            # CasADi's eigen-clip fails on this connected Hessian beyond ~20 variables and
            # qrqp stalls on its degenerate QPs: DAQP on a block-convexified Hessian.
            solver_options = replace(solver_options, qp_solver=QpSolver.DAQP, convexify=False)
        name = f"timing_K{K}_d{d}" + ("_tangent" if tangent else "")
        if limit_symbols:
            name += "_" + "".join(key.split("_")[1][0] for key in limit_symbols)
        if m > 1:
            name += f"_m{m}"
        self._symbols = (decision, parameters, objective, g)
        self._solver_options = solver_options
        self._name = name
        self._family = None
        if self._closed_form:
            return
        if limit_symbols and solver_options.backend is not SolverBackend.IPOPT:
            hessian = self._convexified_hessian(
                name, decision, parameters, tau, ctrl_cost, limit_symbols, pieces, len(constraints)
            )
        self._family = NlpFamily(name, decision, parameters, objective, g, hessian)

    @property
    def _nlp(self) -> NlpSolver:
        """The solver of :attr:`solver_options`, built (and compiled) on first use."""
        if self._solver is None:
            self._solver = self._family.solver(self._solver_options)
        return self._solver

    def prepare(self) -> None:
        """Build (and compile) the solver now, and the one-piece problem whose optimum
        restarts a failed cold solve with several pieces per interval (nothing to build
        in closed form)."""
        if self._seed is not None:
            self._seed.prepare()
        if not self._closed_form:
            self._nlp  # noqa: B018 - the property builds it
        if self.solved_by_ipopt:
            self._warm_nlp()

    @property
    def closed_form(self) -> bool:
        """K = 1 without limits: solved in closed form (the best root of a quartic, see
        the module docstring); there is no NLP."""
        return self._closed_form

    @property
    def family(self) -> NlpFamily | None:
        """The transcription (``None`` in closed form), for its C source."""
        return self._family

    @property
    def solver_options(self) -> NlpSolverOptions | None:
        """The options the solver is built with (``None`` in closed form): the options'
        solver; with limits, the SQP backends on DAQP with the convexified Hessian of
        :attr:`family`, or IPOPT with several pieces per interval."""
        return None if self._closed_form else self._solver_options

    @property
    def solved_by_ipopt(self) -> bool:
        """The transcription is solved by IPOPT whatever the options' backend: limits
        with several pieces per interval (a C export leaves it out)."""
        return bool(self.limits) and self.pieces_per_interval > 1

    @property
    def name(self) -> str:
        """The solver's C identifier, e.g. ``timing_K3_d7`` (in closed form, the name the
        C export gives the closed-form function)."""
        return self._name

    def parameter_layout(self) -> VectorLayout:
        """Blocks of the packed parameter vector p (in closed form: of the vector the
        exported closed-form function reads)."""
        return self._parameter_layout

    def decision_layout(self) -> VectorLayout:
        """Blocks of the decision vector z (in closed form: τ_1 alone, and the inner
        knots with several pieces per interval)."""
        return self._decision_layout

    def _require_nlp(self, what: str) -> None:
        if self._closed_form:
            raise InvalidInputError(
                f"{what}: the K = 1 problem without limits has no NLP (closed form)"
            )

    def _convexified_hessian(
        self, name, decision, parameters, tau, ctrl_cost, limit_symbols, pieces, num_rows
    ) -> ca.Function:
        """hess_lag from one block per (piece, dof): ctrl_cost ψ_i + Σ λ_r g_r over
        (h, Δ_i, v_a,i, v_b,i), the parts that are decisions."""
        d, m = self.dimension, self.pieces_per_interval
        lam_f = ca.SX.sym("lam_f")
        lam_g = ca.SX.sym("lam_g", num_rows * d)
        local = {name: ca.SX.sym(name) for name in ("h", "delta", "va", "vb")}
        limits_i = {name: ca.SX.sym(name) for name in limit_symbols}
        rows_per_piece = num_rows // len(pieces)
        lam_local = ca.SX.sym("lam", rows_per_piece)
        h, delta, va, vb = local.values()
        zero = ca.SX(0)
        features = cubic_piece_cost_features(zero, va, delta, vb, h)
        rows = timing_limits.limit_rows(zero, va, delta, vb, h, limits_i, self._segments)
        term = lam_f * ctrl_cost * (features[0] ** 2 + features[1] ** 2) + ca.dot(
            lam_local, ca.vertcat(*rows)
        )
        blocks = []
        for index, (k, xa, va_x, xb, vb_x) in enumerate(pieces):
            for i in range(d):
                values = {"h": tau[k] / m, "delta": xb[i] - xa[i], "va": va_x[i], "vb": vb_x[i]}
                row_index = [(index * rows_per_piece + r) * d + i for r in range(rows_per_piece)]
                moving = [n for n, v in values.items() if ca.depends_on(v, decision)]
                frozen = [n for n in values if n not in moving]
                expression = ca.substitute(
                    [term],
                    [lam_local, *limits_i.values(), *(local[n] for n in frozen)],
                    [
                        lam_g[row_index],
                        *(limit_symbols[n][i] for n in limits_i),
                        *(values[n] for n in frozen),
                    ],
                )[0]
                blocks.append(
                    HessianBlock(
                        expression,
                        ca.vertcat(*(local[n] for n in moving)),
                        ca.vertcat(*(values[n] for n in moving)),
                    )
                )
        return convexified_hessian(
            name + "_hessian",
            decision,
            parameters,
            lam_f,
            lam_g,
            blocks,
            _HESSIAN_MARGIN,
        )

    @property
    def num_constraints(self) -> int:
        """Rows of the limit constraints g (0 without limits)."""
        return 0 if self._family is None else self._family.ng

    def inner_knots(
        self, x0: ArrayLike, v0: ArrayLike, waypoints: ArrayLike, tau: ArrayLike, vels: ArrayLike
    ) -> tuple[np.ndarray, np.ndarray] | tuple[None, None]:
        """The knots inside each interval of the one-cubic-per-interval spline of (τ, v),
        shape (K, m − 1, d) each (``(None, None)`` for m = 1)."""
        m = self.pieces_per_interval
        if m == 1:
            return None, None
        d = self.dimension
        positions = np.vstack([np.reshape(x0, (1, d)), np.reshape(waypoints, (-1, d))])
        velocities = np.vstack(
            [np.reshape(v0, (1, d)), np.reshape(vels, (-1, d)), np.zeros((1, d))]
        )
        tau = np.asarray(tau, dtype=float)[:, None, None]
        a, b, c, e = (
            coefficient[:, None, :]
            for coefficient in cubic_piece_coefficients(
                positions[:-1], velocities[:-1], positions[1:], velocities[1:], tau[:, 0]
            )
        )
        t = tau * (np.arange(1, m) / m)[None, :, None]
        return ((a * t + b) * t + c) * t + e, (3 * a * t + 2 * b) * t + c

    def decision_vector(
        self,
        tau: ArrayLike,
        vels: ArrayLike,
        inner_positions: ArrayLike | None = None,
        inner_velocities: ArrayLike | None = None,
    ) -> np.ndarray:
        """The NLP decision vector of (τ, v_{1:K−1}) and, for m > 1, the inner knots
        (K, m − 1, d); in tangent mode v_k is projected."""
        K, d, m = self.num_waypoints, self.dimension, self.pieces_per_interval
        tau = checked_array("tau", tau, (K,))
        vels = checked_array("vels", vels, (K - 1, d))
        knots = np.linalg.norm(vels, axis=1) if self.options.tangent_velocities else vels.ravel()
        parts = [tau, knots]
        if m > 1:
            if inner_positions is None or inner_velocities is None:
                raise InvalidInputError(
                    f"with {m} pieces per interval the inner knots are part of the decision"
                )
            inner_positions = checked_array("inner_positions", inner_positions, (K, m - 1, d))
            inner_velocities = checked_array("inner_velocities", inner_velocities, (K, m - 1, d))
            parts += [
                np.concatenate([inner_positions[k].ravel(), inner_velocities[k].ravel()])
                for k in range(K)
            ]
        return np.concatenate(parts)

    def guess(
        self,
        x0: ArrayLike,
        v0: ArrayLike,
        waypoints: ArrayLike,
        tau: ArrayLike,
        vels: ArrayLike,
        lam_x: np.ndarray | None = None,
        lam_g: np.ndarray | None = None,
    ) -> TimingResult:
        """An explicit (τ, v_{1:K−1}) as a TimingResult, for ``solve(warm_start=...)`` or
        as a kept reference (cost NaN, 0 iterations); multipliers default to zero. With
        m > 1 pieces per interval, the inner knots lie on the interval's single cubic."""
        tau = np.asarray(tau, dtype=float)
        vels = np.asarray(vels, dtype=float).reshape(self.num_waypoints - 1, self.dimension)
        inner = self.inner_knots(x0, v0, waypoints, tau, vels)
        decision = self.decision_vector(tau, vels, *inner)
        return TimingResult(
            np.asarray(x0, dtype=float),
            np.asarray(v0, dtype=float),
            np.asarray(waypoints, dtype=float),
            tau,
            vels,
            float("nan"),
            SolverStatus.SOLVED,
            0,
            0.0,
            decision,
            np.zeros(len(decision)) if lam_x is None else lam_x,
            np.zeros(self.num_constraints) if lam_g is None else lam_g,
            inner_positions=inner[0],
            inner_velocities=inner[1],
        )

    # -- solving --------------------------------------------------------------------
    def solve(
        self,
        x0: ArrayLike,
        v0: ArrayLike,
        waypoints: ArrayLike,
        warm_start: TimingResult | None = None,
        *,
        time_cost: float | None = None,
        ctrl_cost: float | None = None,
        tau_min: float | None = None,
        robust_retry: bool = True,
        robust_only: bool = False,
        time_budget_s: float | None = None,
    ) -> TimingResult:
        """Solve for τ and v_{1:K−1}, warm-started from a previous result if given.

        A warm solve that is not usable is retried from a cold start (same solver),
        then, with ``robust_retry``, with IPOPT, which has no hard time bound. A problem
        solved by IPOPT (limits, m > 1) starts a warm solve with multipliers at the warm
        start's primal-dual point (:data:`_WARM_IPOPT`), a cold one at the feasible cold
        start, and retries a failed cold attempt from the one-piece optimum. A cold
        start with hard limits is a feasible timing (:mod:`secmpc_casadi.timing_limits`).
        The result is the last usable attempt, or the last attempt with its honest
        status when none is.

        Args:
            x0, v0: start state x, ẋ, shape (d,).
            waypoints: x_{1:K}, shape (K, d).
            warm_start: a previous result of this problem (same K and d): its primal
                and dual solution initialize the solver.
            time_cost, ctrl_cost, tau_min: override the options for this call.
            robust_retry: allow the IPOPT retry (off on a real-time control path).
            robust_only: solve with IPOPT alone (the background worker's solve).
            time_budget_s: override the generated SQP's budget for this call
                (``math.inf``: none).
        """
        K, d = self.num_waypoints, self.dimension
        x0 = checked_array("x0", x0, (d,))
        v0 = checked_array("v0", v0, (d,))
        waypoints = checked_array("waypoints", waypoints, (K, d))
        time_cost = self.options.time_cost if time_cost is None else float(time_cost)
        ctrl_cost = self.options.ctrl_cost if ctrl_cost is None else float(ctrl_cost)
        tau_min = self.options.tau_min if tau_min is None else float(tau_min)
        _check_costs(time_cost, ctrl_cost, tau_min)
        if warm_start is not None and warm_start.tau.shape != (K,):
            raise InvalidInputError(
                f"warm start has K={warm_start.num_waypoints}, this problem K={K}"
            )
        if self._closed_form:
            result = _solve_single_piece(x0, v0, waypoints, time_cost, ctrl_cost, tau_min)
            inner = self.inner_knots(x0, v0, waypoints, result.tau, result.vels)
            if inner[0] is None:
                return result
            decision = self.decision_vector(result.tau, result.vels, *inner)
            return replace(
                result,
                decision=decision,
                lam_x=np.zeros(len(decision)),
                inner_positions=inner[0],
                inner_velocities=inner[1],
            )
        positions = np.vstack([x0, waypoints])
        with np.errstate(over="ignore", invalid="ignore"):
            steps = positions[1:] - positions[:-1]  # np.diff, without its wrapper
            finite = np.isfinite((steps**2).sum(axis=1)).all()
        if not finite:  # |Δ|² overflows (waypoints beyond 1e154): no usable answer
            return self._failed(x0, v0, waypoints)
        costs = (time_cost, ctrl_cost, tau_min)
        budget = {"time_budget_s": time_budget_s}
        initial, lam_x, lam_g, cold, seed_attempts = self._initial(
            x0, v0, waypoints, warm_start, *costs
        )
        parameters = self._parameters(x0, v0, waypoints, time_cost, ctrl_cost)
        bounds = self._bounds(x0, v0, waypoints, tau_min)
        problem = (x0, v0, waypoints, parameters, bounds, budget)
        if robust_only:
            attempts = [self._attempt(self._robust_nlp(), problem, initial, lam_x, lam_g)]
            self._seeded_retry(attempts, problem, costs, self._robust_nlp(), seed_attempts)
            return _pick(attempts, K, tau_min, seed_attempts)
        dual = self.solved_by_ipopt and lam_g is not None and bool((lam_g != 0).any())
        first = self._warm_nlp() if dual else self._nlp
        attempts = [self._attempt(first, problem, initial, lam_x, lam_g)]
        if not _acceptable(attempts[-1], K, tau_min) and warm_start is not None:
            # A warm SQP can step out of τ ≥ τ_min on an indefinite QP; start over cold.
            cold = self._cold_start(x0, v0, waypoints, *costs)
            attempts.append(self._attempt(self._nlp, problem, cold, None, None))
        self._seeded_retry(attempts, problem, costs, self._nlp, seed_attempts, robust_retry)
        robust = self._solver_options.backend is not SolverBackend.IPOPT and robust_retry
        if robust and not _acceptable(attempts[-1], K, tau_min):
            start = cold if self.limits and cold is not None else initial
            multipliers = (None, None) if start is cold else (lam_x, lam_g)
            attempts.append(self._attempt(self._robust_nlp(), problem, start, *multipliers))
        return _pick(attempts, K, tau_min, seed_attempts)

    def _seeded_retry(
        self, attempts, problem, costs, nlp, seed_attempts, robust_retry=True
    ) -> None:
        """With a seed problem (limits, m > 1): when the last attempt (from the feasible
        cold start) is not acceptable, solve the one-piece problem and try again from its
        optimum (appended to ``attempts``; the seed solve to ``seed_attempts``)."""
        K, tau_min = self.num_waypoints, costs[2]
        if self._seed is None or _acceptable(attempts[-1], K, tau_min):
            return
        x0, v0, waypoints, _, _, budget = problem
        seed = self._seed.solve(
            x0,
            v0,
            waypoints,
            time_cost=costs[0],
            ctrl_cost=costs[1],
            tau_min=tau_min,
            robust_retry=robust_retry,
            **budget,
        )
        seed_attempts.append(seed)
        if seed.usable:
            start = self.guess(x0, v0, waypoints, seed.tau, seed.vels).decision
            attempts.append(self._attempt(nlp, problem, start, None, None))

    def _initial(
        self,
        x0,
        v0,
        waypoints,
        warm_start,
        time_cost,
        ctrl_cost,
        tau_min,
    ) -> tuple:
        """The first attempt's start: (decision, lam_x, lam_g, the cold start or None,
        the seed solves, none here). A warm start's decision (τ raised to τ_min) and
        multipliers; else the feasible cold start (with a seed problem too: measured, IPOPT
        from the one-piece optimum needed more iterations, 25 against 18 at m = 3, for the
        same optima; that optimum is the retry, :meth:`_seeded_retry`)."""
        K = self.num_waypoints
        if warm_start is not None:
            initial = warm_start.decision.copy()
            initial[:K] = np.maximum(initial[:K], tau_min)
            return initial, warm_start.lam_x, warm_start.lam_g, None, []
        cold = self._cold_start(x0, v0, waypoints, time_cost, ctrl_cost, tau_min)
        return cold, None, None, cold, []

    def _parameters(self, x0, v0, waypoints, time_cost, ctrl_cost) -> np.ndarray:
        """The packed p (see :meth:`parameter_layout`) of checked (d,), (d,), (K, d) arrays
        and costs: the same doubles as ``parameter_layout.pack``, into a copy of the
        limits' template."""
        parameters = self._parameter_template.copy()
        x0_at, v0_at, waypoints_at, time_cost_at, ctrl_cost_at = self._parameter_slices
        parameters[x0_at] = x0
        parameters[v0_at] = v0
        parameters[waypoints_at] = waypoints.ravel()
        parameters[time_cost_at] = time_cost
        parameters[ctrl_cost_at] = ctrl_cost
        return parameters

    def solver_inputs(
        self,
        x0: ArrayLike,
        v0: ArrayLike,
        waypoints: ArrayLike,
        warm_start: TimingResult | None = None,
        *,
        time_cost: float | None = None,
        ctrl_cost: float | None = None,
        tau_min: float | None = None,
    ) -> NlpInputs:
        """What the first attempt of :meth:`solve` passes the solver (K ≥ 2 or limits on):
        the warm start's decision (τ raised to τ_min) and multipliers, or the cold start
        of :meth:`_cold_start` with zero multipliers; bounds τ ≥ τ_min (and
        the velocity limits on the knot velocities), g ≤ 0 (solved by IPOPT: the
        two-sided −limit ≤ g ≤ limit, the first piece's velocity rows at max(V, |v₀|))."""
        self._require_nlp("solver_inputs")
        K, d = self.num_waypoints, self.dimension
        time_cost = self.options.time_cost if time_cost is None else float(time_cost)
        ctrl_cost = self.options.ctrl_cost if ctrl_cost is None else float(ctrl_cost)
        tau_min = self.options.tau_min if tau_min is None else float(tau_min)
        _check_costs(time_cost, ctrl_cost, tau_min)
        x0 = checked_array("x0", x0, (d,))
        v0 = checked_array("v0", v0, (d,))
        waypoints = checked_array("waypoints", waypoints, (K, d))
        initial, lam_x, lam_g, _, _ = self._initial(
            x0, v0, waypoints, warm_start, time_cost, ctrl_cost, tau_min
        )
        nx, ng = self._family.nx, self._family.ng
        return NlpInputs(
            initial,
            self._parameters(x0, v0, waypoints, time_cost, ctrl_cost),
            *(bound.copy() for bound in self._bounds(x0, v0, waypoints, tau_min)),
            np.zeros(nx) if lam_x is None else lam_x,
            np.zeros(ng) if lam_g is None else lam_g,
        )

    def _attempt(self, nlp: NlpSolver, problem, initial, lam_x, lam_g) -> TimingResult:
        """One solver call and its verdict."""
        x0, v0, waypoints, parameters, bounds, budget = problem
        result = nlp.solve(initial, parameters, *bounds, lam_x, lam_g, **budget)
        return self._result(result, x0, v0, waypoints)

    def _result(self, result: NlpResult, x0, v0, waypoints) -> TimingResult:
        K = self.num_waypoints
        decision = result.x
        tau = decision[:K].copy()
        vels = self._velocities(decision, x0, waypoints)
        inner_positions, inner_velocities = self._inner(decision)
        solution = TimingResult(
            x0,
            v0,
            waypoints,
            tau,
            vels,
            result.f,
            result.status,
            result.iterations,
            result.solve_ms,
            decision,
            result.lam_x,
            result.lam_g,
            inner_positions=inner_positions,
            inner_velocities=inner_velocities,
        )
        if not self.limits:
            return solution
        finite = np.all(np.isfinite(decision)) and np.all(tau > 0)
        violation = (
            timing_limits.limit_violation(solution.spline(), self.limits) if finite else math.inf
        )
        status = result.status
        if violation > LIMIT_TOLERANCE and status in _USABLE:
            status = SolverStatus.CONSTRAINT_VIOLATION
        return replace(solution, limit_violation=violation, status=status)

    def _bounds(self, x0, v0, waypoints, tau_min) -> tuple:
        """(lbx, ubx, lbg, ubg), not to be written to. Without limits they depend on τ_min
        alone and are kept (read-only) for the next solve with the same τ_min."""
        fixed = self._fixed_bounds
        if fixed is not None and fixed[0] == tau_min:
            return fixed[1]
        bounds = self._new_bounds(x0, v0, waypoints, tau_min)
        if not self.limits:
            for bound in bounds:
                bound.flags.writeable = False
            self._fixed_bounds = (tau_min, bounds)
        return bounds

    def _new_bounds(self, x0, v0, waypoints, tau_min) -> tuple:
        K, m, d = self.num_waypoints, self.pieces_per_interval, self.dimension
        nx = self._family.nx
        lbx, ubx = np.full(nx, -np.inf), np.full(nx, np.inf)
        lbx[:K] = tau_min
        velocity = self.limits.get("max_velocity")
        if velocity is not None:
            knots_end = K + (K - 1) * self._per_knot
            bound = np.tile(velocity, K - 1)
            if self.options.tangent_velocities:  # |s_k t̂_k,i| ≤ V_i ⟺ |s_k| ≤ min_i V_i/|t̂_k,i|
                tangents = np.abs(_unit_tangents(x0, waypoints))
                bound = np.min(velocity / np.maximum(tangents, 1e-12), axis=1)
            lbx[K:knots_end], ubx[K:knots_end] = -bound, bound
            if m > 1:  # the inner knots' velocities, after their positions in each interval
                inner = np.arange(knots_end, nx).reshape(K, 2, m - 1, d)[:, 1].ravel()
                lbx[inner], ubx[inner] = (
                    -np.tile(velocity, K * (m - 1)),
                    np.tile(velocity, K * (m - 1)),
                )
        ng = self._family.ng
        if self.solved_by_ipopt:
            bound = timing_limits.range_bounds(self.limits, v0, K * m, self._segments)
            return lbx, ubx, -bound, bound
        return lbx, ubx, np.full(ng, -np.inf), np.zeros(ng)

    def prepare_robust(self) -> None:
        """Build the IPOPT solver now (before a background thread may need it)."""
        if self._seed is not None:
            self._seed.prepare_robust()
        if not self._closed_form:
            self._robust_nlp()

    def _warm_nlp(self) -> NlpSolver:
        """IPOPT started at the warm start's primal-dual point (:data:`_WARM_IPOPT`, under
        the options' raw settings), for warm solves of an IPOPT-solved problem."""
        if self._warm_ipopt is None:
            raw = {**_WARM_IPOPT, **self._solver_options.raw_options}
            options = replace(self._solver_options, raw_options=raw)
            self._warm_ipopt = NlpSolver(self._name + "_warm", *self._symbols, options)
        return self._warm_ipopt

    def _robust_nlp(self) -> NlpSolver:
        """IPOPT on the same NLP, built on first need: the last resort of :meth:`solve`."""
        if self._ipopt is None:
            options = replace(self._solver_options, backend=SolverBackend.IPOPT)
            self._ipopt = NlpSolver(self._name + "_ipopt", *self._symbols, options)
        return self._ipopt

    def _velocities(self, decision: np.ndarray, x0: np.ndarray, waypoints: np.ndarray):
        K = self.num_waypoints
        knots = decision[K : K + (K - 1) * self._per_knot].reshape(K - 1, self._per_knot)
        if not self.options.tangent_velocities:
            return knots.copy()
        return knots * _unit_tangents(x0, waypoints)

    def _inner(self, decision: np.ndarray) -> tuple[np.ndarray, np.ndarray] | tuple[None, None]:
        K, m, d = self.num_waypoints, self.pieces_per_interval, self.dimension
        if m == 1:
            return None, None
        inner = decision[K + (K - 1) * self._per_knot :].reshape(K, 2, m - 1, d)
        return inner[:, 0].copy(), inner[:, 1].copy()

    def _failed(self, x0: np.ndarray, v0: np.ndarray, waypoints: np.ndarray) -> TimingResult:
        """The FAILED result of a problem with no usable answer (τ and cost NaN)."""
        K, d = self.num_waypoints, self.dimension
        tau, vels = np.full(K, math.nan), np.full((K - 1, d), math.nan)
        decision = np.concatenate([tau, vels.ravel()])
        return TimingResult(
            x0,
            v0,
            waypoints,
            tau,
            vels,
            math.nan,
            SolverStatus.FAILED,
            0,
            0.0,
            decision,
            np.zeros(decision.size),
            np.zeros(0),
        )

    def _cold_start(self, x0, v0, waypoints, time_cost, ctrl_cost, tau_min) -> np.ndarray:
        """τ_k from the rest-to-rest optimum of each piece, τ = (36 α |Δ|² / c)^{1/4},
        and central-difference velocities v_k = (x_{k+1} − x_{k−1}) / (τ_k + τ_{k+1}).

        With hard limits the knot velocities are clipped to half the velocity limit and
        each τ_k lengthened until its interval keeps every limit row (a feasible start).
        """
        positions = np.vstack([x0, waypoints])
        distances = np.sum(np.diff(positions, axis=0) ** 2, axis=1)
        tau = np.maximum((36.0 * ctrl_cost * distances / time_cost) ** 0.25, 10 * tau_min)
        velocities = central_velocities(x0, waypoints, tau)
        if self.options.tangent_velocities:
            tangents = _unit_tangents(x0, waypoints)
            speeds = np.sum(velocities * tangents, axis=1)
            if "max_velocity" in self.limits:
                bound = np.min(
                    self.limits["max_velocity"] / np.maximum(np.abs(tangents), 1e-12), axis=1
                )
                speeds = np.clip(speeds, -0.5 * bound, 0.5 * bound)
            velocities = speeds[:, None] * tangents
        else:
            velocities = timing_limits.guess_velocities(velocities, self.limits)
        if self.limits:
            knots = np.vstack([v0, velocities, np.zeros_like(v0)])
            segments = self._segments * self.pieces_per_interval  # the same rows, unsplit
            limits = timing_limits.first_piece_allowance(self.limits, v0, self.num_waypoints)
            tau = timing_limits.feasible_durations(positions, knots, tau, limits, segments)
        inner = self.inner_knots(x0, v0, waypoints, tau, velocities)
        return self.decision_vector(tau, velocities, *inner)


def central_velocities(x0: np.ndarray, waypoints: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Initial waypoint velocities v_k = (x_{k+1} − x_{k−1}) / (τ_k + τ_{k+1}), shape (K−1, d)."""
    positions = np.vstack([x0, waypoints])
    return (positions[2:] - positions[:-2]) / (tau[:-1] + tau[1:])[:, None]


def _acceptable(result: TimingResult, num_waypoints: int, tau_min: float) -> bool:
    """An attempt that needs no retry: converged or capped at the iteration cap, finite,
    τ ≥ τ_min, and within the hard limits."""
    return (
        result.status in (SolverStatus.SOLVED, SolverStatus.ITERATION_LIMIT)
        and result.usable
        and bool((result.decision[:num_waypoints] >= tau_min - 1e-9).all())
    )


def _pick(
    attempts: list[TimingResult], num_waypoints: int, tau_min: float, seeds: list = ()
) -> TimingResult:
    """The last acceptable attempt, else the last usable one, else the last; with the
    iterations and time of all of them (and of the seed solves that started them)."""
    if len(attempts) == 1 and not seeds:
        return attempts[0]
    chosen = attempts[-1]
    for check in (lambda r: _acceptable(r, num_waypoints, tau_min), lambda r: r.usable):
        candidates = [r for r in attempts if check(r)]
        if candidates:
            chosen = candidates[-1]
            break
    return replace(
        chosen,
        iterations=sum(r.iterations for r in [*seeds, *attempts]),
        solve_ms=sum(r.solve_ms for r in [*seeds, *attempts]),
        retries=len(attempts) - 1,
    )


def _unit_tangents(x0: np.ndarray, waypoints: np.ndarray) -> np.ndarray:
    """t̂_k for k = 1..K−1, shape (K−1, d): numeric twin of the symbolic tangents."""
    positions = np.vstack([x0, waypoints])
    tangents = positions[2:] - positions[:-2]
    return tangents / np.sqrt(np.sum(tangents**2, axis=1, keepdims=True) + _TANGENT_EPSILON**2)


def _unit(vector: ca.SX) -> ca.SX:
    return vector / ca.sqrt(ca.sumsqr(vector) + _TANGENT_EPSILON**2)


def checked_array(name: str, value: ArrayLike, shape: tuple[int, ...]) -> np.ndarray:
    try:
        array = np.array(value, dtype=float)  # a copy of its own, which the result keeps
    except (TypeError, ValueError) as error:
        raise InvalidInputError(
            f"{name} must be a numeric array of shape {shape}: {error}"
        ) from None
    if array.shape != shape:
        if array.size == math.prod(shape) and array.ndim <= 1 and len(shape) == 1:
            array = array.reshape(shape)
        else:
            raise InvalidInputError(f"{name} must have shape {shape}, got {array.shape}")
    if not np.isfinite(array).all():
        raise InvalidInputError(f"{name} contains NaN or inf: {array.tolist()}")
    return array


def _solve_single_piece(x0, v0, waypoints, time_cost, ctrl_cost, tau_min) -> TimingResult:
    """Global optimum of the K = 1 problem in closed form.

    f(τ) = c τ + α (12 |Δ|² τ⁻³ − 12 Δ·v0 τ⁻² + 4 |v0|² τ⁻¹) with Δ = x1 − x0, so
    f'(τ) τ⁴ = c τ⁴ − 4α |v0|² τ² + 24α (Δ·v0) τ − 36α |Δ|², a quartic. The minimum over
    τ ≥ tau_min is at tau_min or at one of its real roots above tau_min.
    """
    start = time.perf_counter()
    delta = waypoints[0] - x0
    dd, dv, vv = float(delta @ delta), float(delta @ v0), float(v0 @ v0)

    def objective(tau: float) -> float:
        return time_cost * tau + ctrl_cost * (12 * dd / tau**3 - 12 * dv / tau**2 + 4 * vv / tau)

    candidates = [tau_min]
    coefficients = [time_cost, 0.0, -4 * ctrl_cost * vv, 24 * ctrl_cost * dv, -36 * ctrl_cost * dd]
    status = SolverStatus.SOLVED
    if not np.all(np.isfinite(coefficients)):  # |Δ|² overflowed: no usable answer
        status, ctrl_cost, candidates = SolverStatus.FAILED, 0.0, [math.nan]
    if ctrl_cost > 0:
        roots = np.roots(coefficients)
        candidates += [
            r.real for r in roots if abs(r.imag) < 1e-9 * max(1, abs(r)) and r.real > tau_min
        ]
    tau = min(candidates, key=objective)
    solve_ms = (time.perf_counter() - start) * 1e3
    empty = np.zeros(0)
    return TimingResult(
        x0,
        v0,
        waypoints,
        np.array([tau]),
        np.zeros((0, len(x0))),
        objective(tau),
        status,
        0,
        solve_ms,
        np.array([tau]),
        np.zeros(1),
        empty,
    )
