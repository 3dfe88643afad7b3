"""The whole SecMPC cycle (Algorithm 1) against a kinematic world, with an intervention.

A point robot passes three targets inside corridors (``secmpc_casadi.problems.
point_sequence``). In phase 2 the experimenter moves the first two targets 0.5 m
sideways: the running constraint of phase 2 fails at the measured state, the cycle
backtracks to phase 1 and re-initiates. The world tracks each cycle's short path
perfectly (:class:`~secmpc_casadi.sims.perfect_tracking.PerfectTrackingWorld`), and the
loop keeps the ruckig shape: one ``step`` per cycle, a report with a status.
Run with ``python examples/04_cycle_in_a_kinematic_world.py``.
"""

import numpy as np

import secmpc_casadi as sm
from secmpc_casadi.problems import point_sequence
from secmpc_casadi.sims.perfect_tracking import PerfectTrackingWorld
from secmpc_casadi.sims.world import Command

problem = point_sequence.build(num_phases=3)
mpc = sm.SecMPC(problem)
mpc.prepare()  # build and compile every sub-problem before the loop

moved = []


def move_corridor(time, report, parameters):
    """The experimenter: in phase 2, move targets 1 and 2 sideways (once)."""
    if not moved and report is not None and report.phase == 2:
        parameters["targets"][[1, 4]] += 0.5
        moved.append(time)
        return {"kind": "move_corridor"}
    return None


world = PerfectTrackingWorld(
    point_sequence.INITIAL_CONFIGURATION,
    {"targets": point_sequence.DEFAULT_TARGETS.ravel()},
    intervention=move_corridor,
)
time, period, report = 0.0, mpc.options.cycle_period_s, None
while time < 20.0:
    world.intervene(time, report)
    measurement = world.measure(time)
    report = mpc.step(time, measurement.q, measurement.qdot, measurement.parameters)
    if report.events and sm.CycleEvent.CUTOFF not in report.events:
        print(report.summary())
    if report.status is sm.CycleStatus.FAILED:
        print("no valid path: the robot holds still")
    if report.done:
        break
    world.apply(Command(report.path))
    world.step(time, period)
    time = round(time + period, 12)
print(f"done at t = {time:.2f} s; final position {np.round(measurement.q, 3)}")
assert report.done and moved
