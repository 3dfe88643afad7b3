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
    return urdf_for_mujoco("panda")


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
        **_COLLIDE,
    )
    green = spec.worldbody.add_body(name="green_box", pos=parameters["green_box"][:3], mocap=True)
    green.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[scene.green_half] * 3,
        rgba=[0.15, 0.7, 0.2, 1.0],
        **_COLLIDE,
    )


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

    def control(self, data: mujoco.MjData, path, t: float, finger_opening: float) -> None:
        """Set the motor torques that track ``path`` at time ``t`` and hold the fingers."""
        q, v = data.qpos[self.arm_q], data.qvel[self.arm_v]
        torque = self.STIFFNESS * (path.position(t) - q) + self.DAMPING * (path.velocity(t) - v)
        data.ctrl[self.arm_motor] = torque + data.qfrc_bias[self.arm_v]
        error = finger_opening - data.qpos[self.finger_q]
        data.ctrl[self.finger_motor] = (
            200.0 * error - 10.0 * data.qvel[self.finger_v] + data.qfrc_bias[self.finger_v]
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
    model = spec.compile()
    return model


def yaw_quaternion(yaw: float) -> np.ndarray:
    """MuJoCo quaternion (w, x, y, z) of a rotation about z."""
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def quaternion_yaw(quaternion: np.ndarray) -> float:
    """Yaw [rad] of a MuJoCo quaternion (w, x, y, z)."""
    w, x, y, z = quaternion
    return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def quadrotor_model(scene, gates: np.ndarray) -> mujoco.MjModel:
    """The hector quadrotor (URDF mass and inertia) on a free joint with four rotor
    actuators at ``sims.quadrotor_run.ARM`` on the body x and y axes (force along body z,
    reaction torque about it), and the gates as static capsule frames."""
    from problems.quadrotor_gates import gate_bars
    from sims.quadrotor_run import ARM, TORQUE_PER_THRUST

    spec = mujoco.MjSpec.from_string(urdf_for_mujoco("quadrotor_base"))
    spec.option.timestep = TIMESTEP_S
    body = spec.body("base_link")
    body.add_freejoint(name="base_free")
    for geom in spec.geoms:
        geom.contype, geom.conaffinity = 0, 0
        geom.rgba = [0.2, 0.2, 0.25, 1.0]
    signs = (1.0, -1.0, 1.0, -1.0)  # spin directions: alternate reaction torques
    for index, (x, y) in enumerate(((ARM, 0.0), (0.0, ARM), (-ARM, 0.0), (0.0, -ARM))):
        body.add_site(name=f"rotor{index}", pos=[x, y, 0.02], size=[0.06, 0, 0])
        actuator = spec.add_actuator(name=f"rotor{index}", target=f"rotor{index}")
        actuator.trntype = mujoco.mjtTrn.mjTRN_SITE
        actuator.gear = [0, 0, 1, 0, 0, signs[index] * TORQUE_PER_THRUST]
        actuator.ctrllimited = False
    world = spec.worldbody
    world.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[4, 4, 0.1], rgba=[0.5, 0.55, 0.5, 1.0]
    )
    for k, gate in enumerate(np.asarray(gates)):
        # A mocap body per gate, so the experimenter can displace it during the flight.
        frame = world.add_body(
            name=f"gate{k}", pos=gate[:3], quat=yaw_quaternion(gate[3]), mocap=True
        )
        for i, (a, b) in enumerate(gate_bars(np.zeros(4), scene)):
            frame.add_geom(
                name=f"gate{k}_bar{i}",
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                fromto=[*np.asarray(a, dtype=float).ravel(), *np.asarray(b, dtype=float).ravel()],
                size=[scene.bar_radius, 0, 0],
                rgba=[0.9, 0.5, 0.1, 1.0],
                contype=0,
                conaffinity=0,
            )
    world.add_light(name="key", pos=[0, 0, 5], dir=[0, 0, -1])
    world.add_camera(name="front", pos=[0.0, -4.5, 3.5], xyaxes=[1, 0, 0, 0, 0.6, 0.8])
    return spec.compile()


class RendersFront:
    """``render()`` of a world with ``model`` and ``data``: the ``front`` camera's RGB
    frame, the renderer made on first use."""

    _front_camera = None

    def render(self) -> np.ndarray:
        if self._front_camera is None:
            self._front_camera = OffscreenCamera(self.model)
        return self._front_camera.render(self.data)


class OffscreenCamera:
    """Renders RGB frames of a model's camera (``MUJOCO_GL=egl`` on headless machines)."""

    def __init__(self, model: mujoco.MjModel, camera: str = "front", width=640, height=480):
        self.camera = camera
        self._renderer = mujoco.Renderer(model, height, width)

    def render(self, data: mujoco.MjData) -> np.ndarray:
        self._renderer.update_scene(data, camera=self.camera)
        return self._renderer.render().copy()


def pick_place_view_model(scene, parameters: dict) -> mujoco.MjModel:
    """A view of the kinematic pick-and-place run (no physics is stepped): the Panda,
    the table, and both boxes as mocap bodies placed from the run's state."""
    spec = panda_spec()
    _add_stage(spec)
    for name, half, rgba in (
        ("red_box", scene.red_half, [0.85, 0.15, 0.15, 1.0]),
        ("green_box", scene.green_half, [0.15, 0.7, 0.2, 1.0]),
    ):
        body = spec.worldbody.add_body(name=name, pos=parameters[name][:3], mocap=True)
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[half] * 3, rgba=rgba)
    return spec.compile()


def save_video(frames: list, path, frame_s: float):
    """Write RGB frames as a GIF (Pillow) or MP4 (needs imageio with ffmpeg)."""
    from pathlib import Path

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not frames:
        raise RuntimeError("no frames were rendered")
    if path.suffix.lower() == ".gif":
        from PIL import Image

        images = [Image.fromarray(frame) for frame in frames]
        images[0].save(
            path, save_all=True, append_images=images[1:], duration=int(1000 * frame_s), loop=0
        )
        return path
    try:
        import imageio.v3 as iio
    except ImportError:
        raise RuntimeError(
            f"writing {path.suffix} needs imageio with ffmpeg "
            "(pip install imageio imageio-ffmpeg); or use a .gif path"
        ) from None
    iio.imwrite(path, np.stack(frames), fps=round(1 / frame_s))
    return path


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
