"""Tests of secmpc_casadi.features.distances.

Closed-form values for each signed distance, CasADi Jacobians against central finite
differences at seeded random points away from the distances' kinks, finite gradients at
the degenerate points (box centre, box face, coincident centres, parallel capsules), and
the input validation.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import casadi as ca
import numpy as np
import pytest

from secmpc_casadi.exceptions import InvalidInputError
from secmpc_casadi.features.distances import (
    DISTANCE_EPSILON,
    BoxFace,
    capsule_capsule,
    point_box,
    point_on_box_face,
    point_segment,
    sphere_box,
    sphere_capsule,
    sphere_sphere,
    square_square,
)
from secmpc_casadi.sims.pushing_world import square_gap

SAMPLE_COUNT = 20
FINITE_DIFFERENCE_STEP = 1e-6
RELATIVE_TOLERANCE = 1e-6
ABSOLUTE_TOLERANCE = 1e-7
KINK_MARGIN = 1e-3  # random points closer than this to a non-smooth set are redrawn
VALUE_TOLERANCE = 10 * DISTANCE_EPSILON  # the smoothed norm is within epsilon of the norm


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniformly random rotation matrix (QR of a Gaussian matrix, sign-fixed)."""
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def rotation_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def value(expression) -> np.ndarray:
    return np.array(ca.DM(expression), dtype=float)


def scalar(expression) -> float:
    return float(value(expression).reshape(()))


# ----------------------------------------------------------------------------------------
# Finite-difference harness
# ----------------------------------------------------------------------------------------


def symbolic_function(
    feature: Callable, shapes: Sequence[tuple[int, int]], **keywords
) -> ca.Function:
    """``x -> (value, d value / d x)`` with every argument of ``feature`` packed in ``x``.

    Matrices are packed column-major (CasADi's order), matching :func:`pack`.
    """
    total = sum(rows * columns for rows, columns in shapes)
    x = ca.SX.sym("x", total)
    arguments, offset = [], 0
    for rows, columns in shapes:
        arguments.append(ca.reshape(x[offset : offset + rows * columns], rows, columns))
        offset += rows * columns
    output = feature(*arguments, **keywords)
    output = ca.vertcat(*output) if isinstance(output, tuple) else output
    return ca.Function("feature", [x], [output, ca.jacobian(output, x)])


def pack(arguments: Sequence[np.ndarray]) -> np.ndarray:
    return np.concatenate([np.asarray(a, dtype=float).reshape(-1, order="F") for a in arguments])


def check_jacobian(function: ca.Function, x: np.ndarray) -> None:
    _, jacobian = function(x)
    jacobian = np.array(ca.densify(jacobian), dtype=float)
    assert np.all(np.isfinite(jacobian))
    finite_difference = np.zeros_like(jacobian)
    for column in range(x.size):
        step = np.zeros_like(x)
        step[column] = FINITE_DIFFERENCE_STEP
        plus = np.array(function(x + step)[0], dtype=float).reshape(-1)
        minus = np.array(function(x - step)[0], dtype=float).reshape(-1)
        finite_difference[:, column] = (plus - minus) / (2 * FINITE_DIFFERENCE_STEP)
    np.testing.assert_allclose(
        jacobian, finite_difference, rtol=RELATIVE_TOLERANCE, atol=ABSOLUTE_TOLERANCE
    )


def accepted_samples(draw: Callable, smooth: Callable, rng: np.random.Generator) -> list:
    """``SAMPLE_COUNT`` draws for which ``smooth(sample)`` holds (bounded retries)."""
    samples = []
    for _ in range(100 * SAMPLE_COUNT):
        sample = draw(rng)
        if smooth(sample):
            samples.append(sample)
            if len(samples) == SAMPLE_COUNT:
                return samples
    raise AssertionError("too few smooth samples; loosen the sampler")


def finite_gradient(feature: Callable, arguments: Sequence[np.ndarray], **keywords) -> None:
    """The value and the Jacobian w.r.t. every input are finite at ``arguments``."""
    arrays = [np.asarray(a, dtype=float) for a in arguments]
    shapes = [(3, 3) if a.shape == (3, 3) else (a.size, 1) for a in arrays]
    function = symbolic_function(feature, shapes, **keywords)
    output, jacobian = function(pack(arguments))
    assert np.all(np.isfinite(np.array(output, dtype=float)))
    assert np.all(np.isfinite(np.array(ca.densify(jacobian), dtype=float)))


