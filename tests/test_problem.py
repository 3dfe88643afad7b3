"""Tests of secmpc_casadi.problem and secmpc_casadi.constraints.

One test per validation rule (each asserts :class:`InvalidInputError` and that the
message names the offending item), the row labels and violation reports, which running
constraints each transcription (waypoints, short path, monitor) carries, and a
degenerate but valid problem: one phase, no manipulation dofs, no parameters.
"""

from __future__ import annotations

import math
import re

import casadi as ca
import numpy as np
import pytest

from secmpc_casadi.constraints import (
    Constraint,
    ConstraintKind,
    Scope,
    check_unique,
    equality,
    inequality,
)
from secmpc_casadi.exceptions import InvalidInputError, SecMPCError
from secmpc_casadi.features import frames
from secmpc_casadi.kinematics import Kinematics
from secmpc_casadi.problem import (
    ManipulationDof,
    Parameter,
    Phase,
    RowLabel,
    SequenceProblem,
    row_violations,
)
from secmpc_casadi.problems import pick_place, pushing
from secmpc_casadi.robots import example_robot_urdf
from secmpc_casadi.symbols import Role

TCP = "panda_hand_tcp"
LOCKED_FINGERS = {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}
ROLES = ("waypoint", "running_waypoints", "running_short_path", "running_monitor")


@pytest.fixture(scope="module")
def kinematics() -> Kinematics:
    kinematics = Kinematics.from_urdf(example_robot_urdf("panda"), locked_joints=LOCKED_FINGERS)
    return kinematics.add_frame("stick_tip", TCP, [0.0, 0.0, 0.5])


@pytest.fixture(scope="module")
def pushing_problem() -> SequenceProblem:
    return pushing.build()


@pytest.fixture(scope="module")
def pick_place_problem() -> SequenceProblem:
    return pick_place.build()


def first_joint() -> Constraint:
    return equality("first_joint", lambda s: s.q[0])


def one_phase(kinematics: Kinematics, waypoint=None, running=(), **keywords) -> SequenceProblem:
    """A problem with a single phase named ``grasp``."""
    waypoint = (first_joint(),) if waypoint is None else waypoint
    return SequenceProblem("test", kinematics, (Phase("grasp", waypoint, running),), **keywords)


def names(problem: SequenceProblem, k: int, role: str) -> list[str]:
    """Constraint names of a phase function's rows, one per constraint, in order."""
    return list(dict.fromkeys(label.constraint for label in problem.row_labels(k, role)))


# ----------------------------------------------------------------------------------------
# Constraints
# ----------------------------------------------------------------------------------------


def test_exceptions_share_the_root() -> None:
    assert issubclass(InvalidInputError, SecMPCError)
    assert issubclass(InvalidInputError, ValueError)


def test_equality_and_inequality_shorthands() -> None:
    rows = equality("touch", lambda s: s.q[0], scale=2.0, scope=Scope.SHORT_PATH)
    assert rows.kind is ConstraintKind.EQUALITY and rows.is_equality
    assert (rows.name, rows.scale, rows.scope) == ("touch", 2.0, Scope.SHORT_PATH)
    rows = inequality("above", lambda s: s.q[0])
    assert rows.kind is ConstraintKind.INEQUALITY and not rows.is_equality
    assert (rows.scale, rows.scope) == (1.0, Scope.BOTH)


@pytest.mark.parametrize("where", ["waypoint", "running"])
def test_duplicate_constraint_names_in_a_phase_raise(where: str) -> None:
    constraints = (first_joint(), equality("touch", lambda s: s.q), equality("touch", abs))
    waypoint, running = (
        (constraints, ()) if where == "waypoint" else ((first_joint(),), constraints)
    )
    with pytest.raises(
        InvalidInputError, match=rf"phase 'grasp' {where}: duplicate constraint names \['touch'\]"
    ):
        Phase("grasp", waypoint, running)


def test_check_unique_rejects_non_constraints() -> None:
    with pytest.raises(InvalidInputError, match=r"phase 'grasp' waypoint: expected Constraint.*42"):
        check_unique([first_joint(), 42], "phase 'grasp' waypoint")


@pytest.mark.parametrize(
    ("factory", "what"),
    [
        (lambda name: Constraint(name, ConstraintKind.EQUALITY, abs), "Constraint"),
        (lambda name: equality(name, abs), "Constraint"),
        (lambda name: Phase(name, (first_joint(),)), "Phase"),
        (lambda name: ManipulationDof(name, 3), "ManipulationDof"),
        (lambda name: Parameter(name, 4), "Parameter"),
    ],
)
@pytest.mark.parametrize("name", ["red box", "1st", "", "tip-touch", None, 3])
def test_invalid_identifiers_raise(factory, what: str, name) -> None:
    with pytest.raises(
        InvalidInputError,
        match=rf"^{what} name must be an identifier.*got {re.escape(repr(name))}$",
    ):
        factory(name)


@pytest.mark.parametrize("name", ["my problem", "2push", ""])
def test_invalid_problem_name_raises(kinematics: Kinematics, name: str) -> None:
    with pytest.raises(
        InvalidInputError, match=rf"Problem name must be an identifier.*got {re.escape(repr(name))}"
    ):
        SequenceProblem(name, kinematics, (Phase("grasp", (first_joint(),)),))


@pytest.mark.parametrize("scale", [0, 0.0, -1.0])
def test_non_positive_scale_raises(scale: float) -> None:
    with pytest.raises(
        InvalidInputError,
        match=rf"Constraint 'touch': scale must be positive, got {re.escape(repr(scale))}",
    ):
        equality("touch", abs, scale=scale)


