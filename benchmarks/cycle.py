"""Cycle compute on the honest clock: every scenario × intervention set × seed.

Runs ``pushing``, ``pick_place`` and ``quadrotor_gates`` (MuJoCo physics, or
``--kinematic``) under each intervention set for seeds S..S+N−1 (``--first-seed S``,
default 0; ``--seeds N``), on the honest clock (the world moves while the controller
computes; a cycle over the 30 ms period is late and skipped boundaries are deadline
misses), pinned to one core. One controller per
scenario is built and compiled before its first run, so cycle times exclude
compilation.

Reports per scenario and intervention set: the whole-cycle compute (median, p99, max),
the same for the cycles' thread CPU times (``cpu_ms``), the slowest cycles with their
seed, CPU time and each sub-problem's solve time in them (``slowest_cycles``: a slow
cycle with a short CPU time waited for the processor, the machine's tail rather than
the controller's; one with short solves spent its time outside them), the time the
hypervisor took from the runs' cores (``steal_ms``, 10 ms resolution: on a virtual
machine it counts as CPU time of the thread it interrupted), with ``--stall-probe`` the
stalls of the runs' cores that no guest process could use (``stall_ms`` per cell and per
slowest cycle, ``stall_probe`` per core: see :mod:`~secmpc_casadi.sims.stall_probe`),
late cycles, deadline misses, the success rate, and per sub-problem the solve time
(median, p99, max) and the median iterations. Every report states the machine's speed,
measured in the same run: the median warm timing solve at K = 5, d = 7
(``calibration_ms``; the targets assume 0.1 ms), before the runs and again after each
run on its core (``run_calibration_ms`` per cell: a shared host's speed drifts, seen here
from 0.09 to 0.17 ms within ten minutes). Targets, per scenario and set: cycle median ≤
2 ms and p99 ≤ 10 ms at a calibration of 0.1 ms, scaled by the median of the cell's own
calibrations on a slower machine (``target_scale``), max ≤ 30 ms and zero deadline
misses on any machine.

Every (scenario, intervention set, seed) is one trial. The suite measures compute time:
by default it runs on one worker, this process, pinned to one core; with ``--workers N``
each worker process is pinned to a core of its own, and with more workers than free
cores their times distort each other.
"""

from __future__ import annotations

import argparse
import math
from contextlib import nullcontext

import numpy as np

from secmpc_casadi.arguments import non_negative_int
from secmpc_casadi.benchmarks import report
from secmpc_casadi.benchmarks.timing_speed import calibration_ms
from secmpc_casadi.benchmarks.trials import pinned, run_trials
from secmpc_casadi.json_output import finite_or_none
from secmpc_casadi.sims import pick_place_run, pushing_run, quadrotor_run
from secmpc_casadi.sims.harness import Clock, distribution
from secmpc_casadi.sims.host import steal_s
from secmpc_casadi.sims.scenario import run_scenario
from secmpc_casadi.sims.stall_probe import StallProbe, overlap_s

DESCRIPTION = "cycle compute on the honest clock: scenarios × interventions × seeds"
QUICK = "1 seed, 6 s runs, a short calibration"
PARALLEL = True
DEFAULT_WORKERS = 1
MEASURES_TIME = True
SUBPROBLEMS = ("waypoints", "timing", "short_path")

