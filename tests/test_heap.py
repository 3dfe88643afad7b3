"""The frozen heap: the objects alive when a control loop starts are out of the cyclic
collector's reach for the loop; what the loop creates is collected as usual."""

from __future__ import annotations

import gc
import weakref

import secmpc_casadi as sm


class _Node:
    def __init__(self) -> None:
        self.other: _Node | None = None


def _cycle() -> weakref.ref:
    """A reference cycle nobody holds (garbage only the cyclic collector frees)."""
    first, second = _Node(), _Node()
    first.other, second.other = second, first
    return weakref.ref(first)


def test_the_objects_alive_before_the_block_are_frozen_for_it():
    before = _Node()
    assert gc.get_freeze_count() == 0
    with sm.frozen_heap():
        assert gc.get_freeze_count() > 0
        tracked = {id(item) for item in gc.get_objects()}
        assert id(before) not in tracked  # the collectors' generations do not hold it
        created = _Node()
        assert id(created) in {id(item) for item in gc.get_objects()}
    assert gc.get_freeze_count() == 0
    assert id(before) in {id(item) for item in gc.get_objects()}


def test_garbage_made_inside_the_block_is_collected():
    with sm.frozen_heap():
        garbage = _cycle()
        assert garbage() is not None
        gc.collect()
        assert garbage() is None


def test_an_inner_block_leaves_the_outer_one_frozen():
    with sm.frozen_heap():
        with sm.frozen_heap():
            pass
        assert gc.get_freeze_count() > 0
    assert gc.get_freeze_count() == 0
