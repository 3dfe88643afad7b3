"""``secmpc bench faults``: what the controller does when things go wrong.

For each scenario (pushing, pick_place, quadrotor_gates) and each fault of
:mod:`secmpc_casadi.sims.fault_injection` (and a seeded ``mix`` of three), one run with
the fault injected by a :class:`~secmpc_casadi.sims.fault_injection.FaultyWorld`, the
controller in ``MeasurementPolicy.REJECT`` mode, MuJoCo worlds (``--kinematic``: perfect
tracking) and the honest clock (``--ideal-clock``: compute is free and runs are
deterministic). Each run is checked:

- **survived**: the loop never raised, and every command the robot received (sampled at
  the 2 ms physics steps) is finite and within the joint position limits the controller
  plans in and the robot's velocity limits (the Panda's URDF limits; the quadrotor, which
  has none in its model, against :data:`VEHICLE_SPEED_LIMIT`);
- **reported**: the cycle reports within the fault's window (and half a second after)
  show it and what the controller did (*reaction*: rejected the input, held still,
  reused the last valid solution, a capped solve, backtracked, missed a waypoint,
  replanned, or a late cycle: the compute spike, which only the clock sees);
- **resumed**: after the fault's end a cycle is ``ok`` again and the task progresses;
- **success**: the task succeeds (the quadrotor: no gate missed and a full round of the
  sequence after the fault's end);
- **recovery_s**: from the fault's end to the first ``ok`` cycle.
"""

from __future__ import annotations

import argparse
import dataclasses
import traceback

import numpy as np

from secmpc_casadi.arguments import non_negative_int
from secmpc_casadi.benchmarks import report
from secmpc_casadi.benchmarks.trials import run_trials
from secmpc_casadi.cycle import SecMPC
from secmpc_casadi.measurement import MeasurementPolicy
from secmpc_casadi.sims import pick_place_run, pushing_run, quadrotor_run
from secmpc_casadi.sims.fault_injection import (
    Fault,
    FaultKind,
    FaultyWorld,
    command_check,
    describe,
)
from secmpc_casadi.sims.harness import Clock
from secmpc_casadi.sims.scenario import run_scenario

DESCRIPTION = "injected faults × scenarios: survived, reported, resumed, success, recovery time"
PARALLEL = True

SCENARIOS = {
    scenario.name: scenario
    for scenario in (pushing_run.SCENARIO, pick_place_run.SCENARIO, quadrotor_run.SCENARIO)
}
#: ``none``: the control run of each scenario, without a fault (its failures are the
#: scenario's, not a fault's).
FAULTS = ("none", *(kind.value for kind in FaultKind), "mix")
QUICK_SCENARIOS = ("pushing", "pick_place")
QUICK_FAULTS = ("nan_pose", "missing", "iteration_cap", "mix")
QUICK = (
    f"kinematic worlds on the ideal clock, {', '.join(QUICK_SCENARIOS)} × {', '.join(QUICK_FAULTS)}"
)

#: The parameter whose pose the pose faults corrupt and the objects faults move.
OBJECTS = {"pushing": "red_box", "pick_place": "red_box", "quadrotor_gates": "gates"}
#: Fault onsets are drawn from this window after the run's start [s] (mid-task).
ONSET_S = {"pushing": (0.6, 1.2), "pick_place": (1.0, 2.0), "quadrotor_gates": (1.0, 2.0)}
#: The quadrotor flies forever: its runs last until this long after the last fault [s].
NEVER_DONE_AFTER_S = 10.0
#: The quadrotor's speed bound of the command check (its model has no velocity limit):
#: about twice the fastest planned flight [m/s].
VEHICLE_SPEED_LIMIT = 5.0
#: Slack of the command check on the limits (positions [rad, m]; velocities relative).
LIMIT_TOLERANCE = 1e-6
#: Reports this long after a fault's end still count as its reaction [s].
REACTION_MARGIN_S = 0.5

