"""What ``secmpc run`` prints and writes: the one-screen summary, plot, log, video, JSON."""

from __future__ import annotations

from collections.abc import Sequence

from secmpc_casadi.json_output import write_json
from secmpc_casadi.sims.harness import RunOutcome
from secmpc_casadi.sims.rendering import save_video


def write_outputs(
    args, summary: dict, outcome: RunOutcome, columns: Sequence[str], video_every: int
) -> None:
    """Print the summary and write the plot, log, video and JSON the options asked for.

    Args:
        args: the parsed options (``plot``, ``log``, ``json``, ``video``).
        summary: the run's JSON summary.
        outcome: the run (its log and frames).
        columns: the log columns the plot shows besides phase, τ and compute (e.g.
            ``("task_error",)`` for ``extra_task_error``).
        video_every: cycles per video frame.
    """
    print_summary(summary)
    if getattr(args, "video", None):
        frame_s = video_every * summary.get("cycle_period_s", 0.03)
        print(f"wrote {save_video(outcome.frames, args.video, frame_s)}")
    if args.plot:
        title = f"{summary['scenario']}, seed {summary['seed']}"
        outcome.log.plot(args.plot, title=title, columns=columns)
        print(f"wrote {args.plot}")
    if args.log:
        print(f"wrote {outcome.log.save(args.log)}")
    if args.json:
        write_json(summary, args.json)  # standard JSON: a NaN task error is null
        print(f"wrote {args.json}")


def print_summary(summary: dict) -> None:
    """The one-screen summary of a ``secmpc run`` of a manipulation scenario."""
    verdict = "SUCCESS" if summary["success"] else "FAILED"
    done = summary["completion_time"]
    print(
        f"{summary['scenario']} (seed {summary['seed']}, "
        f"{'kinematic' if summary['kinematic'] else 'MuJoCo'}):"
        f" {verdict}" + (f" at {done:.2f} s" if done is not None else "")
    )
    print(
        f"  progressions {summary['phase_progressions']}, backtracks {summary['backtracks']}, "
        f"missed waypoints {summary['missed_waypoints']}, fallbacks {summary['fallbacks']}"
    )
    if "gates_passed" in summary:
        print(f"  gates passed {summary['gates_passed']}, missed {summary['gate_misses']}")
    for item in summary["interventions"]:
        print(f"  intervention {item['kind']} at {item['time']:.2f} s")
    cycle = summary["cycle_ms"]
    if cycle["median"] is None:
        print(f"  no cycle ran; final task error {summary['final_task_error']:.3g}")
    else:
        print(
            f"  cycle {cycle['median']:.2f} ms median, {cycle['p99']:.2f} p99, "
            f"{cycle['max']:.1f} max over {summary['cycles']} cycles; "
            f"final task error {summary['final_task_error']:.3g}"
        )
    if summary.get("realtime"):
        scale = summary.get("compute_scale", 1.0)
        emulated = "" if scale == 1.0 else f" of a computer {scale:g} times slower"
        print(
            f"  honest clock{emulated}: {summary['late_cycles']} late cycles, "
            f"{summary['deadline_misses']} deadline misses"
        )
    for name, stats in summary["subproblem_ms"].items():
        if stats["median"] is not None:
            print(f"    {name:>10}: {stats['median']:.2f} ms median, {stats['p99']:.2f} p99")
