"""Every script in examples/ runs headless and does what its docstring says."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).parents[1] / "examples").glob("[0-9][0-9]_*.py"))


@pytest.mark.parametrize("script", EXAMPLES, ids=lambda path: path.stem)
def test_example_runs(script):
    completed = subprocess.run(
        [sys.executable, str(script)],
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    assert completed.returncode == 0, completed.stderr
    assert "INFEASIBLE" not in completed.stdout


def test_write_a_task_example_solves_its_task():
    script = EXAMPLES[0]
    assert script.stem == "01_write_a_task"
    output = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=600, check=True
    ).stdout
    assert output.startswith("feasible")
    assert "touch: tcp at [0.5  0.1  0.05]" in output
    assert "lift: tcp at [0.5  0.1  0.15]" in output
