"""``secmpc bench NAME [options]``: a suite's options, the shared ones, the run, the JSON.

Every suite gets the same shared options, declared here once:

- ``--json OUT``: the result document, with an ``environment`` block
  (:func:`~secmpc_casadi.benchmarks.report.environment`);
- ``--out DIR``: where figures go (default ``out/bench``);
- ``--quick``: the CI-sized version (the suite's ``QUICK`` says what it runs);
- ``--workers N`` and ``--executor {local,ray}`` for suites with independent trials
  (``PARALLEL = True``); the default is all cores, or the suite's ``DEFAULT_WORKERS``
  (1, pinned to one core, for suites that measure compute time).

A suite module may set ``QUICK`` (help text), ``FIGURES`` (the file names it writes
into ``--out``; it then declares ``--out`` itself with
:func:`~secmpc_casadi.benchmarks.report.add_out_argument`), ``PARALLEL``,
``DEFAULT_WORKERS`` and ``MEASURES_TIME`` (its result then carries ``calibration_ms``,
copied into the environment; the runner measures it when the suite did not). A suite
need not declare the shared options; where it does, the shared declaration replaces
its own.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence
from types import ModuleType
from typing import Any

import numpy as np

from secmpc_casadi import benchmarks, json_output
from secmpc_casadi.arguments import OneLineParser
from secmpc_casadi.benchmarks import report, timing_speed
from secmpc_casadi.benchmarks.trials import Executor, default_workers


def add_shared_arguments(parser: argparse.ArgumentParser, module: ModuleType) -> None:
    """The options every suite has (see the module docstring)."""
    quick = getattr(module, "QUICK", "a CI-sized run")
    parser.add_argument("--json", metavar="OUT", help="write the results as JSON to OUT")
    parser.add_argument("--quick", action="store_true", help=f"CI size: {quick}")
    if not getattr(module, "FIGURES", ()):  # suites with figures declare --out themselves
        report.add_out_argument(parser, ())
    if getattr(module, "PARALLEL", False):
        fixed = getattr(module, "DEFAULT_WORKERS", None)
        default = fixed if fixed is not None else default_workers()
        why = (
            f"default {fixed}, pinned to one core: this suite measures compute time, which "
            "trials sharing cores distort"
            if fixed is not None
            else f"default {default}, all cores"
        )
        parser.add_argument(
            "--workers", type=int, default=default, metavar="N", help=f"trials at once ({why})"
        )
        parser.add_argument(
            "--executor",
            choices=[item.value for item in Executor],
            default=Executor.LOCAL.value,
            help="local worker processes (default), or tasks on a Ray cluster: the one "
            "RAY_ADDRESS names, a running one, else a local instance (needs the ray extra)",
        )


def parser(name: str) -> argparse.ArgumentParser:
    """The argument parser of suite ``name``: its own options and the shared ones."""
    module = benchmarks.load(name)
    result = OneLineParser(
        prog=f"secmpc bench {name}",
        description=module.__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        # a suite that declares a shared option itself (--quick, --json) gets the shared
        # one instead of a conflict error
        conflict_handler="resolve",
    )
    module.add_arguments(result)
    add_shared_arguments(result, module)
    return result


def run(name: str, argv: Sequence[str] = ()) -> dict[str, Any]:
    """Run suite ``name`` with command-line options ``argv``; returns its document with
    the ``environment`` block, written to ``--json`` when given."""
    module = benchmarks.load(name)
    options = parser(name).parse_args(list(argv))
    saved_affinity = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    try:
        result = module.run(options)
    finally:  # a suite that pinned this process must not pin the next one
        if saved_affinity is not None:
            os.sched_setaffinity(0, saved_affinity)
    calibration = result.get("calibration_ms")
    if calibration is None and getattr(module, "MEASURES_TIME", False):
        calibration = timing_speed.measure_calibration(options.quick)
    result["environment"] = report.environment(calibration)
    if options.json:
        write_json(result, options.json)
        report.status(f"wrote {options.json}")
    return result


def write_json(data: dict, path: str | os.PathLike[str] | None) -> None:
    """``data`` as indented, standard JSON to ``path`` (stdout for ``None`` or ``-``):
    non-finite numbers are written as null."""
    json_output.write_json(data, path)


def json_default(value: Any) -> Any:
    """numpy arrays and scalars as JSON."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON serializable: {type(value).__name__}")
