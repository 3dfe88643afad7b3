"""The short-path problem: reproduces ξ* when unconstrained, bends around obstacles,
switches running constraints at waypoints inside the horizon."""

from __future__ import annotations

import numpy as np
import pytest

from secmpc_casadi.exceptions import InvalidOptionError
from secmpc_casadi.nlp import NlpResult, SolverStatus
from secmpc_casadi.problems import point_sequence
from secmpc_casadi.short_path import ShortPathOptions, ShortPathResult, ShortPathSolver
from secmpc_casadi.splines import CubicSpline
from tests.solver_doubles import FailingSolver

OBSTACLE = np.array([0.5, 0.0, 0.0, 0.2])  # centre on the straight reference, radius


@pytest.fixture(scope="module")
def problem():
    return point_sequence.build(obstacle=True)


@pytest.fixture(scope="module")
def solver(problem):
    return ShortPathSolver(problem)


def _straight_reference(start=0.0, duration=1.2):
    """Rest to rest from the origin to (1, 0, 0), through the obstacle's centre."""
    return CubicSpline([start, start + duration], [[0, 0, 0], [1.0, 0, 0]], np.zeros((2, 3)))


def _solve(solver, problem, reference, obstacle, time=0.0, q=None, v=None, phases=None):
    parameters = problem.parameter_vector(
        {"targets": point_sequence.DEFAULT_TARGETS.ravel(), "obstacle": obstacle}
    )
    N = solver.options.num_steps
    q = reference.position(time) if q is None else q
    v = reference.velocity(time) if v is None else v
    phases = np.ones(N, dtype=int) if phases is None else phases
    return solver.solve(time, q, v, reference, phases, np.zeros((N, 0)), parameters)


def test_reproduces_the_reference_without_active_constraints(solver, problem):
    solver.reset()
    reference = _straight_reference()
    path = _solve(solver, problem, reference, point_sequence.FAR_AWAY)
    assert path.status is not None and not path.fallback
    assert path.max_violation <= 1e-6
    times = np.linspace(0.0, 1.0, 41)
    # Up to the small home term (w_h = 1e-4, home at the origin).
    np.testing.assert_allclose(path.position(times), reference.position(times), atol=2e-4)
    np.testing.assert_allclose(path.velocity(times), reference.velocity(times), atol=2e-3)


def test_warm_start_from_the_shifted_previous_path(solver, problem):
    solver.reset()
    reference = _straight_reference()
    first = _solve(solver, problem, reference, point_sequence.FAR_AWAY)
    second = _solve(
        solver,
        problem,
        reference,
        point_sequence.FAR_AWAY,
        0.03,
        first.position(0.03),
        first.velocity(0.03),
    )
    assert second.iterations <= 2
    np.testing.assert_allclose(second.position(0.5), first.position(0.5), atol=1e-4)


def test_bends_around_an_obstacle_on_the_reference(solver, problem):
    solver.reset()
    reference = _straight_reference()
    path = _solve(solver, problem, reference, OBSTACLE)
    assert not path.fallback, path.worst_constraint
    distance = np.linalg.norm(path.positions - OBSTACLE[:3], axis=1)
    assert distance.min() >= OBSTACLE[3] - 1e-6
    deviation = np.linalg.norm(path.positions - reference.position(path.times), axis=1)
    assert deviation.max() > 0.1  # it had to leave the straight line
    # Still heads for the goal: the end of the horizon is past the obstacle.
    assert path.positions[-1, 0] > OBSTACLE[0]


