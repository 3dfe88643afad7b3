"""``secmpc bench cycle``'s seeds: ``--first-seed`` runs seeds S..S+N−1 and its reports
name them (solves and worlds replaced by stand-ins: the suite's bookkeeping only)."""

from __future__ import annotations

import math

import pytest

from secmpc_casadi.benchmarks import cycle, runner
from secmpc_casadi.sims import host, stall_probe


def _outcome(spec) -> dict:
    """A run of ``spec``: seed 41 fails; seed 42 has the slowest cycle (9 ms)."""
    seed = spec[2]
    walls = [1.0, 9.0 if seed == 42 else 2.0]
    solves = {key: [0.5, math.nan] for key in cycle.SUBPROBLEMS}
    return {
        "calibration_ms": 0.1 * (seed - 39),  # the machine slows down: 0.1, 0.2, 0.3 ms
        "steal_ms": 10.0,
        "success": seed != 41,
        "cycle_ms": walls,
        "cpu_ms": [wall - 0.1 for wall in walls],
        "late_cycles": 0,
        "deadline_misses": 0,
        "times": {key: [0.5] for key in cycle.SUBPROBLEMS},
        "cycle_times": solves,
        "cycle_steal_ms": [0.0, 10.0 if seed == 42 else 0.0],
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
    assert entry["steal_ms"] == 30.0  # the host's time taken from the runs' cores
    slowest = entry["slowest_cycles"][0]
    assert (slowest["seed"], slowest["cycle"], slowest["cycle_ms"]) == (42, 1, 9.0)
    assert slowest["subproblem_ms"] == dict.fromkeys(cycle.SUBPROBLEMS)  # none ran there
    assert slowest["steal_ms"] == 10.0  # the host took 10 ms of it
    assert entry["slowest_cycles"][-1]["subproblem_ms"]["waypoints"] == 0.5
    # the targets scale with the median of the calibrations measured after each run
    assert entry["calibration_ms"] == 0.08 and document["calibration_ms"] == 0.08
    assert entry["run_calibration_ms"] == pytest.approx({"median": 0.2, "min": 0.1, "max": 0.3})
    assert entry["target_scale"] == pytest.approx(2.0)


def test_a_negative_first_seed_is_refused():
    with pytest.raises(SystemExit):
        runner.parser("cycle").parse_args(["--first-seed", "-1"])


def test_stolen_time_is_read_for_the_cores_this_process_may_use(tmp_path, monkeypatch):
    stat = tmp_path / "stat"
    stat.write_text(
        "cpu  10 0 5 100 0 0 0 12 0 0\n"
        "cpu0 5 0 2 50 0 0 0 5 0 0\n"
        "cpu1 5 0 3 50 0 0 0 7 0 0\n"
        "intr 123\n"
    )
    monkeypatch.setattr(host.os, "sched_getaffinity", lambda pid: {1})
    assert host.steal_s(stat) == pytest.approx(7 / host.os.sysconf("SC_CLK_TCK"))
    monkeypatch.setattr(host.os, "sched_getaffinity", lambda pid: {0, 1})
    assert host.steal_s(stat) == pytest.approx(12 / host.os.sysconf("SC_CLK_TCK"))
    assert math.isnan(host.steal_s(tmp_path / "missing"))


def test_the_stall_probe_places_the_slowest_cycle_and_warns_without_priority(monkeypatch, capsys):
    class Probe:
        def __init__(self, cores):
            self.cores = {}
            self.wanted = cores

        def __enter__(self):
            return self

        def __exit__(self, *exc):  # a 4 ms stall from 10.002 s, no real-time priority
            self.cores = {
                core: stall_probe.parse("start 0\n10.002 0.004\nend 50\n", core)
                for core in self.wanted
            }

    def run_trials(function, specs, **options):
        outcomes = [_outcome(spec) for spec in specs]
        for outcome in outcomes:  # two cycles on core 0, the second at 10.0–10.009 s
            outcome.update(core=0, cycle_span_s=[(9.0, 9.001), (10.0, 10.009)])
        return outcomes

    monkeypatch.setattr(cycle, "StallProbe", Probe)
    monkeypatch.setattr(cycle, "run_trials", run_trials)
    monkeypatch.setattr(cycle, "_controller", lambda name, kinematic: None)
    monkeypatch.setattr(cycle, "calibration_ms", lambda replays: 0.08)
    monkeypatch.setattr(cycle.report, "usable_cores", lambda: [0])
    arguments = ["--scenarios", "pushing", "--interventions", "none", "--no-pin"]
    options = runner.parser("cycle").parse_args([*arguments, "--seeds", "3", "--stall-probe"])
    document = cycle.run(options)
    entry = document["scenarios"]["pushing"]["none"]
    assert entry["slowest_cycles"][0]["stall_ms"] == pytest.approx(4.0)
    assert entry["stall_ms"] == pytest.approx(12.0)  # 4 ms in each of the three runs
    assert document["stall_probe"][0]["stalls"] == 1
    assert "without real-time priority" in capsys.readouterr().err
