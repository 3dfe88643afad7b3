r"""Signed distances between spheres, boxes, segments and capsules as CasADi expressions.

Every function takes CasADi ``SX``/``MX``/``DM`` inputs (or numpy arrays and floats,
converted to ``DM``) and returns a CasADi expression of the same kind, so the same code
builds symbolic constraints and evaluates numbers. Points and centres are column vectors
(3, 1) or flat length-3 arrays [m]; ``box_rotation`` (3, 3) maps box coordinates to world
coordinates; ``half_extents`` (3,) are the box half sizes [m] along its own axes.

Sign convention: a signed distance is positive when the shapes are apart, zero when they
touch and negative when they penetrate (minus the penetration depth).

Smoothing: each Euclidean norm is evaluated as

.. math::

    \|x\|_\varepsilon = \sqrt{\|x\|^2 + \varepsilon^2} - \varepsilon,

with :math:`\varepsilon` = :data:`DISTANCE_EPSILON` = 1 nm. It is zero at :math:`x = 0`,
differs from :math:`\|x\|` by less than :math:`\varepsilon` everywhere (by almost exactly
:math:`-\varepsilon` once :math:`\|x\| \gg \varepsilon`) and, unlike :math:`\|x\|`, has a
finite gradient at :math:`x = 0` (touching shapes, coincident centres, a point exactly on
a box face or on a segment). The remaining kinks are those of the exact distance (box
edges and medial planes inside a box, switches between closest features of two
segments); CasADi returns a one-sided derivative there, never NaN.
"""

from __future__ import annotations

import enum
from typing import Final, TypeAlias

import casadi as ca
import numpy as np
import numpy.typing as npt

from secmpc_casadi.exceptions import InvalidInputError
from secmpc_casadi.features.geometry import yaw_rotation

DISTANCE_EPSILON: Final[float] = 1e-9
r"""Smoothing length :math:`\varepsilon` [m] of :math:`\|x\|_\varepsilon` (module docstring)."""

PARALLEL_TOLERANCE: Final[float] = 1e-12
r"""Two segments with directions :math:`d_1, d_2` count as parallel in
:func:`capsule_capsule` when :math:`\|d_1\|^2\|d_2\|^2 - (d_1 \cdot d_2)^2 \le`
``PARALLEL_TOLERANCE`` :math:`\cdot\, \|d_1\|^2\|d_2\|^2`, i.e.
:math:`\sin^2\angle(d_1, d_2) \le 10^{-12}`."""

_DEGENERATE_LENGTH_SQUARED: Final[float] = 1e-24
"""Squared length [m^2] below which a segment is treated as a point (avoids 0 / 0)."""

Expression: TypeAlias = ca.SX | ca.MX | ca.DM
"""A CasADi expression (``DM`` when every input is numeric)."""

ExpressionLike: TypeAlias = ca.SX | ca.MX | ca.DM | npt.ArrayLike
"""A CasADi expression or anything numpy converts to a float array."""

_CASADI_TYPES: Final = (ca.SX, ca.MX, ca.DM)


class BoxFace(enum.StrEnum):
    """A face of a box, named by its outward normal in the box frame."""

    POSITIVE_X = "+x"
    NEGATIVE_X = "-x"
    POSITIVE_Y = "+y"
    NEGATIVE_Y = "-y"
    POSITIVE_Z = "+z"
    NEGATIVE_Z = "-z"

    @property
    def axis(self) -> int:
        """Index (0, 1, 2) of the box axis normal to the face."""
        return "xyz".index(self.value[1])

    @property
    def sign(self) -> float:
        """+1 for the face on the positive side of its axis, -1 otherwise."""
        return 1.0 if self.value[0] == "+" else -1.0


def _numeric_array(value: npt.ArrayLike, name: str) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise InvalidInputError(
            f"{name} must be a CasADi expression or a numeric array, got {value!r}"
        ) from error
    if not np.all(np.isfinite(array)):
        raise InvalidInputError(f"{name} must be finite, got {array}")
    return array


