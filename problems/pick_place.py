r"""Pick-and-place (paper, "Reactive Pick-and-Place"): stack the red box on the green box.

World frame: the Panda base, table top at ``z = 0``; box poses are parameters
``(x, y, z, yaw)`` of their centres. The fingers are locked open in this kinematic
model; the task states what the gripper does in each phase (open, close), and closing
it is the robot's business: the waypoint problem only decides where the hand is.

Manipulation dofs: ``grasp`` (3,), the red box centre in the tool-centre-point frame
``panda_hand_tcp``, one copy per waypoint. With :math:`p, R` the TCP pose and :math:`g`
the grasp, the box centre held in the hand is :math:`c = p + R g`. The grasp is the
same from grasp to place (the paper's constant relative grasp): pre-place's grasp is
the box centre in the TCP frame of the previous configuration,
:math:`|g_3 - R_2^\top (b - p_2)| \le \epsilon` per axis, which is the grasp waypoint's
own :math:`g_2` while the grasp is ahead, and the grasp *as measured* (box and hand)
while carrying to pre-place, so a box that shifted in the fingers is placed where it
really is; place keeps it (:func:`~secmpc_casadi.features.constancy`). Phases:

1. ``pre_grasp``: TCP 10 cm above the red box, pointing down, fingers across two faces;
2. ``grasp``: :math:`c` equals the red box centre, same orientation constraints; on the
   way down the TCP stays over the box (its offset from the box centre within 8 mm
   along the finger axis and 1.5 cm along the pads, so the open fingers clear the box);
3. ``pre_place``: :math:`c` 10 cm above its place on the green box (grasp constant);
4. ``place``: :math:`c` on top of the green box (grasp constant), pointing down.

While carrying (phases 3–4) the measured red box is monitored to stay within 2 cm of
:math:`c`; a box taken from the hand makes the cycle backtrack.

The gripper is open in phases 1–2, closed in 3–4 (the grasp closes once the grasp
waypoint is reached) and open once done.

Collisions (:mod:`secmpc_casadi.problems.obstacles`), with spheres fitted to the
forearm, wrist and hand plus one per fingertip pad: in every phase, the hand and the
pads stay ``table_margin`` above the table (waypoints and short path), every sphere
stays ``obstacle_margin`` from the ``obstacle_stick`` and the forearm and wrist stay
``box_margin`` from the green box (short path); approaching and grasping, the pads
stay ``box_margin`` clear of the green box (waypoints and short path); while carrying,
the box, a sphere of radius :math:`\sqrt 3 a` around :math:`c` (a: the cube's half
width), stays ``obstacle_margin`` from the stick, and :math:`c` no lower than the cube
resting on the table; on the way to pre-place, the pads and the carried box stay
``box_margin`` clear of the green box (short path, monitored like every phase's running
constraint).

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
from secmpc_casadi.problems import obstacles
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
        grasp_range: bounds of the planned grasp offset along the TCP x and z axes (at
            the grasp waypoint).
        slip_range: bounds of the grasp offset along the TCP x and z axes while
            carrying (a box may shift in the fingers): the cube stays between the
            17.5 × 18.5 mm pads while its centre is within a half width and half a pad
            of the TCP. With 2 cm, a box that had slipped 2.4 cm made the carried grasp
            infeasible and the place waypoint fell back to a guessed grasp.
        grasp_tolerance: ε, how far the pre-place grasp may differ from the measured one
            per axis [m] (sensor noise).
        grasp_centring: bound of the grasp offset along the finger axis y (closing
            fingers centre the box between them).
        descent_width: how far the tool centre point may stray from the box centre
            along the finger axis while descending to grasp (the open fingers clear a
            face by 1.5 cm) [m].
        descent_face_width: the same along the pad faces (the TCP x axis) [m].
        hold_tolerance: how far the measured box may be from where the grasp holds it
            before the carrying phases count as failed [m].
        obstacle_margin: clearance kept between the arm's collision spheres (and the
            carried box) and the obstacle stick (short path).
        table_margin: clearance kept between the hand's and the fingertips' collision
            spheres and the table.
        box_margin: clearance kept between the forearm's and the wrist's collision
            spheres and the green box, and while carrying between the pads and the box
            and the green box (short path).
        table_tolerance: how far below its resting height the carried box centre may
            go (a numerical allowance: at the grasp it rests on the table) [m].
    """

    red_half: float = 0.025
    green_half: float = 0.05
    approach_height: float = 0.10
    grasp_range: float = 0.01
    slip_range: float = 0.035
    grasp_tolerance: float = 0.003
    grasp_centring: float = 0.001
    descent_width: float = 0.008
    descent_face_width: float = 0.015
    hold_tolerance: float = 0.02
    obstacle_margin: float = 0.02
    table_margin: float = 0.005
    box_margin: float = 0.005
    table_tolerance: float = 0.005


