r"""The symbolic collision model: spheres attached to robot frames, and their distances.

A :class:`CollisionModel` approximates each link by a few spheres rigidly attached to the
link's frame; a sphere's world centre is :math:`c = p_f(q) + R_f(q)\, c^f` with
:math:`(p_f, R_f)` the frame pose of :meth:`Kinematics.frame_pose_function` and
:math:`c^f` the centre in the frame. Distances to obstacles (boxes, spheres, capsules)
are then one signed distance per sphere (:mod:`secmpc_casadi.features.distances`).
:meth:`CollisionModel.from_urdf` reads the links' collision geometry
(:mod:`secmpc_casadi.collision.meshes`) and fits the spheres to it
(:mod:`secmpc_casadi.collision.fitting`).
"""

from __future__ import annotations

import difflib
import os
import xml.etree.ElementTree as ET
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Final

import casadi as ca
import numpy as np
import numpy.typing as npt

from secmpc_casadi.collision.fitting import (
    LinkFit,
    finite_array,
    fit_link_spheres,
    max_uncovered_distance,
    positive_integer,
)
from secmpc_casadi.collision.meshes import link_collision_triangles, subdivide_triangles
from secmpc_casadi.exceptions import InvalidFrameError, InvalidInputError
from secmpc_casadi.features.distances import sphere_box, sphere_capsule, sphere_sphere
from secmpc_casadi.kinematics import FUNCTION_OPTIONS, Kinematics

DEFAULT_SPHERES_PER_LINK: Final[int] = 3
"""Spheres per link in :meth:`CollisionModel.from_urdf` when not given for that link."""

DEFAULT_MAX_EDGE_LENGTH: Final[float] = 0.02
"""Longest triangle edge [m] kept when :meth:`CollisionModel.from_urdf` refines a mesh."""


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
        center = finite_array(self.center, "center").copy()
        if center.shape == (3, 1):
            center = center.reshape(3)
        if center.shape != (3,):
            raise InvalidInputError(f"Sphere center must have shape (3,), got {center.shape}")
        center.flags.writeable = False
        object.__setattr__(self, "center", center)
        radius = finite_array(self.radius, "radius")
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

        The procedure is the one in :mod:`secmpc_casadi.collision.fitting`. Collision
        elements that cannot be used (a non-STL or missing mesh file, an unknown geometry
        tag) are skipped with a :class:`UserWarning`; a link left without any geometry is
        skipped likewise.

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
        padding_value = finite_array(padding, "padding")
        if padding_value.shape != () or padding_value < 0:
            raise InvalidInputError(f"padding must be a scalar >= 0 [m], got {padding!r}")
        edge_value = finite_array(max_edge_length, "max_edge_length")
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
            corners = link_collision_triangles(link_elements[link], link, urdf_path.parent)
            if corners is None:
                continue
            corners = subdivide_triangles(corners, float(edge_value))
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
            link: positive_integer(
                spheres_per_link.get(link, DEFAULT_SPHERES_PER_LINK),
                f"spheres_per_link[{link!r}]",
            )
            for link in links
        }
    count = positive_integer(spheres_per_link, "spheres_per_link")
    return dict.fromkeys(links, count)
