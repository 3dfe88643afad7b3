"""The waypoints solver on the pushing and pick-and-place tasks."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import secmpc_casadi as sm
from secmpc_casadi import cli
from secmpc_casadi.exceptions import InvalidInputError, InvalidOptionError
from secmpc_casadi.features import geometry
from secmpc_casadi.nlp import SolverStatus
from secmpc_casadi.options import NlpSolverOptions, SolverBackend
from secmpc_casadi.problems import pick_place, pushing
from secmpc_casadi.sims.pushing_world import square_gap
from secmpc_casadi.waypoints import WaypointsNlp, WaypointsOptions, WaypointsSolver

SEEDS = (0, 1, 2, 3)


@pytest.fixture(scope="module")
def push_problem():
    return pushing.build()


@pytest.fixture(scope="module")
def pick_problem():
    return pick_place.build()


@pytest.fixture(scope="module")
def push_solver(push_problem):
    return WaypointsSolver(push_problem)


@pytest.fixture(scope="module")
def pick_solver(pick_problem):
    return WaypointsSolver(pick_problem)


def _box_distance(point, box, half):
    """Numeric signed distance of a point to a yawed box (independent of the feature)."""
    rotation = np.asarray(geometry.yaw_rotation(box[3]))
    local = np.abs(rotation.T @ (np.asarray(point) - box[:3])) - half
    return np.linalg.norm(np.maximum(local, 0)) + min(local.max(), 0)


@pytest.mark.parametrize("seed", SEEDS)
def test_pushing_waypoints_feasible_and_geometric(push_problem, push_solver, seed):
    scene = pushing.PushingScene()
    parameters = pushing.sample_parameters(np.random.default_rng(seed))
    push_solver.reset()
    result = push_solver.solve(1, pushing.INITIAL_CONFIGURATION, parameters)
    assert result.feasible, result.summary()
    assert result.worst_constraint is None
    assert max(result.max_eq_violation, result.max_ineq_violation) <= 1e-4
    kinematics = push_problem.kinematics
    tips = np.array([kinematics.frame_position("stick_tip", q) for q in result.q])
    placement = result.dof(push_problem, "placement")
    assert np.allclose(placement, placement[0])  # one shared variable
    px, py, theta = placement[0]
    direction = np.array([np.cos(theta), np.sin(theta)])
    red, green = parameters["red_box"], parameters["green_box"]
    h = float(pushing.contact_offset(scene, theta, red[3]))
    contact = red[:2] - h * direction
    np.testing.assert_allclose(tips[2], [*contact, scene.push_height], atol=1e-6)
    np.testing.assert_allclose(
        tips[1], [*(contact - scene.pre_push_distance * direction), scene.push_height], atol=1e-6
    )
    np.testing.assert_allclose(tips[0][2], scene.push_height + scene.approach_height, atol=1e-6)
    np.testing.assert_allclose(tips[3][:2], [px, py] - h * direction, atol=1e-6)
    touch = _box_distance([px, py, scene.red_half], green, scene.green_half)
    # Touching in the exact geometry of the two cubes: the row is exact at contact, and
    # its smoothing lets the planned cubes overlap by at most T ln 8.
    gap = square_gap(np.array([px, py, 0.0, red[3]]), scene.red_half, green, scene.green_half)
    assert -scene.touch_softness * np.log(8) - 1e-4 <= gap <= 1e-4
    assert touch >= scene.red_half - scene.touch_softness * np.log(8) - 1e-4
    # The placement is straight ahead of the red box along the push direction.
    offset = np.array([px, py]) - red[:2]
    assert offset @ direction > 0
    lateral = abs(offset[0] * direction[1] - offset[1] * direction[0])
    assert lateral <= scene.placement_line_tolerance + 1e-6
    assert np.all(result.q >= push_problem.q_lower - 1e-9)
    assert np.all(result.q <= push_problem.q_upper + 1e-9)


def test_the_push_touch_row_is_the_cubes_gap_near_a_corner(push_problem):
    """Along seed 1's push line, where a red face meets a green corner, the touch row
    reads the cubes' exact gap plus at most its smoothing, and falls steadily to the
    contact. (The smooth estimate it replaces, the centre's distance less the red
    cube's extent along the direction of closest approach, read 6-9 mm low there: the
    push ended done at a 1.07 cm gap, against the task's 1 cm.)"""
    scene = pushing.PushingScene()
    function = push_problem.waypoint_function(4)
    labels = [label.constraint for label in push_problem.row_labels(4, "waypoint")]
    row = labels.index("red_box_touches_green_box")
    green = np.array([0.6186, -0.0891, 0.05, -0.0545])
    yaw, push = -0.144, -1.18  # the red cube's yaw and the push direction of seed 1
    direction = np.array([np.cos(push), np.sin(push)])
    red = np.array([0.521, 0.008])  # the measured red box, 1.7 cm from touching
    scene_parameters = pushing.sample_parameters(np.random.default_rng(1))
    scene_parameters.update(red_box=[*red, scene.red_half, yaw], green_box=green)
    vector = push_problem.parameter_vector(scene_parameters)
    rows, gaps = [], []
    for s in np.linspace(0.0, 0.035, 15):  # placements along the push line
        placement = red + s * direction
        values = function(np.zeros(push_problem.nq), [*placement, push], vector)
        rows.append(float(np.asarray(values).ravel()[row]))
        gaps.append(
            square_gap(np.array([*placement, 0, yaw]), scene.red_half, green, scene.green_half)
        )
    rows = np.array(rows)
    assert gaps[0] > 0.015 and gaps[-1] < 0  # from 1.5 cm apart to overlapping
    excess = rows - np.array(gaps)  # the smoothing's, at most T ln 2 where two sides tie
    assert np.all(excess >= -1e-9)
    assert np.all(excess <= scene.touch_softness * np.log(2) + 1e-9)
    assert np.all(np.diff(rows) < 0)


def test_a_push_planned_through_the_green_box_is_replanned_head_on(push_problem):
    """From a placement on the green box's far face (seed 0 ``all`` planned one after the
    boxes were moved: a push through the green box, which the arm could never finish),
    the waypoints move it to a face the red box reaches first: the straight push keeps
    the cubes apart until it ends against the green box, head on."""
    scene = pushing.PushingScene()
    parameters = pushing.sample_parameters(np.random.default_rng(0))
    red, green = np.array([0.473, -0.033, 0.04, 0.18]), np.array([0.361, -0.165, 0.05, 0.648])
    parameters.update(red_box=red, green_box=green)
    ipopt = NlpSolverOptions(backend=SolverBackend.IPOPT, max_iterations=300)
    nlp = WaypointsSolver(push_problem, WaypointsOptions(solver=ipopt, cold_solver=None)).nlp(1)
    start = pushing.INITIAL_CONFIGURATION
    far_face = np.tile([0.252, -0.166, -2.594], (4, 1))
    halves = scene.red_half, scene.green_half

    def gap(centre) -> float:
        return square_gap(np.array([*centre, 0.0, red[3]]), halves[0], green, halves[1])

    assert gap(far_face[0, :2]) < 0.005  # a touching placement, on the far face
    vector = push_problem.parameter_vector(parameters)
    guess = (np.tile(start, (4, 1)), far_face)
    result = nlp.solve(*guess, start, far_face[0], push_problem.home, vector, False, ipopt)
    max_eq, max_ineq, worst, _ = nlp.violations(result)
    assert max(max_eq, max_ineq) <= 1e-6, worst
    px, py, theta = nlp.unpack(np.asarray(result.x))[1][-1]
    direction = np.array([np.cos(theta), np.sin(theta)])
    assert direction @ (green[:2] - [px, py]) >= scene.head_on_depth - 1e-6
    gaps = [gap(red[:2] + s * ([px, py] - red[:2])) for s in np.linspace(0.0, 1.0, 21)]
    assert np.all(np.diff(gaps) < 0) and gaps[0] > 0.02  # closing in steadily
    assert -scene.touch_softness * np.log(8) <= gaps[-1] <= 1e-4  # touching at the end


@pytest.mark.parametrize("seed", SEEDS)
def test_pick_place_waypoints_feasible_with_constant_grasp(pick_problem, pick_solver, seed):
    scene = pick_place.PickPlaceScene()
    parameters = pick_place.sample_parameters(np.random.default_rng(seed))
    pick_solver.reset()
    result = pick_solver.solve(1, pick_place.INITIAL_CONFIGURATION, parameters)
    assert result.feasible, result.summary()
    grasp = result.dof(pick_problem, "grasp")
    kinematics = pick_problem.kinematics
    # Carrying (phase 3) starts from the grasp as measured at the grasp waypoint, within
    # the grasp tolerance; placing (phase 4) keeps it constant.
    position, rotation = kinematics.frame_pose(pick_place.TCP, result.q[1])
    measured = rotation.T @ (parameters["red_box"][:3] - position)
    assert np.abs(grasp[2] - measured).max() <= scene.grasp_tolerance + 1e-6
    np.testing.assert_allclose(grasp[3], grasp[2], atol=1e-8)
    held = []
    for q, g in zip(result.q, grasp, strict=True):
        position, rotation = kinematics.frame_pose(pick_place.TCP, q)
        held.append(position + rotation @ g)
        np.testing.assert_allclose(rotation[:2, 2], 0.0, atol=1e-6)  # pointing down
    np.testing.assert_allclose(held[1], parameters["red_box"][:3], atol=1e-6)
    on_green = parameters["green_box"][:3] + [0, 0, scene.green_half + scene.red_half]
    np.testing.assert_allclose(held[3], on_green, atol=1e-6)


def test_warm_solves_with_static_parameters_are_consistent(push_solver):
    """Warm solves carry proximal terms towards the previous solution: with static
    parameters each is feasible, takes at most 3 SQP iterations, and moves the waypoints
    by less than 2 mrad (only the slow pull of the home term through the null space)."""
    parameters = pushing.sample_parameters(np.random.default_rng(7))
    push_solver.reset()
    cold = push_solver.solve(1, pushing.INITIAL_CONFIGURATION, parameters)
    assert cold.cold and cold.feasible
    previous = cold
    for _ in range(20):
        warm = push_solver.solve(1, pushing.INITIAL_CONFIGURATION, parameters)
        assert warm.feasible and not warm.cold, warm.summary()
        assert warm.status is SolverStatus.SOLVED and warm.iterations <= 3
        assert np.abs(warm.q - previous.q).max() < 2e-3
        previous = warm


def test_warm_solves_track_a_moving_box(push_solver):
    rng = np.random.default_rng(11)
    parameters = pushing.sample_parameters(rng)
    push_solver.reset()
    push_solver.solve(1, pushing.INITIAL_CONFIGURATION, parameters)
    for _ in range(5):
        parameters["red_box"][:2] += rng.normal(0.0, 0.003, 2)
        result = push_solver.solve(1, pushing.INITIAL_CONFIGURATION, parameters)
        assert result.feasible and not result.cold, result.summary()
        assert result.iterations <= 10


def test_phase_progression_shifts_the_warm_start(pick_problem, pick_solver):
    parameters = pick_place.sample_parameters(np.random.default_rng(5))
    pick_solver.reset()
    first = pick_solver.solve(1, pick_place.INITIAL_CONFIGURATION, parameters)
    assert first.feasible
    # The robot reached waypoint 1: phase 2 starts there and keeps the tail.
    second = pick_solver.solve(2, first.q[0], parameters)
    assert second.feasible and not second.cold and second.phase == 2
    assert second.q.shape == (3, pick_problem.nq)
    # The tail moves little (the carried grasp follows the grasp waypoint's measured
    # pose, so the later waypoints may shift by some 10 mrad).
    np.testing.assert_allclose(second.q, first.q[1:], atol=0.03)
    third = pick_solver.solve(3, second.q[0], parameters)
    assert third.feasible
    # The carried grasp starts as the grasp measured at the passed waypoint 2.
    scene = pick_place.PickPlaceScene()
    carried = third.dof(pick_problem, "grasp")[0] - second.dof(pick_problem, "grasp")[0]
    assert np.abs(carried).max() <= 2 * scene.grasp_tolerance + 1e-6


def test_infeasible_scene_falls_back_then_reseeds(push_problem):
    solver = WaypointsSolver(push_problem, WaypointsOptions(reseed_after=2))
    parameters = pushing.sample_parameters(np.random.default_rng(0))
    good = solver.solve(1, pushing.INITIAL_CONFIGURATION, parameters)
    assert good.feasible
    unreachable = {**parameters, "green_box": np.array([3.0, 0.0, 0.05, 0.0])}
    failed = solver.solve(1, pushing.INITIAL_CONFIGURATION, unreachable)
    assert not failed.feasible and failed.fallback
    np.testing.assert_array_equal(failed.q, good.q)
    assert failed.worst_constraint is not None and failed.worst_constraint.startswith(
        ("phase", "bounds")
    )
    assert failed.worst_violation > 1e-2
    assert np.all(np.isfinite(failed.q))
    second = solver.solve(1, pushing.INITIAL_CONFIGURATION, unreachable)
    assert second.fallback and not second.reseeded
    third = solver.solve(1, pushing.INITIAL_CONFIGURATION, parameters)
    assert third.reseeded and third.cold
    assert third.feasible


def test_a_reseed_keeps_the_grasp_of_the_passed_waypoint(pick_problem):
    """Re-seeding after failures restarts x_{κ:K} only: the grasp held since x_{κ−1}
    is the state, and placing with a guessed grasp put a box 2.6 cm off its target."""
    solver = WaypointsSolver(pick_problem, WaypointsOptions(reseed_after=1))
    parameters = pick_place.sample_parameters(np.random.default_rng(5))
    first = solver.solve(1, pick_place.INITIAL_CONFIGURATION, parameters)
    second = solver.solve(2, first.q[0], parameters)
    # The box shifted in the fingers while grasping: the carried grasp follows it.
    shifted = {**parameters, "red_box": parameters["red_box"] + [0.008, -0.006, 0.0, 0.0]}
    third = solver.solve(3, second.q[0], shifted)
    assert first.feasible and second.feasible and third.feasible, third.summary()
    held = third.dof(pick_problem, "grasp")[0]
    assert np.abs(held).max() > 5e-3  # else the guess could pass for it
    unreachable = {**shifted, "green_box": np.array([3.0, 0.0, 0.05, 0.0])}
    assert not solver.solve(4, third.q[0], unreachable).feasible
    again = solver.solve(4, third.q[0], shifted)
    assert again.reseeded and again.feasible, again.summary()
    np.testing.assert_allclose(solver.waypoint_dofs[2], held)
    np.testing.assert_allclose(again.dof(pick_problem, "grasp")[0], held, atol=1e-6)


def test_ipopt_backend_is_selectable(push_problem):
    ipopt = NlpSolverOptions(backend=SolverBackend.IPOPT, max_iterations=300)
    solver = WaypointsSolver(push_problem, WaypointsOptions(solver=ipopt, cold_solver=None))
    result = solver.solve(
        1, pushing.INITIAL_CONFIGURATION, pushing.sample_parameters(np.random.default_rng(2))
    )
    assert result.feasible, result.summary()


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda p, q: ({**p, "red_box": [np.nan, 0, 0, 0]}, q), "red_box.*not finite"),
        (lambda p, q: ({**p, "red_box": [0, 0, 0]}, q), "red_box.*4 entries"),
        (lambda p, q: ({"red_box": p["red_box"]}, q), "missing \\['green_box'"),
        (lambda p, q: ({**p, "blue_box": [0, 0, 0, 0]}, q), "unknown \\['blue_box'\\]"),
        (lambda p, q: (p, q[:6]), "measured q must have shape \\(7,\\)"),
        (lambda p, q: (p, np.full(7, np.inf)), "measured q is not finite"),
    ],
)
def test_bad_measurements_raise_before_solving(push_problem, change, match):
    solver = WaypointsSolver(push_problem)
    parameters, q = change(
        pushing.sample_parameters(np.random.default_rng(0)), pushing.INITIAL_CONFIGURATION.copy()
    )
    with pytest.raises(InvalidInputError, match=match):
        solver.solve(1, q, parameters)
    assert not solver._nlps  # nothing was built


