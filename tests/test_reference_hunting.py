"""Tests of the experiment code's hunting loop (sims.reference_hunting)."""

import numpy as np
import pytest

from secmpc_casadi.exceptions import InvalidInputError, InvalidOptionError
from secmpc_casadi.sims.reference_hunting import (
    BaselineUpdate,
    ReferenceHunter,
    ReferenceHuntingOptions,
)
from secmpc_casadi.timing import TimingProblem

WAYPOINTS = np.array(
    [[0.3, -0.2, 0.9], [-0.1, 0.4, 1.3], [0.4, 0.3, 0.6], [-0.3, -0.4, 1.2], [0.2, 0.0, 1.4]]
)
STATIC = ReferenceHuntingOptions(rate_hz=0.0, sigma=0.0, baseline_update="at-passage")


@pytest.fixture(scope="module")
def hunter() -> ReferenceHunter:
    return ReferenceHunter(3, len(WAYPOINTS), STATIC)


def test_full_sequence_flies_the_open_loop_optimum(hunter):
    optimum = TimingProblem(len(WAYPOINTS), 3).solve(np.zeros(3), np.zeros(3), WAYPOINTS)
    outcome = hunter.run(WAYPOINTS, np.random.default_rng(0), full_sequence=True)
    assert outcome.completed and len(outcome.passage_times) == len(WAYPOINTS)
    assert outcome.perturbations == 0 and outcome.loop_backs == 0
    # static waypoints: every re-solve keeps the optimum (Bellman consistency), so each
    # passage is the first sample of the optimum within θ of its waypoint
    times = STATIC.sample_s * np.arange(round(optimum.tau.sum() / STATIC.sample_s) + 2)
    positions = optimum.spline().position(times)
    expected, index = [], 0
    for waypoint in WAYPOINTS:
        errors = np.max(np.abs(positions[index:] - waypoint), axis=1)
        index += int(np.flatnonzero(errors < STATIC.tolerance)[0])
        expected.append(times[index])
        index += 1
    # (a few samples of slack: near rest the distance to the last waypoint shrinks slowly,
    # so the solver's tolerance moves its first sample within θ by a few samples)
    np.testing.assert_allclose(outcome.passage_times, expected, atol=5 * STATIC.sample_s)
    assert np.all(np.asarray(expected) <= np.cumsum(optimum.tau) + STATIC.sample_s)


def test_baseline_told_at_passage_stops_at_every_waypoint(hunter):
    full = hunter.run(WAYPOINTS, np.random.default_rng(0), full_sequence=True)
    baseline = hunter.run(WAYPOINTS, np.random.default_rng(0), full_sequence=False)
    assert baseline.completed
    assert full.total_time < baseline.total_time
    assert np.all(np.diff(baseline.passage_times) > 0)


def test_zero_steps_change_nothing_for_the_full_sequence(hunter):
    events = ReferenceHunter(3, len(WAYPOINTS), ReferenceHuntingOptions(rate_hz=5.0, sigma=0.0))
    rng = np.random.default_rng(1)
    with_events = events.run(WAYPOINTS, rng, full_sequence=True)
    static = hunter.run(WAYPOINTS, np.random.default_rng(1), full_sequence=True)
    assert with_events.perturbations > 0
    assert with_events.perturbations == len(with_events.intervention_times)
    assert with_events.passage_times == pytest.approx(static.passage_times, abs=1e-9)


def test_baseline_told_at_events_waits_for_them():
    # one event a second: after each passage the baseline idles until the next event
    slow = ReferenceHuntingOptions(rate_hz=1.0, sigma=0.0, baseline_update=BaselineUpdate.AT_EVENT)
    told = ReferenceHuntingOptions(rate_hz=1.0, sigma=0.0, baseline_update="at-passage")
    for seed in range(2):
        waiting = ReferenceHunter(3, 5, slow).run(WAYPOINTS, np.random.default_rng(seed), False)
        at_once = ReferenceHunter(3, 5, told).run(WAYPOINTS, np.random.default_rng(seed), False)
        assert waiting.total_time > at_once.total_time


def test_jumps_move_the_approached_waypoint():
    options = ReferenceHuntingOptions(rate_hz=2.0, sigma=0.05, time_limit_s=30.0)
    outcome = ReferenceHunter(3, 5, options).run(WAYPOINTS, np.random.default_rng(3), True)
    assert outcome.perturbations > 0
    assert all(0 <= time <= outcome.total_time for time in outcome.intervention_times)


def test_time_limit_ends_an_unfinished_trial():
    options = ReferenceHuntingOptions(rate_hz=0.0, sigma=0.0, time_limit_s=1.0)
    outcome = ReferenceHunter(3, 5, options).run(WAYPOINTS, np.random.default_rng(0), True)
    assert not outcome.completed and outcome.total_time == 1.0


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"tolerance": 0.0}, "tolerance"),
        ({"rate_hz": -1.0}, "rate_hz"),
        ({"cycle_s": 0.0105}, "multiple of sample_s"),
        ({"rate_hz": 2000.0}, "one jump per sample"),
        ({"baseline_update": "never"}, "'at-event'"),
    ],
)
def test_option_validation_names_the_bad_value(changes, message):
    with pytest.raises(InvalidOptionError, match=message):
        ReferenceHuntingOptions(**changes)


def test_rejects_waypoints_of_the_wrong_shape(hunter):
    with pytest.raises(InvalidInputError, match=r"\(5, 3\)"):
        hunter.run(np.zeros((4, 3)), np.random.default_rng(0), True)