@pytest.mark.parametrize("scale", [math.nan, math.inf, "1"])
def test_non_finite_scale_raises(scale) -> None:
    with pytest.raises(
        InvalidInputError, match=r"Constraint 'touch': scale must be (finite|a number)"
    ):
        inequality("touch", abs, scale=scale)


def test_constraint_kind_must_be_a_constraint_kind() -> None:
    with pytest.raises(
        InvalidInputError, match=r"Constraint 'touch': kind must be a ConstraintKind, got 'eq'"
    ):
        Constraint("touch", "eq", abs)


def test_constraint_expression_must_be_callable() -> None:
    with pytest.raises(
        InvalidInputError, match=r"Constraint 'touch': expression must be callable.*got 1\.0"
    ):
        Constraint("touch", ConstraintKind.EQUALITY, 1.0)


def test_constraint_scope_must_be_a_scope() -> None:
    with pytest.raises(
        InvalidInputError, match=r"Constraint 'touch': scope must be a Scope, got 'both'"
    ):
        equality("touch", abs, scope="both")


# ----------------------------------------------------------------------------------------
# Phases and problem structure
# ----------------------------------------------------------------------------------------


def test_phase_without_waypoint_constraint_raises() -> None:
    with pytest.raises(InvalidInputError, match=r"phase 'idle' has no waypoint constraint"):
        Phase("idle", (), (first_joint(),))


def test_waypoint_constraints_without_rows_raise(kinematics: Kinematics) -> None:
    empty = equality("inactive", lambda s: ca.SX(0, 1))
    with pytest.raises(
        InvalidInputError, match=r"phase 1 \(grasp\) waypoint constraints have no rows"
    ):
        one_phase(kinematics, (empty,))


def test_a_constraint_without_rows_is_valid_next_to_others(kinematics: Kinematics) -> None:
    """ "No rows" is a valid value: it contributes no rows and no labels."""
    empty = equality("inactive", lambda s: ca.SX(0, 1))
    problem = one_phase(
        kinematics, (empty, first_joint()), (inequality("idle", lambda s: ca.SX()),)
    )
    assert problem.waypoint_function(1).size1_out(0) == 1
    assert names(problem, 1, "waypoint") == ["first_joint"]
    for role in ROLES[1:]:
        assert problem.row_labels(1, role) == ()


@pytest.mark.parametrize(
    ("what", "keywords"),
    [
        (
            "phase",
            {"phases": (Phase("grasp", (first_joint(),)), Phase("grasp", (first_joint(),)))},
        ),
        (
            "manipulation dof",
            {"dofs": (ManipulationDof("grasp", 3), ManipulationDof("grasp", 1))},
        ),
        ("parameter", {"parameters": (Parameter("red_box", 4), Parameter("red_box", 4))}),
    ],
)
def test_duplicate_names_in_a_problem_raise(kinematics: Kinematics, what: str, keywords) -> None:
    phases = keywords.pop("phases", (Phase("grasp", (first_joint(),)),))
    with pytest.raises(InvalidInputError, match=rf"duplicate {what} names: \['(grasp|red_box)'\]"):
        SequenceProblem("test", kinematics, phases, **keywords)


def test_problem_needs_a_phase(kinematics: Kinematics) -> None:
    with pytest.raises(InvalidInputError, match=r"at least one phase"):
        SequenceProblem("test", kinematics, ())


def test_phases_must_be_phase_objects(kinematics: Kinematics) -> None:
    with pytest.raises(InvalidInputError, match=r"phases must be Phase objects, got 'grasp'"):
        SequenceProblem("test", kinematics, ("grasp",))


def test_kinematics_must_be_kinematics(kinematics: Kinematics) -> None:
    with pytest.raises(InvalidInputError, match=r"kinematics must be a Kinematics, got 'panda'"):
        SequenceProblem("test", "panda", (Phase("grasp", (first_joint(),)),))


def test_dof_guess_must_be_callable(kinematics: Kinematics) -> None:
    with pytest.raises(InvalidInputError, match=r"dof_guess must be callable, got \[0\.1\]"):
        one_phase(kinematics, dof_guess=[0.1])


# ----------------------------------------------------------------------------------------
# Expressions: unknown names, shapes, previous and velocity
# ----------------------------------------------------------------------------------------


def test_unknown_frame_in_an_expression_raises(kinematics: Kinematics) -> None:
    bad = equality("tip_at_target", lambda s: frames.position(s, "stick_top"))
    with pytest.raises(
        InvalidInputError,
        match=r"constraint 'tip_at_target': Unknown frame 'stick_top'\. Did you mean "
        r"'stick_tip'.*Valid frames: .*panda_hand_tcp",
    ):
        one_phase(kinematics, (bad,))


def test_unknown_dof_in_an_expression_raises(kinematics: Kinematics) -> None:
    bad = equality("hold", lambda s: s.dof("grip"))
    with pytest.raises(
        InvalidInputError,
        match=r"constraint 'hold': unknown manipulation dof 'grip'; valid: \['grasp'\]",
    ):
        one_phase(kinematics, (bad,), dofs=(ManipulationDof("grasp", 3),))


def test_unknown_parameter_in_an_expression_raises(kinematics: Kinematics) -> None:
    bad = equality("hold", lambda s: s.param("blue_box"))
    with pytest.raises(
        InvalidInputError,
        match=r"constraint 'hold': unknown parameter 'blue_box'; valid: \['red_box'\]",
    ):
        one_phase(kinematics, (first_joint(),), (bad,), parameters=(Parameter("red_box", 4),))


