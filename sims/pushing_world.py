"""The pushing scene's experimenter, task check and kinematic world.

:class:`PushingExperimenter` holds the scripted interventions and the task check shared
by both pushing worlds; :class:`KinematicPushingWorld` is the world of ``--kinematic``:
a perfectly tracked robot and a quasi-static box with sticking contact. When the stick
tip (a sphere) moves into the red box, the box translates along the tip's motion until
the tip is clear (a tip at rest pushes it straight out); the green box stops it, and
the box does not rotate in this model. The MuJoCo world is
:class:`~secmpc_casadi.sims.pushing_mujoco.MujocoPushingWorld`.

Interventions (``--interventions none|default|all`` or a comma-separated list); the
times, phases and distances marked *drawn* come from the run's seed:

- ``move_red_box``, 0.4 s into the first push: the red box jumps 6 cm sideways (to the
  side where it stays 2 cm clear of the green box) and turns by 0.4 rad, so the push
  fails and the sequence must re-initiate;
- ``move_green_box``, 3 s in: the target moves by 10 cm;
- ``obstacle``, 1 s in: a sphere of 4 cm radius appears where the middle of the stick
  will be 0.6 s later (or 0.8, 1.0, 1.2 s, where it is 8 cm clear of the robot), for
  3 s;
- ``push_arm``, 1.5 s in (later, once the stick is 15 cm clear of the obstacles): the
  experimenter shoves the hand sideways with 40 N for 0.6 s
  (in ``--kinematic`` mode: the state jumps by 0.1 rad on two joints);
- ``replace_red_box`` and ``replace_green_box``, each at any phase (the phase 1–4 and a
  delay of 0.1–0.5 s after the cycle first reaches it are drawn): the box is picked up
  and put down elsewhere, moved by 5–10 cm (red) or 8–12 cm (green) and turned by
  0.2–0.6 rad, where the task stays feasible (centres 17–35 cm apart, room behind the
  red box for the approach);
- ``hold_arm``, at a drawn time 1–4 s in: the experimenter holds the hand where it is
  for 2 s (a stiff spring-damper to the world on the hand, 10 kN/m, at most 200 N; in
  ``--kinematic`` mode the robot stands still for 2 s);
- ``obstacle_stick``, at a drawn time 1–3 s in: a stick (a capsule of 1.5 cm radius and
  40 cm length) is held horizontally across the path of the middle of the pushing
  stick, through where it would be 1 s later (or 1.2 or 0.8 s, where it is 8 cm clear
  of the robot), for 3 s.

An object is only put where it is clear of the robot (3 cm) and of the other objects;
when no such place is drawn, the intervention waits for a later cycle. ``default`` is
``move_red_box``; ``all`` is every one.
"""

from __future__ import annotations

import math

import numpy as np

from secmpc_casadi.cycle_report import CycleReport
from secmpc_casadi.exceptions import InvalidInputError
from secmpc_casadi.features import distances, geometry
from secmpc_casadi.problems import pushing
from secmpc_casadi.sims.interventions import PhaseClock, moved_pose, stick_across
from secmpc_casadi.sims.world import Command, Measurement

INTERVENTIONS = (
    "move_red_box",
    "move_green_box",
    "obstacle",
    "push_arm",
    "replace_red_box",
    "replace_green_box",
    "hold_arm",
    "obstacle_stick",
)
DEFAULT_INTERVENTIONS = ("move_red_box",)
PUSH_PHASE = 4
STICK_LENGTH, STICK_RADIUS = 0.4, 0.015  # the obstacle stick [m]
STICK_HELD_S = 3.0  # how long the obstacle stick stays [s]
STICK_LEAD_S = (1.0, 1.2, 0.8)  # where along the path it may be put [s ahead]
OBSTACLE_RADIUS, OBSTACLE_HELD_S = 0.04, 3.0  # the obstacle sphere [m], how long [s]
OBSTACLE_LEAD_S = (0.6, 0.8, 1.0, 1.2)  # where along the path it may be put [s ahead]
OBSTACLE_ROBOT_CLEARANCE = 0.08  # how far from the robot it is put [m]
PUSH_CLEARANCE = 0.15  # the arm is shoved only this far from the obstacles [m]
STICK_ROBOT_CLEARANCE = 0.08  # how far from the robot it is put [m]
HOLD_S = 2.0  # how long the arm is held [s]


