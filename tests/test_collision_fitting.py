"""Tests of secmpc_casadi.collision.fitting.

The conservative sphere cover on random point clouds and random triangles, the coverage
measure, and the validation rules.
"""

from __future__ import annotations

import numpy as np
import pytest

from secmpc_casadi.collision.fitting import fit_link_spheres, max_uncovered_distance
from secmpc_casadi.exceptions import InvalidInputError
from tests.collision_helpers import COVER_TOLERANCE, random_rotation, surface_samples

# ----------------------------------------------------------------------------------------
# fit_link_spheres
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("num_spheres", [1, 2, 3, 5, 8])
@pytest.mark.parametrize("cloud", ["elongated", "cube", "line", "sparse"])
def test_fit_covers_random_point_clouds(cloud: str, num_spheres: int) -> None:
    rng = np.random.default_rng(0)
    if cloud == "elongated":
        points = rng.normal(size=(500, 3)) * [0.3, 0.05, 0.02] @ random_rotation(rng).T + 1.0
    elif cloud == "cube":
        points = rng.uniform(-0.1, 0.1, (400, 3))
    elif cloud == "line":
        points = np.outer(rng.uniform(0, 1, 50), [1.0, 2.0, -1.0])
    else:
        points = rng.normal(size=(4, 3))
    spheres = fit_link_spheres(points, num_spheres)
    assert 1 <= len(spheres) <= num_spheres
    centers = np.array([center for center, _ in spheres])
    radii = np.array([radius for _, radius in spheres])
    assert max_uncovered_distance(points, centers, radii) <= COVER_TOLERANCE
    # centres lie on one line (the principal axis)
    if len(centers) > 2:
        axis = centers[-1] - centers[0]
        offsets = np.cross(centers - centers[0], axis) / np.linalg.norm(axis)
        np.testing.assert_allclose(offsets, 0, atol=1e-12)


def test_fit_single_point_and_duplicates() -> None:
    spheres = fit_link_spheres([[1.0, 2.0, 3.0]] * 4, 3)
    assert len(spheres) == 1
    np.testing.assert_allclose(spheres[0][0], [1, 2, 3])
    assert spheres[0][1] == 0.0


def test_fit_with_triangles_covers_whole_triangles() -> None:
    rng = np.random.default_rng(0)
    corners = rng.normal(size=(60, 3, 3)) * [0.4, 0.1, 0.1]
    vertices = corners.reshape(-1, 3)
    triangles = np.arange(len(vertices)).reshape(-1, 3)
    for num_spheres in (1, 3, 6):
        spheres = fit_link_spheres(vertices, num_spheres, triangles=triangles)
        centers = np.array([center for center, _ in spheres])
        radii = np.array([radius for _, radius in spheres])
        samples = surface_samples(corners, 200, rng)
        assert max_uncovered_distance(samples, centers, radii) <= COVER_TOLERANCE


def test_fit_skips_empty_slabs() -> None:
    points = np.array([[0.0, 0, 0], [0.1, 0, 0], [0.9, 0, 0], [1.0, 0, 0]])
    spheres = fit_link_spheres(points, 3)  # the middle slab holds no point
    assert len(spheres) == 2


@pytest.mark.parametrize("num_spheres", [0, -1, 2.5, True, "3"])
def test_fit_rejects_bad_num_spheres(num_spheres) -> None:
    with pytest.raises(InvalidInputError, match=r"num_spheres must be an integer >= 1"):
        fit_link_spheres(np.zeros((3, 3)), num_spheres)


@pytest.mark.parametrize(
    ("vertices", "message"),
    [
        (np.zeros((4, 2)), r"vertices must have shape \(N, 3\).*\(4, 2\)"),
        (np.zeros((0, 3)), r"N >= 1.*\(0, 3\)"),
        ([[0.0, np.inf, 0.0]], "vertices must be finite"),
    ],
)
def test_fit_rejects_bad_vertices(vertices, message: str) -> None:
    with pytest.raises(InvalidInputError, match=message):
        fit_link_spheres(vertices, 2)


def test_fit_rejects_bad_triangles() -> None:
    with pytest.raises(InvalidInputError, match=r"indices in \[0, 3\)"):
        fit_link_spheres(np.eye(3), 2, triangles=[[0, 1, 3]])
    with pytest.raises(InvalidInputError, match="triangles must be an integer array"):
        fit_link_spheres(np.eye(3), 2, triangles=[[0.0, 1.0, 2.0]])


def test_max_uncovered_distance_measures_the_gap() -> None:
    gap = max_uncovered_distance([[0, 0, 2.0], [0, 0, 0.5]], [[0, 0, 0]], [1.0])
    assert gap == pytest.approx(1.0)
    with pytest.raises(InvalidInputError, match=r"radii must have shape \(1,\)"):
        max_uncovered_distance([[0, 0, 0]], [[0, 0, 0]], [1.0, 2.0])
