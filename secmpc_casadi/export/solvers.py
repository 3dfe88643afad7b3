"""The solvers a task needs, described for the C export.

:class:`TaskSolvers` builds the task's sub-problems with the options of a
:class:`~secmpc_casadi.cycle.SecMPC` (nothing is compiled): the waypoints NLP of every
phase count, the timing problem of every K = 1..num_phases and the short path. Each of
them becomes a :class:`SolverDescription`: its C name, its layouts, its constraint rows
and the bounds the library passes, all read from the sub-problem objects themselves.
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass, field

import numpy as np

from secmpc_casadi.nlp import NlpFamily
from secmpc_casadi.options import NlpSolverOptions, SolverBackend
from secmpc_casadi.problem import RowLabel, SequenceProblem
from secmpc_casadi.short_path import ShortPathSolver
from secmpc_casadi.timing import TimingProblem
from secmpc_casadi.vector_layout import VectorLayout
from secmpc_casadi.waypoints import WaypointsNlp


class SolverKind(enum.Enum):
    """Which sub-problem an exported solver solves."""

    WAYPOINTS = "waypoints"
    TIMING = "timing"
    TIMING_CLOSED_FORM = "timing_closed_form"
    SHORT_PATH = "short_path"


@dataclass(frozen=True)
class RowGroup:
    """Consecutive rows ``start:stop`` of g with one meaning.

    Attributes:
        start, stop: row range (``stop`` excluded).
        label: the constraint, e.g. ``"phase 2 waypoint: at_target_2"``.
        equality: φ = 0 (else φ ≤ 0).
        scale: g holds ``scale · φ``.
        phase: the phase whose rows these are (0: every phase).
        per_step: short path only: rows of the block at each step (the block holds N
            steps, step-major: step i's rows follow step i−1's).
        members: short path only: the constraints of one step, their ``start:stop``
            counted from the step's first row.
    """

    start: int
    stop: int
    label: str
    equality: bool
    scale: float
    phase: int
    per_step: int = 0
    members: tuple[RowGroup, ...] = ()


@dataclass(frozen=True)
class SolverDescription:
    """One exported solver, as the README and the header describe it.

    Attributes:
        name: C identifier (file stem, function name).
        kind: the sub-problem.
        title: one line, e.g. ``"waypoints x_2..x_4 (phases 2..4)"``.
        family: the transcription (``None`` for the closed-form timing).
        options: the solver settings it is generated with (``None``: closed form).
        best_tolerance: the ``best_tolerance`` the library passes ``_secmpc_limits``.
        parameters: layout of p, the task's parameters split by name.
        decision: layout of x.
        rows: the rows of g.
        row_labels, row_scales: per row of g.
        row_phases, row_steps: short path only, per row of g.
        lbx, ubx, lbg, ubg: constant bounds the library passes (``None`` where they
            depend on the call, e.g. τ_min or the phases of the short-path steps).
        constants: values compiled into the solver (weights), name → value.
        notes: further sentences for the README.
        link_flags: what the solver compiles and links with besides its own file (the
            QP solver DAQP's include path and static archive), as the library builds it.
    """

    name: str
    kind: SolverKind
    title: str
    family: NlpFamily | None
    options: NlpSolverOptions | None
    best_tolerance: float | None
    parameters: VectorLayout
    decision: VectorLayout
    rows: tuple[RowGroup, ...] = ()
    row_labels: tuple[RowLabel, ...] = ()
    row_scales: np.ndarray = field(default_factory=lambda: np.zeros(0))
    row_phases: np.ndarray | None = None
    row_steps: np.ndarray | None = None
    lbx: np.ndarray | None = None
    ubx: np.ndarray | None = None
    lbg: np.ndarray | None = None
    ubg: np.ndarray | None = None
    constants: tuple[tuple[str, str], ...] = ()
    notes: tuple[str, ...] = ()
    link_flags: tuple[str, ...] = ()

    @property
    def nx(self) -> int:
        return self.decision.size

    @property
    def np(self) -> int:
        return self.parameters.size

    @property
    def ng(self) -> int:
        return 0 if self.family is None else self.family.ng

    @property
    def row_equality(self) -> np.ndarray:
        return np.array([label.equality for label in self.row_labels], dtype=bool)


def generated(options: NlpSolverOptions) -> NlpSolverOptions:
    """``options`` as the generated SQP: the export writes C for that backend only."""
    return dataclasses.replace(options, backend=SolverBackend.SQP_GENERATED)


class TaskSolvers:
    """The sub-problems of ``problem`` with the cycle's options, built uncompiled.

    Args:
        problem: the task.
        options: the cycle options whose solvers are exported (a
            :class:`~secmpc_casadi.cycle.SecMPCOptions`): the warm-start solver of each
            sub-problem (the one on the control path) is the exported one.
    """

    def __init__(self, problem: SequenceProblem, options) -> None:
        self.problem = problem
        self.options = options
        self.waypoints: dict[int, WaypointsNlp] = {
            phase: WaypointsNlp(problem, phase, options.waypoints, build_solver=False)
            for phase in range(1, problem.num_phases + 1)
        }
        self.timing: dict[int, TimingProblem] = {
            count: TimingProblem(count, problem.nq, options.timing, build_solver=False)
            for count in range(1, problem.num_phases + 1)
        }
        self.short_path = ShortPathSolver(problem, options.short_path, build_solver=False)

    def descriptions(self) -> list[SolverDescription]:
        """Every exported solver: waypoints (most phases first), timing (K = 1..K),
        short path. Timing problems that the library solves with IPOPT (limits with
        several pieces per interval) are left out."""
        items = [self.describe_waypoints(phase) for phase in sorted(self.waypoints)]
        for count in sorted(self.timing):
            timing = self.timing[count]
            if timing.closed_form:
                items.append(self.describe_closed_form(timing))
            elif not timing.solved_by_ipopt:
                items.append(self.describe_timing(timing))
        items.append(self.describe_short_path())
        return items

    def describe_waypoints(self, phase: int) -> SolverDescription:
        nlp = self.waypoints[phase]
        K = self.problem.num_phases
        options = self.options.waypoints
        weights = self.problem.dof_proximal_weights(options.dof_proximal_weight)
        constants = (
            ("w_h (home_weight)", repr(options.home_weight)),
            ("w_d (dof proximal weights, per dof entry)", repr(weights.tolist())),
            (
                "w_q passed for warm solves (waypoint_proximal_weight)",
                repr(options.waypoint_proximal_weight),
            ),
        )
        entries = []
        for dof in self.problem.dofs:
            entries += [f"{dof.name}[{i}]" if dof.size > 1 else dof.name for i in range(dof.size)]
        shared = [entries[i] for i in nlp.shared_dof_indices]
        local = [entries[i] for i in nlp.local_dof_indices]
        note = (
            f"`shared_dofs` holds the manipulation dof entries {shared or '(none)'}; each "
            f"row of `local_dofs` holds {local or '(none)'} of one waypoint."
        )
        return SolverDescription(
            name=nlp.name,
            kind=SolverKind.WAYPOINTS,
            title=(
                f"waypoints x_{phase}..x_{K} (phases {phase}..{K})"
                if nlp.count > 1
                else f"waypoint x_{K} (phase {K})"
            ),
            family=nlp.family,
            options=generated(options.solver),
            best_tolerance=options.solver.tolerance,
            parameters=nlp.parameter_layout(),
            decision=nlp.decision_layout(),
            rows=_label_groups(nlp.labels),
            row_labels=nlp.labels,
            row_scales=nlp.row_scales,
            lbx=nlp.lbx,
            ubx=nlp.ubx,
            lbg=nlp.lbg,
            ubg=nlp.ubg,
            constants=constants,
            notes=(note,),
            link_flags=nlp.family.link_flags(options.solver),
        )

    def describe_timing(self, timing: TimingProblem) -> SolverDescription:
        options = generated(timing.solver_options)
        ng = timing.num_constraints
        notes = ()
        if "max_velocity" in timing.limits:
            notes = (
                "The velocity rows of the first piece bound it by max(max_velocity, |v0|) "
                "per dof: a measured start above the limit may not be made worse.",
            )
        return SolverDescription(
            name=timing.name,
            kind=SolverKind.TIMING,
            title=f"timing of K = {timing.num_waypoints} waypoints in d = {timing.dimension}",
            family=timing.family,
            options=options,
            best_tolerance=options.tolerance,
            parameters=timing.parameter_layout(),
            decision=timing.decision_layout(),
            rows=_piece_groups(timing) if ng else (),
            lbg=np.full(ng, -np.inf),
            ubg=np.zeros(ng),
            notes=notes,
            link_flags=timing.family.link_flags(options),
        )

    def describe_closed_form(self, timing: TimingProblem) -> SolverDescription:
        return SolverDescription(
            name=timing.name,
            kind=SolverKind.TIMING_CLOSED_FORM,
            title=f"timing of K = 1 waypoint in d = {timing.dimension}, in closed form",
            family=None,
            options=None,
            best_tolerance=None,
            parameters=timing.parameter_layout(),
            decision=timing.decision_layout(),
        )

    def describe_short_path(self) -> SolverDescription:
        path = self.short_path
        options = self.options.short_path
        constants = (
            ("N (steps)", repr(options.num_steps)),
            ("Δ (step_s) [s]", repr(options.step_s)),
            ("α (acceleration_weight)", repr(options.acceleration_weight)),
            ("w_h (home_weight)", repr(options.home_weight)),
            ("reference_acceleration", repr(options.reference_acceleration)),
        )
        return SolverDescription(
            name=path.name,
            kind=SolverKind.SHORT_PATH,
            title=(
                f"short path over H = {options.horizon_s} s in N = {options.num_steps} "
                f"steps of {options.step_s} s"
            ),
            family=path.family,
            options=generated(options.solver),
            best_tolerance=options.acceptable_violation,
            parameters=path.parameter_layout(),
            decision=path.decision_layout(),
            rows=_step_groups(path.labels, path.row_phases, path.row_steps),
            row_labels=path.labels,
            row_scales=path.row_scales,
            row_phases=path.row_phases,
            row_steps=path.row_steps,
            lbx=path.lbx,
            ubx=path.ubx,
            constants=constants,
            link_flags=path.family.link_flags(options.solver),
        )


def _label_groups(labels: tuple[RowLabel, ...]) -> tuple[RowGroup, ...]:
    """Runs of equal labels."""
    groups: list[RowGroup] = []
    start = 0
    for index in range(1, len(labels) + 1):
        if index == len(labels) or labels[index] != labels[start]:
            label = labels[start]
            groups.append(
                RowGroup(start, index, str(label), label.equality, label.scale, label.phase)
            )
            start = index
    return tuple(groups)


def _step_groups(
    labels: tuple[RowLabel, ...], phases: np.ndarray, steps: np.ndarray
) -> tuple[RowGroup, ...]:
    """One group per phase block of the short path: its rows repeat the same
    constraints at every step (the first step's labels describe them)."""
    groups: list[RowGroup] = []
    start = 0
    for index in range(1, len(labels) + 1):
        if index == len(labels) or phases[index] != phases[start]:
            block_steps = steps[start:index]
            per_step = int(np.sum(block_steps == block_steps[0]))
            members = _label_groups(labels[start : start + per_step])
            where = f"phase {phases[start]}" if phases[start] else "every phase"
            names = ", ".join(member.label.split(": ", 1)[-1] for member in members)
            groups.append(
                RowGroup(
                    start,
                    index,
                    f"{where} running (short path): {names}",
                    all(member.equality for member in members),
                    members[0].scale,
                    int(phases[start]),
                    per_step,
                    members,
                )
            )
            start = index
    return tuple(groups)


def _piece_groups(timing: TimingProblem) -> tuple[RowGroup, ...]:
    """The limit rows: the same blocks of d rows for each of the K pieces, piece-major."""
    d = timing.dimension
    members = tuple(
        RowGroup(i * d, (i + 1) * d, name, False, 1.0, 0)
        for i, name in enumerate(timing.limit_row_names)
    )
    per_piece = len(members) * d
    return (
        RowGroup(
            0,
            timing.num_constraints,
            "limits of each piece k = 1..K (x_{k−1} → x_k), g ≤ 0",
            False,
            1.0,
            0,
            per_piece,
            members,
        ),
    )
