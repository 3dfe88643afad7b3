"""The UR5 carries a tray level: its tool stays pointing down between three stations.

Phase 1 brings the tool flange ``tool0`` to the first station pointing down. Phases 2
and 3 carry the tray to the next stations with the tool's pose held by a running
constraint: the tool z axis within ``LEVEL_TOLERANCE`` of vertical (four inequality
rows, imposed at every step of the short path and monitored at the measured state), and
the tool at least ``CLEARANCE_M`` above the table. A carry that tips the tray makes the
cycle go back to the station before.

    secmpc run examples/tasks/level_tray.py --kinematic --plot out/tray.png
"""

import casadi as ca
import numpy as np

import secmpc_casadi as sm

TOOL = "tool0"
INITIAL_CONFIGURATION = np.array([0.0, -1.571, 1.571, -1.571, -1.571, 0.0])
LEVEL_TOLERANCE = 0.05  # largest horizontal component of the tool z axis (about 3°)
CLEARANCE_M = 0.08
NUM_STATIONS = 3
KINEMATICS = sm.Kinematics.from_urdf(sm.example_robot_urdf("ur5"))


def build() -> sm.SequenceProblem:
    """Three stations; the carries between them keep the tray level."""
    pointing_down = sm.equality("tool_points_down", lambda s: sm.frames.axis(s, TOOL, "z")[:2])
    not_upside_down = sm.inequality(
        "tool_not_upside_down", lambda s: sm.frames.axis(s, TOOL, "z")[2] + 0.5
    )

    def level(s) -> ca.SX:
        horizontal = sm.frames.axis(s, TOOL, "z")[:2]
        return ca.vertcat(horizontal - LEVEL_TOLERANCE, -horizontal - LEVEL_TOLERANCE)

    tray_level = sm.inequality("tray_level", level)
    clear_of_table = sm.inequality(
        "tray_above_table", lambda s: CLEARANCE_M - sm.frames.position(s, TOOL)[2]
    )
    phases = []
    for k in range(NUM_STATIONS):
        at_station = sm.equality(
            f"tool_at_station_{k + 1}",
            lambda s, k=k: sm.frames.position(s, TOOL) - s.param("stations")[3 * k : 3 * k + 3],
        )
        running = (tray_level, clear_of_table) if k else ()
        name = "pick_up" if k == 0 else f"carry_{k}"
        phases.append(sm.Phase(name, (at_station, pointing_down, not_upside_down), running))
    return sm.SequenceProblem(
        "level_tray",
        KINEMATICS,
        phases,
        parameters=(sm.Parameter("stations", 3 * NUM_STATIONS, "x, y, z of each station [m]"),),
        home=INITIAL_CONFIGURATION,
    )


def sample_parameters(rng: np.random.Generator) -> dict:
    """Stations 0.3–0.6 m in front, ±0.4 m to the side, 0.12–0.3 m up."""
    stations = np.column_stack(
        [
            rng.uniform(0.3, 0.6, NUM_STATIONS),
            rng.uniform(-0.4, 0.4, NUM_STATIONS),
            rng.uniform(0.12, 0.3, NUM_STATIONS),
        ]
    )
    return {"stations": stations.ravel()}


def task_error(parameters, q) -> float:
    """Distance of the tool from the last station [m]."""
    last = np.asarray(parameters["stations"])[-3:]
    return float(np.linalg.norm(KINEMATICS.frame_position(TOOL, q) - last))
