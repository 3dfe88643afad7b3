r"""Forward kinematics of a Pinocchio model as CasADi SX expressions.

The PyPI wheel of Pinocchio has no ``pinocchio.casadi``, so :class:`Kinematics` walks a
numeric :class:`pinocchio.Model` once and rebuilds its forward kinematics in CasADi SX:
for each joint :math:`i` with parent :math:`\lambda(i)`,

.. math::

    {}^0M_i(q) = {}^0M_{\lambda(i)}(q)\; {}^{\lambda(i)}M_i^{\text{placement}}\;
    M_i^{\text{joint}}(q_i),
    \qquad {}^0M_f(q) = {}^0M_{\text{parent}(f)}(q)\; {}^{\text{parent}(f)}M_f,

with :math:`M = (R, p)` a rigid transform. Frame poses and Jacobians are then exposed as
named :class:`casadi.Function` objects (input ``"q"``), built once per frame and cached;
every function is created with :data:`FUNCTION_OPTIONS` so generated C code stays small.

Conventions follow Pinocchio: configuration ``q`` has ``nq`` entries, velocity ``v`` has
``nv``; continuous joints store :math:`(\cos\theta, \sin\theta)`, free-flyer and
spherical joints store a unit quaternion in ``(x, y, z, w)`` order (not normalized here,
as in Pinocchio). Jacobians are taken with respect to ``v`` and expressed
``LOCAL_WORLD_ALIGNED``: linear velocity of the frame origin and angular velocity, both in
world axes, stacked ``[linear; angular]``.
"""

from __future__ import annotations

import difflib
import enum
import os
import re
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any, Final

import casadi as ca
import numpy as np
import numpy.typing as npt
import pinocchio as pin

from secmpc_casadi.exceptions import (
    InvalidFrameError,
    InvalidInputError,
    UnsupportedJointError,
)

FUNCTION_OPTIONS: Final[Mapping[str, Any]] = MappingProxyType({"cse": True})
"""Options shared by every :class:`casadi.Function` built here (common subexpression
elimination keeps generated code small)."""


class RootJoint(enum.StrEnum):
    """Joint attaching a URDF's root link to the world in :meth:`Kinematics.from_urdf`."""

    FREE_FLYER = "free_flyer"
    """6-DoF floating base: ``q`` gets ``[x, y, z, qx, qy, qz, qw]``, ``v`` six entries
    (linear then angular velocity in the base frame)."""
    PLANAR = "planar"
    """Planar base in the world x-y plane: ``q`` gets ``[x, y, cos θ, sin θ]``."""
    TRANSLATION = "translation"
    """Position-only base: ``q`` gets ``[x, y, z]`` in world axes."""
    SPHERICAL = "spherical"
    """Rotation-only base: ``q`` gets a unit quaternion ``[qx, qy, qz, qw]``."""


_ROOT_JOINT_MODELS: Final = {
    RootJoint.FREE_FLYER: pin.JointModelFreeFlyer,
    RootJoint.PLANAR: pin.JointModelPlanar,
    RootJoint.TRANSLATION: pin.JointModelTranslation,
    RootJoint.SPHERICAL: pin.JointModelSpherical,
}

_AXIS_INDEX: Final = {"X": 0, "Y": 1, "Z": 2}
_REVOLUTE_ALIGNED: Final = {f"JointModelR{a}": i for a, i in _AXIS_INDEX.items()}
_REVOLUTE_UNBOUNDED_ALIGNED: Final = {f"JointModelRUB{a}": i for a, i in _AXIS_INDEX.items()}
_PRISMATIC_ALIGNED: Final = {f"JointModelP{a}": i for a, i in _AXIS_INDEX.items()}
_REVOLUTE_UNALIGNED: Final = "JointModelRevoluteUnaligned"
_REVOLUTE_UNBOUNDED_UNALIGNED: Final = "JointModelRevoluteUnboundedUnaligned"
_PRISMATIC_UNALIGNED: Final = "JointModelPrismaticUnaligned"
_FREE_FLYER: Final = "JointModelFreeFlyer"
_PLANAR: Final = "JointModelPlanar"
_TRANSLATION: Final = "JointModelTranslation"
_SPHERICAL: Final = "JointModelSpherical"

