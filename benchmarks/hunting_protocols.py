"""Hunting protocols: which reading of the paper's study reproduces 14.1 → 11.2 s (−21 %)?

The paper ("Analysis on Analytic Settings") compares the total time through 5 perturbed
waypoints of the full-sequence timing MPC with five successive 1-waypoint approaches
and reports 14.1 ± 0.6 → 11.2 ± 0.6 s for random waypoints in [−1, 1]³ over 20 trials,
without stating the start state, costs, perturbations, tolerance or cutoff. This study
runs both methods under a list of :data:`PROTOCOLS` that vary what the text leaves open,
on two loops:

- ``library``: :func:`~secmpc_casadi.sims.point_mass.run_hunting` with
  :class:`~secmpc_casadi.timing_mpc.TimingMPC` (Algorithm 1: transitions checked when
  τ_κ < 0, cutoff ε, loop-back on a miss), the baseline being ``lookahead=1``;
- ``reference``: the loop of the paper's own experiment code,
  :class:`~secmpc_casadi.sims.reference_hunting.ReferenceHunter` (a waypoint counts at
  the first 1 ms sample within θ; the baseline learns its next waypoint at the next
  perturbation event, or at once with ``at-passage``).

Next to every closed-loop result it reports the open-loop bound on the same draws
(:mod:`secmpc_casadi.problems.hunting_bound`): the optimum T_full = Σ τ of the 5-waypoint
timing problem from rest at the start against the sum T_chain of the five rest-to-rest
1-waypoint optima. T_full ≤ T_chain, and the ratio depends on neither the costs nor the
size of the draw, only on its shape and the start.
"""

from __future__ import annotations

import argparse
import enum
import math
from dataclasses import dataclass, replace

import numpy as np

from secmpc_casadi.benchmarks.hunting import PERTURBED_RATE_HZ, PERTURBED_SIGMA
from secmpc_casadi.exceptions import InvalidOptionError
from secmpc_casadi.problems.hunting import DIMENSION, NUM_WAYPOINTS, Layout, sample_waypoints
from secmpc_casadi.problems.hunting_bound import OpenLoopBound, OpenLoopResult
from secmpc_casadi.sims.point_mass import HuntingOutcome, run_hunting
from secmpc_casadi.sims.reference_hunting import (
    BaselineUpdate,
    ReferenceHunter,
    ReferenceHuntingOptions,
)
from secmpc_casadi.timing import TimingOptions
from secmpc_casadi.timing_mpc import TimingMPC, TimingMPCOptions

DESCRIPTION = "hunting protocols vs the paper's −21 %, with the open-loop bound per protocol"

#: the paper's result: mean total time [s] of each method over 20 trials (± 0.6 s each)
PAPER_FULL_S = 11.2
PAPER_BASELINE_S = 14.1
PAPER_STD_S = 0.6
PAPER_TRIALS = 20
PAPER_RATIO = PAPER_FULL_S / PAPER_BASELINE_S
_LIBRARY_DEFAULTS = TimingMPCOptions()


class Loop(enum.Enum):
    """Which closed loop runs the trials (see the module docstring)."""

    LIBRARY = "library"
    REFERENCE = "reference"


class Distribution(enum.Enum):
    """How the waypoints of a trial are drawn.

    Attributes:
        CUBE: uniform in [−1, 1]³, the paper's text (``Layout.RANDOM``).
        UNIT_CUBE: uniform in [0, 1]³.
        CODE_CUBE: uniform in [−0.5, 0.5]² × [0.5, 1.5], the experiment code (a unit
            cube whose centre is 1 above the start).
        ALIGNED: roughly on a line (``Layout.ALIGNED``).
    """

    CUBE = "cube"
    UNIT_CUBE = "unit-cube"
    CODE_CUBE = "code-cube"
    ALIGNED = "aligned"


