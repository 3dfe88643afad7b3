"""The README of an export: every input and output of every solver.

The tables (parameter and decision layouts, constraint rows, sizes, settings) are read
from the solver descriptions, which read them from the sub-problem objects; the prose
says what the library passes in each input, with the Python method that computes it.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from secmpc_casadi.codegen import MAX_NUM_THREADS
from secmpc_casadi.export.c_code import (
    OPTIMIZATION,
    STATUS_HEADER,
    casadi_directory,
    external_flags,
    macro,
)
from secmpc_casadi.export.example import (
    EXAMPLE_HEADER,
    EXAMPLE_JSON,
    EXAMPLE_SOURCE,
    MAIN,
    ExampleCase,
    ExampleScene,
)
from secmpc_casadi.export.solvers import SolverDescription, SolverKind, TaskSolvers
from secmpc_casadi.generated_sqp import STATS_FIELDS
from secmpc_casadi.nlp import STEP_TOLERANCE, NlpInputs, SolverStatus
from secmpc_casadi.vector_layout import VectorLayout

#: Meaning of each entry of ``<name>_secmpc_stats``.
STATS_MEANING = {
    "iterations": "SQP iterations of the call",
    "primal_infeasibility": "∞-norm of the bound and constraint violation of the returned "
    "iterate (scaled rows)",
    "dual_infeasibility": "∞-norm of the Lagrangian gradient of the returned iterate",
    "step_norm": "∞-norm of the last SQP step",
    "failed_qps": "QPs of the SQP that failed",
    "time_limit": "1 when the time budget stopped the call, else 0",
    "best_iteration": "the iteration whose iterate was returned (the best one seen, unless "
    "the last converged)",
    "elapsed_s": "wall time of the call [s] (CLOCK_MONOTONIC)",
}

#: What the status means and when :func:`~secmpc_casadi.nlp.compiled_status` gives it.
STATUS_RULE = {
    SolverStatus.FAILED: "return code ≠ 0, or a non-finite x or f; also anything the rules "
    "below do not cover",
    SolverStatus.SOLVED: "primal_infeasibility < TOLERANCE and dual_infeasibility < TOLERANCE",
    SolverStatus.TIME_LIMIT: "time_limit = 1: the budget was spent; x is the best iterate",
    SolverStatus.ITERATION_LIMIT: "iterations ≥ the cap passed to `_secmpc_limits`; x is the "
    "best iterate",
    SolverStatus.STEP_TOO_SMALL: f"step_norm ≤ {STEP_TOLERANCE:g} (SECMPC_STEP_TOLERANCE) "
    "before the tolerance was met",
    SolverStatus.INFEASIBLE: "never from the generated SQP (the library's IPOPT retries only)",
    SolverStatus.CONSTRAINT_VIOLATION: "never from the generated SQP: the library gives it "
    "to a timing result whose spline breaks a velocity, acceleration or jerk limit by more "
    "than 1e-6 (checked on the spline's exact maxima, not on the rows); check the same "
    "before acting on a result",
}

_OUTPUTS = {
    "x": "the returned iterate z (the best one seen unless the last converged)",
    "f": "objective at x",
    "g": "constraint rows at x (scaled: scale · φ)",
    "lam_x": "multipliers of the bounds of x (warm start of the next call)",
    "lam_g": "multipliers of the rows of g (warm start of the next call)",
    "lam_p": "not computed (the solvers are built without `calc_lam_p`): left as passed",
}


def _shape(shape: tuple[int, ...]) -> str:
    return "scalar" if not shape else " × ".join(str(n) for n in shape)


def _layout_table(layout: VectorLayout, upper: str, letter: str) -> list[str]:
    lines = [
        "| block | indices | shape (row-major) | meaning | macro |",
        "|---|---|---|---|---|",
    ]
    for block in layout:
        indices = f"{block.start}:{block.stop}" if block.size else "(empty)"
        lines.append(
            f"| `{block.name}` | {indices} | {_shape(block.shape)} | {block.description} | "
            f"`{macro(upper, letter, block.name)}` |"
        )
    return lines


_SUMMARY = {
    SolverKind.WAYPOINTS: (
        "min over x_{κ:K}, x_k = (q_k, d_k): Σ_k ‖q_k − q_{k−1}‖² + w_h ‖q_k − q_home‖² "
        "+ w_q ‖q_k − q̄_k‖² + w_d ‖d_k − d̄_k‖², subject to the waypoint constraints "
        "φ̂_k(x_k) and the running constraints φ̄_k(x_{k−1}, x_k) of each phase, joint "
        "limits and manipulation dof bounds; x_{κ−1} = (q_start, dofs_start). "
        "Python: `WaypointsNlp`, inputs from `WaypointsNlp.solver_inputs`."
    ),
    SolverKind.TIMING: (
        "min over τ_{1:K}, v_{1:K−1}: time_cost · Σ τ_k + ctrl_cost · Σ ψ(x_{k−1}, v_{k−1}, "
        "x_k, v_k, τ_k), τ_k ≥ τ_min, with x_0 = x0, v_0 = v0, v_K = 0 and ψ the squared "
        "acceleration of the cubic Hermite piece. Python: `TimingProblem`, inputs from "
        "`TimingProblem.solver_inputs`."
    ),
    SolverKind.TIMING_CLOSED_FORM: (
        "K = 1: min over τ ≥ τ_min of f(τ) = c τ + α (12 |Δ|² τ⁻³ − 12 Δ·v0 τ⁻² + 4 |v0|² "
        "τ⁻¹), Δ = x1 − x0, c = time_cost, α = ctrl_cost. The library solves it in closed "
        "form (CasADi's SQP with qrqp corrupts the heap on one-variable problems): the "
        "stationary points are the real roots of the quartic P(τ) = c τ⁴ − 4α |v0|² τ² "
        "+ 24α (Δ·v0) τ − 36α |Δ|², and the optimum is the candidate (τ_min, or a root "
        "above it) of least f. The exported C function brackets the roots between the "
        "stationary points of P (a cubic in closed form) and bisects them to machine "
        "precision. Python: `TimingProblem(1, d).solve`."
    ),
    SolverKind.SHORT_PATH: (
        "min over q_{1:N}: Δ Σ_i α ‖a_i − a*_i‖² + Δ Σ_i ‖q_i − ξ*(t_i)‖² + Δ w_h Σ_i ‖q_i − "
        "q_home‖², a_i = (q_{i+1} − 2 q_i + q_{i−1}) / Δ² with q_0 = q_start and the virtual "
        "q_{−1} = q_start − Δ v_start (a*_i: the same differences of the reference, when "
        "reference_acceleration), subject to the running constraints of the phase active "
        "at each step and joint limits. Python: `ShortPathSolver`, inputs from "
        "`ShortPathSolver.solver_inputs`."
    ),
}


def _inputs_passed(solver: SolverDescription, task: TaskSolvers) -> dict[str, str]:
    """What the library passes in each input of ``solver``."""
    name = solver.name
    if solver.kind is SolverKind.WAYPOINTS:
        return {
            "x0": "the guess: the last solution of these waypoints (after a phase change "
            "its tail; on a cold start or a re-seed the home pose and the dofs' guess), "
            "packed as x and clipped to [lbx, ubx]; the same values are the references "
            "`q_reference`, `dofs_reference` of p",
            "p": "see *Parameter vector p*",
            "lbx": f"constant, `{name}_lbx` in the header: joint limits (with the task's "
            "margin) for each waypoint's q, the manipulation dof bounds",
            "ubx": f"constant, `{name}_ubx`",
            "lbg": f"constant, `{name}_lbg`: 0 for equality rows, −inf for inequality rows",
            "ubg": f"constant, `{name}_ubg`: 0",
            "lam_x0": "`lam_x` of the last call when it was a feasible warm solve, else zeros",
            "lam_g0": "`lam_g` of the last call when it was a feasible warm solve, else zeros",
        }
    if solver.kind is SolverKind.TIMING:
        tau_min = task.options.timing.tau_min
        return {
            "x0": "warm: the last solution's x (τ raised to τ_min; after passing a waypoint, "
            "the last solution without its first piece, `TimingResult.drop_first_piece`); "
            "cold: τ_k = max((36 ctrl_cost |x_k − x_{k−1}|² / time_cost)^{1/4}, 10 τ_min), "
            "v_k = (x_{k+1} − x_{k−1}) / (τ_k + τ_{k+1})",
            "p": "see *Parameter vector p*",
            "lbx": f"τ_min (options: {tau_min} s) for τ, −inf for v (or −max_velocity); "
            f"`{name}_bounds(p, tau_min, lbx, ubx, lbg, ubg)` fills all four",
            "ubx": "+inf (or +max_velocity for v)",
            "lbg": "−inf",
            "ubg": "0",
            "lam_x0": "warm: the last solution's `lam_x`; cold: zeros",
            "lam_g0": "warm: the last solution's `lam_g`; cold: zeros",
        }
    return {
        "x0": "the last path at the step times (the reference ξ*(t_i) beyond its end, or "
        "without one), clipped to [lbx, ubx]",
        "p": "see *Parameter vector p*",
        "lbx": f"constant, `{name}_lbx`: the joint limits at every step",
        "ubx": f"constant, `{name}_ubx`",
        "lbg": f"per call from the phase of each step: `{name}_constraint_bounds(phases, "
        "lbg, ubg)`; rows of the active phase (and of every phase) 0 for equalities, −inf "
        "for inequalities; the other phases' rows −inf",
        "ubg": "0 for active rows, +inf for the others",
        "lam_x0": "`lam_x` of the last usable path, zeros after a failure",
        "lam_g0": "`lam_g` of the last usable path, zero for the rows inactive now",
    }


def _rows_table(solver: SolverDescription) -> list[str]:
    if not solver.rows:
        return ["No constraint rows (ng = 0): pass empty (or NULL) `lbg`, `ubg`, `lam_g0`."]
    if solver.kind is SolverKind.WAYPOINTS:
        lines = ["| rows | constraint | kind | scale |", "|---|---|---|---|"]
        for row in solver.rows:
            kind = "φ = 0" if row.equality else "φ ≤ 0"
            lines.append(f"| {row.start}:{row.stop} | {row.label} | {kind} | {row.scale:g} |")
        return lines
    if solver.kind is SolverKind.TIMING:
        row = solver.rows[0]
        lines = [
            f"Rows {row.start}:{row.stop}: {row.label}; {row.per_step} rows per piece, piece "
            f"k (1-based) in rows (k−1)·{row.per_step} + offset, each block one row per dof:",
            "",
            "| offset | row (≤ 0) |",
            "|---|---|",
        ]
        lines += [f"| {m.start}:{m.stop} | {m.label} |" for m in row.members]
        return lines
    lines = [
        "Each block holds one phase's rows at every step, step-major: step i (0-based, "
        "constraining q_{i+1}) has rows `start + i · per_step + offset`. Only the blocks of "
        "the phase active at a step (and of every phase) are bounded, see *lbg*.",
        "",
        "| rows | block | per step | offset | constraint | kind | scale |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in solver.rows:
        where = f"phase {row.phase}" if row.phase else "every phase"
        for index, member in enumerate(row.members):
            kind = "φ = 0" if member.equality else "φ ≤ 0"
            constraint = member.label.split(": ", 1)[-1]
            head = (
                (f"{row.start}:{row.stop}", where, str(row.per_step))
                if index == 0
                else ("", "", "")
            )
            lines.append(
                f"| {head[0]} | {head[1]} | {head[2]} | {member.start}:{member.stop} | "
                f"{constraint} | {kind} | {member.scale:g} |"
            )
    return lines


def _solver_section(solver: SolverDescription, task: TaskSolvers) -> list[str]:
    name, upper = solver.name, macro(solver.name)
    lines = [f"## `{name}`", "", f"**{solver.title}.** {_SUMMARY[solver.kind]}", ""]
    if solver.kind is SolverKind.TIMING_CLOSED_FORM:
        lines += [
            f"Files: `{name}.c`, `{name}.h`, `lib{name}.so`, `lib{name}.a`.",
            "",
            "```c",
            f"int {name}(const casadi_real* p, casadi_real tau_min, casadi_real* tau,",
            "    casadi_real* cost);  /* returns SECMPC_SOLVED (0), or SECMPC_FAILED on a "
            "non-finite input */",
            "```",
            "",
            f"`p` has {solver.np} entries (`{upper}_NP`), the layout of the K = 1 timing "
            "problem; `tau_min` is the lower bound of τ (options: "
            f"{task.options.timing.tau_min} s). With velocity, acceleration or jerk "
            "limits the K = 1 problem is an NLP like the others (the `timing_K1_…` solver "
            "of those options).",
            "",
            "### Parameter vector p",
            "",
            *_layout_table(solver.parameters, upper, "P"),
            "",
        ]
        return lines
    options = solver.options
    budget = f"{options.time_budget_s} s" if options.time_budget_s else "none"
    lines += [
        f"Files: `{name}.c` (the generated, instrumented SQP), `{name}.h`, `lib{name}.so`, "
        f"`lib{name}.a`. Sizes: nx = {solver.nx} (`{upper}_NX`), np = {solver.np} "
        f"(`{upper}_NP`), ng = {solver.ng} (`{upper}_NG`). Settings: tolerance "
        f"{options.tolerance:g} (`{upper}_TOLERANCE`, compiled in), at most "
        f"{options.max_iterations} SQP iterations (`{upper}_MAX_ITERATIONS`, compiled in) of "
        f"at most {options.qp_max_iterations} QP iterations, "
        f"{options.qp_solver.value}, {_hessian(solver)}; the library's time budget {budget} "
        f"(`{upper}_TIME_BUDGET_S`), best-iterate tolerance {solver.best_tolerance:g} "
        f"(`{upper}_BEST_TOLERANCE`).",
        "",
        "### Inputs",
        "",
        "| # | input | size | what the library passes |",
        "|---|---|---|---|",
    ]
    sizes = {
        "x0": solver.nx,
        "p": solver.np,
        "lbx": solver.nx,
        "ubx": solver.nx,
        "lbg": solver.ng,
        "ubg": solver.ng,
        "lam_x0": solver.nx,
        "lam_g0": solver.ng,
    }
    passed = _inputs_passed(solver, task)
    for index, input_name in enumerate(NlpInputs.NAMES):
        lines.append(f"| {index} | `{input_name}` | {sizes[input_name]} | {passed[input_name]} |")
    out_sizes = {"x": solver.nx, "f": 1, "g": solver.ng, "lam_x": solver.nx, "lam_g": solver.ng}
    out_sizes["lam_p"] = solver.np
    lines += [
        "",
        "### Outputs",
        "",
        "| # | output | size | meaning |",
        "|---|---|---|---|",
        *(
            f"| {index} | `{output}` | {out_sizes[output]} | {_OUTPUTS[output]} |"
            for index, output in enumerate(NlpInputs.OUTPUTS)
        ),
        "",
        "### Parameter vector p",
        "",
        *_layout_table(solver.parameters, upper, "P"),
        "",
        "### Decision vector x",
        "",
        *_layout_table(solver.decision, upper, "X"),
        "",
    ]
    lines += [*(line for note in solver.notes for line in (note, ""))]
    lines += ["### Rows of g", "", *_rows_table(solver), ""]
    if solver.constants:
        lines += [
            "### Compiled in",
            "",
            *(f"- {label}: {value}" for label, value in solver.constants),
            "",
        ]
    return lines


def _hessian(solver: SolverDescription) -> str:
    """How the solver's SQP builds its QP Hessian."""
    if solver.family is not None and solver.family.hessian is not None:
        return (
            f"the Lagrangian Hessian `{solver.family.hessian.name()}` (convexified block by "
            "block, `secmpc_casadi.convexify`)"
        )
    text = "the objective Hessian only" if solver.options.objective_hessian else "the exact Hessian"
    return text + (", convexified" if solver.options.convexify else "")


