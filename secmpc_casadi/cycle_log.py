"""A log of cycle reports and states: saved as ``.npz``, plotted with matplotlib, replayed.

:class:`CycleLog` keeps one row per cycle: time, phase, status, τ, events, each
sub-problem's status, iterations and time, the cycle's compute time, the checks of the
waypoint and running constraints, the measured robot state, the commanded short path
(positions and velocities at its knots), the rejected fields, and any named extra
quantities a simulator adds (e.g. the task error). With the step's :class:`CycleInputs`
(what ``secmpc run --log`` records) and the run's ``metadata`` the log is *replayable*:
:func:`first_divergence` compares a re-run of the controller on the logged inputs with
the logged outputs.

Columns (:meth:`CycleLog.column`, the keys of :meth:`CycleLog.arrays` and of the saved
``.npz``): ``time``, ``phase``, ``tau_current`` (τ_κ), ``tau_total`` (Σ τ),
``compute_ms``, ``cpu_ms`` (the cycle's thread CPU time), ``waypoint_error`` (φ̂_κ at
the measured state, NaN when no transition was due), ``running_error``,
``waypoints_feasible``, ``q``, ``qdot``, ``path_positions``, ``path_velocities``,
``rejected`` (and, with the step's inputs, ``measured_at`` and ``inputs``), one boolean
``event_<name>`` per :class:`~secmpc_casadi.cycle_report.CycleEvent`, and per
sub-problem (``waypoints``, ``timing``, ``short_path``) ``<name>_ms``,
``<name>_iterations`` and ``<name>_status``. An extra quantity ``name`` passed to
:meth:`CycleLog.append` is stored as ``extra_<name>``: the run loop of the scenarios
adds ``extra_task_error`` (the world's task error) and whatever its ``log_extra``
callback returns.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from secmpc_casadi.cycle import CycleEvent, CycleReport
from secmpc_casadi.exceptions import InvalidInputError

_SUBPROBLEMS = ("waypoints", "timing", "short_path")
_NON_FINITE = {"NaN": math.nan, "Infinity": math.inf, "-Infinity": -math.inf}


@dataclass(frozen=True)
class CycleInputs:
    """The arguments of one :meth:`~secmpc_casadi.cycle.SecMPC.step` call, as given
    (bad values included): what a replay feeds the controller again.

    Attributes:
        time: the cycle's time [s].
        q, qdot: the measured robot state (``None``: no new measurement).
        parameters: the measured parameters by name (``None``: none).
        measured_at: when the measurement was taken [s] (``None``: at ``time``).
    """

    time: float
    q: Any
    qdot: Any
    parameters: Mapping[str, Any] | None
    measured_at: float | None = None

    def to_text(self) -> str:
        """Standard JSON (no NaN or Infinity literals: non-finite numbers are the strings
        ``"NaN"``, ``"Infinity"``, ``"-Infinity"``); floats round-trip exactly."""
        parameters = self.parameters
        if isinstance(parameters, Mapping):
            parameters = {str(name): _encode(value) for name, value in parameters.items()}
        else:
            parameters = _encode(parameters)
        document = {
            "time": _encode(self.time),
            "q": _encode(self.q),
            "qdot": _encode(self.qdot),
            "parameters": parameters,
            "measured_at": _encode(self.measured_at),
        }
        return json.dumps(document, allow_nan=False, separators=(",", ":"))

    @classmethod
    def from_text(cls, text: str) -> CycleInputs:
        """The inputs written by :meth:`to_text` (arrays as float arrays)."""
        document = json.loads(text)
        parameters = document["parameters"]
        if isinstance(parameters, dict):
            parameters = {name: _decode(value) for name, value in parameters.items()}
        else:
            parameters = _decode(parameters)
        time, measured_at = _decode(document["time"]), _decode(document["measured_at"])
        return cls(
            float(time) if time is not None else math.nan,
            _decode(document["q"]),
            _decode(document["qdot"]),
            parameters,
            None if measured_at is None else float(measured_at),
        )


def _encode(value: Any) -> Any:
    """A JSON value for a measured field: numbers and arrays as (nested) lists of
    floats, non-finite numbers as strings, anything else as ``{"repr": ...}``."""
    if value is None:
        return None
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return {"repr": repr(value)}
    listed = array.tolist()
    return {"array": _finite_json(listed)} if array.ndim else _finite_json(listed)


def _finite_json(value: Any) -> Any:
    if isinstance(value, list):
        return [_finite_json(item) for item in value]
    if math.isfinite(value):
        return value
    return "NaN" if math.isnan(value) else ("Infinity" if value > 0 else "-Infinity")


def _decode(value: Any) -> Any:
    if isinstance(value, dict):
        if "array" in value:
            return np.asarray(_from_json(value["array"]), dtype=float)
        return value.get("repr")  # not a number: replayed as its text
    return _from_json(value)


def _from_json(value: Any) -> Any:
    if isinstance(value, list):
        return [_from_json(item) for item in value]
    if isinstance(value, str):
        return _NON_FINITE.get(value, math.nan)
    return value


def _as_state(value: Any, size: int) -> np.ndarray:
    """A measured state as an (nq,) float array, NaN where it was not one."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        array = None
    if array is None or array.shape != (size,):
        return np.full(size, np.nan)
    return array


