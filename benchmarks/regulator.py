"""Timing-optimal MPC vs a critically damped clipped linear regulator in 1D (paper Fig. 5b,c).

Both start at (x₀, ẋ₀ = 1) (for x₀ > 0 the start velocity points away from the target)
and must come to rest at the waypoint x = 0.

- TimingOpt: the K = 1 timing problem, min c τ + α ψ(x₀, ẋ₀, 0, 0, τ), solved in closed
  form; its exact time-to-go is τ. It is also run as a closed-loop MPC
  (:class:`TimingMPC`, default cutoff) with perfect tracking: every ``--cycle`` seconds
  the state is the end state of the latest reference spline, followed for one cycle.
  The actual arrival time is the end of the reference spline during whose cycle the
  waypoint is reached; by temporal (Bellman) consistency it equals the open-loop τ.
- Regulator: ẍ = clip(−2ω ẋ − ω² x, −a_max, a_max), simulated with RK4 at ``--dt``.
  Its time to 1 % decay is T₁% = inf{T : |x(t)| < 0.01 |x₀| for all t ≥ T}: the last
  time |x| ≥ 0.01 |x₀| on the simulated grid, interpolated linearly to the crossing.
  The simulation runs until ‖(x, ẋ/ω)‖ < 10⁻⁶ |x₀|, after which |x| cannot come back
  above 1 % (the unclipped critically damped response is bounded by ~2.4 ‖(x, ẋ/ω)‖).

Fair gains (the defaults): both methods start with the same acceleration and share the
same peak acceleration at the reference start ``--reference-x0`` (default 1): a_max is
the peak |ẍ| of the timing-optimal spline from there, and ω solves
−2ω ẋ₀ − ω² x₀ = ẍ_TimingOpt(0), so that the regulator's unclipped initial feedback equals
the timing-optimal initial acceleration. From larger x₀ the regulator saturates at a_max,
near the target it only converges exponentially; TimingOpt arrives at a definite time.
With ẋ₀ = 1 fixed, small x₀ are dominated by the start velocity: 1 % of a small |x₀| is
a tight threshold, so the regulator's T₁% grows as x₀ shrinks. For starts moving toward
the waypoint (ẋ₀ < 0) the initial TimingOpt acceleration can be close to zero and the
fitted ω degenerates; pass --omega there.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from secmpc_casadi.benchmarks import report
from secmpc_casadi.timing import TimingOptions, TimingProblem
from secmpc_casadi.timing_mpc import TimingMPC, TimingMPCOptions

DESCRIPTION = "1D convergence to a waypoint: timing-optimal MPC vs clipped linear regulator"
QUICK_COUNT, QUICK_PROFILES = 5, (1.0,)
QUICK = f"{QUICK_COUNT} initial errors, one acceleration profile"
FIGURES = ("regulator.png",)

DECAY_FRACTION = 0.01
SETTLED_FRACTION = 1e-6
SAMPLES_PER_CYCLE = 10
PROFILE_SAMPLES = 2000


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the study."""
    parser.add_argument(
        "--omega",
        type=float,
        default=None,
        help="regulator natural frequency ω [1/s] (default: initial feedback "
        "matches TimingOpt at --reference-x0)",
    )
    parser.add_argument(
        "--accel-clip",
        type=float,
        default=None,
        help="regulator acceleration clip a_max (default: TimingOpt's peak "
        "|acceleration| at --reference-x0)",
    )
    parser.add_argument(
        "--ctrl-cost",
        type=float,
        default=1.0,
        help="α, weight of the squared acceleration (default 1)",
    )
    parser.add_argument(
        "--time-cost", type=float, default=1.0, help="weight of the total time (default 1)"
    )
    parser.add_argument(
        "--start-velocity", type=float, default=1.0, help="initial velocity ẋ₀ (default 1)"
    )
    parser.add_argument(
        "--reference-x0",
        type=float,
        default=1.0,
        help="start x₀ the default gains are fitted at (default 1)",
    )
    parser.add_argument(
        "--profile-x0",
        type=float,
        nargs="+",
        default=[1.0, 4.0],
        help="starts x₀ of the acceleration profiles, panel (b) (default 1 4)",
    )
    parser.add_argument(
        "--x0-min",
        type=float,
        default=0.1,
        help="smallest initial error of panel (c) (default 0.1)",
    )
    parser.add_argument(
        "--x0-max", type=float, default=10.0, help="largest initial error of panel (c) (default 10)"
    )
    parser.add_argument(
        "--count", type=int, default=13, help="initial errors of panel (c), log-spaced (default 13)"
    )
    parser.add_argument("--cycle", type=float, default=0.02, help="MPC period [s] (default 0.02)")
    parser.add_argument("--cutoff", type=float, default=0.1, help="MPC cutoff ε [s] (default 0.1)")
    parser.add_argument(
        "--dt", type=float, default=1e-3, help="regulator integration step [s] (default 1e-3)"
    )
    report.add_out_argument(parser, FIGURES, aliases=("--out-dir",))


