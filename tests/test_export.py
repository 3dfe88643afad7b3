"""The C export: built with make in a clean environment, run without Python, and its
results against the library's own solves of the same inputs; the documented layouts
against the packing code."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from secmpc_casadi import codegen
from secmpc_casadi.cycle import SecMPCOptions
from secmpc_casadi.export import SolverKind, export_c
from secmpc_casadi.export.c_code import STATUS_HEADER
from secmpc_casadi.generated_sqp import STATS_FIELDS
from secmpc_casadi.nlp import NlpInputs, SolverStatus, compiled_status
from secmpc_casadi.problems import point_sequence
from secmpc_casadi.short_path import ShortPathSolver
from secmpc_casadi.timing import TimingOptions, TimingProblem
from secmpc_casadi.vector_layout import VectorLayout
from secmpc_casadi.waypoints import WaypointsNlp

pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="needs make")

NUM_PHASES = 2
#: An obstacle on the way to the first target, inside the short path's horizon.
OBSTACLE = [0.3, 0.02, 0.027, 0.04]
CLEAN_ENVIRONMENT = {"PATH": "/usr/bin:/bin"}


def scene() -> dict:
    parameters = point_sequence.sample_parameters(np.random.default_rng(0), NUM_PHASES)
    return {**parameters, "obstacle": np.array(OBSTACLE)}


@pytest.fixture(scope="module")
def problem():
    return point_sequence.build(num_phases=NUM_PHASES, obstacle=True)


@pytest.fixture(scope="module")
def export(problem, tmp_path_factory):
    """The export, its make running in the background while Python compiles its own."""
    folder = tmp_path_factory.mktemp("export")
    lines: list[str] = []
    manifest = export_c(problem, folder, example_parameters=scene(), progress=lines.append)
    build = subprocess.Popen(
        ["make", "-j2"],
        cwd=folder,
        env=CLEAN_ENVIRONMENT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    yield manifest, build, lines
    if build.poll() is None:  # tests that do not need the build: let it finish
        build.communicate()


@pytest.fixture(scope="module")
def program_output(export):
    manifest, build, _ = export
    log, _ = build.communicate()
    assert build.returncode == 0, log
    run = subprocess.run(
        ["./main"], cwd=manifest.out_dir, env=CLEAN_ENVIRONMENT, capture_output=True, text=True
    )
    assert run.returncode == 0, run.stdout + run.stderr
    results: dict[str, dict[str, list[str]]] = {}
    for line in run.stdout.splitlines():
        solver, key, *values = line.split()
        results.setdefault(solver, {})[key] = values
    return results


def cases(manifest) -> dict[str, dict]:
    document = json.loads((manifest.out_dir / "example_input.json").read_text())
    return {case["solver"]: case for case in document["cases"]}


def inputs_of(case: dict) -> list[np.ndarray]:
    return [np.asarray(case["inputs"][name], dtype=float) for name in NlpInputs.NAMES]


def numbers(values: list[str]) -> np.ndarray:
    return np.array([float(v) for v in values])


def test_manifest_lists_every_solver_and_file(export, problem):
    manifest, _, lines = export
    K = NUM_PHASES
    names = [solver.name for solver in manifest.solvers]
    assert names == [
        *(f"{problem.name}_waypoints_{count}" for count in range(K, 0, -1)),
        *(f"timing_K{count}_d3" for count in range(1, K + 1)),
        f"{problem.name}_short_path_10",
    ]
    assert manifest.solver("timing_K1_d3").kind is SolverKind.TIMING_CLOSED_FORM
    expected = {f"{n}.{ext}" for n in names for ext in ("c", "h")}
    expected |= {"Makefile", "README.md", "main.c", STATUS_HEADER}
    expected |= {"example_input.c", "example_input.h", "example_input.json"}
    assert set(manifest.files) == expected
    assert all((manifest.out_dir / name).is_file() for name in manifest.files)
    assert sum(f"[{len(names)}/{len(names)}]" in line for line in lines) == 2  # start, done


def test_makefile_builds_shared_and_static_libraries(export, program_output):
    manifest, _, _ = export
    for solver in manifest.solvers:
        assert (manifest.out_dir / f"lib{solver.name}.so").is_file()
        assert (manifest.out_dir / f"lib{solver.name}.a").is_file()
    assert (manifest.out_dir / f"lib{manifest.problem}_solvers.so").is_file()


def test_exported_source_is_what_the_library_compiles(export, problem):
    manifest, _, _ = export
    options = SecMPCOptions().waypoints
    nlp = WaypointsNlp(problem, 1, options)
    source = (manifest.out_dir / f"{nlp.name}.c").read_text()
    assert nlp.solver(options.solver).source == source


def test_waypoints_in_c_match_the_python_solve(export, program_output, problem):
    manifest, _, _ = export
    options = SecMPCOptions().waypoints
    nlp = WaypointsNlp(problem, 1, options)
    case = cases(manifest)[nlp.name]
    result = nlp.solver(options.solver).solve(*inputs_of(case), time_budget_s=math.inf)
    c = program_output[nlp.name]
    assert c["status"] == [result.status.name]
    assert int(float(c["iterations"][0])) == result.iterations
    np.testing.assert_allclose(numbers(c["x"]), result.x, rtol=0, atol=1e-9)
    assert float(c["objective"][0]) == pytest.approx(result.f, abs=1e-9)
    max_eq, max_ineq, _, _ = nlp.violations(result)
    assert float(c["max_eq_violation"][0]) == pytest.approx(max_eq, abs=1e-9)
    assert float(c["max_ineq_violation"][0]) == pytest.approx(max_ineq, abs=1e-9)
    q, _ = nlp.unpack(result.x)
    np.testing.assert_allclose(numbers(c["q"]), q.ravel(), rtol=0, atol=1e-9)


def test_timing_in_c_matches_the_python_solve(export, program_output):
    manifest, _, _ = export
    timing = TimingProblem(NUM_PHASES, 3, SecMPCOptions().timing)
    case = cases(manifest)[timing.name]
    result = timing.family.solver(timing.solver_options).solve(
        *inputs_of(case), time_budget_s=math.inf
    )
    c = program_output[timing.name]
    assert c["status"] == [result.status.name] == ["SOLVED"]
    np.testing.assert_allclose(numbers(c["tau"]), result.x[:NUM_PHASES], rtol=0, atol=1e-9)
    assert float(c["cost"][0]) == pytest.approx(result.f, abs=1e-9)
    # The example's input is what TimingProblem.solve passes: same solution.
    blocks = case["parameters"]
    solved = timing.solve(blocks["x0"], blocks["v0"], blocks["waypoints"])
    np.testing.assert_allclose(numbers(c["tau"]), solved.tau, rtol=0, atol=1e-9)


def test_closed_form_timing_in_c_matches_the_python_solve(export, program_output):
    manifest, _, _ = export
    case = cases(manifest)["timing_K1_d3"]
    blocks = case["parameters"]
    result = TimingProblem(1, 3, SecMPCOptions().timing).solve(
        blocks["x0"],
        blocks["v0"],
        blocks["waypoints"],
        time_cost=blocks["time_cost"],
        ctrl_cost=blocks["ctrl_cost"],
        tau_min=case["tau_min"],
    )
    c = program_output["timing_K1_d3"]
    assert c["status"] == ["SOLVED"]
    assert float(c["tau"][0]) == pytest.approx(result.tau[0], abs=1e-9)
    assert float(c["cost"][0]) == pytest.approx(result.cost, abs=1e-9)


def test_short_path_in_c_matches_the_python_solve(export, program_output, problem):
    manifest, _, _ = export
    options = SecMPCOptions().short_path
    path = ShortPathSolver(problem, options)
    case = cases(manifest)[path.name]
    result = path.solver(options.solver).solve(
        *inputs_of(case), time_budget_s=math.inf, best_tolerance=options.acceptable_violation
    )
    c = program_output[path.name]
    assert c["status"] == [result.status.name]
    np.testing.assert_allclose(numbers(c["q"]), result.x, rtol=0, atol=1e-9)
    assert float(c["objective"][0]) == pytest.approx(result.f, abs=1e-9)
    active = np.isfinite(case["inputs"]["ubg"])
    assert active.any() and not active.all()  # phase 2's rows are free in the horizon


def test_closed_form_matches_python_on_random_problems(export, program_output, tmp_path):
    """The C quartic solver against TimingProblem(1, d) for moving starts too."""
    manifest, _, _ = export
    driver = tmp_path / "driver.c"
    driver.write_text(
        '#include <stdio.h>\n#include "timing_K1_d3.h"\n'
        "int main(void) {\n  double p[TIMING_K1_D3_NP], tau_min, tau, cost; int i;\n"
        "  while (1) {\n    for (i = 0; i < TIMING_K1_D3_NP; ++i)\n"
        '      if (scanf("%lf", &p[i]) != 1) return 0;\n'
        '    if (scanf("%lf", &tau_min) != 1) return 1;\n'
        "    timing_K1_d3(p, tau_min, &tau, &cost);\n"
        '    printf("%.17g %.17g\\n", tau, cost);\n  }\n}\n'
    )
    program = tmp_path / "driver"
    subprocess.run(
        [
            "cc",
            "-O2",
            f"-I{manifest.out_dir}",
            str(driver),
            str(manifest.out_dir / "timing_K1_d3.c"),
            "-lm",
            "-o",
            str(program),
        ],
        check=True,
        env=CLEAN_ENVIRONMENT,
    )
    rng = np.random.default_rng(3)
    timing = TimingProblem(1, 3, TimingOptions())
    rows, expected = [], []
    for _ in range(40):
        x0, v0, x1 = rng.normal(size=(3, 3)) * rng.choice([0.01, 1.0, 5.0])
        time_cost, ctrl_cost = rng.uniform(0.1, 3.0), rng.choice([0.0, 0.05, 1.0, 10.0])
        tau_min = rng.choice([0.01, 0.5])
        rows.append(
            " ".join(repr(float(v)) for v in [*x0, *v0, *x1, time_cost, ctrl_cost, tau_min])
        )
        result = timing.solve(
            x0, v0, [x1], time_cost=time_cost, ctrl_cost=ctrl_cost, tau_min=tau_min
        )
        expected.append((result.tau[0], result.cost))
    output = subprocess.run(
        [str(program)], input="\n".join(rows) + "\n", capture_output=True, text=True, check=True
    ).stdout
    values = np.array([[float(v) for v in line.split()] for line in output.splitlines()])
    np.testing.assert_allclose(values, np.array(expected), rtol=1e-9, atol=1e-12)


def test_status_rules_agree_between_c_and_python(export, tmp_path):
    """secmpc_status_of (C) and compiled_status (Python) on every rule."""
    manifest, _, _ = export
    fields = {name: i for i, name in enumerate(STATS_FIELDS)}
    tolerance, cap = 1e-8, 10

    def stats(**values):
        row = np.zeros(len(STATS_FIELDS))
        row[fields["step_norm"]] = 1.0
        row[fields["primal_infeasibility"]] = row[fields["dual_infeasibility"]] = 1.0
        for name, value in values.items():
            row[fields[name]] = value
        return row

    calls = [
        (0, stats(primal_infeasibility=0, dual_infeasibility=0), 1.0),
        (1, stats(primal_infeasibility=0, dual_infeasibility=0), 1.0),
        (0, stats(primal_infeasibility=0, dual_infeasibility=0), math.nan),
        (0, stats(time_limit=1, iterations=cap), 1.0),
        (0, stats(iterations=cap), 1.0),
        (0, stats(iterations=3, step_norm=0.0), 1.0),
        (0, stats(iterations=3), 1.0),
    ]
    body = []
    for code, row, f in calls:
        values = ", ".join(repr(float(v)) for v in row)
        objective = "NAN" if math.isnan(f) else repr(f)
        body.append(
            f'  {{ double s[] = {{{values}}}; printf("%s\\n", secmpc_status_name('
            f"secmpc_status_of({code}, s, x, 1, {objective}, {tolerance!r}, {cap}))); }}"
        )
    driver = tmp_path / "status.c"
    driver.write_text(
        f'#include <stdio.h>\n#include "{STATUS_HEADER}"\nint main(void) {{\n'
        "  double x[] = {0.0};\n" + "\n".join(body) + "\n  return 0;\n}\n"
    )
    program = tmp_path / "status"
    subprocess.run(
        ["cc", f"-I{manifest.out_dir}", str(driver), "-lm", "-o", str(program)],
        check=True,
        env=CLEAN_ENVIRONMENT,
    )
    printed = subprocess.run([str(program)], capture_output=True, text=True, check=True)
    expected = [
        compiled_status(code, row, np.zeros(1), f, tolerance, cap).name for code, row, f in calls
    ]
    assert printed.stdout.split() == expected
    # the generated SQP never finds infeasibility, nor checks a timing spline's limits
    never = {"INFEASIBLE", "CONSTRAINT_VIOLATION"}
    assert set(expected) == {status.name for status in SolverStatus} - never


def test_readme_documents_every_block_and_status(export):
    manifest, _, _ = export
    text = (manifest.out_dir / "README.md").read_text()
    for solver in manifest.solvers:
        assert f"## `{solver.name}`" in text
    for name in ("parameters.targets", "parameters.obstacle", "q_proximal_weight", "ctrl_cost"):
        assert f"`{name}`" in text
    for status in SolverStatus:
        assert f"SECMPC_{status.name}" in text
    for field in STATS_FIELDS:
        assert f"SECMPC_STATS_{field.upper()}" in text
    assert "avoid_obstacle" in text and "in_corridor_2" in text


# -- layouts against the packing code (nothing compiled) ---------------------------------


def block_of_each_entry(layout: VectorLayout, symbol: ca.SX | ca.MX) -> list[str]:
    """For each entry of the packed ``symbol``, the name of the symbol it holds, found by
    evaluating the column with every symbol set to its own index."""
    symbols = ca.symvar(symbol)
    names = [s.name() for s in symbols]
    function = ca.Function("identify", symbols, [symbol])
    column = np.asarray(function(*[i * ca.DM.ones(s.shape) for i, s in enumerate(symbols)]))
    return [names[int(round(v))] for v in column.ravel()]


def expected_names(layout: VectorLayout, scalar_symbols: bool) -> list[str]:
    names = []
    for block in layout:
        owner = block.name.split(".")[0]  # parameters.<name> is the symbol "parameters"
        if scalar_symbols and block.shape:  # SX: one named symbol per entry
            names += [f"{owner}_{i}" for i in range(block.size)]
        else:
            names += [owner] * block.size
    return names


def test_waypoints_layouts_follow_the_transcription(problem):
    for phase in (1, 2):
        nlp = WaypointsNlp(problem, phase, SecMPCOptions().waypoints, build_solver=False)
        x, p, _, _ = nlp.family.transcription
        layout = nlp.parameter_layout()
        assert layout.size == nlp.family.np and nlp.decision_layout().size == nlp.family.nx
        assert block_of_each_entry(layout, p) == expected_names(layout, False)
        decision = nlp.decision_layout()
        assert block_of_each_entry(decision, x) == expected_names(decision, False)
        assert [b.name for b in layout][-2:] == ["parameters.targets", "parameters.obstacle"]
        assert [b.description for b in layout][-1] == problem.parameters[1].description


def test_short_path_layouts_follow_the_transcription(problem):
    path = ShortPathSolver(problem, build_solver=False)
    x, p, _, _ = path.family.transcription
    layout = path.parameter_layout()
    assert layout.size == path.family.np
    assert block_of_each_entry(layout, p) == expected_names(layout, False)
    assert path.decision_layout().size == path.family.nx


@pytest.mark.parametrize(
    "options",
    [
        TimingOptions(),
        TimingOptions(max_velocity=2.0, max_jerk=5.0),
        TimingOptions(tangent_velocities=True),
        TimingOptions(pieces_per_interval=2),
        TimingOptions(max_acceleration=4.0, pieces_per_interval=3),
    ],
)
def test_timing_layouts_follow_the_transcription(options):
    timing = TimingProblem(3, 2, options, build_solver=False)
    x, p, _, _ = timing.family.transcription
    for layout, symbol in ((timing.parameter_layout(), p), (timing.decision_layout(), x)):
        assert layout.size == symbol.numel()
        assert block_of_each_entry(layout, symbol) == expected_names(layout, True)


def test_parameter_layout_is_where_parameter_vector_puts_each_value(problem):
    values = {"targets": np.arange(6.0), "obstacle": 10 + np.arange(4.0)}
    vector = problem.parameter_vector(values)
    for block in problem.parameter_layout():
        np.testing.assert_array_equal(vector[block.slice], values[block.name])


def test_solver_inputs_are_what_solve_passes(problem):
    """The packed p of solver_inputs is the one the transcription documents."""
    nlp = WaypointsNlp(problem, 1, SecMPCOptions().waypoints, build_solver=False)
    K, nq = problem.num_phases, problem.nq
    q_guess = np.arange(K * nq, dtype=float).reshape(K, nq) / 10
    inputs = nlp.solver_inputs(
        q_guess, np.zeros((K, 0)), np.ones(nq), np.zeros(0), np.zeros(nq), np.arange(10.0)
    )
    blocks = nlp.parameter_layout().unpack(inputs.p)
    np.testing.assert_array_equal(blocks["q_reference"], q_guess)
    np.testing.assert_array_equal(blocks["q_start"], np.ones(nq))
    assert blocks["q_proximal_weight"] == SecMPCOptions().waypoints.waypoint_proximal_weight
    np.testing.assert_array_equal(blocks["parameters.obstacle"], np.arange(6.0, 10.0))


def compile_and_run(tmp_path, folder, name: str, code: str) -> list[float]:
    source = tmp_path / f"{name}.c"
    source.write_text(code)
    program = tmp_path / name
    subprocess.run(
        ["cc", f"-I{folder}", str(source), "-lm", "-o", str(program)],
        check=True,
        env=CLEAN_ENVIRONMENT,
    )
    output = subprocess.run([str(program)], capture_output=True, text=True, check=True).stdout
    return [float(v) for v in output.split()]


def test_short_path_bound_helper_matches_python(export, problem, tmp_path):
    manifest, _, _ = export
    path = ShortPathSolver(problem, build_solver=False)
    phases = np.array([1] * 4 + [2] * 6)
    name, upper = path.name, path.name.upper()
    values = compile_and_run(
        tmp_path,
        manifest.out_dir,
        "bounds",
        f'#include <stdio.h>\n#include "{name}.h"\nint main(void) {{\n'
        f"  int phases[] = {{{', '.join(map(str, phases))}}}; int i;\n"
        f"  double lbg[{upper}_NG], ubg[{upper}_NG];\n"
        f"  {name}_constraint_bounds(phases, lbg, ubg);\n"
        f'  for (i = 0; i < {upper}_NG; ++i) printf("%g %g\\n", lbg[i], ubg[i]);\n'
        "  return 0;\n}\n",
    )
    lbg, ubg, active = path.constraint_bounds(phases)
    np.testing.assert_array_equal(np.reshape(values, (-1, 2)), np.column_stack([lbg, ubg]))
    assert active.any() and not active.all()


def test_timing_with_limits_exports_its_bounds(problem, tmp_path):
    """Limits add rows and bounds on v; every K is an NLP solved with DAQP, which the
    Makefile compiles and links from the CasADi wheel."""
    timing_options = TimingOptions(max_velocity=(1.0, 2.0, 3.0), max_acceleration=4.0)
    options = SecMPCOptions(timing=timing_options)
    manifest = export_c(problem, tmp_path / "limits", options, example_parameters=scene())
    names = [solver.name for solver in manifest.solvers]
    assert "timing_K1_d3_va" in names and "timing_K2_d3_va" in names
    assert manifest.solver("timing_K1_d3_va").kind is SolverKind.TIMING
    timing = TimingProblem(2, 3, timing_options, build_solver=False)
    waypoints = np.array([[1.0, 0.5, 0.0], [2.0, 0.0, 1.0]])
    inputs = timing.solver_inputs(np.zeros(3), np.zeros(3), waypoints)
    p = ", ".join(repr(float(v)) for v in inputs.p)
    upper = timing.name.upper()
    values = compile_and_run(
        tmp_path,
        manifest.out_dir,
        "timing_bounds",
        f'#include <stdio.h>\n#include "{timing.name}.h"\nint main(void) {{\n'
        f"  double p[] = {{{p}}}; int i;\n"
        f"  double lbx[{upper}_NX], ubx[{upper}_NX], lbg[{upper}_NG], ubg[{upper}_NG];\n"
        f"  {timing.name}_bounds(p, {timing_options.tau_min!r}, lbx, ubx, lbg, ubg);\n"
        f'  for (i = 0; i < {upper}_NX; ++i) printf("%.17g %.17g\\n", lbx[i], ubx[i]);\n'
        f'  for (i = 0; i < {upper}_NG; ++i) printf("%.17g %.17g\\n", lbg[i], ubg[i]);\n'
        "  return 0;\n}\n",
    )
    expected = np.concatenate(
        [np.column_stack([inputs.lbx, inputs.ubx]), np.column_stack([inputs.lbg, inputs.ubg])]
    )
    np.testing.assert_array_equal(np.reshape(values, (-1, 2)), expected)
    readme = (manifest.out_dir / "README.md").read_text()
    assert "start acceleration − max_acceleration" in readme
    assert "`max_velocity`" in readme
    include, archive = codegen.casadi_library_flags("daqp")
    makefile = (manifest.out_dir / "Makefile").read_text()
    root = str(Path(ca.__file__).parent)
    assert f"CASADI_DIR = {root}" in makefile
    assert include.replace(root, "$(CASADI_DIR)") in makefile
    assert archive.replace(root, "$(CASADI_DIR)") in makefile
    assert f"`CASADI_DIR` is `{root}`" in readme
    assert all(f"`{flag.replace(root, '$(CASADI_DIR)')}`" in readme for flag in (include, archive))
    # the example program links the DAQP archive and solves as the library does
    build = subprocess.run(
        ["make", "-j2", "main"], cwd=manifest.out_dir, env=CLEAN_ENVIRONMENT, capture_output=True
    )
    assert build.returncode == 0, build.stdout + build.stderr
    run = subprocess.run(
        ["./main"], cwd=manifest.out_dir, env=CLEAN_ENVIRONMENT, capture_output=True, text=True
    )
    assert run.returncode == 0, run.stdout + run.stderr
    printed = {}
    for line in run.stdout.splitlines():
        solver, key, *values = line.split()
        printed.setdefault(solver, {})[key] = values
    limited = TimingProblem(NUM_PHASES, 3, timing_options)
    case = cases(manifest)[limited.name]
    expected = limited.family.solver(limited.solver_options).solve(
        *inputs_of(case), time_budget_s=math.inf
    )
    assert printed[limited.name]["status"] == [expected.status.name] == ["SOLVED"]
    tau = numbers(printed[limited.name]["tau"])
    np.testing.assert_allclose(tau, expected.x[:NUM_PHASES], rtol=0, atol=1e-9)
