"""Write a two-phase task and solve its waypoints (docs/how-to-write-a-task.md).

The Panda's tool centre point first touches a target point from above with the gripper
pointing down, then lifts it 10 cm; a manipulation dof ``lift`` (the lift height) is
shared by both waypoints and bounded. Run with ``python examples/01_write_a_task.py``.
"""

import casadi as ca
import numpy as np

import secmpc_casadi as sm

TCP = "panda_hand_tcp"
kinematics = sm.Kinematics.from_urdf(
    sm.example_robot_urdf("panda"),
    locked_joints={"panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04},
)

pointing_down = sm.equality("tcp_points_down", lambda s: sm.frames.axis(s, TCP, "z")[:2])
touch = sm.equality("tcp_at_target", lambda s: sm.frames.position(s, TCP) - s.param("target"))


def lifted(s):
    """TCP above the target by the lift height (a manipulation dof)."""
    return sm.frames.position(s, TCP) - s.param("target") - ca.vertcat(0, 0, s.dof("lift"))


# Running constraint of the lift phase: stay above the table.
above_table = sm.inequality("tcp_above_table", lambda s: 0.02 - sm.frames.position(s, TCP)[2])

problem = sm.SequenceProblem(
    "touch_and_lift",
    kinematics,
    phases=(
        sm.Phase("touch", (touch, pointing_down)),
        sm.Phase("lift", (sm.equality("tcp_lifted", lifted), pointing_down), (above_table,)),
    ),
    dofs=(sm.ManipulationDof("lift", 1, lower=0.1, upper=0.3),),
    parameters=(sm.Parameter("target", 3, "target point x, y, z [m]"),),
    home=np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]),
)

if __name__ == "__main__":
    solver = sm.WaypointsSolver(problem)
    # Phase 1 (the first argument): solve x_1:K from the robot at its home pose.
    result = solver.solve(1, problem.home, {"target": [0.5, 0.1, 0.05]})
    print(result.summary())
    for phase, q in zip(problem.phases, result.q, strict=True):
        print(f"{phase.name:>6}: tcp at {np.round(kinematics.frame_position(TCP, q), 4)}")
    print("lift height:", result.dof(problem, "lift")[0])
