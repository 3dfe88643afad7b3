import casadi as ca
import numpy as np
import pytest

from secmpc_casadi.convexify import (
    MAX_BLOCK_SIZE,
    HessianBlock,
    convexified_hessian,
    shifted_block,
    smallest_eigenvalue,
)
from secmpc_casadi.exceptions import InvalidInputError

SEED = 11


def random_symmetric(rng, n):
    """Dense, diagonal, repeated-eigenvalue and ill-conditioned symmetric matrices."""
    kind = rng.integers(4)
    if kind == 1:
        return np.diag(rng.normal(size=n)) * 10.0 ** rng.uniform(-3, 3)
    basis = np.linalg.qr(rng.normal(size=(n, n)))[0]
    if kind == 2:
        return basis @ np.diag(np.round(rng.normal(size=n))) @ basis.T
    if kind == 3:
        spectrum = 10.0 ** rng.uniform(-8, 3, n) * rng.choice([-1, 1], n)
        return basis @ np.diag(spectrum) @ basis.T
    matrix = rng.normal(size=(n, n)) * 10.0 ** rng.uniform(-4, 3)
    return (matrix + matrix.T) / 2


@pytest.mark.parametrize("n", range(1, MAX_BLOCK_SIZE + 1))
def test_smallest_eigenvalue_is_a_tight_lower_bound(n):
    symbol = ca.SX.sym("a", n, n)
    symmetric = (symbol + symbol.T) / 2
    evaluate = ca.Function("f", [symbol], [smallest_eigenvalue(symmetric)])
    rng = np.random.default_rng(SEED)
    errors = []
    for _ in range(400):
        matrix = random_symmetric(rng, n)
        eigenvalues = np.linalg.eigvalsh(matrix)
        scale = max(np.max(np.abs(eigenvalues)), 1e-12)
        bound = float(evaluate(matrix))
        assert bound <= eigenvalues[0] + 1e-12 * scale  # never above: the shift is enough
        errors.append((eigenvalues[0] - bound) / scale)
    assert np.median(errors) < 1e-6  # and usually tight


@pytest.mark.parametrize("n", [2, 3, 4, 5])
def test_shifted_block_is_positive_definite_and_keeps_convex_blocks(n):
    symbol = ca.SX.sym("a", n, n)
    shift = ca.Function("f", [symbol], [shifted_block((symbol + symbol.T) / 2, 1e-6)])
    rng = np.random.default_rng(SEED)
    for _ in range(200):
        matrix = random_symmetric(rng, n)
        shifted = np.array(shift(matrix))
        assert np.linalg.eigvalsh(shifted)[0] >= 1e-6 * (1 - 1e-6) - 1e-9 * np.abs(matrix).max()
        if np.linalg.eigvalsh(matrix)[0] > 1e-3 * np.abs(matrix).max() + 1e-6:
            np.testing.assert_allclose(shifted, matrix, atol=1e-6 * np.abs(matrix).max())


def test_convexified_hessian_is_the_exact_one_for_convex_terms_and_positive_otherwise():
    x, p = ca.SX.sym("x", 4), ca.SX.sym("p")
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", 1)
    y = ca.SX.sym("y", 2)
    term = lam_f * (y[0] ** 4 + (y[0] - y[1]) ** 2)
    convex = HessianBlock(term, y, ca.vertcat(x[0], x[1] - x[2]))
    saddle = HessianBlock(lam_g[0] * y[0] * y[1] * p, y, ca.vertcat(x[2], x[3]))
    exact_convex = ca.hessian(lam_f * (x[0] ** 4 + (x[0] - x[1] + x[2]) ** 2), x)[0]
    hessian = convexified_hessian("h", x, p, lam_f, lam_g, [convex], 1e-9)
    point = [0.3, -0.2, 0.5, 1.0]
    exact = ca.Function("e", [x, lam_f], [exact_convex])(point, 1.0)
    np.testing.assert_allclose(np.array(hessian(point, 1.0, 1.0, 0.0)), np.array(exact), atol=1e-8)
    both = convexified_hessian("h2", x, p, lam_f, lam_g, [convex, saddle], 1e-9)
    assert np.linalg.eigvalsh(np.array(both(point, 3.0, 1.0, 2.0)))[0] > 0


def test_blocks_outside_the_supported_size_are_rejected():
    with pytest.raises(InvalidInputError, match="square with 1 to 5"):
        smallest_eigenvalue(ca.SX.sym("a", 6, 6))
    x = ca.SX.sym("x", 6)
    block = HessianBlock(ca.sumsqr(x), x, x)
    with pytest.raises(InvalidInputError, match="6 local variables"):
        convexified_hessian("h", x, ca.SX.sym("p"), ca.SX.sym("f"), ca.SX.sym("g"), [block], 1e-9)
