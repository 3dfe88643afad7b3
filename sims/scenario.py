"""A scenario: a task, its controller options, its worlds and its interventions.

Each scenario module (``pushing_run``, ``pick_place_run``, ``quadrotor_run``) defines
one :class:`Scenario`; :func:`run_scenario` runs it for a seed, and the ``secmpc run``
command (:func:`add_run_arguments`, :func:`run_from_arguments`) and the benchmarks read
the same object.
"""

from __future__ import annotations

import argparse
import contextlib
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from secmpc_casadi import arguments
from secmpc_casadi.cycle import SecMPC
from secmpc_casadi.exceptions import InvalidInputError
from secmpc_casadi.sims.harness import Clock, RunOutcome, run_loop
from secmpc_casadi.sims.reporting import write_outputs
from secmpc_casadi.sims.world import World

VIDEO_EVERY = 2  # cycles per video frame (60 ms at the 30 ms period)


@dataclass(frozen=True)
class WorldRequest:
    """What a scenario's world factory is asked for.

    Attributes:
        parameters: the initial scene, sampled by the task from the seed.
        interventions: the interventions to script.
        rng: the run's seeded generator (interventions and sensor noise).
        kinematic: perfect tracking instead of MuJoCo physics.
        noise: standard deviation of measured object positions [m].
        controller: the controller the world will be run against (its problem's
            kinematics, for interventions placed along the robot).
    """

    parameters: dict
    interventions: tuple[str, ...]
    rng: np.random.Generator
    kinematic: bool
    noise: float
    controller: SecMPC


def default_summary(outcome: RunOutcome, world: World) -> dict:
    """The run summary of a task that ends: :meth:`RunOutcome.summary`."""
    return outcome.summary()


@dataclass(frozen=True)
class Scenario:
    """A registered run of a task.

    Attributes:
        name: the name on the command line.
        description: what happens, shown by ``secmpc run NAME --help``.
        interventions: every intervention the worlds can script.
        default_interventions: the ``default`` set.
        duration_s: default time limit [s].
        controller: ``kinematic -> SecMPC`` (not yet prepared).
        world: ``WorldRequest -> World``.
        sample_parameters: ``rng -> parameters`` of the initial scene.
        summarize: ``(outcome, world) -> dict``, the JSON summary of a run.
        kinematic_help: what ``--kinematic`` means for this scenario.
        plots_task_error: the plot shows the world's task error (a gap, a distance).
        plot_columns: more log columns the plot shows (see
            :meth:`~secmpc_casadi.cycle_log.CycleLog.plot`).
        log_extra: more log columns of each cycle, see
            :func:`~secmpc_casadi.sims.harness.run_loop` (given the controller).
        observe: maps what the world measures to the task's parameters (``None``: the
            same), e.g. gate poses to the frames of the phases.
        observer: ``() -> observe``, a fresh (stateful) ``observe`` for each run, e.g. a
            tracker that averages noisy poses; used instead of ``observe`` when given.
    """

    name: str
    description: str
    interventions: tuple[str, ...]
    default_interventions: tuple[str, ...]
    duration_s: float
    controller: Callable[[bool], SecMPC]
    world: Callable[[WorldRequest], World]
    sample_parameters: Callable[[np.random.Generator], dict]
    summarize: Callable[[RunOutcome, World], dict] = field(default=default_summary)
    kinematic_help: str = "perfect tracking instead of MuJoCo physics"
    plots_task_error: bool = True
    observe: Callable[[Mapping], Mapping] | None = None
    plot_columns: tuple[str, ...] = ()
    log_extra: Callable[[SecMPC], Callable] | None = None
    observer: Callable[[], Callable[[Mapping], Mapping]] | None = None

    def observe_run(self) -> Callable[[Mapping], Mapping] | None:
        """The ``observe`` of one run: a fresh one from :attr:`observer`, else
        :attr:`observe`."""
        return self.observer() if self.observer is not None else self.observe

    def parse_interventions(self, value: str) -> tuple[str, ...]:
        """``none``, ``default``, ``all`` or a comma-separated list of intervention
        names; raises :class:`InvalidInputError` naming unknown ones."""
        return parse_interventions(value, self.interventions, self.default_interventions)


