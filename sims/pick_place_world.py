"""The pick-and-place scene's experimenter, grasp model and kinematic world.

The gripper follows the cycle's gripper command (the task states one per phase: open
while approaching and grasping, closed while carrying, open once done); the world never
reads the controller. The kinematic world uses a grasp model:

- when the gripper closes with the box within 2.5 cm of the tool centre point, the box
  moves rigidly with the hand, at the relative pose it had when the gripper closed;
- when it opens, the box stays where it is, resting on the green box when it was placed
  there.

Interventions (``--interventions none|default|all`` or a comma-separated list):
``steal_box``, 0.5 s into carrying: the box is taken from the hand and put back on the
table 15–20 cm away; ``move_green_box``, at the pre-place phase: the target moves by
10 cm. ``default`` is ``steal_box``; ``all`` is both.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from secmpc_casadi.cycle_report import CycleReport
from secmpc_casadi.problem import GripperAction
from secmpc_casadi.problems import pick_place
from secmpc_casadi.sims.mujoco_scene import add_stage, yaw_quaternion
from secmpc_casadi.sims.panda import ARM_JOINTS, FINGER_JOINTS, panda_spec
from secmpc_casadi.sims.rendering import OffscreenCamera
from secmpc_casadi.sims.world import Command, Measurement

INTERVENTIONS = ("steal_box", "move_green_box")
DEFAULT_INTERVENTIONS = ("steal_box",)
GRASP_RADIUS = 0.025  # [m] the box centre must be this close to the TCP for a grasp


def pick_place_view_model(scene, parameters: dict) -> mujoco.MjModel:
    """A view of the kinematic pick-and-place run (no physics is stepped): the Panda,
    the table, and both boxes as mocap bodies placed from the run's state."""
    spec = panda_spec()
    add_stage(spec)
    for name, half, rgba in (
        ("red_box", scene.red_half, [0.85, 0.15, 0.15, 1.0]),
        ("green_box", scene.green_half, [0.15, 0.7, 0.2, 1.0]),
    ):
        body = spec.worldbody.add_body(name=name, pos=parameters[name][:3], mocap=True)
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[half] * 3, rgba=rgba)
    return spec.compile()


class KinematicPickPlaceWorld:
    """Perfect tracking, the grasp model of the module docstring, the interventions."""

    def __init__(self, scene, parameters, kinematics, interventions, rng) -> None:
        self.scene = scene
        self.red = np.array(parameters["red_box"], dtype=float)
        self.green = np.array(parameters["green_box"], dtype=float)
        self.kinematics = kinematics
        self.pending = list(interventions)
        self.rng = rng
        self._held: tuple[np.ndarray, float] | None = None  # box offset in TCP, yaw offset
        self._held_since: float | None = None
        self._gripper: GripperAction | None = None  # the command being executed
        self._next_gripper: tuple[GripperAction | None, float] | None = None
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
        return Measurement(self.q.copy(), self.qdot.copy(), measured)

    def _tcp(self, q):
        return self.kinematics.frame_pose(pick_place.TCP, q)

    def intervene(self, time: float, report: CycleReport | None) -> list[dict]:
        applied = []
        if report is None:
            return applied
        phase = report.phase
        if "steal_box" in self.pending and self._held is not None:
            if time - self._held_since >= 0.5:
                self.pending.remove("steal_box")
                self.release()
                for _ in range(100):
                    angle = self.rng.uniform(-math.pi, math.pi)
                    distance = self.rng.uniform(0.15, 0.2)
                    xy = self.red[:2] + distance * np.array([math.cos(angle), math.sin(angle)])
                    if (
                        0.35 <= xy[0] <= 0.6
                        and abs(xy[1]) <= 0.3
                        and np.linalg.norm(xy - self.green[:2]) > 0.15
                    ):
                        break
                self.red = np.array([*xy, self.scene.red_half, self.rng.uniform(-0.5, 0.5)])
                applied.append({"time": time, "kind": "steal_box"})
        if "move_green_box" in self.pending and phase == 3:
            self.pending.remove("move_green_box")
            angle = self.rng.uniform(-math.pi, math.pi)
            candidate = self.green.copy()
            candidate[:2] += 0.10 * np.array([math.cos(angle), math.sin(angle)])
            candidate[0] = np.clip(candidate[0], 0.35, 0.6)
            candidate[1] = np.clip(candidate[1], -0.3, 0.3)
            self.green = candidate
            applied.append({"time": time, "kind": "move_green_box"})
        return applied

    def grasp(self, time: float) -> None:
        """The gripper closes: the grasp model holds the box if it is within reach."""
        position, rotation = self._tcp(self.q)
        if np.linalg.norm(self.red[:3] - position) <= GRASP_RADIUS:
            offset = rotation.T @ (self.red[:3] - position)
            hand_yaw = math.atan2(rotation[1, 0], rotation[0, 0])
            self._held = (offset, self.red[3] - hand_yaw)
            self._held_since = time

    def release(self) -> None:
        """The gripper opens (or the box is taken from it)."""
        self._held, self._held_since = None, None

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
        data.qpos[[model.joint(n).qposadr[0] for n in FINGER_JOINTS]] = 0.04
        for name, pose in (("red_box", self.red), ("green_box", self.green)):
            mocap = model.body(name).mocapid[0]
            data.mocap_pos[mocap] = pose[:3]
            data.mocap_quat[mocap] = yaw_quaternion(pose[3])
        mujoco.mj_forward(model, data)
        return camera.render(data)

    def task_error(self) -> float:
        """Distance of the red box from its place on top of the green box [m]."""
        target = self.green[:3] + [0, 0, self.scene.green_half + self.scene.red_half]
        return float(np.linalg.norm(self.red[:3] - target))

    def task_holds(self) -> bool:
        return not self.holding and self.task_error() <= 0.01
