r"""Collision proxies: spheres fitted along robot links, and their distances as CasADi functions.

A :class:`CollisionModel` approximates each link by a few spheres rigidly attached to the
link's frame; a sphere's world centre is :math:`c = p_f(q) + R_f(q)\, c^f` with
:math:`(p_f, R_f)` the frame pose of :meth:`Kinematics.frame_pose_function` and
:math:`c^f` the centre in the frame. Distances to obstacles (boxes, spheres, capsules)
are then one signed distance per sphere (:mod:`secmpc_casadi.features.distances`).

Fitting procedure (:func:`fit_link_spheres`, used by :meth:`CollisionModel.from_urdf`):

1. **Surface.** Every ``<collision>`` element of the link becomes triangles in the link
   frame: STL meshes (binary or ASCII, :func:`read_stl`) scaled by the mesh ``scale``,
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

The result of each link's fit is kept in :attr:`CollisionModel.fit_report`
(:class:`LinkFit`: the vertices and triangles used and the largest distance by which a
vertex lies outside every sphere, zero up to rounding).
"""

from __future__ import annotations

import difflib
import os
import re
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Final

import casadi as ca
import numpy as np
import numpy.typing as npt

from secmpc_casadi.exceptions import InvalidFrameError, InvalidInputError
from secmpc_casadi.features.distances import sphere_box, sphere_capsule, sphere_sphere
from secmpc_casadi.kinematics import FUNCTION_OPTIONS, Kinematics
from secmpc_casadi.robots import resolve_package_uri

DEFAULT_SPHERES_PER_LINK: Final[int] = 3
"""Spheres per link in :meth:`CollisionModel.from_urdf` when not given for that link."""

DEFAULT_MAX_EDGE_LENGTH: Final[float] = 0.02
"""Longest triangle edge [m] kept when :meth:`CollisionModel.from_urdf` refines a mesh."""

CYLINDER_SIDES: Final[int] = 24
"""Sides of the prism that replaces a URDF ``<cylinder>`` (circumscribed, so it contains
the cylinder)."""

_STL_HEADER_BYTES: Final = 80
_STL_RECORD_DTYPE: Final = np.dtype(
    [("normal", "<f4", (3,)), ("vertices", "<f4", (3, 3)), ("attribute", "<u2")]
)  # 50 bytes per triangle, unpadded
_STL_VERTEX_PATTERN: Final = re.compile(
    rb"^\s*vertex\s+(\S+)\s+(\S+)\s+(\S+)\s*$", re.MULTILINE | re.IGNORECASE
)


@dataclass(frozen=True, eq=False)
class Sphere:
    """A collision sphere rigidly attached to a frame."""

    frame: str
    """Name of the frame the sphere moves with (a :attr:`Kinematics.frame_names` entry)."""
    center: np.ndarray
    """Centre (3,) [m] in ``frame`` coordinates (stored read-only)."""
    radius: float
    """Radius [m], finite and non-negative."""

    def __post_init__(self) -> None:
        if not isinstance(self.frame, str) or not self.frame:
            raise InvalidInputError(f"Sphere frame must be a non-empty string, got {self.frame!r}")
        center = _finite_array(self.center, "center").copy()
        if center.shape == (3, 1):
            center = center.reshape(3)
        if center.shape != (3,):
            raise InvalidInputError(f"Sphere center must have shape (3,), got {center.shape}")
        center.flags.writeable = False
        object.__setattr__(self, "center", center)
        radius = _finite_array(self.radius, "radius")
        if radius.shape != () or radius < 0:
            raise InvalidInputError(
                f"Sphere radius must be a non-negative scalar [m], got {self.radius!r}"
            )
        object.__setattr__(self, "radius", float(radius))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Sphere):
            return NotImplemented
        return (
            self.frame == other.frame
            and np.array_equal(self.center, other.center)
            and self.radius == other.radius
        )

    def __hash__(self) -> int:
        return hash((self.frame, tuple(self.center), self.radius))


