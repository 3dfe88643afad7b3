import dataclasses

import casadi as ca
import numpy as np
import pytest

from secmpc_casadi.exceptions import InvalidInputError, InvalidOptionError
from secmpc_casadi.nlp import SolverStatus
from secmpc_casadi.options import NlpSolverOptions, SolverBackend
from secmpc_casadi.timing import TimingOptions, TimingProblem
from tests.canonical_problems import random_timing_problem, single_piece_objective
from tests.solver_doubles import FailingFirstSolver

SEED = 3
IPOPT = TimingOptions(solver=NlpSolverOptions(backend=SolverBackend.IPOPT, tolerance=1e-10))
_problems: dict = {}


def problem(K, d, options=None) -> TimingProblem:
    """Build each (K, d, options) once per session: compiling costs about a second."""
    key = (K, d, options)
    if key not in _problems:
        _problems[key] = TimingProblem(K, d, options)
    return _problems[key]


@pytest.mark.parametrize("K, d", [(2, 1), (3, 2), (4, 3)])
def test_generated_sqp_matches_ipopt(K, d):
    rng = np.random.default_rng(SEED)
    for _ in range(5):
        x0, v0, waypoints = random_timing_problem(rng, K, d)
        sqp = problem(K, d).solve(x0, v0, waypoints)
        reference = problem(K, d, IPOPT).solve(x0, v0, waypoints, warm_start=sqp)
        assert sqp.status is SolverStatus.SOLVED
        assert reference.status is SolverStatus.SOLVED
        assert sqp.cost == pytest.approx(reference.cost, rel=1e-7)
        np.testing.assert_allclose(sqp.tau, reference.tau, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(sqp.vels, reference.vels, rtol=1e-5, atol=1e-6)


def test_backends_agree_and_cost_is_the_full_objective():
    rng = np.random.default_rng(SEED)
    x0, v0, waypoints = random_timing_problem(rng, 3, 2)
    generated = problem(3, 2).solve(x0, v0, waypoints, time_cost=2.0, ctrl_cost=0.5)
    in_process = problem(3, 2, TimingOptions(solver=NlpSolverOptions(backend="sqp"))).solve(
        x0, v0, waypoints, time_cost=2.0, ctrl_cost=0.5
    )
    assert generated.iterations == in_process.iterations > 0
    np.testing.assert_allclose(generated.decision, in_process.decision, atol=1e-10)
    spline = generated.spline()
    assert generated.cost == pytest.approx(2.0 * spline.duration + 0.5 * spline.control_cost())


def test_single_piece_closed_form_is_the_global_optimum():
    rng = np.random.default_rng(SEED)
    single = problem(1, 3)
    grid = np.linspace(0.01, 20.0, 400001)
    for _ in range(30):
        x0, v0, waypoints = random_timing_problem(rng, 1, 3)
        v0 = v0 * rng.uniform(0, 10)  # also fast starts that overshoot
        result = single.solve(x0, v0, waypoints)
        values = single_piece_objective(grid, x0, v0, waypoints[0], 1.0, 1.0)
        assert result.status is SolverStatus.SOLVED
        assert result.cost == pytest.approx(
            single_piece_objective(result.tau, x0, v0, waypoints[0], 1.0, 1.0)[0], rel=1e-12
        )
        assert result.cost <= values.min() + 1e-9
        assert abs(result.tau[0] - grid[np.argmin(values)]) < 1e-3


def test_single_piece_rest_to_rest_closed_form():
    # c τ + α 12 |Δ|²/τ³ is minimal at τ = (36 α |Δ|² / c)^{1/4}
    result = problem(1, 2).solve([0, 0], [0, 0], [[3.0, 4.0]], time_cost=2.0, ctrl_cost=0.5)
    assert result.tau[0] == pytest.approx((36 * 0.5 * 25 / 2.0) ** 0.25, rel=1e-12)


def test_single_waypoint_problem_solved_many_times_without_crash():
    # Regression for the sqpmethod + qrqp heap corruption on one-variable problems.
    rng = np.random.default_rng(SEED)
    single = problem(1, 3)
    for _ in range(2000):
        x0, v0, waypoints = random_timing_problem(rng, 1, 3)
        result = single.solve(x0, 5 * v0, waypoints, ctrl_cost=rng.uniform(0, 3))
        assert np.isfinite(result.tau[0]) and result.tau[0] >= 0.01
    limited = problem(1, 3, TimingOptions(max_acceleration=2.0))
    for _ in range(30):
        x0, v0, waypoints = random_timing_problem(rng, 1, 3)
        result = limited.solve(x0, v0, waypoints)
        assert result.status is SolverStatus.SOLVED


def test_random_invariants():
    rng = np.random.default_rng(SEED)
    count = 0
    for K, d in [(2, 1), (3, 2), (4, 3), (5, 3)]:
        for _ in range(10):
            x0, v0, waypoints = random_timing_problem(rng, K, d)
            tau_min = rng.uniform(0.01, 0.5)
            cold = problem(K, d).solve(
                x0, v0, waypoints, tau_min=tau_min, ctrl_cost=rng.uniform(0.1, 3)
            )
            assert cold.status is SolverStatus.SOLVED, cold
            assert np.all(cold.tau >= tau_min - 1e-12)
            assert np.all(np.isfinite(cold.decision))
            warm = problem(K, d).solve(x0, v0, waypoints, warm_start=cold, tau_min=tau_min)
            count += 1
            assert warm.status is SolverStatus.SOLVED
    assert count == 40


def test_warm_solve_equals_cold_solve():
    rng = np.random.default_rng(SEED)
    for _ in range(10):
        x0, v0, waypoints = random_timing_problem(rng, 4, 3)
        cold = problem(4, 3).solve(x0, v0, waypoints)
        warm = problem(4, 3).solve(x0, v0, waypoints, warm_start=cold)
        assert warm.iterations <= 1
        np.testing.assert_allclose(warm.decision, cold.decision, atol=1e-8)
        # a warm start from a slightly different problem converges to the same optimum
        nearby = problem(4, 3).solve(x0, v0, waypoints + 0.01)
        rewarmed = problem(4, 3).solve(x0, v0, waypoints, warm_start=nearby)
        np.testing.assert_allclose(rewarmed.decision, cold.decision, atol=1e-6)


def test_drop_first_piece_warm_starts_the_next_phase():
    rng = np.random.default_rng(SEED)
    x0, v0, waypoints = random_timing_problem(rng, 4, 2)
    full = problem(4, 2).solve(x0, v0, waypoints)
    shifted = full.drop_first_piece()
    # Bellman: from (x_1, v_1) the remaining solution is optimal as it is
    rest = problem(3, 2).solve(waypoints[0], full.vels[0], waypoints[1:], warm_start=shifted)
    assert rest.iterations <= 1
    np.testing.assert_allclose(rest.tau, full.tau[1:], atol=1e-7)
    np.testing.assert_allclose(rest.vels, full.vels[1:], atol=1e-7)


def test_iteration_cap_returns_the_last_iterate_with_its_status():
    capped = TimingOptions(solver=NlpSolverOptions(max_iterations=1))
    rng = np.random.default_rng(SEED)
    x0, v0, waypoints = random_timing_problem(rng, 3, 2)
    result = problem(3, 2, capped).solve(x0, v0, waypoints)
    assert result.status is SolverStatus.ITERATION_LIMIT
    assert result.iterations == 1
    assert np.all(np.isfinite(result.decision)) and np.all(result.tau >= 0.01)


@pytest.mark.parametrize(
    "limits",
    [
        {"max_velocity": 0.8},
        {"max_acceleration": (1.0, 2.0)},
        {"max_jerk": 3.0},
        {"max_velocity": 1.0, "max_acceleration": 1.5, "max_jerk": 6.0},
    ],
)
def test_limits_hold_on_densely_sampled_splines(limits):
    options = TimingOptions(ctrl_cost=0.05, **limits)
    rng = np.random.default_rng(SEED)
    unlimited_violations = 0
    for _ in range(5):
        x0, _, waypoints = random_timing_problem(rng, 3, 2)
        v0 = np.zeros(2)  # a state that satisfies every limit
        result = problem(3, 2, options).solve(x0, v0, waypoints)
        assert result.status is SolverStatus.SOLVED, result
        spline = result.spline()
        t = np.linspace(0, spline.duration, 20001)
        for name, order in (("max_velocity", 1), ("max_acceleration", 2), ("max_jerk", 3)):
            if name in limits:
                bound = np.broadcast_to(limits[name], (2,))
                assert np.all(np.abs(spline.evaluate(t, order)) <= bound * (1 + 1e-6) + 1e-7)
        free = problem(3, 2, TimingOptions(ctrl_cost=0.05)).solve(x0, v0, waypoints).spline()
        tf = np.linspace(0, free.duration, 20001)
        for name, order in (("max_velocity", 1), ("max_acceleration", 2), ("max_jerk", 3)):
            if name in limits:
                bound = np.broadcast_to(limits[name], (2,))
                unlimited_violations += np.any(np.abs(free.evaluate(tf, order)) > bound * 1.01)
    assert unlimited_violations > 0, "the limits were never active: the test shows nothing"


def test_tangent_mode_keeps_velocities_along_the_tangents():
    options = TimingOptions(tangent_velocities=True)
    rng = np.random.default_rng(SEED)
    for _ in range(5):
        x0, v0, waypoints = random_timing_problem(rng, 4, 3)
        result = problem(4, 3, options).solve(x0, v0, waypoints)
        free = problem(4, 3).solve(x0, v0, waypoints)
        assert result.status is SolverStatus.SOLVED
        positions = np.vstack([x0, waypoints])
        tangents = positions[2:] - positions[:-2]
        cross = np.cross(result.vels, tangents)
        np.testing.assert_allclose(cross, 0.0, atol=1e-9)
        assert result.cost >= free.cost - 1e-9  # a restriction of the full problem


def test_tangent_mode_with_velocity_limit():
    options = TimingOptions(tangent_velocities=True, max_velocity=0.5, ctrl_cost=0.05)
    x0, v0, waypoints = np.zeros(2), np.zeros(2), np.array([[1.0, 0.0], [2.0, 0.5], [3.0, 0.0]])
    result = problem(3, 2, options).solve(x0, v0, waypoints)
    assert result.status is SolverStatus.SOLVED
    spline = result.spline()
    assert np.max(np.abs(spline.velocity(np.linspace(0, spline.duration, 5001)))) <= 0.5 + 1e-6


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"x0": [0, 0]}, "x0 must have shape"),
        ({"waypoints": [[1, 2, 3]]}, "waypoints must have shape"),
        ({"v0": [0, np.nan, 0]}, "v0 contains NaN"),
        ({"waypoints": [[1, 2, np.inf], [0, 0, 0]]}, "waypoints contains NaN or inf"),
    ],
)
def test_bad_inputs_are_rejected(kwargs, message):
    arguments = {"x0": np.zeros(3), "v0": np.zeros(3), "waypoints": np.ones((2, 3))}
    arguments.update(kwargs)
    with pytest.raises(InvalidInputError, match=message):
        problem(2, 3).solve(**arguments)


