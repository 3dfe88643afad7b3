"""Compile time of a scenario's solvers: cold and cached, and the optimization levels.

- **cold**: ``scenario.controller(False)`` and ``prepare()`` in a fresh process with an
  empty cache (a temporary directory): wall time, and the CPU time of the compilers
  (the process's children);
- **cached**: the same in another fresh process, the cache now filled;
- **levels** (``--levels O1 O2``): every generated solver compiled alone at each level
  (wall, compiler CPU, library size), and, with ``--replay S``, the warm solve time of
  each level on the solver calls of an S-second MuJoCo run (ideal clock), replayed
  against the libraries in alternating order without time budgets: per call the
  minimum over ``--rounds`` rounds, summed, and the ratio to the first level
  (``--only TEXT`` keeps the solvers whose name has TEXT; ``--no-cold`` skips the cold
  and cached builds and starts from the user's cache).

Run on an idle machine for numbers to quote: the compile times scale with the load.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import math
import multiprocessing
import os
import resource
import tempfile
import time
from pathlib import Path

import numpy as np

import secmpc_casadi.codegen as codegen
from secmpc_casadi.nlp import NlpSolver, build_all, deferred_builds
from secmpc_casadi.options import OptimizationLevel
from secmpc_casadi.sims import pick_place_run, pushing_run, quadrotor_run
from secmpc_casadi.sims.harness import Clock
from secmpc_casadi.sims.scenario import run_scenario

DESCRIPTION = "compile time of a scenario's solvers: cold, cached, -O1 against -O2"

SCENARIOS = {
    scenario.name: scenario
    for scenario in (pushing_run.SCENARIO, pick_place_run.SCENARIO, quadrotor_run.SCENARIO)
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the benchmark."""
    parser.add_argument("--scenario", choices=list(SCENARIOS), default="pushing")
    parser.add_argument(
        "--levels",
        nargs="*",
        default=[],
        choices=[level.name for level in OptimizationLevel],
        help="compile every solver alone at these levels, e.g. O1 O2 (default: none)",
    )
    parser.add_argument(
        "--replay",
        type=float,
        default=0.0,
        metavar="S",
        help="with --levels: replay the solver calls of an S-second run at each level",
    )
    parser.add_argument("--rounds", type=int, default=15, help="replay rounds (default 15)")
    parser.add_argument(
        "--only", default="", metavar="TEXT", help="with --levels: the solvers whose name has TEXT"
    )
    parser.add_argument(
        "--no-cold",
        action="store_true",
        help="skip the cold and cached builds (--levels then starts from your cache)",
    )


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _prepare_in_this_process(scenario_name: str, folder: str) -> dict:
    os.environ["SECMPC_CACHE_DIR"] = folder
    logging.basicConfig(format="secmpc: %(message)s")  # the progress lines, on stderr
    logging.getLogger("secmpc_casadi").setLevel(logging.INFO)
    start, cpu = time.perf_counter(), _children_cpu_s()
    mpc = SCENARIOS[scenario_name].controller(False)
    mpc.prepare()
    mpc.close()
    return {"wall_s": time.perf_counter() - start, "compiler_cpu_s": _children_cpu_s() - cpu}


def _prepare_in_a_fresh_process(scenario_name: str, folder: str) -> dict:
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        return pool.apply(_prepare_in_this_process, (scenario_name, folder))


def _solvers(scenario_name: str) -> tuple:
    """The scenario's controller (prepared) and its generated solvers."""
    with deferred_builds() as solvers:  # collects them all and builds nothing
        mpc = SCENARIOS[scenario_name].controller(False)
        mpc.prepare()
    build_all(solvers)
    return mpc, solvers


def _compile_alone(solver: NlpSolver, level: OptimizationLevel) -> dict:
    """Compile an unbuilt solver's source at ``level`` (into the current cache)."""
    item = solver.library_source
    source = item.source
    start, cpu = time.perf_counter(), _children_cpu_s()
    library = codegen.compile_source(source, solver.name, level, item.link_flags)
    return {
        "wall_s": time.perf_counter() - start,
        "compiler_cpu_s": _children_cpu_s() - cpu,
        "library_bytes": library.stat().st_size,
        "source_bytes": len(source),
    }


