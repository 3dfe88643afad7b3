r"""Pick-and-place (paper, "Reactive Pick-and-Place"): stack the red box on the green box.

World frame: the Panda base, table top at ``z = 0``; box poses are parameters
``(x, y, z, yaw)`` of their centres. The fingers are locked open in this kinematic
model; grasping (closing them, or an attachment in simulation) is the simulator's
business, the waypoint problem only decides where the hand is.

Manipulation dofs: ``grasp`` (3,), the red box centre in the tool-centre-point frame
``panda_hand_tcp``, one copy per waypoint, kept constant from grasp to place by
:func:`~secmpc_casadi.features.constancy` running constraints (the paper's constant
relative grasp). With :math:`p, R` the TCP pose and :math:`g` the grasp, the box centre
held in the hand is :math:`c = p + R g`. Phases:

1. ``pre_grasp``: TCP 10 cm above the red box, pointing down, fingers across two faces;
2. ``grasp``: :math:`c` equals the red box centre, same orientation constraints;
3. ``pre_place``: :math:`c` 10 cm above its place on the green box (grasp constant);
4. ``place``: :math:`c` on top of the green box (grasp constant), pointing down.

While carrying (phases 3–4) the measured red box is monitored to stay within 2 cm of
:math:`c`; a box taken from the hand makes the cycle backtrack.

"Fingers across two faces" is :math:`(y^\top e_x)(y^\top e_y) = 0` for the hand's
finger axis :math:`y` and the box axes :math:`e_x, e_y`: zero when the fingers close
along either face normal, with a non-zero gradient there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

import secmpc_casadi as sm
from secmpc_casadi.problems.panda import FINGERS_OPEN, PANDA_HOME, TCP, panda_kinematics

INITIAL_CONFIGURATION = PANDA_HOME


@dataclass(frozen=True)
class PickPlaceScene:
    """Geometry of the pick-and-place scene [m].

    Attributes:
        red_half: half width of the red cube (graspable: below the 4 cm finger opening).
        green_half: half width of the green cube.
        approach_height: height of the pre-grasp and pre-place waypoints above their
            targets.
        grasp_range: bounds of the grasp offset along the TCP x and z axes (the finger
            axis y is centred within 5 mm).
        hold_tolerance: how far the measured box may be from where the grasp holds it
            before the carrying phases count as failed [m].
    """

    red_half: float = 0.025
    green_half: float = 0.05
    approach_height: float = 0.10
    grasp_range: float = 0.01
    hold_tolerance: float = 0.02


def hand_kinematics() -> sm.Kinematics:
    """Panda with the fingers locked open."""
    return panda_kinematics(FINGERS_OPEN)


def _held_box_centre(s) -> ca.SX:
    return sm.frames.point_in_frame(s, TCP, s.dof("grasp"))


def _pointing_down() -> tuple:
    """TCP z axis straight down: its horizontal part is zero (two rows) and z < 0."""
    return (
        sm.equality("tcp_points_down", lambda s: sm.frames.axis(s, TCP, "z")[:2]),
        sm.inequality("tcp_not_upside_down", lambda s: sm.frames.axis(s, TCP, "z")[2] + 0.5),
    )


def _fingers_across(box: str):
    def rows(s) -> ca.SX:
        fingers = sm.frames.axis(s, TCP, "y")
        rotation = sm.geometry.yaw_rotation(s.param(box)[3])
        return sm.geometry.scalar_product(fingers, rotation[:, 0]) * sm.geometry.scalar_product(
            fingers, rotation[:, 1]
        )

    return sm.equality(f"fingers_across_{box}", rows)


def build(scene: PickPlaceScene = PickPlaceScene()) -> sm.SequenceProblem:
    """The four-phase pick-and-place problem for ``scene``."""
    kinematics = hand_kinematics()
    up = ca.DM([0.0, 0.0, scene.approach_height])
    stack_offset = scene.green_half + scene.red_half

    def place_target(s) -> ca.SX:
        return s.param("green_box")[:3] + ca.DM([0.0, 0.0, stack_offset])

    keep_grasp = sm.constancy("grasp_constant", lambda s: s.dof("grasp"))
    # Monitored while carrying: the measured box is where the grasp says it is; if it is
    # taken from the hand, the cycle backtracks (the scenario's table returns to phase 1).
    box_in_hand = sm.inequality(
        "red_box_in_hand",
        lambda s: ca.norm_2(_held_box_centre(s) - s.param("red_box")[:3]) - scene.hold_tolerance,
        scope=sm.Scope.MONITOR,
    )
    down = _pointing_down()
    phases = (
        sm.Phase(
            "pre_grasp",
            (
                sm.equality(
                    "tcp_above_red_box",
                    lambda s: sm.frames.position(s, TCP) - s.param("red_box")[:3] - up,
                ),
                *down,
                _fingers_across("red_box"),
            ),
            gripper=sm.GripperAction.OPEN,
        ),
        sm.Phase(
            "grasp",
            (
                sm.equality(
                    "hand_holds_red_box", lambda s: _held_box_centre(s) - s.param("red_box")[:3]
                ),
                *down,
                _fingers_across("red_box"),
            ),
            gripper=sm.GripperAction.OPEN,
        ),
        sm.Phase(
            "pre_place",
            (
                sm.equality(
                    "red_box_above_green_box",
                    lambda s: _held_box_centre(s) - place_target(s) - up,
                ),
                *down,
            ),
            (keep_grasp, box_in_hand),
            gripper=sm.GripperAction.CLOSE,
        ),
        sm.Phase(
            "place",
            (
                sm.equality(
                    "red_box_on_green_box", lambda s: _held_box_centre(s) - place_target(s)
                ),
                *down,
            ),
            (keep_grasp, box_in_hand),
            gripper=sm.GripperAction.CLOSE,
        ),
    )
    r = scene.grasp_range
    return sm.SequenceProblem(
        "pick_place",
        kinematics,
        phases,
        dofs=(
            sm.ManipulationDof(
                "grasp", 3, lower=[-r, -0.005, -r], upper=[r, 0.005, r], shared=False
            ),
        ),
        parameters=(
            sm.Parameter("red_box", 4, "red box centre x, y, z [m] and yaw [rad]"),
            sm.Parameter("green_box", 4, "green box centre x, y, z [m] and yaw [rad]"),
        ),
        home=PANDA_HOME,
        joint_limit_margin=0.05,
        gripper_when_done=sm.GripperAction.OPEN,
    )


def sample_parameters(rng: np.random.Generator, scene: PickPlaceScene = PickPlaceScene()) -> dict:
    """A random reachable scene: both boxes on the table ahead of the robot, ≥ 20 cm
    apart."""
    red = np.array([rng.uniform(0.35, 0.6), rng.uniform(-0.3, 0.3)])
    for _ in range(100):
        green = np.array([rng.uniform(0.35, 0.6), rng.uniform(-0.3, 0.3)])
        if np.linalg.norm(green - red) >= 0.2:
            break
    yaw = rng.uniform(-math.pi / 4, math.pi / 4, 2)
    return {
        "red_box": np.array([*red, scene.red_half, yaw[0]]),
        "green_box": np.array([*green, scene.green_half, yaw[1]]),
    }
