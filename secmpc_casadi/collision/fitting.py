r"""Sphere fitting: a few spheres along a link's principal axis that cover its surface.

Fitting procedure (:func:`fit_link_spheres`, used by
:meth:`~secmpc_casadi.collision.model.CollisionModel.from_urdf`):

1. **Surface.** Every ``<collision>`` element of the link becomes triangles in the link
   frame (:mod:`secmpc_casadi.collision.meshes`): STL meshes (binary or ASCII,
   :func:`~secmpc_casadi.collision.meshes.read_stl`) scaled by the mesh ``scale``,
   boxes as their 12 faces, cylinders as a circumscribed 24-sided prism and spheres as a
   circumscribed polyhedron (both contain the true primitive), each moved by the
   collision ``<origin>`` (:math:`v \mapsto R_{rpy}\, v + t_{xyz}`). Triangles are split
   at the midpoint of their longest edge until every edge is at most ``max_edge_length``
   (2 cm by default), so that no triangle spans several spheres.
2. **Axis.** With :math:`\bar v` the mean of the :math:`N` vertices :math:`v_i`, the
   principal axis :math:`a` is the first right singular vector of the centred vertices
   :math:`[v_i - \bar v]` (PCA), signed so its largest component is positive. The
   vertices' axial coordinates :math:`t_i = a \cdot (v_i - \bar v)` span
   :math:`[t_{\min}, t_{\max}]`.
3. **Centres.** That span is cut into :math:`K` (``num_spheres``) slabs of equal width
   :math:`w = (t_{\max} - t_{\min}) / K`; sphere :math:`k` is centred on the axis at the
   middle of slab :math:`k`: :math:`c_k = \bar v + (t_{\min} + (k + \tfrac12) w)\, a`.
4. **Assignment.** Each triangle is assigned to the sphere whose centre is nearest to the
   triangle's centroid (all centres lie on the axis, so that is the slab holding the
   centroid's axial coordinate); each vertex that belongs to no triangle is assigned the
   same way by its own position.
5. **Radii.** :math:`r_k = \max \|v - c_k\|` over the vertices of everything assigned to
   sphere :math:`k`, plus ``padding``. A sphere is convex, so it then contains each of its
   triangles whole: the union of the spheres covers every vertex **and** the whole
   triangulated surface, with no tolerance (the solid's interior is covered only where
   the spheres reach it; an obstacle reaching into the link crosses the surface first).
   Slabs that receive nothing (a gap along the axis) get no sphere, so a link may have
   fewer than :math:`K` spheres.

The result of each link's fit is kept in
:attr:`~secmpc_casadi.collision.model.CollisionModel.fit_report` (:class:`LinkFit`: the
vertices and triangles used and the largest distance by which a vertex lies outside every
sphere, zero up to rounding).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from secmpc_casadi.exceptions import InvalidInputError


@dataclass(frozen=True, eq=False)
class LinkFit:
    """Outcome of fitting spheres to one link (:attr:`.CollisionModel.fit_report`)."""

    link: str
    """URDF link (and frame) name."""
    vertices: np.ndarray = field(repr=False)
    """Vertices (N, 3) [m] in the link frame that the spheres cover (refined surface)."""
    triangles: np.ndarray = field(repr=False)
    """Triangles (M, 3) as indices into :attr:`vertices`; each lies inside one sphere."""
    num_spheres: int
    """Spheres the link received (at most the number requested)."""
    max_uncovered_distance: float
    """:func:`max_uncovered_distance` of :attr:`vertices` [m]: 0 up to rounding."""

    @property
    def num_vertices(self) -> int:
        """Number of vertices the fit covered."""
        return int(self.vertices.shape[0])


def finite_array(value: npt.ArrayLike, name: str) -> np.ndarray:
    """Convert a value to a finite float array.

    Args:
        value: Array-like input.
        name: The argument's name, for the error message.

    Returns:
        ``value`` as a float array of its own shape.

    Raises:
        InvalidInputError: ``value`` is not numeric, or not finite.
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise InvalidInputError(f"{name} must be a numeric array, got {value!r}") from error
    if not np.all(np.isfinite(array)):
        raise InvalidInputError(f"{name} must be finite, got {array}")
    return array


def positive_integer(value: object, name: str) -> int:
    """Check that a value is an integer >= 1 (``bool`` excluded).

    Args:
        value: The value.
        name: The argument's name, for the error message.

    Returns:
        ``value`` as an ``int``.

    Raises:
        InvalidInputError: ``value`` is not an integer >= 1.
    """
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise InvalidInputError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def _points(vertices: npt.ArrayLike, name: str = "vertices") -> np.ndarray:
    points = finite_array(vertices, name)
    if points.ndim != 2 or points.shape[1] != 3 or points.shape[0] < 1:
        raise InvalidInputError(f"{name} must have shape (N, 3) with N >= 1, got {points.shape}")
    return points


