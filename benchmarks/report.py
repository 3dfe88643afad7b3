"""What every benchmark suite reports: the environment, markdown tables, progress, figures.

- :func:`environment`: the ``environment`` block of every suite's JSON: CPU model, core
  count, load, the versions of Python, CasADi, MuJoCo, Pinocchio and numpy, and, for
  suites that measure compute time, the machine's speed as one figure (the median warm
  timing solve at K = 5, d = 7,
  :func:`~secmpc_casadi.benchmarks.timing_speed.calibration_ms`).
- :func:`markdown_table`: the table a suite prints on stdout (and keeps in its JSON
  under ``"markdown"``, which the results page embeds).
- :func:`progress`: a tqdm bar on stderr, so stdout stays a clean markdown report. tqdm
  shows it only on a terminal: captured output (CI, tests) gets no control characters.
- :func:`figure_path`: where a suite writes a figure (``--out DIR``).
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

#: the default of ``--out`` [a directory].
DEFAULT_OUT = "out/bench"
#: distribution name → module whose ``__version__`` the environment block reports.
VERSIONED_MODULES = {
    "casadi": "casadi",
    "mujoco": "mujoco",
    "pinocchio": "pinocchio",
    "numpy": "numpy",
}


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo`` on Linux, else :func:`platform.processor`)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def usable_cores() -> list[int]:
    """The cores this process may run on (all of :func:`os.cpu_count` where affinity
    is not supported)."""
    if hasattr(os, "sched_getaffinity"):
        return sorted(os.sched_getaffinity(0))
    return list(range(os.cpu_count() or 1))


def _version(module_name: str) -> str | None:
    try:
        module = __import__(module_name)
    except ImportError:
        return None
    return str(getattr(module, "__version__", None))


def environment(calibration_ms: float | None = None) -> dict[str, Any]:
    """The ``environment`` block of a suite's JSON document.

    Args:
        calibration_ms: the machine's speed where the suite measures compute time,
            else ``None``.
    """
    from importlib import metadata

    try:
        package_version = metadata.version("secmpc-casadi")
    except metadata.PackageNotFoundError:
        package_version = None
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    return {
        "cpu_model": cpu_model(),
        "cores": os.cpu_count(),
        "usable_cores": len(usable_cores()),
        "load_average_1min": None if load is None else round(load[0], 2),
        "platform": platform.platform(),
        "python": platform.python_version(),
        **{name: _version(module) for name, module in VERSIONED_MODULES.items()},
        "secmpc_casadi": package_version,
        "calibration_ms": calibration_ms,
        "date_utc": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
    }


def markdown_table(headers: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """A GitHub markdown table; ``None`` cells print as ``-``, floats as given by the
    caller (format them before)."""

    def cell(value: Any) -> str:
        return "-" if value is None else str(value).replace("|", "\\|")

    lines = ["| " + " | ".join(map(cell, headers)) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(map(cell, row)) + " |" for row in rows]
    return "\n".join(lines)


def number(value: float | None, digits: int = 2) -> str:
    """``value`` with ``digits`` decimals, ``-`` for ``None`` (a table cell)."""
    return "-" if value is None else f"{value:.{digits}f}"


def progress(iterable: Iterable | None = None, *, total: int | None = None, description: str = ""):
    """A progress bar on stderr around ``iterable`` (or a manual one, with ``total``);
    shown only on a terminal."""
    from tqdm import tqdm

    return tqdm(
        iterable,
        total=total,
        desc=description,
        file=sys.stderr,
        disable=None,  # tqdm's own check: hidden when stderr is not a terminal
        dynamic_ncols=True,
        leave=False,
    )


def status(message: str) -> None:
    """One line on stderr (what a long step is doing), kept out of the stdout report."""
    print(message, file=sys.stderr, flush=True)


def add_out_argument(
    parser: argparse.ArgumentParser, figures: Sequence[str], aliases: Sequence[str] = ()
) -> None:
    """``--out DIR`` (and older spellings in ``aliases``): where ``figures`` are written."""
    what = ", ".join(figures) if figures else "nothing: this suite has no figures"
    parser.add_argument(
        "--out",
        *aliases,
        dest="out",
        metavar="DIR",
        default=DEFAULT_OUT,
        help=f"directory of the figures (default {DEFAULT_OUT}); writes {what}",
    )


def figure_path(out: str | os.PathLike[str], name: str) -> str:
    """``out/name``, creating ``out``."""
    Path(out).mkdir(parents=True, exist_ok=True)
    return os.path.join(os.fspath(out), name)