# ----------------------------------------------------------------------------------------
# Independent numpy references
# ----------------------------------------------------------------------------------------


def reference_segment_parameters(a0, a1, b0, b1) -> tuple[float, float]:
    """Closest-point parameters of two segments by enumerating the candidate minimisers of
    the convex quadratic over the unit square (interior stationary point and the four
    edges), independent of the Ericson-style implementation under test."""
    d1, d2 = a1 - a0, b1 - b0

    def gap(s, t):
        return float(np.sum((a0 + s * d1 - b0 - t * d2) ** 2))

    candidates = []
    matrix = np.array([[d1 @ d1, -(d1 @ d2)], [-(d1 @ d2), d2 @ d2]])
    if np.linalg.det(matrix) > 1e-12 * (d1 @ d1) * (d2 @ d2):
        s, t = np.linalg.solve(matrix, [-(d1 @ (a0 - b0)), d2 @ (a0 - b0)])
        if 0 <= s <= 1 and 0 <= t <= 1:
            candidates.append((s, t))
    for s in (0.0, 1.0):
        t = np.clip((a0 + s * d1 - b0) @ d2 / max(d2 @ d2, 1e-300), 0, 1)
        candidates.append((s, t))
    for t in (0.0, 1.0):
        s = np.clip((b0 + t * d2 - a0) @ d1 / max(d1 @ d1, 1e-300), 0, 1)
        candidates.append((s, t))
    return min(candidates, key=lambda c: gap(*c))


def reference_segment_distance(a0, a1, b0, b1) -> float:
    s, t = reference_segment_parameters(a0, a1, b0, b1)
    return float(np.linalg.norm(a0 + s * (a1 - a0) - b0 - t * (b1 - b0)))


# ----------------------------------------------------------------------------------------
# sphere_sphere
# ----------------------------------------------------------------------------------------


def test_sphere_sphere_closed_form() -> None:
    assert scalar(sphere_sphere([0, 0, 0], 1.0, [3, 4, 0], 1.5)) == pytest.approx(
        2.5, abs=VALUE_TOLERANCE
    )
    assert scalar(sphere_sphere([0, 0, 0], 1.0, [1, 0, 0], 1.0)) == pytest.approx(
        -1.0, abs=VALUE_TOLERANCE
    )
    assert scalar(sphere_sphere([0, 0, 0], 0.5, [1, 0, 0], 0.5)) == pytest.approx(
        0.0, abs=VALUE_TOLERANCE
    )


def test_sphere_sphere_coincident_centres_have_finite_gradient() -> None:
    assert scalar(sphere_sphere([1, 2, 3], 0.2, [1, 2, 3], 0.3)) == pytest.approx(-0.5)
    finite_gradient(sphere_sphere, [np.array([1, 2, 3.0]), 0.2, np.array([1, 2, 3.0]), 0.3])


def test_sphere_sphere_jacobian() -> None:
    def draw(rng):
        return [rng.normal(size=3), rng.uniform(0, 1), rng.normal(size=3), rng.uniform(0, 1)]

    def smooth(sample):
        return np.linalg.norm(sample[0] - sample[2]) > KINK_MARGIN

    function = symbolic_function(sphere_sphere, [(3, 1), (1, 1), (3, 1), (1, 1)])
    for sample in accepted_samples(draw, smooth, np.random.default_rng(0)):
        check_jacobian(function, pack(sample))


# ----------------------------------------------------------------------------------------
# point_box / sphere_box
# ----------------------------------------------------------------------------------------

BOX_CENTER = np.array([0.3, -0.2, 0.5])
BOX_ROTATION = rotation_z(np.pi / 6)
BOX_HALF_EXTENTS = np.array([1.0, 2.0, 3.0])


def box_point(local: Sequence[float]) -> np.ndarray:
    return BOX_CENTER + BOX_ROTATION @ np.asarray(local, dtype=float)