SCENARIOS = {
    scenario.name: scenario
    for scenario in (pushing_run.SCENARIO, pick_place_run.SCENARIO, quadrotor_run.SCENARIO)
}
INTERVENTION_SETS = ("none", "default", "all")
#: targets at a calibration of CALIBRATION_REFERENCE_MS (median and p99 scale with it).
TARGET_MEDIAN_MS, TARGET_P99_MS, TARGET_MAX_MS = 2.0, 10.0, 30.0
CALIBRATION_REFERENCE_MS = 0.1
#: slowest cycles listed per scenario and intervention set (``slowest_cycles``)
SLOWEST_KEPT = 5


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the benchmark."""
    parser.add_argument("--scenarios", nargs="+", choices=list(SCENARIOS), default=list(SCENARIOS))
    parser.add_argument("--seeds", type=int, default=10, help="seeds S..S+N−1 (default 10)")
    parser.add_argument(
        "--first-seed",
        type=non_negative_int,
        default=0,
        help="S, the first seed (default 0): run seeds the tests and earlier runs did not",
    )
    parser.add_argument(
        "--interventions",
        default=";".join(INTERVENTION_SETS),
        help="';'-separated intervention sets (default %(default)s)",
    )
    parser.add_argument(
        "--duration", type=float, help="time limit per run [s] (default: the scenario's)"
    )
    parser.add_argument(
        "--kinematic", action="store_true", help="perfect tracking instead of MuJoCo"
    )
    parser.add_argument(
        "--compute-scale",
        type=float,
        default=1.0,
        help="factor on measured compute times: a computer that many times slower, whose "
        "clock the controller's time budgets and background jobs are measured on too",
    )
    parser.add_argument(
        "--core", type=int, default=None, help="the core to pin to (default: the last one)"
    )
    parser.add_argument("--no-pin", action="store_true", help="do not pin to one core")
    parser.add_argument(
        "--stall-probe",
        action=argparse.BooleanOptionalAction,
        default=False,
        help="probe the runs' cores for stalls no guest process could use, and say how "
        "much of each slow cycle they took (a native probe at real-time priority, "
        "woken every 1 ms; default off)",
    )


def _spread(values: list[float]) -> dict:
    """``{"median", "min", "max"}`` of ``values`` (``None`` entries when empty)."""
    if not values:
        return {"median": None, "min": None, "max": None}
    return {
        "median": float(np.median(values)),
        "min": float(min(values)),
        "max": float(max(values)),
    }


def _stall_of_the_max(entry: dict) -> str:
    slowest = entry["slowest_cycles"]
    if not slowest or slowest[0]["stall_ms"] is None:
        return "-"
    return f"{slowest[0]['stall_ms']:.1f}"


def _subproblem(times: list[float], iterations: list[int]) -> dict:
    stats = distribution(times)
    return {
        "median_ms": stats["median"],
        "p99_ms": stats["p99"],
        "max_ms": stats["max"],
        "iterations_median": float(np.median(iterations)) if iterations else None,
    }


#: this process's controllers, one per (scenario, kinematic), built and compiled once.
_CONTROLLERS: dict[tuple[str, bool], object] = {}


def _controller(name: str, kinematic: bool):
    if (name, kinematic) not in _CONTROLLERS:
        mpc = SCENARIOS[name].controller(kinematic)
        mpc.prepare()
        _CONTROLLERS[name, kinematic] = mpc
    return _CONTROLLERS[name, kinematic]


def trial(spec: tuple[str, str, int, float | None, bool, float]) -> dict:
    """One run ``(scenario, interventions, seed, duration, kinematic, compute_scale)`` on
    the honest clock: success, the cycle and sub-problem times and iterations, late
    cycles and deadline misses."""
    name, label, seed, duration, kinematic, compute_scale = spec
    scenario = SCENARIOS[name]
    clock = Clock(realtime=True, compute_scale=compute_scale)
    stolen = steal_s()
    outcome, _, world = run_scenario(
        scenario,
        seed,
        scenario.parse_interventions(label),
        duration,
        kinematic,
        _controller(name, kinematic),
        clock=clock,
    )
    stolen = steal_s() - stolen
    return {
        "calibration_ms": calibration_ms(replays=1),  # the machine's speed just now
        "steal_ms": finite_or_none(1e3 * stolen),
        "success": bool(scenario.summarize(outcome, world)["success"]),
        "cycle_ms": list(outcome.cycle_ms),
        "cpu_ms": list(outcome.cpu_ms),
        "late_cycles": outcome.late_cycles,
        "deadline_misses": outcome.deadline_misses,
        "times": {key: list(outcome.subproblem_ms[key]) for key in SUBPROBLEMS},
        "cycle_times": {key: list(outcome.cycle_subproblem_ms[key]) for key in SUBPROBLEMS},
        "cycle_steal_ms": list(outcome.cycle_steal_ms),
        "cycle_span_s": list(outcome.cycle_span_s),
        "core": _core(),
        "iterations": {key: list(outcome.subproblem_iterations[key]) for key in SUBPROBLEMS},
    }


def _core() -> int | None:
    """The one core this process runs on (``None``: it may move between cores)."""
    cores = report.usable_cores()
    return cores[0] if len(cores) == 1 else None


def _add_stalls(outcomes: list[dict], probe: StallProbe | None) -> None:
    """Each run's ``cycle_stall_ms``: the time of each cycle inside a stall its core's
    probe saw [ms] (NaN without a probe or a core of its own)."""
    for outcome in outcomes:
        core = outcome.get("core")
        seen = None if probe is None else probe.cores.get(core)
        spans = outcome.get("cycle_span_s", [])
        if seen is None or len(spans) != len(outcome["cycle_ms"]):
            outcome["cycle_stall_ms"] = [math.nan] * len(outcome["cycle_ms"])
        else:
            outcome["cycle_stall_ms"] = list(1e3 * overlap_s(seen.stalls, spans))


def _slowest(outcomes: list[dict], first_seed: int = 0, count: int = SLOWEST_KEPT) -> list[dict]:
    """The ``count`` cycles of the longest wall time over the runs ``outcomes`` (seeds
    ``first_seed``, ``first_seed`` + 1, ...): seed, index in its run, wall and thread
    CPU time [ms], and the wall time of each sub-problem's solve in that cycle
    (``subproblem_ms``, ``None`` where it did not run), and the time the hypervisor took
    during it (``steal_ms``, 10 ms resolution) and the part of it in a stall of its core
    (``stall_ms``, ``None`` without ``--stall-probe``). A slow cycle whose CPU time is short
    waited for the processor (the machine's tail, not the controller's compute); one
    whose solves are short spent its time outside them; one with stolen time lost it
    to the host, which this virtual machine counts as CPU time."""
    cycles = [
        (wall, run, index, cpu)
        for run, outcome in enumerate(outcomes)
        for index, (wall, cpu) in enumerate(
            zip(outcome["cycle_ms"], outcome["cpu_ms"], strict=True)
        )
    ]
    cycles.sort(key=lambda cycle: -cycle[0])
    return [
        {
            "seed": first_seed + run,
            "cycle": index,
            "cycle_ms": wall,
            "cpu_ms": cpu,
            "subproblem_ms": _solves(outcomes[run]["cycle_times"], index),
            "steal_ms": finite_or_none(outcomes[run]["cycle_steal_ms"][index]),
            "stall_ms": finite_or_none(outcomes[run]["cycle_stall_ms"][index]),
        }
        for wall, run, index, cpu in cycles[:count]
    ]


def _solves(cycle_times: dict[str, list[float]], index: int) -> dict[str, float | None]:
    """Each sub-problem's solve time in cycle ``index`` [ms] (``None``: it did not run)."""
    return finite_or_none({key: cycle_times[key][index] for key in SUBPROBLEMS})