def test_running_constraints_switch_with_the_phase_of_each_step(solver, problem):
    """The corridor of phase 2 (from target 1 to target 2) binds only at steps whose
    time lies after the first waypoint."""
    solver.reset()
    N = solver.options.num_steps
    # Reference bulging out of the phase-2 corridor everywhere after t = 0.
    reference = CubicSpline(
        [0.0, 0.5, 1.0], [[1, 0, 0], [1.5, 0.3, 0], [2, 0, 0]], np.zeros((3, 3))
    )
    q0 = reference.position(0.0)
    free = _solve(
        solver,
        problem,
        reference,
        point_sequence.FAR_AWAY,
        q=q0,
        v=np.zeros(3),
        phases=np.ones(N, dtype=int),
    )
    assert np.max(np.abs(free.positions[:, 1])) > 0.25  # phase 1: no corridor, follows ξ*
    phases = np.where(np.arange(1, N + 1) > 6, 2, 1)  # waypoint at 0.6 s
    bound = _solve(
        solver, problem, reference, point_sequence.FAR_AWAY, q=q0, v=np.zeros(3), phases=phases
    )
    assert bound.max_violation <= 1e-6
    band = 0.1
    corridor_steps = bound.positions[1:][phases == 2]
    assert np.all(np.abs(corridor_steps[:, 1]) <= band + 1e-6)
    assert np.abs(bound.positions[1:][phases == 1][:, 1]).max() > band  # free before


@pytest.fixture(scope="module")
def culling_solver(problem):
    return ShortPathSolver(problem, ShortPathOptions(cull_margin=0.3))


def test_culling_drops_far_rows_and_keeps_the_path(culling_solver, solver, problem):
    culling_solver.reset()
    reference = _straight_reference()
    far = np.array([0.5, 1.5, 0.0, 0.2])  # 1.3 m clear of the reference
    first = _solve(culling_solver, problem, reference, far)
    N = culling_solver.options.num_steps
    active = culling_solver.constraint_bounds(np.ones(N, dtype=int))[2]
    assert culling_solver.culled_rows(active).any()  # the last path was far from it
    culled = _solve(culling_solver, problem, reference, far, time=0.1)
    solver.reset()
    _solve(solver, problem, reference, far)
    full = _solve(solver, problem, reference, far, time=0.1)
    assert not first.fallback and not culled.fallback
    np.testing.assert_allclose(culled.positions, full.positions, atol=1e-6)


def test_a_culled_row_broken_by_the_result_is_solved_again_with_every_row(culling_solver, problem):
    culling_solver.reset()
    reference = _straight_reference()
    _solve(culling_solver, problem, reference, point_sequence.FAR_AWAY)
    N = culling_solver.options.num_steps
    active = culling_solver.constraint_bounds(np.ones(N, dtype=int))[2]
    obstacle_rows = np.array(
        [label.constraint == "avoid_obstacle" for label in culling_solver.labels]
    )
    assert culling_solver.culled_rows(active)[obstacle_rows & active].all()  # all were far
    # The obstacle jumps onto the reference: the rows culled from the last path would
    # let the path through it; the check on every row catches that.
    path = _solve(culling_solver, problem, reference, OBSTACLE, time=0.1)
    assert not path.fallback and path.max_violation <= 1e-3
    distance = np.linalg.norm(path.positions - OBSTACLE[:3], axis=1)
    assert distance.min() >= OBSTACLE[3] - 1e-3


def _path_accelerations(path, v0):
    """a_i = (q_{i+1} − 2 q_i + q_{i−1}) / Δ², the virtual q_{−1} = q_0 − Δ v_0."""
    dt = path.times[1] - path.times[0]
    knots = np.vstack([path.positions[0] - dt * v0, path.positions])
    return (knots[2:] - 2 * knots[1:-1] + knots[:-2]) / dt**2


@pytest.fixture(scope="module")
def bounded_solver(problem):
    # ā = 2 m/s² on x and y, none on z
    return ShortPathSolver(problem, ShortPathOptions(max_acceleration=(2.0, 2.0, np.inf)))


