"""The Panda in MuJoCo: its URDF model, motors, and the joint controller that tracks a path.

Contacts: only the stick, the boxes and the table collide; the arm's links do not (the
controller keeps them clear of obstacles through its collision spheres).
"""

from __future__ import annotations

import mujoco
import numpy as np

from secmpc_casadi.sims.mujoco_scene import TIMESTEP_S, urdf_for_mujoco

ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")


def panda_urdf_for_mujoco() -> str:
    """The Panda URDF text, ready for ``MjSpec.from_string``."""
    return urdf_for_mujoco("panda")


def panda_spec() -> mujoco.MjSpec:
    """The Panda alone: URDF kinematics, no actuators, arm links without contacts."""
    spec = mujoco.MjSpec.from_string(panda_urdf_for_mujoco())
    spec.option.timestep = TIMESTEP_S
    for geom in spec.geoms:
        geom.contype, geom.conaffinity = 0, 0
        geom.rgba = [0.85, 0.85, 0.88, 1.0]
    for name in (*ARM_JOINTS, *FINGER_JOINTS):
        joint = spec.joint(name)
        joint.damping = [0.1, 0.0, 0.0]
        joint.armature = 0.1
    return spec


def add_motors(spec: mujoco.MjSpec) -> None:
    """A torque motor on every arm and finger joint."""
    for name in (*ARM_JOINTS, *FINGER_JOINTS):
        actuator = spec.add_actuator(name=f"{name}_motor", target=name)
        actuator.trntype = mujoco.mjtTrn.mjTRN_JOINT
        actuator.ctrllimited = False


class PandaHandles:
    """Addresses of the Panda's joints and motors in a scene model, and its joint
    controller: PD on the tracking errors plus MuJoCo's bias forces."""

    #: joint PD gains [Nm/rad], [Nm s/rad] (the Franka impedance controller's order).
    STIFFNESS = np.array([600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0])
    DAMPING = np.array([50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0])

    def __init__(self, model: mujoco.MjModel) -> None:
        self.arm_q = np.array([model.joint(n).qposadr[0] for n in ARM_JOINTS])
        self.arm_v = np.array([model.joint(n).dofadr[0] for n in ARM_JOINTS])
        self.finger_q = np.array([model.joint(n).qposadr[0] for n in FINGER_JOINTS])
        self.finger_v = np.array([model.joint(n).dofadr[0] for n in FINGER_JOINTS])
        self.arm_motor = np.array([model.actuator(f"{n}_motor").id for n in ARM_JOINTS])
        self.finger_motor = np.array([model.actuator(f"{n}_motor").id for n in FINGER_JOINTS])

    def state(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Arm configuration and velocity (7,) each."""
        return data.qpos[self.arm_q].copy(), data.qvel[self.arm_v].copy()

    def control(self, data: mujoco.MjData, path, t: float, finger_opening: float) -> None:
        """Set the motor torques that track ``path`` at time ``t`` and hold the fingers."""
        q, v = data.qpos[self.arm_q], data.qvel[self.arm_v]
        torque = self.STIFFNESS * (path.position(t) - q) + self.DAMPING * (path.velocity(t) - v)
        data.ctrl[self.arm_motor] = torque + data.qfrc_bias[self.arm_v]
        error = finger_opening - data.qpos[self.finger_q]
        data.ctrl[self.finger_motor] = (
            200.0 * error - 10.0 * data.qvel[self.finger_v] + data.qfrc_bias[self.finger_v]
        )
