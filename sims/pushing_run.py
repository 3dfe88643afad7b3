"""``secmpc run pushing``: the Panda pushes the red box into contact with the green box.

``--kinematic`` runs a perfectly tracked robot and a quasi-static box with sticking
contact (:mod:`secmpc_casadi.sims.pushing_world`); without it the scene is simulated
with MuJoCo physics (:mod:`secmpc_casadi.sims.pushing_mujoco`). The interventions are
described in :mod:`secmpc_casadi.sims.pushing_world`.
"""

from __future__ import annotations

import argparse

from secmpc_casadi.cycle import SecMPC, SecMPCOptions
from secmpc_casadi.problems import pushing
from secmpc_casadi.sims import pushing_world
from secmpc_casadi.sims.pushing_mujoco import MujocoPushingWorld
from secmpc_casadi.sims.pushing_world import (
    DEFAULT_INTERVENTIONS,
    INTERVENTIONS,
    KinematicPushingWorld,
)
from secmpc_casadi.sims.scenario import (
    Scenario,
    WorldRequest,
    add_run_arguments,
    run_from_arguments,
    run_scenario,
)


def pushing_options(kinematic: bool) -> SecMPCOptions:
    """Controller options: the paper's defaults; with physics, the reference filter at
    the joint controller's typical tracking error; the warm waypoints and short path
    solves stop at :data:`~secmpc_casadi.cycle.WARM_SOLVER_TOLERANCE`."""
    options = SecMPCOptions() if kinematic else SecMPCOptions(filter_radius=0.02)
    return options.with_warm_tolerance()


def _controller(kinematic: bool) -> SecMPC:
    return SecMPC(pushing.build(pushing.PushingScene()), pushing_options(kinematic))


def _world(request: WorldRequest):
    scene = pushing.PushingScene()
    kinematics = request.controller.problem.kinematics
    if request.kinematic:
        return KinematicPushingWorld(
            scene, request.parameters, kinematics, request.interventions, request.rng
        )
    return MujocoPushingWorld(
        scene, request.parameters, kinematics, request.interventions, request.rng, request.noise
    )


SCENARIO = Scenario(
    name="pushing",
    description=__doc__ + "\n" + pushing_world.__doc__,
    interventions=INTERVENTIONS,
    default_interventions=DEFAULT_INTERVENTIONS,
    duration_s=30.0,
    controller=_controller,
    world=_world,
    sample_parameters=pushing.sample_parameters,
    kinematic_help="perfect tracking and a quasi-static box instead of MuJoCo physics",
)


def run_pushing(
    seed: int = 0,
    interventions: tuple[str, ...] = DEFAULT_INTERVENTIONS,
    duration: float = 30.0,
    kinematic: bool = True,
    mpc: SecMPC | None = None,
    **options,
):
    """One pushing run; returns the outcome, the controller (for reuse) and the world.
    ``options`` are those of :func:`~secmpc_casadi.sims.scenario.run_scenario`."""
    return run_scenario(SCENARIO, seed, interventions, duration, kinematic, mpc, **options)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``secmpc run pushing``."""
    add_run_arguments(parser, SCENARIO)


def run(args: argparse.Namespace) -> dict:
    """Run, print a one-screen summary, write plot/log/JSON on request."""
    return run_from_arguments(SCENARIO, args)
