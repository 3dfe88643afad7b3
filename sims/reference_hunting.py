"""The waypoint-hunting loop of the paper's own experiment code, on a perfectly tracked point.

The paper's hunting numbers (14.1 → 11.2 s) come from ``ex_hunting.cpp`` in the
authors' experiment repository (github.com/MarcToussaint/22-SecMPC, March 2022), which
drives the reference implementation's ``TimingMPC`` (rai) differently from Algorithm 1
and from :func:`secmpc_casadi.sims.point_mass.run_hunting`:

- the point follows the reference ξ* exactly, sampled every ``sample_s`` (1 ms);
- a waypoint counts as passed at the first sample within θ = ``tolerance`` (∞-norm) of
  it, whatever the timing says: no cutoff ε, no expected-transition check, no loop-back
  logic (a missed waypoint is simply re-planned to from behind);
- the timing problem (eq. TimingP) is re-solved every ``cycle_s`` (0.1 s) from the
  current state through the waypoints the controller knows;
- at every sample the waypoint being approached jumps with probability λ·``sample_s``
  (a Poisson process of rate λ) by a Gaussian step of σ per coordinate.

The full-sequence controller sees all remaining waypoints and every jump. The
1-waypoint baseline plans to stop at one waypoint. In the experiment code it is told
its next waypoint only when a jump happens (:attr:`BaselineUpdate.AT_EVENT`): it starts
with the whole sequence and never advances its own phase, and at each jump its waypoint
list is replaced by the waypoint being approached. Between a passage and the next jump
it keeps steering to the waypoint it already passed. :attr:`BaselineUpdate.AT_PASSAGE`
is the baseline as the paper's text describes it: told its next waypoint at once.
"""

from __future__ import annotations

import enum
import math
import time as wall_clock
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from secmpc_casadi.exceptions import InvalidInputError, InvalidOptionError
from secmpc_casadi.sims.point_mass import HuntingOutcome
from secmpc_casadi.timing import TimingOptions, TimingProblem, TimingResult
from secmpc_casadi.timing_plan import usable


class BaselineUpdate(enum.Enum):
    """When the 1-waypoint baseline learns its next waypoint.

    Attributes:
        AT_EVENT: at the next perturbation event after a passage (the experiment code).
        AT_PASSAGE: at the passage itself (the paper's text).
    """

    AT_EVENT = "at-event"
    AT_PASSAGE = "at-passage"