def test_acceleration_bounds_hold_where_the_reference_asks_for_more(
    bounded_solver, solver, problem
):
    # The robot stands at the origin; the reference stands 0.5 m away in x and z: pulled
    # back to it, the unbounded path accelerates far beyond 2 m/s².
    far = CubicSpline([0.0, 2.0], [[0.5, 0.0, 0.5], [0.5, 0.0, 0.5]], np.zeros((2, 3)))
    start, rest = np.zeros(3), np.zeros(3)
    solver.reset()
    free = _solve(solver, problem, far, point_sequence.FAR_AWAY, q=start, v=rest)
    assert np.abs(_path_accelerations(free, rest)[:, 0]).max() > 10.0
    bounded_solver.reset()
    path = _solve(bounded_solver, problem, far, point_sequence.FAR_AWAY, q=start, v=rest)
    assert not path.fallback and path.max_violation <= 1e-3
    accelerations = _path_accelerations(path, rest)
    tolerance = 1e-3 / bounded_solver.options.step_s**2  # the acceptable violation, in m/s²
    assert np.abs(accelerations[:, :2]).max() <= 2.0 + tolerance
    assert np.abs(accelerations[:, 2]).max() > 10.0  # z is not bounded
    assert path.positions[-1, 0] > 0.3  # it still heads for the reference
    rows = [label.constraint for label in bounded_solver.labels]
    assert rows.count("max_acceleration") == 2 * 2 * bounded_solver.options.num_steps


def test_an_acceleration_bound_per_dof_must_match_the_problem(problem):
    with pytest.raises(InvalidOptionError, match="max_acceleration has 2 entries"):
        ShortPathSolver(problem, ShortPathOptions(max_acceleration=(1.0, 1.0)), build_solver=False)


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"horizon_s": 1.05}, "multiple of step_s"),
        ({"step_s": 0.0}, "step_s must be positive"),
        ({"horizon_s": 0.05}, "horizon_s must be"),
        ({"acceleration_weight": -1.0}, "acceleration_weight"),
        ({"cull_margin": 0.0}, "cull_margin must be positive"),
        ({"max_acceleration": 0.0}, "max_acceleration must be a positive number"),
        ({"max_acceleration": (1.0, float("nan"))}, "max_acceleration must be"),
    ],
)
def test_bad_options(options, match):
    with pytest.raises(InvalidOptionError, match=match):
        ShortPathOptions(**options)


@pytest.mark.parametrize("brake_s", [None, 0.35])
def test_a_hold_brakes_from_the_state_at_a_constant_rate_then_stands(solver, brake_s):
    q, v = np.array([0.1, 0.2, 0.3]), np.array([1.0, -0.5, 0.0])
    path = solver.hold(2.0, q, v, brake_s)
    step = solver.options.step_s
    brake = step if brake_s is None else 4 * step  # rounded up to whole steps
    np.testing.assert_allclose(path.position(2.0), q)
    np.testing.assert_allclose(path.velocity(2.0), v)
    middle = 2.0 + brake / 2
    np.testing.assert_allclose(path.velocity(middle), v / 2, atol=1e-12)  # linear in time
    np.testing.assert_allclose(path.position(2.0 + brake), q + v * brake / 2, atol=1e-12)
    for t in (2.0 + brake, 2.0 + brake + 0.05, 4.0):
        np.testing.assert_allclose(path.velocity(t), 0.0, atol=1e-12)
        np.testing.assert_allclose(path.position(t), q + v * brake / 2, atol=1e-12)
    assert path.hold and path.fallback


def test_a_hold_stops_at_a_joint_limit_and_holds_without_a_velocity(solver, problem):
    upper = problem.q_upper
    q = upper - 0.01
    path = solver.hold(0.0, q, np.full(3, 5.0))
    assert np.all(path.positions <= upper + 1e-12)
    np.testing.assert_allclose(path.positions[-1], upper)
    still = solver.hold(0.0, q, None)
    np.testing.assert_allclose(still.positions, np.tile(q, (len(still.times), 1)))
    np.testing.assert_allclose(solver.hold(0.0, q, [np.nan] * 3).velocities, 0.0)


