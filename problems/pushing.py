r"""Pushing with a stick (paper, "Reactive Pushing under Interventions").

A Panda holds a 50 cm stick in its hand and pushes a red box on the table until the
red box touches a green box. World frame: the robot base, with the table top at
``z = 0``. Box poses are parameters ``(x, y, z, yaw)`` of their centres.

Manipulation dofs: ``placement = (p_x, p_y, θ)``, the red box's final position on the
table and the push direction :math:`d = (\cos\theta, \sin\theta, 0)`, one variable
shared by all waypoints. With the red centre :math:`b`, the stick tip :math:`s`, the
contact offset :math:`h` (box half width + tip radius) and the push height
:math:`z_p`, the four phases are (constraints listed backward, as in the paper):

4. ``push``: the red cube at the placement (with its measured yaw) touches the green
   cube: their separating-axis separation is zero
   (:func:`~secmpc_casadi.features.distances.square_square`: exact at contact, and
   convex in the placement, so it falls steadily along a push line up to the contact);
   the tip ends behind it, :math:`s = (p - h d, z_p)`. The tip's end is a planning
   target (solved for, not checked: a box stopped by the green one stops the tip short
   of it); what is checked, not solved for, is the task itself: the measured red box
   touches the measured green box (:func:`box_gap`). The green centre lies at least
   ``head_on_depth`` ahead of the placement along :math:`d` (planned, not checked), so
   that the push ends head on against the green box, not sliding along one of its faces
   or through it to its far side, and a cost (``aim_weight``) pulls the push line
   towards the green centre;
3. ``push_contact``: the tip touches the red box opposite the placement,
   :math:`s = (b - h d, z_p)`, with :math:`p - b \parallel d`;
2. ``pre_push``: the same, 3 cm further back;
1. ``approach``: the same as ``pre_push``, 10 cm higher.

Every waypoint also keeps the stick pointing forward along :math:`d` and downward.
The placement lies on the push line through the box centre (within 2 mm), ahead of it.
Running constraints of phases 2–4 keep the tip on the push line,
:math:`|d \times (s - b)| \le w`, and behind the box, :math:`d^\top (s - b) + h \le m`
(monitored only while pushing, where the box moves with the tip). In every phase the
short path keeps the arm's collision spheres (forearm, wrist, hand, stick) 2 cm clear of
an obstacle sphere and an obstacle stick (parameters, far away when there is none; see
:mod:`secmpc_casadi.problems.obstacles`) and 1 cm clear of the green box (the tip
included), and the stick and its tip stay 5 mm above the table (waypoints too).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import casadi as ca
import numpy as np

import secmpc_casadi as sm
from secmpc_casadi.problems import obstacles
from secmpc_casadi.problems.panda import FINGERS_ON_STICK, PANDA_HOME, panda_kinematics

#: The start: the ready pose with the elbow and the wrist raised by 0.3 rad, so that the
#: stick points forward and down with its tip 27 cm above the table (from the ready pose
#: itself the 50 cm stick would reach 1 cm into the table).
INITIAL_CONFIGURATION = PANDA_HOME + np.array([0.0, 0.0, 0.0, 0.3, 0.0, 0.3, 0.0])


@dataclass(frozen=True)
class PushingScene:
    """Geometry of the pushing scene [m].

    Attributes:
        red_half: half width of the red cube.
        green_half: half width of the green cube.
        stick_length: stick length from the tool centre point to the tip.
        tip_radius: radius of the stick tip.
        push_height: tip height above the table while pushing.
        pre_push_distance: how far the pre-push tip stays from the contact.
        approach_height: how much higher the approach waypoint is than the pre-push.
        line_tolerance: w, allowed distance of the tip from the push line.
        placement_line_tolerance: allowed distance of the placement from the line
            through the box centre along d (pushes are central to within it).
        behind_margin: m, how far the tip may pass the contact point (monitored).
        overshoot_tolerance: how far the red box may already be past the placement
            (at the end of a push the box reaches the placement).
        obstacle_margin: clearance kept between the arm's collision spheres and the
            obstacle sphere and stick (short path only).
        arrival_tolerance: how close the measured red box must be to the green box for
            the push waypoint to count as reached (monitored, not solved for), on top of
            the waypoint check's tolerance θ̂ (1 cm by default): 0 makes the check the
            task's own (the cubes within 1 cm).
        box_margin: clearance kept between the arm's and the stick's collision spheres
            (tip included) and the green box (short path only).
        table_margin: clearance kept between the stick's spheres (tip included) and the
            table.
        touch_softness: smoothing length T of the max in the placement's touch with
            the green box (:func:`~secmpc_casadi.features.distances.square_square`).
            It rounds the corners of the set of touching placements (radius about T):
            the planned cubes overlap by up to T ln 2 where two touching sides meet, and
            the push direction turns smoothly there instead of jumping from one side to
            the other (pushing ``all``, seeds 0-9: 7-8/10 with 5 mm against 5-7/10 with
            1 mm, same sitting). The measured touch is exact (:func:`box_gap`).
        head_on_depth: how far ahead of the placement, along the push direction, the
            green centre must lie (planned, not checked): the push ends against the
            green box head on. Without it, warm solves after the boxes were moved kept
            placements on the green box's far face (a push through it) or slid the red
            box along one of its faces with the stick held sideways across the green
            box, and the short path, kept 1 cm clear of it, stalled short of the
            waypoint. Pushing on the honest clock, seeds 0-119, without the aim cost
            (below), ``default`` / ``all`` succeeded 119 / 109 times without the row,
            119 / 113 with 3 cm, and 116 / 113 with 4.5 cm (seed 28's start then has
            no feasible waypoints).
        aim_weight: weight of the push waypoint's cost on the green centre's distance
            from the push line [1/m²] (``aim_at_green_box``): it re-aims the push at the
            green box as the red box drifts off its line (without it the plan followed
            the box past the green box's corner and out of the arm's reach), and prefers
            central pushes where the arm reaches them. A cost, not a bound: at most 6 cm
            left 6 of 120 starts without waypoints. Pushing ``all``, seeds 0-119 on the
            honest clock: 113/120 without the cost, 119/120 with 300 (115/120 in a second
            sitting), 112/120 with 1000 (5 runs touched the obstacle stick or the table).
    """

    red_half: float = 0.04
    green_half: float = 0.05
    stick_length: float = 0.5
    tip_radius: float = 0.01
    push_height: float = 0.03
    pre_push_distance: float = 0.03
    approach_height: float = 0.10
    line_tolerance: float = 0.01
    placement_line_tolerance: float = 0.002
    behind_margin: float = 0.02
    overshoot_tolerance: float = 0.02
    obstacle_margin: float = 0.02
    arrival_tolerance: float = 0.0
    box_margin: float = 0.01
    table_margin: float = 0.005
    touch_softness: float = 0.005
    head_on_depth: float = 0.03
    aim_weight: float = 3e2


def stick_kinematics(scene: PushingScene = PushingScene()) -> sm.Kinematics:
    """Panda (fingers locked) with a ``stick_tip`` frame along the hand's z axis."""
    kinematics = panda_kinematics(FINGERS_ON_STICK)
    return kinematics.add_frame("stick_tip", "panda_hand_tcp", [0.0, 0.0, scene.stick_length])