@pytest.mark.parametrize(
    "options, message",
    [
        ({"time_cost": -1.0}, "time_cost must be positive"),
        ({"time_cost": 0.0}, "time_cost must be positive"),
        ({"ctrl_cost": -0.1}, "ctrl_cost must be non-negative"),
        ({"tau_min": 0.0}, "tau_min must be positive"),
        ({"max_jerk": -2.0}, "max_jerk must be positive"),
    ],
)
def test_bad_options_are_rejected(options, message):
    with pytest.raises(InvalidOptionError, match=message):
        TimingOptions(**options)


def test_bad_sizes_and_warm_starts_are_rejected():
    with pytest.raises(InvalidInputError, match="K must be ≥ 1"):
        TimingProblem(0, 3)
    with pytest.raises(InvalidInputError, match="dimension"):
        TimingProblem(2, 0)
    with pytest.raises(InvalidOptionError, match="backend"):
        NlpSolverOptions(backend="simplex")
    rng = np.random.default_rng(SEED)
    x0, v0, waypoints = random_timing_problem(rng, 3, 2)
    other = problem(3, 2).solve(x0, v0, waypoints)
    with pytest.raises(InvalidInputError, match="warm start has K=3"):
        problem(2, 2).solve(x0, v0, waypoints[:2], warm_start=other)
    with pytest.raises(InvalidOptionError, match="time_cost"):
        problem(2, 2).solve(x0, v0, waypoints[:2], time_cost=-1)


