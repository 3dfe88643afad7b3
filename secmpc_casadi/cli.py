"""The ``secmpc`` command line.

Sub-commands:

- ``secmpc timing solve INPUT.json [-o OUT.json]``: solve timing problems from JSON;
- ``secmpc bench NAME [options] [--json OUT]``: run a benchmark or study;
- ``secmpc run SCENARIO [options]``: run a scenario end to end with a summary;
  ``secmpc run TARGET --kinematic [options]``: a task module (yours, by path) in a
  perfect-tracking world;
- ``secmpc waypoints TARGET [--seed S] [--json OUT]``: solve a task's waypoints problem for
  a randomized initial scene and report feasibility (the first thing to run on a new task);
- ``secmpc codegen TARGET --out DIR``: write a task's C solvers, with a Makefile, a README
  documenting every input and an example program (:func:`secmpc_casadi.export.export_c`).
- ``secmpc replay LOG.npz``: re-run the controller on a logged run, report the first
  divergence;
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import shlex
import sys
import textwrap
import time
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from secmpc_casadi.arguments import OneLineParser, non_negative_int, positive_float
from secmpc_casadi.exceptions import InvalidInputError, SecMPCError
from secmpc_casadi.json_output import write_json
from secmpc_casadi.options import NlpSolverOptions, SolverBackend
from secmpc_casadi.task_module import TaskModule, load_task_module


class InputError(SecMPCError, ValueError):
    """A command-line input file is malformed; the message names the field."""


# -- secmpc timing solve -------------------------------------------------------------------
_PROBLEM_FIELDS = {"waypoints", "x0", "v0", "time_cost", "ctrl_cost", "tau_min"}


def _matrix(value: Any, field: str) -> np.ndarray:
    if not isinstance(value, list) or not value:
        raise InputError(
            f"{field}: need a non-empty list of rows (K ≥ 1 waypoints), got {_shown(value)}"
        )
    if not all(isinstance(row, list) for row in value):
        raise InputError(f"{field}: every waypoint must be a list of numbers")
    lengths = sorted({len(row) for row in value})
    if len(lengths) > 1:
        raise InputError(f"{field}: ragged array, rows have lengths {lengths}")
    if lengths[0] == 0:
        raise InputError(f"{field}: waypoints have no coordinates")
    return _finite(np.array(value, dtype=object), field)


def _vector(value: Any, field: str, size: int) -> np.ndarray:
    if not isinstance(value, list) or any(isinstance(item, list) for item in value):
        raise InputError(f"{field}: need a flat list of {size} numbers, got {_shown(value)}")
    if len(value) != size:
        raise InputError(f"{field}: need {size} entries (the waypoint dimension), got {len(value)}")
    return _finite(np.array(value, dtype=object), field)


def _finite(array: np.ndarray, field: str) -> np.ndarray:
    if not all(isinstance(item, int | float) and not isinstance(item, bool) for item in array.flat):
        raise InputError(f"{field}: entries must be numbers")
    try:
        array = array.astype(float)
    except OverflowError:  # an integer beyond the floats
        raise InputError(f"{field}: contains a number too large for a float") from None
    if not np.all(np.isfinite(array)):
        raise InputError(f"{field}: contains NaN or infinity")
    return array


def _scalar(problem: dict, key: str, default: float, field: str, positive: bool) -> float:
    value = problem.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float) or not _is_finite(value):
        raise InputError(f"{field}.{key}: need a finite number, got {_shown(value)}")
    if value < 0 or (positive and value == 0):
        kind = "positive" if positive else "non-negative"
        raise InputError(f"{field}.{key}: must be {kind}, got {value!r}")
    return float(value)


def _is_finite(value: int | float) -> bool:
    try:
        return math.isfinite(value)
    except OverflowError:  # an integer beyond the floats
        return False


def _shown(value: Any) -> str:
    text = repr(value) if not isinstance(value, int) or abs(value) < 10**20 else "a huge integer"
    return text if len(text) <= 60 else text[:57] + "..."


#: The largest timing problem ``timing solve`` builds: waypoints K and dimension d (the
#: generated solver grows with K·d, and compiling a larger one takes minutes).
MAX_WAYPOINTS, MAX_DIMENSION = 50, 50


def parse_timing_problems(document: Any) -> list[dict]:
    """Validate a ``timing solve`` input document and return the problems as arrays."""
    if isinstance(document, dict) and "problems" in document:
        problems = document["problems"]
        if not isinstance(problems, list) or not problems:
            raise InputError("problems: need a non-empty list of problems")
        fields = [f"problems[{i}]" for i in range(len(problems))]
    else:
        problems, fields = [document], [""]
    parsed = []
    for problem, field in zip(problems, fields, strict=True):
        name = field or "input"
        if not isinstance(problem, dict):
            raise InputError(f"{name}: need a JSON object with 'waypoints' and 'x0'")
        unknown = sorted(set(problem) - _PROBLEM_FIELDS)
        if unknown:
            raise InputError(
                f"{name}: unknown field(s) {unknown}; valid: {sorted(_PROBLEM_FIELDS)}"
            )
        dotted = f"{field}." if field else ""
        if "waypoints" not in problem:
            raise InputError(f"{dotted}waypoints: missing")
        waypoints = _matrix(problem["waypoints"], f"{dotted}waypoints")
        K, d = waypoints.shape
        if K > MAX_WAYPOINTS or d > MAX_DIMENSION:
            raise InputError(
                f"{dotted}waypoints: at most {MAX_WAYPOINTS} waypoints of at most "
                f"{MAX_DIMENSION} coordinates, got {K} × {d}"
            )
        if "x0" not in problem:
            raise InputError(f"{dotted}x0: missing")
        x0 = _vector(problem["x0"], f"{dotted}x0", d)
        v0 = _vector(problem.get("v0", [0.0] * d), f"{dotted}v0", d)
        parsed.append(
            {
                "waypoints": waypoints,
                "x0": x0,
                "v0": v0,
                "time_cost": _scalar(problem, "time_cost", 1.0, name, positive=True),
                "ctrl_cost": _scalar(problem, "ctrl_cost", 1.0, name, positive=False),
                "tau_min": _scalar(problem, "tau_min", 0.01, name, positive=True),
            }
        )
    return parsed


def solve_timing_problems(problems: list[dict], backend: SolverBackend) -> list[dict]:
    """Solve in order, each warm-started from the previous solution when shapes allow."""
    from secmpc_casadi.timing import TimingOptions, TimingProblem

    options = TimingOptions(solver=NlpSolverOptions(backend=backend))
    built: dict[tuple[int, int], TimingProblem] = {}
    previous = None
    solutions = []
    for problem in problems:
        K, d = problem["waypoints"].shape
        if (K, d) not in built:
            built[K, d] = TimingProblem(K, d, options)
        warm = None
        if previous is not None and previous.waypoints.shape[1] == d:
            if previous.num_waypoints == K:
                warm = previous
            elif previous.num_waypoints == K + 1:
                warm = previous.drop_first_piece()
        result = built[K, d].solve(
            problem["x0"],
            problem["v0"],
            problem["waypoints"],
            warm_start=warm,
            time_cost=problem["time_cost"],
            ctrl_cost=problem["ctrl_cost"],
            tau_min=problem["tau_min"],
        )
        previous = result
        solutions.append(
            {
                "tau": result.tau.tolist(),
                "vels": result.vels.tolist(),
                "cost": result.cost,
                "status": result.status.value,
                "iterations": result.iterations,
                "solve_ms": result.solve_ms,
            }
        )
    return solutions


def _timing_solve(args: argparse.Namespace) -> int:
    try:
        text = Path(args.input).read_text(encoding="utf-8")
    except OSError as error:
        raise InputError(f"INPUT: cannot read {args.input}: {error.strerror}") from None
    except UnicodeDecodeError:
        raise InputError(f"INPUT: {args.input} is not UTF-8 text") from None
    try:
        document = json.loads(text)
    except json.JSONDecodeError as error:
        raise InputError(f"INPUT: not valid JSON ({error.msg} at line {error.lineno})") from None
    except (ValueError, RecursionError) as error:  # too deep, or a too long integer
        raise InputError(f"INPUT: not usable JSON ({type(error).__name__})") from None
    problems = parse_timing_problems(document)
    solutions = solve_timing_problems(problems, SolverBackend(args.backend))
    _write_json({"solutions": solutions}, args.output)
    return 0


def _write_json(data: dict, path: str | None) -> None:
    """Standard JSON: a non-finite number (the τ of a diverged solve) is written as null."""
    write_json(data, path)


# -- secmpc bench ----------------------------------------------------------------------------
def _bench(args: argparse.Namespace) -> int:
    from secmpc_casadi.benchmarks import runner

    runner.run(args.name, args.options)
    return 0


# -- secmpc run ----------------------------------------------------------------------------
def _run(args: argparse.Namespace) -> int:
    from secmpc_casadi import sims
    from secmpc_casadi.sims.scenario import add_run_arguments, run_from_arguments

    if args.scenario in sims.SCENARIOS:
        scenario = sims.load(args.scenario)
        parser = OneLineParser(
            prog=f"secmpc run {args.scenario}",
            description=scenario.__doc__,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        scenario.add_arguments(parser)
        scenario.run(parser.parse_args(args.options))
        return 0
    from secmpc_casadi.sims.task_run import NO_PHYSICS, task_scenario

    scenario = task_scenario(_task_module(args.scenario, sims.SCENARIOS))
    parser = OneLineParser(
        prog=f"secmpc run {args.scenario}",
        description=scenario.description,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_run_arguments(parser, scenario)
    options = parser.parse_args(args.options)
    if not options.kinematic:
        raise InvalidInputError(f"TARGET {args.scenario!r}: {NO_PHYSICS}")
    run_from_arguments(scenario, options)
    return 0


def _task_module(target: str, scenarios: Sequence[str] = ()) -> TaskModule:
    """TARGET as a task module: a registered task name, a file or a module."""
    from secmpc_casadi import problems

    try:
        return load_task_module(target, problems.PROBLEMS)
    except InvalidInputError as error:
        if not scenarios or ":" in target or "/" in target or target.endswith(".py"):
            raise
        raise InvalidInputError(f"{error} or a scenario ({', '.join(scenarios)})") from None


# -- secmpc replay ------------------------------------------------------------------------
def _replay(args: argparse.Namespace) -> int:
    from secmpc_casadi.sims import replay

    result = replay.replay_file(args.log, args.tolerance)
    print(result.summary())
    if args.json:
        _write_json(result.document(), args.json)
    return 0 if result.divergence is None else 1


# -- secmpc waypoints ---------------------------------------------------------------------
def waypoints_report(
    task: str, seed: int, backend: str = "default", warm_solves: int = 3
) -> dict[str, Any]:
    """Solve the waypoints problem (phase 1) of TARGET ``task`` (a registered task, a
    file or a module, see :mod:`secmpc_casadi.task_module`) for the scene of ``seed``.

    Returns the ``secmpc waypoints`` JSON document: ``feasible``, ``max_eq_violation``,
    ``max_ineq_violation``, ``worst_constraint``, ``solve_ms`` (first, cold solve),
    ``waypoints`` (per phase: name, q, manipulation dofs), and ``status``,
    ``iterations``, ``warm_solve_ms`` (median of re-solves from the solution),
    ``parameters``.
    """
    from secmpc_casadi.waypoints import WaypointsOptions, WaypointsSolver

    module = _task_module(task)
    problem = module.build()
    q0 = module.initial_configuration(problem)
    parameters = module.sample_parameters(np.random.default_rng(seed), problem)
    if backend == "default":
        options = WaypointsOptions()
    else:
        chosen = NlpSolverOptions(backend=SolverBackend(backend), max_iterations=300)
        options = WaypointsOptions(solver=chosen, cold_solver=None)
    solver = WaypointsSolver(problem, options)
    result = solver.solve(1, q0, parameters)
    warm = [solver.solve(1, q0, parameters).solve_ms for _ in range(warm_solves)]
    waypoints = []
    for k, phase in enumerate(problem.phases):
        dofs = {d.name: result.dofs[k, problem.dof_slice(d.name)] for d in problem.dofs}
        waypoints.append({"phase": k + 1, "name": phase.name, "q": result.q[k], "dofs": dofs})
    return {
        "task": task,
        "seed": seed,
        "feasible": result.feasible,
        "max_eq_violation": result.max_eq_violation,
        "max_ineq_violation": result.max_ineq_violation,
        "worst_constraint": result.worst_constraint,
        "worst_violation": result.worst_violation,
        "solve_ms": result.solve_ms,
        "status": result.status.value,
        "iterations": result.iterations,
        "warm_solve_ms": float(np.median(warm)) if warm else None,
        "waypoints": waypoints,
        "parameters": parameters,
    }


def _waypoints(args: argparse.Namespace) -> int:
    report = waypoints_report(args.task, args.seed, args.backend, args.warm_solves)
    verdict = "feasible" if report["feasible"] else "INFEASIBLE"
    warm = report["warm_solve_ms"]
    warm_text = "no warm re-solve" if warm is None else f"warm re-solve {warm:.2f} ms"
    print(
        f"{args.task} (seed {args.seed}): {verdict}, max eq {report['max_eq_violation']:.2e}, "
        f"max ineq {report['max_ineq_violation']:.2e}, {report['status']} in "
        f"{report['iterations']} iterations, {report['solve_ms']:.1f} ms "
        f"({warm_text})"
    )
    if report["worst_constraint"]:
        print(f"worst: {report['worst_constraint']}: {report['worst_violation']:.3g}")
    for name, value in report["parameters"].items():
        print(f"  {name:>10} = {np.array2string(np.asarray(value), precision=3)}")
    for waypoint in report["waypoints"]:
        dofs = ", ".join(
            f"{name} {np.array2string(np.asarray(v), precision=3)}"
            for name, v in waypoint["dofs"].items()
        )
        q = np.array2string(np.asarray(waypoint["q"]), precision=3)
        print(f"  {waypoint['phase']} {waypoint['name']:>14}: q {q}  {dofs}")
    if args.json:
        _write_json(report, args.json)
        print(f"wrote {args.json}")
    return 0 if report["feasible"] else 1


# -- secmpc codegen ------------------------------------------------------------------------
_TARGET_FORMS = "a registered task ({names}), path/to/task.py[:build] or package.module[:build]"


def load_task(target: str) -> tuple[Any, ModuleType]:
    """The problem that TARGET's function returns, and the module defining it.

    TARGET is a registered task name, ``path/to/task.py[:function]`` or
    ``package.module[:function]`` (see :func:`secmpc_casadi.task_module.load_task_module`);
    the function (default ``build``) is called without arguments and must return a
    :class:`~secmpc_casadi.problem.SequenceProblem`.

    Raises:
        InvalidInputError: a missing file, module or function, or a bad return value; the
            message names it.
    """
    task = _task_module(target)
    return task.build(), task.module


def _codegen_description() -> str:
    from secmpc_casadi import problems

    paragraphs = [
        "Generate the C solvers that a SecMPC controller of the task runs on its control "
        "path (default SecMPCOptions): the waypoints NLP of every phase count, the timing "
        "problem of every K (K = 1 in closed form) and the short path, each the "
        "instrumented generated SQP the library compiles, with a header (sizes, parameter "
        "and decision layouts, bounds, entry points). Also writes a Makefile (a shared and "
        "a static library per solver, and the example program), README.md documenting "
        "every input, parameter block, output and status code, and main.c, which solves "
        "the inputs the library passes at a sample scene (from the task module's "
        "sample_parameters(rng) and INITIAL_CONFIGURATION when it has them).",
        "TARGET: " + _TARGET_FORMS.format(names=", ".join(problems.PROBLEMS)) + ". The "
        "function is called without arguments and returns a SequenceProblem. A missing "
        "file, module or function, or another return value, exits with status 2.",
    ]
    text = "\n\n".join(textwrap.fill(paragraph, 88) for paragraph in paragraphs)
    return (
        text + "\n\nexample:\n  secmpc codegen pushing --out pushing_c\n"
        "  make -C pushing_c -j4 && pushing_c/main"
    )


def _codegen(args: argparse.Namespace) -> int:
    from secmpc_casadi.export import export_c

    problem, module = load_task(args.target)
    parameters = None
    if hasattr(module, "sample_parameters"):
        parameters = module.sample_parameters(np.random.default_rng(args.seed))
    configuration = getattr(module, "INITIAL_CONFIGURATION", None)
    command = "secmpc codegen " + " ".join(
        shlex.quote(part) for part in (args.target, "--out", args.out, "--seed", str(args.seed))
    )
    start = time.perf_counter()
    manifest = export_c(
        problem,
        args.out,
        example_parameters=parameters,
        example_configuration=configuration,
        progress=lambda line: print(line, flush=True),
        command=command,
    )
    print(f"exported {len(manifest.solvers)} solvers in {time.perf_counter() - start:.1f} s:")
    for name in manifest.files:
        print(f"  {Path(args.out) / name}")
    return 0


def _add_registry_command(
    commands, command: str, metavar: str, registry: dict, help: str, handler
) -> None:
    """A sub-command ``secmpc COMMAND NAME [options]`` whose NAME comes from a registry and
    whose options are parsed by the named module itself."""
    names = ", ".join(registry)
    parser = commands.add_parser(
        command,
        help=help,
        description=f"Choose one of: {names}. Use 'secmpc {command} {metavar} --help' for "
        f"its options.",
    )
    parser.add_argument(
        metavar.lower(), choices=list(registry), metavar=metavar, help=f"one of: {names}"
    )
    parser.add_argument("options", nargs=argparse.REMAINDER, help=f"options of the {metavar}")
    parser.set_defaults(handler=handler)


def build_parser() -> argparse.ArgumentParser:
    """The ``secmpc`` argument parser."""
    from secmpc_casadi import benchmarks, problems, sims

    parser = OneLineParser(
        prog="secmpc", description="Sequence-of-Constraints MPC: solvers, scenarios, benchmarks."
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    timing = commands.add_parser("timing", help="the timing sub-problem")
    timing_commands = timing.add_subparsers(dest="timing_command", required=True, metavar="ACTION")
    solve = timing_commands.add_parser(
        "solve",
        help="solve timing problems given as JSON",
        description=(
            "Solve one timing problem {waypoints, x0, v0, time_cost, ctrl_cost, tau_min} or "
            "{problems: [...]} in order, each warm-started from the previous solution. Writes "
            "{solutions: [{tau, vels, cost, status, iterations, solve_ms}]} as standard JSON: a "
            "number that is not finite (a diverged solve) is null."
        ),
    )
    solve.add_argument("input", metavar="INPUT.json", help="problem file")
    solve.add_argument("-o", "--output", metavar="OUT.json", help="output file (default stdout)")
    solve.add_argument(
        "--backend",
        default=SolverBackend.SQP_GENERATED.value,
        choices=[b.value for b in SolverBackend],
        help="solver (default %(default)s)",
    )
    solve.set_defaults(handler=_timing_solve)

    _add_registry_command(
        commands, "bench", "NAME", benchmarks.BENCHMARKS, "run a benchmark or study", _bench
    )
    run = commands.add_parser(
        "run",
        help="run a scenario, or a task module with --kinematic",
        description=f"Choose a scenario ({', '.join(sims.SCENARIOS)}) or a task module: "
        f"{_TARGET_FORMS.format(names=', '.join(problems.PROBLEMS))}; a task module runs "
        "with --kinematic in a perfect-tracking world (see secmpc_casadi.task_module for "
        "what it defines). Use 'secmpc run SCENARIO --help' for the options.",
    )
    run.add_argument(
        "scenario",
        metavar="SCENARIO|TARGET",
        help=f"one of: {', '.join(sims.SCENARIOS)}; or path/to/task.py[:build]",
    )
    run.add_argument("options", nargs=argparse.REMAINDER, help="options of the run")
    run.set_defaults(handler=_run)

    replay = commands.add_parser(
        "replay",
        help="re-run the controller on a run's logged measurements",
        description=(
            "Rebuild the controller of a log written by 'secmpc run SCENARIO --log LOG.npz', "
            "feed it the logged measurements and report the first cycle whose outputs "
            "(phase, status, tau, the short path) differ by more than the tolerance. Replays "
            "use the ideal clock's semantics (budgets off, background results at the next "
            "cycle): an honest-clock log diverges where that mattered. Exits 1 on a "
            "divergence."
        ),
    )
    replay.add_argument("log", metavar="LOG.npz", help="a log of secmpc run --log")
    replay.add_argument(
        "--tolerance",
        type=positive_float,
        default=1e-12,
        help="largest difference that counts as identical (default %(default)g)",
    )
    replay.add_argument("--json", metavar="OUT", help="write the result as JSON to OUT")
    replay.set_defaults(handler=_replay)

    waypoints = commands.add_parser(
        "waypoints",
        help="solve a task's waypoints problem for a random initial scene",
        description=(
            "Build the task's waypoint problem for its initial state (object poses "
            "randomized by the seed), solve it and report feasible, max_eq_violation, "
            "max_ineq_violation, worst_constraint, solve_ms and the waypoints. Exits 1 "
            "when the solution is infeasible. TARGET: "
            + _TARGET_FORMS.format(names=", ".join(problems.PROBLEMS))
            + "; the module defines build(), sample_parameters(rng) and "
            "INITIAL_CONFIGURATION. A missing name or a bad return value exits 2."
        ),
    )
    waypoints.add_argument(
        "task",
        metavar="TARGET",
        help=f"one of: {', '.join(problems.PROBLEMS)}; or path/to/task.py[:build]",
    )
    waypoints.add_argument(
        "--seed", type=non_negative_int, default=0, help="scene seed (default 0)"
    )
    waypoints.add_argument("--json", metavar="OUT", help="write the report as JSON to OUT")
    waypoints.add_argument(
        "--backend",
        default="default",
        choices=["default", *(b.value for b in SolverBackend)],
        help="default: IPOPT cold start, then generated SQP warm solves; otherwise one "
        "backend for every solve (default %(default)s)",
    )
    waypoints.add_argument(
        "--warm-solves", type=non_negative_int, default=3, help="warm re-solves timed (default 3)"
    )
    waypoints.set_defaults(handler=_waypoints)

    codegen = commands.add_parser(
        "codegen",
        help="write a task's C solvers, a Makefile, a README and an example program",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=_codegen_description(),
    )
    codegen.add_argument(
        "target",
        metavar="TARGET",
        help="task name, path/to/task.py[:build] or package.module[:build]",
    )
    codegen.add_argument("--out", required=True, metavar="DIR", help="export folder")
    codegen.add_argument(
        "--seed", type=int, default=0, help="seed of the example scene (default 0)"
    )
    codegen.set_defaults(handler=_codegen)
    return parser


class _StderrHandler(logging.StreamHandler):
    """Writes to the current ``sys.stderr`` (which tests and redirections replace)."""

    def __init__(self) -> None:
        super().__init__()
        self.setFormatter(logging.Formatter("secmpc: %(message)s"))

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, value) -> None:
        pass


def show_progress() -> None:
    """Show the library's progress lines (which solver is cached or compiled, and how
    long it took) on stderr: the ``secmpc_casadi`` logger at INFO, once per process."""
    library = logging.getLogger("secmpc_casadi")
    if not any(isinstance(handler, _StderrHandler) for handler in library.handlers):
        library.addHandler(_StderrHandler())
        library.setLevel(logging.INFO)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``secmpc``; returns the exit code."""
    show_progress()
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.handler(args)
    except SecMPCError as error:
        print(f"secmpc: error: {_one_line(error)}", file=sys.stderr)
        return 2
    except OSError as error:  # a path given on the command line
        where = f" {error.filename}" if error.filename else ""
        print(f"secmpc: error: cannot use{where}: {error.strerror or error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("secmpc: interrupted", file=sys.stderr)
        return 130
    except Exception as error:  # a bug: one line for the user, the traceback on request
        if os.environ.get("SECMPC_DEBUG"):
            raise
        print(
            f"secmpc: internal error: {type(error).__name__}: {_one_line(error)} "
            "(a bug; SECMPC_DEBUG=1 shows the traceback)",
            file=sys.stderr,
        )
        return 1


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split())


if __name__ == "__main__":
    sys.exit(main())
