"""Simulated worlds and runs of the scenarios, one run module each, registered in
:data:`SCENARIOS`.

A run module exposes ``add_arguments(parser)`` and ``run(args) -> dict``; the
``secmpc run SCENARIO`` command and the benchmarks read this one registry. Task
definitions (constraints, waypoint layouts) live in ``secmpc_casadi.problems``. A world
is anything that satisfies :class:`World` (see :mod:`.world`).

The pieces of a loop of one's own are here too (``docs/loop.md``): :func:`run_loop`,
:class:`Clock`, :class:`RunOutcome` and :class:`PerfectTrackingWorld`, the world of any
task.
"""

from __future__ import annotations

import importlib
import os
from types import ModuleType

# Offscreen rendering on machines without a display: EGL, chosen before mujoco loads.
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

from secmpc_casadi.sims.harness import Clock, RunOutcome, run_loop  # noqa: E402
from secmpc_casadi.sims.perfect_tracking import PerfectTrackingWorld  # noqa: E402
from secmpc_casadi.sims.world import Command, Measurement, SensesContacts, World  # noqa: E402

__all__ = [
    "SCENARIOS",
    "Clock",
    "Command",
    "Measurement",
    "PerfectTrackingWorld",
    "RunOutcome",
    "SensesContacts",
    "World",
    "load",
    "run_loop",
]

#: scenario name -> module that runs it.
SCENARIOS: dict[str, str] = {
    "hunting": "secmpc_casadi.sims.hunting_run",
    "pushing": "secmpc_casadi.sims.pushing_run",
    "pick_place": "secmpc_casadi.sims.pick_place_run",
    "quadrotor_gates": "secmpc_casadi.sims.quadrotor_run",
}


def load(name: str) -> ModuleType:
    """The runner module of scenario ``name``; raises KeyError listing valid names."""
    if name not in SCENARIOS:
        raise KeyError(f"unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}")
    return importlib.import_module(SCENARIOS[name])
