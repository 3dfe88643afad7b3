"""The UR5's tool passes a via point in a given orientation, then rests pointing down.

Phase 1 puts the tool flange ``tool0`` at a via point with a full orientation: tilted
by ``tilt`` from pointing down, about an axis at angle ``yaw`` in the horizontal plane
(the parameter ``via``: x, y, z [m], yaw, tilt [rad]). With 6 joints and 6 rows (3 of
position, 3 of orientation) the via waypoint has no null space. Phase 2 puts the tool at
a goal point pointing down (5 rows: a one-dimensional null space, the tool's yaw).

    secmpc run examples/tasks/via_point.py --kinematic --json out/via.json
"""

import casadi as ca
import numpy as np

import secmpc_casadi as sm

TOOL = "tool0"
#: elbow up, tool pointing down 0.43 m above the base [rad]
INITIAL_CONFIGURATION = np.array([0.0, -1.571, 1.571, -1.571, -1.571, 0.0])
KINEMATICS = sm.Kinematics.from_urdf(sm.example_robot_urdf("ur5"))
#: pointing down: tool x along world x, tool z along world −z
DOWN = ca.DM([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])


def via_rotation(yaw, tilt):
    """Orientation of the via waypoint: R_z(yaw) R_x(tilt) R_z(−yaw) · DOWN."""
    c, s = ca.cos(tilt), ca.sin(tilt)
    tilt_about_x = ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))
    turn = sm.geometry.yaw_rotation(yaw)
    return turn @ tilt_about_x @ turn.T @ DOWN


def _oriented_as(s, rotation) -> ca.SX:
    """Three rows, zero when the tool frame has ``rotation`` (near it: see the sign
    inequality): z ⊥ x_t, z ⊥ y_t, x ⊥ y_t."""
    x, z = sm.frames.axis(s, TOOL, "x"), sm.frames.axis(s, TOOL, "z")
    return ca.vertcat(
        ca.dot(z, rotation[:, 0]), ca.dot(z, rotation[:, 1]), ca.dot(x, rotation[:, 1])
    )


def _same_side(s, rotation) -> ca.SX:
    """Keeps the solution on the right branch: x·x_t ≥ 1/2 and z·z_t ≥ 1/2."""
    x, z = sm.frames.axis(s, TOOL, "x"), sm.frames.axis(s, TOOL, "z")
    return ca.vertcat(0.5 - ca.dot(x, rotation[:, 0]), 0.5 - ca.dot(z, rotation[:, 2]))


def build() -> sm.SequenceProblem:
    """Two phases: the via pose, then the goal point pointing down."""

    def rotation(s):
        return via_rotation(s.param("via")[3], s.param("via")[4])

    via = sm.Phase(
        "via",
        (
            sm.equality("tool_at_via", lambda s: sm.frames.position(s, TOOL) - s.param("via")[:3]),
            sm.equality("tool_oriented_at_via", lambda s: _oriented_as(s, rotation(s))),
            sm.inequality("tool_orientation_branch", lambda s: _same_side(s, rotation(s))),
        ),
    )
    goal = sm.Phase(
        "goal",
        (
            sm.equality("tool_at_goal", lambda s: sm.frames.position(s, TOOL) - s.param("goal")),
            sm.equality("tool_points_down", lambda s: sm.frames.axis(s, TOOL, "z")[:2]),
            sm.inequality("tool_not_upside_down", lambda s: sm.frames.axis(s, TOOL, "z")[2] + 0.5),
        ),
    )
    return sm.SequenceProblem(
        "via_point",
        KINEMATICS,
        (via, goal),
        parameters=(
            sm.Parameter("via", 5, "x, y, z [m], yaw, tilt [rad] of the via pose"),
            sm.Parameter("goal", 3, "x, y, z of the goal point [m]"),
        ),
        home=INITIAL_CONFIGURATION,
    )


def sample_parameters(rng: np.random.Generator) -> dict:
    """A via pose 0.25–0.4 m up, tilted 0.3–0.5 rad; a goal point 0.1–0.2 m up."""
    via = [
        rng.uniform(0.35, 0.55),
        rng.uniform(-0.25, 0.25),
        rng.uniform(0.25, 0.4),
        rng.uniform(-np.pi, np.pi),
        rng.uniform(0.3, 0.5),
    ]
    goal = [rng.uniform(0.3, 0.55), rng.uniform(-0.35, 0.35), rng.uniform(0.1, 0.2)]
    return {"via": np.array(via), "goal": np.array(goal)}


def task_error(parameters, q) -> float:
    """Distance of the tool from the goal point [m]."""
    return float(np.linalg.norm(KINEMATICS.frame_position(TOOL, q) - parameters["goal"]))
