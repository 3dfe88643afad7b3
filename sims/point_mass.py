"""A point mass that follows the current MPC reference exactly (perfect tracking).

Between two control cycles at t and t + Δ the point moves along the reference spline the
cycle at t returned, so the only disturbances are those the experiment injects: here,
jumps of the waypoint being approached, drawn as a Poisson process with rate λ and
Gaussian steps of standard deviation σ per coordinate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from secmpc_casadi.timing_mpc import TimingMPC

_SAMPLES_PER_CYCLE = 50


@dataclass(frozen=True)
class HuntingOutcome:
    """Result of one hunting run.

    Attributes:
        completed: all waypoints were passed within the time limit.
        total_time: time of passing the last waypoint [s] (the limit if not completed).
        passage_times: time each passed waypoint was reached [s].
        loop_backs: number of missed waypoints (re-targeted after a loop).
        perturbations: number of waypoint jumps injected.
        cycles: number of control cycles run.
        solve_ms: timing solver time of every cycle that solved [ms].
    """

    completed: bool
    total_time: float
    passage_times: tuple[float, ...]
    loop_backs: int
    perturbations: int
    cycles: int
    solve_ms: tuple[float, ...]


def run_hunting(
    mpc: TimingMPC,
    rng: np.random.Generator,
    rate_hz: float = 0.0,
    sigma: float = 0.0,
    cycle_s: float = 0.1,
    time_limit_s: float = 60.0,
) -> HuntingOutcome:
    """Run the timing MPC from rest at the origin until done or the time limit.

    A waypoint counts as reached when the path since the last cycle came within the
    MPC's ``waypoint_tolerance`` (∞-norm) of it; the passage time is the time of closest
    approach. Perturbations accumulated during a cycle are applied at its end, so the
    waypoint is constant while the point moves.
    """
    dimension = mpc.dimension
    x, v = np.zeros(dimension), np.zeros(dimension)
    time, spline = 0.0, None
    passages: list[float] = []
    loop_backs = perturbations = cycles = 0
    solve_ms: list[float] = []
    closest_time = 0.0
    while time <= time_limit_s + 1e-9:
        distance = None
        if spline is not None:
            samples = np.linspace(time - cycle_s, time, _SAMPLES_PER_CYCLE + 1)
            errors = np.max(np.abs(spline.position(samples) - mpc.current_waypoint), axis=1)
            closest = int(np.argmin(errors))
            distance, closest_time = float(errors[closest]), float(samples[closest])
        passed_before = mpc.passed
        report = mpc.step(time, x, v, waypoint_distance=distance)
        cycles += 1
        if report.status is not None:
            solve_ms.append(report.solve_ms)
        if mpc.passed > passed_before:
            passages.append(closest_time)
        loop_backs += sum(event.value == "missed" for event in report.events)
        if report.done:
            return HuntingOutcome(
                True, passages[-1], tuple(passages), loop_backs, perturbations, cycles,
                tuple(solve_ms),
            )
        jumps = rng.poisson(rate_hz * cycle_s) if rate_hz > 0 else 0
        if jumps:
            perturbations += jumps
            waypoints = mpc.waypoints
            index = min(mpc.phase, mpc.num_waypoints) - 1
            waypoints[index] += rng.normal(0.0, sigma, (jumps, dimension)).sum(axis=0)
            mpc.set_waypoints(waypoints)
        spline = report.spline
        time = round(time + cycle_s, 12)
        x, v = spline.position(time), spline.velocity(time)
    return HuntingOutcome(
        False, time_limit_s, tuple(passages), loop_backs, perturbations, cycles, tuple(solve_ms)
    )
