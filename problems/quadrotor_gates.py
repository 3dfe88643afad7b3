"""Quadrotor through gates (paper, "Quadrotor through Gates"), flown indefinitely.

Planning model: the hector quadrotor of example-robot-data with a position-only base
(``root_joint="translation"``, q = position of ``base_link``); attitude and thrust are
the low-level geometric controller's business. Gates are parameters ``(x, y, z, yaw)``
of square frames, opening normal along the yaw direction, given in the order in which
they come next (the scenario rolls them after each passage; the timing MPC runs in
never-done mode).

Phase k: pass gate k, i.e. be in its plane, :math:`n^\\top (p - c) = 0`, within the
opening shrunk by the vehicle's radius. In every phase the short path keeps the vehicle's
sphere clear of every gate's four bars (capsules).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from secmpc_casadi.constraints import Scope, equality, inequality
from secmpc_casadi.features import distances, frames, geometry
from secmpc_casadi.kinematics import Kinematics
from secmpc_casadi.problem import Parameter, Phase, SequenceProblem
from secmpc_casadi.robots import example_robot_urdf

BODY = "base_link"
NUM_GATES = 3


@dataclass(frozen=True)
class GatesScene:
    """Geometry [m]: gate opening half width, bar radius, vehicle radius, layout."""

    opening_half: float = 0.5
    bar_radius: float = 0.03
    vehicle_radius: float = 0.25
    layout_radius: float = 1.5
    height: float = 1.2
    clearance: float = 0.02

    @property
    def pass_half(self) -> float:
        """Half size of the region the centre must pass through."""
        return self.opening_half - self.bar_radius - self.vehicle_radius - self.clearance


def quadrotor_kinematics() -> Kinematics:
    return Kinematics.from_urdf(example_robot_urdf("quadrotor_base"), root_joint="translation")


def gate_bars(gate, scene: GatesScene) -> list[tuple]:
    """The four bars of a gate as segment end points (CasADi or numpy)."""
    centre = gate[:3]
    rotation = geometry.yaw_rotation(gate[3])
    lateral, vertical = rotation[:, 1], ca.DM([0, 0, 1.0])
    h = scene.opening_half
    corners = [
        centre + h * (a * lateral + b * vertical) for a, b in ((1, 1), (-1, 1), (-1, -1), (1, -1))
    ]
    return [(corners[i], corners[(i + 1) % 4]) for i in range(4)]


def _in_gate(k: int, scene: GatesScene):
    def rows(s) -> ca.SX:
        gate = s.param("gates")[4 * (k - 1) : 4 * k]
        rotation = geometry.yaw_rotation(gate[3])
        offset = frames.position(s, BODY) - gate[:3]
        local = rotation.T @ offset
        return local[0], ca.vertcat(
            local[1] - scene.pass_half,
            -local[1] - scene.pass_half,
            local[2] - scene.pass_half,
            -local[2] - scene.pass_half,
        )

    return (
        equality(f"in_plane_of_gate_{k}", lambda s: rows(s)[0]),
        inequality(f"inside_opening_{k}", lambda s: rows(s)[1]),
    )


def _clear_of_gates(scene: GatesScene, num_gates: int):
    def rows(s) -> ca.SX:
        position = frames.position(s, BODY)
        values = []
        for k in range(num_gates):
            gate = s.param("gates")[4 * k : 4 * (k + 1)]
            for a, b in gate_bars(gate, scene):
                distance = distances.sphere_capsule(
                    position, scene.vehicle_radius, a, b, scene.bar_radius
                )
                values.append(scene.clearance - distance)
        return ca.vertcat(*values)

    return inequality("clear_of_gates", rows, scope=Scope.SHORT_PATH)


def build(scene: GatesScene = GatesScene(), num_gates: int = NUM_GATES) -> SequenceProblem:
    """``num_gates`` phases, one per gate, in the order they come next."""
    kinematics = quadrotor_kinematics()
    phases = tuple(Phase(f"gate_{k}", _in_gate(k, scene)) for k in range(1, num_gates + 1))
    return SequenceProblem(
        "quadrotor_gates",
        kinematics,
        phases,
        parameters=(Parameter("gates", 4 * num_gates, "gate centres x, y, z [m], yaw [rad]"),),
        home=np.array([0.0, 0.0, scene.height]),
        running=(_clear_of_gates(scene, num_gates),),
    )


def gate_layout(scene: GatesScene = GatesScene(), num_gates: int = NUM_GATES) -> np.ndarray:
    """Gates evenly on a circle, each facing along the circle (counter-clockwise)."""
    gates = []
    for k in range(num_gates):
        angle = 2 * math.pi * k / num_gates
        position = scene.layout_radius * np.array([math.cos(angle), math.sin(angle)])
        gates.append([*position, scene.height, angle + math.pi / 2])
    return np.array(gates)


INITIAL_CONFIGURATION = np.array([0.0, -1.5, 1.2])


def sample_parameters(rng: np.random.Generator, scene: GatesScene = GatesScene()) -> dict:
    """The circle layout with each gate displaced by up to 10 cm and 0.1 rad."""
    gates = gate_layout(scene)
    gates[:, :2] += rng.uniform(-0.1, 0.1, (len(gates), 2))
    gates[:, 3] += rng.uniform(-0.1, 0.1, len(gates))
    return {"gates": gates.ravel()}