def hand_kinematics() -> sm.Kinematics:
    """Panda with the fingers locked open."""
    return panda_kinematics(FINGERS_OPEN)


#: Links of the arm whose collision spheres avoid obstacles, with spheres per link.
COLLISION_LINKS = {"panda_link5": 3, "panda_link6": 2, "panda_link7": 2, "panda_hand": 3}
#: Fingertip pad spheres: (finger frame, centre in it [m]); they cover the URDF's
#: 17.5 × 15.2 × 18.5 mm "rubber tip" boxes.
PAD_SPHERES = (
    ("panda_leftfinger", (0.0, 0.0076, 0.0453)),
    ("panda_rightfinger", (0.0, -0.0076, 0.0453)),
)
PAD_RADIUS = 0.015
#: The obstacle stick when there is none (far below the table).
NO_OBSTACLE_STICK = obstacles.NO_OBSTACLE_STICK


def collision_model(kinematics: sm.Kinematics, links=COLLISION_LINKS) -> sm.CollisionModel:
    """Spheres fitted to the meshes of ``links``, plus one per fingertip pad."""
    model = sm.CollisionModel.from_urdf(
        sm.example_robot_urdf("panda"), kinematics, spheres_per_link=links, links=list(links)
    )
    return _with_pads(model)


def _with_pads(model: sm.CollisionModel) -> sm.CollisionModel:
    """``model`` with one sphere per fingertip pad added (:data:`PAD_SPHERES`)."""
    for frame, centre in PAD_SPHERES:
        model.add_sphere(frame, centre, PAD_RADIUS)
    return model


def _collision_constraints(kinematics: sm.Kinematics, scene: PickPlaceScene) -> tuple:
    """Hand and pads above the table; every sphere clear of the obstacle stick; the
    forearm and the wrist clear of the green box (the hand's spheres, which bound its
    20 cm width, would keep it from grasping a box next to the green one; while
    carrying, the pads and the box keep clear of it instead)."""
    hand = collision_model(kinematics, {"panda_hand": COLLISION_LINKS["panda_hand"]})
    arm_links = {link: count for link, count in COLLISION_LINKS.items() if link != "panda_hand"}
    arm = sm.CollisionModel.from_urdf(
        sm.example_robot_urdf("panda"),
        kinematics,
        spheres_per_link=arm_links,
        links=list(arm_links),
    )
    return (
        obstacles.table_clearance(hand, scene.table_margin, "hand_above_table"),
        obstacles.stick_clearance(collision_model(kinematics), scene.obstacle_margin),
        obstacles.cube_clearance(
            arm, scene.box_margin, "green_box", scene.green_half, "arm_clear_of_green_box"
        ),
    )


def _descent(scene: PickPlaceScene):
    """While descending to grasp, the TCP stays over the box: its horizontal offset
    from the box centre within ``descent_width`` along the finger axis and
    ``descent_face_width`` along the pads."""

    def rows(s) -> ca.SX:
        offset = sm.frames.position(s, TCP) - s.param("red_box")[:3]
        across = sm.geometry.scalar_product(sm.frames.axis(s, TCP, "y"), offset)
        along = sm.geometry.scalar_product(sm.frames.axis(s, TCP, "x"), offset)
        return ca.vertcat(
            across - scene.descent_width,
            -across - scene.descent_width,
            along - scene.descent_face_width,
            -along - scene.descent_face_width,
        )

    return sm.inequality("tcp_over_red_box", rows, scale=10.0)


def _pad_model(kinematics: sm.Kinematics) -> sm.CollisionModel:
    """The fingertip pads' spheres alone."""
    return _with_pads(sm.CollisionModel(kinematics))


def _pads_clear_while_grasping(kinematics: sm.Kinematics, scene: PickPlaceScene):
    """Approaching and grasping, the fingertip pads stay ``box_margin`` clear of the
    green box, at the waypoints too: a red box dropped beside the green one is grasped
    across the faces that keep the fingers off it (with the other pair a pad came down
    on the green box and pressed on it for the rest of the run)."""
    return obstacles.cube_clearance(
        _pad_model(kinematics),
        scene.box_margin,
        "green_box",
        scene.green_half,
        "pads_clear_of_green_box_grasping",
        scope=sm.Scope.BOTH,
    )


