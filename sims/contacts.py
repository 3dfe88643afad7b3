"""Contacts and clearance of a robot in a MuJoCo scene: what touched that should not
have, and how close the robot came to the obstacles.

A :class:`ContactMonitor` sorts the scene's geoms into

- the **robot**: its links, fingers, a held stick, a vehicle (geoms of bodies welded to
  the world, such as the Panda's base on the table, are left out);
- what it **carries**, counted as robot only while the world says it is carried;
- the **obstacles**: the table or floor, the experimenter's obstacles, gate bars.

**Unintended contacts.** A contact involving the robot (or what it carries) is
unintended unless its pair is one of the scene's intended pairs (the stick on the red
box, the fingers on the box, the box on the table or on the green box). Every physics
step's contact list is checked (:meth:`ContactMonitor.record`), so a touch between two
cycles is not missed; :meth:`ContactMonitor.take` returns the pairs seen since its last
call.

**Clearance.** The smallest signed distance (``mujoco.mj_geomDistance``, negative when
penetrating) between a robot geom and an obstacle geom, or between a carried geom and an
obstacle other than the table (a carried box rests on the table when it is picked up),
intended pairs left out (the stick presses a centimetre into the box it pushes);
sampled when asked, once per cycle by the run loop.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import mujoco
import numpy as np

from secmpc_casadi.exceptions import InvalidInputError
from secmpc_casadi.sims.mujoco_scene import ROBOT_COLLIDE

#: how far :meth:`ContactMonitor.clearance` looks [m]: a larger clearance reads as this.
CLEARANCE_RANGE_M = 1.0


def geom_ids(model: mujoco.MjModel, names: Iterable[str]) -> list[int]:
    """Geom ids by name; raises naming an unknown geom and listing the named ones."""
    ids = []
    for name in names:
        index = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
        if index < 0:
            known = [model.geom(i).name for i in range(model.ngeom) if model.geom(i).name]
            raise InvalidInputError(f"no geom {name!r} in the scene; named geoms: {known}")
        ids.append(index)
    return ids


def body_geom_ids(model: mujoco.MjModel, bodies: Iterable[str]) -> list[int]:
    """Ids of every geom of the named bodies."""
    ids = []
    for body in bodies:
        index = model.body(body).id
        ids.extend(int(g) for g in np.flatnonzero(model.geom_bodyid == index))
    return ids


def robot_geoms(model: mujoco.MjModel) -> list[int]:
    """Ids of the geoms with the robot's contact bits
    (:data:`~secmpc_casadi.sims.mujoco_scene.ROBOT_COLLIDE`)."""
    robot = ROBOT_COLLIDE["contype"]
    return [g for g in range(model.ngeom) if model.geom_contype[g] == robot]


def geom_label(model: mujoco.MjModel, geom: int) -> str:
    """A geom's name, or ``<body>[<geom id>]`` when it has none."""
    name = model.geom(geom).name
    return name or f"{model.body(model.geom_bodyid[geom]).name}[{geom}]"