@pytest.mark.parametrize(
    ("local", "expected"),
    [
        ([2.0, 0.0, 0.0], 1.0),  # outside a face
        ([0.0, -2.5, 0.0], 0.5),
        ([0.5, 0.0, 0.0], -0.5),  # inside: minus the distance to the nearest face
        ([0.0, 1.9, -1.0], -0.1),
        ([0.0, 0.0, 0.0], -1.0),  # centre: nearest face is x
        ([1.0, 0.3, -0.4], 0.0),  # on a face
        ([1.3, 2.4, 0.0], 0.5),  # beside an edge: sqrt(0.3^2 + 0.4^2)
        ([1.0 + 0.2, -2.0 - 0.2, 3.0 + 0.2], 0.2 * np.sqrt(3.0)),  # corner diagonal
    ],
)
def test_point_box_closed_form(local: list[float], expected: float) -> None:
    distance = point_box(box_point(local), BOX_CENTER, BOX_ROTATION, BOX_HALF_EXTENTS)
    assert scalar(distance) == pytest.approx(expected, abs=VALUE_TOLERANCE)


def test_sphere_box_is_point_box_minus_radius() -> None:
    point = box_point([1.3, 2.4, 0.0])
    distance = sphere_box(point, 0.2, BOX_CENTER, BOX_ROTATION, BOX_HALF_EXTENTS)
    assert scalar(distance) == pytest.approx(0.3, abs=VALUE_TOLERANCE)
    inside = sphere_box(box_point([0.5, 0, 0]), 0.25, BOX_CENTER, BOX_ROTATION, BOX_HALF_EXTENTS)
    assert scalar(inside) == pytest.approx(-0.75, abs=VALUE_TOLERANCE)


@pytest.mark.parametrize(
    "local",
    [
        [0.0, 0.0, 0.0],  # centre
        [1.0, 0.3, -0.4],  # on a face
        [1.0, 2.0, 0.0],  # on an edge
        [1.0, 2.0, 3.0],  # on a corner
        [0.0, 0.5, 0.5],  # on the medial plane x = 0
    ],
)
def test_point_box_gradient_is_finite_at_degenerate_points(local: list[float]) -> None:
    arguments = [box_point(local), BOX_CENTER, BOX_ROTATION, BOX_HALF_EXTENTS]
    finite_gradient(point_box, arguments)
    finite_gradient(sphere_box, [arguments[0], 0.1, *arguments[1:]])


def draw_box_sample(rng: np.random.Generator) -> list:
    half_extents = rng.uniform(0.2, 1.0, 3)
    rotation = random_rotation(rng)
    center = rng.normal(size=3)
    local = rng.uniform(-1.5, 1.5, 3) * half_extents
    return [center + rotation @ local, center, rotation, half_extents]


def box_sample_is_smooth(sample: list) -> bool:
    """Away from the faces, the medial planes (inside) and the local coordinate planes."""
    point, center, rotation, half_extents = sample
    local = rotation.T @ (point - center)
    offsets = np.abs(local) - half_extents
    if np.min(np.abs(offsets)) < KINK_MARGIN or np.min(np.abs(local)) < KINK_MARGIN:
        return False
    if np.all(offsets < 0):
        largest, second = np.sort(offsets)[::-1][:2]
        return largest - second > KINK_MARGIN
    return True


def test_point_box_jacobian() -> None:
    rng = np.random.default_rng(0)
    samples = accepted_samples(draw_box_sample, box_sample_is_smooth, rng)
    inside = sum(bool(np.all(np.abs(s[2].T @ (s[0] - s[1])) < s[3])) for s in samples)
    assert 0 < inside < SAMPLE_COUNT  # both regimes are exercised
    function = symbolic_function(point_box, [(3, 1), (3, 1), (3, 3), (3, 1)])
    for sample in samples:
        check_jacobian(function, pack(sample))


def test_sphere_box_jacobian() -> None:
    rng = np.random.default_rng(0)
    samples = accepted_samples(draw_box_sample, box_sample_is_smooth, rng)
    function = symbolic_function(sphere_box, [(3, 1), (1, 1), (3, 1), (3, 3), (3, 1)])
    for point, center, rotation, half_extents in samples:
        radius = rng.uniform(0.0, 0.5)
        check_jacobian(function, pack([point, radius, center, rotation, half_extents]))


