"""One parameterized NLP, built once and solved many times with warm starts.

    min_z f(z, p)   s.t.  lbx ≤ z ≤ ubx,  lbg ≤ g(z, p) ≤ ubg

:class:`NlpSolver` wraps the three backends of :class:`~secmpc_casadi.options.SolverBackend`
behind one ``solve`` call returning an :class:`NlpResult` with status, iterations and
the in-process solve time. Every sub-problem (timing, waypoints, short path) uses it.

The generated SQP solver is instrumented (:mod:`secmpc_casadi.generated_sqp`): each call
reports its statistics, stops at a wall-clock time budget or a runtime iteration cap,
and returns the best iterate it saw.
"""

from __future__ import annotations

import ctypes
import enum
import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

import secmpc_casadi.codegen as codegen
import secmpc_casadi.generated_sqp as generated_sqp
from secmpc_casadi.options import NlpSolverOptions, QpSolver, SolverBackend


class SolverStatus(enum.Enum):
    """Outcome of one solver call.

    Attributes:
        SOLVED: converged to the tolerance.
        ITERATION_LIMIT: stopped at the iteration cap; the best iterate is returned.
        TIME_LIMIT: stopped when the time budget was spent; the best iterate is returned.
        STEP_TOO_SMALL: the SQP step vanished before the tolerance was met.
        INFEASIBLE: the solver detected local infeasibility.
        FAILED: any other failure (QP failure, NaN, evaluation error).
        CONSTRAINT_VIOLATION: the caller's own check of the returned iterate found a
            constraint broken beyond its acceptance tolerance (e.g. a hard limit of the
            timing spline); whatever the solver said, the iterate is not usable.
    """

    SOLVED = "solved"
    ITERATION_LIMIT = "iteration_limit"
    TIME_LIMIT = "time_limit"
    STEP_TOO_SMALL = "step_too_small"
    INFEASIBLE = "infeasible"
    FAILED = "failed"
    CONSTRAINT_VIOLATION = "constraint_violation"


@dataclass(frozen=True)
class NlpResult:
    """Solution of one call.

    Attributes:
        x: primal solution z (or the last iterate).
        f: objective value at x.
        g: constraint values at x.
        lam_x, lam_g: multipliers of the bounds and constraints (for warm starts).
        status: see :class:`SolverStatus`.
        iterations: SQP or interior-point iterations of this call.
        solve_ms: wall time of the solver call [ms].
        primal_infeasibility: ∞-norm of the bound and constraint violation at x.
        failed_qps: QPs of the SQP that failed (generated SQP only; 0 otherwise).
        best_iteration: the iteration whose iterate was returned (generated SQP: the
            best one; otherwise the last).
    """

    x: np.ndarray
    f: float
    g: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    status: SolverStatus
    iterations: int
    solve_ms: float
    primal_infeasibility: float
    failed_qps: int = 0
    best_iteration: int = -1

    @property
    def ok(self) -> bool:
        """True when the solver converged."""
        return self.status is SolverStatus.SOLVED


def _solver_options(options: NlpSolverOptions, x_is_mx: bool = False) -> tuple[str, dict]:
    # In-process solvers evaluate the NLP in CasADi's virtual machine, where an MX graph
    # of Function calls is much slower than its SX expansion (IPOPT retries of the
    # waypoints and short path: ~4x). Generated code is built from the MX graph as is.
    expand = x_is_mx and options.backend is not SolverBackend.SQP_GENERATED
    quiet = {"print_time": False, "error_on_fail": False, **({"expand": True} if expand else {})}
    if options.backend is SolverBackend.IPOPT:
        settings = {
            **quiet,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.max_iter": options.max_iterations,
            "ipopt.tol": options.tolerance,
            "ipopt.constr_viol_tol": options.tolerance,
        }
        if options.time_budget_s is not None:
            settings["ipopt.max_wall_time"] = options.time_budget_s
        return "ipopt", {**settings, **options.raw_options}
    if options.qp_solver is QpSolver.DAQP:
        qp_options = {"error_on_fail": False, "daqp": {"iter_limit": options.qp_max_iterations}}
    else:
        qp_options = {
            "print_iter": False,
            "print_header": False,
            "error_on_fail": False,
            "max_iter": options.qp_max_iterations,
        }
    settings = {
        **quiet,
        "qpsol": options.qp_solver.value,
        "hessian_approximation": "exact",
        "max_iter": options.max_iterations,
        "tol_pr": options.tolerance,
        "tol_du": options.tolerance,
        "print_header": False,
        "print_iteration": False,
        "print_status": False,
        "qpsol_options": qp_options,
    }
    if options.convexify:
        settings["convexify_strategy"] = "eigen-clip"
    return "sqpmethod", {**settings, **options.raw_options}


