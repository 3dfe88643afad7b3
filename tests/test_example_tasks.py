"""The user-style task files of examples/tasks: each a standalone module with one import
whose scenes are feasible (``secmpc bench tasks`` runs them in closed loop)."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import secmpc_casadi as sm

TASKS = sorted((Path(__file__).parents[1] / "examples" / "tasks").glob("*.py"))
ROBOTS = {"panda": 7, "ur5": 6}
#: an in-process IPOPT solve: nothing to compile
IPOPT = sm.WaypointsOptions(
    solver=sm.NlpSolverOptions(backend=sm.SolverBackend.IPOPT, max_iterations=200),
    cold_solver=None,
)


def test_there_are_four_tasks_on_two_robots():
    assert len(TASKS) >= 4
    dofs = {sm.load_task_module(str(path)).build().nq for path in TASKS}
    assert set(ROBOTS.values()) <= dofs


@pytest.mark.parametrize("path", TASKS, ids=lambda path: path.stem)
def test_a_task_file_needs_one_import(path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            pytest.fail(f"{path.name}: from {node.module} import ... (use sm.)")
        if isinstance(node, ast.Import):
            names = {alias.name for alias in node.names}
            assert names <= {"secmpc_casadi", "numpy", "casadi"}, names


@pytest.mark.parametrize("path", TASKS, ids=lambda path: path.stem)
def test_every_scene_of_a_task_is_feasible(path):
    task = sm.load_task_module(str(path))
    problem = task.build()
    q0 = task.initial_configuration(problem)
    solver = sm.WaypointsSolver(problem, IPOPT)
    for seed in range(3):
        parameters = task.sample_parameters(np.random.default_rng(seed), problem)
        solver.reset()
        result = solver.solve(1, q0, parameters)
        assert result.feasible, f"seed {seed}: {result.summary()}"
        error = task.task_error()(parameters, result.q[-1])
        assert error < 1e-3  # at the last waypoint the task is done
