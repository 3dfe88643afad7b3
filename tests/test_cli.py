import json

import numpy as np
import pytest

from secmpc_casadi.cli import main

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
