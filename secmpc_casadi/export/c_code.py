"""The C text of an export: headers, the closed-form timing, the Makefile.

Every number written here comes from the solver descriptions
(:mod:`secmpc_casadi.export.solvers`) or from the library's own constants
(:class:`~secmpc_casadi.nlp.SolverStatus`, :data:`~secmpc_casadi.generated_sqp.STATS_FIELDS`,
:data:`~secmpc_casadi.nlp.STEP_TOLERANCE`, :data:`~secmpc_casadi.codegen.COMPILE_FLAGS`),
so the C side cannot drift from the Python one.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from pathlib import Path

import casadi as ca
import numpy as np

from secmpc_casadi.codegen import MAX_NUM_THREADS
from secmpc_casadi.export.solvers import SolverDescription, SolverKind
from secmpc_casadi.generated_sqp import STATS_FIELDS
from secmpc_casadi.nlp import STEP_TOLERANCE, NlpInputs, SolverStatus
from secmpc_casadi.vector_layout import VectorLayout

STATUS_HEADER = "secmpc.h"
#: Optimization level of the Makefile, the one the library compiles with.
OPTIMIZATION = "-O2"


def c_number(value: float) -> str:
    """A C literal that reads back as exactly ``value`` (``INFINITY`` for ±inf)."""
    value = float(value)
    if math.isnan(value):
        return "NAN"
    if math.isinf(value):
        return "INFINITY" if value > 0 else "-INFINITY"
    text = repr(value)
    return text if any(c in text for c in ".eE") else text + ".0"


def c_array(values: Sequence[float], per_line: int = 6) -> str:
    """The body of an initializer list, a few numbers per line."""
    items = [c_number(v) for v in values]
    lines = [", ".join(items[i : i + per_line]) for i in range(0, len(items), per_line)]
    return ",\n  ".join(lines)


def macro(*parts: str) -> str:
    """An upper-case C macro name from name parts (``.`` and other symbols → ``_``)."""
    return re.sub(r"[^A-Za-z0-9_]", "_", "_".join(parts)).upper()


def status_header() -> str:
    """``secmpc.h``: the status codes and statistics shared by every exported solver."""
    statuses = ",\n".join(f"  SECMPC_{status.name} = {i}" for i, status in enumerate(SolverStatus))
    names = "\n".join(
        f'    case SECMPC_{status.name}: return "{status.name}";' for status in SolverStatus
    )
    stats = "\n".join(
        f"#define SECMPC_STATS_{field.upper()} {i}" for i, field in enumerate(STATS_FIELDS)
    )
    return f"""\
/* Status codes and statistics of the solvers exported by secmpc-casadi (see README.md). */
#ifndef SECMPC_H
#define SECMPC_H

#include <math.h>

#ifndef casadi_real
#define casadi_real double
#endif
#ifndef casadi_int
#define casadi_int long long int
#endif