def parse_interventions(
    value: str, available: tuple[str, ...], default: tuple[str, ...]
) -> tuple[str, ...]:
    """``none``, ``default``, ``all`` or a comma-separated list of names from
    ``available``; raises :class:`InvalidInputError` naming unknown ones."""
    if value == "none":
        return ()
    if value == "default":
        return default
    if value == "all":
        return available
    names = tuple(name.strip() for name in value.split(",") if name.strip())
    unknown = [name for name in names if name not in available]
    if unknown:
        raise InvalidInputError(
            f"unknown interventions {unknown}; choose none, default, all or from "
            f"{', '.join(available)}"
        )
    return names


def run_scenario(
    scenario: Scenario,
    seed: int = 0,
    interventions: tuple[str, ...] | None = None,
    duration: float | None = None,
    kinematic: bool = False,
    mpc: SecMPC | None = None,
    *,
    clock: Clock | None = None,
    noise: float = 0.0,
    verbose: bool = False,
    video_every: int = 0,
    viewer: bool = False,
    wrap_world: Callable[[World], World] | None = None,
) -> tuple[RunOutcome, SecMPC, World]:
    """One run of ``scenario``; returns the outcome, the controller (reuse it: its
    solvers are built) and the world. ``clock`` defaults to the honest clock; with
    ``viewer``, MuJoCo's passive viewer shows the world (see :func:`check_viewer`);
    ``wrap_world`` decorates the scenario's world (e.g. with faults,
    :class:`~secmpc_casadi.sims.fault_injection.FaultyWorld`), and the world returned
    is the decorated one."""
    if mpc is None:
        mpc = scenario.controller(kinematic)
        mpc.prepare()
    mpc.reset()
    rng = np.random.default_rng(seed)
    parameters = scenario.sample_parameters(rng)
    chosen = scenario.default_interventions if interventions is None else tuple(interventions)
    world = scenario.world(WorldRequest(parameters, chosen, rng, kinematic, noise, mpc))
    if wrap_world is not None:
        world = wrap_world(world)
    duration = scenario.duration_s if duration is None else duration
    clock = clock or Clock()
    with contextlib.ExitStack() as stack:
        shown = world
        if viewer:
            check_viewer(kinematic)
            import mujoco.viewer

            handle = stack.enter_context(mujoco.viewer.launch_passive(world.model, world.data))
            shown = ViewedWorld(world, handle)
        outcome = run_loop(
            mpc,
            shown,
            duration,
            clock=clock,
            verbose=verbose,
            video_every=video_every,
            observe=scenario.observe_run(),
            log_extra=None if scenario.log_extra is None else scenario.log_extra(mpc),
        )
    outcome.log.metadata.update(
        run_metadata(scenario, seed, chosen, duration, kinematic, mpc, clock, noise)
    )
    return outcome, mpc, world


def check_viewer(kinematic: bool) -> None:
    """Raise :class:`InvalidInputError` unless MuJoCo's viewer can open: it needs the
    MuJoCo simulation and a display (``DISPLAY`` or ``WAYLAND_DISPLAY``)."""
    if kinematic:
        raise InvalidInputError("--viewer needs the MuJoCo simulation (drop --kinematic)")
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise InvalidInputError(
            "--viewer needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set); "
            "use --video OUT.gif to watch a run without one"
        )


class ViewedWorld:
    """A MuJoCo world shown in a passive viewer, synced after every world step; every
    other call goes to the world itself."""

    def __init__(self, world: World, viewer) -> None:
        self._world = world
        self._viewer = viewer

    def step(self, time: float, duration: float) -> None:
        self._world.step(time, duration)
        if self._viewer.is_running():
            self._viewer.sync()

    def __getattr__(self, name: str):
        return getattr(self._world, name)