SUPPORTED_JOINT_TYPES: Final[tuple[str, ...]] = (
    *_REVOLUTE_ALIGNED,
    _REVOLUTE_UNALIGNED,
    *_REVOLUTE_UNBOUNDED_ALIGNED,
    _REVOLUTE_UNBOUNDED_UNALIGNED,
    *_PRISMATIC_ALIGNED,
    _PRISMATIC_UNALIGNED,
    _FREE_FLYER,
    _PLANAR,
    _TRANSLATION,
    _SPHERICAL,
)
"""Pinocchio joint types (``JointModel.shortname()``) :class:`Kinematics` transcribes.
URDF ``fixed`` joints are not joints in Pinocchio (they become frames) and are always
supported."""

# Pinocchio marks "no limit" with +-DBL_MAX; report it as +-inf (CasADi's "unbounded").
_NO_LIMIT: Final = np.finfo(float).max


def _rotation_about_coordinate_axis(axis: int, cos: ca.SX, sin: ca.SX) -> ca.SX:
    """Rotation about the x, y or z axis (``axis`` 0, 1, 2), written out to stay sparse."""
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    rotation = ca.SX.zeros(3, 3)
    rotation[axis, axis] = 1
    rotation[i, i] = cos
    rotation[j, j] = cos
    rotation[i, j] = -sin
    rotation[j, i] = sin
    return rotation


def _rotation_about_axis(axis: np.ndarray, cos: ca.SX, sin: ca.SX) -> ca.SX:
    r"""Rodrigues' formula :math:`R = \cos\theta\, I + \sin\theta\, [a]_\times
    + (1 - \cos\theta)\, a a^\top` for a unit axis ``a``."""
    skew = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return cos * ca.DM.eye(3) + sin * ca.DM(skew) + (1 - cos) * ca.DM(np.outer(axis, axis))


def _rotation_from_quaternion(quaternion_xyzw: ca.SX) -> ca.SX:
    """Rotation matrix of a quaternion ``(x, y, z, w)``, Eigen's ``toRotationMatrix``.

    As in Pinocchio, the quaternion is assumed unit and is not normalized.
    """
    x, y, z, w = (quaternion_xyzw[k] for k in range(4))
    tx, ty, tz = 2 * x, 2 * y, 2 * z
    twx, twy, twz = tx * w, ty * w, tz * w
    txx, txy, txz = tx * x, ty * x, tz * x
    tyy, tyz, tzz = ty * y, tz * y, tz * z
    return ca.vertcat(
        ca.horzcat(1 - (tyy + tzz), txy - twz, txz + twy),
        ca.horzcat(txy + twz, 1 - (txx + tzz), tyz - twx),
        ca.horzcat(txz - twy, tyz + twx, 1 - (txx + tyy)),
    )


def _motion_subspace_at_neutral(model: pin.Model, joint_id: int) -> np.ndarray:
    """Joint motion subspace ``S`` (6 x nv, ``[linear; angular]``, joint frame).

    The columns of the joint's own velocity in its LOCAL joint Jacobian are ``S``. Used
    for unaligned joints when the bound joint class does not expose ``axis``.
    """
    joint = model.joints[joint_id]
    jacobian = pin.computeJointJacobian(model, model.createData(), pin.neutral(model), joint_id)
    return np.array(jacobian[:, joint.idx_v : joint.idx_v + joint.nv])


def _unaligned_axis(model: pin.Model, joint_id: int, *, revolute: bool) -> np.ndarray:
    """Axis of an unaligned revolute or prismatic joint, in the joint frame."""
    try:
        return np.array(model.joints[joint_id].extract().axis, dtype=float).reshape(3)
    except AttributeError:  # older bindings: read it off the motion subspace
        subspace = _motion_subspace_at_neutral(model, joint_id)[:, 0]
        return subspace[3:] if revolute else subspace[:3]