#ifdef __cplusplus
extern "C" {{
#endif

/* The outcome of one solve (secmpc_casadi.SolverStatus). The generated SQP never
   reports SECMPC_INFEASIBLE (the library's IPOPT retries do) nor
   SECMPC_CONSTRAINT_VIOLATION (the library's check of a timing spline against its
   limits). */
enum secmpc_status {{
{statuses}
}};

/* Entries of the statistics that <name>_secmpc_stats(mem, out) copies into out. */
{stats}
#define SECMPC_NSTATS {len(STATS_FIELDS)}

/* An SQP step of at most this infinity norm is a vanished step. */
#define SECMPC_STEP_TOLERANCE {c_number(STEP_TOLERANCE)}

static inline const char* secmpc_status_name(enum secmpc_status status) {{
  switch (status) {{
{names}
  }}
  return "UNKNOWN";
}}

/* The status of one call, as secmpc_casadi.nlp.compiled_status derives it:
   code: the solver's return value; stats: its <name>_secmpc_stats; x (nx entries), f:
   the returned iterate and objective; tolerance: <NAME>_TOLERANCE; max_iter: the
   iteration cap passed to <name>_secmpc_limits (<NAME>_MAX_ITERATIONS or lower). */
static inline enum secmpc_status secmpc_status_of(int code, const casadi_real* stats,
    const casadi_real* x, casadi_int nx, casadi_real f, casadi_real tolerance,
    casadi_real max_iter) {{
  casadi_int i;
  if (code != 0 || !isfinite(f)) return SECMPC_FAILED;
  for (i = 0; i < nx; ++i) if (!isfinite(x[i])) return SECMPC_FAILED;
  if (stats[SECMPC_STATS_PRIMAL_INFEASIBILITY] < tolerance
      && stats[SECMPC_STATS_DUAL_INFEASIBILITY] < tolerance) return SECMPC_SOLVED;
  if (stats[SECMPC_STATS_TIME_LIMIT] != 0) return SECMPC_TIME_LIMIT;
  if (stats[SECMPC_STATS_ITERATIONS] >= max_iter) return SECMPC_ITERATION_LIMIT;
  if (stats[SECMPC_STATS_STEP_NORM] <= SECMPC_STEP_TOLERANCE) return SECMPC_STEP_TOO_SMALL;
  return SECMPC_FAILED;
}}

/* Largest violation of lbx <= x <= ubx and lbg <= g <= ubg (in the solver's, scaled,
   rows), as secmpc_casadi.nlp.max_violation. */
static inline casadi_real secmpc_max_violation(const casadi_real* x, const casadi_real* lbx,
    const casadi_real* ubx, casadi_int nx, const casadi_real* g, const casadi_real* lbg,
    const casadi_real* ubg, casadi_int ng) {{
  casadi_real worst = 0;
  casadi_int i;
  for (i = 0; i < nx; ++i) {{
    if (lbx[i] - x[i] > worst) worst = lbx[i] - x[i];
    if (x[i] - ubx[i] > worst) worst = x[i] - ubx[i];
  }}
  for (i = 0; i < ng; ++i) {{
    if (lbg[i] - g[i] > worst) worst = lbg[i] - g[i];
    if (g[i] - ubg[i] > worst) worst = g[i] - ubg[i];
  }}
  return worst;
}}

#ifdef __cplusplus
}} /* extern "C" */
#endif

