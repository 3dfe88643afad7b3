r"""Row screening: the short path solved with the few rows of each step that matter.

The short path of an arm among obstacles has many inequality rows at every step (the
pushing task: 58 collision pairs × 10 steps, and the rows of each phase), nearly all of
them satisfied by a wide margin. A dense QP solver pays for every row whatever its
bounds: DAQP forms :math:`M = A R^{-1}` for all m rows, :math:`O(m n^2)`, which was
about half of the pushing short path's solve time (``perf``: ``update_M``).

The screened NLP keeps every row of the full one except the problem's inequality rows
of every phase (:attr:`~secmpc_casadi.symbols.Role.COMMON_SHORT_PATH`), and replaces the
C of those at step i by S slots,

.. math::  s_{i,j} = g_{i,\,c_{i,j}}(z) \le 0, \qquad j = 1..S,

where the positions :math:`c_{i,j}` (a parameter, CasADi's indexing by a symbolic
index) pick, per step, the S rows closest to violation at the initial guess. The rows
left out are checked on the result (one evaluation of the full rows); a result that
breaks one is solved again with every row, so screening changes how fast a path is
found, never which paths are accepted.

The rows of each phase (the running constraints of phase k) are transcribed at every
step too, and only the active phase's rows get finite bounds; the others are free, but
DAQP pays for them all the same (pick-and-place: 15 phase rows per step, of which 2–6
are active). The screened NLP replaces them by P = max_k r_k phase slots per step,

.. math::  h_{i,j} = g^\text{phase}_{i,\,v_{i,j}}(z), \qquad j = 1..P,

where the positions :math:`v_{i,j}` (a parameter) pick the :math:`r_{k(t_i)}` rows of the
phase active at step i and leave the other slots free (they repeat one of those rows
with infinite bounds). This selection is exact: it drops only rows that are free.

The positions were 0/1 selection matrices at first (:math:`s_i = W_i g_i`): a dense
product per step, and for pushing 4640 of the screened NLP's 5020 parameters, written
every cycle. Gathering by position computes the same rows.

Notation: N steps, C screened rows per step, S ≤ C slots per step; C_p phase rows per
step, P ≤ C_p phase slots; "full index" is a row's index in the full NLP's g.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from secmpc_casadi.nlp import NlpFamily, NlpResult, NlpSolver


@dataclass(frozen=True)
class PhaseRows:
    """Where the rows of each phase sit in the full NLP's g.

    Attributes:
        indices: (N, C_p) full indices of the phase rows of each step (every phase's,
            in phase order).
        phases: (C_p,) the phase k of each column of ``indices``.
    """

    indices: np.ndarray
    phases: np.ndarray

    @property
    def slots(self) -> int:
        """P, the most rows a phase has."""
        if not self.phases.size:
            return 0
        return int(np.bincount(self.phases).max())


@dataclass(frozen=True)
class RowScreen:
    """The screened NLP of a short path and the map of its rows to the full NLP's.

    Attributes:
        family: the screened NLP, decision z, parameters [p; vec(v); vec(c)] (the
            positions, (P, N) and (S, N), as floats), the full cost.
        kept: full indices of the rows the screened NLP keeps as they are, in its order
            (its P·N phase slots follow them, then its S·N slots).
        candidates: (N, C) full indices of the screened rows of each step (C = 0 when
            the slots would keep them all: they are then kept).
        slots: S.
        phase_rows: the phase rows, selected by v (``None``: kept as they are, when no
            phase has fewer rows than all phases together).
    """

    family: NlpFamily
    kept: np.ndarray
    candidates: np.ndarray
    slots: int
    phase_rows: PhaseRows | None = None

    @classmethod
    def build(
        cls,
        name: str,
        z: ca.MX,
        p: ca.MX,
        cost: ca.MX,
        g: ca.MX,
        common_rows: ca.MX | None,
        common_start: int,
        common_labels: Sequence,
        slots: int,
        phase_rows: PhaseRows | None = None,
    ) -> RowScreen | None:
        """The screen of the rows ``common_rows`` (L, N), scaled, which sit in g from
        ``common_start`` on, step after step, and of ``phase_rows``; ``None`` when
        neither screening drops a row (no common inequality row, or S would keep them
        all, and no phase rows or one phase holds them all)."""
        inequality = [j for j, label in enumerate(common_labels) if not label.equality]
        count = len(inequality)
        if phase_rows is not None and phase_rows.slots >= phase_rows.phases.size:
            phase_rows = None
        screens_common = common_rows is not None and 0 < slots < count
        if not screens_common and phase_rows is None:
            return None
        steps = common_rows.shape[1] if phase_rows is None else phase_rows.indices.shape[0]
        if screens_common:
            per_step = len(common_labels)
            candidates = (
                common_start + per_step * np.arange(steps)[:, None] + np.array(inequality)[None, :]
            )
        else:
            candidates, count = np.zeros((steps, 0), dtype=int), 0
        dropped = [candidates.ravel()]
        if phase_rows is not None:
            dropped.append(phase_rows.indices.ravel())
        kept = np.setdiff1d(np.arange(g.numel()), np.concatenate(dropped))
        rows, parameters = [g[kept.tolist()]], [p]
        if phase_rows is not None:
            per_step = [g[phase_rows.indices[i].tolist()] for i in range(steps)]
            _add_slots(rows, parameters, "phase_screen", phase_rows.slots, per_step)
        if count:
            screened = common_rows[inequality, :]
            per_step = [screened[:, i] for i in range(steps)]
            _add_slots(rows, parameters, "screen", slots, per_step)
        suffix = f"_screened{slots}" if count else "_phase_screened"
        family = NlpFamily(f"{name}{suffix}", z, ca.vertcat(*parameters), cost, ca.vertcat(*rows))
        return cls(family, kept, candidates, slots if count else 0, phase_rows)

    def __post_init__(self) -> None:
        # Index arrays of every solve, built once (the screen runs every control cycle).
        steps = self.candidates.shape[0]
        object.__setattr__(self, "_step_rows", np.arange(steps)[:, None])
        # Per phase k: the columns of its rows among a step's phase rows, padded to P
        # with its first row (or column 0 when it has none), and which slots are padding.
        table, padding = np.zeros((1, 0), dtype=int), np.zeros((1, 0), dtype=bool)
        if self.phase_rows is not None:
            phases, slots = self.phase_rows.phases, self.phase_rows.slots
            count_phases = int(phases.max()) + 1
            table = np.zeros((count_phases, slots), dtype=int)
            padding = np.ones((count_phases, slots), dtype=bool)
            for k in range(count_phases):
                columns = np.flatnonzero(phases == k)
                table[k] = columns[0] if columns.size else 0
                table[k, : columns.size] = columns
                padding[k, : columns.size] = False
        object.__setattr__(self, "_phase_table", table)
        object.__setattr__(self, "_phase_padding", padding)
        # The last phases' (full indices, vec(v), padding): the steps' phases change
        # only when the horizon crosses a waypoint, so most cycles reuse them.
        object.__setattr__(self, "_phase_part", (None, None))

    def select(self, values: np.ndarray) -> np.ndarray:
        """(N, S) positions among each step's candidates of the S largest ``values``
        (the full NLP's rows in constraint units; the largest are the closest to
        violation)."""
        at_candidates = values[self.candidates]
        return np.argsort(-at_candidates, axis=1, kind="stable")[:, : self.slots]

    @staticmethod
    def positions(chosen: np.ndarray) -> np.ndarray:
        """vec(c), the parameter of the (N, S) candidate positions ``chosen`` (or of the
        (N, P) phase positions: vec(v)): c is (S, N), column-major, so c_{i,j} is entry
        i·S + j, ``chosen[i, j]``."""
        return np.asarray(chosen, dtype=float).ravel()

    def phase_selection(self, phases: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, P) positions among each step's phase rows of the rows of the phase k(t_i)
        active there (``phases``, (N,) ints 1..K), and which of them are padding."""
        phases = np.asarray(phases, dtype=int)
        if phases.max(initial=0) >= self._phase_table.shape[0]:  # a phase without rows
            phases = np.where(phases < self._phase_table.shape[0], phases, 0)
        return self._phase_table[phases], self._phase_padding[phases]

    def _phase_slots(self, phases: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For the steps' ``phases``: the full indices of the phase slots' rows, vec(v),
        and which of the screened NLP's rows are padding slots."""
        key = np.asarray(phases, dtype=int).tobytes()
        last_key, last = self._phase_part
        if key != last_key:
            chosen, padding = self.phase_selection(phases)
            indices = self.phase_rows.indices[self._step_rows, chosen].ravel()
            selection = self.positions(chosen)
            free = np.zeros(self.family.ng, dtype=bool)
            free[self.kept.size : self.kept.size + padding.size] = padding.ravel()
            last = (indices, selection, free)
            object.__setattr__(self, "_phase_part", (key, last))
        return last

    def solve(
        self,
        solver: NlpSolver,
        rows: Callable[[np.ndarray], np.ndarray],
        scales: np.ndarray,
        phases: np.ndarray,
        x0: np.ndarray,
        p: np.ndarray,
        lbx: np.ndarray,
        ubx: np.ndarray,
        lbg: np.ndarray,
        ubg: np.ndarray,
        lam_x: np.ndarray | None,
        lam_g: np.ndarray | None,
        **keywords,
    ) -> NlpResult:
        """One solve of the screened NLP from ``x0``, its rows chosen at ``x0`` and for
        the active ``phases`` of the steps, with the full NLP's arguments; the result in
        the full NLP's terms: ``g`` every row at the solution (``rows``: z ↦ the full
        NLP's g(z, p)), ``lam_g`` the slots' multipliers on their rows and zero on the
        rows left out."""
        parts, parameters, free = [self.kept], [p], None
        if self.phase_rows is not None:
            indices, selection, free = self._phase_slots(phases)
            parts.append(indices)
            parameters.append(selection)
        if self.slots:
            chosen = self.select(rows(x0) / scales)
            parts.append(self.candidates[self._step_rows, chosen].ravel())
            parameters.append(self.positions(chosen))
        index = np.concatenate(parts)
        lower, upper = lbg[index], ubg[index]
        guess = None if lam_g is None else lam_g[index]
        if free is not None:
            lower[free], upper[free] = -np.inf, np.inf
            if guess is not None:
                guess[free] = 0.0
        result = solver.solve(
            x0, np.concatenate(parameters), lbx, ubx, lower, upper, lam_x, guess, **keywords
        )
        finite = np.isfinite(result.x).all()
        full_g = rows(result.x) if finite else np.full(lbg.size, np.nan)
        full_lam = np.zeros(lbg.size)  # a failed solve's multipliers mean nothing
        if finite:  # a padding slot repeats a row: only the row's own slot carries its λ
            real = slice(None) if free is None else ~free
            full_lam[index[real]] = result.lam_g[real]
        # A copy through vars(): dataclasses.replace reads the fields anew on every call,
        # which was a tenth of the screen's Python time.
        return NlpResult(**{**vars(result), "g": full_g, "lam_g": full_lam})


def _add_slots(rows: list, parameters: list, name: str, slots: int, per_step: list) -> None:
    """Append to ``rows`` the ``slots`` slot rows of each step, r_i[c_{:,i}] for the rows
    r_i of step i (``per_step``, C each), and to ``parameters`` vec(c), the positions c
    (slots × N, a parameter named ``name``, whole numbers in 0..C−1)."""
    positions = ca.MX.sym(name, slots, len(per_step))
    for i, step_rows in enumerate(per_step):
        rows.append(step_rows[positions[:, i]])
    parameters.append(ca.vec(positions))
