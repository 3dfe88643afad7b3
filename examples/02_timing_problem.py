"""The timing problem alone: τ and waypoint velocities of a cubic spline (paper eq. TimingP).

From rest at the origin through three 2D waypoints, minimize total time plus α times the
squared acceleration. Prints τ, the total time, the waypoint velocities and a check that
the spline passes each waypoint at its time, then re-solves warm from the solution.
Run with ``python examples/02_timing_problem.py``.
"""

import numpy as np

import secmpc_casadi as sm

waypoints = np.array([[1.0, 0.0], [1.0, 1.0], [0.0, 1.5]])
problem = sm.TimingProblem(
    num_waypoints=3, dimension=2, options=sm.TimingOptions(time_cost=1.0, ctrl_cost=1.0)
)
result = problem.solve(x0=np.zeros(2), v0=np.zeros(2), waypoints=waypoints)
print(f"status {result.status.value}, {result.iterations} iterations")
print("tau [s]:", np.round(result.tau, 4), " total", round(float(result.tau.sum()), 4))
print("waypoint velocities v_1, v_2:", np.round(result.vels, 4).tolist())

spline = result.spline()  # ξ*: position, velocity and acceleration at any time
arrival = np.cumsum(result.tau)
error = np.max(np.abs(spline.position(arrival) - waypoints))
print(f"largest distance of ξ*(t_k) from x_k: {error:.1e}")
assert error < 1e-9 and np.allclose(spline.velocity(arrival[-1]), 0.0)

again = problem.solve(np.zeros(2), np.zeros(2), waypoints, warm_start=result)
same = np.allclose(again.tau, result.tau)
print(f"warm re-solve: {again.iterations} iterations, same tau: {same}")
