"""Piece-wise cubic (Hermite) splines and the cubic piece cost ψ.

Notation from the paper ("The timing problem under a cubic spline model"):

- knots ``(x_k, v_k, t_k)``: position, velocity and absolute time of knot k,
  k = 0..K, with ``t_0 = 0`` at the start state;
- ``tau`` (τ_k = t_k − t_{k−1}): delta timings of the K pieces.

A piece between knots (x0, v0) and (x1, v1) with duration τ is

    z(t) = a t³ + b t² + c t + d,   d = x0,  c = v0,
    b = (3 (x1 − x0) − τ (v1 + 2 v0)) / τ²,
    a = (−2 (x1 − x0) + τ (v1 + v0)) / τ³,

the minimizer of ∫₀^τ |z̈|² dt under these boundary conditions. Its minimal value,
the cubic piece cost, is

    ψ(x0, v0, x1, v1, τ) = 12/τ³ |D|² + 1/τ |V|² = |D̃|² + |Ṽ|²,
    D = (x1 − x0) − τ/2 (v0 + v1),  V = v1 − v0,
    D̃ = √12 τ^(−3/2) D,  Ṽ = τ^(−1/2) V.
"""

from __future__ import annotations

import bisect
import math

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from secmpc_casadi.exceptions import InvalidInputError

SQRT12 = float(np.sqrt(12.0))


def cubic_piece_coefficients(x0, v0, x1, v1, tau):
    """Coefficients (a, b, c, d) of the Hermite cubic piece; works on numpy and CasADi.

    Returns:
        ``(a, b, c, d)`` with ``z(t) = a t³ + b t² + c t + d`` for t in [0, τ].
    """
    delta = x1 - x0
    a = (-2.0 * delta + tau * (v1 + v0)) / tau**3
    b = (3.0 * delta - tau * (v1 + 2.0 * v0)) / tau**2
    return a, b, v0, x0


