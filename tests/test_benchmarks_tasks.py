"""The user-style task suite: the stall measure, the targets and a quick run end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest

from secmpc_casadi.benchmarks import tasks
from secmpc_casadi.cli import main
from tests.canonical_problems import POINT_TASK


def test_the_longest_wait_is_per_visit_of_a_phase():
    period = 0.03
    phases = np.array([1, 1, 1, 1, 2, 2, 2, 1, 1, 3])
    violations = np.array([0.5, 0.005, 0.002, 0.001, 0.3, 0.009, 0.2, 0.001, 0.001, 0.0])
    wait, phase = tasks.longest_wait_s(phases, violations, 0.01, period)
    assert wait == pytest.approx(3 * period) and phase == 1
    assert tasks.longest_wait_s(phases[:1], violations[:1], 0.01, period) == (0.0, None)


def test_the_targets_of_a_task():
    met = {
        "scenes": 10,
        "finished": 10,
        "ratio_median": 1.1,
        "ratio_worst": 1.9,
        "longest_wait_s": 0.4,
    }
    assert all(tasks._targets(met).values())
    missed = dict(met, finished=9, ratio_worst=2.5, longest_wait_s=3.0)
    assert tasks._targets(missed) == {
        "all_finish": False,
        "median_ratio": True,
        "worst_ratio": False,
        "no_wait": False,
    }


def test_the_example_tasks_are_found():
    class Args:
        task, quick = None, False

    files = tasks.task_files(Args())
    assert {"three_touches", "via_point", "redundant_reach", "level_tray"} <= {
        name.rsplit("/", 1)[-1].removesuffix(".py") for name in files
    }


def test_quick_run_of_a_task_file(tmp_path, capsys):
    """The suite end to end on a small task file (its solvers compile in seconds)."""
    path = tmp_path / "two_targets.py"
    path.write_text(POINT_TASK)
    out = tmp_path / "tasks.json"
    arguments = ["--quick", "--task", str(path), "--variants", "default,no_hold"]
    assert main(["bench", "tasks", *arguments, "--workers", "1", "--json", str(out)]) == 0
    document = json.loads(out.read_text())
    for variant in ("default", "no_hold"):
        item = document["results"]["two_targets"][variant]
        assert item["finished"] == item["scenes"] == 1
        run = item["runs"][0]
        # the closed loop cannot beat the open-loop optimum by much, nor stall here
        assert 0.9 < run["ratio"] < 1.3 and run["open_loop_s"] > 0
        assert item["targets"]["no_wait"] and item["targets"]["median_ratio"]
    assert "environment" in document and "| two_targets | default |" in capsys.readouterr().out


def test_quick_run_of_the_quick_task(tmp_path):
    """``secmpc bench tasks --quick``: one scene of the UR5 via-point task."""
    out = tmp_path / "tasks.json"
    assert main(["bench", "tasks", "--quick", "--workers", "1", "--json", str(out)]) == 0
    item = json.loads(out.read_text())["results"][tasks.QUICK_TASK]["default"]
    assert item["finished"] == 1 and all(item["targets"].values())