def test_expression_returning_a_matrix_raises(kinematics: Kinematics) -> None:
    bad = equality("touch", lambda s: ca.reshape(s.q[:4], 2, 2))
    with pytest.raises(
        InvalidInputError,
        match=r"constraint 'touch': expression must return a column, got shape \(2, 2\)",
    ):
        one_phase(kinematics, (bad,))


def test_expression_returning_a_non_casadi_value_raises(kinematics: Kinematics) -> None:
    bad = equality("touch", lambda s: np.zeros(3))
    with pytest.raises(
        InvalidInputError,
        match=r"constraint 'touch': expression must return a CasADi SX column, got ndarray",
    ):
        one_phase(kinematics, (bad,))


BAD_EXPRESSIONS = {
    "unknown_frame": (lambda s: frames.position(s, "stick_top"), {}),
    "unknown_dof": (lambda s: s.dof("grip"), {"dofs": (ManipulationDof("grasp", 3),)}),
    "unknown_parameter": (lambda s: s.param("blue_box"), {}),
    "matrix": (lambda s: ca.reshape(s.q[:4], 2, 2), {}),
}


@pytest.mark.parametrize("case", list(BAD_EXPRESSIONS))
def test_expression_errors_name_the_phase(kinematics: Kinematics, case: str) -> None:
    expression, keywords = BAD_EXPRESSIONS[case]
    with pytest.raises(InvalidInputError, match=r"phase 1 \(grasp\)|phase 'grasp'"):
        one_phase(kinematics, (equality("touch", expression),), **keywords)


def test_row_vectors_and_scalars_are_columns(kinematics: Kinematics) -> None:
    problem = one_phase(
        kinematics,
        (
            equality("row", lambda s: s.q[:3].T),
            equality("number", lambda s: 0.5),
            equality("constant", lambda s: ca.DM([1.0, 2.0])),
        ),
    )
    rows = np.array(problem.waypoint_function(1)(np.arange(7.0), [], []), dtype=float).ravel()
    np.testing.assert_array_equal(rows, [0.0, 1.0, 2.0, 0.5, 1.0, 2.0])
    assert names(problem, 1, "waypoint") == ["row", "number", "constant"]


@pytest.mark.parametrize("scope", [Scope.BOTH, Scope.SHORT_PATH, Scope.MONITOR])
def test_previous_outside_the_waypoints_problem_raises(
    kinematics: Kinematics, scope: Scope
) -> None:
    bad = equality("no_jump", lambda s: s.q - s.previous.q, scope=scope)
    with pytest.raises(
        InvalidInputError,
        match=r"constraint 'no_jump': phase 1 \(grasp\) running: no_jump: the previous "
        r"configuration is only available .*Scope\.WAYPOINTS",
    ):
        one_phase(kinematics, None, (bad,))


def test_previous_in_a_waypoint_constraint_raises(kinematics: Kinematics) -> None:
    bad = equality("no_jump", lambda s: s.q - s.previous.q)
    with pytest.raises(
        InvalidInputError,
        match=r"constraint 'no_jump': phase 1 \(grasp\) waypoint: no_jump: the previous "
        r"configuration is only available",
    ):
        one_phase(kinematics, (bad,))


@pytest.mark.parametrize("where", ["waypoint", "running_waypoints", "running_both"])
def test_velocity_in_the_waypoints_problem_raises(kinematics: Kinematics, where: str) -> None:
    scope = Scope.WAYPOINTS if where == "running_waypoints" else Scope.BOTH
    bad = inequality("slow", lambda s: s.velocity - 1.0, scope=scope)
    waypoint, running = ((bad,), ()) if where == "waypoint" else (None, (bad,))
    role = "waypoint" if where == "waypoint" else "running"
    with pytest.raises(
        InvalidInputError,
        match=rf"constraint 'slow': phase 1 \(grasp\) {role}: slow: the velocity is only "
        r"available .*Scope\.SHORT_PATH",
    ):
        one_phase(kinematics, waypoint, running)


def test_previous_and_velocity_in_their_own_scopes(kinematics: Kinematics) -> None:
    problem = one_phase(
        kinematics,
        None,
        (
            equality("no_jump", lambda s: s.q[0] - s.previous.q[0], scope=Scope.WAYPOINTS),
            inequality("slow", lambda s: s.velocity[0] - 1.0, scope=Scope.SHORT_PATH),
        ),
    )
    q_previous, q, velocity = np.full(7, 0.25), np.full(7, 1.0), np.full(7, 3.0)
    waypoints = problem.running_function(1, Scope.WAYPOINTS)(q_previous, [], q, [], [])
    short_path = problem.running_function(1, Scope.SHORT_PATH)(q, velocity, [], [])
    assert float(waypoints) == pytest.approx(0.75)
    assert float(short_path) == pytest.approx(2.0)


def test_running_function_needs_a_transcription_scope(pushing_problem: SequenceProblem) -> None:
    with pytest.raises(InvalidInputError, match=r"running_function needs Scope\.WAYPOINTS"):
        pushing_problem.running_function(2, Scope.BOTH)


@pytest.mark.parametrize("k", [0, 5, -1, "1", 1.0])
def test_phase_index_out_of_range_raises(pushing_problem: SequenceProblem, k) -> None:
    with pytest.raises(
        InvalidInputError, match=rf"phase must be in 1\.\.4, got {re.escape(repr(k))}"
    ):
        pushing_problem.waypoint_function(k)


# ----------------------------------------------------------------------------------------
# Manipulation dofs and parameters
# ----------------------------------------------------------------------------------------