class Start(enum.Enum):
    """Where a trial starts, at rest.

    Attributes:
        ORIGIN: at the origin.
        DRAWN: at a sixth point drawn like the waypoints (the first of six).
    """

    ORIGIN = "origin"
    DRAWN = "drawn"


@dataclass(frozen=True)
class Protocol:
    """One reading of the paper's hunting study.

    Attributes:
        name: key in the results.
        summary: one line for the table.
        loop: the closed loop.
        distribution: how waypoints are drawn.
        start: where a trial starts.
        draws: index of the random draws; protocols with the same index and
            distribution see the same waypoints (0–3 are ``secmpc bench hunting``'s
            cases random/static, random/perturbed, aligned/static, aligned/perturbed).
        time_cost: c, weight of Σ τ [1/s].
        ctrl_cost: α, weight of Σ ψ.
        rate_hz: λ, rate of jumps of the approached waypoint [1/s].
        sigma: σ, jump step per coordinate.
        tolerance: θ̂, ∞-norm waypoint tolerance.
        cutoff_s: ε, timing cutoff (library loop only) [s].
        cycle_s: control period [s] (``run_hunting``'s and the experiment code's).
        baseline_update: when the reference loop's baseline learns its next waypoint.
        fit_baseline_from: name of a protocol whose baseline mean T fixes α here:
            α = α_from · (PAPER_BASELINE_S / T)⁴ (times scale as α^{1/4}).
    """

    name: str
    summary: str
    loop: Loop
    distribution: Distribution
    start: Start = Start.ORIGIN
    draws: int = 0
    time_cost: float = 1.0
    ctrl_cost: float = 1.0
    rate_hz: float = 0.0
    sigma: float = 0.0
    tolerance: float = _LIBRARY_DEFAULTS.waypoint_tolerance
    cutoff_s: float = _LIBRARY_DEFAULTS.cutoff_s
    cycle_s: float = 0.1
    baseline_update: BaselineUpdate = BaselineUpdate.AT_PASSAGE
    fit_baseline_from: str | None = None

    def __post_init__(self) -> None:
        for name, kind in (
            ("loop", Loop),
            ("distribution", Distribution),
            ("start", Start),
            ("baseline_update", BaselineUpdate),
        ):
            try:
                object.__setattr__(self, name, kind(getattr(self, name)))
            except ValueError:
                valid = ", ".join(repr(item.value) for item in kind)
                raise InvalidOptionError(
                    f"{name} must be one of {valid}, got {getattr(self, name)!r}"
                ) from None
        if self.distribution is Distribution.ALIGNED and self.start is Start.DRAWN:
            raise InvalidOptionError(f"{self.name}: a drawn start needs a uniform distribution")

    @property
    def timing(self) -> TimingOptions:
        """The timing problem's options."""
        return TimingOptions(time_cost=self.time_cost, ctrl_cost=self.ctrl_cost)

    def setting(self) -> dict:
        """The protocol as JSON."""
        return {
            "summary": self.summary,
            "loop": self.loop.value,
            "distribution": self.distribution.value,
            "start": self.start.value,
            "draws": self.draws,
            "time_cost": self.time_cost,
            "ctrl_cost": self.ctrl_cost,
            "rate_hz": self.rate_hz,
            "sigma": self.sigma,
            "tolerance": self.tolerance,
            "cutoff_s": self.cutoff_s if self.loop is Loop.LIBRARY else None,
            "cutoff_reference": (
                _LIBRARY_DEFAULTS.cutoff_reference.value if self.loop is Loop.LIBRARY else None
            ),
            "cycle_s": self.cycle_s,
            "baseline_update": (
                self.baseline_update.value if self.loop is Loop.REFERENCE else None
            ),
        }