@dataclass
class CycleLog:
    """Per-cycle records of a run.

    Attributes:
        metadata: what the run was (scenario, seed, options...), JSON-serializable;
            saved with the columns.
    """

    metadata: dict = field(default_factory=dict)
    _rows: list[dict] = field(default_factory=list, repr=False)

    def __len__(self) -> int:
        return len(self._rows)

    def append(
        self,
        report: CycleReport,
        q: npt.ArrayLike | None = None,
        qdot: npt.ArrayLike | None = None,
        extra: Mapping[str, float | npt.ArrayLike] | None = None,
        *,
        inputs: CycleInputs | None = None,
    ) -> None:
        """Record one cycle's report, the measured state and extra named quantities.

        ``inputs`` (the step's arguments as given) make the log replayable; ``q`` and
        ``qdot`` default to theirs. A state that is not an (nq,) array (a bad
        measurement) is logged as NaN in the ``q``/``qdot`` columns.
        """
        nq = report.path.positions.shape[1]
        if inputs is not None:
            q = inputs.q if q is None else q
            qdot = inputs.qdot if qdot is None else qdot
        path = report.path
        row = {
            "time": report.time,
            "phase": report.phase,
            "status": report.status.value,
            "tau_current": float(report.tau[0]) if report.tau.size else math.nan,
            "tau_total": float(report.tau.sum()) if report.tau.size else 0.0,
            "tau": np.asarray(report.tau, dtype=float).copy(),
            "compute_ms": report.compute_ms,
            "cpu_ms": report.cpu_ms,
            "waypoint_error": report.waypoint_error,
            "running_error": report.running_error,
            "waypoints_feasible": bool(
                report.waypoints_result is not None and report.waypoints_result.feasible
            ),
            "q": _as_state(q, nq),
            "qdot": _as_state(qdot, nq),
            "path_positions": np.asarray(path.positions, dtype=float).copy(),
            "path_velocities": np.asarray(path.velocities, dtype=float).copy(),
            "rejected": "; ".join(report.rejected),
        }
        for event in CycleEvent:
            row[f"event_{event.value}"] = event in report.events
        for name in _SUBPROBLEMS:
            sub = getattr(report, f"{name}_report")
            row[f"{name}_ms"] = sub.solve_ms
            row[f"{name}_iterations"] = sub.iterations
            row[f"{name}_status"] = sub.status.value if sub.status is not None else "skipped"
        if inputs is not None:
            row["measured_at"] = math.nan if inputs.measured_at is None else inputs.measured_at
            row["inputs"] = inputs.to_text()
        for key, value in (extra or {}).items():
            row[f"extra_{key}"] = np.asarray(value, dtype=float)
        self._rows.append(row)

    def column(self, key: str) -> np.ndarray:
        """One quantity over all cycles (vectors of varying length, such as ``tau``,
        padded with NaN)."""
        values = [row[key] for row in self._rows]
        shapes = {np.shape(value) for value in values}
        if len(shapes) > 1 and all(len(shape) == 1 for shape in shapes):
            width = max(shape[0] for shape in shapes)
            padded = np.full((len(values), width), np.nan)
            for i, value in enumerate(values):
                padded[i, : len(value)] = value
            return padded
        return np.array(values)

    def arrays(self) -> dict[str, np.ndarray]:
        """All columns (the keys of the first row)."""
        if not self._rows:
            return {}
        return {key: self.column(key) for key in self._rows[0]}

    def inputs(self) -> list[CycleInputs]:
        """The step arguments of every cycle (raises if the log did not record them)."""
        if self._rows and "inputs" not in self._rows[0]:
            raise InvalidInputError("this log has no step inputs: it cannot be replayed")
        return [CycleInputs.from_text(str(row["inputs"])) for row in self._rows]

    def save(self, path: str | Path) -> Path:
        """Write all columns and the metadata (as JSON text under ``metadata``) to an
        ``.npz`` file (``np.load`` reads them back; :meth:`load` makes a log again)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        metadata = np.array(json.dumps(self.metadata, allow_nan=False, default=_json_value))
        np.savez_compressed(path, metadata=metadata, **self.arrays())
        return path

    @classmethod
    def load(cls, path: str | Path) -> CycleLog:
        """A log written by :meth:`save`; raises :class:`InvalidInputError` naming the
        file when it is not one."""
        try:
            with np.load(Path(path), allow_pickle=False) as data:
                arrays = {key: data[key] for key in data.files}
        except (OSError, ValueError, EOFError) as error:
            raise InvalidInputError(f"{path}: not a cycle log (.npz): {error}") from None
        if "time" not in arrays:
            raise InvalidInputError(f"{path}: not a cycle log (no 'time' column)")
        metadata = json.loads(str(arrays.pop("metadata"))) if "metadata" in arrays else {}
        count = len(arrays["time"])
        rows = [{key: value[i] for key, value in arrays.items()} for i in range(count)]
        return cls(metadata=metadata, _rows=rows)

    def resolve(self, name: str) -> str:
        """The column a plot shows for ``name``: the column itself, or ``extra_<name>``.

        Raises:
            InvalidInputError: no such column; the message lists the plottable ones.
        """
        keys = self._rows[0].keys() if self._rows else ()
        for key in (name, f"extra_{name}"):
            if key in keys:
                return key
        plottable = sorted(key for key in keys if key not in ("q", "qdot"))
        raise InvalidInputError(f"no log column {name!r}; the log has {', '.join(plottable)}")

    def plot(
        self,
        path: str | Path,
        title: str = "",
        columns: Sequence[str] = (),
        *,
        task_error: str | None = None,
    ) -> Path:
        """Phase and τ over time, one panel per column of ``columns``, compute times.

        Args:
            path: the image file to write (its folder is created).
            title: the figure's title.
            columns: log columns to show, one panel each: a column name
                (``"running_error"``) or an extra quantity's name (``"task_error"`` for
                ``extra_task_error``).
            task_error: an extra column shown as well (the older keyword; the same as
                putting it first in ``columns``).

        Backtracks are marked in the phase panel, events of progression as dots.

        Raises:
            InvalidInputError: a column the log does not have.
        """
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        names = [columns] if isinstance(columns, str) else list(columns)
        if task_error and task_error not in names:
            names.insert(0, task_error)
        shown = [(name, self.resolve(name)) for name in names]
        arrays = self.arrays()
        time = arrays["time"]
        panels = 3 + len(shown)
        figure, axes = plt.subplots(panels, 1, figsize=(9, 2.2 * panels), sharex=True)
        axes[0].step(time, arrays["phase"], where="post", color="k")
        back = arrays["event_backtracked"]
        axes[0].plot(time[back], arrays["phase"][back], "rv", label="backtrack")
        progressed = arrays["event_progressed"]
        axes[0].plot(time[progressed], arrays["phase"][progressed], "g.", label="progress")
        axes[0].set_ylabel("phase κ")
        axes[0].legend(loc="upper left", fontsize=8)
        axes[1].plot(time, arrays["tau_current"], label="τ_κ")
        axes[1].plot(time, arrays["tau_total"], label="Σ τ (time to go)")
        axes[1].set_ylabel("[s]")
        axes[1].legend(loc="upper right", fontsize=8)
        panel = 2
        for name, key in shown:
            axes[panel].plot(time, arrays[key])
            axes[panel].set_ylabel(name.replace("_", " "))
            panel += 1
        for name in _SUBPROBLEMS:
            axes[panel].plot(time, arrays[f"{name}_ms"], label=name, lw=0.8)
        axes[panel].plot(time, arrays["compute_ms"], "k", label="cycle", lw=1.0)
        axes[panel].set_ylabel("compute [ms]")
        axes[panel].set_yscale("log")
        axes[panel].legend(loc="upper right", fontsize=8, ncol=4)
        axes[-1].set_xlabel("time [s]")
        if title:
            axes[0].set_title(title)
        figure.tight_layout()
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        figure.savefig(path, dpi=110)
        plt.close(figure)
        return path


def _json_value(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return repr(value)


#: The outputs a replay compares, with how each is read from a row.
COMPARED = ("phase", "status", "tau", "path_positions", "path_velocities")


@dataclass(frozen=True)
class Divergence:
    """Where a replay first differs from its log.

    Attributes:
        cycle: index of the first differing cycle.
        time: its time [s].
        quantity: the output that differs (one of :data:`COMPARED`).
        logged, replayed: the two values (text for discrete outputs).
        difference: the largest absolute difference (``inf`` for discrete outputs or
            shapes that differ).
    """

    cycle: int
    time: float
    quantity: str
    logged: Any
    replayed: Any
    difference: float

    def summary(self) -> str:
        return (
            f"first divergence at cycle {self.cycle} (t = {self.time:.3f} s): {self.quantity} "
            f"differs by {self.difference:.3g} (logged {self.logged}, replayed {self.replayed})"
        )


def first_divergence(logged: CycleLog, replayed: CycleLog, tolerance: float) -> Divergence | None:
    """The first cycle whose outputs (:data:`COMPARED`) differ by more than
    ``tolerance`` between two logs, or ``None`` (a log shorter than the other diverges
    where it ends)."""
    for index, (a, b) in enumerate(zip(logged._rows, replayed._rows, strict=False)):
        for key in COMPARED:
            difference = _difference(a[key], b[key])
            if difference > tolerance:
                return Divergence(
                    index, float(a["time"]), key, _shown(a[key]), _shown(b[key]), difference
                )
    if len(logged) != len(replayed):
        index = min(len(logged), len(replayed))
        rows = logged._rows if len(logged) > index else replayed._rows
        return Divergence(
            index, float(rows[index]["time"]), "cycles", len(logged), len(replayed), math.inf
        )
    return None


def _trimmed(value: np.ndarray) -> np.ndarray:
    """A vector without the NaN padding of a saved column (``tau`` of varying length)."""
    if value.ndim != 1:
        return value
    finite = np.flatnonzero(~np.isnan(value))
    return value[: finite[-1] + 1] if finite.size else value[:0]


def _difference(a: Any, b: Any) -> float:
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype.kind in "US" or b.dtype.kind in "US":
        return 0.0 if str(a) == str(b) else math.inf
    a, b = _trimmed(a.astype(float)), _trimmed(b.astype(float))
    if a.shape != b.shape:
        return math.inf
    same_nan = np.isnan(a) & np.isnan(b)
    difference = np.where(same_nan, 0.0, np.abs(a - b))
    return float(np.nanmax(np.where(np.isnan(difference), np.inf, difference), initial=0.0))


def _shown(value: Any) -> Any:
    array = np.asarray(value)
    if array.ndim == 0:
        return array.item()
    return np.array2string(array.ravel()[:6], precision=6) + (" ..." if array.size > 6 else "")
