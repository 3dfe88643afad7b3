"""``secmpc run pick_place``: stack the red box on the green box.

MuJoCo physics by default (:mod:`sims.pick_place_mujoco`); ``--kinematic`` tracks the
short path exactly. Both use the same grasp model, a documented simplification without
finger physics:

- the gripper closes when the controller passes the grasp waypoint (phase 2 → 3) with the
  box within 2.5 cm of the tool centre point;
- the box then moves rigidly with the hand, at the relative pose it had when the gripper
  closed;
- the gripper opens when the place waypoint is passed, and the box stays where it is,
  resting on the green box when it was placed there (in MuJoCo it falls and settles).

Interventions (``--interventions none|default|all`` or a comma-separated list):
``steal_box``, 0.5 s into carrying: the box is taken from the hand and put back on the
table 15–20 cm away; ``move_green_box``, at the pre-place phase: the target moves by
10 cm. ``default`` is ``steal_box``; ``all`` is both.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from problems import pick_place
from secmpc_casadi.cycle import SecMPC, SecMPCOptions
from sims import harness
from sims.harness import run_loop

INTERVENTIONS = ("steal_box", "move_green_box")
DEFAULT_INTERVENTIONS = ("steal_box",)
GRASP_RADIUS = 0.025  # [m] the box centre must be this close to the TCP for a grasp
CARRY_PHASES = (3, 4)


def parse_interventions(value: str) -> tuple[str, ...]:
    """``none``, ``default``, ``all`` or a comma-separated list of intervention names."""
    return harness.parse_interventions(value, INTERVENTIONS, DEFAULT_INTERVENTIONS)


def pick_place_options(kinematic: bool = True) -> SecMPCOptions:
    """A box lost while carrying re-initiates from the pre-grasp approach; with physics,
    the reference filter at the joint controller's typical tracking error."""
    return SecMPCOptions(backtracking={3: 1, 4: 1}, filter_radius=None if kinematic else 0.02)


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
        self._carry_started: float | None = None
        self._phase = 1
        self._q = None
        self._view = None  # (model, data, camera) of render(), made on first use

    noise = 0.0  # std of measured box positions [m] (yaw 10×)

    def measure(self, time: float) -> dict:
        measured = {"red_box": self.red.copy(), "green_box": self.green.copy()}
        if self.noise > 0:
            sigma = [self.noise, self.noise, self.noise, 10 * self.noise]
            measured = {
                name: value + self.rng.normal(0.0, sigma) for name, value in measured.items()
            }
        return measured

    def _tcp(self, q):
        return self.kinematics.frame_pose(pick_place.TCP, q)

    def intervene(self, time: float, mpc: SecMPC) -> list[dict]:
        applied = []
        phase, self._phase = mpc.phase, mpc.phase
        if self._q is not None:
            self._gripper(phase)
        if phase in CARRY_PHASES and self._held is not None and self._carry_started is None:
            self._carry_started = time
        if "steal_box" in self.pending and self._held is not None and self._carry_started:
            if time - self._carry_started >= 0.5:
                self.pending.remove("steal_box")
                self._held = None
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

    def _gripper(self, phase: int) -> None:
        """Close at phase 3 (grasp passed) if the box is within reach; open when done."""
        position, rotation = self._tcp(self._q)
        closing = phase in CARRY_PHASES
        if closing and self._held is None and self._carry_started is None:
            if np.linalg.norm(self.red[:3] - position) <= GRASP_RADIUS:
                offset = rotation.T @ (self.red[:3] - position)
                hand_yaw = math.atan2(rotation[1, 0], rotation[0, 0])
                self._held = (offset, self.red[3] - hand_yaw)
        if not closing and self._held is not None:
            self._held = None  # released (placed, or backtracked to a phase before carrying)
        if not closing:
            self._carry_started = None

    def advance(self, time: float, path, duration: float):
        end = time + duration
        self._q = path.position(end)
        if self._held is not None:
            position, rotation = self._tcp(self._q)
            offset, yaw_offset = self._held
            hand_yaw = math.atan2(rotation[1, 0], rotation[0, 0])
            self.red = np.array([*(position + rotation @ offset), hand_yaw + yaw_offset])
        return self._q, path.velocity(end)

    def render(self) -> np.ndarray:
        """An RGB frame of the current state (MuJoCo used as a viewer only)."""
        import mujoco

        from sims.mujoco_scene import (
            ARM_JOINTS,
            FINGER_JOINTS,
            OffscreenCamera,
            pick_place_view_model,
            yaw_quaternion,
        )

        if self._view is None:
            model = pick_place_view_model(
                self.scene, {"red_box": self.red, "green_box": self.green}
            )
            self._view = (model, mujoco.MjData(model), OffscreenCamera(model))
        model, data, camera = self._view
        q = pick_place.INITIAL_CONFIGURATION if self._q is None else self._q
        data.qpos[[model.joint(n).qposadr[0] for n in ARM_JOINTS]] = q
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
        return self._held is None and self.task_error() <= 0.01


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``secmpc run pick_place``."""
    harness.add_run_arguments(
        parser, INTERVENTIONS, 30.0, "perfect tracking instead of MuJoCo physics"
    )


def run_pick_place(
    seed=0,
    interventions=DEFAULT_INTERVENTIONS,
    duration=30.0,
    mpc=None,
    verbose=False,
    kinematic=True,
    latency=False,
    noise=0.0,
    video_every=0,
):
    """One pick-and-place run; returns the outcome, controller and world."""
    scene = pick_place.PickPlaceScene()
    if mpc is None:
        mpc = SecMPC(pick_place.build(scene), pick_place_options(kinematic))
        mpc.prepare()
    mpc.reset()
    rng = np.random.default_rng(seed)
    parameters = pick_place.sample_parameters(rng, scene)
    if kinematic:
        world_class = KinematicPickPlaceWorld
    else:
        from sims.pick_place_mujoco import MujocoPickPlaceWorld as world_class
    world = world_class(scene, parameters, mpc.problem.kinematics, interventions, rng)
    world.noise = noise
    outcome = run_loop(
        mpc,
        world,
        pick_place.INITIAL_CONFIGURATION,
        duration,
        verbose=verbose,
        latency=latency and not kinematic,
        video_every=video_every,
    )
    return outcome, mpc, world


def run(args: argparse.Namespace) -> dict:
    """Run, print a one-screen summary, write plot/log/JSON on request."""
    interventions = parse_interventions(args.interventions)
    outcome, _, _ = run_pick_place(
        args.seed,
        interventions,
        args.duration,
        kinematic=args.kinematic,
        **harness.run_options(args),
    )
    summary = {
        "scenario": "pick_place",
        "seed": args.seed,
        "kinematic": args.kinematic,
        **outcome.summary(),
    }
    harness.write_outputs(args, summary, outcome, "task_error")
    return summary
