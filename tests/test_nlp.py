import os
import threading

import casadi as ca
import numpy as np
import pytest

from secmpc_casadi import codegen
from secmpc_casadi.exceptions import CodegenError, InvalidOptionError
from secmpc_casadi.generated_sqp import instrument
from secmpc_casadi.nlp import NlpSolver, SolverStatus, max_violation
from secmpc_casadi.options import NlpSolverOptions, QpSolver, SolverBackend


def toy(backend=SolverBackend.SQP_GENERATED, max_iterations=50, name="toy_nlp", **options):
    x, p = ca.SX.sym("x", 3), ca.SX.sym("p")
    f = ca.sum1(ca.sin(3 * x)) + p * ca.sumsqr(x)
    options = NlpSolverOptions(backend=backend, max_iterations=max_iterations, **options)
    return NlpSolver(name, x, p, f, options=options)


TOY_ARGUMENTS = (np.full(3, 0.3), [1.0], -3 * np.ones(3), 3 * np.ones(3))


def wandering(backend, max_iterations):
    """An SQP whose iterates wander: primal infeasibility 8.8, 8.0, 2.8, 3.9, 3.3, 0.64,
    0.16 (iteration 7), 0.21, 0.75, 0.32, 16.3 (iteration 11) from this start."""
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p")
    f = (x[0] - 2) ** 2 + (x[1] - 1) ** 2 + p * ca.sin(5 * x[0])
    g = ca.vertcat(x[0] ** 2 + x[1] ** 2 - 1, ca.sin(3 * x[0]) * x[1] - 0.2)
    options = NlpSolverOptions(backend=backend, max_iterations=max_iterations)
    return NlpSolver("wandering", x, p, f, g, options)


WANDERING_ARGUMENTS = ([3.0, -2.0], [0.5], [-5, -5], [5, 5], [0, -np.inf], [0, 0])


def test_generated_solver_reports_the_same_iterations_as_the_in_process_one():
    generated = toy().solve(*TOY_ARGUMENTS)
    in_process = toy(SolverBackend.SQP).solve(*TOY_ARGUMENTS)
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
    result = toy(max_iterations=2, name="toy_capped").solve(*TOY_ARGUMENTS)
    assert result.status is SolverStatus.ITERATION_LIMIT and result.iterations == 2


def test_a_runtime_cap_below_the_compiled_one():
    solver = toy()
    for cap in (1, 2, 3):
        result = solver.solve(*TOY_ARGUMENTS, max_iterations=cap)
        assert result.status is SolverStatus.ITERATION_LIMIT and result.iterations == cap
    assert solver.solve(*TOY_ARGUMENTS).status is SolverStatus.SOLVED  # the cap is per call


def test_the_best_iterate_is_returned_not_the_last():
    generated = wandering(SolverBackend.SQP_GENERATED, 50)
    for cap in (3, 5, 8, 11):
        iterates = [np.asarray(WANDERING_ARGUMENTS[0], dtype=float)]
        for n in range(1, cap + 1):  # capped at n, the in-process SQP returns its n-th iterate
            iterates.append(wandering(SolverBackend.SQP, n).solve(*WANDERING_ARGUMENTS).x)
        violations = []
        for x in iterates:
            g = np.array([x[0] ** 2 + x[1] ** 2 - 1, np.sin(3 * x[0]) * x[1] - 0.2])
            violations.append(max_violation(x, g, *WANDERING_ARGUMENTS[2:]))
        best = int(np.argmin(violations))
        result = generated.solve(*WANDERING_ARGUMENTS, max_iterations=cap)
        assert result.status is SolverStatus.ITERATION_LIMIT
        assert result.best_iteration == best
        np.testing.assert_allclose(result.x, iterates[best], atol=1e-9)
        assert result.primal_infeasibility == pytest.approx(violations[best], rel=1e-9)
    assert best == 7 != 11  # at cap 11 the last iterate is the worst of all


def test_a_time_budget_stops_the_solver_with_its_best_iterate():
    solver = wandering(SolverBackend.SQP_GENERATED, 1000)
    result = solver.solve(*WANDERING_ARGUMENTS, time_budget_s=1e-9)
    assert result.status is SolverStatus.TIME_LIMIT
    assert result.iterations == 1  # the budget is checked after each iteration
    unlimited = solver.solve(*WANDERING_ARGUMENTS)
    assert unlimited.status is not SolverStatus.TIME_LIMIT and unlimited.iterations > 1


def test_time_budget_option_is_validated():
    with pytest.raises(InvalidOptionError, match="time_budget_s"):
        NlpSolverOptions(time_budget_s=-1.0)
    assert toy(time_budget_s=1e-9, name="toy_budget").solve(*TOY_ARGUMENTS).status is (
        SolverStatus.TIME_LIMIT
    )


def test_instances_keep_their_own_statistics_in_parallel_threads():
    solvers = [toy() for _ in range(2)]
    caps = (1, 3)
    results = [None, None]

    def run(index):
        for _ in range(200):
            results[index] = solvers[index].solve(*TOY_ARGUMENTS, max_iterations=caps[index])
            assert results[index].iterations == caps[index]

    threads = [threading.Thread(target=run, args=(i,)) for i in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert [r.iterations for r in results] == list(caps)


def test_the_number_of_instances_is_unlimited():
    solvers = [toy() for _ in range(codegen.MAX_NUM_THREADS + 3)]
    results = [solver.solve(*TOY_ARGUMENTS) for solver in solvers]
    assert all(result.status is SolverStatus.SOLVED for result in results)
    copies = {solver._compiled.library_path for solver in solvers}
    assert len(copies) == 1  # one cached library; the extra instances load private copies


def test_generating_code_leaves_the_working_directory_alone(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    x = ca.SX.sym("x")
    source = codegen.generate_source(ca.Function("square", [x], [x**2]))
    assert "square" in source
    assert os.getcwd() == str(tmp_path) and list(tmp_path.iterdir()) == []


def test_unknown_generated_code_shape_is_a_clear_error():
    with pytest.raises(CodegenError, match="unexpected generated sqpmethod code"):
        instrument("int main(void) { return 0; }", "toy")


def test_missing_compiler_is_a_clear_error(monkeypatch):
    monkeypatch.setenv("SECMPC_CC", "no-such-compiler-here")
    with pytest.raises(CodegenError, match="not found"):
        codegen.compiler()


def test_daqp_generated_solver_matches_the_in_process_one():
    x, p = ca.SX.sym("x", 3), ca.SX.sym("p")
    f = ca.sumsqr(x - p) + x[0] ** 4
    g = ca.vertcat(x[0] + x[1] + x[2], x[0] - x[2] ** 2)
    arguments = (np.zeros(3), [2.0], -3 * np.ones(3), 3 * np.ones(3), [-np.inf, -1], [1.0, 0.5])
    results = []
    for backend in (SolverBackend.SQP_GENERATED, SolverBackend.SQP):
        options = NlpSolverOptions(backend=backend, qp_solver=QpSolver.DAQP)
        results.append(NlpSolver("toy_daqp", x, p, f, g, options).solve(*arguments))
    generated, in_process = results
    assert generated.status is SolverStatus.SOLVED and in_process.status is SolverStatus.SOLVED
    np.testing.assert_allclose(generated.x, in_process.x, atol=1e-8)
    assert generated.primal_infeasibility < 1e-8


def test_unknown_qp_solvers_are_rejected():
    with pytest.raises(InvalidOptionError, match="qp_solver must be one of 'qrqp', 'daqp'"):
        NlpSolverOptions(qp_solver="osqp")
