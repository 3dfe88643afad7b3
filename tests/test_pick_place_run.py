"""End to end: kinematic pick-and-place with the grasp model, with and without a box
stolen from the hand."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from secmpc_casadi.cycle import WARM_SOLVER_TOLERANCE, SecMPC, SecMPCOptions
from secmpc_casadi.problems import pick_place
from secmpc_casadi.sims.harness import Clock
from secmpc_casadi.sims.pick_place_run import pick_place_options, run_pick_place

IDEAL = Clock(realtime=False)  # deterministic: compute time is free


@pytest.fixture(scope="module")
def mpc():
    controller = SecMPC(pick_place.build(), pick_place_options())
    controller.prepare()
    return controller


@pytest.mark.parametrize("kinematic", [True, False])
def test_options_loosen_only_the_warm_solvers_tolerance(kinematic):
    options, defaults = pick_place_options(kinematic), SecMPCOptions()
    for name in ("waypoints", "short_path"):
        solver, default = getattr(options, name).solver, getattr(defaults, name).solver
        assert solver == dataclasses.replace(default, tolerance=WARM_SOLVER_TOLERANCE)
    # Cold starts and retries keep theirs; the rest of each sub-problem is the default.
    assert options.waypoints.cold_solver == defaults.waypoints.cold_solver
    assert options.short_path.retry_solver == defaults.short_path.retry_solver
    assert dataclasses.replace(options.waypoints, solver=defaults.waypoints.solver) == (
        defaults.waypoints
    )
    # Converged iterates are well inside what the cycle accepts as feasible.
    assert WARM_SOLVER_TOLERANCE < options.waypoints.feasibility_tolerance
    assert WARM_SOLVER_TOLERANCE < options.short_path.acceptable_violation


def test_static_pick_and_place_stacks_the_box(mpc):
    outcome, _, world = run_pick_place(0, (), 20.0, mpc=mpc, clock=IDEAL)
    assert outcome.success
    assert outcome.backtracks == 0 and outcome.phase_progressions == 4
    assert world.task_error() <= 0.01


def test_stolen_box_is_picked_again(mpc):
    outcome, _, world = run_pick_place(1, ("steal_carried_box",), 30.0, mpc=mpc, clock=IDEAL)
    assert [item["kind"] for item in outcome.interventions] == ["steal_carried_box"]
    log = outcome.log
    stolen = outcome.interventions[0]["time"]
    backtracked = log.column("time")[log.column("event_backtracked")]
    assert backtracked.size and backtracked[0] >= stolen
    # Backtracking goes to the pre-grasp approach (the scenario's table {3: 1, 4: 1}).
    index = np.flatnonzero(log.column("event_backtracked"))[0]
    assert log.column("phase")[index] == 1
    assert outcome.success
    assert world.task_error() <= 0.01
    # Warm-started from the previous cycle, the waypoints converge to WARM_SOLVER_TOLERANCE in
    # one SQP step in most cycles (at 1e-8 nearly every solve took two).
    iterations = log.column("waypoints_iterations")
    assert np.median(iterations[iterations > 0]) == 1


def test_physical_pick_and_place_with_a_stolen_box():
    from secmpc_casadi.sims.pick_place_run import pick_place_options as options

    controller = SecMPC(pick_place.build(), options(kinematic=False))
    outcome, _, world = run_pick_place(
        0, ("steal_carried_box",), 25.0, mpc=controller, kinematic=False, clock=IDEAL
    )
    assert outcome.backtracks >= 1
    assert outcome.success, outcome.summary()
    assert world.task_error() <= 0.01
    # The box rests on the green box under gravity after the release.
    np.testing.assert_allclose(
        world.red[2], world.green[2] + world.scene.green_half + world.scene.red_half, atol=3e-3
    )
