import casadi as ca
import numpy as np
import pytest

from secmpc_casadi import codegen
from secmpc_casadi.exceptions import CodegenError
from secmpc_casadi.nlp import NlpSolver, SolverStatus, _instrument_sqp_source
from secmpc_casadi.options import NlpSolverOptions, SolverBackend


def toy(backend=SolverBackend.SQP_GENERATED, max_iterations=50, name="toy_nlp"):
    x, p = ca.SX.sym("x", 3), ca.SX.sym("p")
    f = ca.sum1(ca.sin(3 * x)) + p * ca.sumsqr(x)
    options = NlpSolverOptions(backend=backend, max_iterations=max_iterations)
    return NlpSolver(name, x, p, f, options=options)


def test_generated_solver_reports_the_same_iterations_as_the_in_process_one():
    arguments = (np.full(3, 0.3), [1.0], -3 * np.ones(3), 3 * np.ones(3))
    generated = toy().solve(*arguments)
    in_process = toy(SolverBackend.SQP).solve(*arguments)
    assert generated.status is in_process.status is SolverStatus.SOLVED
    assert generated.iterations == in_process.iterations > 1
    np.testing.assert_allclose(generated.x, in_process.x, atol=1e-10)


def test_compiled_library_is_cached_by_source_hash():
    first = toy()._compiled.library_path
    modified = first.stat().st_mtime_ns
    second = toy()._compiled.library_path
    assert first == second and second.stat().st_mtime_ns == modified
    other = toy(max_iterations=7)._compiled.library_path
    assert other != first  # a different solver setting is a different library


def test_iteration_cap_status():
    result = toy(max_iterations=2, name="toy_capped").solve(
        np.full(3, 0.3), [1.0], -3 * np.ones(3), 3 * np.ones(3)
    )
    assert result.status is SolverStatus.ITERATION_LIMIT and result.iterations == 2


def test_unknown_generated_code_shape_is_a_clear_error():
    with pytest.raises(CodegenError, match="unexpected generated sqpmethod code"):
        _instrument_sqp_source("int main(void) { return 0; }", "toy")


def test_missing_compiler_is_a_clear_error(monkeypatch):
    monkeypatch.setenv("SECMPC_CC", "no-such-compiler-here")
    with pytest.raises(CodegenError, match="not found"):
        codegen.compiler()
