"""The pushing scene simulated with MuJoCo physics.

Physics runs at 2 ms steps. Between two SecMPC cycles (30 ms of simulated time) a joint
controller tracks the commanded path: PD on the joint position and velocity errors plus
MuJoCo's bias forces (gravity and Coriolis compensation), with Franka-like gains, so the
robot lags its reference by a realistic few mrad when moving. The fingers are held by
the gripper servo at the stick's width; the stick is rigid in the hand. Object poses are
read from the simulator, with optional Gaussian noise (as from motion capture).

Contacts (:class:`~secmpc_casadi.sims.contacts.ContactMonitor`): the robot is every
Panda geom and the stick; obstacles are the table, the obstacle sphere and the obstacle
stick (mocap bodies, moved by the experimenter). Intended: the stick (and its tip) on
the red box, and the red box on the table and on the green box.
"""

from __future__ import annotations

import mujoco
import numpy as np

from secmpc_casadi.problems import pushing
from secmpc_casadi.sims.contacts import ContactMonitor, PlacesObjects, geom_ids, robot_geoms
from secmpc_casadi.sims.interventions import HandForces
from secmpc_casadi.sims.mujoco_scene import (
    ROBOT_COLLIDE,
    TIMESTEP_S,
    BoxPoses,
    ObstaclePoses,
    add_boxes,
    add_obstacle_sphere,
    add_obstacle_stick,
    add_stage,
)
from secmpc_casadi.sims.panda import Gripper, PandaHandles, add_motors, panda_spec
from secmpc_casadi.sims.pushing_world import PushingExperimenter
from secmpc_casadi.sims.rendering import RendersFront
from secmpc_casadi.sims.world import Command, Measurement

FINGER_OPENING = 0.02
#: The fingers hold the stick: the gripper servo opened to the stick's width.
GRIPPER = Gripper(open_width=FINGER_OPENING)


def pushing_model(scene, parameters: dict) -> mujoco.MjModel:
    """The pushing scene: Panda with the stick, a free red cube, a green cube (mocap, so
    the experimenter can move it but the red box cannot), an obstacle sphere and an
    obstacle stick (mocap, colliding)."""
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
        **ROBOT_COLLIDE,
    )
    hand.add_geom(
        name="stick_tip",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        pos=[0, 0, scene.stick_length],
        size=[scene.tip_radius, 0, 0],
        rgba=[0.2, 0.2, 0.2, 1.0],
        friction=[0.3, 0.005, 0.0001],
        mass=0.01,
        **ROBOT_COLLIDE,
    )
    add_boxes(spec, scene, parameters, red_mass=0.3, red_friction=0.4)
    add_obstacle_sphere(spec, parameters["obstacle"])
    add_obstacle_stick(spec, parameters["obstacle_stick"])
    return spec.compile()


class MujocoPushingWorld(BoxPoses, ObstaclePoses, PlacesObjects, RendersFront, PushingExperimenter):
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
        self.panda = PandaHandles(model, GRIPPER)
        self.bind_boxes(model, self.data)
        self.bind_obstacles(model, self.data)
        self.noise = noise
        self.hand_forces = HandForces(model, "panda_hand")
        red, green, table, sphere, stick, tool, tip = geom_ids(
            model,
            ("red_box", "green_box", "table", "obstacle", "obstacle_stick", "stick", "stick_tip"),
        )
        self._red_geom, self._green_geom = red, green
        self.robot_geoms = robot_geoms(model)
        self.placeable = {
            "red_box": ("red", red, [green, sphere, stick]),
            "green_box": ("green", green, [red, sphere, stick]),
            "obstacle": ("obstacle", sphere, [red, green, stick]),
            "obstacle_stick": ("obstacle_stick", stick, [red, green, table, sphere]),
        }
        self.monitor = ContactMonitor(
            model,
            robot=self.robot_geoms,
            obstacles=[table, sphere, stick],
            intended=[([tool, tip], [red]), ([red], [table, green])],
        )
        self._path = None
        self.data.qpos[self.panda.arm_q] = pushing.INITIAL_CONFIGURATION
        self.data.qpos[self.panda.finger_q] = FINGER_OPENING
        self.red = np.asarray(parameters["red_box"], dtype=float)
        self.green = np.asarray(parameters["green_box"], dtype=float)
        self.obstacle = np.asarray(parameters["obstacle"], dtype=float)
        mujoco.mj_forward(self.model, self.data)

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
        self.hand_forces.push(time, [0.0, 1.0, 0.0])

    def hold_arm(self, time: float) -> np.ndarray:
        """The hand held where it is by a stiff spring to the world for 2 s."""
        return self.hand_forces.hold(time, self.data)

    def clearance(self) -> float:
        return self.monitor.clearance(self.data)

    def unintended_contacts(self) -> tuple[str, ...]:
        return self.monitor.take()

    # -- physics between two cycles ---------------------------------------------------
    def apply(self, command: Command) -> None:
        self._path = command.path

    def step(self, time: float, duration: float) -> None:
        path, data = self._path, self.data
        for step in range(max(1, round(duration / TIMESTEP_S))):
            t = time + step * TIMESTEP_S
            self.panda.control(data, path, t)
            self.hand_forces.apply(data, t)
            mujoco.mj_step(self.model, data)
            self.monitor.record(data)
