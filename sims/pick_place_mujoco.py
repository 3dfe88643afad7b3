"""Pick-and-place in MuJoCo: physical arm and box, and a documented grasp model.

The arm is simulated as in the pushing scene: URDF kinematics and dynamics, PD plus
bias-force joint control at 2 ms, reference filter r = 0.02 rad. The red box is a free
body on the table that falls, slides and rests under gravity and contact. The green box
is a mocap body.

Grasp model: the gripper follows the cycle's command, with the kinematic world's grasp
model: closing with the box within 2.5 cm attaches it to the tool centre point at the
relative pose it had; while held, the fingers move to the box width and every physics
step sets the box's pose and zeroes its velocity. This is not finger friction.
"""

from __future__ import annotations

import mujoco
import numpy as np

from secmpc_casadi.problems import pick_place
from secmpc_casadi.sims.mujoco_scene import TIMESTEP_S, BoxPoses, add_boxes, add_stage
from secmpc_casadi.sims.panda import PandaHandles, add_motors, panda_spec
from secmpc_casadi.sims.pick_place_world import KinematicPickPlaceWorld
from secmpc_casadi.sims.rendering import RendersFront

OPEN = 0.04


def pick_place_model(scene, parameters: dict) -> mujoco.MjModel:
    """Panda with motors, the table, a free red box and a mocap green box."""
    spec = panda_spec()
    add_motors(spec)
    add_stage(spec)
    add_boxes(spec, scene, parameters, red_mass=0.1, red_friction=0.6)
    return spec.compile()


class MujocoPickPlaceWorld(BoxPoses, RendersFront, KinematicPickPlaceWorld):
    """Pick-and-place with MuJoCo physics and the grasp model of the module docstring."""

    def __init__(self, scene, parameters, kinematics, interventions, rng) -> None:
        self.model = pick_place_model(scene, parameters)
        self.data = mujoco.MjData(self.model)
        model = self.model
        self.panda = PandaHandles(model)
        self.bind_boxes(model, self.data)
        self._tcp_body = model.body(pick_place.TCP).id
        super().__init__(scene, parameters, kinematics, interventions, rng)
        self.data.qpos[self.panda.arm_q] = pick_place.INITIAL_CONFIGURATION
        self.data.qpos[self.panda.finger_q] = OPEN
        mujoco.mj_forward(model, self.data)
        self.q, self.qdot = self.panda.state(self.data)

    def step(self, time: float, duration: float) -> None:
        data, path = self.data, self._path
        for step in range(max(1, round(duration / TIMESTEP_S))):
            t = time + step * TIMESTEP_S
            self.q, self.qdot = self.panda.state(data)  # the grasp model reads the hand
            self._execute_gripper(t)
            opening = self.scene.red_half if self._held is not None else OPEN
            self.panda.control(data, path, t, opening)
            mujoco.mj_step(self.model, data)
            if self._held is not None:
                self._carry()
        self.q, self.qdot = self.panda.state(data)

    def _carry(self) -> None:
        """The grasp model: the box at its grasped pose relative to the hand."""
        position = self.data.xpos[self._tcp_body]
        rotation = self.data.xmat[self._tcp_body].reshape(3, 3)
        offset, yaw_offset = self._held
        hand_yaw = float(np.arctan2(rotation[1, 0], rotation[0, 0]))
        self.red = np.array([*(position + rotation @ offset), hand_yaw + yaw_offset])
