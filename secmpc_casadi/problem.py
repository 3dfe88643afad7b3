r"""A sequence-of-constraints problem: configuration space, parameters and phases.

Paper notation: the configuration :math:`x = (q, d)` holds the robot dofs ``q`` (of a
:class:`~secmpc_casadi.kinematics.Kinematics`) and the manipulation dofs ``d`` (named
:class:`ManipulationDof` blocks, e.g. a final push placement or a relative grasp). A
task is :math:`(\hat\phi_{1:K}, \bar\phi_{1:K})`: phase :math:`k` (1-based, as in the
paper) has waypoint constraints :math:`\hat\phi_k(x_k)` and running constraints
:math:`\bar\phi_k` that hold while moving from :math:`x_{k-1}` to :math:`x_k`.

Everything measured each cycle (object poses, targets, obstacles) is a named
:class:`Parameter`; the robot state and the home pose are passed separately by the
solvers. A problem is only a statement: :mod:`secmpc_casadi.waypoints` and the short
path transcribe it, and :meth:`SequenceProblem.waypoint_function` /
:meth:`SequenceProblem.running_function` give each phase's rows as named
:class:`casadi.Function` objects that both the solvers and the MPC's checks call.

Manipulation dofs and the timing/short-path problems: ``d`` is decided by the
waypoints problem only; the timing and short-path problems move the robot dofs ``q``
and read ``d`` as a parameter (the waypoint solution of the phase).
"""

from __future__ import annotations

import enum
import math
import reprlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
import numpy.typing as npt

from secmpc_casadi.constraints import Constraint, Cost, Scope, check_name, check_unique
from secmpc_casadi.exceptions import InvalidInputError
from secmpc_casadi.kinematics import FUNCTION_OPTIONS, Kinematics
from secmpc_casadi.numeric import NumericFunction
from secmpc_casadi.symbols import Role, Symbols
from secmpc_casadi.vector_layout import VectorBlock, VectorLayout


def _vector(value: npt.ArrayLike | None, size: int, default: float, what: str) -> np.ndarray:
    if value is None:
        return np.full(size, default)
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{what} must be numbers, got {value!r}") from None
    if array.ndim == 0:
        array = np.full(size, float(array))
    if array.shape != (size,):
        raise InvalidInputError(f"{what} must have shape ({size},), got {array.shape}")
    if np.any(np.isnan(array)):
        raise InvalidInputError(f"{what} contains NaN: {array}")
    return array


def _items(values: Any, kind: type, what: str) -> tuple:
    """``values`` as a tuple of ``kind`` objects, or raise naming ``what``."""
    if isinstance(values, kind) or not isinstance(values, Sequence) or isinstance(values, str):
        raise InvalidInputError(
            f"{what} must be a sequence of {kind.__name__} objects, got {values!r}"
        )
    for value in values:
        if not isinstance(value, kind):
            raise InvalidInputError(f"{what} must be {kind.__name__} objects, got {value!r}")
    return tuple(values)


