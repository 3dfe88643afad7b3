"""Faults injected into a run: a :class:`~.world.World` decorator and a clock hook.

:class:`FaultyWorld` wraps a scenario's world and, during each :class:`Fault`'s window,
corrupts what the sensors report, moves the objects, holds the robot back or caps the
controller's solvers; it also checks every command the robot receives
(:class:`CommandCheck`). :meth:`FaultyWorld.extra_delay` is the clock hook of a compute
spike (:attr:`~.harness.Clock.extra_delay`). The faults:

- ``NAN_POSE``: NaN in one entry of an object's pose;
- ``INF_STATE``: an infinite entry in the robot state q;
- ``WRONG_SHAPE``: q with one entry too many and the object's pose one entry short;
- ``MISSING``: no measurement arrives (q, q̇ ``None``, every parameter left out);
- ``FROZEN``: the sensors repeat the message of the fault's start, with its old time
  stamp (``measured_at``);
- ``DELAY_SPIKE``: every message arrives ``magnitude`` seconds late (the data and the
  time stamp of then);
- ``COMPUTE_SPIKE``: the cycle at the fault's start takes ``magnitude`` extra periods;
- ``ITERATION_CAP``: every solver call is capped at ``magnitude`` iterations (the
  generated SQP; IPOPT retries ignore the cap);
- ``UNREACHABLE``: the object is held off the table, out of reach (the next gate: under
  the floor), then put back where it was;
- ``ARM_HELD``: the robot is held where it is, by a stiff spring force on its joints
  (MuJoCo), or by not moving at all (kinematic worlds);
- ``TELEPORT``: the object jumps ``magnitude`` metres (a box: in a seeded direction; a
  gate, the one after the next: sideways), and back at the end.

A fault starts ``start_s`` after the run's start, or after the controller first reports
phase ``after_phase`` (the experimenter watches the public report, as the scripted
interventions do).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from secmpc_casadi.cycle_report import CycleReport
from secmpc_casadi.features import geometry
from secmpc_casadi.nlp import NlpSolver
from secmpc_casadi.sims.harness import HoldPath
from secmpc_casadi.sims.mujoco_scene import TIMESTEP_S, yaw_quaternion
from secmpc_casadi.sims.world import Command, Measurement, World


class FaultKind(enum.Enum):
    """What goes wrong (see the module docstring)."""

    NAN_POSE = "nan_pose"
    INF_STATE = "inf_state"
    WRONG_SHAPE = "wrong_shape"
    MISSING = "missing"
    FROZEN = "frozen"
    DELAY_SPIKE = "delay_spike"
    COMPUTE_SPIKE = "compute_spike"
    ITERATION_CAP = "iteration_cap"
    UNREACHABLE = "unreachable"
    ARM_HELD = "arm_held"
    TELEPORT = "teleport"


#: Faults that corrupt what the controller measures (the others act on the world, the
#: clock or the solvers).
SENSOR_FAULTS = frozenset(
    {
        FaultKind.NAN_POSE,
        FaultKind.INF_STATE,
        FaultKind.WRONG_SHAPE,
        FaultKind.MISSING,
        FaultKind.FROZEN,
        FaultKind.DELAY_SPIKE,
    }
)


@dataclass(frozen=True)
class Fault:
    """One scripted fault.

    Attributes:
        kind: what goes wrong.
        start_s: when it starts [s]: after the run's start, or after ``after_phase``.
        duration_s: how long it lasts [s] (a compute spike: one cycle).
        after_phase: start ``start_s`` after the controller first reports this phase
            (``None``: after the run's start).
        magnitude: kind-specific: the delay [s] of a delay spike, the extra periods of a
            compute spike, the iteration cap, the jump [m] of a teleport.
        entry: which entry of the pose or state is corrupted (NaN, inf).
    """

    kind: FaultKind
    start_s: float
    duration_s: float
    after_phase: int | None = None
    magnitude: float = 0.0
    entry: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", FaultKind(self.kind))


@dataclass
class CommandCheck:
    """The commands the robot received, sampled at the physics steps.

    Attributes:
        q_lower, q_upper: the position limits (nq,).
        velocity_limit: the velocity limit (nq,) [unit/s].
        tolerance: slack on both limits (position units, and relative on velocity).
        samples: how many command samples were checked.
        non_finite: samples with a NaN or infinite position or velocity.
        position_excess: the largest position-limit violation seen (0: none).
        velocity_ratio: the largest |v| / limit seen.
        largest_jump: the largest jump of the commanded position between two samples
            (a switch to a path that starts elsewhere) [unit].
        jump_time: when it happened [s].
    """

    q_lower: np.ndarray
    q_upper: np.ndarray
    velocity_limit: np.ndarray
    tolerance: float = 1e-6
    samples: int = 0
    non_finite: int = 0
    position_excess: float = 0.0
    velocity_ratio: float = 0.0
    largest_jump: float = 0.0
    jump_time: float | None = None
    _last: np.ndarray | None = field(default=None, repr=False)

    def sample(self, path, t: float) -> None:
        position = np.asarray(path.position(t), dtype=float)
        velocity = np.asarray(path.velocity(t), dtype=float)
        self.samples += 1
        if not (np.all(np.isfinite(position)) and np.all(np.isfinite(velocity))):
            self.non_finite += 1
            return
        excess = np.maximum(self.q_lower - position, position - self.q_upper)
        self.position_excess = max(self.position_excess, float(excess.max(initial=0.0)))
        ratio = np.abs(velocity) / self.velocity_limit
        self.velocity_ratio = max(self.velocity_ratio, float(ratio.max(initial=0.0)))
        if self._last is not None:
            jump = float(np.abs(position - self._last).max(initial=0.0))
            if jump > self.largest_jump:
                self.largest_jump, self.jump_time = jump, t
        self._last = position

    @property
    def ok(self) -> bool:
        """No NaN, positions within the limits, velocities within theirs."""
        return (
            self.non_finite == 0
            and self.position_excess <= self.tolerance
            and self.velocity_ratio <= 1.0 + self.tolerance
        )

    def summary(self) -> dict:
        return {
            "samples": self.samples,
            "non_finite": self.non_finite,
            "position_excess": self.position_excess,
            "velocity_ratio": self.velocity_ratio,
            "largest_jump": self.largest_jump,
            "jump_time": self.jump_time,
        }


class SolverCap:
    """Caps every :class:`~secmpc_casadi.nlp.NlpSolver` call at ``cap`` iterations while
    active (all solvers of the process: the fault is the computer's)."""

    def __init__(self, cap: int) -> None:
        self.cap = int(cap)
        self._original: Callable | None = None

    @property
    def active(self) -> bool:
        return self._original is not None

    def activate(self) -> None:
        if self._original is not None:
            return
        original = self._original = NlpSolver.solve
        cap = self.cap

        def capped(solver, *args, **kwargs):
            kwargs["max_iterations"] = cap
            return original(solver, *args, **kwargs)

        NlpSolver.solve = capped

    def deactivate(self) -> None:
        if self._original is not None:
            NlpSolver.solve = self._original
            self._original = None


@dataclass
class _Window:
    """A fault's actual window once it has started."""

    fault: Fault
    start: float | None = None
    done: bool = False
    saved: object = None  # what the fault keeps: the frozen message, a pose, q held
    spent: bool = False  # a compute spike's one cycle has had its delay

    def active(self, time: float) -> bool:
        return self.start is not None and self.start <= time < self.start + self.fault.duration_s


#: Held-robot springs: multiples of the Panda joint controller's gains, and the position
#: loop of the quadrotor's (per unit mass) [1/s², 1/s].
HOLD_STIFFNESS_FACTOR, HOLD_DAMPING_FACTOR = 4.0, 1.0
VEHICLE_HOLD_STIFFNESS, VEHICLE_HOLD_DAMPING = 60.0, 15.0
#: Where an unreachable object is held [m]: beyond the table and the arm's reach, and a
#: gate under the floor.
UNREACHABLE_BOX = np.array([1.8, 0.0])
UNREACHABLE_GATE_HEIGHT = -3.0


class FaultyWorld:
    """A :class:`~.world.World` with faults (see the module docstring).

    Args:
        world: the scenario's world (worlds with ``red`` boxes or ``gates``).
        faults: the faults to inject.
        object_name: the measured parameter the pose faults corrupt (``"red_box"``,
            ``"gates"``).
        check: the command check (limits of the robot).
        rng: for the entries and directions a fault picks.
        period_s: the controller's period (a compute spike's unit) [s].
    """

    def __init__(
        self,
        world: World,
        faults: tuple[Fault, ...],
        object_name: str,
        check: CommandCheck,
        rng: np.random.Generator,
        period_s: float,
    ) -> None:
        self.inner = world
        self.windows = [_Window(fault) for fault in faults]
        self.object_name = object_name
        self.check = check
        self.rng = rng
        self.period_s = period_s
        self._command: Command | None = None
        self._history: list[tuple[float, Measurement]] = []
        self._cap: SolverCap | None = None
        self._hold: np.ndarray | None = None  # the configuration the robot is held at

    # -- the fault windows -----------------------------------------------------------
    def started(self) -> list[tuple[Fault, float]]:
        """The faults that started, with their start times [s]."""
        return [(w.fault, w.start) for w in self.windows if w.start is not None]

    def _active(self, kind: FaultKind, time: float) -> _Window | None:
        for window in self.windows:
            if window.fault.kind is kind and window.active(time):
                return window
        return None

    def extra_delay(self, time: float) -> float:
        """The clock hook: extra delay of the cycle at ``time`` [s] (a compute spike)."""
        window = self._active(FaultKind.COMPUTE_SPIKE, time)
        if window is None or window.spent:
            return 0.0
        window.spent = True  # one cycle only
        return window.fault.magnitude * self.period_s

    # -- World -------------------------------------------------------------------------
    def intervene(self, time: float, report: CycleReport | None) -> list[dict]:
        applied = list(self.inner.intervene(time, report))
        for window in self.windows:
            fault = window.fault
            if window.start is None:
                if fault.after_phase is not None:
                    if report is None or report.phase < fault.after_phase:
                        continue
                    window.start = time + fault.start_s
                elif fault.start_s <= time + 1e-9:
                    window.start = fault.start_s
                else:
                    continue
            if not window.done and window.active(time):
                if window.saved is None or fault.kind is FaultKind.UNREACHABLE:
                    entry = self._begin(window, time, report)
                    if entry:
                        applied.append(entry)
            elif not window.done and window.start <= time:
                window.done = True
                applied.append(self._end(window, time))
        return applied

    def _begin(self, window: _Window, time: float, report: CycleReport | None) -> dict | None:
        fault = window.fault
        kind = fault.kind
        first = window.saved is None
        if kind is FaultKind.ITERATION_CAP:
            self._cap = SolverCap(max(1, int(fault.magnitude)))
            self._cap.activate()
            window.saved = True
        elif kind is FaultKind.ARM_HELD:
            self._hold = self._robot_configuration()
            window.saved = self._hold.copy()
        elif kind is FaultKind.UNREACHABLE:
            if first:
                window.saved = self._object_pose()
            index, pose = window.saved
            self._set_object(index, self._unreachable(pose))  # held there every cycle
        elif kind is FaultKind.TELEPORT:
            # a gate: the one after the next, which the vehicle is far from (a gate that
            # jumps into a vehicle passing it is a collision, not a measurement)
            window.saved = self._object_pose(ahead=1)
            index, pose = window.saved
            self._set_object(index, self._teleported(pose, fault.magnitude))
        elif kind is FaultKind.FROZEN:
            window.saved = self._history[-1] if self._history else None
        else:
            window.saved = True
        if not first:
            return None
        return {"time": time, "kind": f"fault:{kind.value}"}

    def _end(self, window: _Window, time: float) -> dict:
        kind = window.fault.kind
        if kind is FaultKind.ITERATION_CAP and self._cap is not None:
            self._cap.deactivate()
            self._cap = None
        elif kind is FaultKind.ARM_HELD:
            self._hold = None
            self._release()
        elif kind in (FaultKind.UNREACHABLE, FaultKind.TELEPORT) and window.saved is not None:
            self._set_object(*window.saved)  # the same object put back where it was
        return {"time": time, "kind": f"fault_end:{kind.value}"}

    def close(self) -> None:
        """Undo what must not outlive the run (a solver cap)."""
        if self._cap is not None:
            self._cap.deactivate()
            self._cap = None

    def measure(self, time: float) -> Measurement:
        measurement = self.inner.measure(time)
        self._history.append((time, measurement))
        del self._history[: max(0, len(self._history) - 200)]
        for window in self.windows:
            if window.active(time) and window.fault.kind in SENSOR_FAULTS:
                measurement = self._corrupt(window, time, measurement)
        return measurement

    def _corrupt(self, window: _Window, time: float, measurement: Measurement) -> Measurement:
        fault = window.fault
        kind = fault.kind
        name = self.object_name
        parameters = dict(measurement.parameters)
        if kind is FaultKind.NAN_POSE:
            pose = np.array(parameters[name], dtype=float)
            pose[fault.entry % pose.size] = math.nan
            parameters[name] = pose
            return replace(measurement, parameters=parameters)
        if kind is FaultKind.INF_STATE:
            q = np.array(measurement.q, dtype=float)
            q[fault.entry % q.size] = math.inf
            return replace(measurement, q=q)
        if kind is FaultKind.WRONG_SHAPE:
            q = np.append(np.asarray(measurement.q, dtype=float), 0.0)
            parameters[name] = np.asarray(parameters[name], dtype=float)[:-1]
            return replace(measurement, q=q, parameters=parameters)
        if kind is FaultKind.MISSING:
            return Measurement(None, None, {}, measured_at=time)
        if kind is FaultKind.FROZEN:
            if window.saved is None:
                return measurement
            stamp, frozen = window.saved
            return replace(frozen, measured_at=stamp)
        if kind is FaultKind.DELAY_SPIKE:
            then = time - fault.magnitude
            old = [(t, m) for t, m in self._history if t <= then + 1e-9]
            stamp, delayed = old[-1] if old else self._history[0]
            return replace(delayed, measured_at=stamp)
        return measurement

    def apply(self, command: Command) -> None:
        self._command = command
        if self._hold is not None and not self._physical():
            # a kinematic world tracks exactly: held back, it does not move at all
            command = replace(command, path=HoldPath(self._hold))
        self.inner.apply(command)

    def step(self, time: float, duration: float) -> None:
        steps = max(1, round(duration / TIMESTEP_S))
        dt = duration / steps
        for i in range(steps):
            self.check.sample(self._command.path, time + i * dt)
        if self._hold is None or not self._physical():
            self.inner.step(time, duration)
            return
        for i in range(steps):  # physics held: the spring force is set every step
            self._spring()
            self.inner.step(time + i * dt, dt)

    def render(self) -> np.ndarray:
        return self.inner.render()

    def task_holds(self) -> bool:
        return self.inner.task_holds()

    def task_error(self) -> float:
        return self.inner.task_error()

    def __getattr__(self, name: str):
        return getattr(self.inner, name)  # the scenario's summary reads its world

    # -- the objects and the robot ---------------------------------------------------
    def _object_pose(self, ahead: int = 0) -> tuple[int | None, np.ndarray]:
        """The object the faults move, as (gate index or ``None`` for the box, pose):
        the gate is the next one to pass (``ahead``: the one that many after it), and it
        stays the one moved (and put back)."""
        world = self.inner
        if hasattr(world, "gates"):
            index = (self._next_gate() + ahead) % len(world.gates)
            return index, world.gates[index].copy()
        return None, np.asarray(world.red, dtype=float).copy()

    def _set_object(self, index: int | None, pose: np.ndarray) -> None:
        world = self.inner
        if index is not None:
            world.gates[index] = pose
            if not world.kinematic:
                mocap = world.model.body(f"gate{index}").mocapid[0]
                world.data.mocap_pos[mocap] = pose[:3]
                world.data.mocap_quat[mocap] = yaw_quaternion(pose[3])
            return
        if getattr(world, "holding", False):
            world.release()  # taken from the hand
        world.red = pose

    def _next_gate(self) -> int:
        world = self.inner
        return int(world.counter.next_gate) % len(world.gates)

    def _unreachable(self, pose: np.ndarray) -> np.ndarray:
        moved = pose.copy()
        if hasattr(self.inner, "gates"):
            moved[2] = UNREACHABLE_GATE_HEIGHT
        else:
            moved[:2] = UNREACHABLE_BOX
        return moved

    def _teleported(self, pose: np.ndarray, distance: float) -> np.ndarray:
        moved = pose.copy()
        if hasattr(self.inner, "gates"):
            sideways = np.asarray(geometry.yaw_rotation(pose[3]))[:, 1]
            moved[:3] += distance * self.rng.choice([-1.0, 1.0]) * sideways
            return moved
        angle = self.rng.uniform(-math.pi, math.pi)
        moved[:2] += distance * np.array([math.cos(angle), math.sin(angle)])
        return moved

    def _physical(self) -> bool:
        return hasattr(self.inner, "data") and not getattr(self.inner, "kinematic", False)

    def _robot_dofs(self) -> tuple[np.ndarray, np.ndarray]:
        world = self.inner
        if hasattr(world, "panda"):
            return world.panda.arm_q, world.panda.arm_v
        return np.arange(3), np.arange(3)  # the quadrotor's free joint: position

    def _robot_configuration(self) -> np.ndarray:
        if self._physical():
            qpos, _ = self._robot_dofs()
            return self.inner.data.qpos[qpos].copy()
        # the true state: the last measurement before any corruption
        measurement = self._history[-1][1] if self._history else self.inner.measure(0.0)
        return np.asarray(measurement.q, dtype=float).copy()

    def _spring(self) -> None:
        world, (qpos, qvel) = self.inner, self._robot_dofs()
        data = world.data
        error = self._hold - data.qpos[qpos]
        if hasattr(world, "panda"):
            stiffness = HOLD_STIFFNESS_FACTOR * world.panda.STIFFNESS
            damping = HOLD_DAMPING_FACTOR * world.panda.DAMPING
            data.qfrc_applied[qvel] = stiffness * error - damping * data.qvel[qvel]
        else:
            mass = world.controller.mass
            data.qfrc_applied[qvel] = mass * (
                VEHICLE_HOLD_STIFFNESS * error - VEHICLE_HOLD_DAMPING * data.qvel[qvel]
            )

    def _release(self) -> None:
        if self._physical():
            _, qvel = self._robot_dofs()
            self.inner.data.qfrc_applied[qvel] = 0.0


def velocity_limits(problem, fallback: float) -> np.ndarray:
    """The robot's velocity limits (nq,): the URDF's where finite (Pinocchio's
    ``velocityLimit``), ``fallback`` elsewhere."""
    limits = np.asarray(problem.kinematics.pinocchio_model.velocityLimit, dtype=float)
    limits = limits[: problem.nq] if limits.size >= problem.nq else np.full(problem.nq, np.inf)
    return np.where(np.isfinite(limits) & (limits < 1e100) & (limits > 0), limits, fallback)


def command_check(problem, fallback_velocity: float, tolerance: float = 1e-6) -> CommandCheck:
    """A :class:`CommandCheck` against the problem's joint limits (the ones the
    controller plans within) and the robot's velocity limits."""
    return CommandCheck(
        np.asarray(problem.q_lower, dtype=float),
        np.asarray(problem.q_upper, dtype=float),
        velocity_limits(problem, fallback_velocity),
        tolerance,
    )


def describe(faults: tuple[Fault, ...]) -> list[Mapping]:
    """The faults as JSON-serializable dicts."""
    return [
        {
            "kind": fault.kind.value,
            "start_s": fault.start_s,
            "duration_s": fault.duration_s,
            "after_phase": fault.after_phase,
            "magnitude": fault.magnitude,
            "entry": fault.entry,
        }
        for fault in faults
    ]
