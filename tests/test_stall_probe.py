"""The stall probe: its output, the overlap of cycles with stalls, and a live probe
that sees a core held by a higher-priority thread."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

from secmpc_casadi import cache
from secmpc_casadi.benchmarks import cycle
from secmpc_casadi.sims import stall_probe
from secmpc_casadi.sims.stall_probe import StallProbe, overlap_s


def test_the_output_is_parsed_into_sorted_stall_intervals():
    seen = stall_probe.parse("start 1\n10.5 0.002\n3.0 0.0015\nend 1200\n", core=1)
    assert seen.realtime_priority and seen.wakeups == 1200 and seen.core == 1
    np.testing.assert_allclose(seen.stalls, [[3.0, 3.0015], [10.5, 10.502]])
    summary = seen.summary()
    assert summary["stalls"] == 2 and summary["max_stall_ms"] == pytest.approx(2.0)
    assert summary["stall_ms"] == pytest.approx(3.5) and summary["stalls_over_10_ms"] == 0
    silent = stall_probe.parse("start 0\nend 5\n", core=0)
    assert not silent.realtime_priority and silent.stalls.shape == (0, 2)


def test_a_cycle_gets_the_part_of_it_inside_stalls():
    spans = np.array([[0.0, 1.0], [2.0, 3.0], [4.0, 5.0]])
    stalls = np.array([[0.5, 2.5], [2.9, 4.2], [9.0, 9.5]])
    # cycle 0: 0.5 of the first; cycle 1: 0.5 of the first, 0.1 of the second; cycle 2: 0.2
    np.testing.assert_allclose(overlap_s(stalls, spans), [0.5, 0.6, 0.2])
    np.testing.assert_allclose(overlap_s(np.zeros((0, 2)), spans), [0.0, 0.0, 0.0])
    assert overlap_s(stalls, np.zeros((0, 2))).shape == (0,)


def test_bad_probe_settings_are_refused():
    with pytest.raises(ValueError, match="core"):
        StallProbe([])
    with pytest.raises(ValueError, match="threshold_s"):
        StallProbe([0], period_s=1e-3, threshold_s=2e-3)


def test_the_bench_places_each_cycle_in_its_cores_stalls():
    class Probe:
        cores = {1: stall_probe.parse("start 1\n10.0 0.004\nend 100\n", core=1)}

    probed = {"cycle_ms": [1.0, 5.0], "cycle_span_s": [(9.0, 9.001), (10.001, 10.006)]}
    elsewhere = {"cycle_ms": [1.0], "cycle_span_s": [(10.0, 10.001)], "core": 0}
    unpinned = {"cycle_ms": [1.0], "cycle_span_s": [(10.0, 10.001)], "core": None}
    outcomes = [{**probed, "core": 1}, elsewhere, unpinned]
    cycle._add_stalls(outcomes, Probe())
    np.testing.assert_allclose(outcomes[0]["cycle_stall_ms"], [0.0, 3.0])
    assert all(np.isnan(outcome["cycle_stall_ms"][0]) for outcome in outcomes[1:])


def _realtime_allowed() -> bool:
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(2))
    except (PermissionError, AttributeError):
        return False
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    return True


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="needs Linux affinity")
def test_a_live_probe_sees_its_core_held_by_a_higher_priority_thread():
    if not _realtime_allowed():
        pytest.skip("this user may not set real-time priorities")
    core = max(os.sched_getaffinity(0))
    saved = os.sched_getaffinity(0)
    with StallProbe([core]) as probe:
        time.sleep(0.05)
        os.sched_setaffinity(0, {core})
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(2))  # above the probe's 1
        try:
            start = time.perf_counter()
            while time.perf_counter() - start < 0.03:  # hold the core for 30 ms
                pass
            end = time.perf_counter()
        finally:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
            os.sched_setaffinity(0, saved)
        time.sleep(0.05)
    seen = probe.cores[core]
    assert seen.realtime_priority and seen.wakeups >= 50
    held = overlap_s(seen.stalls, [[start, end]])[0]
    assert 0.02 <= held <= end - start  # the probe waited behind the spin


def test_the_probe_is_run_only_while_the_cache_trusts_it(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("SECMPC_CACHE_DIR", str(folder))
    program = stall_probe.binary()
    cache.verify(program)  # built and recorded like a solver's library
    assert stall_probe.binary() == program  # found again, not rebuilt
    program.chmod(0o777)
    with pytest.warns(UserWarning, match="writable by group or others.*rebuilding"):
        assert stall_probe.binary() == program
    cache.verify(program)
