"""A timing-MPC loop in the style of ruckig's ``while otg.update(...) == Working``.

A perfectly tracked point passes five waypoints in 3D; every 0.1 s the timing MPC shifts
τ, checks whether the waypoint was reached (progress) and re-optimizes the remaining
timing warm-started. The loop runs until the report says the sequence is done.
Run with ``python examples/03_timing_mpc_loop.py``.
"""

import numpy as np

import secmpc_casadi as sm

waypoints = np.random.default_rng(0).uniform(-1.0, 1.0, (5, 3))
mpc = sm.TimingMPC(waypoints, sm.TimingMPCOptions(cutoff_s=0.1))
mpc.prepare()  # build the solvers for 5..1 remaining waypoints before the loop

time, period = 0.0, 0.1
x, v = np.zeros(3), np.zeros(3)
while not (report := mpc.step(time, x, v)).done:
    if sm.TimingEvent.PROGRESSED in report.events:
        print(f"t = {time:5.2f} s: passed waypoint {report.passed}, τ = {np.round(report.tau, 2)}")
    # The "robot": it follows the reference ξ* exactly until the next cycle.
    time = round(time + period, 12)
    x, v = report.spline.position(time), report.spline.velocity(time)
print(f"done at t = {time:.2f} s after {mpc.passed} waypoints")
assert mpc.passed == len(waypoints)
