"""Thrust allocation (sec. 3.3): bounded least-norm thruster forces f for a wrench tau = T f."""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from operator import index, sub
from typing import Iterable

import numpy as np

from .vehicle import ThrusterParams

#: The allocator tabulates the pseudo-inverse of every subset of thruster columns (2^m of them).
MAX_THRUSTERS = 10

#: A wanted wrench farther than this many times the radius of the attainable set is scaled down
#: to that distance before solving (same direction). Far away the minimiser no longer changes
#: along a ray (see :meth:`ThrustAllocator.allocate`), and solving at 1e50 N would leave the
#: result to round-off of the size of the thruster forces, which differs between BLAS kernels.
FAR_FACTOR = 1e6

#: Cap on the active-set iterations of each of the two phases of :meth:`ThrustAllocator.allocate`.
MAX_ITERATIONS = 50

# Relative tolerances. Each is far above round-off (~1e-15) and far below what matters physically.
_RTOL_RANK = 1e-10    # singular value / ||T||_2 below which a direction counts as not spanned
_RTOL_BOUND = 1e-12   # force / max|bound| within which a force counts as sitting on its bound
_RTOL_GRAD = 1e-12    # KKT multiplier / its natural scale below which it counts as zero
_RTOL_SAT = 1e-9      # ||tau - T f|| / (1 + ||tau||) above which tau counts as not attainable
_RTOL_PARALLEL = 1e-9  # |n . g_j| / max ||g|| below which generator g_j lies in a facet


class AllocationError(ValueError):
    """A malformed thruster set, an invalid disabled index or a malformed wanted wrench."""


