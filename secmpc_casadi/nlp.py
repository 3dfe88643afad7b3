"""One parameterized NLP, built once and solved many times with warm starts.

    min_z f(z, p)   s.t.  lbx ≤ z ≤ ubx,  lbg ≤ g(z, p) ≤ ubg

:class:`NlpSolver` wraps the three backends of :class:`~secmpc_casadi.options.SolverBackend`
behind one ``solve`` call returning an :class:`NlpResult` with status, iterations and
the in-process solve time. Every sub-problem (timing, waypoints, short path) uses it.

The generated SQP solver is instrumented (:mod:`secmpc_casadi.generated_sqp`): each call
reports its statistics, stops at a wall-clock time budget or a runtime iteration cap,
and returns the best iterate it saw.

Building a generated solver has two steps: generating its C source (in-process, at
construction) and compiling it (an external compiler). A solver constructed alone
compiles at once. Inside :func:`parallel_builds`, solvers only generate their source,
and the block compiles all the missing libraries in parallel when it ends, which is
how the sub-problems' ``prepare`` methods build many solvers at once::

    with parallel_builds():
        solvers = [NlpSolver(...), NlpSolver(...)]  # sources generated
    # here every library is compiled (in parallel) and loaded

:func:`deferred_builds` only collects the solvers and leaves them unbuilt (build them
later with :func:`build_all`); an unbuilt solver builds itself on its first solve.
"""

from __future__ import annotations

import contextlib
import contextvars
import ctypes
import enum
import logging
import math
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

import secmpc_casadi.codegen as codegen
import secmpc_casadi.generated_sqp as generated_sqp
from secmpc_casadi.exceptions import InvalidOptionError
from secmpc_casadi.options import NlpSolverOptions, OptimizationLevel, QpSolver, SolverBackend

logger = logging.getLogger(__name__)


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


@dataclass(frozen=True)
class NlpInputs:
    """The inputs of one solver call, in the order of the CasADi (and C) function's
    arguments ``x0, p, lbx, ubx, lbg, ubg, lam_x0, lam_g0``.

    Attributes:
        x0: initial guess of z.
        p: packed parameters.
        lbx, ubx: bounds of z (±inf: none).
        lbg, ubg: bounds of g (equal for an equality row).
        lam_x0, lam_g0: initial multipliers of the bounds and of g (zeros: none).
    """

    x0: np.ndarray
    p: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    lam_x0: np.ndarray
    lam_g0: np.ndarray

    #: Argument names of the solver function, in order.
    NAMES = ("x0", "p", "lbx", "ubx", "lbg", "ubg", "lam_x0", "lam_g0")
    #: Output names of the solver function, in order.
    OUTPUTS = ("x", "f", "g", "lam_x", "lam_g", "lam_p")

    def values(self) -> tuple[np.ndarray, ...]:
        """The arrays in argument order."""
        return tuple(np.asarray(getattr(self, name), dtype=float) for name in self.NAMES)


def _solver_options(options: NlpSolverOptions, x_is_mx: bool = False) -> tuple[str, dict]:
    # In-process solvers evaluate the NLP in CasADi's virtual machine, where an MX graph
    # of Function calls is much slower than its SX expansion (IPOPT retries of the
    # waypoints and short path: ~4x). Generated code is built from the MX graph as is,
    # unless the options ask for the expansion (see NlpSolverOptions.expand).
    generated = options.backend is SolverBackend.SQP_GENERATED
    expand = x_is_mx and (options.expand or not generated)
    # calc_lam_p off: the parameters' multipliers are never read, and computing them is
    # one more reverse sweep through the whole NLP at the end of every solve: replaying
    # logged cycles of pushing and pick-and-place with every intervention (as cold as
    # the benchmark's), the cycle's median went down by 15 % and 7 %.
    quiet = {
        "print_time": False,
        "error_on_fail": False,
        "calc_lam_p": False,
        **({"expand": True} if expand else {}),
    }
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


#: ∞-norm of the SQP step at or below which a generated solve that neither converged nor
#: hit a limit counts as :attr:`SolverStatus.STEP_TOO_SMALL`.
STEP_TOLERANCE = 1e-10


