"""vortex_control.allocation against independent oracles: numpy's pinv, scipy's lsq_linear (bounded
least squares), SLSQP (least-norm QP), linprog (largest pure wrench) and closed forms."""
import itertools

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.linalg import orth
from scipy.optimize import linprog, lsq_linear, minimize

from vortex_control.allocation import (DEFAULT_PRIORITY, MAX_ITERATIONS, AllocationError,
                                       AllocationResult, AllocationSettings, ThrustAllocator,
                                       check_priority, format_priority, parse_priority)

F_MAX = 34.8   # T200 at 12 V, table 3.1 [N]
F_MIN = -29.4


@pytest.fixture(scope="module")
def thrusters(vehicle):
    return vehicle.thrusters


@pytest.fixture(scope="module")
def alloc(thrusters):
    return ThrustAllocator.from_params(thrusters)


# ----------------------------------------------------------------------------- oracles

def lsq_oracle(T, tau, lo, hi):
    """scipy's bounded least squares: min ||T f - tau|| s.t. lo <= f <= hi."""
    return lsq_linear(T, tau, bounds=(lo, hi), method="bvls", tol=1e-14, lsq_solver="exact").x


def min_norm_oracle(T, tau_star, lo, hi, x0, e=None):
    """min ||f|| s.t. T f = tau_star and lo <= f <= hi, by SLSQP.

    When tau_star is the closest attainable point to a wanted tau (residual e = tau - tau_star
    != 0) it lies on the boundary of the attainable set and the constraints are degenerate;
    every f with T f = tau_star maximises e^T T f over the box (e is normal to a supporting
    hyperplane), so the forces with T_j.e > 0 are at hi and those with T_j.e < 0 at lo: fix
    them first and solve for the others. The equality is restricted to range(T) (orth).
    """
    m = T.shape[1]
    f_fix = np.zeros(m)
    fixed = np.zeros(m, dtype=bool)
    if e is not None and np.linalg.norm(e) > 0.0:
        s = T.T @ e
        tol = 1e-6 * np.linalg.norm(e) * np.linalg.norm(T, axis=0).max()
        fixed = np.abs(s) > tol
        f_fix = np.where(s > tol, hi, np.where(s < -tol, lo, 0.0))
    free = ~fixed
    f = f_fix.copy()
    if free.any():
        T_R = T[:, free]
        b = tau_star - T[:, fixed] @ f_fix[fixed]
        Q = orth(T_R)
        A, c = Q.T @ T_R, Q.T @ b
        res = minimize(lambda x: 0.5 * x @ x, np.clip(x0[free], lo[free], hi[free]),
                       jac=lambda x: x, method="SLSQP",
                       constraints=[{"type": "eq", "fun": lambda x: A @ x - c, "jac": lambda x: A}],
                       bounds=list(zip(lo[free], hi[free])),
                       options={"ftol": 1e-12, "maxiter": 500})
        assert res.success, res.message
        f[free] = res.x
    assert np.linalg.norm(T @ f - tau_star) < 1e-7 * (1.0 + np.linalg.norm(tau_star))
    return f


def linprog_extreme(T, lo, hi, k, sign):
    """max sign * t s.t. T f = t e_k, lo <= f <= hi (t has the sign ``sign``), by an LP."""
    m = T.shape[1]
    c = np.zeros(m + 1)
    c[-1] = -1.0
    A_eq = np.hstack([T, -sign * np.eye(6)[:, [k]]])
    res = linprog(c, A_eq=A_eq, b_eq=np.zeros(6), bounds=list(zip(lo, hi)) + [(0.0, None)],
                  method="highs")
    assert res.status == 0, res.message
    return sign * res.x[-1]


def random_wrenches(rng, n, scale):
    """Random wrenches with a random direction and magnitude scale * U(0.5, 1.5)."""
    d = rng.normal(size=(n, 6))
    return d / np.linalg.norm(d, axis=1, keepdims=True) * scale * rng.uniform(0.5, 1.5, (n, 1))


def in_bounds(f, lo, hi):
    return bool(np.all(f >= lo) and np.all(f <= hi))


# ----------------------------------------------------------------------------- attainable

def test_result_type(alloc):
    r = alloc.allocate(np.zeros(6))
    assert isinstance(r, AllocationResult)
    assert r.f.shape == (8,) and r.tau.shape == (6,)
    assert_allclose(r.f, 0.0)
    assert r.saturated is False


@pytest.mark.parametrize("seed", range(3))
def test_equals_pinv_when_pinv_within_bounds(alloc, thrusters, seed):
    T, lo, hi = thrusters.T, thrusters.f_min, thrusters.f_max
    P = np.linalg.pinv(T)
    rng = np.random.default_rng(seed)
    n = 0
    for tau in random_wrenches(rng, 300, 15.0):
        f_pinv = P @ tau
        if not in_bounds(f_pinv, lo, hi):
            continue
        n += 1
        r = alloc.allocate(tau)
        assert_allclose(r.f, f_pinv, atol=1e-12)
        assert_allclose(r.tau, tau, atol=1e-12)
        assert not r.saturated and r.iterations == 0
    assert n > 50


@pytest.mark.parametrize("seed", range(3))
def test_attainable_beyond_pinv_is_exact_and_least_norm(alloc, thrusters, seed):
    # tau = T f_true for f_true in the box is attainable; keep those where pinv(T) tau is not.
    T, lo, hi = thrusters.T, thrusters.f_min, thrusters.f_max
    P = np.linalg.pinv(T)
    rng = np.random.default_rng(100 + seed)
    n = 0
    while n < 15:
        f_true = rng.uniform(lo, hi)
        tau = T @ f_true
        if in_bounds(P @ tau, lo, hi):
            continue
        n += 1
        r = alloc.allocate(tau)
        assert not r.saturated
        assert in_bounds(r.f, lo, hi)
        assert_allclose(T @ r.f, tau, atol=1e-9)
        f_qp = min_norm_oracle(T, tau, lo, hi, x0=f_true)
        assert_allclose(np.linalg.norm(r.f), np.linalg.norm(f_qp), rtol=1e-7)
        assert_allclose(r.f, f_qp, atol=1e-5)        # the least-norm f is unique
        assert np.linalg.norm(r.f) <= np.linalg.norm(f_true) + 1e-9


