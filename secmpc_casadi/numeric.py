"""Numeric evaluation of a CasADi function at the cost of a C call.

Calling a ``casadi.Function`` on numpy arrays converts every argument to a ``DM`` and
every result back: about 40 µs per call on this machine, for a call that computes in
1–2 µs. The cycle evaluates rows at the measured state several times per control
period (the waypoint check, the running check, the short path's guess), so that
conversion was a visible share of the cycle's Python time. :class:`NumericFunction`
binds numpy buffers to the function once (``Function.buffer``) and each call copies
the inputs in and the outputs out, about 1 µs.

The buffers belong to one thread: each thread that calls a :class:`NumericFunction`
gets buffers of its own, so the background worker and the control loop may share one.

A large expanded function still costs its evaluation in CasADi's virtual machine: the
pushing short path's 660 rows (26 k instructions) took 55 µs, 13 µs as generated C
with the same results to the bit. :meth:`NumericFunction.use_library` switches a
function to its compiled library (built like the solvers, see
:class:`~secmpc_casadi.nlp.GeneratedFunction`).
"""

from __future__ import annotations

import threading
from pathlib import Path

import casadi as ca
import numpy as np
import numpy.typing as npt

from secmpc_casadi.codegen import CompiledFunction
from secmpc_casadi.exceptions import InvalidInputError


class _Buffers:
    """One thread's numpy buffers bound to the function's arguments and results."""

    def __init__(self, function: ca.Function):
        self.inputs = [np.zeros(function.nnz_in(i)) for i in range(function.n_in())]
        self.outputs = [np.zeros(function.nnz_out(i)) for i in range(function.n_out())]
        self.buffer, self.evaluate = function.buffer()
        for i, array in enumerate(self.inputs):
            self.buffer.set_arg(i, memoryview(array))
        for i, array in enumerate(self.outputs):
            self.buffer.set_res(i, memoryview(array))


class _CompiledBuffers:
    """One thread's instance of the function's compiled library (its own memory slot
    and buffers), in the interface of :class:`_Buffers`."""

    def __init__(self, library: Path, function: ca.Function):
        self.compiled = CompiledFunction(library, function)
        self.inputs, self.outputs = self.compiled.inputs, self.compiled.outputs

    def evaluate(self) -> None:
        if self.compiled() != 0:
            # The functions evaluated here have no failing operation; a nonzero code is
            # a broken library, not an input the caller could fix.
            raise RuntimeError(f"{self.compiled.name}: the compiled evaluation failed")


class NumericFunction:
    """``function`` evaluated on numpy arrays through bound buffers.

    Inputs and outputs must be dense (every function the library evaluates this way is:
    rows at a state, a cost); a sparse one is refused when the wrapper is made.

    Args:
        function: the CasADi function.

    Example:
        >>> x = ca.SX.sym("x", 2)
        >>> square = NumericFunction(ca.Function("square", [x], [x * x]))
        >>> square(np.array([2.0, 3.0]))[0]
        array([4., 9.])
    """

    def __init__(self, function: ca.Function):
        for kind, count, sparsity in (
            ("input", function.n_in(), function.sparsity_in),
            ("output", function.n_out(), function.sparsity_out),
        ):
            for i in range(count):
                if not sparsity(i).is_dense():
                    raise InvalidInputError(
                        f"{function.name()}: {kind} {i} is sparse; NumericFunction needs "
                        "dense inputs and outputs"
                    )
        self.function = function
        self.name = function.name()
        self._sizes = [function.nnz_in(i) for i in range(function.n_in())]
        self._local = threading.local()
        self._library: Path | None = None

    def use_library(self, library: Path) -> None:
        """Evaluate through ``library``, the compiled C of :attr:`function` (see
        :class:`~secmpc_casadi.nlp.GeneratedFunction`), from now on, in every thread."""
        self._library = Path(library)
        self._local = threading.local()  # every thread's next call makes new buffers
        # Load it for this thread now (checking its hash reads the whole file): the thread
        # that builds is usually the one that evaluates, whose first cycle is then not
        # the slow one.
        self._buffers()

    @property
    def compiled(self) -> bool:
        """Whether calls run the compiled library (else CasADi's virtual machine)."""
        return self._library is not None

    def _buffers(self) -> _Buffers | _CompiledBuffers:
        buffers = getattr(self._local, "buffers", None)
        if buffers is None:
            if self._library is None:
                buffers = _Buffers(self.function)
            else:
                buffers = _CompiledBuffers(self._library, self.function)
            self._local.buffers = buffers
        return buffers

    def __call__(self, *arguments: npt.ArrayLike) -> tuple[np.ndarray, ...]:
        """The outputs (flat copies, column-major like CasADi's) at ``arguments``.

        Raises:
            InvalidInputError: wrong number of arguments or an argument of the wrong size.
        """
        if len(arguments) != len(self._sizes):
            raise InvalidInputError(
                f"{self.name} takes {len(self._sizes)} arguments, got {len(arguments)}"
            )
        buffers = self._buffers()
        for i, (argument, target) in enumerate(zip(arguments, buffers.inputs, strict=True)):
            value = np.asarray(argument, dtype=float)
            if value.size != target.size:
                raise InvalidInputError(
                    f"{self.name}: argument {i} ({self.function.name_in(i)}) needs "
                    f"{target.size} values, got shape {value.shape}"
                )
            target[:] = value.ravel(order="F")
        buffers.evaluate()
        return tuple(output.copy() for output in buffers.outputs)