def box_distance(point: np.ndarray, box: np.ndarray, half: float) -> float:
    """Signed distance of a point to a yawed cube (x, y, z, yaw) with half width ``half``."""
    rotation = np.asarray(geometry.yaw_rotation(box[3]))
    local = np.abs(rotation.T @ (point - box[:3])) - half
    return float(np.linalg.norm(np.maximum(local, 0.0)) + min(local.max(), 0.0))


def _square_corners(pose: np.ndarray, half: float) -> np.ndarray:
    rotation = np.asarray(geometry.yaw_rotation(pose[3]))[:2, :2]
    unit = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=float) * half
    return pose[:2] + unit @ rotation.T


def square_gap(a: np.ndarray, half_a: float, b: np.ndarray, half_b: float) -> float:
    """Distance between two yawed squares (x, y, ·, yaw) in the plane [m]; when they
    overlap, minus the smallest separating-axis penetration."""
    corners = (_square_corners(a, half_a), _square_corners(b, half_b))
    axes = []
    for pose in (a, b):
        rotation = np.asarray(geometry.yaw_rotation(pose[3]))[:2, :2]
        axes.extend(rotation.T)
    overlaps = []
    for axis in axes:
        pa, pb = corners[0] @ axis, corners[1] @ axis
        overlaps.append(min(pa.max(), pb.max()) - max(pa.min(), pb.min()))
    if min(overlaps) > 0:  # overlapping on every axis: they intersect
        return -float(min(overlaps))
    gap = np.inf
    for points, other in ((corners[0], corners[1]), (corners[1], corners[0])):
        for point in points:
            for i in range(4):
                start, end = other[i], other[(i + 1) % 4]
                edge = end - start
                t = np.clip((point - start) @ edge / (edge @ edge), 0.0, 1.0)
                gap = min(gap, float(np.linalg.norm(point - start - t * edge)))
    return gap


def feasible_layout(red: np.ndarray, green: np.ndarray) -> bool:
    """Whether a replaced box leaves a pushing task like the sampled ones: the red box
    within reach, the centres 17–35 cm apart (not yet touching), and room behind the red
    box for the approach (as :func:`~secmpc_casadi.problems.pushing.sample_parameters`)."""
    offset = green[:2] - red[:2]
    distance = float(np.linalg.norm(offset))
    behind = red[:2] - 0.15 * offset / max(distance, 1e-9)
    return (
        0.45 <= red[0] <= 0.6  # the sampled range: beyond it (0.62 m, pushed back
        and abs(red[1]) <= 0.15  # towards the robot) a cold solve found no waypoints
        and 0.35 <= green[0] <= 0.75
        and abs(green[1]) <= 0.3
        and 0.17 <= distance <= 0.35
        and behind[0] >= 0.3
    )


