"""Touch three points on a table in turn with the Panda's tool, pointing down.

The table top is the plane z = 0 of the robot's base frame; the points lie on it,
0.35–0.65 m in front of the robot and up to 0.3 m to either side. Every phase keeps the
tool centre point above the table (a running constraint of the whole problem). The arm
has 7 joints and each touch fixes 5 of them (3 position rows, 2 orientation rows), so
each waypoint has a two-dimensional null space.

    secmpc waypoints examples/tasks/three_touches.py --seed 3
    secmpc run examples/tasks/three_touches.py --kinematic --plot out/touches.png
"""

import numpy as np

import secmpc_casadi as sm

TCP = "panda_hand_tcp"
#: the Panda's "ready" pose, where every run starts [rad]
INITIAL_CONFIGURATION = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
NUM_POINTS = 3
KINEMATICS = sm.Kinematics.from_urdf(
    sm.example_robot_urdf("panda"),
    locked_joints={"panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04},
)


def _point(s, k: int):
    """Point k (0-based) of the parameter ``points``."""
    return s.param("points")[3 * k : 3 * k + 3]


def build() -> sm.SequenceProblem:
    """One phase per point: the tool centre point on it, the tool's z axis down."""
    pointing_down = sm.equality("tcp_points_down", lambda s: sm.frames.axis(s, TCP, "z")[:2])
    phases = [
        sm.Phase(
            f"touch_{k + 1}",
            (
                sm.equality(
                    f"tcp_at_point_{k + 1}",
                    lambda s, k=k: sm.frames.position(s, TCP) - _point(s, k),
                ),
                pointing_down,
            ),
        )
        for k in range(NUM_POINTS)
    ]
    above_table = sm.inequality("tcp_above_table", lambda s: -sm.frames.position(s, TCP)[2])
    return sm.SequenceProblem(
        "three_touches",
        KINEMATICS,
        phases,
        parameters=(sm.Parameter("points", 3 * NUM_POINTS, "x, y, z of each point [m]"),),
        home=INITIAL_CONFIGURATION,
        running=(above_table,),
    )


def sample_parameters(rng: np.random.Generator) -> dict:
    """Three points on the table top."""
    x = rng.uniform(0.35, 0.65, NUM_POINTS)
    y = rng.uniform(-0.3, 0.3, NUM_POINTS)
    return {"points": np.column_stack([x, y, np.zeros(NUM_POINTS)]).ravel()}


def task_error(parameters, q) -> float:
    """Distance of the tool centre point from the last point [m]."""
    last = np.asarray(parameters["points"])[-3:]
    return float(np.linalg.norm(KINEMATICS.frame_position(TCP, q) - last))
