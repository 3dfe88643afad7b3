r"""Declarative constraints: a name, a kind, a scale and an expression factory.

A constraint is a small immutable object; a phase is a tuple of them. The factory
receives the symbols of one configuration (a :class:`~secmpc_casadi.symbols.Symbols`)
and returns a CasADi column, so the same constraint can be transcribed into the
waypoints problem (at :math:`x_k`, with :math:`x_{k-1}` as ``symbols.previous``) and
into the short-path problem (at :math:`\xi(t)`, with :math:`\dot\xi(t)` as
``symbols.velocity``).

Convention (paper footnote 1): an equality asks :math:`\phi(x) = 0`, an inequality
:math:`\phi(x) \le 0`; ``scale`` multiplies the rows inside the solver only, violations
are reported in the expression's own units.
"""

from __future__ import annotations

import enum
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import casadi as ca

from secmpc_casadi.exceptions import InvalidInputError, SecMPCError
from secmpc_casadi.symbols import Symbols

Expression = Callable[[Symbols], ca.SX]
"""A constraint's expression factory: symbols of one configuration → CasADi column."""

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


class ConstraintKind(enum.Enum):
    """Equality (φ = 0) or inequality (φ ≤ 0)."""

    EQUALITY = "eq"
    INEQUALITY = "ineq"


class Scope(enum.Enum):
    """Where a constraint is imposed and where it is checked.

    For a **running** constraint:

    Attributes:
        BOTH: waypoints problem (at :math:`x_k`) and short path (at every step).
        WAYPOINTS: waypoints problem only, e.g. constancy between :math:`x_{k-1}` and
            :math:`x_k` (in the short path, manipulation dofs are fixed anyway).
        SHORT_PATH: short path only, e.g. collision avoidance or velocity limits.
        MONITOR: never imposed, only checked at the measured state for phase
            backtracking, e.g. "the tip stays behind the box" while the box moves with
            the push (a static-box model would forbid the push itself).

    Every running constraint except WAYPOINTS ones is monitored at the measured state.

    For a **waypoint** constraint, BOTH (the default) and SHORT_PATH mean imposed in the
    waypoints problem and checked at the measured state when the waypoint is due;
    WAYPOINTS means imposed but not checked (a planning target, such as where the pushing
    tip should end, that the world may stop short of); MONITOR means checked only (such
    as "the pushed box touches its target").
    """

    BOTH = "both"
    WAYPOINTS = "waypoints"
    SHORT_PATH = "short_path"
    MONITOR = "monitor"


def check_name(name: object, what: str) -> str:
    """Return ``name`` if it is an identifier-like string, else raise naming ``what``."""
    if not isinstance(name, str) or not _NAME.match(name):
        raise InvalidInputError(
            f"{what} name must be an identifier (letters, digits, _), got {name!r}"
        )
    return name


@dataclass(frozen=True)
class Constraint:
    """One labelled block of constraint rows.

    Attributes:
        name: identifier used in reports, e.g. ``"stick_tip_touch_red_box"``.
        kind: equality or inequality.
        expression: factory ``symbols -> casadi column``; "no rows" (a 0×1 column) is
            a valid value, e.g. for a constraint inactive in some configuration space.
        scale: positive factor applied to the rows inside the solver (balances units).
        scope: which sub-problems transcribe it when used as a running constraint.
    """

    name: str
    kind: ConstraintKind
    expression: Expression
    scale: float = 1.0
    scope: Scope = Scope.BOTH

    def __post_init__(self) -> None:
        check_name(self.name, "Constraint")
        if not isinstance(self.kind, ConstraintKind):
            raise InvalidInputError(
                f"Constraint {self.name!r}: kind must be a ConstraintKind, got {self.kind!r}"
            )
        if not callable(self.expression):
            raise InvalidInputError(
                f"Constraint {self.name!r}: expression must be callable(symbols), "
                f"got {self.expression!r}"
            )
        if isinstance(self.scale, bool) or not isinstance(self.scale, int | float):
            raise InvalidInputError(
                f"Constraint {self.name!r}: scale must be a number, got {self.scale!r}"
            )
        if not math.isfinite(self.scale):
            raise InvalidInputError(
                f"Constraint {self.name!r}: scale must be finite, got {self.scale!r}"
            )
        if self.scale <= 0:
            raise InvalidInputError(
                f"Constraint {self.name!r}: scale must be positive, got {self.scale!r}"
            )
        if not isinstance(self.scope, Scope):
            raise InvalidInputError(
                f"Constraint {self.name!r}: scope must be a Scope, got {self.scope!r}"
            )

    @property
    def is_equality(self) -> bool:
        return self.kind is ConstraintKind.EQUALITY

    def rows(self, symbols: Symbols) -> ca.SX:
        """The unscaled rows at ``symbols`` as a column; raises naming the constraint."""
        return _column(f"constraint {self.name!r}", self.expression, symbols)


