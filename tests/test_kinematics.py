"""Tests of secmpc_casadi.kinematics (and the example-robot-data helpers of robots.py).

The CasADi transcription is checked against Pinocchio's own numerics (frame placements
and LOCAL_WORLD_ALIGNED frame Jacobians) and against central finite differences.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from secmpc_casadi.exceptions import (
    InvalidFrameError,
    InvalidInputError,
    SecMPCError,
    UnsupportedJointError,
)
from secmpc_casadi.kinematics import (
    FUNCTION_OPTIONS,
    SUPPORTED_JOINT_TYPES,
    Kinematics,
    RootJoint,
    _motion_subspace_at_neutral,
)
from secmpc_casadi.robots import (
    available_robots,
    example_robot_data_dir,
    example_robot_package_dirs,
    example_robot_urdf,
    resolve_package_uri,
)

SAMPLE_COUNT = 20
TOLERANCE = 1e-10
FINITE_DIFFERENCE_STEP = 1e-6
FINITE_DIFFERENCE_TOLERANCE = 1e-7


def random_configurations(model: pin.Model, seed: int, count: int = SAMPLE_COUNT) -> list:
    """Valid configurations (unit quaternions, cos² + sin² = 1) from a seeded generator."""
    rng = np.random.default_rng(seed)
    neutral = pin.neutral(model)
    return [pin.integrate(model, neutral, rng.uniform(-2.0, 2.0, model.nv)) for _ in range(count)]


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    return pin.exp3(rng.uniform(-np.pi, np.pi, 3))


def random_placement(rng: np.random.Generator) -> pin.SE3:
    return pin.SE3(random_rotation(rng), rng.uniform(-0.5, 0.5, 3))


def unit_vector(rng: np.random.Generator) -> np.ndarray:
    vector = rng.normal(size=3)
    return vector / np.linalg.norm(vector)


# The Python binding of JointModelRevoluteUnboundedUnaligned has no axis argument, so
# that joint comes from a URDF continuous joint with an unaligned axis.
CONTINUOUS_UNALIGNED_AXIS = np.array([0.0, 0.6, 0.8])
CONTINUOUS_UNALIGNED_URDF = """<robot name="continuous_unaligned">
  <link name="base_link"/>
  <link name="arm"/>
  <joint name="continuous_unaligned" type="continuous">
    <parent link="base_link"/>
    <child link="arm"/>
    <origin xyz="0.1 0.2 0.3" rpy="0.4 -0.5 0.6"/>
    <axis xyz="0 0.6 0.8"/>
  </joint>
