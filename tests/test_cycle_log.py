"""The cycle log: step inputs that round-trip exactly, save and load, padded columns,
and the comparison a replay makes."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from secmpc_casadi.cycle import SecMPC, SecMPCOptions
from secmpc_casadi.cycle_log import CycleInputs, CycleLog, first_divergence
from secmpc_casadi.exceptions import InvalidInputError
from secmpc_casadi.measurement import MeasurementPolicy
from secmpc_casadi.problems import point_sequence

TARGETS = point_sequence.DEFAULT_TARGETS.ravel()


@pytest.fixture(scope="module")
def mpc():
    controller = SecMPC(
        point_sequence.build(), SecMPCOptions(measurements=MeasurementPolicy.REJECT)
    )
    controller.prepare()
    return controller


def test_inputs_round_trip_exactly_with_bad_values_as_standard_json():
    inputs = CycleInputs(
        0.1 + 0.2,
        np.array([1 / 3, math.nan, -math.inf]),
        None,
        {"targets": np.arange(8.0), "pose": [[1.0, 2.0], [3.0, 4.0]], "odd": "text"},
        measured_at=0.25,
    )
    text = inputs.to_text()
    json.loads(text, parse_constant=lambda c: pytest.fail(f"literal {c}"))
    back = CycleInputs.from_text(text)
    assert back.time == inputs.time and back.measured_at == 0.25 and back.qdot is None
    np.testing.assert_array_equal(back.q, inputs.q)  # NaN where NaN, bit for bit
    np.testing.assert_array_equal(back.parameters["targets"], np.arange(8.0))
    assert back.parameters["pose"].shape == (2, 2)
    assert back.parameters["odd"] == "'text'"  # not a number: kept as its text


def test_a_saved_log_loads_with_metadata_and_compares_equal(mpc, tmp_path):
    mpc.reset()
    log = CycleLog(metadata={"scenario": "point", "seed": 3})
    q, qdot = point_sequence.INITIAL_CONFIGURATION, np.zeros(3)
    for i in range(4):
        time = 0.03 * i
        inputs = CycleInputs(time, q, qdot, {"targets": TARGETS})
        report = mpc.step(time, q, qdot, {"targets": TARGETS})
        log.append(report, inputs=inputs)
        q, qdot = report.path.position(time + 0.03), report.path.velocity(time + 0.03)
    # a bad measurement is logged as NaN in the state columns, as given in the inputs
    bad = CycleInputs(0.12, [1.0, 2.0], None, {"targets": TARGETS})
    log.append(mpc.step(0.12, [1.0, 2.0], None, {"targets": TARGETS}), inputs=bad)
    path = log.save(tmp_path / "run.npz")
    loaded = CycleLog.load(path)
    assert loaded.metadata == {"scenario": "point", "seed": 3} and len(loaded) == 5
    assert np.all(np.isnan(loaded.column("q")[-1]))
    assert loaded.inputs()[-1].q.tolist() == [1.0, 2.0]
    assert first_divergence(log, loaded, 0.0) is None
    tau = loaded.column("tau")  # τ shrinks as phases pass: padded with NaN
    assert tau.ndim == 2


def test_the_first_divergence_names_the_cycle_the_output_and_the_size(mpc):
    mpc.reset()
    a, b = CycleLog(), CycleLog()
    q, qdot = point_sequence.INITIAL_CONFIGURATION, np.zeros(3)
    for i in range(3):
        report = mpc.step(0.03 * i, q, qdot, {"targets": TARGETS})
        a.append(report)
        b.append(report)
    b._rows[2]["path_positions"] = b._rows[2]["path_positions"] + 1e-6
    divergence = first_divergence(a, b, 1e-9)
    assert (divergence.cycle, divergence.quantity) == (2, "path_positions")
    assert divergence.difference == pytest.approx(1e-6)
    assert first_divergence(a, b, 1e-5) is None
    b._rows[1]["status"] = "failed"
    assert first_divergence(a, b, 1e-5).quantity == "status"


def test_a_file_that_is_no_log_is_refused_naming_it(tmp_path):
    path = tmp_path / "x.npz"
    path.write_text("not a log")
    with pytest.raises(InvalidInputError, match="not a cycle log"):
        CycleLog.load(path)
    with pytest.raises(InvalidInputError, match="cannot be replayed"):
        CycleLog(_rows=[{"time": 0.0}]).inputs()  # a log written without the step inputs
