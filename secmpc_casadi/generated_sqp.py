r"""Instrumentation of CasADi's generated ``sqpmethod`` C code.

CasADi generates a complete SQP solver (``sqpmethod`` with the ``qrqp`` QP solver) as C
code, but the generated loop keeps its counters in local variables and stops only on
convergence or on the compiled iteration cap. :func:`instrument` patches the source so
that each call of the compiled solver

- records its statistics (iterations, primal and dual infeasibility, step norm, failed
  QPs, whether the time budget was hit, the iteration returned, the elapsed time) in a
  per-memory-slot struct, so two solver instances (two memory slots of one library) can
  run in two threads;
- stops before an iteration that would overrun a wall-clock **time budget**
  (``CLOCK_MONOTONIC``): after iteration n ≥ 1 it goes on only if the time spent so far
  plus the duration of iteration n is below the budget (the first one always runs), or
  at a **runtime iteration cap** below the compiled one (one SQP iteration per call
  gives a real-time iteration);
- returns the **best iterate** seen rather than the last one, unless the last one
  converged. An iterate is better than another when its primal infeasibility is lower,
  or, when both are feasible within ``best_tolerance``, when its objective is lower.

Exported, per memory slot ``mem`` (the slot a caller checked out):

- ``<name>_secmpc_limits(int mem, double budget_s, double max_iter, double best_tolerance)``
  sets the limits of the next calls (``budget_s`` ≤ 0: none; ``max_iter`` ≤ 0: the
  compiled cap);
- ``<name>_secmpc_stats(int mem, double* out)`` copies the :data:`STATS_FIELDS` of the
  last call.

The patch recognizes the structure of the code CasADi 3.8 generates; on anything else
it raises :class:`~secmpc_casadi.exceptions.CodegenError` naming the missing piece.
"""

from __future__ import annotations

import re

import casadi as ca

from secmpc_casadi.exceptions import CodegenError

#: What ``<name>_secmpc_stats`` reports, in order.
STATS_FIELDS = (
    "iterations",
    "primal_infeasibility",
    "dual_infeasibility",
    "step_norm",
    "failed_qps",
    "time_limit",
    "best_iteration",
    "elapsed_s",
)

_PRELUDE = """\
#ifndef _POSIX_C_SOURCE
#define _POSIX_C_SOURCE 199309L
#endif
#include <time.h>
"""

_SUPPORT = """\
/* secmpc: per-memory statistics, time budget, runtime iteration cap, best iterate */
#define SECMPC_NZ {nz}
#define SECMPC_NSTATS {nstats}
struct secmpc_memory {{
  casadi_real stats[SECMPC_NSTATS];
  casadi_real budget_s, max_iter, best_tolerance;
  casadi_real best_pr, best_du, best_dx, best_f;
  casadi_int best_iter, have_best;
  casadi_real best_z[SECMPC_NZ], best_lam[SECMPC_NZ];
  casadi_real last_check_s, last_iteration_s;
  struct timespec start;
}};
static struct secmpc_memory secmpc_memory[CASADI_MAX_NUM_THREADS];
static casadi_real secmpc_elapsed(const struct timespec* start) {{
  struct timespec now;
  clock_gettime(CLOCK_MONOTONIC, &now);
  return (casadi_real) (now.tv_sec - start->tv_sec)
    + 1e-9 * (casadi_real) (now.tv_nsec - start->tv_nsec);
}}
static int secmpc_better(const struct secmpc_memory* s, casadi_real pr, casadi_real f) {{
  if (!s->have_best) return 1;
  if (pr <= s->best_tolerance && s->best_pr <= s->best_tolerance) return f < s->best_f;
  return pr < s->best_pr;
}}
static void secmpc_record(struct secmpc_memory* s, casadi_int iter, casadi_real pr,
    casadi_real du, casadi_real dx, casadi_real f, const casadi_real* z,
    const casadi_real* lam) {{
  s->stats[0] = iter; s->stats[1] = pr; s->stats[2] = du; s->stats[3] = dx;
  if (secmpc_better(s, pr, f)) {{
    s->have_best = 1; s->best_iter = iter;
    s->best_pr = pr; s->best_du = du; s->best_dx = dx; s->best_f = f;
    casadi_copy(z, SECMPC_NZ, s->best_z);
    casadi_copy(lam, SECMPC_NZ, s->best_lam);
  }}
}}
CASADI_SYMBOL_EXPORT void {name}_secmpc_stats(int mem, casadi_real* out) {{
  casadi_copy(secmpc_memory[mem].stats, SECMPC_NSTATS, out);
}}
CASADI_SYMBOL_EXPORT void {name}_secmpc_limits(int mem, casadi_real budget_s,
    casadi_real max_iter, casadi_real best_tolerance) {{
  secmpc_memory[mem].budget_s = budget_s;
  secmpc_memory[mem].max_iter = max_iter;
  secmpc_memory[mem].best_tolerance = best_tolerance;
}}
"""

_START = """\
  casadi_clear(secmpc->stats, SECMPC_NSTATS);
  secmpc->have_best = 0;
  secmpc->last_check_s = 0;
  secmpc->last_iteration_s = 0;
  clock_gettime(CLOCK_MONOTONIC, &secmpc->start);
"""

_LIMITS = """\
{indent}if (secmpc->max_iter > 0 && iter_count >= secmpc->max_iter) break;
{indent}if (iter_count >= 1 && secmpc->budget_s > 0) {{
{indent}  casadi_real secmpc_now = secmpc_elapsed(&secmpc->start);
{indent}  secmpc->last_iteration_s = secmpc_now - secmpc->last_check_s;
{indent}  secmpc->last_check_s = secmpc_now;
{indent}  if (secmpc_now + secmpc->last_iteration_s >= secmpc->budget_s) {{
{indent}    secmpc->stats[5] = 1;
{indent}    break;
{indent}  }}
{indent}}}
"""