# ----------------------------------------------------------------------------- saturated

@pytest.mark.parametrize("scale", [150.0, 400.0, 2000.0])
def test_unattainable_matches_bounded_least_squares(alloc, thrusters, scale):
    T, lo, hi = thrusters.T, thrusters.f_min, thrusters.f_max
    rng = np.random.default_rng(int(scale))
    for tau in random_wrenches(rng, 15, scale):
        r = alloc.allocate(tau)
        x = lsq_oracle(T, tau, lo, hi)
        res_ours = np.linalg.norm(T @ r.f - tau)
        res_lsq = np.linalg.norm(T @ x - tau)
        assert r.saturated
        assert in_bounds(r.f, lo, hi)
        assert_allclose(res_ours, res_lsq, rtol=1e-7)
        assert res_ours <= res_lsq * (1.0 + 1e-9)
        assert_allclose(r.tau, T @ x, atol=1e-7 * scale)       # the achieved wrench is unique
        assert_allclose(r.tau, T @ r.f, atol=1e-12)
        # least norm among all minimisers: lsq_linear's x is one of them, and the QP oracle
        # gives the least-norm one over {T f = tau*, bounds}
        assert np.linalg.norm(r.f) <= np.linalg.norm(x) + 1e-9
        f_qp = min_norm_oracle(T, r.tau, lo, hi, x0=x, e=tau - r.tau)
        assert np.linalg.norm(r.f) <= np.linalg.norm(f_qp) + 1e-7
        assert_allclose(r.f, f_qp, atol=1e-5)


def test_bounds_never_exceeded_and_optimal_over_2000_wrenches(alloc, thrusters):
    T, lo, hi = thrusters.T, thrusters.f_min, thrusters.f_max
    P = np.linalg.pinv(T)
    rng = np.random.default_rng(2024)
    taus = np.vstack([random_wrenches(rng, 500, s) for s in (10.0, 60.0, 200.0, 5000.0)])
    iterations = []
    for tau in taus:
        r = alloc.allocate(tau)
        assert np.all(r.f >= lo) and np.all(r.f <= hi)      # exactly, no tolerance
        assert_allclose(r.tau, T @ r.f, atol=1e-12)
        x = lsq_oracle(T, tau, lo, hi)
        res_ours = np.linalg.norm(T @ r.f - tau)
        res_lsq = np.linalg.norm(T @ x - tau)
        assert res_ours <= res_lsq + 1e-9 * (1.0 + np.linalg.norm(tau))
        assert np.linalg.norm(r.f) <= np.linalg.norm(x) + 1e-8
        # never worse than clipping the pseudo-inverse solution
        assert res_ours <= np.linalg.norm(T @ np.clip(P @ tau, lo, hi) - tau) + 1e-9
        assert r.saturated == (res_lsq > 1e-6 * (1.0 + np.linalg.norm(tau)))
        iterations.append(r.iterations)
    assert max(iterations) < MAX_ITERATIONS
    assert np.mean(np.array(iterations) > 0) > 0.5          # most of them needed the active set


def test_boundary_and_vertex_wrenches(alloc, thrusters):
    # Degenerate cases: T f for every vertex f of the box (on or inside the boundary of the
    # attainable set), the largest pure wrenches, and those nudged just inside/outside.
    T, lo, hi = thrusters.T, thrusters.f_min, thrusters.f_max
    vertices = np.array([np.where(np.array(s) == 1, hi, lo)
                         for s in itertools.product([0, 1], repeat=8)])
    tau_pos, tau_neg = alloc.max_wrench()
    rays = np.vstack([np.diag(tau_pos), np.diag(tau_neg)])
    cases = [(T @ v, v) for v in vertices] + [(t, None) for t in rays]
    for tau0, f_feasible in cases:
        for factor in (1.0, 1.0 - 1e-9, 1.0 + 1e-9, 1.5):
            tau = factor * tau0
            r = alloc.allocate(tau)
            assert np.all(r.f >= lo) and np.all(r.f <= hi)
            x = lsq_oracle(T, tau, lo, hi)
            assert np.linalg.norm(T @ r.f - tau) <= np.linalg.norm(T @ x - tau) + 1e-9
            assert np.linalg.norm(r.f) <= np.linalg.norm(x) + 1e-8
            if factor == 1.0:
                assert not r.saturated
                assert_allclose(r.tau, tau, atol=1e-9)
                if f_feasible is not None:
                    assert np.linalg.norm(r.f) <= np.linalg.norm(f_feasible) + 1e-9


def test_saturation_keeps_direction_where_clipping_turns_it(alloc, thrusters):
    # Diagonal surge + sway beyond reach: pinv(T) tau asks -42.9 N of thruster 3 and +42.9 N of
    # thruster 7; clipping them to -29.4 and +34.8 unbalances them and adds a yaw moment
    # nobody asked for. The exact bounded least squares stays on the diagonal.
    T, lo, hi = thrusters.T, thrusters.f_min, thrusters.f_max
    tau = np.array([60.0, 60.0, 0.0, 0.0, 0.0, 0.0])
    tau_clip = T @ np.clip(np.linalg.pinv(T) @ tau, lo, hi)
    assert abs(tau_clip[5]) > 1.0                            # spurious yaw [N m]
    r = alloc.allocate(tau)
    assert r.saturated
    cos = r.tau @ tau / (np.linalg.norm(r.tau) * np.linalg.norm(tau))
    cos_clip = tau_clip @ tau / (np.linalg.norm(tau_clip) * np.linalg.norm(tau))
    assert_allclose(cos, 1.0, atol=1e-12)
    assert cos_clip < 1.0 - 1e-4
    # 0.7 (f0 - f3 - f4 + f7) with f3 = f4... : the diagonal maximum is 0.7 * (34.8 + 29.4)
    assert_allclose(r.tau, [44.94, 44.94, 0.0, 0.0, 0.0, 0.0], atol=1e-9)
    x = lsq_oracle(T, tau, lo, hi)
    assert_allclose(np.linalg.norm(T @ r.f - tau), np.linalg.norm(T @ x - tau), rtol=1e-9)
    assert np.linalg.norm(T @ r.f - tau) < np.linalg.norm(tau_clip - tau) - 0.05