# ----------------------------------------------------------------------------------------
# point_segment / sphere_capsule
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("point", "expected"),
    [
        ([0.5, 1.0, 0.0], 1.0),  # beside the interior
        ([2.0, 0.0, 0.0], 1.0),  # beyond the end
        ([-1.0, 1.0, 0.0], np.sqrt(2.0)),  # before the start
        ([0.25, 0.0, 0.0], 0.0),  # on the segment
    ],
)
def test_point_segment_closed_form(point: list[float], expected: float) -> None:
    distance = point_segment(point, [0, 0, 0], [1, 0, 0])
    assert scalar(distance) == pytest.approx(expected, abs=VALUE_TOLERANCE)


def test_point_segment_degenerate_segment_is_a_point() -> None:
    distance = point_segment([0.0, 3.0, 4.0], [0, 0, 0], [0, 0, 0])
    assert scalar(distance) == pytest.approx(5.0, abs=VALUE_TOLERANCE)
    finite_gradient(point_segment, [np.array([0, 3.0, 4.0]), np.zeros(3), np.zeros(3)])


def test_point_segment_gradient_is_finite_on_the_segment() -> None:
    finite_gradient(point_segment, [np.array([0.25, 0, 0]), np.zeros(3), np.array([1.0, 0, 0])])


def test_sphere_capsule_closed_form() -> None:
    distance = sphere_capsule([0.5, 1.0, 0.0], 0.2, [0, 0, 0], [1, 0, 0], 0.3)
    assert scalar(distance) == pytest.approx(0.5, abs=VALUE_TOLERANCE)
    penetrating = sphere_capsule([0.5, 0.1, 0.0], 0.2, [0, 0, 0], [1, 0, 0], 0.3)
    assert scalar(penetrating) == pytest.approx(-0.4, abs=VALUE_TOLERANCE)


def draw_segment_sample(rng: np.random.Generator) -> list:
    return [rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)]


def segment_sample_is_smooth(sample: list) -> bool:
    point, a, b = sample
    direction = b - a
    if direction @ direction < 0.01:
        return False
    t = (point - a) @ direction / (direction @ direction)
    closest = a + np.clip(t, 0, 1) * direction
    return min(abs(t), abs(t - 1)) > KINK_MARGIN and np.linalg.norm(point - closest) > KINK_MARGIN


def test_point_segment_jacobian() -> None:
    samples = accepted_samples(
        draw_segment_sample, segment_sample_is_smooth, np.random.default_rng(0)
    )
    function = symbolic_function(point_segment, [(3, 1), (3, 1), (3, 1)])
    for sample in samples:
        check_jacobian(function, pack(sample))


def test_sphere_capsule_jacobian() -> None:
    rng = np.random.default_rng(0)
    samples = accepted_samples(draw_segment_sample, segment_sample_is_smooth, rng)
    function = symbolic_function(sphere_capsule, [(3, 1), (1, 1), (3, 1), (3, 1), (1, 1)])
    for center, a, b in samples:
        radius, capsule_radius = rng.uniform(0, 0.5, 2)
        check_jacobian(function, pack([center, radius, a, b, capsule_radius]))


# ----------------------------------------------------------------------------------------
# capsule_capsule
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("a0", "a1", "b0", "b1", "expected"),
    [
        ([-1, 0, 0], [1, 0, 0], [0, -1, 1], [0, 1, 1], 1.0),  # crossing, interior points
        ([0, 0, 0], [1, 0, 0], [0.5, 1, 0], [1.5, 1, 0], 1.0),  # parallel, overlapping
        ([0, 0, 0], [1, 0, 0], [2, 1, 0], [3, 1, 0], np.sqrt(2.0)),  # parallel, disjoint
        ([0, 0, 0], [1, 0, 0], [3, 1, 0], [2, 1, 0], np.sqrt(2.0)),  # anti-parallel
        ([0, 0, 0], [1, 0, 0], [2, 0, 0], [4, 0, 0], 1.0),  # collinear
        ([0, 0, 0], [1, 0, 0], [0, 0, 0], [1, 0, 0], 0.0),  # identical
        ([0, 0, 0], [1, 0, 0], [3, 0, 0], [3, 5, 0], 2.0),  # end point to end point
        ([0, 0, 0], [0, 0, 0], [2, 1, 0], [3, 1, 0], np.sqrt(5.0)),  # A is a point
        ([0, 0, 0], [1, 0, 0], [0.5, 2, 0], [0.5, 2, 0], 2.0),  # B is a point
        ([0, 0, 0], [0, 0, 0], [0, 3, 4], [0, 3, 4], 5.0),  # both are points
    ],
)
def test_capsule_capsule_closed_form(a0, a1, b0, b1, expected) -> None:
    distance = capsule_capsule(a0, a1, 0.1, b0, b1, 0.2)
    assert scalar(distance) == pytest.approx(expected - 0.3, abs=VALUE_TOLERANCE)
    arguments = [np.asarray(v, dtype=float) for v in (a0, a1, 0.1, b0, b1, 0.2)]
    finite_gradient(capsule_capsule, arguments)


