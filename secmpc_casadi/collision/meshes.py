r"""Mesh input: a link's ``<collision>`` geometry as triangles in the link frame.

Every ``<collision>`` element of a URDF link becomes triangles (M, 3, 3), indexed
``[triangle, corner, xyz]``, in the link frame (:func:`link_collision_triangles`): STL
meshes (binary or ASCII, :func:`read_stl`) scaled by the mesh ``scale``, boxes as their 12
faces, cylinders as a circumscribed :data:`CYLINDER_SIDES`-sided prism and spheres as a
circumscribed polyhedron (both contain the true primitive), each moved by the collision
``<origin>``:

.. math::

    v \mapsto R_{rpy}\, v + t_{xyz}, \qquad
    R_{rpy} = R_z(\text{yaw})\, R_y(\text{pitch})\, R_x(\text{roll}).

Mesh URIs ``package://`` are resolved by :func:`secmpc_casadi.robots.resolve_package_uri`,
``file://`` URIs and absolute paths are taken as they are, relative paths against the
URDF's directory. :func:`subdivide_triangles` then splits
triangles at the midpoint of their longest edge until no edge is longer than a bound.
Together this is step 1 (surface) of :mod:`secmpc_casadi.collision.fitting`'s procedure.
"""

from __future__ import annotations

import os
import re
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Final

import numpy as np

from secmpc_casadi.exceptions import InvalidInputError
from secmpc_casadi.robots import resolve_package_uri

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


def link_collision_triangles(
    element: ET.Element, link: str, urdf_directory: Path
) -> np.ndarray | None:
    """Triangles of all of a link's ``<collision>`` elements, in the link frame.

    Unusable elements (no geometry, a non-STL or missing mesh file, a mesh without
    triangles, an unknown geometry tag) are skipped with a :class:`UserWarning`. Its
    ``stacklevel`` assumes one function in between,
    :meth:`~secmpc_casadi.collision.model.CollisionModel.from_urdf`, so the warnings point
    at the caller of that function.

    Args:
        element: The URDF ``<link>`` element.
        link: The link's name, for warnings.
        urdf_directory: Directory that relative mesh paths are resolved against.

    Returns:
        Triangle corners (M, 3, 3) [m], or ``None`` (warned) if no element is usable.

    Raises:
        InvalidInputError: An ``<origin>``, ``size``, ``radius``, ``length`` or ``scale``
            attribute does not hold the right number of finite numbers, or a mesh file
            is not a valid STL file.
    """
    pieces = []
    for collision in element.findall("collision"):
        corners = _collision_triangles(collision, link, urdf_directory)
        if corners is not None:
            pieces.append(corners)
    if not pieces:
        # stacklevel: warn -> link_collision_triangles -> from_urdf -> its caller
        warnings.warn(f"Link {link!r} has no usable collision geometry; skipped", stacklevel=3)
        return None
    return np.concatenate(pieces)


def subdivide_triangles(corners: np.ndarray, max_edge_length: float) -> np.ndarray:
    """Split triangles at their longest edge's midpoint until every edge is short enough.

    Each split replaces a triangle by two halves sharing the midpoint of its longest
    edge, so the union of the triangles (the surface) is unchanged.

    Args:
        corners: Triangle corners (M, 3, 3).
        max_edge_length: Longest edge kept, > 0, in the units of ``corners``.

    Returns:
        Triangle corners (M', 3, 3), M' >= M, every edge at most ``max_edge_length``.
    """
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