def _joint_motion(model: pin.Model, joint_id: int, q: ca.SX) -> tuple[ca.SX, ca.SX, np.ndarray]:
    r"""Transcribe one joint.

    Args:
        model: The Pinocchio model.
        joint_id: Joint index (>= 1).
        q: The joint's ``nq`` configuration entries.

    Returns:
        ``(rotation, translation, subspace)``: the joint transform
        :math:`M^{\text{joint}}(q)` from the joint's placement frame to its moving frame,
        and the constant motion subspace ``S`` (6 x nv, ``[linear; angular]``) in the
        moving frame, so that the joint's spatial velocity is :math:`S\, v_i`.

    Raises:
        UnsupportedJointError: The joint type is not in :data:`SUPPORTED_JOINT_TYPES`.
    """
    joint = model.joints[joint_id]
    kind = joint.shortname()
    zero3 = ca.SX.zeros(3, 1)
    if kind in _REVOLUTE_ALIGNED or kind in _REVOLUTE_UNBOUNDED_ALIGNED:
        axis_index = _REVOLUTE_ALIGNED.get(kind, _REVOLUTE_UNBOUNDED_ALIGNED.get(kind))
        cos, sin = (ca.cos(q[0]), ca.sin(q[0])) if joint.nq == 1 else (q[0], q[1])
        subspace = np.zeros((6, 1))
        subspace[3 + axis_index, 0] = 1.0
        return _rotation_about_coordinate_axis(axis_index, cos, sin), zero3, subspace
    if kind in (_REVOLUTE_UNALIGNED, _REVOLUTE_UNBOUNDED_UNALIGNED):
        axis = _unaligned_axis(model, joint_id, revolute=True)
        cos, sin = (ca.cos(q[0]), ca.sin(q[0])) if joint.nq == 1 else (q[0], q[1])
        subspace = np.concatenate([np.zeros(3), axis])[:, None]
        return _rotation_about_axis(axis, cos, sin), zero3, subspace
    if kind in _PRISMATIC_ALIGNED:
        axis = np.eye(3)[_PRISMATIC_ALIGNED[kind]]
        return ca.SX.eye(3), q[0] * ca.DM(axis), np.concatenate([axis, np.zeros(3)])[:, None]
    if kind == _PRISMATIC_UNALIGNED:
        axis = _unaligned_axis(model, joint_id, revolute=False)
        return ca.SX.eye(3), q[0] * ca.DM(axis), np.concatenate([axis, np.zeros(3)])[:, None]
    if kind == _FREE_FLYER:
        return _rotation_from_quaternion(q[3:7]), q[0:3], np.eye(6)
    if kind == _TRANSLATION:
        return ca.SX.eye(3), q[0:3], np.eye(6)[:, :3]
    if kind == _SPHERICAL:
        return _rotation_from_quaternion(q[0:4]), zero3, np.eye(6)[:, 3:]
    if kind == _PLANAR:
        translation = ca.vertcat(q[0], q[1], 0)
        return _rotation_about_coordinate_axis(2, q[2], q[3]), translation, np.eye(6)[:, [0, 1, 5]]
    raise UnsupportedJointError(
        f"Joint {model.names[joint_id]!r} (index {joint_id}) has type {kind}, which "
        f"Kinematics does not support. Supported types: {', '.join(SUPPORTED_JOINT_TYPES)}"
    )


def _function_identifier(text: str) -> str:
    """A CasADi function-name stem: letters, digits, single underscores, leading letter."""
    identifier = re.sub(r"[^0-9A-Za-z]+", "_", text).strip("_")
    if not identifier:
        return "frame"
    return identifier if identifier[0].isalpha() else f"frame_{identifier}"


