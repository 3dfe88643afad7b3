"""The Panda's tool centre point reaches three points, 0.3 rad clear of its joint limits.

Only the position of the tool centre point is constrained (3 rows for 7 joints: a
four-dimensional null space at every waypoint), and every waypoint keeps
``JOINT_LIMIT_MARGIN`` from each joint limit (``SequenceProblem(joint_limit_margin=…)``,
a bound of every sub-problem). The points are spread over a wide box in front of the
robot, some close to its base, where the margins become active.

    secmpc run examples/tasks/redundant_reach.py --kinematic --seed 2
"""

import numpy as np

import secmpc_casadi as sm

TCP = "panda_hand_tcp"
INITIAL_CONFIGURATION = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
JOINT_LIMIT_MARGIN = 0.3  # [rad]
NUM_POINTS = 3
KINEMATICS = sm.Kinematics.from_urdf(
    sm.example_robot_urdf("panda"),
    locked_joints={"panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04},
)


def build() -> sm.SequenceProblem:
    """One phase per point: the tool centre point on it."""
    phases = [
        sm.Phase(
            f"reach_{k + 1}",
            (
                sm.equality(
                    f"tcp_at_point_{k + 1}",
                    lambda s, k=k: (
                        sm.frames.position(s, TCP) - s.param("points")[3 * k : 3 * k + 3]
                    ),
                ),
            ),
        )
        for k in range(NUM_POINTS)
    ]
    return sm.SequenceProblem(
        "redundant_reach",
        KINEMATICS,
        phases,
        parameters=(sm.Parameter("points", 3 * NUM_POINTS, "x, y, z of each point [m]"),),
        home=INITIAL_CONFIGURATION,
        joint_limit_margin=JOINT_LIMIT_MARGIN,
    )


def sample_parameters(rng: np.random.Generator) -> dict:
    """Points 0.25–0.65 m in front, ±0.45 m to the side, 0.05–0.6 m up."""
    points = np.column_stack(
        [
            rng.uniform(0.25, 0.65, NUM_POINTS),
            rng.uniform(-0.45, 0.45, NUM_POINTS),
            rng.uniform(0.05, 0.6, NUM_POINTS),
        ]
    )
    return {"points": points.ravel()}


def task_error(parameters, q) -> float:
    """Distance of the tool centre point from the last point [m]."""
    last = np.asarray(parameters["points"])[-3:]
    return float(np.linalg.norm(KINEMATICS.frame_position(TCP, q) - last))
