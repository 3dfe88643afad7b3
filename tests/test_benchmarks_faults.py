"""The fault suite: seeded schedules, the checks of a run, and the JSON contract
(``{"results": [{"scenario", "fault", "survived", "resumed", "success", "recovery_s"}]}``),
on kinematic pick-and-place runs on the ideal clock (deterministic)."""

from __future__ import annotations

import json

import pytest

from secmpc_casadi.benchmarks import faults, runner
from secmpc_casadi.sims.fault_injection import FaultKind

KEYS = {"scenario", "fault", "survived", "resumed", "success", "recovery_s"}


def test_schedules_are_seeded_and_a_mix_is_three_faults_one_after_the_other():
    assert faults.schedule("pushing", "nan_pose", 3) == faults.schedule("pushing", "nan_pose", 3)
    assert faults.schedule("pushing", "nan_pose", 3) != faults.schedule("pushing", "nan_pose", 4)
    assert faults.schedule("pushing", "none", 0) == ()
    mix = faults.schedule("pick_place", "mix", 0)
    assert len({fault.kind for fault in mix}) == 3
    starts = [fault.start_s for fault in mix]
    assert starts == sorted(starts)
    for before, after in zip(mix, mix[1:], strict=False):
        assert before.start_s + before.duration_s <= after.start_s
    (teleport,) = faults.schedule("pushing", "teleport", 0)
    assert teleport.kind is FaultKind.TELEPORT and teleport.after_phase == 4  # while pushing


@pytest.mark.parametrize("fault", ["none", "nan_pose", "compute_spike", "arm_held"])
def test_a_pick_and_place_run_through_a_fault_passes_every_check(fault):
    row = faults.trial(("pick_place", fault, 0, True, False))
    assert KEYS <= set(row)
    assert row["survived"] and row["reported"] and row["resumed"] and row["success"], row
    assert row["limits"]["non_finite"] == 0 and row["limits"]["velocity_ratio"] <= 1.0
    if fault == "nan_pose":
        assert "rejected" in row["reactions"] and row["rejected"] == ["red_box"]
    if fault == "compute_spike":
        assert "late" in row["reactions"] and row["deadline_misses"] >= 4
    if fault != "none":
        assert row["recovery_s"] is not None and row["recovery_s"] >= 0


def test_the_suite_writes_its_table_and_the_json_contract(tmp_path, capsys):
    out = tmp_path / "faults.json"
    argv = ["--kinematic", "--ideal-clock", "--scenario", "pick_place", "--fault", "missing"]
    runner.run("faults", [*argv, "--workers", "1", "--json", str(out)])
    document = json.loads(out.read_text(), parse_constant=lambda c: pytest.fail(c))
    (row,) = document["results"]
    assert KEYS <= set(row) and (row["scenario"], row["fault"]) == ("pick_place", "missing")
    assert "| fault | scenario | survived |" in capsys.readouterr().out
