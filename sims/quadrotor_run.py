"""``secmpc run quadrotor_gates``: fly through a cycle of gates, indefinitely.

SecMPC plans the position of the hector quadrotor (never-done timing MPC; the gates
roll after each passage). Without ``--kinematic``, MuJoCo simulates the rigid body
(mass and inertia from the URDF) driven by four rotor thrust actuators (each a force
along the body z axis at the end of an arm, with a reaction torque about it), and a
geometric tracking controller on SE(3) (Lee, Leok, McClamroch 2010) turns the short
path's position, velocity and acceleration into thrust and attitude, then rotor
forces. ``--kinematic`` tracks the path exactly.

A gate counts as passed when the vehicle crosses its plane inside the opening and as a
miss when it crosses outside (``gates_passed``, ``gate_misses`` in the JSON).

Interventions (``--interventions none|default|all`` or a list): ``displace_gate``, 0.5 s
into the approach of the second gate: that gate moves 30 cm sideways and turns 0.3 rad.
``default`` and ``all`` are that one.
"""

from __future__ import annotations

import argparse

import numpy as np

from problems import quadrotor_gates
from secmpc_casadi.cycle import SecMPC, SecMPCOptions
from secmpc_casadi.features import geometry
from secmpc_casadi.options import NlpSolverOptions, SolverBackend
from secmpc_casadi.short_path import ShortPathOptions
from secmpc_casadi.timing import TimingOptions
from secmpc_casadi.timing_mpc import TimingMPCOptions
from sims import harness
from sims.harness import run_loop
from sims.mujoco_scene import RendersFront

INTERVENTIONS = ("displace_gate",)
DEFAULT_INTERVENTIONS = ("displace_gate",)
GRAVITY = 9.81
ARM = 0.22  # rotor distance from the centre [m]
TORQUE_PER_THRUST = 0.016  # rotor reaction torque per newton of thrust [m]


def parse_interventions(value: str) -> tuple[str, ...]:
    """``none``, ``default``, ``all`` or a comma-separated list of intervention names."""
    return harness.parse_interventions(value, INTERVENTIONS, DEFAULT_INTERVENTIONS)


def gates_options() -> SecMPCOptions:
    """Never-done sequence through the rolling gates, flown faster than the arm tasks
    (α = 0.05: about 2 m/s between gates); a gate counts within 5 cm."""
    # Bending around a displaced gate's bars needs more SQP iterations than the defaults
    # allow (with them, 6 of 10 seeds passed the displaced gate): 10 SQP iterations of
    # up to 50 QP iterations, an IPOPT retry of up to 200, paths feasible to 0.1 mm.
    short_path = ShortPathOptions(
        solver=NlpSolverOptions(
            max_iterations=10, tolerance=1e-8, qp_max_iterations=50, objective_hessian=True
        ),
        retry_solver=NlpSolverOptions(
            backend=SolverBackend.IPOPT, max_iterations=200, tolerance=1e-8
        ),
        acceptable_violation=1e-4,
    )
    return SecMPCOptions(
        short_path=short_path,
        timing=TimingMPCOptions(timing=TimingOptions(ctrl_cost=0.05), never_done=True),
        waypoint_tolerance=0.05,
        cyclic_parameters={"gates": 4},
    )


class GateCounter:
    """Counts passages and misses of the gate planes along the flown path."""

    def __init__(self, scene: quadrotor_gates.GatesScene) -> None:
        self.scene = scene
        self.passed = 0
        self.missed = 0
        self.lap_times: list[float] = []
        self._previous: np.ndarray | None = None
        self._last_crossing: dict[int, float] = {}  # gate → time of its last crossing

    def update(self, position: np.ndarray, gates: np.ndarray, time: float) -> None:
        if self._previous is not None:
            for index, gate in enumerate(gates):
                normal = np.asarray(geometry.yaw_rotation(gate[3]))
                before = normal.T @ (self._previous - gate[:3])
                after = normal.T @ (position - gate[:3])
                recent = time - self._last_crossing.get(index, -np.inf) < 1.0
                if before[0] < 0 <= after[0] and not recent:  # one count per passage
                    self._last_crossing[index] = time
                    inside = max(abs(after[1]), abs(after[2])) <= self.scene.opening_half
                    near = np.linalg.norm(after[1:]) < 3 * self.scene.opening_half
                    if inside:
                        self.passed += 1
                        if self.passed % len(gates) == 0:
                            self.lap_times.append(time)
                    elif near:
                        self.missed += 1
        self._previous = position.copy()


