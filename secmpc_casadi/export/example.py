"""The example program of an export: a sample scene, its packed inputs, ``main.c``.

The inputs are those the library passes on the second cycle at the scene (phase 1): the
first cycle's cold start (the waypoints' ``cold_solver``, IPOPT by default, run here in
Python) gives the waypoints that the warm-started generated SQP starts from, and that
the timing (cold-started, as on a first plan) and the short path (along the timing's
spline) are solved for. ``main.c`` solves them in C and prints one line per result::

    <solver> status SOLVED
    <solver> objective 1.2345
    <solver> tau 0.5 0.6        (timing; also "cost")
    <solver> q 0.1 0.2 ...      (every block of the decision vector)
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from secmpc_casadi.export.c_code import STATUS_HEADER, c_number, c_vector, macro
from secmpc_casadi.export.solvers import SolverDescription, SolverKind, TaskSolvers
from secmpc_casadi.nlp import NlpInputs
from secmpc_casadi.options import NlpSolverOptions, SolverBackend
from secmpc_casadi.short_path import step_phases
from secmpc_casadi.timing import TimingProblem

EXAMPLE_SOURCE = "example_input.c"
EXAMPLE_HEADER = "example_input.h"
EXAMPLE_JSON = "example_input.json"
MAIN = "main.c"


@dataclass(frozen=True)
class ExampleCase:
    """One solve of the example program.

    Attributes:
        solver: the exported solver.
        inputs: the eight solver inputs (generated solvers).
        tau_min: closed-form timing only: τ_min (its ``inputs.p`` is the packed p).
        note: where the inputs come from.
    """

    solver: SolverDescription
    inputs: NlpInputs
    note: str
    tau_min: float | None = None


@dataclass(frozen=True)
class ExampleScene:
    """The scene the example inputs are computed for.

    Attributes:
        q: the robot configuration (also x_0 of the timing and q_0 of the short path).
        parameters: the task's measured parameters by name.
        cold_feasible: the Python cold start of the waypoints found a feasible solution.
        cold_status: its solver status.
    """

    q: np.ndarray
    parameters: dict[str, np.ndarray]
    cold_feasible: bool
    cold_status: str


def example_cases(
    solvers: TaskSolvers,
    descriptions: list[SolverDescription],
    parameters: Mapping[str, npt.ArrayLike] | None,
    q: npt.ArrayLike | None,
) -> tuple[ExampleScene, list[ExampleCase]]:
    """The example inputs at the scene ``(q, parameters)`` (defaults: the home pose,
    every parameter zero): the waypoints of phase 1, the timing of all K waypoints and
    of the first one alone, and the short path."""
    problem = solvers.problem
    options = solvers.options
    by_name = {description.name: description for description in descriptions}
    if parameters is None:
        parameters = {p.name: np.zeros(p.size) for p in problem.parameters}
    vector = problem.parameter_vector(parameters)
    q = problem.home if q is None else problem.check_configuration(q, "example configuration")
    home, K = problem.home, problem.num_phases
    cases: list[ExampleCase] = []

    # Waypoints, phase 1: the cold start (in Python), then the warm input of the next call.
    nlp = solvers.waypoints[1]
    dofs_guess = np.tile(problem.guess_dofs(vector), (K, 1))
    q_guess = np.tile(home, (K, 1))
    cold = nlp.solver_inputs(q_guess, dofs_guess, q, dofs_guess[0], home, vector, cold=True)
    cold_solver = options.waypoints.cold_solver or options.waypoints.solver
    cold_solver = dataclasses.replace(cold_solver, backend=SolverBackend.IPOPT)
    result = nlp.solver(cold_solver, owner="export").solve(*cold.values())
    max_eq, max_ineq, _, _ = nlp.violations(result)
    feasible = bool(np.all(np.isfinite(result.x))) and (
        max(max_eq, max_ineq) <= options.waypoints.feasibility_tolerance
    )
    if np.all(np.isfinite(result.x)):
        q_solution, dofs_solution = nlp.unpack(np.asarray(result.x, dtype=float))
        warm = nlp.solver_inputs(
            q_solution, dofs_solution, q, dofs_solution[0], home, vector, cold=not feasible
        )
        note = (
            "the second call at the scene: the guess (and proximal reference) is the cold "
            f"start's solution (IPOPT, {result.status.name}, "
            f"{'feasible' if feasible else 'INFEASIBLE'})"
        )
    else:  # the cold start failed: the example solves the cold start itself
        q_solution, dofs_solution, warm = q_guess, dofs_guess, cold
        note = "the cold start (home pose guess); the Python cold start failed"
    cases.append(ExampleCase(by_name[nlp.name], warm, note))

    # Timing of the K waypoints from the scene's configuration at rest (a first plan).
    timing_options = options.timing
    zero = np.zeros(problem.nq)
    for count in dict.fromkeys((K, 1)):  # all K waypoints, and the first one alone
        timing, waypoints = solvers.timing[count], q_solution[:count]
        if timing.name not in by_name:
            continue  # K = 1 with limits: IPOPT in the library, not exported
        if timing.closed_form:
            p = timing.parameter_layout().pack(
                {
                    "x0": q,
                    "v0": zero,
                    "waypoints": waypoints,
                    "time_cost": timing_options.time_cost,
                    "ctrl_cost": timing_options.ctrl_cost,
                }
            )
            empty = np.zeros(0)
            inputs = NlpInputs(empty, p, empty, empty, empty, empty, empty, empty)
            note = "x_0 = the scene's configuration at rest, x_1 = the first waypoint"
            cases.append(
                ExampleCase(by_name[timing.name], inputs, note, tau_min=timing_options.tau_min)
            )
        else:
            inputs = timing.solver_inputs(q, zero, waypoints)
            note = "a first plan (cold start) from the scene's configuration at rest"
            cases.append(ExampleCase(by_name[timing.name], inputs, note))

    # Short path along the timing's spline (solved in Python with IPOPT for the input).
    reference_options = dataclasses.replace(
        timing_options, solver=NlpSolverOptions(backend=SolverBackend.IPOPT)
    )
    plan = TimingProblem(K, problem.nq, reference_options).solve(q, zero, q_solution)
    spline = plan.spline(0.0)
    path = solvers.short_path
    phases = step_phases(0.0, path.step_times, spline.times[1:], 1, K)
    dofs = dofs_solution[phases - 1]
    inputs = path.solver_inputs(0.0, q, zero, spline, phases, dofs, vector, home, warm=False)
    note = (
        "the first short path at the scene along ξ* of the K waypoints (timing solved in "
        f"Python with IPOPT, τ = {np.array2string(plan.tau, precision=4)})"
    )
    cases.append(ExampleCase(by_name[path.name], inputs, note))
    scene = ExampleScene(
        q.copy(),
        problem.split_parameters(vector),
        feasible,
        result.status.name,
    )
    return scene, cases


def example_json(scene: ExampleScene, cases: list[ExampleCase]) -> str:
    """``example_input.json``: the same inputs, by name, for people and tests."""
    document = {
        "scene": {
            "q": scene.q.tolist(),
            "parameters": {name: np.asarray(v).tolist() for name, v in scene.parameters.items()},
            "cold_start_feasible": scene.cold_feasible,
            "cold_start_status": scene.cold_status,
        },
        "cases": [
            {
                "solver": case.solver.name,
                "kind": case.solver.kind.value,
                "note": case.note,
                "inputs": {
                    name: np.asarray(value).tolist()
                    for name, value in zip(NlpInputs.NAMES, case.inputs.values(), strict=True)
                },
                "parameters": {
                    name: np.asarray(value).tolist()
                    for name, value in case.solver.parameters.unpack(case.inputs.p).items()
                },
                **({"tau_min": case.tau_min} if case.tau_min is not None else {}),
            }
            for case in cases
        ],
    }
    return json.dumps(document, indent=1) + "\n"


def example_header(cases: list[ExampleCase]) -> str:
    lines = [
        "/* The example inputs (example_input.c); see README.md, section Example. */",
        "#ifndef EXAMPLE_INPUT_H",
        "#define EXAMPLE_INPUT_H",
        "",
        f'#include "{STATUS_HEADER}"',
        "",
        "/* The eight inputs of one solver call, in argument order. */",
        "struct example_case {",
        "  const casadi_real *x0, *p, *lbx, *ubx, *lbg, *ubg, *lam_x0, *lam_g0;",
        "};",
        "",
    ]
    for case in cases:
        name = case.solver.name
        if case.tau_min is not None:
            lines += [
                f"extern const casadi_real example_{name}_p[];",
                f"extern const casadi_real example_{name}_tau_min;",
            ]
        else:
            lines.append(f"extern const struct example_case example_{name};")
    lines += ["", "#endif /* EXAMPLE_INPUT_H */", ""]
    return "\n".join(lines)


def example_source(scene: ExampleScene, cases: list[ExampleCase]) -> str:
    lines = [
        "/* Example inputs: what the library passes each solver at one scene (phase 1).",
        f" * Scene: q = {np.array2string(scene.q, precision=4)}; the parameters are in",
        " * example_input.json. Generated by secmpc-casadi. */",
        f'#include "{EXAMPLE_HEADER}"',
        "",
    ]
    for case in cases:
        name = case.solver.name
        lines.append(f"/* {name}: {case.note}. */")
        if case.tau_min is not None:
            lines.append(c_vector(f"example_{name}_p", case.inputs.p))
            lines.append(f"const casadi_real example_{name}_tau_min = {c_number(case.tau_min)};")
            lines.append("")
            continue
        for field, value in zip(NlpInputs.NAMES, case.inputs.values(), strict=True):
            lines.append("static " + c_vector(f"{name}_{field}", value))
        members = ", ".join(f"{name}_{field}" for field in NlpInputs.NAMES)
        lines += [f"const struct example_case example_{name} = {{{members}}};", ""]
    return "\n".join(lines)


_RUNNER = r"""
/* One generated solver, through its entry points. */
struct nlp_api {
  const char* name;
  int (*eval)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int);
  int (*work)(casadi_int*, casadi_int*, casadi_int*, casadi_int*);
  int (*checkout)(void);
  void (*release)(int);
  void (*incref)(void);
  void (*decref)(void);
  void (*stats)(int, casadi_real*);
  void (*limits)(int, casadi_real, casadi_real, casadi_real);
  casadi_int nx, np, ng;
  casadi_real tolerance, max_iterations, time_budget_s, best_tolerance;
  const casadi_real* row_scale;  /* NULL: no rows, or not reported */
  const int* row_equality;
};

