"""Standard JSON out of every command: no ``NaN`` or ``Infinity`` literals.

Python's :mod:`json` writes non-finite floats as ``NaN``/``Infinity``, which most
parsers reject. Everything the command line and the benchmarks write goes through
:func:`to_json`, which writes a non-finite number as ``null`` (the number is not known,
e.g. the τ of a failed solve; the document's status fields say why) and numpy arrays
and scalars as lists and numbers.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np


def finite_or_none(value: Any) -> Any:
    """``value`` with numpy arrays and scalars as Python lists and numbers, and every
    non-finite float replaced by ``None`` (recursively through dicts, lists and
    tuples)."""
    if isinstance(value, np.ndarray):
        return finite_or_none(value.tolist())
    if isinstance(value, np.generic):
        return finite_or_none(value.item())
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: finite_or_none(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [finite_or_none(item) for item in value]
    return value


def to_json(data: Any, indent: int | None = 2) -> str:
    """``data`` as standard JSON text (see the module docstring)."""
    return json.dumps(finite_or_none(data), indent=indent, allow_nan=False, default=_default)


def write_json(data: Any, path: str | os.PathLike[str] | None) -> None:
    """``data`` as standard JSON to ``path`` (stdout for ``None`` or ``-``)."""
    text = to_json(data)
    if path is None or str(path) == "-":
        print(text)
    else:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(text + "\n")


def _default(value: Any) -> Any:
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serializable: {type(value).__name__}")
