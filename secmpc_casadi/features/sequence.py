r"""Features that couple waypoints or bound the configuration: constancy, joint limits."""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np
import numpy.typing as npt

from secmpc_casadi.constraints import Constraint, ConstraintKind, Scope
from secmpc_casadi.exceptions import InvalidInputError
from secmpc_casadi.symbols import Symbols


def constancy(name: str, quantity: Callable[[Symbols], ca.SX], scale: float = 1.0) -> Constraint:
    r"""Running constraint :math:`f(x_k) - f(x_{k-1}) = 0` of the waypoints problem.

    Put it in the running constraints of every phase over which the quantity must stay
    constant, e.g. a relative grasp from grasp to place (paper Sec. "Interdependency of
    waypoint constraints"). An alternative is a shared
    :class:`~secmpc_casadi.problem.ManipulationDof`.

    Args:
        name: constraint name.
        quantity: ``symbols -> column``, e.g. ``lambda s: s.dof("grasp")``.
        scale: row scale.
    """
    return Constraint(
        name,
        ConstraintKind.EQUALITY,
        lambda s: quantity(s) - quantity(s.previous),
        scale,
        Scope.WAYPOINTS,
    )


def joint_limits(
    name: str,
    lower: npt.ArrayLike,
    upper: npt.ArrayLike,
    indices: npt.ArrayLike | None = None,
    scale: float = 1.0,
) -> Constraint:
    r"""Inequalities :math:`l - q_i \le 0` and :math:`q_i - u \le 0` on chosen joints.

    Joint limits of the URDF are already bounds of every sub-problem; use this for
    tighter, task-specific ranges (e.g. a wrist kept away from its limits while pushing).
    """
    lower = np.atleast_1d(np.asarray(lower, dtype=float))
    upper = np.atleast_1d(np.asarray(upper, dtype=float))
    if lower.ndim != 1 or lower.shape != upper.shape:
        raise InvalidInputError(
            f"joint_limits {name!r}: lower {lower.shape} and upper {upper.shape} differ in shape"
        )
    if np.any(np.isnan(lower)) or np.any(np.isnan(upper)) or np.any(lower > upper):
        raise InvalidInputError(f"joint_limits {name!r}: need lower ≤ upper, got {lower}, {upper}")
    selected = None if indices is None else np.atleast_1d(indices).astype(int).tolist()
    if selected is not None and len(selected) != lower.size and lower.size != 1:
        raise InvalidInputError(
            f"joint_limits {name!r}: {lower.size} bounds for {len(selected)} joints {selected}"
        )

    def rows(s: Symbols) -> ca.SX:
        q = s.q if selected is None else s.q[selected]
        size = q.numel()
        if lower.size not in (1, size):
            raise InvalidInputError(f"joint_limits {name!r}: {lower.size} bounds for {size} joints")
        low = np.broadcast_to(lower, (size,))
        high = np.broadcast_to(upper, (size,))
        return ca.vertcat(ca.DM(low) - q, q - ca.DM(high))

    return Constraint(name, ConstraintKind.INEQUALITY, rows, scale, Scope.BOTH)