def test_dof_lower_above_upper_raises() -> None:
    with pytest.raises(
        InvalidInputError, match=r"ManipulationDof 'placement': lower \[.*\] exceeds upper"
    ):
        ManipulationDof("placement", 2, lower=[0.0, 1.0], upper=[1.0, 0.5])


@pytest.mark.parametrize("initial", [[2.0, 0.0], [0.5, -0.1]])
def test_dof_initial_outside_bounds_raises(initial) -> None:
    with pytest.raises(
        InvalidInputError, match=r"ManipulationDof 'placement': initial \[.*\] outside"
    ):
        ManipulationDof("placement", 2, lower=0.0, upper=1.0, initial=initial)


@pytest.mark.parametrize("bound", ["lower", "upper", "initial"])
def test_dof_bounds_of_the_wrong_size_raise(bound: str) -> None:
    with pytest.raises(
        InvalidInputError, match=rf"dof 'placement' {bound} must have shape \(3,\), got \(2,\)"
    ):
        ManipulationDof("placement", 3, **{bound: [0.0, 0.0]})


@pytest.mark.parametrize("bound", ["lower", "upper", "initial"])
def test_dof_bounds_with_nan_raise(bound: str) -> None:
    with pytest.raises(InvalidInputError, match=rf"dof 'placement' {bound} contains NaN"):
        ManipulationDof("placement", 2, **{bound: [0.0, math.nan]})


@pytest.mark.parametrize("size", [0, -1, 1.5, True])
def test_dof_and_parameter_sizes_must_be_positive_integers(size) -> None:
    with pytest.raises(InvalidInputError, match=r"ManipulationDof 'placement': size must be"):
        ManipulationDof("placement", size)
    with pytest.raises(InvalidInputError, match=r"Parameter 'red_box': size must be"):
        Parameter("red_box", size)


def test_dof_initial_must_be_finite() -> None:
    with pytest.raises(InvalidInputError, match=r"'placement'.*initial"):
        ManipulationDof("placement", 1, initial=math.inf)


def test_dof_defaults() -> None:
    dof = ManipulationDof("placement", 3, lower=[0.0, -1.0, -math.inf], upper=[1.0, 3.0, 2.0])
    np.testing.assert_array_equal(dof.initial, [0.5, 1.0, 0.0])
    assert dof.shared
    unbounded = ManipulationDof("grasp", 2)
    np.testing.assert_array_equal(unbounded.lower, [-math.inf, -math.inf])
    np.testing.assert_array_equal(unbounded.initial, [0.0, 0.0])


PUSHING_SCENE = {
    "red_box": np.array([0.5, 0.0, 0.04, 0.0]),
    "green_box": np.array([0.7, 0.1, 0.05, 0.2]),
    "obstacle": np.array([0.0, 0.0, -10.0, 0.01]),
    "obstacle_stick": np.array([0.0, 0.0, -10.0, 0.1, 0.0, -10.0, 0.01]),
}


def test_parameter_vector_packs_in_declaration_order(pushing_problem: SequenceProblem) -> None:
    vector = pushing_problem.parameter_vector(
        {
            "obstacle_stick": PUSHING_SCENE["obstacle_stick"],
            "obstacle": PUSHING_SCENE["obstacle"],
            "green_box": PUSHING_SCENE["green_box"],
            "red_box": PUSHING_SCENE["red_box"].tolist(),
        }
    )
    np.testing.assert_array_equal(
        vector,
        np.concatenate(
            [PUSHING_SCENE[name] for name in ("red_box", "green_box", "obstacle", "obstacle_stick")]
        ),
    )


def test_parameter_vector_missing_entry_raises(pushing_problem: SequenceProblem) -> None:
    with pytest.raises(
        InvalidInputError,
        match=r"pushing: parameters missing \['green_box'\], unknown \[\]; "
        r"expected \['green_box', 'obstacle', 'obstacle_stick', 'red_box'\]",
    ):
        pushing_problem.parameter_vector(
            {name: value for name, value in PUSHING_SCENE.items() if name != "green_box"}
        )


def test_parameter_vector_unknown_entry_raises(pushing_problem: SequenceProblem) -> None:
    with pytest.raises(InvalidInputError, match=r"missing \[\], unknown \['blue_box'\]"):
        pushing_problem.parameter_vector({**PUSHING_SCENE, "blue_box": np.zeros(4)})


def test_parameter_vector_wrong_size_raises(pushing_problem: SequenceProblem) -> None:
    with pytest.raises(
        InvalidInputError,
        match=r"parameter 'red_box' \(red box centre x, y, z \[m\] and yaw \[rad\]\) must "
        r"have 4 entries, got shape \(3,\)",
    ):
        pushing_problem.parameter_vector({**PUSHING_SCENE, "red_box": [0.5, 0.0, 0.04]})


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_parameter_vector_non_finite_entry_raises(
    pushing_problem: SequenceProblem, value: float
) -> None:
    with pytest.raises(InvalidInputError, match=r"parameter 'green_box' is not finite"):
        pushing_problem.parameter_vector({**PUSHING_SCENE, "green_box": [0.7, 0.1, value, 0]})


def test_parameter_vector_names_the_first_bad_entry(pushing_problem: SequenceProblem) -> None:
    # A non-finite red box before a green box of the wrong size: the red box is named.
    scene = {**PUSHING_SCENE, "red_box": [0.5, math.nan, 0.04, 0.0], "green_box": [0.7]}
    with pytest.raises(InvalidInputError, match=r"parameter 'red_box' is not finite"):
        pushing_problem.parameter_vector(scene)


def test_parameter_vector_needs_a_mapping(pushing_problem: SequenceProblem) -> None:
    with pytest.raises(InvalidInputError, match=r"parameters must be a mapping name -> array"):
        pushing_problem.parameter_vector(np.zeros(8))


