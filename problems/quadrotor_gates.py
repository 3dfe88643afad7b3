"""Quadrotor through gates (paper, "Quadrotor through Gates"), flown indefinitely.

Planning model: the hector quadrotor of example-robot-data with a position-only base
(``root_joint="translation"``, q = position of ``base_link``); attitude and thrust are
the low-level geometric controller's business. Gates are parameters ``(x, y, z, yaw)``
of square frames, opening normal along the yaw direction, given in the order in which
they come next (the scenario rolls them after each passage; the timing MPC runs in
never-done mode).

Every gate is passed in two phases: an approach waypoint ``approach_distance`` in front
of the gate on its axis, then the gate itself. Each phase is the same constraint on its
own *frame*, a gate with an offset along its normal :math:`n`: be in the frame's plane,
:math:`n^\\top (p - c) = o`, within the opening shrunk by the vehicle's radius. The
uniform phases let the never-done sequence roll by one waypoint after each passage;
:func:`frames` turns the measured gates into the per-phase frames. Without the approach
waypoint the spline may cross a displaced or turned gate's plane at a shallow angle,
through its bars, and the short path cannot bend around them in time. In every phase
the short path keeps the vehicle's sphere clear of every gate's four bars (capsules)
and above the floor.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import casadi as ca
import numpy as np

import secmpc_casadi as sm

BODY = "base_link"
NUM_GATES = 3
FRAME_SIZE = 5  # x, y, z, yaw, offset


@dataclass(frozen=True)
class GatesScene:
    """Geometry [m]: gate opening half width, bar radius, vehicle radius, layout.

    ``vehicle_radius`` bounds the hector quadrotor's collision mesh (the URDF's STL
    reaches 0.396 m from the centre in its plane, at the rotor guards; 0.18 m below and
    0.04 m above it), and the opening (1.4 m square) leaves its centre a 0.5 m square to
    pass through.

    Attributes:
        approach_distance: how far in front of a gate its approach waypoint lies.
        floor_clearance: lowest height of the vehicle's centre in the short path.
        crossing_margin: a frame counts as passed once the vehicle is this far past its
            plane minus the controller's waypoint tolerance θ̂ (equal to θ̂: once across).
    """

    opening_half: float = 0.7
    bar_radius: float = 0.03
    vehicle_radius: float = 0.4
    layout_radius: float = 1.5
    height: float = 1.2
    clearance: float = 0.06
    approach_distance: float = 0.4
    floor_clearance: float = 0.3
    crossing_margin: float = 0.05

    @property
    def pass_half(self) -> float:
        """Half size of the region the centre must pass through."""
        return self.opening_half - self.bar_radius - self.vehicle_radius - self.clearance

    @property
    def phases_per_gate(self) -> int:
        """2 with an approach waypoint before each gate, else 1."""
        return 2 if self.approach_distance > 0 else 1


def quadrotor_kinematics() -> sm.Kinematics:
    return sm.Kinematics.from_urdf(
        sm.example_robot_urdf("quadrotor_base"), root_joint="translation"
    )


def gate_bars(gate, scene: GatesScene) -> list[tuple]:
    """The four bars of a gate as segment end points (CasADi or numpy)."""
    centre = gate[:3]
    rotation = sm.geometry.yaw_rotation(gate[3])
    lateral, vertical = rotation[:, 1], ca.DM([0, 0, 1.0])
    h = scene.opening_half
    corners = [
        centre + h * (a * lateral + b * vertical) for a, b in ((1, 1), (-1, 1), (-1, -1), (1, -1))
    ]
    return [(corners[i], corners[(i + 1) % 4]) for i in range(4)]


def gate_frames(gates: np.ndarray, scene: GatesScene = GatesScene()) -> np.ndarray:
    """The per-phase frames of gates (G, 4): for each gate its approach frame (offset
    −``approach_distance``, when positive) then the gate (offset 0), shape
    (``phases_per_gate`` G, 5)."""
    gates = np.asarray(gates, dtype=float).reshape(-1, 4)
    offsets = [-scene.approach_distance, 0.0] if scene.phases_per_gate == 2 else [0.0]
    return np.array([[*gate, offset] for gate in gates for offset in offsets])


def controller_parameters(
    measured: Mapping[str, np.ndarray], scene: GatesScene = GatesScene()
) -> dict:
    """The task's parameters from what the world measures (the gate poses). Gates that
    are missing, or not numbers in rows of four, are passed on as measured and without
    frames: the controller's measurement check rejects them (or raises, by its policy)."""
    if "gates" not in measured or measured["gates"] is None:
        return {}
    try:
        gates = np.asarray(measured["gates"], dtype=float)
    except (TypeError, ValueError):
        return {"gates": measured["gates"]}
    if gates.size % 4:
        return {"gates": measured["gates"]}
    return {"gates": gates.ravel(), "frames": gate_frames(gates, scene).ravel()}