def test_phase_out_of_range(push_problem):
    with pytest.raises(InvalidInputError, match="phase must be in 1..4"):
        WaypointsSolver(push_problem).solve(5, pushing.INITIAL_CONFIGURATION, {})


def test_cli_waypoints_contract(tmp_path, capsys):
    out = tmp_path / "w.json"
    code = cli.main(["waypoints", "pick_place", "--seed", "3", "--json", str(out)])
    assert code == 0
    report = json.loads(out.read_text())
    for key in (
        "feasible",
        "max_eq_violation",
        "max_ineq_violation",
        "worst_constraint",
        "solve_ms",
        "waypoints",
    ):
        assert key in report
    assert report["feasible"] is True
    assert report["worst_constraint"] is None
    assert [w["name"] for w in report["waypoints"]] == ["pre_grasp", "grasp", "pre_place", "place"]
    assert len(report["waypoints"][0]["q"]) == 7
    assert "feasible" in capsys.readouterr().out


def test_cli_waypoints_unknown_task(capsys):
    assert cli.main(["waypoints", "juggling"]) == 2
    err = capsys.readouterr().err
    assert "no module named 'juggling'" in err and "point_sequence" in err


# -- the null space of a redundant waypoint: stale multipliers, the hold -----------------
def _plane_then_goal():
    """A point robot: phase 1 on the plane x = 1 (two free coordinates), phase 2 at a goal
    off the plane. The optimum of waypoint 1 on the plane depends on the robot's q."""
    kinematics = sm.Kinematics.from_pinocchio(sm.point_robot_model(3))

    def position(s):
        return sm.frames.position(s, "point")

    phases = (
        sm.Phase("plane", (sm.equality("on_plane", lambda s: position(s)[0] - 1.0),)),
        sm.Phase("goal", (sm.equality("at_goal", lambda s: position(s) - s.param("goal")),)),
    )
    return sm.SequenceProblem(
        "plane_then_goal", kinematics, phases, parameters=(sm.Parameter("goal", 3),)
    )


