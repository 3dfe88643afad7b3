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
