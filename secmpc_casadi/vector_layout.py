"""Named blocks of a packed vector: the parameters or the decision variables of an NLP.

Every sub-problem packs its parameters ``p`` and decision variables ``z`` into one
column each. A :class:`VectorLayout` is the list of their named blocks, built by
:func:`stack` from the very symbols that are concatenated, so the layout that
:meth:`VectorLayout.pack` uses at run time and the one the C export documents
(:mod:`secmpc_casadi.export`) cannot disagree with the transcription.

A block of a matrix symbol ``(rows, columns)`` is stored column by column (CasADi's
``vec``): read as a row-major numpy array it has shape ``(columns, rows)``, one row per
column of the symbol, e.g. one row per waypoint.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np
import numpy.typing as npt

from secmpc_casadi.exceptions import InvalidInputError


@dataclass(frozen=True)
class VectorBlock:
    """Entries ``start:stop`` of a packed vector.

    Attributes:
        name: identifier of the block (a symbol's or a task parameter's name).
        start, stop: index range in the packed vector (``stop`` excluded).
        shape: the block as a row-major array, e.g. ``(count, nq)``; ``()`` for a scalar.
        description: meaning, units and the paper's symbol.
    """

    name: str
    start: int
    stop: int
    shape: tuple[int, ...]
    description: str

    @property
    def size(self) -> int:
        return self.stop - self.start

    @property
    def slice(self) -> slice:
        return slice(self.start, self.stop)


class VectorLayout:
    """The named blocks of a packed vector, in order and without gaps.

    Args:
        blocks: consecutive blocks starting at 0.
    """

    def __init__(self, blocks: Sequence[VectorBlock]) -> None:
        self.blocks = tuple(blocks)
        offset = 0
        for block in self.blocks:
            if block.start != offset or block.stop < block.start:
                raise InvalidInputError(f"block {block.name!r} does not start at {offset}")
            offset = block.stop
        names = [block.name for block in self.blocks]
        duplicates = sorted({name for name in names if names.count(name) > 1})
        if duplicates:
            raise InvalidInputError(f"duplicate block names {duplicates}")
        self.size = offset
        # pack() runs several times per control cycle: its name check and per-block
        # slices are kept here rather than rebuilt on every call.
        self._names = tuple(names)
        self._name_set = frozenset(names)
        self._slices = tuple((block.name, block.slice, block.size) for block in self.blocks)

    @classmethod
    def of_sizes(cls, entries: Sequence[tuple[str, tuple[int, ...], str]]) -> VectorLayout:
        """A layout of ``(name, shape, description)`` entries."""
        blocks, offset = [], 0
        for name, shape, description in entries:
            size = int(np.prod(shape, dtype=int))
            blocks.append(VectorBlock(name, offset, offset + size, tuple(shape), description))
            offset += size
        return cls(blocks)

    def __iter__(self) -> Iterator[VectorBlock]:
        return iter(self.blocks)

    def __len__(self) -> int:
        return len(self.blocks)

    @property
    def names(self) -> tuple[str, ...]:
        return self._names

    def block(self, name: str) -> VectorBlock:
        """The block called ``name``; raises listing the valid names."""
        for block in self.blocks:
            if block.name == name:
                return block
        raise InvalidInputError(f"no block {name!r}; valid: {list(self.names)}")

    def pack(self, values: Mapping[str, npt.ArrayLike]) -> np.ndarray:
        """The packed vector of one value per block (each raveled row-major).

        Raises:
            InvalidInputError: a missing or unknown name, or a value of the wrong size.
        """
        if values.keys() != self._name_set:
            missing = [name for name in self.names if name not in values]
            unknown = sorted(set(values) - self._name_set)
            raise InvalidInputError(
                f"packing needs {list(self.names)}: missing {missing}, unknown {unknown}"
            )
        vector = np.empty(self.size)
        for name, where, size in self._slices:
            value = np.asarray(values[name], dtype=float).ravel()
            if value.size != size:
                block = self.block(name)
                raise InvalidInputError(
                    f"{name} needs {size} entries (shape {block.shape}), got {value.size}"
                )
            vector[where] = value
        return vector

    def unpack(self, vector: npt.ArrayLike) -> dict[str, np.ndarray]:
        """Each block of a packed vector, in its :attr:`VectorBlock.shape`."""
        vector = np.asarray(vector, dtype=float).ravel()
        if vector.size != self.size:
            raise InvalidInputError(f"vector needs {self.size} entries, got {vector.size}")
        return {block.name: vector[block.slice].reshape(block.shape) for block in self.blocks}

    def expand(self, name: str, inner: VectorLayout) -> VectorLayout:
        """This layout with block ``name`` replaced by the blocks of ``inner`` (which must
        span it), named ``<name>.<inner name>``: e.g. ``parameters.box`` for the task's
        parameter ``box`` inside a solver's block ``parameters``."""
        outer = self.block(name)
        if inner.size != outer.size:
            raise InvalidInputError(
                f"{name} has {outer.size} entries, the inner layout {inner.size}"
            )
        blocks = []
        for block in self.blocks:
            if block.name != name:
                blocks.append(block)
                continue
            for item in inner:
                blocks.append(
                    VectorBlock(
                        f"{name}.{item.name}",
                        outer.start + item.start,
                        outer.start + item.stop,
                        item.shape,
                        item.description,
                    )
                )
        return VectorLayout(blocks)


def symbol_shape(symbol: ca.SX | ca.MX) -> tuple[int, ...]:
    """Row-major shape of ``vec(symbol)``: ``(columns, rows)``, ``(rows,)`` or ``()``."""
    rows, columns = symbol.shape
    if columns != 1:
        return (columns, rows)
    return () if rows == 1 and columns == 1 else (rows,)


def stack(entries: Sequence[tuple]) -> tuple[ca.SX | ca.MX, VectorLayout]:
    """Concatenate ``(name, symbol, description[, shape])`` entries into one column, and
    its layout.

    The block's shape is :func:`symbol_shape` unless given (e.g. ``(count, nq)`` for a
    ``(nq, count)`` symbol that may have one column); an empty symbol is a block of size 0.
    """
    column = ca.vertcat(*(ca.vec(entry[1]) for entry in entries))
    sizes = []
    for name, symbol, description, *shape in entries:
        shape = tuple(shape[0]) if shape else symbol_shape(symbol)
        if int(np.prod(shape, dtype=int)) != symbol.numel():
            raise InvalidInputError(f"{name}: shape {shape} for {symbol.numel()} entries")
        sizes.append((name, shape, description))
    return column, VectorLayout.of_sizes(sizes)
