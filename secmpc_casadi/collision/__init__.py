"""Collision proxies: spheres fitted along robot links, and their distances as CasADi functions.

One module per step: :mod:`.meshes` reads a link's ``<collision>`` geometry (STL meshes,
URDF boxes, cylinders and spheres) as triangles in the link frame, :mod:`.fitting` covers
those triangles with spheres along the link's principal axis, and :mod:`.model` holds
:class:`CollisionModel`, the spheres attached to the robot's frames with their world
centres and obstacle distances as CasADi functions.
"""

from secmpc_casadi.collision.fitting import LinkFit, fit_link_spheres, max_uncovered_distance
from secmpc_casadi.collision.meshes import CYLINDER_SIDES, read_stl
from secmpc_casadi.collision.model import (
    DEFAULT_MAX_EDGE_LENGTH,
    DEFAULT_SPHERES_PER_LINK,
    CollisionModel,
    Sphere,
)

__all__ = [
    "CYLINDER_SIDES",
    "DEFAULT_MAX_EDGE_LENGTH",
    "DEFAULT_SPHERES_PER_LINK",
    "CollisionModel",
    "LinkFit",
    "Sphere",
    "fit_link_spheres",
    "max_uncovered_distance",
    "read_stl",
]
