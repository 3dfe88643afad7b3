"""The scaling study: its tasks, the growth fit and one small size end to end."""

from __future__ import annotations

import numpy as np
import pytest

from secmpc_casadi.benchmarks import scaling
from secmpc_casadi.benchmarks.scaling_tasks import (
    CORRIDOR_BAND_M,
    point_obstacles,
    point_targets,
    point_task,
    reach_task,
)


def test_growth_exponent_recovers_a_power_law():
    sizes = [1, 2, 4, 8]
    assert scaling.growth_exponent(sizes, [3.0 * n**1.5 for n in sizes]) == pytest.approx(1.5)
    # sizes 0 and missing values are left out of the fit
    assert scaling.growth_exponent([0, 1, 4], [5.0, 2.0, 8.0]) == pytest.approx(1.0)
    assert scaling.growth_exponent([0, 1], [1.0, 2.0]) is None
    assert scaling.growth_exponent([1, 2], [None, 2.0]) is None


def _row(axis: str, n: int, median_ms: float) -> dict:
    curve = {"median_ms": median_ms, "p99_ms": median_ms, "code_bytes": n, "compile_s": n}
    curves = {name: dict(curve) for name in (*scaling.SUBPROBLEMS, "cycle", "all")}
    return {"axis": axis, "n": n, "curves": curves}


def test_a_curve_faster_than_the_structure_is_flagged():
    cubic = scaling.fit([_row("phases", n, 0.01 * n**3) for n in (2, 4, 8)])
    flagged = {(f["curve"], f["metric"]) for f in cubic if f["flagged"]}
    assert ("waypoints", "median_ms") in flagged
    assert ("waypoints", "p99_ms") not in flagged  # tails are reported, never flagged
    linear = scaling.fit([_row("phases", n, 0.01 * n) for n in (2, 4, 8)])
    assert not any(f["flagged"] for f in linear)


def test_point_task_grows_by_phases_and_obstacles():
    task = point_task(3, 4)
    assert task.problem.num_phases == 3 and task.dofs == 3
    assert task.parameters["targets"].shape == (9,)
    assert task.parameters["obstacles"].shape == (16,)
    assert "obstacles" not in point_task(2).parameters


def test_obstacles_stay_clear_of_the_corridors():
    targets = point_targets(4)
    spheres = point_obstacles(targets, 8)
    clearance = spheres[:, 2] - spheres[:, 3]  # the corridors lie in z = 0
    assert np.all(clearance > CORRIDOR_BAND_M)


def test_reach_targets_are_near_the_hands():
    task = reach_task("panda", 2)
    assert task.dofs == 7
    targets = task.parameters["targets"].reshape(2, 3)
    assert np.all(np.linalg.norm(np.diff(targets, axis=0), axis=1) < 0.2)


def test_one_size_end_to_end():
    settings = {"obstacle_phases": 2, "robot_phases": 2, "fresh_cache": False}
    row = scaling.trial(("phases", 2, settings))
    assert row["success"] and row["n"] == 2
    for name in scaling.SUBPROBLEMS:
        curve = row["curves"][name]
        assert curve["code_bytes"] > 0 and curve["solves"] > 0
        assert 0 < curve["median_ms"] <= curve["p99_ms"]
    assert row["curves"]["all"]["solvers"] >= 3
