"""The results page (``docs/results.md``): the paper's claims beside the measured numbers.

:func:`render` builds the page from the documents of the suites ``secmpc bench all``
ran: the claims of the paper (Toussaint et al., "Sequence-of-Constraints MPC", Sec. V)
next to this library's numbers, the peers table when the ``peers`` suite ran, each
suite's own tables, and its figures. A claim whose suite did not run says so.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from secmpc_casadi.benchmarks.report import markdown_table, number

#: the one command that regenerates the page.
COMMAND = "secmpc bench all --out docs/results"

#: what the paper reports, quoted (Sec. V, "Experiments").
PAPER = {
    "hunting": "random waypoints in [−1, 1]³, perturbed: 14.1 ± 0.6 s with five 1-phase "
    "approaches → 11.2 ± 0.6 s through the full sequence (−21 %), 20 trials",
    "switch": "Fig. 5a: close to the first waypoint with straight velocity and a lateral "
    "offset, a discontinuous switch between steering through and passing and looping back",
    "regulator": "Fig. 5b, c: TimingOpt converges at an exact, definite time; a clipped "
    "regulator converges only exponentially near the waypoint",
    "cycle": "a cycle computes in less than 10 ms when perturbations are low and the warm "
    "starts close (below 5 Newton steps); it can exceed the 30 ms period otherwise",
    "success": "robust completion under the experimenter's interventions (real robot; "
    "no rate given)",
}


def _relative(path: str | None, page_dir: Path) -> str | None:
    if not path:
        return None
    return Path(os.path.relpath(Path(path).resolve(), page_dir.resolve())).as_posix()


def _hunting(result: dict | None) -> str:
    if not result:
        return "not run"
    cases = result["cases"]
    case = cases.get("random-perturbed") or next(iter(cases.values()))
    name = "random-perturbed" if "random-perturbed" in cases else next(iter(cases))
    full, single = case["full"], case["one_phase"]
    trials = result["settings"]["trials"]
    return (
        f"{name}: {single['mean']:.1f} ± {single['std']:.1f} s → {full['mean']:.1f} ± "
        f"{full['std']:.1f} s ({case['change_percent']:+.0f} %), {trials} trials; "
        f"done {full['completed']}/{trials} and {single['completed']}/{trials}"
    )


def _switch(result: dict | None) -> str:
    if not result:
        return "not run"
    if not result["switches"]:
        return "no switch in the swept range"
    item = result["switches"][0]
    kind = "discontinuous" if item["discontinuous"] else "continuous"
    return (
        f"{kind} switch at y offset {item['y_offset']:.3f}: total time "
        f"{item['total_time_below']:.2f} s → {item['total_time_above']:.2f} s"
    )


def _regulator(result: dict | None) -> str:
    if not result:
        return "not run"
    sweep = result["sweep"]
    taus, decays = sweep["timing_time_to_go"], sweep["regulator_decay_time"]
    errors = [
        abs(arrival - tau)
        for arrival, tau in zip(sweep["mpc_arrival_time"], taus, strict=True)
        if arrival is not None
    ]
    x0 = sweep["x0"]
    return (
        f"x₀ = {x0[0]:g}…{x0[-1]:g}: TimingOpt time-to-go {min(taus):.2f}–{max(taus):.2f} s "
        f"(closed-loop MPC within {number(max(errors) if errors else None, 3)} s of it); "
        f"regulator to 1 %: {min(decays):.2f}–{max(decays):.2f} s"
    )


def _cycle_rows(result: dict | None) -> list[list[Any]]:
    if not result:
        return [["cycle", "not run", "", "", ""]]
    rows = []
    for scenario, sets in result["scenarios"].items():
        for label, entry in sets.items():
            cycle = entry["cycle_ms"]
            rows.append(
                [
                    scenario,
                    label,
                    f"{number(cycle['median'])} / {number(cycle['p99'], 1)} / "
                    f"{number(cycle['max'], 1)}",
                    "yes" if cycle["p99"] is not None and cycle["p99"] < 10.0 else "no",
                    f"{entry['successes']}/{entry['runs']}",
                ]
            )
    return rows


def _environment(environment: dict) -> str:
    keys = (
        "cpu_model",
        "cores",
        "load_average_1min",
        "python",
        "casadi",
        "mujoco",
        "pinocchio",
        "numpy",
        "calibration_ms",
        "date_utc",
    )
    rows = []
    for key in keys:
        value = environment.get(key)
        if key == "calibration_ms" and value is not None:
            value = f"{value:.3f} ms (median warm timing solve, K = 5, d = 7)"
        rows.append([key, value])
    return markdown_table(["", ""], rows)


def render(
    results: dict[str, dict],
    *,
    command: str,
    quick: bool,
    page_dir: str | os.PathLike[str],
    durations: dict[str, float],
    failures: dict[str, str],
    environment: dict,
) -> str:
    """The page's markdown.

    Args:
        results: suite name → its JSON document (with ``environment``).
        command: the command that ran (stated beside :data:`COMMAND`).
        quick: the suites ran at CI size.
        page_dir: the page's folder (links to figures and JSON are relative to it).
        durations: suite name → wall time [s].
        failures: suite name → error, for suites that failed.
        environment: the machine's environment block.
    """
    page_dir = Path(page_dir)
    lines = [
        "# Results",
        "",
        f"Generated by `{COMMAND}`, the one command that regenerates this page "
        f"(this copy: `{command}`). Every suite's JSON document and figures are beside it.",
        "",
    ]
    if quick:
        lines += [
            "> **CI-sized run (`--quick`).** A check that every suite runs, not results: "
            "few trials, short runs.",
            "",
        ]
    lines += ["## Environment", "", _environment(environment), ""]
    lines += [
        "Timing numbers depend on the machine and on what else runs on it: compare them with "
        "the calibration figure, measured in the same run.",
        "",
        "## The paper's claims and the measured numbers",
        "",
        markdown_table(
            ["claim", "paper", "measured here"],
            [
                [
                    "hunting (full sequence vs 1-phase)",
                    PAPER["hunting"],
                    _hunting(results.get("hunting")),
                ],
                ["the 2D switch", PAPER["switch"], _switch(results.get("timing-2d"))],
                ["regulator", PAPER["regulator"], _regulator(results.get("regulator"))],
            ],
        ),
        "",
        f"**Cycle times** (paper: {PAPER['cycle']}) and **success per intervention** "
        f"(paper: {PAPER['success']}), from `secmpc bench cycle` (honest clock, each "
        "worker pinned to a core of its own; targets median ≤ 2 ms and p99 ≤ 10 ms at a "
        "calibration of 0.1 ms, scaled on a slower machine):",
        "",
        markdown_table(
            [
                "scenario",
                "interventions",
                "cycle median / p99 / max [ms]",
                "p99 < 10 ms",
                "success",
            ],
            _cycle_rows(results.get("cycle")),
        ),
        "",
    ]
    scenarios = results.get("scenarios")
    if scenarios:
        lines += [
            f"Success over seeds, `secmpc bench scenarios` ({scenarios['scenario']}, "
            f"{scenarios['seeds']} seeds):",
            "",
            scenarios.get("markdown", ""),
            "",
        ]
    lines += ["## Peers", ""]
    peers = results.get("peers")
    if peers:
        lines += [peers.get("markdown") or "(the peers suite wrote no table)", ""]
    elif "peers" in failures:
        lines += [f"The peers suite failed: {failures['peers']}", ""]
    else:
        lines += ["The peers suite did not run.", ""]
    lines += ["## Every suite", ""]
    for name in (*results, *(n for n in failures if n not in results)):
        seconds = durations.get(name)
        took = f", {seconds:.0f} s" if seconds is not None else ""
        lines += [f"### `secmpc bench {name}`{took}", ""]
        if name in failures:
            lines += [f"Failed: {failures[name]}", ""]
            continue
        result = results[name]
        json_path = _relative(result.get("json_path"), page_dir)
        if json_path:
            lines += [f"Data: [{Path(json_path).name}]({json_path})", ""]
        if result.get("markdown"):
            lines += [result["markdown"], ""]
        figure = _relative(result.get("figure"), page_dir)
        if figure:
            lines += [f"![{name}]({figure})", ""]
    return "\n".join(lines).rstrip() + "\n"
