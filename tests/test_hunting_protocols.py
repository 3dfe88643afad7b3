"""Tests of the hunting-protocols study: the open-loop bound and a CI-sized run."""

import argparse
import json

import numpy as np
import pytest

from secmpc_casadi.benchmarks import hunting_protocols
from secmpc_casadi.benchmarks.hunting_protocols import (
    PROTOCOLS_BY_NAME,
    QUICK_PROTOCOLS,
    Distribution,
    Loop,
    Protocol,
    Start,
    draw_trial,
)
from secmpc_casadi.exceptions import InvalidInputError, InvalidOptionError
from secmpc_casadi.problems.hunting_bound import OpenLoopBound
from secmpc_casadi.timing import TimingOptions

TRIALS = 3


@pytest.fixture(scope="module")
def bound() -> OpenLoopBound:
    return OpenLoopBound(timing=TimingOptions(time_cost=1.0, ctrl_cost=1.0))


def trials(name: str, count: int = TRIALS):
    return [draw_trial(PROTOCOLS_BY_NAME[name], 0, trial) for trial in range(count)]


@pytest.mark.parametrize("name", ["random-static", "aligned-static", "random-static-drawn-start"])
def test_full_sequence_optimum_is_below_the_chain_of_one_waypoint_optima(bound, name):
    for waypoints, start in trials(name):
        result = bound.evaluate(waypoints, start)
        # the chain (v_k = 0) is a feasible point of the full problem: J_full ≤ J_chain
        assert result.full_cost <= result.chain_cost + 1e-9
        # from rest, each optimum is stationary in a common time scaling, J = 4/3 c T,
        # so the cost order is the time order
        assert result.full_cost == pytest.approx(4.0 / 3.0 * result.full_time_s, rel=1e-6)
        assert result.chain_cost == pytest.approx(4.0 / 3.0 * result.chain_time_s, rel=1e-6)
        assert result.full_time_s <= result.chain_time_s + 1e-9
        assert 0.0 < result.ratio <= 1.0


def test_chain_is_the_sum_of_rest_to_rest_closed_forms(bound):
    time_cost, ctrl_cost = bound.timing.time_cost, bound.timing.ctrl_cost
    for waypoints, start in trials("random-static"):
        distances = np.linalg.norm(np.diff(np.vstack([start, waypoints]), axis=0), axis=1)
        # rest to rest: min c τ + 12 α |Δ|² / τ³ at τ = (36 α |Δ|² / c)^{1/4}
        expected = np.sum((36.0 * ctrl_cost * distances**2 / time_cost) ** 0.25)
        assert bound.evaluate(waypoints, start).chain_time_s == pytest.approx(expected, rel=1e-9)


def test_open_loop_times_scale_with_costs_and_size_and_the_ratio_does_not(bound):
    time_cost, ctrl_cost, size = 2.0, 0.3, 1.7
    scaled = OpenLoopBound(timing=TimingOptions(time_cost=time_cost, ctrl_cost=ctrl_cost))
    factor = (ctrl_cost * size**2 / time_cost) ** 0.25
    for waypoints, start in trials("random-static", 2):
        unit = bound.evaluate(waypoints, start)
        other = scaled.evaluate(size * waypoints, size * start)
        assert other.full_time_s == pytest.approx(factor * unit.full_time_s, rel=1e-5)
        assert other.chain_time_s == pytest.approx(factor * unit.chain_time_s, rel=1e-9)
        assert other.ratio == pytest.approx(unit.ratio, rel=1e-5)


def test_draws_follow_the_protocol():
    code = PROTOCOLS_BY_NAME["code-cube-static"]
    waypoints, start = draw_trial(code, 0, 0)
    assert waypoints.shape == (5, 3)
    np.testing.assert_array_equal(start, np.zeros(3))
    assert np.all(np.abs(waypoints[:, :2]) <= 0.5)
    assert np.all((waypoints[:, 2] >= 0.5) & (waypoints[:, 2] <= 1.5))
    drawn = PROTOCOLS_BY_NAME["random-static-drawn-start"]
    waypoints, start = draw_trial(drawn, 0, 0)
    assert waypoints.shape == (5, 3)
    assert np.all(np.abs(start) <= 1.0) and np.any(start != 0)
    # same draws index and distribution: the same waypoints
    same = [PROTOCOLS_BY_NAME[name] for name in ("random-static", "random-static-alpha-10")]
    np.testing.assert_array_equal(draw_trial(same[0], 4, 2)[0], draw_trial(same[1], 4, 2)[0])


def test_protocol_validation_names_the_bad_value():
    with pytest.raises(InvalidOptionError, match="'library'"):
        Protocol("x", "x", "fast", Distribution.CUBE)
    with pytest.raises(InvalidOptionError, match="drawn start"):
        Protocol("x", "x", Loop.LIBRARY, Distribution.ALIGNED, Start.DRAWN)


def test_bound_rejects_a_wrong_shape(bound):
    with pytest.raises(InvalidInputError, match=r"\(5, 3\)"):
        bound.evaluate(np.zeros((4, 3)))


def test_quick_run(capsys):
    parser = argparse.ArgumentParser()
    hunting_protocols.add_arguments(parser)
    document = hunting_protocols.run(parser.parse_args(["--quick"]))
    json.dumps(document)  # JSON-serializable
    assert list(document["protocols"]) == list(QUICK_PROTOCOLS)
    assert "| protocol |" in capsys.readouterr().out
    for result in document["protocols"].values():
        for method in ("full", "one_phase"):
            assert result[method]["completed"] == hunting_protocols.QUICK_TRIALS
            assert len(result[method]["values"]) == hunting_protocols.QUICK_TRIALS
        assert result["open_loop"]["ratio_of_means"] <= 1.0
    static = document["protocols"]["random-static"]
    full, baseline = static["full"]["values"], static["one_phase"]["values"]
    open_full = static["open_loop"]["full"]["values"]
    chain = static["open_loop"]["chain"]["values"]
    cycle_s = PROTOCOLS_BY_NAME["random-static"].cycle_s
    # exact tracking and no jumps: the full sequence flies its open-loop optimum (Bellman
    # consistency); the baseline waits at most one cycle at each waypoint for its check
    np.testing.assert_allclose(full, open_full, atol=cycle_s / 50)
    assert np.all(np.asarray(baseline) >= np.asarray(chain) - cycle_s / 50)
    assert np.all(np.asarray(baseline) <= np.asarray(chain) + 5 * cycle_s)


def test_long_runs_report_the_change_per_paper_sized_block():
    runner = hunting_protocols.TrialRunner(time_limit_s=0.3)  # every trial ends unfinished
    protocol = PROTOCOLS_BY_NAME["reference-informed-static"]
    result = hunting_protocols.run_protocol(protocol, 2 * hunting_protocols.PAPER_TRIALS, 0, runner)
    assert result["full"]["completed"] == 0
    assert result["change_percent_per_paper_block"] == pytest.approx([0.0, 0.0])
