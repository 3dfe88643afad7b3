"""End to end: the quadrotor flies through the rolling gates (never-done SecMPC),
kinematically and in MuJoCo with the geometric controller, a gate displaced mid-approach."""

from __future__ import annotations

import json

import numpy as np
import pytest

from secmpc_casadi import cli
from secmpc_casadi.cycle import SecMPC
from secmpc_casadi.problems import quadrotor_gates
from secmpc_casadi.sims.harness import Clock, HoldPath
from secmpc_casadi.sims.quadrotor_run import flight_summary, gates_options, run_gates
from secmpc_casadi.sims.quadrotor_world import QuadrotorWorld
from secmpc_casadi.sims.world import Command

IDEAL = Clock(realtime=False)  # deterministic: compute time is free


@pytest.fixture(scope="module")
def mpc():
    controller = SecMPC(quadrotor_gates.build(), gates_options())
    controller.prepare()
    return controller


def test_kinematic_flight_passes_gates_in_order(mpc):
    outcome, _, world = run_gates(0, (), 8.0, kinematic=True, mpc=mpc, clock=IDEAL)
    assert world.counter.missed == 0
    assert world.counter.passed >= 4  # more than a lap of three gates in 8 s
    assert mpc.phase == 1  # never done: the sequence rolls
    # An approach waypoint and the gate itself: two progressions per gate passed.
    per_gate = quadrotor_gates.GatesScene().phases_per_gate
    assert outcome.phase_progressions in (
        per_gate * world.counter.passed,
        per_gate * world.counter.passed + 1,
    )


def test_physical_flight_with_a_displaced_gate(mpc):
    outcome, _, world = run_gates(
        0, ("displace_gate",), 10.0, kinematic=False, mpc=mpc, clock=IDEAL
    )
    assert [item["kind"] for item in outcome.interventions] == ["displace_gate"]
    summary = flight_summary(outcome, world)
    assert summary["gate_misses"] == 0 and summary["crashed"] is False
    assert summary["gates_passed"] >= 4
    assert summary["success"] is True


@pytest.mark.parametrize("kinematic", [True, False])
def test_a_flight_into_the_floor_is_a_crash(kinematic):
    gates = {"gates": quadrotor_gates.gate_layout().ravel()}
    world = QuadrotorWorld(
        quadrotor_gates.GatesScene(), gates, (), np.random.default_rng(0), kinematic
    )
    world.apply(Command(HoldPath(np.array([0.0, -1.5, -1.0]))))  # a reference underground
    for step in range(60):
        world.step(0.05 * step, 0.05)
    assert world.crash is not None and world.crash["reason"] == "floor"
    assert 0.0 < world.crash["time"] < 3.0


def test_cli_quadrotor_contract(tmp_path):
    out = tmp_path / "quad.json"
    assert (
        cli.main(["run", "quadrotor_gates", "--kinematic", "--duration", "6", "--json", str(out)])
        == 0
    )
    summary = json.loads(out.read_text())
    for key in (
        "success",
        "completion_time",
        "backtracks",
        "phase_progressions",
        "interventions",
        "cycle_ms",
        "gates_passed",
        "gate_misses",
        "crashed",
        "crash_time",
    ):
        assert key in summary


@pytest.mark.parametrize(
    "measured",
    [
        {},
        {"gates": None},
        {"gates": [1.0, 2.0, 3.0]},
        {"gates": "broken"},
        {"gates": [[1, 2], [3]]},
    ],
)
def test_controller_parameters_pass_bad_gates_on_for_the_measurement_check(measured):
    """Missing or malformed gates never raise here: the controller's check rejects them
    (or raises InvalidInputError under its RAISE policy)."""
    parameters = quadrotor_gates.controller_parameters(measured)
    assert "frames" not in parameters