_CUBE, _CODE = Distribution.CUBE, Distribution.CODE_CUBE
_CODE_LOOP = ReferenceHuntingOptions()  # the experiment code's θ, λ, σ and period
_CODE_JUMPS = {"rate_hz": _CODE_LOOP.rate_hz, "sigma": _CODE_LOOP.sigma}
_CODE_CHECK = {"tolerance": _CODE_LOOP.tolerance, "cycle_s": _CODE_LOOP.cycle_s}
_BENCH_JUMPS = {"rate_hz": PERTURBED_RATE_HZ, "sigma": PERTURBED_SIGMA}
_BENCH_JUMPS_TEXT = f"Poisson λ={PERTURBED_RATE_HZ:g}/s σ={PERTURBED_SIGMA:g}"


def _library(name: str, summary: str, distribution=_CUBE, **settings) -> Protocol:
    return Protocol(name, summary, Loop.LIBRARY, distribution, **settings)


def _reference(name: str, summary: str, distribution=_CODE, **settings) -> Protocol:
    draws = 6 if distribution is _CODE else 0
    return Protocol(name, summary, Loop.REFERENCE, distribution, draws=draws, **settings)


_AT_EVENT = {"baseline_update": BaselineUpdate.AT_EVENT}

#: every protocol of the study, in table order
PROTOCOLS: tuple[Protocol, ...] = (
    _library("random-static", "[−1,1]³, static"),
    _library("random-perturbed", f"[−1,1]³, {_BENCH_JUMPS_TEXT}", draws=1, **_BENCH_JUMPS),
    _library("aligned-static", "aligned, static", Distribution.ALIGNED, draws=2),
    _library(
        "aligned-perturbed",
        f"aligned, {_BENCH_JUMPS_TEXT}",
        Distribution.ALIGNED,
        draws=3,
        **_BENCH_JUMPS,
    ),
    _library(
        "random-static-drawn-start",
        "[−1,1]³, static, start at a drawn point",
        start=Start.DRAWN,
        draws=4,
    ),
    _library("unit-cube-static", "[0,1]³, static", Distribution.UNIT_CUBE, draws=5),
    _library("code-cube-static", "code's cube, static", _CODE, draws=6),
    _library(
        "random-static-alpha-fit",
        f"[−1,1]³, static, α fitted to a {PAPER_BASELINE_S:g} s baseline",
        fit_baseline_from="random-static",
    ),
    _library("random-static-alpha-0.1", "[−1,1]³, static,", ctrl_cost=0.1),
    _library("random-static-alpha-10", "[−1,1]³, static,", ctrl_cost=10.0),
    _library("random-static-30ms", "[−1,1]³, static, 30 ms period", cycle_s=0.03),
    _library(
        "code-cube-code-jumps",
        "code's cube, jumps, θ̂ and period",
        _CODE,
        draws=6,
        **_CODE_JUMPS,
        **_CODE_CHECK,
    ),
    _reference(
        "reference-code",
        "code as written: code's cube, jumps, baseline told at events",
        **_CODE_JUMPS,
        **_CODE_CHECK,
        **_AT_EVENT,
    ),
    _reference(
        "reference-code-no-step",
        "code, jump events of zero step",
        rate_hz=_CODE_LOOP.rate_hz,
        **_CODE_CHECK,
        **_AT_EVENT,
    ),
    _reference(
        "reference-informed", "code, baseline told at passage", **_CODE_JUMPS, **_CODE_CHECK
    ),
    _reference(
        "reference-informed-static", "code, static, baseline told at passage", **_CODE_CHECK
    ),
    _reference(
        "reference-code-random", "code on [−1,1]³", _CUBE, **_CODE_JUMPS, **_CODE_CHECK, **_AT_EVENT
    ),
    _reference(
        "reference-informed-random-static",
        "code on [−1,1]³, static, told at passage",
        _CUBE,
        **_CODE_CHECK,
    ),
)
PROTOCOLS_BY_NAME = {protocol.name: protocol for protocol in PROTOCOLS}
#: the protocols of ``--quick``: the library's static case and the experiment code
QUICK_PROTOCOLS = ("random-static", "reference-code")
QUICK_TRIALS = 3