@pytest.mark.parametrize("reference_guess", [True, False])
def test_a_new_reference_that_keeps_the_rows_is_the_initial_guess(problem, reference_guess):
    # A path planned along one reference, then a new reference (a progression, a moved
    # waypoint): ξ* keeps every row, so the solve starts from it, not from the old path.
    options = ShortPathOptions(reference_guess=reference_guess)
    solver = ShortPathSolver(problem, options)
    solver.reset()
    old = _solve(solver, problem, _straight_reference(), point_sequence.FAR_AWAY)
    turned = CubicSpline([0.0, 1.2], [[0, 0, 0], [0.0, 1.0, 0.5]], np.zeros((2, 3)))
    N = options.num_steps
    parameters = problem.parameter_vector(
        {"targets": point_sequence.DEFAULT_TARGETS.ravel(), "obstacle": point_sequence.FAR_AWAY}
    )
    inputs = solver.solver_inputs(
        0.0, np.zeros(3), np.zeros(3), turned, np.ones(N, dtype=int), np.zeros((N, 0)), parameters
    )
    expected = turned if reference_guess else old
    np.testing.assert_allclose(
        inputs.x0.reshape(N, -1), expected.position(solver.step_times), atol=1e-9
    )
    path = _solve(solver, problem, turned, point_sequence.FAR_AWAY, q=np.zeros(3), v=np.zeros(3))
    assert not path.fallback
    np.testing.assert_allclose(path.positions, turned.position(path.times), atol=2e-4)


def test_the_previous_path_stays_the_guess_where_the_reference_breaks_a_row(solver, problem):
    solver.reset()
    reference = _straight_reference()
    first = _solve(solver, problem, reference, OBSTACLE)  # bends around the obstacle
    inputs = solver.solver_inputs(
        0.03,
        first.position(0.03),
        first.velocity(0.03),
        reference,
        np.ones(solver.options.num_steps, dtype=int),
        np.zeros((solver.options.num_steps, 0)),
        problem.parameter_vector(
            {"targets": point_sequence.DEFAULT_TARGETS.ravel(), "obstacle": OBSTACLE}
        ),
    )
    guess = inputs.x0.reshape(solver.options.num_steps, -1)
    within = 0.03 + solver.step_times <= first.times[-1]  # beyond it: ξ*
    np.testing.assert_allclose(
        guess[within], first.position(0.03 + solver.step_times)[within], atol=1e-9
    )


def _stopped_early(solver, z, status, cost):
    g = np.zeros(solver.family.ng)
    zeros = np.zeros(z.size)
    return NlpResult(z, cost, g, zeros, g, status, 6, 1.0, 0.0)


def test_a_capped_iterate_worse_than_a_feasible_guess_gives_way_to_it(solver, problem):
    N = solver.options.num_steps
    reference = _straight_reference()
    parameters = problem.parameter_vector(
        {"targets": point_sequence.DEFAULT_TARGETS.ravel(), "obstacle": point_sequence.FAR_AWAY}
    )
    inputs = solver.solver_inputs(
        0.0,
        np.zeros(3),
        np.zeros(3),
        reference,
        np.ones(N, dtype=int),
        np.zeros((N, 0)),
        parameters,
    )
    guess = inputs.x0  # ξ* itself: feasible, cost ≈ 0
    wild = guess + 0.1  # a feasible iterate 10 cm off, at a high cost
    for status, expected in (
        (SolverStatus.ITERATION_LIMIT, guess),
        (SolverStatus.TIME_LIMIT, guess),
        (SolverStatus.SOLVED, wild),  # a converged solve is kept as it is
        (SolverStatus.FAILED, wild),  # a failure stays one (the cycle falls back)
    ):
        result = _stopped_early(solver, wild, status, 10.0)
        kept = solver._no_worse_than_guess(result, guess, inputs.p, inputs.lbg, inputs.ubg)
        np.testing.assert_array_equal(kept.x, expected)
    cheap = _stopped_early(solver, wild, SolverStatus.ITERATION_LIMIT, 0.0)
    kept = solver._no_worse_than_guess(cheap, guess, inputs.p, inputs.lbg, inputs.ubg)
    np.testing.assert_array_equal(kept.x, wild)  # the iterate costs less: kept
    blocked = problem.parameter_vector(
        {"targets": point_sequence.DEFAULT_TARGETS.ravel(), "obstacle": OBSTACLE}
    )
    blocked_inputs = solver.solver_inputs(
        0.0, np.zeros(3), np.zeros(3), reference, np.ones(N, dtype=int), np.zeros((N, 0)), blocked
    )
    result = _stopped_early(solver, wild, SolverStatus.ITERATION_LIMIT, 10.0)
    kept = solver._no_worse_than_guess(
        result, guess, blocked_inputs.p, blocked_inputs.lbg, blocked_inputs.ubg
    )
    np.testing.assert_array_equal(kept.x, wild)  # ξ* runs through the obstacle: no guess