GOAL = {"goal": np.array([2.0, 2.0, 0.0])}


def test_a_held_solve_keeps_the_null_space_still():
    problem = _plane_then_goal()
    solver = WaypointsSolver(problem)
    first = solver.solve(1, np.zeros(3), GOAL)
    assert first.feasible and not first.held
    # the squared steps y² + (2 − y)² put waypoint 1 half way: y = 1 (the home term aside)
    np.testing.assert_allclose(first.q[0], [1.0, 1.0, 0.0], atol=1e-3)
    approached = np.array([0.9, 0.9, 0.0])  # the robot moved towards waypoint 1
    solver.seed(np.vstack([first.q[0], first.q[1]]))
    moved = solver.solve(1, approached, GOAL)
    solver.seed(np.vstack([first.q[0], first.q[1]]))
    held = solver.solve(1, approached, GOAL, hold=True)
    assert held.feasible and held.held
    ahead = moved.q[0, 1] - first.q[0, 1]
    assert ahead > 0.05  # unheld, the waypoint slides ahead of the approaching robot
    assert abs(held.q[0, 1] - first.q[0, 1]) < 0.01 * ahead  # held, it stays
    assert held.q[0, 0] == pytest.approx(1.0, abs=1e-8)  # the constraint still holds


def test_reset_forgets_the_multipliers_of_earlier_runs():
    """A run does not depend on the runs before it: after a progression, the first warm
    solve of the next phase's NLP must not start from another run's multipliers."""
    problem = _plane_then_goal()

    def run(solver):
        solver.solve(1, np.zeros(3), GOAL)
        return solver.solve(2, np.array([1.0, 0.5, 0.0]), GOAL)  # warm: multipliers reused

    fresh = run(WaypointsSolver(problem))
    solver = WaypointsSolver(problem)
    other = {"goal": np.array([1.5, -1.0, 0.3])}
    solver.solve(1, np.zeros(3), other)
    solver.solve(2, np.array([1.0, -0.5, 0.2]), other)
    solver.reset()
    assert not np.any(solver.nlp(2).lam_x) and not np.any(solver.nlp(2).lam_g)
    again = run(solver)
    np.testing.assert_array_equal(again.q, fresh.q)
    assert again.iterations == fresh.iterations


