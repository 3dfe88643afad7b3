"""``secmpc bench all``: every suite's JSON and figures under --out, and the results page."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from secmpc_casadi import benchmarks
from secmpc_casadi.benchmarks import all_suites, regulator, results_page
from secmpc_casadi.cli import main

#: every suite, at CI size (about 2.5 minutes with compiled solvers cached).
SUITES = benchmarks.SUITES


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    assert main(["bench", "all", "--quick", "--suites", *SUITES, "--out", str(out)]) == 0
    return out


def test_every_suite_writes_its_json_with_the_environment(quick_run):
    for name in SUITES:
        document = json.loads((quick_run / f"{name}.json").read_text())
        assert document["environment"]["casadi"]
        if "markdown" in document:  # the tables it printed, for the results page
            assert "\n|---" in document["markdown"] or document["markdown"].startswith("|")


def test_the_cycle_suite_names_its_slowest_cycles_with_their_cpu_time(quick_run):
    document = json.loads((quick_run / "cycle.json").read_text())
    for by_set in document["scenarios"].values():
        for entry in by_set.values():
            slowest = entry["slowest_cycles"]
            walls = [cycle["cycle_ms"] for cycle in slowest]
            assert walls == sorted(walls, reverse=True) and walls[0] == entry["cycle_ms"]["max"]
            assert all(0 < cycle["cpu_ms"] <= cycle["cycle_ms"] + 0.5 for cycle in slowest)
            for cycle in slowest:  # the cycle's own solves, each within its wall time
                solves = cycle["subproblem_ms"]
                assert set(solves) == {"waypoints", "timing", "short_path"}
                ran = [value for value in solves.values() if value is not None]
                assert all(value >= 0 for value in ran)
                assert sum(ran) <= cycle["cycle_ms"]
            assert entry["cpu_ms"]["median"] <= entry["cycle_ms"]["median"] + 0.5


def test_the_page_names_its_command_the_environment_and_the_claims(quick_run):
    page = (quick_run / "results.md").read_text()
    assert f"`{results_page.COMMAND}`" in page
    assert "--quick" in page and "CI-sized run" in page
    assert "calibration_ms" in page and "casadi" in page
    assert "14.1 ± 0.6 s" in page  # the paper's hunting claim beside ours
    assert "discontinuous switch at y offset" in page
    assert "TimingOpt time-to-go" in page
    assert "The peers suite did not run." in page or "## Peers" in page


def test_the_page_links_figures_and_data_that_exist(quick_run):
    page = (quick_run / "results.md").read_text()
    links = re.findall(r"\]\(([^)]+)\)", page)
    assert {"timing_2d.png", "regulator.png", "hunting.png", "timing.png"} <= set(links)
    for link in links:
        assert (quick_run / link).is_file(), link


def test_the_documentation_page_sits_beside_its_data(tmp_path):
    assert all_suites.page_path(str(tmp_path / "docs" / "results"), None) == (
        tmp_path / "docs" / "results.md"
    )
    assert all_suites.page_path(str(tmp_path / "out"), None) == tmp_path / "out" / "results.md"
    assert all_suites.page_path("x", "y/page.md") == Path("y/page.md")


def test_a_failing_suite_is_on_the_page_and_fails_the_command(tmp_path, monkeypatch):
    def broken(args):
        raise RuntimeError("deliberately broken")

    monkeypatch.setattr(regulator, "run", broken)
    with pytest.raises(SystemExit, match="1 suite"):
        main(["bench", "all", "--quick", "--suites", "regulator", "--out", str(tmp_path)])
    assert "deliberately broken" in (tmp_path / "results.md").read_text()
