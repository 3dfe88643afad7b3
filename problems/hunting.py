"""The waypoint-hunting point mass (paper, "Analysis on Analytic Settings").

A point in R³ must pass K = 5 waypoints in order. The waypoint being approached may be
perturbed while it is hunted. Two layouts:

- ``random``: waypoints uniform in [−1, 1]³;
- ``aligned``: roughly on a line, x_k = (0.5 k, 0, 0) + N(0, 0.1²) per coordinate.
"""

from __future__ import annotations

import enum

import numpy as np

import secmpc_casadi as sm

NUM_WAYPOINTS = 5
DIMENSION = 3


class Layout(enum.Enum):
    """How the waypoints are drawn."""

    RANDOM = "random"
    ALIGNED = "aligned"


def sample_waypoints(
    layout: Layout | str, rng: np.random.Generator, num_waypoints: int = NUM_WAYPOINTS
) -> np.ndarray:
    """Waypoints x_{1:K}, shape (K, 3), for one trial."""
    try:
        layout = Layout(layout)
    except ValueError:
        valid = ", ".join(item.value for item in Layout)
        raise sm.InvalidInputError(f"unknown layout {layout!r}; choose one of {valid}") from None
    if layout is Layout.RANDOM:
        return rng.uniform(-1.0, 1.0, (num_waypoints, DIMENSION))
    line = np.zeros((num_waypoints, DIMENSION))
    line[:, 0] = 0.5 * np.arange(1, num_waypoints + 1)
    return line + rng.normal(0.0, 0.1, (num_waypoints, DIMENSION))