def test_parameter_vector_non_numeric_entry_raises(pushing_problem: SequenceProblem) -> None:
    with pytest.raises(InvalidInputError, match=r"parameter 'red_box'"):
        pushing_problem.parameter_vector({**PUSHING_SCENE, "red_box": ["a", "b", "c", "d"]})


def test_dof_vector_validation(pushing_problem: SequenceProblem) -> None:
    np.testing.assert_array_equal(
        pushing_problem.dof_vector({"placement": [0.5, 0.1, 0.2]}), [0.5, 0.1, 0.2]
    )
    with pytest.raises(InvalidInputError, match=r"unknown manipulation dof 'grasp'"):
        pushing_problem.dof_vector({"grasp": [0.0, 0.0, 0.0]})
    with pytest.raises(InvalidInputError, match=r"dof 'placement' must have 3 entries, got 2"):
        pushing_problem.dof_vector({"placement": [0.0, 0.0]})
    with pytest.raises(InvalidInputError, match=r"dofs must have 3 entries, got 4"):
        pushing_problem.dof_vector(np.zeros(4))
    with pytest.raises(InvalidInputError, match=r"manipulation dofs are not finite"):
        pushing_problem.dof_vector([0.0, math.nan, 0.0])


def test_guess_dofs_are_clipped_to_the_bounds(kinematics: Kinematics) -> None:
    problem = one_phase(
        kinematics,
        dofs=(ManipulationDof("placement", 2, lower=0.0, upper=1.0),),
        parameters=(Parameter("target", 2),),
        dof_guess=lambda p: {"placement": p["target"]},
    )
    np.testing.assert_array_equal(problem.guess_dofs(np.array([-3.0, 0.25])), [0.0, 0.25])


# ----------------------------------------------------------------------------------------
# Configurations, joint-limit margin and home
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("shape", [(6,), (8,), (7, 1), ()])
def test_check_configuration_wrong_shape_raises(
    pushing_problem: SequenceProblem, shape: tuple
) -> None:
    with pytest.raises(
        InvalidInputError,
        match=rf"q_measured must have shape \(7,\), got {re.escape(str(shape))}",
    ):
        pushing_problem.check_configuration(np.zeros(shape), "q_measured")


@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_check_configuration_non_finite_raises(
    pushing_problem: SequenceProblem, value: float
) -> None:
    q = pushing.PANDA_HOME.copy()
    q[3] = value
    with pytest.raises(InvalidInputError, match=r"q_measured is not finite"):
        pushing_problem.check_configuration(q, "q_measured")


def test_check_configuration_returns_an_array(pushing_problem: SequenceProblem) -> None:
    q = pushing_problem.check_configuration(pushing.PANDA_HOME.tolist())
    assert isinstance(q, np.ndarray) and q.shape == (7,)


def test_joint_limit_margin_too_large_raises(kinematics: Kinematics) -> None:
    with pytest.raises(
        InvalidInputError,
        match=r"joint_limit_margin=2\.0 leaves no room inside the joint limits",
    ):
        one_phase(kinematics, joint_limit_margin=2.0)


@pytest.mark.parametrize("margin", [-0.1, math.nan, math.inf])
def test_joint_limit_margin_must_be_non_negative_and_finite(
    kinematics: Kinematics, margin: float
) -> None:
    with pytest.raises(
        InvalidInputError, match=rf"joint_limit_margin must be ≥ 0, got {re.escape(str(margin))}"
    ):
        one_phase(kinematics, joint_limit_margin=margin)


def test_joint_limit_margin_shrinks_the_bounds(kinematics: Kinematics) -> None:
    problem = one_phase(kinematics, joint_limit_margin=0.05)
    np.testing.assert_allclose(problem.q_lower, kinematics.lower_limits + 0.05)
    np.testing.assert_allclose(problem.q_upper, kinematics.upper_limits - 0.05)


def test_home_with_nan_raises(kinematics: Kinematics) -> None:
    home = pushing.PANDA_HOME.copy()
    home[2] = math.nan
    with pytest.raises(InvalidInputError, match=r"home contains NaN"):
        one_phase(kinematics, home=home)


def test_home_with_inf_raises(kinematics: Kinematics) -> None:
    home = pushing.PANDA_HOME.copy()
    home[2] = math.inf
    with pytest.raises(InvalidInputError, match=r"home must be finite"):
        one_phase(kinematics, home=home)


def test_home_of_the_wrong_shape_raises(kinematics: Kinematics) -> None:
    with pytest.raises(InvalidInputError, match=r"home must have shape \(7,\), got \(6,\)"):
        one_phase(kinematics, home=np.zeros(6))


def test_home_defaults_to_neutral(kinematics: Kinematics) -> None:
    np.testing.assert_array_equal(one_phase(kinematics).home, kinematics.neutral())


# ----------------------------------------------------------------------------------------
# Row labels, violations and scopes
# ----------------------------------------------------------------------------------------


def test_row_label_reads_like_a_report(pushing_problem: SequenceProblem) -> None:
    labels = pushing_problem.row_labels(3, "waypoint")
    assert str(labels[0]) == "phase 3 waypoint: tip_touches_red_box"
    assert labels[0].phase_name == "push_contact"
    assert labels[0].equality and labels[0].scale == 1.0
    running = pushing_problem.row_labels(2, "running_short_path")
    assert str(running[0]) == "phase 2 running: tip_on_push_line"
    assert not running[0].equality and running[0].scale == 10.0


