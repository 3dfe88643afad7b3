"""``secmpc bench cycle``'s seeds: ``--first-seed`` runs seeds S..S+N−1 and its reports
name them (solves and worlds replaced by stand-ins: the suite's bookkeeping only)."""

from __future__ import annotations

import math

import pytest

from secmpc_casadi.benchmarks import cycle, runner


def _outcome(spec) -> dict:
    """A run of ``spec``: seed 41 fails; seed 42 has the slowest cycle (9 ms)."""
    seed = spec[2]
    walls = [1.0, 9.0 if seed == 42 else 2.0]
    solves = {key: [0.5, math.nan] for key in cycle.SUBPROBLEMS}
    return {
        "success": seed != 41,
        "cycle_ms": walls,
        "cpu_ms": [wall - 0.1 for wall in walls],
        "late_cycles": 0,
        "deadline_misses": 0,
        "times": {key: [0.5] for key in cycle.SUBPROBLEMS},
        "cycle_times": solves,
        "iterations": {key: [1] for key in cycle.SUBPROBLEMS},
    }


def test_the_first_seed_offsets_the_runs_and_their_reports(monkeypatch):
    seen = []

    def run_trials(function, specs, **options):
        seen.extend(spec[2] for spec in specs)
        return [_outcome(spec) for spec in specs]

    monkeypatch.setattr(cycle, "run_trials", run_trials)
    monkeypatch.setattr(cycle, "_controller", lambda name, kinematic: None)
    monkeypatch.setattr(cycle, "calibration_ms", lambda replays: 0.08)
    arguments = ["--scenarios", "pushing", "--interventions", "none", "--no-pin"]
    options = runner.parser("cycle").parse_args([*arguments, "--seeds", "3", "--first-seed", "40"])
    document = cycle.run(options)
    entry = document["scenarios"]["pushing"]["none"]
    assert seen == [40, 41, 42] and document["first_seed"] == 40 and entry["runs"] == 3
    assert entry["failed_seeds"] == [41] and entry["successes"] == 2
    slowest = entry["slowest_cycles"][0]
    assert (slowest["seed"], slowest["cycle"], slowest["cycle_ms"]) == (42, 1, 9.0)
    assert slowest["subproblem_ms"] == dict.fromkeys(cycle.SUBPROBLEMS)  # none ran there
    assert entry["slowest_cycles"][-1]["subproblem_ms"]["waypoints"] == 0.5


def test_a_negative_first_seed_is_refused():
    with pytest.raises(SystemExit):
        runner.parser("cycle").parse_args(["--first-seed", "-1"])
