"""The cycle's input: the RAISE and REJECT policies of SecMPC.step, on the point task.

Under REJECT a bad field keeps its last valid value (REJECTED), data too old holds the
robot (STALE_MEASUREMENT, HOLD), a robot state that is not this cycle's is estimated by
the command the robot tracks (no jump back), and a hold brakes from there. Property
tests: any input under RAISE gives a valid report or InvalidInputError; under REJECT
nothing raises and the command is always finite.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from secmpc_casadi.background import BackgroundMode
from secmpc_casadi.cycle import CycleEvent, CycleStatus, SecMPC, SecMPCOptions
from secmpc_casadi.exceptions import InvalidInputError
from secmpc_casadi.measurement import MeasurementPolicy
from secmpc_casadi.problems import point_sequence

PERIOD = 0.03
TARGETS = point_sequence.DEFAULT_TARGETS.ravel()
Q0 = point_sequence.INITIAL_CONFIGURATION


@pytest.fixture(scope="module")
def problem():
    return point_sequence.build()


def _controller(problem, policy: MeasurementPolicy) -> SecMPC:
    options = SecMPCOptions(measurements=policy, background=BackgroundMode.INLINE)
    controller = SecMPC(problem, options)
    controller.prepare()
    return controller


@pytest.fixture(scope="module")
def rejecting(problem):
    return _controller(problem, MeasurementPolicy.REJECT)


@pytest.fixture(scope="module")
def raising(problem):
    return _controller(problem, MeasurementPolicy.RAISE)


def _track(mpc, cycles: int):
    """``cycles`` good cycles of a perfectly tracked robot from the start; returns the
    time, the state and the last report."""
    time, q, qdot, report = 0.0, Q0, np.zeros(3), None
    for _ in range(cycles):
        report = mpc.step(time, q, qdot, {"targets": TARGETS})
        time += PERIOD
        q, qdot = report.path.position(time), report.path.velocity(time)
    return time, q, qdot, report


def test_a_bad_pose_is_rejected_and_its_last_valid_value_used(rejecting):
    rejecting.reset()
    time, q, qdot, good = _track(rejecting, 5)
    bad = TARGETS.copy()
    bad[1] = math.nan
    report = rejecting.step(time, q, qdot, {"targets": bad})
    assert CycleEvent.REJECTED in report.events and report.status is CycleStatus.DEGRADED
    assert report.rejected[0].startswith("targets:")
    np.testing.assert_allclose(report.waypoints[0], TARGETS[:3], atol=1e-6)  # last valid
    assert np.all(np.isfinite(report.path.positions))


def test_the_raise_policy_raises_naming_the_field(raising):
    raising.reset()
    with pytest.raises(InvalidInputError, match="targets"):
        raising.step(0.0, Q0, np.zeros(3), {"targets": TARGETS[:-1]})
    with pytest.raises(InvalidInputError, match="measured q"):
        raising.step(0.0, None, np.zeros(3), {"targets": TARGETS})
    with pytest.raises(InvalidInputError, match="measured_at"):
        raising.step(0.0, Q0, np.zeros(3), {"targets": TARGETS}, measured_at="soon")


def test_a_missing_state_is_estimated_by_the_command_not_the_last_valid_one(rejecting):
    rejecting.reset()
    time, q, qdot, good = _track(rejecting, 10)
    assert np.linalg.norm(qdot) > 0.1  # moving: the last valid q is behind the robot
    report = rejecting.step(time, None, None, {"targets": TARGETS})
    assert CycleEvent.REJECTED in report.events and CycleEvent.HOLD not in report.events
    np.testing.assert_allclose(report.path.positions[0], good.path.position(time), atol=1e-9)


def test_data_older_than_the_bound_holds_braking_from_the_commanded_state(rejecting):
    rejecting.reset()
    time, q, qdot, previous = _track(rejecting, 10)
    delay = 2 * rejecting.options.stale_after_s  # a delay spike: every message this late
    for _ in range(10):
        report = rejecting.step(time, q, qdot, {"targets": TARGETS}, measured_at=time - delay)
        if CycleEvent.HOLD in report.events:
            break
        previous = report
        time += PERIOD
    assert CycleEvent.STALE_MEASUREMENT in report.events
    assert report.status is CycleStatus.FAILED
    path = report.path
    # continuous with the command: same position and velocity, then at rest
    np.testing.assert_allclose(path.position(time), previous.path.position(time), atol=1e-9)
    np.testing.assert_allclose(path.velocity(time), previous.path.velocity(time), atol=1e-9)
    step = rejecting.options.short_path.step_s
    later = time + 2 * step
    np.testing.assert_allclose(path.velocity(later), 0.0, atol=1e-12)
    speed = np.abs(previous.path.velocity(time)).max()
    assert np.abs(path.position(later) - path.position(time)).max() <= speed * step


def test_a_repeated_message_is_no_new_measurement_and_goes_stale(rejecting):
    rejecting.reset()
    time, q, qdot, _ = _track(rejecting, 5)
    stamp = time - PERIOD  # the sensor repeats the last message with its time stamp
    events = []
    for _ in range(6):
        report = rejecting.step(time, q, qdot, {"targets": TARGETS}, measured_at=stamp)
        events.append(set(report.events))
        time += PERIOD
    assert CycleEvent.HOLD not in events[0]
    assert CycleEvent.HOLD in events[-1]  # older than stale_after_s by then


def test_missing_data_recovers_when_measurements_return(rejecting):
    rejecting.reset()
    time, q, qdot, _ = _track(rejecting, 5)
    for _ in range(6):
        report = rejecting.step(time, None, None, {})
        time += PERIOD
    assert CycleEvent.HOLD in report.events
    q, qdot = report.path.position(time), report.path.velocity(time)
    report = rejecting.step(time, q, qdot, {"targets": TARGETS})
    assert report.status is CycleStatus.OK


# -- property tests -------------------------------------------------------------------
FINITE = st.floats(-1e3, 1e3, allow_nan=False)
ODD = st.one_of(
    st.none(),
    st.just(math.nan),
    st.just(math.inf),
    st.just("a string"),
    st.just({"a": 1}),
    st.booleans(),
    st.integers(-5, 5),
    st.lists(FINITE, max_size=4),
    st.lists(st.lists(FINITE, max_size=3), max_size=3),
)


def _vector(size: int):
    good = st.lists(FINITE, min_size=size, max_size=size).map(np.array)
    huge = st.lists(st.sampled_from([1e300, -1e300, 1e150]), min_size=size, max_size=size)

    def corrupt(values, index, value):
        values = np.array(values, dtype=float)
        values[index % size] = value
        return values

    broken = st.builds(
        corrupt, good, st.integers(0, size - 1), st.sampled_from([math.nan, -math.inf])
    )
    return st.one_of(good, good, huge, broken, ODD)


PARAMETERS = st.one_of(
    st.fixed_dictionaries({"targets": _vector(TARGETS.size)}),
    st.fixed_dictionaries({"targets": _vector(TARGETS.size), "unknown": FINITE}),
    st.just({}),
    st.none(),
    st.just([1, 2, 3]),
)
CYCLE = st.tuples(
    st.one_of(st.floats(0.0, 0.2), st.just(-0.5), st.just(math.nan)),  # time increment
    _vector(3),
    _vector(3),
    PARAMETERS,
    st.one_of(st.none(), st.floats(-0.5, 0.0), st.just("late"), st.just(math.inf)),  # age
)
PROPERTY = settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _run(mpc, cycles):
    """Feed ``cycles``, starting from a valid one; yields each report."""
    time = 0.0
    yield mpc.step(time, Q0, np.zeros(3), {"targets": TARGETS})
    for increment, q, qdot, parameters, age in cycles:
        time_given = time + increment if isinstance(increment, float) else increment
        if isinstance(time_given, float) and math.isfinite(time_given) and time_given >= time:
            time = time_given
        measured_at = age if not isinstance(age, float) or not math.isfinite(age) else time + age
        yield mpc.step(time_given, q, qdot, parameters, measured_at=measured_at)


@PROPERTY
@given(st.lists(CYCLE, min_size=1, max_size=8))
@example(  # found by CI: q = 1e150 gave τ = (3e75, 0.01, 0.01), knot times equal as doubles
    [
        (0.0, None, np.zeros(3), {}, None),
        (0.0, [1e150] * 3, None, {"targets": np.eye(1, 9, 8).ravel()}, None),
    ]
)
def test_reject_never_raises_and_commands_stay_finite(rejecting, cycles):
    rejecting.reset()
    for report in _run(rejecting, cycles):
        path = report.path
        assert np.all(np.isfinite(path.positions)) and np.all(np.isfinite(path.velocities))
        times = report.time + np.linspace(0.0, 1.5, 7)
        assert np.all(np.isfinite([path.position(t) for t in times]))
        assert np.all(np.isfinite([path.velocity(t) for t in times]))


@PROPERTY
@given(st.lists(CYCLE, min_size=1, max_size=8))
def test_raise_gives_a_valid_report_or_invalid_input(raising, cycles):
    raising.reset()
    reports = _run(raising, cycles)
    while True:
        try:
            report = next(reports)
        except StopIteration:
            break
        except InvalidInputError as error:
            assert str(error) and "\n" not in str(error)
            break
        assert np.all(np.isfinite(report.path.positions))
