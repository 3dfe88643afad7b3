"""The SecMPC cycle (Algorithm 1) on the point task: progression, cutoff, missed
waypoints, backtracking, temporal consistency, fallbacks and bad input."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pytest

from secmpc_casadi.cycle import WARM_SOLVER_TOLERANCE, CycleEvent, SecMPC, SecMPCOptions
from secmpc_casadi.cycle_log import CycleLog
from secmpc_casadi.exceptions import InvalidInputError, InvalidOptionError
from secmpc_casadi.nlp import NlpSolver
from secmpc_casadi.problems import point_sequence
from secmpc_casadi.sims.harness import Clock, run_loop
from secmpc_casadi.sims.perfect_tracking import PerfectTrackingWorld
from tests.solver_doubles import FailingSolver

IDEAL = Clock(realtime=False)
PERIOD = 0.03
TARGETS = point_sequence.DEFAULT_TARGETS


@pytest.fixture(scope="module")
def problem():
    return point_sequence.build()


@pytest.fixture(scope="module")
def mpc(problem):
    controller = SecMPC(problem)
    controller.prepare()
    return controller


def _parameters(targets=TARGETS):
    return {"targets": np.asarray(targets, dtype=float).ravel()}


def _run(mpc, intervention=None, duration=12.0, targets=TARGETS):
    mpc.reset()
    world = PerfectTrackingWorld(
        point_sequence.INITIAL_CONFIGURATION, _parameters(targets), intervention=intervention
    )
    return run_loop(mpc, world, duration, period=PERIOD, clock=IDEAL)


def test_static_run_passes_every_phase_in_order(mpc):
    outcome = _run(mpc)
    assert outcome.success
    assert outcome.phase_progressions == 3
    assert outcome.backtracks == 0 and outcome.missed_waypoints == 0
    assert outcome.fallbacks == 0
    phases = outcome.log.column("phase")
    assert np.all(np.diff(phases) >= 0)  # never goes back without a reason
    assert phases[-1] == 4
    np.testing.assert_allclose(outcome.log.column("q")[-1], TARGETS[-1], atol=2e-3)


def test_consecutive_cycles_agree_modulo_the_time_shift(mpc):
    """Perfect tracking and static parameters: cycle n+1's reference equals cycle n's
    on the common future (temporal consistency of the timing MPC, paper Sec. IV-A)."""
    mpc.reset()
    parameters = _parameters()
    q, qdot, time = point_sequence.INITIAL_CONFIGURATION.copy(), np.zeros(3), 0.0
    previous = None
    compared = 0
    while time < 1.5:
        report = mpc.step(time, q, qdot, parameters)
        # The report carries the waypoints the cycle used: here the remaining targets.
        np.testing.assert_allclose(report.waypoints, TARGETS[report.phase - 1 :], atol=1e-6)
        if previous is not None and not previous.events and not report.events:
            future = time + np.linspace(0.0, 0.8, 9)
            np.testing.assert_allclose(
                report.spline.position(future), previous.spline.position(future), atol=2e-3
            )
            np.testing.assert_allclose(
                report.path.position(future), previous.path.position(future), atol=2e-3
            )
            # τ_κ decreases by the elapsed time (up to the re-optimization).
            assert report.tau[0] == pytest.approx(previous.tau[0] - PERIOD, abs=5e-3)
            compared += 1
        previous = report
        q, qdot = report.path.position(time + PERIOD), report.path.velocity(time + PERIOD)
        time += PERIOD
    assert compared >= 30


def test_cutoff_keeps_the_timing_and_counts_down(mpc):
    outcome = _run(mpc, duration=3.0)
    log = outcome.log
    cutoff = log.column("event_cutoff")
    assert cutoff.any()
    tau = log.column("tau_current")
    epsilon = mpc.options.cutoff_s
    for i in np.flatnonzero(cutoff)[:20]:
        assert tau[i] <= epsilon + 1e-9
        assert log.column("timing_status")[i] == "skipped"
        if cutoff[i - 1] and not log.column("event_progressed")[i]:
            assert tau[i] == pytest.approx(tau[i - 1] - PERIOD, abs=1e-9)


def test_missed_waypoint_restarts_tau_at_tau_init(mpc):
    """The first target jumps 5 cm right before it is reached: the check at τ₁ < 0
    fails (> θ̂ = 1 cm), τ₁ restarts at τ_init (then re-optimized), and the run still
    completes."""
    moved = {"done": False}

    def jump(time, report, parameters):
        if not moved["done"] and report is not None and report.phase == 1:
            if 0 < report.tau[0] < PERIOD:
                parameters["targets"][1] += 0.05
                moved["done"] = True
                return {"kind": "move_target"}
        return None

    outcome = _run(mpc, jump)
    assert moved["done"]
    log = outcome.log
    missed = np.flatnonzero(log.column("event_missed"))
    assert missed.size >= 1
    first = missed[0]
    assert log.column("phase")[first] == 1
    assert log.column("waypoint_error")[first] == pytest.approx(0.05, abs=5e-3)
    # τ₁ restarted from τ_init and was re-optimized from there, far from the cutoff.
    assert log.column("tau_current")[first] > 3 * mpc.options.cutoff_s
    assert not log.column("event_cutoff")[first]
    assert outcome.success


def test_moved_corridor_backtracks_and_reinitiates(mpc):
    """In phase 2 both first targets move 0.5 sideways: the point leaves the phase-2
    corridor, the cycle backtracks to phase 1 and passes the moved targets."""
    moved = {"done": False}

    def shift(time, report, parameters):
        if not moved["done"] and report is not None and report.phase == 2:
            parameters["targets"][[1, 4]] += 0.5
            moved["done"] = True
            return {"kind": "move_corridor"}
        return None

    outcome = _run(mpc, shift)
    assert outcome.backtracks == 1
    log = outcome.log
    index = np.flatnonzero(log.column("event_backtracked"))[0]
    assert log.column("phase")[index] == 1
    assert log.column("running_error")[index] <= mpc.options.running_tolerance  # phase 1
    assert outcome.success
    assert outcome.phase_progressions == 4  # 1 → 2, back to 1, then 1 → 2 → 3 → done


def test_backtracking_table_jumps_several_phases(problem):
    controller = SecMPC(problem, SecMPCOptions(backtracking={3: 1}))
    moved = {"done": False}

    def shift(time, report, parameters):
        if not moved["done"] and report is not None and report.phase == 3:
            parameters["targets"][[4, 7]] += 0.5  # the phase-3 corridor moves
            moved["done"] = True
            return {"kind": "move_corridor"}
        return None

    controller.reset()
    world = PerfectTrackingWorld(
        point_sequence.INITIAL_CONFIGURATION, _parameters(), intervention=shift
    )
    outcome = run_loop(controller, world, 15.0, period=PERIOD, clock=IDEAL)
    log = outcome.log
    index = np.flatnonzero(log.column("event_backtracked"))[0]
    assert log.column("phase")[index] == 1
    assert outcome.success


@pytest.mark.parametrize(
    ("q", "qdot", "parameters", "match"),
    [
        (np.full(3, np.nan), np.zeros(3), _parameters(), "measured q is not finite"),
        (np.zeros(2), np.zeros(3), _parameters(), r"measured q must have shape \(3,\)"),
        (np.zeros(3), np.zeros(4), _parameters(), r"measured qdot must have shape"),
        (np.zeros(3), np.zeros(3), {}, "missing \\['targets'\\]"),
        (np.zeros(3), np.zeros(3), {"targets": np.full(9, np.inf)}, "not finite"),
    ],
)
def test_bad_measurements_raise_before_any_solve(problem, q, qdot, parameters, match):
    controller = SecMPC(problem)
    with pytest.raises(InvalidInputError, match=match):
        controller.step(0.0, q, qdot, parameters)
    assert controller.waypoints._nlps == {}  # no waypoints problem was even built


def test_time_must_not_go_backwards(mpc):
    mpc.reset()
    mpc.step(1.0, np.zeros(3), np.zeros(3), _parameters())
    with pytest.raises(InvalidInputError, match="time went backwards"):
        mpc.step(0.5, np.zeros(3), np.zeros(3), _parameters())


def test_unreachable_target_reports_and_never_returns_nan(mpc):
    mpc.reset()
    unreachable = TARGETS.copy()
    unreachable[0] = [50.0, 0.0, 0.0]  # beyond the ±10 m joint range
    report = mpc.step(0.0, np.zeros(3), np.zeros(3), _parameters(unreachable))
    assert CycleEvent.WAYPOINTS_FALLBACK in report.events
    assert report.waypoints_result is not None and not report.waypoints_result.feasible
    assert report.waypoints_result.worst_constraint is not None
    assert np.all(np.isfinite(report.path.positions))
    assert np.all(np.isfinite(report.path.velocities))


def _fail_short_paths(controller: SecMPC, monkeypatch) -> None:
    """Every short-path solve fails: the full NLP's and the row screen's."""
    monkeypatch.setattr(controller.short_path, "solver", lambda options: FailingSolver())
    if controller.short_path.screen is not None:
        family = controller.short_path.screen.family
        monkeypatch.setattr(family, "solver", lambda options: FailingSolver())


def test_short_path_failure_holds_position_then_reuses_last_path(problem, monkeypatch):
    controller = SecMPC(problem)
    _fail_short_paths(controller, monkeypatch)
    q = np.array([0.2, 0.1, 0.0])
    report = controller.step(0.0, q, np.zeros(3), _parameters())
    assert CycleEvent.HOLD in report.events and CycleEvent.SHORT_PATH_FALLBACK in report.events
    np.testing.assert_array_equal(report.path.positions, np.tile(q, (11, 1)))
    assert np.all(report.path.velocities == 0)
    monkeypatch.undo()
    good = controller.step(0.03, q, np.zeros(3), _parameters())
    assert CycleEvent.HOLD not in good.events
    _fail_short_paths(controller, monkeypatch)
    later = controller.step(0.06, good.path.position(0.06), good.path.velocity(0.06), _parameters())
    assert CycleEvent.SHORT_PATH_FALLBACK in later.events and CycleEvent.HOLD not in later.events
    np.testing.assert_allclose(later.path.position(0.3), good.path.position(0.3), atol=1e-12)


def test_filter_keeps_the_reference_within_radius(problem):
    controller = SecMPC(problem, SecMPCOptions(filter_radius=0.01))
    report = controller.step(0.0, np.zeros(3), np.zeros(3), _parameters())
    lagging = report.path.position(0.03) - np.array([0.05, 0.0, 0.0])  # tracking error 5 cm
    start, _ = controller.filtered_start(0.03, lagging, np.zeros(3))
    assert np.linalg.norm(start - lagging) == pytest.approx(0.01)
    close = report.path.position(0.03) + 0.001
    start, _ = controller.filtered_start(0.03, close, np.zeros(3))
    np.testing.assert_allclose(start, report.path.position(0.03))


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"waypoint_tolerance": 0.0}, "waypoint_tolerance"),
        ({"running_tolerance": -1.0}, "running_tolerance"),
        ({"filter_radius": -0.1}, "filter_radius"),
        ({"backtracking": {2: 3}}, "earlier one"),
        ({"hold_brake_s": 0.0}, "hold_brake_s"),
        ({"hold_brake_s": 5.0}, "hold_brake_s"),
        ({"stale_after_s": math.nan}, "stale_after_s"),
        ({"measurements": "ignore"}, "measurements must be one of"),
    ],
)
def test_bad_options(options, match):
    with pytest.raises(InvalidOptionError, match=match):
        SecMPCOptions(**options)


def test_a_cycle_reports_its_cpu_time_apart_from_its_wall_time(mpc, monkeypatch):
    mpc.reset()
    first = mpc.step(0.0, np.zeros(3), np.zeros(3), _parameters())
    assert 0.0 < first.cpu_ms <= first.compute_ms + 0.5  # thread CPU time ≤ wall time
    check = mpc.gate.check

    def waiting(*arguments, **keywords):  # the thread waits 20 ms, computing nothing
        time.sleep(0.02)
        return check(*arguments, **keywords)

    monkeypatch.setattr(mpc.gate, "check", waiting)
    slow = mpc.step(0.03, first.path.position(0.03), first.path.velocity(0.03), _parameters())
    assert slow.compute_ms >= 20.0
    assert slow.cpu_ms < slow.compute_ms - 15.0


def test_an_emulated_slower_computer_gets_budgets_that_much_shorter(mpc, monkeypatch):
    # Clock.compute_scale F: every budgeted solve of the run gets at most its options'
    # budget / F of this machine's time (a later short-path attempt less, but at least a
    # quarter of that), and the controller is itself again after the run.
    calls = []
    solve = NlpSolver.solve

    def recording(self, *arguments, **keywords):
        if self.options.time_budget_s is not None:
            calls.append((self.options.time_budget_s, keywords.get("time_budget_s")))
        return solve(self, *arguments, **keywords)

    monkeypatch.setattr(NlpSolver, "solve", recording)
    mpc.reset()
    world = PerfectTrackingWorld(point_sequence.INITIAL_CONFIGURATION, _parameters())
    run_loop(mpc, world, 0.3, period=PERIOD, clock=Clock(compute_scale=4.0))
    assert calls and all(given is not None for _, given in calls)
    for budget, given in calls:
        assert budget / 16 - 1e-12 <= given <= budget / 4 + 1e-12
    assert mpc.compute_scale == 1.0 and mpc.waypoints.compute_scale == 1.0
    assert mpc.worker is None or mpc.worker.compute_scale == 1.0
    calls.clear()
    mpc.reset()
    world = PerfectTrackingWorld(point_sequence.INITIAL_CONFIGURATION, _parameters())
    run_loop(mpc, world, 0.1, period=PERIOD, clock=Clock())  # this computer
    assert calls and all(given is None for _, given in calls[:3])
    for scale in (0.0, -1.0, math.inf, math.nan, "2"):
        with pytest.raises(InvalidOptionError, match="compute_scale"):
            mpc.compute_scale = scale


def test_log_saves_and_plots(mpc, tmp_path):
    outcome = _run(mpc, duration=1.0)
    assert isinstance(outcome.log, CycleLog) and len(outcome.log) > 10
    path = outcome.log.save(tmp_path / "log.npz")
    data = np.load(path)
    for key in ("time", "phase", "tau_current", "compute_ms", "cpu_ms", "waypoints_ms", "q"):
        assert key in data
    assert data["q"].shape == (len(outcome.log), 3)
    image = outcome.log.plot(tmp_path / "log.png", task_error="task_error")
    assert image.stat().st_size > 10_000


def test_the_plot_shows_the_columns_it_is_given(mpc, tmp_path):
    mpc.reset()
    world = PerfectTrackingWorld(
        point_sequence.INITIAL_CONFIGURATION,
        _parameters(),
        task_error=lambda parameters, q: float(np.linalg.norm(q - TARGETS[-1])),
    )
    outcome = run_loop(
        mpc,
        world,
        1.0,
        period=PERIOD,
        clock=IDEAL,
        log_extra=lambda report, measurement: {"speed": np.linalg.norm(measurement.qdot)},
    )
    log = outcome.log
    assert log.resolve("speed") == "extra_speed" and log.resolve("running_error") == "running_error"
    # the task error receives the robot state: it falls as the point moves on
    assert log.column("extra_task_error")[-1] < log.column("extra_task_error")[0]
    assert log.column("extra_speed")[-1] > 0
    image = log.plot(tmp_path / "columns.png", columns=("task_error", "speed", "running_error"))
    assert image.stat().st_size > 10_000
    with pytest.raises(InvalidInputError, match="no log column 'nothing'.*extra_speed"):
        log.plot(tmp_path / "bad.png", columns=("nothing",))


def test_a_reached_waypoint_is_held(problem):
    """Without the time trigger, the waypoints solve is held exactly in the cycles whose
    measured state satisfies the current waypoint constraint within θ̂."""
    mpc = SecMPC(problem, SecMPCOptions(hold_within_s=0.0))
    mpc.prepare()
    world = PerfectTrackingWorld(point_sequence.INITIAL_CONFIGURATION, _parameters())
    seen = []
    parameters = mpc.problem.parameter_vector(_parameters())

    def record(report, measurement):
        result = report.waypoints_result
        if result is not None and not result.cold and mpc.waypoints.has_solution:
            error = mpc.waypoint_error(report.phase, measurement.q, parameters)
            seen.append((result.held, error <= mpc.options.waypoint_tolerance))
        return {}

    outcome = run_loop(mpc, world, 12.0, period=PERIOD, clock=IDEAL, log_extra=record)
    mpc.close()
    assert outcome.success
    assert any(held for held, _ in seen) and not all(held for held, _ in seen)
    assert all(held == reached for held, reached in seen[1:])


def test_waypoints_are_held_once_their_time_to_go_is_short(problem):
    """With the time trigger alone, a cycle holds exactly when its shifted τ_κ ≤ τ_hold."""
    hold_s = 0.3
    mpc = SecMPC(problem, SecMPCOptions(hold_within_s=hold_s, hold_reached_waypoint=False))
    mpc.prepare()
    world = PerfectTrackingWorld(point_sequence.INITIAL_CONFIGURATION, _parameters())
    reports = []
    run_loop(
        mpc, world, 12.0, period=PERIOD, clock=IDEAL, log_extra=lambda r, m: reports.append(r) or {}
    )
    mpc.close()
    transitions = {CycleEvent.PROGRESSED, CycleEvent.MISSED, CycleEvent.BACKTRACKED}
    checked = 0
    for previous, report in zip(reports, reports[1:], strict=False):
        result = report.waypoints_result
        if result is None or transitions & set(report.events) or not previous.tau.size:
            continue
        shifted = previous.tau[0] - PERIOD
        assert result.held == (shifted <= hold_s + 1e-9), (report.time, shifted)
        checked += 1
    assert checked > 100 and any(r.waypoints_result and r.waypoints_result.held for r in reports)


def test_hold_within_s_is_validated():
    with pytest.raises(InvalidOptionError, match="hold_within_s must be ≥ 0"):
        SecMPCOptions(hold_within_s=-0.1)


@pytest.mark.parametrize("after", [0.3, None])
def test_a_phase_whose_waypoint_holds_but_whose_time_never_runs_out_progresses(problem, after):
    # The robot sits at waypoint 1 but keeps reporting a velocity away from it (an arm
    # pressing a box that hardly moves): every cycle re-plans τ_1 > 0 from that state,
    # and Algorithm 1 alone would wait for ever.
    controller = SecMPC(problem, SecMPCOptions(progress_after_s=after))
    q = np.asarray(TARGETS, dtype=float).reshape(-1, 3)[0]
    away = np.array([0.5, 0.0, 0.0])
    progressed_at = None
    for i in range(40):
        report = controller.step(0.03 * i, q, away, _parameters())
        if CycleEvent.PROGRESSED in report.events:
            progressed_at = report.time
            break
        assert report.phase == 1 and report.tau[0] > 0.03  # never about to run out
    if after is None:
        assert progressed_at is None
    else:
        assert progressed_at == pytest.approx(after, abs=0.031)


def test_a_warm_tolerance_changes_only_the_warm_solvers_tolerance():
    defaults = SecMPCOptions(filter_radius=0.02)
    options = defaults.with_warm_tolerance()
    for name in ("waypoints", "short_path"):
        solver, default = getattr(options, name).solver, getattr(defaults, name).solver
        assert solver.tolerance == WARM_SOLVER_TOLERANCE != default.tolerance
        assert solver == dataclasses.replace(default, tolerance=WARM_SOLVER_TOLERANCE)
    # The cold and retry solvers keep theirs, and nothing else changes.
    assert options.waypoints == dataclasses.replace(
        defaults.waypoints, solver=options.waypoints.solver
    )
    assert options.short_path == dataclasses.replace(
        defaults.short_path, solver=options.short_path.solver
    )
    assert (
        dataclasses.replace(options, waypoints=defaults.waypoints, short_path=defaults.short_path)
        == defaults
    )
    # A converged iterate is well inside what the cycle accepts as feasible.
    assert WARM_SOLVER_TOLERANCE < options.waypoints.feasibility_tolerance
    assert WARM_SOLVER_TOLERANCE < options.short_path.acceptable_violation
    assert defaults.with_warm_tolerance(1e-6).short_path.solver.tolerance == 1e-6