def test_capsule_capsule_matches_reference_on_random_and_parallel_pairs() -> None:
    rng = np.random.default_rng(0)
    for index in range(200):
        a0, a1, b0 = rng.normal(size=(3, 3))
        if index % 4 == 0:  # exactly parallel (possibly anti-parallel) axes
            b1 = b0 + rng.choice([-1, 1]) * rng.uniform(0.2, 2) * (a1 - a0)
        else:
            b1 = rng.normal(size=3)
        distance = scalar(capsule_capsule(a0, a1, 0.0, b0, b1, 0.0))
        assert distance == pytest.approx(
            reference_segment_distance(a0, a1, b0, b1), abs=VALUE_TOLERANCE
        )


def capsule_sample_is_smooth(sample: list) -> bool:
    """Non-parallel, apart, and each closest-point parameter either strictly interior or
    at a bound with the objective's derivative strictly pushing against it."""
    a0, a1, _, b0, b1, _ = sample
    d1, d2 = a1 - a0, b1 - b0
    sine_squared = 1 - (d1 @ d2) ** 2 / ((d1 @ d1) * (d2 @ d2))
    if sine_squared < 1e-2:
        return False
    s, t = reference_segment_parameters(a0, a1, b0, b1)
    gap = a0 + s * d1 - b0 - t * d2
    if np.linalg.norm(gap) < KINK_MARGIN:
        return False
    for parameter, derivative in ((s, 2 * d1 @ gap), (t, -2 * d2 @ gap)):
        interior = KINK_MARGIN < parameter < 1 - KINK_MARGIN
        at_lower = parameter == 0 and derivative > KINK_MARGIN
        at_upper = parameter == 1 and derivative < -KINK_MARGIN
        if not (interior or at_lower or at_upper):
            return False
    return True


def test_capsule_capsule_jacobian() -> None:
    def draw(rng):
        a0, a1, b0, b1 = rng.normal(size=(4, 3))
        return [a0, a1, rng.uniform(0, 0.3), b0, b1, rng.uniform(0, 0.3)]

    rng = np.random.default_rng(0)
    samples = accepted_samples(draw, capsule_sample_is_smooth, rng)
    function = symbolic_function(capsule_capsule, [(3, 1), (3, 1), (1, 1), (3, 1), (3, 1), (1, 1)])
    for sample in samples:
        check_jacobian(function, pack(sample))


def test_capsule_capsule_parallel_axes_have_finite_gradient() -> None:
    direction = np.array([1.0, 2.0, -0.5])
    a0 = np.array([0.1, 0.2, 0.3])
    offset = np.array([0.0, 0.25, 1.0])  # perpendicular to direction
    arguments = [a0, a0 + direction, 0.1, a0 + offset + 0.3 * direction, a0 + offset, 0.1]
    finite_gradient(capsule_capsule, arguments)
    distance = scalar(capsule_capsule(*arguments))
    assert distance == pytest.approx(np.linalg.norm(offset) - 0.2, abs=VALUE_TOLERANCE)


