"""The tasks ``secmpc bench scaling`` grows: more phases, more obstacles, more dofs.

- :func:`point_task`: the point of ``problems/point_sequence.py`` through K targets in
  corridors (the first 1.5 m from the start, so that phase 1, where every sub-problem
  has its full size, lasts a while; then 0.5 m apart along x, alternating ±0.2 m in y),
  with N sphere
  obstacles in the short path (a parameter ``obstacles`` of 4N entries: centre and
  radius). The obstacles sit 0.25 m above the corridors, so every short-path step
  evaluates all N distances while none blocks the way: the rows grow, the solution does
  not change.
- :func:`reach_task`: a robot of example-robot-data puts each of its hands at a target
  per phase (targets 8 cm apart around the hands' positions at the home pose, the start
  0.3 rad from home in every joint); the robots of :data:`REACH_ROBOTS` range from the
  Panda's 7 dofs to a humanoid's upper body.

Each builder returns a :class:`ScalingTask`: the problem, its start configuration and
the parameters of a static scene.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from secmpc_casadi.constraints import Scope, equality, inequality
from secmpc_casadi.features import distances, frames
from secmpc_casadi.kinematics import Kinematics
from secmpc_casadi.problem import Parameter, Phase, SequenceProblem
from secmpc_casadi.problems.panda import FINGERS_OPEN, PANDA_HOME, TCP
from secmpc_casadi.robots import example_robot_urdf, point_robot_model

FIRST_TARGET_M = 1.5
TARGET_SPACING_M = 0.5
TARGET_ZIGZAG_M = 0.2
CORRIDOR_BAND_M = 0.1
OBSTACLE_RADIUS_M = 0.05
OBSTACLE_HEIGHT_M = 0.25
REACH_OFFSET_M = 0.08
START_OFFSET_RAD = 0.3


@dataclass(frozen=True)
class ScalingTask:
    """A task of the scaling study.

    Attributes:
        problem: the task.
        q0: start configuration (at rest).
        parameters: the static scene.
        dofs: robot dofs nq.
    """

    problem: SequenceProblem
    q0: np.ndarray
    parameters: dict[str, np.ndarray]
    dofs: int


def point_targets(num_phases: int) -> np.ndarray:
    """Targets (K, 3): the first 1.5 m along x, then 0.5 m apart, alternating ±0.2 m
    in y."""
    k = np.arange(1, num_phases + 1)
    x = FIRST_TARGET_M + TARGET_SPACING_M * (k - 1)
    return np.column_stack([x, TARGET_ZIGZAG_M * (-1.0) ** k, np.zeros(num_phases)])


def point_obstacles(targets: np.ndarray, num_obstacles: int) -> np.ndarray:
    """N spheres (N, 4), above the midpoints of the corridors in turn."""
    starts = np.vstack([np.zeros(3), targets[:-1]])
    midpoints = 0.5 * (starts + targets)
    centres = midpoints[np.arange(num_obstacles) % len(midpoints)] + [0.0, 0.0, OBSTACLE_HEIGHT_M]
    return np.column_stack([centres, np.full(num_obstacles, OBSTACLE_RADIUS_M)])


def point_task(num_phases: int, num_obstacles: int = 0) -> ScalingTask:
    """The point through ``num_phases`` corridors, with ``num_obstacles`` spheres the
    short path avoids."""

    def target(s, k: int) -> ca.SX:
        return s.param("targets")[3 * (k - 1) : 3 * k]

    phases = []
    for k in range(1, num_phases + 1):
        reach = equality(
            f"at_target_{k}", lambda s, k=k: frames.position(s, "point") - target(s, k)
        )
        running = []
        if k >= 2:
            running.append(
                inequality(
                    f"in_corridor_{k}",
                    lambda s, k=k: (
                        distances.point_segment(
                            frames.position(s, "point"), target(s, k - 1), target(s, k)
                        )
                        - CORRIDOR_BAND_M
                    ),
                )
            )
        phases.append(Phase(f"target_{k}", (reach,), tuple(running)))
    parameters = [Parameter("targets", 3 * num_phases, "target positions, stacked [m]")]
    common = []
    if num_obstacles:
        parameters.append(
            Parameter("obstacles", 4 * num_obstacles, "sphere centres and radii, stacked [m]")
        )

        def clearances(s) -> ca.SX:
            spheres = ca.reshape(s.param("obstacles"), 4, num_obstacles)
            point = frames.position(s, "point")
            return ca.vertcat(
                *(
                    -distances.sphere_sphere(point, 0.0, spheres[:3, i], spheres[3, i])
                    for i in range(num_obstacles)
                )
            )

        common.append(inequality("avoid_obstacles", clearances, scope=Scope.SHORT_PATH))
    problem = SequenceProblem(
        f"scaling_point_K{num_phases}_N{num_obstacles}",
        Kinematics.from_pinocchio(point_robot_model(3)),
        tuple(phases),
        parameters=tuple(parameters),
        running=tuple(common),
        home=np.zeros(3),
    )
    targets = point_targets(num_phases)
    scene = {"targets": targets.ravel()}
    if num_obstacles:
        scene["obstacles"] = point_obstacles(targets, num_obstacles).ravel()
    return ScalingTask(problem, np.zeros(3), scene, 3)


@dataclass(frozen=True)
class ReachRobot:
    """A robot of the reach task.

    Attributes:
        robot: the example-robot-data name.
        hands: the frames that reach targets.
        locked: joints held at a value (fingers, head, legs) [rad or m].
        home: home pose of the free joints (default: the middle of their limits).
    """

    robot: str
    hands: tuple[str, ...]
    locked: Mapping[str, float] = field(default_factory=dict)
    home: tuple[float, ...] | None = None


_TALOS_LOCKED = [f"leg_{side}_{i}_joint" for side in ("left", "right") for i in range(1, 7)]
_TALOS_LOCKED += ["gripper_left_joint", "gripper_right_joint", "head_1_joint", "head_2_joint"]
_BAXTER_LOCKED = ["head_pan"] + [
    f"{arm}_gripper_{finger}_finger_joint" for arm in "lr" for finger in "lr"
]

#: name → robot, in order of size: 7, 14 (two arms) and 16 (torso and two arms) dofs.
REACH_ROBOTS: dict[str, ReachRobot] = {
    "panda": ReachRobot("panda", (TCP,), FINGERS_OPEN, tuple(PANDA_HOME)),
    "baxter": ReachRobot(
        "baxter", ("left_gripper", "right_gripper"), dict.fromkeys(_BAXTER_LOCKED, 0.0)
    ),
    "talos_upper_body": ReachRobot(
        "talos",
        ("gripper_left_base_link", "gripper_right_base_link"),
        dict.fromkeys(_TALOS_LOCKED, 0.0),
    ),
}


def reach_offsets(num_phases: int) -> np.ndarray:
    """Offsets (K, 3) of the targets from a hand's home position: corners of an 8 cm
    square, in turn, rising 2 cm per lap."""
    corners = np.array([[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]])
    k = np.arange(num_phases)
    offsets = REACH_OFFSET_M * corners[k % 4]
    offsets[:, 2] += 0.25 * REACH_OFFSET_M * (k // 4 + 1)
    return offsets


def reach_task(name: str, num_phases: int) -> ScalingTask:
    """Robot ``name`` of :data:`REACH_ROBOTS` puts every hand at its target, phase by
    phase (the right hand's offsets mirrored in y)."""
    spec = REACH_ROBOTS[name]
    kinematics = Kinematics.from_urdf(example_robot_urdf(spec.robot), locked_joints=spec.locked)
    if spec.home is not None:
        home = np.asarray(spec.home, dtype=float)
    else:
        home = 0.5 * (kinematics.lower_limits + kinematics.upper_limits)
    hands = spec.hands
    rows = 3 * len(hands)

    def reach(s, k: int) -> ca.SX:
        targets = s.param("targets")[rows * (k - 1) : rows * k]
        positions = [frames.position(s, hand) for hand in hands]
        return ca.vertcat(*positions) - targets

    phases = [
        Phase(f"reach_{k}", (equality(f"hands_at_{k}", lambda s, k=k: reach(s, k)),))
        for k in range(1, num_phases + 1)
    ]
    problem = SequenceProblem(
        f"scaling_{name}_K{num_phases}",
        kinematics,
        tuple(phases),
        parameters=(Parameter("targets", rows * num_phases, "hand targets per phase [m]"),),
        home=home,
    )
    offsets = reach_offsets(num_phases)
    targets = []
    for k in range(num_phases):
        for index, hand in enumerate(hands):
            mirror = np.array([1.0, -1.0 if index % 2 else 1.0, 1.0])
            targets.append(kinematics.frame_position(hand, home) + mirror * offsets[k])
    lower, upper = kinematics.lower_limits, kinematics.upper_limits
    start = np.clip(home + START_OFFSET_RAD, lower, upper)
    return ScalingTask(problem, start, {"targets": np.concatenate(targets)}, kinematics.nq)