def compiled_status(
    code: int, stats: ArrayLike, x: ArrayLike, f: float, tolerance: float, cap: int
) -> SolverStatus:
    """The status of one generated-SQP call, from its C return code and statistics.

    Args:
        code: the return code of the generated function (0: no evaluation error).
        stats: the :data:`~secmpc_casadi.generated_sqp.STATS_FIELDS` of the call.
        x, f: the returned iterate and its objective.
        tolerance: the solver's primal and dual tolerance.
        cap: the iteration cap of the call.

    The rules, in order: a nonzero code or a non-finite x or f is FAILED; primal and
    dual infeasibility below the tolerance is SOLVED; a spent time budget is TIME_LIMIT;
    ``cap`` iterations is ITERATION_LIMIT; a step of at most :data:`STEP_TOLERANCE` is
    STEP_TOO_SMALL; anything else is FAILED. The C export documents the same rules.
    """
    stats = np.asarray(stats, dtype=float)
    if stats.shape != (len(generated_sqp.STATS_FIELDS),):
        raise ValueError(f"stats must have the {len(generated_sqp.STATS_FIELDS)} STATS_FIELDS")
    finite = math.isfinite(f) and bool(np.isfinite(x).all())
    return _compiled_status(code, stats.tolist(), finite, tolerance, cap)


def _compiled_status(
    code: int, stats: list[float], finite: bool, tolerance: float, cap: int
) -> SolverStatus:
    """:func:`compiled_status` of checked statistics (plain floats: this runs after every
    generated solve, and indexing a list by position is cheaper than numpy or a mapping
    of the fields); ``finite``: whether x and f are."""
    iterations, primal, dual, step_norm, _, time_limit, _, _ = stats
    if code != 0 or not finite:
        return SolverStatus.FAILED
    if primal < tolerance and dual < tolerance:
        return SolverStatus.SOLVED
    if time_limit:
        return SolverStatus.TIME_LIMIT
    if iterations >= cap:
        return SolverStatus.ITERATION_LIMIT
    if step_norm <= STEP_TOLERANCE:
        return SolverStatus.STEP_TOO_SMALL
    return SolverStatus.FAILED


def nlp_function(
    name: str, x, p, f, g, options: NlpSolverOptions, hessian: ca.Function | None = None
) -> ca.Function:
    """The ``casadi.nlpsol`` of ``min f s.t. g`` with the settings of ``options``.

    Args:
        hessian: the SQP backends' Lagrangian Hessian ``(x, p, lam_f, lam_g) ->
            hess_gamma_x_x`` (e.g. a convexified one) instead of CasADi's exact one (or
            the objective's, ``options.objective_hessian``); ignored by IPOPT.
    """
    plugin, settings = _solver_options(options, isinstance(x, ca.MX))
    if plugin == "sqpmethod":
        if hessian is not None:
            settings["hess_lag"] = hessian
        elif options.objective_hessian:
            settings["hess_lag"] = _objective_hessian(name, x, p, f, g)
    problem = {"x": x, "p": p, "f": f, "g": g}
    try:
        return ca.nlpsol(name, plugin, problem, settings)
    except RuntimeError as error:
        # An MX graph indexed by a symbolic index (the row screen's positions) has no
        # SX form: that NLP runs as the graph it is.
        if not settings.get("expand") or "eval_sx" not in str(error):
            raise
        return ca.nlpsol(name, plugin, problem, {**settings, "expand": False})


def link_flags(options: NlpSolverOptions) -> tuple[str, ...]:
    """The flags after the source that a generated solver with ``options`` links with:
    the include path and static archive of DAQP when it is the QP solver, else none."""
    if options.qp_solver is QpSolver.DAQP:
        return codegen.casadi_library_flags(QpSolver.DAQP.value)
    return ()