def cubic_piece_peaks(x0, v0, x1, v1, tau) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact maxima of |ż|, |z̈| and |d³z/dt³| over each Hermite piece (numpy).

    The velocity 3a t² + 2b t + c is extremal at the ends or at t* = −b/(3a); the
    acceleration 6a t + 2b at the ends; the jerk 6a is constant.

    Args:
        x0, v0, x1, v1: boundary positions and velocities, shape (..., d).
        tau: piece durations, shape (..., 1) or broadcastable [s].

    Returns:
        (velocity, acceleration, jerk) peaks, each of shape (..., d).
    """
    a, b, c, _ = cubic_piece_coefficients(x0, v0, x1, v1, tau)
    tau = np.broadcast_to(tau, np.shape(a))
    with np.errstate(divide="ignore", invalid="ignore"):
        stationary = np.where(a != 0, -b / (3 * a), -1.0)
    inside = (stationary > 0) & (stationary < tau)
    interior = np.where(inside, (3 * a * stationary + 2 * b) * stationary + c, 0.0)
    velocity = np.maximum(np.maximum(np.abs(v0), np.abs(v1)), np.abs(interior))
    acceleration = np.maximum(np.abs(2 * b), np.abs(6 * a * tau + 2 * b))
    return velocity, acceleration, np.abs(6 * a)


def cubic_piece_cost_features(x0, v0, x1, v1, tau):
    """Least-squares features (D̃, Ṽ) of ψ, so that ψ = |D̃|² + |Ṽ|².

    Works element-wise on numpy arrays and CasADi expressions alike.
    """
    distance = (x1 - x0) - 0.5 * tau * (v0 + v1)
    velocity_change = v1 - v0
    return SQRT12 * tau**-1.5 * distance, tau**-0.5 * velocity_change


def cubic_piece_cost(
    x0: ArrayLike, v0: ArrayLike, x1: ArrayLike, v1: ArrayLike, tau: ArrayLike
) -> np.ndarray:
    """ψ for numpy inputs; the last axis is the dof axis and is summed over.

    Args:
        x0, v0, x1, v1: boundary positions and velocities, shape (..., d).
        tau: piece durations, shape (...) [s], must be positive.

    Returns:
        ψ of shape (...): ∫ |z̈|² dt of the optimal cubic [unit²/s³].
    """
    tau = np.asarray(tau, dtype=float)
    if np.any(tau <= 0):
        raise InvalidInputError(f"cubic piece durations must be positive, got tau={tau}")
    features_d, features_v = cubic_piece_cost_features(
        *(np.asarray(a, dtype=float) for a in (x0, v0, x1, v1)), tau[..., None]
    )
    return np.sum(features_d**2, axis=-1) + np.sum(features_v**2, axis=-1)


def cubic_piece_cost_function(dimension: int) -> ca.Function:
    """Named CasADi function ``cubic_piece_cost(x0, v0, x1, v1, tau) -> psi`` for d dofs."""
    x0, v0, x1, v1 = (ca.SX.sym(name, dimension) for name in ("x0", "v0", "x1", "v1"))
    tau = ca.SX.sym("tau")
    features_d, features_v = cubic_piece_cost_features(x0, v0, x1, v1, tau)
    psi = ca.sumsqr(features_d) + ca.sumsqr(features_v)
    return ca.Function(
        "cubic_piece_cost", [x0, v0, x1, v1, tau], [psi], ["x0", "v0", "x1", "v1", "tau"], ["psi"]
    )


class CubicSpline:
    """A piece-wise cubic Hermite spline through knots (x_k, v_k, t_k), k = 0..K.

    Outside [t_0, t_K] the spline holds its boundary position with zero velocity
    (before t_0: the start position; after t_K: the final waypoint, where the
    timing problem puts v_K = 0).

    Args:
        times: knot times t_0 < t_1 < ... < t_K, shape (K+1,) [s].
        positions: knot positions, shape (K+1, d).
        velocities: knot velocities, shape (K+1, d) [unit/s].
    """

    def __init__(self, times: ArrayLike, positions: ArrayLike, velocities: ArrayLike):
        times = np.asarray(times, dtype=float)
        positions = np.asarray(positions, dtype=float)
        velocities = np.asarray(velocities, dtype=float)
        if positions.ndim < 2 or velocities.ndim < 2:  # one dof given as a vector
            positions, velocities = np.atleast_2d(positions), np.atleast_2d(velocities)
        if times.ndim != 1 or times.size < 2:
            raise InvalidInputError(f"times must be a vector of K+1 >= 2 knots, got {times.shape}")
        expected = (times.size, positions.shape[1])
        if positions.shape != expected or velocities.shape != expected:
            raise InvalidInputError(
                f"positions and velocities must have shape {expected} (K+1 knots × d), got "
                f"{positions.shape} and {velocities.shape}"
            )
        self._set_knots(times, positions, velocities)

    def _set_knots(self, times: np.ndarray, positions: np.ndarray, velocities: np.ndarray):
        """Check the knots are finite and the times increasing, and keep them (float
        arrays of shapes (K+1,), (K+1, d), (K+1, d), as :meth:`__init__` checked or
        :meth:`from_timing` built them)."""
        for name, array in (("times", times), ("positions", positions), ("velocities", velocities)):
            if not np.isfinite(array).all():
                raise InvalidInputError(f"spline {name} contain NaN or inf: {array}")
        tau = times[1:] - times[:-1]
        if (tau <= 0).any():
            raise InvalidInputError(f"knot times must be strictly increasing, got {times}")
        self.times = times
        self.positions = positions
        self.velocities = velocities
        self._inner_times = times[1:-1]  # a time's piece: the inner knots at or before it
        self._start, self._end = float(times[0]), float(times[-1])
        self._knots = times.tolist()  # for the scalar look-up (bisect)
        self._inner_knots = self._knots[1:-1]
        self._coefficients = _hermite_coefficients(positions, velocities, tau[:, None])

    @classmethod
    def from_timing(
        cls,
        x0: ArrayLike,
        v0: ArrayLike,
        waypoints: ArrayLike,
        tau: ArrayLike,
        vels: ArrayLike,
        start_time: float = 0.0,
    ) -> CubicSpline:
        """Spline of a timing solution: start state, K waypoints, τ (K,), v_{1:K−1}.

        The final knot velocity v_K is zero, as in the timing problem.
        """
        waypoints = np.atleast_2d(np.asarray(waypoints, dtype=float))
        count, dimension = waypoints.shape
        # Filled in place rather than stacked (the cycle builds ξ* this way every period),
        # in the shapes the constructor checks, so only the knots' values are checked.
        tau = np.asarray(tau, dtype=float).ravel()
        if tau.size != count:
            raise InvalidInputError(f"tau must have {count} entries (one per waypoint), got {tau}")
        times = np.zeros(count + 1)
        times[1:] = tau.cumsum()
        times += start_time
        positions = np.empty((count + 1, dimension))
        positions[0] = np.reshape(x0, dimension)
        positions[1:] = waypoints
        velocities = np.zeros((count + 1, dimension))
        velocities[0] = np.reshape(v0, dimension)
        velocities[1:-1] = np.reshape(vels, (-1, dimension))
        spline = cls.__new__(cls)
        spline._set_knots(times, positions, velocities)
        return spline

    @property
    def dimension(self) -> int:
        """Number of dofs d."""
        return self.positions.shape[1]

    @property
    def duration(self) -> float:
        """t_K − t_0 [s]."""
        return float(self.times[-1] - self.times[0])

    def evaluate(self, t: ArrayLike, derivative: int = 0) -> np.ndarray:
        """Position (0), velocity (1), acceleration (2) or jerk (3) at times t.

        Args:
            t: a scalar time or an array of times [s].
            derivative: order of the time derivative, 0..3.

        Returns:
            shape (d,) for a scalar t, else (len(t), d).
        """
        if derivative not in (0, 1, 2, 3):
            raise InvalidInputError(f"derivative must be 0, 1, 2 or 3, got {derivative}")
        s, coefficients, outside = self._pieces(t)
        value = _horner(s, coefficients, derivative)
        if derivative > 0:
            value[outside] = 0.0
        return value

    def state(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """(ξ(t), ξ̇(t)) from one look-up of the pieces, the values of :meth:`position`
        and :meth:`velocity` (the cycle asks for both at the same times)."""
        s, coefficients, outside = self._pieces(t)
        velocity = _horner(s, coefficients, 1)
        velocity[outside] = 0.0
        return _horner(s, coefficients, 0), velocity

    def _pieces(self, t: ArrayLike) -> tuple:
        """The offsets s into their pieces, the pieces' coefficients (4, ..., d) and where
        t lies outside [t_0, t_K]: for a scalar t a float, a (4, d) view and a bool, for
        an array (n, 1), (4, n, d) and (n,) (a scalar skips numpy's array set-up: the
        cycle evaluates its splines at one time several times per period)."""
        if isinstance(t, float):  # numpy's float64 too
            if not math.isfinite(t):
                raise InvalidInputError(f"evaluation time is NaN or inf: {t}")
            piece = bisect.bisect_right(self._inner_knots, t)
            s = min(max(t, self._start), self._end) - self._knots[piece]
            return s, self._coefficients[:, piece], t < self._start or t > self._end
        t = np.asarray(t, dtype=float)
        if t.ndim == 0:
            return self._pieces(float(t))
        t = t.reshape(-1)
        if not np.isfinite(t).all():
            raise InvalidInputError(f"evaluation times contain NaN or inf: {t}")
        piece = self._inner_times.searchsorted(t, side="right")
        s = np.minimum(np.maximum(t, self._start), self._end) - self.times[piece]
        outside = (t < self._start) | (t > self._end)
        return s[:, None], self._coefficients[:, piece], outside

    def position(self, t: ArrayLike) -> np.ndarray:
        """ξ(t)."""
        return self.evaluate(t, 0)

    def velocity(self, t: ArrayLike) -> np.ndarray:
        """ξ̇(t)."""
        return self.evaluate(t, 1)

    def acceleration(self, t: ArrayLike) -> np.ndarray:
        """ξ̈(t)."""
        return self.evaluate(t, 2)

    def jerk(self, t: ArrayLike) -> np.ndarray:
        """d³ξ/dt³(t), constant on each piece."""
        return self.evaluate(t, 3)

    def piece_peaks(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact maxima of |ξ̇|, |ξ̈| and |d³ξ/dt³| on each piece, each of shape (K, d)
        (see :func:`cubic_piece_peaks`)."""
        return cubic_piece_peaks(
            self.positions[:-1],
            self.velocities[:-1],
            self.positions[1:],
            self.velocities[1:],
            np.diff(self.times)[:, None],
        )

    def control_cost(self) -> float:
        """∫ |ξ̈|² dt over the whole spline, Σ_k ψ_k."""
        return float(
            np.sum(
                cubic_piece_cost(
                    self.positions[:-1],
                    self.velocities[:-1],
                    self.positions[1:],
                    self.velocities[1:],
                    np.diff(self.times),
                )
            )
        )


