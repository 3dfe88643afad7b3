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


def test_an_intended_pair_is_not_clearance():
    """The stick pressing into the box it pushes is a contact the task intends, not a
    clearance of −1 cm; a robot geom near an obstacle still counts."""
    import mujoco

    from secmpc_casadi.sims.contacts import ContactMonitor

    model = mujoco.MjModel.from_xml_string(
        """<mujoco><worldbody>
        <body name="tool"><freejoint/><geom name="stick" size="0.05"/></body>
        <geom name="box" type="box" size="0.05 0.05 0.05" pos="0.09 0 0"/>
        <geom name="wall" type="box" size="0.05 0.05 0.05" pos="0 0.3 0"/>
        </worldbody></mujoco>"""
    )
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    stick, box, wall = (model.geom(name).id for name in ("stick", "box", "wall"))
    monitor = ContactMonitor(model, [stick], [box, wall], intended=[([stick], [box])])
    assert abs(monitor.clearance(data) - 0.2) < 1e-6  # to the wall, not −0.01 to the box
    unwatched = ContactMonitor(model, [stick], [box, wall])
    assert unwatched.clearance(data) < 0  # the same box as an obstacle: penetration