# -- draws ----------------------------------------------------------------------------------
def draw_trial(protocol: Protocol, seed: int, trial: int) -> tuple[np.ndarray, np.ndarray]:
    """The waypoints (K, 3) and start (3,) of one trial of ``protocol``."""
    rng = np.random.default_rng((seed, protocol.draws, trial))
    count = NUM_WAYPOINTS + (protocol.start is Start.DRAWN)
    distribution = protocol.distribution
    if distribution is Distribution.CUBE:
        points = sample_waypoints(Layout.RANDOM, rng, count)
    elif distribution is Distribution.ALIGNED:
        points = sample_waypoints(Layout.ALIGNED, rng, count)
    elif distribution is Distribution.UNIT_CUBE:
        points = rng.uniform(0.0, 1.0, (count, DIMENSION))
    else:
        points = rng.uniform(-0.5, 0.5, (count, DIMENSION))
        points[:, 2] += 1.0
    if protocol.start is Start.DRAWN:
        return points[1:], points[0]
    return points, np.zeros(DIMENSION)


# -- the study --------------------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the study."""
    parser.add_argument(
        "--trials", type=int, default=None, help=f"trials per protocol (default {PAPER_TRIALS})"
    )
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument(
        "--protocol",
        action="append",
        choices=list(PROTOCOLS_BY_NAME),
        help="run only this protocol (repeatable; default all)",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help=f"CI-sized: {QUICK_TRIALS} trials of {', '.join(QUICK_PROTOCOLS)}",
    )
    parser.add_argument(
        "--open-loop-only", action="store_true", help="only the open-loop bound (fast)"
    )
    parser.add_argument("--time-limit", type=float, default=60.0, help="seconds per trial")


class TrialRunner:
    """Runs the trials of protocols; controllers and bounds are built once per
    configuration and reused across trials and protocols.

    Args:
        time_limit_s: a closed-loop trial that has not finished by then ends [s].
    """

    def __init__(self, time_limit_s: float):
        self.time_limit_s = time_limit_s
        self._library: dict[tuple, TimingMPC] = {}
        self._reference: dict[tuple, ReferenceHunter] = {}
        self._bounds: dict[tuple, OpenLoopBound] = {}

    def bound(self, protocol: Protocol) -> OpenLoopBound:
        """The open-loop bound with the protocol's costs."""
        key = (protocol.time_cost, protocol.ctrl_cost)
        if key not in self._bounds:
            self._bounds[key] = OpenLoopBound(timing=protocol.timing)
        return self._bounds[key]

    def trial(
        self, protocol: Protocol, waypoints: np.ndarray, seed: tuple, full: bool
    ) -> HuntingOutcome:
        """One closed-loop trial of ``protocol`` from rest at the origin; ``seed`` is the
        trial's draw seed, from which both methods get the same jumps."""
        rng = np.random.default_rng((*seed, 1))  # the jumps: the same for both methods
        if protocol.loop is Loop.REFERENCE:
            return self._reference_hunter(protocol).run(waypoints, rng, full)
        mpc = self._library_mpc(protocol, full)
        mpc.reset()
        mpc.set_waypoints(waypoints)
        return run_hunting(
            mpc, rng, protocol.rate_hz, protocol.sigma, protocol.cycle_s, self.time_limit_s
        )

    def _library_mpc(self, protocol: Protocol, full: bool) -> TimingMPC:
        key = (protocol.time_cost, protocol.ctrl_cost, protocol.cutoff_s, protocol.tolerance, full)
        if key not in self._library:
            options = TimingMPCOptions(
                timing=protocol.timing,
                cutoff_s=protocol.cutoff_s,
                waypoint_tolerance=protocol.tolerance,
                lookahead=None if full else 1,
            )
            mpc = TimingMPC(np.zeros((NUM_WAYPOINTS, DIMENSION)), options)
            mpc.prepare()
            self._library[key] = mpc
        return self._library[key]

    def _reference_hunter(self, protocol: Protocol) -> ReferenceHunter:
        key = (
            protocol.time_cost,
            protocol.ctrl_cost,
            protocol.tolerance,
            protocol.cycle_s,
            protocol.rate_hz,
            protocol.sigma,
            protocol.baseline_update,
        )
        if key not in self._reference:
            options = ReferenceHuntingOptions(
                timing=protocol.timing,
                tolerance=protocol.tolerance,
                cycle_s=protocol.cycle_s,
                rate_hz=protocol.rate_hz,
                sigma=protocol.sigma,
                time_limit_s=self.time_limit_s,
                baseline_update=protocol.baseline_update,
            )
            self._reference[key] = ReferenceHunter(DIMENSION, NUM_WAYPOINTS, options)
        return self._reference[key]