# ----------------------------------------------------------------------------- disabled

DISABLED_SETS = [(j,) for j in range(8)] + list(itertools.combinations(range(8), 2))


@pytest.mark.parametrize("disabled", DISABLED_SETS)
def test_disabled_thrusters_resolve_on_the_others(alloc, thrusters, disabled):
    T, lo, hi = thrusters.T, thrusters.f_min, thrusters.f_max
    a = alloc.with_disabled(disabled)
    assert a.disabled == tuple(sorted(disabled))
    active = np.ones(8, dtype=bool)
    active[list(disabled)] = False
    T_a = T[:, active]
    rng = np.random.default_rng(sum(10 ** j for j in disabled))
    taus = np.vstack([random_wrenches(rng, 4, 20.0), random_wrenches(rng, 4, 300.0),
                      rng.uniform(lo[active], hi[active], (4, active.sum())) @ T_a.T])
    for tau in taus:
        r = a.allocate(tau)
        assert np.all(r.f[~active] == 0.0)                  # exactly zero
        assert np.all(r.f >= lo) and np.all(r.f <= hi)
        x = lsq_oracle(T_a, tau, lo[active], hi[active])
        res_lsq = np.linalg.norm(T_a @ x - tau)
        assert_allclose(np.linalg.norm(T @ r.f - tau), res_lsq, rtol=1e-7, atol=1e-9)
        assert_allclose(r.tau, T_a @ x, atol=1e-7 * (1.0 + np.linalg.norm(tau)))
        assert np.linalg.norm(r.f) <= np.linalg.norm(x) + 1e-8
        assert r.saturated == (res_lsq > 1e-6 * (1.0 + np.linalg.norm(tau)))


@pytest.mark.parametrize("disabled", [(j,) for j in range(8)] + [(0, 4), (1, 6)])
def test_disabled_least_norm_matches_qp(thrusters, disabled):
    T, lo, hi = thrusters.T, thrusters.f_min, thrusters.f_max
    a = ThrustAllocator.from_params(thrusters, disabled)
    active = np.ones(8, dtype=bool)
    active[list(disabled)] = False
    rng = np.random.default_rng(7 + sum(disabled))
    for _ in range(3):
        f_true = np.where(active, rng.uniform(lo, hi), 0.0)
        tau = T @ f_true                                     # attainable without them
        r = a.allocate(tau)
        assert not r.saturated
        f_qp = np.zeros(8)
        f_qp[active] = min_norm_oracle(T[:, active], tau, lo[active], hi[active], f_true[active])
        assert_allclose(np.linalg.norm(r.f), np.linalg.norm(f_qp), rtol=1e-7)
        assert_allclose(r.f, f_qp, atol=1e-5)


def test_with_disabled_equals_constructor_and_leaves_original(alloc, thrusters):
    T, lo, hi = thrusters.T, thrusters.f_min, thrusters.f_max
    rng = np.random.default_rng(3)
    b = alloc.with_disabled([5, 2])
    c = ThrustAllocator(T, lo, hi, disabled=(2, 5))
    assert alloc.disabled == () and b.disabled == (2, 5)
    for tau in random_wrenches(rng, 20, 100.0):
        assert_allclose(b.allocate(tau).f, c.allocate(tau).f, atol=1e-12)
        assert_allclose(alloc.allocate(tau).f, ThrustAllocator(T, lo, hi).allocate(tau).f,
                        atol=1e-12)
    for k in range(2):
        assert_allclose(b.max_wrench()[k], c.max_wrench()[k], atol=1e-12)


def test_all_disabled(alloc):
    a = alloc.with_disabled(range(8))
    assert_allclose(a.allocate(np.zeros(6)).f, 0.0)
    assert not a.allocate(np.zeros(6)).saturated
    r = a.allocate(np.array([1.0, 0, 0, 0, 0, 0]))
    assert r.saturated and np.all(r.f == 0.0)
    assert_allclose(a.max_wrench()[0], 0.0)
    assert_allclose(a.max_wrench()[1], 0.0)


# ----------------------------------------------------------------------------- max_wrench

@pytest.mark.parametrize("disabled", [(), (0,), (1,), (3,), (0, 3), (1, 5), (0, 7), (2, 6),
                                      (0, 1, 2), (1, 2, 5, 6)])
def test_max_wrench_matches_linprog(thrusters, disabled):
    T, lo, hi = thrusters.T, thrusters.f_min, thrusters.f_max
    a = ThrustAllocator.from_params(thrusters, disabled)
    lo_a = np.where(np.isin(np.arange(8), disabled), 0.0, lo)
    hi_a = np.where(np.isin(np.arange(8), disabled), 0.0, hi)
    tau_pos, tau_neg = a.max_wrench()
    for k in range(6):
        assert_allclose(tau_pos[k], linprog_extreme(T, lo_a, hi_a, k, +1.0), atol=1e-7)
        assert_allclose(tau_neg[k], linprog_extreme(T, lo_a, hi_a, k, -1.0), atol=1e-7)
    assert np.all(tau_pos >= 0.0) and np.all(tau_neg <= 0.0)


