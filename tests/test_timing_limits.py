import numpy as np
import pytest

from secmpc_casadi.splines import CubicSpline, cubic_piece_peaks
from secmpc_casadi.timing_limits import (
    feasible_durations,
    first_piece_allowance,
    limit_range_names,
    limit_ranges,
    limit_row_names,
    limit_rows,
    limit_violation,
    limited_quantities,
    range_bounds,
    velocity_segments,
)

SEED = 5


def random_pieces(rng, count=200, dimension=2):
    x0, v0, x1, v1 = (rng.normal(size=(count, dimension)) for _ in range(4))
    return x0, v0, x1, v1, rng.uniform(0.2, 3.0, (count, 1))


def dense_peaks(x0, v0, x1, v1, h, samples=4001):
    spline_peaks = []
    for i in range(len(h)):
        spline = CubicSpline([0.0, h[i, 0]], [x0[i], x1[i]], [v0[i], v1[i]])
        t = np.linspace(0.0, h[i, 0], samples)
        peaks = [np.max(np.abs(spline.evaluate(t, order)), axis=0) for order in (1, 2, 3)]
        spline_peaks.append(peaks)
    return [np.array(p) for p in zip(*spline_peaks, strict=True)]


def test_exact_piece_peaks_match_dense_samples():
    pieces = random_pieces(np.random.default_rng(SEED))
    for exact, sampled in zip(cubic_piece_peaks(*pieces), dense_peaks(*pieces), strict=True):
        assert np.all(exact >= sampled - 1e-12)
        np.testing.assert_allclose(exact, sampled, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("segments", [1, 2, 4])
def test_velocity_rows_are_sufficient_and_at_most_jerk_h2_over_8n2_conservative(segments):
    pieces = random_pieces(np.random.default_rng(SEED))
    quantities = limited_quantities(*pieces, segments)
    velocity, acceleration, jerk = cubic_piece_peaks(*pieces)
    knots = np.maximum(np.abs(pieces[1]), np.abs(pieces[3]))
    hull = np.maximum(np.max(np.abs(quantities["max_velocity"]), axis=0), knots)
    assert np.all(hull >= velocity - 1e-12)
    assert np.all(hull <= velocity + jerk * pieces[4] ** 2 / (8 * segments**2) + 1e-12)
    rows_acceleration = np.max(np.abs(quantities["max_acceleration"]), axis=0)
    np.testing.assert_allclose(rows_acceleration, acceleration, rtol=1e-12)
    np.testing.assert_allclose(np.abs(quantities["max_jerk"][0]), jerk, rtol=1e-12)


def test_more_pieces_per_interval_need_fewer_segments_each():
    assert [velocity_segments(m) for m in (1, 2, 3, 4, 8)] == [4, 2, 1, 1, 1]


@pytest.mark.parametrize("pieces", [2, 4])
def test_pieces_dividing_four_put_the_one_piece_control_points_on_its_sub_pieces(pieces):
    # A single cubic split into m equal sub-pieces with N = 4/m segments each has the
    # control points of the single piece with 4 segments (knots: bounds of the decisions).
    x0, v0, x1, v1, h = (value[0] for value in random_pieces(np.random.default_rng(SEED), 1))
    spline = CubicSpline([0.0, h[0]], [x0, x1], [v0, v1])
    whole = np.array(limited_quantities(x0, v0, x1, v1, h[0], 4)["max_velocity"])
    per_piece = 4 // pieces
    assert velocity_segments(pieces) == per_piece
    knots = np.linspace(0.0, h[0], pieces + 1)
    split = []
    for a, b in zip(knots[:-1], knots[1:], strict=True):
        ends = [spline.evaluate(np.array([t]), 0)[0] for t in (a, b)]
        slopes = [spline.evaluate(np.array([t]), 1)[0] for t in (a, b)]
        points = limited_quantities(ends[0], slopes[0], ends[1], slopes[1], b - a, per_piece)
        split.append(np.array(points["max_velocity"]))
    middles = np.vstack([part[::2] for part in split])  # the segments' middle points
    np.testing.assert_allclose(middles, whole[::2], rtol=1e-10, atol=1e-12)


def test_two_sided_rows_are_the_quantities_of_the_one_sided_rows():
    x0, v0, x1, v1, h = (value[0] for value in random_pieces(np.random.default_rng(SEED), 1))
    limits = {"max_velocity": np.ones(2), "max_acceleration": np.full(2, 2.0), "max_jerk": [5.0]}
    one_sided = limit_rows(x0, v0, x1, v1, h[0], limits, 2)
    two_sided = limit_ranges(x0, v0, x1, v1, h[0], limits, 2)
    assert 2 * len(two_sided) == len(one_sided)
    assert len(limit_range_names(limits, 2)) == len(two_sided)
    bound = range_bounds(
        {name: np.broadcast_to(value, (2,)) for name, value in limits.items()},
        np.zeros(2),
        1,
        2,
    ).reshape(-1, 2)
    for row, (plus, minus) in enumerate(zip(one_sided[::2], one_sided[1::2], strict=True)):
        np.testing.assert_allclose(plus, two_sided[row] - bound[row])  # q − L
        np.testing.assert_allclose(minus, -two_sided[row] - bound[row])  # −q − L
    assert limit_range_names(limits, 2)[0] == "jerk"


def test_range_bounds_raise_the_first_piece_velocity_to_the_start():
    limits = {"max_velocity": np.array([1.0, 1.0]), "max_acceleration": np.array([2.0, 2.0])}
    bound = range_bounds(limits, np.array([1.5, 0.0]), 2, 1).reshape(2, -1, 2)
    # per piece: start and end acceleration, then one velocity control point
    np.testing.assert_allclose(bound[0], [[2.0, 2.0], [2.0, 2.0], [1.5, 1.0]])
    np.testing.assert_allclose(bound[1], [[2.0, 2.0], [2.0, 2.0], [1.0, 1.0]])


def test_feasible_durations_keep_every_row():
    rng = np.random.default_rng(SEED)
    positions = rng.uniform(-1, 1, (6, 3))
    velocities = np.vstack([np.zeros(3), rng.uniform(-0.5, 0.5, (4, 3)), np.zeros(3)])
    limits = {"max_velocity": np.ones(3), "max_acceleration": np.full(3, 2.0), "max_jerk": [5.0]}
    start = np.full(5, 0.05)
    durations = feasible_durations(positions, velocities, start, limits, 4)
    assert np.all(durations >= start)
    spline = CubicSpline(np.concatenate([[0], np.cumsum(durations)]), positions, velocities)
    assert limit_violation(spline, limits) <= 1e-12
    shorter = feasible_durations(positions, velocities, 0.9 * durations, limits, 4)
    np.testing.assert_allclose(shorter, durations, rtol=2**-7)  # close to the shortest


def test_violation_is_the_largest_excess_and_the_start_velocity_is_allowed():
    spline = CubicSpline([0.0, 1.0, 2.0], [[0.0], [2.0], [2.5]], [[1.5], [1.2], [0.0]])
    velocity, acceleration, _ = spline.piece_peaks()
    limits = {"max_velocity": np.array([1.0]), "max_acceleration": np.array([2.0])}
    expected = max(velocity[0, 0] - 1.5, velocity[1, 0] - 1.0, np.max(acceleration) - 2.0, 0.0)
    assert limit_violation(spline, limits) == pytest.approx(expected)
    assert limit_violation(spline, {}) == 0.0
    allowance = first_piece_allowance(limits, np.array([1.5]), 2)
    np.testing.assert_allclose(allowance["max_velocity"], [[1.5], [1.0]])


@pytest.mark.parametrize("segments", [1, 2, 4])
def test_every_row_has_a_name_in_the_rows_order(segments):
    rng = np.random.default_rng(SEED)
    x0, v0, x1, v1, h = random_pieces(rng, count=1)
    limits = {"max_velocity": 1.0, "max_acceleration": 2.0, "max_jerk": 3.0}
    rows = limit_rows(x0[0], v0[0], x1[0], v1[0], h[0, 0], limits, segments)
    names = limit_row_names(limits, segments)
    assert len(names) == len(rows) == 2 * (1 + 2 + 2 * segments - 1)
    quantities = limited_quantities(x0[0], v0[0], x1[0], v1[0], h[0, 0], segments)
    np.testing.assert_allclose(rows[0], quantities["max_jerk"][0] - 3.0)  # "jerk − max_jerk"
    assert names[0] == "jerk − max_jerk" and names[3] == "−start acceleration − max_acceleration"
    assert names[-1].startswith("−middle control point of velocity segment")
