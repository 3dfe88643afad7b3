import casadi as ca
import numpy as np
import pytest

from secmpc_casadi.exceptions import InvalidInputError
from secmpc_casadi.splines import (
    CubicSpline,
    cubic_piece_cost,
    cubic_piece_cost_features,
    cubic_piece_cost_function,
)

RNG_SEED = 7


def random_spline(rng, pieces=4, dimension=3):
    times = np.concatenate([[0.0], np.cumsum(rng.uniform(0.2, 1.5, pieces))])
    return CubicSpline(
        times, rng.normal(size=(pieces + 1, dimension)), rng.normal(size=(pieces + 1, dimension))
    )


def test_spline_interpolates_knots_positions_and_velocities():
    spline = random_spline(np.random.default_rng(RNG_SEED))
    np.testing.assert_allclose(spline.position(spline.times), spline.positions, atol=1e-12)
    np.testing.assert_allclose(
        spline.velocity(spline.times[:-1]), spline.velocities[:-1], atol=1e-12
    )
    # the last knot is evaluated from the left piece
    np.testing.assert_allclose(spline.velocity(spline.times[-1]), spline.velocities[-1], atol=1e-12)


def test_derivatives_match_finite_differences():
    spline = random_spline(np.random.default_rng(RNG_SEED))
    t = np.linspace(0.01, spline.times[-1] - 0.01, 97)
    h = 1e-6
    for order in range(3):
        numeric = (spline.evaluate(t + h, order) - spline.evaluate(t - h, order)) / (2 * h)
        interior = np.all(np.abs(t[:, None] - spline.times[None, :]) > 2 * h, axis=1)
        np.testing.assert_allclose(
            numeric[interior], spline.evaluate(t, order + 1)[interior], rtol=1e-5, atol=1e-5
        )


def test_jerk_is_constant_per_piece_and_shapes_vectorize():
    spline = random_spline(np.random.default_rng(RNG_SEED), pieces=3, dimension=2)
    for k in range(3):
        t = np.linspace(spline.times[k] + 1e-3, spline.times[k + 1] - 1e-3, 11)
        jerk = spline.jerk(t)
        np.testing.assert_allclose(jerk, np.repeat(jerk[:1], len(t), axis=0), atol=1e-9)
    assert spline.position(0.3).shape == (2,)
    assert spline.position([0.1, 0.2, 0.3]).shape == (3, 2)


def test_outside_the_knots_the_spline_holds_still():
    spline = random_spline(np.random.default_rng(RNG_SEED))
    np.testing.assert_allclose(spline.position(-1.0), spline.positions[0])
    np.testing.assert_allclose(spline.position(spline.times[-1] + 3.0), spline.positions[-1])
    np.testing.assert_allclose(spline.velocity(spline.times[-1] + 3.0), 0.0)
    np.testing.assert_allclose(spline.acceleration(-2.0), 0.0)


def test_piece_cost_equals_integral_of_squared_acceleration():
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(20):
        x0, v0, x1, v1 = rng.normal(size=(4, 3))
        tau = rng.uniform(0.1, 3.0)
        spline = CubicSpline([0.0, tau], [x0, x1], [v0, v1])
        t = np.linspace(0.0, tau, 20001)
        squared = np.sum(spline.acceleration(t) ** 2, axis=1)
        integral = np.sum((squared[1:] + squared[:-1]) / 2 * np.diff(t))
        assert cubic_piece_cost(x0, v0, x1, v1, tau) == pytest.approx(integral, rel=1e-6)
        assert spline.control_cost() == pytest.approx(integral, rel=1e-6)


def test_piece_cost_casadi_matches_numpy_and_features():
    rng = np.random.default_rng(RNG_SEED)
    function = cubic_piece_cost_function(3)
    assert function.name() == "cubic_piece_cost"
    assert function.name_in() == ["x0", "v0", "x1", "v1", "tau"]
    for _ in range(10):
        x0, v0, x1, v1 = rng.normal(size=(4, 3))
        tau = rng.uniform(0.1, 3.0)
        expected = cubic_piece_cost(x0, v0, x1, v1, tau)
        assert float(function(x0, v0, x1, v1, tau)) == pytest.approx(expected, rel=1e-12)
        features_d, features_v = cubic_piece_cost_features(x0, v0, x1, v1, tau)
        assert np.sum(features_d**2) + np.sum(features_v**2) == pytest.approx(expected, rel=1e-12)