@dataclass(frozen=True, eq=False)
class LinkFit:
    """Outcome of fitting spheres to one link (:attr:`CollisionModel.fit_report`)."""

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


def _finite_array(value: npt.ArrayLike, name: str) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise InvalidInputError(f"{name} must be a numeric array, got {value!r}") from error
    if not np.all(np.isfinite(array)):
        raise InvalidInputError(f"{name} must be finite, got {array}")
    return array


def _positive_int(value: object, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise InvalidInputError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def _points(vertices: npt.ArrayLike, name: str = "vertices") -> np.ndarray:
    points = _finite_array(vertices, name)
    if points.ndim != 2 or points.shape[1] != 3 or points.shape[0] < 1:
        raise InvalidInputError(f"{name} must have shape (N, 3) with N >= 1, got {points.shape}")
    return points


def read_stl(path: str | os.PathLike[str]) -> np.ndarray:
    """Read the triangles of an STL file, binary or ASCII.

    A file whose size is exactly ``84 + 50 * count`` bytes (``count`` the little-endian
    ``uint32`` after the 80-byte header) is read as binary, 50-byte records of normal,
    three vertices (``float32``) and an attribute word; anything else must be ASCII
    (``solid ... facet ... vertex x y z ...``), whose ``vertex`` lines are read three by
    three. Normals are ignored.

    Args:
        path: STL file.

    Returns:
        Triangle corners (M, 3, 3): ``[triangle, corner, xyz]``, in the file's units.

    Raises:
        InvalidInputError: The file does not exist or is not a valid STL file.
    """
    path = Path(path)
    if not path.is_file():
        raise InvalidInputError(f"STL file not found: {os.fspath(path)!r}")
    data = path.read_bytes()
    if len(data) >= _STL_HEADER_BYTES + 4:
        count = int(np.frombuffer(data, "<u4", 1, _STL_HEADER_BYTES)[0])
        if len(data) == _STL_HEADER_BYTES + 4 + count * _STL_RECORD_DTYPE.itemsize:
            records = np.frombuffer(data, _STL_RECORD_DTYPE, count, _STL_HEADER_BYTES + 4)
            return _finite_stl(records["vertices"].astype(float), path)
    if not data.lstrip().lower().startswith(b"solid"):
        raise InvalidInputError(
            f"{os.fspath(path)!r} is neither a binary STL file (size {len(data)} bytes does "
            f"not match its triangle count) nor an ASCII one (no leading 'solid')"
        )
    try:
        values = np.array(_STL_VERTEX_PATTERN.findall(data), dtype=float)
    except ValueError as error:
        raise InvalidInputError(
            f"ASCII STL file {os.fspath(path)!r} has a non-numeric vertex"
        ) from error
    if values.size == 0 or len(values) % 3:
        raise InvalidInputError(
            f"ASCII STL file {os.fspath(path)!r} has {len(values)} vertex lines; "
            f"expected a positive multiple of 3"
        )
    return _finite_stl(values.reshape(-1, 3, 3), path)


def _finite_stl(corners: np.ndarray, path: Path) -> np.ndarray:
    if not np.all(np.isfinite(corners)):
        raise InvalidInputError(f"STL file {os.fspath(path)!r} has non-finite vertices")
    return corners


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
    radii = _finite_array(radii, "radii")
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
    num_slabs = _positive_int(num_spheres, "num_spheres")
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


def _subdivide_triangles(corners: np.ndarray, max_edge_length: float) -> np.ndarray:
    """Split triangles (M, 3, 3) at their longest edge's midpoint until edges <= max."""
    finished = []
    pending = corners
    while len(pending):
        edges = np.linalg.norm(pending - np.roll(pending, -1, axis=1), axis=2)  # k -> k+1
        small = edges.max(axis=1) <= max_edge_length
        finished.append(pending[small])
        pending = pending[~small]
        longest = edges[~small].argmax(axis=1)
        order = (longest[:, None] + np.arange(3)) % 3  # longest edge becomes corners 0 -> 1
        rolled = np.take_along_axis(pending, order[:, :, None], axis=1)
        first, second, opposite = rolled[:, 0], rolled[:, 1], rolled[:, 2]
        middle = 0.5 * (first + second)
        pending = np.concatenate(
            [
                np.stack([first, middle, opposite], axis=1),
                np.stack([middle, second, opposite], axis=1),
            ]
        )
    return np.concatenate(finished) if finished else corners


def _rotation_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    r"""URDF convention :math:`R = R_z(\text{yaw})\, R_y(\text{pitch})\, R_x(\text{roll})`."""
    cr, sr, cp, sp, cy, sy = (f(a) for a in (roll, pitch, yaw) for f in (np.cos, np.sin))
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _box_triangles(size: np.ndarray) -> np.ndarray:
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * size / 2
    faces = [
        (0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5),  # -x, +x
        (0, 4, 5), (0, 5, 1), (2, 3, 7), (2, 7, 6),  # -y, +y
        (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3),  # -z, +z
    ]  # fmt: skip
    return corners[np.array(faces)]


def _cylinder_triangles(radius: float, length: float) -> np.ndarray:
    """Prism whose sides are tangent to the cylinder (vertex radius r / cos(pi / n))."""
    angles = 2 * np.pi * np.arange(CYLINDER_SIDES) / CYLINDER_SIDES
    ring = radius / np.cos(np.pi / CYLINDER_SIDES) * np.stack([np.cos(angles), np.sin(angles)], 1)
    bottom = np.column_stack([ring, np.full(CYLINDER_SIDES, -length / 2)])
    top = np.column_stack([ring, np.full(CYLINDER_SIDES, length / 2)])
    following = np.roll(np.arange(CYLINDER_SIDES), -1)
    bottom_center = np.broadcast_to([0.0, 0.0, -length / 2], bottom.shape)
    top_center = np.broadcast_to([0.0, 0.0, length / 2], top.shape)
    return np.concatenate(
        [
            np.stack([bottom, bottom[following], top[following]], axis=1),
            np.stack([bottom, top[following], top], axis=1),
            np.stack([bottom_center, bottom[following], bottom], axis=1),
            np.stack([top_center, top, top[following]], axis=1),
        ]
    )


def _sphere_triangles(radius: float) -> np.ndarray:
    """Twice-refined octahedron, scaled so every face plane is at least ``radius`` away."""
    unit = np.eye(3)
    corners = np.array(
        [[sx * unit[0], sy * unit[1], sz * unit[2]] for sx in (-1, 1) for sy in (-1, 1)
         for sz in (-1, 1)]
    )  # fmt: skip
    for _ in range(2):
        a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
        ab, bc, ca_ = (a + b) / 2, (b + c) / 2, (c + a) / 2
        corners = np.concatenate(
            [np.stack(t, axis=1) for t in ((a, ab, ca_), (ab, b, bc), (ca_, bc, c), (ab, bc, ca_))]
        )
        corners /= np.linalg.norm(corners, axis=2, keepdims=True)
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    plane_distance = np.abs(np.einsum("ij,ij->i", normals, corners[:, 0])).min()
    return corners * (radius / plane_distance)


def _floats(
    element: ET.Element, attribute: str, count: int, default: str | None = None
) -> np.ndarray:
    text = element.get(attribute, default)
    try:
        values = np.array(text.split(), dtype=float)
    except (AttributeError, ValueError):
        values = np.array([])
    if values.shape != (count,) or not np.all(np.isfinite(values)):
        raise InvalidInputError(
            f"URDF <{element.tag}> attribute {attribute!r} must hold {count} finite numbers, "
            f"got {text!r}"
        )
    return values


def _mesh_path(filename: str, urdf_directory: Path) -> Path:
    if filename.startswith("package://"):
        return resolve_package_uri(filename)
    if filename.startswith("file://"):
        return Path(filename[len("file://") :])
    path = Path(filename)
    return path if path.is_absolute() else urdf_directory / path


def _collision_triangles(
    collision: ET.Element, link: str, urdf_directory: Path
) -> np.ndarray | None:
    """Triangles (M, 3, 3) of one ``<collision>`` in the link frame; None (warned) if unusable."""
    origin = collision.find("origin")
    translation = np.zeros(3) if origin is None else _floats(origin, "xyz", 3, "0 0 0")
    rpy = np.zeros(3) if origin is None else _floats(origin, "rpy", 3, "0 0 0")
    geometry = collision.find("geometry")
    shape = None if geometry is None or len(geometry) == 0 else geometry[0]
    if shape is None:
        warnings.warn(f"Link {link!r}: <collision> without geometry skipped", stacklevel=4)
        return None
    if shape.tag == "mesh":
        path = _mesh_path(shape.get("filename", ""), urdf_directory)
        if path.suffix.lower() != ".stl" or not path.is_file():
            problem = "is not an STL file" if path.is_file() else "does not exist"
            warnings.warn(
                f"Link {link!r}: collision mesh {os.fspath(path)!r} {problem}; skipped",
                stacklevel=4,
            )
            return None
        scale_count = 1 if len(shape.get("scale", "1 1 1").split()) == 1 else 3
        scale = _floats(shape, "scale", scale_count, "1 1 1")
        corners = read_stl(path) * scale
        if len(corners) == 0:
            warnings.warn(
                f"Link {link!r}: collision mesh {os.fspath(path)!r} has no triangles; skipped",
                stacklevel=4,
            )
            return None
    elif shape.tag == "box":
        corners = _box_triangles(_floats(shape, "size", 3))
    elif shape.tag == "cylinder":
        corners = _cylinder_triangles(
            float(_floats(shape, "radius", 1)[0]), float(_floats(shape, "length", 1)[0])
        )
    elif shape.tag == "sphere":
        corners = _sphere_triangles(float(_floats(shape, "radius", 1)[0]))
    else:
        warnings.warn(
            f"Link {link!r}: unsupported collision geometry <{shape.tag}> skipped "
            f"(supported: mesh (STL), box, cylinder, sphere)",
            stacklevel=4,
        )
        return None
    return corners @ _rotation_from_rpy(*rpy).T + translation


def _link_triangles(element: ET.Element, link: str, urdf_directory: Path) -> np.ndarray | None:
    """Triangles (M, 3, 3) of all of a link's ``<collision>`` elements; None (warned) if none
    is usable."""
    pieces = []
    for collision in element.findall("collision"):
        corners = _collision_triangles(collision, link, urdf_directory)
        if corners is not None:
            pieces.append(corners)
    if not pieces:
        # stacklevel: warn -> _link_triangles -> from_urdf -> the caller of from_urdf
        warnings.warn(f"Link {link!r} has no usable collision geometry; skipped", stacklevel=3)
        return None
    return np.concatenate(pieces)


def _require_frame(kinematics: Kinematics, frame: str) -> None:
    if frame in kinematics.frame_names:
        return
    close = difflib.get_close_matches(str(frame), kinematics.frame_names, n=3)
    hint = f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
    raise InvalidFrameError(
        f"Unknown frame {frame!r}.{hint} Valid frames: {', '.join(kinematics.frame_names)}"
    )


class CollisionModel:
    r"""Spheres attached to a robot's frames, with their world centres and distances.

    Build it from a URDF's collision geometry with :meth:`from_urdf`, or from explicit
    :class:`Sphere` objects, and extend it with :meth:`add_sphere` (e.g. a hand-held
    stick). Each ``*_function`` method builds a new named :class:`casadi.Function` (SX,
    :data:`secmpc_casadi.kinematics.FUNCTION_OPTIONS`); build once and reuse.

    Example:
        >>> from secmpc_casadi.robots import example_robot_urdf
        >>> urdf = example_robot_urdf("panda")
        >>> kinematics = Kinematics.from_urdf(urdf)
        >>> model = CollisionModel.from_urdf(urdf, kinematics, spheres_per_link=3)
        >>> distances = model.box_distances_function()
        >>> d = distances(kinematics.neutral(), [0.5, 0, 0.1], np.eye(3), [0.1, 0.1, 0.1])
    """

    def __init__(self, kinematics: Kinematics, spheres: Sequence[Sphere] = ()) -> None:
        """Attach spheres to the frames of ``kinematics``.

        Args:
            kinematics: Kinematics whose frames the spheres move with.
            spheres: The spheres; an empty model is valid (its functions have no rows).

        Raises:
            InvalidInputError: An entry of ``spheres`` is not a :class:`Sphere`.
            InvalidFrameError: A sphere's frame is not in ``kinematics.frame_names``.
        """
        self._kinematics = kinematics
        self._spheres: list[Sphere] = []
        self._fit_report: Mapping[str, LinkFit] = MappingProxyType({})
        for sphere in spheres:
            if not isinstance(sphere, Sphere):
                raise InvalidInputError(f"spheres must hold Sphere objects, got {sphere!r}")
            _require_frame(kinematics, sphere.frame)
            self._spheres.append(sphere)

    @classmethod
    def from_urdf(
        cls,
        urdf_path: str | os.PathLike[str],
        kinematics: Kinematics,
        spheres_per_link: int | Mapping[str, int] = DEFAULT_SPHERES_PER_LINK,
        links: Sequence[str] | None = None,
        padding: float = 0.0,
        *,
        max_edge_length: float = DEFAULT_MAX_EDGE_LENGTH,
    ) -> CollisionModel:
        """Fit spheres to the ``<collision>`` geometry of a URDF's links.

        The procedure is the module docstring's. Collision elements that cannot be used
        (a non-STL or missing mesh file, an unknown geometry tag) are skipped with a
        :class:`UserWarning`; a link left without any geometry is skipped likewise.

        Args:
            urdf_path: URDF file, e.g. ``example_robot_urdf("panda")``. Mesh URIs
                ``package://`` are resolved by :func:`secmpc_casadi.robots.resolve_package_uri`,
                relative paths against the URDF's directory.
            kinematics: Kinematics of the same URDF; each link's frame is the frame named
                like the link.
            spheres_per_link: Slabs per link (>= 1): one count for all links, or a mapping
                link -> count (links not in it get :data:`DEFAULT_SPHERES_PER_LINK`).
            links: Links to fit, in this order; ``None`` fits every link that has
                ``<collision>`` elements, in URDF order.
            padding: Added to every fitted radius [m], >= 0.
            max_edge_length: Longest triangle edge [m] after refinement (step 1), > 0.

        Returns:
            The model; :attr:`fit_report` holds one :class:`LinkFit` per fitted link.

        Raises:
            InvalidInputError: The URDF is missing or malformed, a listed link has no
                ``<collision>`` element, a mapping names a link that is not fitted, or a
                count, ``padding`` or ``max_edge_length`` is out of range.
            InvalidFrameError: A listed link is not in the URDF, or a link's frame is not
                in ``kinematics.frame_names`` (the message lists the valid names).
        """
        urdf_path = Path(urdf_path)
        if not urdf_path.is_file():
            raise InvalidInputError(f"URDF file not found: {os.fspath(urdf_path)!r}")
        padding_value = _finite_array(padding, "padding")
        if padding_value.shape != () or padding_value < 0:
            raise InvalidInputError(f"padding must be a scalar >= 0 [m], got {padding!r}")
        edge_value = _finite_array(max_edge_length, "max_edge_length")
        if edge_value.shape != () or edge_value <= 0:
            raise InvalidInputError(
                f"max_edge_length must be a scalar > 0 [m], got {max_edge_length!r}"
            )
        try:
            robot = ET.parse(urdf_path).getroot()
        except ET.ParseError as error:
            raise InvalidInputError(f"Malformed URDF {os.fspath(urdf_path)!r}: {error}") from None
        link_elements = {link.get("name"): link for link in robot.iter("link")}
        with_collision = [
            name for name, link in link_elements.items() if link.find("collision") is not None
        ]
        selected = with_collision if links is None else list(links)
        duplicates = sorted({link for link in selected if selected.count(link) > 1})
        if duplicates:
            raise InvalidInputError(f"links lists {duplicates} more than once")
        for link in selected:
            if link not in link_elements:
                raise InvalidFrameError(
                    f"Link {link!r} is not in {urdf_path.name}; links with collision "
                    f"geometry: {', '.join(with_collision)}"
                )
            if link not in with_collision:
                raise InvalidInputError(
                    f"Link {link!r} has no <collision> element; links with collision "
                    f"geometry: {', '.join(with_collision)}"
                )
            _require_frame(kinematics, link)
        counts = _spheres_per_link(spheres_per_link, selected)

        model = cls(kinematics)
        reports = {}
        for link in selected:
            corners = _link_triangles(link_elements[link], link, urdf_path.parent)
            if corners is None:
                continue
            corners = _subdivide_triangles(corners, float(edge_value))
            vertices = corners.reshape(-1, 3)
            triangles = np.arange(len(vertices)).reshape(-1, 3)
            fitted = fit_link_spheres(vertices, counts[link], triangles=triangles)
            for center, radius in fitted:
                model.add_sphere(link, center, radius + float(padding_value))
            centers = np.array([center for center, _ in fitted])
            radii = np.array([radius for _, radius in fitted]) + float(padding_value)
            reports[link] = LinkFit(
                link=link,
                vertices=vertices,
                triangles=triangles,
                num_spheres=len(fitted),
                max_uncovered_distance=max_uncovered_distance(vertices, centers, radii),
            )
        model._fit_report = MappingProxyType(reports)
        return model

    @property
    def kinematics(self) -> Kinematics:
        """The kinematics the spheres are attached to."""
        return self._kinematics

    @property
    def spheres(self) -> tuple[Sphere, ...]:
        """The spheres, in the column order of every function's output."""
        return tuple(self._spheres)

    @property
    def num_spheres(self) -> int:
        """Number of spheres."""
        return len(self._spheres)

    @property
    def radii(self) -> np.ndarray:
        """Radii (num_spheres,) [m], padding included."""
        return np.array([sphere.radius for sphere in self._spheres], dtype=float)

    @property
    def fit_report(self) -> Mapping[str, LinkFit]:
        """Per-link fit results of :meth:`from_urdf` (empty for hand-made models)."""
        return self._fit_report

    def add_sphere(self, frame: str, center: npt.ArrayLike, radius: float) -> CollisionModel:
        """Append a sphere, e.g. along a hand-held stick.

        Args:
            frame: Frame the sphere moves with (one of ``kinematics.frame_names``).
            center: Centre (3,) [m] in ``frame`` coordinates.
            radius: Radius [m], >= 0.

        Returns:
            ``self``, so calls can be chained.

        Raises:
            InvalidFrameError: Unknown frame (the message lists valid frames).
            InvalidInputError: ``center`` is not (3,) and finite, or ``radius`` < 0.
        """
        _require_frame(self._kinematics, frame)
        self._spheres.append(Sphere(frame, center, radius))
        return self

    def _centers_expression(self, q: ca.SX) -> ca.SX:
        """World centres (3, num_spheres); one pose evaluation per frame."""
        columns: list[ca.SX | None] = [None] * self.num_spheres
        by_frame: dict[str, list[int]] = {}
        for index, sphere in enumerate(self._spheres):
            by_frame.setdefault(sphere.frame, []).append(index)
        for frame, indices in by_frame.items():
            position, rotation = self._kinematics.frame_pose_function(frame)(q)
            local = ca.DM(np.column_stack([self._spheres[i].center for i in indices]))
            world = ca.repmat(position, 1, len(indices)) + rotation @ local
            for column, index in enumerate(indices):
                columns[index] = world[:, column]
        return ca.horzcat(*columns) if columns else ca.SX(3, 0)

    def _function(
        self, name: str, inputs: dict[str, ca.SX], distance: Callable[..., ca.SX]
    ) -> ca.Function:
        q = ca.SX.sym("q", self._kinematics.nq)
        centers = self._centers_expression(q)
        rows = [
            distance(centers[:, index], sphere.radius, *inputs.values())
            for index, sphere in enumerate(self._spheres)
        ]
        distances = ca.vertcat(*rows) if rows else ca.SX(0, 1)
        return ca.Function(
            name,
            [q, *inputs.values()],
            [distances],
            ["q", *inputs],
            ["distances"],
            dict(FUNCTION_OPTIONS),
        )

    def centers_function(self) -> ca.Function:
        r"""World centres of the spheres, :math:`c_k(q) = p_{f_k}(q) + R_{f_k}(q)\, c_k^{f_k}`.

        Returns:
            ``collision_sphere_centers: q (nq,) -> centers (3, num_spheres)`` [m].
        """
        q = ca.SX.sym("q", self._kinematics.nq)
        return ca.Function(
            "collision_sphere_centers",
            [q],
            [self._centers_expression(q)],
            ["q"],
            ["centers"],
            dict(FUNCTION_OPTIONS),
        )

    def box_distances_function(self) -> ca.Function:
        r"""Signed distance of every sphere to an oriented box,
        :math:`d_k = d_{\text{box}}(c_k(q)) - r_k`
        (:func:`~secmpc_casadi.features.distances.sphere_box`).

        Returns:
            ``collision_box_distances: q (nq,), box_center (3,) [m], box_rotation (3, 3)
            (box to world), half_extents (3,) [m] -> distances (num_spheres,) [m]``.
        """
        inputs = {
            "box_center": ca.SX.sym("box_center", 3),
            "box_rotation": ca.SX.sym("box_rotation", 3, 3),
            "half_extents": ca.SX.sym("half_extents", 3),
        }
        return self._function("collision_box_distances", inputs, sphere_box)

    def sphere_distances_function(self) -> ca.Function:
        r"""Signed distance of every sphere to an obstacle sphere,
        :math:`d_k = \|c_k(q) - c\| - r_k - r`
        (:func:`~secmpc_casadi.features.distances.sphere_sphere`).

        Returns:
            ``collision_sphere_distances: q (nq,), center (3,) [m], radius [m]
            -> distances (num_spheres,) [m]``.
        """
        inputs = {"center": ca.SX.sym("center", 3), "radius": ca.SX.sym("radius")}
        return self._function("collision_sphere_distances", inputs, sphere_sphere)

    def capsule_distances_function(self) -> ca.Function:
        r"""Signed distance of every sphere to a capsule around the segment :math:`[a, b]`,
        :math:`d_k = d_{\text{segment}}(c_k(q); a, b) - r_k - r`
        (:func:`~secmpc_casadi.features.distances.sphere_capsule`).

        Returns:
            ``collision_capsule_distances: q (nq,), a (3,) [m], b (3,) [m], radius [m]
            -> distances (num_spheres,) [m]``.
        """
        inputs = {
            "a": ca.SX.sym("a", 3),
            "b": ca.SX.sym("b", 3),
            "radius": ca.SX.sym("radius"),
        }
        return self._function("collision_capsule_distances", inputs, sphere_capsule)


def _spheres_per_link(spheres_per_link: int | Mapping[str, int], links: list[str]) -> dict:
    if isinstance(spheres_per_link, Mapping):
        unknown = [link for link in spheres_per_link if link not in links]
        if unknown:
            raise InvalidInputError(
                f"spheres_per_link names links that are not fitted: {unknown}; "
                f"fitted links: {', '.join(links)}"
            )
        return {
            link: _positive_int(
                spheres_per_link.get(link, DEFAULT_SPHERES_PER_LINK),
                f"spheres_per_link[{link!r}]",
            )
            for link in links
        }
    count = _positive_int(spheres_per_link, "spheres_per_link")
    return dict.fromkeys(links, count)
