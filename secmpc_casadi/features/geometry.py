r"""Vector and planar-pose features: scalar products, alignment, yaw rotations."""

from __future__ import annotations

import casadi as ca


def scalar_product(a: ca.SX, b: ca.SX) -> ca.SX:
    r""":math:`a^\top b`."""
    return ca.dot(a, b)


def alignment(a: ca.SX, b: ca.SX) -> ca.SX:
    r"""Misalignment of two unit vectors, :math:`1 - a^\top b \in [0, 2]`; zero when
    they point the same way. Use it as an equality, or as an inequality
    :math:`1 - a^\top b - (1 - \cos\theta_{max}) \le 0` for a cone."""
    return 1 - ca.dot(a, b)


def cross_2d(a: ca.SX, b: ca.SX) -> ca.SX:
    r"""Planar cross product :math:`a_x b_y - a_y b_x` of the first two entries: zero when
    the planar parts are parallel (alignment on a line)."""
    return a[0] * b[1] - a[1] * b[0]


def planar_direction(yaw: ca.SX) -> ca.SX:
    r"""Unit vector :math:`(\cos\psi, \sin\psi, 0)` of a yaw angle [rad]."""
    return ca.vertcat(ca.cos(yaw), ca.sin(yaw), 0)


def yaw_rotation(yaw: ca.SX) -> ca.SX:
    r"""Rotation about world z by ``yaw`` [rad], :math:`R_z(\psi)` (3, 3)."""
    c, s = ca.cos(yaw), ca.sin(yaw)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))