#endif /* SECMPC_H */
"""


def _layout_macros(prefix: str, layout: VectorLayout, letter: str) -> list[str]:
    lines = []
    for block in layout:
        name = macro(prefix, letter, block.name)
        lines.append(f"#define {name} {block.start}")
        lines.append(f"#define {name}_SIZE {block.size}")
    return lines


def _static_array(kind: str, name: str, values: Sequence[float], size_macro: str) -> str:
    if kind == "int":
        body = ", ".join(str(int(v)) for v in values)
        return f"static const int {name}[{size_macro}] = {{\n  {body}\n}};"
    return f"static const casadi_real {name}[{size_macro}] = {{\n  {c_array(values)}\n}};"


def solver_header(solver: SolverDescription, function: ca.Function) -> str:
    """``<name>.h`` of a generated solver: sizes, layouts, bounds, entry points."""
    name, upper = solver.name, macro(solver.name)
    options = solver.options
    budget = options.time_budget_s or 0.0
    lines = [
        f"/* {name}: {solver.title}.",
        f" * Generated by secmpc-casadi with CasADi {ca.__version__}; see README.md, section",
        f" * `{name}`, for every input, output and parameter.",
        " *",
        " * int status = " + f"{name}(arg, res, iw, w, mem) with",
        " *   arg = {x0, p, lbx, ubx, lbg, ubg, lam_x0, lam_g0}, res = {x, f, g, lam_x, lam_g,",
        f" *   lam_p}}, iw and w of {upper}_SZ_IW and {upper}_SZ_W entries, mem from",
        f" *   {name}_checkout(). */",
        f"#ifndef {upper}_H",
        f"#define {upper}_H",
        "",
        f'#include "{STATUS_HEADER}"',
        "",
        "#ifdef __cplusplus",
        'extern "C" {',
        "#endif",
        "",
        "/* Sizes: decision variables, parameters, constraint rows, work arrays. */",
        f"#define {upper}_NX {solver.nx}",
        f"#define {upper}_NP {solver.np}",
        f"#define {upper}_NG {solver.ng}",
        f"#define {upper}_SZ_ARG {function.sz_arg()}",
        f"#define {upper}_SZ_RES {function.sz_res()}",
        f"#define {upper}_SZ_IW {function.sz_iw()}",
        f"#define {upper}_SZ_W {function.sz_w()}",
        "",
        "/* Settings: tolerance and iteration cap are compiled in; the library passes",
        "   <name>_secmpc_limits(mem, TIME_BUDGET_S, MAX_ITERATIONS, BEST_TOLERANCE). */",
        f"#define {upper}_TOLERANCE {c_number(options.tolerance)}",
        f"#define {upper}_MAX_ITERATIONS {options.max_iterations}",
        f"#define {upper}_TIME_BUDGET_S {c_number(budget)}",
        f"#define {upper}_BEST_TOLERANCE {c_number(solver.best_tolerance)}",
        "",
        "/* Argument and result positions. */",
        *(f"#define {macro(upper, 'ARG', n)} {i}" for i, n in enumerate(NlpInputs.NAMES)),
        *(f"#define {macro(upper, 'RES', n)} {i}" for i, n in enumerate(NlpInputs.OUTPUTS)),
        "",
        "/* Blocks of the parameter vector p: first index and size. */",
        *_layout_macros(upper, solver.parameters, "P"),
        "",
        "/* Blocks of the decision vector x: first index and size. */",
        *_layout_macros(upper, solver.decision, "X"),
        "",
    ]
    if solver.lbx is not None:
        lines += [
            "/* Bounds of x the library passes (joint limits, manipulation dof bounds). */",
            _static_array("real", f"{name}_lbx", solver.lbx, f"{upper}_NX"),
            _static_array("real", f"{name}_ubx", solver.ubx, f"{upper}_NX"),
            "",
        ]
    if solver.ng and solver.lbg is not None:
        lines += [
            "/* Bounds of g the library passes (equality rows: lbg = ubg = 0). */",
            _static_array("real", f"{name}_lbg", solver.lbg, f"{upper}_NG"),
            _static_array("real", f"{name}_ubg", solver.ubg, f"{upper}_NG"),
            "",
        ]
    if solver.ng and solver.row_labels:
        lines += [
            "/* Per row of g: g = scale * phi, and whether the row is an equality. */",
            _static_array("real", f"{name}_row_scale", solver.row_scales, f"{upper}_NG"),
            _static_array("int", f"{name}_row_equality", solver.row_equality, f"{upper}_NG"),
            "",
        ]
    if solver.kind is SolverKind.SHORT_PATH and solver.ng:
        lines += [
            "/* Per row of g: its phase (0: every phase) and its step (0-based). */",
            _static_array("int", f"{name}_row_phase", solver.row_phases, f"{upper}_NG"),
            _static_array("int", f"{name}_row_step", solver.row_steps, f"{upper}_NG"),
            "",
            "/* lbg, ubg for the phase active at each of the N steps (phases[i] in 1..K):",
            "   rows of that phase and of every phase hold (phi <= 0, equalities phi = 0),",
            "   the others are free. */",
            f"static inline void {name}_constraint_bounds(const int* phases, casadi_real* lbg,",
            "    casadi_real* ubg) {",
            "  int i;",
            f"  for (i = 0; i < {upper}_NG; ++i) {{",
            f"    int active = {name}_row_phase[i] == 0",
            f"        || phases[{name}_row_step[i]] == {name}_row_phase[i];",
            f"    lbg[i] = active && {name}_row_equality[i] ? 0.0 : -INFINITY;",
            "    ubg[i] = active ? 0.0 : INFINITY;",
            "  }",
            "}",
            "",
        ]
    if solver.kind is SolverKind.TIMING:
        lines += _timing_bounds(solver)
    lines += [
        "/* Entry points (CasADi's generated interface). */",
        f"int {name}(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w,",
        "    int mem);",
        f"int {name}_checkout(void);",
        f"void {name}_release(int mem);",
        f"void {name}_incref(void);",
        f"void {name}_decref(void);",
        f"casadi_int {name}_n_in(void);",
        f"casadi_int {name}_n_out(void);",
        f"const char* {name}_name_in(casadi_int i);",
        f"const char* {name}_name_out(casadi_int i);",
        f"const casadi_int* {name}_sparsity_in(casadi_int i);",
        f"const casadi_int* {name}_sparsity_out(casadi_int i);",
        f"int {name}_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw,",
        "    casadi_int* sz_w);",
        f"int {name}_max_num_threads(void);",
        "",
        "/* secmpc instrumentation, per memory slot: the statistics of the last call",
        "   (SECMPC_NSTATS entries, see secmpc.h), and the limits of the next calls",
        "   (budget_s <= 0: no time budget; max_iter <= 0: the compiled cap). */",
        f"void {name}_secmpc_stats(int mem, casadi_real* out);",
        f"void {name}_secmpc_limits(int mem, casadi_real budget_s, casadi_real max_iter,",
        "    casadi_real best_tolerance);",
        "",
        "#ifdef __cplusplus",
        '} /* extern "C" */',
        "#endif",
        "",
        f"#endif /* {upper}_H */",
        "",
    ]
    return "\n".join(lines)


def _timing_bounds(solver: SolverDescription) -> list[str]:
    """``<name>_bounds``: τ ≥ τ_min, the velocity limits on v, g ≤ 0."""
    name, upper = solver.name, macro(solver.name)
    tau = solver.decision.block("tau")
    blocks = {block.name: block for block in solver.decision}
    velocity_block = blocks.get("v")
    has_velocity_limit = "max_velocity" in solver.parameters.names
    if "s" in blocks and has_velocity_limit:
        return [
            "/* Bounds: tau >= tau_min, |s_k| <= min_i max_velocity_i / |t_k,i| (see",
            "   README.md), g <= 0. No helper for the tangent mode with velocity limits. */",
            "",
        ]
    lines = [
        "/* The bounds the library passes: tau >= tau_min"
        + (", |v_k,i| <= max_velocity_i (read from p)" if has_velocity_limit else "")
        + ", g <= 0. */",
        f"static inline void {name}_bounds(const casadi_real* p, casadi_real tau_min,",
        "    casadi_real* lbx, casadi_real* ubx, casadi_real* lbg, casadi_real* ubg) {",
        "  int i;",
        "  (void) p;",
        f"  for (i = 0; i < {upper}_NX; ++i) {{ lbx[i] = -INFINITY; ubx[i] = INFINITY; }}",
        f"  for (i = {tau.start}; i < {tau.stop}; ++i) lbx[i] = tau_min;",
    ]
    if has_velocity_limit and velocity_block is not None:
        limit = solver.parameters.block("max_velocity")
        lines += [
            f"  for (i = {velocity_block.start}; i < {velocity_block.stop}; ++i) {{",
            f"    casadi_real bound = p[{limit.start} + (i - {velocity_block.start}) % "
            f"{limit.size}];",
            "    lbx[i] = -bound; ubx[i] = bound;",
            "  }",
        ]
    lines += [
        f"  for (i = 0; i < {upper}_NG; ++i) {{ lbg[i] = -INFINITY; ubg[i] = 0.0; }}",
        "}",
        "",
    ]
    return lines


def closed_form_header(solver: SolverDescription) -> str:
    """``<name>.h`` of the closed-form K = 1 timing."""
    name, upper = solver.name, macro(solver.name)
    lines = [
        f"/* {name}: {solver.title}; see README.md, section `{name}`. */",
        f"#ifndef {upper}_H",
        f"#define {upper}_H",
        "",
        f'#include "{STATUS_HEADER}"',
        "",
        "#ifdef __cplusplus",
        'extern "C" {',
        "#endif",
        "",
        f"#define {upper}_NP {solver.np}",
        "",
        "/* Blocks of the parameter vector p: first index and size. */",
        *_layout_macros(upper, solver.parameters, "P"),
        "",
        "/* The optimal tau_1 >= tau_min and its cost, from the packed p; returns 0",
        "   (SECMPC_SOLVED, the global optimum), or SECMPC_FAILED for a non-finite input. */",
        f"int {name}(const casadi_real* p, casadi_real tau_min, casadi_real* tau,",
        "    casadi_real* cost);",
        "",
        "#ifdef __cplusplus",
        '} /* extern "C" */',
        "#endif",
        "",
        f"#endif /* {upper}_H */",
        "",
    ]
    return "\n".join(lines)


def closed_form_source(solver: SolverDescription, dimension: int) -> str:
    """``<name>.c``: the K = 1 timing's global optimum, as ``TimingProblem`` computes it.

    f(τ) = c τ + α (12 |Δ|² τ⁻³ − 12 Δ·v0 τ⁻² + 4 |v0|² τ⁻¹), Δ = x1 − x0; its stationary
    points are the real roots of P(τ) = c τ⁴ − 4α |v0|² τ² + 24α (Δ·v0) τ − 36α |Δ|².
    P is monotone between the roots of P' (a cubic, solved in closed form), so each
    root above τ_min is bracketed and bisected to machine precision; the optimum is the
    candidate (τ_min first, then the roots) of least cost.
    """
    name = solver.name
    p = {block.name: block for block in solver.parameters}
    return f"""\