class PushingExperimenter:
    """The scripted interventions and the task check, shared by the pushing worlds.

    A world subclass provides ``red``, ``green`` (x, y, z, yaw), ``obstacle`` (x, y, z,
    radius) and ``obstacle_stick`` (a, b, radius) arrays, readable and assignable,
    :meth:`push_arm`, :meth:`hold_arm` and :meth:`is_clear`.
    """

    def __init__(
        self,
        scene: pushing.PushingScene,
        kinematics,
        interventions: tuple[str, ...],
        rng: np.random.Generator,
    ) -> None:
        self.scene = scene
        self.kinematics = kinematics
        self.pending = list(interventions)
        self.rng = rng
        self._obstacle_until: float | None = None
        self._stick_until: float | None = None
        self._push_started: float | None = None
        self.clock = PhaseClock()
        # The script's random phases and times, drawn once from the seed.
        self.replace_at = {
            name: (int(rng.integers(1, PUSH_PHASE + 1)), rng.uniform(0.1, 0.5))
            for name in ("replace_red_box", "replace_green_box")
        }
        self.hold_at = rng.uniform(1.0, 4.0)
        self.stick_at = rng.uniform(1.0, 3.0)

    def parameters(self) -> dict:
        """The true object poses (the sensors may add noise)."""
        return {
            "red_box": self.red.copy(),
            "green_box": self.green.copy(),
            "obstacle": self.obstacle.copy(),
            "obstacle_stick": self.obstacle_stick.copy(),
        }

    def intervene(self, time: float, report: CycleReport | None) -> list[dict]:
        applied = []
        if report is None:
            return applied
        self.clock.update(time, report.phase)
        if report.phase == PUSH_PHASE and self._push_started is None:
            self._push_started = time
        pushing_now = report.waypoint_dofs.size > 0  # not yet done
        if "move_red_box" in self.pending and self._push_started is not None and pushing_now:
            if time - self._push_started >= 0.4:
                self.pending.remove("move_red_box")
                first = self.rng.choice([-1.0, 1.0])
                direction = report.waypoint_dofs[-1][2]  # the push direction θ
                sideways = np.array([-math.sin(direction), math.cos(direction)])
                for sign in (first, -first):  # the side where it does not hit the green box
                    moved = self.red.copy()
                    moved[:2] += sign * 0.06 * sideways
                    moved[3] += sign * 0.4
                    gap = square_gap(moved, self.scene.red_half, self.green, self.scene.green_half)
                    if gap >= 0.02:
                        self.red = moved
                        applied.append({"time": time, "kind": "move_red_box"})
                        break
        if "obstacle" in self.pending and time >= 1.0:
            placed = self._place_obstacle(time, report)
            if placed is not None:
                self.pending.remove("obstacle")
                applied.append({"time": time, "kind": "obstacle", **placed})
        if self._obstacle_until is not None and time >= self._obstacle_until:
            self.obstacle = pushing.NO_OBSTACLE.copy()
            self._obstacle_until = None
        if "push_arm" in self.pending and time >= 1.5 and self._far_from_obstacles(time, report):
            self.pending.remove("push_arm")
            self.push_arm(time)
            applied.append({"time": time, "kind": "push_arm"})
        if "move_green_box" in self.pending and time >= 3.0:
            self.pending.remove("move_green_box")
            angle = self.rng.uniform(-math.pi, math.pi)
            candidate = self.green.copy()
            candidate[:2] += 0.10 * np.array([math.cos(angle), math.sin(angle)])
            if np.linalg.norm(candidate[:2] - self.red[:2]) > 0.15:
                self.green = candidate
                applied.append({"time": time, "kind": "move_green_box"})
        for name, (phase, delay) in self.replace_at.items():
            since = self.clock.since_reached(phase, time)
            if name in self.pending and since is not None and since >= delay:
                pose = self._replace(name)
                if pose is not None:
                    self.pending.remove(name)
                    applied.append(
                        {"time": time, "kind": name, "phase": report.phase, "pose": pose}
                    )
        if "hold_arm" in self.pending and time >= self.hold_at:
            self.pending.remove("hold_arm")
            anchor = self.hold_arm(time)
            applied.append({"time": time, "kind": "hold_arm", "anchor": list(anchor)})
        if self._stick_until is not None and time >= self._stick_until:
            self.obstacle_stick = pushing.NO_OBSTACLE_STICK.copy()
            self._stick_until = None
        if "obstacle_stick" in self.pending and time >= self.stick_at:
            stick = self._place_stick(time, report)
            if stick is not None:
                self.pending.remove("obstacle_stick")
                applied.append({"time": time, "kind": "obstacle_stick", **stick})
        return applied

    def _replace(self, name: str) -> list | None:
        """Put a box down elsewhere (see the module docstring); ``None`` if no place was
        found this cycle."""
        red = name == "replace_red_box"
        pose = self.red if red else self.green
        distance = (0.05, 0.1) if red else (0.08, 0.12)
        for _ in range(100):
            candidate = moved_pose(self.rng, pose, distance, (0.2, 0.6))
            layout = (candidate, self.green) if red else (self.red, candidate)
            if feasible_layout(*layout) and self.is_clear(
                "red_box" if red else "green_box", candidate
            ):
                if red:
                    self.red = candidate
                else:
                    self.green = candidate
                return candidate.tolist()
        return None

    def _far_from_obstacles(self, time: float, report: CycleReport) -> bool:
        """Whether the stick (hand to tip, at the commanded configuration) is
        :data:`PUSH_CLEARANCE` clear of the obstacle sphere and the obstacle stick: the
        experimenter does not shove the arm into an obstacle they hold."""
        q = report.path.position(time)
        hand = self.kinematics.frame_position("panda_hand_tcp", q)
        tip = self.kinematics.frame_position("stick_tip", q)
        sphere, stick = self.obstacle, self.obstacle_stick
        gaps = [
            float(distances.point_segment(sphere[:3], hand, tip)) - sphere[3],
            float(distances.capsule_capsule(hand, tip, 0.0, stick[:3], stick[3:6], stick[6])),
        ]
        return min(gaps) >= PUSH_CLEARANCE

    def _stick_middle(self, report: CycleReport, time: float) -> np.ndarray:
        """Where the middle of the pushing stick is at ``time`` on the commanded path."""
        q = report.path.position(time)
        position, rotation = self.kinematics.frame_pose("panda_hand_tcp", q)
        return position + rotation @ [0.0, 0.0, 0.5 * self.scene.stick_length]

    def _place_obstacle(self, time: float, report: CycleReport) -> dict | None:
        """The obstacle sphere where the middle of the stick will be ``lead`` seconds
        later, for the first lead of :data:`OBSTACLE_LEAD_S` at which it is
        :data:`OBSTACLE_ROBOT_CLEARANCE` clear of the robot now (the stick moves along
        its own axis while it approaches: a sphere put 0.6 s ahead could lie on it)."""
        for lead in OBSTACLE_LEAD_S:
            middle = self._stick_middle(report, time + lead)
            sphere = np.array([*middle, OBSTACLE_RADIUS])
            if self.is_clear("obstacle", sphere, OBSTACLE_ROBOT_CLEARANCE):
                self.obstacle = sphere
                self._obstacle_until = time + OBSTACLE_HELD_S
                return {"position": middle.tolist(), "lead_s": lead}
        return None

    def _place_stick(self, time: float, report: CycleReport) -> dict | None:
        """The obstacle stick across the path of the stick's middle (module docstring)."""
        for lead in STICK_LEAD_S:
            here, ahead = (self._stick_middle(report, time + t) for t in (lead, lead + 0.05))
            stick = stick_across(here, ahead - here, STICK_LENGTH, STICK_RADIUS)
            if self.is_clear("obstacle_stick", stick, STICK_ROBOT_CLEARANCE):
                self.obstacle_stick = stick
                self._stick_until = time + STICK_HELD_S
                return {"stick": stick.tolist(), "lead_s": lead}
        return None

    def push_arm(self, time: float) -> None:
        """The experimenter shoves the arm (world-specific)."""
        raise NotImplementedError

    def hold_arm(self, time: float) -> np.ndarray:
        """The experimenter holds the hand still for :data:`HOLD_S` (world-specific);
        returns where."""
        raise NotImplementedError

    def is_clear(self, name: str, value: np.ndarray, robot_margin: float = 0.03) -> bool:
        """Whether object ``name`` (``red_box``, ``green_box``, ``obstacle``,
        ``obstacle_stick``) put
        at ``value`` would be ``robot_margin`` [m] clear of the robot (and clear of the
        other objects); a world puts it there when it is (world-specific)."""
        raise NotImplementedError

    def task_error(self) -> float:
        """Gap between the red and the green cube on the table [m] (negative: overlap)."""
        return square_gap(self.red, self.scene.red_half, self.green, self.scene.green_half)

    def task_holds(self) -> bool:
        return self.task_error() <= 0.01