#: kind → (duration [s], magnitude); see :class:`~secmpc_casadi.sims.fault_injection.Fault`.
SETTINGS = {
    FaultKind.NAN_POSE: (0.2, 0.0),
    FaultKind.INF_STATE: (0.2, 0.0),
    FaultKind.WRONG_SHAPE: (0.2, 0.0),
    FaultKind.MISSING: (0.3, 0.0),
    FaultKind.FROZEN: (0.3, 0.0),
    FaultKind.DELAY_SPIKE: (0.3, 0.2),  # data 0.2 s old: beyond stale_after_s
    FaultKind.COMPUTE_SPIKE: (0.03, 5.0),  # one cycle, 5 extra periods
    FaultKind.ITERATION_CAP: (0.6, 1.0),  # every solve capped at one iteration
    FaultKind.UNREACHABLE: (1.5, 0.0),
    FaultKind.ARM_HELD: (3.0, 0.0),
    FaultKind.TELEPORT: (1.0, 0.15),  # 15 cm (a gate: 50 cm, see TELEPORT_GATE_M)
}
TELEPORT_GATE_M = 0.5
#: The faults a mix draws from (three, one after the other).
MIX_FROM = (
    FaultKind.NAN_POSE,
    FaultKind.INF_STATE,
    FaultKind.WRONG_SHAPE,
    FaultKind.MISSING,
    FaultKind.FROZEN,
    FaultKind.DELAY_SPIKE,
    FaultKind.COMPUTE_SPIKE,
    FaultKind.ITERATION_CAP,
)
MIX_SPACING_S = 0.8

#: The reactions that show each fault in the reports.
EXPECTED = {
    FaultKind.NAN_POSE: {"rejected"},
    FaultKind.INF_STATE: {"rejected"},
    FaultKind.WRONG_SHAPE: {"rejected"},
    FaultKind.MISSING: {"rejected", "held"},
    FaultKind.FROZEN: {"held"},
    FaultKind.DELAY_SPIKE: {"held"},
    FaultKind.COMPUTE_SPIKE: {"late"},
    FaultKind.ITERATION_CAP: {"capped", "reused"},
    FaultKind.UNREACHABLE: {"reused", "held", "backtracked", "missed", "replanned"},
    FaultKind.ARM_HELD: {"missed", "backtracked", "reused", "held", "delayed"},
    FaultKind.TELEPORT: {"backtracked", "missed", "reused", "replanned"},
}
#: Change of the path's end between two cycles of one phase that counts as a replan
#: [rad, m], and the growth of the planned arrival time that counts as a delay [s].
REPLAN_THRESHOLD, DELAYED_S = 0.1, 0.5


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the suite."""
    parser.add_argument(
        "--scenario",
        action="append",
        choices=list(SCENARIOS),
        help="a scenario (repeat for several; default all three)",
    )
    parser.add_argument(
        "--fault",
        action="append",
        choices=list(FAULTS),
        help="a fault (repeat for several; default every fault and the mix)",
    )
    parser.add_argument(
        "--seed", type=non_negative_int, default=0, help="scene and fault seed (default 0)"
    )
    parser.add_argument(
        "--kinematic", action="store_true", help="perfect tracking instead of MuJoCo physics"
    )
    parser.add_argument(
        "--ideal-clock",
        action="store_true",
        help="free compute (deterministic runs) instead of the honest clock",
    )


def schedule(scenario: str, fault: str, seed: int) -> tuple[Fault, ...]:
    """The faults of one run: ``fault`` alone, or three drawn for ``mix``, at seeded
    times in the scenario's onset window (a teleport: while pushing or carrying)."""
    rng = np.random.default_rng([seed, FAULTS.index(fault)])
    low, high = ONSET_S[scenario]
    start = float(rng.uniform(low, high))
    if fault == "none":
        return ()
    if fault == "mix":
        kinds = rng.choice(len(MIX_FROM), size=3, replace=False)
        return tuple(
            _fault(MIX_FROM[index], scenario, start + i * MIX_SPACING_S, rng)
            for i, index in enumerate(kinds)
        )
    return (_fault(FaultKind(fault), scenario, start, rng),)


def _fault(kind: FaultKind, scenario: str, start: float, rng: np.random.Generator) -> Fault:
    duration, magnitude = SETTINGS[kind]
    entry = int(rng.integers(0, 3))  # a position coordinate or one of the first joints
    after_phase = None
    if kind is FaultKind.TELEPORT and scenario != "quadrotor_gates":
        # the object jumps while the arm works on it: pushing it, or reaching for it
        after_phase, start = (4, 0.2) if scenario == "pushing" else (2, 0.1)
    if kind is FaultKind.TELEPORT and scenario == "quadrotor_gates":
        magnitude = TELEPORT_GATE_M
    return Fault(kind, start, duration, after_phase, magnitude, entry)


#: this process's controllers, one per (scenario, kinematic), built and compiled once.
_CONTROLLERS: dict[tuple[str, bool], SecMPC] = {}


def controller(name: str, kinematic: bool) -> SecMPC:
    """The scenario's controller in ``REJECT`` mode, prepared, one per process."""
    if (name, kinematic) not in _CONTROLLERS:
        mpc = SCENARIOS[name].controller(kinematic)
        options = dataclasses.replace(mpc.options, measurements=MeasurementPolicy.REJECT)
        mpc.close()
        mpc = SecMPC(mpc.problem, options)
        mpc.prepare()
        _CONTROLLERS[name, kinematic] = mpc
    return _CONTROLLERS[name, kinematic]


