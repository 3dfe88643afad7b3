"""Runs of the scenarios, one module each, registered in :data:`SCENARIOS`.

A scenario module exposes ``add_arguments(parser)`` and ``run(args) -> dict``; the
``secmpc run SCENARIO`` command and the benchmarks read this one registry. Task
definitions (constraints, waypoint layouts) live in ``problems/``.
"""

from __future__ import annotations

import importlib
import os
from types import ModuleType

# Offscreen rendering on machines without a display: EGL, chosen before mujoco loads.
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

#: scenario name -> module that runs it.
SCENARIOS: dict[str, str] = {
    "hunting": "sims.hunting_run",
    "pushing": "sims.pushing_run",
    "pick_place": "sims.pick_place_run",
    "quadrotor_gates": "sims.quadrotor_run",
}


def load(name: str) -> ModuleType:
    """The runner module of scenario ``name``; raises KeyError listing valid names."""
    if name not in SCENARIOS:
        raise KeyError(f"unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}")
    return importlib.import_module(SCENARIOS[name])
