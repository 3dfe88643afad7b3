"""``secmpc replay LOG.npz``: the controller re-run on a run's logged measurements.

A log written by ``secmpc run SCENARIO --log LOG.npz`` holds every cycle's
:class:`~secmpc_casadi.cycle_log.CycleInputs` (the time, the robot state and the
parameters exactly as the controller got them, bad values and all), the outputs
(phase, status, τ, the short path's positions and velocities at its knots) and the
run's metadata (scenario, ``--kinematic``, seed, clock, measurement policy, the
controller's options as text). :func:`replay` rebuilds the controller from the
metadata, feeds it the logged inputs one cycle after the other and compares its outputs
with the logged ones (:func:`~secmpc_casadi.cycle_log.first_divergence`).

The replay has the ideal clock's semantics: the sub-problems' time budgets are off and a
background solve's result is ready at the next cycle. A log of an ideal-clock run
replays identically (to rounding: the test checks 1e-12). A log of an honest-clock run
(the default of ``secmpc run``) was made with budgets on and background results adopted
when the emulated idle time covered their compute; its replay diverges where that made
a difference (a solve cut by its budget, a result adopted a cycle later), and the first
divergence says where.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass
from pathlib import Path

from secmpc_casadi import sims
from secmpc_casadi.cycle import SecMPC
from secmpc_casadi.cycle_log import CycleLog, Divergence, first_divergence
from secmpc_casadi.exceptions import InvalidInputError, SecMPCError
from secmpc_casadi.measurement import MeasurementPolicy

#: Default largest difference of a replayed output that still counts as identical.
REPLAY_TOLERANCE = 1e-12


@dataclass(frozen=True)
class ReplayResult:
    """What a replay found.

    Attributes:
        cycles: cycles replayed.
        divergence: the first differing cycle, or ``None``.
        realtime: the log was made on the honest clock (a divergence is then expected,
            see the module docstring).
        options_match: the rebuilt controller has the logged options.
        replayed: the replay's own log.
    """

    cycles: int
    divergence: Divergence | None
    realtime: bool
    options_match: bool
    replayed: CycleLog

    def summary(self) -> str:
        if self.divergence is None:
            text = f"replayed {self.cycles} cycles: identical to the log"
        else:
            text = f"replayed {self.cycles} cycles: {self.divergence.summary()}"
        if self.realtime:
            text += " (an honest-clock log: replays use the ideal clock's semantics)"
        if not self.options_match:
            text += " (warning: the rebuilt controller's options differ from the logged ones)"
        return text

    def document(self) -> dict:
        """The JSON document of ``secmpc replay --json``."""
        divergence = None
        if self.divergence is not None:
            divergence = dataclasses.asdict(self.divergence)
        return {
            "cycles": self.cycles,
            "identical": self.divergence is None,
            "divergence": divergence,
            "realtime_log": self.realtime,
            "options_match": self.options_match,
        }


def controller_for(metadata: dict) -> tuple[SecMPC, bool]:
    """The controller of a logged run, prepared, and whether its options are the logged
    ones; raises :class:`InvalidInputError` when the metadata names no scenario."""
    name = metadata.get("scenario")
    if name not in sims.SCENARIOS:
        raise InvalidInputError(
            f"the log names no known scenario ({name!r}); replayable: "
            f"{', '.join(sorted(_replayable()))}"
        )
    module = sims.load(name)
    scenario = getattr(module, "SCENARIO", None)
    if scenario is None:
        raise InvalidInputError(f"scenario {name!r} cannot be replayed (no Scenario object)")
    mpc = scenario.controller(bool(metadata.get("kinematic", False)))
    options = mpc.options
    overrides = {}
    if "measurements" in metadata:
        overrides["measurements"] = MeasurementPolicy(metadata["measurements"])
    if "stale_after_s" in metadata:
        overrides["stale_after_s"] = float(metadata["stale_after_s"])
    replaced = dataclasses.replace(options, **overrides)
    if replaced != options:
        mpc.close()
        mpc = SecMPC(mpc.problem, replaced)
    mpc.prepare()
    return mpc, repr(mpc.options) == metadata.get("options", repr(mpc.options))


def _replayable() -> list[str]:
    return [name for name in sims.SCENARIOS if name != "hunting"]


def replay(
    log: CycleLog, mpc: SecMPC | None = None, tolerance: float = REPLAY_TOLERANCE
) -> ReplayResult:
    """Re-run the controller of ``log`` on its inputs (see the module docstring);
    ``mpc``: a controller to reuse (built from the metadata when ``None``)."""
    inputs = log.inputs()
    options_match = True
    if mpc is None:
        mpc, options_match = controller_for(log.metadata)
    mpc.reset()
    budgets = mpc.time_budgets
    mpc.time_budgets = False
    replayed = CycleLog(metadata=dict(log.metadata, replay=True))
    try:
        for item in inputs:
            try:
                report = mpc.step(
                    item.time, item.q, item.qdot, item.parameters, measured_at=item.measured_at
                )
            except SecMPCError as error:  # a RAISE-policy log with inputs it now refuses
                raise InvalidInputError(
                    f"cycle {len(replayed)} (t = {item.time:.3f} s): the controller raised: {error}"
                ) from None
            replayed.append(report, inputs=item)
            mpc.grant(math.inf)  # background results ready at the next cycle
    finally:
        mpc.time_budgets = budgets
    divergence = first_divergence(log, replayed, tolerance)
    realtime = bool(log.metadata.get("realtime", False))
    return ReplayResult(len(replayed), divergence, realtime, options_match, replayed)


def replay_file(path: str | Path, tolerance: float = REPLAY_TOLERANCE) -> ReplayResult:
    """:func:`replay` of the log at ``path``."""
    log = CycleLog.load(path)
    if not log.metadata:
        raise InvalidInputError(f"{path}: the log has no metadata: it cannot be replayed")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return replay(log, tolerance=tolerance)
