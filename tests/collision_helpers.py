"""Test helpers shared by the ``tests/test_collision_*.py`` modules.

Tiny STL files, uniform samples on triangles and random rotations.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

COVER_TOLERANCE = 1e-9
"""Largest distance [m] a covered point may lie outside every sphere (rounding)."""

PANDA_MESH_URI = "package://example-robot-data/robots/panda_description/meshes/collision/"

TRIANGLES = np.array(
    [
        [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        [[0.5, -0.25, 2.0], [1.5, 3.0, -1.0], [0.125, 0.0, 4.0]],
    ]
)


def write_binary_stl(path: Path, triangles: np.ndarray, header: bytes) -> None:
    record = np.dtype([("normal", "<f4", (3,)), ("vertices", "<f4", (3, 3)), ("attr", "<u2")])
    records = np.zeros(len(triangles), dtype=record)
    records["vertices"] = triangles
    path.write_bytes(
        header.ljust(80, b" ") + np.uint32(len(triangles)).tobytes() + records.tobytes()
    )


def surface_samples(corners: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """Uniform barycentric samples on triangles (M, 3, 3), ``count`` per triangle."""
    u, v = rng.uniform(size=(2, len(corners), count))
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    a, b, c = corners[:, 0, None], corners[:, 1, None], corners[:, 2, None]
    return (a + u[..., None] * (b - a) + v[..., None] * (c - a)).reshape(-1, 3)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    return pin.exp3(rng.uniform(-np.pi, np.pi, 3))
