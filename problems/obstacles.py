r"""Obstacles of the manipulation tasks: a sphere and a stick, and clearance constraints.

An obstacle is a task parameter, measured every cycle, and placed far below the table
when there is none, so that its constraints never bind:

- ``obstacle``: a sphere :math:`(c, r)`, 4 numbers ``(x, y, z, radius)``;
- ``obstacle_stick``: a stick held into the scene by the experimenter, a capsule around
  the segment :math:`[a, b]` with radius :math:`r`, 7 numbers ``(a, b, radius)``.

The clearance constraints keep every collision sphere :math:`(c_k, r_k)` of a
:class:`~secmpc_casadi.collision.CollisionModel` (and any extra sphere, such as a carried
box) a margin :math:`m` from the obstacle:

.. math::

    m - d_k \le 0, \qquad d_k = \|c_k - c\| - r_k - r \ \text{(sphere)}, \quad
    d_k = d_{[a, b]}(c_k) - r_k - r \ \text{(stick)}

from the table top :math:`z = 0`, :math:`m - (c_{k,z} - r_k) \le 0`, and from a cube on
the table given by a pose parameter ``(x, y, z, yaw)``, :math:`m - d_k \le 0` with
:math:`d_k` the sphere–box distance.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

import secmpc_casadi as sm

#: An obstacle sphere that never matters (far below the table).
NO_OBSTACLE = np.array([0.0, 0.0, -10.0, 0.01])
#: An obstacle stick that never matters (far below the table).
NO_OBSTACLE_STICK = np.array([0.0, 0.0, -10.0, 0.1, 0.0, -10.0, 0.01])

SPHERE_PARAMETER = sm.Parameter("obstacle", 4, "obstacle sphere centre x, y, z and radius [m]")
STICK_PARAMETER = sm.Parameter(
    "obstacle_stick", 7, "obstacle stick: segment end a (3), end b (3) [m], radius [m]"
)


def sphere_clearance(
    model: sm.CollisionModel, margin: float, name: str = "arm_clear_of_obstacle"
) -> sm.Constraint:
    """Every sphere of ``model`` at least ``margin`` [m] from the ``obstacle`` sphere
    (short path only)."""
    distance = model.sphere_distances_function()

    def rows(s) -> ca.SX:
        obstacle = s.param("obstacle")
        return margin - distance(s.q, obstacle[:3], obstacle[3])

    return sm.inequality(name, rows, scope=sm.Scope.SHORT_PATH)


def stick_clearance(
    model: sm.CollisionModel, margin: float, name: str = "arm_clear_of_obstacle_stick"
) -> sm.Constraint:
    """Every sphere of ``model`` at least ``margin`` [m] from the ``obstacle_stick``
    capsule (short path only)."""
    distance = model.capsule_distances_function()

    def rows(s) -> ca.SX:
        stick = s.param("obstacle_stick")
        return margin - distance(s.q, stick[:3], stick[3:6], stick[6])

    return sm.inequality(name, rows, scope=sm.Scope.SHORT_PATH)


def point_stick_clearance(s, centre: ca.SX, radius: float, margin: float) -> ca.SX:
    """The row ``margin - d`` of a sphere ``(centre, radius)`` (an expression of the
    symbols ``s``, e.g. a carried box) against the ``obstacle_stick`` capsule."""
    stick = s.param("obstacle_stick")
    return margin - sm.distances.sphere_capsule(centre, radius, stick[:3], stick[3:6], stick[6])


def table_clearance(
    model: sm.CollisionModel, margin: float, name: str = "arm_above_table", scope=sm.Scope.BOTH
) -> sm.Constraint:
    """Every sphere of ``model`` at least ``margin`` [m] above the table top z = 0
    (by default imposed at the waypoints too: a waypoint the short path may not reach
    would stall the robot)."""
    centres = model.centers_function()
    radii = ca.DM(model.radii)

    def rows(s) -> ca.SX:
        return margin - (centres(s.q)[2, :].T - radii)

    return sm.inequality(name, rows, scope=scope)


def cube_clearance(
    model: sm.CollisionModel,
    margin: float,
    parameter: str,
    half: float,
    name: str,
    scope: sm.Scope = sm.Scope.SHORT_PATH,
) -> sm.Constraint:
    """Every sphere of ``model`` at least ``margin`` [m] from the cube of half width
    ``half`` at the pose parameter ``parameter`` (x, y, z, yaw) (by default in the short
    path only)."""
    distance = model.box_distances_function()

    def rows(s) -> ca.SX:
        pose = s.param(parameter)
        return margin - distance(s.q, pose[:3], sm.geometry.yaw_rotation(pose[3]), [half] * 3)

    return sm.inequality(name, rows, scope=scope)
