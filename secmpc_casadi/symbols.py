r"""The symbols constraints are written against, and the roles of transcribed rows.

A constraint's expression factory receives the :class:`Symbols` of one configuration
:math:`x = (q, d)`: the robot dofs ``q``, the named manipulation dofs ``d``, the named
measured parameters, and, depending on where the constraint is transcribed, the previous
configuration :math:`x_{k-1}` (waypoints problem) or the robot velocity :math:`\dot q`
(short path and the checks at the measured state).

:class:`Role` names which rows of a phase one transcribed function holds; the problem,
the three sub-problems and the cycle's checks all select rows by it.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping

import casadi as ca

from secmpc_casadi.exceptions import InvalidFrameError, InvalidInputError
from secmpc_casadi.kinematics import Kinematics


class Role(enum.Enum):
    """Which rows of a phase a transcribed function holds.

    Attributes:
        WAYPOINT: :math:`\\hat\\phi_k(x_k)` as the waypoints problem imposes it (rows with
            ``Scope.MONITOR`` left out).
        WAYPOINT_CHECK: every row of :math:`\\hat\\phi_k`, monitor-only ones included:
            the check of step 2 of Algorithm 1 ("was the waypoint reached?").
        RUNNING_WAYPOINTS: :math:`\\bar\\phi_k(x_{k-1}, x_k)` in the waypoints problem
            (scopes BOTH and WAYPOINTS, the problem-wide rows included).
        RUNNING_SHORT_PATH: :math:`\\bar\\phi_k(q, \\dot q)` at each short-path step
            (scopes BOTH and SHORT_PATH).
        RUNNING_CHECK: :math:`\\bar\\phi_k` at the measured state, the backtracking check
            of step 3 (every scope but WAYPOINTS).
        COMMON_SHORT_PATH: the problem-wide running rows (every phase) at each short-path
            step; never checked for backtracking.
    """

    WAYPOINT = "waypoint"
    WAYPOINT_CHECK = "waypoint_monitor"
    RUNNING_WAYPOINTS = "running_waypoints"
    RUNNING_SHORT_PATH = "running_short_path"
    RUNNING_CHECK = "running_monitor"
    COMMON_SHORT_PATH = "common_short_path"

    @property
    def family(self) -> str:
        """``"waypoint"`` or ``"running"``: the constraint family, as reports print it."""
        return "waypoint" if self in (Role.WAYPOINT, Role.WAYPOINT_CHECK) else "running"


class Symbols:
    """The symbols of one configuration, handed to constraint expression factories.

    Args:
        kinematics: the robot whose frames ``frame_pose`` reads.
        q: robot dofs (nq,) (SX column).
        dofs: manipulation dof blocks by name.
        parameters: measured parameter blocks by name.
        previous: symbols of :math:`x_{k-1}` (running constraints of the waypoints problem).
        velocity: robot velocity :math:`\\dot q` (short path and the measured-state checks).
        where: description used in error messages.
    """

    def __init__(
        self,
        kinematics: Kinematics,
        q: ca.SX,
        dofs: Mapping[str, ca.SX],
        parameters: Mapping[str, ca.SX],
        *,
        previous: Symbols | None = None,
        velocity: ca.SX | None = None,
        where: str = "",
    ) -> None:
        self._kinematics = kinematics
        self.q = q
        self._dofs = dict(dofs)
        self._parameters = dict(parameters)
        self._previous = previous
        self._velocity = velocity
        self.where = where
        self._poses: dict[str, tuple[ca.SX, ca.SX]] = {}

    @property
    def kinematics(self) -> Kinematics:
        return self._kinematics

    @property
    def previous(self) -> Symbols:
        """Symbols of x_{k-1} (running constraints in the waypoints problem only)."""
        if self._previous is None:
            raise InvalidInputError(
                f"{self.where}: the previous configuration is only available to running "
                "constraints of the waypoints problem (use scope=Scope.WAYPOINTS)"
            )
        return self._previous

    @property
    def velocity(self) -> ca.SX:
        """Robot velocity q̇ (running constraints in the short-path problem only)."""
        if self._velocity is None:
            raise InvalidInputError(
                f"{self.where}: the velocity is only available to running constraints of "
                "the short-path problem (use scope=Scope.SHORT_PATH)"
            )
        return self._velocity

    def dof(self, name: str) -> ca.SX:
        """Manipulation dof block ``name`` (size,)."""
        if name not in self._dofs:
            raise InvalidInputError(
                f"unknown manipulation dof {name!r}; valid: {sorted(self._dofs)}"
            )
        return self._dofs[name]

    def param(self, name: str) -> ca.SX:
        """Measured parameter ``name`` (size,)."""
        if name not in self._parameters:
            raise InvalidInputError(
                f"unknown parameter {name!r}; valid: {sorted(self._parameters)}"
            )
        return self._parameters[name]

    def frame_pose(self, frame: str) -> tuple[ca.SX, ca.SX]:
        """World position (3,) and rotation (3, 3) of a kinematics frame."""
        if frame not in self._poses:
            try:
                function = self.kinematics.frame_pose_function(frame)
            except InvalidFrameError as error:
                raise InvalidInputError(str(error)) from None
            position, rotation = function(self.q)
            self._poses[frame] = (position, rotation)
        return self._poses[frame]

    def frame_position(self, frame: str) -> ca.SX:
        """World position (3,) of a kinematics frame [m]."""
        return self.frame_pose(frame)[0]

    def frame_rotation(self, frame: str) -> ca.SX:
        """Rotation (3, 3) from the frame's axes to world axes."""
        return self.frame_pose(frame)[1]