@dataclass(frozen=True)
class AllocationResult:
    """The outcome of one allocation.

    Attributes
    ----------
    f : (m,) ndarray
        Thruster forces [N], within [f_min, f_max]; exactly 0 for disabled thrusters.
    tau : (6,) ndarray
        Achieved body wrench T f [N, N m].
    saturated : bool
        True iff the wanted wrench is not attainable within the force bounds (then ``tau`` is
        the attainable wrench closest to it in the 2-norm).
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


class ThrustAllocator:
    """Least-norm thrust allocation with force bounds and optional disabled thrusters.

    For a wanted wrench tau, :meth:`allocate` returns the forces f within the box
    f_min <= f <= f_max that minimise ||T f - tau||_2 (zero when tau is attainable), and among
    those the one of least ||f||_2. Without active bounds this is the pseudo-inverse solution
    f = T^+ tau of sec. 3.3; with them it is an exact bounded least squares, so the achieved
    wrench is the attainable one closest to tau (clipping T^+ tau per thruster would not be).
    T need not have rank 6 (a degenerate layout, disabled thrusters): then the part of tau
    outside the range of T is simply not achieved, and ``saturated`` says so.

    Parameters
    ----------
    T : (6, m) array_like
        Thrust configuration matrix: column j maps the force of thruster j [N] to the body
        wrench [X, Y, Z, K, M, N] [N, N m]. 1 <= m <= 10.
    f_min, f_max : float or (m,) array_like
        Force bounds [N], f_min < f_max, and f_min <= 0 <= f_max (zero thrust is allowed).
    disabled : iterable of int
        Indices (columns of T) of thrusters that must produce no force.

    Raises
    ------
    AllocationError
        On a wrong shape, a non-finite value, f_min >= f_max, bounds excluding zero, or a
        disabled index that is not an integer in 0..m-1.

    Notes
    -----
    Everything independent of tau is tabulated in the constructor: the pseudo-inverse of every
    subset of columns, and the facets of the attainable set Z = {T f : f in the box}.
    :meth:`allocate` then runs, with matrix-vector products only:

    0. f = T^+ tau; if it is within bounds, done (the common case).
    1. Bounded least squares, min ||T f - tau|| over the box (BVLS, Stark & Parker 1995),
       giving the achieved wrench tau* (unique even where f is not).
    2. Thrusters on a facet of Z that contains tau* are on the same bound in every minimiser:
       fix them, which removes the degeneracy when tau* is on the boundary (saturation).
    3. Least norm, min ||f|| s.t. T f = tau* and the box, by a primal active set
       (Nocedal & Wright 2006, Alg. 16.3) from the phase-1 point, on the other thrusters.
    4. Clip onto the box (removes round-off only; the solve is exact).
    """

    def __init__(self, T: np.ndarray, f_min: float | np.ndarray, f_max: float | np.ndarray,
                 disabled: Iterable[int] = ()) -> None:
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
        self._T = _read_only(T)
        self._f_min = _read_only(lo)
        self._f_max = _read_only(hi)
        self._lo = lo.tolist()
        self._hi = hi.tolist()
        self._m = m
        self._bits = 1 << np.arange(m)
        norm_T = float(np.linalg.norm(T, 2))
        self._tol_rank = _RTOL_RANK * norm_T
        f_scale = float(max(np.abs(lo).max(), np.abs(hi).max()))
        self._tol_f = _RTOL_BOUND * f_scale
        self._tol_mu = 10.0 * _RTOL_GRAD * f_scale
        # ||grad 1/2 ||T f - tau||^2|| <= ||T|| (||tau|| + ||T|| ||f||): scale of the phase-1
        # test, with a factor 10 so that moving a force by tol_f cannot trip it.
        self._grad_scale = (norm_T, 10.0 * norm_T ** 2 * f_scale * math.sqrt(m))
        # Radius bound of the attainable set {T f : f in the box}: ||T|| max ||f||.
        self._tau_far = FAR_FACTOR * norm_T * float(np.linalg.norm(np.maximum(-lo, hi)))
        self._pinv, self._rank = self._subset_tables(T, self._tol_rank)
        self._rank_list = self._rank.tolist()
        self._W1, self._W2 = self._step_tables(T, self._pinv)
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

    @staticmethod
    def _subset_tables(T: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
        """Pseudo-inverse and rank of T restricted to every subset of columns.

        Entry ``mask`` (bit j set = column j kept) of the (2^m, m, 6) table is pinv of T with
        the other columns zeroed: its rows of dropped thrusters are zero. One batched SVD.
        """
        m = T.shape[1]
        masks = np.arange(1 << m)
        keep = ((masks[:, None] >> np.arange(m)) & 1).astype(bool)            # (2^m, m)
        stack = T[None, :, :] * keep[:, None, :]                                # (2^m, 6, m)
        U, s, Vt = np.linalg.svd(stack, full_matrices=False)
        s_inv = np.where(s > tol, 1.0 / np.where(s > tol, s, 1.0), 0.0)
        pinv = np.einsum("kji,kj,klj->kil", Vt, s_inv, U)                       # (2^m, m, 6)
        pinv *= keep[:, :, None]            # exact zeros, not ~1e-17, for dropped thrusters
        rank = (s > tol).sum(axis=1)
        return _read_only(np.ascontiguousarray(pinv)), _read_only(rank)

    @staticmethod
    def _step_tables(T: np.ndarray, pinv: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Per free set F (bitmask) the (2m, 6+m) matrices that give, from v = [tau; f], the
        subproblem solution and the KKT multipliers at it in one product.

        With P = T_F^+ (zero rows off F) and D = diag(B) selecting the bound forces:
        z = P (tau - T_B f_B) = E v with E = [P, -P T D], and the new point f+ = f_B + z = C v
        with C = E + [0, D]. Phase 1 needs the gradient T^T (T f+ - tau) = (T^T T C - [T^T, 0]) v,
        phase 2 the multipliers mu = f+ - T^T P^T f+ = (I - T^T P^T) C v.
        """
        m = T.shape[1]
        keep = ((np.arange(1 << m)[:, None] >> np.arange(m)) & 1).astype(bool)   # (2^m, m)
        D = np.zeros((1 << m, m, m))
        D[:, np.arange(m), np.arange(m)] = ~keep
        E = np.concatenate([pinv, -(pinv @ T) @ D], axis=2)                      # (2^m, m, 6+m)
        C = E + np.concatenate([np.zeros((1 << m, m, 6)), D], axis=2)
        grad = T.T @ T @ C - np.concatenate([T.T, np.zeros((m, m))], axis=1)
        mu = (np.eye(m) - np.transpose(pinv @ T, (0, 2, 1))) @ C
        W1 = np.concatenate([E, grad], axis=1)
        W2 = np.concatenate([E, mu], axis=1)
        return [_read_only(w) for w in W1], [_read_only(w) for w in W2]

    def _set_disabled(self, disabled: Iterable[int]) -> None:
        """Set the disabled thrusters and precompute what depends on them."""
        m = self._m
        try:
            items = list(disabled)
        except TypeError:
            raise AllocationError(f"disabled: expected an iterable of thruster indices, "
                                  f"got {disabled!r}") from None
        idx = set()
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
            idx.add(k)
        self._disabled = tuple(sorted(idx))
        active = np.ones(m, dtype=bool)
        active[list(self._disabled)] = False
        self._active = _read_only(active)
        self._active_idx = np.flatnonzero(active).tolist()
        self._disabled_mask = int(self._bits[~active].sum())
        self._active_mask = int(self._bits[active].sum())
        # Fast path of allocate(): f = T_active^+ tau (zero for disabled thrusters).
        self._pinv_active = self._pinv[self._active_mask]
        self._full_range = self._rank_list[self._active_mask] == 6
        self._facets()
        self._tau_pos, self._tau_neg = self._ray_limits()

    def _facets(self) -> None:
        """The facets of the attainable set of the active thrusters.

        The attainable set is the zonotope Z = {T f : f_min <= f <= f_max} = c + sum_j g_j [-1, 1]
        with centre c = T (f_max + f_min)/2 and generators g_j = T_j (f_max - f_min)/2. In the
        r-dimensional range of T (orthonormal basis Q) its facets are normal to the hyperplanes
        spanned by r - 1 linearly independent projected generators; the pair for unit normal n
        is |n . (Q^T x - Q^T c)| <= h with h = sum_j |n . g_j|, and on the facet n . (x - c) = +h
        every thruster with n . g_j > 0 is at f_max and every one with n . g_j < 0 at f_min.
        """
        T, act = self._T, self._active
        a = np.flatnonzero(act)
        Ta = T[:, a]
        half = 0.5 * (self._f_max - self._f_min)[a]
        mid = 0.5 * (self._f_max + self._f_min)[a]
        if a.size:
            U, s, _ = np.linalg.svd(Ta)
            r = int((s > self._tol_rank).sum())
        else:
            U, r = np.eye(6), 0
        Q = U[:, :r]
        Gq = Q.T @ (Ta * half)                       # (r, m_a) projected generators
        cq = Q.T @ (Ta @ mid)                        # (r,) projected centre
        self._Q, self._cq = Q, cq
        if r == 0:
            normals = np.zeros((0, 0))
        elif r == 1:
            normals = np.ones((1, 1))
        else:
            combos = np.array(list(itertools.combinations(range(a.size), r - 1)))
            subsets = np.transpose(Gq[:, combos], (1, 0, 2))      # (C, r, r-1)
            Us, ss, _ = np.linalg.svd(subsets, full_matrices=True)
            spanning = ss[:, -1] > self._tol_rank
            normals = Us[spanning, :, -1]                          # (C', r)
        dots = normals @ Gq                                       # (C', m_a)
        g_max = float(np.abs(Gq).max()) if Gq.size else 0.0
        sign = np.where(np.abs(dots) > _RTOL_PARALLEL * g_max, np.sign(dots), 0.0)
        # Subsets spanning the same hyperplane give the same facet pair: keep one per zero-set.
        _, first = np.unique(sign == 0.0, axis=0, return_index=True) if len(sign) else ([], [])
        first = np.sort(np.asarray(first, dtype=int))
        normals, sign = normals[first], sign[first]
        self._N = normals                                          # (p, r)
        self._h = np.abs(normals @ Gq).sum(axis=1) if len(first) else np.zeros(0)
        S = np.zeros((len(first), self._m))                        # (p, m) in {-1, 0, 1}
        S[:, a] = sign
        bits = self._bits
        # Facet i's thrusters at f_max / f_min on its "+" side (the other way on its "-" side)
        self._facet_sides = [(int(bits[row > 0].sum()), int(bits[row < 0].sum())) for row in S]
        # For each set of bound thrusters (bitmask), the facets all of whose thrusters are in it:
        # only those can contain tau* (one lookup instead of a test per facet).
        members = np.array([int(bits[row != 0].sum()) for row in S], dtype=np.int64)
        self._facet_member_mask = members.tolist()                 # facet i's thrusters (bitmask)
        masks = np.arange(1 << self._m, dtype=np.int64)
        inside = (members[None, :] & ~masks[:, None]) == 0                   # (2^m, p)
        self._facet_candidates = [np.flatnonzero(row).tolist() for row in inside]

    def _ray_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Per DOF k the extreme t with t e_k in the attainable set (see :meth:`max_wrench`)."""
        tau_pos, tau_neg = np.zeros(6), np.zeros(6)
        Q, N, h, cq = self._Q, self._N, self._h, self._cq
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
    def from_params(cls, thrusters: ThrusterParams,
                    disabled: Iterable[int] = ()) -> "ThrustAllocator":
        """The allocator of a :class:`~vortex_control.vehicle.ThrusterParams` (vehicle.yaml)."""
        try:
            T, lo, hi = thrusters.T, thrusters.f_min, thrusters.f_max
        except AttributeError:
            raise AllocationError(f"thrusters: expected ThrusterParams, got "
                                  f"{type(thrusters).__name__}") from None
        return cls(T, lo, hi, disabled)

    def with_disabled(self, disabled: Iterable[int]) -> "ThrustAllocator":
        """A copy of this allocator with exactly the thrusters ``disabled`` disabled.

        Shares the disabled-independent tables, so it is cheaper than constructing anew.
        """
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new._set_disabled(disabled)
        return new

    @property
    def T(self) -> np.ndarray:
        """(6, m) thrust configuration matrix (read-only)."""
        return self._T

    @property
    def f_min(self) -> np.ndarray:
        """(m,) lower force bounds [N] (read-only)."""
        return self._f_min

    @property
    def f_max(self) -> np.ndarray:
        """(m,) upper force bounds [N] (read-only)."""
        return self._f_max

    @property
    def count(self) -> int:
        """Number of thrusters m, disabled ones included."""
        return self._m

    @property
    def disabled(self) -> tuple[int, ...]:
        """Sorted indices of the disabled thrusters."""
        return self._disabled

    def __repr__(self) -> str:
        return f"ThrustAllocator(m={self._m}, disabled={self._disabled})"

    def max_wrench(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-DOF attainable extremes of a pure wrench.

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
            f within bounds minimising ||T f - tau||, least ||f|| among those; achieved T f.

        Raises
        ------
        AllocationError
            If ``tau`` is not 6 finite numbers, or (never seen) if the iteration cap is exceeded.

        Notes
        -----
        Any finite tau is accepted. One farther from the origin than ``FAR_FACTOR`` times the
        radius of the attainable set is first scaled down to that distance. Along a ray t d the
        closest attainable wrench is, for t beyond some finite t0, the projection of t d onto the
        face of the attainable set exposed by d, which does not depend on t (d is normal to that
        face); the minimiser is then constant too. Solving far out instead would bury the
        forces (tens of N) under round-off of the size eps ||tau|| (1e34 N at 1e50 N), where
        the result depends on the BLAS kernel the CPU selects.
        """
        try:
            tau = np.asarray(tau, dtype=float)
        except (TypeError, ValueError):
            raise AllocationError(f"tau: not a numeric array: {tau!r}") from None
        if tau.shape != (6,):
            raise AllocationError(f"tau: expected shape (6,), got {tau.shape}")
        big = max(map(abs, tau.tolist()))
        if not big <= self._tau_far:                           # also True for NaN
            if not np.isfinite(tau).all():
                raise AllocationError(f"tau: contains NaN or infinity: {tau.tolist()}")
            tau = tau / big                                    # |tau_k| <= 1: no overflow below
            tau *= self._tau_far / math.sqrt(tau.dot(tau))
        f = self._pinv_active.dot(tau)
        fl = f.tolist()
        if min(map(sub, fl, self._lo)) < 0.0 or min(map(sub, self._hi, fl)) < 0.0:
            f, achieved, saturated, iterations = self._solve(tau, fl)
        else:
            achieved = self._T.dot(f)
            iterations = 0
            # with rank T = 6, T T^+ = I: the pseudo-inverse solution is exact
            saturated = not self._full_range and self._is_saturated(tau, achieved)
        f.setflags(write=False)
        achieved.setflags(write=False)
        return AllocationResult(f=f, tau=achieved, saturated=saturated, iterations=iterations)

    def allocate_unbounded(self, tau: np.ndarray) -> AllocationResult:
        """The allocation of sec. 3.3 without force bounds: f = T^+ tau (disabled thrusters 0).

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
        f = self._pinv_active.dot(tau)
        achieved = self._T.dot(f)
        saturated = not self._full_range and self._is_saturated(tau, achieved)
        f.setflags(write=False)
        achieved.setflags(write=False)
        return AllocationResult(f=f, tau=achieved, saturated=saturated)

    # ------------------------------------------------------------------ the two phases
    # Small dense problems (m <= 10) at 50 Hz: the active-set bookkeeping runs on Python lists,
    # numpy does only the matrix-vector products with the tabulated pseudo-inverses.

    @staticmethod
    def _is_saturated(tau: np.ndarray, achieved: np.ndarray) -> bool:
        err = tau - achieved
        return bool(math.sqrt(err.dot(err)) > _RTOL_SAT * (1.0 + math.sqrt(tau.dot(tau))))

    def _solve(self, tau: np.ndarray, f0: list[float]
               ) -> tuple[np.ndarray, np.ndarray, bool, int]:
        """Phase 1 (bounded least squares), facet reduction, phase 2 (least norm).

        Returns f, the achieved wrench T f, the saturated flag and the iteration count.
        """
        taul = tau.tolist()
        tau_norm = math.sqrt(tau.dot(tau))
        f, st, free, mask, n1 = self._bounded_least_squares(tau, taul, tau_norm, f0)
        f_arr = np.array(f)
        tau_star = self._T.dot(f_arr)
        err = tau - tau_star
        saturated = bool(err.dot(err) > (_RTOL_SAT * (1.0 + tau_norm)) ** 2)
        # Thrusters that every minimiser has on the same bound: those of each facet of the
        # attainable set that contains tau* (tau* = T f lies on the facet iff f has all of the
        # facet's thrusters on their facet bounds). Fixing them leaves tau* in the relative
        # interior of what the other thrusters can reach, so phase 2 meets no degenerate
        # (linearly dependent) constraints - also when saturated, with tau* on the boundary.
        # Bitmasks: bit j for thruster j.
        fix_mask = self._disabled_mask
        candidates = self._facet_candidates[self._active_mask & ~mask]
        if candidates:
            up = dn = 0
            for j, sj in enumerate(st):
                if sj > 0:
                    up |= 1 << j
                elif sj < 0:
                    dn |= 1 << j
            n_up, n_dn = ~up, ~dn
            sides, members = self._facet_sides, self._facet_member_mask
            for i in candidates:
                hi_side, lo_side = sides[i]
                # tau* on facet i (either side): its thrusters all on that side's bounds
                if not (hi_side & n_up or lo_side & n_dn) or not (hi_side & n_dn or lo_side & n_up):
                    fix_mask |= members[i]
        if (mask | fix_mask) == (1 << self._m) - 1:
            # No bound is active besides the fixed ones: the phase-1 point z = T_F^+ (tau - T_B f_B)
            # is the least-norm one already (T_F^T (tau - tau*) = 0: z = T_F^+ (tau* - T_B f_B)).
            # Phase 1 leaves every force within its bounds exactly (it sets bound values).
            return f_arr, tau_star, saturated, n1
        fixed = [bool(fix_mask >> j & 1) for j in range(self._m)]
        for j in range(self._m):
            if fixed[j]:
                free[j] = False
                st[j] = 0
        f, n2 = self._least_norm(tau_star.tolist(), f, st, free, fixed)
        # Clip onto the box: removes round-off only, the solve being exact.
        lo, hi = self._lo, self._hi
        f_arr = np.array([l if x < l else (h if x > h else x) for x, l, h in zip(f, lo, hi)])
        return f_arr, self._T.dot(f_arr), saturated, n1 + n2

    def _bounded_least_squares(self, tau: np.ndarray, taul: list[float], tau_norm: float,
                               f0: list[float]
                               ) -> tuple[list[float], list[int], list[bool], int, int]:
        """min ||T f - tau|| over the box: a primal active set (BVLS, Stark & Parker 1995).

        Starts from the clipped pseudo-inverse solution. The free-force subproblem is solved by
        the tabulated pseudo-inverse of the free columns (its least-norm solution, since T^T T
        is singular): z = T_F^+ (tau - T_B f_B). A step towards z stops at the first free force
        reaching a bound; a bound force is released when its gradient
        g_j = T_j^T (T f - tau) points inwards. Returns f, the status st (+1 at f_max, -1 at
        f_min, else 0), the free flags, their bitmask and the iteration count.
        """
        W1, lo, hi = self._W1, self._lo, self._hi
        tol_f = self._tol_f
        tol_g = _RTOL_GRAD * (self._grad_scale[0] * tau_norm + self._grad_scale[1])
        m = self._m
        f = list(f0)
        st = [0] * m
        free = [False] * m
        F: list[int] = []
        mask = 0
        for j in self._active_idx:
            if f[j] >= hi[j] - tol_f:
                f[j], st[j] = hi[j], 1
            elif f[j] <= lo[j] + tol_f:
                f[j], st[j] = lo[j], -1
            else:
                free[j] = True
                F.append(j)
                mask |= 1 << j
        for it in range(1, MAX_ITERATIONS + 1):
            z = W1[mask].dot(taul + f).tolist()       # z[:m] subproblem solution, z[m:] gradient
            alpha, jb = 1.0, -1
            for j in F:
                zj = z[j]
                if zj > hi[j]:
                    a = (hi[j] - f[j]) / (zj - f[j])
                elif zj < lo[j]:
                    a = (lo[j] - f[j]) / (zj - f[j])
                else:
                    continue
                if a < alpha:
                    alpha, jb = a, j
            if jb >= 0 and it == 1:
                # First step only: project z onto the box (fixes every out-of-bounds force at
                # once; the clipped pseudo-inverse start rarely has the right bound set).
                F, mask = self._snap_to_box(F, z, f, st, free, mask)
                continue
            if jb >= 0:
                # Blocking step: towards z until the first free force reaches its bound (and
                # with it any other that got within tol_f of the bound it moves towards).
                alpha = max(alpha, 0.0)
                keep = []
                for j in F:
                    p = z[j] - f[j]
                    x = f[j] + alpha * p
                    if j == jb:
                        up = z[j] > hi[j]
                    elif p > 0.0 and x >= hi[j] - tol_f:
                        up = True
                    elif p < 0.0 and x <= lo[j] + tol_f:
                        up = False
                    else:
                        f[j] = x
                        keep.append(j)
                        continue
                    f[j], st[j] = (hi[j], 1) if up else (lo[j], -1)
                    free[j] = False
                    mask &= ~(1 << j)
                F = keep
                continue
            # Accept z; a force within tol_f of a bound goes onto it (its gradient stays ~0).
            F, mask = self._snap_to_box(F, z, f, st, free, mask)
            # KKT: release the bound force whose gradient points inwards the most.
            best, jr = tol_g, -1
            for j in range(m):
                if st[j] and st[j] * z[m + j] > best:
                    best, jr = st[j] * z[m + j], j
            if jr < 0:
                return f, st, free, mask, it
            free[jr], st[jr] = True, 0
            F.append(jr)
            mask |= 1 << jr
        raise AllocationError(f"allocation: bounded least squares did not converge in "
                              f"{MAX_ITERATIONS} iterations for tau = {taul}")

    def _snap_to_box(self, F: list[int], z: list[float], f: list[float], st: list[int],
                     free: list[bool], mask: int) -> tuple[list[int], int]:
        """Set the free forces F to z projected onto the box, in place; a force within tol_f of
        (or beyond) a bound goes onto it and leaves the free set. Returns the new F and mask."""
        lo, hi, tol_f = self._lo, self._hi, self._tol_f
        keep = []
        for j in F:
            x = z[j]
            if x >= hi[j] - tol_f:
                f[j], st[j] = hi[j], 1
            elif x <= lo[j] + tol_f:
                f[j], st[j] = lo[j], -1
            else:
                f[j] = x
                keep.append(j)
                continue
            free[j] = False
            mask &= ~(1 << j)
        return keep, mask

    def _least_norm(self, tau_star: list[float], f: list[float], st: list[int],
                    free: list[bool], fixed: list[bool]) -> tuple[list[float], int]:
        """min 1/2 ||f||^2 s.t. T f = tau*, box, the ``fixed`` forces held: a primal active set
        (Nocedal & Wright 2006, Alg. 16.3) from the feasible phase-1 point.

        The working set (the equality and the bounds of the non-free forces) is kept linearly
        independent: the free columns span what all non-fixed columns span. Each step goes to
        z = T_F^+ (tau* - T_B f_B), the least-norm point with the bound forces held; the
        multipliers follow from z = T_F^T lambda, lambda = (T_F^+)^T z, and a bound force is
        released when mu_j = f_j - T_j^T lambda says moving it inwards lowers ||f||.
        """
        W2, rank = self._W2, self._rank_list
        lo, hi, m = self._lo, self._hi, self._m
        tol_f, tol_mu = self._tol_f, self._tol_mu
        F = [j for j in range(m) if free[j]]
        mask = sum(1 << j for j in F)
        target = rank[sum(1 << j for j in range(m) if not fixed[j])]
        if rank[mask] < target:
            # Start with a linearly independent working set: free enough bound forces.
            for j in range(m):
                if not fixed[j] and not free[j] and rank[mask | (1 << j)] > rank[mask]:
                    free[j], st[j] = True, 0
                    F.append(j)
                    mask |= 1 << j
                    if rank[mask] == target:
                        break
        for it in range(1, MAX_ITERATIONS + 1):
            z = W2[mask].dot(tau_star + f).tolist()   # z[:m] subproblem solution, z[m:] mu
            alpha, jb = 1.0, -1
            for j in F:
                zj = z[j]
                if zj > hi[j] + tol_f:
                    a = (hi[j] - f[j]) / (zj - f[j])
                elif zj < lo[j] - tol_f:
                    a = (lo[j] - f[j]) / (zj - f[j])
                else:
                    continue
                # A blocking force keeps the working set independent (its step is nonzero and
                # in the null space of T_F); one whose removal would lose rank only moved by
                # round-off, and the final clip takes care of it.
                if a < alpha and rank[mask & ~(1 << j)] == target:
                    alpha, jb = a, j
            if jb >= 0:
                alpha = max(alpha, 0.0)
                for j in F:
                    f[j] += alpha * (z[j] - f[j])
                f[jb], st[jb] = (hi[jb], 1) if z[jb] > hi[jb] else (lo[jb], -1)
                free[jb] = False
                F.remove(jb)
                mask &= ~(1 << jb)
                continue
            for j in F:
                f[j] = z[j]
            best, jr = tol_mu, -1
            for j in range(m):
                if st[j] and st[j] * z[m + j] > best:
                    best, jr = st[j] * z[m + j], j
            if jr < 0:
                return f, it
            free[jr], st[jr] = True, 0
            F.append(jr)
            mask |= 1 << jr
        raise AllocationError(f"allocation: least-norm phase did not converge in "
                              f"{MAX_ITERATIONS} iterations for tau = {tau_star}")
