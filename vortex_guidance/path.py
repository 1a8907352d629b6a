"""Stepwise C3 path of septic polynomial segments between waypoints (thesis sec. 6.1.2).

Each segment i is, per axis, a degree-7 polynomial p_{d,i}(theta), theta in [0, 1], fixed by
eight boundary conditions (6.3): p(0) = p_{0,i}, p(1) = p_{t,i}, p'(0) = lambda T_{0,i},
p'(1) = lambda T_{1,i}, p'' = p''' = 0 at both ends, where T_{1,i} is the unit chord of segment
i and T_{0,i} = T_{1,i-1}. Consecutive segments therefore join C3 and a segment can be appended
online without touching the earlier ones. The global path variable is s = i + theta in [0, n]
(0-based i; the thesis counts segments from 1). Coordinates are the NED horizontal plane:
x north, y east [m]; the heading psi_d = atan2(y', x') is the NED yaw.
"""
from __future__ import annotations

import bisect
import math
import operator
from fractions import Fraction

import numpy as np

from vortex_common.angles import nearest_branch, wrap_to_pi

__all__ = ["SEGMENTS_PER_STEP", "PathError", "PathFeed", "StepwisePath", "check_waypoints", "sample_positions",
           "segment_coefficients"]


class PathError(ValueError):
    """A waypoint, parameter or query the path cannot honour; the message says why.

    ``index``: the waypoint (0-based, in the list given) it is about, when there is one."""

    def __init__(self, message: str, index: int | None = None) -> None:
        super().__init__(message)
        self.index = index


#: Polynomial degree of a segment per axis: 8 coefficients for the 8 conditions of (6.3).
DEGREE = 7
#: A waypoint closer than this to the previous one is a duplicate [m].
COINCIDENT_TOL_M = 1e-9
#: The tangent counts as vanishing where |p'(theta)| < MIN_TANGENT_RATIO * lambda [m/unit theta].
MIN_TANGENT_RATIO = 1e-6

_K = np.arange(DEGREE + 1, dtype=float)  # powers theta^0 .. theta^7
# Gauss-Legendre rule on [0, 1] for the arc length: 12 nodes on intervals where |p'| varies by
# at most +-20 % (see _partition) converge to rounding error.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(12)
_GL_U = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W
_K12 = np.arange(2 * DEGREE - 1, dtype=float)  # powers tau^0 .. tau^12 of |p'|^2
_GL_UPOW = _GL_U[:, None] ** _K12              # (12, 13) node fractions to the powers 0..12


def _boundary_matrix_inverse() -> np.ndarray:
    """Inverse of the 8x8 matrix A of (6.3) with A c = [p(0), p'(0), p''(0), p'''(0), p(1), ...].

    Inverted exactly in rationals (cond(A) ~ 5e4 would cost four digits in floating point), so
    that c_0..c_3 are exactly p_0, lambda T_0, 0, 0 and the theta = 1 conditions hold to rounding.
    """
    n = DEGREE + 1
    rows = []
    for t in (0, 1):
        for r in range(4):  # derivative order
            row = []
            for k in range(n):
                if k < r:
                    row.append(Fraction(0))
                else:
                    fall = math.perm(k, r)  # k (k-1) ... (k-r+1)
                    row.append(Fraction(fall) * (Fraction(t) ** (k - r) if k > r else 1))
            rows.append(row)
    aug = [row + [Fraction(int(i == j)) for j in range(n)] for i, row in enumerate(rows)]
    for col in range(n):  # Gauss-Jordan, exact
        piv = next(r for r in range(col, n) if aug[r][col] != 0)
        aug[col], aug[piv] = aug[piv], aug[col]
        pv = aug[col][col]
        aug[col] = [v / pv for v in aug[col]]
        for r in range(n):
            if r != col and aug[r][col] != 0:
                f = aug[r][col]
                aug[r] = [a - f * b for a, b in zip(aug[r], aug[col])]
    return np.array([[float(v) for v in row[n:]] for row in aug])


_A_INV = _boundary_matrix_inverse()


def _partial_lengths(h: np.ndarray, taylor: np.ndarray) -> np.ndarray:
    """Arc lengths int_0^h |p'(a + tau)| dtau [m] on intervals with left edge a.

    ``h`` (..., H) offsets [unit theta] and ``taylor`` (..., 13) the Taylor coefficients of
    |p'(a + tau)|^2 about a, broadcast against each other; |p'|^2 is evaluated at the
    Gauss-Legendre nodes h u_k.
    """
    x = h[..., None] * _GL_U                                          # (..., H, 12) offsets
    g = np.asarray(taylor)[..., None, None, :]
    q = g[..., -1]
    for n in range(g.shape[-1] - 2, -1, -1):                          # Horner: |p'|^2 at x
        q = q * x + g[..., n]
    return h * (np.sqrt(q) @ _GL_W)