# Closed forms for the Manta's T (sec. 3.3). Surge: thrusters 0 and 7 push +0.7 X each, 3 and
# 4 pull -0.7 X each, and pure surge needs f0 = f7 and f3 = f4, so X_max = 1.4 (34.8 + 29.4)
# = 89.88 N. (The thesis's eq. 3.5a states 90.8 N: an arithmetic slip.) Sway likewise. Heave:
# four vertical thrusters at +34.8 (pure heave needs them equal), 139.2 N / -117.6 N. Yaw:
# 0.3 per horizontal thruster, 0.6 (34.8 + 29.4) = 38.52 N m. Roll/pitch: the vertical pair
# pushes and the opposite pair pulls equally (zero heave), 0.4 * 29.4 = 11.76 N m.
@pytest.mark.parametrize("k, pos, neg", [
    (0, 1.4 * (F_MAX - F_MIN), -1.4 * (F_MAX - F_MIN)),
    (1, 1.4 * (F_MAX - F_MIN), -1.4 * (F_MAX - F_MIN)),
    (2, 4 * F_MAX, 4 * F_MIN),
    (3, 0.4 * -F_MIN, -0.4 * -F_MIN),
    (4, 0.4 * -F_MIN, -0.4 * -F_MIN),
    (5, 0.6 * (F_MAX - F_MIN), -0.6 * (F_MAX - F_MIN)),
])
def test_max_wrench_closed_form(alloc, k, pos, neg):
    tau_pos, tau_neg = alloc.max_wrench()
    assert_allclose([tau_pos[k], tau_neg[k]], [pos, neg], rtol=1e-12)


def test_surge_maximum_is_89_88(alloc):
    tau_pos, tau_neg = alloc.max_wrench()
    assert_allclose(tau_pos[0], 89.88, rtol=1e-12)          # not the thesis's 90.8 N (3.5a)
    assert_allclose(tau_neg[0], -89.88, rtol=1e-12)


@pytest.mark.parametrize("k", range(6))
def test_max_wrench_is_tight(alloc, k):
    tau_pos, tau_neg = alloc.max_wrench()
    e = np.eye(6)[k]
    for t in (tau_pos[k], tau_neg[k]):
        assert not alloc.allocate(t * e).saturated
        assert alloc.allocate((t + np.sign(t) * 1e-3) * e).saturated


# ----------------------------------------------------------------------------- other matrices

@pytest.mark.parametrize("seed", range(6))
def test_generic_matrices_match_lsq_linear(seed):
    # Random T with m = 4..9 columns, some with parallel columns or rank 3, asymmetric bounds.
    rng = np.random.default_rng(seed)
    m = 4 + seed
    T = rng.normal(size=(6, m))
    if seed % 2:
        T[:, 1] = -2.0 * T[:, 0]
    if seed % 3 == 0:
        T = rng.normal(size=(6, 3)) @ rng.normal(size=(3, m))
    lo, hi = -rng.uniform(0.0, 3.0, m), rng.uniform(0.5, 3.0, m)
    a = ThrustAllocator(T, lo, hi)
    for tau in np.vstack([random_wrenches(rng, 20, 2.0), random_wrenches(rng, 20, 30.0),
                          rng.uniform(lo, hi, (20, m)) @ T.T]):
        r = a.allocate(tau)
        assert np.all(r.f >= lo) and np.all(r.f <= hi)
        x = lsq_oracle(T, tau, lo, hi)
        assert_allclose(np.linalg.norm(T @ r.f - tau), np.linalg.norm(T @ x - tau),
                        rtol=1e-7, atol=1e-9)
        assert np.linalg.norm(r.f) <= np.linalg.norm(x) + 1e-8


# ----------------------------------------------------------------------------- errors, purity

@pytest.mark.parametrize("tau, match", [
    ([np.nan, 0, 0, 0, 0, 0], "NaN or infinity"),
    ([0, 0, np.inf, 0, 0, 0], "NaN or infinity"),
    ([0, 0, 0, 0, 0, -np.inf], "NaN or infinity"),
    ([1.0, 2.0, 3.0], r"shape \(6,\)"),
    (np.zeros((6, 1)), r"shape \(6,\)"),
    (np.zeros((2, 6)), r"shape \(6,\)"),
    (5.0, r"shape \(6,\)"),
    (["a", 0, 0, 0, 0, 0], "not a numeric array"),
])
def test_bad_tau_raises(alloc, tau, match):
    with pytest.raises(AllocationError, match=match):
        alloc.allocate(tau)


@pytest.mark.parametrize("scale", [1e6, 1e50, 1e99])
def test_huge_tau_saturates_towards_its_direction(alloc, thrusters, scale):
    # Far away, the closest attainable wrench approaches the support point of the attainable
    # set in tau's direction: for pure surge the surge maximum.
    r = alloc.allocate(np.array([scale, 0.0, 0.0, 0.0, 0.0, 0.0]))
    assert r.saturated and np.all(np.isfinite(r.f))
    assert_allclose(r.tau, [89.88, 0.0, 0.0, 0.0, 0.0, 0.0], atol=1e-9)
    d = np.array([1.0, -0.5, 0.3, 0.01, 0.02, -0.2])
    r = alloc.allocate(scale * d)
    x = lsq_oracle(thrusters.T, 1e6 * d, thrusters.f_min, thrusters.f_max)
    assert_allclose(r.tau, thrusters.T @ x, atol=1e-3)     # converged within 1e-6 relative


@pytest.mark.parametrize("scale", [1e101, 1e200, 1.7e308])
def test_any_finite_tau_saturates_without_overflow(alloc, scale):
    # Far beyond the old 1e100 cap (and where ||tau||^2 overflows) the answer is still the
    # surge maximum, as for 1e50: the wish is scaled down before solving.
    r = alloc.allocate(np.array([scale, 0.0, 0.0, 0.0, 0.0, 0.0]))
    assert r.saturated and np.all(np.isfinite(r.f))
    assert_allclose(r.tau, [89.88, 0.0, 0.0, 0.0, 0.0, 0.0], atol=1e-9)
    r = alloc.allocate(np.array([scale, scale, 0, 0, 0, 0]))
    assert np.all(np.isfinite(r.tau)) and r.tau[0] > 0 and r.tau[1] > 0
    with pytest.raises(AllocationError, match="NaN or infinity"):
        alloc.allocate(np.array([1e308, 1e308, 0, 0, 0, np.nan]))


