"""``secmpc run hunting``: one waypoint-hunting run with a summary, a plot and JSON.

Runs the full-sequence timing MPC and, on the same waypoints and interventions, the
baseline of successive 1-waypoint approaches, on a perfectly tracked point mass.

Interventions: ``none``; ``default``, two scripted jumps of the waypoint being approached
(0.3 along a random direction at 1.5 s and 4.0 s); ``poisson``, the Poisson process of the
hunting study (rate ``--rate``, step ``--sigma``).
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from secmpc_casadi import arguments
from secmpc_casadi.json_output import write_json
from secmpc_casadi.problems.hunting import Layout, sample_waypoints
from secmpc_casadi.sims.point_mass import HuntingOutcome, run_hunting
from secmpc_casadi.timing_mpc import TimingMPC, TimingMPCOptions

INTERVENTIONS = ("none", "default", "poisson")
_SCRIPTED_TIMES_S = (1.5, 4.0)
_SCRIPTED_STEP = 0.3


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``secmpc run hunting``."""
    parser.add_argument(
        "--seed",
        type=arguments.non_negative_int,
        default=0,
        help="seed of waypoints and interventions",
    )
    parser.add_argument("--layout", choices=[item.value for item in Layout], default="random")
    parser.add_argument(
        "--interventions",
        choices=INTERVENTIONS,
        default="default",
        help="perturbations of the approached waypoint (default %(default)s)",
    )
    parser.add_argument(
        "--rate", type=arguments.non_negative_float, default=10.0, help="poisson rate λ [1/s]"
    )
    parser.add_argument(
        "--sigma", type=arguments.non_negative_float, default=0.02, help="poisson step σ"
    )
    parser.add_argument(
        "--duration", type=arguments.duration_s, default=60.0, help="time limit [s]"
    )
    parser.add_argument("--plot", metavar="OUT.png", help="write a plot of both runs")
    parser.add_argument("--json", metavar="OUT.json", help="write the summary as JSON")


def _scripted(rng: np.random.Generator, interventions: str, dimension: int):
    if interventions != "default":
        return ()
    jumps = []
    for time in _SCRIPTED_TIMES_S:
        direction = rng.normal(size=dimension)
        jumps.append((time, _SCRIPTED_STEP * direction / np.linalg.norm(direction)))
    return jumps


def _summary(outcome: HuntingOutcome, trace: list) -> dict:
    cycle = np.asarray(outcome.cycle_ms)
    return {
        "success": outcome.completed,
        "completion_time": outcome.total_time if outcome.completed else None,
        "backtracks": 0,
        "phase_progressions": len(outcome.passage_times),
        "loop_backs": outcome.loop_backs,
        "passage_times": list(outcome.passage_times),
        "interventions": [{"time": t, "kind": "move_waypoint"} for t in outcome.intervention_times],
        "cycle_ms": {
            "median": float(np.median(cycle)),
            "p99": float(np.percentile(cycle, 99)),
            "max": float(np.max(cycle)),
        },
        "cycles": outcome.cycles,
        "trace_cycles": len(trace),
    }


def run(args: argparse.Namespace) -> dict:
    """Run both methods, print the summary, write the plot and JSON on request."""
    waypoints = sample_waypoints(args.layout, np.random.default_rng(args.seed))
    base = TimingMPCOptions()
    methods = {"full": base, "one_phase": dataclasses.replace(base, lookahead=1)}
    results, traces = {}, {}
    for name, options in methods.items():
        rng = np.random.default_rng((args.seed, 1))
        scripted = _scripted(
            np.random.default_rng((args.seed, 2)), args.interventions, waypoints.shape[1]
        )
        rate = args.rate if args.interventions == "poisson" else 0.0
        trace: list = []
        mpc = TimingMPC(waypoints, options)
        mpc.prepare()  # compile before the run: cycle times are those of a running loop
        outcome = run_hunting(
            mpc,
            rng,
            rate,
            args.sigma,
            time_limit_s=args.duration,
            scripted=scripted,
            trace=trace,
        )
        results[name], traces[name] = _summary(outcome, trace), trace
    _print(results, args)
    summary = {
        "scenario": "hunting",
        "layout": args.layout,
        "seed": args.seed,
        "interventions_mode": args.interventions,
        **results["full"],
        "baseline_one_phase": results["one_phase"],
    }
    if args.plot:
        plot(traces, args.plot)
        print(f"wrote {args.plot}")
    if args.json:
        write_json(summary, args.json)  # standard JSON: no NaN literals
        print(f"wrote {args.json}")
    return summary


def _print(results: dict, args: argparse.Namespace) -> None:
    print(
        f"hunting: 5 waypoints ({args.layout}, seed {args.seed}), interventions "
        f"{args.interventions}"
    )
    for name, label in (
        ("full", "SecMPC timing, full sequence"),
        ("one_phase", "baseline, 1-waypoint approaches"),
    ):
        r = results[name]
        done = f"{r['completion_time']:.2f} s" if r["success"] else f"not done in {args.duration} s"
        print(
            f"  {label:34s} {done:>10s}  loop-backs {r['loop_backs']}  "
            f"interventions {len(r['interventions'])}  cycle {r['cycle_ms']['median']:.2f} ms "
            f"median / {r['cycle_ms']['p99']:.2f} ms p99"
        )


def plot(traces: dict[str, list], path: str) -> None:
    """Paths in the x-y plane, and τ_κ and phase over time, for both methods."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (path_axis, tau_axis) = plt.subplots(1, 2, figsize=(12, 5))
    colours = {"full": "tab:blue", "one_phase": "tab:orange"}
    labels = {"full": "full sequence", "one_phase": "1-waypoint approaches"}
    for name, trace in traces.items():
        positions = np.array([entry["x"] for entry in trace])
        times = np.array([entry["time"] for entry in trace])
        path_axis.plot(positions[:, 0], positions[:, 1], color=colours[name], label=labels[name])
        tau0 = np.array([entry["tau"][0] if len(entry["tau"]) else np.nan for entry in trace])
        tau_axis.plot(times, tau0, color=colours[name], label=f"τ_κ, {labels[name]}")
    final = traces["full"][-1]["waypoints"]
    initial = traces["full"][0]["waypoints"]
    path_axis.scatter(
        initial[:, 0], initial[:, 1], marker="x", color="grey", label="initial waypoints"
    )
    path_axis.scatter(
        final[:, 0], final[:, 1], marker="o", facecolors="none", color="k", label="final waypoints"
    )
    for k, point in enumerate(final, start=1):
        path_axis.annotate(str(k), point[:2], textcoords="offset points", xytext=(4, 4))
    path_axis.set(xlabel="x", ylabel="y", title="point-mass paths (x-y projection)")
    path_axis.set_aspect("equal", adjustable="datalim")
    path_axis.legend(fontsize=8)
    twin = tau_axis.twinx()
    for name, trace in traces.items():
        twin.step(
            [e["time"] for e in trace],
            [e["phase"] for e in trace],
            where="post",
            color=colours[name],
            linestyle=":",
            alpha=0.7,
        )
    twin.set_ylabel("phase κ (dotted)")
    tau_axis.set(
        xlabel="time [s]", ylabel="τ_κ: time to the next waypoint [s]", title="timing over the run"
    )
    tau_axis.legend(fontsize=8, loc="upper right")
    figure.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    plt.close(figure)