# -- timing-optimal ---------------------------------------------------------------------
def timing_optimal(problem: TimingProblem, x0: float, v0: float):
    """Open-loop K = 1 solution from (x₀, ẋ₀) to rest at 0."""
    return problem.solve([x0], [v0], [[0.0]])


def run_timing_mpc(
    mpc: TimingMPC, x0: float, v0: float, cycle_s: float, time_limit_s: float
) -> dict:
    """Closed loop with perfect tracking: one cycle along each new reference spline.

    Returns the sampled acceleration profile, the arrival time (end of the reference
    spline within the cycle that reaches the waypoint), the cycle at which the MPC
    reported DONE, and the number of cycles that re-solved (not cut off).
    """
    mpc.reset()
    time, x, v = 0.0, np.array([x0]), np.array([v0])
    times, accelerations = [], []
    arrival, done_time, solves, cycles = None, None, 0, 0
    while time <= time_limit_s:
        report = mpc.step(time, x, v)
        cycles += 1
        if report.done:
            done_time = time
            break
        if report.status is not None:
            solves += 1
        spline = report.spline
        samples = time + cycle_s * np.arange(SAMPLES_PER_CYCLE) / SAMPLES_PER_CYCLE
        times.append(samples)
        accelerations.append(spline.acceleration(samples)[:, 0])
        end = time + cycle_s
        if arrival is None and spline.times[-1] <= end:
            arrival = float(spline.times[-1])
        x, v = spline.position(end), spline.velocity(end)
        time = end
    return {
        "times": np.concatenate(times) if times else np.zeros(0),
        "accelerations": np.concatenate(accelerations) if accelerations else np.zeros(0),
        "arrival_time": arrival,
        "done_time": done_time,
        "solves": solves,
        "cycles": cycles,
    }


# -- regulator --------------------------------------------------------------------------
def regulator_acceleration(x, v, omega: float, accel_clip: float):
    """ẍ = clip(−2ω ẋ − ω² x, −a_max, a_max)."""
    return np.clip(-2.0 * omega * v - omega**2 * x, -accel_clip, accel_clip)