def test_piece_cost_features_jacobian_matches_finite_differences():
    rng = np.random.default_rng(RNG_SEED)
    d = 2
    z = ca.SX.sym("z", 4 * d + 1)
    x0, v0, x1, v1 = (z[i * d : (i + 1) * d] for i in range(4))
    features = ca.vertcat(*cubic_piece_cost_features(x0, v0, x1, v1, z[-1]))
    evaluate = ca.Function("features", [z], [features, ca.jacobian(features, z)])
    h = 1e-6
    for _ in range(10):
        point = np.concatenate([rng.normal(size=4 * d), [rng.uniform(0.3, 2.0)]])
        jacobian = np.array(evaluate(point)[1])
        numeric = np.column_stack(
            [
                (
                    np.array(evaluate(point + h * e)[0]) - np.array(evaluate(point - h * e)[0])
                ).ravel()
                / (2 * h)
                for e in np.eye(len(point))
            ]
        )
        np.testing.assert_allclose(jacobian, numeric, rtol=1e-6, atol=1e-6)


def test_from_timing_puts_zero_final_velocity():
    spline = CubicSpline.from_timing([0, 0], [1, 0], [[1, 0], [2, 1]], [1.0, 2.0], [[0.5, 0.5]])
    np.testing.assert_allclose(spline.times, [0, 1, 3])
    np.testing.assert_allclose(spline.velocities[-1], [0, 0])
    assert spline.duration == 3.0


def test_from_timing_equals_the_constructor_on_its_knots():
    spline = CubicSpline.from_timing(
        [0, 0], [1, 0], [[1, 0], [2, 1]], [1.0, 2.0], [[0.5, 0.5]], 4.0
    )
    same = CubicSpline(spline.times, spline.positions, spline.velocities)
    t = np.linspace(3.5, 7.5, 9)
    for derivative in range(4):
        assert np.array_equal(spline.evaluate(t, derivative), same.evaluate(t, derivative))


@pytest.mark.parametrize(
    ("tau", "vels", "match"),
    [
        ([1.0], [[0.5, 0.5]], r"tau must have 2 entries"),
        ([1.0, -2.0], [[0.5, 0.5]], r"strictly increasing"),
        ([1.0, 2.0], [[0.5, np.nan]], r"spline velocities contain NaN"),
    ],
)
def test_from_timing_checks_its_knots(tau, vels, match):
    with pytest.raises(InvalidInputError, match=match):
        CubicSpline.from_timing([0, 0], [1, 0], [[1, 0], [2, 1]], tau, vels)


def test_state_is_position_and_velocity_from_one_look_up():
    spline = random_spline(np.random.default_rng(RNG_SEED))
    inside = np.linspace(spline.times[0], spline.times[-1], 17)
    for t in [*inside, spline.times[0] - 1.0, spline.times[-1] + 1.0, np.float64(0.3), 1]:
        position, velocity = spline.state(t)
        assert np.array_equal(position, spline.position(t))
        assert np.array_equal(velocity, spline.velocity(t))
    times = np.concatenate([inside, [spline.times[-1] + 1.0]])
    position, velocity = spline.state(times)
    assert np.array_equal(position, spline.position(times))
    assert np.array_equal(velocity, spline.velocity(times))


@pytest.mark.parametrize("derivative", [0, 1, 2, 3])
def test_a_scalar_time_evaluates_as_a_one_time_array(derivative):
    spline = random_spline(np.random.default_rng(RNG_SEED))
    for t in [*spline.times, 0.77, spline.times[0] - 0.5, spline.times[-1] + 0.5]:
        value = spline.evaluate(float(t), derivative)
        assert value.shape == (spline.dimension,)
        assert np.array_equal(value, spline.evaluate(np.array([t]), derivative)[0])


@pytest.mark.parametrize(
    "times, message",
    [([0.0, 0.0], "strictly increasing"), ([0.0, np.nan], "NaN"), ([0.0], "K\\+1 >= 2")],
)
def test_bad_knots_are_rejected(times, message):
    n = len(times)
    with pytest.raises(InvalidInputError, match=message):
        CubicSpline(times, np.zeros((n, 2)), np.zeros((n, 2)))


def test_shape_mismatch_and_bad_evaluation_are_rejected():
    with pytest.raises(InvalidInputError, match="shape"):
        CubicSpline([0, 1], np.zeros((2, 2)), np.zeros((3, 2)))
    spline = CubicSpline([0, 1], np.zeros((2, 1)), np.zeros((2, 1)))
    with pytest.raises(InvalidInputError, match="derivative"):
        spline.evaluate(0.5, derivative=4)
    with pytest.raises(InvalidInputError, match="NaN"):
        spline.position(np.nan)
    with pytest.raises(InvalidInputError, match="positive"):
        cubic_piece_cost([0], [0], [1], [0], 0.0)
