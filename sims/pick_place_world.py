"""The pick-and-place scene's experimenter and its kinematic world.

The gripper follows the cycle's gripper command (the task states one per phase: open
while approaching and grasping, closed while carrying, open once done); no world reads
the controller. :class:`PickPlaceExperimenter` holds the scripted interventions, shared
by both worlds; :class:`KinematicPickPlaceWorld` (``--kinematic``) tracks the path
exactly and uses a grasp model instead of finger physics:

- when the gripper closes with the box within 2.5 cm of the tool centre point, the box
  moves rigidly with the hand, at the relative pose it had when the gripper closed;
- when it opens, the box stays where it is, resting on the green box when it was placed
  there.

The MuJoCo world (:mod:`secmpc_casadi.sims.pick_place_mujoco`) holds the box by finger
friction instead.

Interventions (``--interventions none|default|all`` or a comma-separated list); every
time and distance is drawn from the run's seed:

- ``steal_box``, 0.3–1 s into the pre-grasp phase: the box is taken away and put down
  15–20 cm from where it was, at a new yaw;
- ``replace_box``, 0.3–1 s into the pre-grasp phase (after a steal: 0.3–1 s after it):
  the box is moved by 5–10 cm and turned by 0.3–0.8 rad;
- ``steal_carried_box``, 0.5 s after the box is grasped: it is taken from the hand and
  put back on the table 15–20 cm away (the cycle backtracks to the pre-grasp approach);
- ``move_green_box``, at the pre-place phase: the target moves by 10 cm;
- ``replace_target``, 0.3–0.8 s into the pre-place phase: the target moves by 8–12 cm
  and turns by 0.2–0.6 rad;
- ``push_arm``, 0.2–0.6 s into the pre-place phase, once the box is carried 20 cm high
  (its tool centre point): a 40 N push on the hand along ±y for 0.6 s (in
  ``--kinematic`` mode the state jumps by 0.1 rad on two joints). The controller
  re-plans from the pushed state, so the arm yields some 10 cm;
- ``obstacle_stick``, 0.1–0.4 s into the pre-place phase: a stick (a capsule of 1.5 cm
  radius and 40 cm length) is held across the path of the carried box, through where
  the box would be 1 s later (or 1.2 or 0.8 s, where it is 8 cm clear of the robot),
  for 3 s.

An object is only put where it is clear of the robot (3 cm) and of the other objects,
with the box centres at least 20 cm apart when the red box is on the table (as in the
sampled scenes); when no such place is drawn, the intervention waits for a later cycle.
``default`` is ``steal_carried_box``; ``all`` is every one.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from secmpc_casadi.cycle_report import CycleReport
from secmpc_casadi.features import distances
from secmpc_casadi.problem import GripperAction
from secmpc_casadi.problems import pick_place
from secmpc_casadi.sims.interventions import PhaseClock, moved_pose, stick_across
from secmpc_casadi.sims.mujoco_scene import add_stage, yaw_quaternion
from secmpc_casadi.sims.panda import ARM_JOINTS, FINGER_JOINTS, FINGER_OPEN, panda_spec
from secmpc_casadi.sims.rendering import OffscreenCamera
from secmpc_casadi.sims.world import Command, Measurement

INTERVENTIONS = (
    "steal_box",
    "replace_box",
    "steal_carried_box",
    "move_green_box",
    "replace_target",
    "push_arm",
    "obstacle_stick",
)
DEFAULT_INTERVENTIONS = ("steal_carried_box",)
GRASP_RADIUS = 0.025  # [m] the box centre must be this close to the TCP for a grasp
PRE_GRASP, PRE_PLACE = 1, 3
#: Where the experimenter puts boxes: x and y ranges on the table [m].
TABLE_AREA = ((0.35, 0.6), (-0.3, 0.3))
STICK_LENGTH, STICK_RADIUS = 0.4, 0.015  # the obstacle stick [m]
STICK_HELD_S = 3.0  # how long the obstacle stick stays [s]
STICK_LEAD_S = (1.0, 1.2, 0.8)  # where along the path it may be put [s ahead]
STICK_ROBOT_CLEARANCE = 0.08  # how far from the robot it is put [m]
#: how far apart the experimenter keeps the box centres (as the sampled scenes) [m].
TARGET_DISTANCE = 0.2
PUSH_HEIGHT = 0.2  # the arm is pushed once the tool centre point is this high [m]


def on_table(xy) -> bool:
    (x0, x1), (y0, y1) = TABLE_AREA
    return x0 <= xy[0] <= x1 and y0 <= xy[1] <= y1


class PickPlaceExperimenter:
    """The scripted interventions of the module docstring, shared by both worlds.

    A world subclass provides ``red``, ``green`` (x, y, z, yaw) and ``obstacle_stick``
    (a, b, radius) as assignable arrays, ``holding`` (the box is in the hand),
    :meth:`push_arm` and :meth:`is_clear`.
    """

    def __init__(self, scene, kinematics, interventions, rng: np.random.Generator) -> None:
        self.scene = scene
        self.kinematics = kinematics
        self.pending = list(interventions)
        self.rng = rng
        self.clock = PhaseClock()
        # The script's random times, drawn once from the seed.
        self.delays = {
            "steal_box": rng.uniform(0.3, 1.0),
            "replace_box": rng.uniform(0.3, 1.0),
            "replace_target": rng.uniform(0.3, 0.8),
            "push_arm": rng.uniform(0.2, 0.6),
            "obstacle_stick": rng.uniform(0.1, 0.4),
        }
        self._box_moved: float | None = None  # when the experimenter last moved the box
        self._held_since: float | None = None
        self._stick_until: float | None = None

    # -- hooks of the worlds ---------------------------------------------------------
    def robot_q(self) -> np.ndarray:
        """The arm's configuration now (world-specific)."""
        raise NotImplementedError

    def push_arm(self, time: float, direction: np.ndarray) -> None:
        """The experimenter shoves the hand along ``direction`` (world-specific)."""
        raise NotImplementedError

    def is_clear(self, name: str, value: np.ndarray, robot_margin: float = 0.03) -> bool:
        """Whether object ``name`` (``red_box``, ``green_box``, ``obstacle_stick``) put
        at ``value`` would be ``robot_margin`` [m] clear of the robot (and clear of the
        other objects); a world puts it there when it is."""
        raise NotImplementedError

    # -- the script ------------------------------------------------------------------
    def intervene(self, time: float, report: CycleReport | None) -> list[dict]:
        if report is None:
            return []
        self.clock.update(time, report.phase)
        if not self.holding:
            self._held_since = None
        elif self._held_since is None:
            self._held_since = time
        applied = []
        if self._stick_until is not None and time >= self._stick_until:
            self.obstacle_stick = pick_place.NO_OBSTACLE_STICK.copy()
            self._stick_until = None
        for name in INTERVENTIONS:
            if name in self.pending and self._due(name, time):
                record = getattr(self, f"_{name}")(time, report)
                if record is not None:
                    self.pending.remove(name)
                    applied.append({"time": time, "kind": name, **record})
        return applied

    def _due(self, name: str, time: float) -> bool:
        if name in ("steal_box", "replace_box"):
            if name == "replace_box" and "steal_box" in self.pending:
                return False
            in_phase = self.clock.in_phase_for(PRE_GRASP, time)
            if in_phase is None:
                return False
            since = in_phase if self._box_moved is None else min(in_phase, time - self._box_moved)
            return since >= self.delays[name]
        if name == "steal_carried_box":
            return self._held_since is not None and time - self._held_since >= 0.5
        in_phase = self.clock.in_phase_for(PRE_PLACE, time)
        if in_phase is None:
            return False
        if name == "push_arm":  # once the box is carried high (clear of the boxes)
            height = self.kinematics.frame_position(pick_place.TCP, self.robot_q())[2]
            return in_phase >= self.delays[name] and height >= PUSH_HEIGHT
        return name == "move_green_box" or in_phase >= self.delays[name]

    def _put_red(self, time: float, distance, turn) -> dict | None:
        for _ in range(100):
            pose = moved_pose(self.rng, self.red, distance, turn)
            pose[2] = self.scene.red_half
            far_from_green = np.linalg.norm(pose[:2] - self.green[:2]) >= TARGET_DISTANCE
            if on_table(pose[:2]) and far_from_green and self.is_clear("red_box", pose):
                self.red = pose
                self._box_moved = time
                return {"pose": pose.tolist()}
        return None

    def _steal_box(self, time, report):
        return self._put_red(time, (0.15, 0.2), (0.0, math.pi / 4))

    def _replace_box(self, time, report):
        return self._put_red(time, (0.05, 0.1), (0.3, 0.8))

    def _steal_carried_box(self, time, report):
        self.release()
        return self._put_red(time, (0.15, 0.2), (0.0, 0.5))

    def _put_green(self, distance, turn) -> dict | None:
        for _ in range(100):
            pose = moved_pose(self.rng, self.green, distance, turn)
            pose[:2] = np.clip(pose[:2], *np.transpose(TABLE_AREA))
            far_from_red = np.linalg.norm(pose[:2] - self.red[:2]) >= TARGET_DISTANCE
            if (self.holding or far_from_red) and self.is_clear("green_box", pose):
                self.green = pose
                return {"pose": pose.tolist()}
        return None

    def _move_green_box(self, time, report):
        return self._put_green((0.1, 0.1), (0.0, 0.0))

    def _replace_target(self, time, report):
        return self._put_green((0.08, 0.12), (0.2, 0.6))

    def _push_arm(self, time, report):
        direction = np.array([0.0, self.rng.choice([-1.0, 1.0]), 0.0])
        self.push_arm(time, direction)
        return {"direction": direction.tolist()}

    def _obstacle_stick(self, time, report):
        for lead in STICK_LEAD_S:
            point = self.kinematics.frame_position(
                pick_place.TCP, report.path.position(time + lead)
            )
            ahead = self.kinematics.frame_position(
                pick_place.TCP, report.path.position(time + lead + 0.05)
            )
            stick = stick_across(point, ahead - point, STICK_LENGTH, STICK_RADIUS)
            if self.is_clear("obstacle_stick", stick, STICK_ROBOT_CLEARANCE):
                self.obstacle_stick = stick
                self._stick_until = time + STICK_HELD_S
                return {"stick": stick.tolist(), "lead_s": lead}
        return None

    def release(self) -> None:
        """The box leaves the hand (the experimenter takes it; world-specific)."""

    # -- the task --------------------------------------------------------------------
    def task_error(self) -> float:
        """Distance of the red box from its place on top of the green box [m]."""
        target = self.green[:3] + [0, 0, self.scene.green_half + self.scene.red_half]
        return float(np.linalg.norm(self.red[:3] - target))

    def task_holds(self) -> bool:
        return not self.holding and self.task_error() <= 0.01