@dataclass(frozen=True)
class ManipulationDof:
    """A named block of manipulation dofs, part of every waypoint.

    Attributes:
        name: identifier, read in expressions with ``symbols.dof(name)``.
        size: number of entries.
        lower, upper: bounds (scalars or (size,)), ±inf allowed.
        initial: first guess (default: midpoint of finite bounds, else 0).
        shared: one decision variable for all waypoints (constancy by sharing, paper
            Sec. "Interdependency"); with ``False`` each waypoint has its own copy and
            constancy is imposed with :func:`secmpc_casadi.features.constancy`.
        proximal_weight: weight of the waypoints problem's proximal term pulling this
            block towards the previous cycle's value (``None``: the solver's
            ``dof_proximal_weight``). Raise it for dofs the constraints leave nearly
            free, e.g. a push direction once the box reaches its placement.
    """

    name: str
    size: int
    lower: Any = -math.inf
    upper: Any = math.inf
    initial: Any = None
    shared: bool = True
    proximal_weight: float | None = None

    def __post_init__(self) -> None:
        check_name(self.name, "ManipulationDof")
        if self.proximal_weight is not None and not (
            isinstance(self.proximal_weight, int | float)
            and math.isfinite(self.proximal_weight)
            and self.proximal_weight >= 0
        ):
            raise InvalidInputError(
                f"ManipulationDof {self.name!r}: proximal_weight must be None or ≥ 0, "
                f"got {self.proximal_weight!r}"
            )
        if isinstance(self.size, bool) or not isinstance(self.size, int) or self.size < 1:
            raise InvalidInputError(f"ManipulationDof {self.name!r}: size must be ≥ 1")
        if not isinstance(self.shared, bool):
            raise InvalidInputError(
                f"ManipulationDof {self.name!r}: shared must be True or False, got {self.shared!r}"
            )
        lower = _vector(self.lower, self.size, -math.inf, f"dof {self.name!r} lower")
        upper = _vector(self.upper, self.size, math.inf, f"dof {self.name!r} upper")
        if np.any(lower > upper):
            raise InvalidInputError(
                f"ManipulationDof {self.name!r}: lower {lower} exceeds upper {upper}"
            )
        if np.any(lower == math.inf) or np.any(upper == -math.inf):
            raise InvalidInputError(
                f"ManipulationDof {self.name!r}: bounds [{lower}, {upper}] leave no finite value"
            )
        finite = np.isfinite(lower) & np.isfinite(upper)
        midpoint = np.zeros(self.size)
        midpoint[finite] = 0.5 * (lower[finite] + upper[finite])
        midpoint = np.clip(midpoint, lower, upper)
        initial = (
            midpoint
            if self.initial is None
            else _vector(self.initial, self.size, 0.0, f"dof {self.name!r} initial")
        )
        if not np.all(np.isfinite(initial)):
            raise InvalidInputError(f"ManipulationDof {self.name!r}: initial {initial} not finite")
        if np.any(initial < lower) or np.any(initial > upper):
            raise InvalidInputError(
                f"ManipulationDof {self.name!r}: initial {initial} outside [{lower}, {upper}]"
            )
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)
        object.__setattr__(self, "initial", initial)


@dataclass(frozen=True)
class Parameter:
    """A named quantity measured each cycle, e.g. a box pose (x, y, z, yaw).

    Attributes:
        name: identifier, read in expressions with ``symbols.param(name)``.
        size: number of entries.
        description: what the entries mean, with units (shown in error messages).
    """

    name: str
    size: int
    description: str = ""

    def __post_init__(self) -> None:
        check_name(self.name, "Parameter")
        if isinstance(self.size, bool) or not isinstance(self.size, int) or self.size < 1:
            raise InvalidInputError(f"Parameter {self.name!r}: size must be ≥ 1")


class GripperAction(enum.Enum):
    """What the gripper does while a phase is active (the cycle reports it as a
    command; the robot's gripper controller executes it)."""

    OPEN = "open"
    CLOSE = "close"


@dataclass(frozen=True)
class Phase:
    """Phase k of a sequence: waypoint constraints φ̂_k and running constraints φ̄_k.

    Attributes:
        name: identifier used in reports (e.g. ``"pre_push"``).
        waypoint: constraints on x_k (at least one row is required). Those with
            ``Scope.MONITOR`` are not solved for, only part of the check whether the
            waypoint was reached (e.g. "the pushed box touches its target"); those with
            ``Scope.WAYPOINTS`` are solved for but not checked (see
            :class:`~secmpc_casadi.constraints.Scope`).
        running: constraints while moving from x_{k-1} to x_k.
        gripper: the gripper action while moving from x_{k-1} to x_k (``None``: the
            task has no gripper, or leaves it as it is). A grasp closes in the phase
            after the grasp waypoint: reaching x_k with the hand around the object is
            what makes closing sensible.
        costs: least-squares terms the waypoints problem adds at x_k
            (:class:`~secmpc_casadi.constraints.Cost`): preferences among the
            waypoints the constraints allow.
    """

    name: str
    waypoint: Sequence[Constraint]
    running: Sequence[Constraint] = field(default_factory=tuple)
    gripper: GripperAction | None = None
    costs: Sequence[Cost] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        check_name(self.name, "Phase")
        if self.gripper is not None and not isinstance(self.gripper, GripperAction):
            try:
                object.__setattr__(self, "gripper", GripperAction(self.gripper))
            except ValueError:
                raise InvalidInputError(
                    f"phase {self.name!r}: gripper must be None, 'open' or 'close', "
                    f"got {self.gripper!r}"
                ) from None
        waypoint = check_unique(self.waypoint, f"phase {self.name!r} waypoint")
        running = check_unique(self.running, f"phase {self.name!r} running")
        if not any(c.scope is not Scope.MONITOR for c in waypoint):
            raise InvalidInputError(
                f"phase {self.name!r} has no waypoint constraint (monitor-only ones are "
                "checked, not solved for)"
            )
        object.__setattr__(self, "waypoint", waypoint)
        object.__setattr__(self, "running", running)
        costs = check_unique(self.costs, f"phase {self.name!r} costs", Cost)
        object.__setattr__(self, "costs", costs)


