"""Determinism and replay: the same scenario, seed and options give the same log on the
ideal clock, and ``secmpc replay`` re-runs the controller on a log's inputs to the same
outputs, or names the first divergence."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from secmpc_casadi.cli import main
from secmpc_casadi.cycle import SecMPC
from secmpc_casadi.cycle_log import CycleLog, first_divergence
from secmpc_casadi.measurement import MeasurementPolicy
from secmpc_casadi.sims import pick_place_run
from secmpc_casadi.sims.fault_injection import Fault, FaultKind, FaultyWorld, command_check
from secmpc_casadi.sims.harness import Clock
from secmpc_casadi.sims.replay import controller_for, replay
from secmpc_casadi.sims.scenario import run_scenario

IDEAL = Clock(realtime=False)
SCENARIO = pick_place_run.SCENARIO
DURATION_S = 2.5


@pytest.fixture(scope="module")
def mpc():
    controller = SCENARIO.controller(True)
    options = dataclasses.replace(controller.options, measurements=MeasurementPolicy.REJECT)
    controller.close()
    controller = SecMPC(controller.problem, options)
    controller.prepare()
    yield controller
    controller.close()


def _run(mpc, faults=()):
    def wrap(world):
        check = command_check(mpc.problem, 10.0)
        return FaultyWorld(world, faults, "red_box", check, np.random.default_rng(1), 0.03)

    outcome, _, world = run_scenario(
        SCENARIO, 3, (), DURATION_S, True, mpc, clock=IDEAL, wrap_world=wrap
    )
    world.close()
    return outcome.log


def test_two_runs_give_the_same_log(mpc):
    faults = (Fault(FaultKind.NAN_POSE, 0.6, 0.15), Fault(FaultKind.MISSING, 1.2, 0.2))
    first, second = _run(mpc, faults), _run(mpc, faults)
    assert len(first) == len(second) > 50
    assert first_divergence(first, second, 1e-12) is None
    for key in ("q", "tau_total", "path_positions"):
        np.testing.assert_allclose(first.column(key), second.column(key), rtol=0, atol=1e-12)


def test_a_saved_log_replays_identically_and_a_changed_one_diverges(mpc, tmp_path):
    log = _run(mpc, (Fault(FaultKind.WRONG_SHAPE, 0.9, 0.1),))
    assert log.metadata["scenario"] == "pick_place" and log.metadata["measurements"] == "reject"
    path = log.save(tmp_path / "run.npz")
    loaded = CycleLog.load(path)
    result = replay(loaded, mpc)
    assert result.divergence is None and result.cycles == len(log)
    loaded._rows[40]["path_positions"] = loaded._rows[40]["path_positions"] + 1e-3
    divergence = replay(loaded, mpc).divergence
    assert (divergence.cycle, divergence.quantity) == (40, "path_positions")
    assert divergence.difference == pytest.approx(1e-3)


def test_the_metadata_rebuilds_the_controller_with_its_policy(mpc):
    log = _run(mpc)
    rebuilt, match = controller_for(log.metadata)
    try:
        assert match and rebuilt.options == mpc.options
    finally:
        rebuilt.close()


def test_secmpc_replay_reports_identical_or_the_divergence(tmp_path, capsys):
    path = tmp_path / "run.npz"
    argv = ["run", "pick_place", "--kinematic", "--ideal-clock", "--duration", "1.5"]
    assert main([*argv, "--log", str(path)]) == 0
    capsys.readouterr()
    assert main(["replay", str(path)]) == 0
    assert "identical to the log" in capsys.readouterr().out