def simulate_regulator(
    x0: np.ndarray, v0: float, omega: float, accel_clip: float, dt: float, max_time_s: float = 1e4
) -> dict:
    """RK4 simulation of the clipped regulator from every x₀ at once until all settle.

    Returns ``times`` (N,), ``positions`` and ``accelerations`` (N, len(x₀)).
    """
    x0 = np.atleast_1d(np.asarray(x0, dtype=float))
    x, v = x0.copy(), np.full_like(x0, v0)
    settled = SETTLED_FRACTION * np.abs(x0)

    def derivative(x, v):
        return v, regulator_acceleration(x, v, omega, accel_clip)

    positions, velocities = [x.copy()], [v.copy()]
    steps = 0
    while steps * dt < max_time_s:
        k1 = derivative(x, v)
        k2 = derivative(x + 0.5 * dt * k1[0], v + 0.5 * dt * k1[1])
        k3 = derivative(x + 0.5 * dt * k2[0], v + 0.5 * dt * k2[1])
        k4 = derivative(x + dt * k3[0], v + dt * k3[1])
        x = x + dt / 6.0 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        v = v + dt / 6.0 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        positions.append(x.copy())
        velocities.append(v.copy())
        steps += 1
        if np.all(np.hypot(x, v / omega) < settled):
            break
    positions, velocities = np.array(positions), np.array(velocities)
    return {
        "times": dt * np.arange(len(positions)),
        "positions": positions,
        "velocities": velocities,
        "accelerations": regulator_acceleration(positions, velocities, omega, accel_clip),
    }


def decay_time(
    times: np.ndarray, positions: np.ndarray, x0: float, fraction: float = DECAY_FRACTION
) -> float:
    """inf{T : |x(t)| < fraction·|x₀| ∀ t ≥ T} on a sampled trajectory (linear interp.)."""
    threshold = fraction * abs(x0)
    magnitude = np.abs(positions)
    above = np.nonzero(magnitude >= threshold)[0]
    if above.size == 0:
        return 0.0
    last = above[-1]
    if last == len(times) - 1:
        return math.inf
    m0, m1 = magnitude[last], magnitude[last + 1]
    share = (m0 - threshold) / (m0 - m1) if m0 != m1 else 0.0
    return float(times[last] + share * (times[last + 1] - times[last]))


def fair_gains(problem: TimingProblem, x0: float, v0: float) -> tuple[float, float, float]:
    """(ω, a_max, ẍ_TimingOpt(0)) with equal initial and peak acceleration at (x₀, ẋ₀).

    ω > 0 solves ω² x₀ + 2ω ẋ₀ + ẍ(0) = 0; raises ValueError if there is no such root.
    """
    result = timing_optimal(problem, x0, v0)
    spline = result.spline()
    accelerations = spline.acceleration(np.linspace(0.0, spline.duration, PROFILE_SAMPLES))[:, 0]
    initial = float(accelerations[0])
    peak = float(np.max(np.abs(accelerations)))
    roots = np.roots([x0, 2.0 * v0, initial]) if x0 != 0 else np.array([-initial / (2 * v0)])
    positive = [r.real for r in np.atleast_1d(roots) if abs(r.imag) < 1e-12 and r.real > 0]
    if not positive:
        raise ValueError(
            f"no ω > 0 gives the initial TimingOpt acceleration {initial:.3g} from "
            f"x0={x0}, v0={v0}; pass --omega"
        )
    return min(positive), peak, initial


