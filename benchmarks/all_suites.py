"""Every suite in one run: their JSON documents and figures under ``--out``, and the
results page.

Runs each suite of :data:`~secmpc_casadi.benchmarks.SUITES` (``peers`` and ``faults``
once they exist) in this process, one after the other, with ``--quick`` passed through,
writes ``DIR/NAME.json`` and the suite's figures into ``DIR``, and generates the results
page (:mod:`~secmpc_casadi.benchmarks.results_page`): ``docs/results.md`` for
``--out docs/results`` (the page beside the folder of its data), ``DIR/results.md``
otherwise, or ``--page PATH``. ``secmpc bench all --out docs/results`` is the command
that regenerates the documentation's page.

``--workers`` and ``--executor`` are passed to the suites with parallel trials only when
given; otherwise each suite keeps its own default (all cores for success-rate suites,
one pinned core for those that measure compute time). A suite that fails does not stop
the others: the page says so, and the command exits non-zero at the end.
"""

from __future__ import annotations

import argparse
import sys
import time
import traceback
from pathlib import Path

from secmpc_casadi import benchmarks
from secmpc_casadi.benchmarks import report, results_page, runner
from secmpc_casadi.benchmarks.trials import Executor

DESCRIPTION = "every suite: JSON and figures under --out, and the results page"
QUICK = "every suite's --quick"
FIGURES = ("results.md", "NAME.json and the figures of every suite")
PAGE_NAME = "results.md"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the run."""
    parser.add_argument(
        "--suites",
        nargs="+",
        choices=list(benchmarks.SUITES),
        default=list(benchmarks.SUITES),
        metavar="NAME",
        help=f"run only these suites (default all: {' '.join(benchmarks.SUITES)})",
    )
    parser.add_argument(
        "--page",
        metavar="PATH",
        help="the results page (default: docs/results.md for --out docs/results, "
        "else DIR/results.md)",
    )
    parser.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="trials at once, for every suite with parallel trials (default: each suite's)",
    )
    parser.add_argument(
        "--executor",
        choices=[item.value for item in Executor],
        help="for every suite with parallel trials (default: each suite's, local)",
    )
    report.add_out_argument(parser, FIGURES)


def page_path(out: str, page: str | None) -> Path:
    """``page``, else ``docs/results.md`` when ``out`` is ``…/docs/results``, else
    ``out/results.md``."""
    if page:
        return Path(page)
    folder = Path(out)
    if folder.name == "results" and folder.resolve().parent.name == "docs":
        return folder.parent / PAGE_NAME
    return folder / PAGE_NAME


def suite_arguments(name: str, args: argparse.Namespace) -> list[str]:
    """The command line ``all`` gives suite ``name``."""
    argv = ["--out", args.out, "--json", str(Path(args.out) / f"{name}.json")]
    if args.quick:
        argv.append("--quick")
    if getattr(benchmarks.load(name), "PARALLEL", False):
        if args.workers is not None:
            argv += ["--workers", str(args.workers)]
        if args.executor is not None:
            argv += ["--executor", args.executor]
    return argv


def _command(args: argparse.Namespace) -> str:
    words = ["secmpc bench all", "--out", args.out]
    if args.quick:
        words.append("--quick")
    if list(args.suites) != list(benchmarks.SUITES):
        words += ["--suites", *args.suites]
    for flag, value in (("--workers", args.workers), ("--executor", args.executor)):
        if value is not None:
            words += [flag, str(value)]
    if args.page:
        words += ["--page", args.page]
    return " ".join(words)


def run(args: argparse.Namespace) -> dict:
    """Run the suites, write the page, print the summary table."""
    results: dict[str, dict] = {}
    durations: dict[str, float] = {}
    failures: dict[str, str] = {}
    for name in report.progress(args.suites, description="suites"):
        argv = suite_arguments(name, args)
        print(f"\n## secmpc bench {name} {' '.join(argv)}\n", flush=True)
        start = time.perf_counter()
        try:
            result = runner.run(name, argv)
        except Exception as error:  # one failing suite must not hide the others' results
            traceback.print_exc(file=sys.stderr)
            failures[name] = f"{type(error).__name__}: {error}"
        else:
            result["json_path"] = argv[argv.index("--json") + 1]
            results[name] = result
        durations[name] = time.perf_counter() - start
        sys.stdout.flush()
    environment = (
        next(
            (r["environment"] for r in results.values() if r["environment"]["calibration_ms"]),
            None,
        )
        or report.environment()
    )
    page = page_path(args.out, args.page)
    page.parent.mkdir(parents=True, exist_ok=True)
    page.write_text(
        results_page.render(
            results,
            command=_command(args),
            quick=args.quick,
            page_dir=page.parent,
            durations=durations,
            failures=failures,
            environment=environment,
        )
    )
    table = report.markdown_table(
        ["suite", "status", "wall time [s]", "JSON"],
        [
            [
                name,
                "failed" if name in failures else "ok",
                f"{durations[name]:.1f}",
                "-" if name in failures else results[name]["json_path"],
            ]
            for name in args.suites
        ],
    )
    print(f"\n## summary\n\n{table}\n\ntotal {sum(durations.values()):.1f} s; wrote {page}")
    if failures:
        raise SystemExit(
            f"secmpc bench all: {len(failures)} suite(s) failed: {', '.join(failures)} "
            f"(the page {page} says why)"
        )
    return {
        "suites": {
            name: {
                "status": "failed" if name in failures else "ok",
                "seconds": durations[name],
                "json": None if name in failures else results[name]["json_path"],
                "error": failures.get(name),
            }
            for name in args.suites
        },
        "page": str(page),
        "quick": args.quick,
        "command": _command(args),
        "markdown": table,
    }