/* {name}: {solver.title} (see README.md). */
#include "{name}.h"

#include <math.h>

static casadi_real {name}_objective(casadi_real c, casadi_real a, casadi_real dd,
    casadi_real dv, casadi_real vv, casadi_real tau) {{
  return c * tau + a * (12 * dd / (tau * tau * tau) - 12 * dv / (tau * tau) + 4 * vv / tau);
}}

static casadi_real {name}_quartic(const casadi_real* k, casadi_real t) {{
  return (((k[0] * t) * t + k[1]) * t + k[2]) * t + k[3];
}}

/* Real roots of t^3 + p t + q = 0, sorted; returns their count. */
static int {name}_cubic(casadi_real p, casadi_real q, casadi_real* roots) {{
  const casadi_real pi = 3.14159265358979323846;
  int n, i, j;
  if (p == 0 && q == 0) {{
    roots[0] = 0;
    return 1;
  }}
  {{
    casadi_real half = q / 2, third = p / 3;
    casadi_real discriminant = half * half + third * third * third;
    if (discriminant > 0) {{
      casadi_real s = sqrt(discriminant);
      roots[0] = cbrt(-half + s) + cbrt(-half - s);
      n = 1;
    }} else {{
      casadi_real r = 2 * sqrt(-third);
      casadi_real argument = (3 * q / (2 * p)) * sqrt(-3 / p);
      if (argument > 1) argument = 1;
      if (argument < -1) argument = -1;
      for (i = 0; i < 3; ++i) roots[i] = r * cos(acos(argument) / 3 - 2 * pi * i / 3);
      n = 3;
    }}
  }}
  for (i = 0; i < n; ++i)
    for (j = i + 1; j < n; ++j)
      if (roots[j] < roots[i]) {{ casadi_real t = roots[i]; roots[i] = roots[j]; roots[j] = t; }}
  return n;
}}