def run(args: argparse.Namespace) -> dict:
    """Run the grid, print a markdown table, return the JSON document."""
    one_pinned = args.workers == 1 and args.executor == "local" and not args.no_pin
    with pinned(args.core) if one_pinned else nullcontext() as core:
        return _run(args, core)


def _run(args: argparse.Namespace, core: int | None) -> dict:
    seeds, first = (1 if args.quick else args.seeds), args.first_seed
    duration = args.duration if args.duration is not None else (6.0 if args.quick else None)
    labels = args.interventions.split(";")
    for name in args.scenarios:  # build and compile before the workers load the solvers
        report.status(f"building the {name} controller (compiled once, then cached)")
        _controller(name, args.kinematic)
    calibration = calibration_ms(replays=1 if args.quick else 3)
    where = f"core {core}" if core is not None else f"{args.workers} worker(s), {args.executor}"
    if args.workers > 1 or args.executor != "local":
        where += " (each local worker pinned to a core of its own)" if not args.no_pin else ""
    print(
        f"calibration: warm timing solve K=5 d=7 median {calibration:.3f} ms before the runs "
        f"(each cell's column: the median after each of its runs); {where}"
    )
    specs = [
        (name, label, seed, duration, args.kinematic, args.compute_scale)
        for name in args.scenarios
        for label in labels
        for seed in range(first, first + seeds)
    ]
    probed = report.usable_cores() if core is None else [core]
    probe = StallProbe(probed) if args.stall_probe else None
    with probe if probe is not None else nullcontext():
        outcomes = run_trials(
            trial,
            specs,
            workers=args.workers,
            executor=args.executor,
            pin=not args.no_pin,
            description="cycle",
        )
    _add_stalls(outcomes, probe)
    if probe is not None and not all(seen.realtime_priority for seen in probe.cores.values()):
        report.status(
            "the stall probe ran without real-time priority (this user may not set "
            "SCHED_FIFO): its stalls include time the controller itself held the core"
        )
    results: dict[str, dict] = {}
    rows = []
    for index, (name, label) in enumerate((n, lab) for n in args.scenarios for lab in labels):
        mine = outcomes[index * seeds : (index + 1) * seeds]
        cycles = [value for outcome in mine for value in outcome["cycle_ms"]]
        cpu = [value for outcome in mine for value in outcome["cpu_ms"]]
        late = sum(outcome["late_cycles"] for outcome in mine)
        misses = sum(outcome["deadline_misses"] for outcome in mine)
        successes = sum(outcome["success"] for outcome in mine)
        times = {key: [v for o in mine for v in o["times"][key]] for key in SUBPROBLEMS}
        iterations = {key: [v for o in mine for v in o["iterations"][key]] for key in SUBPROBLEMS}
        cycle = distribution(cycles)
        measured = [o["calibration_ms"] for o in mine if o.get("calibration_ms") is not None]
        speed = float(np.median(measured)) if measured else calibration
        scale = max(speed / CALIBRATION_REFERENCE_MS, 1.0)
        stolen = [outcome["steal_ms"] for outcome in mine]
        stalled = [value for outcome in mine for value in outcome["cycle_stall_ms"]]
        entry = {
            "cycle_ms": cycle,
            "cpu_ms": distribution(cpu),
            "slowest_cycles": _slowest(mine, first),
            "deadline_misses": misses,
            "late_cycles": late,
            "steal_ms": None if None in stolen else sum(stolen),
            "stall_ms": finite_or_none(float(np.sum(stalled))),
            "success": successes / seeds,
            "successes": successes,
            "failed_seeds": [
                first + run for run, outcome in enumerate(mine) if not outcome["success"]
            ],
            "runs": seeds,
            "cycles": len(cycles),
            "calibration_ms": calibration,
            "run_calibration_ms": _spread(measured),
            "target_scale": scale,
            "targets_met": {
                "median": cycle["median"] <= TARGET_MEDIAN_MS * scale,
                "p99": cycle["p99"] <= TARGET_P99_MS * scale,
                "max": cycle["max"] <= TARGET_MAX_MS,
                "deadline_misses": misses == 0,
            },
            "subproblems": {key: _subproblem(times[key], iterations[key]) for key in times},
        }
        results.setdefault(name, {})[label] = entry
        sub = entry["subproblems"]
        rows.append(
            [
                name,
                label,
                f"{successes}/{seeds}",
                f"{cycle['median']:.2f} / {cycle['p99']:.2f} / {cycle['max']:.1f}",
                f"{entry['slowest_cycles'][0]['cpu_ms']:.1f}" if entry["slowest_cycles"] else "-",
                "-" if entry["steal_ms"] is None else f"{entry['steal_ms']:.0f}",
                _stall_of_the_max(entry),
                f"{speed:.3f}",
                late,
                misses,
                *(
                    f"{sub[key]['p99_ms']:.2f}" if sub[key]["p99_ms"] is not None else "-"
                    for key in SUBPROBLEMS
                ),
            ]
        )
    table = report.markdown_table(
        [
            "scenario",
            "interventions",
            "success",
            "cycle median / p99 / max [ms]",
            "CPU of the max [ms]",
            "stolen [ms]",
            "stall in the max [ms]",
            "calibration [ms]",
            "late",
            "misses",
            "waypoints p99",
            "timing p99",
            "short path p99",
        ],
        rows,
    )
    print(table)
    if args.compute_scale != 1.0:
        print(
            f"compute scale {args.compute_scale:g}: the times are this machine's (the emulated "
            "computer's are that many times them); late cycles and misses are the emulated "
            "computer's"
        )
    return {
        "calibration_ms": calibration,
        "core": core,
        "workers": args.workers,
        "executor": str(args.executor),
        "seeds": seeds,
        "first_seed": first,
        "kinematic": args.kinematic,
        "compute_scale": args.compute_scale,
        "targets": {
            "median_ms": TARGET_MEDIAN_MS,
            "p99_ms": TARGET_P99_MS,
            "max_ms": TARGET_MAX_MS,
            "at_calibration_ms": CALIBRATION_REFERENCE_MS,
        },
        "stall_probe": None
        if probe is None
        else [probe.cores[core].summary() for core in sorted(probe.cores)],
        "scenarios": results,
        "markdown": table,
    }
