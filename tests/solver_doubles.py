"""Stand-ins for a compiled solver in the tests of the code that calls one."""

from __future__ import annotations

import numpy as np

from secmpc_casadi.nlp import NlpResult, SolverStatus


class FailingSolver:
    """A solver whose every call fails: NaN iterate, status FAILED."""

    def solve(self, x0, *args, **kwargs) -> NlpResult:
        nan = np.full(len(x0), np.nan)
        return NlpResult(
            nan, np.nan, np.zeros(0), nan, np.zeros(0), SolverStatus.FAILED, 0, 0.0, np.inf
        )


class FailingFirstSolver(FailingSolver):
    """A solver whose first call fails (as :class:`FailingSolver`); later calls go to
    ``solver``."""

    def __init__(self, solver) -> None:
        self.solver = solver
        self.calls = 0

    def solve(self, x0, *args, **kwargs) -> NlpResult:
        self.calls += 1
        if self.calls == 1:
            return super().solve(x0, *args, **kwargs)
        return self.solver.solve(x0, *args, **kwargs)