int {name}(const casadi_real* p, casadi_real tau_min, casadi_real* tau, casadi_real* cost) {{
  const casadi_real* x0 = p + {p["x0"].start};
  const casadi_real* v0 = p + {p["v0"].start};
  const casadi_real* x1 = p + {p["waypoints"].start};
  casadi_real c = p[{p["time_cost"].start}], a = p[{p["ctrl_cost"].start}];
  casadi_real dd = 0, dv = 0, vv = 0, best = tau_min, best_cost;
  int i;
  for (i = 0; i < {dimension}; ++i) {{
    casadi_real delta = x1[i] - x0[i];
    dd += delta * delta;
    dv += delta * v0[i];
    vv += v0[i] * v0[i];
  }}
  if (!(isfinite(dd) && isfinite(dv) && isfinite(vv) && isfinite(c) && isfinite(a)
        && isfinite(tau_min) && c > 0 && tau_min > 0)) {{
    *tau = NAN;
    *cost = NAN;
    return SECMPC_FAILED;
  }}
  best_cost = {name}_objective(c, a, dd, dv, vv, tau_min);
  if (a > 0) {{
    /* P(t) = c t^4 + k1 t^2 + k2 t + k3; P'(t) = 4 c t^3 + 2 k1 t + k2. */
    casadi_real k[4];
    casadi_real critical[3], edges[5], upper;
    int n_critical, n_edges = 0;
    k[0] = c;
    k[1] = -4 * a * vv;
    k[2] = 24 * a * dv;
    k[3] = -36 * a * dd;
    /* Every root lies below the Cauchy bound 1 + max |k_i / c|. */
    upper = fabs(k[1]);
    if (fabs(k[2]) > upper) upper = fabs(k[2]);
    if (fabs(k[3]) > upper) upper = fabs(k[3]);
    upper = 1 + upper / c;
    n_critical = {name}_cubic(k[1] / (2 * c), k[2] / (4 * c), critical);
    edges[n_edges++] = tau_min;
    for (i = 0; i < n_critical; ++i)
      if (critical[i] > tau_min && critical[i] < upper) edges[n_edges++] = critical[i];
    edges[n_edges++] = upper > tau_min ? upper : tau_min;
    for (i = 0; i + 1 < n_edges; ++i) {{
      casadi_real lo = edges[i], hi = edges[i + 1];
      casadi_real f_lo = {name}_quartic(k, lo), f_hi = {name}_quartic(k, hi), root;
      if (f_hi == 0 && hi > tau_min) {{
        root = hi;
      }} else if (f_lo * f_hi < 0) {{
        int step;
        for (step = 0; step < 2000; ++step) {{
          casadi_real mid = 0.5 * (lo + hi), f_mid;
          if (mid <= lo || mid >= hi) break;
          f_mid = {name}_quartic(k, mid);
          if (f_mid == 0) {{ lo = hi = mid; break; }}
          if ((f_mid < 0) == (f_lo < 0)) {{ lo = mid; f_lo = f_mid; }} else hi = mid;
        }}
        root = fabs({name}_quartic(k, lo)) <= fabs({name}_quartic(k, hi)) ? lo : hi;
      }} else {{
        continue;
      }}
      if (root > tau_min) {{
        casadi_real value = {name}_objective(c, a, dd, dv, vv, root);
        if (value < best_cost) {{ best = root; best_cost = value; }}
      }}
    }}
  }}
  *tau = best;
  *cost = best_cost;
  return SECMPC_SOLVED;
}}
"""


def casadi_directory() -> str:
    """The CasADi wheel's folder, whose headers and static archives some solvers use."""
    return str(Path(ca.__file__).parent)


