"""``secmpc run pick_place``: stack the red box on the green box.

MuJoCo physics by default (:mod:`secmpc_casadi.sims.pick_place_mujoco`); ``--kinematic``
tracks the short path exactly (:mod:`secmpc_casadi.sims.pick_place_world`, where the
grasp model and the interventions are described).
"""

from __future__ import annotations

import argparse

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


def pick_place_options(kinematic: bool = True) -> SecMPCOptions:
    """A box lost while carrying re-initiates from the pre-grasp approach; with physics,
    the reference filter at the joint controller's typical tracking error; the warm
    waypoints and short path solves stop at
    :data:`~secmpc_casadi.cycle.WARM_SOLVER_TOLERANCE`."""
    return SecMPCOptions(
        backtracking={3: 1, 4: 1}, filter_radius=None if kinematic else 0.02
    ).with_warm_tolerance()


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
