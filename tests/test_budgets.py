"""The sub-problems' time budgets: one switch and one clock, shared by the cycle's solves."""

from __future__ import annotations

import math

from secmpc_casadi.budgets import TimeBudgets
from secmpc_casadi.cycle import SecMPC
from secmpc_casadi.options import NlpSolverOptions
from secmpc_casadi.problems import point_sequence


def test_a_solve_gets_its_options_budget_on_the_emulated_computers_clock():
    budgeted, unbudgeted = NlpSolverOptions(time_budget_s=0.004), NlpSolverOptions()
    budgets = TimeBudgets()
    assert budgets.call_s(budgeted) is None  # scale 1: the solver keeps its own
    assert budgets.total_s(budgeted) == 0.004
    budgets.compute_scale = 4.0
    assert budgets.call_s(budgeted) == budgets.total_s(budgeted) == 0.001
    assert budgets.call_s(unbudgeted) is None and budgets.total_s(unbudgeted) is None
    budgets.enabled = False  # compute is free: no budget at all
    assert budgets.call_s(budgeted) == math.inf and budgets.total_s(budgeted) is None


def test_the_cycle_hands_one_budget_object_to_its_three_solves():
    mpc = SecMPC(point_sequence.build())  # nothing compiled: no solve here
    owners = (mpc.waypoints, mpc.timing_plan, mpc.short_path)
    assert all(owner.budgets is mpc.budgets for owner in owners)
    mpc.time_budgets = False
    mpc.compute_scale = 2.5
    assert not any(owner.time_budgets for owner in owners)
    assert all(owner.compute_scale == 2.5 for owner in owners)
    mpc.short_path.time_budgets = True  # any owner's switch is the cycle's
    assert mpc.time_budgets and mpc.waypoints.time_budgets