def _column(what: str, expression: Expression, symbols: Symbols) -> ca.SX:
    """``expression(symbols)`` as an SX column; raises naming ``what``."""
    try:
        value = expression(symbols)
    except InvalidInputError as error:
        raise InvalidInputError(f"{what}: {error}") from None
    except SecMPCError:
        raise  # names what is wrong itself (an unknown frame)
    except Exception as error:  # the task's own code failed: say where
        raise InvalidInputError(
            f"{what}: the expression raised {type(error).__name__}: {error}"
        ) from error
    if isinstance(value, int | float):
        value = ca.SX(value)
    if not isinstance(value, ca.SX | ca.DM):
        raise InvalidInputError(
            f"{what}: expression must return a CasADi SX column, got {type(value).__name__}"
        )
    value = ca.SX(value)
    if value.numel() and value.shape[1] != 1:
        if value.shape[0] != 1:
            raise InvalidInputError(
                f"{what}: expression must return a column, got shape {value.shape}"
            )
        value = value.T
    return ca.reshape(value, value.numel(), 1)


@dataclass(frozen=True)
class Cost:
    r"""A least-squares term of the waypoints problem at its phase's waypoint,
    :math:`w \, \|r(x_k)\|^2`: a preference among the waypoints the constraints allow
    (e.g. "push at the target's centre where the arm can"), never a requirement.

    Attributes:
        name: identifier, e.g. ``"aim_at_green_box"``.
        expression: factory ``symbols -> casadi column`` r (as a constraint's).
        weight: w ≥ 0, in the units of the waypoints problem's cost (its step cost
            ‖q_k − q_{k−1}‖² is in rad²).
    """

    name: str
    expression: Expression
    weight: float

    def __post_init__(self) -> None:
        check_name(self.name, "Cost")
        if not callable(self.expression):
            raise InvalidInputError(
                f"Cost {self.name!r}: expression must be callable(symbols), got {self.expression!r}"
            )
        weight = self.weight
        if isinstance(weight, bool) or not isinstance(weight, int | float):
            raise InvalidInputError(f"Cost {self.name!r}: weight must be a number, got {weight!r}")
        if not (math.isfinite(weight) and weight >= 0):
            raise InvalidInputError(
                f"Cost {self.name!r}: weight must be finite and ≥ 0, got {weight!r}"
            )

    def rows(self, symbols: Symbols) -> ca.SX:
        """r at ``symbols`` as a column; raises naming the cost."""
        return _column(f"cost {self.name!r}", self.expression, symbols)


def cost(name: str, expression: Expression, weight: float) -> Cost:
    """Shorthand for ``Cost(name, expression, weight)``."""
    return Cost(name, expression, weight)


def equality(name: str, expression: Expression, scale: float = 1.0, scope: Scope = Scope.BOTH):
    """Shorthand for ``Constraint(name, ConstraintKind.EQUALITY, expression, ...)``."""
    return Constraint(name, ConstraintKind.EQUALITY, expression, scale, scope)


def inequality(name: str, expression: Expression, scale: float = 1.0, scope: Scope = Scope.BOTH):
    """Shorthand for ``Constraint(name, ConstraintKind.INEQUALITY, expression, ...)``."""
    return Constraint(name, ConstraintKind.INEQUALITY, expression, scale, scope)


def check_unique(items: Sequence, where: str, kind: type = Constraint) -> tuple:
    """Return the items (:class:`Constraint`, or ``kind``, e.g. :class:`Cost`) as a tuple;
    raise if one is not a ``kind`` or two share a name."""
    noun = kind.__name__
    if isinstance(items, kind) or not isinstance(items, Sequence):
        raise InvalidInputError(f"{where}: expected a sequence of {noun}, got {items!r}")
    items = tuple(items)
    for item in items:
        if not isinstance(item, kind):
            raise InvalidInputError(f"{where}: expected {noun} objects, got {item!r}")
    names = [item.name for item in items]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise InvalidInputError(f"{where}: duplicate {noun.lower()} names {duplicates}")
    return items
