"""Row screening: the short path solved with the S rows of each step closest to
violation gives the full solve's path, and a left-out row that the result breaks is
solved again with every row."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import secmpc_casadi as sm
from secmpc_casadi.exceptions import InvalidOptionError
from secmpc_casadi.options import NlpSolverOptions, QpSolver
from secmpc_casadi.short_path import ShortPathOptions, ShortPathSolver
from secmpc_casadi.splines import CubicSpline

RADIUS = 0.2
#: converged solves (the cycle's capped SQP stops where its iterations end, and two
#: different QPs end at different iterates)
SOLVER = NlpSolverOptions(
    max_iterations=60, tolerance=1e-9, objective_hessian=True, qp_solver=QpSolver.DAQP
)
FAR = [0.0, 0.0, -100.0]
ON_LINE = [0.5, -0.05, 0.02]  # nearly on the straight reference (off it: no saddle)


def _problem() -> sm.SequenceProblem:
    """A point in R³ reaching (1, 0, 0) among three spheres, rows of every phase."""
    kinematics = sm.Kinematics.from_pinocchio(sm.point_robot_model(3))
    reach = sm.equality(
        "at_goal", lambda s: sm.frames.position(s, "point") - np.array([1.0, 0.0, 0.0])
    )
    avoid = [
        sm.inequality(
            f"avoid_{i}",
            lambda s, i=i: (
                -sm.distances.sphere_sphere(
                    sm.frames.position(s, "point"),
                    0.0,
                    s.param("spheres")[3 * i : 3 * i + 3],
                    RADIUS,
                )
            ),
            scope=sm.Scope.SHORT_PATH,
        )
        for i in range(3)
    ]
    return sm.SequenceProblem(
        "point_three_spheres",
        kinematics,
        (sm.Phase("goal", (reach,)),),
        parameters=(sm.Parameter("spheres", 9, "three sphere centres [m]"),),
        running=tuple(avoid),
        home=np.zeros(3),
    )


@pytest.fixture(scope="module")
def problem():
    return _problem()


@pytest.fixture(scope="module")
def full(problem):
    return ShortPathSolver(problem, ShortPathOptions(solver=SOLVER, retry_solver=None))


@pytest.fixture(scope="module")
def screened(problem):
    options = ShortPathOptions(solver=SOLVER, retry_solver=None, screened_rows=1)
    return ShortPathSolver(problem, options)


def _solve(solver, problem, spheres):
    reference = CubicSpline([0.0, 1.2], [[0, 0, 0], [1.0, 0, 0]], np.zeros((2, 3)))
    N = solver.options.num_steps
    parameters = problem.parameter_vector({"spheres": np.ravel(spheres)})
    solver.reset()
    return solver.solve(
        0.0,
        np.zeros(3),
        np.zeros(3),
        reference,
        np.ones(N, dtype=int),
        np.zeros((N, 0)),
        parameters,
    )


def _clearance(path, spheres) -> float:
    centres = np.asarray(spheres, dtype=float).reshape(-1, 3)
    gaps = np.linalg.norm(path.positions[:, None, :] - centres[None], axis=2) - RADIUS
    return float(gaps.min())


def test_the_screen_keeps_s_slots_per_step(screened):
    screen = screened.screen
    N = screened.options.num_steps
    assert screen.candidates.shape == (N, 3) and screen.slots == 1
    assert screened.screen.family.ng == screened.family.ng - N * (3 - 1)


def test_the_slots_pick_the_rows_closest_to_violation(screened):
    screen = screened.screen
    values = np.zeros(screened.family.ng)
    values[screen.candidates[:, 2]] = 0.5  # sphere 2 is the closest at every step
    values[screen.candidates[0, 0]] = 0.9  # but sphere 0 at step 0
    chosen = screen.select(values)
    assert chosen[0, 0] == 0 and np.all(chosen[1:, 0] == 2)
    positions = screen.positions(chosen).reshape(screen.slots, -1, order="F")  # c, (S, N)
    assert positions.shape == (1, len(chosen))
    assert positions[0, 0] == 0 and np.all(positions[0, 1:] == 2)


def test_a_screened_solve_gives_the_full_solve_path(problem, full, screened):
    spheres = [ON_LINE, FAR, FAR]  # one on the straight line, two far away
    expected = _solve(full, problem, spheres)
    path = _solve(screened, problem, spheres)
    assert not path.fallback and not expected.fallback
    np.testing.assert_allclose(path.positions, expected.positions, atol=1e-6)
    assert _clearance(path, spheres) >= -1e-6


def test_an_in_process_screened_solve_gives_the_full_solve_path(problem, full):
    # The positions index the rows symbolically, which has no SX form: an in-process
    # solver (which expands its NLP) runs the screened NLP's MX graph instead.
    options = dataclasses.replace(SOLVER, backend=sm.SolverBackend.SQP, qp_solver=QpSolver.QRQP)
    screened = ShortPathSolver(
        problem, ShortPathOptions(solver=options, retry_solver=None, screened_rows=1)
    )
    spheres = [ON_LINE, FAR, FAR]
    expected = _solve(full, problem, spheres)
    path = _solve(screened, problem, spheres)
    assert not path.fallback and path.iterations > 0
    np.testing.assert_allclose(path.positions, expected.positions, atol=1e-6)


def test_a_left_out_row_that_the_result_breaks_is_solved_with_every_row(
    problem, screened, monkeypatch
):
    # Sphere 0 sits on the straight line (the guess), so it is the closest at every step
    # and takes every slot; sphere 1 is put where the path bent around it alone passes.
    alone = _solve(screened, problem, [ON_LINE, FAR, FAR])
    widest = alone.positions[np.argmax(np.linalg.norm(alone.positions[:, 1:], axis=1))]
    spheres = [ON_LINE, widest, FAR]
    calls = []
    full_solver = screened.solver(screened.options.solver)
    original = full_solver.solve

    def counted(*arguments, **keywords):
        calls.append(1)
        return original(*arguments, **keywords)

    monkeypatch.setattr(full_solver, "solve", counted)
    path = _solve(screened, problem, spheres)
    assert not path.fallback
    assert _clearance(path, spheres) >= -1e-3
    assert calls, "the screened result broke sphere 1 and had to be solved again in full"


def test_no_screen_when_the_slots_would_keep_every_row(problem):
    solver = ShortPathSolver(problem, ShortPathOptions(screened_rows=3), build_solver=False)
    assert solver.screen is None


@pytest.mark.parametrize("slots", [0, -1, 1.5, True])
def test_bad_slot_counts_are_refused(slots):
    with pytest.raises(InvalidOptionError, match="screened_rows"):
        ShortPathOptions(screened_rows=slots)


def _two_phase_problem() -> sm.SequenceProblem:
    """The point reaching (0.5, 0, 0), then (1, 0, 0): phase 1 has one running row,
    phase 2 three, one of them (x ≤ 0.8) active on the straight reference."""

    def position(s):
        return sm.frames.position(s, "point")

    def reach(name, x):
        return sm.equality(name, lambda s: position(s) - np.array([x, 0.0, 0.0]))

    first = sm.Phase(
        "half",
        (reach("at_half", 0.5),),
        running=(sm.inequality("low", lambda s: position(s)[2] - 1.0, scope=sm.Scope.SHORT_PATH),),
    )
    short_of_goal = [
        sm.inequality("short_of_goal", lambda s: position(s)[0] - 0.8, scope=sm.Scope.SHORT_PATH),
        sm.inequality("left", lambda s: position(s)[1] - 1.0, scope=sm.Scope.SHORT_PATH),
        sm.inequality("right", lambda s: -position(s)[1] - 1.0, scope=sm.Scope.SHORT_PATH),
    ]
    second = sm.Phase("goal", (reach("at_goal", 1.0),), running=tuple(short_of_goal))
    kinematics = sm.Kinematics.from_pinocchio(sm.point_robot_model(3))
    return sm.SequenceProblem("point_two_phases", kinematics, (first, second), home=np.zeros(3))


@pytest.fixture(scope="module")
def two_phases():
    problem = _two_phase_problem()
    full = ShortPathSolver(problem, ShortPathOptions(solver=SOLVER, retry_solver=None))
    options = ShortPathOptions(solver=SOLVER, retry_solver=None, screened_rows=1)
    return problem, full, ShortPathSolver(problem, options)


def _solve_phases(solver, phases):
    reference = CubicSpline([0.0, 1.0], [[0, 0, 0], [1.2, 0, 0]], np.zeros((2, 3)))
    solver.reset()
    return solver.solve(
        0.0, np.zeros(3), np.zeros(3), reference, phases, np.zeros((len(phases), 0)), np.zeros(0)
    )


def test_the_phase_slots_keep_the_active_phase_rows_only(two_phases):
    _, full, screened = two_phases
    screen, N = screened.screen, screened.options.num_steps
    assert screen.phase_rows.slots == 3 and screen.candidates.shape == (N, 0)
    assert screen.family.ng == full.family.ng - N * (4 - 3)
    phases = np.array([1] * 4 + [2] * (N - 4))
    chosen, padding = screen.phase_selection(phases)
    columns = screen.phase_rows.phases
    assert np.all(columns[chosen[:4, 0]] == 1) and np.all(padding[:4, 1:])
    assert np.all(columns[chosen[4:]] == 2) and not padding[4:].any()


@pytest.mark.parametrize("switch", [0, 3, 7, 10])
def test_a_phase_screened_solve_gives_the_full_solve_path(two_phases, switch, monkeypatch):
    _, full, screened = two_phases
    N = full.options.num_steps
    phases = np.array([1] * switch + [2] * (N - switch))
    expected = _solve_phases(full, phases)
    full_solver = screened.solver(screened.options.solver)
    monkeypatch.setattr(full_solver, "solve", lambda *a, **k: pytest.fail("solved again in full"))
    path = _solve_phases(screened, phases)
    assert not path.fallback and not expected.fallback
    np.testing.assert_allclose(path.positions, expected.positions, atol=1e-6)
    # phase 2's x ≤ 0.8 holds where phase 2 is active (step i is positions[i]); with
    # phase 1 on every step the path follows ξ* past it
    assert switch == N or path.positions[1 + switch :, 0].max() <= 0.8 + 1e-6
    assert switch < N or path.positions[:, 0].max() > 0.8 + 1e-2


def test_a_later_attempt_that_no_longer_fits_the_budget_is_skipped(problem, monkeypatch):
    # As above, the screened result breaks sphere 1 and the full NLP is needed. The
    # full NLP is made to report 1000 s (over 16 s per iteration): in a 2 s budget the
    # next cycle that needs it has no room for another, and falls back at once.
    budgeted = dataclasses.replace(SOLVER, time_budget_s=2.0)
    solver = ShortPathSolver(
        problem, ShortPathOptions(solver=budgeted, retry_solver=None, screened_rows=1)
    )
    alone = _solve(solver, problem, [ON_LINE, FAR, FAR])
    widest = alone.positions[np.argmax(np.linalg.norm(alone.positions[:, 1:], axis=1))]
    spheres = [ON_LINE, widest, FAR]
    full_solver = solver.solver(budgeted)
    original, calls = full_solver.solve, []

    def slow(*arguments, **keywords):
        calls.append(1)
        return dataclasses.replace(original(*arguments, **keywords), solve_ms=1e6)

    monkeypatch.setattr(full_solver, "solve", slow)
    first = _solve(solver, problem, spheres)
    assert calls == [1] and not first.fallback  # it ran, and its path was kept
    again = _solve(solver, problem, spheres)
    assert calls == [1] and again.fallback  # skipped: 16 s does not fit in 2 s
    solver.time_budgets = False  # compute is free: every attempt runs
    free = _solve(solver, problem, spheres)
    assert calls == [1, 1] and not free.fallback