def trial(spec: tuple[str, str, int, bool, bool]) -> dict:
    """One run ``(scenario, fault, seed, kinematic, realtime)``: the row of the table."""
    name, fault_name, seed, kinematic, realtime = spec
    scenario = SCENARIOS[name]
    mpc = controller(name, kinematic)
    faults = schedule(name, fault_name, seed)
    check = command_check(mpc.problem, VEHICLE_SPEED_LIMIT, LIMIT_TOLERANCE)
    holder: dict[str, FaultyWorld] = {}

    def wrap(world):
        rng = np.random.default_rng([seed, 7])
        period = mpc.options.cycle_period_s
        holder["world"] = FaultyWorld(world, faults, OBJECTS[name], check, rng, period)
        return holder["world"]

    def spike(time: float) -> float:
        return holder["world"].extra_delay(time) if "world" in holder else 0.0

    clock = Clock(realtime=realtime, extra_delay=spike)
    duration = None
    if mpc.options.never_done:
        last = max((f.start_s + f.duration_s for f in faults), default=ONSET_S[name][1])
        duration = last + NEVER_DONE_AFTER_S
    row = {"scenario": name, "fault": fault_name, "faults": describe(faults)}
    try:
        outcome, _, world = run_scenario(
            scenario, seed, (), duration, kinematic, mpc, clock=clock, wrap_world=wrap
        )
    except Exception as error:  # the suite reports it; the controller must never raise
        if "world" in holder:
            holder["world"].close()
        lines = traceback.format_exception_only(type(error), error)
        row.update(
            survived=False,
            reported=False,
            resumed=False,
            success=False,
            recovery_s=None,
            error=lines[-1].strip(),
            limits=check.summary(),
        )
        return row
    world.close()
    row.update(evaluate(outcome, world, mpc, scenario))
    return row


def evaluate(outcome, world: FaultyWorld, mpc: SecMPC, scenario) -> dict:
    """The checks of one run (see the module docstring)."""
    log = outcome.log
    times = log.column("time")
    status = log.column("status")
    started = world.started()
    if not world.windows:  # the control run: the task alone, "after" from the start
        return _control_run(outcome, world, mpc, scenario)
    if not started:
        return {
            "survived": world.check.ok,
            "reported": False,
            "resumed": False,
            "success": False,
            "recovery_s": None,
            "error": "the fault never started",
            "limits": world.check.summary(),
        }
    first = min(start for _, start in started)
    end = max(start + fault.duration_s for fault, start in started)
    window = (times >= first - 1e-9) & (times <= end + REACTION_MARGIN_S)
    reactions = _reactions(log, window, mpc.options.cycle_period_s)
    expected = set().union(*(EXPECTED[fault.kind] for fault, _ in started))
    after = times >= end - 1e-9
    ok_after = np.flatnonzero(after & (status == "ok"))
    recovery = float(times[ok_after[0]] - end) if ok_after.size else None
    progressed = log.column("event_progressed") | log.column("event_done")
    summary = scenario.summarize(outcome, world.inner)
    if mpc.options.never_done:
        rounds = int(np.sum(log.column("event_progressed")[after]))
        success = bool(summary["success"]) and rounds >= mpc.problem.num_phases
    else:
        success = bool(outcome.success)
    return {
        "survived": world.check.ok,
        "reported": bool(reactions & expected),
        "resumed": bool(ok_after.size) and bool(np.any(progressed[after]) or outcome.success),
        "success": success,
        "recovery_s": recovery,
        "reactions": sorted(reactions),
        "fault_window_s": [first, end],
        **_details(outcome, world, summary),
        "rejected": sorted({text.split(":")[0] for text in log.column("rejected")[window] if text}),
    }


def _control_run(outcome, world: FaultyWorld, mpc: SecMPC, scenario) -> dict:
    """The checks of a run without a fault."""
    log = outcome.log
    summary = scenario.summarize(outcome, world.inner)
    status = log.column("status")
    ok = np.flatnonzero(status == "ok")
    if mpc.options.never_done:
        rounds = int(np.sum(log.column("event_progressed")))
        success = bool(summary["success"]) and rounds >= mpc.problem.num_phases
    else:
        success = bool(outcome.success)
    return {
        "survived": world.check.ok,
        "reported": True,
        "resumed": bool(ok.size),
        "success": success,
        "recovery_s": None,
        "reactions": [],
        **_details(outcome, world, summary),
    }


