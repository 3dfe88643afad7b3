"""Options of the sub-problem solvers, as frozen dataclasses validated once."""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from secmpc_casadi.exceptions import InvalidOptionError


class SolverBackend(enum.Enum):
    """How a sub-problem NLP is solved.

    Attributes:
        SQP_GENERATED: CasADi ``sqpmethod`` with the sparse active-set QP ``qrqp`` and
            the exact Hessian, generated to C, compiled, cached on disk and called
            through ctypes. The default: fastest for warm-started cycles.
        SQP: the same SQP method run by CasADi's in-process virtual machine (no
            compiler needed; slower per call).
        IPOPT: CasADi's IPOPT interface in-process: slower, robust from cold starts.
    """

    SQP_GENERATED = "sqp-generated"
    SQP = "sqp"
    IPOPT = "ipopt"


class QpSolver(enum.Enum):
    """The QP solver inside the SQP backends (``SQP_GENERATED``, ``SQP``).

    Attributes:
        QRQP: CasADi's sparse active-set ``qrqp``: self-contained generated code; the
            default, fastest on the small warm-started QPs of the cycle.
        DAQP: the dense dual active-set solver DAQP (shipped with the CasADi wheel; the
            generated solver links its static library). Robust on the degenerate,
            LP-like QPs of problems with many active inequality rows (the timing problem
            with hard limits); needs a positive definite Hessian.
    """

    QRQP = "qrqp"
    DAQP = "daqp"


class OptimizationLevel(enum.Enum):
    """The C compiler's optimization level of a generated solver (part of its cache key).

    Attributes:
        O0: no optimization (fastest compile, slow solves; for debugging).
        O1: about 30 % less compiler time than ``-O2`` on the pushing task's solvers,
            4–25 % slower solves of its waypoints and short path (``docs/solvers.md``).
        O2: the default.
        O3: more inlining and vectorization.
    """

    O0 = "-O0"
    O1 = "-O1"
    O2 = "-O2"
    O3 = "-O3"


def check_positive_or_none(name: str, value: object, unit: str = "") -> None:
    """Raise :class:`InvalidOptionError` naming option ``name`` unless ``value`` is
    ``None`` or a finite positive number (``unit``, e.g. ``" [s]"``, goes in the message)."""
    if value is None:
        return
    if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
        raise InvalidOptionError(f"{name} must be positive or None{unit}, got {value!r}")


def _frozen_mapping(mapping: Mapping[str, Any] | None) -> Mapping[str, Any]:
    return MappingProxyType(dict(mapping or {}))


