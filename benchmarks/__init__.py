"""Benchmarks and studies, run with ``secmpc bench NAME``.

Each module in :data:`BENCHMARKS` exposes ``DESCRIPTION`` (one line),
``add_arguments(parser)`` to declare its options, and ``run(args) -> dict`` that prints
a summary, writes its figures, and returns a JSON-serializable result (written to
``--json`` by the CLI).
"""

from __future__ import annotations

import importlib
from types import ModuleType

#: benchmark name -> module name, imported on demand (some import matplotlib).
BENCHMARKS: dict[str, str] = {
    "timing-2d": "secmpc_casadi.benchmarks.timing_2d",
    "regulator": "secmpc_casadi.benchmarks.regulator",
    "hunting": "secmpc_casadi.benchmarks.hunting",
    "timing": "secmpc_casadi.benchmarks.timing_speed",
    "scenarios": "secmpc_casadi.benchmarks.scenarios",
    "cycle": "secmpc_casadi.benchmarks.cycle",
    "peers": "secmpc_casadi.benchmarks.peers",
}


def load(name: str) -> ModuleType:
    """The module of benchmark ``name``; raises KeyError listing valid names."""
    if name not in BENCHMARKS:
        raise KeyError(f"unknown benchmark {name!r}; choose one of {', '.join(BENCHMARKS)}")
    return importlib.import_module(BENCHMARKS[name])