def _finite_array(value: npt.ArrayLike, shape: tuple[int, ...], name: str) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise InvalidInputError(f"{name} must be a numeric array, got {value!r}") from error
    if array.shape != shape:
        raise InvalidInputError(f"{name} must have shape {shape}, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise InvalidInputError(f"{name} must be finite, got {array}")
    return array


class Kinematics:
    """Forward kinematics of a Pinocchio model as named CasADi functions.

    Build it with :meth:`from_urdf` or :meth:`from_pinocchio`. The symbolic forward
    kinematics of every joint is computed once at construction; per-frame functions are
    built on first request and cached.

    Example:
        >>> from secmpc_casadi.robots import example_robot_urdf
        >>> kinematics = Kinematics.from_urdf(example_robot_urdf("panda")).add_frame(
        ...     "stick_tip", "panda_hand", translation=[0.0, 0.0, 0.5]
        ... )
        >>> pose = kinematics.frame_pose_function("stick_tip")
        >>> position, rotation = pose(kinematics.neutral())
    """

    def __init__(self, model: pin.Model) -> None:
        """Transcribe ``model``; prefer :meth:`from_pinocchio`, which copies it first.

        Args:
            model: Pinocchio model, owned by this object afterwards (:meth:`add_frame`
                adds frames to it).

        Raises:
            UnsupportedJointError: The model has a joint type outside
                :data:`SUPPORTED_JOINT_TYPES`.
        """
        self._model = model
        self._q = ca.SX.sym("q", model.nq)
        self._subspaces: list[np.ndarray] = [np.zeros((6, 0))]
        self._joint_rotations: list[ca.SX] = [ca.SX.eye(3)]
        self._joint_translations: list[ca.SX] = [ca.SX.zeros(3, 1)]
        for joint_id in range(1, model.njoints):
            joint = model.joints[joint_id]
            rotation, translation, subspace = _joint_motion(
                model, joint_id, self._q[joint.idx_q : joint.idx_q + joint.nq]
            )
            placement = model.jointPlacements[joint_id]
            parent = model.parents[joint_id]
            parent_rotation = self._joint_rotations[parent]
            placement_rotation = ca.DM(placement.rotation)
            self._joint_rotations.append(parent_rotation @ (placement_rotation @ rotation))
            offset = ca.DM(placement.translation) + placement_rotation @ translation
            self._joint_translations.append(
                self._joint_translations[parent] + parent_rotation @ offset
            )
            self._subspaces.append(subspace)
        self._frame_ids: dict[str, int] = {}
        for frame_id, frame in enumerate(model.frames):
            self._frame_ids.setdefault(frame.name, frame_id)  # first match, as getFrameId
        self._functions: dict[tuple[str, str], ca.Function] = {}

    @classmethod
    def from_urdf(
        cls,
        path: str | os.PathLike[str],
        *,
        root_joint: RootJoint | str | None = None,
        locked_joints: Mapping[str, float] | None = None,
    ) -> Kinematics:
        """Load a URDF file.

        Meshes are not loaded, so ``package://`` URIs need no resolution. Mimic joints
        are parsed as independent joints (Pinocchio's default).

        Args:
            path: URDF file, e.g. ``secmpc_casadi.robots.example_robot_urdf("panda")``.
            root_joint: Joint attaching the root link to the world: ``None`` (fixed base)
                or a :class:`RootJoint` (or its value, e.g. ``"free_flyer"``). Pinocchio
                names it ``"root_joint"`` and puts its entries first in ``q``.

        Returns:
            The kinematics of the URDF's robot.

        Raises:
            InvalidInputError: The file does not exist or ``root_joint`` is unknown.
            UnsupportedJointError: The URDF uses an unsupported joint type.
        """
        if not os.path.isfile(path):
            raise InvalidInputError(f"URDF file not found: {os.fspath(path)!r}")
        if root_joint is None:
            return cls._locked(pin.buildModelFromUrdf(os.fspath(path)), locked_joints)
        try:
            root = RootJoint(root_joint)
        except ValueError:
            valid = ", ".join(repr(r.value) for r in RootJoint)
            raise InvalidInputError(
                f"Unknown root_joint {root_joint!r}; valid: None, {valid}"
            ) from None
        model = pin.buildModelFromUrdf(os.fspath(path), _ROOT_JOINT_MODELS[root]())
        return cls._locked(model, locked_joints)

    @classmethod
    def _locked(cls, model: pin.Model, locked_joints: Mapping[str, float] | None) -> Kinematics:
        if not locked_joints:
            return cls(model)
        reference = pin.neutral(model)
        joint_ids = []
        for name, value in locked_joints.items():
            if not model.existJointName(name):
                valid = ", ".join(model.names[1:])
                raise InvalidInputError(f"Unknown joint {name!r} to lock; valid: {valid}")
            joint_id = model.getJointId(name)
            joint = model.joints[joint_id]
            if joint.nq != 1:
                raise InvalidInputError(
                    f"Only 1-dof joints can be locked, {name!r} has nq={joint.nq}"
                )
            if not np.isfinite(value):
                raise InvalidInputError(f"Locked joint {name!r} needs a finite value, got {value}")
            reference[joint.idx_q] = value
            joint_ids.append(joint_id)
        return cls(pin.buildReducedModel(model, joint_ids, reference))

    @classmethod
    def from_pinocchio(cls, model: pin.Model) -> Kinematics:
        """Transcribe a copy of a Pinocchio model (the caller's model is never modified).

        Raises:
            UnsupportedJointError: The model has an unsupported joint type.
        """
        return cls(pin.Model(model))

    @property
    def pinocchio_model(self) -> pin.Model:
        """The transcribed Pinocchio model, frames of :meth:`add_frame` included.

        Do not modify it: the symbolic expressions would not follow.
        """
        return self._model

    @property
    def nq(self) -> int:
        """Size of the configuration ``q``."""
        return int(self._model.nq)

    @property
    def nv(self) -> int:
        """Size of the velocity ``v`` (``nv < nq`` with continuous or free-flyer joints)."""
        return int(self._model.nv)

    @property
    def frame_names(self) -> tuple[str, ...]:
        """Names of all frames (``"universe"`` is the world), in model order."""
        return tuple(self._frame_ids)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the moving joints in ``q`` order (Pinocchio's ``"universe"`` excluded)."""
        return tuple(self._model.names[1:])

    @property
    def lower_limits(self) -> np.ndarray:
        """Lower configuration limits (nq,) from the model; ``-inf`` where unbounded.

        Pinocchio bounds the (cos, sin) entries of continuous joints by -1.01 and 1.01.
        """
        limits = np.array(self._model.lowerPositionLimit, dtype=float)
        limits[limits <= -_NO_LIMIT] = -np.inf
        return limits

    @property
    def upper_limits(self) -> np.ndarray:
        """Upper configuration limits (nq,) from the model; ``+inf`` where unbounded."""
        limits = np.array(self._model.upperPositionLimit, dtype=float)
        limits[limits >= _NO_LIMIT] = np.inf
        return limits

    def neutral(self) -> np.ndarray:
        """Neutral configuration (nq,): zero angles, identity quaternions, ``cos = 1``."""
        return np.array(pin.neutral(self._model), dtype=float)

    def add_frame(
        self,
        name: str,
        parent_frame: str,
        translation: npt.ArrayLike,
        rotation: npt.ArrayLike | None = None,
    ) -> Kinematics:
        r"""Attach a frame rigidly to an existing one, e.g. a tool tip.

        The new frame's pose is :math:`{}^0M_{\text{name}} = {}^0M_{\text{parent}}\,
        (R, t)`: ``translation`` and ``rotation`` are expressed in ``parent_frame``.

        Args:
            name: Name of the new frame; must not exist yet.
            parent_frame: Existing frame it is attached to.
            translation: Offset ``t`` (3,) [m] in the parent frame.
            rotation: Rotation ``R`` (3, 3) from the new frame to the parent frame;
                identity if ``None``.

        Returns:
            ``self``, so calls can be chained.

        Raises:
            InvalidFrameError: ``parent_frame`` does not exist (the message lists frames).
            InvalidInputError: ``name`` exists already or is empty, or ``translation`` /
                ``rotation`` have the wrong shape, are not finite, or ``rotation`` is not
                a rotation matrix.
        """
        if not isinstance(name, str) or not name:
            raise InvalidInputError(f"Frame name must be a non-empty string, got {name!r}")
        if name in self._frame_ids:
            raise InvalidInputError(f"Frame {name!r} exists already")
        parent_id = self._frame_id(parent_frame)
        translation_array = _finite_array(translation, (3,), "translation")
        rotation_array = (
            np.eye(3) if rotation is None else _finite_array(rotation, (3, 3), "rotation")
        )
        if not (
            np.allclose(rotation_array.T @ rotation_array, np.eye(3), atol=1e-9)
            and np.linalg.det(rotation_array) > 0
        ):
            raise InvalidInputError(f"rotation must be a rotation matrix, got {rotation_array}")
        parent = self._model.frames[parent_id]
        placement = parent.placement * pin.SE3(rotation_array, translation_array)
        frame = pin.Frame(name, parent.parentJoint, parent_id, placement, pin.FrameType.OP_FRAME)
        self._frame_ids[name] = int(self._model.addFrame(frame, False))
        return self

    def frame_pose_function(self, frame_name: str) -> ca.Function:
        """Pose of a frame in the world.

        Args:
            frame_name: One of :attr:`frame_names`.

        Returns:
            ``<frame>_pose: q (nq,) -> position (3,) [m], rotation (3, 3)``, where
            ``rotation`` maps frame coordinates to world coordinates.

        Raises:
            InvalidFrameError: Unknown frame; the message lists valid names.
        """
        return self._function(frame_name, "pose")

    def frame_position_function(self, frame_name: str) -> ca.Function:
        """Position of a frame's origin in the world.

        Returns:
            ``<frame>_position: q (nq,) -> position (3,) [m]``.

        Raises:
            InvalidFrameError: Unknown frame; the message lists valid names.
        """
        return self._function(frame_name, "position")

    def frame_jacobian_function(self, frame_name: str) -> ca.Function:
        r"""Frame Jacobian with respect to the velocity ``v``, ``LOCAL_WORLD_ALIGNED``.

        .. math::

            \begin{bmatrix} \dot p \\ \omega \end{bmatrix} = J(q)\, v,

        with :math:`\dot p` the velocity of the frame origin and :math:`\omega` the
        angular velocity, both in world axes. For revolute and prismatic joints ``v = dq``
        and the top rows equal :math:`\partial p / \partial q`; for free-flyer,
        planar, spherical and continuous joints ``v`` is Pinocchio's tangent velocity (use
        ``casadi.jacobian`` on :meth:`frame_position_function` for
        :math:`\partial p / \partial q`). Columns of joints that do not move the frame
        are structural zeros.

        Returns:
            ``<frame>_jacobian: q (nq,) -> jacobian (6, nv)``.

        Raises:
            InvalidFrameError: Unknown frame; the message lists valid names.
        """
        return self._function(frame_name, "jacobian")

    def frame_pose(self, frame_name: str, q: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Evaluate :meth:`frame_pose_function` numerically.

        Args:
            frame_name: One of :attr:`frame_names`.
            q: Configuration (nq,), finite.

        Returns:
            ``(position (3,), rotation (3, 3))``.

        Raises:
            InvalidFrameError: Unknown frame.
            InvalidInputError: ``q`` has the wrong shape or is not finite.
        """
        position, rotation = self.frame_pose_function(frame_name)(self._configuration(q))
        return np.array(position, dtype=float).reshape(3), np.array(rotation, dtype=float)

    def frame_position(self, frame_name: str, q: npt.ArrayLike) -> np.ndarray:
        """Evaluate :meth:`frame_position_function` numerically: position (3,) [m].

        Raises:
            InvalidFrameError: Unknown frame.
            InvalidInputError: ``q`` has the wrong shape or is not finite.
        """
        position = self.frame_position_function(frame_name)(self._configuration(q))
        return np.array(position, dtype=float).reshape(3)

    def frame_jacobian(self, frame_name: str, q: npt.ArrayLike) -> np.ndarray:
        """Evaluate :meth:`frame_jacobian_function` numerically: Jacobian (6, nv).

        Raises:
            InvalidFrameError: Unknown frame.
            InvalidInputError: ``q`` has the wrong shape or is not finite.
        """
        jacobian = self.frame_jacobian_function(frame_name)(self._configuration(q))
        return np.array(ca.densify(jacobian), dtype=float)

    def _configuration(self, q: npt.ArrayLike) -> np.ndarray:
        try:
            array = np.asarray(q, dtype=float)
        except (TypeError, ValueError) as error:
            raise InvalidInputError(f"q must be a numeric array, got {q!r}") from error
        if array.ndim == 2 and array.shape[1] == 1:  # CasADi-style column vector
            array = array[:, 0]
        if array.shape != (self.nq,):
            raise InvalidInputError(
                f"q must have shape ({self.nq},) (nq of this model), got shape {array.shape}"
            )
        if not np.all(np.isfinite(array)):
            raise InvalidInputError(f"q must be finite, got {array}")
        return array

    def _frame_id(self, frame_name: str) -> int:
        if isinstance(frame_name, str) and frame_name in self._frame_ids:
            return self._frame_ids[frame_name]
        close = difflib.get_close_matches(str(frame_name), self._frame_ids, n=3)
        hint = f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
        raise InvalidFrameError(
            f"Unknown frame {frame_name!r}.{hint} Valid frames: {', '.join(self._frame_ids)}"
        )

    def _frame_pose_expression(self, frame_id: int) -> tuple[ca.SX, ca.SX]:
        frame = self._model.frames[frame_id]
        joint_rotation = self._joint_rotations[frame.parentJoint]
        position = self._joint_translations[frame.parentJoint] + joint_rotation @ ca.DM(
            frame.placement.translation
        )
        return position, joint_rotation @ ca.DM(frame.placement.rotation)

    def _frame_jacobian_expression(self, frame_id: int) -> ca.SX:
        frame_position, _ = self._frame_pose_expression(frame_id)
        jacobian = ca.SX(6, self.nv)
        for joint_id in self._model.supports[self._model.frames[frame_id].parentJoint]:
            if joint_id == 0:
                continue
            joint = self._model.joints[joint_id]
            rotation = self._joint_rotations[joint_id]
            lever = frame_position - self._joint_translations[joint_id]
            subspace = self._subspaces[joint_id]
            for column in range(joint.nv):
                angular = rotation @ ca.DM(subspace[3:, column])
                # velocity of the frame origin: v_joint + omega x (p_frame - p_joint)
                linear = rotation @ ca.DM(subspace[:3, column]) + ca.cross(angular, lever)
                jacobian[:, joint.idx_v + column] = ca.vertcat(linear, angular)
        return ca.sparsify(jacobian)

    def _function(self, frame_name: str, kind: str) -> ca.Function:
        frame_id = self._frame_id(frame_name)
        key = (frame_name, kind)
        if key not in self._functions:
            if kind == "pose":
                outputs = list(self._frame_pose_expression(frame_id))
                output_names = ["position", "rotation"]
            elif kind == "position":
                outputs = [self._frame_pose_expression(frame_id)[0]]
                output_names = ["position"]
            else:
                outputs = [self._frame_jacobian_expression(frame_id)]
                output_names = ["jacobian"]
            self._functions[key] = ca.Function(
                f"{self._function_stem(frame_name, frame_id)}_{kind}",
                [self._q],
                outputs,
                ["q"],
                output_names,
                dict(FUNCTION_OPTIONS),
            )
        return self._functions[key]

    def _function_stem(self, frame_name: str, frame_id: int) -> str:
        stem = _function_identifier(frame_name)
        clashes = sum(_function_identifier(name) == stem for name in self._frame_ids)
        return stem if clashes == 1 else f"{stem}_{frame_id}"