def _distribution(values: list[float]) -> dict:
    return {"values": values, "mean": float(np.mean(values)), "std": float(np.std(values))}


def _closed_summary(outcomes: list[HuntingOutcome]) -> dict:
    summary = _distribution([outcome.total_time for outcome in outcomes])
    solve = np.concatenate([np.asarray(outcome.solve_ms) for outcome in outcomes])
    summary["completed"] = int(sum(outcome.completed for outcome in outcomes))
    summary["loop_backs_mean"] = float(np.mean([outcome.loop_backs for outcome in outcomes]))
    summary["solve_ms_median"] = float(np.median(solve)) if solve.size else None
    return summary


def run_protocol(
    protocol: Protocol, trials: int, seed: int, runner: TrialRunner, closed_loop: bool = True
) -> dict:
    """Open-loop bound and (unless ``closed_loop`` is False) both closed loops of one
    protocol over ``trials`` trials; the result as JSON."""
    bound = runner.bound(protocol)
    open_loop: list[OpenLoopResult] = []
    outcomes: dict[str, list[HuntingOutcome]] = {"full": [], "one_phase": []}
    for trial in range(trials):
        waypoints, start = draw_trial(protocol, seed, trial)
        open_loop.append(bound.evaluate(waypoints, start))
        if not closed_loop:
            continue
        # run_hunting and the reference loop start at the origin: move the start there
        shifted = waypoints - start
        for method in outcomes:
            outcome = runner.trial(
                protocol, shifted, (seed, protocol.draws, trial), method == "full"
            )
            outcomes[method].append(outcome)
    full = _distribution([result.full_time_s for result in open_loop])
    chain = _distribution([result.chain_time_s for result in open_loop])
    ratios = [result.ratio for result in open_loop]
    result = {
        "protocol": protocol.setting(),
        "open_loop": {
            "full": full,
            "chain": chain,
            "ratio_of_means": full["mean"] / chain["mean"],
            "ratio_per_trial": {
                "min": float(np.min(ratios)),
                "median": float(np.median(ratios)),
                "max": float(np.max(ratios)),
                "fraction_at_or_below_paper": float(np.mean(np.asarray(ratios) <= PAPER_RATIO)),
            },
            "full_cost_mean": float(np.mean([r.full_cost for r in open_loop])),
            "chain_cost_mean": float(np.mean([r.chain_cost for r in open_loop])),
        },
    }
    if closed_loop:
        result["full"] = _closed_summary(outcomes["full"])
        result["one_phase"] = _closed_summary(outcomes["one_phase"])
        result["change_percent"] = 100.0 * (
            result["full"]["mean"] / result["one_phase"]["mean"] - 1.0
        )
        # the spread of a paper-sized study: the change over consecutive blocks of trials
        full_times = np.asarray(result["full"]["values"])
        baseline_times = np.asarray(result["one_phase"]["values"])
        blocks = (
            range(0, trials - PAPER_TRIALS + 1, PAPER_TRIALS) if trials >= 2 * PAPER_TRIALS else ()
        )
        result["change_percent_per_paper_block"] = [
            100.0
            * (
                full_times[i : i + PAPER_TRIALS].mean()
                / baseline_times[i : i + PAPER_TRIALS].mean()
                - 1.0
            )
            for i in blocks
        ]
    return result


