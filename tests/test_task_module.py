"""A task module: loading by path or name, and one error naming each missing or bad piece."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

import secmpc_casadi as sm
from tests.canonical_problems import POINT_TASK


def write_task(folder, text=POINT_TASK, name="two_targets.py", append=""):
    path = folder / name
    path.write_text(text + textwrap.dedent(append))
    return path


def test_a_task_file_loads_with_its_contract(tmp_path):
    task = sm.load_task_module(str(write_task(tmp_path)))
    problem = task.build()
    assert problem.num_phases == 2
    parameters = task.sample_parameters(np.random.default_rng(1), problem)
    assert parameters["targets"].shape == (6,)
    np.testing.assert_array_equal(task.initial_configuration(problem), np.zeros(3))
    assert task.task_error()(parameters, np.zeros(3)) > 0
    assert task.options() == sm.SecMPCOptions()  # no options(): the defaults


def test_a_registered_name_and_a_module_function_load():
    task = sm.load_task_module(
        "point_sequence", {"point_sequence": "secmpc_casadi.problems.point_sequence"}
    )
    assert task.build().num_phases == 3
    assert (
        sm.load_task_module("secmpc_casadi.problems.point_sequence:build").function_name == "build"
    )


@pytest.mark.parametrize(
    "append, call, message",
    [
        (
            "\ndel sample_parameters\n",
            "sample_parameters",
            "has no function 'sample_parameters(rng)'",
        ),
        ("\ndel INITIAL_CONFIGURATION\n", "initial_configuration", "has no INITIAL_CONFIGURATION"),
        (
            "\nINITIAL_CONFIGURATION = [0.0, 0.0]\n",
            "initial_configuration",
            "INITIAL_CONFIGURATION must have shape (3,)",
        ),
        (
            "\nINITIAL_CONFIGURATION = ['a', 0, 0]\n",
            "initial_configuration",
            "INITIAL_CONFIGURATION must be numbers",
        ),
        (
            "\ndef sample_parameters(rng):\n    return [1, 2]\n",
            "sample_parameters",
            "sample_parameters(rng) returned list, not a dict",
        ),
        (
            "\ndef sample_parameters(rng):\n    return {'targets': np.zeros(5)}\n",
            "sample_parameters",
            "parameter 'targets' must have 6 entries",
        ),
        (
            "\ndef sample_parameters(rng):\n    return {'goal': np.zeros(6)}\n",
            "sample_parameters",
            "parameters missing ['targets']",
        ),
        ("\ndef build():\n    return 42\n", "build", "build() returned int, not a SequenceProblem"),
        ("\ntask_error = 3\n", "task_error", "task_error must be a function"),
        (
            "\ndef options():\n    return {}\n",
            "options",
            "options() returned dict, not SecMPCOptions",
        ),
    ],
)
def test_each_missing_or_bad_piece_is_named(tmp_path, append, call, message):
    task = sm.load_task_module(str(write_task(tmp_path, append=append)))
    problem = sm.load_task_module(str(write_task(tmp_path, name="good.py"))).build()
    arguments = {
        "sample_parameters": (np.random.default_rng(0), problem),
        "initial_configuration": (problem,),
    }.get(call, ())
    with pytest.raises(sm.InvalidInputError) as raised:
        getattr(task, call)(*arguments)
    assert message in str(raised.value)
    assert str(raised.value).startswith("TARGET ")
    assert "\n" not in str(raised.value)


def test_a_task_error_that_returns_no_number_is_named(tmp_path):
    append = "\ndef task_error(parameters, q):\n    return 'far'\n"
    task = sm.load_task_module(str(write_task(tmp_path, append=append)))
    with pytest.raises(sm.InvalidInputError, match=r"task_error\(parameters, q\) returned str"):
        task.task_error()({}, np.zeros(3))


@pytest.mark.parametrize(
    "target, message",
    [
        ("{folder}/missing.py", "no file {folder}/missing.py"),
        ("no_such_package.tasks:build", "no module named 'no_such_package'"),
        (":build", "give path/to/task.py"),
    ],
)
def test_targets_that_do_not_exist_are_named(tmp_path, target, message):
    with pytest.raises(sm.InvalidInputError) as raised:
        sm.load_task_module(target.format(folder=tmp_path))
    assert message.format(folder=tmp_path) in str(raised.value)