_RESTORE = """\
  if (!(secmpc->stats[1] < {tol_pr} && secmpc->stats[2] < {tol_du})
      && secmpc->have_best && secmpc->best_iter != (casadi_int) secmpc->stats[0]) {{
    casadi_copy(secmpc->best_z, SECMPC_NZ, d_nlp.z);
    casadi_copy(secmpc->best_lam, SECMPC_NZ, d_nlp.lam);
    d_nlp.objective = secmpc->best_f;
    secmpc->stats[1] = secmpc->best_pr;
    secmpc->stats[2] = secmpc->best_du;
    secmpc->stats[3] = secmpc->best_dx;
  }}
  secmpc->stats[6] = secmpc->have_best ? (casadi_real) secmpc->best_iter : secmpc->stats[0];
  secmpc->stats[7] = secmpc_elapsed(&secmpc->start);
"""


def _find(pattern: str, source: str, what: str, name: str) -> re.Match:
    match = re.search(pattern, source)
    if match is None:
        raise CodegenError(
            f"unexpected generated sqpmethod code for {name} (CasADi {ca.__version__}): "
            f"no {what}; use SolverBackend.SQP or a CasADi version listed in pyproject.toml"
        )
    return match


def instrument(source: str, name: str) -> str:
    """The generated source of solver ``name`` with the instrumentation of the module
    docstring added."""
    declarations = _find(
        r"\n  casadi_int iter_count=0, ls_iter=0;\n", source, "loop counters", name
    )
    memory = _find(
        r"\n  struct casadi_sqpmethod_data\* d=&casadi_f\d+_mem\[mem\];\n",
        source,
        "memory slot",
        name,
    )
    loop = _find(r"\n  /\* MAIN OPTIMIZATION LOOP \*/\n", source, "main loop", name)
    check = _find(
        r"\n(\s*)dx_norminf = casadi_norm_inf\(\d+, d->dx\);\n", source, "step norm", name
    )
    converged = _find(
        r"\n(\s*)if \(iter_count >= 0 && pr_inf < ([^ ]+) && du_inf < ([^ )]+)\) break;\n",
        source,
        "convergence test",
        name,
    )
    step_test = _find(
        r"\n(\s*)if \(iter_count >= 1 && iter_count >= 0 && dx_norminf <= [^ )]+\) break;\n",
        source,
        "step test",
        name,
    )
    # A QP solver without memory (qrqp) is called directly; one with memory (daqp) is
    # checked out, called into ``flag``, released, and ``ret = flag`` follows.
    qp_call = _find(
        r"\n(\s*)ret = (?:casadi_f\d+\(d->arg, d->res, d->iw, d->w, 0\)|flag);\n",
        source,
        "QP call",
        name,
    )
    # After the loop: λ_p's evaluation (``calc_lam_p``) or, without it, the outputs' copy.
    loop_end = _find(
        r"\n  \}\n(  d->arg\[0\] = d_nlp\.z;\n|  casadi_copy\(d_nlp\.z, \d+, d_nlp\.x\);\n)",
        source,
        "end of the loop",
        name,
    )
    nx = int(_find(r"p_nlp\.nx = (\d+);", source, "nx", name).group(1))
    ng = int(_find(r"p_nlp\.ng = (\d+);", source, "ng", name).group(1))
    body = _find(r"\n/\* " + re.escape(name) + r":\(", source, "solver entry", name)
    if not (declarations.start() < memory.start() < loop.start() < check.start() < qp_call.start()):
        raise CodegenError(f"unexpected order of the generated sqpmethod code for {name}")

    indent = check.group(1)
    insertions = [
        (memory.end(), "  struct secmpc_memory* secmpc = &secmpc_memory[mem];\n"),
        (loop.start() + 1, _START),
        (
            check.end(),
            f"{indent}secmpc_record(secmpc, iter_count, pr_inf, du_inf, dx_norminf, "
            "d_nlp.objective, d_nlp.z, d_nlp.lam);\n",
        ),
        (step_test.end(), _LIMITS.format(indent=step_test.group(1))),
        (qp_call.end(), f"{qp_call.group(1)}if (ret) secmpc->stats[4] += 1;\n"),
        (
            loop_end.start() + len("\n  }\n"),
            _RESTORE.format(tol_pr=converged.group(2), tol_du=converged.group(3)),
        ),
        (body.start() + 1, _SUPPORT.format(nz=nx + ng, nstats=len(STATS_FIELDS), name=name)),
        (0, _PRELUDE),
    ]
    patched = source
    for position, text in sorted(insertions, key=lambda item: item[0], reverse=True):
        patched = patched[:position] + text + patched[position:]
    return _qp_memory_of_the_solver(patched)


def _qp_memory_of_the_solver(source: str) -> str:
    """A QP solver with memory (daqp) is checked out from a static stack at every SQP
    iteration, which two threads must not do at once: each call of the SQP uses the QP
    memory slot of its own number instead (the QP sets its whole slot on every call)."""
    checkout = re.compile(
        r"\n(\s*)mid = (casadi_f\d+)_checkout\(\);\n\s*if \(mid<0\) return 1;\n"
        r"(\s*flag = \2\(d->arg, d->res, d->iw, d->w, mid\);\n)\s*\2_release\(mid\);\n"
    )
    return checkout.sub(lambda m: f"\n{m.group(1)}mid = mem;\n{m.group(3)}", source)
