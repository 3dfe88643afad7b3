"""Every world of the scenarios satisfies the World protocol the run loop relies on."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from secmpc_casadi.problems import pick_place, pushing, quadrotor_gates
from secmpc_casadi.sims import World, pick_place_run, pushing_run, quadrotor_run
from secmpc_casadi.sims.perfect_tracking import PerfectTrackingWorld
from secmpc_casadi.sims.scenario import WorldRequest

KINEMATICS = {
    "pushing": pushing.stick_kinematics,
    "pick_place": pick_place.hand_kinematics,
    "quadrotor_gates": quadrotor_gates.quadrotor_kinematics,
}


@pytest.mark.parametrize("kinematic", [True, False], ids=["kinematic", "mujoco"])
@pytest.mark.parametrize(
    "scenario",
    [pushing_run.SCENARIO, pick_place_run.SCENARIO, quadrotor_run.SCENARIO],
    ids=lambda scenario: scenario.name,
)
def test_scenario_worlds_are_worlds(scenario, kinematic):
    rng = np.random.default_rng(0)
    controller = SimpleNamespace(problem=SimpleNamespace(kinematics=KINEMATICS[scenario.name]()))
    request = WorldRequest(scenario.sample_parameters(rng), (), rng, kinematic, 0.0, controller)
    world = scenario.world(request)
    assert isinstance(world, World)
    measurement = world.measure(0.0)
    parameters = measurement.parameters
    if scenario.observe is not None:
        parameters = scenario.observe(parameters)
    assert set(parameters) == set(scenario.sample_parameters(rng))
    assert np.all(np.isfinite(measurement.q)) and np.all(measurement.qdot == 0.0)
    assert world.intervene(0.0, None) == []


def test_perfect_tracking_world_is_a_world():
    world = PerfectTrackingWorld(np.zeros(3), {"targets": np.zeros(9)})
    assert isinstance(world, World)
    assert world.measure(0.0).parameters["targets"].shape == (9,)
