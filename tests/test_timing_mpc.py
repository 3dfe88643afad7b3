import dataclasses

import numpy as np
import pytest

from secmpc_casadi.exceptions import InvalidInputError, InvalidOptionError
from secmpc_casadi.nlp import SolverStatus
from secmpc_casadi.sims.point_mass import run_hunting
from secmpc_casadi.timing_mpc import TimingEvent, TimingMPC, TimingMPCOptions

WAYPOINTS = np.array([[1.0, 0.0], [1.0, 1.0], [0.0, 1.5]])


def follow(mpc: TimingMPC, report, time: float, delta: float):
    """Perfect tracking: the state after δ on the reference of the last cycle."""
    return report.spline.position(time + delta), report.spline.velocity(time + delta)


def test_temporal_bellman_consistency():
    mpc = TimingMPC(WAYPOINTS)
    first = mpc.step(0.0, np.zeros(2), np.zeros(2))
    delta = 0.05
    x, v = follow(mpc, first, 0.0, delta)
    second = mpc.step(delta, x, v)
    assert first.status is second.status is SolverStatus.SOLVED
    assert TimingEvent.CUTOFF not in second.events
    assert second.tau[0] == pytest.approx(first.tau[0] - delta, abs=1e-7)
    np.testing.assert_allclose(second.tau[1:], first.tau[1:], atol=1e-7)
    np.testing.assert_allclose(second.vels, first.vels, atol=1e-7)
    assert second.iterations <= 2


def test_consistency_through_a_waypoint_transition():
    mpc = TimingMPC(WAYPOINTS)
    report = mpc.step(0.0, np.zeros(2), np.zeros(2))
    plan = report
    time, delta = 0.0, 0.1
    while mpc.phase == 1:
        x, v = follow(mpc, report, time, delta)
        time = round(time + delta, 12)
        report = mpc.step(time, x, v)
    assert TimingEvent.PROGRESSED in report.events
    # τ₂ is reduced by the real time spent after passing x₁
    passed_at = plan.tau[0]
    expected = plan.tau[1] - (time - passed_at)
    assert report.tau[0] == pytest.approx(expected, abs=1e-5)
    np.testing.assert_allclose(report.tau[1:], plan.tau[2:], atol=1e-5)


def test_runs_through_all_phases_to_done():
    outcome = run_hunting(TimingMPC(WAYPOINTS), np.random.default_rng(0))
    assert outcome.completed and len(outcome.passage_times) == 3
    assert outcome.loop_backs == 0
    assert np.all(np.diff(outcome.passage_times) > 0)


def test_cutoff_skips_the_timing_solve():
    mpc = TimingMPC(WAYPOINTS, TimingMPCOptions(cutoff_s=0.5))
    report = mpc.step(0.0, np.zeros(2), np.zeros(2))
    time = report.tau[0] - 0.3
    x, v = follow(mpc, report, 0.0, time)
    inside = mpc.step(time, x, v)
    assert TimingEvent.CUTOFF in inside.events
    assert inside.status is None and inside.iterations == 0
    assert inside.tau[0] == pytest.approx(report.tau[0] - time)
    np.testing.assert_allclose(
        inside.spline.position(time + 0.2), report.spline.position(time + 0.2), atol=1e-9
    )


def test_missed_waypoint_loops_back_with_tau_init():
    options = TimingMPCOptions(tau_init_s=1.3)
    mpc = TimingMPC(WAYPOINTS, options)
    report = mpc.step(0.0, np.zeros(2), np.zeros(2))
    late = report.tau[0] + 0.02
    far = np.array([5.0, 5.0])  # the point did not reach x₁
    missed = mpc.step(late, far, np.zeros(2))
    assert TimingEvent.MISSED in missed.events
    assert mpc.phase == 1
    assert missed.status is SolverStatus.SOLVED  # re-optimized from τ_init
    assert missed.tau[0] > 1.0
    # the same with a reported closest distance within tolerance progresses
    mpc2 = TimingMPC(WAYPOINTS, options)
    report = mpc2.step(0.0, np.zeros(2), np.zeros(2))
    progressed = mpc2.step(late, far, np.zeros(2), waypoint_distance=0.001)
    assert TimingEvent.PROGRESSED in progressed.events and mpc2.phase == 2


def test_backtracking_returns_to_the_previous_phase():
    mpc = TimingMPC(WAYPOINTS, TimingMPCOptions(tau_init_s=0.8))
    report = mpc.step(0.0, np.zeros(2), np.zeros(2))
    x, v = follow(mpc, report, 0.0, report.tau[0] + 0.01)
    mpc.step(report.tau[0] + 0.01, x, v)
    assert mpc.phase == 2
    mpc.backtrack()
    assert mpc.phase == 1
    again = mpc.step(report.tau[0] + 0.05, x, v)
    assert again.phase == 1 and len(again.tau) == 3
    assert TimingEvent.BACKTRACKED in again.events
    assert again.tau[0] > 0.5  # restarted from τ_init and re-optimized
    with pytest.raises(InvalidInputError, match="backtrack"):
        mpc.backtrack(to_phase=3)


def test_never_done_cycles_the_sequence():
    mpc = TimingMPC(WAYPOINTS, TimingMPCOptions(never_done=True))
    outcome = run_hunting(mpc, np.random.default_rng(0), time_limit_s=20.0)
    assert not outcome.completed
    assert mpc.passed > 2 * len(WAYPOINTS)
    assert outcome.loop_backs == 0


def test_lookahead_one_stops_at_every_waypoint():
    full = run_hunting(TimingMPC(WAYPOINTS), np.random.default_rng(0))
    one = run_hunting(TimingMPC(WAYPOINTS, TimingMPCOptions(lookahead=1)), np.random.default_rng(0))
    assert one.completed and full.completed
    assert full.total_time < one.total_time


def test_solver_failure_falls_back_to_the_last_solution(monkeypatch):
    mpc = TimingMPC(WAYPOINTS)
    first = mpc.step(0.0, np.zeros(2), np.zeros(2))
    problem = mpc.problem(3)
    original = problem.solve

    def failing(*args, **kwargs):
        result = original(*args, **kwargs)
        return dataclasses.replace(
            result, status=SolverStatus.FAILED, decision=np.full_like(result.decision, np.nan)
        )

    monkeypatch.setattr(problem, "solve", failing)
    x, v = follow(mpc, first, 0.0, 0.1)
    report = mpc.step(0.1, x, v)
    assert TimingEvent.FALLBACK in report.events
    assert report.status is SolverStatus.FAILED
    assert np.all(np.isfinite(report.tau))
    assert report.tau[0] == pytest.approx(first.tau[0] - 0.1)


def test_bad_measurements_and_options_are_rejected():
    mpc = TimingMPC(WAYPOINTS)
    with pytest.raises(InvalidInputError, match="x contains NaN"):
        mpc.step(0.0, [np.nan, 0.0], [0.0, 0.0])
    with pytest.raises(InvalidInputError, match="v must have shape"):
        mpc.step(0.0, [0.0, 0.0], [0.0, 0.0, 0.0])
    mpc.step(1.0, [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(InvalidInputError, match="time went backwards"):
        mpc.step(0.5, [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(InvalidInputError, match="waypoints must have shape"):
        mpc.set_waypoints(np.zeros((2, 2)))
    with pytest.raises(InvalidOptionError, match="cutoff_s"):
        TimingMPCOptions(cutoff_s=-1.0)
    with pytest.raises(InvalidOptionError, match="lookahead"):
        TimingMPCOptions(lookahead=0)
