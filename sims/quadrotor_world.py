"""The gates world of the quadrotor: the vehicle (kinematic or MuJoCo), the gate counter
and the interventions.

The gates must be passed in order. A passage counts only through the next gate, through
its opening; crossing the next gate's plane outside its opening (within three opening
half widths of its centre) is a miss, and so is a gate skipped: passing through another
gate than the next one (``gates_passed``, ``gate_misses`` in the JSON).

A flight crashes when the vehicle's centre comes down to :attr:`QuadrotorWorld.CRASH_HEIGHT`
above the floor or the vehicle turns upside down (body z axis below the horizon); a
crashed flight is a failure whatever gates it passed (``crashed``, ``crash_time``).

In MuJoCo the vehicle collides with the gate bars and the floor: every touch is an
unintended contact (``collisions``, and the clearance from them, ``min_clearance_m``,
in the JSON), and a flight with one is a failure.

Interventions (``--interventions none|default|all`` or a list): ``displace_gate``, 0.5 s
into the approach of the second gate: that gate moves 30 cm sideways and turns 0.3 rad.
``default`` and ``all`` are that one.
"""

from __future__ import annotations

import mujoco
import numpy as np

from secmpc_casadi.cycle_report import CycleReport
from secmpc_casadi.exceptions import InvalidInputError
from secmpc_casadi.features import geometry
from secmpc_casadi.problems import quadrotor_gates
from secmpc_casadi.sims.contacts import ContactMonitor, robot_geoms
from secmpc_casadi.sims.mujoco_scene import yaw_quaternion
from secmpc_casadi.sims.quadrotor_scene import GeometricController, quadrotor_model
from secmpc_casadi.sims.rendering import OffscreenCamera
from secmpc_casadi.sims.world import Command, Measurement

INTERVENTIONS = ("displace_gate",)
DEFAULT_INTERVENTIONS = ("displace_gate",)


class GateCounter:
    """Counts passages through the gates in order, and misses (see the module)."""

    #: crossings of a gate's plane farther than this many opening half widths from its
    #: centre are the plane's far extension, not an attempt at the gate.
    NEAR = 3.0

    def __init__(self, scene: quadrotor_gates.GatesScene) -> None:
        self.scene = scene
        self.passed = 0
        self.missed = 0
        self.next_gate = 0
        self.lap_times: list[float] = []
        self.events: list[dict] = []
        self._previous: np.ndarray | None = None

    def update(self, position: np.ndarray, gates: np.ndarray, time: float) -> None:
        previous, self._previous = self._previous, position.copy()
        if previous is None:
            return
        for index, gate in enumerate(gates):
            rotation = np.asarray(geometry.yaw_rotation(gate[3]))
            before = rotation.T @ (previous - gate[:3])
            after = rotation.T @ (position - gate[:3])
            if not before[0] < 0 <= after[0]:
                continue  # no crossing of this plane along its normal
            crossing = before + before[0] / (before[0] - after[0]) * (after - before)
            offset = float(np.max(np.abs(crossing[1:])))
            if float(np.linalg.norm(crossing[1:])) > self.NEAR * self.scene.opening_half:
                continue
            inside = offset <= self.scene.opening_half
            if index == self.next_gate and not inside:
                self.missed += 1
                self.events.append({"time": time, "gate": index, "kind": "outside_opening"})
            elif inside:
                if index != self.next_gate:
                    self.missed += 1
                    self.events.append({"time": time, "gate": self.next_gate, "kind": "skipped"})
                self.passed += 1
                self.next_gate = (index + 1) % len(gates)
                if self.next_gate == 0:
                    self.lap_times.append(time)


