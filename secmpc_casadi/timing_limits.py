r"""Hard limits of the timing spline: the NLP's rows, the check of a result, and a
feasible initial timing.

On a cubic piece of duration h between knots (x₀, v₀) and (x₁, v₁), Δ = x₁ − x₀,
written in the limits' own units (so a row's tolerance is a tolerance on the limit):

- jerk, constant: j = 6 (−2Δ + h (v₀ + v₁)) / h³;
- acceleration, linear in t, extremal at the ends:
  a(0) = 2 (3Δ − h (v₁ + 2v₀)) / h²,  a(h) = (−6Δ + h (4v₁ + 2v₀)) / h²;
- velocity, quadratic in s = t/h with Bernstein control points
  (v₀, c₁, v₁), c₁ = 3Δ/h − v₀ − v₁. The piece is split into N segments and the limit
  is put on the interior control points of each segment (de Casteljau): by the convex
  hull property the velocity never exceeds them, so the rows are *sufficient*, smooth
  and, for a fixed h, linear in the knots. They are conservative by at most
  |j| h² / (8 N²) (a segment's middle control point lies |q''| L²/8 off the curve).
  The knot velocities themselves are bounds of the decisions (v₀ is measured).

A result is checked on the spline itself, not on these rows: the exact maxima of
each piece (:func:`~secmpc_casadi.splines.cubic_piece_peaks`) against the limits. The
first piece may start above the velocity limit (a measured v₀): there the bound of
the rows and of the check is max(V, |v₀|).

A feasible start: knot velocities clipped to a fraction of the velocity limit, then
each piece lengthened (doubling, then a grid search on the same rows) until its rows hold.
With fixed knot velocities every row tends to a value inside the limits as h → ∞
(acceleration and jerk → 0, velocity → a blend of v₀ and v₁), so such a duration
exists whenever |v₀| is not above the limit.
"""

from __future__ import annotations

import math

import numpy as np

from secmpc_casadi.splines import CubicSpline

#: Names of the limits, as in :class:`~secmpc_casadi.timing.TimingOptions`, with the
#: derivative order each bounds.
LIMIT_ORDERS = {"max_velocity": 1, "max_acceleration": 2, "max_jerk": 3}
#: Velocity segments per interval of the one-piece problem; with m pieces per interval
#: each piece has N = ⌊this / m⌋ ≥ 1 (N·m ≤ this: see :func:`velocity_segments`).
SEGMENTS_PER_INTERVAL = 4
_ROW_ORDER = ("max_jerk", "max_acceleration", "max_velocity")
_GUESS_VELOCITY_FRACTION = 0.5  # knot velocities of the feasible start, of the limit
_DOUBLINGS = 40
_GRID_POINTS, _GRID_ROUNDS = 16, 2  # the feasible start's resolution: 16^−2 = 2^−8