</robot>"""


def build_all_joints_model() -> pin.Model:
    """A tree with every supported joint type, random placements and extra frames."""
    rng = np.random.default_rng(7)
    model = pin.buildModelFromXML(CONTINUOUS_UNALIGNED_URDF, pin.JointModelFreeFlyer())

    def add(parent: int, joint_model, name: str) -> int:
        joint_id = model.addJoint(parent, joint_model, random_placement(rng), name)
        model.addJointFrame(joint_id, -1)
        model.addFrame(
            pin.Frame(f"{name}_tip", joint_id, 0, random_placement(rng), pin.FrameType.OP_FRAME),
            False,
        )
        return joint_id

    base = model.getJointId("root_joint")
    # branch 1: unaligned, continuous and spherical joints
    joint = add(
        model.getJointId("continuous_unaligned"),
        pin.JointModelRevoluteUnaligned(unit_vector(rng)),
        "revolute_unaligned",
    )
    joint = add(joint, pin.JointModelRUBY(), "continuous_y")
    joint = add(joint, pin.JointModelPrismaticUnaligned(unit_vector(rng)), "prismatic_unaligned")
    joint = add(joint, pin.JointModelPZ(), "prismatic_z")
    joint = add(joint, pin.JointModelSpherical(), "spherical")
    add(joint, pin.JointModelRUBX(), "continuous_x")
    # branch 2: aligned joints and the other multi-DoF ones
    joint = add(base, pin.JointModelRX(), "revolute_x")
    joint = add(joint, pin.JointModelRY(), "revolute_y")
    middle = joint = add(joint, pin.JointModelPX(), "prismatic_x")
    joint = add(joint, pin.JointModelTranslation(), "translation")
    joint = add(joint, pin.JointModelPlanar(), "planar")
    joint = add(joint, pin.JointModelRUBZ(), "continuous_z")
    joint = add(joint, pin.JointModelRZ(), "revolute_z")
    add(joint, pin.JointModelPY(), "prismatic_y")
    # branch 3, off the middle of branch 2
    add(middle, pin.JointModelRevoluteUnaligned(unit_vector(rng)), "side_branch")
    return model


@pytest.fixture(scope="module")
def panda() -> Kinematics:
    kinematics = Kinematics.from_urdf(example_robot_urdf("panda"))
    return kinematics.add_frame("stick_tip", "panda_hand", [0.0, 0.0, 0.5])


@pytest.fixture(scope="module")
def ur5() -> Kinematics:
    return Kinematics.from_urdf(example_robot_urdf("ur5"))


@pytest.fixture(scope="module")
def solo12() -> Kinematics:
    return Kinematics.from_urdf(example_robot_urdf("solo12"), root_joint=RootJoint.FREE_FLYER)


@pytest.fixture(scope="module")
def double_pendulum_continuous() -> Kinematics:
    return Kinematics.from_urdf(example_robot_urdf("double_pendulum_continuous"))


@pytest.fixture(scope="module")
def all_joints() -> Kinematics:
    kinematics = Kinematics.from_pinocchio(build_all_joints_model())
    rotation = pin.exp3(np.array([0.3, -0.2, 0.1]))
    return kinematics.add_frame("offset_tool", "planar_tip", [0.1, -0.2, 0.3], rotation)


ROBOT_FIXTURES = ["panda", "ur5", "solo12", "double_pendulum_continuous", "all_joints"]


def assert_matches_pinocchio(kinematics: Kinematics, seed: int) -> None:
    model = kinematics.pinocchio_model
    data = model.createData()
    for q in random_configurations(model, seed):
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        for frame_name in kinematics.frame_names:
            frame_id = model.getFrameId(frame_name)
            position, rotation = kinematics.frame_pose(frame_name, q)
            expected = data.oMf[frame_id]
            np.testing.assert_allclose(position, expected.translation, rtol=0, atol=TOLERANCE)
            np.testing.assert_allclose(rotation, expected.rotation, rtol=0, atol=TOLERANCE)
            np.testing.assert_allclose(
                kinematics.frame_position(frame_name, q), position, rtol=0, atol=0
            )
            expected_jacobian = pin.computeFrameJacobian(
                model, data, q, frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            )
            np.testing.assert_allclose(
                kinematics.frame_jacobian(frame_name, q), expected_jacobian, rtol=0, atol=TOLERANCE
            )


@pytest.mark.parametrize("robot", ROBOT_FIXTURES)
def test_matches_pinocchio(robot: str, request: pytest.FixtureRequest) -> None:
    assert_matches_pinocchio(request.getfixturevalue(robot), seed=ROBOT_FIXTURES.index(robot))


@pytest.mark.parametrize("root_joint", [*RootJoint, "free_flyer", None])
def test_root_joints_match_pinocchio(root_joint: RootJoint | str | None) -> None:
    kinematics = Kinematics.from_urdf(example_robot_urdf("ur5"), root_joint=root_joint)
    extra = {None: 0, "free_flyer": 7, "planar": 4, "translation": 3, "spherical": 4}
    assert kinematics.nq == 6 + extra[None if root_joint is None else str(root_joint)]
    if root_joint is not None:
        assert kinematics.joint_names[0] == "root_joint"
    assert_matches_pinocchio(kinematics, seed=11)


def test_all_joints_model_covers_supported_types(all_joints: Kinematics) -> None:
    joint_types = {joint.shortname() for joint in all_joints.pinocchio_model.joints[1:]}
    assert joint_types == set(SUPPORTED_JOINT_TYPES)


def test_real_robots_cover_unaligned_and_continuous(
    panda: Kinematics, double_pendulum_continuous: Kinematics
) -> None:
    panda_types = {joint.shortname() for joint in panda.pinocchio_model.joints[1:]}
    assert "JointModelPrismaticUnaligned" in panda_types  # finger joint 2, axis (0, -1, 0)
    pendulum_types = {
        joint.shortname() for joint in double_pendulum_continuous.pinocchio_model.joints[1:]
    }
    assert "JointModelRUBX" in pendulum_types
    assert double_pendulum_continuous.nq == 2 * double_pendulum_continuous.nv


def test_motion_subspace_from_joint_jacobian_gives_unaligned_axes(all_joints: Kinematics) -> None:
    model = all_joints.pinocchio_model
    unaligned = [j for j in range(1, model.njoints) if "Unaligned" in model.joints[j].shortname()]
    assert len(unaligned) == 4
    for joint_id in unaligned:
        joint = model.joints[joint_id]
        subspace = _motion_subspace_at_neutral(model, joint_id)[:, 0]
        axis = subspace[:3] if "Prismatic" in joint.shortname() else subspace[3:]
        if joint.shortname() == "JointModelRevoluteUnboundedUnaligned":
            expected_axis = CONTINUOUS_UNALIGNED_AXIS  # the binding does not expose .axis
        else:
            expected_axis = joint.extract().axis
        np.testing.assert_allclose(axis, expected_axis, atol=1e-14)
        np.testing.assert_allclose(np.linalg.norm(subspace), 1.0, atol=1e-14)


def central_difference(function, x: np.ndarray, step: float) -> np.ndarray:
    columns = []
    for k in range(x.size):
        offset = np.zeros(x.size)
        offset[k] = step
        columns.append((function(x + offset) - function(x - offset)) / (2 * step))
    return np.stack(columns, axis=-1)


@pytest.mark.parametrize(
    ("robot", "frame_name"),
    [
        ("panda", "stick_tip"),
        ("ur5", "tool0"),
        ("solo12", "FL_FOOT"),
        ("double_pendulum_continuous", "link2"),
        ("all_joints", "offset_tool"),
        ("all_joints", "continuous_x_tip"),
    ],
)
def test_position_jacobian_matches_finite_differences(
    robot: str, frame_name: str, request: pytest.FixtureRequest
) -> None:
    kinematics: Kinematics = request.getfixturevalue(robot)
    q = ca.SX.sym("q", kinematics.nq)
    position = kinematics.frame_position_function(frame_name)(q)
    jacobian = ca.Function("jacobian", [q], [ca.jacobian(position, q)])
    position_numeric = kinematics.frame_position_function(frame_name)

    def evaluate(x: np.ndarray) -> np.ndarray:
        return np.array(position_numeric(x)).reshape(3)

    for x in random_configurations(kinematics.pinocchio_model, seed=3, count=5):
        np.testing.assert_allclose(
            np.array(jacobian(x)),
            central_difference(evaluate, x, FINITE_DIFFERENCE_STEP),
            rtol=0,
            atol=FINITE_DIFFERENCE_TOLERANCE,
        )


@pytest.mark.parametrize(
    ("robot", "frame_name"),
    [("panda", "stick_tip"), ("solo12", "HR_FOOT"), ("all_joints", "offset_tool")],
)
def test_velocity_jacobian_matches_finite_differences_on_manifold(
    robot: str, frame_name: str, request: pytest.FixtureRequest
) -> None:
    """[p(q ⊕ εe_k) - p(q ⊖ εe_k)] / 2ε and log(R₊R₋ᵀ) / 2ε give column k of J."""
    kinematics: Kinematics = request.getfixturevalue(robot)
    model = kinematics.pinocchio_model
    step = FINITE_DIFFERENCE_STEP
    for q in random_configurations(model, seed=5, count=5):
        jacobian = kinematics.frame_jacobian(frame_name, q)
        for k in range(kinematics.nv):
            offset = np.zeros(kinematics.nv)
            offset[k] = step
            position_plus, rotation_plus = kinematics.frame_pose(
                frame_name, pin.integrate(model, q, offset)
            )
            position_minus, rotation_minus = kinematics.frame_pose(
                frame_name, pin.integrate(model, q, -offset)
            )
            column = np.concatenate(
                [
                    (position_plus - position_minus) / (2 * step),
                    pin.log3(rotation_plus @ rotation_minus.T) / (2 * step),
                ]
            )
            np.testing.assert_allclose(
                jacobian[:, k], column, rtol=0, atol=FINITE_DIFFERENCE_TOLERANCE
            )


def test_jacobian_of_revolute_robot_is_position_derivative(panda: Kinematics) -> None:
    q = ca.SX.sym("q", panda.nq)
    position = panda.frame_position_function("stick_tip")(q)
    jacobian = panda.frame_jacobian_function("stick_tip")(q)
    difference = ca.Function("difference", [q], [ca.jacobian(position, q) - jacobian[:3, :]])
    for x in random_configurations(panda.pinocchio_model, seed=9, count=5):
        np.testing.assert_allclose(np.array(difference(x)), 0.0, atol=1e-14)


def test_jacobian_has_structural_zeros_off_the_support(panda: Kinematics) -> None:
    jacobian = panda.frame_jacobian_function("panda_hand").sparsity_out(0)
    pattern = np.array(ca.DM(jacobian, 1))
    assert not pattern[:, 7:].any()  # finger joints do not move the hand
    # joint 1 turns about the world z axis: no vertical velocity, angular velocity along z
    np.testing.assert_array_equal(pattern[:, 0], [1, 1, 0, 0, 0, 1])


def test_functions_are_named_cached_and_share_options(panda: Kinematics) -> None:
    pose = panda.frame_pose_function("panda_hand")
    assert pose is panda.frame_pose_function("panda_hand")
    assert pose.name() == "panda_hand_pose"
    assert pose.name_in() == ["q"]
    assert pose.name_out() == ["position", "rotation"]
    assert pose.size_out(0) == (3, 1)
    assert pose.size_out(1) == (3, 3)
    position = panda.frame_position_function("panda_hand")
    assert position.name_out() == ["position"]
    jacobian = panda.frame_jacobian_function("panda_hand")
    assert jacobian.name_out() == ["jacobian"]
    assert jacobian.size_out(0) == (6, panda.nv)
    assert dict(FUNCTION_OPTIONS) == {"cse": True}
    # the expression of q is symbolic in MX too (e.g. inside an Opti problem)
    q = ca.MX.sym("q", panda.nq)
    assert pose(q=q)["rotation"].shape == (3, 3)


def test_function_names_are_valid_for_any_frame_name(ur5: Kinematics) -> None:
    kinematics = Kinematics.from_pinocchio(ur5.pinocchio_model)
    kinematics.add_frame("tool-tip 1", "tool0", [0.0, 0.0, 0.1])
    kinematics.add_frame("tool_tip__1", "tool0", [0.0, 0.0, 0.2])
    kinematics.add_frame("1st tip", "tool0", [0.0, 0.0, 0.3])
    names = {
        kinematics.frame_pose_function(name).name()
        for name in ("tool-tip 1", "tool_tip__1", "1st tip")
    }
    assert len(names) == 3
    assert "frame_1st_tip_pose" in names
    position = kinematics.frame_position("tool_tip__1", kinematics.neutral())
    tool_position = kinematics.frame_position("tool0", kinematics.neutral())
    assert np.linalg.norm(position - tool_position) == pytest.approx(0.2, abs=1e-12)


def test_add_frame_pose_is_parent_pose_times_offset(all_joints: Kinematics) -> None:
    rotation_offset = pin.exp3(np.array([0.3, -0.2, 0.1]))
    for q in random_configurations(all_joints.pinocchio_model, seed=13, count=5):
        parent_position, parent_rotation = all_joints.frame_pose("planar_tip", q)
        position, rotation = all_joints.frame_pose("offset_tool", q)
        expected = parent_position + parent_rotation @ np.array([0.1, -0.2, 0.3])
        np.testing.assert_allclose(position, expected, atol=TOLERANCE)
        np.testing.assert_allclose(rotation, parent_rotation @ rotation_offset, atol=TOLERANCE)


def test_add_frame_returns_self_and_does_not_touch_source_model(ur5: Kinematics) -> None:
    source = ur5.pinocchio_model
    frame_count = source.nframes
    kinematics = Kinematics.from_pinocchio(source)
    assert kinematics.add_frame("probe", "tool0", [0.0, 0.0, 0.0]) is kinematics
    assert "probe" in kinematics.frame_names
    assert "probe" not in ur5.frame_names
    assert source.nframes == frame_count


def test_model_attributes(panda: Kinematics, solo12: Kinematics) -> None:
    assert (panda.nq, panda.nv) == (9, 9)
    assert panda.joint_names[0] == "panda_joint1"
    assert len(panda.joint_names) == 9
    assert panda.frame_names[0] == "universe"
    assert "panda_hand" in panda.frame_names
    np.testing.assert_array_equal(panda.lower_limits, panda.pinocchio_model.lowerPositionLimit)
    np.testing.assert_array_equal(panda.upper_limits, panda.pinocchio_model.upperPositionLimit)
    np.testing.assert_array_equal(panda.neutral(), pin.neutral(panda.pinocchio_model))
    assert (solo12.nq, solo12.nv) == (19, 18)
    assert np.all(np.isneginf(solo12.lower_limits[:7]))
    assert np.all(np.isposinf(solo12.upper_limits[:7]))
    assert np.all(np.isfinite(solo12.lower_limits[7:]))
    np.testing.assert_array_equal(solo12.neutral()[3:7], [0.0, 0.0, 0.0, 1.0])


# --- validation rules -------------------------------------------------------------------


@pytest.mark.parametrize(
    "method", ["frame_pose_function", "frame_position_function", "frame_jacobian_function"]
)
def test_unknown_frame_lists_valid_names(panda: Kinematics, method: str) -> None:
    with pytest.raises(InvalidFrameError) as error:
        getattr(panda, method)("panda_hnd")
    message = str(error.value)
    assert "'panda_hnd'" in message
    assert "Did you mean 'panda_hand'" in message
    assert all(name in message for name in panda.frame_names)
    assert isinstance(error.value, KeyError)
    assert isinstance(error.value, SecMPCError)


def test_unknown_frame_in_numeric_evaluation(panda: Kinematics) -> None:
    with pytest.raises(InvalidFrameError, match="Valid frames: universe"):
        panda.frame_pose("no_such_frame", panda.neutral())


@pytest.mark.parametrize(
    "q",
    [np.zeros(8), np.zeros(10), np.zeros((9, 2)), np.zeros((1, 9)), 0.0, "abc"],
    ids=["short", "long", "matrix", "row", "scalar", "string"],
)
def test_wrong_configuration_shape(panda: Kinematics, q) -> None:
    with pytest.raises(InvalidInputError, match=r"q must "):
        panda.frame_pose("panda_hand", q)


def test_wrong_configuration_shape_names_expected_size(panda: Kinematics) -> None:
    with pytest.raises(InvalidInputError, match=r"shape \(9,\).*got shape \(8,\)"):
        panda.frame_jacobian("panda_hand", np.zeros(8))


def test_column_configuration_is_accepted(panda: Kinematics) -> None:
    q = random_configurations(panda.pinocchio_model, seed=1, count=1)[0]
    np.testing.assert_array_equal(
        panda.frame_position("panda_hand", q[:, None]), panda.frame_position("panda_hand", q)
    )


@pytest.mark.parametrize("bad_value", [np.nan, np.inf, -np.inf])
def test_non_finite_configuration(panda: Kinematics, bad_value: float) -> None:
    q = panda.neutral()
    q[3] = bad_value
    with pytest.raises(InvalidInputError, match="finite"):
        panda.frame_position("panda_hand", q)


def test_add_frame_unknown_parent(ur5: Kinematics) -> None:
    kinematics = Kinematics.from_pinocchio(ur5.pinocchio_model)
    with pytest.raises(InvalidFrameError, match="Did you mean 'tool0'.*Valid frames"):
        kinematics.add_frame("tip", "tool", [0.0, 0.0, 0.1])


def test_add_frame_duplicate_name(ur5: Kinematics) -> None:
    kinematics = Kinematics.from_pinocchio(ur5.pinocchio_model)
    with pytest.raises(InvalidInputError, match="'tool0' exists already"):
        kinematics.add_frame("tool0", "wrist_3_link", [0.0, 0.0, 0.1])


@pytest.mark.parametrize(
    ("translation", "rotation", "pattern"),
    [
        ([0.0, 0.1], None, "translation must have shape"),
        ([0.0, np.nan, 0.1], None, "translation must be finite"),
        ([0.0, 0.0, 0.1], np.eye(2), "rotation must have shape"),
        ([0.0, 0.0, 0.1], 2 * np.eye(3), "rotation matrix"),
        ([0.0, 0.0, 0.1], np.diag([1.0, 1.0, -1.0]), "rotation matrix"),
    ],
)
def test_add_frame_bad_offset(ur5: Kinematics, translation, rotation, pattern: str) -> None:
    kinematics = Kinematics.from_pinocchio(ur5.pinocchio_model)
    with pytest.raises(InvalidInputError, match=pattern):
        kinematics.add_frame("tip", "tool0", translation, rotation)


def test_add_frame_empty_name(ur5: Kinematics) -> None:
    with pytest.raises(InvalidInputError, match="non-empty"):
        Kinematics.from_pinocchio(ur5.pinocchio_model).add_frame("", "tool0", [0.0, 0.0, 0.0])


def test_unsupported_joint_names_joint_and_type() -> None:
    model = pin.Model()
    model.addJoint(0, pin.JointModelSphericalZYX(), pin.SE3.Identity(), "gimbal")
    with pytest.raises(UnsupportedJointError, match="'gimbal'.*JointModelSphericalZYX"):
        Kinematics.from_pinocchio(model)


def test_from_urdf_missing_file(tmp_path) -> None:
    with pytest.raises(InvalidInputError, match="URDF file not found"):
        Kinematics.from_urdf(tmp_path / "missing.urdf")


def test_from_urdf_unknown_root_joint() -> None:
    with pytest.raises(InvalidInputError, match="'floating'.*'free_flyer'"):
        Kinematics.from_urdf(example_robot_urdf("ur5"), root_joint="floating")


# --- robots.py ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("robot", "relative_path"),
    [
        ("panda", "panda_description/urdf/panda.urdf"),
        ("ur5", "ur_description/urdf/ur5_robot.urdf"),
        ("solo12", "solo_description/robots/solo12.urdf"),
        ("talos", "talos_data/robots/talos_reduced.urdf"),
        ("anymal_c", "anymal_c_simple_description/urdf/anymal.urdf"),
        ("TwoDofs", "asr_twodof_description/urdf/TwoDofs.urdf"),
    ],
)
def test_example_robot_urdf(robot: str, relative_path: str) -> None:
    path = example_robot_urdf(robot)
    assert path == example_robot_data_dir() / "robots" / relative_path
    assert path.is_file()


def test_every_available_robot_exists() -> None:
    robots = available_robots()
    assert len(robots) > 40
    assert all(example_robot_urdf(robot).is_file() for robot in robots)


def test_unknown_robot_lists_available_ones() -> None:
    with pytest.raises(InvalidInputError, match="Did you mean 'panda'.*Available robots: .*ur5"):
        example_robot_urdf("pandaa")


def test_package_uris_resolve_to_mesh_files() -> None:
    urdf_text = example_robot_urdf("panda").read_text()
    uris = {
        part.split('"')[0] for part in urdf_text.split('filename="')[1:] if part.startswith("pa")
    }
    assert uris
    for uri in uris:
        assert resolve_package_uri(uri).is_file(), uri
    talos_uri = "package:///example-robot-data/robots/talos_data/meshes/arm/arm_1.stl"
    assert resolve_package_uri(talos_uri).is_file()
    b1_uri = "package://b1_description/meshes/trunk.dae"
    assert resolve_package_uri(b1_uri).parent.is_dir()


def test_package_dirs_contain_example_robot_data() -> None:
    share_dir, robots_dir = example_robot_package_dirs()
    assert (share_dir / "example-robot-data" / "robots").is_dir()
    assert (robots_dir / "panda_description").is_dir()


@pytest.mark.parametrize("uri", ["file:///tmp/a.stl", "package://no_such_package/a.stl"])
def test_bad_package_uri(uri: str) -> None:
    with pytest.raises(InvalidInputError):
        resolve_package_uri(uri)