class ContactMonitor:
    """Unintended contacts and clearance (see the module docstring).

    Args:
        model: the scene.
        robot: geom ids of the robot.
        obstacles: geom ids of the obstacles (clearance is measured to them).
        intended: pairs of geom id groups whose contacts the task intends.
        carried: geom ids that count as robot while :attr:`carrying` is set.
        table: geom ids among ``obstacles`` that a carried geom may rest on.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        robot: Sequence[int],
        obstacles: Sequence[int],
        intended: Sequence[tuple[Sequence[int], Sequence[int]]] = (),
        carried: Sequence[int] = (),
        table: Sequence[int] = (),
    ) -> None:
        self.model = model
        static = {int(g) for g in robot if model.body_weldid[model.geom_bodyid[g]] == 0}
        self.robot = [int(g) for g in robot if int(g) not in static]
        self.obstacles = [int(g) for g in obstacles]
        self.carried = [int(g) for g in carried]
        allowed = np.zeros((model.ngeom, model.ngeom), dtype=bool)
        for first, second in intended:
            for a in first:
                allowed[a, list(second)] = True
                allowed[list(second), a] = True
        self._unintended = {False: self._mask(self.robot, allowed), True: None}
        self._unintended[True] = self._unintended[False] | self._mask(self.carried, allowed)
        # Intended pairs (the stick on the box it pushes) are not clearance: their soft
        # contact presses in by a centimetre during a push.
        self._clearance_pairs = {
            False: [(r, o) for r in self.robot for o in self.obstacles if not allowed[r, o]],
        }
        resting = set(table)
        self._clearance_pairs[True] = self._clearance_pairs[False] + [
            (c, o)
            for c in self.carried
            for o in self.obstacles
            if o not in resting and not allowed[c, o]
        ]
        self.carrying = False
        self._seen: dict[str, None] = {}  # pair labels since the last take(), in order

    def _mask(self, watched: Sequence[int], allowed: np.ndarray) -> np.ndarray:
        mask = np.zeros_like(allowed)
        mask[watched, :] = True
        mask[:, watched] = True
        return mask & ~allowed

    def record(self, data: mujoco.MjData) -> None:
        """Note the unintended contacts of the current contact list (call after every
        physics step)."""
        if data.ncon == 0:
            return
        pairs = data.contact.geom[: data.ncon]
        hits = self._unintended[self.carrying][pairs[:, 0], pairs[:, 1]]
        for first, second in pairs[hits]:
            label = "–".join(
                sorted((geom_label(self.model, first), geom_label(self.model, second)))
            )
            self._seen[label] = None

    def take(self) -> tuple[str, ...]:
        """The unintended contact pairs recorded since the last call (then forgotten)."""
        seen, self._seen = tuple(self._seen), {}
        return seen

    def clearance(self, data: mujoco.MjData) -> float:
        """The smallest robot–obstacle (and carried–obstacle) signed distance now [m],
        at most :data:`CLEARANCE_RANGE_M`."""
        smallest = CLEARANCE_RANGE_M
        for first, second in self._clearance_pairs[self.carrying]:
            distance = mujoco.mj_geomDistance(self.model, data, first, second, smallest, None)
            smallest = min(smallest, float(distance))
        return smallest


#: how far an object put by the experimenter stays from the robot [m].
ROBOT_CLEARANCE_M = 0.03
#: how far it stays from the other objects (and the table, for a held obstacle) [m].
OBJECT_CLEARANCE_M = 0.005


class PlacesObjects:
    """``is_clear(name, value)`` of a MuJoCo world, for the experimenter: put object
    ``name`` at ``value`` if it keeps ``robot_margin`` (default
    :data:`ROBOT_CLEARANCE_M`) from the robot and
    :data:`OBJECT_CLEARANCE_M` from the other objects, else leave it where it was.

    The world sets ``placeable`` (name → (attribute, geom id, geoms it must clear)),
    ``robot_geoms``, ``model`` and ``data``.
    """

    placeable: dict[str, tuple[str, int, list[int]]]
    robot_geoms: list[int]

    def is_clear(self, name: str, value, robot_margin: float = ROBOT_CLEARANCE_M) -> bool:
        attribute, geom, others = self.placeable[name]
        previous = getattr(self, attribute)
        setattr(self, attribute, value)
        mujoco.mj_kinematics(self.model, self.data)
        clear = (
            self._smallest_distance(geom, self.robot_geoms, robot_margin) >= robot_margin
            and self._smallest_distance(geom, others, OBJECT_CLEARANCE_M) >= OBJECT_CLEARANCE_M
        )
        if not clear:
            setattr(self, attribute, previous)
        mujoco.mj_kinematics(self.model, self.data)
        return clear

    def _smallest_distance(self, geom: int, others, limit: float) -> float:
        smallest = limit
        for other in others:
            distance = mujoco.mj_geomDistance(self.model, self.data, geom, other, limit, None)
            smallest = min(smallest, float(distance))
        return smallest
