"""Benchmarks and studies, run with ``secmpc bench NAME``.

Each module in :data:`BENCHMARKS` exposes ``DESCRIPTION`` (one line),
``add_arguments(parser)`` to declare its options, and ``run(args) -> dict`` that prints
a markdown table on stdout, writes its figures into ``--out``, and returns a
JSON-serializable result (written to ``--json`` by
:mod:`~secmpc_casadi.benchmarks.runner`, which adds the options every suite shares and
the ``environment`` block). A result may carry ``"markdown"``, the tables it printed,
which ``secmpc bench all`` puts on the results page.

Suites that are written elsewhere (``faults``) are registered here as soon as
their module exists, and ``secmpc bench all`` runs them then.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from types import ModuleType

_PACKAGE = "secmpc_casadi.benchmarks"

#: benchmark name -> module name, imported on demand (some import matplotlib).
BENCHMARKS: dict[str, str] = {
    "timing-2d": f"{_PACKAGE}.timing_2d",
    "regulator": f"{_PACKAGE}.regulator",
    "hunting": f"{_PACKAGE}.hunting",
    "hunting-protocols": f"{_PACKAGE}.hunting_protocols",
    "timing": f"{_PACKAGE}.timing_speed",
    "scenarios": f"{_PACKAGE}.scenarios",
    "cycle": f"{_PACKAGE}.cycle",
    "scaling": f"{_PACKAGE}.scaling",
    "compile": f"{_PACKAGE}.compile",
    "peers": f"{_PACKAGE}.peers",
    "tasks": f"{_PACKAGE}.tasks",
    "long-run": f"{_PACKAGE}.long_run",
    "stills": f"{_PACKAGE}.stills",
}

#: suites whose modules may not exist yet: name -> module file in this folder.
OPTIONAL_BENCHMARKS: dict[str, str] = {"faults": "faults"}
for _name, _module in OPTIONAL_BENCHMARKS.items():
    if Path(__file__).with_name(f"{_module}.py").is_file():
        BENCHMARKS[_name] = f"{_PACKAGE}.{_module}"

#: every suite above, run by ``secmpc bench all``.
SUITES: tuple[str, ...] = tuple(BENCHMARKS)
BENCHMARKS["all"] = f"{_PACKAGE}.all_suites"


def load(name: str) -> ModuleType:
    """The module of benchmark ``name``; raises KeyError listing valid names."""
    if name not in BENCHMARKS:
        raise KeyError(f"unknown benchmark {name!r}; choose one of {', '.join(BENCHMARKS)}")
    return importlib.import_module(BENCHMARKS[name])
