"""The open-loop bound of the hunting study: one timing optimum vs a chain of stops.

For waypoints x_{1:K} and a start x_0 at rest, compare

- T_full = Σ_k τ_k of the optimum of the K-waypoint timing problem (eq. TimingP), and
- T_chain = Σ_k τ*_k of K rest-to-rest 1-waypoint optima, x_{k−1} → x_k, each
  τ*_k = (36 α |x_k − x_{k−1}|² / c)^{1/4} (the minimum of c τ + 12 α |Δ|² / τ³).

The chain is a feasible point of the full problem (all v_k = 0), so J_full ≤ J_chain for
the global optimum. From rest, a common scaling τ → s τ, v → v / s maps feasible points
to feasible points and scales Σ ψ by s⁻³, so every stationary point (τ > τ_min) has
c T = 3 α Ψ and J = 4/3 c T: the cost order is the time order, and T_full ≤ T_chain.
The same scaling shows that both times grow as (α L² / c)^{1/4} for waypoints scaled by
L: the ratio T_full / T_chain depends only on the geometry of the draw.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

import secmpc_casadi as sm
from secmpc_casadi.problems.hunting import DIMENSION, NUM_WAYPOINTS


@dataclass(frozen=True)
class OpenLoopResult:
    """Open-loop optima of one trial, from rest at the start.

    Attributes:
        full_time_s: Σ τ of the K-waypoint timing optimum.
        chain_time_s: Σ of the K rest-to-rest 1-waypoint optimal τ.
        full_cost: its cost c Σ τ + α Σ ψ.
        chain_cost: the sum of the 1-waypoint costs.
    """

    full_time_s: float
    chain_time_s: float
    full_cost: float
    chain_cost: float

    @property
    def ratio(self) -> float:
        """T_full / T_chain."""
        return self.full_time_s / self.chain_time_s


class OpenLoopBound:
    """The open-loop bound of the hunting study, its two timing problems built once.

    Args:
        num_waypoints: K.
        dimension: d.
        timing: costs of both problems.
    """

    def __init__(
        self,
        num_waypoints: int = NUM_WAYPOINTS,
        dimension: int = DIMENSION,
        timing: sm.TimingOptions | None = None,
    ):
        self.timing = timing or sm.TimingOptions()
        self.full = sm.TimingProblem(num_waypoints, dimension, self.timing)
        self.single = sm.TimingProblem(1, dimension, self.timing)

    def evaluate(self, waypoints: ArrayLike, start: ArrayLike | None = None) -> OpenLoopResult:
        """Both optima for x_{1:K} from rest at ``start`` (default the origin).

        The full problem is solved from its cold start and from the chain's point
        (τ_chain, v = 0); the lower cost is kept, so J_full ≤ J_chain even when the
        cold start finds a worse local optimum.
        """
        waypoints = np.asarray(waypoints, dtype=float)
        if waypoints.shape != (self.full.num_waypoints, self.full.dimension):
            raise sm.InvalidInputError(
                f"waypoints must have shape {(self.full.num_waypoints, self.full.dimension)}, "
                f"got {waypoints.shape}"
            )
        rest = np.zeros(self.full.dimension)
        start = rest if start is None else np.asarray(start, dtype=float)
        pieces = []
        previous = start
        for waypoint in waypoints:
            pieces.append(self.single.solve(previous, rest, waypoint[None, :]))
            previous = waypoint
        chain_tau = np.array([piece.tau[0] for piece in pieces])
        chain_cost = float(sum(piece.cost for piece in pieces))
        from_chain = self.full.guess(
            start, rest, waypoints, chain_tau, np.zeros((len(waypoints) - 1, len(rest)))
        )
        candidates = [
            self.full.solve(start, rest, waypoints),
            self.full.solve(start, rest, waypoints, warm_start=from_chain),
        ]
        converged = [result for result in candidates if result.ok] or candidates
        best = min(converged, key=lambda result: result.cost)
        return OpenLoopResult(
            float(np.sum(best.tau)), float(np.sum(chain_tau)), float(best.cost), chain_cost
        )