def _approach_to_green_box(kinematics: sm.Kinematics, scene: PickPlaceScene) -> tuple:
    """On the way to pre-place, the fingertip pads and the carried box (its bounding
    sphere) stay ``box_margin`` clear of the green box (they reach it only when
    placing)."""
    pads = _pad_model(kinematics)
    radius = math.sqrt(3.0) * scene.red_half

    def box_rows(s) -> ca.SX:
        green = s.param("green_box")
        distance = sm.distances.sphere_box(
            _held_box_centre(s),
            radius,
            green[:3],
            sm.geometry.yaw_rotation(green[3]),
            [scene.green_half] * 3,
        )
        return scene.box_margin - distance

    return (
        obstacles.cube_clearance(
            pads, scene.box_margin, "green_box", scene.green_half, "pads_clear_of_green_box"
        ),
        sm.inequality("carried_box_clear_of_green_box", box_rows, scope=sm.Scope.SHORT_PATH),
    )


def _carried_box_constraints(scene: PickPlaceScene) -> tuple:
    """The carried box clear of the obstacle stick and not into the table."""
    radius = math.sqrt(3.0) * scene.red_half
    return (
        sm.inequality(
            "carried_box_clear_of_obstacle_stick",
            lambda s: obstacles.point_stick_clearance(
                s, _held_box_centre(s), radius, scene.obstacle_margin
            ),
            scope=sm.Scope.SHORT_PATH,
        ),
        sm.inequality(
            "carried_box_above_table",
            lambda s: scene.red_half - scene.table_tolerance - _held_box_centre(s)[2],
            scope=sm.Scope.SHORT_PATH,
        ),
    )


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

    def grasp_as_measured(s) -> ca.SX:
        previous = s.previous
        position, rotation = previous.frame_pose(TCP)
        measured = rotation.T @ (s.param("red_box")[:3] - position)
        error = s.dof("grasp") - measured
        return ca.vertcat(error - scene.grasp_tolerance, -error - scene.grasp_tolerance)

    follow_grasp = sm.inequality("grasp_as_measured", grasp_as_measured, scope=sm.Scope.WAYPOINTS)

    def planned_grasp(s) -> ca.SX:
        grasp = s.dof("grasp")[[0, 2]]
        return ca.vertcat(grasp - scene.grasp_range, -grasp - scene.grasp_range)

    # Monitored while carrying: the measured box is where the grasp says it is; if it is
    # taken from the hand, the cycle backtracks (the scenario's table returns to phase 1).
    box_in_hand = sm.inequality(
        "red_box_in_hand",
        lambda s: ca.norm_2(_held_box_centre(s) - s.param("red_box")[:3]) - scene.hold_tolerance,
        scope=sm.Scope.MONITOR,
    )
    down = _pointing_down()
    pads_clear = _pads_clear_while_grasping(kinematics, scene)
    carried = _carried_box_constraints(scene)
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
            (pads_clear,),
            gripper=sm.GripperAction.OPEN,
        ),
        sm.Phase(
            "grasp",
            (
                sm.equality(
                    "hand_holds_red_box", lambda s: _held_box_centre(s) - s.param("red_box")[:3]
                ),
                sm.inequality("grasp_within_range", planned_grasp),
                *down,
                _fingers_across("red_box"),
            ),
            (_descent(scene), pads_clear),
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
            (follow_grasp, box_in_hand, *carried, *_approach_to_green_box(kinematics, scene)),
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
            (keep_grasp, box_in_hand, *carried),
            gripper=sm.GripperAction.CLOSE,
        ),
    )
    r = scene.slip_range
    return sm.SequenceProblem(
        "pick_place",
        kinematics,
        phases,
        dofs=(
            sm.ManipulationDof(
                "grasp",
                3,
                lower=[-r, -scene.grasp_centring, -r],
                upper=[r, scene.grasp_centring, r],
                shared=False,
            ),
        ),
        parameters=(
            sm.Parameter("red_box", 4, "red box centre x, y, z [m] and yaw [rad]"),
            sm.Parameter("green_box", 4, "green box centre x, y, z [m] and yaw [rad]"),
            obstacles.STICK_PARAMETER,
        ),
        home=PANDA_HOME,
        joint_limit_margin=0.05,
        running=_collision_constraints(kinematics, scene),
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
        "obstacle_stick": NO_OBSTACLE_STICK.copy(),
    }
