"""The long-run suite's measurement, loosely, on a 1,500-cycle kinematic flight: no file
descriptor, library or thread leaks, and resident memory within a generous bound after
the warm-up (no wall-clock limits: the machine may be loaded)."""

from __future__ import annotations

from secmpc_casadi.benchmarks import long_run

CYCLES, WINDOW = 1_500, 500
MEMORY_BOUND_MB = 50.0  # generous: the run's own lists grow by about 1 MB


def test_a_long_flight_leaks_no_handles_and_little_memory():
    cycle_ms, samples, summary = long_run.long_run(
        CYCLES, sample_every=100, kinematic=True, realtime=False
    )
    assert len(cycle_ms) == CYCLES
    assert summary["gate_misses"] == 0 and summary["gates_passed"] >= 10
    result = long_run.analyse(cycle_ms, samples, WINDOW)
    growth = result["growth_after_warmup"]
    assert growth["descriptors"] <= 0
    assert growth["mapped_files"] <= 0
    assert growth["threads"] <= 0
    assert growth["rss_max_mb"] < MEMORY_BOUND_MB
    assert [w["cycles"] for w in result["windows"]] == [WINDOW] * (CYCLES // WINDOW)