def _direction(s) -> ca.SX:
    return sm.geometry.planar_direction(s.dof("placement")[2])


def contact_offset(scene: PushingScene, push_yaw, box_yaw):
    r"""Distance from the red centre to the tip centre at contact along −d.

    The ray from the centre of a square of half width :math:`a` at angle :math:`\beta`
    to its axes leaves it at :math:`a / \max(|\cos\beta|, |\sin\beta|)`; the max is
    smoothed by an 8-norm (exact on the face normals, 9% short at the corners, where the
    tip then touches 5 mm inside the corner).
    """
    beta = push_yaw - box_yaw
    support = (ca.cos(beta) ** 8 + ca.sin(beta) ** 8) ** 0.125
    return scene.red_half / support + scene.tip_radius


def box_gap(red, red_half: float, green, green_half: float) -> ca.SX:
    """Gap between two cubes resting on the table, (x, y, z, yaw) poses [m]: the
    smallest signed distance of a vertical edge of either from the other (exact for
    cubes side by side, whose closest points include a corner of one of them; negative
    when they overlap)."""
    gaps = []
    for a, half_a, b, half_b in (
        (red, red_half, green, green_half),
        (green, green_half, red, red_half),
    ):
        rotation_a, rotation_b = sm.geometry.yaw_rotation(a[3]), sm.geometry.yaw_rotation(b[3])
        for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1)):
            corner = a[:3] + rotation_a @ ca.vertcat(sx * half_a, sy * half_a, 0)
            corner = ca.vertcat(corner[:2], b[2])  # compare in the plane of b's centre
            gaps.append(sm.distances.point_box(corner, b[:3], rotation_b, [half_b] * 3))
    return ca.mmin(ca.vertcat(*gaps))