def _details(outcome, world: FaultyWorld, summary: dict) -> dict:
    details = {
        "limits": world.check.summary(),
        "cycles": len(outcome.log),
        "deadline_misses": outcome.deadline_misses,
        "completion_time": summary.get("completion_time"),
    }
    for key in ("gates_passed", "gate_misses", "gate_events"):
        if key in summary:
            details[key] = summary[key]
    return details


def _reactions(log, window: np.ndarray, period: float) -> set[str]:
    """What the reports within ``window`` show the controller did."""
    found = set()
    events = {
        "rejected": ("rejected",),
        "held": ("hold", "stale_measurement"),
        "reused": ("waypoints_fallback", "timing_fallback", "short_path_fallback"),
        "capped": ("capped",),
        "backtracked": ("backtracked",),
        "missed": ("missed",),
    }
    for reaction, names in events.items():
        if any(np.any(log.column(f"event_{name}")[window]) for name in names):
            found.add(reaction)
    times = log.column("time")
    indices = np.flatnonzero(window)
    if indices.size and indices[0] > 0:
        indices = np.concatenate([[indices[0] - 1], indices])
    if np.any(np.diff(times[indices]) > 1.5 * period):
        found.add("late")
    arrival = times + log.column("tau_total")  # when the plan expects to be done
    if indices.size and arrival[indices].max() - arrival[indices[0]] > DELAYED_S:
        found.add("delayed")
    positions = log.column("path_positions")  # the path's end: where the plan goes
    phase = log.column("phase")
    for a, b in zip(indices[:-1], indices[1:], strict=True):
        if (
            phase[a] == phase[b]
            and np.abs(positions[b, -1] - positions[a, -1]).max() > REPLAN_THRESHOLD
        ):
            found.add("replanned")
            break
    return found


def run(args: argparse.Namespace) -> dict:
    """Every (scenario, fault) run, the table, and the results document."""
    if args.quick:
        scenarios, faults, kinematic, realtime = QUICK_SCENARIOS, QUICK_FAULTS, True, False
    else:
        scenarios = tuple(args.scenario or SCENARIOS)
        faults = tuple(args.fault or FAULTS)
        kinematic, realtime = args.kinematic, not args.ideal_clock
    report.status("building the controllers (compiled once, then cached)")
    for name in scenarios:
        controller(name, kinematic)
    specs = [
        (name, fault, args.seed, kinematic, realtime) for name in scenarios for fault in faults
    ]
    results = run_trials(
        trial, specs, workers=args.workers, executor=args.executor, description="faults"
    )
    rows = []
    for result in results:
        rows.append(
            [
                result["fault"],
                result["scenario"],
                _mark(result["survived"]),
                _mark(result["reported"]),
                _mark(result["resumed"]),
                _mark(result["success"]),
                report.number(result["recovery_s"]),
                _notes(result),
            ]
        )
    table = report.markdown_table(
        [
            "fault",
            "scenario",
            "survived",
            "reported",
            "resumed",
            "success",
            "recovery [s]",
            "reaction",
        ],
        rows,
    )
    world = "kinematic" if kinematic else "MuJoCo"
    clock = "honest" if realtime else "ideal"
    print(f"faults: {world} worlds, {clock} clock, seed {args.seed}, REJECT policy")
    print(table)
    passed = sum(
        all(r[key] for key in ("survived", "reported", "resumed", "success")) for r in results
    )
    print(f"{passed}/{len(results)} runs pass every check")
    return {
        "kinematic": kinematic,
        "realtime": realtime,
        "seed": args.seed,
        "results": results,
        "passed": passed,
        "markdown": table,
    }


def _notes(result: dict) -> str:
    """The reaction, and what went wrong where something did."""
    notes = [", ".join(result.get("reactions", [])) or "-"]
    if "error" in result:
        notes.append(f"error: {result['error']}")
    if result.get("gate_misses"):
        notes.append(f"{result['gate_misses']} gate(s) missed")
    limits = result.get("limits", {})
    if limits.get("non_finite"):
        notes.append(f"{limits['non_finite']} non-finite commands")
    if limits.get("position_excess", 0.0) > LIMIT_TOLERANCE:
        notes.append(f"position limit exceeded by {limits['position_excess']:.3g}")
    if limits.get("velocity_ratio", 0.0) > 1.0 + LIMIT_TOLERANCE:
        notes.append(f"velocity {limits['velocity_ratio']:.2f}× its limit")
    return "; ".join(notes)


def _mark(value: bool) -> str:
    return "yes" if value else "**no**"


__all__ = ["FAULTS", "SCENARIOS", "evaluate", "schedule", "trial"]