@pytest.mark.parametrize(
    ("status", "warm_after"),
    [(SolverStatus.FAILED, False), (SolverStatus.TIME_LIMIT, False), (SolverStatus.SOLVED, True)],
)
def test_a_solve_stopped_short_by_a_failed_qp_does_not_warm_start_the_next(status, warm_after):
    """qrqp can cycle on a degenerate active set (enforce a row, drop it for regularity)
    until its cap; a solve stopped short after such a QP must not hand its multipliers
    to the next cycle, whose QP would start the same cycle (pushing stalled that way for
    3 s, 3 ms a cycle). A solve that converged despite a failed QP keeps them."""
    problem = _plane_then_goal()
    solver = WaypointsSolver(problem)
    compiled = solver.nlp(1).solver(solver.options.solver)
    solve, calls = compiled.solve, []

    def recording(*args, **kwargs):
        calls.append((np.array(args[6]), np.array(args[7])))
        result = solve(*args, **kwargs)
        if len(calls) == 2:  # the second solve: as if one of its QPs failed
            result = dataclasses.replace(result, status=status, failed_qps=1)
        return result

    compiled.solve = recording
    for _ in range(4):  # the first is a cold start (IPOPT), then three warm solves
        assert solver.solve(1, np.zeros(3), GOAL).feasible
    assert len(calls) == 3
    assert np.any(calls[1][1])  # the second warm solve started from multipliers
    assert np.any(calls[2][1]) == warm_after
    assert np.any(calls[2][0]) == (warm_after and np.any(calls[1][0]))