def run_metadata(
    scenario: Scenario,
    seed: int,
    interventions: tuple[str, ...],
    duration: float,
    kinematic: bool,
    mpc: SecMPC,
    clock: Clock,
    noise: float,
) -> dict:
    """What a run's log records to rebuild its controller (``secmpc replay``): the
    scenario, seed and world, the clock, the measurement policy, and the controller's
    options as text (a replay checks that the rebuilt controller has the same)."""
    options = mpc.options
    return {
        "scenario": scenario.name,
        "seed": int(seed),
        "interventions": list(interventions),
        "duration_s": float(duration),
        "kinematic": bool(kinematic),
        "noise": float(noise),
        "realtime": bool(clock.realtime),
        "compute_scale": float(clock.compute_scale),
        "period_s": float(options.cycle_period_s),
        "measurements": options.measurements.value,
        "stale_after_s": float(options.stale_after_s),
        "options": repr(options),
    }


# -- secmpc run SCENARIO ----------------------------------------------------------------
def add_run_arguments(parser: argparse.ArgumentParser, scenario: Scenario) -> None:
    """The options of ``secmpc run`` for a scenario."""
    parser.add_argument(
        "--seed", type=arguments.non_negative_int, default=0, help="scene and intervention seed"
    )
    parser.add_argument(
        "--interventions",
        default="default",
        help="none, default, all, or a comma-separated list of: "
        + ", ".join(scenario.interventions),
    )
    parser.add_argument(
        "--duration",
        type=arguments.duration_s,
        default=scenario.duration_s,
        help=f"time limit [s] (at most {arguments.MAX_DURATION_S:g})",
    )
    parser.add_argument("--kinematic", action="store_true", help=scenario.kinematic_help)
    parser.add_argument("--plot", metavar="OUT.png", help="plot phase, τ, task error, compute")
    parser.add_argument("--log", metavar="OUT.npz", help="write the per-cycle log")
    parser.add_argument("--json", metavar="OUT.json", help="write the summary as JSON")
    parser.add_argument("--verbose", action="store_true", help="print every cycle")
    parser.add_argument(
        "--video", metavar="OUT.gif", help="render a video, .gif or .mp4 (MuJoCo mode)"
    )
    parser.add_argument(
        "--viewer",
        action="store_true",
        help="show the run in MuJoCo's passive viewer (needs a display; MuJoCo mode)",
    )
    clock = parser.add_mutually_exclusive_group()
    clock.add_argument(
        "--ideal-clock",
        action="store_true",
        help="free compute: every command takes effect at its cycle's own time (debugging)",
    )
    clock.add_argument(
        "--latency",
        action="store_true",
        help="the honest clock (the default): each command takes effect after its cycle's "
        "measured compute time",
    )
    parser.add_argument(
        "--compute-scale",
        type=arguments.positive_float,
        default=1.0,
        metavar="F",
        help="multiply measured compute times by F, to emulate a slower computer (default 1)",
    )
    parser.add_argument(
        "--noise",
        type=arguments.non_negative_float,
        default=0.0,
        help="std of measured object positions [m]",
    )


def run_from_arguments(scenario: Scenario, args: argparse.Namespace) -> dict:
    """``secmpc run NAME``: run, print a one-screen summary, write what was asked for."""
    if args.kinematic and args.video:
        raise InvalidInputError("--video needs the MuJoCo simulation (drop --kinematic)")
    if args.viewer:
        check_viewer(args.kinematic)  # refuse now, not after building the solvers
    outcome, _, world = run_scenario(
        scenario,
        args.seed,
        scenario.parse_interventions(args.interventions),
        args.duration,
        args.kinematic,
        clock=Clock(realtime=not args.ideal_clock, compute_scale=args.compute_scale),
        noise=args.noise,
        verbose=args.verbose,
        video_every=VIDEO_EVERY if args.video else 0,
        viewer=args.viewer,
    )
    summary = {
        "scenario": scenario.name,
        "seed": args.seed,
        "kinematic": args.kinematic,
        **scenario.summarize(outcome, world),
        "compute_scale": float(args.compute_scale),
    }
    columns = (("task_error",) if scenario.plots_task_error else ()) + scenario.plot_columns
    write_outputs(args, summary, outcome, columns, VIDEO_EVERY)
    return summary
