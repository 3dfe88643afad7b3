"""A log of cycle reports and states: saved as ``.npz``, plotted with matplotlib.

:class:`CycleLog` keeps one row per cycle: time, phase, τ_κ, events, each
sub-problem's status, iterations and time, the cycle's compute time, the checks of the
waypoint and running constraints, the measured robot state and any named extra
quantities a simulator adds (e.g. the task error).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import numpy.typing as npt

from secmpc_casadi.cycle import CycleEvent, CycleReport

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
        """Record one cycle's report, the measured state and extra named quantities."""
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

    def plot(self, path: str | Path, title: str = "", task_error: str | None = None) -> Path:
        """Phase and τ over time, the task error (an ``extra`` column) and compute times.

        Backtracks are marked in the phase panel, events of progression as dots.
        """
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        arrays = self.arrays()
        time = arrays["time"]
        panels = 4 if task_error else 3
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
        if task_error:
            axes[panel].plot(time, arrays[f"extra_{task_error}"])
            axes[panel].set_ylabel(task_error.replace("_", " "))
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
