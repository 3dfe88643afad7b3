"""One NLP, three backends: generated C (the default), CasADi's SQP in-process, IPOPT.

The same timing problem (K = 5 waypoints in 7 dofs) is solved with each
:class:`~secmpc_casadi.SolverBackend`; the three agree on τ, and the table shows what a
cold and a warm solve cost with each. The generated solver is compiled once and cached
(``SECMPC_CACHE_DIR``). Run with ``python examples/05_solver_backends.py``.
"""

import time

import numpy as np

import secmpc_casadi as sm

rng = np.random.default_rng(1)
waypoints = rng.uniform(-1.0, 1.0, (5, 7))
x0, v0 = np.zeros(7), np.zeros(7)

solutions = {}
print(f"{'backend':>14} {'status':>8} {'cold ms':>8} {'warm ms':>8}  total time [s]")
for backend in sm.SolverBackend:
    options = sm.TimingOptions(solver=sm.NlpSolverOptions(backend=backend))
    problem = sm.TimingProblem(5, 7, options)  # builds (and for C: compiles) the solver
    start = time.perf_counter()
    cold = problem.solve(x0, v0, waypoints)
    cold_ms = (time.perf_counter() - start) * 1e3
    start = time.perf_counter()
    warm = problem.solve(x0, v0, waypoints + 0.01, warm_start=cold)
    warm_ms = (time.perf_counter() - start) * 1e3
    solutions[backend] = cold
    print(
        f"{backend.value:>14} {cold.status.value:>8} {cold_ms:8.2f} {warm_ms:8.2f}  "
        f"{cold.tau.sum():.6f}"
    )

reference = solutions[sm.SolverBackend.IPOPT].tau
for backend, result in solutions.items():
    assert result.status is sm.SolverStatus.SOLVED, backend
    assert np.allclose(result.tau, reference, atol=1e-5), backend
print("all backends agree on τ within 1e-5 s")
