"""Python's garbage collector and the control loop.

Python frees most objects by reference counting; its cyclic collector also runs, now
and then, a full collection that traverses every object it tracks, inside whichever
call happens to allocate at that moment. After a Panda controller is built that is
about 65 000 objects (CasADi functions, solvers, the task's symbols), and one full
collection, timed after pick-and-place runs, took 22–37 ms: a cycle that triggers one
misses its budget by that much. (No full collection happened in 15 consecutive runs in
one process, and the 14–47 ms CPU-bound cycles `secmpc bench cycle` showed now and then
did not go away with the heap frozen: they are not explained by this.)

:func:`frozen_heap` moves every object alive when the loop starts to the collector's
permanent generation (``gc.freeze``), which no collection traverses: a full collection
then took 0.3–0.6 ms. Objects created inside the block are collected as usual. The
simulation loop (:func:`secmpc_casadi.sims.harness.run_loop`) runs inside it; a robot's
loop should too::

    mpc.prepare()
    with sm.frozen_heap():
        while running:
            report = mpc.step(...)
"""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Iterator


@contextlib.contextmanager
def frozen_heap() -> Iterator[None]:
    """Collect what is garbage now, then freeze every surviving object for the block
    (``gc.freeze``; ``gc.unfreeze`` at its end, so a later collection may free them). A
    block inside another (or with the heap frozen already) freezes what was created
    since and unfreezes nothing: the outermost block does."""
    outermost = gc.get_freeze_count() == 0
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        if outermost:
            gc.unfreeze()