def _record(scenario_name: str, mpc, solvers: list[NlpSolver], seconds: float) -> dict:
    """The calls of each generated solver during one run (instance-level wrappers)."""
    calls: dict[str, list] = {solver.name: [] for solver in solvers}
    for solver in solvers:
        original = solver.solve

        def recording(*args, _original=original, _calls=calls[solver.name], **kwargs):
            _calls.append(([None if a is None else np.array(a) for a in args], kwargs))
            return _original(*args, **kwargs)

        solver.solve = recording
    run_scenario(SCENARIOS[scenario_name], 0, None, seconds, False, mpc, clock=Clock(False))
    for solver in solvers:
        del solver.solve
    return calls


def _replay(variants: dict, calls: list, rounds: int) -> dict:
    """Per level: the per-call minimum over ``rounds`` of the solve time, summed [ms]."""
    best = {level: np.full(len(calls), np.inf) for level in variants}
    for round_index in range(rounds):
        order = list(variants) if round_index % 2 == 0 else list(reversed(variants))
        for level in order:
            for index, (args, kwargs) in enumerate(calls):
                result = variants[level].solve(*args, **{**kwargs, "time_budget_s": math.inf})
                best[level][index] = min(best[level][index], result.solve_ms)
    return {level.value: float(best[level].sum()) for level in variants}


def run(args: argparse.Namespace) -> dict:
    """Measure, print markdown tables, return the JSON document."""
    saved = os.environ.get("SECMPC_CACHE_DIR")
    try:
        with tempfile.TemporaryDirectory(prefix="secmpc-bench-compile-") as folder:
            return _run(args, Path(folder), saved)
    finally:
        if saved is None:
            os.environ.pop("SECMPC_CACHE_DIR", None)
        else:
            os.environ["SECMPC_CACHE_DIR"] = saved


def _run(args: argparse.Namespace, folder: Path, user_cache: str | None) -> dict:
    result: dict = {"scenario": args.scenario, "cpus": os.cpu_count()}
    result["load_average_before"] = os.getloadavg()[0]
    if not args.no_cold:
        cold = _prepare_in_a_fresh_process(args.scenario, str(folder / "cold"))
        cached = _prepare_in_a_fresh_process(args.scenario, str(folder / "cold"))
        result.update(cold=cold, cached=cached, load_average_after=os.getloadavg()[0])
        print(f"| {args.scenario} | wall [s] | compiler CPU [s] |\n|---|---|---|")
        for name, entry in (("cold", cold), ("cached", cached)):
            print(f"| {name} | {entry['wall_s']:.1f} | {entry['compiler_cpu_s']:.1f} |")
        user_cache = str(folder / "cold")
    if not args.levels:
        return result
    if user_cache is None:
        os.environ.pop("SECMPC_CACHE_DIR", None)
    else:
        os.environ["SECMPC_CACHE_DIR"] = user_cache
    mpc, solvers = _solvers(args.scenario)
    solvers = [solver for solver in solvers if args.only in solver.name]
    levels = [OptimizationLevel[name] for name in args.levels]
    compiled: dict[str, dict] = {solver.name: {} for solver in solvers}
    with deferred_builds() as sources:  # the sources again, unbuilt
        for solver in solvers:
            solver.with_options(solver.options)
    os.environ["SECMPC_CACHE_DIR"] = str(folder / "levels")  # empty at first
    for source in sources:
        for level in levels:
            compiled[source.name][level.value] = _compile_alone(source, level)
    result["levels"] = compiled
    if args.replay > 0:
        calls = _record(args.scenario, mpc, solvers, args.replay)
        for solver in solvers:
            variants = {
                level: solver.with_options(dataclasses.replace(solver.options, optimization=level))
                for level in levels
            }
            compiled[solver.name]["calls"] = len(calls[solver.name])
            compiled[solver.name]["replay_ms"] = _replay(variants, calls[solver.name], args.rounds)
    mpc.close()
    _print_levels(compiled, levels)
    return result


def _print_levels(compiled: dict, levels: list[OptimizationLevel]) -> None:
    first_level = levels[0].value
    header = " | ".join(f"compile {level.value} [s CPU]" for level in levels)
    print(f"\n| solver | C source | {header} | warm solve vs {first_level} |")
    print("|---|---|" + "---|" * (len(levels) + 1))
    for name, entry in compiled.items():
        times = " | ".join(f"{entry[level.value]['compiler_cpu_s']:.1f}" for level in levels)
        replay = entry.get("replay_ms")
        ratios = "–"
        if replay and replay[first_level] > 0:
            ratios = " / ".join(
                f"{replay[level.value] / replay[first_level]:.2f}" for level in levels
            )
        source_mb = entry[first_level]["source_bytes"] / 1e6
        print(f"| {name} | {source_mb:.2f} MB | {times} | {ratios} |")
