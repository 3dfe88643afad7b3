r"""The phase :math:`\kappa` of a sequence and its transitions (paper Algorithm 1).

A sequence of K waypoints is in phase :math:`\kappa \in \{1, \dots, K\}` while
waypoints :math:`x_{\kappa:K}` remain, and done (:math:`\kappa = K + 1`) once the last one
was reached. Three transitions change it:

- **progress** (line 5): the waypoint :math:`x_\kappa` was reached,
  :math:`\kappa \gets \kappa + 1`; in never-done mode (a cyclic sequence such as gates)
  the phase stays 1 and the passed waypoint is appended again at the end;
- **miss** (line 7): the expected transition happened (:math:`\tau_\kappa < 0`) but the
  waypoint was not reached: the phase stays;
- **backtrack** (lines 9–11): the running constraints of phase :math:`\kappa` fail,
  :math:`\kappa \gets \kappa' < \kappa` (by default :math:`\kappa - 1`).

:class:`PhaseSequence` holds :math:`\kappa` and the count of passed waypoints; the timing
of the remaining waypoints is :class:`~secmpc_casadi.timing_plan.TimingPlan`'s.
"""

from __future__ import annotations

import enum

from secmpc_casadi.exceptions import InvalidInputError


class Transition(enum.Enum):
    """A change of phase in one cycle (several may happen in one cycle)."""

    PROGRESSED = "progressed"
    MISSED = "missed"
    BACKTRACKED = "backtracked"
    DONE = "done"


class PhaseSequence:
    """The phase κ of a sequence of K waypoints.

    Args:
        num_phases: K ≥ 1.
        never_done: cycle through the sequence indefinitely.
    """

    def __init__(self, num_phases: int, never_done: bool = False) -> None:
        if not isinstance(num_phases, int) or num_phases < 1:
            raise InvalidInputError(f"a sequence needs K ≥ 1 phases, got {num_phases!r}")
        self.num_phases = num_phases
        self.never_done = never_done
        self.reset()

    def reset(self) -> None:
        """Back to phase 1 with nothing passed."""
        self.phase = 1
        self.passed = 0

    @property
    def done(self) -> bool:
        """True once the last waypoint was reached (never in never-done mode)."""
        return self.phase > self.num_phases

    @property
    def remaining(self) -> int:
        """Number of waypoints still ahead, K − κ + 1 (K in never-done mode)."""
        return max(self.num_phases - self.phase + 1, 0)

    def progress(self) -> Transition:
        """x_κ was reached: κ ← κ + 1 (DONE after the last; never-done: stays at 1)."""
        if self.done:
            raise InvalidInputError("the sequence is done: there is no waypoint to pass")
        self.passed += 1
        if not self.never_done:
            self.phase += 1
        return Transition.DONE if self.done else Transition.PROGRESSED

    def backtrack(self, to_phase: int | None = None) -> int:
        """Return to an earlier phase (default κ − 1, or κ = K from done); returns how
        many phases were re-entered."""
        target = self.phase - 1 if to_phase is None else int(to_phase)
        if not 1 <= target <= min(self.phase, self.num_phases):
            raise InvalidInputError(f"cannot backtrack from phase {self.phase} to {to_phase}")
        reentered = self.phase - target
        self.phase = target
        return reentered