# ----------------------------------------------------------------------------------------
# point_on_box_face
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("face", "local", "equality", "inequality"),
    [
        ("+x", [1.0, 0.5, -1.0], 0.0, [0.5 - 1.9, -0.5 - 1.9, -1.0 - 2.9, 1.0 - 2.9]),
        ("-x", [-1.2, 0.0, 0.0], 0.2, [-1.9, -1.9, -2.9, -2.9]),
        ("+y", [0.3, 1.5, 2.95], -0.5, [0.3 - 0.9, -0.3 - 0.9, 2.95 - 2.9, -2.95 - 2.9]),
        ("-y", [0.0, -2.0, 0.0], 0.0, [-0.9, -0.9, -2.9, -2.9]),
        ("+z", [0.95, -1.0, 3.1], 0.1, [0.95 - 0.9, -0.95 - 0.9, -1.0 - 1.9, 1.0 - 1.9]),
        ("-z", [0.0, 0.0, -3.0], 0.0, [-0.9, -0.9, -1.9, -1.9]),
    ],
)
def test_point_on_box_face_closed_form(face, local, equality, inequality) -> None:
    equality_row, inequality_rows = point_on_box_face(
        box_point(local), BOX_CENTER, BOX_ROTATION, BOX_HALF_EXTENTS, face, margin=0.1
    )
    assert equality_row.shape == (1, 1)
    assert inequality_rows.shape == (4, 1)
    assert scalar(equality_row) == pytest.approx(equality, abs=1e-12)
    np.testing.assert_allclose(value(inequality_rows).reshape(-1), inequality, atol=1e-12)


def test_point_on_box_face_accepts_the_enum_and_defaults_to_no_margin() -> None:
    _, inequality = point_on_box_face(
        box_point([0.0, 0.0, 3.0]), BOX_CENTER, BOX_ROTATION, BOX_HALF_EXTENTS, BoxFace.POSITIVE_Z
    )
    np.testing.assert_allclose(value(inequality).reshape(-1), [-1, -1, -2, -2], atol=1e-12)


def test_point_on_box_face_rejects_unknown_face() -> None:
    with pytest.raises(InvalidInputError, match=r"'x\+'.*'\+x', '-x', '\+y', '-y', '\+z', '-z'"):
        point_on_box_face([0, 0, 0], [0, 0, 0], np.eye(3), [1, 1, 1], "x+")


@pytest.mark.parametrize("face", [f.value for f in BoxFace])
def test_point_on_box_face_jacobian(face: str) -> None:
    rng = np.random.default_rng(0)
    function = symbolic_function(
        lambda *args: point_on_box_face(*args[:4], face, margin=args[4]),
        [(3, 1), (3, 1), (3, 3), (3, 1), (1, 1)],
    )
    for _ in range(SAMPLE_COUNT):
        point, center, rotation, half_extents = draw_box_sample(rng)
        margin = rng.uniform(0, 0.1)
        check_jacobian(function, pack([point, center, rotation, half_extents, margin]))


# ----------------------------------------------------------------------------------------
# square_square
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("b", "yaw_b", "expected"),
    [
        ([0.2, 0.0, 0.0], 0.0, 0.2 - 0.04 - 0.05),  # side by side
        ([0.09, 0.0, 0.0], 0.0, 0.0),  # touching
        ([0.07, 0.01, 0.0], 0.0, -0.02),  # overlapping by 2 cm along x
        ([0.0, -0.2, 0.0], np.pi / 4, 0.2 - 0.04 - 0.05 * np.sqrt(2)),  # a corner to a side
    ],
)
def test_square_square_closed_form(b, yaw_b, expected) -> None:
    assert scalar(square_square([0, 0, 0], 0.0, 0.04, b, yaw_b, 0.05)) == pytest.approx(
        expected, abs=1e-12
    )


