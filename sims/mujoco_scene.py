"""MuJoCo models of the Panda scenes, built from the same example-robot-data URDF.

The Panda URDF is loaded with ``mujoco.MjSpec``: its ``<visual>`` elements are removed
(MuJoCo does not read their DAE meshes), ``package://`` URIs are resolved to absolute
paths, and static bodies are kept (``fusestatic="false"``), so every Pinocchio frame of
a link (``panda_hand``, ``panda_hand_tcp``) is also a MuJoCo body and both see the same
kinematics (tested against Pinocchio). To this the scene adds a table, objects, motor
actuators, a camera and lights.

Contacts: only the stick, the boxes and the table collide; the arm's links do not (the
controller keeps them clear of obstacles through its collision spheres). The stick is
rigidly attached to the hand (a perfect grasp).
"""

from __future__ import annotations

import re

import mujoco
import numpy as np

from secmpc_casadi.robots import example_robot_urdf, resolve_package_uri

TIMESTEP_S = 0.002
ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")
_COLLIDE = {"contype": 1, "conaffinity": 1}


def panda_urdf_for_mujoco() -> str:
    """The Panda URDF text, ready for ``MjSpec.from_string``."""
    text = example_robot_urdf("panda").read_text()
    text = re.sub(r"<visual>.*?</visual>", "", text, flags=re.S)
    text = re.sub(
        r'filename="(package://[^"]+)"',
        lambda match: f'filename="{resolve_package_uri(match.group(1))}"',
        text,
    )
    compiler = '<mujoco><compiler fusestatic="false" discardvisual="false"/></mujoco>'
    return re.sub(r"(<robot[^>]*>)", lambda match: match.group(1) + compiler, text, count=1)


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


def _add_motors(spec: mujoco.MjSpec) -> None:
    for name in (*ARM_JOINTS, *FINGER_JOINTS):
        actuator = spec.add_actuator(name=f"{name}_motor", target=name)
        actuator.trntype = mujoco.mjtTrn.mjTRN_JOINT
        actuator.ctrllimited = False


def _add_stage(spec: mujoco.MjSpec) -> None:
    """Table top at z = 0 under the robot base, a camera and lights."""
    world = spec.worldbody
    world.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.6, 0.7, 0.02],
        pos=[0.45, 0.0, -0.02],
        rgba=[0.55, 0.45, 0.35, 1.0],
        friction=[0.5, 0.005, 0.0001],
        **_COLLIDE,
    )
    world.add_light(name="key", pos=[0.5, -0.6, 1.8], dir=[0.0, 0.3, -1.0])
    world.add_light(name="fill", pos=[-0.5, 0.8, 1.5], dir=[0.4, -0.4, -1.0])
    world.add_camera(
        name="front", pos=[1.55, -0.75, 0.85], xyaxes=[0.45, 0.89, 0, -0.3, 0.15, 0.94]
    )


def pushing_model(scene, parameters: dict) -> mujoco.MjModel:
    """The pushing scene: Panda with the stick, a free red cube, a green cube (mocap, so
    the experimenter can move it but the red box cannot), an obstacle sphere (mocap,
    drawn only)."""
    spec = panda_spec()
    _add_motors(spec)
    _add_stage(spec)
    hand = spec.body("panda_hand_tcp")
    hand.add_geom(
        name="stick",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0, 0, -0.05, 0, 0, scene.stick_length - scene.tip_radius],
        size=[0.008, 0, 0],
        rgba=[0.3, 0.2, 0.1, 1.0],
        mass=0.1,
        **_COLLIDE,
    )
    hand.add_geom(
        name="stick_tip",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        pos=[0, 0, scene.stick_length],
        size=[scene.tip_radius, 0, 0],
        rgba=[0.2, 0.2, 0.2, 1.0],
        friction=[0.3, 0.005, 0.0001],
        mass=0.01,
        **_COLLIDE,
    )
    red = spec.worldbody.add_body(name="red_box", pos=parameters["red_box"][:3])
    red.add_freejoint(name="red_box_free")
    red.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[scene.red_half] * 3,
        rgba=[0.85, 0.15, 0.15, 1.0],
        mass=0.3,
        friction=[0.4, 0.005, 0.0001],
        **_COLLIDE,
    )
    green = spec.worldbody.add_body(name="green_box", pos=parameters["green_box"][:3], mocap=True)
    green.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[scene.green_half] * 3,
        rgba=[0.15, 0.7, 0.2, 1.0],
        **_COLLIDE,
    )
    obstacle = spec.worldbody.add_body(name="obstacle", pos=parameters["obstacle"][:3], mocap=True)
    obstacle.add_geom(
        name="obstacle",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[max(float(parameters["obstacle"][3]), 0.005), 0, 0],
        rgba=[0.2, 0.3, 0.9, 0.6],
        contype=0,
        conaffinity=0,
    )
    model = spec.compile()
    return model


def yaw_quaternion(yaw: float) -> np.ndarray:
    """MuJoCo quaternion (w, x, y, z) of a rotation about z."""
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def quaternion_yaw(quaternion: np.ndarray) -> float:
    """Yaw [rad] of a MuJoCo quaternion (w, x, y, z)."""
    w, x, y, z = quaternion
    return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
