"""Named blocks of packed vectors: built from the symbols, packing checks names and sizes."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from secmpc_casadi.exceptions import InvalidInputError
from secmpc_casadi.vector_layout import VectorBlock, VectorLayout, stack, symbol_shape


def test_stack_concatenates_columns_and_records_row_major_shapes():
    scalar, vector, matrix = ca.SX.sym("w"), ca.SX.sym("v", 3), ca.SX.sym("m", 2, 4)
    column, layout = stack([("w", scalar, "a"), ("v", vector, "b"), ("m", matrix, "c")])
    assert column.numel() == layout.size == 1 + 3 + 8
    assert [(b.name, b.start, b.stop, b.shape) for b in layout] == [
        ("w", 0, 1, ()),
        ("v", 1, 4, (3,)),
        ("m", 4, 12, (4, 2)),  # one row per column of the symbol
    ]
    # vec() is column-major: row j of the block is column j of the symbol.
    values = layout.unpack(np.arange(12.0))
    function = ca.Function("f", [scalar, vector, matrix], [column])
    packed = np.asarray(function(0.0, [1, 2, 3], np.arange(4.0, 12.0).reshape(4, 2).T)).ravel()
    np.testing.assert_array_equal(packed, np.arange(12.0))
    np.testing.assert_array_equal(values["m"][1], [6.0, 7.0])


def test_an_explicit_shape_keeps_one_row_per_item_for_one_column():
    _, layout = stack([("q", ca.MX.sym("q", 3, 1), "one waypoint", (1, 3))])
    assert layout.block("q").shape == (1, 3)
    with pytest.raises(InvalidInputError, match="shape"):
        stack([("q", ca.MX.sym("q", 3, 1), "bad", (2, 3))])


def test_empty_symbols_are_blocks_of_size_zero():
    assert symbol_shape(ca.SX.sym("e", 0, 1)) == (0,)
    assert symbol_shape(ca.SX.sym("e", 3, 0)) == (0, 3)
    _, layout = stack([("a", ca.SX.sym("a", 2), ""), ("e", ca.SX.sym("e", 0, 1), "")])
    assert layout.block("e").size == 0 and layout.size == 2


def test_pack_checks_names_and_sizes():
    layout = VectorLayout.of_sizes([("a", (2,), ""), ("b", (), "")])
    np.testing.assert_array_equal(layout.pack({"a": [1, 2], "b": 3}), [1, 2, 3])
    with pytest.raises(InvalidInputError, match=r"missing \['b'\]"):
        layout.pack({"a": [1, 2]})
    with pytest.raises(InvalidInputError, match=r"unknown \['c'\]"):
        layout.pack({"a": [1, 2], "b": 3, "c": 4})
    with pytest.raises(InvalidInputError, match="a needs 2 entries"):
        layout.pack({"a": [1], "b": 3})
    with pytest.raises(InvalidInputError, match="no block 'z'; valid"):
        layout.block("z")


def test_expand_splits_a_block_into_named_parts():
    outer = VectorLayout.of_sizes([("x", (1,), ""), ("parameters", (5,), ""), ("y", (1,), "")])
    inner = VectorLayout.of_sizes([("box", (4,), "pose"), ("gap", (), "width")])
    expanded = outer.expand("parameters", inner)
    assert [(b.name, b.start, b.stop) for b in expanded] == [
        ("x", 0, 1),
        ("parameters.box", 1, 5),
        ("parameters.gap", 5, 6),
        ("y", 6, 7),
    ]
    assert expanded.block("parameters.box").description == "pose"
    with pytest.raises(InvalidInputError, match="has 5 entries"):
        outer.expand("parameters", VectorLayout.of_sizes([("box", (4,), "")]))


def test_blocks_must_be_consecutive_and_unique():
    first = VectorBlock("a", 0, 2, (2,), "")
    with pytest.raises(InvalidInputError, match="does not start at 2"):
        VectorLayout([first, first])
    with pytest.raises(InvalidInputError, match="duplicate"):
        VectorLayout([first, VectorBlock("a", 2, 4, (2,), "")])
