r"""Frame features: positions, axes and relative poses of kinematics frames.

Each function takes the :class:`~secmpc_casadi.symbols.Symbols` of one configuration
and returns CasADi expressions, with :math:`{}^0p_f, {}^0R_f` the world position and
rotation of frame :math:`f`.
"""

from __future__ import annotations

import casadi as ca

from secmpc_casadi.exceptions import InvalidInputError
from secmpc_casadi.symbols import Symbols

_AXES = {"x": 0, "y": 1, "z": 2}


def position(symbols: Symbols, frame: str, relative_to: str | None = None) -> ca.SX:
    r"""Position of ``frame``'s origin (3,) [m].

    World: :math:`{}^0p_f`; relative to frame :math:`b`:
    :math:`{}^bp_f = {}^0R_b^\top ({}^0p_f - {}^0p_b)`, in :math:`b`'s axes.
    """
    world = symbols.frame_position(frame)
    if relative_to is None:
        return world
    base_position, base_rotation = symbols.frame_pose(relative_to)
    return base_rotation.T @ (world - base_position)


def axis(symbols: Symbols, frame: str, name: str = "z") -> ca.SX:
    r"""Unit axis ``name`` (``"x"``, ``"y"`` or ``"z"``) of ``frame`` in world axes:
    the column :math:`{}^0R_f e_i`."""
    if name not in _AXES:
        raise InvalidInputError(f"axis must be one of {sorted(_AXES)}, got {name!r}")
    return symbols.frame_rotation(frame)[:, _AXES[name]]


def relative_pose(symbols: Symbols, frame: str, relative_to: str) -> tuple[ca.SX, ca.SX]:
    r"""Pose of ``frame`` in ``relative_to``: :math:`({}^bp_f, {}^bR_f)` with
    :math:`{}^bR_f = {}^0R_b^\top {}^0R_f`."""
    rotation = symbols.frame_rotation(relative_to).T @ symbols.frame_rotation(frame)
    return position(symbols, frame, relative_to), rotation


def point_in_frame(symbols: Symbols, frame: str, point: ca.SX) -> ca.SX:
    r"""World coordinates of a point given in ``frame``: :math:`{}^0p_f + {}^0R_f\,p`."""
    frame_position, rotation = symbols.frame_pose(frame)
    return frame_position + rotation @ point
