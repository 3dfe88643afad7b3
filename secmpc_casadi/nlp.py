"""One parameterized NLP, built once and solved many times with warm starts.

    min_z f(z, p)   s.t.  lbx ≤ z ≤ ubx,  lbg ≤ g(z, p) ≤ ubg

:class:`NlpSolver` wraps the three backends of :class:`~secmpc_casadi.options.SolverBackend`
behind one ``solve`` call returning an :class:`NlpResult` with status, iterations and
the in-process solve time. Every sub-problem (timing, waypoints, short path) uses it.

The generated SQP solver keeps its iteration counter and convergence measures in local
C variables; :func:`_instrument_sqp_source` adds a small exported statistics buffer to
the generated source so that status and iterations can be reported per call.
"""

from __future__ import annotations

import ctypes
import enum
import re
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

import secmpc_casadi.codegen as codegen
from secmpc_casadi.exceptions import CodegenError
from secmpc_casadi.options import NlpSolverOptions, SolverBackend


class SolverStatus(enum.Enum):
    """Outcome of one solver call.

    Attributes:
        SOLVED: converged to the tolerance.
        ITERATION_LIMIT: stopped at the iteration cap; the last iterate is returned.
        STEP_TOO_SMALL: the SQP step vanished before the tolerance was met.
        INFEASIBLE: the solver detected local infeasibility.
        FAILED: any other failure (QP failure, NaN, evaluation error).
    """

    SOLVED = "solved"
    ITERATION_LIMIT = "iteration_limit"
    STEP_TOO_SMALL = "step_too_small"
    INFEASIBLE = "infeasible"
    FAILED = "failed"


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

    @property
    def ok(self) -> bool:
        """True when the solver converged."""
        return self.status is SolverStatus.SOLVED


_STATS_SIZE = 5  # iterations, primal inf, dual inf, step norm, failed QPs


def _instrument_sqp_source(source: str, name: str) -> str:
    """Add ``<name>_secmpc_stats(double*)`` to generated ``sqpmethod`` C code.

    The patch records, each time the SQP loop evaluates its convergence criteria,
    the iteration count, primal and dual infeasibility and step norm, and counts QP
    failures. Raises :class:`CodegenError` if the generated code has an unknown shape
    (another CasADi version); pin CasADi or use ``SolverBackend.SQP`` then.
    """
    check = re.search(r"\n(\s*)dx_norminf = casadi_norm_inf\(\d+, d->dx\);\n", source)
    qp_call = re.search(r"\n(\s*)ret = casadi_f\d+\(d->arg, d->res, d->iw, d->w, 0\);\n", source)
    start = re.search(r"  casadi_int iter_count=0, ls_iter=0;\n", source)
    if not (check and qp_call and start):
        raise CodegenError(
            f"unexpected generated sqpmethod code for {name} (CasADi {ca.__version__}); "
            "use SolverBackend.SQP or a CasADi version listed in pyproject.toml"
        )
    record = (
        f"{check.group(0)}{check.group(1)}secmpc_stats[0] = iter_count; "
        f"secmpc_stats[1] = pr_inf; secmpc_stats[2] = du_inf; "
        f"secmpc_stats[3] = dx_norminf;\n"
    )
    qp_failure = f"{qp_call.group(0)}{qp_call.group(1)}if (ret) secmpc_stats[4] += 1;\n"
    reset = f"{start.group(0)}  casadi_clear(secmpc_stats, {_STATS_SIZE});\n"
    patched = source
    for match, replacement in ((start, reset), (qp_call, qp_failure), (check, record)):
        patched = patched.replace(match.group(0), replacement, 1)
    header = (
        f"static casadi_real secmpc_stats[{_STATS_SIZE}];\n"
        f"CASADI_SYMBOL_EXPORT void {name}_secmpc_stats(casadi_real* out) "
        f"{{ casadi_copy(secmpc_stats, {_STATS_SIZE}, out); }}\n"
    )
    # After the helper definitions (casadi_copy) and before the solver body.
    anchor = patched.index("/* " + name + ":(")
    return patched[:anchor] + header + patched[anchor:]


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
        return "ipopt", {**settings, **options.raw_options}
    settings = {
        **quiet,
        "qpsol": "qrqp",
        "hessian_approximation": "exact",
        "max_iter": options.max_iterations,
        "tol_pr": options.tolerance,
        "tol_du": options.tolerance,
        "print_header": False,
        "print_iteration": False,
        "print_status": False,
        "qpsol_options": {
            "print_iter": False,
            "print_header": False,
            "error_on_fail": False,
            "max_iter": options.qp_max_iterations,
        },
    }
    if options.convexify:
        settings["convexify_strategy"] = "eigen-clip"
    return "sqpmethod", {**settings, **options.raw_options}