def _external_section(solvers: list[SolverDescription]) -> list[str]:
    """What the solvers that call DAQP need at build time (nothing when none does)."""
    users = [solver.name for solver in solvers if solver.link_flags]
    if not users:
        return []
    includes, archives = external_flags(solvers)
    return [
        f"{', '.join(f'`{name}`' for name in users)} solve their QPs with DAQP, which the "
        "CasADi wheel ships: compile them with "
        f"{', '.join(f'`{flag}`' for flag in includes)} and link "
        f"{', '.join(f'`{flag}`' for flag in archives)} after the solver's library (and "
        "before `-lm`), as the Makefile does. `CASADI_DIR` is "
        f"`{casadi_directory()}`, the CasADi {ca.__version__} the export was made with "
        "(`make CASADI_DIR=...` for another copy of the same version).",
        "",
    ]


def readme(
    task: TaskSolvers,
    solvers: list[SolverDescription],
    scene: ExampleScene | None,
    cases: list[ExampleCase],
    command: str | None,
) -> str:
    """The README.md of an export."""
    problem = task.problem
    generated_solvers = [s for s in solvers if s.kind is not SolverKind.TIMING_CLOSED_FORM]
    first = generated_solvers[0].name if generated_solvers else "name"
    upper = macro(first)
    regenerate = f"`{command}`" if command else "`secmpc_casadi.export_c(problem, out_dir)`"
    lines = [
        f"# C solvers of the task `{problem.name}`",
        "",
        f"Generated by secmpc-casadi with CasADi {ca.__version__} ({regenerate}). Each "
        "solver is one self-contained C file, no Python or CasADi at run time: CasADi's "
        "generated SQP (`sqpmethod` with the active-set QP solver `qrqp`), instrumented by "
        "secmpc-casadi with per-call statistics, a wall-clock time budget, a runtime "
        "iteration cap and the return of the best iterate. It is the very source the "
        "library compiles for its generated-SQP backend.",
        "",
        f"The task: nq = {problem.nq} robot dofs, ndof = {problem.ndof} manipulation dof "
        f"entries, K = {problem.num_phases} phases "
        f"({', '.join(f'{k + 1}. `{phase.name}`' for k, phase in enumerate(problem.phases))}), "
        f"{problem.nparam} parameter entries:",
        "",
        "| parameter | indices | size | meaning |",
        "|---|---|---|---|",
        *(
            f"| `{block.name}` | {block.start}:{block.stop} | {block.size} | {block.description} |"
            for block in problem.parameter_layout()
        ),
        "",
        "(In each solver's p these entries form the blocks `parameters.<name>`.)",
        "",
        "## Files",
        "",
        "| file | what |",
        "|---|---|",
        f"| `{STATUS_HEADER}` | status codes, statistics indices, `secmpc_status_of`, "
        "`secmpc_max_violation` |",
        *(f"| `{s.name}.c`, `{s.name}.h` | {s.title} |" for s in solvers),
        "| `Makefile` | `lib<name>.so` and `lib<name>.a` per solver, "
        f"`lib{problem.name}_solvers.so`/`.a` with all of them, the example `main` |",
        f"| `{MAIN}`, `{EXAMPLE_SOURCE}`, `{EXAMPLE_HEADER}` | the example program and its "
        "inputs |",
        f"| `{EXAMPLE_JSON}` | the same inputs by name |",
        "",
        "## Building",
        "",
        "```sh",
        "make -j4      # every library and the example (the large solvers take minutes)",
        "make run      # ./main",
        "```",
        "",
        f"The Makefile compiles with `{OPTIMIZATION} -fPIC -DCASADI_MAX_NUM_THREADS="
        f"{MAX_NUM_THREADS}`, as the library does (`make OPT=-O1` for faster builds of the "
        "large files). Link one solver with `cc app.c -I. -L. -l<name> -lm`, or all with "
        f"`-l{problem.name}_solvers`, or the static archives.",
        "",
        *_external_section(solvers),
        "## Calling a solver",
        "",
        "Every generated solver has CasADi's calling convention: inputs "
        "`x0, p, lbx, ubx, lbg, ubg, lam_x0, lam_g0`, outputs "
        "`x, f, g, lam_x, lam_g, lam_p`, all dense column vectors (sizes in each solver's "
        "section). A NULL input reads as zeros and a NULL output is not written: pass every "
        "bound explicitly.",
        "",
        "```c",
        f'#include "{first}.h"',
        "",
        f"casadi_int iw[{upper}_SZ_IW];",
        f"casadi_real w[{upper}_SZ_W], x[{upper}_NX], f, g[{upper}_NG + 1];",
        f"casadi_real lam_x[{upper}_NX], lam_g[{upper}_NG + 1], lam_p[{upper}_NP];",
        f"const casadi_real* arg[{upper}_SZ_ARG] = {{x0, p, lbx, ubx, lbg, ubg, lam_x0, lam_g0}};",
        f"casadi_real* res[{upper}_SZ_RES] = {{x, &f, g, lam_x, lam_g, lam_p}};",
        "casadi_real stats[SECMPC_NSTATS];",
        "",
        f"{first}_incref();                       /* once per process */",
        f"int mem = {first}_checkout();            /* one memory slot per thread */",
        f"{first}_secmpc_limits(mem, {upper}_TIME_BUDGET_S, {upper}_MAX_ITERATIONS,",
        f"    {upper}_BEST_TOLERANCE);             /* before the first call of a slot */",
        f"int code = {first}(arg, res, iw, w, mem);",
        f"{first}_secmpc_stats(mem, stats);",
        f"enum secmpc_status status = secmpc_status_of(code, stats, x, {upper}_NX, f,",
        f"    {upper}_TOLERANCE, {upper}_MAX_ITERATIONS);",
        f"{first}_release(mem);                    /* the slot is free again */",
        "```",
        "",
        "**Memory slots and threads.** `_checkout()` hands out one of "
        f"{MAX_NUM_THREADS} memory slots (`CASADI_MAX_NUM_THREADS`), or −1 when all are "
        "taken; two threads solving at once need two slots (and their own `iw`, `w`). "
        "Call `_incref()` once before the first checkout and `_decref()` only at shutdown: "
        "when the count drops to zero the generated code frees its slots.",
        "",
        "**Time budget and iteration cap.** "
        "`<name>_secmpc_limits(mem, budget_s, max_iter, best_tolerance)` sets the limits of "
        "the next calls on slot `mem`: the call stops once `budget_s` of wall time is spent "
        "(checked after each SQP iteration; ≤ 0: no budget) or after `max_iter` iterations "
        "(≤ 0 or above the compiled cap: the compiled `<NAME>_MAX_ITERATIONS`; 1 gives a "
        "real-time iteration). It then returns the best iterate seen: the least primal "
        "infeasibility, or, among iterates feasible within `best_tolerance`, the least "
        "objective. The library passes `<NAME>_TIME_BUDGET_S`, its iteration cap and "
        "`<NAME>_BEST_TOLERANCE` before every call; the limits persist in the slot.",
        "",
        "**Statistics.** `<name>_secmpc_stats(mem, out)` copies the last call's statistics "
        "of slot `mem` into `out[SECMPC_NSTATS]`:",
        "",
        "| index | macro | meaning |",
        "|---|---|---|",
        *(
            f"| {i} | `SECMPC_STATS_{field.upper()}` | {STATS_MEANING[field]} |"
            for i, field in enumerate(STATS_FIELDS)
        ),
        "",
        "**Status.** The return code is CasADi's (0: no evaluation error); the status "
        "follows from it and the statistics by these rules, in order "
        f"(`secmpc_status_of` in `{STATUS_HEADER}`, `secmpc_casadi.nlp.compiled_status` "
        "in Python):",
        "",
        "| order | status | value | when |",
        "|---|---|---|---|",
    ]
    order = [
        SolverStatus.FAILED,
        SolverStatus.SOLVED,
        SolverStatus.TIME_LIMIT,
        SolverStatus.ITERATION_LIMIT,
        SolverStatus.STEP_TOO_SMALL,
        SolverStatus.INFEASIBLE,
        SolverStatus.CONSTRAINT_VIOLATION,
    ]
    values = {status: i for i, status in enumerate(SolverStatus)}
    lines += [
        f"| {i + 1} | `SECMPC_{status.name}` | {values[status]} | {STATUS_RULE[status]} |"
        for i, status in enumerate(order)
    ]
    lines += [
        "",
        "What the library does with a capped result is the sub-problem's: the waypoints and "
        "the short path use any iterate feasible within their tolerance, the timing uses "
        "SOLVED and ITERATION_LIMIT results; otherwise it retries or keeps its last valid "
        "solution.",
        "",
        "**Warm starts.** Pass the last call's `x` as `x0` and its `lam_x`, `lam_g` as "
        "`lam_x0`, `lam_g0` (each solver's section says when the library does); zeros "
        "start the multipliers cold.",
        "",
        "## The solvers",
        "",
        "| solver | solves | nx | np | ng |",
        "|---|---|---|---|---|",
        *(f"| [`{s.name}`](#{s.name}) | {s.title} | {s.nx} | {s.np} | {s.ng} |" for s in solvers),
        "",
        "The library uses the waypoints solver of κ..K in phase κ, the timing solver of the "
        "number of waypoints still ahead, and the short path every cycle. Its cold starts "
        "and retries (IPOPT, no hard time bound) are not exported.",
        "",
    ]
    for solver in solvers:
        lines += _solver_section(solver, task)
    if scene is not None:
        lines += [
            "## Example",
            "",
            f"`{MAIN}` solves, without Python, the inputs of `{EXAMPLE_SOURCE}` (by name in "
            f"`{EXAMPLE_JSON}`): what the library passes at one scene, robot at q = "
            f"{np.array2string(scene.q, precision=4)} (parameters in `{EXAMPLE_JSON}`). "
            f"The cold start run in Python for it: {scene.cold_status}, "
            f"{'feasible' if scene.cold_feasible else 'INFEASIBLE'}.",
            "",
            *(f"- `{case.solver.name}`: {case.note}." for case in cases),
            "",
            "```sh",
            "make run                  # or: ./main --time-budget (the library's budgets)",
            "```",
            "",
            "It prints one line per result, `<solver> <key> <values...>`: `status`, "
            "`return_code`, `iterations`, `objective`, `max_violation` (scaled rows and "
            "bounds), for the waypoints and the short path `max_eq_violation` and "
            "`max_ineq_violation` (in the constraints' units, as `WaypointsResult`), for the "
            "timing `tau` and `cost`, then every block of x and x itself. Without "
            "`--time-budget` the output is the same on every run but for `elapsed_s`, and "
            "equal to the library's Python solve of the same inputs (secmpc-casadi's "
            "`tests/test_export.py` checks this to 1e-9 on a small task).",
            "",
        ]
    return "\n".join(lines)
