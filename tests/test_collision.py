"""Tests of the secmpc_casadi.collision package: the names it re-exports."""

from __future__ import annotations

import secmpc_casadi.collision as collision

PUBLIC_NAMES = {
    "CYLINDER_SIDES",
    "DEFAULT_MAX_EDGE_LENGTH",
    "DEFAULT_SPHERES_PER_LINK",
    "CollisionModel",
    "LinkFit",
    "Sphere",
    "fit_link_spheres",
    "max_uncovered_distance",
    "read_stl",
}
"""The public names of the single ``collision.py`` module the package replaced."""


def test_every_exported_name_imports() -> None:
    assert len(set(collision.__all__)) == len(collision.__all__)
    missing = [name for name in collision.__all__ if not hasattr(collision, name)]
    assert missing == []


def test_exports_the_public_names_of_the_former_module() -> None:
    assert set(collision.__all__) == PUBLIC_NAMES