_CASADI_STATUS = {
    "Solve_Succeeded": SolverStatus.SOLVED,
    "Solved_To_Acceptable_Level": SolverStatus.SOLVED,
    "Maximum_Iterations_Exceeded": SolverStatus.ITERATION_LIMIT,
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
    """

    def __init__(
        self,
        name: str,
        x: ca.SX,
        p: ca.SX,
        f: ca.SX,
        g: ca.SX | None = None,
        options: NlpSolverOptions | None = None,
    ):
        self.name = name
        self.options = options or NlpSolverOptions()
        g = ca.SX(0, 1) if g is None else g
        self.nx, self.np, self.ng = x.numel(), p.numel(), g.numel()
        plugin, settings = _solver_options(self.options, isinstance(x, ca.MX))
        if self.options.objective_hessian and plugin == "sqpmethod":
            settings["hess_lag"] = _objective_hessian(name, x, p, f, g)
        self.function = ca.nlpsol(name, plugin, {"x": x, "p": p, "f": f, "g": g}, settings)
        self._compiled: codegen.CompiledFunction | None = None
        if self.options.backend is SolverBackend.SQP_GENERATED:
            source = _instrument_sqp_source(codegen.generate_source(self.function), name)
            library = codegen.compile_source(source, name)
            self._compiled = codegen.CompiledFunction(library, self.function)
            self._read_stats = self._compiled.symbol("secmpc_stats")
            self._read_stats.argtypes = [ctypes.c_void_p]
            self._stats = np.zeros(_STATS_SIZE)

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
    ) -> NlpResult:
        """Solve from initial guess ``x0`` (and multipliers, if given) at parameters ``p``."""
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
            return self._solve_compiled(values)
        return self._solve_in_process(values)

    def _solve_compiled(self, values: list) -> NlpResult:
        compiled = self._compiled
        for buffer, value in zip(compiled.inputs, values, strict=True):
            if buffer.size:
                buffer[:] = value
        start = time.perf_counter()
        code = compiled()
        solve_ms = (time.perf_counter() - start) * 1e3
        self._read_stats(self._stats.ctypes.data)
        iterations, primal, dual, step, _failed_qps = self._stats
        x, f, g, lam_x, lam_g, _lam_p = (np.array(out) for out in compiled.outputs)
        tolerance = self.options.tolerance
        if code != 0 or not np.all(np.isfinite(x)) or not np.isfinite(f[0]):
            status = SolverStatus.FAILED
        elif primal < tolerance and dual < tolerance:
            status = SolverStatus.SOLVED
        elif iterations >= self.options.max_iterations:
            status = SolverStatus.ITERATION_LIMIT
        elif step <= 1e-10:
            status = SolverStatus.STEP_TOO_SMALL
        else:
            status = SolverStatus.FAILED
        return NlpResult(
            x, float(f[0]), g, lam_x, lam_g, status, int(iterations), solve_ms, float(primal)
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
        primal = _max_violation(x, g, *values[2:6])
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
    use (e.g. a generated SQP for warm solves and IPOPT for cold starts and retries)."""

    def __init__(self, name: str, x, p, f, g) -> None:
        self.name = name
        self._transcription = (x, p, f, g)
        self._solvers: dict[NlpSolverOptions, NlpSolver] = {}

    def solver(self, options: NlpSolverOptions) -> NlpSolver:
        """The solver for ``options``, built (and compiled) on first use."""
        if options not in self._solvers:
            self._solvers[options] = NlpSolver(self.name, *self._transcription, options)
        return self._solvers[options]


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


def _max_violation(x, g, lbx, ubx, lbg, ubg) -> float:
    violation = [np.maximum(np.asarray(lbx) - x, 0), np.maximum(x - np.asarray(ubx), 0)]
    if len(g):
        violation += [np.maximum(np.asarray(lbg) - g, 0), np.maximum(g - np.asarray(ubg), 0)]
    return float(max((np.max(v) for v in violation if v.size), default=0.0))
