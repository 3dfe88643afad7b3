"""``secmpc run TARGET --kinematic``: any task module in a perfect-tracking world.

A task module (:mod:`secmpc_casadi.task_module`: ``build()``,
``sample_parameters(rng)``, ``INITIAL_CONFIGURATION``, optionally ``task_error``,
``options`` and ``intervention``) has no physics world of its own, so it runs in a
:class:`~secmpc_casadi.sims.perfect_tracking.PerfectTrackingWorld`: the robot follows
every command exactly, and the parameters change only when the module's
``intervention(time, report, parameters)`` changes them (in place; it returns a dict
with at least ``"kind"`` when it acted, else ``None``).

:func:`task_scenario` makes a :class:`~secmpc_casadi.sims.scenario.Scenario` of the
module, so a run, its summary (the keys of :meth:`RunOutcome.summary`), its plot, log
and JSON are those of the registered scenarios. The log has the column
``extra_waypoint_violation``: the violation of the current phase's waypoint constraints
at the measured state (constraint units); it is also the task error of a module without
``task_error``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import numpy as np

from secmpc_casadi.cycle import CycleReport, SecMPC
from secmpc_casadi.exceptions import InvalidInputError
from secmpc_casadi.sims.harness import RunOutcome
from secmpc_casadi.sims.perfect_tracking import PerfectTrackingWorld
from secmpc_casadi.sims.scenario import Scenario, WorldRequest
from secmpc_casadi.sims.world import Measurement, World
from secmpc_casadi.task_module import TaskModule

DURATION_S = 30.0  # default time limit of a run [s]
#: the name of the module's intervention in ``--interventions``
INTERVENTION = "intervention"
WAYPOINT_VIOLATION = "waypoint_violation"

NO_PHYSICS = (
    "a task module has no physics world: run it with --kinematic (perfect tracking: the "
    "robot follows every command exactly)"
)


def waypoint_violation(mpc: SecMPC, phase: int, q: np.ndarray, parameters: Mapping) -> float:
    """Violation of phase ``phase``'s waypoint constraints φ̂ at ``q`` (the last phase's
    once done), with the manipulation dofs the controller acts on [constraint units].
    NaN in never-done mode, whose parameters the controller rolls itself."""
    if mpc.options.never_done:
        return math.nan
    phase = min(phase, mpc.problem.num_phases)
    return mpc.waypoint_error(phase, q, mpc.problem.parameter_vector(parameters))


def _violation_column(mpc: SecMPC) -> Callable[[CycleReport, Measurement], dict]:
    def column(report: CycleReport, measurement: Measurement) -> dict:
        value = waypoint_violation(mpc, report.phase, measurement.q, measurement.parameters)
        return {WAYPOINT_VIOLATION: value}

    return column


def task_scenario(task: TaskModule) -> Scenario:
    """The scenario of a task module: its problem, options and scenes in a
    perfect-tracking world.

    Everything the module defines is checked here, before any solver compiles.

    Raises:
        InvalidInputError: a missing name or a bad return value (the message names it).
    """
    problem = task.build()
    q0 = task.initial_configuration(problem)
    task.sample_parameters(np.random.default_rng(0), problem)  # a bad scene fails now
    options = task.options()
    task_error = task.task_error()
    intervention = getattr(task.module, INTERVENTION, None)
    if intervention is not None and not callable(intervention):
        raise InvalidInputError(
            f"TARGET {task.target!r}: {INTERVENTION} must be a function "
            "(time, report, parameters) -> dict | None"
        )
    interventions = (INTERVENTION,) if intervention is not None else ()

    def controller(kinematic: bool) -> SecMPC:
        return SecMPC(problem, options)

    def world(request: WorldRequest) -> World:
        if not request.kinematic:
            raise InvalidInputError(f"TARGET {task.target!r}: {NO_PHYSICS}")
        mpc = request.controller
        error = task_error or (
            lambda parameters, q: waypoint_violation(mpc, mpc.phase, q, parameters)
        )
        acting = intervention if INTERVENTION in request.interventions else None
        return PerfectTrackingWorld(q0, request.parameters, error, acting)

    def summarize(outcome: RunOutcome, world: World) -> dict:
        return {"task": task.target, **outcome.summary()}

    return Scenario(
        name=problem.name,
        description=(task.module.__doc__ or f"The task {problem.name}.") + "\n" + __doc__,
        interventions=interventions,
        default_interventions=interventions,
        duration_s=DURATION_S,
        controller=controller,
        world=world,
        sample_parameters=lambda rng: task.sample_parameters(rng, problem),
        summarize=summarize,
        kinematic_help="perfect tracking (required: a task module has no physics world)",
        plot_columns=(WAYPOINT_VIOLATION,) if task_error is not None else (),
        log_extra=_violation_column,
    )
