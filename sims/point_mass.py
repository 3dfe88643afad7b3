"""A point mass that follows the current MPC reference exactly (perfect tracking).

Between two control cycles at t and t + Δ the point moves along the reference spline the
cycle at t returned, so the only disturbances are those the experiment injects: here,
jumps of the waypoint being approached, drawn as a Poisson process with rate λ and
Gaussian steps of standard deviation σ per coordinate.
"""

from __future__ import annotations

import time as wall_clock
from collections.abc import Sequence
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
        cycle_ms: wall time of every control cycle [ms].
        intervention_times: times at which the approached waypoint jumped [s].
    """

    completed: bool
    total_time: float
    passage_times: tuple[float, ...]
    loop_backs: int
    perturbations: int
    cycles: int
    solve_ms: tuple[float, ...]
    cycle_ms: tuple[float, ...]
    intervention_times: tuple[float, ...]


def run_hunting(
    mpc: TimingMPC,
    rng: np.random.Generator,
    rate_hz: float = 0.0,
    sigma: float = 0.0,
    cycle_s: float = 0.1,
    time_limit_s: float = 60.0,
    scripted: Sequence[tuple[float, np.ndarray]] = (),
    trace: list | None = None,
) -> HuntingOutcome:
    """Run the timing MPC from rest at the origin until done or the time limit.

    A waypoint counts as reached when the path since the last cycle came within the
    MPC's ``waypoint_tolerance`` (∞-norm) of it; the passage time is the time of closest
    approach. Perturbations accumulated during a cycle are applied at its end, so the
    waypoint is constant while the point moves.

    Args:
        scripted: extra jumps (time [s], displacement (d,)) of the approached waypoint,
            applied at the first cycle at or after their time.
        trace: if given, one dict per cycle is appended (time, x, phase, tau, events,
            waypoints) for plotting.
    """
    dimension = mpc.dimension
    x, v = np.zeros(dimension), np.zeros(dimension)
    time, spline = 0.0, None
    passages: list[float] = []
    loop_backs = perturbations = cycles = 0
    solve_ms: list[float] = []
    cycle_ms: list[float] = []
    intervention_times: list[float] = []
    pending = sorted(scripted, key=lambda item: item[0])
    closest_time = 0.0
    while time <= time_limit_s + 1e-9:
        distance = None
        if spline is not None:
            samples = np.linspace(time - cycle_s, time, _SAMPLES_PER_CYCLE + 1)
            errors = np.max(np.abs(spline.position(samples) - mpc.current_waypoint), axis=1)
            closest = int(np.argmin(errors))
            distance, closest_time = float(errors[closest]), float(samples[closest])
        passed_before = mpc.passed
        start = wall_clock.perf_counter()
        report = mpc.step(time, x, v, waypoint_distance=distance)
        cycle_ms.append((wall_clock.perf_counter() - start) * 1e3)
        cycles += 1
        if trace is not None:
            trace.append(
                {
                    "time": time,
                    "x": x.copy(),
                    "phase": report.phase,
                    "tau": report.tau.copy(),
                    "events": [event.value for event in report.events],
                    "waypoints": mpc.waypoints,
                }
            )
        if report.status is not None:
            solve_ms.append(report.solve_ms)
        if mpc.passed > passed_before:
            passages.append(closest_time)
        loop_backs += sum(event.value == "missed" for event in report.events)
        if report.done:
            break
        jumps = rng.poisson(rate_hz * cycle_s) if rate_hz > 0 else 0
        displacement = rng.normal(0.0, sigma, (jumps, dimension)).sum(axis=0)
        while pending and pending[0][0] <= time + 1e-9:
            displacement = displacement + np.asarray(pending.pop(0)[1], dtype=float)
            jumps += 1
        if jumps:
            perturbations += jumps
            intervention_times.append(time)
            waypoints = mpc.waypoints
            waypoints[min(mpc.phase, mpc.num_waypoints) - 1] += displacement
            mpc.set_waypoints(waypoints)
        spline = report.spline
        time = round(time + cycle_s, 12)
        x, v = spline.position(time), spline.velocity(time)
    completed = mpc.passed >= mpc.num_waypoints and not mpc.options.never_done
    return HuntingOutcome(
        completed,
        passages[-1] if completed else time_limit_s,
        tuple(passages),
        loop_backs,
        perturbations,
        cycles,
        tuple(solve_ms),
        tuple(cycle_ms),
        tuple(intervention_times),
    )