#: Degree of the Chebyshev series of each interval's partial arc length (see _length_series).
_CHEB_DEGREE = 20
_CHEB_X = np.polynomial.chebyshev.chebpts1(_CHEB_DEGREE + 1)
_CHEB_FIT = np.polynomial.chebyshev.chebvander(_CHEB_X, _CHEB_DEGREE) * (
    np.r_[1.0, np.full(_CHEB_DEGREE, 2.0)] / (_CHEB_DEGREE + 1))      # values -> coefficients
_CHEB_CHECK = np.linspace(-1.0, 1.0, 37)
_CHEB_CHECK_V = np.polynomial.chebyshev.chebvander(_CHEB_CHECK, _CHEB_DEGREE)


def _length_series(edges: np.ndarray, taylor: np.ndarray) -> list[tuple | None]:
    """Per interval (width, Chebyshev coefficients) of h -> partial arc length, h in [0, width].

    |p'| varies by at most +-20 % on an interval and is analytic well beyond it, so the series
    (interpolation at Chebyshev points, as numpy's chebinterpolate) converges geometrically;
    each is checked against Gauss-Legendre at points it was not fitted on and kept only if it
    agrees to 1e-13 m (else None: evaluate by Gauss-Legendre).
    """
    g = np.asarray(taylor)                                            # (n, 13)
    w = np.diff(np.append(edges, 1.0))[:, None]                      # (n, 1) widths
    coef = _partial_lengths((_CHEB_X + 1.0) * 0.5 * w, g) @ _CHEB_FIT  # (n, deg + 1)
    err = np.abs(coef @ _CHEB_CHECK_V.T - _partial_lengths((_CHEB_CHECK + 1.0) * 0.5 * w, g))
    ok = err.max(axis=1) <= 1e-13
    return [(float(wi), tuple(ci)) if good else None
            for wi, ci, good in zip(w[:, 0], coef.tolist(), ok)]


