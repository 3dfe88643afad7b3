"""The timing sub-problem: optimal delta times and waypoint velocities of a cubic spline.

Paper eq. (TimingP). Given the start state (x, ẋ) and fixed waypoints x_{1:K},

    min_{τ_{1:K}, v_{1:K−1}}  time_cost · Σ_k τ_k
                              + ctrl_cost · Σ_k ψ(x_{k−1}, v_{k−1}, x_k, v_k, τ_k)
    s.t.                      τ_k ≥ tau_min,

with x_0 = x, v_0 = ẋ, v_K = 0 and ψ the cubic piece cost of :mod:`secmpc_casadi.splines`.
``ctrl_cost`` is the paper's α. Names: ``tau`` (τ), ``vels`` (v_{1:K−1}).

Options beyond the paper (off by default):

- hard per-dof limits on |ξ̇|, |ξ̈| and |d³ξ/dt³| over the whole spline, enforced where
  each cubic piece attains its extrema: the jerk is constant per piece, the acceleration
  is linear (extrema at the knots) and the velocity is quadratic (extrema at the knots or
  at the stationary point of the piece);
- "tangent" velocities: v_k = s_k · t̂_k along the unit direction
  t̂_k = (x_{k+1} − x_{k−1}) / |x_{k+1} − x_{k−1}|, only the magnitudes s_k optimized.

One solver is built per (K, d, options) with the start state, waypoints, costs and
limit values as parameters, so one compiled solver serves every cycle. The K = 1
problem has a single decision variable τ₁, on which CasADi's ``sqpmethod`` + ``qrqp``
corrupts the heap (see ``docs/solvers.md``): it is solved in closed form instead, as the
best positive root of a quartic (or with IPOPT when limits are on).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from secmpc_casadi.exceptions import InvalidInputError, InvalidOptionError
from secmpc_casadi.nlp import NlpSolver, SolverStatus
from secmpc_casadi.options import NlpSolverOptions, SolverBackend
from secmpc_casadi.splines import CubicSpline, cubic_piece_cost_function

_TANGENT_EPSILON = 1e-9  # regularizes |x_{k+1} − x_{k−1}| for coinciding waypoints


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
        solver: backend, iteration cap and tolerance.
    """

    time_cost: float = 1.0
    ctrl_cost: float = 1.0
    tau_min: float = 0.01
    max_velocity: tuple[float, ...] | float | None = None
    max_acceleration: tuple[float, ...] | float | None = None
    max_jerk: tuple[float, ...] | float | None = None
    tangent_velocities: bool = False
    solver: NlpSolverOptions = field(default_factory=NlpSolverOptions)

    def __post_init__(self) -> None:
        _check_costs(self.time_cost, self.ctrl_cost, self.tau_min)
        for name in ("max_velocity", "max_acceleration", "max_jerk"):
            object.__setattr__(self, name, _limit_tuple(name, getattr(self, name)))

    @property
    def has_limits(self) -> bool:
        """True when any hard limit is on."""
        return any(
            limit is not None for limit in (self.max_velocity, self.max_acceleration, self.max_jerk)
        )

    def structure_key(self) -> tuple:
        """What changes the NLP's structure (not the parameter values)."""
        return (
            self.max_velocity is not None,
            self.max_acceleration is not None,
            self.max_jerk is not None,
            self.tangent_velocities,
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
        status: solver status of this solve.
        iterations: solver iterations (0 for the closed-form K = 1 case), over all attempts.
        solve_ms: in-process solver time [ms], over all attempts.
        decision: raw NLP decision vector, and its multipliers, for warm starts.
        retries: 0 normally; 1 or 2 when the first solve failed and :meth:`TimingProblem.solve`
            retried from a cold start and then with IPOPT (status is the last attempt's).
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

    @property
    def num_waypoints(self) -> int:
        """K."""
        return len(self.tau)

    @property
    def ok(self) -> bool:
        """True when the solver converged."""
        return self.status is SolverStatus.SOLVED

    def knot_velocities(self) -> np.ndarray:
        """v_{1:K} including the final zero velocity, shape (K, d)."""
        return np.vstack([self.vels, np.zeros((1, self.waypoints.shape[1]))])

    def spline(self, start_time: float = 0.0) -> CubicSpline:
        """The piece-wise cubic reference ξ* of this solution, starting at ``start_time``."""
        return CubicSpline.from_timing(
            self.x0, self.v0, self.waypoints, self.tau, self.vels, start_time
        )

    def drop_first_piece(self) -> TimingResult:
        """This solution without its first piece: the warm start after passing x_1.

        Requires K ≥ 2. The new start state is (x_1, v_1).
        """
        if self.num_waypoints < 2:
            raise InvalidInputError("cannot drop the only piece of a one-waypoint solution")
        K = self.num_waypoints
        per_knot = (len(self.decision) - K) // (K - 1)
        rows_per_piece = len(self.lam_g) // K
        keep_x = np.r_[1:K, K + per_knot : len(self.decision)]
        return replace(
            self,
            x0=self.waypoints[0].copy(),
            v0=self.vels[0].copy(),
            waypoints=self.waypoints[1:].copy(),
            tau=self.tau[1:].copy(),
            vels=self.vels[1:].copy(),
            decision=self.decision[keep_x],
            lam_x=self.lam_x[keep_x],
            lam_g=self.lam_g[rows_per_piece:],
        )


class TimingProblem:
    """The timing NLP for K remaining waypoints in d dofs, built once.

    Args:
        num_waypoints: K ≥ 1.
        dimension: d ≥ 1.
        options: costs, limits, tangent mode and solver settings.
    """

    def __init__(self, num_waypoints: int, dimension: int, options: TimingOptions | None = None):
        if not isinstance(num_waypoints, int | np.integer) or num_waypoints < 1:
            raise InvalidInputError(f"the number of waypoints K must be ≥ 1, got {num_waypoints!r}")
        if not isinstance(dimension, int | np.integer) or dimension < 1:
            raise InvalidInputError(f"the dimension d must be ≥ 1, got {dimension!r}")
        self.num_waypoints = int(num_waypoints)
        self.dimension = int(dimension)
        self.options = options or TimingOptions()
        self._closed_form = self.num_waypoints == 1 and not self.options.has_limits
        self._nlp: NlpSolver | None = None
        if not self._closed_form:
            self._build()

    # -- construction ---------------------------------------------------------------
    def _build(self) -> None:
        K, d, options = self.num_waypoints, self.dimension, self.options
        per_knot = 1 if options.tangent_velocities else d
        tau = ca.SX.sym("tau", K)
        velocity_parameters = ca.SX.sym("s" if options.tangent_velocities else "v", per_knot, K - 1)
        x0, v0 = ca.SX.sym("x0", d), ca.SX.sym("v0", d)
        waypoints = ca.SX.sym("waypoints", d, K)
        time_cost, ctrl_cost = ca.SX.sym("time_cost"), ca.SX.sym("ctrl_cost")
        limit_symbols = {
            name: ca.SX.sym(name, d)
            for name in ("max_velocity", "max_acceleration", "max_jerk")
            if getattr(options, name) is not None
        }
        positions = ca.horzcat(x0, waypoints)
        if options.tangent_velocities:
            tangents = [_unit(positions[:, k + 1] - positions[:, k - 1]) for k in range(1, K)]
            knot_velocities = [velocity_parameters[0, k - 1] * tangents[k - 1] for k in range(1, K)]
        else:
            knot_velocities = [velocity_parameters[:, k - 1] for k in range(1, K)]
        velocities = [v0, *knot_velocities, ca.SX.zeros(d)]

        piece_cost = cubic_piece_cost_function(d)
        objective = time_cost * ca.sum1(tau)
        constraints = []
        for k in range(K):
            piece = (positions[:, k], velocities[k], positions[:, k + 1], velocities[k + 1], tau[k])
            objective += ctrl_cost * piece_cost(*piece)
            constraints += _limit_constraints(*piece, limit_symbols)
        decision = ca.vertcat(tau, ca.vec(velocity_parameters))
        parameters = ca.vertcat(
            x0, v0, ca.vec(waypoints), time_cost, ctrl_cost, *limit_symbols.values()
        )
        g = ca.vertcat(*constraints) if constraints else None
        solver_options = options.solver
        if limit_symbols:  # limit rows make QPs non-convex: convexify, bound failing QPs
            solver_options = replace(
                solver_options,
                convexify=True,
                qp_max_iterations=min(solver_options.qp_max_iterations, 100),
            )
        if K == 1:
            # qrqp corrupts the heap on one-variable problems: never use it here.
            solver_options = replace(solver_options, backend=SolverBackend.IPOPT)
        name = f"timing_K{K}_d{d}" + ("_tangent" if options.tangent_velocities else "")
        if limit_symbols:
            name += "_" + "".join(key.split("_")[1][0] for key in limit_symbols)
        self._per_knot = per_knot
        self._symbols = (decision, parameters, objective, g)
        self._ipopt: NlpSolver | None = None
        self._nlp = NlpSolver(name, decision, parameters, objective, g, solver_options)

    @property
    def num_constraints(self) -> int:
        """Rows of the limit constraints g (0 without limits)."""
        return 0 if self._nlp is None else self._nlp.ng

    def decision_vector(self, tau: ArrayLike, vels: ArrayLike) -> np.ndarray:
        """The NLP decision vector of (τ, v_{1:K−1}); in tangent mode v_k is projected."""
        K, d = self.num_waypoints, self.dimension
        tau = checked_array("tau", tau, (K,))
        vels = checked_array("vels", vels, (K - 1, d))
        if self.options.tangent_velocities:
            return np.concatenate([tau, np.linalg.norm(vels, axis=1)])
        return np.concatenate([tau, vels.ravel()])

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
        as a kept reference (cost NaN, 0 iterations); multipliers default to zero."""
        tau = np.asarray(tau, dtype=float)
        vels = np.asarray(vels, dtype=float).reshape(self.num_waypoints - 1, self.dimension)
        decision = self.decision_vector(tau, vels)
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

        A warm solve that fails is retried from a cold start (same solver), then, with
        ``robust_retry``, with IPOPT, which has no hard time bound.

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
            return _solve_single_piece(x0, v0, waypoints, time_cost, ctrl_cost, tau_min)
        if warm_start is not None:
            initial, lam_x, lam_g = warm_start.decision, warm_start.lam_x, warm_start.lam_g
            initial = initial.copy()
            initial[:K] = np.maximum(initial[:K], tau_min)
        else:
            initial, lam_x, lam_g = (
                self._cold_start(x0, v0, waypoints, time_cost, ctrl_cost, tau_min),
                None,
                None,
            )
        limits = [
            np.broadcast_to(np.asarray(getattr(self.options, name)), (d,))
            for name in ("max_velocity", "max_acceleration", "max_jerk")
            if getattr(self.options, name) is not None
        ]
        parameters = np.concatenate([x0, v0, waypoints.ravel(), [time_cost, ctrl_cost], *limits])
        lbx = np.full(self._nlp.nx, -np.inf)
        ubx = np.full(self._nlp.nx, np.inf)
        lbx[:K] = tau_min
        if self.options.max_velocity is not None:
            bound = np.tile(limits[0], K - 1)
            if self.options.tangent_velocities:  # |s_k t̂_k,i| ≤ V_i  ⟺  |s_k| ≤ min_i V_i/|t̂_k,i|
                tangents = np.abs(_unit_tangents(x0, waypoints))
                bound = np.min(limits[0] / np.maximum(tangents, 1e-12), axis=1)
            lbx[K:], ubx[K:] = -bound, bound
        ng = self._nlp.ng
        bounds = (lbx, ubx, np.full(ng, -np.inf), np.zeros(ng))
        budget = {"time_budget_s": time_budget_s}
        first = self._robust_nlp() if robust_only else self._nlp
        result = first.solve(initial, parameters, *bounds, lam_x, lam_g, **budget)
        retries, solve_ms, iterations = 0, result.solve_ms, result.iterations
        if not robust_only and not _usable(result, K, tau_min) and warm_start is not None:
            # A warm SQP can step out of τ ≥ τ_min on an indefinite QP; start over cold.
            retries += 1
            cold = self._cold_start(x0, v0, waypoints, time_cost, ctrl_cost, tau_min)
            result = self._nlp.solve(cold, parameters, *bounds, **budget)
            solve_ms, iterations = solve_ms + result.solve_ms, iterations + result.iterations
        robust = self._nlp.options.backend is not SolverBackend.IPOPT and robust_retry
        if not robust_only and robust and not _usable(result, K, tau_min):
            retries += 1
            result = self._robust_nlp().solve(initial, parameters, *bounds, lam_x, lam_g)
            solve_ms, iterations = solve_ms + result.solve_ms, iterations + result.iterations
        decision = result.x
        tau = decision[:K].copy()
        vels = self._velocities(decision, x0, waypoints)
        return TimingResult(
            x0,
            v0,
            waypoints,
            tau,
            vels,
            result.f,
            result.status,
            iterations,
            solve_ms,
            decision,
            result.lam_x,
            result.lam_g,
            retries,
        )

    def prepare_robust(self) -> None:
        """Build the IPOPT solver now (before a background thread may need it)."""
        if self._nlp is not None:
            self._robust_nlp()

    def _robust_nlp(self) -> NlpSolver:
        """IPOPT on the same NLP, built on first need: the last resort of :meth:`solve`."""
        if self._ipopt is None:
            options = replace(self._nlp.options, backend=SolverBackend.IPOPT)
            self._ipopt = NlpSolver(self._nlp.name + "_ipopt", *self._symbols, options)
        return self._ipopt

    def _velocities(self, decision: np.ndarray, x0: np.ndarray, waypoints: np.ndarray):
        K = self.num_waypoints
        parameters = decision[K:].reshape(K - 1, self._per_knot)
        if not self.options.tangent_velocities:
            return parameters.copy()
        return parameters * _unit_tangents(x0, waypoints)

    def _cold_start(self, x0, v0, waypoints, time_cost, ctrl_cost, tau_min) -> np.ndarray:
        """τ_k from the rest-to-rest optimum of each piece, τ = (36 α |Δ|² / c)^{1/4},
        and central-difference velocities v_k = (x_{k+1} − x_{k−1}) / (τ_k + τ_{k+1})."""
        positions = np.vstack([x0, waypoints])
        distances = np.sum(np.diff(positions, axis=0) ** 2, axis=1)
        tau = np.maximum((36.0 * ctrl_cost * distances / time_cost) ** 0.25, 10 * tau_min)
        velocities = central_velocities(x0, waypoints, tau)
        if self.options.tangent_velocities:
            speeds = np.sum(velocities * _unit_tangents(x0, waypoints), axis=1)
            return np.concatenate([tau, speeds])
        if self.options.max_velocity is not None:
            bound = np.asarray(self.options.max_velocity)
            velocities = np.clip(velocities, -0.9 * bound, 0.9 * bound)
        return np.concatenate([tau, velocities.ravel()])


def central_velocities(x0: np.ndarray, waypoints: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Initial waypoint velocities v_k = (x_{k+1} − x_{k−1}) / (τ_k + τ_{k+1}), shape (K−1, d)."""
    positions = np.vstack([x0, waypoints])
    return (positions[2:] - positions[:-2]) / (tau[:-1] + tau[1:])[:, None]


def _usable(result, num_waypoints: int, tau_min: float) -> bool:
    """A solve whose iterate can be used: converged or capped, finite, τ ≥ τ_min."""
    return (
        result.status in (SolverStatus.SOLVED, SolverStatus.ITERATION_LIMIT)
        and bool(np.all(np.isfinite(result.x)))
        and bool(np.all(result.x[:num_waypoints] >= tau_min - 1e-9))
    )


def _unit_tangents(x0: np.ndarray, waypoints: np.ndarray) -> np.ndarray:
    """t̂_k for k = 1..K−1, shape (K−1, d): numeric twin of the symbolic tangents."""
    positions = np.vstack([x0, waypoints])
    tangents = positions[2:] - positions[:-2]
    return tangents / np.sqrt(np.sum(tangents**2, axis=1, keepdims=True) + _TANGENT_EPSILON**2)


def _unit(vector: ca.SX) -> ca.SX:
    return vector / ca.sqrt(ca.sumsqr(vector) + _TANGENT_EPSILON**2)


def _limit_constraints(x0, v0, x1, v1, tau, limits: dict) -> list:
    """Rows g ≤ 0 enforcing the limits at each extremum of one cubic piece.

    Jerk 6a is constant; acceleration 2b + 6a t is extremal at t ∈ {0, τ}; both are
    multiplied by a power of τ to stay polynomial. Velocity is quadratic in t: in
    Bernstein form over s = t/τ its control points are (v0, P1, v1) with
    P1 = 3 (x1 − x0)/τ − v0 − v1, its stationary point is s* = (v0 − P1)/(v0 − 2 P1 + v1),
    and the row is active only when s* lies inside (0, 1); the knot velocities are
    limited separately (bounds on v_{1:K−1}; v_0 is measured, not decided).
    """
    rows = []
    delta = x1 - x0
    if "max_jerk" in limits:
        jerk_times_tau3 = 6.0 * (-2.0 * delta + tau * (v0 + v1))
        bound = limits["max_jerk"] * tau**3
        rows += [jerk_times_tau3 - bound, -jerk_times_tau3 - bound]
    if "max_acceleration" in limits:
        start_times_tau2 = 2.0 * (3.0 * delta - tau * (v1 + 2.0 * v0))
        end_times_tau2 = -6.0 * delta + tau * (4.0 * v1 + 2.0 * v0)
        bound = limits["max_acceleration"] * tau**2
        rows += [
            start_times_tau2 - bound,
            -start_times_tau2 - bound,
            end_times_tau2 - bound,
            -end_times_tau2 - bound,
        ]
    if "max_velocity" in limits:
        control = 3.0 * delta / tau - v0 - v1
        curvature = v0 - 2.0 * control + v1
        safe = ca.if_else(ca.fabs(curvature) > 1e-12, curvature, 1.0)
        s = (v0 - control) / safe
        inside = ca.logic_and(ca.fabs(curvature) > 1e-12, ca.logic_and(s > 0, s < 1))
        extremum = (1 - s) ** 2 * v0 + 2 * s * (1 - s) * control + s**2 * v1
        extremum = ca.if_else(inside, extremum, 0.0)
        bound = limits["max_velocity"]
        rows += [extremum - bound, -extremum - bound]
    return rows


def checked_array(name: str, value: ArrayLike, shape: tuple[int, ...]) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise InvalidInputError(
            f"{name} must be a numeric array of shape {shape}: {error}"
        ) from None
    if array.shape != shape:
        if array.size == math.prod(shape) and array.ndim <= 1 and len(shape) == 1:
            array = array.reshape(shape)
        else:
            raise InvalidInputError(f"{name} must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise InvalidInputError(f"{name} contains NaN or inf: {array.tolist()}")
    return array.copy()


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
