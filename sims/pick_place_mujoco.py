"""Pick-and-place in MuJoCo: a physical arm, physical fingers and a box held by friction.

The arm is simulated as in the pushing scene: URDF kinematics and dynamics, PD plus
bias-force joint control at 2 ms, reference filter r = 0.02 rad. The red box is a free
body that falls, slides and rests under gravity and contact; the green box and the
obstacle stick are mocap bodies (the experimenter moves them).

**Grasp.** Nothing attaches the box to the hand: no weld, no constraint, no pose written
into the simulation while it is carried. The gripper follows the cycle's gripper command
from the command's effective time on (:class:`~secmpc_casadi.sims.panda.Gripper`): on
*close* both fingers move inwards at 0.2 m/s until the box blocks them, then squeeze it
with 20 N each; on *open* they return to 4 cm. The box is held by the friction of the
fingertip pads alone (:data:`GRIP`: μ = 1.2, torsional friction, stiff contacts, an
elliptic friction cone with ``impratio`` 10 and a no-slip pass), which holds the 100 g
box through the carry's accelerations and the experimenter's push. A grasp that misses,
slips or is stolen shows in the box pose the world measures, and the task's
``red_box_in_hand`` monitor makes the cycle backtrack.

**Contacts** (:class:`~secmpc_casadi.sims.contacts.ContactMonitor`): the robot is every
Panda geom; obstacles are the table and the obstacle stick; the box counts as carried
while the gripper is closed on it. Intended: fingers–box, box–table, box–green box.
"""

from __future__ import annotations

import mujoco
import numpy as np

from secmpc_casadi.problem import GripperAction
from secmpc_casadi.problems import pick_place
from secmpc_casadi.sims.contacts import (
    ContactMonitor,
    PlacesObjects,
    body_geom_ids,
    geom_ids,
    robot_geoms,
)
from secmpc_casadi.sims.interventions import HandForces
from secmpc_casadi.sims.mujoco_scene import (
    TIMESTEP_S,
    BoxPoses,
    ObstaclePoses,
    add_boxes,
    add_obstacle_stick,
    add_stage,
)
from secmpc_casadi.sims.panda import (
    FINGER_BODIES,
    FINGER_OPEN,
    GripContact,
    Gripper,
    PandaHandles,
    add_motors,
    panda_spec,
)
from secmpc_casadi.sims.pick_place_world import PickPlaceExperimenter
from secmpc_casadi.sims.rendering import RendersFront
from secmpc_casadi.sims.world import Command, Measurement

#: The fingertip pads' contact (see the module docstring).
GRIP = GripContact()
#: The gripper servo: 0.2 m/s (the URDF limit), 20 N per finger.
GRIPPER = Gripper()
RED_MASS, RED_FRICTION = 0.1, 0.6  # the red box [kg], its friction on the table


def pick_place_model(scene, parameters: dict) -> mujoco.MjModel:
    """Panda with motors, the table, a free red box, a mocap green box and the obstacle
    stick; physics options for grasping (elliptic cone, impratio, no-slip)."""
    spec = panda_spec(GRIP)
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    spec.option.noslip_iterations = 3
    add_motors(spec)
    add_stage(spec)
    add_boxes(spec, scene, parameters, red_mass=RED_MASS, red_friction=RED_FRICTION)
    add_obstacle_stick(spec, parameters["obstacle_stick"])
    return spec.compile()


class MujocoPickPlaceWorld(
    BoxPoses, ObstaclePoses, PlacesObjects, RendersFront, PickPlaceExperimenter
):
    """Pick-and-place with MuJoCo physics and a friction grasp (module docstring)."""

    def __init__(self, scene, parameters, kinematics, interventions, rng, noise=0.0) -> None:
        super().__init__(scene, kinematics, interventions, rng)
        self.model = pick_place_model(scene, parameters)
        self.data = mujoco.MjData(self.model)
        model = self.model
        self.noise = noise
        self.panda = PandaHandles(model, GRIPPER)
        self.bind_boxes(model, self.data)
        self.bind_obstacles(model, self.data)
        self.hand_forces = HandForces(model, "panda_hand")
        self._gripper: GripperAction | None = None  # the command in effect
        self._next_gripper: tuple[GripperAction | None, float] | None = None
        self._path = None
        fingers = body_geom_ids(model, FINGER_BODIES)
        self.robot_geoms = robot_geoms(model)
        self._finger_bodies = {model.body(name).id for name in FINGER_BODIES}
        red, green, table, stick = geom_ids(
            model, ("red_box", "green_box", "table", "obstacle_stick")
        )
        self._red_geom = red
        self.placeable = {
            "red_box": ("red", red, [green, stick]),
            "green_box": ("green", green, [red, stick]),
            "obstacle_stick": ("obstacle_stick", stick, [red, green, table]),
        }
        self.monitor = ContactMonitor(
            model,
            robot=self.robot_geoms,
            obstacles=[table, stick],
            intended=[(fingers, [red]), ([red], [table, green])],
            carried=[red],
            table=[table],
        )
        self.data.qpos[self.panda.arm_q] = pick_place.INITIAL_CONFIGURATION
        self.data.qpos[self.panda.finger_q] = FINGER_OPEN
        mujoco.mj_forward(model, self.data)

    # -- sensing --------------------------------------------------------------------
    def measure(self, time: float) -> Measurement:
        measured = {"red_box": self.red, "green_box": self.green}
        if self.noise > 0:
            sigma = [self.noise, self.noise, self.noise, 10 * self.noise]
            measured = {
                name: value + self.rng.normal(0.0, sigma) for name, value in measured.items()
            }
        measured["obstacle_stick"] = self.obstacle_stick
        q, qdot = self.panda.state(self.data)
        return Measurement(q, qdot, measured)

    @property
    def holding(self) -> bool:
        """The gripper is closed and both fingers touch the box."""
        if self._gripper is not GripperAction.CLOSE:
            return False
        data, model = self.data, self.model
        touching = set()
        for first, second in data.contact.geom[: data.ncon]:
            for finger, other in ((first, second), (second, first)):
                if other == self._red_geom and model.geom_bodyid[finger] in self._finger_bodies:
                    touching.add(int(model.geom_bodyid[finger]))
        return touching == self._finger_bodies

    def clearance(self) -> float:
        self.monitor.carrying = self.holding
        return self.monitor.clearance(self.data)

    def unintended_contacts(self) -> tuple[str, ...]:
        return self.monitor.take()

    # -- the experimenter's hooks ---------------------------------------------------
    def robot_q(self) -> np.ndarray:
        return self.panda.state(self.data)[0]

    def push_arm(self, time: float, direction: np.ndarray) -> None:
        """40 N on the hand for 0.6 s (an external force, not a command)."""
        self.hand_forces.push(time, direction)

    # -- physics between two cycles ---------------------------------------------------
    def apply(self, command: Command) -> None:
        self._path = command.path
        self._next_gripper = (command.gripper, command.effective_time)

    def step(self, time: float, duration: float) -> None:
        data, path = self.data, self._path
        for step in range(max(1, round(duration / TIMESTEP_S))):
            t = time + step * TIMESTEP_S
            if self._next_gripper is not None and t >= self._next_gripper[1]:
                self._gripper, self._next_gripper = self._next_gripper[0], None
            self.panda.control(data, path, t, self._gripper)
            self.hand_forces.apply(data, t)
            mujoco.mj_step(self.model, data)
            self.monitor.carrying = self._gripper is GripperAction.CLOSE
            self.monitor.record(data)
