"""The pushing scene simulated with MuJoCo physics.

Physics runs at 2 ms steps. Between two SecMPC cycles (30 ms of simulated time) a joint
controller tracks the short path: PD on the joint position and velocity errors plus
MuJoCo's bias forces (gravity and Coriolis compensation), with Franka-like gains, so the
robot lags its reference by a realistic few mrad when moving. The fingers are held by a
PD loop; the stick is rigid in the hand (latency mode: :class:`sims.harness.DelayedPath`).
Object poses are read from the simulator, with optional Gaussian noise
(as from motion capture).
"""

from __future__ import annotations

import mujoco
import numpy as np

from problems import pushing
from sims.mujoco_scene import (
    TIMESTEP_S,
    BoxPoses,
    PandaHandles,
    RendersFront,
    pushing_model,
)
from sims.pushing_run import PushingExperimenter

FINGER_OPENING = 0.02


class MujocoPushingWorld(BoxPoses, RendersFront, PushingExperimenter):
    """Pushing in MuJoCo; the world protocol of :mod:`sims.harness`.

    Args:
        scene: geometry (must match the controller's problem).
        parameters: initial box poses and obstacle.
        kinematics: the controller's kinematics (for the obstacle intervention).
        interventions: names from :data:`sims.pushing_run.INTERVENTIONS`.
        rng: seeded generator for interventions and sensor noise.
        noise: standard deviation of the measured box positions [m] (yaw: 10× in rad).
    """

    def __init__(
        self,
        scene: pushing.PushingScene,
        parameters: dict,
        kinematics,
        interventions: tuple[str, ...],
        rng: np.random.Generator,
        noise: float = 0.0,
    ) -> None:
        super().__init__(scene, kinematics, interventions, rng)
        self.model = pushing_model(scene, parameters)
        self.data = mujoco.MjData(self.model)
        model = self.model
        self.panda = PandaHandles(model)
        self.bind_boxes(model, self.data)
        self._obstacle_mocap = model.body("obstacle").mocapid[0]
        self._obstacle_geom = model.geom("obstacle").id
        self.noise = noise
        self._hand = model.body("panda_hand").id
        self._red_geom = model.body("red_box").geomadr[0]
        self._green_geom = model.body("green_box").geomadr[0]
        self._force_until = -np.inf  # the push_arm intervention's end [s]
        self.data.qpos[self.panda.arm_q] = pushing.INITIAL_CONFIGURATION
        self.data.qpos[self.panda.finger_q] = FINGER_OPENING
        self.red = np.asarray(parameters["red_box"], dtype=float)
        self.green = np.asarray(parameters["green_box"], dtype=float)
        self.obstacle = np.asarray(parameters["obstacle"], dtype=float)
        mujoco.mj_forward(self.model, self.data)

    # -- object poses, as the experimenter and the sensors see them -----------------
    @property
    def obstacle(self) -> np.ndarray:
        radius = self.model.geom_size[self._obstacle_geom][0]
        return np.array([*self.data.mocap_pos[self._obstacle_mocap], radius])

    @obstacle.setter
    def obstacle(self, sphere: np.ndarray) -> None:
        self.data.mocap_pos[self._obstacle_mocap] = sphere[:3]
        self.model.geom_size[self._obstacle_geom][0] = max(float(sphere[3]), 0.005)

    def measure(self, time: float) -> dict:
        measured = super().measure(time)
        if self.noise > 0:
            for name in ("red_box", "green_box"):
                measured[name] = measured[name] + self.rng.normal(
                    0.0, [self.noise, self.noise, 0.0, 10 * self.noise]
                )
        return measured

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.data.qpos[self.panda.arm_q].copy(), self.data.qvel[self.panda.arm_v].copy()

    def task_error(self) -> float:
        """The exact gap between the red and green cubes (MuJoCo's geom distance) [m]."""
        return float(
            mujoco.mj_geomDistance(
                self.model, self.data, self._red_geom, self._green_geom, 1.0, None
            )
        )

    def push_arm(self, time: float) -> None:
        """40 N sideways on the hand for 0.6 s (an external force, not a command)."""
        self._force_until = time + 0.6

    # -- physics between two cycles ---------------------------------------------------
    def advance(self, time: float, path, duration: float):
        self._path = path
        steps = max(1, round(duration / TIMESTEP_S))
        data = self.data
        for step in range(steps):
            t = time + step * TIMESTEP_S
            self.panda.control(data, path, t, FINGER_OPENING)
            data.xfrc_applied[self._hand, :3] = [0.0, 40.0, 0.0] if t < self._force_until else 0.0
            mujoco.mj_step(self.model, data)
        return self.state

    # -- rendering ---------------------------------------------------------------------
