"""Still frames of the MuJoCo scenarios, for the docs (``docs/images/``).

Runs each scenario on the ideal clock (deterministic: the same frames under any load)
with its default interventions, renders every few cycles offscreen and keeps one frame
per still:

- ``pushing.png``: the middle of the push (phase ``push``);
- ``pick_place_grasp.png``: the box carried by friction in the fingers, the middle of
  the carry phase; ``pick_place.png``: the middle of the placing phase;
- ``quadrotor_gates.png``: 40 % into the flight.

``secmpc bench stills --out docs/images`` writes the images the docs show.
"""

from __future__ import annotations

import argparse

import numpy as np

from secmpc_casadi.benchmarks import report
from secmpc_casadi.sims import pick_place_run, pushing_run, quadrotor_run
from secmpc_casadi.sims.harness import Clock
from secmpc_casadi.sims.scenario import Scenario, run_scenario

DESCRIPTION = "still frames of the MuJoCo scenarios (the images of docs/)"
FIGURES = ("pushing.png", "pick_place_grasp.png", "pick_place.png", "quadrotor_gates.png")
QUICK = "the pushing still only, from a 4 s run"

#: still name -> (scenario, seed, duration [s], phase whose middle is shown, or None for
#: a fraction of the run's time)
STILLS: dict[str, tuple[Scenario, int, float, int | None, float]] = {
    "pushing.png": (pushing_run.SCENARIO, 0, 30.0, 4, 0.5),
    "pick_place_grasp.png": (pick_place_run.SCENARIO, 0, 30.0, 3, 0.5),
    "pick_place.png": (pick_place_run.SCENARIO, 0, 30.0, 4, 0.5),
    "quadrotor_gates.png": (quadrotor_run.SCENARIO, 0, 10.0, None, 0.4),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the suite."""
    parser.add_argument("--seed", type=int, default=None, help="one seed for every still")
    report.add_out_argument(parser, FIGURES)


def pick_frame(times: np.ndarray, phases: np.ndarray, phase: int | None, at: float) -> int:
    """The index of the cycle shown: the one at fraction ``at`` of the cycles of
    ``phase`` (of every cycle when ``phase`` is None); raises if the phase never ran."""
    cycles = np.arange(len(times)) if phase is None else np.flatnonzero(phases == phase)
    if not cycles.size:
        raise RuntimeError(f"phase {phase} never ran: no still")
    return int(cycles[min(int(at * cycles.size), cycles.size - 1)])


def run(args: argparse.Namespace) -> dict:
    """Render the stills and print where they went."""
    import matplotlib.image

    names = ("pushing.png",) if args.quick else FIGURES
    runs: dict[tuple[str, int, float], tuple] = {}
    rows, written = [], {}
    for name in names:
        scenario, seed, duration, phase, at = STILLS[name]
        seed = seed if args.seed is None else args.seed
        duration = 4.0 if args.quick else duration
        key = (scenario.name, seed, duration)
        if key not in runs:
            report.status(f"running {scenario.name} (seed {seed}) for its stills")
            outcome, _, _ = run_scenario(
                scenario, seed, None, duration, clock=Clock(realtime=False), video_every=1
            )
            runs[key] = outcome
        outcome = runs[key]
        log = outcome.log.arrays()
        if args.quick:
            phase = None
        index = pick_frame(log["time"], log["phase"], phase, at)
        frame = outcome.frames[min(index, len(outcome.frames) - 1)]
        path = report.figure_path(args.out, name)
        matplotlib.image.imsave(path, frame)
        written[name] = {"path": path, "time_s": float(log["time"][index]), "seed": seed}
        rows.append([name, scenario.name, str(seed), f"{log['time'][index]:.2f}", path])
    table = report.markdown_table(["still", "scenario", "seed", "time [s]", "file"], rows)
    print(table)
    return {"stills": written, "markdown": table}
