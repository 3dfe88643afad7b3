import os
import threading
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from secmpc_casadi import codegen
from secmpc_casadi.exceptions import CodegenError, InvalidOptionError
from secmpc_casadi.generated_sqp import instrument
from secmpc_casadi.nlp import (
    NlpFamily,
    NlpSolver,
    SolverStatus,
    build_all,
    deferred_builds,
    max_violation,
    parallel_builds,
)
from secmpc_casadi.options import NlpSolverOptions, OptimizationLevel, QpSolver, SolverBackend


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


def test_the_solvers_skip_the_parameters_multipliers_and_instrument_either_way():
    # calc_lam_p off: no reverse sweep for λ_p after the loop (nothing reads it); a user
    # who turns it back on gets the same iterates, instrumented all the same.
    default = toy(name="toy_lam_p")
    assert "nlp_grad" not in default.source
    with_lam_p = toy(name="toy_lam_p", raw_options={"calc_lam_p": True})
    assert "nlp_grad" in with_lam_p.source
    first, second = default.solve(*TOY_ARGUMENTS), with_lam_p.solve(*TOY_ARGUMENTS)
    assert first.status is second.status is SolverStatus.SOLVED
    assert first.iterations == second.iterations
    np.testing.assert_array_equal(first.x, second.x)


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
    assert result.iterations == 1  # the first iteration always runs; none fits after it
    unlimited = solver.solve(*WANDERING_ARGUMENTS)
    assert unlimited.status is not SolverStatus.TIME_LIMIT and unlimited.iterations > 1
    # A budget that every iteration fits in changes nothing.
    ample = solver.solve(*WANDERING_ARGUMENTS, time_budget_s=100.0)
    assert ample.status is unlimited.status and ample.iterations == unlimited.iterations
    np.testing.assert_array_equal(ample.x, unlimited.x)


def test_time_budget_option_is_validated():
    with pytest.raises(InvalidOptionError, match="time_budget_s"):
        NlpSolverOptions(time_budget_s=-1.0)
    assert toy(time_budget_s=1e-9, name="toy_budget").solve(*TOY_ARGUMENTS).status is (
        SolverStatus.TIME_LIMIT
    )


def test_a_budget_on_a_slower_computer_is_that_much_shorter_here():
    options = NlpSolverOptions(time_budget_s=0.004)
    assert options.budget_s() is None  # this computer: the solver applies its own
    assert options.budget_s(4.0) == pytest.approx(0.001)
    assert options.budget_s(0.5) == pytest.approx(0.008)  # a faster one
    assert NlpSolverOptions().budget_s(4.0) is None  # no budget stays none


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


def test_a_solver_alone_is_built_on_construction():
    assert toy().built


def test_deferred_solvers_generate_their_source_and_build_later():
    with deferred_builds() as collected:
        solvers = [toy(), toy(max_iterations=9, name="toy_nine"), toy(SolverBackend.SQP)]
    assert collected == solvers[:2]  # in-process backends have nothing to build
    assert not any(solver.built for solver in solvers[:2]) and solvers[2].built
    assert solvers[0].library_source.name == "toy_nlp"
    build_all(collected, jobs=2)
    assert all(solver.built for solver in solvers)
    assert solvers[0].solve(*TOY_ARGUMENTS).status is SolverStatus.SOLVED


def test_an_unbuilt_solver_builds_itself_on_its_first_solve():
    with deferred_builds():
        solver = toy(name="toy_lazy")
    assert not solver.built
    assert solver.solve(*TOY_ARGUMENTS).status is SolverStatus.SOLVED and solver.built


def test_parallel_builds_build_when_the_outermost_block_ends():
    with deferred_builds() as outer:
        with parallel_builds():
            solver = toy(name="toy_nested")
        assert not solver.built  # the enclosing block builds
    assert outer == [solver]
    with parallel_builds():
        solver = toy(name="toy_block")
        assert not solver.built
    assert solver.built


def test_parallel_builds_take_earlier_deferred_solvers_along():
    with deferred_builds() as earlier:
        first = toy(name="toy_earlier")
    with deferred_builds() as outer:
        with parallel_builds(earlier):
            second = toy(name="toy_later")
    assert outer == [second, first] and not first.built  # handed to the outer block
    with parallel_builds(earlier):
        third = toy(name="toy_third")
    assert first.built and third.built


def test_optimization_level_option_is_validated_and_keys_the_solver():
    assert NlpSolverOptions(optimization="-O1").optimization is OptimizationLevel.O1
    with pytest.raises(InvalidOptionError, match=r"optimization must be one of .*'-O2'.*'fast'"):
        NlpSolverOptions(optimization="fast")
    with deferred_builds() as collected:
        fast_compiling = toy(name="toy_o1", optimization=OptimizationLevel.O1)
    assert collected[0].library_source.flags[0] == "-O1"
    build_all(collected)
    assert fast_compiling.solve(*TOY_ARGUMENTS).status is SolverStatus.SOLVED


