"""The hector quadrotor in MuJoCo: rotor actuators, gates, and a geometric controller.

The vehicle is example-robot-data's ``quadrotor_base`` URDF (mass and inertia) on a free
joint, with four rotor thrust actuators at :data:`ARM` on the body x and y axes, each a
force along the body z axis with a reaction torque about it. A geometric tracking
controller on SE(3) (Lee, Leok, McClamroch 2010) turns a position reference (position,
velocity, acceleration) into thrust and attitude, then rotor forces.

Contacts: the vehicle's geoms collide with the floor and the gate bars (MuJoCo's
contact model, the robot's contact bits :data:`ROBOT_COLLIDE`); a flight that touches a
bar is an unintended contact, counted by the world's contact monitor.
"""

from __future__ import annotations

import mujoco
import numpy as np

from secmpc_casadi.problems.quadrotor_gates import gate_bars
from secmpc_casadi.sims.mujoco_scene import (
    COLLIDE,
    ROBOT_COLLIDE,
    TIMESTEP_S,
    urdf_for_mujoco,
    yaw_quaternion,
)

GRAVITY = 9.81
ARM = 0.22  # rotor distance from the centre [m]
TORQUE_PER_THRUST = 0.016  # rotor reaction torque per newton of thrust [m]


def quadrotor_model(scene, gates: np.ndarray) -> mujoco.MjModel:
    """The quadrotor with its rotors (see the module docstring) and the gates as mocap
    frames of capsule bars (so the experimenter can displace them)."""
    spec = mujoco.MjSpec.from_string(urdf_for_mujoco("quadrotor_base"))
    spec.option.timestep = TIMESTEP_S
    body = spec.body("base_link")
    body.add_freejoint(name="base_free")
    for geom in spec.geoms:
        geom.contype, geom.conaffinity = ROBOT_COLLIDE["contype"], ROBOT_COLLIDE["conaffinity"]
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
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[4, 4, 0.1],
        rgba=[0.5, 0.55, 0.5, 1.0],
        **COLLIDE,
    )
    for k, gate in enumerate(np.asarray(gates)):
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
                **COLLIDE,
            )
    world.add_light(name="key", pos=[0, 0, 5], dir=[0, 0, -1])
    world.add_camera(name="front", pos=[0.0, -4.5, 3.5], xyaxes=[1, 0, 0, 0, 0.6, 0.8])
    return spec.compile()


class GeometricController:
    """Rotor forces that track a position reference (see the module docstring).

    Attributes:
        POSITION_GAIN, VELOCITY_GAIN: the position loop's gains [1/s², 1/s] (ω_n =
            √POSITION_GAIN, damping VELOCITY_GAIN / (2 ω_n)).
        MIN_LIFT, MAX_TILT: the envelope of the desired force (fraction of the weight
            upwards, largest angle from the vertical [rad]).
    """

    # ω_n ≈ 3.5 rad/s, damping ≈ 0.87: with 6 and 4 (ω_n ≈ 2.4) the displaced gate was
    # missed in 3 of 20 flights (seeds 10–29), with these in 2.
    POSITION_GAIN = 12.0
    VELOCITY_GAIN = 6.0
    #: the thrust envelope: a quarter of the weight upwards at least, 60° of tilt at most
    MIN_LIFT = 0.25
    MAX_TILT = np.radians(60.0)

    def __init__(self, model: mujoco.MjModel) -> None:
        self.mass = float(model.body("base_link").mass[0])
        self.inertia = np.array(model.body("base_link").inertia)  # principal, body axes
        # rotors at (±ARM, 0), (0, ±ARM): [thrust, Mx, My, Mz] = mix @ f
        self.mix = np.array(
            [
                [1, 1, 1, 1],
                [0, ARM, 0, -ARM],
                [-ARM, 0, ARM, 0],
                [TORQUE_PER_THRUST, -TORQUE_PER_THRUST, TORQUE_PER_THRUST, -TORQUE_PER_THRUST],
            ]
        )

    def _within_envelope(self, force: np.ndarray) -> np.ndarray:
        """The desired force kept where a vehicle can go: at least
        :attr:`MIN_LIFT` of its weight upwards, and at most :attr:`MAX_TILT` from the
        vertical. Without it, a reference accelerating downwards faster than gravity
        asks for a downward force, and the attitude loop turns the vehicle upside down
        to give it (as flight stacks do, the thrust direction is limited instead)."""
        weight = self.mass * GRAVITY
        vertical = max(float(force[2]), self.MIN_LIFT * weight)
        horizontal = np.asarray(force[:2], dtype=float)
        limit = vertical * np.tan(self.MAX_TILT)
        size = float(np.linalg.norm(horizontal))
        if size > limit:
            horizontal = horizontal * (limit / size)
        return np.array([horizontal[0], horizontal[1], vertical])

    def rotor_forces(self, data: mujoco.MjData, p_ref, v_ref, a_ref) -> np.ndarray:
        """Position loop → desired attitude → moments → rotor forces (clipped ≥ 0)."""
        position, velocity = data.qpos[:3], data.qvel[:3]
        rotation = np.empty(9)
        mujoco.mju_quat2Mat(rotation, data.qpos[3:7])
        rotation = rotation.reshape(3, 3)
        omega = data.qvel[3:6]  # body-frame angular velocity of the free joint
        force = self.mass * (
            a_ref
            + [0, 0, GRAVITY]
            + self.POSITION_GAIN * (p_ref - position)
            + self.VELOCITY_GAIN * (v_ref - velocity)
        )
        force = self._within_envelope(force)
        b3 = force / max(np.linalg.norm(force), 1e-6)
        heading = np.array([1.0, 0.0, 0.0])
        b2 = np.cross(b3, heading)
        b2 /= np.linalg.norm(b2)
        desired = np.column_stack([np.cross(b2, b3), b2, b3])
        error = desired.T @ rotation - rotation.T @ desired
        e_rotation = 0.5 * np.array([error[2, 1], error[0, 2], error[1, 0]])
        # Attitude loop at ω_n = 20 rad/s, critically damped; position loop slower.
        moments = (
            -400.0 * self.inertia * e_rotation
            - 40.0 * self.inertia * omega
            + np.cross(omega, self.inertia * omega)
        )
        thrust = float(force @ rotation[:, 2])
        rotors = np.linalg.solve(self.mix, np.array([thrust, *moments]))
        return np.clip(rotors, 0.0, 4 * self.mass * GRAVITY / 4 * 2.5)