@pytest.mark.parametrize("role", ROLES)
def test_row_labels_match_the_function_rows(
    pushing_problem: SequenceProblem, pick_place_problem: SequenceProblem, role: str
) -> None:
    for problem in (pushing_problem, pick_place_problem):
        for k in range(1, problem.num_phases + 1):
            if role == "waypoint":
                function = problem.waypoint_function(k)
            else:
                function = problem.running_function(k, Scope(role.removeprefix("running_")))
            labels = problem.row_labels(k, role)
            assert function.size1_out(0) == len(labels)
            assert all(label.phase == k for label in labels)


def label(constraint: str, equality: bool) -> RowLabel:
    return RowLabel(2, "pre_push", Role.WAYPOINT, constraint, equality, 1.0)


HANDCRAFTED_LABELS = (
    label("tip_at_pre_push", True),
    label("tip_at_pre_push", True),
    label("stick_forward", False),
    label("stick_forward", False),
    label("on_line", True),
)


def test_row_violations_worst_equality() -> None:
    max_eq, max_ineq, worst, value = row_violations(
        HANDCRAFTED_LABELS, [0.1, -0.3, -5.0, 0.2, 0.05]
    )
    assert max_eq == pytest.approx(0.3)
    assert max_ineq == pytest.approx(0.2)  # negative inequality rows are satisfied
    assert worst == "phase 2 waypoint: tip_at_pre_push"
    assert value == pytest.approx(0.3)


def test_row_violations_worst_inequality() -> None:
    max_eq, max_ineq, worst, value = row_violations(
        HANDCRAFTED_LABELS, np.array([[0.01], [0.0], [-1.0], [0.7], [-0.4]])
    )
    assert worst == "phase 2 waypoint: stick_forward"
    assert (max_eq, max_ineq, value) == pytest.approx((0.4, 0.7, 0.7))


def test_row_violations_of_a_nan_row_is_infinite() -> None:
    max_eq, max_ineq, worst, value = row_violations(
        HANDCRAFTED_LABELS, [0.0, 0.0, 0.0, 0.0, math.nan]
    )
    assert (max_eq, max_ineq, value) == (math.inf, 0.0, math.inf)
    assert worst == "phase 2 waypoint: on_line"


def test_row_violations_with_only_inequalities() -> None:
    labels = HANDCRAFTED_LABELS[2:4]
    assert row_violations(labels, [-1.0, -2.0]) == (0.0, 0.0, str(labels[0]), 0.0)


def test_row_violations_without_rows() -> None:
    assert row_violations((), []) == (0.0, 0.0, None, 0.0)


def test_problem_violations_use_the_phase_labels(pushing_problem: SequenceProblem) -> None:
    rows = np.zeros(len(pushing_problem.row_labels(4, "waypoint")))
    rows[-1] = 0.3  # stick_forward_and_down, an inequality
    rows[0] = -0.02  # red_box_touches_green_box, an equality
    max_eq, max_ineq, worst, value = pushing_problem.violations(4, "waypoint", rows)
    assert (max_eq, max_ineq, value) == pytest.approx((0.02, 0.3, 0.3))
    assert worst == "phase 4 waypoint: stick_forward_and_down"


def test_largest_violation_is_the_larger_of_both_kinds(pushing_problem: SequenceProblem) -> None:
    rng = np.random.default_rng(3)
    count = len(pushing_problem.row_labels(4, "waypoint"))
    for _ in range(20):
        rows = rng.normal(scale=0.1, size=count)
        max_eq, max_ineq, _, _ = pushing_problem.violations(4, "waypoint", rows)
        assert pushing_problem.largest_violation(4, "waypoint", rows) == max(max_eq, max_ineq)
    rows[1] = np.nan
    assert pushing_problem.largest_violation(4, "waypoint", rows) == math.inf
    assert pushing_problem.largest_violation(1, "running_short_path", []) == 0.0


def test_each_transcription_carries_its_scopes(kinematics: Kinematics) -> None:
    running = tuple(
        inequality(f"{scope.value}_rows", lambda s: s.q[0], scope=scope) for scope in Scope
    )
    problem = one_phase(kinematics, None, running)
    assert names(problem, 1, "running_waypoints") == ["both_rows", "waypoints_rows"]
    assert names(problem, 1, "running_short_path") == ["both_rows", "short_path_rows"]
    assert names(problem, 1, "running_monitor") == [
        "both_rows",
        "short_path_rows",
        "monitor_rows",
    ]


def test_monitor_scoped_constraints_are_only_monitored(pushing_problem: SequenceProblem) -> None:
    """tip_behind_red_box is BOTH-scoped in phases 2-3 and MONITOR-scoped while pushing."""
    for k in (2, 3):
        for role in ROLES[1:]:
            assert "tip_behind_red_box" in names(pushing_problem, k, role)
    assert "tip_behind_red_box" in names(pushing_problem, 4, "running_monitor")
    assert "tip_behind_red_box" not in names(pushing_problem, 4, "running_short_path")
    assert "tip_behind_red_box" not in names(pushing_problem, 4, "running_waypoints")
    assert "tip_on_push_line" in names(pushing_problem, 4, "running_short_path")


def test_waypoints_scoped_constraints_are_only_in_the_waypoints_problem(
    pick_place_problem: SequenceProblem,
) -> None:
    # While carrying: the grasp follows the measured box (phase 3), then stays constant
    # (phase 4); these rows couple consecutive waypoints and exist only there.
    for k, scoped in ((3, "grasp_as_measured"), (4, "grasp_constant")):
        assert names(pick_place_problem, k, "running_waypoints") == [scoped, "hand_above_table"]
        assert scoped not in names(pick_place_problem, k, "running_short_path")
        monitored = names(pick_place_problem, k, "running_monitor")
        # The monitor-scoped "box still in the hand" check; no waypoint-scoped row.
        assert "red_box_in_hand" in monitored and scoped not in monitored
        assert "red_box_in_hand" not in names(pick_place_problem, k, "running_short_path")


