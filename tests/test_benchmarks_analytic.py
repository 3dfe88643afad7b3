"""Tests of the analytic-setting studies benchmarks.timing_2d and benchmarks.regulator."""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest

from secmpc_casadi.benchmarks import regulator, runner, timing_2d
from secmpc_casadi.timing import TimingOptions, TimingProblem


def _arguments(name: str, *options: str) -> argparse.Namespace:
    return runner.parser(name).parse_args(list(options))


@pytest.fixture(scope="module")
def timing_2d_result(tmp_path_factory) -> dict:
    out_dir = tmp_path_factory.mktemp("timing_2d")
    return timing_2d.run(_arguments("timing-2d", "--count", "7", "--out-dir", str(out_dir)))


@pytest.fixture(scope="module")
def regulator_result(tmp_path_factory) -> dict:
    out_dir = tmp_path_factory.mktemp("regulator")
    return regulator.run(
        _arguments("regulator", "--count", "5", "--profile-x0", "1", "--out-dir", str(out_dir))
    )


# -- timing_2d ----------------------------------------------------------------------------
def test_timing_2d_shows_both_behaviours_and_one_switch(timing_2d_result):
    starts = timing_2d_result["starts"]
    flags = [start["loops_back"] for start in starts]
    assert not flags[0] and flags[-1]  # far below x_1: steer; at x_1's height: loop back
    assert sum(a != b for a, b in zip(flags, flags[1:], strict=False)) == 1
    switch = timing_2d_result["switch_y_offset"]
    last_steer = max(start["y_offset"] for start in starts if not start["loops_back"])
    first_loop = min(start["y_offset"] for start in starts if start["loops_back"])
    assert last_steer < switch < first_loop


def test_timing_2d_switch_is_discontinuous_in_time(timing_2d_result):
    (switch,) = timing_2d_result["switches"]
    assert switch["bracket"][1] - switch["bracket"][0] < 1e-6
    assert switch["total_time_above"] > switch["total_time_below"] + 0.5
    assert switch["discontinuous"]


def test_timing_2d_keeps_the_cheaper_branch(timing_2d_result):
    for start in timing_2d_result["starts"]:
        branch_costs = [c for c in (start["cost_steer"], start["cost_loop"]) if c is not None]
        assert start["cost"] == pytest.approx(min(branch_costs))
        assert min(start["tau"]) >= TimingOptions().tau_min
        assert start["total_time"] == pytest.approx(sum(start["tau"]))
        assert (start["overshoot"] > timing_2d_result["settings"]["margin"]) == start["loops_back"]


def test_timing_2d_result_is_json_and_figure_written(timing_2d_result):
    json.dumps(timing_2d_result)
    with open(timing_2d_result["figure"], "rb") as figure:
        assert figure.read(8) == b"\x89PNG\r\n\x1a\n"


# -- regulator ----------------------------------------------------------------------------
def test_decay_time_of_unclipped_regulator_matches_closed_form():
    omega = 1.5
    simulation = regulator.simulate_regulator(
        np.array([0.2, 1.0, 3.0]), 0.0, omega, accel_clip=1e9, dt=1e-3
    )
    # x(t) = x0 (1 + ωt) e^{−ωt}: solve (1 + s) e^{−s} = 0.01 for s = ωT by bisection.
    low, high = 1.0, 20.0
    for _ in range(80):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if (1 + middle) * math.exp(-middle) > 0.01 else (low, middle)
    expected = low / omega
    for index, x0 in enumerate([0.2, 1.0, 3.0]):
        measured = regulator.decay_time(simulation["times"], simulation["positions"][:, index], x0)
        assert measured == pytest.approx(expected, abs=1e-4)


def test_fair_gains_match_initial_and_peak_acceleration():
    problem = TimingProblem(1, 1, TimingOptions())
    omega, accel_clip, initial = regulator.fair_gains(problem, 1.0, 1.0)
    assert omega > 0 and accel_clip >= abs(initial)
    assert regulator.regulator_acceleration(1.0, 1.0, omega, np.inf) == pytest.approx(initial)


def test_timing_opt_arrives_in_finite_time_before_regulator_decays(regulator_result):
    sweep = regulator_result["sweep"]
    tau_min = TimingOptions().tau_min
    for tau, arrival, decay in zip(
        sweep["timing_time_to_go"],
        sweep["mpc_arrival_time"],
        sweep["regulator_decay_time"],
        strict=True,
    ):
        assert math.isfinite(tau) and tau > 0
        # closed loop with perfect tracking reproduces the open-loop arrival (up to the
        # τ ≥ τ_min clamp of the last cut-off cycle)
        assert arrival is not None and tau - 1e-9 <= arrival <= tau + tau_min + 1e-9
        assert math.isfinite(decay) and decay > tau


def test_regulator_result_is_json_and_figure_written(regulator_result):
    json.dumps(regulator_result)
    with open(regulator_result["figure"], "rb") as figure:
        assert figure.read(8) == b"\x89PNG\r\n\x1a\n"