def generated_source(function: ca.Function) -> str:
    """The instrumented C source of an ``sqpmethod`` solver: what the generated-SQP
    backend compiles, and what :mod:`secmpc_casadi.export` writes."""
    return generated_sqp.instrument(codegen.generate_source(function), function.name())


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
        self._transcription = (x, p, f, g)
        self._hessian = hessian
        self.nx, self.np, self.ng = x.numel(), p.numel(), g.numel()
        self.function = nlp_function(name, x, p, f, g, self.options, hessian)
        self._compiled: codegen.CompiledFunction | None = None
        self._source: codegen.LibrarySource | None = None
        self._build_lock = threading.Lock()
        self.generate_s = 0.0
        if self.options.backend is SolverBackend.SQP_GENERATED:
            start = time.perf_counter()
            source = generated_source(self.function)
            self.generate_s = time.perf_counter() - start
            self._source = codegen.LibrarySource(
                name, source, self.options.optimization, link_flags(self.options)
            )
            register_build(self)

    def with_options(self, options: NlpSolverOptions, name: str | None = None) -> NlpSolver:
        """The same NLP built with other ``options`` (e.g. another backend or level)."""
        return NlpSolver(name or self.name, *self._transcription, options, self._hessian)

    @property
    def built(self) -> bool:
        """The solver is ready to solve (its library is loaded, or it needs none)."""
        return self._source is None

    @property
    def source(self) -> str | None:
        """The instrumented C source the generated-SQP backend compiles (generated anew:
        it is megabytes, and only an export needs it); ``None`` for the other backends."""
        if self.options.backend is not SolverBackend.SQP_GENERATED:
            return None
        return generated_source(self.function)

    @property
    def library_source(self) -> codegen.LibrarySource | None:
        """What is still to be compiled (``None`` once built, or for in-process backends)."""
        return self._source

    def build(self, library=None) -> None:
        """Compile (unless cached) and load the generated library; does nothing once built.

        Args:
            library: the path of the already compiled library (from
                :func:`~secmpc_casadi.codegen.compile_sources`); default: compile now.
        """
        with self._build_lock:
            if self._source is None:
                return
            if library is None:
                source = self._source
                library = codegen.compile_source(
                    source.source, self.name, source.level, source.link_flags
                )
            self._compiled = codegen.CompiledFunction(library, self.function)
            self._read_stats = self._compiled.symbol("secmpc_stats")
            self._read_stats.argtypes = [ctypes.c_int, ctypes.c_void_p]
            self._set_limits = self._compiled.symbol("secmpc_limits")
            self._set_limits.argtypes = [ctypes.c_int] + [ctypes.c_double] * 3
            self._stats = np.zeros(len(generated_sqp.STATS_FIELDS))
            self._stats_address = self._stats.ctypes.data
            self._source = None  # the source is megabytes; the library is what is needed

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
        if self._source is not None:
            self.build()  # constructed under deferred_builds and never built since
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
        self._read_stats(compiled.memory, self._stats_address)
        stats = self._stats.tolist()
        iterations, primal, _dual, _step, failed_qps, _timed_out, best, _elapsed = stats
        x, f, g, lam_x, lam_g = (out.copy() for out in compiled.outputs[:5])  # not λ_p
        f = float(f[0])
        finite = math.isfinite(f) and bool(np.isfinite(x).all())
        status = _compiled_status(code, stats, finite, self.options.tolerance, cap)
        return NlpResult(
            x,
            f,
            g,
            lam_x,
            lam_g,
            status,
            int(iterations),
            solve_ms,
            primal,
            int(failed_qps),
            int(best),
        )

    def _solve_in_process(self, values: list) -> NlpResult:
        arguments = dict(zip(NlpInputs.NAMES, values, strict=True))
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


class GeneratedFunction:
    """A CasADi function compiled to C and built like the generated solvers (in the
    enclosing :func:`parallel_builds` or :func:`deferred_builds` block, else at once):
    e.g. rows the cycle evaluates every period (:mod:`secmpc_casadi.numeric`).

    Args:
        function: the function to generate.
        on_built: called with the library's path once it is compiled (or cached).
        level: the optimization level.
    """

    def __init__(
        self,
        function: ca.Function,
        on_built: Callable[[Path], None],
        level: OptimizationLevel = codegen.DEFAULT_OPTIMIZATION,
    ) -> None:
        self.name = function.name()
        start = time.perf_counter()
        self._source: codegen.LibrarySource | None = codegen.LibrarySource(
            self.name, codegen.generate_source(function), level
        )
        self.generate_s = time.perf_counter() - start
        self._on_built = on_built
        self._build_lock = threading.Lock()

    @property
    def built(self) -> bool:
        """The library is compiled and handed over."""
        return self._source is None

    @property
    def library_source(self) -> codegen.LibrarySource | None:
        """What is still to be compiled (``None`` once built)."""
        return self._source

    def build(self, library: Path | None = None) -> None:
        """Compile (unless cached or given) and hand the library over; once only."""
        with self._build_lock:
            if self._source is None:
                return
            if library is None:
                source = self._source
                library = codegen.compile_source(source.source, self.name, source.level)
            self._on_built(Path(library))
            self._source = None


#: What :func:`build_all` builds: generated solvers and generated functions.
Buildable = NlpSolver | GeneratedFunction

_COLLECTOR: contextvars.ContextVar[list[Buildable] | None] = contextvars.ContextVar(
    "secmpc_nlp_collector", default=None
)