def test_far_scaling_is_exact_on_a_ray(alloc):
    # Beyond the scaling distance the minimiser no longer changes along a ray: the result at the
    # scaling distance equals the one much farther out, and one a little inside it.
    d = np.array([0.3, -1.0, 0.2, 0.05, -0.01, 0.4])
    far = alloc.allocate(1e9 * d)
    near = alloc.allocate(1e5 * d)            # below the scaling distance (~1e8): solved as is
    assert_allclose(far.f, near.f, atol=1e-6)


def test_error_is_a_value_error():
    assert issubclass(AllocationError, ValueError)


def _T():
    return np.ones((6, 8))


@pytest.mark.parametrize("kwargs, match", [
    ({"T": np.ones((5, 8))}, r"shape \(6, m\)"),
    ({"T": np.ones(8)}, r"shape \(6, m\)"),
    ({"T": np.ones((6, 0))}, r"shape \(6, m\)"),
    ({"T": np.ones((6, 11))}, "at most 10 thrusters"),
    ({"T": [["x"] * 8] * 6}, "T: not a numeric array"),
    ({"T": np.full((6, 8), np.nan)}, "T: contains NaN"),
    ({"f_min": np.full(8, 40.0)}, "f_min must be < f_max"),
    ({"f_min": 1.0}, "must contain zero thrust"),
    ({"f_max": -1.0, "f_min": -2.0}, "must contain zero thrust"),
    ({"f_min": np.zeros(7)}, r"f_min: expected a number or shape \(8,\)"),
    ({"f_max": [np.inf] * 8}, "f_max: contains NaN or infinity"),
    ({"disabled": [8]}, "thruster 8 is out of range 0..7"),
    ({"disabled": [-1]}, "out of range"),
    ({"disabled": [1.5]}, "not an integer"),
    ({"disabled": [True]}, "not a thruster index"),
    ({"disabled": 3}, "iterable"),
])
def test_bad_constructor_args_raise(kwargs, match):
    args = {"T": _T(), "f_min": F_MIN, "f_max": F_MAX, "disabled": ()}
    args.update(kwargs)
    with pytest.raises(AllocationError, match=match):
        ThrustAllocator(**args)


def test_from_params_rejects_other_types():
    with pytest.raises(AllocationError, match="ThrusterParams"):
        ThrustAllocator.from_params({"T": _T()})


def test_inputs_not_mutated_and_not_aliased(thrusters):
    T = np.array(thrusters.T)
    lo = np.array(thrusters.f_min)
    hi = np.array(thrusters.f_max)
    copies = [T.copy(), lo.copy(), hi.copy()]
    a = ThrustAllocator(T, lo, hi, disabled=[1])
    tau = np.array([300.0, -50.0, 80.0, 5.0, -3.0, 20.0])
    tau_copy = tau.copy()
    r = a.allocate(tau)
    assert_allclose(tau, tau_copy, rtol=0, atol=0)
    for x, c in zip((T, lo, hi), copies):
        assert_allclose(x, c, rtol=0, atol=0)
    T[0, 0] = 100.0                                        # the allocator holds its own copy
    assert_allclose(a.allocate(tau).f, r.f, rtol=0, atol=0)
    with pytest.raises(ValueError):
        r.f[0] = 1.0                                       # results are read-only
    with pytest.raises(ValueError):
        a.T[0, 0] = 1.0


@pytest.mark.parametrize("disabled", [(), (2,)])
def test_unbounded_allocation_is_the_pseudo_inverse(alloc, thrusters, disabled):
    # --no-saturation: f = T^+ tau without bounds (oracle: numpy's pinv of the active columns)
    a = alloc.with_disabled(disabled)
    active = [j for j in range(8) if j not in disabled]
    P = np.zeros((8, 6))
    P[active] = np.linalg.pinv(thrusters.T[:, active])
    rng = np.random.default_rng(3)
    for tau in random_wrenches(rng, 20, 500.0):
        r = a.allocate_unbounded(tau)
        assert_allclose(r.f, P @ tau, atol=1e-9)
        assert np.abs(r.f).max() > thrusters.f_max[0]        # far beyond the bounds
        assert r.saturated is (len(disabled) > 0 and not np.allclose(r.tau, tau))
    with pytest.raises(AllocationError, match="tau"):
        a.allocate_unbounded([np.nan] * 6)


def test_unbounded_allocation_with_the_stacks_weights_is_exact(thrusters):
    # The stack's settings (range DOF weights, priorities) must not change the ideal actuator:
    # every tau is met exactly, by the least-norm forces (closed form T' (T T')^-1 tau), and with
    # thruster weights C by the C-weighted least norm C^-1 T' (T C^-1 T')^-1 tau.
    T = thrusters.T
    rng = np.random.default_rng(4)
    c = rng.uniform(0.5, 3.0, 8)
    for kw, Ci in (({}, np.ones(8)), ({"thruster_weights": c}, 1.0 / c)):
        a = ThrustAllocator.from_params(thrusters, dof_weights="range", priority=DEFAULT_PRIORITY,
                                        **kw)
        for tau in random_wrenches(rng, 10, 500.0):
            r = a.allocate_unbounded(tau)
            f = Ci * (T.T @ np.linalg.solve((T * Ci) @ T.T, tau))
            assert_allclose(r.f, f, atol=1e-9)
            assert_allclose(r.tau, tau, atol=1e-9)
            assert not r.saturated


# ============================================================================= weights, priorities,
# health. Oracles: lsq_linear on the scaled problem; the lexicographic problem as the limit of
# weighted ones (penalty rho on the levels before, solved by lsq_linear's BVLS, which converges
# to it as 1/rho); linprog for the thrusters every minimiser holds; SLSQP for the least norm.

HALF_RANGE = np.array([89.88, 89.88, 128.4, 11.76, 11.76, 38.52])   # (tau_pos - tau_neg) / 2
W_RANGE = 1.0 / HALF_RANGE
HEALTH_SETS = [np.ones(8), np.array([1, 1, 1, 0, 1, 1, 1, 1.0]),     # thruster 3 failed
               np.array([1, 0.5, 1, 1, 1, 1, 0.3, 1.0]),              # two derated
               np.array([0, 1, 1, 1, 0.6, 1, 0, 1.0])]                # failed and derated