# -- figure -----------------------------------------------------------------------------
def _plot(profiles: list[dict], sweep: dict, settings: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    figure, (profile_axes, sweep_axes) = plt.subplots(
        2, 1, figsize=(7.5, 8.5), layout="constrained"
    )
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for index, profile in enumerate(profiles):
        color = colors[index % len(colors)]
        mpc = profile["mpc"]
        profile_axes.plot(
            mpc["times"],
            mpc["accelerations"],
            color=color,
            linewidth=1.8,
            label=f"TimingOpt MPC, $x_0$={profile['x0']:g}",
        )
        profile_axes.plot(
            profile["regulator_times"],
            profile["regulator_accelerations"],
            color=color,
            linewidth=1.4,
            linestyle="--",
            label=f"clipped regulator, $x_0$={profile['x0']:g}",
        )
        if mpc["arrival_time"] is not None:
            profile_axes.axvline(mpc["arrival_time"], color=color, linewidth=0.8, linestyle=":")
        profile_axes.axvline(
            profile["regulator_decay_time"], color=color, linewidth=0.8, linestyle="-."
        )
    clip = settings["accel_clip"]
    profile_axes.axhline(clip, color="gray", linewidth=0.6)
    profile_axes.axhline(-clip, color="gray", linewidth=0.6)
    horizon = max(profile["regulator_decay_time"] for profile in profiles) * 1.1
    profile_axes.set_xlim(0.0, horizon)
    profile_axes.set_xlabel("time [s]")
    profile_axes.set_ylabel(r"acceleration $\ddot x$")
    profile_axes.set_title(
        f"(b) acceleration from $(x_0, \\dot x_0={settings['start_velocity']:g})$ to rest at 0; "
        f"ω = {settings['omega']:.3g}, $a_{{max}}$ = {clip:.3g}\n"
        "dotted: TimingOpt arrival, dash-dot: regulator 1 % decay, gray: ±$a_{max}$",
        fontsize=10,
    )
    profile_axes.grid(alpha=0.3)
    profile_axes.legend(fontsize=8, ncol=2, loc="lower right")

    x0 = np.asarray(sweep["x0"])
    sweep_axes.semilogx(x0, sweep["timing_time_to_go"], "o-", label="TimingOpt exact time-to-go τ")
    arrivals = np.array([np.nan if a is None else a for a in sweep["mpc_arrival_time"]])
    sweep_axes.semilogx(
        x0,
        arrivals,
        "x",
        markersize=9,
        color="black",
        label=f"TimingOpt MPC closed-loop arrival (cycle {settings['cycle_s']:g} s)",
    )
    sweep_axes.semilogx(
        x0, sweep["regulator_decay_time"], "s--", label="clipped regulator time to 1 % decay"
    )
    sweep_axes.set_xlabel(r"initial error $x_0$")
    sweep_axes.set_ylabel("time [s]")
    sweep_axes.set_title(
        "(c) exact time-to-go (TimingOpt) vs time to 1 % decay (regulator)", fontsize=10
    )
    sweep_axes.grid(alpha=0.3, which="both")
    sweep_axes.set_ylim(bottom=0.0)
    sweep_axes.xaxis.set_major_locator(matplotlib.ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
    sweep_axes.xaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
    sweep_axes.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    sweep_axes.legend(fontsize=9)
    figure.savefig(path, dpi=120)
    plt.close(figure)


# -- study ------------------------------------------------------------------------------
def run(args: argparse.Namespace) -> dict:
    """Profiles for --profile-x0, the sweep over x₀, a table, and regulator.png."""
    for name in ("cycle", "dt", "x0_min", "x0_max"):
        if not getattr(args, name) > 0:
            raise ValueError(
                f"--{name.replace('_', '-')} must be positive, got {getattr(args, name)}"
            )
    count = QUICK_COUNT if args.quick else args.count
    profile_x0 = list(QUICK_PROFILES) if args.quick else args.profile_x0
    if count < 1:
        raise ValueError(f"--count must be at least 1, got {count}")
    v0 = args.start_velocity
    timing = TimingOptions(time_cost=args.time_cost, ctrl_cost=args.ctrl_cost)
    problem = TimingProblem(1, 1, timing)
    omega_fit, clip_fit, initial_fit = fair_gains(problem, args.reference_x0, v0)
    omega = omega_fit if args.omega is None else args.omega
    accel_clip = clip_fit if args.accel_clip is None else args.accel_clip
    if not (omega > 0 and accel_clip > 0):
        raise ValueError(f"--omega and --accel-clip must be positive, got {omega}, {accel_clip}")
    mpc = TimingMPC([[0.0]], TimingMPCOptions(timing=timing, cutoff_s=args.cutoff))

    x0_sweep = np.geomspace(args.x0_min, args.x0_max, count)
    all_x0 = np.concatenate([x0_sweep, profile_x0])
    regulator = simulate_regulator(all_x0, v0, omega, accel_clip, args.dt)
    decay = [
        decay_time(regulator["times"], regulator["positions"][:, index], start)
        for index, start in enumerate(all_x0)
    ]

    time_to_go, closed_loops, consistency = [], [], []
    for start in all_x0:
        result = timing_optimal(problem, start, v0)
        tau = float(result.tau[0])
        closed_loop = run_timing_mpc(mpc, start, v0, args.cycle, 10.0 * tau + 1.0)
        time_to_go.append(tau)
        closed_loops.append(closed_loop)
        open_loop = result.spline().acceleration(closed_loop["times"])[:, 0]
        consistency.append(float(np.max(np.abs(open_loop - closed_loop["accelerations"]))))

    profiles = []
    for index, start in enumerate(profile_x0, start=count):
        keep = regulator["times"] <= 1.2 * max(decay[index], time_to_go[index])
        profiles.append(
            {
                "x0": float(start),
                "mpc": closed_loops[index],
                "regulator_times": regulator["times"][keep],
                "regulator_accelerations": regulator["accelerations"][keep, index],
                "regulator_decay_time": decay[index],
                "timing_time_to_go": time_to_go[index],
            }
        )

    sweep = {
        "x0": x0_sweep.tolist(),
        "timing_time_to_go": time_to_go[:count],
        "mpc_arrival_time": [loop["arrival_time"] for loop in closed_loops[:count]],
        "mpc_done_time": [loop["done_time"] for loop in closed_loops[:count]],
        "regulator_decay_time": decay[:count],
        "closed_vs_open_loop_max_accel_error": consistency[:count],
    }
    settings = {
        "omega": float(omega),
        "accel_clip": float(accel_clip),
        "omega_fitted": omega_fit,
        "accel_clip_fitted": clip_fit,
        "timing_initial_acceleration": initial_fit,
        "reference_x0": args.reference_x0,
        "start_velocity": v0,
        "ctrl_cost": args.ctrl_cost,
        "time_cost": args.time_cost,
        "cycle_s": args.cycle,
        "cutoff_s": args.cutoff,
        "dt": args.dt,
        "decay_fraction": DECAY_FRACTION,
    }

    print(
        f"regulator: ω = {omega:.4f} 1/s, a_max = {accel_clip:.4f} "
        f"({'fitted' if args.omega is None else 'given'} ω, "
        f"{'fitted' if args.accel_clip is None else 'given'} clip at x0 = {args.reference_x0:g})"
    )
    table = report.markdown_table(
        ["x0", "TimingOpt τ [s]", "MPC arrival [s]", "regulator 1 % [s]", "ratio"],
        [
            [
                f"{start:.3f}",
                f"{tau:.3f}",
                report.number(arrival, 3),
                f"{regulator_time:.3f}",
                f"{regulator_time / tau:.2f}",
            ]
            for start, tau, arrival, regulator_time in zip(
                x0_sweep,
                sweep["timing_time_to_go"],
                sweep["mpc_arrival_time"],
                sweep["regulator_decay_time"],
                strict=True,
            )
        ],
    )
    print(table)

    figure_path = report.figure_path(args.out, FIGURES[0])
    _plot(profiles, sweep, settings, figure_path)
    report.status(f"wrote {figure_path}")
    return {
        "sweep": sweep,
        "profiles": [
            {
                "x0": profile["x0"],
                "timing_time_to_go": profile["timing_time_to_go"],
                "mpc_arrival_time": profile["mpc"]["arrival_time"],
                "mpc_solves": profile["mpc"]["solves"],
                "mpc_cycles": profile["mpc"]["cycles"],
                "mpc_times": profile["mpc"]["times"].tolist(),
                "mpc_accelerations": profile["mpc"]["accelerations"].tolist(),
                "regulator_decay_time": profile["regulator_decay_time"],
                "regulator_times": profile["regulator_times"][::10].tolist(),
                "regulator_accelerations": profile["regulator_accelerations"][::10].tolist(),
            }
            for profile in profiles
        ],
        "settings": settings,
        "figure": figure_path,
        "markdown": table,
    }
