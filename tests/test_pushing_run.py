"""End to end: the kinematic Panda pushing run (issue: static box completes; a box
moved mid-push backtracks and re-initiates), from Python and from the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from secmpc_casadi import cli
from secmpc_casadi.cycle import SecMPC
from secmpc_casadi.problems import pushing
from secmpc_casadi.sims.harness import Clock
from secmpc_casadi.sims.pushing_run import run_pushing

IDEAL = Clock(realtime=False)  # deterministic: compute time is free


@pytest.fixture(scope="module")
def mpc():
    controller = SecMPC(pushing.build())
    controller.prepare()
    return controller


def test_static_box_completes_every_phase(mpc):
    outcome, _, _ = run_pushing(0, (), 20.0, mpc=mpc, clock=IDEAL)
    assert outcome.success
    assert outcome.backtracks == 0
    assert outcome.phase_progressions == 4
    assert outcome.final_task_error <= 0.01
    assert outcome.completion_time < 10.0
    for name, solves in outcome.subproblem_ms.items():  # per cycle, NaN where it did not run
        per_cycle = np.array(outcome.cycle_subproblem_ms[name])
        assert per_cycle.size == len(outcome.cycle_ms)
        np.testing.assert_array_equal(per_cycle[~np.isnan(per_cycle)], solves)
    assert np.isnan(outcome.cycle_subproblem_ms["waypoints"][-1])  # done: none to solve
    stolen = np.array(outcome.cycle_steal_ms)  # the host's time, per cycle
    assert stolen.size == len(outcome.cycle_ms) and not (stolen < 0).any()
    spans = np.array(outcome.cycle_span_s)  # each cycle's call, for the stall probe
    assert spans.shape == (len(outcome.cycle_ms), 2)
    assert (np.diff(spans, axis=1) > 0).all() and (spans[1:, 0] >= spans[:-1, 1]).all()
    # the call contains the cycle's own compute time
    assert (1e3 * np.diff(spans, axis=1)[:, 0] >= np.array(outcome.cycle_ms) - 1e-6).all()


def test_box_moved_mid_push_backtracks_and_reinitiates(mpc):
    # Seed 3: seed 0's push, aimed at the green box's centre, is too close to it 0.4 s
    # in for a 6 cm move to either side that keeps the boxes 2 cm apart, and the world
    # leaves the box where it is.
    outcome, _, _ = run_pushing(3, ("move_red_box",), 25.0, mpc=mpc, clock=IDEAL)
    assert [item["kind"] for item in outcome.interventions] == ["move_red_box"]
    moved_at = outcome.interventions[0]["time"]
    log = outcome.log
    backtracked = log.column("time")[log.column("event_backtracked")]
    assert backtracked.size >= 1 and backtracked[0] >= moved_at
    # After the backtrack the sequence is run again up to the push.
    after = log.column("time") > backtracked[0]
    assert np.any(log.column("event_progressed")[after])
    assert outcome.success
    assert outcome.final_task_error <= 0.01


def test_cli_run_pushing_kinematic_contract(tmp_path, capsys):
    out = tmp_path / "push.json"
    code = cli.main(
        [
            "run",
            "pushing",
            "--kinematic",
            "--ideal-clock",
            "--interventions",
            "none",
            "--duration",
            "20",
            "--json",
            str(out),
            "--plot",
            str(tmp_path / "push.png"),
            "--log",
            str(tmp_path / "l.npz"),
        ]
    )
    assert code == 0
    summary = json.loads(out.read_text())
    for key in ("success", "completion_time", "backtracks", "phase_progressions", "interventions"):
        assert key in summary
    assert set(summary["cycle_ms"]) >= {"median", "p99", "max"}
    assert summary["success"] is True
    assert summary["realtime"] is False and summary["deadline_misses"] == 0
    assert (tmp_path / "push.png").stat().st_size > 10_000
    assert "time" in np.load(tmp_path / "l.npz")
    assert "SUCCESS" in capsys.readouterr().out


def test_cli_run_pushing_rejects_unknown_interventions(capsys):
    code = cli.main(["run", "pushing", "--kinematic", "--interventions", "teleport"])
    assert code == 2
    assert "unknown interventions ['teleport']" in capsys.readouterr().err
