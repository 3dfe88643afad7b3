"""A point in R³ through a sequence of targets inside corridors (analytic test task).

The configuration is the point's position (three prismatic joints). Phase k asks the
point to be at target k; phases k ≥ 2 have a running constraint keeping the point within
``band`` of the segment from target k−1 to target k (a corridor), so moving a passed
target sideways makes the current phase's running constraint fail and the cycle
backtracks. Optional obstacle: a sphere the short path must avoid.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

import secmpc_casadi as sm

INITIAL_CONFIGURATION = np.zeros(3)
#: targets of the default scene, one per row [m].
DEFAULT_TARGETS = np.array([[1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [3.0, 0.0, 0.0]])
FAR_AWAY = np.array([0.0, 0.0, -100.0, 0.1])  # an obstacle parameter that never matters


def _target(s, k: int) -> ca.SX:
    return s.param("targets")[3 * (k - 1) : 3 * k]


def build(num_phases: int = 3, band: float = 0.1, obstacle: bool = False) -> sm.SequenceProblem:
    """The point task with ``num_phases`` targets, corridors of half width ``band``."""
    kinematics = sm.Kinematics.from_pinocchio(sm.point_robot_model(3))
    phases = []
    for k in range(1, num_phases + 1):
        reach = sm.equality(
            f"at_target_{k}", lambda s, k=k: sm.frames.position(s, "point") - _target(s, k)
        )
        running = []
        if k >= 2:
            running.append(
                sm.inequality(
                    f"in_corridor_{k}",
                    lambda s, k=k: (
                        sm.distances.point_segment(
                            sm.frames.position(s, "point"), _target(s, k - 1), _target(s, k)
                        )
                        - band
                    ),
                )
            )
        if obstacle:
            running.append(
                sm.inequality(
                    "avoid_obstacle",
                    lambda s: (
                        -sm.distances.sphere_sphere(
                            sm.frames.position(s, "point"),
                            0.0,
                            s.param("obstacle")[:3],
                            s.param("obstacle")[3],
                        )
                    ),
                    scope=sm.Scope.SHORT_PATH,
                )
            )
        phases.append(sm.Phase(f"target_{k}", (reach,), tuple(running)))
    parameters = [sm.Parameter("targets", 3 * num_phases, "target positions, stacked [m]")]
    if obstacle:
        parameters.append(sm.Parameter("obstacle", 4, "sphere centre x, y, z and radius [m]"))
    return sm.SequenceProblem(
        "point_sequence" + ("_obstacle" if obstacle else ""),
        kinematics,
        tuple(phases),
        parameters=tuple(parameters),
        home=INITIAL_CONFIGURATION,
    )


def sample_parameters(rng: np.random.Generator, num_phases: int = 3) -> dict:
    """Targets roughly along x with some spread."""
    targets = np.array([[float(k), 0.0, 0.0] for k in range(1, num_phases + 1)])
    return {"targets": (targets + rng.normal(0.0, 0.1, targets.shape)).ravel()}
