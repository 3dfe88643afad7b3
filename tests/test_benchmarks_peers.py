"""A fast run of ``secmpc bench peers --quick`` (benchmarks.peers)."""

from __future__ import annotations

import importlib
import importlib.util
import json

import pytest

from secmpc_casadi.benchmarks import peers
from secmpc_casadi.cli import main

MISSING = [name for name in peers.PEERS if importlib.util.find_spec(name) is None]


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("peers") / "peers.json"
    assert main(["bench", "peers", "--quick", "--json", str(out)]) == 0
    return json.loads(out.read_text())


def test_the_quick_run_keeps_the_limits_and_measures_every_solver(quick):
    assert quick["settings"]["quick"] and quick["environment"]["cores"] >= 1
    assert quick["settings"]["optimality_tolerance"] == peers.OPTIMALITY_TOLERANCE
    for m, rows in quick["ours"].items():
        assert all(row["usable"] and row["excess"] <= 1e-6 for row in rows), m
    one, two = quick["ours"]["1"], quick["ours"]["2"]
    assert all(b["total_s"] <= a["total_s"] + 1e-9 for a, b in zip(one, two, strict=True))
    for name in ("timing", "timing_limits"):
        entry = quick["ipopt"][name]
        assert entry["calls"] > 0 and entry["ratio_median"] > 0
    task = quick["ipopt"]["point_sequence"]
    assert task["success"] and task["waypoints"]["calls"] > 0 and task["short_path"]["calls"] > 0


@pytest.mark.skipif(bool(MISSING), reason=f"peers not importable: {MISSING}")
def test_the_quick_run_compares_against_toppra_and_ruckig(quick):
    assert all(quick["peers_available"].values())
    for m, entry in quick["toppra"].items():
        assert entry["total_ratio"]["count"] == quick["settings"]["problems"], m
        assert entry["compute_ratio"]["median"] > 0
        assert entry["toppra_max_excess"] >= 0
    assert quick["ruckig"]  # every m against the chained rest-to-rest motions
    for entry in quick["ruckig"].values():
        assert entry["total_ratio"]["count"] == quick["settings"]["problems"]
        assert entry["ruckig_max_excess"] <= 1e-6


def test_a_missing_peer_is_one_line_and_no_crash(monkeypatch, capsys):
    real = importlib.import_module

    def without_toppra(name, *rest):
        if name == "toppra":
            raise ImportError("No module named 'toppra'")
        return real(name, *rest)

    monkeypatch.setattr(peers.importlib, "import_module", without_toppra)
    modules = peers.peer_modules()
    assert modules["toppra"] is None
    lines = [line for line in capsys.readouterr().out.splitlines() if "toppra" in line]
    assert len(lines) == 1 and "not installed" in lines[0] and "[peers]" in lines[0]
    report = {
        "ours": {
            1: [{"usable": True, "excess": 0.0, "total_s": 1.0, "compute_ms": 1.0, "warm_ms": 0.5}]
        },
        "toppra": None,
        "ruckig": {},
    }
    summary = peers.summarize_path_peers(report)
    assert "total_ratio" not in summary["toppra"][1]
