"""What the host takes from a run: the hypervisor's steal time.

On a virtual machine the host can take a core away from the guest for tens of
milliseconds; the guest counts that time as the interrupted thread's CPU time, so such
a cycle looks long on the wall *and* on its CPU, like one that computed. ``/proc/stat``
counts the stolen time per core (``steal``, in clock ticks: 10 ms on Linux). The
simulation loop reads it around every cycle (about 25 µs, outside the cycle's compute
time), so a slow cycle can be told from a stolen one.
"""

from __future__ import annotations

import math
import os
from pathlib import Path


def steal_s(stat: Path = Path("/proc/stat")) -> float:
    """Time the hypervisor has taken so far from the cores this process may run on [s]
    (``steal`` of ``/proc/stat``, in clock ticks of 10 ms on Linux; NaN elsewhere): the
    core's own for a process pinned to one, else the sum over its cores (an upper bound
    of what its thread lost)."""
    if not hasattr(os, "sched_getaffinity"):
        return math.nan
    try:
        lines = stat.read_text().splitlines()
    except OSError:
        return math.nan
    cores = {f"cpu{core}" for core in os.sched_getaffinity(0)}
    ticks = 0
    for line in lines:
        fields = line.split()
        if fields and fields[0] in cores and len(fields) > 8:
            ticks += int(fields[8])
    return ticks / os.sysconf("SC_CLK_TCK")
