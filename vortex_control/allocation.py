"""Thrust allocation (sec. 3.3): bounded thruster forces f for a wrench tau = T f, exact, with
per-DOF weights, strict priorities under saturation, thruster weights and run-time health."""
from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass
from operator import index, sub
from typing import Iterable, Sequence

import numpy as np

from .vehicle import ThrusterParams

#: The allocator tabulates the pseudo-inverse of every subset of thruster columns (2^m of them).
MAX_THRUSTERS = 10

#: A wanted wrench farther than this many times the radius of the attainable set is scaled down
#: to that distance before solving (same direction). Far away the minimiser no longer changes
#: along a ray (see :meth:`ThrustAllocator.allocate`), and solving at 1e50 N would leave the
#: result to round-off of the size of the thruster forces, which differs between BLAS kernels.
FAR_FACTOR = 1e6

#: Cap on the active-set iterations of each phase (level) of :meth:`ThrustAllocator.allocate`.
MAX_ITERATIONS = 50

#: DOF names in the order of tau = [X, Y, Z, K, M, N]; :func:`parse_priority` also takes the
#: symbols X..N.
DOF_NAMES = ("surge", "sway", "heave", "roll", "pitch", "yaw")
DOF_SYMBOLS = ("X", "Y", "Z", "K", "M", "N")

#: The stack's priority order under saturation: heave, roll and pitch first (depth and attitude
#: keep the vehicle safe), then yaw (heading), then surge and sway (speed).
DEFAULT_PRIORITY: tuple[tuple[int, ...], ...] = ((2, 3, 4), (5,), (0, 1))

# Relative tolerances. Each is far above round-off (~1e-15) and far below what matters physically.
_RTOL_RANK = 1e-10    # singular value / ||T||_2 below which a direction counts as not spanned
_RTOL_BOUND = 1e-12   # force / max|bound| within which a force counts as sitting on its bound
_RTOL_GRAD = 1e-12    # KKT multiplier / its natural scale below which it counts as zero
_RTOL_SAT = 1e-9      # ||tau - T f|| / (1 + ||tau||) above which tau counts as not attainable
_RTOL_PARALLEL = 1e-9  # |n . g_j| / max ||g|| below which generator g_j lies in a facet


class AllocationError(ValueError):
    """A malformed thruster set, weight, priority, health factor, disabled index or wanted wrench."""


@dataclass(frozen=True)
class AllocationResult:
    """The outcome of one allocation.

    Attributes
    ----------
    f : (m,) ndarray
        Thruster forces [N], within the (health-scaled) bounds; exactly 0 for failed thrusters.
    tau : (6,) ndarray
        Achieved body wrench T f [N, N m].
    saturated : bool
        True iff the wanted wrench is not attainable within the force bounds (then ``tau`` is
        the attainable wrench closest to it in the allocator's weighted, prioritised sense).
    iterations : int
        Active-set iterations used (0 when the pseudo-inverse solution was within bounds).
    """

    f: np.ndarray
    tau: np.ndarray
    saturated: bool
    iterations: int = 0


