"""Every suite through the registry: the shared options, the JSON, the markdown."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from secmpc_casadi import benchmarks
from secmpc_casadi.benchmarks import runner
from secmpc_casadi.benchmarks.trials import default_workers

#: suites that measure compute time: one worker pinned to one core by default.
TIMED = {"timing", "cycle", "scaling"}


@pytest.mark.parametrize("name", list(benchmarks.BENCHMARKS))
def test_every_suite_accepts_the_shared_options(name, tmp_path):
    parser = runner.parser(name)
    options = parser.parse_args(["--quick", "--out", str(tmp_path), "--json", "x.json"])
    assert options.quick and options.out == str(tmp_path) and options.json == "x.json"
    module = benchmarks.load(name)
    assert module.DESCRIPTION
    if getattr(module, "PARALLEL", False):
        expected = 1 if name in TIMED else default_workers()
        assert options.workers == expected and options.executor == "local"


def test_a_suite_declaring_a_shared_option_itself_does_not_conflict(monkeypatch):
    module = benchmarks.load("regulator")
    own = module.add_arguments

    def add_arguments(parser):
        own(parser)
        parser.add_argument("--quick", action="store_true", help="the suite's own")

    monkeypatch.setattr(module, "add_arguments", add_arguments)
    assert runner.parser("regulator").parse_args(["--quick"]).quick


def test_suites_written_elsewhere_are_registered_once_they_exist():
    folder = Path(benchmarks.__file__).parent
    for name, module in benchmarks.OPTIONAL_BENCHMARKS.items():
        assert (name in benchmarks.BENCHMARKS) == (folder / f"{module}.py").is_file()
    assert "all" in benchmarks.BENCHMARKS and "all" not in benchmarks.SUITES


def test_json_holds_the_environment_and_stdout_a_markdown_table(tmp_path, capsys):
    out = tmp_path / "regulator.json"
    runner.run("regulator", ["--quick", "--out", str(tmp_path), "--json", str(out)])
    document = json.loads(out.read_text())
    environment = document["environment"]
    for key in ("cpu_model", "cores", "python", "casadi", "mujoco", "pinocchio", "numpy"):
        assert environment[key]
    assert environment["calibration_ms"] is None  # regulator measures no compute time
    stdout = capsys.readouterr().out
    assert "| x0 | TimingOpt τ [s] |" in stdout and "|---|" in stdout
    assert document["markdown"] in stdout
    assert Path(document["figure"]).parent == tmp_path


def test_a_suite_that_measures_time_reports_the_calibration(tmp_path):
    result = runner.run("timing", ["--quick", "--out", str(tmp_path)])
    assert result["environment"]["calibration_ms"] == result["calibration_ms"] > 0
    assert {(row["K"], row["dimension"]) for row in result["rows"]} == {(2, 7), (5, 7)}


def test_two_workers_give_the_results_of_one(tmp_path):
    """Hunting with fixed seeds is deterministic: the trials' results do not depend on
    the process they ran in."""
    argv = ["--quick", "--seed", "3", "--out", str(tmp_path)]
    one = runner.run("hunting", [*argv, "--workers", "1"])
    two = runner.run("hunting", [*argv, "--workers", "2"])
    assert _outcomes(one) == _outcomes(two)
    assert one["settings"]["trials"] == 2


def _outcomes(result: dict) -> dict:
    """Everything but the measured solve times."""
    return {
        name: {
            method: {key: value for key, value in summary.items() if key != "solve_ms_median"}
            if isinstance(summary, dict)
            else summary
            for method, summary in case.items()
        }
        for name, case in result["cases"].items()
    }