_CASADI_STATUS = {
    "Solve_Succeeded": SolverStatus.SOLVED,
    "Solved_To_Acceptable_Level": SolverStatus.SOLVED,
    "Maximum_Iterations_Exceeded": SolverStatus.ITERATION_LIMIT,
    "Maximum_WallTime_Exceeded": SolverStatus.TIME_LIMIT,
    "Maximum_CpuTime_Exceeded": SolverStatus.TIME_LIMIT,
    "Search_Direction_Becomes_Too_Small": SolverStatus.STEP_TOO_SMALL,
    "Infeasible_Problem_Detected": SolverStatus.INFEASIBLE,
}


class NlpSolver:
    """A parameterized NLP built once with one backend.

    Args:
        name: C identifier of the solver (also the cache file prefix).
        x: decision variables z (SX column).
        p: parameters (SX column).
        f: objective (SX scalar).
        g: constraints (SX column, may be empty).
        options: backend, iteration cap and tolerance.
        hessian: the SQP backends' Lagrangian Hessian ``(x, p, lam_f, lam_g) ->
            hess_gamma_x_x`` (e.g. a convexified one), instead of CasADi's exact one;
            ignored by IPOPT.
    """

    def __init__(
        self,
        name: str,
        x: ca.SX,
        p: ca.SX,
        f: ca.SX,
        g: ca.SX | None = None,
        options: NlpSolverOptions | None = None,
        hessian: ca.Function | None = None,
    ):
        self.name = name
        self.options = options or NlpSolverOptions()
        g = ca.SX(0, 1) if g is None else g
        self.nx, self.np, self.ng = x.numel(), p.numel(), g.numel()
        plugin, settings = _solver_options(self.options, isinstance(x, ca.MX))
        if plugin == "sqpmethod":
            if hessian is not None:
                settings["hess_lag"] = hessian
            elif self.options.objective_hessian:
                settings["hess_lag"] = _objective_hessian(name, x, p, f, g)
        self.function = ca.nlpsol(name, plugin, {"x": x, "p": p, "f": f, "g": g}, settings)
        self._compiled: codegen.CompiledFunction | None = None
        if self.options.backend is SolverBackend.SQP_GENERATED:
            source = generated_sqp.instrument(codegen.generate_source(self.function), name)
            daqp = self.options.qp_solver is QpSolver.DAQP
            flags = codegen.casadi_library_flags("daqp") if daqp else ()
            library = codegen.compile_source(source, name, flags)
            self._compiled = codegen.CompiledFunction(library, self.function)
            self._read_stats = self._compiled.symbol("secmpc_stats")
            self._read_stats.argtypes = [ctypes.c_int, ctypes.c_void_p]
            self._set_limits = self._compiled.symbol("secmpc_limits")
            self._set_limits.argtypes = [ctypes.c_int] + [ctypes.c_double] * 3
            self._stats = np.zeros(len(generated_sqp.STATS_FIELDS))

    def solve(
        self,
        x0: ArrayLike,
        p: ArrayLike,
        lbx: ArrayLike,
        ubx: ArrayLike,
        lbg: ArrayLike | None = None,
        ubg: ArrayLike | None = None,
        lam_x0: ArrayLike | None = None,
        lam_g0: ArrayLike | None = None,
        *,
        max_iterations: int | None = None,
        time_budget_s: float | None = None,
        best_tolerance: float | None = None,
    ) -> NlpResult:
        """Solve from initial guess ``x0`` (and multipliers, if given) at parameters ``p``.

        Args:
            max_iterations: a lower iteration cap for this call (generated SQP only;
                the options' cap is compiled in and is the most any call may take).
            time_budget_s: the wall-clock budget of this call [s] (default: the
                options'; generated SQP only, IPOPT takes the options' at build time).
            best_tolerance: primal infeasibility below which the generated SQP compares
                iterates by objective when it returns the best one (default: the
                options' tolerance).
        """
        empty = np.zeros(0)
        values = [
            x0,
            p,
            lbx,
            ubx,
            empty if lbg is None else lbg,
            empty if ubg is None else ubg,
            np.zeros(self.nx) if lam_x0 is None else lam_x0,
            np.zeros(self.ng) if lam_g0 is None else lam_g0,
        ]
        if self._compiled is not None:
            cap = self.options.max_iterations
            if max_iterations is not None:
                cap = min(cap, int(max_iterations))
            budget = self.options.time_budget_s if time_budget_s is None else time_budget_s
            tolerance = self.options.tolerance if best_tolerance is None else best_tolerance
            return self._solve_compiled(values, cap, budget, tolerance)
        return self._solve_in_process(values)

    def _solve_compiled(
        self, values: list, cap: int, budget_s: float | None, best_tolerance: float
    ) -> NlpResult:
        compiled = self._compiled
        for buffer, value in zip(compiled.inputs, values, strict=True):
            if buffer.size:
                buffer[:] = value
        budget = budget_s if budget_s is not None and math.isfinite(budget_s) else 0.0
        self._set_limits(compiled.memory, budget, float(cap), best_tolerance)
        start = time.perf_counter()
        code = compiled()
        solve_ms = (time.perf_counter() - start) * 1e3
        self._read_stats(compiled.memory, self._stats.ctypes.data)
        iterations, primal, dual, step, failed_qps, timed_out, best, _elapsed = self._stats
        x, f, g, lam_x, lam_g, _lam_p = (np.array(out) for out in compiled.outputs)
        tolerance = self.options.tolerance
        if code != 0 or not np.all(np.isfinite(x)) or not np.isfinite(f[0]):
            status = SolverStatus.FAILED
        elif primal < tolerance and dual < tolerance:
            status = SolverStatus.SOLVED
        elif timed_out:
            status = SolverStatus.TIME_LIMIT
        elif iterations >= cap:
            status = SolverStatus.ITERATION_LIMIT
        elif step <= 1e-10:
            status = SolverStatus.STEP_TOO_SMALL
        else:
            status = SolverStatus.FAILED
        return NlpResult(
            x,
            float(f[0]),
            g,
            lam_x,
            lam_g,
            status,
            int(iterations),
            solve_ms,
            float(primal),
            int(failed_qps),
            int(best),
        )

    def _solve_in_process(self, values: list) -> NlpResult:
        names = ["x0", "p", "lbx", "ubx", "lbg", "ubg", "lam_x0", "lam_g0"]
        arguments = dict(zip(names, values, strict=True))
        start = time.perf_counter()
        try:
            solution = self.function(**arguments)
        except RuntimeError:
            solution = None
        solve_ms = (time.perf_counter() - start) * 1e3
        stats = self.function.stats()
        if solution is None:
            nan = np.full(self.nx, np.nan)
            return NlpResult(
                nan,
                float("nan"),
                np.full(self.ng, np.nan),
                np.zeros(self.nx),
                np.zeros(self.ng),
                SolverStatus.FAILED,
                int(stats.get("iter_count", 0)),
                solve_ms,
                float("inf"),
            )
        x = np.array(solution["x"]).ravel()
        g = np.array(solution["g"]).ravel()
        status = _CASADI_STATUS.get(stats.get("return_status", ""), SolverStatus.FAILED)
        if not np.all(np.isfinite(x)):
            status = SolverStatus.FAILED
        primal = max_violation(x, g, *values[2:6])
        return NlpResult(
            x,
            float(solution["f"]),
            g,
            np.array(solution["lam_x"]).ravel(),
            np.array(solution["lam_g"]).ravel(),
            status,
            int(stats.get("iter_count", 0)),
            solve_ms,
            primal,
        )


