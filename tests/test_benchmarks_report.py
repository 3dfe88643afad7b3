"""The shared report pieces of every suite: environment block, markdown tables, --out."""

from __future__ import annotations

import argparse
import platform

import casadi
import mujoco
import numpy
import pinocchio

from secmpc_casadi.benchmarks import report


def test_environment_names_the_machine_and_the_versions():
    environment = report.environment(calibration_ms=0.125)
    assert environment["cpu_model"] and environment["cores"] >= 1
    assert 1 <= environment["usable_cores"] <= environment["cores"]
    assert environment["python"] == platform.python_version()
    assert environment["casadi"] == casadi.__version__
    assert environment["mujoco"] == mujoco.__version__
    assert environment["pinocchio"] == pinocchio.__version__
    assert environment["numpy"] == numpy.__version__
    assert environment["calibration_ms"] == 0.125
    assert report.environment()["calibration_ms"] is None


def test_markdown_table_has_header_separator_and_rows():
    table = report.markdown_table(["a", "b"], [[1, None], ["x|y", 2.5]])
    assert table.splitlines() == ["| a | b |", "|---|---|", "| 1 | - |", "| x\\|y | 2.5 |"]


def test_number_formats_cells():
    assert report.number(None) == "-"
    assert report.number(1.23456, 3) == "1.235"


def test_out_argument_keeps_older_spellings(tmp_path):
    parser = argparse.ArgumentParser()
    report.add_out_argument(parser, ("figure.png",), aliases=("--out-dir",))
    assert parser.parse_args([]).out == report.DEFAULT_OUT
    assert parser.parse_args(["--out-dir", "old"]).out == "old"
    assert parser.parse_args(["--out", "new"]).out == "new"
    path = report.figure_path(tmp_path / "deep" / "er", "figure.png")
    assert (tmp_path / "deep" / "er").is_dir() and path.endswith("figure.png")