@dataclass(frozen=True)
class ReferenceHuntingOptions:
    """Options of the experiment code's hunting loop (its values are the defaults).

    Attributes:
        timing: costs of the timing problem (the code's ``TimingMPC(waypoints, 1e0)``:
            time_cost = 1 and ctrl_cost = 1², its control weight enters squared).
        tolerance: θ, ∞-norm distance at which a waypoint counts as passed.
        sample_s: simulation step, at which passages and jumps are checked [s].
        cycle_s: period of the timing re-solve [s].
        rate_hz: λ, rate of the jumps of the approached waypoint [1/s].
        sigma: σ, standard deviation of a jump per coordinate.
        time_limit_s: a trial that has not passed every waypoint by then ends [s].
        baseline_update: when the baseline learns its next waypoint.
    """

    timing: TimingOptions = field(default_factory=TimingOptions)
    tolerance: float = 0.02
    sample_s: float = 1e-3
    cycle_s: float = 0.1
    rate_hz: float = 2.0
    sigma: float = 0.05
    time_limit_s: float = 60.0
    baseline_update: BaselineUpdate = BaselineUpdate.AT_EVENT

    def __post_init__(self) -> None:
        for name in ("tolerance", "sample_s", "cycle_s", "time_limit_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InvalidOptionError(f"{name} must be positive, got {value!r}")
        for name in ("rate_hz", "sigma"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InvalidOptionError(f"{name} must be ≥ 0, got {value!r}")
        if self.rate_hz * self.sample_s > 1:
            raise InvalidOptionError(
                f"rate_hz · sample_s must be ≤ 1 (one jump per sample at most), got "
                f"{self.rate_hz} · {self.sample_s}"
            )
        steps = self.cycle_s / self.sample_s
        if abs(steps - round(steps)) > 1e-9 * steps:
            raise InvalidOptionError(
                f"cycle_s must be a multiple of sample_s, got {self.cycle_s} and {self.sample_s}"
            )
        try:
            object.__setattr__(self, "baseline_update", BaselineUpdate(self.baseline_update))
        except ValueError:
            valid = ", ".join(repr(item.value) for item in BaselineUpdate)
            raise InvalidOptionError(
                f"baseline_update must be one of {valid}, got {self.baseline_update!r}"
            ) from None


class ReferenceHunter:
    """Runs hunting trials with the experiment code's loop; its timing problems are
    built once and reused across trials.

    Args:
        dimension: d of the waypoints.
        num_waypoints: K.
        options: the loop's options.
    """

    def __init__(
        self, dimension: int, num_waypoints: int, options: ReferenceHuntingOptions | None = None
    ):
        self.dimension = int(dimension)
        self.num_waypoints = int(num_waypoints)
        self.options = options or ReferenceHuntingOptions()
        self._problems = {
            count: TimingProblem(count, self.dimension, self.options.timing)
            for count in range(1, self.num_waypoints + 1)
        }

    def run(
        self, waypoints: ArrayLike, rng: np.random.Generator, full_sequence: bool
    ) -> HuntingOutcome:
        """One trial from rest at the origin.

        Args:
            waypoints: x_{1:K}, shape (K, d); the trial perturbs a copy.
            rng: draws the jumps (their times and steps).
            full_sequence: the full-sequence controller, else the 1-waypoint baseline.

        Returns:
            The outcome; ``loop_backs`` is 0 (this loop has no loop-back logic) and
            ``cycles`` counts timing re-solves.
        """
        options = self.options
        waypoints = np.array(waypoints, dtype=float)
        if waypoints.shape != (self.num_waypoints, self.dimension):
            raise InvalidInputError(
                f"waypoints must have shape {(self.num_waypoints, self.dimension)}, "
                f"got {waypoints.shape}"
            )
        informed_at_passage = (
            not full_sequence and options.baseline_update is BaselineUpdate.AT_PASSAGE
        )
        # the controller's waypoint list and the index of its first remaining one
        known = waypoints[:1].copy() if informed_at_passage else waypoints.copy()
        first = 0
        passed = 0
        passages: list[float] = []
        jump_times: list[float] = []
        solve_ms: list[float] = []
        cycle_ms: list[float] = []
        zero = np.zeros(self.dimension)
        solution = self._solve(zero, zero, known, None, solve_ms)
        spline = solution.spline(0.0)
        steps = round(options.cycle_s / options.sample_s)
        start = 0.0
        while start < options.time_limit_s:
            cycle_start = wall_clock.perf_counter()
            times = start + options.sample_s * np.arange(steps)
            positions = spline.position(times)
            jumps = rng.random(steps) < options.rate_hz * options.sample_s
            index = 0
            while index < steps:
                # the next passage of the approached waypoint before the next jump
                jump = index + int(np.argmax(jumps[index:])) if jumps[index:].any() else steps
                stop = min(jump + 1, steps)
                errors = np.max(np.abs(positions[index:stop] - waypoints[passed]), axis=1)
                hits = np.flatnonzero(errors < options.tolerance)
                if hits.size:
                    index += int(hits[0])
                    passages.append(float(times[index]))
                    passed += 1
                    if passed == self.num_waypoints:
                        return self._outcome(True, passages, jump_times, solve_ms, cycle_ms)
                    if full_sequence:
                        first += 1
                        solution = solution.drop_first_piece()
                    elif informed_at_passage:
                        known, solution = waypoints[passed : passed + 1].copy(), None
                    if index != jump:
                        index += 1
                        continue
                if jump < steps:  # the jump comes after the passage check of its sample
                    waypoints[passed] += rng.normal(0.0, options.sigma, self.dimension)
                    jump_times.append(float(times[jump]))
                    if full_sequence:
                        known = waypoints.copy()
                    else:
                        if len(known) != 1:  # the experiment code's full reset
                            solution = None
                        known, first = waypoints[passed : passed + 1].copy(), 0
                index = jump + 1
            start = round(start + steps * options.sample_s, 12)
            x, v = spline.position(start), spline.velocity(start)
            remaining = known[first:]
            result = self._solve(x, v, remaining, solution, solve_ms, options.cycle_s)
            if usable(result):
                solution, spline = result, result.spline(start)
            cycle_ms.append((wall_clock.perf_counter() - cycle_start) * 1e3)
        return self._outcome(False, passages, jump_times, solve_ms, cycle_ms)

    def _solve(
        self,
        x: np.ndarray,
        v: np.ndarray,
        remaining: np.ndarray,
        previous: TimingResult | None,
        solve_ms: list[float],
        elapsed_s: float = 0.0,
    ) -> TimingResult:
        """Timing through ``remaining`` from (x, ẋ), warm-started from the previous
        solution shifted by the elapsed time when it has as many waypoints."""
        problem = self._problems[len(remaining)]
        warm = None
        if previous is not None and previous.num_waypoints == len(remaining):
            tau = previous.tau.copy()
            tau[0] = max(tau[0] - elapsed_s, problem.options.tau_min)
            warm = problem.guess(x, v, remaining, tau, previous.vels)
        result = problem.solve(x, v, remaining, warm_start=warm)
        solve_ms.append(result.solve_ms)
        return result

    def _outcome(self, completed, passages, jump_times, solve_ms, cycle_ms) -> HuntingOutcome:
        return HuntingOutcome(
            completed,
            passages[-1] if completed else self.options.time_limit_s,
            tuple(passages),
            0,
            len(jump_times),
            len(solve_ms),
            tuple(solve_ms),
            tuple(cycle_ms),
            tuple(jump_times),
        )
