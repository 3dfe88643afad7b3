"""Tests of secmpc_casadi.features.frames, .geometry and .sequence.

Every feature is built as a :class:`casadi.Function` of ``(q, dofs, parameters)`` from
the :class:`~secmpc_casadi.symbols.Symbols` of a small problem and checked against
Pinocchio's numerics (``forwardKinematics`` + ``updateFramePlacements``) at seeded random
configurations within the joint limits, and its CasADi Jacobian against central finite
differences with respect to every input. The full phase functions of the example
problems (``problems/pushing.py``, ``problems/pick_place.py``) get the same
finite-difference check for every phase and transcription. Nothing is compiled.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import ModuleType

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from secmpc_casadi.constraints import ConstraintKind, Scope, equality
from secmpc_casadi.exceptions import InvalidInputError
from secmpc_casadi.features import constancy, frames, geometry, joint_limits
from secmpc_casadi.kinematics import Kinematics
from secmpc_casadi.problem import ManipulationDof, Parameter, Phase, SequenceProblem
from secmpc_casadi.problems import pick_place, pushing
from secmpc_casadi.robots import example_robot_urdf
from secmpc_casadi.symbols import Symbols

SAMPLE_COUNT = 10
VALUE_TOLERANCE = 1e-10
FINITE_DIFFERENCE_STEP = 1e-6
FINITE_DIFFERENCE_TOLERANCE = 1e-6
KINK_MARGIN = 1e-3  # pushing samples closer than this to a point-box kink are redrawn

TCP = "panda_hand_tcp"
STICK_LENGTH = 0.5
LOCKED_FINGERS = {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}
FRAMES = ("panda_link0", "panda_link2", "panda_link5", "panda_hand", TCP, "stick_tip")
FRAME_PAIRS = (("stick_tip", "panda_link3"), (TCP, "panda_link0"), ("panda_link7", TCP))
PHASE_ROLES = ("waypoint", "running_waypoints", "running_short_path", "running_monitor")


@pytest.fixture(scope="module")
def kinematics() -> Kinematics:
    kinematics = Kinematics.from_urdf(example_robot_urdf("panda"), locked_joints=LOCKED_FINGERS)
    return kinematics.add_frame("stick_tip", TCP, [0.0, 0.0, STICK_LENGTH])


@pytest.fixture(scope="module")
def feature_problem(kinematics: Kinematics) -> SequenceProblem:
    """One phase; a dof block ``point`` and parameters ``a``, ``b``, ``yaw`` to feed the
    features' non-configuration inputs."""
    return SequenceProblem(
        "features",
        kinematics,
        (Phase("only", (equality("first_joint", lambda s: s.q[0]),)),),
        dofs=(ManipulationDof("point", 3),),
        parameters=(Parameter("a", 3), Parameter("b", 3), Parameter("yaw", 1)),
    )


# ----------------------------------------------------------------------------------------
# Harness: Pinocchio reference, stacked Jacobians, central finite differences
# ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Sample:
    """One random evaluation point of the feature problem."""

    q: np.ndarray
    point: np.ndarray
    a: np.ndarray
    b: np.ndarray
    yaw: float

    @property
    def parameters(self) -> np.ndarray:
        return np.concatenate([self.a, self.b, [self.yaw]])


