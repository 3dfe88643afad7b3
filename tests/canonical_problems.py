"""Canonical problems with known answers, shared by tests and benchmarks."""

from __future__ import annotations

import numpy as np


def random_timing_problem(rng: np.random.Generator, num_waypoints: int, dimension: int):
    """(x0, v0, waypoints): waypoints uniform in [−1, 1]^d, a moderate start velocity."""
    waypoints = rng.uniform(-1.0, 1.0, (num_waypoints, dimension))
    return np.zeros(dimension), rng.normal(0.0, 0.3, dimension), waypoints


def single_piece_objective(tau, x0, v0, x1, time_cost, ctrl_cost):
    """c τ + α ψ(x0, v0, x1, 0, τ) written out, vectorized over τ."""
    tau = np.asarray(tau, dtype=float)[..., None]
    distance = (x1 - x0) - tau / 2 * v0
    psi = 12 / tau**3 * np.sum(distance**2, -1, keepdims=True) + np.sum(v0**2) / tau
    return (time_cost * tau + ctrl_cost * psi)[..., 0]


#: A complete task file (build, sample_parameters, INITIAL_CONFIGURATION, task_error) with
#: one import: a point robot through two targets. Its solvers compile in seconds.
POINT_TASK = '''
"""Two targets for a point robot."""
import numpy as np

import secmpc_casadi as sm

INITIAL_CONFIGURATION = np.zeros(3)


def build():
    kinematics = sm.Kinematics.from_pinocchio(sm.point_robot_model(3))
    phases = [
        sm.Phase(
            f"reach_{k}",
            (sm.equality(f"at_{k}", lambda s, k=k: sm.frames.position(s, "point")
                         - s.param("targets")[3 * k : 3 * k + 3]),),
        )
        for k in range(2)
    ]
    return sm.SequenceProblem(
        "two_targets", kinematics, phases, parameters=(sm.Parameter("targets", 6),)
    )


def sample_parameters(rng):
    return {"targets": np.array([0.5, 0.0, 0.0, 0.5, 0.5, 0.0]) + rng.normal(0, 0.02, 6)}


def task_error(parameters, q):
    return float(np.linalg.norm(q - parameters["targets"][3:]))
'''
