"""Building blocks of the MuJoCo scenes: URDFs for MjSpec, the table, boxes, poses.

An example-robot-data URDF is loaded with ``mujoco.MjSpec``: its ``<visual>`` elements
are removed (MuJoCo does not read their DAE meshes), ``package://`` URIs are resolved to
absolute paths, and static bodies are kept (``fusestatic="false"``), so every Pinocchio
frame of a link (``panda_hand``, ``panda_hand_tcp``) is also a MuJoCo body and both see
the same kinematics (tested against Pinocchio). The robot-specific parts live in
:mod:`.panda` and :mod:`.quadrotor_scene`.
"""

from __future__ import annotations

import re

import mujoco
import numpy as np

from secmpc_casadi.robots import example_robot_urdf, resolve_package_uri

TIMESTEP_S = 0.002
COLLIDE = {"contype": 1, "conaffinity": 1}


def urdf_for_mujoco(robot: str) -> str:
    """An example-robot-data URDF, ready for ``MjSpec.from_string`` (see the module)."""
    text = example_robot_urdf(robot).read_text()
    text = re.sub(r"<visual>.*?</visual>", "", text, flags=re.S)
    text = re.sub(
        r'filename="(package://[^"]+)"',
        lambda match: f'filename="{resolve_package_uri(match.group(1))}"',
        text,
    )
    compiler = '<mujoco><compiler fusestatic="false" discardvisual="false"/></mujoco>'
    return re.sub(r"(<robot[^>]*>)", lambda match: match.group(1) + compiler, text, count=1)


def add_stage(spec: mujoco.MjSpec) -> None:
    """Table top at z = 0 under the robot base, a camera and lights."""
    world = spec.worldbody
    world.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.6, 0.7, 0.02],
        pos=[0.45, 0.0, -0.02],
        rgba=[0.55, 0.45, 0.35, 1.0],
        friction=[0.5, 0.005, 0.0001],
        **COLLIDE,
    )
    world.add_light(name="key", pos=[0.5, -0.6, 1.8], dir=[0.0, 0.3, -1.0])
    world.add_light(name="fill", pos=[-0.5, 0.8, 1.5], dir=[0.4, -0.4, -1.0])
    world.add_camera(
        name="front", pos=[1.55, -0.75, 0.85], xyaxes=[0.45, 0.89, 0, -0.3, 0.15, 0.94]
    )


def add_boxes(spec: mujoco.MjSpec, scene, parameters: dict, red_mass: float, red_friction: float):
    """A free red cube and a mocap green cube (``scene.red_half``, ``scene.green_half``)."""
    red = spec.worldbody.add_body(name="red_box", pos=parameters["red_box"][:3])
    red.add_freejoint(name="red_box_free")
    red.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[scene.red_half] * 3,
        rgba=[0.85, 0.15, 0.15, 1.0],
        mass=red_mass,
        friction=[red_friction, 0.005, 0.0001],
        **COLLIDE,
    )
    green = spec.worldbody.add_body(name="green_box", pos=parameters["green_box"][:3], mocap=True)
    green.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[scene.green_half] * 3,
        rgba=[0.15, 0.7, 0.2, 1.0],
        **COLLIDE,
    )


def yaw_quaternion(yaw: float) -> np.ndarray:
    """MuJoCo quaternion (w, x, y, z) of a rotation about z."""
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def quaternion_yaw(quaternion: np.ndarray) -> float:
    """Yaw [rad] of a MuJoCo quaternion (w, x, y, z)."""
    w, x, y, z = quaternion
    return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


class BoxPoses:
    """The red box (free joint ``red_box_free``) and green box (mocap ``green_box``) of a
    scene as (x, y, z, yaw) poses, readable and assignable; call :meth:`bind_boxes`."""

    def bind_boxes(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        joint = model.joint("red_box_free")
        self._box_data = data
        self._red_q, self._red_v = joint.qposadr[0], joint.dofadr[0]
        self._green_mocap = model.body("green_box").mocapid[0]

    @property
    def red(self) -> np.ndarray:
        qpos = self._box_data.qpos[self._red_q : self._red_q + 7]
        return np.array([*qpos[:3], quaternion_yaw(qpos[3:7])])

    @red.setter
    def red(self, pose) -> None:
        pose = np.asarray(pose, dtype=float)
        data = self._box_data
        data.qpos[self._red_q : self._red_q + 3] = pose[:3]
        data.qpos[self._red_q + 3 : self._red_q + 7] = yaw_quaternion(pose[3])
        data.qvel[self._red_v : self._red_v + 6] = 0.0

    @property
    def green(self) -> np.ndarray:
        quaternion = self._box_data.mocap_quat[self._green_mocap]
        return np.array([*self._box_data.mocap_pos[self._green_mocap], quaternion_yaw(quaternion)])

    @green.setter
    def green(self, pose) -> None:
        pose = np.asarray(pose, dtype=float)
        self._box_data.mocap_pos[self._green_mocap] = pose[:3]
        self._box_data.mocap_quat[self._green_mocap] = yaw_quaternion(pose[3])