class KinematicPushingWorld(PushingExperimenter):
    """Perfect tracking and a quasi-static red box (see the module docstring)."""

    def __init__(
        self,
        scene: pushing.PushingScene,
        parameters: dict,
        kinematics,
        interventions: tuple[str, ...],
        rng: np.random.Generator,
        substeps: int = 10,
    ) -> None:
        super().__init__(scene, kinematics, interventions, rng)
        self.red = np.array(parameters["red_box"], dtype=float)
        self.green = np.array(parameters["green_box"], dtype=float)
        self.obstacle = np.array(parameters["obstacle"], dtype=float)
        self.obstacle_stick = np.array(parameters["obstacle_stick"], dtype=float)
        self.substeps = substeps
        self._held_until: float | None = None  # hold_arm: the robot stands still
        self.q = np.asarray(pushing.INITIAL_CONFIGURATION, dtype=float).copy()
        self.qdot = np.zeros_like(self.q)
        self._path = None
        self._shove: np.ndarray | None = None  # pending push_arm displacement

    def measure(self, time: float) -> Measurement:
        return Measurement(self.q.copy(), self.qdot.copy(), self.parameters())

    def apply(self, command: Command) -> None:
        self._path = command.path

    def render(self) -> np.ndarray:
        raise InvalidInputError("the kinematic pushing world has no renderer (drop --kinematic)")

    def push_arm(self, time: float) -> None:
        """Kinematic stand-in for a shove: the next state is displaced by 0.1 rad on the
        first two joints (the robot then tracks from there)."""
        self._shove = np.array([0.1, -0.1, 0, 0, 0, 0, 0])

    def hold_arm(self, time: float) -> np.ndarray:
        """Kinematic stand-in for a hold: the robot stands still for :data:`HOLD_S`."""
        self._held_until = time + HOLD_S
        return self.kinematics.frame_position("panda_hand", self.q)

    def is_clear(self, name: str, value: np.ndarray, robot_margin: float = 0.03) -> bool:
        """Geometric check against the stick (the segment from the hand to the tip):
        boxes by their bounding spheres and the obstacle stick ``robot_margin`` clear of
        it, the obstacle stick 5 mm clear of the boxes and the table."""
        hand = self.kinematics.frame_position("panda_hand_tcp", self.q)
        tip = self.kinematics.frame_position("stick_tip", self.q)
        scene = self.scene
        if name == "obstacle":
            centre, radius = value[:3], value[3]
            gaps = [float(distances.point_segment(centre, hand, tip)) - radius - scene.tip_radius]
            gaps[0] -= robot_margin
            for box, half in ((self.red, scene.red_half), (self.green, scene.green_half)):
                gaps.append(float(np.linalg.norm(box[:3] - centre)) - radius - math.sqrt(3) * half)
            return min(gaps) >= 0
        if name == "obstacle_stick":
            a, b, radius = value[:3], value[3:6], value[6]
            gaps = [float(distances.capsule_capsule(hand, tip, scene.tip_radius, a, b, radius))]
            gaps[0] -= robot_margin
            for box, half in ((self.red, scene.red_half), (self.green, scene.green_half)):
                reach = math.sqrt(3) * half
                gaps.append(float(distances.point_segment(box[:3], a, b)) - radius - reach - 0.005)
            gaps.append(min(a[2], b[2]) - radius - 0.005)
            return min(gaps) >= 0
        half = scene.red_half if name == "red_box" else scene.green_half
        reach = math.sqrt(3) * half
        return (
            float(distances.point_segment(value[:3], hand, tip)) - reach - scene.tip_radius >= 0.03
        )

    def step(self, time: float, duration: float) -> None:
        path, end = self._path, time + duration
        if self._held_until is not None:
            if end <= self._held_until:
                self.qdot = np.zeros_like(self.q)
                return
            self._held_until = None
        shove = self._shove
        if shove is not None:
            self._shove = None
            self.q, self.qdot = path.position(end) + shove, path.velocity(end)
            return
        tip = self.kinematics.frame_position("stick_tip", path.position(time))
        for i in range(1, self.substeps + 1):
            q = path.position(time + duration * i / self.substeps)
            previous, tip = tip, self.kinematics.frame_position("stick_tip", q)
            self._push(tip, tip[:2] - previous[:2])
        self.q, self.qdot = path.position(end), path.velocity(end)

    def _penetration(self, red: np.ndarray, tip: np.ndarray) -> float:
        """How deep the tip sphere is inside the red box (≤ 0: not touching) [m]."""
        scene = self.scene
        if tip[2] - scene.tip_radius > 2 * scene.red_half:
            return 0.0
        centre = np.array([*tip[:2], min(tip[2], scene.red_half)])
        return scene.tip_radius - box_distance(centre, red, scene.red_half)

    def _push(self, tip: np.ndarray, motion: np.ndarray) -> None:
        """Sticking contact: the box moves along the tip's motion until it is clear."""
        depth = self._penetration(self.red, tip)
        if depth <= 0:
            return
        outward = self.red[:2] - tip[:2]  # from the tip towards the box centre
        outward = outward / max(float(np.linalg.norm(outward)), 1e-12)
        length = float(np.linalg.norm(motion))
        # Sticking contact moves the box along the tip's motion, but only when the tip
        # moves into the box; otherwise (tip at rest or retreating) push it straight out.
        direction = motion / length if length > 1e-6 and motion @ outward > 0 else outward
        low, high = 0.0, depth + length
        for _ in range(30):  # bisection on the shift along the motion
            middle = 0.5 * (low + high)
            shifted = self.red.copy()
            shifted[:2] += middle * direction
            low, high = (middle, high) if self._penetration(shifted, tip) > 0 else (low, middle)
        moved = self.red.copy()
        moved[:2] += high * direction
        if square_gap(moved, self.scene.red_half, self.green, self.scene.green_half) >= -1e-3:
            self.red = moved
