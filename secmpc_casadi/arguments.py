"""Validated command-line values, and a parser whose errors are one line.

The ``type=`` functions of :mod:`argparse` options: each returns the value or raises
:class:`argparse.ArgumentTypeError`, which the parser reports as ``PROG: error:
argument --NAME: ...`` with exit status 2. :class:`OneLineParser` prints that one line
(and where to find the usage) instead of the usage block and the error.
"""

from __future__ import annotations

import argparse
import math
from typing import NoReturn

#: The largest simulated duration a run accepts [s]: a day, far beyond any scenario's
#: need, so a mistyped value fails at once instead of running for ages.
MAX_DURATION_S = 86400.0


class OneLineParser(argparse.ArgumentParser):
    """An :class:`argparse.ArgumentParser` whose errors are one line on stderr, exit 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"need a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"need a finite number, got {text!r}")
    return value


def non_negative_int(text: str) -> int:
    """An integer ≥ 0 (a seed, a count)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"need an integer ≥ 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"need an integer ≥ 0, got {value}")
    return value


def positive_int(text: str) -> int:
    """An integer ≥ 1 (a number of seeds or trials)."""
    value = non_negative_int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"need an integer ≥ 1, got {value}")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0 (a scale factor)."""
    value = _number(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"need a positive number, got {text!r}")
    return value


def non_negative_float(text: str) -> float:
    """A finite number ≥ 0 (a noise level)."""
    value = _number(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"need a number ≥ 0, got {text!r}")
    return value


def duration_s(text: str) -> float:
    """A simulated duration: positive, at most :data:`MAX_DURATION_S` [s]."""
    value = positive_float(text)
    if value > MAX_DURATION_S:
        raise argparse.ArgumentTypeError(f"at most {MAX_DURATION_S:g} s, got {text!r}")
    return value
