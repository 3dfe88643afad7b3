"""Tests of secmpc_casadi.collision.model.

The sphere cover fitted to URDF primitives and every Panda link, the symbolic sphere
centres against Pinocchio's numeric frame placements, the distance functions against
numpy recomputations and finite differences, and the validation rules.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from secmpc_casadi.collision.fitting import LinkFit, max_uncovered_distance
from secmpc_casadi.collision.meshes import read_stl
from secmpc_casadi.collision.model import CollisionModel, Sphere
from secmpc_casadi.exceptions import InvalidFrameError, InvalidInputError
from secmpc_casadi.kinematics import Kinematics
from secmpc_casadi.robots import example_robot_urdf, resolve_package_uri
from tests.collision_helpers import (
    COVER_TOLERANCE,
    PANDA_MESH_URI,
    TRIANGLES,
    random_rotation,
    surface_samples,
    write_binary_stl,
)

KINEMATICS_TOLERANCE = 1e-10
FINITE_DIFFERENCE_STEP = 1e-6
PANDA_LINKS = (
    *(f"panda_link{i}" for i in range(8)),
    "panda_hand",
    "panda_leftfinger",
    "panda_rightfinger",
)
PANDA_MESHES = {
    **{f"panda_link{i}": f"link{i}.stl" for i in range(8)},
    "panda_hand": "hand.stl",
}


# ----------------------------------------------------------------------------------------
# Helpers
# ----------------------------------------------------------------------------------------


def frame_spheres(model: CollisionModel, frame: str) -> tuple[np.ndarray, np.ndarray]:
    spheres = [s for s in model.spheres if s.frame == frame]
    return np.array([s.center for s in spheres]), np.array([s.radius for s in spheres])


def reference_point_box(point, center, rotation, half_extents) -> float:
    local = rotation.T @ (point - center)
    offsets = np.abs(local) - half_extents
    return float(np.linalg.norm(np.maximum(offsets, 0)) + min(offsets.max(), 0.0))


def reference_point_segment(point, a, b) -> float:
    t = np.clip((point - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
    return float(np.linalg.norm(point - a - t * (b - a)))


def pinocchio_centers(kinematics: Kinematics, model: CollisionModel, q: np.ndarray) -> np.ndarray:
    pinocchio_model = kinematics.pinocchio_model
    data = pinocchio_model.createData()
    pin.forwardKinematics(pinocchio_model, data, q)
    pin.updateFramePlacements(pinocchio_model, data)
    return np.column_stack(
        [
            data.oMf[pinocchio_model.getFrameId(sphere.frame)].act(sphere.center)
            for sphere in model.spheres
        ]
    )


@pytest.fixture(scope="module")
def panda_urdf() -> Path:
    return example_robot_urdf("panda")


@pytest.fixture(scope="module")
def panda_kinematics(panda_urdf: Path) -> Kinematics:
    return Kinematics.from_urdf(panda_urdf)


@pytest.fixture(scope="module")
def panda_model(panda_urdf: Path, panda_kinematics: Kinematics) -> CollisionModel:
    return CollisionModel.from_urdf(panda_urdf, panda_kinematics)


@pytest.fixture(scope="module")
def panda_configurations(panda_kinematics: Kinematics) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    lower, upper = panda_kinematics.lower_limits, panda_kinematics.upper_limits
    return [rng.uniform(lower, upper) for _ in range(5)]


# ----------------------------------------------------------------------------------------
# CollisionModel.from_urdf on primitives and a local mesh
# ----------------------------------------------------------------------------------------

SHAPES_URDF = """<?xml version="1.0"?>
<robot name="shapes">
  <link name="base">
    <collision>
      <origin xyz="0.1 0 0" rpy="0 0.3 0"/>
      <geometry><box size="0.2 0.1 0.05"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0.2 0" rpy="0.5 0 0.2"/>
      <geometry><cylinder radius="0.05" length="0.3"/></geometry>
    </collision>
  </link>
  <link name="arm">
    <collision>
      <origin xyz="0 0 0.1" rpy="0.1 0.2 0.3"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.3"/>
      <geometry><mesh filename="meshes/tiny.stl" scale="2 2 2"/></geometry>
    </collision>
    <collision>
      <geometry><mesh filename="meshes/visual.dae"/></geometry>
    </collision>
  </link>
  <link name="ghost">
    <collision><geometry><mesh filename="meshes/missing.stl"/></geometry></collision>
  </link>
  <link name="bare"/>
  <joint name="joint" type="revolute">
    <parent link="base"/><child link="arm"/><origin xyz="0 0 0.5"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <joint name="ghost_joint" type="fixed"><parent link="arm"/><child link="ghost"/></joint>
  <joint name="bare_joint" type="fixed"><parent link="arm"/><child link="bare"/></joint>