def register_build(item: Buildable) -> None:
    """Build ``item`` now, or leave it to the enclosing :func:`parallel_builds` or
    :func:`deferred_builds` block (of this thread)."""
    collector = _COLLECTOR.get()
    if collector is None:
        item.build()
    elif item not in collector:
        collector.append(item)


@contextlib.contextmanager
def deferred_builds() -> Iterator[list[Buildable]]:
    """Collect the generated solvers constructed in this block (of this thread) without
    compiling them; yields the list. Inside an enclosing block, they join its list too.

    Build them with :func:`build_all`; one that is never built explicitly builds itself
    on its first solve.
    """
    collected: list[Buildable] = []
    outer = _COLLECTOR.get()
    token = _COLLECTOR.set(collected)
    try:
        yield collected
    finally:
        _COLLECTOR.reset(token)
        if outer is not None:
            outer.extend(collected)


@contextlib.contextmanager
def parallel_builds(pending: Iterable[Buildable] = ()) -> Iterator[None]:
    """Generate the sources of the solvers constructed in this block, then compile the
    missing libraries in parallel and load them when it ends (see :func:`build_all`),
    together with the unbuilt solvers of ``pending``. Nested inside another
    :func:`parallel_builds` or :func:`deferred_builds`, the outermost block does the
    building."""
    outer = _COLLECTOR.get()
    if outer is not None:
        yield
        outer.extend(solver for solver in pending if solver not in outer)
        return
    with deferred_builds() as collected:
        yield
    build_all([*pending, *collected])


def build_all(solvers: Iterable[Buildable], jobs: int | None = None) -> None:
    """Build every unbuilt solver of ``solvers``: the missing libraries compile in
    parallel (at most ``jobs`` compilers, default: every usable CPU), then each solver
    loads its own. Progress goes to the ``secmpc_casadi.codegen`` logger."""
    pending = [solver for solver in solvers if not solver.built]
    if not pending:
        return
    logger.info(
        "generated %d solver sources in %.1f s",
        len(pending),
        sum(solver.generate_s for solver in pending),
    )
    libraries = codegen.compile_sources([solver.library_source for solver in pending], jobs)
    for solver, library in zip(pending, libraries, strict=True):
        solver.build(library)


class NlpFamily:
    """One transcription ``(x, p, f, g)`` whose solvers are built per options on first
    use (e.g. a generated SQP for warm solves and IPOPT for cold starts and retries).

    ``owner`` keeps the instances of two threads apart: the control path's solvers
    (``"control"``) and the background worker's (``"background"``) are different
    objects even for equal options.

    ``hessian`` is the SQP backends' Lagrangian Hessian of every solver of the family
    (see :class:`NlpSolver`); IPOPT ignores it.
    """

    def __init__(self, name: str, x, p, f, g, hessian: ca.Function | None = None) -> None:
        self.name = name
        g = type(x)(0, 1) if g is None else g
        self._transcription = (x, p, f, g)
        self.hessian = hessian
        self._solvers: dict[tuple[NlpSolverOptions, str], NlpSolver] = {}
        self.nx, self.np, self.ng = x.numel(), p.numel(), g.numel()

    @property
    def transcription(self) -> tuple:
        """The symbols ``(x, p, f, g)`` of the NLP."""
        return self._transcription

    def function(self, options: NlpSolverOptions) -> ca.Function:
        """The ``casadi.nlpsol`` for ``options``, built anew and never compiled."""
        return nlp_function(self.name, *self._transcription, options, self.hessian)

    def generated_source(self, options: NlpSolverOptions) -> str:
        """The instrumented C source that a generated-SQP solver with ``options``
        compiles (nothing is compiled here).

        Raises:
            InvalidOptionError: ``options.backend`` is not ``SQP_GENERATED``.
        """
        if options.backend is not SolverBackend.SQP_GENERATED:
            raise InvalidOptionError(
                f"{self.name}: C source exists for the backend "
                f"{SolverBackend.SQP_GENERATED.value!r} only, got {options.backend.value!r}"
            )
        return generated_source(self.function(options))

    def link_flags(self, options: NlpSolverOptions) -> tuple[str, ...]:
        """The flags a generated-SQP solver with ``options`` links with (see
        :func:`link_flags`)."""
        return link_flags(options)

    def solver(self, options: NlpSolverOptions, owner: str = "control") -> NlpSolver:
        """The solver for ``options`` and ``owner``, built (and compiled) on first use."""
        key = (options, owner)
        if key not in self._solvers:
            self._solvers[key] = NlpSolver(self.name, *self._transcription, options, self.hessian)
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