def _hermite_coefficients(positions: np.ndarray, velocities: np.ndarray, tau: np.ndarray):
    """The (4, K, d) coefficients (a, b, c, d) of :func:`cubic_piece_coefficients` for
    knots (K + 1, d) and durations (K, 1): the same operations in the same order (the
    same doubles), written into one array instead of stacked from temporaries."""
    x0, v0, x1, v1 = positions[:-1], velocities[:-1], positions[1:], velocities[1:]
    coefficients = np.empty((4, *x0.shape))
    a, b = coefficients[0], coefficients[1]
    delta = x1 - x0
    np.multiply(-2.0, delta, out=a)  # a = (−2 δ + τ (v1 + v0)) / τ³
    term = v1 + v0
    term *= tau
    a += term
    a /= tau**3
    np.multiply(3.0, delta, out=b)  # b = (3 δ − τ (v1 + 2 v0)) / τ²
    np.multiply(2.0, v0, out=term)
    np.add(v1, term, out=term)
    term *= tau
    b -= term
    b /= tau**2
    coefficients[2] = v0
    coefficients[3] = x0
    return coefficients


def _horner(s, coefficients: np.ndarray, derivative: int) -> np.ndarray:
    """The ``derivative`` of a t³ + b t² + c t + d at offsets s (see
    :meth:`CubicSpline._pieces`) by Horner's scheme in place: the same operations in the
    same order as ((a s + b) s + c) s + d (the same doubles), without a temporary per
    operation."""
    a, b, c, d = coefficients
    if derivative == 0:
        value = a * s
        value += b
        value *= s
        value += c
        value *= s
        value += d
    elif derivative == 1:  # (3 a s + 2 b) s + c
        value = 3 * a
        value *= s
        value += 2 * b
        value *= s
        value += c
    elif derivative == 2:  # 6 a s + 2 b
        value = 6 * a
        value *= s
        value += 2 * b
    else:
        value = 6 * a
    return value