def test_an_expanded_generated_solver_inlines_the_called_functions():
    # An MX NLP that calls one function at two points, as the waypoints call a phase's rows.
    q = ca.SX.sym("q", 2)
    bend = ca.Function("toy_bend", [q], [ca.vertcat(ca.sin(q[0]) * q[1], q[0] ** 2 + q[1])])
    x, p = ca.MX.sym("x", 4), ca.MX.sym("p")
    first, second = bend(x[:2]), bend(x[2:])
    f = ca.sumsqr(x - p) + ca.sumsqr(first - second)
    g = ca.vertcat(first[0], second[1])
    arguments = (np.full(4, 0.2), [1.5], -2 * np.ones(4), 2 * np.ones(4), [-np.inf, 0.1], [0.3, 1])
    graph = NlpSolver("toy_calls", x, p, f, g)
    expanded = NlpSolver("toy_calls", x, p, f, g, NlpSolverOptions(expand=True))
    # The MX graph's library has the called function and its derivatives; the expanded
    # one has scalar operations only (and is a library of its own).
    family = NlpFamily("toy_calls", x, p, f, g)
    assert "toy_bend" in family.generated_source(NlpSolverOptions())
    assert "toy_bend" not in family.generated_source(NlpSolverOptions(expand=True))
    assert graph._compiled.library_path != expanded._compiled.library_path
    solutions = [solver.solve(*arguments) for solver in (graph, expanded)]
    assert all(solution.status is SolverStatus.SOLVED for solution in solutions)
    assert solutions[0].iterations == solutions[1].iterations > 1
    np.testing.assert_allclose(solutions[1].x, solutions[0].x, atol=1e-10)


def test_the_same_nlp_with_other_options():
    generated = toy()
    in_process = generated.with_options(NlpSolverOptions(backend=SolverBackend.SQP))
    assert in_process.name == generated.name and in_process.options.backend is SolverBackend.SQP
    np.testing.assert_allclose(
        in_process.solve(*TOY_ARGUMENTS).x, generated.solve(*TOY_ARGUMENTS).x, atol=1e-10
    )


def test_daqp_link_flags_are_part_of_the_library_source_and_its_key():
    x, p = ca.SX.sym("x", 3), ca.SX.sym("p")
    f, g = ca.sumsqr(x - p) + x[0] ** 4, x[0] + x[1] + x[2]
    arguments = (np.zeros(3), [2.0], -3 * np.ones(3), 3 * np.ones(3), [-np.inf], [1.0])
    with deferred_builds() as collected:
        qrqp = NlpSolver("toy_link", x, p, f, g)
        daqp = NlpSolver("toy_link", x, p, f, g, NlpSolverOptions(qp_solver=QpSolver.DAQP))
    flags = codegen.casadi_library_flags("daqp")
    assert qrqp.library_source.link_flags == () and daqp.library_source.link_flags == flags
    assert any(flag.endswith("libdaqpstat.a") for flag in flags)
    unlinked = codegen.LibrarySource("toy_link", daqp.library_source.source)
    assert unlinked.library() != daqp.library_source.library()  # the flags key the cache
    build_all(collected, jobs=2)  # the DAQP library links in the parallel build too
    solutions = [solver.solve(*arguments) for solver in (qrqp, daqp)]
    assert all(solution.status is SolverStatus.SOLVED for solution in solutions)
    np.testing.assert_allclose(solutions[1].x, solutions[0].x, atol=1e-8)


def test_a_family_passes_its_hessian_to_every_solver():
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p")
    f, g = ca.sumsqr(x - p), x[0] * x[1]
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g")
    # The objective's Hessian alone: what NlpSolverOptions.objective_hessian builds.
    hessian = ca.Function(
        "toy_family_hessian",
        [x, p, lam_f, lam_g],
        [lam_f * ca.hessian(f, x)[0]],
        ["x", "p", "lam_f", "lam_g"],
        ["hess_gamma_x_x"],
    )
    family = NlpFamily("toy_family", x, p, f, g, hessian)
    options = NlpSolverOptions(backend=SolverBackend.SQP, qp_solver=QpSolver.DAQP)
    arguments = ([0.5, 0.5], [1.0], [-5, -5], [5, 5], [-np.inf], [0.2])
    hooked = family.solver(options).solve(*arguments)
    objective_only = replace(options, objective_hessian=True)
    expected = NlpSolver("toy_family_objective", x, p, f, g, objective_only).solve(*arguments)
    exact = NlpSolver("toy_family_exact", x, p, f, g, options).solve(*arguments)
    assert hooked.status is SolverStatus.SOLVED and hooked.iterations == expected.iterations
    # The exact Hessian 2 I + λ [[0, 1], [1, 0]] is indefinite at λ > 2: DAQP cannot use it.
    assert exact.status is not SolverStatus.SOLVED
    np.testing.assert_allclose(hooked.x, expected.x, atol=1e-12)
    again = family.solver(options).with_options(replace(options, max_iterations=40))
    assert again.solve(*arguments).iterations == hooked.iterations
    assert family.link_flags(options) == codegen.casadi_library_flags("daqp")