def _tip_target(scene: PushingScene, back: float, up: float):
    """Tip at the red box's back side, ``back`` further behind and ``up`` higher."""

    def rows(s) -> ca.SX:
        red = s.param("red_box")
        offset = contact_offset(scene, s.dof("placement")[2], red[3])
        target = red[:2] - (offset + back) * _direction(s)[:2]
        return sm.frames.position(s, "stick_tip") - ca.vertcat(target, scene.push_height + up)

    return rows


def _stick_pose(scene: PushingScene):
    """The stick points forward (a⊤d ≥ 0.2) and at least 24° below horizontal."""

    def rows(s) -> ca.SX:
        stick = sm.frames.axis(s, "panda_hand_tcp", "z")
        return ca.vertcat(0.2 - sm.geometry.scalar_product(stick, _direction(s)), stick[2] + 0.4)

    return sm.inequality("stick_forward_and_down", rows)


def _line_constraints(scene: PushingScene, monitor_behind: bool):
    width = scene.line_tolerance

    def tip_offset(s) -> ca.SX:
        return sm.frames.position(s, "stick_tip")[:2] - s.param("red_box")[:2]

    def on_line(s) -> ca.SX:
        offset = sm.geometry.cross_2d(_direction(s), tip_offset(s))
        return ca.vertcat(offset - width, -offset - width)

    def behind(s) -> ca.SX:
        return (
            ca.dot(_direction(s)[:2], tip_offset(s))
            + contact_offset(scene, s.dof("placement")[2], s.param("red_box")[3])
            - scene.behind_margin
        )

    return (
        sm.inequality("tip_on_push_line", on_line, scale=10.0),
        sm.inequality(
            "tip_behind_red_box",
            behind,
            scale=10.0,
            scope=sm.Scope.MONITOR if monitor_behind else sm.Scope.BOTH,
        ),
    )


def _placement_constraints(scene: PushingScene):
    """The placement lies on the push line (within the line tolerance: an exact equality
    would pin the direction infinitely hard as the box reaches the placement), ahead of
    the red box up to the overshoot tolerance. The placement is one shared variable, so
    these rows appear once, in the last phase."""

    def to_placement(s) -> ca.SX:
        return s.dof("placement")[:2] - s.param("red_box")[:2]

    return (
        sm.inequality(
            "placement_on_push_line",
            lambda s: ca.vertcat(
                sm.geometry.cross_2d(_direction(s), to_placement(s))
                - scene.placement_line_tolerance,
                -sm.geometry.cross_2d(_direction(s), to_placement(s))
                - scene.placement_line_tolerance,
            ),
        ),
        sm.inequality(
            "placement_ahead_of_red_box",
            lambda s: -ca.dot(_direction(s)[:2], to_placement(s)) - scene.overshoot_tolerance,
        ),
        sm.inequality(
            "green_box_ahead_of_placement",
            lambda s: scene.head_on_depth - ca.dot(_direction(s)[:2], _to_green(s)),
            scope=sm.Scope.WAYPOINTS,
        ),
    )