/* A named block of the decision vector, printed as "<solver> <name> values...". */
struct block {
  const char* name;
  casadi_int start, stop;
};

static void print_values(const char* solver, const char* key, const casadi_real* values,
    casadi_int n) {
  casadi_int i;
  printf("%s %s", solver, key);
  for (i = 0; i < n; ++i) printf(" %.17g", values[i]);
  printf("\n");
}

static void* allocate(casadi_int count, size_t size) {
  void* memory = calloc(count > 0 ? (size_t) count : 1, size);
  if (!memory) {
    fprintf(stderr, "out of memory\n");
    exit(2);
  }
  return memory;
}

/* Solve one case and print its results; returns the status. */
static enum secmpc_status run_nlp(const struct nlp_api* api, const struct example_case* c,
    const struct block* blocks, int n_blocks, const char* cost_key, int use_budget) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w, i;
  const casadi_real** arg;
  casadi_real **res, *w, *x, *g, *lam_x, *lam_g, *lam_p, f = 0;
  casadi_int* iw;
  casadi_real stats[SECMPC_NSTATS];
  enum secmpc_status status;
  int mem, code;
  api->work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  arg = (const casadi_real**) allocate(sz_arg, sizeof(*arg));
  res = (casadi_real**) allocate(sz_res, sizeof(*res));
  iw = (casadi_int*) allocate(sz_iw, sizeof(*iw));
  w = (casadi_real*) allocate(sz_w, sizeof(*w));
  x = (casadi_real*) allocate(api->nx, sizeof(*x));
  g = (casadi_real*) allocate(api->ng, sizeof(*g));
  lam_x = (casadi_real*) allocate(api->nx, sizeof(*lam_x));
  lam_g = (casadi_real*) allocate(api->ng, sizeof(*lam_g));
  lam_p = (casadi_real*) allocate(api->np, sizeof(*lam_p));
  arg[0] = c->x0; arg[1] = c->p; arg[2] = c->lbx; arg[3] = c->ubx;
  arg[4] = c->lbg; arg[5] = c->ubg; arg[6] = c->lam_x0; arg[7] = c->lam_g0;
  res[0] = x; res[1] = &f; res[2] = g; res[3] = lam_x; res[4] = lam_g; res[5] = lam_p;

  api->incref();
  mem = api->checkout();
  api->limits(mem, use_budget ? api->time_budget_s : 0.0, api->max_iterations,
      api->best_tolerance);
  code = api->eval(arg, res, iw, w, mem);
  api->stats(mem, stats);
  status = secmpc_status_of(code, stats, x, api->nx, f, api->tolerance, api->max_iterations);

  printf("%s status %s\n", api->name, secmpc_status_name(status));
  printf("%s return_code %d\n", api->name, code);
  printf("%s iterations %.17g\n", api->name, stats[SECMPC_STATS_ITERATIONS]);
  printf("%s best_iteration %.17g\n", api->name, stats[SECMPC_STATS_BEST_ITERATION]);
  printf("%s failed_qps %.17g\n", api->name, stats[SECMPC_STATS_FAILED_QPS]);
  printf("%s primal_infeasibility %.17g\n", api->name,
      stats[SECMPC_STATS_PRIMAL_INFEASIBILITY]);
  printf("%s objective %.17g\n", api->name, f);
  if (cost_key) printf("%s %s %.17g\n", api->name, cost_key, f);
  printf("%s max_violation %.17g\n", api->name,
      secmpc_max_violation(x, c->lbx, c->ubx, api->nx, g, c->lbg, c->ubg, api->ng));
  if (api->row_scale) {
    /* In the constraints' own units (violation of the row's bounds / scale; free rows,
       e.g. of a phase inactive at a short-path step, hold), bounds of x counted as
       inequalities. */
    casadi_real max_eq = 0, max_ineq = 0;
    for (i = 0; i < api->ng; ++i) {
      casadi_real violation = 0;
      if (c->lbg[i] - g[i] > violation) violation = c->lbg[i] - g[i];
      if (g[i] - c->ubg[i] > violation) violation = g[i] - c->ubg[i];
      violation /= api->row_scale[i];
      if (api->row_equality[i]) {
        if (violation > max_eq) max_eq = violation;
      } else if (violation > max_ineq) {
        max_ineq = violation;
      }
    }
    for (i = 0; i < api->nx; ++i) {
      if (c->lbx[i] - x[i] > max_ineq) max_ineq = c->lbx[i] - x[i];
      if (x[i] - c->ubx[i] > max_ineq) max_ineq = x[i] - c->ubx[i];
    }
    printf("%s max_eq_violation %.17g\n", api->name, max_eq);
    printf("%s max_ineq_violation %.17g\n", api->name, max_ineq);
  }
  printf("%s elapsed_s %.17g\n", api->name, stats[SECMPC_STATS_ELAPSED_S]);
  for (i = 0; i < n_blocks; ++i)
    if (blocks[i].stop > blocks[i].start)
      print_values(api->name, blocks[i].name, x + blocks[i].start,
          blocks[i].stop - blocks[i].start);
  print_values(api->name, "x", x, api->nx);

  api->release(mem);
  api->decref();
  free((void*) arg); free(res); free(iw); free(w);
  free(x); free(g); free(lam_x); free(lam_g); free(lam_p);
  return status;
}
"""


def _api(solver: SolverDescription) -> str:
    name, upper = solver.name, macro(solver.name)
    rows = solver.ng and len(solver.row_labels) > 0
    return (
        f"  static const struct nlp_api api = {{\n"
        f'    "{name}", {name}, {name}_work, {name}_checkout, {name}_release,\n'
        f"    {name}_incref, {name}_decref, {name}_secmpc_stats, {name}_secmpc_limits,\n"
        f"    {upper}_NX, {upper}_NP, {upper}_NG,\n"
        f"    {upper}_TOLERANCE, {upper}_MAX_ITERATIONS, {upper}_TIME_BUDGET_S,\n"
        f"    {upper}_BEST_TOLERANCE,\n"
        f"    {f'{name}_row_scale' if rows else 'NULL'}, "
        f"{f'{name}_row_equality' if rows else 'NULL'}\n"
        f"  }};\n"
    )


def main_source(cases: list[ExampleCase]) -> str:
    """``main.c``: solve every example case, print the results; ``--time-budget`` uses the
    library's time budgets (off by default: the output is then reproducible)."""
    includes = "\n".join(f'#include "{case.solver.name}.h"' for case in cases)
    calls = []
    for case in cases:
        solver = case.solver
        name = solver.name
        if solver.kind is SolverKind.TIMING_CLOSED_FORM:
            calls.append(
                f"  {{ /* {solver.title} */\n"
                f"    casadi_real tau, cost;\n"
                f"    int code = {name}(example_{name}_p, example_{name}_tau_min, &tau, &cost);\n"
                f'    printf("{name} status %s\\n", '
                f"secmpc_status_name((enum secmpc_status) code));\n"
                f'    printf("{name} tau %.17g\\n", tau);\n'
                f'    printf("{name} cost %.17g\\n", cost);\n'
                f"    if (code != SECMPC_SOLVED) failures++;\n"
                f"  }}\n"
            )
            continue
        blocks = ", ".join(
            f'{{"{block.name}", {block.start}, {block.stop}}}' for block in solver.decision
        )
        cost = '"cost"' if solver.kind is SolverKind.TIMING else "NULL"
        calls.append(
            f"  {{ /* {solver.title} */\n"
            + _api(solver)
            + f"    static const struct block blocks[] = {{{blocks}}};\n"
            f"    enum secmpc_status status = run_nlp(&api, &example_{name}, blocks,\n"
            f"        {len(solver.decision)}, {cost}, use_budget);\n"
            f"    if (status == SECMPC_FAILED) failures++;\n"
            f"  }}\n"
        )
    return f"""\
/* Example: solve the exported solvers on the inputs of example_input.c, no Python.
 *   ./main                 no time budget (reproducible output)
 *   ./main --time-budget   the library's time budgets (<NAME>_TIME_BUDGET_S)
 * Prints "<solver> <key> <values...>" lines; exits 1 if a solve FAILED.
 * Generated by secmpc-casadi; see README.md. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>

#include "{STATUS_HEADER}"
#include "{EXAMPLE_HEADER}"
{includes}
{_RUNNER}
int main(int argc, char** argv) {{
  int use_budget = 0, failures = 0, i;
  for (i = 1; i < argc; ++i) {{
    if (strcmp(argv[i], "--time-budget") == 0) {{
      use_budget = 1;
    }} else {{
      fprintf(stderr, "usage: %s [--time-budget]\\n", argv[0]);
      return 2;
    }}
  }}
{"".join(calls)}  return failures ? 1 : 0;
}}
"""
