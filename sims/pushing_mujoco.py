"""The pushing scene simulated with MuJoCo physics.

Physics runs at 2 ms steps. Between two SecMPC cycles (30 ms of simulated time) a joint
controller tracks the commanded path: PD on the joint position and velocity errors plus
MuJoCo's bias forces (gravity and Coriolis compensation), with Franka-like gains, so the
robot lags its reference by a realistic few mrad when moving. The fingers are held by a
PD loop; the stick is rigid in the hand. Object poses are read from the simulator, with
optional Gaussian noise (as from motion capture).
"""

from __future__ import annotations

import mujoco
import numpy as np

from secmpc_casadi.problems import pushing
from secmpc_casadi.sims.mujoco_scene import COLLIDE, TIMESTEP_S, BoxPoses, add_boxes, add_stage
from secmpc_casadi.sims.panda import PandaHandles, add_motors, panda_spec
from secmpc_casadi.sims.pushing_world import PushingExperimenter
from secmpc_casadi.sims.rendering import RendersFront
from secmpc_casadi.sims.world import Command, Measurement

FINGER_OPENING = 0.02


def pushing_model(scene, parameters: dict) -> mujoco.MjModel:
    """The pushing scene: Panda with the stick, a free red cube, a green cube (mocap, so
    the experimenter can move it but the red box cannot), an obstacle sphere (mocap,
    drawn only)."""
    spec = panda_spec()
    add_motors(spec)
    add_stage(spec)
    hand = spec.body("panda_hand_tcp")
    hand.add_geom(
        name="stick",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0, 0, -0.05, 0, 0, scene.stick_length - scene.tip_radius],
        size=[0.008, 0, 0],
        rgba=[0.3, 0.2, 0.1, 1.0],
        mass=0.1,
        **COLLIDE,
    )
    hand.add_geom(
        name="stick_tip",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        pos=[0, 0, scene.stick_length],
        size=[scene.tip_radius, 0, 0],
        rgba=[0.2, 0.2, 0.2, 1.0],
        friction=[0.3, 0.005, 0.0001],
        mass=0.01,
        **COLLIDE,
    )
    add_boxes(spec, scene, parameters, red_mass=0.3, red_friction=0.4)
    obstacle = spec.worldbody.add_body(name="obstacle", pos=parameters["obstacle"][:3], mocap=True)
    obstacle.add_geom(
        name="obstacle",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[max(float(parameters["obstacle"][3]), 0.005), 0, 0],
        rgba=[0.2, 0.3, 0.9, 0.6],
        contype=0,
        conaffinity=0,
    )
    return spec.compile()


class MujocoPushingWorld(BoxPoses, RendersFront, PushingExperimenter):
    """Pushing in MuJoCo (a :class:`~secmpc_casadi.sims.world.World`).

    Args:
        scene: geometry (must match the controller's problem).
        parameters: initial box poses and obstacle.
        kinematics: the controller's kinematics (for the obstacle intervention).
        interventions: names from :data:`secmpc_casadi.sims.pushing_world.INTERVENTIONS`.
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
        self._path = None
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

    def measure(self, time: float) -> Measurement:
        measured = self.parameters()
        if self.noise > 0:
            for name in ("red_box", "green_box"):
                measured[name] = measured[name] + self.rng.normal(
                    0.0, [self.noise, self.noise, 0.0, 10 * self.noise]
                )
        q, qdot = self.panda.state(self.data)
        return Measurement(q, qdot, measured)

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
    def apply(self, command: Command) -> None:
        self._path = command.path

    def step(self, time: float, duration: float) -> None:
        path, data = self._path, self.data
        for step in range(max(1, round(duration / TIMESTEP_S))):
            t = time + step * TIMESTEP_S
            self.panda.control(data, path, t, FINGER_OPENING)
            data.xfrc_applied[self._hand, :3] = [0.0, 40.0, 0.0] if t < self._force_until else 0.0
            mujoco.mj_step(self.model, data)