def test_a_fallback_that_runs_into_a_new_obstacle_brakes_to_a_hold(problem, monkeypatch):
    solver = ShortPathSolver(problem)
    solver.reset()
    reference = _straight_reference()
    first = _solve(solver, problem, reference, point_sequence.FAR_AWAY)  # straight on
    time = 0.03
    q, v = first.position(time), first.velocity(time)
    monkeypatch.setattr(solver, "solver", lambda options: FailingSolver())
    clear = _solve(solver, problem, reference, point_sequence.FAR_AWAY, time, q, v)
    assert clear.fallback and not clear.hold  # the previous path, shifted
    ahead = np.array([*first.position(0.6), 0.1])  # an obstacle put on it, ahead
    blocked = _solve(solver, problem, reference, ahead, time, q, v)
    assert blocked.fallback and blocked.hold  # braking, not running into it
    np.testing.assert_allclose(blocked.positions[0], q)
    assert np.linalg.norm(blocked.velocities[-1]) == 0.0
    assert np.linalg.norm(blocked.positions - ahead[:3], axis=1).min() > ahead[3]


def test_the_rows_are_compiled_with_a_generated_solver_and_keep_their_values(problem):
    compiled = ShortPathSolver(problem)
    in_the_machine = ShortPathSolver(problem, build_solver=False)  # rows compile in prepare
    assert compiled._rows.compiled and not in_the_machine._rows.compiled
    rng = np.random.default_rng(3)
    for _ in range(3):
        z = rng.normal(size=compiled.lbx.size)
        p = rng.normal(size=compiled.parameter_layout(False).size)
        for got, want in zip(compiled._rows(z, p), in_the_machine._rows(z, p), strict=True):
            # The same arithmetic up to rounding: a native build fuses multiply-adds.
            np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13)
    in_the_machine.prepare()
    assert in_the_machine._rows.compiled


def test_a_path_state_is_its_position_and_velocity():
    rng = np.random.default_rng(5)
    reference = CubicSpline([0.0, 0.4, 1.3], rng.normal(size=(3, 3)), rng.normal(size=(3, 3)))
    times = 0.2 + 0.1 * np.arange(11)
    deviation = CubicSpline(times, rng.normal(size=(11, 3)), rng.normal(size=(11, 3)))
    path = ShortPathResult(
        times,
        rng.normal(size=(11, 3)),
        rng.normal(size=(11, 3)),
        np.ones(10, dtype=int),
        None,
        0,
        0.0,
        0.0,
        None,
        reference=reference,
        deviation=deviation,
    )
    for t in [0.0, 0.2, 0.25, 0.7, 1.2, 1.25, 2.0, np.float64(0.33), 1]:
        position, velocity = path.state(t)
        assert np.array_equal(position, path.position(t))
        assert np.array_equal(velocity, path.velocity(t))
    grid = np.linspace(-0.1, 1.5, 23)
    position, velocity = path.state(grid)
    assert np.array_equal(position, path.position(grid))
    assert np.array_equal(velocity, path.velocity(grid))