def _vector3(value: ExpressionLike, name: str) -> Expression:
    """A 3-vector as a CasADi column (3, 1); numeric input becomes ``DM``."""
    if isinstance(value, _CASADI_TYPES):
        if value.shape != (3, 1):
            raise InvalidInputError(
                f"{name} must be a column 3-vector of shape (3, 1), got shape {value.shape}"
            )
        return value
    array = _numeric_array(value, name)
    if array.shape not in ((3,), (3, 1)):
        raise InvalidInputError(f"{name} must have shape (3,) or (3, 1), got shape {array.shape}")
    return ca.DM(array.reshape(3, 1))


def _scalar(value: ExpressionLike, name: str) -> Expression:
    """A scalar as a CasADi (1, 1) expression."""
    if isinstance(value, _CASADI_TYPES):
        if value.shape != (1, 1):
            raise InvalidInputError(f"{name} must be a scalar (shape (1, 1)), got {value.shape}")
        return value
    array = _numeric_array(value, name)
    if array.size != 1 or array.ndim > 2:
        raise InvalidInputError(f"{name} must be a scalar, got shape {array.shape}")
    return ca.DM(float(array.reshape(())))


def _matrix3(value: ExpressionLike, name: str) -> Expression:
    """A 3 x 3 matrix as a CasADi expression."""
    if isinstance(value, _CASADI_TYPES):
        if value.shape != (3, 3):
            raise InvalidInputError(f"{name} must have shape (3, 3), got shape {value.shape}")
        return value
    array = _numeric_array(value, name)
    if array.shape != (3, 3):
        raise InvalidInputError(f"{name} must have shape (3, 3), got shape {array.shape}")
    return ca.DM(array)


def _box_face(face: BoxFace | str) -> BoxFace:
    try:
        return BoxFace(face)
    except ValueError:
        valid = ", ".join(repr(f.value) for f in BoxFace)
        raise InvalidInputError(f"Unknown box face {face!r}; valid faces: {valid}") from None


def _smooth_norm(vector: Expression) -> Expression:
    r""":math:`\|x\|_\varepsilon = \sqrt{\|x\|^2 + \varepsilon^2} - \varepsilon`."""
    return ca.sqrt(ca.sumsqr(vector) + DISTANCE_EPSILON**2) - DISTANCE_EPSILON


def _clamp_unit(value: Expression) -> Expression:
    return ca.fmin(ca.fmax(value, 0), 1)


def _point_in_box_frame(
    point: Expression, box_center: Expression, box_rotation: Expression
) -> Expression:
    r""":math:`\ell = R^\top (p - c)`: the point in box coordinates."""
    return box_rotation.T @ (point - box_center)


def sphere_sphere(
    center_a: ExpressionLike,
    radius_a: ExpressionLike,
    center_b: ExpressionLike,
    radius_b: ExpressionLike,
) -> Expression:
    r"""Signed distance between two spheres.

    .. math::

        d = \|c_a - c_b\|_\varepsilon - r_a - r_b.

    Args:
        center_a: Centre :math:`c_a` (3,) [m].
        radius_a: Radius :math:`r_a` [m].
        center_b: Centre :math:`c_b` (3,) [m].
        radius_b: Radius :math:`r_b` [m].

    Returns:
        Scalar signed distance [m].

    Raises:
        InvalidInputError: An input has the wrong shape or is not finite.
    """
    center_a = _vector3(center_a, "center_a")
    center_b = _vector3(center_b, "center_b")
    radius_a = _scalar(radius_a, "radius_a")
    radius_b = _scalar(radius_b, "radius_b")
    return _smooth_norm(center_a - center_b) - radius_a - radius_b


