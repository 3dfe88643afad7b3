"""Task definitions, one module per scenario.

A task module exposes ``build() -> SequenceProblem``, ``sample_parameters(rng) -> dict``
(a randomized initial scene) and ``INITIAL_CONFIGURATION`` (the robot's start). The
``secmpc waypoints`` command and the tests read :data:`PROBLEMS`; ``secmpc_casadi.sims.SCENARIOS``
registers the runs.
"""

from __future__ import annotations

import importlib
from types import ModuleType

#: task name -> module defining it.
PROBLEMS: dict[str, str] = {
    "pushing": "secmpc_casadi.problems.pushing",
    "pick_place": "secmpc_casadi.problems.pick_place",
    "point_sequence": "secmpc_casadi.problems.point_sequence",
    "quadrotor_gates": "secmpc_casadi.problems.quadrotor_gates",
}


def load(name: str) -> ModuleType:
    """The module of task ``name``; raises KeyError listing valid names."""
    if name not in PROBLEMS:
        raise KeyError(f"unknown task {name!r}; choose one of {', '.join(PROBLEMS)}")
    return importlib.import_module(PROBLEMS[name])