def _to_green(s) -> ca.SX:
    """From the placement to the green centre, in the table plane."""
    return s.param("green_box")[:2] - s.dof("placement")[:2]


#: Links of the arm whose collision spheres avoid obstacles, with spheres per link.
COLLISION_LINKS = {"panda_link5": 3, "panda_link6": 2, "panda_link7": 2, "panda_hand": 3}
#: An obstacle sphere that never matters (far below the table).
NO_OBSTACLE = obstacles.NO_OBSTACLE
#: An obstacle stick that never matters (far below the table).
NO_OBSTACLE_STICK = obstacles.NO_OBSTACLE_STICK


def collision_model(
    kinematics: sm.Kinematics, scene: PushingScene = PushingScene(), links=COLLISION_LINKS
):
    """Spheres fitted to the meshes of ``links`` (the forearm, wrist and hand), plus six
    along the stick, 7 cm apart from 10 cm to 45 cm (the tip's sphere is added where
    it is needed)."""
    model = sm.CollisionModel.from_urdf(
        sm.example_robot_urdf("panda"), kinematics, spheres_per_link=links, links=list(links)
    )
    for distance in np.linspace(0.1, scene.stick_length - 0.05, 6):
        model.add_sphere("panda_hand_tcp", [0.0, 0.0, distance], scene.tip_radius + 0.01)
    return model


def _collision_constraints(kinematics: sm.Kinematics, scene: PushingScene):
    """Every collision sphere (the tip's included) at least ``obstacle_margin`` from the
    obstacle sphere and from the obstacle stick, and ``box_margin`` from the green box;
    the stick and its tip ``table_margin`` above the table."""
    with_tip = collision_model(kinematics, scene).add_sphere(
        "stick_tip", [0.0, 0.0, 0.0], scene.tip_radius
    )
    model = with_tip
    stick = collision_model(kinematics, scene, links={}).add_sphere(
        "stick_tip", [0.0, 0.0, 0.0], scene.tip_radius
    )
    return (
        obstacles.sphere_clearance(model, scene.obstacle_margin),
        obstacles.stick_clearance(model, scene.obstacle_margin),
        obstacles.cube_clearance(
            with_tip, scene.box_margin, "green_box", scene.green_half, "arm_clear_of_green_box"
        ),
        obstacles.table_clearance(stick, scene.table_margin, "stick_above_table"),
    )


