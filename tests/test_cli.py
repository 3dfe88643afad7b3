import json

import numpy as np
import pytest

from secmpc_casadi.cli import main
from secmpc_casadi.sims.harness import RunOutcome
from tests.canonical_problems import POINT_TASK

PROBLEM = {
    "waypoints": [[1.0, 0.0], [1.0, 1.0]],
    "x0": [0.0, 0.0],
    "v0": [0.0, 0.5],
    "time_cost": 1.0,
    "ctrl_cost": 1.0,
    "tau_min": 0.01,
}


def run(tmp_path, document, capsys, *extra):
    path = tmp_path / "input.json"
    path.write_text(json.dumps(document) if not isinstance(document, str) else document)
    code = main(["timing", "solve", str(path), *extra])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_single_problem_to_stdout(tmp_path, capsys):
    code, out, _ = run(tmp_path, PROBLEM, capsys)
    assert code == 0
    solution = json.loads(out)["solutions"][0]
    assert set(solution) == {"tau", "vels", "cost", "status", "iterations", "solve_ms"}
    assert len(solution["tau"]) == 2 and np.shape(solution["vels"]) == (1, 2)
    assert solution["status"] == "solved" and solution["solve_ms"] > 0


def test_problem_sequence_is_warm_started_into_a_file(tmp_path, capsys):
    second = dict(PROBLEM, x0=[0.01, 0.0])
    shorter = dict(PROBLEM, waypoints=[[1.0, 1.0]], x0=[1.0, 0.0], v0=[0.0, 0.0])
    out_path = tmp_path / "out" / "solutions.json"
    code, out, _ = run(
        tmp_path, {"problems": [PROBLEM, PROBLEM, second, shorter]}, capsys, "-o", str(out_path)
    )
    assert code == 0 and out == ""
    solutions = json.loads(out_path.read_text())["solutions"]
    assert len(solutions) == 4
    assert solutions[1]["iterations"] <= 1  # same problem, warm-started
    assert solutions[0]["tau"] == pytest.approx(solutions[1]["tau"], abs=1e-8)
    assert len(solutions[3]["tau"]) == 1 and solutions[3]["vels"] == []


@pytest.mark.parametrize(
    "document, field",
    [
        (dict(PROBLEM, waypoints=[[1.0, 0.0], [1.0]]), "waypoints: ragged"),
        (dict(PROBLEM, waypoints=[]), "waypoints: need a non-empty list"),
        (dict(PROBLEM, ctrl_cost=-1.0), "ctrl_cost: must be non-negative"),
        (dict(PROBLEM, time_cost=-1.0), "time_cost: must be positive"),
        (dict(PROBLEM, x0=[0.0]), "x0: need 2 entries"),
        (
            {"problems": [PROBLEM, dict(PROBLEM, v0=[0, "a"])]},
            "problems[1].v0: entries must be numbers",
        ),
        (dict(PROBLEM, speed=3), "unknown field"),
        ('{"waypoints": [[NaN, 0]], "x0": [0, 0]}', "waypoints: contains NaN"),
        ("{not json", "INPUT: not valid JSON"),
    ],
)
def test_bad_input_exits_non_zero_with_one_line_naming_the_field(tmp_path, capsys, document, field):
    code, out, err = run(tmp_path, document, capsys)
    assert code != 0 and out == ""
    assert field in err
    assert len(err.strip().splitlines()) == 1


def test_every_command_has_help(capsys):
    for command in (
        ["--help"],
        ["timing", "--help"],
        ["timing", "solve", "--help"],
        ["bench", "--help"],
        ["run", "--help"],
        ["codegen", "--help"],
    ):
        with pytest.raises(SystemExit) as exit_info:
            main(command)
        assert exit_info.value.code == 0
        assert "usage" in capsys.readouterr().out
    for name in (
        "hunting",
        "timing",
        "timing-2d",
        "regulator",
        "cycle",
        "scaling",
        "all",
        "compile",
    ):
        with pytest.raises(SystemExit) as exit_info:
            main(["bench", name, "--help"])
        assert exit_info.value.code == 0
        text = capsys.readouterr().out
        assert "--json" in text and "--quick" in text and "--out" in text
    with pytest.raises(SystemExit):
        main(["run", "hunting", "--help"])
    assert "--interventions" in capsys.readouterr().out


