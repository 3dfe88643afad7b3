r"""A Lagrangian Hessian assembled from small blocks, each made positive definite.

An SQP needs a positive definite QP Hessian. When the Lagrangian is a sum of terms
that each depend on a few decision variables,

.. math::  L(z) = \sum_b L_b(y_b),\quad y_b = J_b z + c_b, \qquad
           \nabla^2 L = \sum_b J_b^\top \, \nabla^2_{y} L_b \, J_b,

shifting every block by just enough to make it positive definite,

.. math::  H_b = \nabla^2_y L_b + \max(0,\ \epsilon - \lambda_{\min}(\nabla^2_y L_b))\, I,

gives a positive semi-definite sum (positive definite when the J_b together have full
column rank) that equals the exact Hessian wherever the blocks are convex. It replaces CasADi's
``convexify_strategy="eigen-clip"``, whose eigen-decomposition of the whole (here
connected, hence dense) Hessian does not converge beyond about 20 variables
(``sqpmethod`` then fails before its first QP; see ``docs/solvers.md``).

:math:`\lambda_{\min}` is symbolic, so the generated solver contains it: in closed
form for blocks of 1 to 3 variables (the trigonometric solution of the characteristic
cubic), and for 4 or 5 variables by Laguerre's method on the characteristic polynomial
(Faddeev–LeVerrier coefficients) started below the Gershgorin bound. All roots are
real, so the iterates rise monotonically (and cubically, once close) towards
:math:`\lambda_{\min}` and stay below it: a finite number of steps gives a shift that
is never too small. A step that would leave the region below the smallest root (by
rounding) is refused.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca

from secmpc_casadi.exceptions import InvalidInputError

#: Largest block :func:`smallest_eigenvalue` handles.
MAX_BLOCK_SIZE = 5
_LAGUERRE_STEPS = 8


def smallest_eigenvalue(block: ca.SX) -> ca.SX:
    """λ_min of a symmetric n×n SX matrix, n ≤ :data:`MAX_BLOCK_SIZE` (never above the
    true value by more than rounding for n ≥ 4)."""
    n = block.shape[0]
    if block.shape != (n, n) or not 1 <= n <= MAX_BLOCK_SIZE:
        raise InvalidInputError(
            f"blocks must be square with 1 to {MAX_BLOCK_SIZE} rows, got {block.shape}"
        )
    if n == 1:
        return block[0, 0]
    if n == 2:
        a, b, c = block[0, 0], block[0, 1], block[1, 1]
        return 0.5 * (a + c) - ca.sqrt(0.25 * (a - c) ** 2 + b**2)
    if n == 3:
        return _smallest_eigenvalue_3(block)
    return _smallest_eigenvalue_laguerre(block)


def _smallest_eigenvalue_3(block: ca.SX) -> ca.SX:
    # A = q I + p B with tr B = 0, |B|_F² = 6: eigenvalues q + 2p cos(φ + 2πj/3),
    # φ = acos(det(B)/2)/3 (Smith 1961).
    off = block[0, 1] ** 2 + block[0, 2] ** 2 + block[1, 2] ** 2
    q = (block[0, 0] + block[1, 1] + block[2, 2]) / 3
    spread = (block[0, 0] - q) ** 2 + (block[1, 1] - q) ** 2 + (block[2, 2] - q) ** 2
    p = ca.sqrt((spread + 2 * off) / 6)
    round_enough = p > 1e-150
    safe_p = ca.if_else(round_enough, p, 1.0)
    half_det = ca.det((block - q * ca.SX.eye(3)) / safe_p) / 2
    phi = ca.acos(ca.fmin(ca.fmax(half_det, -1.0), 1.0)) / 3
    smallest = ca.if_else(round_enough, q + 2 * safe_p * ca.cos(phi + 2 * math.pi / 3), q)
    # acos near ±1 loses about 1e-8 of the spread: stay below the true value.
    return smallest - 1e-7 * (ca.fabs(q) + 2 * p)


def _smallest_eigenvalue_laguerre(block: ca.SX) -> ca.SX:
    n = block.shape[0]
    coefficients = _characteristic_polynomial(block)
    radius = [sum(ca.fabs(block[i, j]) for j in range(n) if j != i) for i in range(n)]
    scale = ca.fabs(block[0, 0]) + radius[0]
    value = block[0, 0] - radius[0]
    for i in range(1, n):
        value = ca.fmin(value, block[i, i] - radius[i])
        scale = ca.fmax(scale, ca.fabs(block[i, i]) + radius[i])
    value = value - 1e-9 * scale  # strictly below every eigenvalue
    sign = (-1.0) ** n  # of det(λI − A) below the smallest eigenvalue
    for _ in range(_LAGUERRE_STEPS):
        polynomial, slope, curvature = _horner(coefficients, value)
        g = slope / polynomial
        h = g**2 - curvature / polynomial
        # Below all roots g < 0 (every 1/(λ − λ_i) is negative): step to the right.
        root = ca.sqrt(ca.fmax((n - 1) * (n * h - g**2), 0.0))
        candidate = value - n / (g - root)
        valid = ca.logic_and(sign * polynomial > 0, g < 0)
        candidate_polynomial = _horner(coefficients, candidate)[0]
        accept = ca.logic_and(valid, sign * candidate_polynomial > 0)
        value = ca.if_else(accept, candidate, value)
    # Laguerre converges to λ_min from below; the margin covers rounding at a multiple
    # root, where the polynomial's sign cannot tell an overshoot.
    return value - 1e-7 * scale


def _characteristic_polynomial(block: ca.SX) -> list:
    """Coefficients c_0..c_n of det(λI − A) = Σ c_k λ^k by Faddeev–LeVerrier,
    M_k = A M_{k−1} + c_{n−k+1} I, c_{n−k} = −tr(A M_k)/k (more accurate on
    ill-conditioned blocks than Newton's identities on the power sums tr(A^k))."""
    n = block.shape[0]
    coefficients = [ca.SX(0)] * n + [ca.SX(1)]
    previous = ca.SX.zeros(n, n)
    for k in range(1, n + 1):
        current = ca.mtimes(block, previous) + coefficients[n - k + 1] * ca.SX.eye(n)
        coefficients[n - k] = -ca.dot(block, current.T) / k  # −tr(A M_k)/k
        previous = current
    return coefficients


def _horner(coefficients: list, value: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """p(λ), p'(λ), p''(λ) of Σ c_k λ^k."""
    n = len(coefficients) - 1
    polynomial, slope, curvature = coefficients[n], ca.SX(0), ca.SX(0)
    for k in range(n - 1, -1, -1):
        curvature = curvature * value + 2 * slope
        slope = slope * value + polynomial
        polynomial = polynomial * value + coefficients[k]
    return polynomial, slope, curvature


def shifted_block(block: ca.SX, margin: float) -> ca.SX:
    """``block + max(0, margin − λ_min(block)) I``: positive definite, unchanged when
    its smallest eigenvalue is at least ``margin``."""
    shift = ca.fmax(0.0, margin - smallest_eigenvalue(block))
    return block + shift * ca.SX.eye(block.shape[0])


@dataclass(frozen=True)
class HessianBlock:
    """One term L_b of the Lagrangian, written over its own few variables.

    Attributes:
        term: scalar SX in the ``local`` symbols (and in parameters and multipliers).
        local: column of at most :data:`MAX_BLOCK_SIZE` SX symbols.
        local_of_x: their values, affine in the decision variables x (e.g. a position
            difference x_j − x_{j−1}, or a decision itself).
    """

    term: ca.SX
    local: ca.SX
    local_of_x: ca.SX


def convexified_hessian(
    name: str,
    x: ca.SX,
    p: ca.SX,
    lam_f: ca.SX,
    lam_g: ca.SX,
    blocks: Sequence[HessianBlock],
    margin: float,
) -> ca.Function:
    """The Lagrangian Hessian ``name(x, p, lam_f, lam_g) -> hess_gamma_x_x`` for an
    SQP's ``hess_lag``: Σ_b J_bᵀ H_b J_b with H_b the shifted Hessian of block b in its
    local variables and J_b = ∂ local_of_x / ∂x.

    Args:
        x: decision variables (a column of SX symbols).
        p: parameters.
        lam_f, lam_g: symbols of the objective and constraint multipliers.
        blocks: the terms that sum to the Lagrangian's nonlinear part (linear terms may
            be left out).
        margin: smallest eigenvalue ε of every block after the shift.
    """
    nx = x.numel()
    hessian = ca.SX(nx, nx)
    for block in blocks:
        size = block.local.numel()
        if not 1 <= size <= MAX_BLOCK_SIZE:
            raise InvalidInputError(
                f"a block of {name} has {size} local variables (1 to {MAX_BLOCK_SIZE})"
            )
        local_hessian = shifted_block(ca.densify(ca.hessian(block.term, block.local)[0]), margin)
        local_hessian = ca.substitute(local_hessian, block.local, block.local_of_x)
        jacobian = ca.jacobian(block.local_of_x, x)
        hessian += ca.mtimes([jacobian.T, local_hessian, jacobian])
    return ca.Function(
        name, [x, p, lam_f, lam_g], [hessian], ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"]
    )