def test_the_summary_says_feasible_first_and_how_the_solver_ended():
    problem = _plane_then_goal()
    result = WaypointsSolver(problem).solve(1, np.zeros(3), GOAL)
    text = result.summary()
    assert text.startswith("feasible: every constraint holds")
    assert "the solver converged after" in text
    stopped = dataclasses.replace(result, status=SolverStatus.STEP_TOO_SMALL)
    assert "feasible" in stopped.summary() and "stopped early (step_too_small" in stopped.summary()
    failed = dataclasses.replace(
        result, feasible=False, worst_constraint="phase 1 waypoint: on_plane", worst_violation=0.2
    )
    assert failed.summary().startswith("INFEASIBLE: phase 1 waypoint: on_plane is violated by 0.2")


def test_a_held_solve_passes_the_held_weight():
    problem = _plane_then_goal()
    options = WaypointsOptions(held_proximal_weight=500.0)
    nlp = WaypointsNlp(problem, 1, options, build_solver=False)
    arguments = (np.zeros((2, 3)), np.zeros((2, 0)), np.zeros(3), np.zeros(0), np.zeros(3))
    vector = problem.parameter_vector(GOAL)
    layout = nlp.parameter_layout()
    weights = [
        layout.unpack(nlp.solver_inputs(*arguments, vector, **mode).p)["q_proximal_weight"]
        for mode in ({}, {"hold": True}, {"hold": True, "cold": True})
    ]
    assert weights == [options.waypoint_proximal_weight, 500.0, 0.0]
    with pytest.raises(InvalidOptionError, match="held_proximal_weight"):
        WaypointsOptions(held_proximal_weight=-1.0)