def test_hunting_benchmark_json_contract(tmp_path, capsys):
    out = tmp_path / "hunting.json"
    assert main(["bench", "hunting", "--trials", "2", "--seed", "1", "--json", str(out)]) == 0
    cases = json.loads(out.read_text())["cases"]
    assert set(cases) == {
        "random-perturbed",
        "random-static",
        "aligned-perturbed",
        "aligned-static",
    }
    for case in cases.values():
        for method in ("full", "one_phase"):
            assert len(case[method]["times"]) == 2
            assert case[method]["mean"] == pytest.approx(np.mean(case[method]["times"]))
            assert all(0 < t <= 60.0 for t in case[method]["times"])
    # static, aligned waypoints are passed without a loop-back, faster as a full sequence
    assert cases["aligned-static"]["full"]["mean"] < cases["aligned-static"]["one_phase"]["mean"]


def test_run_hunting_writes_summary_and_plot(tmp_path, capsys):
    plot, summary = tmp_path / "hunting.png", tmp_path / "hunting.json"
    assert main(["run", "hunting", "--plot", str(plot), "--json", str(summary)]) == 0
    data = json.loads(summary.read_text())
    for key in (
        "success",
        "completion_time",
        "backtracks",
        "phase_progressions",
        "interventions",
        "cycle_ms",
    ):
        assert key in data
    assert data["success"] and data["phase_progressions"] == 5
    assert len(data["interventions"]) == 2
    assert plot.stat().st_size > 10_000
    assert "full sequence" in capsys.readouterr().out


# -- secmpc codegen --------------------------------------------------------------------------
TASK_FILE = """
from secmpc_casadi.problems import point_sequence

def build():
    return point_sequence.build(num_phases=1)

def two():
    return point_sequence.build(num_phases=2)

def not_a_problem():
    return 42
"""


@pytest.fixture
def task_file(tmp_path):
    path = tmp_path / "my_task.py"
    path.write_text(TASK_FILE)
    return path