def random_configuration(problem: SequenceProblem, rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(problem.q_lower, problem.q_upper)


def feature_samples(problem: SequenceProblem) -> list[Sample]:
    rng = np.random.default_rng(0)
    return [
        Sample(
            q=random_configuration(problem, rng),
            point=rng.uniform(-0.3, 0.3, 3),
            a=rng.normal(size=3),
            b=rng.normal(size=3),
            yaw=float(rng.uniform(-math.pi, math.pi)),
        )
        for _ in range(SAMPLE_COUNT)
    ]


def pinocchio_poses(model: pin.Model, q: np.ndarray) -> Callable[[str], pin.SE3]:
    """``frame name -> world placement`` computed by Pinocchio at ``q``."""
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    return lambda frame: data.oMf[model.getFrameId(frame)]


def column(value) -> ca.SX:
    """A feature output as one column: tuples stacked, matrices column-major."""
    parts = value if isinstance(value, tuple) else (value,)
    return ca.vertcat(*(ca.vec(ca.SX(part)) for part in parts))


def feature_function(problem: SequenceProblem, feature: Callable[[Symbols], object]):
    q = ca.SX.sym("q", problem.nq)
    dofs = ca.SX.sym("dofs", problem.ndof)
    parameters = ca.SX.sym("parameters", problem.nparam)
    symbols = Symbols(
        problem.kinematics,
        q,
        problem.split_dofs(dofs),
        problem.split_parameters(parameters),
        where="test",
    )
    output = column(feature(symbols))
    return ca.Function(
        "feature", [q, dofs, parameters], [output], ["q", "dofs", "parameters"], ["value"]
    )


def stacked_jacobian(function: ca.Function) -> ca.Function:
    """``x -> (value, d value / d x)`` with every (column) input of ``function`` in ``x``."""
    inputs = [ca.SX.sym(function.name_in(i), function.size1_in(i)) for i in range(function.n_in())]
    x = ca.vertcat(*inputs)
    value = function(*inputs)
    return ca.Function("stacked", [x], [value, ca.jacobian(value, x)])


def check_jacobian(function: ca.Function, x: np.ndarray, context: str) -> None:
    """CasADi Jacobian of ``function`` (from :func:`stacked_jacobian`) vs central FD."""
    value, jacobian = function(x)
    jacobian = np.array(ca.densify(jacobian), dtype=float)
    assert np.all(np.isfinite(np.array(value, dtype=float))), context
    assert np.all(np.isfinite(jacobian)), context
    finite_difference = np.zeros_like(jacobian)
    for index in range(x.size):
        step = np.zeros_like(x)
        step[index] = FINITE_DIFFERENCE_STEP
        plus = np.array(function(x + step)[0], dtype=float).reshape(-1)
        minus = np.array(function(x - step)[0], dtype=float).reshape(-1)
        finite_difference[:, index] = (plus - minus) / (2 * FINITE_DIFFERENCE_STEP)
    np.testing.assert_allclose(
        jacobian,
        finite_difference,
        rtol=FINITE_DIFFERENCE_TOLERANCE,
        atol=FINITE_DIFFERENCE_TOLERANCE,
        err_msg=context,
    )


def evaluate(function: ca.Function, *arguments) -> np.ndarray:
    return np.array(function(*arguments), dtype=float).reshape(-1)


# ----------------------------------------------------------------------------------------
# frames.py and geometry.py: values vs Pinocchio, Jacobians vs finite differences
# ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FeatureCase:
    """A feature and its reference ``(pose(frame) -> pin.SE3, sample) -> flat value``."""

    name: str
    feature: Callable[[Symbols], object]
    reference: Callable[[Callable[[str], pin.SE3], Sample], np.ndarray]


def flat(*parts) -> np.ndarray:
    """Reference counterpart of :func:`column` (column-major matrices)."""
    return np.concatenate([np.atleast_1d(np.asarray(p, dtype=float)).ravel("F") for p in parts])


def relative(pose: Callable[[str], pin.SE3], frame: str, base: str) -> pin.SE3:
    return pose(base).inverse() * pose(frame)


def yaw_matrix(yaw: float) -> np.ndarray:
    return pin.rpy.rpyToMatrix(0.0, 0.0, yaw)


def _frame_cases() -> list[FeatureCase]:
    cases = []
    for frame in FRAMES:
        cases.append(
            FeatureCase(
                f"position_{frame}",
                lambda s, f=frame: frames.position(s, f),
                lambda pose, _, f=frame: flat(pose(f).translation),
            )
        )
        for index, axis_name in enumerate("xyz"):
            cases.append(
                FeatureCase(
                    f"axis_{frame}_{axis_name}",
                    lambda s, f=frame, n=axis_name: frames.axis(s, f, n),
                    lambda pose, _, f=frame, i=index: flat(pose(f).rotation[:, i]),
                )
            )
        cases.append(
            FeatureCase(
                f"point_in_frame_{frame}",
                lambda s, f=frame: frames.point_in_frame(s, f, s.dof("point")),
                lambda pose, sample, f=frame: flat(pose(f).act(sample.point)),
            )
        )
    for frame, base in FRAME_PAIRS:
        cases.append(
            FeatureCase(
                f"position_{frame}_in_{base}",
                lambda s, f=frame, b=base: frames.position(s, f, relative_to=b),
                lambda pose, _, f=frame, b=base: flat(relative(pose, f, b).translation),
            )
        )
        cases.append(
            FeatureCase(
                f"relative_pose_{frame}_in_{base}",
                lambda s, f=frame, b=base: frames.relative_pose(s, f, b),
                lambda pose, _, f=frame, b=base: flat(
                    relative(pose, f, b).translation, relative(pose, f, b).rotation
                ),
            )
        )
    return cases


GEOMETRY_CASES = [
    FeatureCase(
        "scalar_product_of_parameters",
        lambda s: geometry.scalar_product(s.param("a"), s.param("b")),
        lambda _, sample: flat(sample.a @ sample.b),
    ),
    FeatureCase(
        "scalar_product_of_tcp_z_and_parameter",
        lambda s: geometry.scalar_product(frames.axis(s, TCP, "z"), s.param("a")),
        lambda pose, sample: flat(pose(TCP).rotation[:, 2] @ sample.a),
    ),
    FeatureCase(
        "alignment_of_stick_z_and_link3_y",
        lambda s: geometry.alignment(
            frames.axis(s, "stick_tip", "z"), frames.axis(s, "panda_link3", "y")
        ),
        lambda pose, _: flat(
            1 - pose("stick_tip").rotation[:, 2] @ pose("panda_link3").rotation[:, 1]
        ),
    ),
    FeatureCase(
        "alignment_of_parameters",
        lambda s: geometry.alignment(s.param("a"), s.param("b")),
        lambda _, sample: flat(1 - sample.a @ sample.b),
    ),
    FeatureCase(
        "cross_2d_of_stick_tip_and_parameter",
        lambda s: geometry.cross_2d(frames.position(s, "stick_tip"), s.param("b")),
        lambda pose, sample: flat(
            pose("stick_tip").translation[0] * sample.b[1]
            - pose("stick_tip").translation[1] * sample.b[0]
        ),
    ),
    FeatureCase(
        "cross_2d_of_tcp_x_and_planar_direction",
        lambda s: geometry.cross_2d(
            frames.axis(s, TCP, "x"), geometry.planar_direction(s.param("yaw"))
        ),
        lambda pose, sample: flat(
            np.cross(pose(TCP).rotation[:, 0], yaw_matrix(sample.yaw)[:, 0])[2]
        ),
    ),
    FeatureCase(
        "planar_direction",
        lambda s: geometry.planar_direction(s.param("yaw")),
        lambda _, sample: flat(yaw_matrix(sample.yaw)[:, 0]),
    ),
    FeatureCase(
        "yaw_rotation",
        lambda s: geometry.yaw_rotation(s.param("yaw")),
        lambda _, sample: flat(yaw_matrix(sample.yaw)),
    ),
    FeatureCase(
        "yaw_rotation_of_point_in_tcp",
        lambda s: (
            geometry.yaw_rotation(s.param("yaw")) @ frames.point_in_frame(s, TCP, s.dof("point"))
        ),
        lambda pose, sample: flat(yaw_matrix(sample.yaw) @ pose(TCP).act(sample.point)),
    ),
]

FEATURE_CASES = _frame_cases() + GEOMETRY_CASES


@pytest.mark.parametrize("case", FEATURE_CASES, ids=lambda case: case.name)
def test_feature_matches_pinocchio(
    case: FeatureCase, kinematics: Kinematics, feature_problem: SequenceProblem
) -> None:
    function = feature_function(feature_problem, case.feature)
    for sample in feature_samples(feature_problem):
        pose = pinocchio_poses(kinematics.pinocchio_model, sample.q)
        np.testing.assert_allclose(
            evaluate(function, sample.q, sample.point, sample.parameters),
            case.reference(pose, sample),
            rtol=0,
            atol=VALUE_TOLERANCE,
        )


@pytest.mark.parametrize("case", FEATURE_CASES, ids=lambda case: case.name)
def test_feature_jacobian_matches_finite_differences(
    case: FeatureCase, feature_problem: SequenceProblem
) -> None:
    function = stacked_jacobian(feature_function(feature_problem, case.feature))
    for index, sample in enumerate(feature_samples(feature_problem)):
        x = np.concatenate([sample.q, sample.point, sample.parameters])
        check_jacobian(function, x, f"{case.name}, sample {index}")


def test_stick_tip_is_half_a_metre_along_the_tcp_z_axis(
    kinematics: Kinematics, feature_problem: SequenceProblem
) -> None:
    function = feature_function(
        feature_problem,
        lambda s: (
            frames.position(s, "stick_tip")
            - frames.position(s, TCP)
            - STICK_LENGTH * frames.axis(s, TCP, "z")
        ),
    )
    for sample in feature_samples(feature_problem):
        np.testing.assert_allclose(
            evaluate(function, sample.q, sample.point, sample.parameters), 0, atol=1e-12
        )


def test_position_relative_to_itself_is_zero(feature_problem: SequenceProblem) -> None:
    function = feature_function(feature_problem, lambda s: frames.relative_pose(s, TCP, TCP))
    for sample in feature_samples(feature_problem):
        value = evaluate(function, sample.q, sample.point, sample.parameters)
        rotation = value[3:].reshape(3, 3, order="F")
        np.testing.assert_allclose(value[:3], 0, atol=1e-12)
        np.testing.assert_allclose(rotation, np.eye(3), atol=1e-12)


def test_axis_rejects_an_unknown_axis_name(feature_problem: SequenceProblem) -> None:
    with pytest.raises(InvalidInputError, match=r"axis must be one of \['x', 'y', 'z'\], got 'w'"):
        feature_function(feature_problem, lambda s: frames.axis(s, TCP, "w"))


def test_unknown_frame_lists_valid_frames(feature_problem: SequenceProblem) -> None:
    with pytest.raises(InvalidInputError, match=r"Unknown frame 'stick_top'.*'stick_tip'"):
        feature_function(feature_problem, lambda s: frames.position(s, "stick_top"))


# ----------------------------------------------------------------------------------------
# sequence.py: constancy and joint limits, through a small SequenceProblem
# ----------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def constancy_problem(kinematics: Kinematics) -> SequenceProblem:
    """Phase 2 keeps the stick tip, a per-waypoint dof block and a parameter constant."""
    first_joint = equality("first_joint", lambda s: s.q[0])
    return SequenceProblem(
        "constancy",
        kinematics,
        (
            Phase("start", (first_joint,)),
            Phase(
                "hold",
                (first_joint,),
                (
                    constancy("tip_constant", lambda s: frames.position(s, "stick_tip")),
                    constancy("point_constant", lambda s: s.dof("point"), scale=2.0),
                    constancy("a_constant", lambda s: s.param("a")),
                ),
            ),
        ),
        dofs=(ManipulationDof("point", 3, shared=False),),
        parameters=(Parameter("a", 3),),
    )


def constancy_samples(problem: SequenceProblem) -> list[dict[str, np.ndarray]]:
    rng = np.random.default_rng(0)
    return [
        {
            "q_previous": random_configuration(problem, rng),
            "dofs_previous": rng.uniform(-1, 1, problem.ndof),
            "q": random_configuration(problem, rng),
            "dofs": rng.uniform(-1, 1, problem.ndof),
            "parameters": rng.normal(size=problem.nparam),
        }
        for _ in range(SAMPLE_COUNT)
    ]


def test_constancy_is_a_waypoints_scoped_equality() -> None:
    constraint = constancy("grasp_constant", lambda s: s.dof("grasp"), scale=3.0)
    assert constraint.name == "grasp_constant"
    assert constraint.kind is ConstraintKind.EQUALITY
    assert constraint.scope is Scope.WAYPOINTS
    assert constraint.scale == 3.0


def test_constancy_rows_match_pinocchio(
    kinematics: Kinematics, constancy_problem: SequenceProblem
) -> None:
    function = constancy_problem.running_function(2, Scope.WAYPOINTS)
    labels = [label.constraint for label in constancy_problem.row_labels(2, "running_waypoints")]
    assert labels == ["tip_constant"] * 3 + ["point_constant"] * 3 + ["a_constant"] * 3
    model = kinematics.pinocchio_model
    for sample in constancy_samples(constancy_problem):
        tip = pinocchio_poses(model, sample["q"])("stick_tip").translation
        tip_previous = pinocchio_poses(model, sample["q_previous"])("stick_tip").translation
        expected = np.concatenate(
            [tip - tip_previous, sample["dofs"] - sample["dofs_previous"], np.zeros(3)]
        )
        rows = evaluate(function, *(sample[function.name_in(i)] for i in range(5)))
        np.testing.assert_allclose(rows, expected, rtol=0, atol=VALUE_TOLERANCE)


def test_constancy_jacobian_matches_finite_differences(
    constancy_problem: SequenceProblem,
) -> None:
    base = constancy_problem.running_function(2, Scope.WAYPOINTS)
    function = stacked_jacobian(base)
    for index, sample in enumerate(constancy_samples(constancy_problem)):
        x = np.concatenate([sample[base.name_in(i)] for i in range(base.n_in())])
        check_jacobian(function, x, f"constancy, sample {index}")


def test_constancy_of_a_parameter_reads_one_parameter_vector(
    constancy_problem: SequenceProblem,
) -> None:
    """The previous configuration reads the same parameters: their constancy rows are
    identically zero, so the Jacobian w.r.t. the parameters is structurally zero."""
    function = constancy_problem.running_function(2, Scope.WAYPOINTS)
    inputs = [ca.SX.sym(function.name_in(i), function.size1_in(i)) for i in range(5)]
    rows = function(*inputs)
    labels = constancy_problem.row_labels(2, "running_waypoints")
    parameter_rows = [i for i, label in enumerate(labels) if label.constraint == "a_constant"]
    assert ca.jacobian(rows[parameter_rows], inputs[4]).nnz() == 0
    assert ca.jacobian(rows, inputs[4]).nnz() == 0


def test_constancy_rows_are_not_in_the_short_path_or_monitor(
    constancy_problem: SequenceProblem,
) -> None:
    for scope in (Scope.SHORT_PATH, Scope.MONITOR):
        assert constancy_problem.running_function(2, scope).size1_out(0) == 0


LIMITED_JOINTS = [4, 6]
WRIST_LOWER = np.array([-1.0, -0.5])
WRIST_UPPER = np.array([1.0, 0.5])


@pytest.fixture(scope="module")
def joint_limits_problem(kinematics: Kinematics) -> SequenceProblem:
    limits = (
        joint_limits("all_joints", kinematics.lower_limits + 0.1, kinematics.upper_limits - 0.1),
        joint_limits("wrist", WRIST_LOWER, WRIST_UPPER, indices=LIMITED_JOINTS, scale=5.0),
        joint_limits("scalar_bounds", -1.0, 1.0, indices=[2]),
    )
    return SequenceProblem("joint_limits", kinematics, (Phase("only", limits, (limits[1],)),))


def joint_limit_samples(problem: SequenceProblem) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    return [random_configuration(problem, rng) for _ in range(SAMPLE_COUNT)]


def expected_joint_limit_rows(kinematics: Kinematics, q: np.ndarray) -> np.ndarray:
    lower, upper = kinematics.lower_limits + 0.1, kinematics.upper_limits - 0.1
    wrist = q[LIMITED_JOINTS]
    return np.concatenate(
        [lower - q, q - upper, WRIST_LOWER - wrist, wrist - WRIST_UPPER, [-1 - q[2], q[2] - 1]]
    )


def test_joint_limits_is_an_inequality_in_both_sub_problems() -> None:
    constraint = joint_limits("wrist", -1.0, 1.0, indices=[6], scale=2.0)
    assert constraint.kind is ConstraintKind.INEQUALITY
    assert constraint.scope is Scope.BOTH
    assert constraint.scale == 2.0


def test_joint_limits_rows(kinematics: Kinematics, joint_limits_problem: SequenceProblem) -> None:
    waypoint = joint_limits_problem.waypoint_function(1)
    labels = [label.constraint for label in joint_limits_problem.row_labels(1, "waypoint")]
    assert labels == ["all_joints"] * 14 + ["wrist"] * 4 + ["scalar_bounds"] * 2
    running = joint_limits_problem.running_function(1, Scope.SHORT_PATH)
    velocity = np.ones(kinematics.nq)
    for q in joint_limit_samples(joint_limits_problem):
        expected = expected_joint_limit_rows(kinematics, q)
        np.testing.assert_allclose(evaluate(waypoint, q, [], []), expected, atol=VALUE_TOLERANCE)
        np.testing.assert_allclose(
            evaluate(running, q, velocity, [], []), expected[14:18], atol=VALUE_TOLERANCE
        )


def test_joint_limits_jacobian_matches_finite_differences(
    joint_limits_problem: SequenceProblem,
) -> None:
    function = stacked_jacobian(joint_limits_problem.waypoint_function(1))
    for index, q in enumerate(joint_limit_samples(joint_limits_problem)):
        check_jacobian(function, q, f"joint_limits, sample {index}")


def test_joint_limits_with_mismatched_sizes_raise(kinematics: Kinematics) -> None:
    with pytest.raises(InvalidInputError, match="wrist"):
        SequenceProblem(
            "bad_limits",
            kinematics,
            (Phase("only", (joint_limits("wrist", [-1.0, -1.0, -1.0], [1.0, 1.0, 1.0], [4, 6]),)),),
        )


# ----------------------------------------------------------------------------------------
# Example problems: every phase function's Jacobian by finite differences
# ----------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def example_problems() -> dict[str, SequenceProblem]:
    return {"pushing": pushing.build(), "pick_place": pick_place.build()}


SCENARIOS: Mapping[str, ModuleType] = {"pushing": pushing, "pick_place": pick_place}


def random_dofs(problem: SequenceProblem, rng: np.random.Generator) -> np.ndarray:
    """Uniform within finite bounds, in [-1, 1] where a bound is infinite."""
    lower, upper = problem.dof_lower, problem.dof_upper
    finite = np.isfinite(lower) & np.isfinite(upper)
    return np.where(
        finite,
        rng.uniform(np.where(finite, lower, -1), np.where(finite, upper, 1)),
        rng.uniform(-1, 1, problem.ndof),
    )


def near_green_box_kink(problem: SequenceProblem, dofs: np.ndarray, parameters) -> bool:
    """Whether the red box centre at the placement lies near a kink of the point-box
    distance to the green box (a switch between face, edge and corner regions) or inside
    it (where the nearest face switches on the medial planes)."""
    scene = pushing.PushingScene()
    green = problem.split_parameters(parameters)["green_box"]
    centre = np.array([dofs[0], dofs[1], scene.red_half])
    local = yaw_matrix(green[3]).T @ (centre - green[:3])
    offsets = np.abs(local) - scene.green_half
    return bool(np.min(np.abs(offsets)) < KINK_MARGIN or np.max(offsets) < KINK_MARGIN)


def pushing_dofs(problem, parameters, rng) -> np.ndarray:
    """A placement within a few centimetres (and radians/20) of the scene's guess."""
    guess = problem.guess_dofs(parameters)
    spread = np.array([0.03, 0.03, 0.05])
    for _ in range(100):
        dofs = np.clip(guess + rng.uniform(-spread, spread), problem.dof_lower, problem.dof_upper)
        if not near_green_box_kink(problem, dofs, parameters):
            return dofs
    raise AssertionError("no smooth placement found; loosen the sampler")


def phase_inputs(name: str, problem: SequenceProblem) -> list[dict[str, np.ndarray]]:
    """Random values of every phase-function input, seeded."""
    rng = np.random.default_rng(0)
    samples = []
    for _ in range(SAMPLE_COUNT):
        parameters = problem.parameter_vector(SCENARIOS[name].sample_parameters(rng))
        if name == "pushing":
            dofs, dofs_previous = (pushing_dofs(problem, parameters, rng) for _ in range(2))
        else:
            dofs, dofs_previous = random_dofs(problem, rng), random_dofs(problem, rng)
        samples.append(
            {
                "q_previous": random_configuration(problem, rng),
                "dofs_previous": dofs_previous,
                "q": random_configuration(problem, rng),
                "velocity": rng.normal(size=problem.nq),
                "dofs": dofs,
                "parameters": parameters,
            }
        )
    return samples


def phase_function(problem: SequenceProblem, k: int, role: str) -> ca.Function:
    if role == "waypoint":
        return problem.waypoint_function(k)
    return problem.running_function(k, Scope(role.removeprefix("running_")))


@pytest.mark.parametrize("role", PHASE_ROLES)
@pytest.mark.parametrize("k", [1, 2, 3, 4])
@pytest.mark.parametrize("name", list(SCENARIOS))
def test_phase_function_jacobian_matches_finite_differences(
    name: str, k: int, role: str, example_problems: dict[str, SequenceProblem]
) -> None:
    problem = example_problems[name]
    base = phase_function(problem, k, role)
    assert base.size1_out(0) == len(problem.row_labels(k, role))
    function = stacked_jacobian(base)
    for index, sample in enumerate(phase_inputs(name, problem)):
        x = np.concatenate([sample[base.name_in(i)] for i in range(base.n_in())])
        check_jacobian(function, x, f"{base.name()}, sample {index}")


def test_pushing_samples_exercise_the_green_box_distance(
    example_problems: dict[str, SequenceProblem],
) -> None:
    """The placement samples lie outside the green box near contact (distance close to
    red_half), so the point-box rows are checked where the solver uses them."""
    problem = example_problems["pushing"]
    function = problem.waypoint_function(4)
    labels = problem.row_labels(4, "waypoint")
    row = [label.constraint for label in labels].index("red_box_touches_green_box")
    for sample in phase_inputs("pushing", problem):
        rows = evaluate(function, sample["q"], sample["dofs"], sample["parameters"])
        assert abs(rows[row]) < 0.06