def point_box(
    point: ExpressionLike,
    box_center: ExpressionLike,
    box_rotation: ExpressionLike,
    half_extents: ExpressionLike,
) -> Expression:
    r"""Signed distance from a point to an oriented box.

    With :math:`\ell = R^\top (p - c)` the point in box coordinates and
    :math:`u = |\ell| - h` (elementwise) its offsets from the face planes,

    .. math::

        d = \big\|\max(u, 0)\big\|_\varepsilon + \min\big(\max_i u_i,\ 0\big).

    Outside the box the first term is the Euclidean distance to the box (C¹, smooth away
    from the regions where the closest feature switches between face, edge and corner) and
    the second is zero; inside, the first is zero and the second is minus the distance to
    the nearest face. Kinks remain on the box's medial planes inside (where the nearest
    face switches) and its edges; at the box centre and on a face the gradient is finite.

    Args:
        point: Point :math:`p` (3,) [m], world frame.
        box_center: Box centre :math:`c` (3,) [m], world frame.
        box_rotation: Rotation :math:`R` (3, 3) from box to world coordinates.
        half_extents: Half sizes :math:`h` (3,) [m] along the box axes.

    Returns:
        Scalar signed distance [m].

    Raises:
        InvalidInputError: An input has the wrong shape or is not finite.
    """
    point = _vector3(point, "point")
    box_center = _vector3(box_center, "box_center")
    box_rotation = _matrix3(box_rotation, "box_rotation")
    half_extents = _vector3(half_extents, "half_extents")
    offsets = ca.fabs(_point_in_box_frame(point, box_center, box_rotation)) - half_extents
    outside = _smooth_norm(ca.fmax(offsets, 0))
    inside = ca.fmin(ca.fmax(ca.fmax(offsets[0], offsets[1]), offsets[2]), 0)
    return outside + inside


def sphere_box(
    center: ExpressionLike,
    radius: ExpressionLike,
    box_center: ExpressionLike,
    box_rotation: ExpressionLike,
    half_extents: ExpressionLike,
) -> Expression:
    r"""Signed distance from a sphere to an oriented box: :math:`d = d_{\text{point-box}}(c)
    - r` (:func:`point_box`).

    Exact everywhere (outside, touching and penetrating): the sphere touches the box
    exactly when its centre lies on the boundary of the box dilated by :math:`r`, whose
    signed distance is the box's minus :math:`r`.

    Args:
        center: Sphere centre :math:`c` (3,) [m], world frame.
        radius: Sphere radius :math:`r` [m].
        box_center: Box centre (3,) [m], world frame.
        box_rotation: Rotation (3, 3) from box to world coordinates.
        half_extents: Half sizes (3,) [m] along the box axes.

    Returns:
        Scalar signed distance [m].

    Raises:
        InvalidInputError: An input has the wrong shape or is not finite.
    """
    radius = _scalar(radius, "radius")
    return point_box(center, box_center, box_rotation, half_extents) - radius


def _closest_on_segment(
    point: Expression, segment_a: Expression, segment_b: Expression
) -> Expression:
    direction = segment_b - segment_a
    length_squared = ca.fmax(ca.dot(direction, direction), _DEGENERATE_LENGTH_SQUARED)
    parameter = _clamp_unit(ca.dot(point - segment_a, direction) / length_squared)
    return segment_a + parameter * direction


def point_segment(
    point: ExpressionLike, segment_a: ExpressionLike, segment_b: ExpressionLike
) -> Expression:
    r"""Distance from a point to a segment.

    .. math::

        t = \operatorname{clamp}_{[0, 1]}\frac{(p - a)\cdot(b - a)}{\|b - a\|^2},
        \qquad d = \|p - a - t\,(b - a)\|_\varepsilon.

    A segment shorter than 1e-12 m is treated as the point ``segment_a``.

    Args:
        point: Point :math:`p` (3,) [m].
        segment_a: First end point :math:`a` (3,) [m].
        segment_b: Second end point :math:`b` (3,) [m].

    Returns:
        Scalar distance [m] (non-negative).

    Raises:
        InvalidInputError: An input has the wrong shape or is not finite.
    """
    point = _vector3(point, "point")
    segment_a = _vector3(segment_a, "segment_a")
    segment_b = _vector3(segment_b, "segment_b")
    return _smooth_norm(point - _closest_on_segment(point, segment_a, segment_b))


