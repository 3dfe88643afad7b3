"""Tests of secmpc_casadi.collision.meshes.

The STL reader on tiny files written here and on a Panda collision mesh, and the
triangle subdivision.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from secmpc_casadi.collision.meshes import read_stl, subdivide_triangles
from secmpc_casadi.exceptions import InvalidInputError
from secmpc_casadi.robots import resolve_package_uri
from tests.collision_helpers import PANDA_MESH_URI, TRIANGLES, write_binary_stl


def write_ascii_stl(path: Path, triangles: np.ndarray) -> None:
    lines = ["solid tiny"]
    for triangle in triangles:
        lines += ["  facet normal 0 0 1", "    outer loop"]
        lines += [f"      vertex {x:.6e} {y:.6e} {z:.6e}" for x, y, z in triangle]
        lines += ["    endloop", "  endfacet"]
    path.write_text("\n".join([*lines, "endsolid tiny", ""]))


# ----------------------------------------------------------------------------------------
# read_stl
# ----------------------------------------------------------------------------------------


def test_read_stl_binary(tmp_path: Path) -> None:
    path = tmp_path / "tiny.stl"
    write_binary_stl(path, TRIANGLES, b"solid binary files may start like ASCII ones")
    corners = read_stl(path)
    assert corners.shape == (2, 3, 3)
    np.testing.assert_allclose(corners, TRIANGLES.astype(np.float32))


def test_read_stl_ascii(tmp_path: Path) -> None:
    path = tmp_path / "tiny_ascii.stl"
    write_ascii_stl(path, TRIANGLES)
    np.testing.assert_allclose(read_stl(path), TRIANGLES, rtol=1e-6)


def test_read_stl_panda_collision_mesh() -> None:
    corners = read_stl(resolve_package_uri(PANDA_MESH_URI + "link1.stl"))
    assert corners.shape == (300, 3, 3)
    assert np.all(np.isfinite(corners))


def test_read_stl_rejects_missing_and_malformed_files(tmp_path: Path) -> None:
    with pytest.raises(InvalidInputError, match="STL file not found"):
        read_stl(tmp_path / "missing.stl")
    garbage = tmp_path / "garbage.stl"
    garbage.write_bytes(b"\x00\x01 certainly not an STL file")
    with pytest.raises(InvalidInputError, match="neither a binary STL"):
        read_stl(garbage)
    truncated = tmp_path / "truncated.stl"
    truncated.write_text("solid t\nvertex 0 0 0\nvertex 1 0 0\nendsolid t\n")
    with pytest.raises(InvalidInputError, match="2 vertex lines"):
        read_stl(truncated)


# ----------------------------------------------------------------------------------------
# subdivide_triangles
# ----------------------------------------------------------------------------------------


def test_subdivide_triangles_bounds_edges_and_keeps_the_surface() -> None:
    max_edge_length = 0.3
    corners = subdivide_triangles(TRIANGLES, max_edge_length)
    edges = np.linalg.norm(corners - np.roll(corners, -1, axis=1), axis=2)
    assert edges.max() <= max_edge_length

    def area(triangles: np.ndarray) -> float:
        sides = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
        return float(np.linalg.norm(sides, axis=1).sum() / 2)

    assert area(corners) == pytest.approx(area(TRIANGLES), rel=1e-12)
    np.testing.assert_array_equal(subdivide_triangles(TRIANGLES, 100.0), TRIANGLES)