def test_function_names_and_inputs(pushing_problem: SequenceProblem) -> None:
    waypoint = pushing_problem.waypoint_function(3)
    assert waypoint.name() == "pushing_phase3_waypoint"
    assert waypoint.name_in() == ["q", "dofs", "parameters"]
    assert waypoint.name_out() == ["rows"]
    running = pushing_problem.running_function(3, Scope.WAYPOINTS)
    assert running.name_in() == ["q_previous", "dofs_previous", "q", "dofs", "parameters"]
    for scope in (Scope.SHORT_PATH, Scope.MONITOR):
        function = pushing_problem.running_function(3, scope)
        assert function.name() == f"pushing_phase3_running_{scope.value}"
        assert function.name_in() == ["q", "velocity", "dofs", "parameters"]


# ----------------------------------------------------------------------------------------
# Degenerate but valid: one phase, no dofs, no parameters
# ----------------------------------------------------------------------------------------


def test_one_phase_without_dofs_or_parameters(kinematics: Kinematics) -> None:
    target = np.array([0.4, 0.1, 0.3])
    problem = SequenceProblem(
        "reach",
        kinematics,
        (Phase("reach", (equality("tcp_at_target", lambda s: frames.position(s, TCP) - target),)),),
    )
    assert (problem.num_phases, problem.ndof, problem.nparam) == (1, 0, 0)
    parameters = problem.parameter_vector({})
    assert parameters.shape == (0,)
    assert problem.guess_dofs(parameters).shape == (0,)
    assert problem.dof_vector({}).shape == (0,)
    for array in (problem.dof_lower, problem.dof_upper, problem.dof_initial):
        assert array.shape == (0,)
    assert problem.shared_dof_mask.shape == (0,)
    rows = np.array(problem.waypoint_function(1)(problem.home, [], []), dtype=float).ravel()
    np.testing.assert_allclose(rows, kinematics.frame_position(TCP, problem.home) - target)
    max_eq, _, worst, _ = problem.violations(1, "waypoint", rows)
    assert max_eq == pytest.approx(np.max(np.abs(rows)))
    assert worst == "phase 1 waypoint: tcp_at_target"
    for scope in (Scope.WAYPOINTS, Scope.SHORT_PATH, Scope.MONITOR):
        assert problem.running_function(1, scope).size1_out(0) == 0
    assert problem.violations(1, "running_short_path", []) == (0.0, 0.0, None, 0.0)
    with pytest.raises(InvalidInputError, match=r"unknown \['red_box'\]"):
        problem.parameter_vector({"red_box": np.zeros(4)})


# ----------------------------------------------------------------------------------------
# Property tests: any input to the building API gives a valid object or a SecMPCError
# ----------------------------------------------------------------------------------------
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from secmpc_casadi.robots import point_robot_model  # noqa: E402

PROPERTY = settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
IDENTIFIER = st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,6}", fullmatch=True)
NAMES = st.one_of(IDENTIFIER, IDENTIFIER, st.text(max_size=4), st.none(), st.integers(-1, 1))
NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-3, 3),
    st.booleans(),
    st.none(),
    st.text(max_size=2),
    st.lists(st.floats(-2, 2), max_size=3),
    st.just([[1.0, 2.0], [3.0]]),
    st.just(object()),
)
SIZES = st.one_of(
    st.integers(-2, 4), st.floats(-1, 3), st.booleans(), st.none(), st.text(max_size=1)
)


def _point(s):
    return frames.position(s, "point")


EXPRESSIONS = st.sampled_from(
    [
        lambda s: _point(s) - 1.0,  # valid, three rows
        lambda s: _point(s)[0],  # valid, one row
        lambda s: ca.SX(0, 1),  # no rows
        lambda s: 0.5,  # a number
        lambda s: "rows",  # not an expression
        lambda s: np.zeros(3),  # numpy, not CasADi
        lambda s: ca.MX.sym("m", 2),  # MX, not SX
        lambda s: ca.SX.sym("free", 2, 2),  # a matrix
        lambda s: frames.position(s, "no_such_frame"),
        lambda s: s.param("no_such_parameter"),
        lambda s: s.dof("no_such_dof"),
        lambda s: 1 / 0,  # the user's code raises
        lambda s: {}["key"],
        lambda s: ca.vertcat(_point(s), "x"),
    ]
)
KINDS = st.one_of(st.sampled_from(list(ConstraintKind)), st.sampled_from(["eq", None, 1]))
SCOPES = st.one_of(st.sampled_from(list(Scope)), st.sampled_from(["both", None]))


def _built(factory, *args, **kwargs):
    """``factory(...)``, or ``None`` when it raised a SecMPCError (any other exception
    fails the test)."""
    try:
        return factory(*args, **kwargs)
    except SecMPCError as error:
        assert str(error), "an error must say what is wrong"
        return None


CONSTRAINT_ARGS = st.tuples(
    NAMES, KINDS, EXPRESSIONS, st.one_of(NUMBERS, st.floats(0.1, 10)), SCOPES
)
DOF_ARGS = st.fixed_dictionaries(
    {
        "name": NAMES,
        "size": SIZES,
        "lower": NUMBERS,
        "upper": NUMBERS,
        "initial": NUMBERS,
        "shared": st.one_of(st.booleans(), st.just("yes"), st.none()),
        "proximal_weight": st.one_of(st.none(), NUMBERS),
    }
)
PARAMETER_ARGS = st.tuples(NAMES, SIZES, st.one_of(st.text(max_size=3), st.none()))