def test_a_packed_parameter_vector_solves_as_the_mapping():
    """The cycle hands over the parameters its gate packed: the same solve as from the
    mapping."""
    problem = _plane_then_goal()
    from_mapping, from_vector = WaypointsSolver(problem), WaypointsSolver(problem)
    packed = problem.parameter_vector(GOAL)
    for q in (np.zeros(3), np.array([0.2, 0.1, 0.0])):
        expected = from_mapping.solve(1, q, GOAL)
        result = from_vector.solve(1, q, GOAL, parameter_vector=packed)
        np.testing.assert_array_equal(result.q, expected.q)
        assert result.iterations == expected.iterations


# -- the task's own costs ---------------------------------------------------------------
def _plane_with_aim(weight: float):
    """The plane x = 1 of :func:`_plane_then_goal`, one phase, with a cost pulling the
    waypoint's y towards the parameter ``aim``."""
    kinematics = sm.Kinematics.from_pinocchio(sm.point_robot_model(3))

    def position(s):
        return sm.frames.position(s, "point")

    aim = sm.cost("aim", lambda s: position(s)[1] - s.param("aim")[0], weight)
    phase = sm.Phase(
        "plane", (sm.equality("on_plane", lambda s: position(s)[0] - 1.0),), costs=(aim,)
    )
    return sm.SequenceProblem(
        "plane_with_aim", kinematics, (phase,), parameters=(sm.Parameter("aim", 1),)
    )