def bvls(A, b, lo, hi):
    """lsq_linear's BVLS over the box; thrusters with lo == hi (failed: 0) are held there."""
    x = np.where(lo == hi, lo, 0.0)
    on = lo < hi
    res = lsq_linear(A[:, on], b - A[:, ~on] @ x[~on], bounds=(lo[on], hi[on]), method="bvls",
                     tol=1e-15, lsq_solver="exact", max_iter=1000)
    assert res.status > 0, res.message       # (its default iteration cap can stop it early)
    x[on] = res.x
    return x


def lexicographic_oracle(T, tau, lo, hi, w, levels):
    """The achieved wrench of the lexicographic problem: level by level, lsq_linear on the
    level's weighted rows with the rows of the levels before added with weight sqrt(rho) and
    their achieved values as targets (a penalty that converges to the equality as 1/rho), at
    two rho and extrapolated to rho = infinity (Richardson)."""
    y1, y2 = (_penalty_chain(T, tau, lo, hi, w, levels, rho) for rho in (1e11, 1e12))
    return (10.0 * y2 - y1) / 9.0


def _penalty_chain(T, tau, lo, hi, w, levels, rho):
    prev, y = [], np.zeros(6)
    for rows in levels:
        rows = list(rows)
        A, b = w[rows, None] * T[rows], w[rows] * tau[rows]
        if prev:
            A = np.vstack([np.sqrt(rho) * w[prev, None] * T[prev], A])
            b = np.concatenate([np.sqrt(rho) * w[prev] * y[prev], b])
        x = bvls(A, b, lo, hi)
        y[rows] = (T @ x)[rows]
        prev += rows
    return y


def held_by_linprog(T, tau_star, lo, hi):
    """Thrusters that every f with T f = tau_star in the box has at the same value (an LP per
    thruster and direction): a mask and the values."""
    m = T.shape[1]
    held, val = np.zeros(m, dtype=bool), np.zeros(m)
    for j in range(m):
        ext = []
        for sgn in (1.0, -1.0):
            c = np.zeros(m)
            c[j] = sgn
            res = linprog(c, A_eq=T, b_eq=tau_star, bounds=list(zip(lo, hi)), method="highs")
            assert res.status == 0, res.message
            ext.append(res.x[j])
        if abs(ext[0] - ext[1]) < 1e-7:
            held[j], val[j] = True, 0.5 * (ext[0] + ext[1])
    return held, val


def weighted_min_norm_oracle(T, tau_star, lo, hi, c, x0):
    """min sum c_j f_j^2 s.t. T f = tau_star and the box, by SLSQP after holding what linprog
    finds held (which leaves a non-degenerate problem)."""
    held, val = held_by_linprog(T, tau_star, lo, hi)
    f = val.copy()
    free = ~held
    if free.any():
        b = tau_star - T[:, held] @ val[held]
        Q = orth(T[:, free])
        A, rhs = Q.T @ T[:, free], Q.T @ b
        cf = c[free]
        res = minimize(lambda x: 0.5 * x @ (cf * x), np.clip(x0[free], lo[free], hi[free]),
                       jac=lambda x: cf * x, method="SLSQP",
                       constraints=[{"type": "eq", "fun": lambda x: A @ x - rhs,
                                     "jac": lambda x: A}],
                       bounds=list(zip(lo[free], hi[free])), options={"ftol": 1e-13,
                                                                       "maxiter": 500})
        # status 8 ("positive directional derivative in the line search"): no further progress
        # from where it stands, which the feasibility check and the comparison judge
        assert res.success or res.status == 8, res.message
        assert np.abs(A @ res.x - rhs).max() < 1e-8
        f[free] = res.x
    return f


def scaled_wrenches(rng, n, lo_scale=0.3, hi_scale=2.5):
    """Random directions, each DOF scaled by its half range, magnitudes 0.3..2.5 ranges (about
    half of them out of reach)."""
    d = rng.normal(size=(n, 6))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d * rng.uniform(lo_scale, hi_scale, (n, 1)) * HALF_RANGE


def test_range_weights_are_one_over_the_half_ranges(thrusters):
    a = ThrustAllocator.from_params(thrusters, dof_weights="range")
    assert_allclose(a.dof_weights, W_RANGE, rtol=1e-12)
    b = ThrustAllocator.from_params(thrusters, dof_weights=[0.0, 0.0, 2.0, 0.0, 0.0, 0.0])
    assert_allclose(b.dof_weights, np.where(np.arange(6) == 2, 2.0, W_RANGE), rtol=1e-12)
    # the weights belong to the healthy vehicle: a failure does not change them
    assert_allclose(a.with_health([0, 1, 1, 1, 1, 1, 1, 1]).dof_weights, W_RANGE, rtol=1e-12)


@pytest.mark.parametrize("h", range(len(HEALTH_SETS)))
def test_weighted_equals_lsq_linear_on_the_scaled_problem(thrusters, h):
    T, lo, hi = thrusters.T, thrusters.f_min, thrusters.f_max
    health = HEALTH_SETS[h]
    c = np.array([1.0, 2.0, 1.0, 0.5, 1.0, 1.0, 3.0, 1.0])
    a = ThrustAllocator.from_params(thrusters, dof_weights="range",
                                    thruster_weights=c).with_health(health)
    lo_h, hi_h = lo * health, hi * health
    rng = np.random.default_rng(40 + h)
    for k, tau in enumerate(scaled_wrenches(rng, 25)):
        r = a.allocate(tau)
        assert np.all(r.f >= lo_h) and np.all(r.f <= hi_h)
        assert np.all(r.f[health == 0] == 0.0)
        x = bvls(W_RANGE[:, None] * T, W_RANGE * tau, lo_h, hi_h)
        res_ours = np.linalg.norm(W_RANGE * (T @ r.f - tau))
        res_lsq = np.linalg.norm(W_RANGE * (T @ x - tau))
        assert res_ours <= res_lsq + 1e-10, (res_ours, res_lsq)
        assert_allclose(res_ours, res_lsq, rtol=1e-8, atol=1e-12)
        assert_allclose(W_RANGE * r.tau, W_RANGE * (T @ x), atol=1e-7)   # unique achieved
        assert r.saturated == (res_lsq > 1e-7)
        if k % 3 == 0:                     # the thruster-weighted least norm among minimisers
            f_qp = weighted_min_norm_oracle(T, r.tau, lo_h, hi_h, c, x)
            assert r.f @ (c * r.f) <= f_qp @ (c * f_qp) + 1e-7
            assert_allclose(r.f, f_qp, atol=1e-5)


