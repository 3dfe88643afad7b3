"""What the run loop needs of a world: the :class:`World` protocol and its data.

A *world* is what the controller acts on: a MuJoCo simulation, a kinematic stand-in, or
(behind the same calls) a real robot. Each cycle the run loop (:mod:`.harness`):

1. lets the experimenter act, :meth:`World.intervene`, who sees the world and the last
   cycle's public :class:`~secmpc_casadi.cycle_report.CycleReport`, never the
   controller itself;
2. reads the sensors, :meth:`World.measure`;
3. runs one controller cycle and hands its output to the robot, :meth:`World.apply`;
4. lets the world run until the next cycle, :meth:`World.step`, while the robot tracks
   the commanded path (and, on the honest clock, the previous one until the new command
   is ready).

:meth:`World.task_holds` and :meth:`World.task_error` judge the task;
:meth:`World.render` returns a camera frame for videos.

A world that simulates contacts also satisfies :class:`SensesContacts`: after every
:meth:`World.step` the run loop asks it for the robot's clearance from the obstacles and
for the unintended contacts of that step (``min_clearance_m`` and ``collisions`` in the
run's summary). Worlds without contact physics (the kinematic ones) do not; their runs
report no clearance and no collisions.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from secmpc_casadi.cycle_report import CycleReport
from secmpc_casadi.problem import GripperAction


class Trajectory(Protocol):
    """A time-indexed joint reference (a short path, or one switching between two)."""

    def position(self, t: float) -> np.ndarray: ...

    def velocity(self, t: float) -> np.ndarray: ...

    def acceleration(self, t: float) -> np.ndarray: ...


@dataclass(frozen=True)
class Measurement:
    """What the controller's sensors report at one instant.

    Attributes:
        q: robot configuration (nq,).
        qdot: robot velocity (nq,).
        parameters: measured task parameters by name (object poses, obstacles, gates);
            a field may be ``None`` or left out when no new value arrived.
        measured_at: when the sensors took it [s] (``None``: at the cycle's time), for
            the controller's staleness check (``SecMPC.step(..., measured_at=...)``).
    """

    q: np.ndarray | None
    qdot: np.ndarray | None
    parameters: Mapping[str, np.ndarray]
    measured_at: float | None = None


@dataclass(frozen=True)
class Command:
    """What a cycle sends to the robot.

    Attributes:
        path: the joint reference to track from now on (it switches from the previous
            command's path itself, on the honest clock).
        gripper: the gripper action of the task's current phase, or ``None`` when the
            task has no gripper.
        effective_time: when the command takes effect [s] (the cycle's time plus its
            compute time on the honest clock): the gripper acts from then on.
    """

    path: Trajectory
    gripper: GripperAction | None = None
    effective_time: float = 0.0


@runtime_checkable
class World(Protocol):
    """The calls the run loop makes on a world (see the module docstring)."""

    def measure(self, time: float) -> Measurement:
        """The robot state and the task parameters as the controller measures them."""
        ...

    def apply(self, command: Command) -> None:
        """Hand the robot a new command (tracked from the next :meth:`step` on)."""
        ...

    def step(self, time: float, duration: float) -> None:
        """Run the world from ``time`` for ``duration`` seconds."""
        ...

    def intervene(self, time: float, report: CycleReport | None) -> list[dict]:
        """Scripted interventions due at ``time``; each applied one as a dict with at
        least ``time`` and ``kind``. ``report`` is the last cycle's (``None`` before
        the first)."""
        ...

    def render(self) -> np.ndarray:
        """An RGB frame (height, width, 3) of the current state."""
        ...

    def task_holds(self) -> bool:
        """Whether the task's goal holds now."""
        ...

    def task_error(self) -> float:
        """A scalar measure of how far the task is from its goal (for plots)."""
        ...


@runtime_checkable
class SensesContacts(Protocol):
    """The optional contact sensing of a world (see the module docstring)."""

    def clearance(self) -> float | None:
        """The smallest distance now between the robot (or what it carries) and an
        obstacle or the table [m], negative when penetrating; ``None`` if unknown."""
        ...

    def unintended_contacts(self) -> tuple[str, ...]:
        """The contact pairs the task did not intend since the last call (e.g.
        ``"obstacle–panda_hand"``), each named once."""
        ...