</robot>
"""


@pytest.fixture
def shapes_urdf(tmp_path: Path) -> Path:
    (tmp_path / "meshes").mkdir()
    write_binary_stl(tmp_path / "meshes" / "tiny.stl", TRIANGLES * 0.05, b"tiny")
    (tmp_path / "meshes" / "visual.dae").write_text("<COLLADA/>")
    path = tmp_path / "shapes.urdf"
    path.write_text(SHAPES_URDF)
    return path


def transform(points: np.ndarray, xyz, rpy) -> np.ndarray:
    return points @ pin.rpy.rpyToMatrix(*rpy).T + np.asarray(xyz)


def test_from_urdf_covers_primitives_and_scaled_meshes(shapes_urdf: Path) -> None:
    rng = np.random.default_rng(0)
    kinematics = Kinematics.from_urdf(shapes_urdf)
    with pytest.warns(UserWarning) as records:
        model = CollisionModel.from_urdf(shapes_urdf, kinematics, spheres_per_link=4)
    messages = "\n".join(str(record.message) for record in records)
    assert "visual.dae" in messages and "is not an STL file" in messages
    assert "missing.stl" in messages and "does not exist" in messages
    assert "'ghost' has no usable collision geometry" in messages
    assert all(record.filename == __file__ for record in records)  # points at the caller
    assert set(model.fit_report) == {"base", "arm"}

    # Points on the true primitives (not their polyhedra), placed with Pinocchio's rpy.
    box = rng.uniform(-1, 1, (2000, 3))
    box[np.arange(2000), rng.integers(0, 3, 2000)] = rng.choice([-1, 1], 2000)
    box *= [0.1, 0.05, 0.025]
    angle, height = rng.uniform(0, 2 * np.pi, 2000), rng.uniform(-0.15, 0.15, 2000)
    cylinder = np.column_stack([0.05 * np.cos(angle), 0.05 * np.sin(angle), height])
    caps = np.sqrt(rng.uniform(0, 1, 500))[:, None] * 0.05
    caps = np.column_stack([caps * np.cos(angle[:500, None]), caps * np.sin(angle[:500, None])])
    caps = np.column_stack([caps, rng.choice([-0.15, 0.15], 500)])
    base_points = np.concatenate(
        [
            transform(box, [0.1, 0, 0], [0, 0.3, 0]),
            transform(np.concatenate([cylinder, caps]), [0, 0.2, 0], [0.5, 0, 0.2]),
        ]
    )
    sphere = rng.normal(size=(2000, 3))
    sphere = 0.07 * sphere / np.linalg.norm(sphere, axis=1, keepdims=True)
    arm_points = np.concatenate(
        [
            transform(sphere, [0, 0, 0.1], [0.1, 0.2, 0.3]),
            TRIANGLES.reshape(-1, 3) * 0.05 * 2 + [0, 0, 0.3],
            surface_samples(TRIANGLES * 0.05 * 2 + [0, 0, 0.3], 300, rng),
        ]
    )
    for link, points in (("base", base_points), ("arm", arm_points)):
        centers, radii = frame_spheres(model, link)
        assert 1 <= len(radii) <= 4
        assert max_uncovered_distance(points, centers, radii) <= COVER_TOLERANCE
        assert model.fit_report[link].max_uncovered_distance <= COVER_TOLERANCE


def test_from_urdf_frames_must_exist_in_the_kinematics(shapes_urdf: Path) -> None:
    panda_kinematics = Kinematics.from_urdf(example_robot_urdf("panda"))
    with pytest.raises(InvalidFrameError, match=r"Unknown frame 'base'.*Valid frames: universe"):
        CollisionModel.from_urdf(shapes_urdf, panda_kinematics, links=["base"])


# ----------------------------------------------------------------------------------------
# Panda
# ----------------------------------------------------------------------------------------


def test_panda_fits_every_link_with_a_conservative_cover(panda_model: CollisionModel) -> None:
    rng = np.random.default_rng(0)
    assert tuple(panda_model.fit_report) == PANDA_LINKS
    assert panda_model.num_spheres == sum(r.num_spheres for r in panda_model.fit_report.values())
    for link, report in panda_model.fit_report.items():
        assert isinstance(report, LinkFit)
        assert 1 <= report.num_spheres <= 3
        assert report.num_vertices > 0
        assert report.max_uncovered_distance <= COVER_TOLERANCE
        centers, radii = frame_spheres(panda_model, link)
        assert np.all(radii > 0)
        assert max_uncovered_distance(report.vertices, centers, radii) <= COVER_TOLERANCE
        corners = report.vertices[report.triangles]
        samples = surface_samples(corners, 3, rng)
        assert max_uncovered_distance(samples, centers, radii) <= COVER_TOLERANCE
        if link in PANDA_MESHES:  # the original mesh, read independently of the fit
            mesh = read_stl(resolve_package_uri(PANDA_MESH_URI + PANDA_MESHES[link]))
            assert max_uncovered_distance(mesh.reshape(-1, 3), centers, radii) <= COVER_TOLERANCE
            assert max_uncovered_distance(surface_samples(mesh, 50, rng), centers, radii) <= (
                COVER_TOLERANCE
            )


def test_panda_centers_match_pinocchio(
    panda_kinematics: Kinematics,
    panda_model: CollisionModel,
    panda_configurations: list[np.ndarray],
) -> None:
    centers_function = panda_model.centers_function()
    assert centers_function.name() == "collision_sphere_centers"
    assert centers_function.name_in() == ["q"] and centers_function.name_out() == ["centers"]
    for q in panda_configurations:
        centers = np.array(centers_function(q), dtype=float)
        assert centers.shape == (3, panda_model.num_spheres)
        np.testing.assert_allclose(
            centers,
            pinocchio_centers(panda_kinematics, panda_model, q),
            atol=KINEMATICS_TOLERANCE,
        )


def test_centers_function_calls_each_frame_pose_once(
    panda_kinematics: Kinematics, panda_model: CollisionModel, monkeypatch
) -> None:
    requested = []
    original = panda_kinematics.frame_pose_function

    def counting(frame: str) -> ca.Function:
        requested.append(frame)
        return original(frame)

    monkeypatch.setattr(panda_kinematics, "frame_pose_function", counting)
    panda_model.centers_function()
    assert sorted(requested) == sorted(PANDA_LINKS)


def test_panda_box_distances_match_numpy(
    panda_kinematics: Kinematics,
    panda_model: CollisionModel,
    panda_configurations: list[np.ndarray],
) -> None:
    rng = np.random.default_rng(1)
    distances_function = panda_model.box_distances_function()
    assert distances_function.name() == "collision_box_distances"
    assert distances_function.name_in() == ["q", "box_center", "box_rotation", "half_extents"]
    assert distances_function.name_out() == ["distances"]
    radii = panda_model.radii
    for q in panda_configurations:
        center = rng.uniform([0.2, -0.4, 0.0], [0.7, 0.4, 0.8])
        rotation = random_rotation(rng)
        half_extents = rng.uniform(0.05, 0.3, 3)
        distances = np.array(distances_function(q, center, rotation, half_extents), dtype=float)
        assert distances.shape == (panda_model.num_spheres, 1)
        world = pinocchio_centers(panda_kinematics, panda_model, q)
        expected = [
            reference_point_box(world[:, k], center, rotation, half_extents) - radii[k]
            for k in range(panda_model.num_spheres)
        ]
        np.testing.assert_allclose(distances[:, 0], expected, atol=1e-8)


def test_panda_sphere_and_capsule_distances_match_numpy(
    panda_kinematics: Kinematics,
    panda_model: CollisionModel,
    panda_configurations: list[np.ndarray],
) -> None:
    rng = np.random.default_rng(2)
    sphere_function = panda_model.sphere_distances_function()
    capsule_function = panda_model.capsule_distances_function()
    assert sphere_function.name() == "collision_sphere_distances"
    assert sphere_function.name_in() == ["q", "center", "radius"]
    assert capsule_function.name() == "collision_capsule_distances"
    assert capsule_function.name_in() == ["q", "a", "b", "radius"]
    radii = panda_model.radii
    for q in panda_configurations:
        world = pinocchio_centers(panda_kinematics, panda_model, q)
        center, a, b = rng.uniform(-0.8, 0.8, (3, 3))
        radius = rng.uniform(0.01, 0.1)
        sphere_distances = np.array(sphere_function(q, center, radius), dtype=float)[:, 0]
        expected = np.linalg.norm(world.T - center, axis=1) - radii - radius
        np.testing.assert_allclose(sphere_distances, expected, atol=1e-8)
        capsule_distances = np.array(capsule_function(q, a, b, radius), dtype=float)[:, 0]
        expected = [
            reference_point_segment(world[:, k], a, b) - radii[k] - radius
            for k in range(panda_model.num_spheres)
        ]
        np.testing.assert_allclose(capsule_distances, expected, atol=1e-8)


def test_panda_box_distance_jacobian_matches_finite_differences(
    panda_model: CollisionModel, panda_configurations: list[np.ndarray]
) -> None:
    distances_function = panda_model.box_distances_function()
    q = ca.SX.sym("q", distances_function.size1_in(0))
    box = ([0.5, 0.1, 0.3], pin.exp3(np.array([0.1, -0.2, 0.3])), [0.1, 0.15, 0.2])
    distances = distances_function(q, *box)
    jacobian_function = ca.Function("jacobian", [q], [ca.jacobian(distances, q)])
    for configuration in panda_configurations:
        jacobian = np.array(ca.densify(jacobian_function(configuration)), dtype=float)
        finite_difference = np.zeros_like(jacobian)
        for column in range(configuration.size):
            step = np.zeros_like(configuration)
            step[column] = FINITE_DIFFERENCE_STEP
            plus = np.array(distances_function(configuration + step, *box), dtype=float)[:, 0]
            minus = np.array(distances_function(configuration - step, *box), dtype=float)[:, 0]
            finite_difference[:, column] = (plus - minus) / (2 * FINITE_DIFFERENCE_STEP)
        np.testing.assert_allclose(jacobian, finite_difference, rtol=1e-6, atol=1e-7)


def test_add_sphere_for_a_hand_held_stick(
    panda_urdf: Path, panda_kinematics: Kinematics, panda_configurations: list[np.ndarray]
) -> None:
    model = CollisionModel.from_urdf(panda_urdf, panda_kinematics, links=["panda_hand"])
    count = model.num_spheres
    assert model.add_sphere("panda_hand", [0.0, 0.0, 0.3], 0.02) is model
    assert model.num_spheres == count + 1
    assert model.spheres[-1] == Sphere("panda_hand", [0.0, 0.0, 0.3], 0.02)
    assert model.spheres[-1] != Sphere("panda_hand", [0.0, 0.0, 0.3], 0.03)
    assert model.radii[-1] == 0.02
    q = panda_configurations[0]
    np.testing.assert_allclose(
        np.array(model.centers_function()(q), dtype=float),
        pinocchio_centers(panda_kinematics, model, q),
        atol=KINEMATICS_TOLERANCE,
    )


def test_constructor_with_explicit_spheres(panda_kinematics: Kinematics) -> None:
    spheres = [
        Sphere("panda_link7", np.array([0.0, 0.0, 0.1]), 0.05),
        Sphere("universe", [1, 0, 0], 0),
    ]
    model = CollisionModel(panda_kinematics, spheres)
    assert model.spheres == tuple(spheres)
    assert model.fit_report == {}
    np.testing.assert_array_equal(model.radii, [0.05, 0.0])
    centers = np.array(model.centers_function()(panda_kinematics.neutral()), dtype=float)
    np.testing.assert_allclose(centers[:, 1], [1, 0, 0])


def test_empty_model_has_no_rows(panda_kinematics: Kinematics) -> None:
    model = CollisionModel(panda_kinematics, [])
    q = panda_kinematics.neutral()
    assert model.num_spheres == 0 and model.radii.shape == (0,)
    assert model.centers_function()(q).shape == (3, 0)
    assert model.box_distances_function()(q, [0, 0, 0], np.eye(3), [1, 1, 1]).shape == (0, 1)
    assert model.sphere_distances_function()(q, [0, 0, 0], 1).shape == (0, 1)
    assert model.capsule_distances_function()(q, [0, 0, 0], [1, 0, 0], 1).shape == (0, 1)


def test_padding_and_per_link_counts(
    panda_urdf: Path, panda_kinematics: Kinematics, panda_model: CollisionModel
) -> None:
    padded = CollisionModel.from_urdf(panda_urdf, panda_kinematics, padding=0.01)
    np.testing.assert_allclose(padded.radii, panda_model.radii + 0.01)
    chosen = CollisionModel.from_urdf(
        panda_urdf,
        panda_kinematics,
        spheres_per_link={"panda_link0": 5},
        links=["panda_hand", "panda_link0"],
    )
    assert tuple(chosen.fit_report) == ("panda_hand", "panda_link0")
    assert chosen.fit_report["panda_link0"].num_spheres == 5
    assert chosen.fit_report["panda_hand"].num_spheres == 3
    assert [s.frame for s in chosen.spheres] == ["panda_hand"] * 3 + ["panda_link0"] * 5


# ----------------------------------------------------------------------------------------
# Validation
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("keywords", "error", "message"),
    [
        (
            {"links": ["panda_link9"]},
            InvalidFrameError,
            r"'panda_link9' is not in panda.urdf.*panda_link0, panda_link1",
        ),
        ({"links": ["panda_link8"]}, InvalidInputError, r"'panda_link8' has no <collision>"),
        ({"spheres_per_link": 0}, InvalidInputError, r"spheres_per_link must be .*got 0"),
        (
            {"spheres_per_link": {"panda_link0": 0}},
            InvalidInputError,
            r"spheres_per_link\['panda_link0'\] must be an integer >= 1, got 0",
        ),
        (
            {"spheres_per_link": {"panda_link77": 2}},
            InvalidInputError,
            r"not fitted: \['panda_link77'\]",
        ),
        (
            {"links": ["panda_hand", "panda_link1", "panda_hand"]},
            InvalidInputError,
            r"links lists \['panda_hand'\] more than once",
        ),
        ({"padding": -0.1}, InvalidInputError, r"padding must be a scalar >= 0.*-0.1"),
        ({"max_edge_length": 0.0}, InvalidInputError, r"max_edge_length must be a scalar > 0"),
    ],
)
def test_from_urdf_rejects_bad_inputs(
    panda_urdf: Path, panda_kinematics: Kinematics, keywords: dict, error: type, message: str
) -> None:
    with pytest.raises(error, match=message):
        CollisionModel.from_urdf(panda_urdf, panda_kinematics, **keywords)


def test_from_urdf_rejects_missing_file(tmp_path: Path, panda_kinematics: Kinematics) -> None:
    with pytest.raises(InvalidInputError, match="URDF file not found"):
        CollisionModel.from_urdf(tmp_path / "none.urdf", panda_kinematics)


def test_add_sphere_rejects_bad_inputs(panda_kinematics: Kinematics) -> None:
    model = CollisionModel(panda_kinematics)
    with pytest.raises(InvalidFrameError, match=r"'panda_hnd'.*'panda_hand'.*Valid frames: "):
        model.add_sphere("panda_hnd", [0, 0, 0], 0.1)
    with pytest.raises(InvalidInputError, match=r"center must have shape \(3,\), got \(2,\)"):
        model.add_sphere("panda_hand", [0, 0], 0.1)
    with pytest.raises(InvalidInputError, match=r"radius must be a non-negative scalar.*-0.1"):
        model.add_sphere("panda_hand", [0, 0, 0], -0.1)
    with pytest.raises(InvalidInputError, match="center must be finite"):
        model.add_sphere("panda_hand", [0, np.nan, 0], 0.1)
    assert model.num_spheres == 0


def test_constructor_rejects_bad_spheres(panda_kinematics: Kinematics) -> None:
    with pytest.raises(InvalidInputError, match="must hold Sphere objects"):
        CollisionModel(panda_kinematics, [("panda_hand", [0, 0, 0], 0.1)])
    with pytest.raises(InvalidFrameError, match="Unknown frame 'nowhere'"):
        CollisionModel(panda_kinematics, [Sphere("nowhere", [0, 0, 0], 0.1)])
    with pytest.raises(InvalidInputError, match="non-empty string"):
        Sphere("", [0, 0, 0], 0.1)


def test_sphere_center_is_read_only() -> None:
    sphere = Sphere("panda_hand", [[0.0], [0.0], [0.1]], 0.05)
    assert sphere.center.shape == (3,)
    with pytest.raises(ValueError, match="read-only"):
        sphere.center[0] = 1.0