@pytest.mark.parametrize("h", range(len(HEALTH_SETS)))
def test_priorities_equal_the_lexicographic_oracle(thrusters, h):
    T, lo, hi = thrusters.T, thrusters.f_min, thrusters.f_max
    health = HEALTH_SETS[h]
    a = ThrustAllocator.from_params(thrusters, dof_weights="range",
                                    priority=DEFAULT_PRIORITY).with_health(health)
    lo_h, hi_h = lo * health, hi * health
    rng = np.random.default_rng(60 + h)
    n_sat = 0
    for k, tau in enumerate(scaled_wrenches(rng, 30)):
        r = a.allocate(tau)
        n_sat += r.saturated
        assert np.all(r.f >= lo_h) and np.all(r.f <= hi_h)
        assert np.all(r.f[health == 0] == 0.0)
        y = lexicographic_oracle(T, tau, lo_h, hi_h, W_RANGE, DEFAULT_PRIORITY)
        assert_allclose(W_RANGE * r.tau, W_RANGE * y, atol=1e-8)
        # never worse, level by level, than the oracle (which converges to it from outside)
        for rows in DEFAULT_PRIORITY:
            rows = list(rows)
            e_ours = np.linalg.norm(W_RANGE[rows] * (r.tau - tau)[rows])
            e_orac = np.linalg.norm(W_RANGE[rows] * (y - tau)[rows])
            assert e_ours <= e_orac + 1e-8
            if e_ours < e_orac - 1e-8:
                break                      # better on a higher level: the rest is free
        if k % 3 == 0:
            f_qp = weighted_min_norm_oracle(T, r.tau, lo_h, hi_h, np.ones(8), r.f)
            assert np.linalg.norm(r.f) <= np.linalg.norm(f_qp) + 1e-7
            assert_allclose(r.f, f_qp, atol=1e-5)
    assert n_sat >= 8


@pytest.mark.parametrize("seed", range(4))
def test_priorities_on_generic_matrices(seed):
    # Random T where every DOF couples with every other, random levels and weights: the first
    # level achieves exactly what it would alone, each later level the best given the ones
    # before (the lexicographic oracle), and the forces are least-norm.
    rng = np.random.default_rng(200 + seed)
    m = 7 + seed % 3
    T = rng.normal(size=(6, m))
    lo, hi = -rng.uniform(0.5, 3.0, m), rng.uniform(0.5, 3.0, m)
    perm = rng.permutation(6)
    cuts = sorted(rng.choice(np.arange(1, 6), size=2, replace=False))
    levels = [tuple(int(k) for k in p) for p in np.split(perm, cuts)]
    w = rng.uniform(0.2, 3.0, 6)
    a = ThrustAllocator(T, lo, hi, dof_weights=w, priority=levels)
    for tau in np.vstack([random_wrenches(rng, 12, 8.0), rng.uniform(lo, hi, (4, m)) @ T.T]):
        r = a.allocate(tau)
        assert np.all(r.f >= lo) and np.all(r.f <= hi)
        y = lexicographic_oracle(T, tau, lo, hi, w, levels)
        assert_allclose(w * r.tau, w * y, atol=2e-7)
        first = list(levels[0])
        x1 = bvls(w[first, None] * T[first], w[first] * tau[first], lo, hi)
        assert_allclose(np.linalg.norm(w[first] * (r.tau - tau)[first]),
                        np.linalg.norm(w[first] * (T @ x1 - tau)[first]), atol=1e-9)


def test_surge_and_yaw_wish_keeps_the_yaw(thrusters):
    # The example: accelerating into a turn asks 200 N surge and 30 N m yaw. The plain
    # 2-norm (and the range-weighted one: the surge wish is further out) gives 89.88 N surge
    # and no yaw; with yaw above surge the yaw is kept and surge gets what is left:
    # X + 7/3 N = 1.4 (f7 - f4) <= 89.88, so X = 89.88 - 70 = 19.88 N.
    tau = np.array([200.0, 0.0, 0.0, 0.0, 0.0, 30.0])
    for kw in ({}, {"dof_weights": "range"}):
        r = ThrustAllocator.from_params(thrusters, **kw).allocate(tau)
        assert_allclose(r.tau, [89.88, 0, 0, 0, 0, 0], atol=1e-9)
    a = ThrustAllocator.from_params(thrusters, dof_weights="range", priority=DEFAULT_PRIORITY)
    r = a.allocate(tau)
    assert r.saturated
    assert_allclose(r.tau, [89.88 - 70.0, 0, 0, 0, 0, 30.0], atol=1e-9)
    # the same far out: each level is scaled on its own, the yaw wish is not lost (to the
    # round-off of solving at the far distance, ~1e8 N: eps 1e8 = 1e-8 N)
    r = a.allocate(np.array([1e50, 0.0, 0.0, 0.0, 0.0, 30.0]))
    assert_allclose(r.tau, [89.88 - 70.0, 0, 0, 0, 0, 30.0], atol=1e-6)
    r = a.allocate(np.array([-1e300, 0.0, 0.0, 0.0, 0.0, -30.0]))
    assert_allclose(r.tau, [-89.88 + 70.0, 0, 0, 0, 0, -30.0], atol=1e-6)


