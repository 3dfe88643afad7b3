"""secmpc-casadi: Sequence-of-Constraints MPC with CasADi-generated solvers.

The public names live here, so that a task file and a control loop need one import::

    import secmpc_casadi as sm

    problem = sm.SequenceProblem("reach", sm.Kinematics.from_urdf(sm.example_robot_urdf("ur5")),
                                 phases=[sm.Phase("touch", [sm.equality("at", lambda s: ...)])])
    mpc = sm.SecMPC(problem)

A task file needs nothing else (``casadi`` and ``numpy`` aside): the problem's pieces
(:class:`SequenceProblem`, :class:`Phase`, :class:`Parameter`, :class:`ManipulationDof`,
:class:`GripperAction`, :func:`equality`, :func:`inequality`, :class:`Scope`), the
feature modules :mod:`frames`, :mod:`geometry`, :mod:`distances` and the features
:func:`constancy` and :func:`joint_limits`, the robots (:class:`Kinematics`,
:func:`example_robot_urdf`, :func:`point_robot_model`, :class:`CollisionModel`) and the
controller (:class:`SecMPC`, :class:`SecMPCOptions`). :func:`load_task_module` reads a
task file as the command line does.

The scenarios, tasks and benchmarks of the paper are the subpackages
:mod:`secmpc_casadi.problems`, :mod:`secmpc_casadi.sims` and
:mod:`secmpc_casadi.benchmarks`; the core never imports them.
"""

from secmpc_casadi.collision import CollisionModel, Sphere
from secmpc_casadi.constraints import (
    Constraint,
    ConstraintKind,
    Cost,
    Scope,
    cost,
    equality,
    inequality,
)
from secmpc_casadi.cycle import SecMPC, SecMPCOptions
from secmpc_casadi.cycle_log import CycleLog
from secmpc_casadi.cycle_report import CycleEvent, CycleReport, CycleStatus, SubProblemReport
from secmpc_casadi.exceptions import (
    CodegenError,
    InvalidFrameError,
    InvalidInputError,
    InvalidOptionError,
    SecMPCError,
    UnsupportedJointError,
    UntrustedLibraryError,
)
from secmpc_casadi.export import ExportManifest, export_c
from secmpc_casadi.features import constancy, distances, frames, geometry, joint_limits
from secmpc_casadi.heap import frozen_heap
from secmpc_casadi.kinematics import Kinematics, RootJoint
from secmpc_casadi.nlp import SolverStatus
from secmpc_casadi.options import (
    NlpSolverOptions,
    OptimizationLevel,
    QpSolver,
    SolverBackend,
)
from secmpc_casadi.phase_sequence import PhaseSequence, Transition
from secmpc_casadi.problem import (
    GripperAction,
    ManipulationDof,
    Parameter,
    Phase,
    SequenceProblem,
)
from secmpc_casadi.robots import available_robots, example_robot_urdf, point_robot_model
from secmpc_casadi.short_path import ShortPathOptions, ShortPathResult, ShortPathSolver
from secmpc_casadi.splines import CubicSpline
from secmpc_casadi.symbols import Role, Symbols
from secmpc_casadi.task_module import TaskModule, load_task_module
from secmpc_casadi.timing import TimingOptions, TimingProblem, TimingResult
from secmpc_casadi.timing_mpc import TimingEvent, TimingMPC, TimingMPCOptions, TimingMPCReport
from secmpc_casadi.timing_plan import BacktrackTiming, CutoffReference, TimingPlan
from secmpc_casadi.vector_layout import VectorBlock, VectorLayout
from secmpc_casadi.waypoints import WaypointsOptions, WaypointsResult, WaypointsSolver

__version__ = "0.1.0"

__all__ = [
    "BacktrackTiming",
    "CodegenError",
    "CollisionModel",
    "Constraint",
    "ConstraintKind",
    "Cost",
    "CubicSpline",
    "CutoffReference",
    "CycleEvent",
    "CycleLog",
    "CycleReport",
    "CycleStatus",
    "GripperAction",
    "ExportManifest",
    "InvalidFrameError",
    "InvalidInputError",
    "InvalidOptionError",
    "Kinematics",
    "ManipulationDof",
    "NlpSolverOptions",
    "OptimizationLevel",
    "Parameter",
    "Phase",
    "PhaseSequence",
    "QpSolver",
    "Role",
    "RootJoint",
    "Scope",
    "SecMPC",
    "SecMPCError",
    "SecMPCOptions",
    "SequenceProblem",
    "ShortPathOptions",
    "ShortPathResult",
    "ShortPathSolver",
    "SolverBackend",
    "SolverStatus",
    "Sphere",
    "SubProblemReport",
    "Symbols",
    "TaskModule",
    "TimingEvent",
    "TimingMPC",
    "TimingMPCOptions",
    "TimingMPCReport",
    "TimingOptions",
    "TimingPlan",
    "TimingProblem",
    "TimingResult",
    "Transition",
    "UnsupportedJointError",
    "UntrustedLibraryError",
    "VectorBlock",
    "VectorLayout",
    "WaypointsOptions",
    "WaypointsResult",
    "WaypointsSolver",
    "__version__",
    "available_robots",
    "constancy",
    "cost",
    "distances",
    "equality",
    "example_robot_urdf",
    "export_c",
    "frames",
    "frozen_heap",
    "geometry",
    "inequality",
    "joint_limits",
    "load_task_module",
    "point_robot_model",
]