def external_flags(solvers: Sequence[SolverDescription]) -> tuple[list[str], list[str]]:
    """The include flags and the archives of every solver's ``link_flags`` (each once, in
    order), with the CasADi folder written ``$(CASADI_DIR)``."""
    root = casadi_directory()
    includes, archives = [], []
    for solver in solvers:
        for flag in solver.link_flags:
            flag = flag.replace(root, "$(CASADI_DIR)")
            target = includes if flag.startswith("-I") else archives
            if flag not in target:
                target.append(flag)
    return includes, archives


def makefile(task: str, solvers: Sequence[SolverDescription], example: bool) -> str:
    """Builds ``lib<name>.so`` and ``lib<name>.a`` per solver, ``lib<task>_solvers.*`` with
    all of them, and the example program ``main``. Solvers that use DAQP compile with
    its headers and link its static archive, both from the CasADi wheel (``CASADI_DIR``)."""
    names = " \\\n  ".join(solver.name for solver in solvers)
    includes, archives = external_flags(solvers)
    external = ""
    if includes or archives:
        users = ", ".join(solver.name for solver in solvers if solver.link_flags)
        external = f"""
# The QP solver DAQP of {users}: its headers and static archive, from the CasADi
# wheel the export was made with (CasADi {ca.__version__}); set CASADI_DIR to use another copy.
CASADI_DIR = {casadi_directory()}
EXTERNAL_CFLAGS = {" ".join(includes)}
EXTERNAL_LIBS = {" ".join(archives)}
"""
    extra_cflags = " $(EXTERNAL_CFLAGS)" if external else ""
    extra_libs = "$(EXTERNAL_LIBS) " if external else ""
    program = "main" if example else ""
    example_rules = (
        """
main: main.o example_input.o $(STATIC)
\t$(CC) $(LDFLAGS) main.o example_input.o $(STATIC) $(LDLIBS) -o $@

main.o example_input.o: example_input.h secmpc.h $(SOLVERS:%=%.h)

run: main
\t./main
"""
        if example
        else ""
    )
    return f"""\
# Generated by secmpc-casadi for the task {task}; see README.md.
#   make            shared and static library of every solver{" and the example" if example else ""}
#   make -j4        the same, four compilers at a time (the large solvers take a while)
#   make run        build and run the example program
#   make OPT=-O1    another optimization level (the library compiles with {OPTIMIZATION})
#   make OPT='{OPTIMIZATION} -march=native'  for this machine's CPU only, as the library
#                   builds by default (faster; the default build runs on any CPU)
# CC, CFLAGS, LDFLAGS and LDLIBS may be overridden as usual.

OPT = {OPTIMIZATION}{external}
CFLAGS = $(OPT) -fPIC -DCASADI_MAX_NUM_THREADS={MAX_NUM_THREADS}{extra_cflags}
LDLIBS = {extra_libs}-lm

SOLVERS = \\
  {names}

SHARED = $(SOLVERS:%=lib%.so)
STATIC = $(SOLVERS:%=lib%.a)
ALL = lib{task}_solvers.so lib{task}_solvers.a

all: $(SHARED) $(STATIC) $(ALL) {program}

%.o: %.c %.h secmpc.h
\t$(CC) $(CFLAGS) -c $< -o $@

lib%.so: %.o
\t$(CC) $(LDFLAGS) -shared $< $(LDLIBS) -o $@

lib%.a: %.o
\t$(AR) rcs $@ $<

lib{task}_solvers.so: $(SOLVERS:%=%.o)
\t$(CC) $(LDFLAGS) -shared $^ $(LDLIBS) -o $@

lib{task}_solvers.a: $(SOLVERS:%=%.o)
\t$(AR) rcs $@ $^
{example_rules}
clean:
\trm -f *.o $(SHARED) $(STATIC) $(ALL) {program}

.PHONY: all run clean
.SECONDARY:
"""


def c_vector(name: str, values: np.ndarray) -> str:
    """A ``const casadi_real`` array definition (a one-entry zero for an empty one, which
    C does not allow; its size is passed separately)."""
    values = np.asarray(values, dtype=float).ravel()
    if values.size == 0:
        return f"const casadi_real {name}[1] = {{0.0}}; /* empty */"
    return f"const casadi_real {name}[{values.size}] = {{\n  {c_array(values)}\n}};"