@dataclass(frozen=True)
class NlpSolverOptions:
    """Solver settings shared by the sub-problems.

    Attributes:
        backend: which solver runs the NLP, see :class:`SolverBackend`.
        max_iterations: per-call iteration cap; a capped call returns the last iterate
            with status ``ITERATION_LIMIT``. Bounds the compute time of a cycle.
        tolerance: primal and dual infeasibility tolerance (∞-norm) of convergence.
        convexify: clip negative eigenvalues of the SQP Hessian (``eigen-clip``); needed
            when constraints make QPs non-convex and ``qrqp`` would fail on them.
        qp_solver: the QP solver inside the SQP, see :class:`QpSolver`.
        qp_max_iterations: iteration cap of each QP inside the SQP; bounds the time a
            failing QP can cost.
        objective_hessian: SQP only: use the Hessian of the objective alone (constraint
            curvature dropped, a Gauss–Newton-like SQP). Always positive semi-definite
            for least-squares objectives, so ``qrqp`` never sees an indefinite QP; the
            price is linear convergence when constraints are curved and active.
        time_budget_s: wall-clock budget of one call [s], ``None`` for none. The
            generated SQP checks it after every iteration and starts the next one only
            if the time spent plus the last iteration's duration fits in it (the first
            iteration always runs), else returns its best iterate with status
            ``TIME_LIMIT``; IPOPT stops at ``max_wall_time``; the in-process SQP has no
            budget.
        optimization: generated SQP only: the C compiler's optimization level (part of
            the cache key), see :class:`OptimizationLevel`.
        expand: generated SQP only: generate the solver from the NLP expanded to scalar
            operations (SX), with its subexpressions shared across the whole NLP, instead
            of from the MX graph of Function calls. An MX graph gets a derivative function
            per called function and direction count (the pick-and-place waypoints: one
            forward-over-adjoint Hessian function per phase function, each with its own
            copy of the kinematics): 1.29 MB of machine code for four waypoints, against
            0.43 MB expanded. A solve runs its whole library once per iteration, so a
            library that does not stay in the core's cache between cycles costs more
            than its operations. Off by default: a map over steps (the short path) gets
            larger expanded, and no faster.
        raw_options: passed unchanged to ``casadi.nlpsol`` (e.g. ``{"ipopt.mu_init":
            1e-3}``); overrides what this class sets.
    """

    backend: SolverBackend = SolverBackend.SQP_GENERATED
    max_iterations: int = 50
    tolerance: float = 1e-8
    convexify: bool = False
    qp_solver: QpSolver = QpSolver.QRQP
    qp_max_iterations: int = 1000
    objective_hessian: bool = False
    time_budget_s: float | None = None
    optimization: OptimizationLevel = OptimizationLevel.O2
    expand: bool = False
    raw_options: Mapping[str, Any] = field(default_factory=dict, hash=False)

    def __post_init__(self) -> None:
        if not isinstance(self.backend, SolverBackend):
            try:
                object.__setattr__(self, "backend", SolverBackend(self.backend))
            except ValueError:
                valid = ", ".join(repr(b.value) for b in SolverBackend)
                raise InvalidOptionError(
                    f"backend must be one of {valid}, got {self.backend!r}"
                ) from None
        if not isinstance(self.qp_solver, QpSolver):
            try:
                object.__setattr__(self, "qp_solver", QpSolver(self.qp_solver))
            except ValueError:
                valid = ", ".join(repr(q.value) for q in QpSolver)
                raise InvalidOptionError(
                    f"qp_solver must be one of {valid}, got {self.qp_solver!r}"
                ) from None
        if not isinstance(self.max_iterations, int) or self.max_iterations < 1:
            raise InvalidOptionError(
                f"max_iterations must be a positive integer, got {self.max_iterations!r}"
            )
        if not isinstance(self.qp_max_iterations, int) or self.qp_max_iterations < 1:
            raise InvalidOptionError(
                f"qp_max_iterations must be a positive integer, got {self.qp_max_iterations!r}"
            )
        if not (math.isfinite(self.tolerance) and self.tolerance > 0):
            raise InvalidOptionError(f"tolerance must be positive, got {self.tolerance!r}")
        check_positive_or_none("time_budget_s", self.time_budget_s, " [s]")
        if not isinstance(self.optimization, OptimizationLevel):
            try:
                object.__setattr__(self, "optimization", OptimizationLevel(self.optimization))
            except ValueError:
                valid = ", ".join(repr(level.value) for level in OptimizationLevel)
                raise InvalidOptionError(
                    f"optimization must be one of {valid}, got {self.optimization!r}"
                ) from None
        object.__setattr__(self, "raw_options", _frozen_mapping(self.raw_options))

    def budget_s(self, compute_scale: float = 1.0) -> float | None:
        """The time budget of one call on a computer ``compute_scale`` times slower than
        this one, in this one's seconds: :attr:`time_budget_s` / ``compute_scale`` (a
        simulation that emulates a slower computer, see
        :attr:`~secmpc_casadi.cycle.SecMPC.compute_scale`). ``None`` (the solver applies
        :attr:`time_budget_s` itself) at a scale of 1 or without a budget."""
        if compute_scale == 1.0 or self.time_budget_s is None:
            return None
        return self.time_budget_s / compute_scale

    def cache_key(self) -> tuple:
        """Hashable description of everything that changes the built solver."""
        return (
            self.backend.value,
            self.max_iterations,
            self.tolerance,
            self.convexify,
            self.qp_solver.value,
            self.qp_max_iterations,
            self.objective_hessian,
            self.time_budget_s,
            self.optimization.value,
            tuple(sorted((k, repr(v)) for k, v in self.raw_options.items())),
        )
