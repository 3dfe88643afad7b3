"""Building blocks of the experimenters' scripts, shared by the pushing and
pick-and-place worlds.

- :class:`PhaseClock`: when the cycle entered each phase (read from the public report),
  for interventions scripted "0.3 s into the pre-grasp phase" or "at any phase";
- :func:`moved_pose`: a box pose moved by a random distance and turned by a random angle;
- :func:`stick_across`: an obstacle stick held across a path;
- :class:`HandForces`: the experimenter's hand on the robot in MuJoCo, a push (a constant
  force for a while) or a hold (a stiff spring-damper to where the hand was), both as
  external forces on the hand body, never as commands.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np


class PhaseClock:
    """When the cycle entered its phases, as the public reports show them."""

    def __init__(self) -> None:
        self.phase: int | None = None
        self.entered: float | None = None  # start of the current stay in ``phase``
        self.first_entry: dict[int, float] = {}

    def update(self, time: float, phase: int) -> None:
        if phase != self.phase:
            self.phase, self.entered = phase, time
        self.first_entry.setdefault(phase, time)

    def in_phase_for(self, phase: int, time: float) -> float | None:
        """How long the cycle has been in ``phase`` now [s] (``None``: not in it)."""
        return None if self.phase != phase or self.entered is None else time - self.entered

    def since_reached(self, phase: int, time: float) -> float | None:
        """Time since the cycle first reached ``phase`` or a later one [s] (``None``:
        not yet)."""
        times = [start for k, start in self.first_entry.items() if k >= phase]
        return time - min(times) if times else None


def moved_pose(
    rng: np.random.Generator,
    pose: np.ndarray,
    distance: tuple[float, float],
    turn: tuple[float, float],
) -> np.ndarray:
    """``pose`` (x, y, z, yaw) moved by a distance drawn from ``distance`` [m] in a random
    direction and turned by an angle drawn from ``turn`` [rad] with a random sign."""
    angle = rng.uniform(-math.pi, math.pi)
    moved = np.array(pose, dtype=float)
    moved[:2] += rng.uniform(*distance) * np.array([math.cos(angle), math.sin(angle)])
    moved[3] += rng.choice([-1.0, 1.0]) * rng.uniform(*turn)
    return moved


def stick_across(point, motion, length: float, radius: float) -> np.ndarray:
    """A horizontal stick ``(a, b, radius)`` through ``point``, across ``motion`` (the
    path's direction there): its axis is horizontal and perpendicular to the motion's
    horizontal part (along y when the motion is vertical)."""
    point = np.asarray(point, dtype=float)
    motion = np.asarray(motion, dtype=float)
    horizontal = motion[:2]
    if np.linalg.norm(horizontal) < 1e-6:
        axis = np.array([0.0, 1.0, 0.0])
    else:
        axis = np.array([-horizontal[1], horizontal[0], 0.0]) / np.linalg.norm(horizontal)
    half = 0.5 * length * axis
    return np.array([*(point - half), *(point + half), radius])


@dataclass(frozen=True)
class HandForceOptions:
    """The experimenter's push and hold on the hand.

    Attributes:
        push_force: magnitude of a push [N].
        push_duration: how long a push lasts [s].
        hold_stiffness: K of the hold's spring to the world [N/m].
        hold_damping: D of the hold's damper [N s/m].
        hold_force_limit: largest force of the hold (a person's strength) [N].
        hold_duration: how long the hand is held [s].
    """

    push_force: float = 40.0
    push_duration: float = 0.6
    hold_stiffness: float = 10_000.0
    hold_damping: float = 300.0
    hold_force_limit: float = 200.0
    hold_duration: float = 2.0


class HandForces:
    r"""External forces of the experimenter on a body (``xfrc_applied``): a push
    :math:`f` for a while, or a hold, the spring-damper
    :math:`f = \operatorname{clip}_{F}(K (p_0 - p) - D \dot p)` to the position
    :math:`p_0` the body had when the hold began."""

    def __init__(
        self, model: mujoco.MjModel, body: str, options: HandForceOptions = HandForceOptions()
    ) -> None:
        self.options = options
        self.model = model
        self.body = model.body(body).id
        self._push: tuple[np.ndarray, float] | None = None  # force, until
        self._hold: tuple[np.ndarray, float] | None = None  # anchor, until

    def push(self, time: float, direction) -> None:
        """Push along the unit ``direction`` from ``time`` on."""
        direction = np.asarray(direction, dtype=float)
        force = self.options.push_force * direction / np.linalg.norm(direction)
        self._push = (force, time + self.options.push_duration)

    def hold(self, time: float, data: mujoco.MjData) -> np.ndarray:
        """Hold the body where it is now, from ``time`` on; returns the anchor."""
        anchor = data.xpos[self.body].copy()
        self._hold = (anchor, time + self.options.hold_duration)
        return anchor

    @property
    def holding(self) -> bool:
        return self._hold is not None

    def apply(self, data: mujoco.MjData, t: float) -> None:
        """Set the body's external force for the physics step at ``t``."""
        force = np.zeros(3)
        if self._push is not None:
            if t < self._push[1]:
                force += self._push[0]
            else:
                self._push = None
        if self._hold is not None:
            if t < self._hold[1]:
                options = self.options
                velocity = np.empty(6)
                mujoco.mj_objectVelocity(
                    self.model, data, mujoco.mjtObj.mjOBJ_XBODY, self.body, velocity, 0
                )
                spring = options.hold_stiffness * (self._hold[0] - data.xpos[self.body])
                spring -= options.hold_damping * velocity[3:]
                norm = np.linalg.norm(spring)
                if norm > options.hold_force_limit:
                    spring *= options.hold_force_limit / norm
                force += spring
            else:
                self._hold = None
        data.xfrc_applied[self.body, :3] = force