class QuadrotorWorld:
    """Gates, the interventions, and the vehicle (kinematic or MuJoCo).

    Attributes:
        CRASH_HEIGHT: height of the vehicle's centre [m] at which its frame hits the
            floor (the collision mesh reaches 0.18 m below the centre; in MuJoCo the
            frame then rests on the floor).
        crash: ``None``, or the first crash event (time and reason).
    """

    CRASH_HEIGHT = 0.2

    def __init__(self, scene, parameters, interventions, rng, kinematic: bool) -> None:
        self.scene = scene
        self.gates = np.asarray(parameters["gates"], dtype=float).reshape(-1, 4).copy()
        self.pending = list(interventions)
        self.rng = rng
        self.kinematic = kinematic
        self.counter = GateCounter(scene)
        self._position = quadrotor_gates.INITIAL_CONFIGURATION.copy()
        self._velocity = np.zeros(3)
        self._approach_started: float | None = None
        self._path = None
        self._camera = None
        self.crash: dict | None = None
        if not kinematic:
            self.model = quadrotor_model(self.scene, self.gates)
            self.data = mujoco.MjData(self.model)
            self.data.qpos[:3] = self._position
            self.data.qpos[3:7] = [1, 0, 0, 0]
            mujoco.mj_forward(self.model, self.data)
            self.controller = GeometricController(self.model)
            obstacles = [
                g
                for g in range(self.model.ngeom)
                if self.model.geom(g).name == "floor" or self.model.geom(g).name.startswith("gate")
            ]
            self.monitor = ContactMonitor(self.model, robot_geoms(self.model), obstacles)

    noise = 0.0  # std of measured gate positions [m] (yaw 10×)

    def measure(self, time: float) -> Measurement:
        gates = self.gates.copy()
        if self.noise > 0:
            gates += self.rng.normal(0.0, [self.noise] * 3 + [10 * self.noise], gates.shape)
        return Measurement(self._position.copy(), self._velocity.copy(), {"gates": gates.ravel()})

    def intervene(self, time: float, report: CycleReport | None) -> list[dict]:
        gates_passed = 0 if report is None else report.passed // self.scene.phases_per_gate
        if "displace_gate" not in self.pending or gates_passed < 1:
            return []
        if self._approach_started is None:
            self._approach_started = time
        if time - self._approach_started < 0.5:
            return []
        self.pending.remove("displace_gate")
        index = gates_passed % len(self.gates)  # the gate being approached
        rotation = np.asarray(geometry.yaw_rotation(self.gates[index, 3]))
        self.gates[index, :3] += 0.3 * self.rng.choice([-1.0, 1.0]) * rotation[:, 1]
        self.gates[index, 3] += 0.3
        if not self.kinematic:
            mocap = self.model.body(f"gate{index}").mocapid[0]
            self.data.mocap_pos[mocap] = self.gates[index, :3]
            self.data.mocap_quat[mocap] = yaw_quaternion(self.gates[index, 3])
        return [{"time": time, "kind": "displace_gate", "gate": int(index)}]

    def apply(self, command: Command) -> None:
        self._path = command.path

    def step(self, time: float, duration: float) -> None:
        path = self._path
        if self.kinematic:
            for i in range(1, 11):
                t = time + duration * i / 10
                self.counter.update(path.position(t), self.gates, t)
            end = time + duration
            self._position, self._velocity = path.position(end), path.velocity(end)
            self._check_crash(self._position, 1.0, end)
            return
        data = self.data
        for step in range(max(1, round(duration / self.model.opt.timestep))):
            t = time + step * self.model.opt.timestep
            data.ctrl[:] = self.controller.rotor_forces(
                data, path.position(t), path.velocity(t), path.acceleration(t)
            )
            mujoco.mj_step(self.model, data)
            self.monitor.record(data)
            self.counter.update(data.qpos[:3].copy(), self.gates, t)
            self._check_crash(data.qpos[:3], data.xmat[self.model.body("base_link").id][8], t)
        self._position, self._velocity = data.qpos[:3].copy(), data.qvel[:3].copy()

    def _check_crash(self, position: np.ndarray, up: float, time: float) -> None:
        """Record the first crash: ``up`` is the body z axis' vertical component."""
        if self.crash is not None:
            return
        if position[2] < self.CRASH_HEIGHT:
            self.crash = {"time": float(time), "kind": "crash", "reason": "floor"}
        elif up < 0.0:
            self.crash = {"time": float(time), "kind": "crash", "reason": "upside_down"}

    def clearance(self) -> float | None:
        """The vehicle's smallest distance from a gate bar or the floor [m] (``None``
        in the kinematic world)."""
        return None if self.kinematic else self.monitor.clearance(self.data)

    def unintended_contacts(self) -> tuple[str, ...]:
        """Every contact of the vehicle since the last call (none are intended)."""
        return () if self.kinematic else self.monitor.take()

    def render(self) -> np.ndarray:
        if self.kinematic:
            raise InvalidInputError("the kinematic quadrotor has no renderer (drop --kinematic)")
        if self._camera is None:
            self._camera = OffscreenCamera(self.model)
        return self._camera.render(self.data)

    def task_error(self) -> float:
        """Gates missed so far."""
        return float(self.counter.missed)

    def task_holds(self) -> bool:
        return False  # never done: the run lasts its duration
