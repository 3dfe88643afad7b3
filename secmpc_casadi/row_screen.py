r"""Row screening: the short path solved with the few rows of each step that matter.

The short path of an arm among obstacles has many inequality rows at every step (the
pushing task: 58 collision pairs × 10 steps, and the rows of each phase), nearly all of
them satisfied by a wide margin. A dense QP solver pays for every row whatever its
bounds: DAQP forms :math:`M = A R^{-1}` for all m rows, :math:`O(m n^2)`, which was
about half of the pushing short path's solve time (``perf``: ``update_M``).

The screened NLP keeps every row of the full one except the problem's inequality rows
of every phase (:attr:`~secmpc_casadi.symbols.Role.COMMON_SHORT_PATH`), and replaces the
C of those at step i by S slots,

.. math::  s_{i,j} = \sum_c W_{i,j,c} \, g_{i,c}(z) \le 0, \qquad j = 1..S,

where the 0/1 selection :math:`W` (a parameter) picks, per step, the S rows closest to
violation at the initial guess. The rows left out are checked on the result (one
evaluation of the full rows); a result that breaks one is solved again with every row,
so screening changes how fast a path is found, never which paths are accepted.

Notation: N steps, C screened rows per step, S ≤ C slots per step; "full index" is a
row's index in the full NLP's g.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from secmpc_casadi.nlp import NlpFamily, NlpResult, NlpSolver


@dataclass(frozen=True)
class RowScreen:
    """The screened NLP of a short path and the map of its rows to the full NLP's.

    Attributes:
        family: the screened NLP, decision z, parameters [p; vec(W)], the full cost.
        kept: full indices of the rows the screened NLP keeps as they are, in its order
            (its S·N slots follow them).
        candidates: (N, C) full indices of the screened rows of each step.
        slots: S.
    """

    family: NlpFamily
    kept: np.ndarray
    candidates: np.ndarray
    slots: int

    @classmethod
    def build(
        cls,
        name: str,
        z: ca.MX,
        p: ca.MX,
        cost: ca.MX,
        g: ca.MX,
        common_rows: ca.MX,
        common_start: int,
        common_labels: Sequence,
        slots: int,
    ) -> RowScreen | None:
        """The screen of the rows ``common_rows`` (L, N), scaled, which sit in g from
        ``common_start`` on, step after step; ``None`` when none is an inequality or
        S would keep them all."""
        inequality = [j for j, label in enumerate(common_labels) if not label.equality]
        count, steps = len(inequality), common_rows.shape[1]
        if slots >= count:
            return None
        per_step = len(common_labels)
        candidates = (
            common_start + per_step * np.arange(steps)[:, None] + np.array(inequality)[None, :]
        )
        kept = np.setdiff1d(np.arange(g.numel()), candidates.ravel())
        weights = ca.MX.sym("screen", slots, count * steps)
        screened = common_rows[inequality, :]
        slot_rows = [
            ca.mtimes(weights[:, i * count : (i + 1) * count], screened[:, i]) for i in range(steps)
        ]
        rows = ca.vertcat(g[kept.tolist()], *slot_rows)
        family = NlpFamily(f"{name}_screened{slots}", z, ca.vertcat(p, ca.vec(weights)), cost, rows)
        return cls(family, kept, candidates, slots)

    def __post_init__(self) -> None:
        # Index arrays of every solve, built once (the screen runs every control cycle).
        steps, count = self.candidates.shape
        object.__setattr__(self, "_step_rows", np.arange(steps)[:, None])
        object.__setattr__(self, "_step_columns", np.arange(steps)[:, None] * count)
        object.__setattr__(self, "_slot_of_entry", np.tile(np.arange(self.slots), steps))

    def select(self, values: np.ndarray) -> np.ndarray:
        """(N, S) positions among each step's candidates of the S largest ``values``
        (the full NLP's rows in constraint units; the largest are the closest to
        violation)."""
        at_candidates = values[self.candidates]
        return np.argsort(-at_candidates, axis=1, kind="stable")[:, : self.slots]

    def weights(self, chosen: np.ndarray) -> np.ndarray:
        """vec(W) for the (N, S) candidate positions ``chosen``."""
        steps, count = self.candidates.shape
        # W is (S, C·N); vec(W) is column-major, so W[j, c] is entry c·S + j.
        columns = (self._step_columns + chosen).ravel()
        weights = np.zeros(self.slots * count * steps)
        weights[columns * self.slots + self._slot_of_entry] = 1.0
        return weights

    def solve(
        self,
        solver: NlpSolver,
        rows: Callable[[np.ndarray], np.ndarray],
        scales: np.ndarray,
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
        """One solve of the screened NLP from ``x0``, its rows chosen at ``x0``, with the
        full NLP's arguments; the result in the full NLP's terms: ``g`` every row at the
        solution (``rows``: z ↦ the full NLP's g(z, p)), ``lam_g`` the slots' multipliers
        on their rows and zero on the rows left out."""
        values = rows(x0) / scales
        chosen = self.select(values)
        index = np.concatenate([self.kept, self.candidates[self._step_rows, chosen].ravel()])
        result = solver.solve(
            x0,
            np.concatenate([p, self.weights(chosen)]),
            lbx,
            ubx,
            lbg[index],
            ubg[index],
            lam_x,
            None if lam_g is None else lam_g[index],
            **keywords,
        )
        finite = np.isfinite(result.x).all()
        full_g = rows(result.x) if finite else np.full(lbg.size, np.nan)
        full_lam = np.zeros(lbg.size)
        full_lam[index] = result.lam_g
        # A copy through vars(): dataclasses.replace reads the fields anew on every call,
        # which was a tenth of the screen's Python time.
        return NlpResult(**{**vars(result), "g": full_g, "lam_g": full_lam})