@pytest.mark.parametrize("weight", [0.0, 0.5, 4.0])
def test_a_cost_moves_the_waypoint_to_its_closed_form_optimum(weight):
    """On the plane x = 1 from the origin, min y² + z² + w_h (1 + y² + z²) + w (y − a)²
    puts y at w a / (1 + w_h + w) and z at 0 (cold: no proximal term)."""
    problem = _plane_with_aim(weight)
    options = WaypointsOptions()
    solver = WaypointsSolver(problem, options)
    aim = 0.8
    result = solver.solve(1, np.zeros(3), {"aim": [aim]})
    assert result.feasible, result.summary()
    expected = weight * aim / (1.0 + options.home_weight + weight)
    np.testing.assert_allclose(result.q[0], [1.0, expected, 0.0], atol=1e-6)


def test_the_cost_function_is_the_weighted_sum_of_squares():
    problem = _plane_with_aim(3.0)
    function = problem.waypoint_cost_function(1)
    value = float(function([1.0, 0.2, 0.0], np.zeros(0), [0.7]))
    assert value == pytest.approx(3.0 * (0.2 - 0.7) ** 2)
    assert _plane_then_goal().waypoint_cost_function(1) is None


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: sm.cost("aim", lambda s: 0, -1.0), "weight must be finite and ≥ 0"),
        (lambda: sm.cost("aim", lambda s: 0, float("nan")), "weight must be finite"),
        (lambda: sm.cost("aim", lambda s: 0, True), "weight must be a number"),
        (lambda: sm.cost("aim", 3.0, 1.0), "expression must be callable"),
        (lambda: sm.cost("not a name", lambda s: 0, 1.0), "identifier"),
        (
            lambda: sm.Phase(
                "p", (sm.equality("e", lambda s: 0),), costs=(sm.equality("c", lambda s: 0),)
            ),
            "expected Cost objects",
        ),
        (
            lambda: sm.Phase(
                "p", (sm.equality("e", lambda s: 0),), costs=sm.cost("c", lambda s: 0, 1.0)
            ),
            "expected a sequence of Cost",
        ),
        (
            lambda: sm.Phase(
                "p", (sm.equality("e", lambda s: 0),), costs=(sm.cost("c", lambda s: 0, 1.0),) * 2
            ),
            r"duplicate cost names \['c'\]",
        ),
    ],
)
def test_bad_costs_raise_naming_the_problem(make, match):
    with pytest.raises(InvalidInputError, match=match):
        make()


def test_a_cost_whose_expression_fails_names_the_phase_and_the_cost():
    kinematics = sm.Kinematics.from_pinocchio(sm.point_robot_model(3))
    broken = sm.cost("aim", lambda s: s.param("missing"), 1.0)
    phase = sm.Phase("plane", (sm.equality("on_plane", lambda s: s.q[0] - 1.0),), costs=(broken,))
    with pytest.raises(InvalidInputError, match=r"phase 1 \(plane\).*cost 'aim'"):
        sm.SequenceProblem("broken_cost", kinematics, (phase,))
