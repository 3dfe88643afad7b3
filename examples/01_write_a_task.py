"""Write a two-phase task and solve its waypoints (docs/how-to-write-a-task.md).

The Panda's tool centre point first touches a target point from above with the gripper
pointing down, then lifts it 10 cm; a manipulation dof ``lift`` (the lift height) is
shared by both waypoints and bounded. Run with ``python examples/01_write_a_task.py``.
"""

import casadi as ca
import numpy as np

from secmpc_casadi.constraints import equality, inequality
from secmpc_casadi.features import frames
from secmpc_casadi.kinematics import Kinematics
from secmpc_casadi.problem import ManipulationDof, Parameter, Phase, SequenceProblem
from secmpc_casadi.robots import example_robot_urdf
from secmpc_casadi.waypoints import WaypointsSolver

TCP = "panda_hand_tcp"
kinematics = Kinematics.from_urdf(
    example_robot_urdf("panda"),
    locked_joints={"panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04},
)

pointing_down = equality("tcp_points_down", lambda s: frames.axis(s, TCP, "z")[:2])
touch = equality("tcp_at_target", lambda s: frames.position(s, TCP) - s.param("target"))


def lifted(s):
    """TCP above the target by the lift height (a manipulation dof)."""
    return frames.position(s, TCP) - s.param("target") - ca.vertcat(0, 0, s.dof("lift"))


# Running constraint of the lift phase: stay above the table.
above_table = inequality("tcp_above_table", lambda s: 0.02 - frames.position(s, TCP)[2])

problem = SequenceProblem(
    "touch_and_lift",
    kinematics,
    phases=(
        Phase("touch", (touch, pointing_down)),
        Phase("lift", (equality("tcp_lifted", lifted), pointing_down), (above_table,)),
    ),
    dofs=(ManipulationDof("lift", 1, lower=0.1, upper=0.3),),
    parameters=(Parameter("target", 3, "target point x, y, z [m]"),),
    home=np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]),
)

if __name__ == "__main__":
    solver = WaypointsSolver(problem)
    result = solver.solve(1, problem.home, {"target": [0.5, 0.1, 0.05]})
    print(result.summary())
    for phase, q in zip(problem.phases, result.q, strict=True):
        print(f"{phase.name:>6}: tcp at {np.round(kinematics.frame_position(TCP, q), 4)}")
    print("lift height:", result.dof(problem, "lift")[0])