@pytest.fixture(scope="module")
def point_kinematics() -> Kinematics:
    return Kinematics.from_pinocchio(point_robot_model(3))


@PROPERTY
@given(CONSTRAINT_ARGS)
def test_any_constraint_is_valid_or_a_clear_error(arguments):
    constraint = _built(Constraint, *arguments)
    if constraint is not None:
        assert isinstance(constraint.kind, ConstraintKind) and constraint.scale > 0


@PROPERTY
@given(DOF_ARGS)
def test_any_manipulation_dof_is_valid_or_a_clear_error(arguments):
    dof = _built(ManipulationDof, **arguments)
    if dof is not None:
        assert dof.lower.shape == dof.upper.shape == dof.initial.shape == (dof.size,)
        assert np.all(dof.lower <= dof.initial) and np.all(dof.initial <= dof.upper)
        assert isinstance(dof.shared, bool)


@PROPERTY
@given(PARAMETER_ARGS)
def test_any_parameter_is_valid_or_a_clear_error(arguments):
    parameter = _built(Parameter, *arguments)
    if parameter is not None:
        assert isinstance(parameter.size, int) and parameter.size >= 1


@PROPERTY
@given(
    name=NAMES,
    phases=st.lists(
        st.tuples(
            NAMES,
            st.one_of(st.lists(CONSTRAINT_ARGS, max_size=3), st.none(), st.just("x")),
            st.one_of(st.lists(CONSTRAINT_ARGS, max_size=2), st.none()),
            st.one_of(st.none(), st.sampled_from(["open", "close", "bad", 3])),
        ),
        max_size=3,
    ),
    dofs=st.one_of(st.lists(DOF_ARGS, max_size=2), st.none(), st.just([1])),
    parameters=st.one_of(st.lists(PARAMETER_ARGS, max_size=2), st.none(), st.just(["p"])),
    home=st.one_of(st.none(), NUMBERS),
    margin=st.one_of(st.just(0.0), NUMBERS),
    running=st.one_of(st.lists(CONSTRAINT_ARGS, max_size=2), st.none()),
    gripper=st.one_of(st.none(), st.sampled_from(["open", "shut", 0])),
)
def test_any_problem_is_valid_or_a_clear_error(
    point_kinematics, name, phases, dofs, parameters, home, margin, running, gripper
):
    def constraints(items):
        if not isinstance(items, list):
            return items  # garbage passed on as is
        built = [_built(Constraint, *item) for item in items]
        return [item for item in built if item is not None]

    built_phases = []
    for phase_name, waypoint, phase_running, phase_gripper in phases:
        phase = _built(
            Phase, phase_name, constraints(waypoint), constraints(phase_running), phase_gripper
        )
        if phase is not None:
            built_phases.append(phase)
    if isinstance(dofs, list) and dofs and isinstance(dofs[0], dict):
        dofs = [d for d in (_built(ManipulationDof, **item) for item in dofs) if d is not None]
    if isinstance(parameters, list) and parameters and isinstance(parameters[0], tuple):
        parameters = [p for p in (_built(Parameter, *item) for item in parameters) if p]
    problem = _built(
        SequenceProblem,
        name,
        point_kinematics,
        built_phases,
        dofs=dofs,
        parameters=parameters,
        home=home,
        joint_limit_margin=margin,
        running=constraints(running),
        gripper_when_done=gripper,
    )
    if problem is not None:
        assert problem.num_phases == len(built_phases) >= 1
        assert problem.home.shape == (problem.nq,) and np.all(np.isfinite(problem.home))
        for k in range(1, problem.num_phases + 1):
            assert problem.waypoint_function(k).size1_out(0) >= 1


@pytest.mark.parametrize(
    "change, match",
    [
        ({"phases": None}, "phases must be a sequence of Phase"),
        ({"dofs": [1]}, "dofs must be ManipulationDof objects"),
        ({"parameters": "targets"}, "parameters must be a sequence of Parameter"),
        ({"running": None}, "expected a sequence of Constraint"),
        ({"joint_limit_margin": "0.1"}, "joint_limit_margin must be a number"),
    ],
)
def test_problem_arguments_of_the_wrong_type_are_named(point_kinematics, change, match):
    phase = Phase("reach", (equality("at", lambda s: _point(s) - 1.0),))
    arguments = {"phases": (phase,), **change}
    phases = arguments.pop("phases")
    with pytest.raises(InvalidInputError, match=match):
        SequenceProblem("reach", point_kinematics, phases, **arguments)


def test_an_expression_that_raises_is_reported_with_its_constraint(point_kinematics):
    phase = Phase("reach", (equality("divides_by_zero", lambda s: 1 / 0),))
    with pytest.raises(InvalidInputError, match="divides_by_zero.*ZeroDivisionError"):
        SequenceProblem("reach", point_kinematics, (phase,))


def test_a_dof_shared_flag_must_be_a_bool():
    with pytest.raises(InvalidInputError, match="shared must be True or False"):
        ManipulationDof("grip", 1, shared="yes")


def test_a_configuration_that_is_not_numbers_is_named(point_kinematics):
    problem = SequenceProblem(
        "reach", point_kinematics, (Phase("reach", (equality("at", lambda s: _point(s)),)),)
    )
    for value in ("abc", {"x": 1}, [[1.0], [2.0, 3.0]]):
        with pytest.raises(InvalidInputError, match="measured q must be 3 numbers"):
            problem.check_configuration(value, "measured q")
