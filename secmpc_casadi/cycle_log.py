"""A log of cycle reports and states: saved as ``.npz``, plotted with matplotlib.

:class:`CycleLog` keeps one row per cycle: time, phase, τ_κ, events, each
sub-problem's status, iterations and time, the cycle's compute time, the checks of the
waypoint and running constraints, the measured robot state and any named extra
quantities a simulator adds.

Columns (:meth:`CycleLog.column`, the keys of :meth:`CycleLog.arrays` and of the saved
``.npz``): ``time``, ``phase``, ``tau_current`` (τ_κ), ``tau_total`` (Σ τ),
``compute_ms``, ``waypoint_error`` (φ̂_κ at the measured state, NaN when no transition
was due), ``running_error``, ``waypoints_feasible``, ``q``, ``qdot``, one boolean
``event_<name>`` per :class:`~secmpc_casadi.cycle_report.CycleEvent`, and per
sub-problem (``waypoints``, ``timing``, ``short_path``) ``<name>_ms``,
``<name>_iterations`` and ``<name>_status``. An extra quantity ``name`` passed to
:meth:`CycleLog.append` is stored as ``extra_<name>``: the run loop of the scenarios
adds ``extra_task_error`` (the world's task error) and whatever its ``log_extra``
callback returns.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

from secmpc_casadi.cycle import CycleEvent, CycleReport
from secmpc_casadi.exceptions import InvalidInputError

_SUBPROBLEMS = ("waypoints", "timing", "short_path")


class CycleLog:
    """Per-cycle records of a run."""

    def __init__(self) -> None:
        self._rows: list[dict] = []

    def __len__(self) -> int:
        return len(self._rows)

    def append(
        self,
        report: CycleReport,
        q: npt.ArrayLike,
        qdot: npt.ArrayLike,
        extra: Mapping[str, float | npt.ArrayLike] | None = None,
    ) -> None:
        """Record one cycle's report, the measured state and extra named quantities
        (each stored as the column ``extra_<name>``)."""
        row = {
            "time": report.time,
            "phase": report.phase,
            "tau_current": float(report.tau[0]) if report.tau.size else math.nan,
            "tau_total": float(report.tau.sum()) if report.tau.size else 0.0,
            "compute_ms": report.compute_ms,
            "waypoint_error": report.waypoint_error,
            "running_error": report.running_error,
            "waypoints_feasible": bool(
                report.waypoints_result is not None and report.waypoints_result.feasible
            ),
            "q": np.asarray(q, dtype=float),
            "qdot": np.asarray(qdot, dtype=float),
        }
        for event in CycleEvent:
            row[f"event_{event.value}"] = event in report.events
        for name in _SUBPROBLEMS:
            sub = getattr(report, f"{name}_report")
            row[f"{name}_ms"] = sub.solve_ms
            row[f"{name}_iterations"] = sub.iterations
            row[f"{name}_status"] = sub.status.value if sub.status is not None else "skipped"
        for key, value in (extra or {}).items():
            row[f"extra_{key}"] = np.asarray(value, dtype=float)
        self._rows.append(row)

    def column(self, key: str) -> np.ndarray:
        """One quantity over all cycles."""
        return np.array([row[key] for row in self._rows])

    def arrays(self) -> dict[str, np.ndarray]:
        """All columns (the keys of the first row)."""
        if not self._rows:
            return {}
        return {key: self.column(key) for key in self._rows[0]}

    def save(self, path: str | Path) -> Path:
        """Write all columns to an ``.npz`` file (``np.load`` reads them back)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, **self.arrays())
        return path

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
