"""A task module: the Python file (or module) a user writes, found by name or path.

The command line (``secmpc waypoints``, ``secmpc run``, ``secmpc codegen``) and the
benchmarks read a task through this contract. A task module defines:

========================= ======== ==========================================================
name                      required what it is
========================= ======== ==========================================================
``build()``               yes      returns the :class:`~secmpc_casadi.problem.SequenceProblem`
                                   (another function name with ``TARGET:function``)
``sample_parameters(rng)`` yes     a random initial scene: ``{parameter name: array}`` for a
                                   :class:`numpy.random.Generator`
``INITIAL_CONFIGURATION`` yes      the robot's start configuration (nq,), at rest
``task_error(parameters,`` no      ``(parameters, q) -> float``: how far the task is from its
``q)``                             goal at configuration ``q`` (plots and summaries; default:
                                   the current waypoint's constraint violation)
``options()``             no       the :class:`~secmpc_casadi.cycle.SecMPCOptions` of its
                                   controller (default: ``SecMPCOptions()``)
========================= ======== ==========================================================

``secmpc codegen`` needs only the build function. A TARGET is a registered name, a file
``path/to/task.py[:function]`` or a module ``package.module[:function]``. Every missing
name or bad return value raises :class:`~secmpc_casadi.exceptions.InvalidInputError`
with one line naming it.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from secmpc_casadi.cycle import SecMPCOptions
from secmpc_casadi.exceptions import InvalidInputError, SecMPCError
from secmpc_casadi.problem import SequenceProblem

__all__ = ["TaskModule", "load_task_module"]

#: what a runnable task module defines (``secmpc run``, ``secmpc waypoints``).
REQUIRED = ("sample_parameters(rng)", "INITIAL_CONFIGURATION")

_FORMS = "path/to/task.py[:build] or package.module[:build]"


@dataclass(frozen=True)
class TaskModule:
    """A loaded task module and the name of its build function.

    Attributes:
        target: the TARGET it was loaded from (for messages).
        module: the module.
        function_name: the build function (default ``build``).
    """

    target: str
    module: ModuleType
    function_name: str = "build"

    def _fail(self, text: str) -> InvalidInputError:
        return InvalidInputError(f"TARGET {self.target!r}: {text}")

    def _function(self, name: str) -> Callable[..., Any]:
        function = getattr(self.module, name, None)
        if not callable(function):
            raise self._fail(f"{self.module.__name__} has no function {name!r}")
        return function

    def build(self) -> SequenceProblem:
        """The task's problem; raises naming the function when it returns anything else."""
        problem = self._function(self.function_name)()
        if not isinstance(problem, SequenceProblem):
            raise self._fail(
                f"{self.function_name}() returned {type(problem).__name__}, not a SequenceProblem"
            )
        return problem

    def sample_parameters(
        self, rng: np.random.Generator, problem: SequenceProblem
    ) -> dict[str, np.ndarray]:
        """The scene ``sample_parameters(rng)`` draws, checked against the problem's
        parameters (names, sizes, finite values)."""
        if not callable(getattr(self.module, "sample_parameters", None)):
            raise self._missing("function 'sample_parameters(rng)'")
        parameters = self.module.sample_parameters(rng)
        if not isinstance(parameters, Mapping):
            raise self._fail(
                f"sample_parameters(rng) returned {type(parameters).__name__}, not a dict "
                "{parameter name: array}"
            )
        try:
            problem.parameter_vector(parameters)
        except SecMPCError as error:
            raise self._fail(f"sample_parameters(rng) returned a bad scene: {error}") from None
        return {name: np.asarray(value, dtype=float) for name, value in parameters.items()}

    def initial_configuration(self, problem: SequenceProblem) -> np.ndarray:
        """``INITIAL_CONFIGURATION``, checked to be a finite (nq,) array."""
        if not hasattr(self.module, "INITIAL_CONFIGURATION"):
            raise self._missing("INITIAL_CONFIGURATION")
        value = self.module.INITIAL_CONFIGURATION
        try:
            value = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise self._fail(f"INITIAL_CONFIGURATION must be numbers, got {value!r}") from None
        try:
            return problem.check_configuration(value, "INITIAL_CONFIGURATION")
        except SecMPCError as error:
            raise self._fail(str(error)) from None

    def task_error(self) -> Callable[[Mapping[str, np.ndarray], np.ndarray], float] | None:
        """The optional ``task_error(parameters, q)``, or ``None``."""
        if not hasattr(self.module, "task_error"):
            return None
        function = self.module.task_error
        if not callable(function):
            raise self._fail("task_error must be a function (parameters, q) -> float")
        module = self.module.__name__

        def checked(parameters: Mapping[str, np.ndarray], q: np.ndarray) -> float:
            value = function(parameters, q)
            try:
                number = float(value)
            except (TypeError, ValueError):
                raise InvalidInputError(
                    f"{module}.task_error(parameters, q) returned {type(value).__name__}, "
                    "not a number"
                ) from None
            return number

        return checked

    def options(self) -> SecMPCOptions:
        """The optional ``options()`` (a :class:`SecMPCOptions`), else the defaults."""
        if not hasattr(self.module, "options"):
            return SecMPCOptions()
        options = self._function("options")()
        if not isinstance(options, SecMPCOptions):
            raise self._fail(f"options() returned {type(options).__name__}, not SecMPCOptions")
        return options

    def _missing(self, what: str) -> InvalidInputError:
        return self._fail(
            f"{self.module.__name__} has no {what}; a task module defines "
            f"{self.function_name}(), {' and '.join(REQUIRED)}"
        )


def load_task_module(target: str, registered: Mapping[str, str] | None = None) -> TaskModule:
    """Import TARGET: a name of ``registered`` (name → module), ``path/to/task.py[:function]``
    or ``package.module[:function]``; the function defaults to ``build``.

    A file's folder is on ``sys.path`` while it is imported, so it may import its
    neighbours.

    Raises:
        InvalidInputError: no such file or module; the message names it and lists the
            registered names.
    """
    registered = registered or {}
    names = ", ".join(registered)
    forms = f"a registered task ({names}), {_FORMS}" if names else _FORMS
    if target in registered:
        return TaskModule(target, importlib.import_module(registered[target]))
    where, _, function_name = target.rpartition(":") if ":" in target else (target, "", "")
    if not where:
        raise InvalidInputError(f"TARGET {target!r}: give {forms}")
    if where.endswith(".py") or "/" in where or "\\" in where:
        module = _import_file(target, Path(where))
    else:
        try:
            module = importlib.import_module(where)
        except ModuleNotFoundError as error:
            if error.name and where.startswith(error.name):
                raise InvalidInputError(
                    f"TARGET {target!r}: no module named {error.name!r}; give {forms}"
                ) from None
            raise
    return TaskModule(target, module, function_name or "build")


def _import_file(target: str, path: Path) -> ModuleType:
    if not path.is_file():
        raise InvalidInputError(f"TARGET {target!r}: no file {path}")
    name = f"secmpc_user_task_{path.stem}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise InvalidInputError(f"TARGET {target!r}: {path} is not a Python file")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    folder = str(path.resolve().parent)
    sys.path.insert(0, folder)  # the task may import its neighbours
    try:
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(folder)
    return module