def max_uncovered_distance(
    points: npt.ArrayLike, centers: npt.ArrayLike, radii: npt.ArrayLike
) -> float:
    r"""Largest distance by which a point lies outside every sphere.

    .. math::

        \delta = \max\Big(0,\ \max_i \min_k \big(\|p_i - c_k\| - r_k\big)\Big).

    Args:
        points: Points (N, 3) [m].
        centers: Sphere centres (K, 3) [m], same frame as ``points``, K >= 1.
        radii: Sphere radii (K,) [m].

    Returns:
        :math:`\delta` [m]; 0 when every point is inside some sphere.

    Raises:
        InvalidInputError: Inputs of the wrong shape.
    """
    points = _points(points, "points")
    centers = _points(centers, "centers")
    radii = finite_array(radii, "radii")
    if radii.shape != (centers.shape[0],):
        raise InvalidInputError(
            f"radii must have shape ({centers.shape[0]},) to match centers, got {radii.shape}"
        )
    gaps = np.linalg.norm(points[:, None, :] - centers[None, :, :], axis=2) - radii
    return float(max(0.0, gaps.min(axis=1).max()))


def fit_link_spheres(
    vertices: npt.ArrayLike,
    num_spheres: int,
    *,
    triangles: npt.ArrayLike | None = None,
) -> list[tuple[np.ndarray, float]]:
    r"""Fit spheres along the principal axis of a point cloud so that they cover it.

    Steps 2 to 5 of the module docstring: PCA axis, ``num_spheres`` equal slabs along
    it, one sphere centred on the axis per slab, each item (triangle by its centroid, or
    a vertex in no triangle) assigned to the nearest centre, radius the largest distance
    from the centre to an assigned vertex. Every vertex is inside some sphere and, when
    ``triangles`` are given, every triangle lies entirely inside one sphere.

    Args:
        vertices: Points (N, 3), N >= 1, e.g. a link's mesh vertices in its frame [m].
        num_spheres: Number of slabs K >= 1 (spheres returned: at most K, fewer when
            some slabs hold nothing).
        triangles: Optional triangles (M, 3) as integer indices into ``vertices``;
            vertices they reference are covered through their triangles.

    Returns:
        ``[(center (3,), radius), ...]`` ordered along the axis, in the frame of
        ``vertices`` [m].

    Raises:
        InvalidInputError: ``vertices`` is not (N, 3) and finite, ``num_spheres`` is not
            an integer >= 1, or ``triangles`` is not (M, 3) of valid indices.
    """
    points = _points(vertices)
    num_slabs = positive_integer(num_spheres, "num_spheres")
    items = _fit_items(points.shape[0], triangles)
    mean = points.mean(axis=0)
    centred = points - mean
    if np.allclose(centred, 0.0):
        axis = np.array([1.0, 0.0, 0.0])
    else:
        axis = np.linalg.svd(centred, full_matrices=False)[2][0]
        axis = axis if axis[np.argmax(np.abs(axis))] > 0 else -axis
    coordinates = centred @ axis
    low, high = float(coordinates.min()), float(coordinates.max())
    width = (high - low) / num_slabs
    centers = mean + (low + (np.arange(num_slabs) + 0.5) * width)[:, None] * axis
    item_coordinates = coordinates[items].mean(axis=1)  # centroid's axial coordinate
    if width > 0:
        slabs = np.clip(np.floor((item_coordinates - low) / width), 0, num_slabs - 1)
    else:
        slabs = np.zeros(len(items))
    slabs = slabs.astype(int)
    spheres = []
    for slab in range(num_slabs):
        assigned = np.unique(items[slabs == slab])
        if assigned.size == 0:
            continue
        radius = float(np.linalg.norm(points[assigned] - centers[slab], axis=1).max())
        spheres.append((centers[slab].copy(), radius))
    return spheres


def _fit_items(num_points: int, triangles: npt.ArrayLike | None) -> np.ndarray:
    """Index triples (M', 3): the triangles, then each vertex in no triangle (repeated)."""
    if triangles is None:
        return np.repeat(np.arange(num_points)[:, None], 3, axis=1)
    indices = np.asarray(triangles)
    if (
        indices.ndim != 2
        or indices.shape[1] != 3
        or not np.issubdtype(indices.dtype, np.integer)
        or (indices.size and (indices.min() < 0 or indices.max() >= num_points))
    ):
        raise InvalidInputError(
            f"triangles must be an integer array (M, 3) of indices in [0, {num_points}), "
            f"got dtype {indices.dtype} and shape {indices.shape}"
        )
    loose = np.setdiff1d(np.arange(num_points), indices)
    return np.concatenate([indices, np.repeat(loose[:, None], 3, axis=1)]).astype(int)
