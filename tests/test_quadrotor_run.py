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
from secmpc_casadi.sims.quadrotor_run import (
    VEHICLE_MAX_ACCELERATION,
    flight_summary,
    gates_options,
    run_gates,
)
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


def test_a_late_command_does_not_slide_the_vehicle_into_a_bar():
    """Seed 9 with its displaced gate and every command 4 ms late (deterministic: the
    ideal clock plus a fixed delay), from a fresh controller: the spline turning towards
    the next gate cuts a bar. Without the short path's acceleration limit this flight
    slid into the bar (clearance 0.5 mm, a touch; at 2 ms late it passed); with it the
    vehicle keeps the planned 6 cm."""
    options = gates_options()
    assert options.short_path.max_acceleration == VEHICLE_MAX_ACCELERATION
    controller = SecMPC(quadrotor_gates.build(), options)
    controller.prepare()
    paths, step = [], controller.step

    def recording(*arguments, **keywords):
        report = step(*arguments, **keywords)
        paths.append(report.path)
        return report

    controller.step = recording
    late = Clock(realtime=False, extra_delay=lambda _: 0.004)
    outcome, _, world = run_gates(
        9, ("displace_gate",), 20.0, kinematic=False, mpc=controller, clock=late
    )
    summary = flight_summary(outcome, world)
    assert summary["success"] is True and summary["gates_passed"] >= 9
    assert summary["min_clearance_m"] > 0.05
    # Every solved path keeps the limit at its knots, within the rows' tolerance
    # (acceptable_violation on rows scaled by Δ²).
    dt, tolerance = options.short_path.step_s, options.short_path.acceptable_violation
    # The first row starts from the virtual q_{-1} = x - Δ ẋ: the turn from the state.
    solved = [
        np.vstack([path.positions[0] - dt * path.velocities[0], path.positions])
        for path in paths
        if not path.fallback
    ]
    assert len(solved) > 0.9 * len(paths)
    knots = np.stack(solved)
    acceleration = (knots[:, 2:] - 2 * knots[:, 1:-1] + knots[:, :-2]) / dt**2
    assert np.abs(acceleration).max() <= VEHICLE_MAX_ACCELERATION + tolerance / dt**2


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


def test_the_planner_sphere_bounds_the_vehicle_mesh():
    """The planner's vehicle sphere covers the URDF collision mesh that MuJoCo collides."""

    scene = quadrotor_gates.GatesScene()
    gates = {"gates": quadrotor_gates.gate_layout().ravel()}
    world = QuadrotorWorld(scene, gates, (), np.random.default_rng(0), False)
    model, data = world.model, world.data
    vehicle = [
        g for g in range(model.ngeom) if model.body(model.geom_bodyid[g]).name == "base_link"
    ]
    assert vehicle and all(model.geom_contype[g] for g in vehicle)  # it collides
    centre = data.xpos[model.body("base_link").id]
    farthest = 0.0
    for g in vehicle:
        mesh = model.geom_dataid[g]
        start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        vertices = model.mesh_vert[start : start + count] @ data.geom_xmat[g].reshape(3, 3).T
        farthest = max(
            farthest, float(np.linalg.norm(vertices + data.geom_xpos[g] - centre, axis=1).max())
        )
    assert 0.3 < farthest <= scene.vehicle_radius
    assert scene.pass_half > 0.1


def test_a_flight_into_a_gate_bar_is_a_collision():
    scene = quadrotor_gates.GatesScene()
    layout = quadrotor_gates.gate_layout()
    world = QuadrotorWorld(scene, {"gates": layout.ravel()}, (), np.random.default_rng(0), False)
    bars = quadrotor_gates.gate_bars(layout[0], scene)
    bar_centre = 0.5 * (
        np.asarray(bars[0][0], float).ravel() + np.asarray(bars[0][1], float).ravel()
    )
    world.apply(Command(HoldPath(bar_centre)))  # fly to the middle of a bar
    contacts = []
    for step in range(80):
        world.step(0.05 * step, 0.05)
        contacts.extend(world.unintended_contacts())
    assert any("gate0_bar" in pair for pair in contacts), contacts
    assert world.clearance() < 0.05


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


def test_the_gate_tracker_averages_noise_and_follows_a_displaced_gate():
    scene = quadrotor_gates.GatesScene()
    gates = quadrotor_gates.gate_layout(scene)
    tracker = quadrotor_gates.GateTracker(scene)
    exact = tracker({"gates": gates.ravel()})
    np.testing.assert_array_equal(exact["gates"], gates.ravel())  # no noise: as measured
    rng = np.random.default_rng(3)
    sigma = np.array([0.002, 0.002, 0.002, 0.02])
    for _ in range(40):
        tracked = tracker({"gates": (gates + rng.normal(0.0, sigma, gates.shape)).ravel()})
    error = np.abs(tracked["gates"].reshape(-1, 4) - gates)
    assert np.all(error < sigma / 2)  # averaged, where one sample is off by σ
    moved = gates.copy()
    moved[1, :3] += [0.0, 0.3, 0.0]
    moved[1, 3] += 0.3
    tracked = tracker({"gates": moved.ravel()})
    np.testing.assert_array_equal(tracked["gates"].reshape(-1, 4)[1], moved[1])  # at once
    assert tracked["frames"].shape == (quadrotor_gates.FRAME_SIZE * scene.phases_per_gate * 3,)
    broken = moved.ravel().copy()
    broken[2] = np.nan
    assert np.isnan(tracker({"gates": broken})["gates"][2])  # passed on for the check


def test_every_run_gets_its_own_gate_tracker():
    from secmpc_casadi.sims import quadrotor_run

    first, second = (quadrotor_run.SCENARIO.observe_run() for _ in range(2))
    assert isinstance(first, quadrotor_gates.GateTracker) and first is not second