def _fitted(protocol: Protocol, results: dict, run_source) -> Protocol:
    """``protocol`` with α fitted so that its source's baseline mean becomes the paper's."""
    if protocol.fit_baseline_from is None:
        return protocol
    source = PROTOCOLS_BY_NAME[protocol.fit_baseline_from]
    if source.name not in results:
        results[source.name] = run_source(source)
    baseline = results[source.name]["one_phase"]["mean"]
    ctrl_cost = source.ctrl_cost * (PAPER_BASELINE_S / baseline) ** 4
    return replace(protocol, ctrl_cost=float(ctrl_cost))


def run(args: argparse.Namespace) -> dict:
    """Run the chosen protocols, print a markdown table, return the JSON document."""
    trials = args.trials or (QUICK_TRIALS if args.quick else PAPER_TRIALS)
    if trials < 1:
        raise InvalidOptionError(f"--trials must be ≥ 1, got {trials}")
    names = args.protocol or (list(QUICK_PROTOCOLS) if args.quick else list(PROTOCOLS_BY_NAME))
    closed_loop = not args.open_loop_only
    runner = TrialRunner(args.time_limit)
    results: dict[str, dict] = {}

    def run_one(protocol: Protocol) -> dict:
        return run_protocol(protocol, trials, args.seed, runner, closed_loop)

    for name in names:
        protocol = PROTOCOLS_BY_NAME[name]
        if closed_loop:
            protocol = _fitted(protocol, results, run_one)
        elif protocol.fit_baseline_from is not None:
            continue  # the fit needs a closed-loop baseline
        results[name] = run_one(protocol)
    document = {
        "protocols": {name: results[name] for name in names if name in results},
        "paper": {
            "full_s": PAPER_FULL_S,
            "one_phase_s": PAPER_BASELINE_S,
            "std_s": PAPER_STD_S,
            "trials": PAPER_TRIALS,
            "change_percent": 100.0 * (PAPER_RATIO - 1.0),
        },
        "settings": {"trials": trials, "seed": args.seed, "time_limit_s": args.time_limit},
    }
    print_table(document)
    return document


def _mean_std(summary: dict) -> str:
    return f"{summary['mean']:.2f} ± {summary['std']:.2f}"


def print_table(document: dict) -> None:
    """The study as a markdown table (closed loop, then the open-loop bound)."""
    settings, paper = document["settings"], document["paper"]
    print(
        f"{settings['trials']} trials per protocol, seed {settings['seed']}; paper: "
        f"{paper['full_s']} ± {paper['std_s']} s vs {paper['one_phase_s']} ± {paper['std_s']} s "
        f"({paper['change_percent']:+.0f} %)"
    )
    print()
    print(
        "| protocol | setting | loop | full [s] | 1-waypoint [s] | change | open-loop full [s] "
        "| open-loop chain [s] | open-loop ratio |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for name, result in document["protocols"].items():
        protocol, bound = result["protocol"], result["open_loop"]
        alpha = (
            "" if math.isclose(protocol["ctrl_cost"], 1.0) else f" α={protocol['ctrl_cost']:.3g}"
        )
        if "full" in result:
            done = ""
            for method in ("full", "one_phase"):
                if result[method]["completed"] < settings["trials"]:
                    done += f" {method} {result[method]['completed']}/{settings['trials']} done"
            closed = (
                f"{_mean_std(result['full'])} | {_mean_std(result['one_phase'])} | "
                f"{result['change_percent']:+.1f} %{done}"
            )
        else:
            closed = "– | – | –"
        print(
            f"| {name} | {protocol['summary']}{alpha} | {protocol['loop']} | {closed} | "
            f"{_mean_std(bound['full'])} | {_mean_std(bound['chain'])} | "
            f"{bound['ratio_of_means']:.3f} |"
        )