def velocity_segments(pieces_per_interval: int) -> int:
    """N, the velocity segments of each piece: max(1, ⌊4 / m⌋).

    The rows are sufficient for any N; a smaller N is more conservative by at most
    |j| h² / (8 N²) with h = τ/m, so m pieces of N = ⌊4/m⌋ segments are never more
    conservative per interval than the one-piece problem's 4 segments when m divides 4
    (m = 2: the same control points), and a third fewer rows than N = ⌈4/m⌉ at m = 3.
    Measured on ``secmpc bench peers`` (K = 5, d = 7): m = 3 with N = 1 lengthens the
    total time by 0.2–0.3 % over N = 2 and cuts IPOPT's time by about 40 %.
    """
    return max(1, SEGMENTS_PER_INTERVAL // pieces_per_interval)


def limited_quantities(x0, v0, x1, v1, h, segments: int) -> dict[str, list]:
    """The quantities each limit bounds on one piece, for numpy arrays and CasADi alike.

    Returns:
        ``{"max_jerk": [j], "max_acceleration": [a(0), a(h)], "max_velocity": [the
        interior control points of the N segments]}``, each entry shaped like x0.
    """
    delta = x1 - x0
    jerk = 6.0 * (-2.0 * delta + h * (v0 + v1)) / h**3
    start = 2.0 * (3.0 * delta - h * (v1 + 2.0 * v0)) / h**2
    end = (-6.0 * delta + h * (4.0 * v1 + 2.0 * v0)) / h**2
    control = 3.0 * delta / h - v0 - v1
    points = []
    for i in range(segments):
        s = i / segments
        value = (1 - s) ** 2 * v0 + 2 * s * (1 - s) * control + s**2 * v1
        slope = 2.0 * ((1 - s) * (control - v0) + s * (v1 - control))
        if i > 0:
            points.append(value)  # a knot between two segments
        points.append(value + slope / (2 * segments))  # the segment's middle control point
    return {"max_jerk": [jerk], "max_acceleration": [start, end], "max_velocity": points}


def quantity_names(segments: int) -> dict[str, list[str]]:
    """What each entry of :func:`limited_quantities` is, in the same order."""
    velocity = []
    for i in range(segments):
        if i > 0:
            velocity.append(f"velocity at s = {i}/{segments}")
        velocity.append(f"middle control point of velocity segment {i + 1}/{segments}")
    return {
        "max_jerk": ["jerk"],
        "max_acceleration": ["start acceleration", "end acceleration"],
        "max_velocity": velocity,
    }


def limit_rows(x0, v0, x1, v1, h, limits: dict, segments: int) -> list:
    """Rows g ≤ 0 of one piece: ±quantity − limit for each limit in ``limits``
    (name → per-dof SX limit), each row a d-vector (one entry per dof); named by
    :func:`limit_row_names`."""
    quantities = limited_quantities(x0, v0, x1, v1, h, segments)
    rows = []
    for name in _ROW_ORDER:
        if name in limits:
            for value in quantities[name]:
                rows += [value - limits[name], -value - limits[name]]
    return rows


def limit_ranges(x0, v0, x1, v1, h, limits, segments: int) -> list:
    """Two-sided rows −limit ≤ quantity ≤ limit of one piece: the quantities of
    :func:`limit_rows` once each (the bounds are numeric, see :func:`range_bounds`),
    half the rows of the one-sided form for an interior-point solver."""
    quantities = limited_quantities(x0, v0, x1, v1, h, segments)
    return [value for name in _ROW_ORDER if name in limits for value in quantities[name]]


def range_bounds(limits: dict[str, np.ndarray], v0: np.ndarray, pieces: int, segments: int):
    """The bound of every row of :func:`limit_ranges` over ``pieces`` pieces, piece-major,
    shape (pieces · rows · d,): the limit of the row's quantity, and on the first piece
    max(V, |v₀|) for the velocity rows (as :func:`limit_violation` checks)."""
    counts = {name: len(names) for name, names in quantity_names(segments).items()}
    per_piece = first_piece_allowance(limits, v0, pieces)  # name → (pieces, d)
    blocks = [  # (pieces, rows of the quantity, d) each, in row order
        np.repeat(per_piece[name][:, None, :], counts[name], axis=1)
        for name in _ROW_ORDER
        if name in limits
    ]
    return np.concatenate(blocks, axis=1).ravel()


def limit_range_names(limits, segments: int) -> tuple[str, ...]:
    """The quantity of each row of :func:`limit_ranges`, e.g. ``"start acceleration"``
    (bounded by ± its limit)."""
    names = quantity_names(segments)
    return tuple(quantity for name in _ROW_ORDER if name in limits for quantity in names[name])


def limit_row_names(limits, segments: int) -> tuple[str, ...]:
    """The meaning of each row of :func:`limit_rows` for the limits named in ``limits``,
    e.g. ``"start acceleration − max_acceleration"`` (in the limit's unit)."""
    names = quantity_names(segments)
    rows = []
    for name in _ROW_ORDER:
        if name in limits:
            for quantity in names[name]:
                rows += [f"{quantity} − {name}", f"−{quantity} − {name}"]
    return tuple(rows)


def limit_violation(spline: CubicSpline, limits: dict[str, np.ndarray]) -> float:
    """Largest excess of the spline over a limit [the limit's unit], 0 if none: the
    exact maxima of every piece; the first piece's velocity bound is max(V, |v₀|)."""
    if not limits:
        return 0.0
    peaks = dict(zip(LIMIT_ORDERS, spline.piece_peaks(), strict=True))
    worst = 0.0
    for name, bound in limits.items():
        bound = np.broadcast_to(bound, (len(spline.times) - 1, spline.dimension)).copy()
        if name == "max_velocity":
            bound[0] = np.maximum(bound[0], np.abs(spline.velocities[0]))
        worst = max(worst, float(np.max(peaks[name] - bound)))
    return worst if math.isfinite(worst) else math.inf


def feasible_durations(
    positions: np.ndarray,
    velocities: np.ndarray,
    durations: np.ndarray,
    limits: dict[str, np.ndarray],
    segments: int,
) -> np.ndarray:
    """Durations ≥ ``durations`` under which every piece's rows hold, knots fixed.

    Args:
        positions, velocities: the knots, shape (K+1, d).
        durations: the starting durations, shape (K,) [s].
        limits: name → limit, per dof (d,) or per piece and dof (K, d).
        segments: the velocity segments N of the rows to satisfy.

    Returns:
        Per piece, the first feasible duration of the doublings ``durations`` · 2^k
        (k = 0..40), then, where that is a doubling, the shortest feasible one of a
        2^−8-fine grid between it and its half (where no doubling is feasible: the
        start times 2^40, which the solver then takes from there). Each stage is one
        vectorized evaluation of the rows on all candidates (a grid of 2^8 points as
        two rounds of 16).
    """
    start = np.asarray(durations, dtype=float)
    if not limits:
        return start.copy()
    knots = (positions[:-1], velocities[:-1], positions[1:], velocities[1:])
    bounds = {name: np.asarray(bound, dtype=float) for name, bound in limits.items()}

    def feasible(h: np.ndarray) -> np.ndarray:
        """Do the rows hold at the candidate durations h, shape (candidates, K)?"""
        quantities = limited_quantities(*knots, h[..., None], segments)
        ok = np.ones(h.shape, dtype=bool)
        for name, bound in bounds.items():  # (quantities, candidates, K, d) against bound
            ok &= np.all(np.abs(np.stack(quantities[name])) <= bound, axis=(0, 3))
        return ok

    pieces = np.arange(len(start))
    doublings = start * 2.0 ** np.arange(_DOUBLINGS + 1)[:, None]
    ok = feasible(doublings)
    first = np.where(ok.any(axis=0), np.argmax(ok, axis=0), _DOUBLINGS)
    high = doublings[first, pieces]
    low = np.where(first > 0, high / 2.0, high)  # infeasible where doubled
    fractions = np.arange(1, _GRID_POINTS + 1)[:, None] / _GRID_POINTS
    for _ in range(_GRID_ROUNDS):  # the shortest feasible grid point in (low, high]
        candidates = low + fractions * (high - low)
        good = feasible(candidates)
        good[-1] = True  # high itself: feasible (or the last doubling)
        index = np.argmax(good, axis=0)
        high, low = (
            candidates[index, pieces],
            np.where(index > 0, candidates[index - 1, pieces], low),
        )
    return high


def first_piece_allowance(limits: dict[str, np.ndarray], v0: np.ndarray, pieces: int) -> dict:
    """``limits`` per piece and dof (pieces, d), the first piece's velocity bound raised
    to |v₀| where the measured start is above it (as in the NLP's rows)."""
    per_piece = {name: np.tile(bound, (pieces, 1)) for name, bound in limits.items()}
    if "max_velocity" in per_piece:
        per_piece["max_velocity"][0] = np.maximum(per_piece["max_velocity"][0], np.abs(v0))
    return per_piece


def guess_velocities(velocities: np.ndarray, limits: dict[str, np.ndarray]) -> np.ndarray:
    """Knot velocities clipped to a fraction of the velocity limit (a feasible start's)."""
    if "max_velocity" not in limits:
        return velocities
    bound = _GUESS_VELOCITY_FRACTION * np.asarray(limits["max_velocity"])
    return np.clip(velocities, -bound, bound)
