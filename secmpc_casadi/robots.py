"""Locate the robot descriptions shipped by the ``example-robot-data`` wheel.

The PyPI wheel of example-robot-data has no Python module: it installs its data under
``<site-packages>/cmeel.prefix/share/example-robot-data/robots/<robot>_description/``.
This module finds that directory from the installed distribution's metadata (falling
back to the interpreter's ``site-packages`` directories), maps short robot names such as
``"panda"`` or ``"ur5"`` to URDF files, and resolves the ``package://`` URIs the URDFs
use for their meshes.

``package://`` resolution: almost every URDF refers to meshes as
``package://example-robot-data/robots/<robot>_description/meshes/...``. Pinocchio
resolves ``package://<package>/<path>`` by looking for ``<package>/<path>`` under each
directory of ``package_dirs``, so :func:`example_robot_package_dirs` returns the
``share`` directory that contains ``example-robot-data`` (and the ``robots`` directory,
for the few URDFs that name a ``<robot>_description`` package directly)::

    pin.buildModelsFromUrdf(str(example_robot_urdf("panda")),
                            package_dirs=[str(d) for d in example_robot_package_dirs()])

Kinematic models do not need meshes, so :meth:`secmpc_casadi.kinematics.Kinematics.from_urdf`
ignores them. Simulators that load URDFs themselves (MuJoCo) can rewrite each URI to an
absolute path with :func:`resolve_package_uri`.
"""

from __future__ import annotations

import difflib
import functools
import importlib.metadata
import sysconfig
from pathlib import Path

import numpy as np
import pinocchio as pin

from secmpc_casadi.exceptions import InvalidInputError

_DISTRIBUTION_NAME = "example-robot-data"
_SHARE_SUBPATH = Path("cmeel.prefix", "share", "example-robot-data")
_PACKAGE_URI_PREFIX = "package://"

# Names used by example-robot-data's own ``load(name)`` helper (not shipped in the wheel)
# whose URDF file is not simply ``<name>.urdf``; every other robot is named by its file
# stem. Paths are relative to the ``robots`` directory.
_ROBOT_ALIASES: dict[str, str] = {
    "anymal": "anymal_b_simple_description/robots/anymal.urdf",
    "anymal_c": "anymal_c_simple_description/urdf/anymal.urdf",
    "anymal_kinova": "anymal_b_simple_description/robots/anymal-kinova.urdf",
    "solo8": "solo_description/robots/solo.urdf",
    "talos": "talos_data/robots/talos_reduced.urdf",
    "talos_box": "talos_data/robots/talos_reduced_box.urdf",
    "talos_arm": "talos_data/robots/talos_left_arm.urdf",
    "talos_full": "talos_data/robots/talos_full_v2.urdf",
    "talos_full_box": "talos_data/robots/talos_full_v2_box.urdf",
    "ur3": "ur_description/urdf/ur3_robot.urdf",
    "ur3_limited": "ur_description/urdf/ur3_joint_limited_robot.urdf",
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "ur5_limited": "ur_description/urdf/ur5_joint_limited_robot.urdf",
    "ur10": "ur_description/urdf/ur10_robot.urdf",
    "ur10_limited": "ur_description/urdf/ur10_joint_limited_robot.urdf",
    "hyq": "hyq_description/robots/hyq_no_sensors.urdf",
    "b1_z1": "b1_description/urdf/b1-z1.urdf",
}


def _candidate_share_dirs() -> list[Path]:
    candidates = []
    try:
        distribution = importlib.metadata.distribution(_DISTRIBUTION_NAME)
    except importlib.metadata.PackageNotFoundError:
        pass
    else:
        candidates.append(Path(str(distribution.locate_file(_SHARE_SUBPATH))))
    for key in ("purelib", "platlib"):
        candidates.append(Path(sysconfig.get_paths()[key]) / _SHARE_SUBPATH)
    return candidates


@functools.cache
def example_robot_data_dir() -> Path:
    """Return the installed ``share/example-robot-data`` directory.

    Returns:
        The directory holding ``robots/`` and ``package.xml``.

    Raises:
        FileNotFoundError: example-robot-data is not installed in this environment.
    """
    candidates = _candidate_share_dirs()
    for candidate in candidates:
        if (candidate / "robots").is_dir():
            return candidate.resolve()
    searched = ", ".join(str(c) for c in dict.fromkeys(candidates))
    raise FileNotFoundError(
        f"example-robot-data is not installed (pip install example-robot-data); "
        f"searched: {searched}"
    )


