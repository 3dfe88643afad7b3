"""The cycle's input: validated, and on a robot, kept going through bad measurements.

Each cycle gets the real time, the robot state (q, q̇) and the task's measured parameters.
:class:`MeasurementGate` checks them against the problem (shapes, finiteness, names, a
time that does not go backwards) and, by :class:`MeasurementPolicy`:

- ``RAISE``: a bad input raises :class:`~secmpc_casadi.exceptions.InvalidInputError`
  naming it, before anything is solved (for development and scripts);
- ``REJECT``: a bad field (q, q̇, or one parameter) is replaced by its last valid value,
  and the cycle reports what it rejected. A field that has never been valid, or data
  older than ``stale_after_s`` (by the caller's ``measured_at`` time stamps, or because
  the last valid value is that old), makes the cycle hold the robot still instead of
  planning on it. ``q=None`` or a parameter left out is "no new measurement", and so is
  a value whose time stamp is not newer than the last valid one's (a sensor repeating
  its last message).

Where the robot state is not this cycle's, the cycle (:class:`~secmpc_casadi.cycle.SecMPC`)
does not plan from the last valid state, which the robot has since left: it estimates
the state by the command the robot is tracking (the last short path at this time), and a
hold brakes from there.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from secmpc_casadi.exceptions import InvalidInputError
from secmpc_casadi.problem import SequenceProblem


class MeasurementPolicy(enum.Enum):
    """What a cycle does with a bad measurement (see the module docstring)."""

    RAISE = "raise"
    REJECT = "reject"


@dataclass(frozen=True)
class CheckedMeasurement:
    """One cycle's input after the gate.

    Attributes:
        time: the cycle's time [s] (the last valid one if the given time was rejected).
        q, qdot: robot state (nq,), the last valid values where rejected.
        parameters: every parameter of the problem, by name.
        rejected: the fields replaced by their last valid value (``"time"``, ``"q"``,
            ``"qdot"``, parameter names), with the reason.
        age_s: how old the oldest value in use is [s] (0 when everything is fresh).
        complete: every field has a valid value (else the cycle can only hold).
        replaced: the fields whose value is not this cycle's (rejected or missing: the
            last valid value, or none).
        ages_s: how old each field's value in use is [s] (by its time stamp).
        parameter_vector: ``parameters`` packed (``problem.parameter_vector``) when the
            gate packed them anyway (``RAISE`` with every parameter this cycle's), else
            ``None``.
    """

    time: float
    q: np.ndarray
    qdot: np.ndarray
    parameters: Mapping[str, np.ndarray]
    rejected: tuple[str, ...]
    age_s: float
    complete: bool
    replaced: frozenset[str] = frozenset()
    ages_s: Mapping[str, float] = field(default_factory=dict)
    parameter_vector: np.ndarray | None = None


class MeasurementGate:
    """Validates a cycle's input and, under ``REJECT``, keeps the last valid values.

    Args:
        problem: the task (its configuration size and parameters).
        policy: raise on bad input, or reject it.
        stale_after_s: under ``REJECT``, data older than this makes the cycle hold [s].
    """

    def __init__(
        self, problem: SequenceProblem, policy: MeasurementPolicy, stale_after_s: float
    ) -> None:
        self.problem = problem
        self.policy = MeasurementPolicy(policy)
        self.stale_after_s = stale_after_s
        self._slices = {block.name: block.slice for block in problem.parameter_layout()}
        self.reset()

    def reset(self) -> None:
        """Forget every last valid value."""
        self._last_time: float | None = None
        self._valid: dict[str, tuple[np.ndarray, float]] = {}  # field → (value, measured at)

    @property
    def last_time(self) -> float | None:
        """The time of the last accepted cycle."""
        return self._last_time

    def check(
        self,
        time: float,
        q: npt.ArrayLike | None,
        qdot: npt.ArrayLike | None,
        parameters: Mapping[str, npt.ArrayLike] | None,
        measured_at: float | None = None,
    ) -> CheckedMeasurement:
        """The checked input of one cycle.

        Raises:
            InvalidInputError: under ``RAISE``, naming the first bad input.
        """
        packed = None
        if self.policy is MeasurementPolicy.RAISE:
            # Whole-input checks first, with the problem's own messages; the fields below
            # take the values they checked instead of checking them again.
            prechecked = {
                "q": self.problem.check_configuration(q, "measured q"),
                "qdot": self.problem.check_configuration(qdot, "measured qdot"),
            }
            packed = self.problem.parameter_vector(parameters)
            prechecked |= {name: packed[where] for name, where in self._slices.items()}
        rejected: list[str] = []
        time = self._time(time, rejected)
        stamp = self._stamp(time, measured_at, rejected)
        if packed is None:
            fields = [
                ("q", q, lambda value: self.problem.check_configuration(value, "measured q")),
                (
                    "qdot",
                    qdot,
                    lambda value: self.problem.check_configuration(value, "measured qdot"),
                ),
            ]
            if parameters is not None and not isinstance(parameters, Mapping):
                message = f"parameters must be a mapping name -> array, got {parameters!r}"
                self._fail(message, rejected)
                parameters = None
            given = dict(parameters or {})
            unknown = sorted(given.keys() - self._slices.keys())  # the problem's parameters
            if unknown:
                self._fail(
                    f"{self.problem.name}: unknown parameters {unknown}; expected "
                    f"{sorted(p.name for p in self.problem.parameters)}",
                    rejected,
                )
            for parameter in self.problem.parameters:
                validate = lambda value, p=parameter: self.problem.check_parameter(p.name, value)  # noqa: E731
                fields.append((parameter.name, given.get(parameter.name), validate))
        else:
            # The whole-input checks passed: every field is given (a missing one raised),
            # a mapping of exactly the problem's names, and checked (no validate).
            names = ("q", "qdot", *(parameter.name for parameter in self.problem.parameters))
            fields = [(name, prechecked[name], None) for name in names]
        values, replaced = {}, set()
        for name, value, validate in fields:
            values[name], fresh = self._field(name, value, validate, stamp, rejected)
            if not fresh:
                replaced.add(name)
        complete = all(value is not None for value in values.values())
        ages = {name: time - self._valid[name][1] for name in values if name in self._valid}
        age = max([0.0, *ages.values()]) if ages else math.inf
        nq = self.problem.nq
        if packed is not None and not replaced.isdisjoint(self._slices):
            packed = None  # a repeated message: the last valid values, not these
        return CheckedMeasurement(
            time,
            values["q"] if values["q"] is not None else self.problem.home.copy(),
            values["qdot"] if values["qdot"] is not None else np.zeros(nq),
            {p.name: values[p.name] for p in self.problem.parameters if values[p.name] is not None},
            tuple(rejected),
            age,
            complete,
            frozenset(replaced),
            ages,
            None if packed is None else packed.copy(),  # the fields' values are views of it
        )

    def _stamp(self, time: float, measured_at, rejected: list[str]) -> float:
        """When the measurement was taken: ``measured_at``, else the cycle's time; a bad
        one makes every field as old as can be (and raises under ``RAISE``)."""
        if measured_at is None:
            return time
        reason = None
        if isinstance(measured_at, bool) or not isinstance(measured_at, int | float | np.number):
            reason = f"measured_at must be a number, got {measured_at!r}"
        elif not math.isfinite(measured_at):
            reason = f"measured_at must be finite, got {measured_at!r}"
        if reason is None:
            return float(measured_at)
        self._fail(reason, rejected)
        return -math.inf

    def _time(self, time: float, rejected: list[str]) -> float:
        reason = None
        if isinstance(time, bool) or not isinstance(time, int | float | np.floating):
            reason = f"time must be a number, got {time!r}"
        elif not math.isfinite(time):
            reason = f"time must be finite, got {time!r}"
        elif self._last_time is not None and time < self._last_time:
            reason = f"time went backwards: {time} < {self._last_time}"
        if reason is None:
            self._last_time = float(time)
            return float(time)
        self._fail(reason, rejected, "time")
        return self._last_time if self._last_time is not None else 0.0

    def _field(self, name, value, validate, stamp: float, rejected: list[str]):
        """The field's value and whether it is this cycle's (else the last valid one, or
        ``None`` when there never was one); ``validate`` ``None``: ``value`` is checked."""
        if value is None:
            reason = "no new measurement"
            if self.policy is MeasurementPolicy.RAISE:
                raise InvalidInputError(f"measured {name} is missing")
        else:
            try:
                checked = value if validate is None else validate(value)
            except InvalidInputError as error:
                if self.policy is MeasurementPolicy.RAISE:
                    raise
                reason = str(error)
            else:
                last = self._valid.get(name)
                if last is not None and stamp <= last[1] < self._last_time:
                    return last[0].copy(), False  # the same message again: nothing new
                self._valid[name] = (checked, stamp)
                return checked, True
        rejected.append(f"{name}: {reason}")
        last = self._valid.get(name)
        return (None if last is None else last[0].copy()), False

    def _fail(self, reason: str, rejected: list[str], name: str | None = None) -> None:
        if self.policy is MeasurementPolicy.RAISE:
            raise InvalidInputError(reason)
        rejected.append(reason if name is None else f"{name}: {reason}")