def build(scene: PushingScene = PushingScene()) -> sm.SequenceProblem:
    """The four-phase pushing problem for ``scene``."""
    kinematics = stick_kinematics(scene)

    def touches_green(s) -> ca.SX:
        red, green = s.param("red_box"), s.param("green_box")
        placement = ca.vertcat(s.dof("placement")[:2], 0.0)
        return sm.distances.square_square(
            placement,
            red[3],
            scene.red_half,
            green[:3],
            green[3],
            scene.green_half,
            softness=scene.touch_softness,
        )

    def boxes_touch(s) -> ca.SX:
        return box_gap(s.param("red_box"), scene.red_half, s.param("green_box"), scene.green_half)

    def tip_at_push_end(s) -> ca.SX:
        placement = s.dof("placement")
        offset = contact_offset(scene, placement[2], s.param("red_box")[3])
        target = placement[:2] - offset * _direction(s)[:2]
        return sm.frames.position(s, "stick_tip") - ca.vertcat(target, scene.push_height)

    stick_pose = _stick_pose(scene)
    line = _line_constraints(scene, monitor_behind=False)
    pushing_line = _line_constraints(scene, monitor_behind=True)
    back, up = scene.pre_push_distance, scene.approach_height
    phases = (
        sm.Phase(
            "approach",
            (sm.equality("tip_above_pre_push", _tip_target(scene, back, up)), stick_pose),
        ),
        sm.Phase(
            "pre_push",
            (sm.equality("tip_at_pre_push", _tip_target(scene, back, 0.0)), stick_pose),
            line,
        ),
        sm.Phase(
            "push_contact",
            (sm.equality("tip_touches_red_box", _tip_target(scene, 0.0, 0.0)), stick_pose),
            line,
        ),
        sm.Phase(
            "push",
            (
                sm.equality("red_box_touches_green_box", touches_green),
                sm.equality("tip_at_push_end", tip_at_push_end, scope=sm.Scope.WAYPOINTS),
                sm.inequality(
                    "measured_red_box_touches_green_box",
                    lambda s: boxes_touch(s) - scene.arrival_tolerance,
                    scope=sm.Scope.MONITOR,
                ),
                *_placement_constraints(scene),
                stick_pose,
            ),
            pushing_line,
            costs=(
                sm.cost(
                    "aim_at_green_box",
                    lambda s: sm.geometry.cross_2d(_direction(s), _to_green(s)),
                    scene.aim_weight,
                ),
            ),
        ),
    )
    return sm.SequenceProblem(
        "pushing",
        kinematics,
        phases,
        dofs=(
            sm.ManipulationDof(
                "placement",
                3,
                lower=[0.2, -0.6, -2 * math.pi],
                upper=[0.9, 0.6, 2 * math.pi],
                # Near the end of a push the box is at the placement and the push line
                # no longer pins the direction: keep it unless a constraint moves it.
                proximal_weight=100.0,
            ),
        ),
        parameters=(
            sm.Parameter("red_box", 4, "red box centre x, y, z [m] and yaw [rad]"),
            sm.Parameter("green_box", 4, "green box centre x, y, z [m] and yaw [rad]"),
            obstacles.SPHERE_PARAMETER,
            obstacles.STICK_PARAMETER,
        ),
        home=PANDA_HOME,
        joint_limit_margin=0.05,
        running=_collision_constraints(kinematics, scene),
        dof_guess=lambda p: placement_guess(p, scene),
    )


def placement_guess(parameters: Mapping[str, np.ndarray], scene: PushingScene) -> dict:
    """Placement on the green box's side facing the red box, pushed straight at it."""
    red, green = np.asarray(parameters["red_box"]), np.asarray(parameters["green_box"])
    direction = green[:2] - red[:2]
    distance = np.linalg.norm(direction)
    direction = direction / distance if distance > 1e-9 else np.array([1.0, 0.0])
    placement = green[:2] - (scene.red_half + scene.green_half) * direction
    return {"placement": [*placement, math.atan2(direction[1], direction[0])]}


def sample_parameters(rng: np.random.Generator, scene: PushingScene = PushingScene()) -> dict:
    """A random reachable scene: red box ahead of the robot, green box 20–30 cm away."""
    red_xy = np.array([rng.uniform(0.45, 0.6), rng.uniform(-0.15, 0.15)])
    for _ in range(100):
        angle = rng.uniform(-math.pi, math.pi)
        distance = rng.uniform(0.2, 0.3)
        green_xy = red_xy + distance * np.array([math.cos(angle), math.sin(angle)])
        behind = red_xy - 0.15 * np.array([math.cos(angle), math.sin(angle)])
        if 0.35 <= green_xy[0] <= 0.75 and abs(green_xy[1]) <= 0.3 and behind[0] >= 0.3:
            break
    return {
        "red_box": np.array([*red_xy, scene.red_half, rng.uniform(-0.3, 0.3)]),
        "green_box": np.array([*green_xy, scene.green_half, rng.uniform(-0.3, 0.3)]),
        "obstacle": NO_OBSTACLE.copy(),
        "obstacle_stick": NO_OBSTACLE_STICK.copy(),
    }