EVERY_PHASE = "every phase"


@dataclass(frozen=True)
class RowLabel:
    """Where a constraint row comes from (for reports); phase 0 is "every phase"."""

    phase: int
    phase_name: str
    role: Role
    constraint: str
    equality: bool
    scale: float

    def __post_init__(self) -> None:
        # Formatted once: the cycle names its worst row several times per period.
        where = f"phase {self.phase}" if self.phase else EVERY_PHASE
        object.__setattr__(self, "_text", f"{where} {self.role.family}: {self.constraint}")

    def __str__(self) -> str:
        return self._text


class SequenceProblem:
    """A task: configuration space, parameters and K phases.

    Args:
        name: identifier (prefix of generated solvers).
        kinematics: robot dofs and frames.
        phases: the K phases in order.
        dofs: manipulation dofs.
        parameters: quantities measured each cycle.
        home: home pose q_home (nq,) [default: ``kinematics.neutral()``].
        joint_limit_margin: distance kept from joint limits [rad or m].
        running: running constraints of every phase (e.g. collision avoidance with
            obstacles): imposed in the waypoints problem at every x_k and once per step in
            the short path, but never monitored for backtracking (going back a phase
            cannot repair a constraint that holds in all of them).
        dof_guess: optional ``parameters -> {dof name: value}`` heuristic giving the
            first guess of manipulation dofs from the measured scene (e.g. a push
            direction from the box to the target); used on cold starts and re-seeds.
        gripper_when_done: the gripper action once the last waypoint is reached (e.g.
            release a placed object); ``None`` keeps the last phase's.

    Raises:
        InvalidInputError: duplicate names, an empty phase, wrong shapes, an unknown
            frame, dof or parameter in an expression, or an expression that is not a
            column; the message names the phase and constraint.
    """

    def __init__(
        self,
        name: str,
        kinematics: Kinematics,
        phases: Sequence[Phase],
        *,
        dofs: Sequence[ManipulationDof] = (),
        parameters: Sequence[Parameter] = (),
        home: npt.ArrayLike | None = None,
        joint_limit_margin: float = 0.0,
        running: Sequence[Constraint] = (),
        dof_guess: Callable[[Mapping[str, np.ndarray]], Mapping[str, Any]] | None = None,
        gripper_when_done: GripperAction | str | None = None,
    ) -> None:
        self.name = check_name(name, "Problem")
        try:
            self.gripper_when_done = (
                None if gripper_when_done is None else GripperAction(gripper_when_done)
            )
        except ValueError:
            raise InvalidInputError(
                f"gripper_when_done must be None, 'open' or 'close', got {gripper_when_done!r}"
            ) from None
        if dof_guess is not None and not callable(dof_guess):
            raise InvalidInputError(f"dof_guess must be callable, got {dof_guess!r}")
        self._dof_guess = dof_guess
        if not isinstance(kinematics, Kinematics):
            raise InvalidInputError(f"kinematics must be a Kinematics, got {kinematics!r}")
        self.kinematics = kinematics
        self.phases = _items(phases, Phase, "phases")
        if not self.phases:
            raise InvalidInputError("a problem needs at least one phase")
        self.dofs = _items(dofs, ManipulationDof, "dofs")
        self.parameters = _items(parameters, Parameter, "parameters")
        self.running = check_unique(running, "problem running")
        for constraint in self.running:
            if constraint.scope is Scope.MONITOR:
                raise InvalidInputError(
                    f"problem running constraint {constraint.name!r}: constraints of every "
                    "phase are never monitored; Scope.MONITOR belongs in a phase"
                )
        common = {c.name for c in self.running}
        for phase in self.phases:
            clash = sorted(common & {c.name for c in phase.running})
            if clash:
                raise InvalidInputError(
                    f"phase {phase.name!r} running constraints {clash} clash with the "
                    "problem's running constraints"
                )
        for what, items in (
            ("phase", self.phases),
            ("manipulation dof", self.dofs),
            ("parameter", self.parameters),
        ):
            names = [item.name for item in items]
            duplicates = sorted({n for n in names if names.count(n) > 1})
            if duplicates:
                raise InvalidInputError(f"duplicate {what} names: {duplicates}")
        self.nq = kinematics.nq
        self.home = (
            _vector(home, self.nq, 0.0, "home") if home is not None else kinematics.neutral()
        )
        if not np.all(np.isfinite(self.home)):
            raise InvalidInputError(f"home must be finite, got {self.home}")
        if isinstance(joint_limit_margin, bool) or not isinstance(
            joint_limit_margin, int | float | np.floating
        ):
            raise InvalidInputError(
                f"joint_limit_margin must be a number ≥ 0, got {joint_limit_margin!r}"
            )
        if not (math.isfinite(joint_limit_margin) and joint_limit_margin >= 0):
            raise InvalidInputError(f"joint_limit_margin must be ≥ 0, got {joint_limit_margin}")
        self.q_lower = kinematics.lower_limits + joint_limit_margin
        self.q_upper = kinematics.upper_limits - joint_limit_margin
        if np.any(self.q_lower > self.q_upper):
            raise InvalidInputError(
                f"joint_limit_margin={joint_limit_margin} leaves no room inside the joint limits"
            )
        self._dof_slices: dict[str, slice] = {}
        offset = 0
        for dof in self.dofs:
            self._dof_slices[dof.name] = slice(offset, offset + dof.size)
            offset += dof.size
        self.ndof = offset
        self._parameter_slices: dict[str, slice] = {}
        self._parameters_by_name = {parameter.name: parameter for parameter in self.parameters}
        offset = 0
        for parameter in self.parameters:
            self._parameter_slices[parameter.name] = slice(offset, offset + parameter.size)
            offset += parameter.size
        self.nparam = offset
        self._functions: dict[tuple, tuple[ca.Function, tuple[RowLabel, ...]]] = {}
        self._cost_functions: dict[int, ca.Function | None] = {}
        self._numeric: dict[tuple, NumericFunction] = {}
        self._equality: dict[tuple, np.ndarray] = {}  # (k, role) → equality mask of its rows
        for k in range(1, self.num_phases + 1):  # build now: bad specifications fail early
            self.waypoint_function(k)
            self.waypoint_function(k, monitored=True)
            self.running_function(k, Scope.WAYPOINTS)
            self.running_function(k, Scope.SHORT_PATH)
            self.running_function(k, Scope.MONITOR)
            self.waypoint_cost_function(k)
        self.common_running_function()

    @property
    def num_phases(self) -> int:
        """K, the number of phases (and waypoints)."""
        return len(self.phases)

    def gripper(self, phase: int) -> GripperAction | None:
        """The gripper action while ``phase`` is active (K + 1: once done)."""
        if phase > self.num_phases:
            last = self.phases[-1].gripper
            return last if self.gripper_when_done is None else self.gripper_when_done
        return self.phases[self.check_phase(phase) - 1].gripper

    @property
    def dof_lower(self) -> np.ndarray:
        return np.concatenate([d.lower for d in self.dofs]) if self.dofs else np.zeros(0)

    @property
    def dof_upper(self) -> np.ndarray:
        return np.concatenate([d.upper for d in self.dofs]) if self.dofs else np.zeros(0)

    @property
    def dof_initial(self) -> np.ndarray:
        return np.concatenate([d.initial for d in self.dofs]) if self.dofs else np.zeros(0)

    def dof_proximal_weights(self, default: float) -> np.ndarray:
        """Per-entry proximal weights (ndof,), ``default`` where a block sets none."""
        if not self.dofs:
            return np.zeros(0)
        return np.concatenate(
            [
                np.full(d.size, default if d.proximal_weight is None else d.proximal_weight)
                for d in self.dofs
            ]
        )

    @property
    def shared_dof_mask(self) -> np.ndarray:
        """Boolean (ndof,): entries that are one variable across all waypoints."""
        if not self.dofs:
            return np.zeros(0, dtype=bool)
        return np.concatenate([np.full(d.size, d.shared) for d in self.dofs])

    def dof_slice(self, name: str) -> slice:
        """Entries of dof block ``name`` in the dofs vector."""
        if name not in self._dof_slices:
            raise InvalidInputError(
                f"unknown manipulation dof {name!r}; valid: {sorted(self._dof_slices)}"
            )
        return self._dof_slices[name]

    def split_dofs(self, dofs: Any) -> dict[str, Any]:
        return {name: dofs[s] for name, s in self._dof_slices.items()}

    def split_parameters(self, parameters: Any) -> dict[str, Any]:
        return {name: parameters[s] for name, s in self._parameter_slices.items()}

    def parameter_layout(self) -> VectorLayout:
        """Blocks of the packed parameter vector (:meth:`parameter_vector`): each
        :class:`Parameter`'s name, index range and description."""
        blocks = []
        for parameter in self.parameters:
            where = self._parameter_slices[parameter.name]  # what parameter_vector fills
            blocks.append(
                VectorBlock(
                    parameter.name,
                    where.start,
                    where.stop,
                    (parameter.size,),
                    parameter.description,
                )
            )
        return VectorLayout(blocks)

    def parameter_vector(self, values: Mapping[str, npt.ArrayLike]) -> np.ndarray:
        """Pack measured parameters into one vector, checking names, shapes and finiteness.

        Raises:
            InvalidInputError: a missing or unknown name, a wrong size, NaN or inf.
        """
        if not isinstance(values, Mapping):
            raise InvalidInputError(f"parameters must be a mapping name -> array, got {values!r}")
        if values.keys() != self._parameters_by_name.keys():
            expected = set(self._parameters_by_name)
            missing = sorted(expected - set(values))
            unknown = sorted(set(values) - expected)
            raise InvalidInputError(
                f"{self.name}: parameters missing {missing}, unknown {unknown}; "
                f"expected {sorted(expected)}"
            )
        # Every cycle packs its parameters: convert them all and check the whole vector
        # once; only a bad one takes the loop of check_parameter, which names it.
        vector = np.empty(self.nparam)
        try:
            for parameter in self.parameters:
                array = np.asarray(values[parameter.name], dtype=float).ravel()
                if array.shape != (parameter.size,):
                    break
                vector[self._parameter_slices[parameter.name]] = array
            else:
                if np.isfinite(vector).all():
                    return vector
        except (TypeError, ValueError):
            pass
        for parameter in self.parameters:
            value = self.check_parameter(parameter.name, values[parameter.name])
            vector[self._parameter_slices[parameter.name]] = value
        return vector

    def check_parameter(self, name: str, value: npt.ArrayLike) -> np.ndarray:
        """Return the measured parameter ``name`` as a finite flat array of its size, or
        raise naming it (and listing the valid names when it is unknown)."""
        parameter = self._parameters_by_name.get(name)
        if parameter is None:
            raise InvalidInputError(
                f"unknown parameter {name!r}; valid: {sorted(p.name for p in self.parameters)}"
            )
        try:
            array = np.asarray(value, dtype=float).ravel()
        except (TypeError, ValueError):
            raise InvalidInputError(f"parameter {name!r} must be numbers, got {value!r}") from None
        if array.shape != (parameter.size,):
            detail = f" ({parameter.description})" if parameter.description else ""
            raise InvalidInputError(
                f"parameter {name!r}{detail} must have {parameter.size} entries, "
                f"got shape {np.shape(value)}"
            )
        if not np.isfinite(array).all():
            raise InvalidInputError(f"parameter {name!r} is not finite: {array}")
        return array

    def guess_dofs(self, parameter_vector: np.ndarray) -> np.ndarray:
        """First guess of the manipulation dofs for a scene, clipped to their bounds."""
        if self._dof_guess is None:
            return self.dof_initial
        values = self._dof_guess(self.split_parameters(np.asarray(parameter_vector)))
        return np.clip(self.dof_vector(values), self.dof_lower, self.dof_upper)

    def check_configuration(self, q: npt.ArrayLike, what: str = "q") -> np.ndarray:
        """Return q as a finite (nq,) array or raise naming ``what``."""
        try:
            array = np.asarray(q, dtype=float)
        except (TypeError, ValueError):
            shown = reprlib.repr(q).replace("\n", " ")
            raise InvalidInputError(f"{what} must be {self.nq} numbers, got {shown}") from None
        if array.shape != (self.nq,):
            raise InvalidInputError(f"{what} must have shape ({self.nq},), got {array.shape}")
        if not np.isfinite(array).all():
            raise InvalidInputError(f"{what} is not finite: {array}")
        return array

    def dof_vector(self, values: Mapping[str, npt.ArrayLike] | npt.ArrayLike) -> np.ndarray:
        """Pack manipulation dof values (a mapping name -> array, or a flat array)."""
        if isinstance(values, Mapping):
            vector = self.dof_initial.copy()
            for name, value in values.items():
                try:
                    block = np.asarray(value, dtype=float).ravel()
                except (TypeError, ValueError):
                    raise InvalidInputError(
                        f"dof {name!r} must be numbers, got {value!r}"
                    ) from None
                s = self.dof_slice(name)
                if block.size != s.stop - s.start:
                    raise InvalidInputError(
                        f"dof {name!r} must have {s.stop - s.start} entries, got {block.size}"
                    )
                vector[s] = block
        else:
            try:
                vector = np.asarray(values, dtype=float).ravel()
            except (TypeError, ValueError):
                raise InvalidInputError(f"dofs must be numbers, got {values!r}") from None
            if vector.shape != (self.ndof,):
                raise InvalidInputError(f"dofs must have {self.ndof} entries, got {vector.size}")
        if not np.all(np.isfinite(vector)):
            raise InvalidInputError(f"manipulation dofs are not finite: {vector}")
        return vector

    # -- transcription of the phases into named functions ---------------------------------

    def _symbols(self, where: str, **extra) -> tuple[list[ca.SX], Symbols]:
        q = ca.SX.sym("q", self.nq)
        dofs = ca.SX.sym("dofs", self.ndof)
        parameters = ca.SX.sym("parameters", self.nparam)
        symbols = Symbols(
            self.kinematics,
            q,
            self.split_dofs(dofs),
            self.split_parameters(parameters),
            where=where,
            **extra,
        )
        return [q, dofs, parameters], symbols

    def _rows(
        self, constraints: Sequence[Constraint], symbols: Symbols, k: int, role: Role
    ) -> tuple[ca.SX, tuple[RowLabel, ...]]:
        blocks, labels = [], []
        phase_name = self.phases[k - 1].name if k else EVERY_PHASE
        for constraint in constraints:
            where = f"phase {k} ({phase_name}) {role.family}"
            symbols.where = f"{where}: {constraint.name}"
            try:
                rows = constraint.rows(symbols)
            except InvalidInputError as error:
                raise InvalidInputError(f"{where}: {error}") from None
            blocks.append(rows)
            label = RowLabel(
                k, phase_name, role, constraint.name, constraint.is_equality, constraint.scale
            )
            labels.extend([label] * rows.numel())
        return (ca.vertcat(*blocks) if blocks else ca.SX(0, 1)), tuple(labels)

    def check_phase(self, k: int) -> int:
        """Return ``k`` if it is a phase of this problem (1..K), else raise."""
        if not (isinstance(k, int | np.integer) and 1 <= k <= self.num_phases):
            raise InvalidInputError(f"phase must be in 1..{self.num_phases}, got {k!r}")
        return int(k)

    def waypoint_function(self, k: int, monitored: bool = False) -> ca.Function:
        """φ̂_k as ``<name>_phase<k>_waypoint: (q, dofs, parameters) -> rows``, unscaled.

        The waypoints problem imposes the rows without ``Scope.MONITOR``
        (:attr:`Role.WAYPOINT`); with ``monitored`` the function has every row, as the
        cycle's waypoint check uses (:attr:`Role.WAYPOINT_CHECK`).
        """
        return self.function(k, Role.WAYPOINT_CHECK if monitored else Role.WAYPOINT)

    def waypoint_cost_function(self, k: int) -> ca.Function | None:
        """The costs of phase ``k`` at x_k as ``<name>_phase<k>_waypoint_cost: (q, dofs,
        parameters) -> cost``, Σ_c w_c ‖r_c‖² (``None`` when the phase has none)."""
        self.check_phase(k)
        if k not in self._cost_functions:
            phase = self.phases[k - 1]
            function = None
            if phase.costs:
                stem = f"{self.name}_phase{k}_waypoint_cost"
                inputs, symbols = self._symbols(stem)
                total = ca.SX(0)
                for item in phase.costs:
                    symbols.where = f"phase {k} ({phase.name}) costs: {item.name}"
                    try:
                        rows = item.rows(symbols)
                    except InvalidInputError as error:
                        raise InvalidInputError(f"phase {k} ({phase.name}): {error}") from None
                    total += item.weight * ca.sumsqr(rows)
                names = ["q", "dofs", "parameters"]
                function = ca.Function(
                    stem, inputs, [total], names, ["cost"], dict(FUNCTION_OPTIONS)
                )
            self._cost_functions[k] = function
        return self._cost_functions[k]

    def running_function(self, k: int, scope: Scope) -> ca.Function:
        """φ̄_k rows transcribed for ``scope``, unscaled.

        WAYPOINTS (rows imposed in the waypoints problem, :attr:`Role.RUNNING_WAYPOINTS`):
        ``(q_previous, dofs_previous, q, dofs, parameters) -> rows``;
        SHORT_PATH (rows imposed at each short-path step, :attr:`Role.RUNNING_SHORT_PATH`)
        and MONITOR (rows checked at the measured state, every scope but WAYPOINTS,
        :attr:`Role.RUNNING_CHECK`): ``(q, velocity, dofs, parameters) -> rows``.
        """
        roles = {
            Scope.WAYPOINTS: Role.RUNNING_WAYPOINTS,
            Scope.SHORT_PATH: Role.RUNNING_SHORT_PATH,
            Scope.MONITOR: Role.RUNNING_CHECK,
        }
        if scope not in roles:
            raise InvalidInputError(
                "running_function needs Scope.WAYPOINTS, Scope.SHORT_PATH or Scope.MONITOR"
            )
        return self.function(k, roles[scope])

    def function(self, k: int, role: Role | str) -> ca.Function:
        """The rows of phase ``k`` (0 for :attr:`Role.COMMON_SHORT_PATH`) with ``role``."""
        return self._phase_function(k, Role(role))[0]

    def numeric_function(self, k: int, role: Role | str) -> NumericFunction:
        """:meth:`function` ``(k, role)`` for numeric evaluation at the cost of a C call
        (see :mod:`secmpc_casadi.numeric`), built once."""
        key = (k, Role(role))
        if key not in self._numeric:
            self._numeric[key] = NumericFunction(self.function(k, role))
        return self._numeric[key]

    def row_labels(self, k: int, role: Role | str) -> tuple[RowLabel, ...]:
        """Labels of the rows of :meth:`function` ``(k, role)``, e.g. of
        :meth:`waypoint_function` with :attr:`Role.WAYPOINT`."""
        return self._phase_function(k, Role(role))[1]

    def common_running_function(self) -> ca.Function:
        """The problem's running constraints of every phase for the short path,
        ``<name>_common_running: (q, velocity, dofs, parameters) -> rows``; labels via
        ``row_labels(0, Role.COMMON_SHORT_PATH)``."""
        return self.function(0, Role.COMMON_SHORT_PATH)

    def _phase_function(self, k: int, role: Role) -> tuple[ca.Function, tuple[RowLabel, ...]]:
        if role is not Role.COMMON_SHORT_PATH:
            self.check_phase(k)
        key = (k, role)
        if key in self._functions:
            return self._functions[key]
        velocity = ca.SX.sym("velocity", self.nq)
        state_names = ["q", "velocity", "dofs", "parameters"]
        if role is Role.COMMON_SHORT_PATH:
            stem = f"{self.name}_common_running"
            inputs, symbols = self._symbols(stem, velocity=velocity)
            constraints = [c for c in self.running if c.scope is not Scope.WAYPOINTS]
            rows, labels = self._rows(constraints, symbols, 0, role)
            inputs, names = [inputs[0], velocity, inputs[1], inputs[2]], state_names
        elif role in (Role.WAYPOINT, Role.WAYPOINT_CHECK):
            phase = self.phases[k - 1]
            stem = f"{self.name}_phase{k}_{role.value}"
            inputs, symbols = self._symbols(stem)
            skipped = Scope.WAYPOINTS if role is Role.WAYPOINT_CHECK else Scope.MONITOR
            constraints = [c for c in phase.waypoint if c.scope is not skipped]
            rows, labels = self._rows(constraints, symbols, k, role)
            if rows.numel() == 0 and role is Role.WAYPOINT:
                raise InvalidInputError(
                    f"phase {k} ({phase.name}) waypoint constraints have no rows"
                )
            names = ["q", "dofs", "parameters"]
        elif role is Role.RUNNING_WAYPOINTS:
            phase = self.phases[k - 1]
            stem = f"{self.name}_phase{k}_{role.value}"
            previous_inputs, previous = self._symbols(stem)
            inputs, symbols = self._symbols(stem, previous=previous)
            constraints = [
                c
                for c in (*phase.running, *self.running)
                if c.scope in (Scope.BOTH, Scope.WAYPOINTS)
            ]
            rows, labels = self._rows(constraints, symbols, k, role)
            inputs = previous_inputs[:2] + inputs[:2] + [inputs[2]]
            # One parameter vector: the previous configuration's symbols read the same one.
            rows = ca.substitute(rows, previous_inputs[2], inputs[4])
            names = ["q_previous", "dofs_previous", "q", "dofs", "parameters"]
        else:
            phase = self.phases[k - 1]
            stem = f"{self.name}_phase{k}_{role.value}"
            inputs, symbols = self._symbols(stem, velocity=velocity)
            excluded = (
                (Scope.WAYPOINTS,)
                if role is Role.RUNNING_CHECK
                else (Scope.WAYPOINTS, Scope.MONITOR)
            )
            constraints = [c for c in phase.running if c.scope not in excluded]
            rows, labels = self._rows(constraints, symbols, k, role)
            inputs, names = [inputs[0], velocity, inputs[1], inputs[2]], state_names
        function = ca.Function(stem, inputs, [rows], names, ["rows"], dict(FUNCTION_OPTIONS))
        self._functions[key] = (function, labels)
        return self._functions[key]

    def violations(
        self, k: int, role: Role | str, rows: npt.ArrayLike
    ) -> tuple[float, float, str | None, float]:
        """Max equality and inequality violation of a phase's rows, and the worst row.

        Returns:
            ``(max_eq, max_ineq, worst_label, worst_value)``; label ``None`` if no rows.
        """
        return row_violations(self.row_labels(k, role), rows, self._equality_mask(k, role))

    def largest_violation(self, k: int, role: Role | str, rows: npt.ArrayLike) -> float:
        """The largest violation of a phase's rows, ``max(max_eq, max_ineq)`` of
        :meth:`violations` (0 without rows, inf for a row that is not finite), without
        naming the worst row."""
        rows = np.asarray(rows, dtype=float).ravel()
        if rows.size == 0:
            return 0.0
        return float(_row_violation(rows, self._equality_mask(k, role)).max())

    def _equality_mask(self, k: int, role: Role | str) -> np.ndarray:
        """Which of a phase's rows are equalities (kept: the cycle checks rows every
        period)."""
        key = (k, Role(role))
        equality = self._equality.get(key)
        if equality is None:
            labels = self.row_labels(k, role)
            equality = self._equality[key] = np.array([lb.equality for lb in labels], bool)
        return equality