def test_options_are_frozen_and_hashable():
    options = TimingOptions(max_velocity=[1, 2])
    assert options.max_velocity == (1.0, 2.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        options.tau_min = 1.0  # type: ignore[misc]
    assert hash(options.structure_key())


# -- hard limits: honest verdicts ------------------------------------------------------
HARD_LIMITS = {"max_velocity": 1.0, "max_acceleration": 2.0}


def dense_excess(result, limits, samples=20001) -> float:
    """Largest excess over a limit on the densely sampled spline (the first piece may
    keep a measured start velocity above the velocity limit)."""
    spline = result.spline()
    t = np.linspace(0.0, spline.duration, samples)
    d = result.waypoints.shape[1]
    excess = 0.0
    for name, order in (("max_velocity", 1), ("max_acceleration", 2), ("max_jerk", 3)):
        if name in limits:
            bound = np.broadcast_to(limits[name], (d,))
            if order == 1:
                first = t <= spline.times[1]
                values = np.abs(spline.evaluate(t, 1))
                excess = max(
                    excess,
                    float(np.max(values[first] - np.maximum(bound, np.abs(result.v0)))),
                    float(np.max(values[~first] - bound, initial=0.0)),
                )
            else:
                excess = max(excess, float(np.max(np.abs(spline.evaluate(t, order)) - bound)))
    return excess


@pytest.mark.parametrize("ctrl_cost", [1e-4, 0.01])
def test_cold_solves_with_hard_limits_converge_and_keep_them(ctrl_cost):
    # Issue 12: 7 dofs, K = 5 waypoints in [−1, 1]⁷, |v| ≤ 1, |a| ≤ 2, cold solves. They
    # ended at the iteration cap, returned as usable, some breaking the velocity limit.
    options = TimingOptions(ctrl_cost=ctrl_cost, **HARD_LIMITS)
    reference = dataclasses.replace(options, solver=NlpSolverOptions(backend="ipopt"))
    rng = np.random.default_rng(SEED)
    for _ in range(5):
        waypoints = rng.uniform(-1.0, 1.0, (5, 7))
        result = problem(5, 7, options).solve(np.zeros(7), np.zeros(7), waypoints)
        assert result.status is SolverStatus.SOLVED and result.retries == 0, result
        assert result.usable and result.limit_violation <= 1e-6
        assert dense_excess(result, HARD_LIMITS) <= 1e-6
        ipopt = problem(5, 7, reference).solve(np.zeros(7), np.zeros(7), waypoints)
        assert ipopt.status is SolverStatus.SOLVED
        assert result.cost <= ipopt.cost * (1 + 1e-6)  # no stray local optimum


def test_every_usable_result_keeps_the_limits_and_the_others_say_why():
    rng = np.random.default_rng(SEED)
    limits = {"max_velocity": 0.8, "max_acceleration": 1.5, "max_jerk": 6.0}
    verdicts = set()
    for cap in (1, 2, 50):
        solver = NlpSolverOptions(max_iterations=cap)
        options = TimingOptions(ctrl_cost=1e-3, solver=solver, **limits)
        timing = problem(3, 2, options)
        for _ in range(4):
            x0, _, waypoints = random_timing_problem(rng, 3, 2)
            v0 = rng.uniform(-0.5, 0.5, 2)
            tau, vels = rng.uniform(0.05, 2.0, 3), rng.uniform(-2.0, 2.0, (2, 2))
            warm = timing.guess(x0, v0, waypoints, tau, vels)  # often far outside the limits
            for start in (None, warm):
                result = timing.solve(x0, v0, waypoints, warm_start=start, robust_retry=False)
                verdicts.add(result.status)
                excess = dense_excess(result, limits)
                if result.usable:
                    assert excess <= 1e-6, result
                else:
                    assert result.status not in (SolverStatus.SOLVED, SolverStatus.ITERATION_LIMIT)
                if excess > 1e-6:
                    assert result.status is SolverStatus.CONSTRAINT_VIOLATION
    assert SolverStatus.ITERATION_LIMIT in verdicts  # capped results say so


def test_a_capped_solve_that_breaks_a_limit_is_reported_not_usable():
    solver = NlpSolverOptions(max_iterations=1)
    options = TimingOptions(ctrl_cost=1e-3, solver=solver, **HARD_LIMITS)
    rng = np.random.default_rng(SEED)
    x0, v0, waypoints = random_timing_problem(rng, 3, 2)
    timing = problem(3, 2, options)
    fast = timing.guess(x0, np.zeros(2), waypoints, [0.05] * 3, np.zeros((2, 2)))
    result = timing.solve(x0, np.zeros(2), waypoints, warm_start=fast, robust_only=True)
    assert result.status is SolverStatus.CONSTRAINT_VIOLATION
    assert not result.usable
    assert result.limit_violation == pytest.approx(dense_excess(result, HARD_LIMITS), rel=1e-3)


def test_a_start_above_the_velocity_limit_is_kept_on_the_first_piece_only():
    options = TimingOptions(ctrl_cost=1e-3, **HARD_LIMITS)
    waypoints = np.array([[1.0, 0.5], [0.0, 1.0], [-1.0, 0.0]])
    result = problem(3, 2, options).solve(np.zeros(2), np.array([3.0, 0.0]), waypoints)
    assert result.status is SolverStatus.SOLVED and result.usable
    assert dense_excess(result, HARD_LIMITS) <= 1e-6
    spline = result.spline()
    later = np.linspace(spline.times[1], spline.duration, 2001)
    assert np.max(np.abs(spline.velocity(later))) <= 1.0 + 1e-6


# -- several cubic pieces per interval --------------------------------------------------
def test_more_pieces_without_limits_change_nothing():
    rng = np.random.default_rng(SEED)
    x0, v0, waypoints = random_timing_problem(rng, 3, 2)
    one = problem(3, 2).solve(x0, v0, waypoints)
    two = problem(3, 2, TimingOptions(pieces_per_interval=2)).solve(x0, v0, waypoints)
    assert two.status is SolverStatus.SOLVED and two.pieces_per_interval == 2
    assert two.cost == pytest.approx(one.cost, rel=1e-8)
    np.testing.assert_allclose(two.tau, one.tau, rtol=1e-6)
    t = np.linspace(0.0, one.spline().duration, 501)
    np.testing.assert_allclose(two.spline().position(t), one.spline().position(t), atol=1e-6)


def test_more_pieces_with_limits_are_never_slower_and_keep_the_limits():
    rng = np.random.default_rng(SEED)
    single = TimingOptions(ctrl_cost=1e-4, **HARD_LIMITS)
    double = dataclasses.replace(single, pieces_per_interval=2)
    for _ in range(3):
        x0, _, waypoints = random_timing_problem(rng, 3, 2)
        one = problem(3, 2, single).solve(x0, np.zeros(2), waypoints)
        two = problem(3, 2, double).solve(x0, np.zeros(2), waypoints)
        assert two.status is SolverStatus.SOLVED and two.usable
        assert two.inner_positions.shape == (3, 1, 2)
        assert dense_excess(two, HARD_LIMITS) <= 1e-6
        assert two.cost <= one.cost + 1e-9  # more freedom, and IPOPT finds it here
    rest = problem(2, 2, double).solve(
        waypoints[0], two.vels[0], waypoints[1:], warm_start=two.drop_first_piece()
    )
    np.testing.assert_allclose(rest.tau, two.tau[1:], rtol=1e-4)


def test_the_layouts_name_the_inner_knots_and_the_limits():
    rng = np.random.default_rng(SEED)
    x0, _, waypoints = random_timing_problem(rng, 3, 2)
    single = TimingOptions(ctrl_cost=1e-4, **HARD_LIMITS)
    double = problem(3, 2, dataclasses.replace(single, pieces_per_interval=2))
    result = double.solve(x0, np.zeros(2), waypoints)
    blocks = double.decision_layout().unpack(result.decision)
    np.testing.assert_array_equal(blocks["tau"], result.tau)
    for k in range(3):
        np.testing.assert_array_equal(blocks[f"inner_positions_{k + 1}"], result.inner_positions[k])
        assert blocks[f"inner_velocities_{k + 1}"].shape == (1, 2)
    inputs = double.solver_inputs(x0, np.zeros(2), waypoints)
    parameters = double.parameter_layout().unpack(inputs.p)
    for name in HARD_LIMITS:
        np.testing.assert_array_equal(parameters[name], double.limits[name])
    # a cold start with limits and several pieces is a feasible point of the m-piece rows
    x, p, _, g = double.family.transcription
    rows = ca.Function("rows", [x, p], [g])(inputs.x0, inputs.p).full().ravel()
    assert np.all(rows <= inputs.ubg) and np.all(rows >= inputs.lbg)
    assert np.all(inputs.x0 <= inputs.ubx) and np.all(inputs.x0 >= inputs.lbx)
    assert double.solved_by_ipopt and not problem(3, 2, single).solved_by_ipopt


def test_ipopt_rows_are_two_sided_and_hold_at_the_solution():
    rng = np.random.default_rng(SEED)
    x0, _, waypoints = random_timing_problem(rng, 3, 2)
    single = TimingOptions(ctrl_cost=1e-4, **HARD_LIMITS)
    triple = problem(3, 2, dataclasses.replace(single, pieces_per_interval=3))
    # per piece and dof: start and end acceleration, one velocity control point (N = 1)
    assert triple.limit_row_names == (
        "start acceleration",
        "end acceleration",
        "middle control point of velocity segment 1/1",
    )
    assert triple.num_constraints == 3 * 3 * 3 * 2
    v0 = np.array([1.5, 0.0])  # above the velocity limit: allowed on the first piece
    inputs = triple.solver_inputs(x0, v0, waypoints)
    np.testing.assert_array_equal(inputs.lbg, -inputs.ubg)
    np.testing.assert_allclose(inputs.ubg.reshape(9, 3, 2)[0, 2], [1.5, 1.0])
    np.testing.assert_allclose(inputs.ubg.reshape(9, 3, 2)[1:, 2], 1.0)
    result = triple.solve(x0, v0, waypoints)
    assert result.status is SolverStatus.SOLVED and result.usable
    assert dense_excess(result, HARD_LIMITS) <= 1e-6


def test_a_failed_cold_solve_with_several_pieces_is_retried_from_the_one_piece_optimum():
    rng = np.random.default_rng(SEED)
    x0, _, waypoints = random_timing_problem(rng, 3, 2)
    single = TimingOptions(ctrl_cost=1e-4, **HARD_LIMITS)
    double = TimingProblem(3, 2, dataclasses.replace(single, pieces_per_interval=2))
    double._solver = FailingFirstSolver(double._nlp)
    result = double.solve(x0, np.zeros(2), waypoints)
    seed = problem(3, 2, single).solve(x0, np.zeros(2), waypoints)
    assert result.status is SolverStatus.SOLVED and result.usable and result.retries == 1
    assert result.iterations > seed.iterations  # the seed solve's and the retry's
    assert result.cost <= seed.cost + 1e-9  # from a feasible point of the rows (m = 2)
    assert dense_excess(result, HARD_LIMITS) <= 1e-6


def test_a_warm_solve_with_several_pieces_reaches_the_cold_optimum():
    rng = np.random.default_rng(SEED)
    x0, _, waypoints = random_timing_problem(rng, 3, 2)
    options = TimingOptions(ctrl_cost=1e-4, pieces_per_interval=3, **HARD_LIMITS)
    triple = problem(3, 2, options)
    first = triple.solve(x0, np.zeros(2), waypoints)
    moved = waypoints + 1e-3
    warm = triple.solve(x0, np.zeros(2), moved, warm_start=first)
    cold = triple.solve(x0, np.zeros(2), moved)
    assert warm.status is SolverStatus.SOLVED and warm.usable and warm.retries == 0
    assert warm.cost == pytest.approx(cold.cost, rel=1e-6)
    np.testing.assert_allclose(warm.tau, cold.tau, rtol=1e-4)
    assert dense_excess(warm, HARD_LIMITS) <= 1e-6


def test_a_looser_optimality_tolerance_stops_earlier_feasible_and_near_the_optimum():
    rng = np.random.default_rng(SEED)
    x0, _, waypoints = random_timing_problem(rng, 3, 2)
    options = TimingOptions(ctrl_cost=1e-4, pieces_per_interval=3, **HARD_LIMITS)
    loose = dataclasses.replace(options, optimality_tolerance=1e-4)
    assert loose.structure_key() != options.structure_key()
    tight = problem(3, 2, options).solve(x0, np.zeros(2), waypoints)
    early = problem(3, 2, loose).solve(x0, np.zeros(2), waypoints)
    assert early.status is SolverStatus.SOLVED and early.usable
    assert early.iterations <= tight.iterations
    assert dense_excess(early, HARD_LIMITS) <= 1e-6  # the rows still hold to 1e-8
    assert tight.cost <= early.cost <= tight.cost * (1 + 1e-3)
    np.testing.assert_allclose(early.tau, tight.tau, rtol=1e-2)
    moved = waypoints + 1e-3  # a warm solve with the same tolerance: the cold one's optimum
    warm = problem(3, 2, loose).solve(x0, np.zeros(2), moved, warm_start=early)
    cold = problem(3, 2, options).solve(x0, np.zeros(2), moved)
    assert warm.usable and warm.retries == 0 and dense_excess(warm, HARD_LIMITS) <= 1e-6
    assert cold.cost <= warm.cost <= cold.cost * (1 + 1e-3)


@pytest.mark.parametrize("tolerance", [0.0, -1e-4, float("nan"), "1e-4"])
def test_bad_optimality_tolerances_are_rejected(tolerance):
    with pytest.raises(InvalidOptionError, match="optimality_tolerance"):
        TimingOptions(optimality_tolerance=tolerance)


@pytest.mark.parametrize("pieces", [0, 9, 1.5])
def test_bad_pieces_per_interval_are_rejected(pieces):
    with pytest.raises(InvalidOptionError, match="pieces_per_interval"):
        TimingOptions(pieces_per_interval=pieces)


def test_limits_of_the_wrong_length_are_rejected():
    with pytest.raises(InvalidInputError, match="max_velocity has 2 entries"):
        TimingProblem(2, 3, TimingOptions(max_velocity=(1.0, 2.0)))


def test_single_piece_that_overflows_fails_instead_of_raising():
    """|Δ|² beyond the floats (waypoints of 1e300): a FAILED result, not a LinAlgError."""
    with np.errstate(over="ignore"):
        result = TimingProblem(1, 2).solve([0.0, 0.0], [0.0, 0.0], [[1e300, 1e300]])
    assert result.status is SolverStatus.FAILED and np.isnan(result.tau[0])


def test_solver_inputs_are_the_callers_to_change():
    # Without limits the bounds are kept between solves; solver_inputs hands out copies.
    rng = np.random.default_rng(SEED)
    x0, v0, waypoints = random_timing_problem(rng, 3, 2)
    timing = problem(3, 2)
    before = timing.solve(x0, v0, waypoints)
    inputs = timing.solver_inputs(x0, v0, waypoints)
    assert np.all(inputs.lbx[:3] == timing.options.tau_min)
    inputs.lbx[:] = 1.0
    inputs.ubx[:] = 2.0
    after = timing.solve(x0, v0, waypoints)
    np.testing.assert_array_equal(after.decision, before.decision)
    assert timing.solver_inputs(x0, v0, waypoints).lbx[0] == timing.options.tau_min
