"""The sub-problems' time budgets, and on whose clock they are kept.

Each budgeted solve of a cycle (the waypoints, the timing, the short path) has a wall-clock
budget in its solver options (:attr:`~secmpc_casadi.options.NlpSolverOptions.time_budget_s`).
One :class:`TimeBudgets`, shared by the three owners of those solves, says whether the
budgets apply and how many times slower than this machine the controller's computer is
taken to be; :class:`~secmpc_casadi.cycle.SecMPC` hands its own to all three, so that one
switch reaches every solve.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from secmpc_casadi.options import NlpSolverOptions


@dataclass
class TimeBudgets:
    """Whether the solves keep their options' time budgets, and on whose clock.

    Attributes:
        enabled: apply the budgets (off: runs where compute is free, such as the ideal
            clock, whose results then do not depend on the machine's speed).
        compute_scale: how many times slower than this machine the controller's computer
            is taken to be (1: this one; see
            :attr:`~secmpc_casadi.cycle.SecMPC.compute_scale`).
    """

    enabled: bool = True
    compute_scale: float = 1.0

    def call_s(self, options: NlpSolverOptions) -> float | None:
        """The budget to hand one solve under ``options`` [s]: ``math.inf`` (none) when
        off, else :meth:`NlpSolverOptions.budget_s` at :attr:`compute_scale` (``None``:
        the solver keeps the budget of its options)."""
        if not self.enabled:
            return math.inf
        return options.budget_s(self.compute_scale)

    def total_s(self, options: NlpSolverOptions) -> float | None:
        """The whole budget of ``options`` on this machine's clock [s]
        (``time_budget_s / compute_scale``); ``None`` when off or without a budget."""
        if not self.enabled or options.time_budget_s is None:
            return None
        return options.time_budget_s / self.compute_scale


class BudgetedSolver:
    """Mixin of an owner of budgeted solves (each sub-problem's solver, and the cycle,
    which owns all three): its :attr:`budgets`, with :attr:`time_budgets` and
    :attr:`compute_scale` as views of them."""

    budgets: TimeBudgets

    @property
    def time_budgets(self) -> bool:
        """Whether the time budgets apply (they do unless switched off; off for a run
        where compute is free, the ideal clock, whose result then does not depend on how
        fast the machine is)."""
        return self.budgets.enabled

    @time_budgets.setter
    def time_budgets(self, enabled: bool) -> None:
        self.budgets.enabled = bool(enabled)

    @property
    def compute_scale(self) -> float:
        """How many times slower the computer is taken to be (see
        :attr:`~secmpc_casadi.cycle.SecMPC.compute_scale`)."""
        return self.budgets.compute_scale

    @compute_scale.setter
    def compute_scale(self, scale: float) -> None:
        self.budgets.compute_scale = float(scale)