def sphere_capsule(
    center: ExpressionLike,
    radius: ExpressionLike,
    capsule_a: ExpressionLike,
    capsule_b: ExpressionLike,
    capsule_radius: ExpressionLike,
) -> Expression:
    r"""Signed distance from a sphere to a capsule (the points within
    :math:`r_{\text{capsule}}` of the segment :math:`[a, b]`).

    .. math::

        d = d_{\text{point-segment}}(c;\ a, b) - r - r_{\text{capsule}},

    with :math:`d_{\text{point-segment}}` from :func:`point_segment`.

    Args:
        center: Sphere centre :math:`c` (3,) [m].
        radius: Sphere radius :math:`r` [m].
        capsule_a: First end point :math:`a` (3,) [m] of the capsule axis.
        capsule_b: Second end point :math:`b` (3,) [m] of the capsule axis.
        capsule_radius: Capsule radius :math:`r_{\text{capsule}}` [m].

    Returns:
        Scalar signed distance [m].

    Raises:
        InvalidInputError: An input has the wrong shape or is not finite.
    """
    radius = _scalar(radius, "radius")
    capsule_radius = _scalar(capsule_radius, "capsule_radius")
    return point_segment(center, capsule_a, capsule_b) - radius - capsule_radius


def capsule_capsule(
    a0: ExpressionLike,
    a1: ExpressionLike,
    radius_a: ExpressionLike,
    b0: ExpressionLike,
    b1: ExpressionLike,
    radius_b: ExpressionLike,
) -> Expression:
    r"""Signed distance between two capsules, from the closest points of their axes.

    With :math:`d_1 = a_1 - a_0`, :math:`d_2 = b_1 - b_0`, :math:`r = a_0 - b_0` the
    closest points :math:`a_0 + s\,d_1` and :math:`b_0 + t\,d_2`,
    :math:`(s, t) \in [0, 1]^2`, are found as in Ericson, *Real-Time Collision Detection*
    §5.1.9: the unconstrained minimiser in :math:`s`, clamped,

    .. math::

        s_0 = \operatorname{clamp}_{[0,1]}
        \frac{(d_1\cdot d_2)(d_2\cdot r) - (d_1\cdot r)\|d_2\|^2}
        {\|d_1\|^2\|d_2\|^2 - (d_1\cdot d_2)^2}
        \quad(s_0 = 0 \text{ for parallel axes}),

    then :math:`t = \operatorname{clamp}_{[0,1]}\big(((d_1\cdot d_2)\,s_0 + d_2\cdot r)
    / \|d_2\|^2\big)`, then :math:`s = \operatorname{clamp}_{[0,1]}\big(((d_1\cdot d_2)\,t
    - d_1\cdot r) / \|d_1\|^2\big)` (which equals :math:`s_0` whenever :math:`t` was not
    clamped), and

    .. math::

        d = \|a_0 + s\,d_1 - b_0 - t\,d_2\|_\varepsilon - r_a - r_b.

    Parallel axes (:data:`PARALLEL_TOLERANCE`) and zero-length axes (a capsule that is a
    sphere) are handled without division by zero, so neither value nor gradient is NaN.

    Args:
        a0: First end point (3,) [m] of capsule A's axis.
        a1: Second end point (3,) [m] of capsule A's axis.
        radius_a: Radius :math:`r_a` [m] of capsule A.
        b0: First end point (3,) [m] of capsule B's axis.
        b1: Second end point (3,) [m] of capsule B's axis.
        radius_b: Radius :math:`r_b` [m] of capsule B.

    Returns:
        Scalar signed distance [m].

    Raises:
        InvalidInputError: An input has the wrong shape or is not finite.
    """
    a0 = _vector3(a0, "a0")
    a1 = _vector3(a1, "a1")
    b0 = _vector3(b0, "b0")
    b1 = _vector3(b1, "b1")
    radius_a = _scalar(radius_a, "radius_a")
    radius_b = _scalar(radius_b, "radius_b")
    direction_a = a1 - a0
    direction_b = b1 - b0
    offset = a0 - b0
    length_squared_a = ca.dot(direction_a, direction_a)
    length_squared_b = ca.dot(direction_b, direction_b)
    cross_term = ca.dot(direction_a, direction_b)
    projection_a = ca.dot(direction_a, offset)
    projection_b = ca.dot(direction_b, offset)
    denominator = length_squared_a * length_squared_b - cross_term**2
    parallel = denominator <= PARALLEL_TOLERANCE * length_squared_a * length_squared_b
    # Guard both branches of if_else: CasADi evaluates (and differentiates) both.
    safe_denominator = ca.if_else(parallel, 1, denominator)
    s_unconstrained = (cross_term * projection_b - projection_a * length_squared_b) / (
        safe_denominator
    )
    s_initial = ca.if_else(parallel, 0, _clamp_unit(s_unconstrained))
    t = _clamp_unit(
        (cross_term * s_initial + projection_b)
        / ca.fmax(length_squared_b, _DEGENERATE_LENGTH_SQUARED)
    )
    s = _clamp_unit(
        (cross_term * t - projection_a) / ca.fmax(length_squared_a, _DEGENERATE_LENGTH_SQUARED)
    )
    gap = offset + s * direction_a - t * direction_b
    return _smooth_norm(gap) - radius_a - radius_b


