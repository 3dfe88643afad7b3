"""secmpc-casadi: Sequence-of-Constraints MPC with CasADi-generated solvers.

The public names live here, so that a task file and a control loop need one import::

    import secmpc_casadi as sm

    problem = sm.SequenceProblem("reach", sm.Kinematics.from_urdf(sm.example_robot_urdf("ur5")),
                                 phases=[sm.Phase("touch", [sm.equality("at", lambda s: ...)])])
    mpc = sm.SecMPC(problem)

The scenarios, tasks and benchmarks of the paper are the subpackages
:mod:`secmpc_casadi.problems`, :mod:`secmpc_casadi.sims` and
:mod:`secmpc_casadi.benchmarks`; the core never imports them.
"""

from secmpc_casadi.collision import CollisionModel, Sphere
from secmpc_casadi.constraints import Constraint, ConstraintKind, Scope, equality, inequality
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
from secmpc_casadi.robots import available_robots, example_robot_urdf
from secmpc_casadi.short_path import ShortPathOptions, ShortPathResult, ShortPathSolver
from secmpc_casadi.splines import CubicSpline
from secmpc_casadi.symbols import Role, Symbols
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
    "distances",
    "equality",
    "example_robot_urdf",
    "export_c",
    "frames",
    "geometry",
    "inequality",
    "joint_limits",
]