def test_heave_and_attitude_before_yaw_before_speed(thrusters):
    # With thruster 1 failed the vertical thrusters 2, 5, 6 must hold heave, roll and pitch;
    # a large heave wish with some roll and pitch is met in roll and pitch first (same level,
    # range-weighted), and surge/yaw never take from them (other thrusters). The horizontal
    # set is saturated by surge and sway: yaw is kept, then surge and sway as far as they go.
    a = ThrustAllocator.from_params(thrusters, dof_weights="range", priority=DEFAULT_PRIORITY)
    tau = np.array([150.0, 150.0, 30.0, 2.0, -1.5, -20.0])
    r = a.allocate(tau)
    assert_allclose(r.tau[[2, 3, 4, 5]], tau[[2, 3, 4, 5]], atol=1e-9)   # all but speed
    b = a.with_health([1, 0, 1, 1, 1, 1, 1, 1])
    tau = np.array([0.0, 0.0, 200.0, 5.0, 3.0, 0.0])
    r = b.allocate(tau)
    level1 = [2, 3, 4]
    x = bvls(W_RANGE[level1, None] * thrusters.T[level1], W_RANGE[level1] * tau[level1],
             thrusters.f_min * b.health, thrusters.f_max * b.health)
    assert_allclose(r.tau[level1], (thrusters.T @ x)[level1], atol=1e-8)
    assert r.saturated


def test_attainable_wishes_ignore_weights_and_priorities(alloc, thrusters):
    # Within reach every setting gives the plain least-norm answer (weights only matter for
    # what cannot be achieved).
    rng = np.random.default_rng(5)
    a = ThrustAllocator.from_params(thrusters, dof_weights="range", priority=DEFAULT_PRIORITY)
    for _ in range(20):
        tau = rng.uniform(thrusters.f_min, thrusters.f_max) @ thrusters.T.T
        assert_allclose(a.allocate(tau).f, alloc.allocate(tau).f, atol=1e-9)
        assert not a.allocate(tau).saturated


def test_with_health_scales_the_bounds_and_matches_linprog(thrusters):
    T, lo, hi = thrusters.T, thrusters.f_min, thrusters.f_max
    health = np.array([1, 0.5, 1, 0.25, 1, 1, 0, 1.0])
    a = ThrustAllocator.from_params(thrusters).with_health(health)
    assert a.disabled == (6,)
    assert_allclose(a.health, health)
    tau_pos, tau_neg = a.max_wrench()
    for k in range(6):
        assert_allclose(tau_pos[k], linprog_extreme(T, lo * health, hi * health, k, +1.0),
                        atol=1e-7)
        assert_allclose(tau_neg[k], linprog_extreme(T, lo * health, hi * health, k, -1.0),
                        atol=1e-7)
    # the same as an allocator built with the scaled bounds and the failed one disabled
    b = ThrustAllocator(T, np.where(health > 0, lo * health, lo),
                        np.where(health > 0, hi * health, hi), disabled=[6])
    rng = np.random.default_rng(9)
    for tau in random_wrenches(rng, 20, 80.0):
        assert_allclose(a.allocate(tau).f, b.allocate(tau).f, atol=1e-9)
    assert_allclose(a.with_health(np.ones(8)).allocate(np.ones(6)).f,
                    ThrustAllocator.from_params(thrusters).allocate(np.ones(6)).f, atol=1e-12)


@pytest.mark.parametrize("text, levels", [
    ("heave,roll,pitch > yaw > surge,sway", DEFAULT_PRIORITY),
    ("Z K M > N > X Y", DEFAULT_PRIORITY),
    ("yaw > surge sway heave roll pitch", ((5,), (0, 1, 2, 3, 4))),
    ("", None), ("none", None), ("  NONE ", None),
])
def test_parse_priority(text, levels):
    assert parse_priority(text) == levels
    if levels is not None:
        assert parse_priority(format_priority(levels)) == levels


@pytest.mark.parametrize("text, match", [
    ("heave > yaw", "missing surge, sway, roll, pitch"),
    ("heave,roll,pitch > yaw > surge,sway,yaw", "yaw is given twice"),
    ("heave,roll,pitch > yaw > surge,swy", "unknown DOF 'swy'"),
    ("heave,roll,pitch >> yaw > surge,sway", "a level names no DOF"),
])
def test_bad_priority_text(text, match):
    with pytest.raises(AllocationError, match=match):
        parse_priority(text)


@pytest.mark.parametrize("kwargs, match", [
    ({"dof_weights": [1.0] * 5}, r"dof_weights: expected 6 numbers"),
    ({"dof_weights": [1, 1, 1, -1, 1, 1]}, "finite and >= 0"),
    ({"dof_weights": "units"}, "'range'"),
    ({"thruster_weights": [1.0] * 7}, "thruster_weights: expected 8"),
    ({"thruster_weights": [1, 1, 1, 0, 1, 1, 1, 1]}, "finite and > 0"),
    ({"priority": [[0, 1], [2]]}, "missing roll"),
    ({"priority": [[0, 1, 2, 3, 4, 6]]}, "out of range"),
    ({"priority": 3}, "levels of DOF indices"),
])
def test_bad_weights_and_priorities_raise(thrusters, kwargs, match):
    with pytest.raises(AllocationError, match=match):
        ThrustAllocator.from_params(thrusters, **kwargs)


@pytest.mark.parametrize("health, match", [
    ([1.0] * 7, "expected 8 factors"), ([1, 1, 1, 1.5, 1, 1, 1, 1], r"in \[0, 1\]"),
    ([1, 1, np.nan, 1, 1, 1, 1, 1], r"in \[0, 1\]"), ([1, 1, 1, -0.1, 1, 1, 1, 1], r"in \[0, 1\]"),
])
def test_bad_health_raises(alloc, health, match):
    with pytest.raises(AllocationError, match=match):
        alloc.with_health(health)


def test_settings_from_values():
    s = AllocationSettings.from_values([0.0] * 6, [1.0] * 8, "heave,roll,pitch > yaw > surge,sway")
    assert s.priority == DEFAULT_PRIORITY and s.thruster_weights == (1.0,) * 8
    assert AllocationSettings.from_values([1.0] * 6, None, "none").priority is None
    assert check_priority(None) is None
    with pytest.raises(AllocationError, match="dof_weights"):
        AllocationSettings.from_values([0.0] * 5, None, "")