class GateTracker:
    r"""Gate poses as a tracker of static objects reports them: the mean of the
    measurements since the gate last moved.

    A measurement within ``band`` of the current estimate (position [m], and 10 × band
    for the yaw [rad], per coordinate) is averaged in, with weight
    :math:`\max(1/n, 1/\text{window})` after n samples; one beyond the band moves the
    estimate there at once (the experimenter displaced the gate). Without noise the
    estimate is the measurement. With motion-capture noise (σ = 2 mm, 0.02 rad) fed
    straight to the controller, the waypoints jittered every cycle, the replanned spline
    and the short path with them, and the vehicle touched bars in 7 of 10 flights.

    Measurements that are not rows of four finite numbers pass through unchanged (the
    controller's measurement check deals with them) and reset the tracker.
    """

    def __init__(self, scene: GatesScene = GatesScene(), band: float = 0.01, window: int = 30):
        self.scene = scene
        self.band = np.array([band, band, band, 10.0 * band])
        self.window = window
        self.reset()

    def reset(self) -> None:
        """Forget every estimate."""
        self._estimate: np.ndarray | None = None
        self._count: np.ndarray | None = None

    def __call__(self, measured: Mapping[str, np.ndarray]) -> dict:
        """The task's parameters (:func:`controller_parameters`) of the tracked gates."""
        try:
            gates = np.asarray(measured.get("gates"), dtype=float).reshape(-1, 4)
        except (TypeError, ValueError, AttributeError):
            self.reset()
            return controller_parameters(measured, self.scene)
        if not np.all(np.isfinite(gates)) or gates.size == 0:
            self.reset()
            return controller_parameters(measured, self.scene)
        if self._estimate is None or self._estimate.shape != gates.shape:
            self._estimate, self._count = gates.copy(), np.ones(len(gates))
        else:
            moved = np.any(np.abs(gates - self._estimate) > self.band, axis=1)
            self._count = np.where(moved, 1.0, self._count + 1.0)
            weight = np.maximum(1.0 / self._count, 1.0 / self.window)[:, None]
            averaged = self._estimate + weight * (gates - self._estimate)
            self._estimate = np.where(moved[:, None], gates, averaged)
        return controller_parameters({"gates": self._estimate.ravel()}, self.scene)


def _in_frame(k: int, scene: GatesScene):
    def rows(s) -> ca.SX:
        frame = s.param("frames")[FRAME_SIZE * (k - 1) : FRAME_SIZE * k]
        rotation = sm.geometry.yaw_rotation(frame[3])
        local = rotation.T @ (sm.frames.position(s, BODY) - frame[:3])
        return local[0] - frame[4], ca.vertcat(
            local[1] - scene.pass_half,
            -local[1] - scene.pass_half,
            local[2] - scene.pass_half,
            -local[2] - scene.pass_half,
        )

    return (
        # The waypoint lies in the frame's plane (solved for); what is checked is that the
        # vehicle got through it: past the plane (within the check's tolerance θ̂ of
        # ``crossing_margin`` past it, i.e. across it when θ̂ = crossing_margin) and
        # inside the opening. "Near the plane" would let a vehicle that turns away
        # before crossing count as through.
        sm.equality("in_plane_of_frame", lambda s: rows(s)[0], scope=sm.Scope.WAYPOINTS),
        sm.inequality(
            "through_plane_of_frame",
            lambda s: scene.crossing_margin - rows(s)[0],
            scope=sm.Scope.MONITOR,
        ),
        sm.inequality("inside_opening", lambda s: rows(s)[1]),
    )


def _clear_of_gates(scene: GatesScene, num_gates: int):
    def rows(s) -> ca.SX:
        position = sm.frames.position(s, BODY)
        values = [ca.DM(scene.floor_clearance) - position[2]]
        for k in range(num_gates):
            gate = s.param("gates")[4 * k : 4 * (k + 1)]
            for a, b in gate_bars(gate, scene):
                distance = sm.distances.sphere_capsule(
                    position, scene.vehicle_radius, a, b, scene.bar_radius
                )
                values.append(scene.clearance - distance)
        return ca.vertcat(*values)

    return sm.inequality("clear_of_gates_and_floor", rows, scope=sm.Scope.SHORT_PATH)


def build(scene: GatesScene = GatesScene(), num_gates: int = NUM_GATES) -> sm.SequenceProblem:
    """``phases_per_gate × num_gates`` phases, one per frame, in the order they come."""
    kinematics = quadrotor_kinematics()
    per_gate = scene.phases_per_gate
    count = per_gate * num_gates
    names = ("approach", "gate") if per_gate == 2 else ("gate",)
    phases = tuple(
        sm.Phase(f"{names[(k - 1) % per_gate]}_{(k - 1) // per_gate + 1}", _in_frame(k, scene))
        for k in range(1, count + 1)
    )
    return sm.SequenceProblem(
        "quadrotor_gates",
        kinematics,
        phases,
        parameters=(
            sm.Parameter("gates", 4 * num_gates, "gate centres x, y, z [m], yaw [rad]"),
            sm.Parameter(
                "frames",
                FRAME_SIZE * count,
                "per phase: frame centre x, y, z [m], yaw [rad], offset along the normal [m]",
            ),
        ),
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
    """The circle layout with each gate displaced by up to 10 cm and 0.1 rad, and the
    frames of the phases (:func:`controller_parameters`)."""
    gates = gate_layout(scene)
    gates[:, :2] += rng.uniform(-0.1, 0.1, (len(gates), 2))
    gates[:, 3] += rng.uniform(-0.1, 0.1, len(gates))
    return controller_parameters({"gates": gates}, scene)