def _random_squares(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    a = np.r_[rng.uniform(-0.2, 0.2, 2), 0.0, rng.uniform(-np.pi, np.pi)]
    b = np.r_[rng.uniform(-0.2, 0.2, 2), 0.0, rng.uniform(-np.pi, np.pi)]
    return a, b


def test_square_square_against_the_polygon_distance() -> None:
    """Zero exactly when the squares touch, a lower bound of their distance (by at most
    1 - 1/sqrt 2 of it) when apart, the polygon distance near contact, and within
    T ln 8 above the exact max when smoothed."""
    rng = np.random.default_rng(0)
    near = 0
    for _ in range(2000):
        a, b = _random_squares(rng)
        exact = square_gap(a, 0.04, b, 0.05)
        separation = scalar(square_square(a[:3], a[3], 0.04, b[:3], b[3], 0.05))
        smooth = scalar(square_square(a[:3], a[3], 0.04, b[:3], b[3], 0.05, softness=1e-3))
        if exact > 0:
            assert (1 - 1 / np.sqrt(2)) * exact - 1e-12 <= separation <= exact + 1e-12
        elif exact > -0.01:  # overlapping a little: minus the smallest penetration
            assert separation == pytest.approx(exact, abs=1e-12)
        if abs(exact) < 0.002:
            near += 1
            assert separation == pytest.approx(exact, abs=2e-4)
        assert -1e-12 <= smooth - separation <= 1e-3 * np.log(8) + 1e-12
    assert near >= 10


def test_square_square_jacobian() -> None:
    """Finite differences at seeded layouts away from the kinks: the switches of the
    maximising axis (smoothed with softness 1 mm) and aligned or perpendicular axes."""
    rng = np.random.default_rng(1)

    def draw(rng):
        a, b = _random_squares(rng)
        return [a[:3], a[3], 0.04, b[:3], b[3], 0.05]

    def smooth(sample):
        relative = np.mod(sample[4] - sample[1], np.pi / 2)
        return KINK_MARGIN < relative < np.pi / 2 - KINK_MARGIN

    function = symbolic_function(
        square_square, [(3, 1), (1, 1), (1, 1), (3, 1), (1, 1), (1, 1)], softness=1e-3
    )
    for sample in accepted_samples(draw, smooth, rng):
        check_jacobian(function, pack(sample))


# ----------------------------------------------------------------------------------------
# Input handling
# ----------------------------------------------------------------------------------------


def test_numeric_inputs_give_dm_and_symbolic_inputs_give_symbolic_expressions() -> None:
    assert isinstance(point_box([2, 0, 0], [0, 0, 0], np.eye(3), [1, 1, 1]), ca.DM)
    column = np.array([[2.0], [0.0], [0.0]])
    assert scalar(point_box(column, [0, 0, 0], np.eye(3), [1, 1, 1])) == pytest.approx(
        1.0, abs=VALUE_TOLERANCE
    )
    point = ca.SX.sym("p", 3)
    assert isinstance(point_box(point, [0, 0, 0], np.eye(3), [1, 1, 1]), ca.SX)
    center = ca.MX.sym("c", 3)
    expression = sphere_sphere(center, 0.5, [0, 0, 0], 0.5)
    assert isinstance(expression, ca.MX)
    assert float(ca.Function("f", [center], [expression])([3, 4, 0])) == pytest.approx(
        4.0, abs=VALUE_TOLERANCE
    )


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: point_box([1, 2], [0, 0, 0], np.eye(3), [1, 1, 1]), r"point .*\(2,\)"),
        (lambda: point_box([0, 0, 0], [0, 0, 0], np.eye(2), [1, 1, 1]), r"box_rotation.*\(2, 2\)"),
        (lambda: point_box([0, 0, 0], [0, 0, 0], np.eye(3), [1, 1]), r"half_extents"),
        (lambda: sphere_sphere([0, 0, 0], [1, 2], [1, 0, 0], 1), r"radius_a.*\(2,\)"),
        (lambda: sphere_sphere([0, 0, 0], 1, [np.nan, 0, 0], 1), r"center_b must be finite"),
        (lambda: sphere_sphere(ca.SX.sym("c", 1, 3), 1, [0, 0, 0], 1), r"center_a.*\(1, 3\)"),
        (lambda: point_segment([0, 0, 0], "a", [1, 0, 0]), r"segment_a"),
        (lambda: capsule_capsule([0, 0, 0], [1, 0, 0], 0.1, [0, 0], [1, 0, 0], 0.1), r"b0"),
        (lambda: sphere_capsule([0, 0, 0], 0.1, [0, 0, 0], [1, 0, 0], [1, 2]), r"capsule_radius"),
        (
            lambda: point_on_box_face([0, 0, 0], [0, 0, 0], np.eye(3), [1, 1, 1], "+x", [1, 2]),
            r"margin",
        ),
        (lambda: square_square([0, 0, 0], [0, 1], 0.1, [1, 0, 0], 0, 0.1), r"yaw_a"),
        (lambda: square_square([0, 0, 0], 0, 0.1, [1, 0, 0], 0, 0.1, softness=-1), r"softness"),
    ],
)
def test_bad_inputs_name_the_argument(call: Callable, message: str) -> None:
    with pytest.raises(InvalidInputError, match=message):
        call()