def point_on_box_face(
    point: ExpressionLike,
    box_center: ExpressionLike,
    box_rotation: ExpressionLike,
    half_extents: ExpressionLike,
    face: BoxFace | str,
    margin: ExpressionLike = 0.0,
) -> tuple[Expression, Expression]:
    r"""Constraint rows that put a point on one face of an oriented box.

    With :math:`\ell = R^\top (p - c)` the point in box coordinates, :math:`k` the axis
    normal to ``face``, :math:`\sigma = \pm 1` its side, :math:`(i, j)` the two other axes
    in increasing order and :math:`m` the margin:

    .. math::

        g_{\text{eq}} = \sigma\,\ell_k - h_k = 0,
        \qquad
        g_{\text{ineq}} = \begin{bmatrix}
            \ell_i - (h_i - m) \\ -\ell_i - (h_i - m) \\
            \ell_j - (h_j - m) \\ -\ell_j - (h_j - m)
        \end{bmatrix} \le 0.

    :math:`g_{\text{eq}}` is the signed offset of the point from the face plane along the
    outward normal (positive outside); :math:`g_{\text{ineq}} \le 0` keeps the point's
    in-plane coordinates inside the face rectangle shrunk by :math:`m` on every side.

    Args:
        point: Point :math:`p` (3,) [m], world frame.
        box_center: Box centre :math:`c` (3,) [m], world frame.
        box_rotation: Rotation :math:`R` (3, 3) from box to world coordinates.
        half_extents: Half sizes :math:`h` (3,) [m] along the box axes.
        face: One of ``"+x"``, ``"-x"``, ``"+y"``, ``"-y"``, ``"+z"``, ``"-z"`` (or a
            :class:`BoxFace`), in the box frame.
        margin: Distance :math:`m` [m] kept from the face's edges; a negative margin
            enlarges the rectangle.

    Returns:
        ``(equality (1, 1), inequality (4, 1))``.

    Raises:
        InvalidInputError: ``face`` is not a valid face, or an input has the wrong shape
            or is not finite.
    """
    box_face = _box_face(face)
    point = _vector3(point, "point")
    box_center = _vector3(box_center, "box_center")
    box_rotation = _matrix3(box_rotation, "box_rotation")
    half_extents = _vector3(half_extents, "half_extents")
    margin = _scalar(margin, "margin")
    local = _point_in_box_frame(point, box_center, box_rotation)
    normal_axis = box_face.axis
    equality = box_face.sign * local[normal_axis] - half_extents[normal_axis]
    rows = []
    for axis in (a for a in range(3) if a != normal_axis):
        limit = half_extents[axis] - margin
        rows += [local[axis] - limit, -local[axis] - limit]
    return equality, ca.vertcat(*rows)