@pytest.mark.parametrize(
    "suffix, solvers",
    [("", ["point_sequence_waypoints_1", "timing_K1_d3"]), (":two", ["timing_K2_d3"])],
)
def test_codegen_of_a_task_file(tmp_path, task_file, capsys, suffix, solvers):
    out = tmp_path / "out"
    assert main(["codegen", f"{task_file}{suffix}", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    for name in solvers:
        assert (out / f"{name}.c").is_file() and (out / f"{name}.h").is_file()
        assert f"{name}: wrote" in printed  # a progress line per solver
    assert "secmpc codegen" in (out / "README.md").read_text()
    assert str(out / "Makefile") in printed


def test_codegen_of_a_module_function(tmp_path, capsys):
    out = tmp_path / "out"
    target = "secmpc_casadi.problems.point_sequence:build"
    assert main(["codegen", target, "--out", str(out)]) == 0
    assert (out / "point_sequence_waypoints_3.c").is_file()
    assert "[7/7] point_sequence_short_path_10" in capsys.readouterr().out


@pytest.mark.parametrize(
    "target, message",
    [
        ("{folder}/missing.py:build", "no file {folder}/missing.py"),
        ("{task}:nothing", "has no function 'nothing'"),
        ("{task}:not_a_problem", "not_a_problem() returned int, not a SequenceProblem"),
        ("no_such_package.tasks:build", "no module named 'no_such_package'"),
        ("no_such_task", "no module named 'no_such_task'"),
    ],
)
def test_codegen_target_errors_name_the_problem(tmp_path, task_file, capsys, target, message):
    values = {"folder": tmp_path, "task": task_file}
    code = main(["codegen", target.format(**values), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2
    assert message.format(**values) in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ((), "--viewer needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set)"),
        (("--kinematic",), "--viewer needs the MuJoCo simulation (drop --kinematic)"),
    ],
)
def test_viewer_is_refused_in_one_line_where_it_cannot_open(capsys, monkeypatch, extra, message):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["run", "pushing", "--viewer", *extra]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"secmpc: error: {message}")


# -- a user's task file: secmpc waypoints PATH, secmpc run PATH --kinematic ----------------
@pytest.fixture
def user_task(tmp_path):
    path = tmp_path / "two_targets.py"
    path.write_text(POINT_TASK)
    return path


def test_run_a_task_file_end_to_end(tmp_path, user_task, capsys):
    plot, log, summary = tmp_path / "run.png", tmp_path / "run.npz", tmp_path / "run.json"
    arguments = ["--kinematic", "--seed", "2", "--duration", "10", "--ideal-clock"]
    outputs = ["--json", str(summary), "--plot", str(plot), "--log", str(log)]
    assert main(["run", str(user_task), *arguments, *outputs]) == 0
    data = json.loads(summary.read_text())
    keys = set(RunOutcome().summary())
    assert keys <= set(data)  # the keys of the scenarios
    assert data["task"] == str(user_task) and data["seed"] == 2 and data["kinematic"]
    assert data["success"] and data["phase_progressions"] == 2
    assert data["final_task_error"] < 0.01  # the module's task_error(parameters, q)
    assert plot.stat().st_size > 10_000
    columns = np.load(log)
    assert "extra_task_error" in columns and "extra_waypoint_violation" in columns
    assert "SUCCESS" in capsys.readouterr().out


def test_waypoints_of_a_task_file(tmp_path, user_task, capsys):
    out = tmp_path / "waypoints.json"
    assert main(["waypoints", str(user_task), "--seed", "1", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert report["feasible"] and len(report["waypoints"]) == 2
    assert "feasible" in capsys.readouterr().out


def test_registered_names_still_run(capsys):
    assert main(["waypoints", "point_sequence", "--warm-solves", "0"]) == 0
    assert "point_sequence (seed 0): feasible" in capsys.readouterr().out


@pytest.mark.parametrize(
    "command, append, message",
    [
        ("run", "", "a task module has no physics world: run it with --kinematic"),
        ("run", "\ndel sample_parameters\n", "has no function 'sample_parameters(rng)'"),
        ("run", "\nINITIAL_CONFIGURATION = [0.0]\n", "INITIAL_CONFIGURATION must have shape (3,)"),
        ("waypoints", "\ndel INITIAL_CONFIGURATION\n", "has no INITIAL_CONFIGURATION"),
        (
            "waypoints",
            "\ndef sample_parameters(rng):\n    return {'targets': [0.0]}\n",
            "parameter 'targets' must have 6 entries",
        ),
        ("run", "\ndef build():\n    return None\n", "build() returned NoneType"),
    ],
)
def test_a_bad_task_file_gets_one_line_naming_it(tmp_path, capsys, command, append, message):
    path = tmp_path / "bad_task.py"
    path.write_text(POINT_TASK + append)
    assert main([command, str(path)]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert len(err.strip().splitlines()) == 1


def test_an_unknown_run_target_lists_the_scenarios(capsys):
    assert main(["run", "no_such_thing"]) == 2
    err = capsys.readouterr().err
    assert "no module named 'no_such_thing'" in err and "pushing" in err
    assert len(err.strip().splitlines()) == 1


# -- bad input at the command line: property tests ----------------------------------------
import argparse  # noqa: E402
import math  # noqa: E402

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from secmpc_casadi import arguments  # noqa: E402
from secmpc_casadi.json_output import to_json  # noqa: E402

PROPERTY = settings(
    max_examples=50,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)


def _strict_json(text: str):
    """Parse standard JSON only: NaN and Infinity literals are refused."""

    def refuse(literal):
        raise AssertionError(f"non-standard JSON literal {literal}")

    return json.loads(text, parse_constant=refuse)


def _one_line_error(err: str, field: str | None = None) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err and "error" in lines[0]
    if field is not None:
        assert field in lines[0]


JSON_SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**400), 10**400),
    st.floats(allow_nan=False, allow_infinity=False),
    st.sampled_from([1e300, -1e300, 1e-300, 0.0]),
    st.text(max_size=3),
)
JSON_VALUES = st.recursive(
    JSON_SCALARS,
    lambda children: st.one_of(
        st.lists(children, max_size=4), st.dictionaries(st.text(max_size=6), children, max_size=4)
    ),
    max_leaves=12,
)
FIELDS = ("waypoints", "x0", "v0", "time_cost", "ctrl_cost", "tau_min")


@st.composite
def timing_documents(draw):
    """A valid 2-waypoint 2-d problem with fields replaced, removed or added."""
    problem = dict(PROBLEM)
    for field in draw(st.lists(st.sampled_from(FIELDS), max_size=2, unique=True)):
        if draw(st.booleans()):
            del problem[field]
        else:
            problem[field] = draw(JSON_VALUES)
    if draw(st.booleans()):
        problem[draw(st.text(min_size=1, max_size=5))] = draw(JSON_SCALARS)
    if draw(st.booleans()):  # huge but finite numbers: a valid document
        scale = draw(st.sampled_from([1e150, 1e300, -1e300]))
        problem["waypoints"] = [[scale, 0.0], [scale, scale]]
    shape = draw(st.sampled_from(["one", "list", "raw"]))
    if shape == "list":
        return {"problems": [problem, dict(PROBLEM)]}
    if shape == "raw":
        return draw(st.one_of(JSON_VALUES, st.just(problem)))
    return problem


@PROPERTY
@given(timing_documents())
def test_timing_solve_gives_standard_json_or_a_one_line_error(tmp_path, capsys, document):
    code, out, err = run(tmp_path, document, capsys, "--backend", "ipopt")
    if code == 0:
        solutions = _strict_json(out)["solutions"]
        expected = len(document["problems"]) if "problems" in document else 1
        assert len(solutions) == expected
        for solution in solutions:
            assert solution["status"] in {
                "solved",
                "failed",
                "iteration_limit",
                "time_limit",
                "step_too_small",
                "infeasible",
            }
            if solution["status"] == "solved":
                assert all(value is not None for value in solution["tau"])
    else:
        assert code == 2 and out == ""
        _one_line_error(err, "secmpc: error:")


@pytest.mark.parametrize(
    "text, field",
    [
        ("[" * 100_000 + "]" * 100_000, "INPUT"),  # too deep for the parser
        ('{"waypoints": [[1' + "0" * 5000 + ', 0]], "x0": [0, 0]}', "INPUT"),
        ("\udcff", "INPUT"),
    ],
)
def test_unusable_json_text_is_a_one_line_error(tmp_path, capsys, text, field):
    path = tmp_path / "input.json"
    path.write_bytes(text.encode("utf-8", "surrogateescape"))
    code = main(["timing", "solve", str(path)])
    _, err = capsys.readouterr()
    assert code == 2
    _one_line_error(err, field)


def test_a_huge_timing_problem_is_refused_not_built(tmp_path, capsys):
    document = dict(PROBLEM, waypoints=[[0.0, 0.0]] * 51)
    code, out, err = run(tmp_path, document, capsys)
    assert code == 2
    _one_line_error(err, "at most 50 waypoints")


def test_diverged_solutions_are_null_not_infinity(tmp_path, capsys):
    """Waypoints of magnitude 1e300: the solve fails, and its τ is written as null."""
    code, out, _ = run(tmp_path, dict(PROBLEM, waypoints=[[1e300, 1e300]]), capsys)
    assert code == 0
    solution = _strict_json(out)["solutions"][0]
    assert solution["status"] == "failed" and solution["tau"] == [None]


def test_to_json_maps_non_finite_numbers_to_null():
    data = {"a": math.nan, "b": [math.inf, 1.0], "c": np.array([-np.inf, 2.0]), "d": np.float32(3)}
    assert _strict_json(to_json(data)) == {"a": None, "b": [None, 1.0], "c": [None, 2.0], "d": 3.0}


VALIDATORS = [
    (arguments.non_negative_int, lambda v: isinstance(v, int) and v >= 0),
    (arguments.positive_float, lambda v: math.isfinite(v) and v > 0),
    (arguments.non_negative_float, lambda v: math.isfinite(v) and v >= 0),
    (arguments.duration_s, lambda v: 0 < v <= arguments.MAX_DURATION_S),
]


@PROPERTY
@given(
    st.one_of(
        st.text(max_size=12),
        st.integers(-(10**30), 10**30).map(str),
        st.floats().map(repr),
        st.sampled_from(["nan", "inf", "-inf", "1e400", "-0", "0x10", "1_000", " 3 ", "٣"]),
    )
)
def test_argument_values_are_valid_or_an_argparse_error(text):
    for validator, valid in VALIDATORS:
        try:
            value = validator(text)
        except argparse.ArgumentTypeError as error:
            assert str(error) and "\n" not in str(error)
        else:
            assert valid(value)


@pytest.mark.parametrize(
    "argv, field",
    [
        (["run", "pushing", "--seed", "-1"], "--seed"),
        (["run", "pushing", "--seed", "1.5"], "--seed"),
        (["run", "pushing", "--duration", "-3"], "--duration"),
        (["run", "pushing", "--duration", "nan"], "--duration"),
        (["run", "pushing", "--duration", "1e9"], "--duration"),
        (["run", "quadrotor_gates", "--noise", "-0.1"], "--noise"),
        (["run", "pick_place", "--compute-scale", "0"], "--compute-scale"),
        (["run", "pick_place", "--compute-scale", "inf"], "--compute-scale"),
        (["run", "hunting", "--seed", "-2"], "--seed"),
        (["run", "hunting", "--duration", "-1"], "--duration"),
        (["waypoints", "pushing", "--seed", "-1"], "--seed"),
        (["waypoints", "pushing", "--warm-solves", "-1"], "--warm-solves"),
        (["replay", "log.npz", "--tolerance", "-1"], "--tolerance"),
        (["bench", "faults", "--seed", "-1"], "--seed"),
    ],
)
def test_bad_arguments_exit_2_with_one_line_naming_the_option(capsys, argv, field):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    _one_line_error(capsys.readouterr().err, field)


def test_a_bad_run_option_value_is_a_one_line_error(capsys):
    code = main(
        ["run", "pick_place", "--kinematic", "--interventions", "nope", "--duration", "0.1"]
    )
    assert code == 2
    _one_line_error(capsys.readouterr().err, "nope")


def test_a_run_shorter_than_a_cycle_prints_a_summary(capsys, tmp_path):
    out = tmp_path / "summary.json"
    argv = ["run", "pick_place", "--kinematic", "--duration", "1e-12", "--json", str(out)]
    assert main(argv) == 0
    assert "no cycle ran" in capsys.readouterr().out
    assert _strict_json(out.read_text())["cycles"] == 0


def test_replay_of_a_file_that_is_no_log_is_a_one_line_error(tmp_path, capsys):
    path = tmp_path / "not_a_log.npz"
    path.write_text("hello")
    assert main(["replay", str(path)]) == 2
    _one_line_error(capsys.readouterr().err, "not a cycle log")


def test_waypoints_without_warm_solves_prints_its_summary(capsys):
    assert main(["waypoints", "point_sequence", "--warm-solves", "0"]) == 0
    assert "no warm re-solve" in capsys.readouterr().out