def _as_matrix(value: object, name: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise AllocationError(f"{name}: not a numeric array") from None
    return arr


def _read_only(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


# ----------------------------------------------------------------------------- priorities

_DOF_BY_NAME = {**{n: k for k, n in enumerate(DOF_NAMES)},
                **{s.lower(): k for k, s in enumerate(DOF_SYMBOLS)}}


def check_priority(levels: Iterable[Iterable[int]] | None) -> tuple[tuple[int, ...], ...] | None:
    """``levels`` (DOF indices 0..5, highest priority first) as a tuple of tuples, checked to
    name every DOF exactly once; None stays None (no priorities)."""
    if levels is None:
        return None
    try:
        out = tuple(tuple(index(k) for k in level) for level in levels)
    except TypeError:
        raise AllocationError(f"priority: expected levels of DOF indices 0..5, got "
                              f"{levels!r}") from None
    flat = [k for level in out for k in level]
    if any(not level for level in out):
        raise AllocationError("priority: a level names no DOF")
    bad = [k for k in flat if not 0 <= k < 6]
    if bad:
        raise AllocationError(f"priority: DOF {bad[0]} is out of range 0..5")
    twice = sorted({k for k in flat if flat.count(k) > 1})
    if twice:
        raise AllocationError(f"priority: {DOF_NAMES[twice[0]]} is given twice")
    missing = [DOF_NAMES[k] for k in range(6) if k not in flat]
    if missing:
        raise AllocationError(f"priority: every DOF must be in a level; missing "
                              f"{', '.join(missing)}")
    return out


def parse_priority(text: str) -> tuple[tuple[int, ...], ...] | None:
    """Priority levels from text such as ``"heave,roll,pitch > yaw > surge,sway"``: levels
    separated by ``>``, highest first, DOFs by name (surge .. yaw) or symbol (X .. N), separated
    by commas or spaces. ``""`` or ``"none"``: no priorities (one weighted problem)."""
    if not isinstance(text, str):
        raise AllocationError(f"priority: expected text, got {text!r}")
    if text.strip().lower() in ("", "none"):
        return None
    levels = []
    for part in text.split(">"):
        names = [w for w in re.split(r"[,\s]+", part.strip()) if w]
        level = []
        for w in names:
            k = _DOF_BY_NAME.get(w.lower())
            if k is None:
                raise AllocationError(f"priority: unknown DOF '{w}' (use "
                                      f"{', '.join(DOF_NAMES)} or {', '.join(DOF_SYMBOLS)})")
            level.append(k)
        levels.append(level)
    return check_priority(levels)


def format_priority(levels: Sequence[Sequence[int]] | None) -> str:
    """Inverse of :func:`parse_priority` (``"none"`` for None)."""
    if levels is None:
        return "none"
    return " > ".join(",".join(DOF_NAMES[k] for k in level) for level in levels)


#: Allocators built by :meth:`ThrustAllocator.from_settings`, by their inputs (oldest first).
_BUILT: dict[tuple, "ThrustAllocator"] = {}
_BUILT_MAX = 16


@dataclass(frozen=True)
class AllocationSettings:
    """What the allocator minimises: the thrust_allocator node's tuning (config/tuning.yaml).

    dof_weights : (6,) tuple
        Weight of each DOF's wrench error [1/N, 1/(N m)]; 0 stands for one over the DOF's
        attainable half range (:meth:`ThrustAllocator.max_wrench` of the healthy vehicle), so
        that no unit dominates. All 1: the plain 2-norm of sec. 3.3.
    thruster_weights : (m,) tuple or None
        c_j of the least-norm objective sum_j c_j f_j^2 (wear, a weak thruster); None: all 1.
    priority : levels of DOF indices or None
        Strict priority under saturation, highest level first (:func:`parse_priority`).
    """

    dof_weights: tuple[float, ...] = (0.0,) * 6
    thruster_weights: tuple[float, ...] | None = None
    priority: tuple[tuple[int, ...], ...] | None = DEFAULT_PRIORITY

    @classmethod
    def from_values(cls, dof_weights: Sequence[float], thruster_weights: Sequence[float] | None,
                    priority: str | Sequence[Sequence[int]] | None) -> "AllocationSettings":
        """Checked settings; ``priority`` as text (:func:`parse_priority`) or levels."""
        w = _as_matrix(dof_weights, "dof_weights")
        if w.shape != (6,) or not np.all(np.isfinite(w)) or np.any(w < 0.0):
            raise AllocationError(f"dof_weights: expected 6 finite numbers >= 0 (0: one over "
                                  f"the DOF's attainable range), got {list(np.ravel(w))}")
        c = None
        if thruster_weights is not None:
            c = tuple(float(x) for x in _thruster_weights(thruster_weights, None))
        levels = parse_priority(priority) if isinstance(priority, str) else check_priority(priority)
        return cls(tuple(float(x) for x in w), c, levels)


def _thruster_weights(value: object, m: int | None) -> np.ndarray:
    c = _as_matrix(value, "thruster_weights")
    if c.ndim != 1 or (m is not None and c.shape != (m,)):
        raise AllocationError(f"thruster_weights: expected {m if m is not None else 'one'} "
                              f"number{'s' if m != 1 else ''} per thruster, got shape {c.shape}")
    if not np.all(np.isfinite(c)) or np.any(c <= 0.0):
        raise AllocationError(f"thruster_weights: must be finite and > 0, got {c.tolist()}")
    return c


# ----------------------------------------------------------------------------- tables

def _pinv_stack(X: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Pseudo-inverses and ranks of a stack (n, p, q) of matrices, singular values below the
    absolute ``tol`` counted as zero (the same cut for every subset, unlike numpy's relative
    rcond)."""
    if X.shape[1] == 0 or X.shape[2] == 0:
        return np.zeros((X.shape[0], X.shape[2], X.shape[1])), np.zeros(X.shape[0], dtype=int)
    U, s, Vt = np.linalg.svd(X, full_matrices=False)
    s_inv = np.where(s > tol, 1.0 / np.where(s > tol, s, 1.0), 0.0)
    return np.einsum("kji,kj,klj->kil", Vt, s_inv, U), (s > tol).sum(axis=1)


@dataclass
class _Level:
    """One phase of the solve: min 1/2 ||A g - b||^2 s.t. E g = d and the box, in the scaled
    variables g (see :class:`ThrustAllocator`). A = rows ``rows`` of the weighted matrix (the
    identity and b = 0 for the least-norm phase), E = the rows of the levels before it.

    ``table[mask]`` (2m, len(b) + len(d) + m) maps v = [b; d; g] to the subproblem solution on
    the free set ``mask`` (first m rows) and the KKT multipliers there (last m rows);
    ``rank[mask]`` is the rank of E on it.
    """

    rows: tuple[int, ...]
    prior: tuple[int, ...]
    least_norm: bool
    table: list[np.ndarray]
    rank: list[int]
    a_norm: float


def _level_tables(A: np.ndarray, E: np.ndarray, b_cols: bool, tol_rank: float
                  ) -> tuple[list[np.ndarray], list[int]]:
    """The step tables of :class:`_Level` for every free set (bitmask) of the m thrusters.

    With Pi = diag(free), D = I - Pi, P_E = (E Pi)^+ and P_S = Pi - P_E E Pi the projector onto
    the free directions that keep E g fixed, Q = (A P_S)^+: the least-norm minimiser on the free
    set with the other forces held is z = Q (b - A D g) + (I - Q A) P_E (d - E D g) (it keeps
    E z = d - E D g), the new point g+ = D g + z, its gradient A^T (A g+ - b), and the
    multipliers of the held bounds mu = (I - E^T P_E^T) A^T (A g+ - b).
    """
    m = A.shape[1]
    masks = np.arange(1 << m)
    keep = ((masks[:, None] >> np.arange(m)) & 1).astype(float)           # (2^m, m)
    Pi = np.zeros((1 << m, m, m))
    Pi[:, np.arange(m), np.arange(m)] = keep
    D = np.eye(m)[None] - Pi
    k = E.shape[0]
    PE, rank = _pinv_stack(E[None] * keep[:, None, :],
                           tol_rank * float(np.linalg.norm(E, 2)) if k else 1.0)  # (2^m, m, k)
    PS = Pi - PE @ (E[None] * keep[:, None, :])                             # (2^m, m, m)
    Q, _ = _pinv_stack(A[None] @ PS, tol_rank * float(np.linalg.norm(A, 2)))    # (2^m, m, n)
    I = np.eye(m)[None]
    QA = Q @ A
    R = (I - QA) @ PE                                                      # (2^m, m, k)
    Kg = D - QA @ D - R @ E @ D                                             # (2^m, m, m)
    K = np.concatenate(([Q] if b_cols else []) + [R, Kg], axis=2)
    AtA = A.T @ A
    At = np.concatenate(([np.broadcast_to(A.T, Q.shape)] if b_cols else [])
                        + [np.zeros(R.shape), np.zeros(Kg.shape)], axis=2)
    grad = AtA @ K - At
    mu = (I - np.transpose(PE @ E, (0, 2, 1))) @ grad
    tables = np.concatenate([K, mu], axis=1)
    return [_read_only(np.ascontiguousarray(t)) for t in tables], rank.astype(int).tolist()


@dataclass
class _Zonotope:
    """Facets of the attainable set of some wrench rows, {T_R f : f in the box} (see
    :meth:`ThrustAllocator._zonotope`)."""

    Q: np.ndarray            # (r_rows, r) orthonormal basis of the range
    cq: np.ndarray           # (r,) projected centre
    N: np.ndarray            # (p, r) unit facet normals
    h: np.ndarray            # (p,) half widths
    sides: list[tuple[int, int]]     # facet i: thrusters at f_max / f_min on its "+" side
    members: list[int]               # facet i: its thrusters (bitmask)
    candidates: list[list[int]]      # per bound set (bitmask): the facets it can be on


class ThrustAllocator:
    """Exact thrust allocation with force bounds, weights, priorities and thruster health.

    For a wanted wrench tau, :meth:`allocate` returns the forces f within the box
    f_min <= f <= f_max that minimise the weighted wrench error ||W (T f - tau)||_2 (zero when
    tau is attainable), and among those the one of least sum_j c_j f_j^2. With priority levels,
    the error of each level's DOFs is minimised in turn, each without giving up anything of the
    levels before it (lexicographic bounded least squares): under saturation heave and attitude
    are kept before heading, and heading before speed. Without active bounds this is the
    (weighted) pseudo-inverse solution of sec. 3.3, whatever the weights and priorities; with
    them it is exact, so the achieved wrench is the attainable one closest to tau in that sense
    (clipping T^+ tau per thruster would not be). T need not have rank 6 (a degenerate layout,
    failed thrusters): the part of tau that cannot be reached is not achieved, and
    ``saturated`` says so.

    Parameters
    ----------
    T : (6, m) array_like
        Thrust configuration matrix: column j maps the force of thruster j [N] to the body
        wrench [X, Y, Z, K, M, N] [N, N m]. 1 <= m <= 10.
    f_min, f_max : float or (m,) array_like
        Force bounds of the healthy thrusters [N], f_min < f_max, f_min <= 0 <= f_max.
    disabled : iterable of int
        Indices (columns of T) of thrusters that must produce no force.
    dof_weights : None, "range" or (6,) array_like
        W = diag(w): None is all ones (the plain 2-norm), "range" one over each DOF's attainable
        half range (tau_pos - tau_neg)/2 of the healthy thrusters; in an array, 0 means that too.
    thruster_weights : None or (m,) array_like
        c > 0 of the least-norm objective; None is all ones.
    priority : None or levels of DOF indices
        Strict priority levels, highest first, every DOF once (:func:`parse_priority`).

    Raises
    ------
    AllocationError
        On a wrong shape, a non-finite value, f_min >= f_max, bounds excluding zero, a weight
        that is not > 0, a priority that does not name each DOF once, or a disabled index that
        is not an integer in 0..m-1.

    Notes
    -----
    The solve works in g_j = sqrt(c_j) f_j, where the least-norm objective is ||g||^2 and the
    weighted matrix is W T diag(1/sqrt(c)). Everything independent of tau is tabulated in the
    constructor: the pseudo-inverse of every subset of columns, the step tables of every phase
    (:func:`_level_tables`), and, per health state (:meth:`with_health`), the facets of the
    attainable sets. :meth:`allocate` then runs, with matrix-vector products only:

    0. g = (W T_S)^+ W tau; if it is within bounds, done (the common case).
    1. First level: bounded least squares over the box (BVLS, Stark & Parker 1995), from the
       clipped pseudo-inverse solution.
    2. Each further level: its bounded least squares with the levels before held, E g = d, by a
       primal active set (Nocedal & Wright 2006, Alg. 16.3) from the point before.
    3. After each level, thrusters on a facet of the attainable set of the levels so far that
       contains what they achieve are on the same bound in every minimiser: they are held from
       then on, which removes the degeneracy of the equality on the boundary (saturation).
    4. Least norm: min ||g|| s.t. T g = the achieved wrench and the box, by the same active set.
    5. Clip onto the box (removes round-off only; the solve is exact).
    With one level (no priorities) this is BVLS, then the least norm among its minimisers.
    """

    def __init__(self, T: np.ndarray, f_min: float | np.ndarray, f_max: float | np.ndarray,
                 disabled: Iterable[int] = (), *, dof_weights: object = None,
                 thruster_weights: object = None,
                 priority: Iterable[Iterable[int]] | None = None) -> None:
        T = _as_matrix(T, "T")
        if T.ndim != 2 or T.shape[0] != 6 or T.shape[1] < 1:
            raise AllocationError(f"T: expected shape (6, m) with m >= 1, got {T.shape}")
        m = T.shape[1]
        if m > MAX_THRUSTERS:
            raise AllocationError(f"T: at most {MAX_THRUSTERS} thrusters are supported (the "
                                  f"allocator tabulates all 2^m subsets), got m = {m}")
        if not np.all(np.isfinite(T)):
            raise AllocationError("T: contains NaN or infinity")
        lo = self._bound(f_min, m, "f_min")
        hi = self._bound(f_max, m, "f_max")
        bad = np.flatnonzero(lo >= hi)
        if bad.size:
            j = int(bad[0])
            raise AllocationError(f"f_min must be < f_max for every thruster; thruster {j} has "
                                  f"f_min = {lo[j]} >= f_max = {hi[j]}")
        bad = np.flatnonzero((lo > 0.0) | (hi < 0.0))
        if bad.size:
            j = int(bad[0])
            raise AllocationError(f"force bounds must contain zero thrust; thruster {j} has "
                                  f"[{lo[j]}, {hi[j]}]")
        c = np.ones(m) if thruster_weights is None else _thruster_weights(thruster_weights, m)
        levels = check_priority(priority)
        self._T = _read_only(T)
        self._f_min = _read_only(lo)
        self._f_max = _read_only(hi)
        self._m = m
        self._bits = 1 << np.arange(m)
        self._c = _read_only(c.copy())
        self._s = 1.0 / np.sqrt(c)                 # f = s * g
        self._s_list = self._s.tolist()
        self._unit_s = bool(np.all(c == 1.0))
        norm_T = float(np.linalg.norm(T, 2))
        self._tol_rank = _RTOL_RANK * norm_T
        self._priority = levels
        # The bounds of the healthy thrusters: the auto weights come from their ray limits.
        self._set_bounds(np.ones(m))
        w = self._dof_weights(dof_weights)
        self._w = _read_only(w)
        self._w_list = w.tolist()
        Tw = w[:, None] * T * self._s[None, :]          # the weighted matrix, in g
        self._Tw = _read_only(Tw)
        self._pinv, self._rank = self._subset_tables(Tw, _RTOL_RANK * float(np.linalg.norm(Tw, 2)))
        self._rank_list = self._rank.tolist()
        dof_levels = levels if levels is not None else (tuple(range(6)),)
        self._levels: list[_Level] = []
        prior: tuple[int, ...] = ()
        for rows in dof_levels:
            self._levels.append(self._make_level(Tw, rows, prior, least_norm=False))
            prior = prior + tuple(rows)
        self._levels.append(self._make_level(Tw, (), prior, least_norm=True))
        self._prefixes = [tuple(sorted(lv.prior + lv.rows)) for lv in self._levels[:-1]]
        self._set_disabled(disabled)

    # ------------------------------------------------------------------ construction helpers

    @staticmethod
    def _bound(value: object, m: int, name: str) -> np.ndarray:
        arr = _as_matrix(value, name)
        if arr.ndim == 0:
            arr = np.full(m, float(arr))
        if arr.shape != (m,):
            raise AllocationError(f"{name}: expected a number or shape ({m},), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise AllocationError(f"{name}: contains NaN or infinity")
        return arr

    def _dof_weights(self, value: object) -> np.ndarray:
        """W's diagonal: None -> ones, "range" or zeros -> 2 / (tau_pos - tau_neg) of the
        healthy thrusters (1 / the largest such half range for a DOF T cannot reach)."""
        if value is None:
            return np.ones(6)
        if isinstance(value, str):
            if value != "range":
                raise AllocationError(f"dof_weights: expected 6 numbers or 'range', got {value!r}")
            value = np.zeros(6)
        w = _as_matrix(value, "dof_weights")
        if w.shape != (6,):
            raise AllocationError(f"dof_weights: expected 6 numbers, got shape {w.shape}")
        if not np.all(np.isfinite(w)) or np.any(w < 0.0):
            raise AllocationError(f"dof_weights: must be finite and >= 0 (0: one over the DOF's "
                                  f"attainable half range), got {w.tolist()}")
        half = 0.5 * (self._tau_pos - self._tau_neg)
        reach = half > 1e-9 * max(1.0, float(half.max()))
        fallback = 1.0 / float(half.max()) if reach.any() else 1.0
        auto = np.where(reach, 1.0 / np.where(reach, half, 1.0), fallback)
        return np.where(w > 0.0, w, auto)

    @staticmethod
    def _subset_tables(Tw: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
        """Pseudo-inverse and rank of Tw restricted to every subset of columns.

        Entry ``mask`` (bit j set = column j kept) of the (2^m, m, 6) table is pinv of Tw with
        the other columns zeroed: its rows of dropped thrusters are zero. One batched SVD.
        """
        m = Tw.shape[1]
        masks = np.arange(1 << m)
        keep = ((masks[:, None] >> np.arange(m)) & 1).astype(bool)            # (2^m, m)
        pinv, rank = _pinv_stack(Tw[None, :, :] * keep[:, None, :], tol)
        pinv *= keep[:, :, None]            # exact zeros, not ~1e-17, for dropped thrusters
        return _read_only(np.ascontiguousarray(pinv)), _read_only(rank)

    def _make_level(self, Tw: np.ndarray, rows: Sequence[int], prior: Sequence[int],
                    least_norm: bool) -> _Level:
        A = np.eye(self._m) if least_norm else Tw[list(rows)]
        E = Tw[list(prior)] if prior else np.zeros((0, self._m))
        table, rank = _level_tables(A, E, not least_norm, _RTOL_RANK)
        return _Level(tuple(rows), tuple(prior), least_norm, table, rank,
                      float(np.linalg.norm(A, 2)))

    def _set_disabled(self, disabled: Iterable[int]) -> None:
        """Set the disabled thrusters (health 0, the others 1)."""
        m = self._m
        try:
            items = list(disabled)
        except TypeError:
            raise AllocationError(f"disabled: expected an iterable of thruster indices, "
                                  f"got {disabled!r}") from None
        health = np.ones(m)
        for item in items:
            if isinstance(item, (bool, np.bool_)):
                raise AllocationError(f"disabled: {item!r} is not a thruster index")
            try:
                k = index(item)
            except TypeError:
                raise AllocationError(f"disabled: {item!r} is not an integer thruster index") \
                    from None
            if not 0 <= k < m:
                raise AllocationError(f"disabled: thruster {k} is out of range 0..{m - 1}")
            health[k] = 0.0
        self._set_health(health)

    def _set_health(self, health: np.ndarray) -> None:
        """Set the per-thruster health factors (0 failed, 1 healthy, between: derated, its force
        bounds scaled by the factor) and precompute what depends on them."""
        self._set_bounds(health)
        self._pinv_active = self._pinv[self._active_mask]
        self._full_range = self._rank_list[self._active_mask] == 6
        self._zonos = [self._zonotope(p) for p in self._prefixes]

    def _set_bounds(self, health: np.ndarray) -> None:
        """The bounds, tolerances, attainable set and ray limits of the health factors (what
        does not depend on the weights)."""
        self._health = _read_only(health.copy())
        active = health > 0.0
        self._active = _read_only(active)
        self._disabled = tuple(int(j) for j in np.flatnonzero(~active))
        self._active_idx = np.flatnonzero(active).tolist()
        self._disabled_mask = int(self._bits[~active].sum())
        self._active_mask = int(self._bits[active].sum())
        lo_f = self._f_min * health
        hi_f = self._f_max * health
        self._lo_f, self._hi_f = lo_f.tolist(), hi_f.tolist()
        sq = np.sqrt(self._c)
        lo, hi = lo_f * sq, hi_f * sq                          # bounds of g
        self._lo, self._hi = lo.tolist(), hi.tolist()
        g_scale = float(max(np.abs(lo).max(), np.abs(hi).max(), 0.0)) or 1.0
        self._g_scale = g_scale
        self._tol_f = _RTOL_BOUND * g_scale
        # Radius bound of the attainable set {T f : f in the box}: ||T|| max ||f||.
        self._tau_far = FAR_FACTOR * float(np.linalg.norm(self._T, 2)) * \
            max(float(np.linalg.norm(np.maximum(-self._f_min, self._f_max))), 1e-300)
        self._zonotope_cache: dict[tuple[int, ...], _Zonotope] = {}
        self._tau_pos, self._tau_neg = self._ray_limits(self._zonotope(tuple(range(6))))

    def _zonotope(self, rows: tuple[int, ...]) -> _Zonotope:
        """The facets of the attainable set of the active thrusters in the DOFs ``rows``.

        The attainable set is the zonotope Z = {T_R f : f_min <= f <= f_max} = c + sum_j g_j
        [-1, 1] with centre c = T_R (f_max + f_min)/2 and generators g_j = T_R,j (f_max -
        f_min)/2. In the r-dimensional range of T_R (orthonormal basis Q) its facets are normal
        to the hyperplanes spanned by r - 1 linearly independent projected generators; the pair
        for unit normal n is |n . (Q^T x - Q^T c)| <= h with h = sum_j |n . g_j|, and on the facet
        n . (x - c) = +h every thruster with n . g_j > 0 is at f_max and every one with
        n . g_j < 0 at f_min. Weights do not change which thrusters a facet holds, so this is
        done for T itself.
        """
        if rows in self._zonotope_cache:
            return self._zonotope_cache[rows]
        act = self._active
        a = np.flatnonzero(act)
        lo = self._f_min * self._health
        hi = self._f_max * self._health
        Ta = self._T[list(rows)][:, a]
        half = 0.5 * (hi - lo)[a]
        mid = 0.5 * (hi + lo)[a]
        if a.size:
            U, s, _ = np.linalg.svd(Ta)
            r = int((s > self._tol_rank).sum())
        else:
            U, r = np.eye(len(rows)), 0
        Q = U[:, :r]
        Gq = Q.T @ (Ta * half)                       # (r, m_a) projected generators
        cq = Q.T @ (Ta @ mid)                        # (r,) projected centre
        if r == 0:
            normals = np.zeros((0, 0))
        elif r == 1:
            normals = np.ones((1, 1))
        else:
            combos = np.array(list(itertools.combinations(range(a.size), r - 1)))
            subsets = np.transpose(Gq[:, combos], (1, 0, 2))      # (C, r, r-1)
            Us, ss, _ = np.linalg.svd(subsets, full_matrices=True)
            spanning = ss[:, -1] > self._tol_rank * float(np.abs(half).max() or 1.0)
            normals = Us[spanning, :, -1]                          # (C', r)
        dots = normals @ Gq                                       # (C', m_a)
        g_max = float(np.abs(Gq).max()) if Gq.size else 0.0
        sign = np.where(np.abs(dots) > _RTOL_PARALLEL * g_max, np.sign(dots), 0.0)
        # Subsets spanning the same hyperplane give the same facet pair: keep one per zero-set.
        _, first = np.unique(sign == 0.0, axis=0, return_index=True) if len(sign) else ([], [])
        first = np.sort(np.asarray(first, dtype=int))
        normals, sign = normals[first], sign[first]
        h = np.abs(normals @ Gq).sum(axis=1) if len(first) else np.zeros(0)
        S = np.zeros((len(first), self._m))                        # (p, m) in {-1, 0, 1}
        S[:, a] = sign
        bits = self._bits
        sides = [(int(bits[row > 0].sum()), int(bits[row < 0].sum())) for row in S]
        # For each set of bound thrusters (bitmask), the facets all of whose thrusters are in it:
        # only those can contain the achieved wrench (one lookup instead of a test per facet).
        members = np.array([int(bits[row != 0].sum()) for row in S], dtype=np.int64)
        masks = np.arange(1 << self._m, dtype=np.int64)
        inside = (members[None, :] & ~masks[:, None]) == 0                   # (2^m, p)
        z = _Zonotope(Q=Q, cq=cq, N=normals, h=h, sides=sides, members=members.tolist(),
                      candidates=[np.flatnonzero(row).tolist() for row in inside])
        self._zonotope_cache[rows] = z
        return z

    @staticmethod
    def _ray_limits(z: _Zonotope) -> tuple[np.ndarray, np.ndarray]:
        """Per DOF k the extreme t with t e_k in the attainable set (see :meth:`max_wrench`)."""
        tau_pos, tau_neg = np.zeros(6), np.zeros(6)
        Q, N, h, cq = z.Q, z.N, z.h, z.cq
        if Q.shape[1] == 0:
            return _read_only(tau_pos), _read_only(tau_neg)
        u = N @ cq
        for k in range(6):
            d = Q[k, :].copy()                    # Q^T e_k
            if np.linalg.norm(Q @ d - np.eye(6)[k]) > 1e-9:
                continue                         # e_k outside range(T): only t = 0 is attainable
            a = N @ d
            nz = np.abs(a) > 1e-12
            # -h <= n . (t d - cq) <= h  <=>  u - h <= t a <= u + h
            with np.errstate(divide="ignore", invalid="ignore"):
                upper = np.where(a > 0.0, (u + h) / a, (u - h) / a)[nz]
                lower = np.where(a > 0.0, (u - h) / a, (u + h) / a)[nz]
            tau_pos[k] = max(0.0, float(upper.min()))
            tau_neg[k] = min(0.0, float(lower.max()))
        return _read_only(tau_pos), _read_only(tau_neg)

    # ------------------------------------------------------------------ public API

    @classmethod
    def from_params(cls, thrusters: ThrusterParams, disabled: Iterable[int] = (),
                    **kwargs: object) -> "ThrustAllocator":
        """The allocator of a :class:`~vortex_control.vehicle.ThrusterParams` (vehicle.yaml);
        ``kwargs`` as in the constructor (weights, priority)."""
        try:
            T, lo, hi = thrusters.T, thrusters.f_min, thrusters.f_max
        except AttributeError:
            raise AllocationError(f"thrusters: expected ThrusterParams, got "
                                  f"{type(thrusters).__name__}") from None
        return cls(T, lo, hi, disabled, **kwargs)  # type: ignore[arg-type]

    @classmethod
    def from_settings(cls, thrusters: ThrusterParams,
                      settings: AllocationSettings) -> "ThrustAllocator":
        """The allocator of the vehicle's thrusters with the tuning ``settings``.

        The tables take a while to build (bench/README.md) and an allocator does not change
        once built (:meth:`with_health` and :meth:`with_disabled` make copies), so the one of
        equal inputs is built once per process and shared: a study runs hundreds of loops."""
        try:
            arrays = [np.asarray(a, dtype=float) for a in (thrusters.T, thrusters.f_min,
                                                           thrusters.f_max)]
            key: tuple | None = (cls, settings, *((a.shape, a.tobytes()) for a in arrays))
            built = _BUILT.get(key)
        except (AttributeError, TypeError, ValueError):     # from_params says what is wrong
            key = built = None
        if built is None:
            built = cls.from_params(thrusters, dof_weights=settings.dof_weights,
                                    thruster_weights=settings.thruster_weights,
                                    priority=settings.priority)
            if key is None:
                return built
            if len(_BUILT) >= _BUILT_MAX:
                _BUILT.pop(next(iter(_BUILT)))
            _BUILT[key] = built
        return built

    def _copy(self) -> "ThrustAllocator":
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        return new

    def with_disabled(self, disabled: Iterable[int]) -> "ThrustAllocator":
        """A copy of this allocator with exactly the thrusters ``disabled`` disabled (the others
        healthy). Shares the health-independent tables, so it is cheaper than constructing anew.
        """
        new = self._copy()
        new._set_disabled(disabled)
        return new

    def with_health(self, health: Sequence[float]) -> "ThrustAllocator":
        """A copy with per-thruster health factors: 1 healthy, 0 failed (no force), between:
        derated (both force bounds scaled by the factor). Shares the tables that do not depend
        on health (its cost: bench/README.md)."""
        h = _as_matrix(health, "health")
        if h.shape != (self._m,):
            raise AllocationError(f"health: expected {self._m} factors, got shape {h.shape}")
        if not np.all(np.isfinite(h)) or np.any(h < 0.0) or np.any(h > 1.0):
            raise AllocationError(f"health: factors must be in [0, 1], got {h.tolist()}")
        new = self._copy()
        new._set_health(h)
        return new

    @property
    def T(self) -> np.ndarray:
        """(6, m) thrust configuration matrix (read-only)."""
        return self._T

    @property
    def f_min(self) -> np.ndarray:
        """(m,) lower force bounds of the healthy thrusters [N] (read-only)."""
        return self._f_min

    @property
    def f_max(self) -> np.ndarray:
        """(m,) upper force bounds of the healthy thrusters [N] (read-only)."""
        return self._f_max

    @property
    def count(self) -> int:
        """Number of thrusters m, disabled ones included."""
        return self._m

    @property
    def disabled(self) -> tuple[int, ...]:
        """Sorted indices of the disabled (failed, health 0) thrusters."""
        return self._disabled

    @property
    def health(self) -> np.ndarray:
        """(m,) health factors in [0, 1] (read-only)."""
        return self._health

    @property
    def dof_weights(self) -> np.ndarray:
        """(6,) the diagonal of W in use (read-only)."""
        return self._w

    @property
    def thruster_weights(self) -> np.ndarray:
        """(m,) the least-norm weights c (read-only)."""
        return self._c

    @property
    def priority(self) -> tuple[tuple[int, ...], ...] | None:
        """The priority levels (None: one weighted problem)."""
        return self._priority

    def __repr__(self) -> str:
        return (f"ThrustAllocator(m={self._m}, disabled={self._disabled}, "
                f"priority={format_priority(self._priority)!r})")

    def max_wrench(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-DOF attainable extremes of a pure wrench with the current health.

        Returns
        -------
        tau_pos : (6,) ndarray
            For each DOF k the largest t >= 0 such that t e_k is attainable [N, N m].
        tau_neg : (6,) ndarray
            The most negative such t (<= 0) [N, N m].
        """
        return self._tau_pos.copy(), self._tau_neg.copy()

    def allocate(self, tau: np.ndarray) -> AllocationResult:
        """Thruster forces for the wanted wrench ``tau``.

        Parameters
        ----------
        tau : (6,) array_like
            Wanted body wrench [X, Y, Z, K, M, N] [N, N m].

        Returns
        -------
        AllocationResult
            f within bounds minimising the (weighted, prioritised) wrench error, least
            sum c_j f_j^2 among those; achieved T f.

        Raises
        ------
        AllocationError
            If ``tau`` is not 6 finite numbers, or (never seen) if the iteration cap is exceeded.

        Notes
        -----
        Any finite tau is accepted. A level's part of tau farther from the origin than
        ``FAR_FACTOR`` times the radius of the attainable set is first scaled down to that
        distance. Along a ray t d the closest attainable wrench is, for t beyond some finite t0,
        the point of least norm of the face of the attainable set exposed by d (on it d . x is
        constant), which does not depend on t; the minimiser is then constant too, for each
        level given the ones before. Solving far out instead would bury the forces (tens of N)
        under round-off of the size eps ||tau|| (1e34 N at 1e50 N), where the result depends on
        the BLAS kernel the CPU selects. (Scaling each level on its own keeps a 30 N m yaw wish
        beside a 1e50 N surge wish.)
        """
        tau, f, iterations = self._forces(tau)
        achieved = self._T.dot(f)
        # with rank T = 6, T T^+ = I: the pseudo-inverse solution is exact
        saturated = (iterations > 0 or not self._full_range) and self._is_saturated(tau, achieved)
        f.setflags(write=False)
        achieved.setflags(write=False)
        return AllocationResult(f=f, tau=achieved, saturated=saturated, iterations=iterations)

    def attainable(self, tau: np.ndarray) -> np.ndarray:
        """(6,) the achieved wrench of :meth:`allocate` for ``tau`` [N, N m] (the same forces,
        without the result's bookkeeping: the lead filter asks for it every period)."""
        return self._T.dot(self._forces(tau)[1])

    def _forces(self, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """(tau as checked and scaled, f, iterations) of :meth:`allocate`."""
        try:
            tau = np.asarray(tau, dtype=float)
        except (TypeError, ValueError):
            raise AllocationError(f"tau: not a numeric array: {tau!r}") from None
        if tau.shape != (6,):
            raise AllocationError(f"tau: expected shape (6,), got {tau.shape}")
        taul = tau.tolist()
        big = max(map(abs, taul))
        if not big <= self._tau_far:                           # also True for NaN
            if not np.isfinite(tau).all():
                raise AllocationError(f"tau: contains NaN or infinity: {taul}")
            tau = self._scale_far(tau)
        tw = self._w * tau
        g = self._pinv_active.dot(tw)
        gl = g.tolist()
        if (min(map(sub, gl, self._lo)) < 0.0 or min(map(sub, self._hi, gl)) < 0.0
                or (not self._full_range and self._priority is not None)):
            f, iterations = self._solve(tw.tolist(), gl)
        else:
            f = g if self._unit_s else np.clip(g * self._s, self._lo_f, self._hi_f)
            iterations = 0
        return tau, f, iterations

    def allocate_unbounded(self, tau: np.ndarray) -> AllocationResult:
        """The allocation of sec. 3.3 without force bounds (disabled thrusters 0): with unit
        weights f = T^+ tau; with DOF weights W and thruster weights C, f = C^-1/2 (W T
        C^-1/2)^+ W tau, the C-weighted least-norm exact solution (the same f whenever tau is
        in the range of the active columns, whatever W).

        For studies of an ideal actuator (``vortex-closed-loop --no-saturation``): the forces
        may exceed [f_min, f_max], and ``saturated`` is False unless tau is outside the range
        of the active columns of T.
        """
        try:
            tau = np.asarray(tau, dtype=float)
        except (TypeError, ValueError):
            raise AllocationError(f"tau: not a numeric array: {tau!r}") from None
        if tau.shape != (6,) or not np.isfinite(tau).all():
            raise AllocationError(f"tau: expected 6 finite numbers, got {tau.tolist()}")
        f = self._s * self._pinv_active.dot(self._w * tau)      # the tables are in g = f / s
        achieved = self._T.dot(f)
        saturated = not self._full_range and self._is_saturated(tau, achieved)
        f.setflags(write=False)
        achieved.setflags(write=False)
        return AllocationResult(f=f, tau=achieved, saturated=saturated)

    def _scale_far(self, tau: np.ndarray) -> np.ndarray:
        """Each level's part of a far-away tau scaled down to the far distance (see allocate)."""
        out = tau.copy()
        for lv in self._levels[:-1]:
            part = out[list(lv.rows)]
            big = float(np.abs(part).max())
            if big > self._tau_far:
                part = part / big                              # |part_k| <= 1: no overflow below
                out[list(lv.rows)] = part * (self._tau_far / math.sqrt(part.dot(part)))
        return out

    # ------------------------------------------------------------------ the phases
    # Small dense problems (m <= 10) at 50 Hz: the active-set bookkeeping runs on Python lists,
    # numpy does only the matrix-vector products with the tabulated step matrices.

    @staticmethod
    def _is_saturated(tau: np.ndarray, achieved: np.ndarray) -> bool:
        err = tau - achieved
        return bool(math.sqrt(err.dot(err)) > _RTOL_SAT * (1.0 + math.sqrt(tau.dot(tau))))

    def _solve(self, tw: list[float], g0: list[float]) -> tuple[np.ndarray, int]:
        """The levels in turn, facet holds between them, then the least-norm phase.

        ``tw`` is the weighted wish W tau, ``g0`` the pseudo-inverse solution. Returns f and
        the iteration count.
        """
        m, lo, hi, tol_f = self._m, self._lo, self._hi, self._tol_f
        Tw = self._Tw
        # Status: +1 at the upper bound, -1 at the lower, 0 otherwise; held forces stay where
        # they are (disabled ones at 0) for the rest of the solve.
        g = list(g0)
        st = [0] * m
        free = [False] * m
        held = [False] * m
        for j in range(m):
            if not self._active[j]:
                g[j], held[j] = 0.0, True
            elif g[j] >= hi[j] - tol_f:
                g[j], st[j] = hi[j], 1
            elif g[j] <= lo[j] + tol_f:
                g[j], st[j] = lo[j], -1
            else:
                free[j] = True
        iterations = 0
        levels = self._levels
        for i, lv in enumerate(levels[:-1]):
            b = [tw[r] for r in lv.rows]
            if i == 0:
                iterations += self._first_level(lv, b, g, st, free)
            else:
                d = Tw[list(lv.prior)].dot(g).tolist()
                iterations += self._constrained_level(lv, b + d, g, st, free, held)
            self._hold_facets(self._zonos[i], g, st, free, held)
        lv = levels[-1]
        if all(free[j] or held[j] for j in range(m)):
            # No bound is active besides the held ones: the last level's point is the least-norm
            # one already (each step goes to the least-norm minimiser of its subproblem, and the
            # minimisers of the last level with the held forces fixed are {T g = T g*}).
            g_arr = np.array(g)
        else:
            d = Tw[list(lv.prior)].dot(g).tolist()
            iterations += self._constrained_level(lv, d, g, st, free, held)
            # Clip onto the box: removes round-off only, the solve being exact.
            g_arr = np.array([l if x < l else (h if x > h else x) for x, l, h in zip(g, lo, hi)])
        if self._unit_s:
            f = g_arr
        else:
            f = np.clip(g_arr * self._s, self._lo_f, self._hi_f)
        if self._disabled:
            f[list(self._disabled)] = 0.0
        return f, iterations

    def _hold_facets(self, z: _Zonotope, g: list[float], st: list[int], free: list[bool],
                     held: list[bool]) -> None:
        """Hold the thrusters that every minimiser has on the same bound: those of each facet of
        the attainable set of the levels so far that contains what they achieve (it is on the
        facet iff all of the facet's thrusters are on their facet bounds). Holding them leaves
        the achieved wrench in the relative interior of what the other thrusters can reach, so
        the later phases meet no degenerate (linearly dependent) constraints - also when
        saturated, with the achieved wrench on the boundary. Bitmasks: bit j for thruster j."""
        lo, hi, tol_f = self._lo, self._hi, self._tol_f
        at_bound = up = dn = 0
        for j in self._active_idx:
            # (a force freed only to keep the working set independent may sit on its bound)
            if g[j] >= hi[j] - tol_f:
                up |= 1 << j
            elif g[j] <= lo[j] + tol_f:
                dn |= 1 << j
            else:
                continue
            at_bound |= 1 << j
        candidates = z.candidates[at_bound]
        if not candidates:
            return
        n_up, n_dn = ~up, ~dn
        fix = 0
        for i in candidates:
            hi_side, lo_side = z.sides[i]
            if not (hi_side & n_up or lo_side & n_dn) or not (hi_side & n_dn or lo_side & n_up):
                fix |= z.members[i]
        for j in range(self._m):
            if fix >> j & 1 and not held[j]:
                held[j], free[j] = True, False
                g[j], st[j] = (hi[j], 1) if up >> j & 1 else (lo[j], -1)

    def _first_level(self, lv: _Level, b: list[float], g: list[float], st: list[int],
                     free: list[bool]) -> int:
        """min ||A g - b|| over the box: a primal active set (BVLS, Stark & Parker 1995).

        Starts from the clipped pseudo-inverse solution. The free-force subproblem is solved by
        the tabulated pseudo-inverse of the free columns (its least-norm solution, since A^T A
        is singular): z = A_F^+ (b - A_B g_B). A step towards z stops at the first free force
        reaching a bound; a bound force is released when its gradient
        A_j^T (A g - b) points inwards. Updates g, st (+1 at the upper bound, -1 at the lower,
        else 0) and free in place; returns the iteration count.
        """
        W, lo, hi = lv.table, self._lo, self._hi
        tol_f = self._tol_f
        b_norm = math.sqrt(sum(x * x for x in b))
        tol_g = _RTOL_GRAD * (lv.a_norm * b_norm
                              + 10.0 * lv.a_norm ** 2 * self._g_scale * math.sqrt(self._m))
        m = self._m
        F = [j for j in range(m) if free[j]]
        mask = sum(1 << j for j in F)
        for it in range(1, MAX_ITERATIONS + 1):
            z = W[mask].dot(b + g).tolist()          # z[:m] subproblem solution, z[m:] gradient
            alpha, jb = 1.0, -1
            for j in F:
                zj = z[j]
                if zj > hi[j]:
                    a = (hi[j] - g[j]) / (zj - g[j])
                elif zj < lo[j]:
                    a = (lo[j] - g[j]) / (zj - g[j])
                else:
                    continue
                if a < alpha:
                    alpha, jb = a, j
            if jb >= 0 and it == 1:
                # First step only: project z onto the box (fixes every out-of-bounds force at
                # once; the clipped pseudo-inverse start rarely has the right bound set).
                F, mask = self._snap_to_box(F, z, g, st, free, mask)
                continue
            if jb >= 0:
                # Blocking step: towards z until the first free force reaches its bound (and
                # with it any other that got within tol_f of the bound it moves towards).
                alpha = max(alpha, 0.0)
                keep = []
                for j in F:
                    p = z[j] - g[j]
                    x = g[j] + alpha * p
                    if j == jb:
                        up = z[j] > hi[j]
                    elif p > 0.0 and x >= hi[j] - tol_f:
                        up = True
                    elif p < 0.0 and x <= lo[j] + tol_f:
                        up = False
                    else:
                        g[j] = x
                        keep.append(j)
                        continue
                    g[j], st[j] = (hi[j], 1) if up else (lo[j], -1)
                    free[j] = False
                    mask &= ~(1 << j)
                F = keep
                continue
            # Accept z; a force within tol_f of a bound goes onto it (its gradient stays ~0).
            F, mask = self._snap_to_box(F, z, g, st, free, mask)
            # KKT: release the bound force whose gradient points inwards the most.
            best, jr = tol_g, -1
            for j in range(m):
                if st[j] and st[j] * z[m + j] > best:
                    best, jr = st[j] * z[m + j], j
            if jr < 0:
                return it
            free[jr], st[jr] = True, 0
            F.append(jr)
            mask |= 1 << jr
        raise AllocationError(f"allocation: bounded least squares did not converge in "
                              f"{MAX_ITERATIONS} iterations for W tau = {b}")

    def _snap_to_box(self, F: list[int], z: list[float], g: list[float], st: list[int],
                     free: list[bool], mask: int) -> tuple[list[int], int]:
        """Set the free forces F to z projected onto the box, in place; a force within tol_f of
        (or beyond) a bound goes onto it and leaves the free set. Returns the new F and mask."""
        lo, hi, tol_f = self._lo, self._hi, self._tol_f
        keep = []
        for j in F:
            x = z[j]
            if x >= hi[j] - tol_f:
                g[j], st[j] = hi[j], 1
            elif x <= lo[j] + tol_f:
                g[j], st[j] = lo[j], -1
            else:
                g[j] = x
                keep.append(j)
                continue
            free[j] = False
            mask &= ~(1 << j)
        return keep, mask

    def _constrained_level(self, lv: _Level, head: list[float], g: list[float], st: list[int],
                           free: list[bool], held: list[bool]) -> int:
        """min 1/2 ||A g - b||^2 s.t. E g = d, the box, the ``held`` forces fixed: a primal active
        set (Nocedal & Wright 2006, Alg. 16.3) from the feasible point g (E g = d). ``head`` is
        [b; d] ([d] in the least-norm phase, where A = I and b = 0).

        The working set (the equality and the bounds of the non-free forces) is kept linearly
        independent: the free columns of E span what all non-held columns span. Each step goes
        to the least-norm minimiser on the free set with the bound forces held (it keeps E g =
        d); the multipliers mu_j = A_j^T r - E_j^T lambda of the bound forces say whether moving
        one inwards lowers the objective. Updates g, st, free in place; returns the iterations.
        """
        W, rank = lv.table, lv.rank
        lo, hi, m = self._lo, self._hi, self._m
        tol_f = self._tol_f
        b_norm = 0.0 if lv.least_norm else math.sqrt(sum(x * x for x in head[:len(lv.rows)]))
        tol_mu = _RTOL_GRAD * (lv.a_norm * b_norm
                               + 10.0 * lv.a_norm ** 2 * self._g_scale * math.sqrt(m))
        F = [j for j in range(m) if free[j]]
        mask = sum(1 << j for j in F)
        target = rank[sum(1 << j for j in range(m) if not held[j])]
        if rank[mask] < target:
            # Start with a linearly independent working set: free enough bound forces.
            for j in range(m):
                if not held[j] and not free[j] and rank[mask | (1 << j)] > rank[mask]:
                    free[j], st[j] = True, 0
                    F.append(j)
                    mask |= 1 << j
                    if rank[mask] == target:
                        break
        for it in range(1, MAX_ITERATIONS + 1):
            z = W[mask].dot(head + g).tolist()        # z[:m] subproblem solution, z[m:] mu
            alpha, jb = 1.0, -1
            for j in F:
                zj = z[j]
                if zj > hi[j] + tol_f:
                    a = (hi[j] - g[j]) / (zj - g[j])
                elif zj < lo[j] - tol_f:
                    a = (lo[j] - g[j]) / (zj - g[j])
                else:
                    continue
                # A blocking force keeps the working set independent (its step is nonzero and
                # in the null space of E_F); one whose removal would lose rank only moved by
                # round-off, and the final clip takes care of it.
                if a < alpha and rank[mask & ~(1 << j)] == target:
                    alpha, jb = a, j
            if jb >= 0:
                alpha = max(alpha, 0.0)
                for j in F:
                    g[j] += alpha * (z[j] - g[j])
                g[jb], st[jb] = (hi[jb], 1) if z[jb] > hi[jb] else (lo[jb], -1)
                free[jb] = False
                F.remove(jb)
                mask &= ~(1 << jb)
                continue
            for j in F:
                g[j] = z[j]
            best, jr = tol_mu, -1
            for j in range(m):
                if st[j] and not held[j] and st[j] * z[m + j] > best:
                    best, jr = st[j] * z[m + j], j
            if jr < 0:
                return it
            free[jr], st[jr] = True, 0
            F.append(jr)
            mask |= 1 << jr
        raise AllocationError(f"allocation: a {'least-norm' if lv.least_norm else 'priority'} "
                              f"phase did not converge in {MAX_ITERATIONS} iterations for "
                              f"{head}")