class NlpFamily:
    """One transcription ``(x, p, f, g)`` whose solvers are built per options on first
    use (e.g. a generated SQP for warm solves and IPOPT for cold starts and retries).

    ``owner`` keeps the instances of two threads apart: the control path's solvers
    (``"control"``) and the background worker's (``"background"``) are different
    objects even for equal options.
    """

    def __init__(self, name: str, x, p, f, g) -> None:
        self.name = name
        self._transcription = (x, p, f, g)
        self._solvers: dict[tuple[NlpSolverOptions, str], NlpSolver] = {}

    def solver(self, options: NlpSolverOptions, owner: str = "control") -> NlpSolver:
        """The solver for ``options`` and ``owner``, built (and compiled) on first use."""
        key = (options, owner)
        if key not in self._solvers:
            self._solvers[key] = NlpSolver(self.name, *self._transcription, options)
        return self._solvers[key]


def _objective_hessian(name: str, x, p, f, g) -> ca.Function:
    """``hess_lag`` for sqpmethod: σ ∇²f, the constraints' curvature dropped."""
    symbol = type(x)
    sigma = symbol.sym("lam_f")
    multipliers = symbol.sym("lam_g", g.numel())
    hessian = sigma * ca.hessian(f, x)[0]
    return ca.Function(
        f"{name}_objective_hessian",
        [x, p, sigma, multipliers],
        [hessian],
        ["x", "p", "lam_f", "lam_g"],
        ["hess_gamma_x_x"],
    )


def max_violation(x, g, lbx, ubx, lbg, ubg) -> float:
    violation = [np.maximum(np.asarray(lbx) - x, 0), np.maximum(x - np.asarray(ubx), 0)]
    if len(g):
        violation += [np.maximum(np.asarray(lbg) - g, 0), np.maximum(g - np.asarray(ubg), 0)]
    return float(max((np.max(v) for v in violation if v.size), default=0.0))
