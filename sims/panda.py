"""The Panda in MuJoCo: its URDF model, motors, the joint controller and the gripper.

Contacts: every Panda geom (the links' collision meshes, the fingers' boxes) collides with
the scene's objects but not with the other Panda geoms (:data:`ROBOT_COLLIDE`). The
fingertip pads (the URDF's "rubber tip" boxes) carry the grip: high friction, torsional
friction (``condim`` 4) and a stiff contact (:class:`GripContact`).

The gripper (:class:`Gripper`) is a speed-and-force servo on the two finger joints, as
the Franka Hand's ``grasp(width, speed, force)``: closing moves both fingers inwards at
a bounded speed, and once they are blocked by an object they squeeze it with a bounded
force; opening moves them back to the open width. The URDF couples the fingers (a
mimic joint, a MuJoCo equality), so an off-centre object is pushed to the middle.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from secmpc_casadi.exceptions import InvalidOptionError
from secmpc_casadi.problem import GripperAction
from secmpc_casadi.sims.mujoco_scene import ROBOT_COLLIDE, TIMESTEP_S, urdf_for_mujoco

ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")
FINGER_BODIES = ("panda_leftfinger", "panda_rightfinger")
#: The URDF's collision boxes of each finger, in its order (named ``<finger>_<part>``).
FINGER_PARTS = ("mount", "sledge", "diagonal", "pad")
#: The open width of each finger (the joint's upper limit) [m].
FINGER_OPEN = 0.04


@dataclass(frozen=True)
class GripContact:
    """Contact parameters of the fingertip pads (MuJoCo's geom attributes).

    Attributes:
        friction: sliding, torsional [m] and rolling [m] friction coefficients (MuJoCo
            takes the larger of the two geoms' values per coefficient).
        condim: contact dimensionality: 4 adds torsional friction, so a box cannot spin
            about the axis between the fingers.
        solref: contact time constant [s] and damping ratio (stiffer than MuJoCo's
            default 0.02 s, so a squeezed box sinks less into the pads).
        solimp: impedance (d_min, d_max, width [m], midpoint, power).
    """

    friction: tuple[float, float, float] = (1.2, 0.02, 0.0001)
    condim: int = 4
    solref: tuple[float, float] = (0.01, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.95, 0.99, 0.001, 0.5, 2.0)

    def __post_init__(self) -> None:
        if self.condim not in (1, 3, 4, 6):
            raise InvalidOptionError(f"condim must be 1, 3, 4 or 6, got {self.condim!r}")
        if min(self.friction) < 0:
            raise InvalidOptionError(f"friction must be non-negative, got {self.friction!r}")


def panda_geom_names(spec: mujoco.MjSpec) -> None:
    """Name the Panda's geoms: a link's mesh after its body, a finger's boxes
    ``<finger>_<part>`` (:data:`FINGER_PARTS`)."""
    for geom in spec.geoms:
        body = geom.parent.name
        if body in FINGER_BODIES:
            continue
        geom.name = body
    for finger in FINGER_BODIES:
        for geom, part in zip(spec.body(finger).geoms, FINGER_PARTS, strict=True):
            geom.name = f"{finger}_{part}"


def panda_spec(grip: GripContact = GripContact()) -> mujoco.MjSpec:
    """The Panda alone: URDF kinematics, no actuators, every geom colliding with the
    scene (not with itself), the fingertip pads with ``grip``."""
    spec = mujoco.MjSpec.from_string(panda_urdf_for_mujoco())
    spec.option.timestep = TIMESTEP_S
    panda_geom_names(spec)
    for geom in spec.geoms:
        geom.contype, geom.conaffinity = ROBOT_COLLIDE["contype"], ROBOT_COLLIDE["conaffinity"]
        geom.rgba = [0.85, 0.85, 0.88, 1.0]
    for finger in FINGER_BODIES:
        pad = spec.geom(f"{finger}_pad")
        pad.friction = list(grip.friction)
        pad.condim = grip.condim
        pad.solref = list(grip.solref)
        pad.solimp = list(grip.solimp)
        pad.rgba = [0.25, 0.25, 0.28, 1.0]
    for name in (*ARM_JOINTS, *FINGER_JOINTS):
        joint = spec.joint(name)
        joint.damping = [0.1, 0.0, 0.0]
        joint.armature = 0.1
    return spec


def panda_urdf_for_mujoco() -> str:
    """The Panda URDF text, ready for ``MjSpec.from_string``."""
    return urdf_for_mujoco("panda")


def add_motors(spec: mujoco.MjSpec) -> None:
    """A torque (force) motor on every arm and finger joint."""
    for name in (*ARM_JOINTS, *FINGER_JOINTS):
        actuator = spec.add_actuator(name=f"{name}_motor", target=name)
        actuator.trntype = mujoco.mjtTrn.mjTRN_JOINT
        actuator.ctrllimited = False


@dataclass(frozen=True)
class Gripper:
    r"""The finger servo (see the module docstring), per finger joint :math:`q`: a
    setpoint :math:`w` that moves at most :math:`v_{\max}` towards the commanded width
    (0 when closing, the open width when opening), tracked by a force-limited PD,

    .. math::

        f = \operatorname{clip}(k_p (w - q) - k_d \dot q, \pm f_{\max}) + b(q, \dot q)

    with :math:`b` MuJoCo's bias force (gravity). A closing finger blocked by an object
    falls behind its setpoint, which runs on to 0, so it pushes with
    :math:`k_p (q - 0) > f_{\max}`, clipped: the squeeze is :math:`f_{\max}` per finger.
    (A force-limited velocity servo would do the same, but its gain would be unstable at
    the 2 ms step with the fingers' small mass.)

    Attributes:
        open_width: the width of each finger when open [m].
        speed: v_max, the setpoint's speed when closing or opening [m/s].
        force: f_max, the largest force of each finger, the squeeze on a grasped object
            [N].
        stiffness: k_p [N/m]; must exceed ``force / open_width`` so that a blocked
            finger squeezes with ``force``.
        damping: k_d [N s/m].
    """

    open_width: float = FINGER_OPEN
    speed: float = 0.2
    force: float = 20.0
    stiffness: float = 2000.0
    damping: float = 20.0

    def __post_init__(self) -> None:
        for name in ("open_width", "speed", "force", "stiffness", "damping"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InvalidOptionError(f"Gripper {name} must be positive, got {value!r}")

    def setpoint(self, setpoint: float, action: GripperAction | None, dt: float) -> float:
        """The setpoint ``dt`` seconds later for ``action`` (``None``: open)."""
        goal = 0.0 if action is GripperAction.CLOSE else self.open_width
        step = self.speed * dt
        return float(np.clip(goal, setpoint - step, setpoint + step))

    def forces(self, q: np.ndarray, qdot: np.ndarray, setpoint: float) -> np.ndarray:
        """Finger motor forces (without the bias) towards ``setpoint``."""
        force = self.stiffness * (setpoint - q) - self.damping * qdot
        return np.clip(force, -self.force, self.force)


class PandaHandles:
    """Addresses of the Panda's joints and motors in a scene model, its joint controller
    (PD on the tracking errors plus MuJoCo's bias forces) and its gripper."""

    #: joint PD gains [Nm/rad], [Nm s/rad] (the Franka impedance controller's order).
    STIFFNESS = np.array([600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0])
    DAMPING = np.array([50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0])

    def __init__(self, model: mujoco.MjModel, gripper: Gripper = Gripper()) -> None:
        self.gripper = gripper
        self.finger_setpoint = gripper.open_width
        self._timestep = float(model.opt.timestep)
        self.arm_q = np.array([model.joint(n).qposadr[0] for n in ARM_JOINTS])
        self.arm_v = np.array([model.joint(n).dofadr[0] for n in ARM_JOINTS])
        self.finger_q = np.array([model.joint(n).qposadr[0] for n in FINGER_JOINTS])
        self.finger_v = np.array([model.joint(n).dofadr[0] for n in FINGER_JOINTS])
        self.arm_motor = np.array([model.actuator(f"{n}_motor").id for n in ARM_JOINTS])
        self.finger_motor = np.array([model.actuator(f"{n}_motor").id for n in FINGER_JOINTS])

    def state(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Arm configuration and velocity (7,) each."""
        return data.qpos[self.arm_q].copy(), data.qvel[self.arm_v].copy()

    def finger_width(self, data: mujoco.MjData) -> float:
        """The mean finger joint position [m] (each finger's distance from the middle)."""
        return float(np.mean(data.qpos[self.finger_q]))

    def control(
        self, data: mujoco.MjData, path, t: float, gripper: GripperAction | None = None
    ) -> None:
        """Set the motor torques that track ``path`` at time ``t`` and drive the fingers
        as :class:`Gripper` does for ``gripper`` (``None``: held open)."""
        q, v = data.qpos[self.arm_q], data.qvel[self.arm_v]
        torque = self.STIFFNESS * (path.position(t) - q) + self.DAMPING * (path.velocity(t) - v)
        data.ctrl[self.arm_motor] = torque + data.qfrc_bias[self.arm_v]
        self.finger_setpoint = self.gripper.setpoint(self.finger_setpoint, gripper, self._timestep)
        forces = self.gripper.forces(
            data.qpos[self.finger_q], data.qvel[self.finger_v], self.finger_setpoint
        )
        data.ctrl[self.finger_motor] = forces + data.qfrc_bias[self.finger_v]