def example_robot_package_dirs() -> list[Path]:
    """Return the directories that resolve the URDFs' ``package://`` URIs.

    Pass them (as strings) as ``package_dirs`` to ``pin.buildModelsFromUrdf`` or
    ``pin.buildGeomFromUrdf``.

    Returns:
        ``[share, share/example-robot-data/robots]``: the first resolves
        ``package://example-robot-data/...``, the second ``package://<robot>_description/...``.
    """
    data_dir = example_robot_data_dir()
    return [data_dir.parent, data_dir / "robots"]


@functools.cache
def _robot_table() -> dict[str, Path]:
    robots_dir = example_robot_data_dir() / "robots"
    urdf_paths = sorted(robots_dir.glob("*/*/*.urdf"))
    names = [path.stem.lower().replace("-", "_") for path in urdf_paths]
    # A stem shared by two robots (anymal B and C) is ambiguous; the aliases name both.
    table = {
        name: path for name, path in zip(names, urdf_paths, strict=True) if names.count(name) == 1
    }
    for name, relative_path in _ROBOT_ALIASES.items():
        if (robots_dir / relative_path).is_file():
            table[name] = robots_dir / relative_path
    return dict(sorted(table.items()))


def available_robots() -> tuple[str, ...]:
    """Return the robot names :func:`example_robot_urdf` accepts, sorted."""
    return tuple(_robot_table())


def example_robot_urdf(robot: str) -> Path:
    """Return the URDF file of an example-robot-data robot.

    Args:
        robot: Short name, e.g. ``"panda"``, ``"ur5"``, ``"solo12"``, ``"talos"``: the
            names of example-robot-data's ``load()`` helper where they differ from the
            file name, otherwise the URDF file stem (``"ur5_gripper"``,
            ``"double_pendulum_continuous"``). Case-insensitive.

    Returns:
        Absolute path of the URDF file.

    Raises:
        InvalidInputError: Unknown robot name; the message lists the available ones.
        FileNotFoundError: example-robot-data is not installed.
    """
    table = _robot_table()
    key = str(robot).strip().lower()
    if key in table:
        return table[key]
    close = difflib.get_close_matches(key, table, n=3)
    hint = f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
    raise InvalidInputError(
        f"Unknown example-robot-data robot {robot!r}.{hint} Available robots: {', '.join(table)}"
    )


def resolve_package_uri(uri: str) -> Path:
    """Resolve a ``package://`` URI of an example-robot-data URDF to an absolute path.

    ``package://example-robot-data/robots/panda_description/meshes/visual/link0.dae``
    becomes ``<share>/example-robot-data/robots/panda_description/meshes/visual/link0.dae``;
    ``package:///example-robot-data/...`` (extra slash, as in the Talos URDFs) and
    ``package://<robot>_description/...`` are accepted too. The file need not exist.

    Args:
        uri: A ``package://`` URI.

    Returns:
        The absolute path the URI refers to.

    Raises:
        InvalidInputError: ``uri`` does not start with ``package://`` or names a package
            example-robot-data does not provide.
    """
    if not uri.startswith(_PACKAGE_URI_PREFIX):
        raise InvalidInputError(f"Not a package:// URI: {uri!r}")
    package, _, relative_path = uri[len(_PACKAGE_URI_PREFIX) :].lstrip("/").partition("/")
    data_dir = example_robot_data_dir()
    if package == data_dir.name:
        return data_dir / relative_path
    package_dir = data_dir / "robots" / package
    if package_dir.is_dir():
        return package_dir / relative_path
    raise InvalidInputError(
        f"Package {package!r} of URI {uri!r} is not part of example-robot-data; "
        f"expected {data_dir.name!r} or one of the directories in {data_dir / 'robots'}"
    )


def point_robot_model(dimension: int = 3, limit: float = 10.0, frame: str = "point") -> pin.Model:
    """A point with ``dimension`` prismatic dofs along x, y (and z), for analytic studies.

    The configuration is the point's position; frame ``frame`` sits at it. Joints are
    named ``x``, ``y``, ``z`` and limited to ±``limit`` [m].
    """
    if dimension not in (1, 2, 3):
        raise InvalidInputError(f"dimension must be 1, 2 or 3, got {dimension!r}")
    model = pin.Model()
    parent = 0
    for axis in "xyz"[:dimension]:
        joint = {"x": pin.JointModelPX, "y": pin.JointModelPY, "z": pin.JointModelPZ}[axis]()
        parent = model.addJoint(
            parent,
            joint,
            pin.SE3.Identity(),
            axis,
            max_effort=np.array([1e3]),
            max_velocity=np.array([1e3]),
            min_config=np.array([-limit]),
            max_config=np.array([limit]),
        )
    model.addFrame(pin.Frame(frame, parent, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    return model
