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
import dataclasses

from secmpc_casadi.cycle import SecMPC, SecMPCOptions
from secmpc_casadi.problems import quadrotor_gates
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

#: A hold (no valid measurement) brakes the vehicle to rest within this time [s]: about
#: 4 m/s² from the fastest flight; a 0.1 s stop asks 20 m/s² that the rotors cannot give.
VEHICLE_BRAKE_S = 0.5

#: The short path's acceleration limit per axis [m/s²]: about 27° of tilt for a lateral
#: acceleration, within what the attitude loop follows. Without a limit the
#: short path hugged a bar that the spline cut, at the clearance at every knot, with
#: turns the vehicle tilted too slowly to follow: it slid into the bar cycle after cycle
#: (seed 9 `default`: 3 of 10 flights touched one; with the limit, none of 10, each
#: keeping more than 6 cm).
VEHICLE_MAX_ACCELERATION = 5.0


def gates_options() -> SecMPCOptions:
    """Never-done sequence through the rolling frames (an approach waypoint and the gate,
    per gate), flown faster than the arm tasks (α = 0.05: about 2 m/s between gates); a
    frame counts as passed within 5 cm, as soon as the vehicle is there (a vehicle bent
    around a bar crosses the plane elsewhere than at the planned waypoint, and waiting for
    the planned time would stall it in front of the gate). The timing solver and the
    short path keep the cycle's defaults (budgets, QP caps); the short path's
    accelerations are limited to what the vehicle follows
    (:data:`VEHICLE_MAX_ACCELERATION`)."""
    defaults = SecMPCOptions()
    return SecMPCOptions(
        timing=dataclasses.replace(defaults.timing, ctrl_cost=0.05),
        short_path=dataclasses.replace(
            defaults.short_path, max_acceleration=VEHICLE_MAX_ACCELERATION
        ),
        never_done=True,
        waypoint_tolerance=0.05,
        cyclic_parameters={"frames": quadrotor_gates.FRAME_SIZE},
        progress_when_reached=True,
        hold_brake_s=VEHICLE_BRAKE_S,
    )


def flight_summary(outcome: RunOutcome, world: QuadrotorWorld) -> dict:
    """The run summary of an endless task: success means no gate missed, no crash, no
    touch of a bar or the floor and at least one lap flown; ``completion_time`` is when
    the first lap was complete."""
    summary = outcome.summary()
    laps = world.counter.passed / len(world.gates)
    first_lap = world.counter.lap_times[0] if world.counter.lap_times else None
    summary.update(
        scenario="quadrotor_gates",
        success=world.counter.missed == 0
        and world.crash is None
        and outcome.collisions == 0
        and laps >= 1,
        completion_time=first_lap,
        gates_passed=world.counter.passed,
        gate_misses=world.counter.missed,
        gate_events=world.counter.events,
        crashed=world.crash is not None,
        crash_time=None if world.crash is None else world.crash["time"],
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
    observe=quadrotor_gates.controller_parameters,
    observer=quadrotor_gates.GateTracker,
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
