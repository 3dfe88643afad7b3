"""Fault injection: what each fault does to the measurements, the clock and the solvers,
the command check, and a run of the point task through faults under REJECT."""

from __future__ import annotations

import math

import numpy as np
import pytest

from secmpc_casadi.cycle import SecMPC, SecMPCOptions
from secmpc_casadi.measurement import MeasurementPolicy
from secmpc_casadi.nlp import NlpSolver
from secmpc_casadi.problems import point_sequence
from secmpc_casadi.sims.fault_injection import (
    CommandCheck,
    Fault,
    FaultKind,
    FaultyWorld,
    SolverCap,
    command_check,
)
from secmpc_casadi.sims.harness import Clock, HoldPath, run_loop
from secmpc_casadi.sims.perfect_tracking import PerfectTrackingWorld

PERIOD = 0.03
TARGETS = point_sequence.DEFAULT_TARGETS.ravel()


@pytest.fixture(scope="module")
def problem():
    return point_sequence.build()


def _world(problem, *faults: Fault) -> FaultyWorld:
    inner = PerfectTrackingWorld(point_sequence.INITIAL_CONFIGURATION, {"targets": TARGETS})
    check = command_check(problem, fallback_velocity=10.0)
    return FaultyWorld(inner, faults, "targets", check, np.random.default_rng(0), PERIOD)


def _measure(world: FaultyWorld, time: float):
    world.intervene(time, None)
    return world.measure(time)


@pytest.mark.parametrize(
    "kind, check",
    [
        (FaultKind.NAN_POSE, lambda m: math.isnan(m.parameters["targets"][1])),
        (FaultKind.INF_STATE, lambda m: m.q[1] == math.inf),
        (
            FaultKind.WRONG_SHAPE,
            lambda m: m.q.shape == (4,) and m.parameters["targets"].shape == (8,),
        ),
        (FaultKind.MISSING, lambda m: m.q is None and m.qdot is None and not m.parameters),
    ],
)
def test_a_sensor_fault_corrupts_its_window_only(problem, kind, check):
    world = _world(problem, Fault(kind, 0.06, 0.06, entry=1))
    before, during, after = (_measure(world, t) for t in (0.03, 0.06, 0.12))
    assert check(during)
    for clean in (before, after):
        assert clean.q.shape == (3,) and np.all(np.isfinite(clean.parameters["targets"]))


def test_frozen_and_delayed_messages_carry_their_old_time_stamps(problem):
    world = _world(
        problem,
        Fault(FaultKind.FROZEN, 0.09, 0.06),
        Fault(FaultKind.DELAY_SPIKE, 0.3, 0.1, magnitude=0.12),
    )
    stamps = {t: _measure(world, t).measured_at for t in np.arange(0.0, 0.45, PERIOD).round(2)}
    assert stamps[0.09] == stamps[0.12] == 0.06  # the last message before, repeated
    assert stamps[0.15] is None  # fresh again
    assert stamps[0.33] == pytest.approx(0.21)  # 0.12 s late
    assert stamps[0.42] is None


def test_a_compute_spike_delays_one_cycle_by_whole_periods(problem):
    world = _world(problem, Fault(FaultKind.COMPUTE_SPIKE, 0.06, PERIOD, magnitude=4))
    delays = []
    for time in (0.03, 0.06, 0.09):
        world.intervene(time, None)
        delays.append(world.extra_delay(time))
    assert delays == [0.0, pytest.approx(4 * PERIOD), 0.0]
    assert Clock(realtime=False, extra_delay=lambda t: 0.1).delay_s(5.0, 0.0) == 0.1


def test_the_solver_cap_patches_every_solve_and_is_undone():
    original = NlpSolver.solve
    cap = SolverCap(1)
    cap.activate()
    assert NlpSolver.solve is not original and cap.active
    cap.deactivate()
    assert NlpSolver.solve is original and not cap.active


def test_the_command_check_flags_nan_limits_and_speed():
    check = CommandCheck(np.full(2, -1.0), np.full(2, 1.0), np.full(2, 2.0))
    check.sample(HoldPath(np.zeros(2)), 0.0)
    assert check.ok
    check.sample(HoldPath(np.array([1.5, 0.0])), 0.0)
    assert not check.ok and check.position_excess == pytest.approx(0.5)
    assert check.largest_jump == pytest.approx(1.5)

    class Fast(HoldPath):
        def velocity(self, t):
            return np.array([3.0, np.nan])

    slow = CommandCheck(np.full(2, -1.0), np.full(2, 1.0), np.full(2, 2.0))
    slow.sample(Fast(np.zeros(2)), 0.0)
    assert slow.non_finite == 1 and not slow.ok


def test_the_point_task_rides_through_a_mix_of_faults(problem):
    mpc = SecMPC(problem, SecMPCOptions(measurements=MeasurementPolicy.REJECT))
    mpc.prepare()
    faults = (
        Fault(FaultKind.NAN_POSE, 0.3, 0.12),
        Fault(FaultKind.MISSING, 0.9, 0.3),
        Fault(FaultKind.ITERATION_CAP, 1.5, 0.3, magnitude=1),
        Fault(FaultKind.ARM_HELD, 2.1, 0.9),
        Fault(FaultKind.COMPUTE_SPIKE, 3.3, PERIOD, magnitude=5),
        Fault(FaultKind.DELAY_SPIKE, 3.9, 0.3, magnitude=0.2),
    )
    world = _world(problem, *faults)
    clock = Clock(realtime=False, extra_delay=world.extra_delay)
    try:
        outcome = run_loop(mpc, world, 20.0, period=PERIOD, clock=clock)
    finally:
        world.close()
        mpc.close()
    assert outcome.success and world.check.ok
    assert [fault.kind for fault, _ in world.started()] == [fault.kind for fault in faults]
    log = outcome.log
    assert np.any(log.column("event_rejected")) and np.any(log.column("event_hold"))
    delayed = (log.column("time") >= 3.9) & (log.column("time") < 4.2)
    assert np.any(log.column("event_stale_measurement")[delayed])  # measured_at reached it
    assert outcome.deadline_misses == 4  # the spike: 5 periods late, 4 boundaries skipped
    assert NlpSolver.solve.__name__ == "solve"  # the cap is undone
    held = (log.column("time") >= 2.2) & (log.column("time") < 3.0)
    assert np.ptp(log.column("q")[held], axis=0).max() < 1e-9  # held: the point stood still
