"""``secmpc run quadrotor_gates``: fly through a cycle of gates, indefinitely.

SecMPC plans the position of the hector quadrotor (never-done sequence; the gates roll
after each passage). Without ``--kinematic``, MuJoCo simulates the rigid body driven by
four rotors and a geometric tracking controller
(:mod:`secmpc_casadi.sims.quadrotor_scene`); ``--kinematic`` tracks the path exactly.
The gate counter and the interventions are described in
:mod:`secmpc_casadi.sims.quadrotor_world`.
"""

from __future__ import annotations

import argparse

from secmpc_casadi.cycle import SecMPC, SecMPCOptions
from secmpc_casadi.options import NlpSolverOptions, SolverBackend
from secmpc_casadi.problems import quadrotor_gates
from secmpc_casadi.short_path import ShortPathOptions
from secmpc_casadi.sims import quadrotor_world
from secmpc_casadi.sims.harness import RunOutcome
from secmpc_casadi.sims.quadrotor_world import (
    DEFAULT_INTERVENTIONS,
    INTERVENTIONS,
    QuadrotorWorld,
)
from secmpc_casadi.sims.scenario import (
    Scenario,
    WorldRequest,
    add_run_arguments,
    run_from_arguments,
    run_scenario,
)
from secmpc_casadi.timing import TimingOptions


def gates_options() -> SecMPCOptions:
    """Never-done sequence through the rolling gates, flown faster than the arm tasks
    (α = 0.05: about 2 m/s between gates); a gate counts within 5 cm."""
    # Bending around a displaced gate's bars needs more SQP iterations than the defaults
    # allow (with them, 6 of 10 seeds passed the displaced gate): 10 SQP iterations of
    # up to 50 QP iterations, an IPOPT retry of up to 200, paths feasible to 0.1 mm.
    short_path = ShortPathOptions(
        solver=NlpSolverOptions(
            max_iterations=10, tolerance=1e-8, qp_max_iterations=50, objective_hessian=True
        ),
        retry_solver=NlpSolverOptions(
            backend=SolverBackend.IPOPT, max_iterations=200, tolerance=1e-8
        ),
        acceptable_violation=1e-4,
    )
    return SecMPCOptions(
        short_path=short_path,
        timing=TimingOptions(ctrl_cost=0.05),
        never_done=True,
        waypoint_tolerance=0.05,
        cyclic_parameters={"gates": 4},
    )


def flight_summary(outcome: RunOutcome, world: QuadrotorWorld) -> dict:
    """The run summary of an endless task: success means no gate missed and at least
    one lap flown; ``completion_time`` is when the first lap was complete."""
    summary = outcome.summary()
    laps = world.counter.passed / len(world.gates)
    first_lap = world.counter.lap_times[0] if world.counter.lap_times else None
    summary.update(
        scenario="quadrotor_gates",
        success=world.counter.missed == 0 and laps >= 1,
        completion_time=first_lap,
        gates_passed=world.counter.passed,
        gate_misses=world.counter.missed,
        final_task_error=float(world.counter.missed),
    )
    return summary


def _world(request: WorldRequest) -> QuadrotorWorld:
    world = QuadrotorWorld(
        quadrotor_gates.GatesScene(),
        request.parameters,
        request.interventions,
        request.rng,
        request.kinematic,
    )
    world.noise = request.noise
    return world


SCENARIO = Scenario(
    name="quadrotor_gates",
    description=__doc__ + "\n" + quadrotor_world.__doc__,
    interventions=INTERVENTIONS,
    default_interventions=DEFAULT_INTERVENTIONS,
    duration_s=20.0,
    controller=lambda kinematic: SecMPC(quadrotor_gates.build(), gates_options()),
    world=_world,
    sample_parameters=quadrotor_gates.sample_parameters,
    summarize=flight_summary,
    kinematic_help="perfect tracking",
    plots_task_error=False,
)


def run_gates(
    seed: int = 0,
    interventions: tuple[str, ...] = DEFAULT_INTERVENTIONS,
    duration: float = 20.0,
    kinematic: bool = False,
    mpc: SecMPC | None = None,
    **options,
):
    """One flight; returns the outcome, the controller and the world. ``options`` are
    those of :func:`~secmpc_casadi.sims.scenario.run_scenario`."""
    return run_scenario(SCENARIO, seed, interventions, duration, kinematic, mpc, **options)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``secmpc run quadrotor_gates``."""
    add_run_arguments(parser, SCENARIO)


def run(args: argparse.Namespace) -> dict:
    """Fly, print a one-screen summary, write plot/log/JSON on request."""
    return run_from_arguments(SCENARIO, args)