def _as_point(value, what: str) -> np.ndarray:
    try:
        p = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise PathError(f"{what}: {value!r} is not a pair of numbers") from None
    if p.shape != (2,):
        raise PathError(f"{what}: expected 2 numbers (x north, y east) [m], got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise PathError(f"{what}: {p.tolist()} contains NaN or infinity")
    return p


def _derivative_tensor(c: np.ndarray, orders: int = 4) -> np.ndarray:
    """(orders, 8, 2) D with D[r, k] the coefficient of theta^k in the r-th derivative (6.2)."""
    D = np.zeros((orders, DEGREE + 1, 2))
    for r in range(orders):
        for k in range(DEGREE + 1 - r):
            D[r, k] = math.perm(k + r, r) * c[k + r]
    return D


def _tangent(D: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """(m, 2) p'(theta) for (m,) theta."""
    return (theta[:, None] ** _K) @ D[1]


#: Segments whose tangent is checked at once (memory: 513 x 2 floats per segment).
_CHECK_BLOCK = 512


def _solve(p0: np.ndarray, p1: np.ndarray, T0: np.ndarray, T1: np.ndarray, lam: float
           ) -> tuple[np.ndarray, np.ndarray]:
    """(6.3) for segments p0 -> p1 with unit end tangents T0, T1 ((n, 2) each): the (n, 8, 2)
    coefficients, and those of the same segment seen backwards, q(sigma) = p(1 - sigma), about
    its end (see :meth:`StepwisePath.add_waypoint`).

    Boundary values relative to p0 (so the high coefficients keep their digits); only rows 1
    (lambda T0), 4 (the chord) and 5 (lambda T1) of the right-hand side are nonzero, so
    A^-1 b is three products, added in a fixed order: the same bits whatever the batch size.
    Sec. 6.1.2 writes the end tangent as "p_{d,i}(1) = lambda T_{1,i}" (twice); it is the
    derivative p^theta_{d,i}(1) = lambda T_{1,i}, as the C1 conditions under (6.2) say, and
    (6.2)'s y'' line has 6 b_3 theta^2 for 6 b_3 theta. test_path.py checks all eight
    conditions and the C0..C3 joins.
    """
    a1, a4, a5 = (_A_INV[:, j][None, :, None] for j in (1, 4, 5))
    chord = (p1 - p0)[:, None, :]
    lt0, lt1 = (lam * T0)[:, None, :], (lam * T1)[:, None, :]
    c = a1 * lt0 + a4 * chord + a5 * lt1
    c[:, 0] = p0
    # backwards: q(0) = p_t, q'(0) = -lambda T_1, q(1) = p_0, q'(1) = -lambda T_0
    cq = a1 * -lt1 + a4 * -chord + a5 * -lt0
    cq[:, 0] = p1
    return c, cq


def _unit_chords(waypoints: np.ndarray, first: int = 0) -> np.ndarray:
    """(n, 2) unit chords of consecutive waypoints; PathError naming the first coincident one
    (``first`` is the index of waypoints[0] in the caller's list)."""
    chord = np.diff(waypoints, axis=0)
    dist = np.hypot(chord[:, 0], chord[:, 1])
    bad = np.flatnonzero(~(dist > COINCIDENT_TOL_M))
    if bad.size:
        k = int(bad[0]) + 1
        p = waypoints[k]
        raise PathError(f"waypoint {first + k} ({p[0]:g}, {p[1]:g}) coincides with the previous "
                        f"waypoint (within {COINCIDENT_TOL_M:g} m)", first + k)
    return chord / dist[:, None]


def segment_coefficients(waypoints, lam: float, initial_tangent=None) -> np.ndarray:
    """The (n, 8, 2) coefficients (6.1)-(6.3) of the stepwise path through ``waypoints``
    ((n+1, 2) [m]), all at once: what :class:`StepwisePath` builds one :meth:`add_waypoint`
    at a time, bit for bit, without its arc-length and heading tables. PathError (with the
    waypoint's ``index``) for a coincident or non-finite waypoint. ``initial_tangent``: the
    direction of p'(0) (default: the first chord; the last chord of a path being extended)."""
    wp = np.asarray(waypoints, dtype=float)
    if wp.ndim != 2 or wp.shape[1] != 2 or wp.shape[0] < 2:
        raise PathError(f"waypoints: expected (n >= 2, 2) [m], got shape {wp.shape}")
    if not np.all(np.isfinite(wp)):
        k = int(np.argmax(~np.all(np.isfinite(wp), axis=1)))
        raise PathError(f"waypoint {k}: {wp[k].tolist()} contains NaN or infinity", k)
    T1 = _unit_chords(wp)
    if initial_tangent is None:
        first = T1[:1]
    else:
        t = np.asarray(initial_tangent, dtype=float)
        first = (t / math.hypot(t[0], t[1]))[None]
    T0 = np.vstack([first, T1[:-1]])
    return _solve(wp[:-1], wp[1:], T0, T1, float(lam))[0]


def _derivative_tensors(c: np.ndarray, orders: int = 4) -> np.ndarray:
    """(n, orders, 8, 2): :func:`_derivative_tensor` of each of (n, 8, 2) coefficients."""
    D = np.zeros((c.shape[0], orders, DEGREE + 1, 2))
    for r in range(orders):
        for k in range(DEGREE + 1 - r):
            D[:, r, k] = math.perm(k + r, r) * c[:, k + r]
    return D


def _min_tangent(D1: np.ndarray, D2: np.ndarray, D3: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """min |p'(theta)| over [0, 1] of each segment and where it is: (n,) values, (n,) thetas,
    for the (n, 8, 2) coefficient tensors of the first three derivatives.

    Local minima of |p'|^2 on a 513-point grid, then Newton on g = p' . p'' (half the
    derivative of |p'|^2) from each to reach the true minimum (an exact reversal has a double
    zero of |p'|^2 that a grid misses)."""
    th = np.linspace(0.0, 1.0, 513)
    q = (np.matmul(th[:, None] ** _K, D1) ** 2).sum(axis=2)                  # (n, 513)
    cand = np.zeros(q.shape, dtype=bool)
    cand[:, [0, -1]] = True
    cand[:, 1:-1] = (q[:, 1:-1] <= q[:, :-2]) & (q[:, 1:-1] <= q[:, 2:])
    seg, idx = np.nonzero(cand)
    t = th[idx]
    reached = np.sqrt(q[seg, idx])            # the least |p'| each candidate has seen
    where = t.copy()
    d1s, d2s, d3s = D1[seg], D2[seg], D3[seg]
    def at(Vt, d):                      # (c, 2): the candidates' polynomials at their t
        return (Vt[:, :, None] * d).sum(axis=1)
    for _ in range(8):
        Vt = t[:, None] ** _K
        d1, d2, d3 = at(Vt, d1s), at(Vt, d2s), at(Vt, d3s)
        g = (d1 * d2).sum(axis=1)
        dg = (d2 * d2).sum(axis=1) + (d1 * d3).sum(axis=1)
        step = np.divide(g, dg, out=np.zeros_like(g), where=dg > 0.0)
        t = np.clip(t - step, 0.0, 1.0)
        sp = np.hypot(*at(t[:, None] ** _K, d1s).T)
        better = sp < reached
        reached[better] = sp[better]
        where[better] = t[better]
    best = np.full(q.shape[0], np.inf)
    np.minimum.at(best, seg, reached)
    arg = np.zeros(q.shape[0])
    hit = reached <= best[seg]
    arg[seg[hit]] = where[hit]
    return best, arg


def _check_tangents(c: np.ndarray, lam: float, waypoints: np.ndarray, first: int = 0) -> None:
    """Refuse the first segment on which min |p'(theta)| < MIN_TANGENT_RATIO * lambda (heading
    undefined): PathError naming its target waypoint (index ``first`` + i + 1)."""
    for b in range(0, c.shape[0], _CHECK_BLOCK):
        D = _derivative_tensors(c[b:b + _CHECK_BLOCK])
        best, arg = _min_tangent(D[:, 1], D[:, 2], D[:, 3])
        bad = np.flatnonzero(best < MIN_TANGENT_RATIO * lam)
        if bad.size:
            j = int(bad[0])
            i = b + j
            p1 = waypoints[i + 1]
            raise PathError(
                f"waypoint {first + i + 1} ({p1[0]:g}, {p1[1]:g}): the tangent p' of segment "
                f"{first + i} vanishes near theta = {arg[j]:.3f} (|p'| = {best[j]:.2g}), so "
                f"the heading is undefined there; an exact reversal, or lambda = {lam:g} too "
                "large for this spacing", first + i + 1)


def check_waypoints(waypoints, lam: float, from_segment: int = 0) -> np.ndarray:
    """The (n, 8, 2) coefficients of the stepwise path through ``waypoints`` if it can be
    built (each waypoint finite and distinct from the one before, the tangent nowhere
    vanishing), else the PathError :meth:`StepwisePath.add_waypoint` would raise, with the
    waypoint's ``index``. Vectorised (10,000 waypoints in a fraction of a second), so that a
    scenario or a waypoint list is refused whole before anything is built. ``from_segment``:
    the tangents of the segments before it are known to be good (a path that grew)."""
    wp = np.asarray(waypoints, dtype=float)
    c = segment_coefficients(wp, lam)
    k = max(0, int(from_segment))
    _check_tangents(c[k:], float(lam), wp[k:], first=k)
    return c


def sample_positions(coefficients: np.ndarray, thetas) -> tuple[np.ndarray, np.ndarray]:
    """Points p and headings atan2(y', x') (wrapped) of every segment at ``thetas``, from the
    coefficients alone (no tables; for display): (n, m, 2) [m] and (n, m) [rad]."""
    V = np.asarray(thetas, dtype=float)[:, None] ** _K
    c = np.asarray(coefficients, dtype=float)
    p = np.matmul(V, c)
    d1 = np.matmul(V, _derivative_tensors(c, 2)[:, 1])
    return p, np.arctan2(d1[..., 1], d1[..., 0])


#: Segments the guidance adds to its path per control step at most (each costs a few ms).
SEGMENTS_PER_STEP = 2


class PathFeed:
    """The stepwise path handed to the guidance a few segments at a time (thesis sec. 6.1.2:
    a segment is needed only when the path variable comes near it).

    A :class:`StepwisePath` of ``waypoints`` (already checked, e.g. by
    :func:`check_waypoints`) that :meth:`extend` grows by at most ``budget`` segments per call
    while less than ``ahead_m`` of path is left in front of s; more waypoints are appended with
    :meth:`append`. Building a segment's tables costs milliseconds, so a list of 1000
    waypoints never blocks the control cycle. With ``ahead_m`` the speed assignment's horizon (beyond it
    the end of the path does not change u_d to rounding) the references are those of the whole
    path.
    """

    def __init__(self, waypoints, lam: float) -> None:
        wp = np.asarray(waypoints, dtype=float)
        self.path = StepwisePath(wp[0], lam)
        self._todo: list[np.ndarray] = list(wp[1:])
        self._given = [wp]
        self.refused: PathError | None = None   # a waypoint the path could not take

    @property
    def waypoints(self) -> np.ndarray:
        """(k, 2) every waypoint handed to the feed so far, built or not."""
        if len(self._given) > 1:
            self._given = [np.vstack(self._given)]
        return self._given[0]

    @property
    def pending(self) -> int:
        """Waypoints not yet in the path."""
        return len(self._todo)

    def append(self, waypoints) -> None:
        """More waypoints after the last one given."""
        wp = np.asarray(waypoints, dtype=float).reshape(-1, 2)
        self._todo.extend(wp)
        self._given.append(wp)

    def extend(self, s: float, ahead_m: float, budget: int) -> int:
        """Add segments while fewer than ``ahead_m`` [m] of path are left after the path
        variable ``s`` (at least one segment), at most ``budget``; returns how many. A waypoint
        the path cannot take ends the path before it: it and those after it are dropped and
        the error is kept in ``refused`` (PathError here only if not even one segment could be
        built)."""
        path, added = self.path, 0
        while self._todo and added < budget and (
                path.n_segments == 0 or path.total_length - path.length_at(s) < ahead_m):
            try:
                path.add_waypoint(self._todo[0])
            except PathError as exc:
                self.refused = exc
                self._todo.clear()
                if path.n_segments == 0:
                    raise
                break
            del self._todo[0]
            added += 1
        return added

    def complete(self) -> StepwisePath:
        """Every waypoint in the path (for what needs the whole path, e.g. metrics)."""
        while self._todo:
            self.extend(self.path.n_segments, math.inf, len(self._todo))
        return self.path


class StepwisePath:
    """A C3 path built one segment at a time from waypoints (thesis sec. 6.1.2).

    Parameters
    ----------
    start : (2,) array_like
        First waypoint p_{0,0} [m] (x north, y east).
    lam : float
        lambda > 0, the tangent length at the waypoints [m per unit theta]; larger lambda gives
        rounder turns (and, for closely spaced waypoints, overshooting shapes: thesis fig. 7.18).
    initial_tangent : (2,) array_like, optional
        Direction of p'(0) on the first segment (normalised here); by default the first
        segment's own unit chord, as in the thesis.
    """

    def __init__(self, start, lam: float, initial_tangent=None) -> None:
        p0 = _as_point(start, "start")
        try:
            lam_f = float(lam)
        except (TypeError, ValueError):
            raise PathError(f"lambda: {lam!r} is not a number") from None
        if not math.isfinite(lam_f) or lam_f <= 0.0:
            raise PathError(f"lambda: must be a finite number > 0, got {lam_f}")
        self._lam = lam_f
        self._T0: np.ndarray | None = None
        if initial_tangent is not None:
            t = _as_point(initial_tangent, "initial_tangent")
            norm = float(np.hypot(t[0], t[1]))
            if norm < 1e-12:
                raise PathError("initial_tangent: must be a nonzero direction")
            self._T0 = t / norm
        self._n = 0
        self._wp = np.zeros((4, 2))
        self._wp[0] = p0
        self._coeffs = np.zeros((4, DEGREE + 1, 2))      # (capacity, 8, 2), rows [:n] valid
        # Per segment, (4, 8, 2) derivative tensors of the same polynomial expanded about
        # theta = 0 and about theta = 1 (in powers of 1 - theta): each end is then evaluated
        # without the cancellation of the large monomial coefficients, so the junction values
        # p(1) = p_t, p'(1) = lambda T_1, p''(1) = p'''(1) = 0 hold to rounding.
        self._D0: list[np.ndarray] = []
        self._D1: list[np.ndarray] = []
        self._edges: list[list[float]] = []              # per segment: left edges of intervals
        self._edges_np: list[np.ndarray] = []
        self._psi_c: list[list[float]] = []              # unwrapped heading at interval centres
        self._psi_c_np: list[np.ndarray] = []
        self._cum_in: list[list[float]] = []             # arc length at left edges, in segment
        self._taylor: list[list[np.ndarray]] = []        # (13,) Taylor coeffs of |p'|^2 per edge
        self._cheb: list[list[tuple | None]] = []        # per interval: (width, Chebyshev coeffs)
        self._seg_len0 = [0.0]                           # arc length at each waypoint
        # the last length_at_segment (i, theta, length): the guidance asks for the same point
        # twice a step (how much path is left, the speed profile), and a built segment never
        # changes
        self._last_length: tuple[int, float, float] = (-1, 0.0, 0.0)
        self._psi_end: float | None = None               # unwrapped heading at the path's end
        self._last_T1: np.ndarray | None = None          # unit chord of the last segment

    # ------------------------------------------------------------------ construction
    @property
    def lam(self) -> float:
        """lambda [m per unit theta]."""
        return self._lam

    @property
    def n_segments(self) -> int:
        """Number of segments n; s ranges over [0, n]."""
        return self._n

    @property
    def waypoints(self) -> np.ndarray:
        """(n+1, 2) copy of the waypoints [m]."""
        return self._wp[: self._n + 1].copy()

    @property
    def coefficients(self) -> np.ndarray:
        """(n, 8, 2) copy of the coefficients: [i, k, axis] multiplies theta^k in (6.1)/(6.2)."""
        return self._coeffs[: self._n].copy()

    def add_waypoint(self, target) -> int:
        """Append the segment from the last waypoint to ``target`` and return its index i.

        Parameters
        ----------
        target : (2,) array_like
            The new waypoint p_{t,i} [m].

        Raises
        ------
        PathError
            ``target`` is malformed or non-finite, coincides with the previous waypoint, or
            would make p'(theta) vanish on the new segment (heading undefined, e.g. an exact
            reversal, or lambda too large for the waypoint spacing). The path is then unchanged.
        """
        i = self._n
        p1 = _as_point(target, f"waypoint {i + 1}")
        p0 = self._wp[i]
        chord = p1 - p0
        dist = float(np.hypot(chord[0], chord[1]))
        if dist <= COINCIDENT_TOL_M:
            raise PathError(
                f"waypoint {i + 1} ({p1[0]:g}, {p1[1]:g}) coincides with the previous waypoint "
                f"(within {COINCIDENT_TOL_M:g} m)"
            )
        T1 = chord / dist
        if i == 0:
            T0 = self._T0 if self._T0 is not None else T1
        else:
            T0 = self._last_T1
        c, cq = _solve(p0[None], p1[None], T0[None], T1[None], self._lam)
        c, cq = c[0], cq[0]
        D = _derivative_tensor(c)
        # p^(r)(theta) = (-1)^r q^(r)(1 - theta) for q(sigma) = p(1 - sigma) (see _solve)
        D_end = _derivative_tensor(cq) * np.array([1.0, -1.0, 1.0, -1.0])[:, None, None]
        self._check_tangent(c, i, p0, p1)
        psi_start = self._psi_end if i > 0 else math.atan2(T0[1], T0[0])
        edges, psi_c, cum_in, seg_len, psi_end, taylor = self._tables(c, D, psi_start)

        # Commit (nothing above mutated self).
        if i + 1 >= self._coeffs.shape[0]:  # grow the buffers by doubling (amortised O(1))
            self._coeffs = np.concatenate([self._coeffs, np.zeros_like(self._coeffs)])
            self._wp = np.concatenate([self._wp, np.zeros_like(self._wp)])
        self._coeffs[i] = c
        self._D0.append(D)
        self._D1.append(D_end)
        self._wp[i + 1] = p1
        self._edges.append(edges.tolist())
        self._edges_np.append(edges)
        self._psi_c.append(psi_c.tolist())
        self._psi_c_np.append(psi_c)
        self._cum_in.append(cum_in.tolist())
        self._taylor.append(list(taylor))
        self._cheb.append(_length_series(edges, taylor))
        self._seg_len0.append(self._seg_len0[-1] + seg_len)
        self._psi_end = psi_end
        self._last_T1 = T1
        self._n = i + 1
        return i

    def _check_tangent(self, c: np.ndarray, i: int, p0: np.ndarray, p1: np.ndarray) -> None:
        """Refuse a segment on which min |p'(theta)| < MIN_TANGENT_RATIO * lambda."""
        _check_tangents(c[None], self._lam, np.array([p0, p1]), first=i)

    @staticmethod
    def _tables(c: np.ndarray, D: np.ndarray, psi_start: float):
        """Interval partition of [0, 1] with unwrapped-heading and arc-length tables.

        p' is a polynomial, so on an interval with centre c and half-width r its Taylor series
        about c is finite and gives the rigorous bounds |p'(c+h) - p'(c)| <= B1(r) and
        |p''(c+h)| <= B2(r) for |h| <= r, with B1(r) = sum_{m=1..6} |p^(m+1)(c)| r^m / m! and
        B2(r) = sum_{m=0..5} |p^(m+2)(c)| r^m / m!. We halve intervals until B1(r) <= |p'(c)|/5
        and 2 r B2(r) <= 0.4 |p'(c)|. Then |p'| stays within 0.8..1.2 |p'(c)|, the heading turns
        by at most int |p''| / |p'| <= 0.5 rad inside the interval (so psi(theta) = psi(c) +
        wrap(atan2(p') - psi(c)) is exact), and |p'| is analytic well beyond the interval, so
        12-point Gauss-Legendre reaches rounding error.
        """
        Dfull = _derivative_tensor(c, DEGREE + 1)  # all derivative orders 0..7
        fact = np.array([math.factorial(m) for m in range(DEGREE)], dtype=float)
        todo = np.linspace(0.0, 1.0, 9)
        a_todo, b_todo = todo[:-1], todo[1:]
        good_a, good_b = [], []
        for _ in range(64):
            mid = 0.5 * (a_todo + b_todo)
            r = 0.5 * (b_todo - a_todo)
            V = mid[:, None] ** _K
            norms = np.stack([np.hypot(*(V @ Dfull[q]).T) for q in range(1, DEGREE + 1)], axis=1)
            rp = r[:, None] ** np.arange(DEGREE)  # r^m, m = 0..6
            B1 = (norms[:, 1:] * rp[:, 1:] / fact[1:]).sum(axis=1)
            B2 = (norms[:, 1:] * rp[:, :-1] / fact[:-1]).sum(axis=1)
            speed = norms[:, 0]
            ok = (B1 <= 0.2 * speed) & (2.0 * r * B2 <= 0.4 * speed)
            good_a.append(a_todo[ok])
            good_b.append(b_todo[ok])
            a_bad, b_bad = a_todo[~ok], b_todo[~ok]
            if a_bad.size == 0:
                break
            m_bad = 0.5 * (a_bad + b_bad)
            a_todo = np.concatenate([a_bad, m_bad])
            b_todo = np.concatenate([m_bad, b_bad])
        else:  # pragma: no cover - _check_tangent refuses such segments first
            raise PathError("the tangent p' vanishes on the segment; heading undefined")
        a = np.concatenate(good_a)
        b = np.concatenate(good_b)
        order = np.argsort(a)
        a, b = a[order], b[order]
        t_c = _tangent(D, 0.5 * (a + b))
        raw = np.arctan2(t_c[:, 1], t_c[:, 0])
        # Consecutive centres are at most 1 rad of turning apart, so unwrapping is exact.
        psi_c = np.unwrap(np.concatenate([[psi_start], raw]))[1:]
        t1 = _tangent(D, np.array([1.0]))[0]
        psi_end = float(psi_c[-1] + wrap_to_pi(math.atan2(t1[1], t1[0]) - psi_c[-1]))
        nodes = a[:, None] + (b - a)[:, None] * _GL_U[None, :]
        sp = np.hypot(*_tangent(D, nodes.ravel()).T).reshape(nodes.shape)
        lengths = (b - a) * (sp @ _GL_W)
        cum_in = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
        # Taylor coefficients of |p'(a + tau)|^2 = sum_m g_m tau^m about each left edge, from
        # p'(a + tau) = sum_j e_j tau^j with e_j = p^(j+1)(a) / j!: a partial interval then costs
        # one small matrix product and a square root.
        Va = a[:, None] ** _K
        e = np.stack([(Va @ Dfull[j + 1]) / fact[j] for j in range(DEGREE)], axis=1)
        ee = np.einsum("ajd,ald->ajl", e, e)
        g = np.zeros((a.size, 2 * DEGREE - 1))
        for j in range(DEGREE):
            g[:, j:j + DEGREE] += ee[:, j, :]
        return a, psi_c, cum_in, float(lengths.sum()), psi_end, g

    # ------------------------------------------------------------------ evaluation
    def _segment(self, i, theta) -> tuple[int, float]:
        try:
            i = operator.index(i)
        except TypeError:
            raise PathError(f"segment index must be an integer, got {i!r}") from None
        if not 0 <= i < self._n:
            raise PathError(f"segment index {i} is out of range 0..{self._n - 1}")
        theta = float(theta)
        if not 0.0 <= theta <= 1.0:  # also refuses NaN
            raise PathError(f"theta must be in [0, 1], got {theta}")
        return i, theta

    def evaluate(self, i: int, theta: float) -> np.ndarray:
        """p_{d,i} and its theta-derivatives (6.2) at one point.

        Parameters
        ----------
        i : int
            Segment index, 0 <= i < n.
        theta : float
            Local path variable in [0, 1].

        Returns
        -------
        (4, 2) ndarray
            Rows p [m], p^theta [m], p^theta^2 [m], p^theta^3 [m] (derivatives per unit theta),
            columns (x north, y east).
        """
        i, theta = self._segment(i, theta)
        if theta <= 0.5:
            return (theta ** _K) @ self._D0[i]
        return ((1.0 - theta) ** _K) @ self._D1[i]

    def _psi(self, i: int, theta: float, raw: float) -> float:
        """Unwrapped heading: the table reference of the interval holding theta plus the wrap."""
        edges = self._edges[i]
        j = bisect.bisect_right(edges, theta) - 1
        ref = self._psi_c[i][j if j >= 0 else 0]
        return nearest_branch(raw, ref)

    def heading(self, i: int, theta: float) -> tuple[float, float, float]:
        """Desired heading psi_d = atan2(y', x') and its theta-derivatives (6.9).

        psi_d is unwrapped along the whole path (continuous across +-pi and across segment
        junctions), so it may leave [-pi, pi).

        Returns
        -------
        psi : float    psi_d [rad]
        dpsi : float   psi_d^theta [rad per unit theta]
        ddpsi : float  psi_d^theta^2 [rad per unit theta^2]
        """
        return self.reference(i, theta)[1:]

    def reference(self, i: int, theta: float) -> tuple[np.ndarray, float, float, float]:
        """:meth:`evaluate` and :meth:`heading` from one polynomial evaluation (for the guidance).

        Returns (E, psi, dpsi, ddpsi) with E the (4, 2) rows p and its first three derivatives.
        """
        i, theta = self._segment(i, theta)
        if theta <= 0.5:
            E = (theta ** _K) @ self._D0[i]
        else:
            E = ((1.0 - theta) ** _K) @ self._D1[i]
        _, _, x1, y1, x2, y2, x3, y3 = E.ravel().tolist()
        den = x1 * x1 + y1 * y1
        cross = x1 * y2 - y1 * x2
        # psi' = (x'y'' - y'x'') / (x'^2 + y'^2) = N / Q. Differentiating, N' = x'y''' - y'x'''
        # (the x''y'' terms cancel) and Q' = 2 (x'x'' + y'y''), so
        # psi'' = (N'Q - NQ') / Q^2 = (x'y''' - y'x''') / Q - 2 N (x'x'' + y'y'') / Q^2.
        dpsi = cross / den
        ddpsi = (x1 * y3 - y1 * x3) / den - 2.0 * cross * (x1 * x2 + y1 * y2) / (den * den)
        return E, self._psi(i, theta, math.atan2(y1, x1)), dpsi, ddpsi

    def sample(self, i: int, thetas) -> dict[str, np.ndarray]:
        """Vectorised :meth:`evaluate` and :meth:`heading` on one segment.

        Parameters
        ----------
        i : int
            Segment index.
        thetas : (m,) array_like
            Local path variables in [0, 1].

        Returns
        -------
        dict
            ``p``, ``dp``, ``ddp``, ``dddp``: (m, 2) [m per unit theta^r]; ``psi``, ``dpsi``,
            ``ddpsi``: (m,) [rad per unit theta^r].
        """
        i, _ = self._segment(i, 0.0)
        th = np.asarray(thetas, dtype=float).reshape(-1)
        if not np.all((th >= 0.0) & (th <= 1.0)):
            raise PathError("thetas must all be in [0, 1]")
        near_end = th > 0.5
        E = np.einsum("mk,rkd->rmd", th[:, None] ** _K, self._D0[i])
        if np.any(near_end):
            E[:, near_end] = np.einsum("mk,rkd->rmd", (1.0 - th[near_end, None]) ** _K,
                                       self._D1[i])
        (x1, y1), (x2, y2), (x3, y3) = E[1].T, E[2].T, E[3].T
        den = x1 * x1 + y1 * y1
        cross = x1 * y2 - y1 * x2
        raw = np.arctan2(y1, x1)
        j = np.clip(np.searchsorted(self._edges_np[i], th, side="right") - 1, 0, None)
        ref = self._psi_c_np[i][j]
        return {
            "p": E[0], "dp": E[1], "ddp": E[2], "dddp": E[3],
            "psi": ref + wrap_to_pi(raw - ref),
            "dpsi": cross / den,
            "ddpsi": (x1 * y3 - y1 * x3) / den - 2.0 * cross * (x1 * x2 + y1 * y2) / den**2,
        }

    # ------------------------------------------------------------------ global path variable
    def split(self, s: float) -> tuple[int, float]:
        """(i, theta) of the global path variable s = i + theta, s clamped to [0, n].

        s = n maps to (n - 1, 1.0); an integer s = i < n maps to (i, 0.0).
        """
        s = float(s)
        if not math.isfinite(s):
            raise PathError(f"path variable s must be finite, got {s}")
        n = self._n
        if n == 0:
            raise PathError("the path has no segments yet: add a waypoint first")
        if s <= 0.0:
            return 0, 0.0
        if s >= n:
            return n - 1, 1.0
        i = int(s)
        return i, s - i

    def evaluate_s(self, s: float) -> np.ndarray:
        """:meth:`evaluate` at the global path variable s: (4, 2) rows p, p^s, p^s^2, p^s^3."""
        return self.evaluate(*self.split(s))

    def heading_s(self, s: float) -> tuple[float, float, float]:
        """:meth:`heading` at the global path variable s: (psi_d, psi_d^s, psi_d^s^2)."""
        return self.heading(*self.split(s))

    # ------------------------------------------------------------------ arc length
    def length_at_segment(self, i: int, theta: float) -> float:
        """Arc length [m] from the path start to p_{d,i}(theta)."""
        i, theta = self._segment(i, theta)
        last = self._last_length
        if last[0] == i and last[1] == theta:
            return last[2]
        j = bisect.bisect_right(self._edges[i], theta) - 1
        j = j if j >= 0 else 0
        h = theta - self._edges[i][j]
        series = self._cheb[i][j]
        if h == 0.0:
            partial = 0.0                      # exactly the tabulated length at the edge
        elif series is not None:
            # Chebyshev series of the interval's partial length (Clenshaw): the fast path
            width, coef = series
            x2 = 4.0 * h / width - 2.0
            b1 = b2 = 0.0
            for ck in coef[:0:-1]:
                b1, b2 = ck + x2 * b1 - b2, b1
            partial = coef[0] + 0.5 * x2 * b1 - b2
        else:
            partial = float(_partial_lengths(np.array([h]), self._taylor[i][j])[0])
        length = self._seg_len0[i] + self._cum_in[i][j] + partial
        self._last_length = (i, theta, length)
        return length

    def length_at(self, s: float) -> float:
        """Arc length [m] from the path start to p_d(s), s clamped to [0, n]."""
        return self.length_at_segment(*self.split(s))

    @property
    def total_length(self) -> float:
        """Arc length L of the whole path [m] (0 without segments)."""
        return self._seg_len0[-1]

    @property
    def waypoint_lengths(self) -> np.ndarray:
        """(n+1,) arc length [m] at each waypoint, starting with 0."""
        return np.array(self._seg_len0)


#: Two waypoint lists are the same path if they agree to this [m].
SAME_WAYPOINT_TOL_M = 1e-9


def build_path(waypoints: np.ndarray, lam: float) -> StepwisePath:
    """The stepwise C3 path through ``waypoints`` (k, 2), one segment appended per waypoint.

    When a list grows, its first segments come out bit-identical to those of the shorter list:
    each segment depends only on the waypoints up to it.
    """
    path = StepwisePath(waypoints[0], lam)
    for wp in waypoints[1:]:
        path.add_waypoint(wp)
    return path


def extends(given, waypoints: np.ndarray) -> bool:
    """Whether the list ``waypoints`` (k, 2) begins with the waypoints ``given`` (a
    :class:`StepwisePath`, a :class:`PathFeed`: every waypoint handed to it, an array, or None):
    it is the same path, or the same path grown stepwise (sec. 6.1.2)."""
    if given is None:
        return False
    known = np.asarray(given.waypoints if hasattr(given, "waypoints") else given, dtype=float)
    if len(waypoints) < len(known):
        return False
    return bool(np.allclose(waypoints[:len(known)], known, rtol=0.0, atol=SAME_WAYPOINT_TOL_M))