def row_violations(
    labels: Sequence[RowLabel], rows: npt.ArrayLike, equality: np.ndarray | None = None
) -> tuple[float, float, str | None, float]:
    """Max equality (|φ|) and inequality (max(φ, 0)) violation and the worst row's label.

    ``equality``: which rows are equalities, when the caller keeps it (else read from
    the labels)."""
    rows = np.asarray(rows, dtype=float).ravel()
    if rows.size == 0:
        return 0.0, 0.0, None, 0.0
    if equality is None:
        equality = np.array([label.equality for label in labels], dtype=bool)
    violation = _row_violation(rows, equality)
    worst = int(np.argmax(violation))
    top = float(violation[worst])
    # The worst row's kind has the largest violation; only the other kind needs a max
    # (this runs several times per control cycle).
    others = violation[~equality] if equality[worst] else violation[equality]
    other = float(others.max()) if others.size else 0.0
    max_eq, max_ineq = (top, other) if equality[worst] else (other, top)
    return max_eq, max_ineq, str(labels[worst]), top


def _row_violation(rows: np.ndarray, equality: np.ndarray) -> np.ndarray:
    """Each row's violation: |φ| for an equality, max(φ, 0) for an inequality, inf where
    it is not finite."""
    violation = np.where(equality, np.abs(rows), np.maximum(rows, 0.0))
    return np.where(np.isfinite(violation), violation, np.inf)