class QuadrotorWorld(RendersFront):
    """Gates, the interventions, and the vehicle (kinematic or MuJoCo; ``render()`` in
    MuJoCo mode)."""

    def __init__(self, scene, parameters, interventions, rng, kinematic: bool) -> None:
        self.scene = scene
        self.gates = np.asarray(parameters["gates"], dtype=float).reshape(-1, 4)
        self.pending = list(interventions)
        self.rng = rng
        self.kinematic = kinematic
        self.counter = GateCounter(scene)
        self._position = quadrotor_gates.INITIAL_CONFIGURATION.copy()
        self._approach_started: float | None = None
        if not kinematic:
            self._setup_mujoco()

    noise = 0.0  # std of measured gate positions [m] (yaw 10×)

    def measure(self, time: float) -> dict:
        gates = self.gates.copy()
        if self.noise > 0:
            gates += self.rng.normal(0.0, [self.noise] * 3 + [10 * self.noise], gates.shape)
        return {"gates": gates.ravel()}

    def intervene(self, time: float, mpc: SecMPC) -> list[dict]:
        if "displace_gate" not in self.pending or mpc.timing.passed < 1:
            return []
        if self._approach_started is None:
            self._approach_started = time
        if time - self._approach_started < 0.5:
            return []
        self.pending.remove("displace_gate")
        index = mpc.timing.passed % len(self.gates)  # the gate being approached
        rotation = np.asarray(geometry.yaw_rotation(self.gates[index, 3]))
        self.gates[index, :3] += 0.3 * self.rng.choice([-1.0, 1.0]) * rotation[:, 1]
        self.gates[index, 3] += 0.3
        if not self.kinematic:
            from sims.mujoco_scene import yaw_quaternion

            mocap = self.model.body(f"gate{index}").mocapid[0]
            self.data.mocap_pos[mocap] = self.gates[index, :3]
            self.data.mocap_quat[mocap] = yaw_quaternion(self.gates[index, 3])
        return [{"time": time, "kind": "displace_gate", "gate": int(index)}]

    def advance(self, time: float, path, duration: float):
        if self.kinematic:
            end = time + duration
            for i in range(1, 11):
                t = time + duration * i / 10
                self.counter.update(path.position(t), self.gates, t)
            self._position = path.position(end)
            return self._position, path.velocity(end)
        return self._advance_mujoco(time, path, duration)

    def task_error(self) -> float:
        """Gates missed so far."""
        return float(self.counter.missed)

    def task_holds(self) -> bool:
        return False  # never done: the run lasts its duration

    # -- MuJoCo vehicle ------------------------------------------------------------------
    def _setup_mujoco(self) -> None:
        import mujoco

        from sims.mujoco_scene import quadrotor_model

        self.model = quadrotor_model(self.scene, self.gates)
        self.data = mujoco.MjData(self.model)
        self._mujoco = mujoco
        self.data.qpos[:3] = self._position
        self.data.qpos[3:7] = [1, 0, 0, 0]
        mujoco.mj_forward(self.model, self.data)
        self.mass = float(self.model.body("base_link").mass[0])
        self.inertia = np.array(self.model.body("base_link").inertia)  # principal, body axes
        # rotors at (±ARM, 0), (0, ±ARM): [thrust, Mx, My, Mz] = mix @ f
        self.mix = np.array(
            [
                [1, 1, 1, 1],
                [0, ARM, 0, -ARM],
                [-ARM, 0, ARM, 0],
                [TORQUE_PER_THRUST, -TORQUE_PER_THRUST, TORQUE_PER_THRUST, -TORQUE_PER_THRUST],
            ]
        )

    def _advance_mujoco(self, time: float, path, duration: float):
        mujoco, data = self._mujoco, self.data
        steps = max(1, round(duration / self.model.opt.timestep))
        for step in range(steps):
            t = time + step * self.model.opt.timestep
            data.ctrl[:] = self._rotor_forces(
                path.position(t), path.velocity(t), path.acceleration(t)
            )
            mujoco.mj_step(self.model, data)
            self.counter.update(data.qpos[:3].copy(), self.gates, t)
        return data.qpos[:3].copy(), data.qvel[:3].copy()

    def _rotor_forces(self, p_ref, v_ref, a_ref) -> np.ndarray:
        """Geometric tracking control (position loop → desired attitude → moments)."""
        data = self.data
        position, velocity = data.qpos[:3], data.qvel[:3]
        rotation = np.empty(9)
        self._mujoco.mju_quat2Mat(rotation, data.qpos[3:7])
        rotation = rotation.reshape(3, 3)
        omega = data.qvel[3:6]  # body-frame angular velocity of the free joint
        force = self.mass * (
            a_ref + [0, 0, GRAVITY] + 6.0 * (p_ref - position) + 4.0 * (v_ref - velocity)
        )
        b3 = force / max(np.linalg.norm(force), 1e-6)
        heading = np.array([1.0, 0.0, 0.0])
        b2 = np.cross(b3, heading)
        b2 /= np.linalg.norm(b2)
        desired = np.column_stack([np.cross(b2, b3), b2, b3])
        error = desired.T @ rotation - rotation.T @ desired
        e_rotation = 0.5 * np.array([error[2, 1], error[0, 2], error[1, 0]])
        # Attitude loop at ω_n = 20 rad/s, critically damped; position loop at ~2.4 rad/s.
        moments = (
            -400.0 * self.inertia * e_rotation
            - 40.0 * self.inertia * omega
            + np.cross(omega, self.inertia * omega)
        )
        thrust = float(force @ rotation[:, 2])
        rotors = np.linalg.solve(self.mix, np.array([thrust, *moments]))
        return np.clip(rotors, 0.0, 4 * self.mass * GRAVITY / 4 * 2.5)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``secmpc run quadrotor_gates``."""
    harness.add_run_arguments(parser, INTERVENTIONS, 20.0, "perfect tracking")


def run_gates(
    seed=0,
    interventions=DEFAULT_INTERVENTIONS,
    duration=20.0,
    kinematic=False,
    mpc=None,
    verbose=False,
    latency=False,
    noise=0.0,
    video_every=0,
):
    """One flight; returns the outcome, the controller and the world."""
    scene = quadrotor_gates.GatesScene()
    if mpc is None:
        mpc = SecMPC(quadrotor_gates.build(scene), gates_options())
        mpc.prepare()
    mpc.reset()
    rng = np.random.default_rng(seed)
    parameters = quadrotor_gates.sample_parameters(rng, scene)
    world = QuadrotorWorld(scene, parameters, interventions, rng, kinematic)
    world.noise = noise
    outcome = run_loop(
        mpc,
        world,
        quadrotor_gates.INITIAL_CONFIGURATION,
        duration,
        verbose=verbose,
        latency=latency and not kinematic,
        video_every=video_every,
    )

    return outcome, mpc, world


def flight_summary(outcome, world) -> dict:
    """The run summary of an endless task: success means no gate missed and at least
    one lap flown; ``completion_time`` is when the first lap was complete."""
    summary = outcome.summary()
    laps = world.counter.passed / len(world.gates)
    first_lap = world.counter.lap_times[0] if world.counter.lap_times else None
    summary.update(
        scenario="quadrotor_gates",
        success=world.counter.missed == 0 and laps >= 1,
        completion_time=first_lap,
        gates_passed=world.counter.passed,
        gate_misses=world.counter.missed,
        final_task_error=float(world.counter.missed),
    )
    return summary


def run(args: argparse.Namespace) -> dict:
    """Fly, print a one-screen summary, write plot/log/JSON on request."""
    interventions = parse_interventions(args.interventions)
    outcome, _, world = run_gates(
        args.seed,
        interventions,
        args.duration,
        args.kinematic,
        **harness.run_options(args),
    )
    summary = {"seed": args.seed, "kinematic": args.kinematic, **flight_summary(outcome, world)}
    harness.write_outputs(args, summary, outcome, None)
    return summary