def square_square(
    center_a: ExpressionLike,
    yaw_a: ExpressionLike,
    half_a: ExpressionLike,
    center_b: ExpressionLike,
    yaw_b: ExpressionLike,
    half_b: ExpressionLike,
    softness: float = 0.0,
) -> Expression:
    r"""Signed separation of two squares in the plane (e.g. cubes resting on a table),
    by the separating-axis theorem.

    Each square has a centre (its first two entries are used), a yaw :math:`\psi` and a
    half width :math:`h`; its axes are :math:`e_{1,2}` and its support function along a
    unit vector :math:`u` is :math:`\eta(u) = h\,(|u^\top e_1| + |u^\top e_2|)`. With
    :math:`\Delta = c_b - c_a`, every axis :math:`u` of either square gives a separation

    .. math::

        s(u) = |u^\top \Delta| - \eta_a(u) - \eta_b(u),
        \qquad
        d = \max_{u \in \{e^a_1, e^a_2, e^b_1, e^b_2\}} s(u).

    :math:`d` is exactly zero when the squares touch, equals their distance when the
    closest points are a corner of one and a side of the other, and is below the distance
    (by at most :math:`(1 - 1/\sqrt 2)` of it) when they are two corners. When they
    overlap it is minus the smallest penetration along these axes. For fixed yaws
    :math:`d` is a maximum of affine functions of each centre, so it is convex in it;
    with ``softness`` :math:`T > 0` the max (over the eight signed pieces
    :math:`\pm u^\top \Delta - \eta_a - \eta_b`) is smoothed as
    :math:`T \log \sum \exp(s_i / T)` (still convex), which is at most :math:`T \ln 8`
    above it and, near a switch between two axes, about :math:`T \ln 2`. The kinks left
    are those of :math:`|u^\top e_i|` in the yaws (axes aligned or perpendicular).

    Args:
        center_a: Centre :math:`c_a` (3,) [m] (its z is ignored).
        yaw_a: Yaw :math:`\psi_a` [rad] of square a.
        half_a: Half width :math:`h_a` [m].
        center_b: Centre :math:`c_b` (3,) [m] (its z is ignored).
        yaw_b: Yaw :math:`\psi_b` [rad].
        half_b: Half width :math:`h_b` [m].
        softness: Smoothing length :math:`T` [m] of the max; 0 (default) takes the
            exact max.

    Returns:
        Scalar signed separation [m].

    Raises:
        InvalidInputError: An input has the wrong shape or is not finite, or ``softness``
            is negative.
    """
    center_a = _vector3(center_a, "center_a")
    center_b = _vector3(center_b, "center_b")
    yaw_a, yaw_b = _scalar(yaw_a, "yaw_a"), _scalar(yaw_b, "yaw_b")
    half_a, half_b = _scalar(half_a, "half_a"), _scalar(half_b, "half_b")
    if not (np.isfinite(softness) and softness >= 0):
        raise InvalidInputError(f"softness must be a non-negative length, got {softness!r}")
    axes_a, axes_b = yaw_rotation(yaw_a)[:2, :2], yaw_rotation(yaw_b)[:2, :2]

    def support(u: Expression, axes: Expression, half: Expression) -> Expression:
        """η(u) = h (|uᵀe₁| + |uᵀe₂|), the square's reach along u."""
        return half * ca.sum1(ca.fabs(axes.T @ u))

    delta = center_b[:2] - center_a[:2]
    pieces = []
    for axes in (axes_a, axes_b):
        for i in (0, 1):
            u = axes[:, i]
            reach = support(u, axes_a, half_a) + support(u, axes_b, half_b)
            projection = ca.dot(u, delta)
            pieces += [projection - reach, -projection - reach]
    pieces = ca.vertcat(*pieces)
    if softness == 0:
        return ca.mmax(pieces)
    return softness * ca.logsumexp(pieces / softness)
