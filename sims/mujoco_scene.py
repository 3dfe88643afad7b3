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
#: Contact bits of the scene's objects (table, boxes, obstacles, gates): they collide with
#: each other and with the robot. A pair collides when
#: ``contype₁ & conaffinity₂ or contype₂ & conaffinity₁`` (MuJoCo's rule).
COLLIDE = {"contype": 1, "conaffinity": 1}
#: Contact bits of a robot's geoms (links, fingers, a held stick, a vehicle): they collide
#: with the scene's objects but never with each other (2 & 1 = 0), as a real robot's
#: links only touch through their joints.
ROBOT_COLLIDE = {"contype": 2, "conaffinity": 1}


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
    """A free red cube and a mocap green cube (``scene.red_half``, ``scene.green_half``)
    at the poses (x, y, z, yaw) of ``parameters``."""
    red = spec.worldbody.add_body(
        name="red_box",
        pos=parameters["red_box"][:3],
        quat=yaw_quaternion(float(parameters["red_box"][3])),
    )
    red.add_freejoint(name="red_box_free")
    red.add_geom(
        name="red_box",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[scene.red_half] * 3,
        rgba=[0.85, 0.15, 0.15, 1.0],
        mass=red_mass,
        friction=[red_friction, 0.005, 0.0001],
        **COLLIDE,
    )
    green = spec.worldbody.add_body(
        name="green_box",
        pos=parameters["green_box"][:3],
        quat=yaw_quaternion(float(parameters["green_box"][3])),
        mocap=True,
    )
    green.add_geom(
        name="green_box",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[scene.green_half] * 3,
        rgba=[0.15, 0.7, 0.2, 1.0],
        **COLLIDE,
    )


def add_obstacle_sphere(spec: mujoco.MjSpec, sphere) -> None:
    """The experimenter's obstacle sphere ``(x, y, z, radius)``, a colliding mocap body
    named ``obstacle`` (:class:`ObstaclePoses` moves and resizes it)."""
    sphere = np.asarray(sphere, dtype=float)
    body = spec.worldbody.add_body(name="obstacle", pos=sphere[:3], mocap=True)
    body.add_geom(
        name="obstacle",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[max(float(sphere[3]), MIN_OBSTACLE_SIZE), 0, 0],
        rgba=[0.2, 0.3, 0.9, 0.6],
        **COLLIDE,
    )


def add_obstacle_stick(spec: mujoco.MjSpec, stick) -> None:
    """The experimenter's obstacle stick ``(a, b, radius)``, a colliding mocap capsule
    named ``obstacle_stick`` (:class:`ObstaclePoses` moves and resizes it)."""
    centre, rotation, half, radius = _capsule_pose(stick)
    quaternion = np.empty(4)
    mujoco.mju_mat2Quat(quaternion, rotation.ravel())
    body = spec.worldbody.add_body(name="obstacle_stick", pos=centre, quat=quaternion, mocap=True)
    body.add_geom(
        name="obstacle_stick",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        size=[radius, half, 0],
        rgba=[0.55, 0.35, 0.15, 1.0],
        **COLLIDE,
    )


MIN_OBSTACLE_SIZE = 0.005  # smallest radius or half length of an obstacle geom [m]


def _capsule_pose(stick) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Centre, rotation (local z along b − a), half length and radius of ``(a, b, r)``."""
    stick = np.asarray(stick, dtype=float)
    a, b, radius = stick[:3], stick[3:6], max(float(stick[6]), MIN_OBSTACLE_SIZE)
    axis = b - a
    half = max(0.5 * float(np.linalg.norm(axis)), MIN_OBSTACLE_SIZE)
    z = axis / np.linalg.norm(axis) if np.linalg.norm(axis) > 1e-9 else np.array([0, 0, 1.0])
    helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return 0.5 * (a + b), np.column_stack([x, np.cross(z, x), z]), half, radius


class ObstaclePoses:
    """The obstacle sphere (``obstacle``) and stick (``obstacle_stick``) of a scene as
    task parameters, readable and assignable (moving the mocap body, resizing the geom
    and its bounding volumes, so collisions stay exact); call :meth:`bind_obstacles`."""

    def bind_obstacles(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self._obstacle_model, self._obstacle_data = model, data

    def _handles(self, name: str) -> tuple[int, int]:
        model = self._obstacle_model
        return model.body(name).mocapid[0], model.geom(name).id

    def _resize(self, geom: int, size: list[float], rbound: float, half_box: list[float]):
        model = self._obstacle_model
        model.geom_size[geom][: len(size)] = size
        model.geom_rbound[geom] = rbound
        model.geom_aabb[geom] = [0.0, 0.0, 0.0, *half_box]

    @property
    def obstacle(self) -> np.ndarray:
        mocap, geom = self._handles("obstacle")
        radius = self._obstacle_model.geom_size[geom][0]
        return np.array([*self._obstacle_data.mocap_pos[mocap], radius])

    @obstacle.setter
    def obstacle(self, sphere) -> None:
        mocap, geom = self._handles("obstacle")
        sphere = np.asarray(sphere, dtype=float)
        radius = max(float(sphere[3]), MIN_OBSTACLE_SIZE)
        self._obstacle_data.mocap_pos[mocap] = sphere[:3]
        self._resize(geom, [radius], radius, [radius] * 3)

    @property
    def obstacle_stick(self) -> np.ndarray:
        mocap, geom = self._handles("obstacle_stick")
        data = self._obstacle_data
        rotation = np.empty(9)
        mujoco.mju_quat2Mat(rotation, data.mocap_quat[mocap])
        radius, half = self._obstacle_model.geom_size[geom][:2]
        axis = half * rotation.reshape(3, 3)[:, 2]
        centre = data.mocap_pos[mocap]
        return np.array([*(centre - axis), *(centre + axis), radius])

    @obstacle_stick.setter
    def obstacle_stick(self, stick) -> None:
        mocap, geom = self._handles("obstacle_stick")
        centre, rotation, half, radius = _capsule_pose(stick)
        quaternion = np.empty(4)
        mujoco.mju_mat2Quat(quaternion, rotation.ravel())
        self._obstacle_data.mocap_pos[mocap] = centre
        self._obstacle_data.mocap_quat[mocap] = quaternion
        self._resize(geom, [radius, half], half + radius, [radius, radius, half + radius])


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
