"""A world for any task: the robot follows its command exactly, nothing else moves.

:class:`PerfectTrackingWorld` needs no model of the task: its state after
:meth:`~PerfectTrackingWorld.step` is the commanded path at the end of the step, and the
parameters change only when the experimenter callback changes them. It is the world of
the kinematic checks of a new task (``secmpc run PATH.py --kinematic``) and of the tests.

Callbacks:

- ``intervention(time, report, parameters) -> dict | None``: may change ``parameters``
  (a dict of arrays) in place; returns a description (at least ``{"kind": ...}``; the
  time is added) when it acted, else ``None``. ``report`` is the last
  :class:`~secmpc_casadi.cycle_report.CycleReport` (``None`` before the first cycle).
- ``task_error(parameters, q) -> float``: how far the task is from its goal, with the
  robot configuration ``q`` (e.g. a tool point's distance from its target).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np
import numpy.typing as npt

from secmpc_casadi.cycle_report import CycleReport
from secmpc_casadi.exceptions import InvalidInputError
from secmpc_casadi.sims.world import Command, Measurement

Intervention = Callable[[float, CycleReport | None, dict], dict | None]
TaskError = Callable[[Mapping[str, np.ndarray], np.ndarray], float]


class PerfectTrackingWorld:
    """Perfect tracking, static parameters (see the module docstring).

    Args:
        q0: initial robot configuration (nq,); the robot starts at rest.
        parameters: the task's measured parameters by name.
        task_error: optional ``(parameters, q) -> float``.
        intervention: optional experimenter callback.
    """

    def __init__(
        self,
        q0: npt.ArrayLike,
        parameters: Mapping[str, npt.ArrayLike],
        task_error: TaskError | None = None,
        intervention: Intervention | None = None,
    ) -> None:
        self.q = np.array(q0, dtype=float)
        self.qdot = np.zeros_like(self.q)
        self.parameters = {name: np.array(value, dtype=float) for name, value in parameters.items()}
        self._task_error = task_error
        self._intervention = intervention
        self._path = None

    def measure(self, time: float) -> Measurement:
        parameters = {name: value.copy() for name, value in self.parameters.items()}
        return Measurement(self.q.copy(), self.qdot.copy(), parameters)

    def intervene(self, time: float, report: CycleReport | None) -> list[dict]:
        if self._intervention is None:
            return []
        applied = self._intervention(time, report, self.parameters)
        return [{"time": time, **applied}] if applied else []

    def apply(self, command: Command) -> None:
        self._path = command.path

    def step(self, time: float, duration: float) -> None:
        if self._path is not None:
            end = time + duration
            self.q, self.qdot = self._path.position(end), self._path.velocity(end)

    def render(self) -> np.ndarray:
        raise InvalidInputError("PerfectTrackingWorld has no renderer (use a MuJoCo world)")

    def task_error(self) -> float:
        if self._task_error is None:
            return 0.0
        return float(self._task_error(self.parameters, self.q))

    def task_holds(self) -> bool:
        return True
