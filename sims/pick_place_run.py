"""``secmpc run pick_place``: stack the red box on the green box.

MuJoCo physics by default (:mod:`secmpc_casadi.sims.pick_place_mujoco`); ``--kinematic``
tracks the short path exactly (:mod:`secmpc_casadi.sims.pick_place_world`, where the
grasp model and the interventions are described).
"""

from __future__ import annotations

import argparse
import dataclasses

from secmpc_casadi.cycle import SecMPC, SecMPCOptions
from secmpc_casadi.problems import pick_place
from secmpc_casadi.sims import pick_place_world
from secmpc_casadi.sims.pick_place_mujoco import MujocoPickPlaceWorld
from secmpc_casadi.sims.pick_place_world import (
    DEFAULT_INTERVENTIONS,
    INTERVENTIONS,
    KinematicPickPlaceWorld,
)
from secmpc_casadi.sims.scenario import (
    Scenario,
    WorldRequest,
    add_run_arguments,
    run_from_arguments,
    run_scenario,
)

#: Primal and dual tolerance of the warm waypoints and short path SQPs (the cycle's
#: default is 1e-8). Replaying the warm solves of a MuJoCo run with the box stolen from
#: the hand (seed 0): one SQP step from the previous cycle's solution leaves the four
#: waypoints of phase 1 within 4e-8 rad of the converged ones (median; p90 2e-3) with the
#: dual infeasibility at 3e-6, and the short paths that took three iterations near the
#: grasp within 8e-6 rad, far inside the waypoint tolerance θ̂ (1 cm) and the short
#: path's acceptable violation (1 mm); at 1e-8 nearly every solve paid a second or third
#: iteration to confirm digits no one uses. The next cycle starts from this one's
#: solution, so what is left is solved then.
SOLVER_TOLERANCE = 1e-5


def pick_place_options(kinematic: bool = True) -> SecMPCOptions:
    """A box lost while carrying re-initiates from the pre-grasp approach; with physics,
    the reference filter at the joint controller's typical tracking error; the warm
    waypoints and short path solves stop at :data:`SOLVER_TOLERANCE`."""
    defaults = SecMPCOptions()
    waypoints, short_path = defaults.waypoints, defaults.short_path
    return SecMPCOptions(
        backtracking={3: 1, 4: 1},
        filter_radius=None if kinematic else 0.02,
        waypoints=dataclasses.replace(
            waypoints, solver=dataclasses.replace(waypoints.solver, tolerance=SOLVER_TOLERANCE)
        ),
        short_path=dataclasses.replace(
            short_path, solver=dataclasses.replace(short_path.solver, tolerance=SOLVER_TOLERANCE)
        ),
    )


def _controller(kinematic: bool) -> SecMPC:
    return SecMPC(pick_place.build(pick_place.PickPlaceScene()), pick_place_options(kinematic))


def _world(request: WorldRequest):
    world_class = KinematicPickPlaceWorld if request.kinematic else MujocoPickPlaceWorld
    world = world_class(
        pick_place.PickPlaceScene(),
        request.parameters,
        request.controller.problem.kinematics,
        request.interventions,
        request.rng,
    )
    world.noise = request.noise
    return world


SCENARIO = Scenario(
    name="pick_place",
    description=__doc__ + "\n" + pick_place_world.__doc__,
    interventions=INTERVENTIONS,
    default_interventions=DEFAULT_INTERVENTIONS,
    duration_s=30.0,
    controller=_controller,
    world=_world,
    sample_parameters=pick_place.sample_parameters,
)


def run_pick_place(
    seed: int = 0,
    interventions: tuple[str, ...] = DEFAULT_INTERVENTIONS,
    duration: float = 30.0,
    mpc: SecMPC | None = None,
    kinematic: bool = True,
    **options,
):
    """One pick-and-place run; returns the outcome, controller and world. ``options``
    are those of :func:`~secmpc_casadi.sims.scenario.run_scenario`."""
    return run_scenario(SCENARIO, seed, interventions, duration, kinematic, mpc, **options)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``secmpc run pick_place``."""
    add_run_arguments(parser, SCENARIO)


def run(args: argparse.Namespace) -> dict:
    """Run, print a one-screen summary, write plot/log/JSON on request."""
    return run_from_arguments(SCENARIO, args)