def pick_place_view_model(scene, parameters: dict) -> mujoco.MjModel:
    """A view of the kinematic pick-and-place run (no physics is stepped): the Panda,
    the table, both boxes and the obstacle stick as mocap bodies placed from the run's
    state."""
    spec = panda_spec()
    add_stage(spec)
    for name, half, rgba in (
        ("red_box", scene.red_half, [0.85, 0.15, 0.15, 1.0]),
        ("green_box", scene.green_half, [0.15, 0.7, 0.2, 1.0]),
    ):
        body = spec.worldbody.add_body(name=name, pos=parameters[name][:3], mocap=True)
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[half] * 3, rgba=rgba)
    return spec.compile()


class KinematicPickPlaceWorld(PickPlaceExperimenter):
    """Perfect tracking, the grasp model of the module docstring, the interventions."""

    def __init__(self, scene, parameters, kinematics, interventions, rng) -> None:
        super().__init__(scene, kinematics, interventions, rng)
        self.red = np.array(parameters["red_box"], dtype=float)
        self.green = np.array(parameters["green_box"], dtype=float)
        self.obstacle_stick = np.array(parameters["obstacle_stick"], dtype=float)
        self._held: tuple[np.ndarray, float] | None = None  # box offset in TCP, yaw offset
        self._gripper: GripperAction | None = None  # the command being executed
        self._next_gripper: tuple[GripperAction | None, float] | None = None
        self._shove: np.ndarray | None = None  # pending push_arm displacement
        self.q = np.asarray(pick_place.INITIAL_CONFIGURATION, dtype=float).copy()
        self.qdot = np.zeros_like(self.q)
        self._path = None
        self._view = None  # (model, data, camera) of render(), made on first use

    noise = 0.0  # std of measured box positions [m] (yaw 10×)

    def measure(self, time: float) -> Measurement:
        measured = {"red_box": self.red.copy(), "green_box": self.green.copy()}
        if self.noise > 0:
            sigma = [self.noise, self.noise, self.noise, 10 * self.noise]
            measured = {
                name: value + self.rng.normal(0.0, sigma) for name, value in measured.items()
            }
        measured["obstacle_stick"] = self.obstacle_stick.copy()
        return Measurement(self.q.copy(), self.qdot.copy(), measured)

    def _tcp(self, q):
        return self.kinematics.frame_pose(pick_place.TCP, q)

    def robot_q(self) -> np.ndarray:
        return self.q.copy()

    def push_arm(self, time: float, direction: np.ndarray) -> None:
        """Kinematic stand-in for a shove: the next state is displaced by 0.1 rad on the
        first two joints (the robot then tracks from there)."""
        self._shove = np.array([0.1, -0.1, 0, 0, 0, 0, 0]) * np.sign(direction[1])

    def is_clear(self, name: str, value: np.ndarray, robot_margin: float = 0.03) -> bool:
        """Geometric check: boxes (by their bounding spheres) and the stick at least
        ``robot_margin`` + 2 cm from the tool centre point, 1 cm from each other."""
        tcp = self._tcp(self.q)[0]
        half = {"red_box": self.scene.red_half, "green_box": self.scene.green_half}
        if name == "obstacle_stick":
            a, b, radius = value[:3], value[3:6], value[6]
            gaps = [float(distances.point_segment(tcp, a, b)) - radius - robot_margin - 0.02]
            for box in ("red_box", "green_box"):
                centre = (self.red if box == "red_box" else self.green)[:3]
                reach = math.sqrt(3) * half[box]
                gaps.append(float(distances.point_segment(centre, a, b)) - radius - reach - 0.01)
            gaps.append(min(a[2], b[2]) - radius - 0.01)
            return min(gaps) >= 0
        other = self.green if name == "red_box" else self.red
        reach = math.sqrt(3) * half[name]
        return (
            np.linalg.norm(value[:3] - tcp) >= reach + robot_margin + 0.02
            and np.linalg.norm(value[:2] - other[:2])
            >= math.sqrt(2) * (self.scene.red_half + self.scene.green_half) + 0.01
        )

    def grasp(self, time: float) -> None:
        """The gripper closes: the grasp model holds the box if it is within reach."""
        position, rotation = self._tcp(self.q)
        if np.linalg.norm(self.red[:3] - position) <= GRASP_RADIUS:
            offset = rotation.T @ (self.red[:3] - position)
            hand_yaw = math.atan2(rotation[1, 0], rotation[0, 0])
            self._held = (offset, self.red[3] - hand_yaw)

    def release(self) -> None:
        """The gripper opens (or the box is taken from it)."""
        self._held = None

    @property
    def holding(self) -> bool:
        return self._held is not None

    def _execute_gripper(self, time: float) -> None:
        """Carry out the gripper command once it is in effect (a close grasps once)."""
        if self._next_gripper is not None and time >= self._next_gripper[1]:
            command, self._next_gripper = self._next_gripper[0], None
            if command is not self._gripper:
                self._gripper = command
                if command is GripperAction.CLOSE:
                    self.grasp(time)
                elif command is GripperAction.OPEN:
                    self.release()

    def apply(self, command: Command) -> None:
        self._path = command.path
        self._next_gripper = (command.gripper, command.effective_time)

    def step(self, time: float, duration: float) -> None:
        self._execute_gripper(time + duration)
        end = time + duration
        self.q, self.qdot = self._path.position(end), self._path.velocity(end)
        if self._shove is not None:
            self.q, self._shove = self.q + self._shove, None
        if self._held is not None:
            position, rotation = self._tcp(self.q)
            offset, yaw_offset = self._held
            hand_yaw = math.atan2(rotation[1, 0], rotation[0, 0])
            self.red = np.array([*(position + rotation @ offset), hand_yaw + yaw_offset])

    def render(self) -> np.ndarray:
        """An RGB frame of the current state (MuJoCo used as a viewer only)."""
        if self._view is None:
            model = pick_place_view_model(
                self.scene, {"red_box": self.red, "green_box": self.green}
            )
            self._view = (model, mujoco.MjData(model), OffscreenCamera(model))
        model, data, camera = self._view
        data.qpos[[model.joint(n).qposadr[0] for n in ARM_JOINTS]] = self.q
        data.qpos[[model.joint(n).qposadr[0] for n in FINGER_JOINTS]] = FINGER_OPEN
        for name, pose in (("red_box", self.red), ("green_box", self.green)):
            mocap = model.body(name).mocapid[0]
            data.mocap_pos[mocap] = pose[:3]
            data.mocap_quat[mocap] = yaw_quaternion(pose[3])
        mujoco.mj_forward(model, data)
        return camera.render(data)
