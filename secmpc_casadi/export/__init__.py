"""Export a task's solvers as C: sources, headers, a Makefile, a README and an example.

:func:`export_c` writes, for every solver a :class:`~secmpc_casadi.cycle.SecMPC` of the
task uses on its control path (the waypoints NLP of every phase count, the timing problem
of every K = 1..num_phases, the short path):

- ``<name>.c``: the instrumented generated SQP, exactly the source the library compiles
  (the K = 1 timing, which the library solves in closed form, as a small C function);
- ``<name>.h``: sizes, the index of every block of the parameter and decision vectors,
  the constant bounds the library passes, the entry points;
- ``secmpc.h``: the status codes and the statistics, and the rules that derive one from
  the other, as :func:`secmpc_casadi.nlp.compiled_status`;
- ``Makefile``: a shared and a static library per solver, one of all of them, and the
  example program;
- ``main.c`` with ``example_input.c``/``.h``/``.json``: the inputs the library passes at
  one scene, solved in C;
- ``README.md``: every input, output, parameter block, constraint row and status.

The layouts come from the sub-problems' own ``parameter_layout()`` and
``decision_layout()``, which are built from the symbols they pack, so the documentation
cannot drift from the code. The command line is ``secmpc codegen TARGET --out DIR``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy.typing as npt

from secmpc_casadi.cycle import SecMPCOptions
from secmpc_casadi.export import c_code, example, readme
from secmpc_casadi.export.solvers import SolverDescription, SolverKind, TaskSolvers
from secmpc_casadi.nlp import generated_source
from secmpc_casadi.problem import SequenceProblem

__all__ = ["ExportManifest", "ExportedSolver", "SolverKind", "export_c"]


@dataclass(frozen=True)
class ExportedSolver:
    """One exported solver.

    Attributes:
        name: C identifier and file stem.
        kind: which sub-problem it solves.
        title: one line of what it solves.
        source, header: the files written.
        nx, np, ng: sizes of the decision vector, the parameters and the rows.
        source_bytes: size of the C source.
        seconds: time spent generating it.
    """

    name: str
    kind: SolverKind
    title: str
    source: Path
    header: Path
    nx: int
    np: int
    ng: int
    source_bytes: int
    seconds: float


@dataclass(frozen=True)
class ExportManifest:
    """What :func:`export_c` wrote.

    Attributes:
        out_dir: the export folder.
        problem: the task's name.
        solvers: the solvers, in the Makefile's order.
        files: every file written, relative to ``out_dir``, sorted.
        example: the example program's solver names, in its order.
    """

    out_dir: Path
    problem: str
    solvers: tuple[ExportedSolver, ...]
    files: tuple[str, ...]
    example: tuple[str, ...]

    def solver(self, name: str) -> ExportedSolver:
        """The exported solver called ``name``."""
        for solver in self.solvers:
            if solver.name == name:
                return solver
        raise KeyError(f"no solver {name!r}; exported: {[s.name for s in self.solvers]}")


def export_c(
    problem: SequenceProblem,
    out_dir: str | Path,
    options: SecMPCOptions | None = None,
    *,
    example_parameters: Mapping[str, npt.ArrayLike] | None = None,
    example_configuration: npt.ArrayLike | None = None,
    progress: Callable[[str], None] | None = None,
    command: str | None = None,
) -> ExportManifest:
    """Write the C solvers of ``problem`` into ``out_dir`` (created if missing).

    Args:
        problem: the task.
        out_dir: the export folder; files of an earlier export are overwritten.
        options: the cycle options whose control-path solvers are exported (default
            ``SecMPCOptions()``): each sub-problem's ``solver`` (generated as the
            generated-SQP backend whatever its backend), its weights and time budget.
        example_parameters: the scene of the example program, by parameter name
            (default: every parameter zero).
        example_configuration: the robot configuration of the example (default: home).
        progress: called with one line per step (generating a solver takes seconds to
            minutes for large tasks).
        command: the command line that made the export, quoted in the README.

    Returns:
        The manifest of what was written.

    Raises:
        InvalidInputError: bad example parameters or configuration.
    """
    report = progress or (lambda line: None)
    options = options or SecMPCOptions()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[str] = []

    def write(name: str, text: str) -> Path:
        path = out / name
        path.write_text(text)
        written.append(name)
        return path

    report(f"building the sub-problems of {problem.name} (K = {problem.num_phases})")
    task = TaskSolvers(problem, options)
    descriptions = task.descriptions()
    exported = []
    for index, solver in enumerate(descriptions, start=1):
        start = time.perf_counter()
        report(f"[{index}/{len(descriptions)}] {solver.name}: {solver.title} ...")
        source, header = _solver_files(solver)
        source_path = write(f"{solver.name}.c", source)
        header_path = write(f"{solver.name}.h", header)
        seconds = time.perf_counter() - start
        exported.append(
            ExportedSolver(
                solver.name,
                solver.kind,
                solver.title,
                source_path,
                header_path,
                solver.nx,
                solver.np,
                solver.ng,
                len(source.encode()),
                seconds,
            )
        )
        report(
            f"[{index}/{len(descriptions)}] {solver.name}: wrote {solver.name}.c "
            f"({len(source.encode()) / 1024:.0f} kB) and {solver.name}.h in {seconds:.1f} s"
        )
    write(c_code.STATUS_HEADER, c_code.status_header())

    report("example: solving the sample scene in Python (cold start, timing reference) ...")
    scene, cases = example.example_cases(
        task, descriptions, example_parameters, example_configuration
    )
    write(example.EXAMPLE_SOURCE, example.example_source(scene, cases))
    write(example.EXAMPLE_HEADER, example.example_header(cases))
    write(example.EXAMPLE_JSON, example.example_json(scene, cases))
    write(example.MAIN, example.main_source(cases))
    write("Makefile", c_code.makefile(problem.name, descriptions, example=True))
    write("README.md", readme.readme(task, descriptions, scene, cases, command))
    report(f"wrote {len(written)} files to {out}; build with: make -C {out} -j4 && {out}/main")
    return ExportManifest(
        out,
        problem.name,
        tuple(exported),
        tuple(sorted(written)),
        tuple(case.solver.name for case in cases),
    )


def _solver_files(solver: SolverDescription) -> tuple[str, str]:
    """The C source and header of one solver."""
    if solver.kind is SolverKind.TIMING_CLOSED_FORM:
        dimension = solver.parameters.block("x0").size
        return (
            c_code.closed_form_source(solver, dimension),
            c_code.closed_form_header(solver),
        )
    function = solver.family.function(solver.options)
    return generated_source(function), c_code.solver_header(solver, function)
