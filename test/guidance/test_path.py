"""Tests of vortex_guidance.path against independent oracles (thesis sec. 6.1.2)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from vortex_common.angles import wrap_to_pi
from vortex_guidance.path import (PathError, PathFeed, StepwisePath, check_waypoints,
                                  sample_positions, segment_coefficients)


def random_waypoints(seed: int, n: int = 8, turn_max_deg: float = 150.0):
    """A start, n targets with chords of 2..10 m and turns up to turn_max_deg, and a lambda."""
    rng = np.random.default_rng(seed)
    lam = rng.uniform(0.2, 2.0)  # < 35/19 * 2 m: no overshoot reversal on straight chords
    h = rng.uniform(-math.pi, math.pi)
    p = rng.uniform(-50.0, 50.0, size=2)
    pts = [p.copy()]
    for _ in range(n):
        h += rng.uniform(-1.0, 1.0) * math.radians(turn_max_deg)
        p = p + rng.uniform(2.0, 10.0) * np.array([math.cos(h), math.sin(h)])
        pts.append(p.copy())
    return np.array(pts), lam


def build(points, lam, **kw) -> StepwisePath:
    path = StepwisePath(points[0], lam, **kw)
    for q in points[1:]:
        path.add_waypoint(q)
    assert path.n_segments == len(points) - 1
    return path


def unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


SEEDS = list(range(8))


# ---------------------------------------------------------------- boundary conditions, continuity
@pytest.mark.parametrize("seed", SEEDS)
def test_c3_continuity_at_every_junction(seed):
    pts, lam = random_waypoints(seed)
    path = build(pts, lam)
    for i in range(path.n_segments - 1):
        end = path.evaluate(i, 1.0)
        start = path.evaluate(i + 1, 0.0)
        scale = np.abs(pts).max() + lam
        for r in range(4):
            assert_allclose(start[r], end[r], rtol=1e-12, atol=1e-12 * scale,
                            err_msg=f"C{r} jump at junction {i + 1}")


@pytest.mark.parametrize("seed", SEEDS)
def test_boundary_conditions_as_specified(seed):
    pts, lam = random_waypoints(seed)
    path = build(pts, lam)
    scale = np.abs(pts).max() + lam
    for i in range(path.n_segments):
        e0, e1 = path.evaluate(i, 0.0), path.evaluate(i, 1.0)
        T1 = unit(pts[i + 1] - pts[i])
        T0 = unit(pts[i] - pts[i - 1]) if i > 0 else T1  # thesis: first segment uses its chord
        assert_allclose(e0[0], pts[i], atol=1e-12 * scale)
        assert_allclose(e1[0], pts[i + 1], atol=1e-12 * scale)
        assert_allclose(e0[1], lam * T0, atol=1e-12 * scale)
        assert_allclose(e1[1], lam * T1, atol=1e-12 * scale)
        for r in (2, 3):
            assert_allclose(e0[r], 0.0, atol=1e-12 * scale)
            assert_allclose(e1[r], 0.0, atol=1e-12 * scale)
        # Inside the segment the polynomial is smooth, also where evaluation switches from the
        # expansion about theta = 0 to the one about theta = 1.
        mid_lo, mid_hi = path.evaluate(i, 0.5), path.evaluate(i, np.nextafter(0.5, 1.0))
        assert_allclose(mid_hi, mid_lo, rtol=1e-11, atol=1e-11 * scale)


@pytest.mark.parametrize("seed", SEEDS[:4])
def test_coefficients_match_an_independent_linear_solve(seed):
    pts, lam = random_waypoints(seed)
    path = build(pts, lam)
    # Oracle: the 8 conditions of (6.3) written out term by term and solved in floating point.
    A = np.zeros((8, 8))
    for row, (t, r) in enumerate([(0.0, r) for r in range(4)] + [(1.0, r) for r in range(4)]):
        for k in range(r, 8):
            A[row, k] = math.factorial(k) / math.factorial(k - r) * t ** (k - r)
    got = path.coefficients
    assert got.shape == (path.n_segments, 8, 2)
    for i in range(path.n_segments):
        T1 = unit(pts[i + 1] - pts[i])
        T0 = unit(pts[i] - pts[i - 1]) if i > 0 else T1
        rhs = np.array([pts[i], lam * T0, [0, 0], [0, 0], pts[i + 1], lam * T1, [0, 0], [0, 0]])
        assert_allclose(got[i], np.linalg.solve(A, rhs), rtol=1e-8, atol=1e-8)


def test_initial_tangent_is_normalised_and_used():
    path = StepwisePath([1.0, 2.0], 0.7, initial_tangent=[0.0, 5.0])
    path.add_waypoint([6.0, 2.0])
    assert_allclose(path.evaluate(0, 0.0)[1], [0.0, 0.7], atol=1e-15)
    assert_allclose(path.evaluate(0, 1.0)[1], [0.7, 0.0], atol=1e-12)


def test_straight_segment_with_lambda_equal_chord_is_the_line():
    # With T0 = T1 = chord/d and lambda = d, p(theta) = p0 + theta (p1 - p0) meets all of (6.3).
    path = StepwisePath([0.0, 0.0], 10.0)
    path.add_waypoint([6.0, 8.0])
    for th in np.linspace(0.0, 1.0, 11):
        e = path.evaluate(0, th)
        assert_allclose(e[0], th * np.array([6.0, 8.0]), atol=1e-12)
        assert_allclose(e[1], [6.0, 8.0], atol=1e-11)
        assert_allclose(e[2:], 0.0, atol=1e-10)
        assert math.isclose(path.length_at(th), 10.0 * th, rel_tol=1e-13, abs_tol=1e-13)


@pytest.mark.parametrize("seed", SEEDS[:4])
def test_derivatives_equal_central_differences(seed):
    pts, lam = random_waypoints(seed)
    path = build(pts, lam)
    h = 1e-5
    rng = np.random.default_rng(100 + seed)
    for i in range(path.n_segments):
        for th in rng.uniform(h, 1.0 - h, size=5):
            e = path.evaluate(i, th)
            fd = (path.evaluate(i, th + h) - path.evaluate(i, th - h)) / (2.0 * h)
            scale = np.abs(e[1:]).max() + lam
            assert_allclose(e[1:], fd[:-1], rtol=1e-6, atol=1e-6 * scale)


def test_growing_the_path_does_not_change_earlier_segments():
    pts, lam = random_waypoints(3, n=20)  # more than the initial buffer capacity
    path = StepwisePath(pts[0], lam)
    path.add_waypoint(pts[1])
    path.add_waypoint(pts[2])
    first = path.coefficients
    for q in pts[3:]:
        path.add_waypoint(q)
    assert_allclose(path.coefficients[:2], first, rtol=0, atol=0)
    assert_allclose(path.waypoints, pts, rtol=0, atol=0)
    assert path.waypoints is not path.waypoints  # a copy each time


# ---------------------------------------------------------------- heading
def psi_oracle(path, i, th):
    """atan2 of the tangent, no unwrapping."""
    d = path.evaluate(i, th)[1]
    return math.atan2(d[1], d[0])


@pytest.mark.parametrize("seed", SEEDS)
def test_heading_is_atan2_of_tangent_modulo_2pi_and_continuous(seed):
    pts, lam = random_waypoints(seed)
    path = build(pts, lam)
    for i in range(path.n_segments):
        for th in np.linspace(0.0, 1.0, 7):
            psi = path.heading(i, th)[0]
            assert abs(wrap_to_pi(psi - psi_oracle(path, i, th))) < 1e-12
    for i in range(path.n_segments - 1):
        assert_allclose(path.heading(i + 1, 0.0), path.heading(i, 1.0), rtol=1e-12, atol=1e-9)
        # p'' = p''' = 0 at a waypoint, so psi' = psi'' = 0 there on both sides.
        assert_allclose(path.heading(i, 1.0)[1:], 0.0, atol=1e-8)


def test_heading_unwrapped_when_circling_three_times():
    # 12 waypoints per turn on a circle of radius 10 m, counter-clockwise in (x, y), 3 turns.
    ang = np.linspace(0.0, 6.0 * math.pi, 37)
    pts = 10.0 * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    path = build(pts, 3.0)
    psis = np.concatenate([path.sample(i, np.linspace(0.0, 1.0, 200))["psi"]
                           for i in range(path.n_segments)])
    assert np.abs(np.diff(psis)).max() < 0.05  # no 2 pi jumps anywhere, junctions included
    # Oracle: at each waypoint the heading is the direction of the chord just completed, so
    # the end minus the start is the sum of the (wrapped) chord turning angles.
    chords = np.diff(pts, axis=0)
    chord_dir = np.arctan2(chords[:, 1], chords[:, 0])
    turning = wrap_to_pi(np.diff(chord_dir)).sum()
    psi0 = path.heading(0, 0.0)[0]
    psi_end = path.heading_s(path.n_segments)[0]
    assert math.isclose(psi_end - psi0, turning, abs_tol=1e-9)
    assert psi_end - psi0 > 5.5 * math.pi  # really went around: atan2 wrapped several times


def test_heading_continuous_across_pi_when_heading_south():
    # Going south (psi near +-pi in NED) with an east-west zigzag: atan2 flips sign repeatedly.
    pts = np.array([[0.0, 0.0]] + [[-5.0 * k, 1.5 * (-1) ** k] for k in range(1, 9)])
    path = build(pts, 2.0)
    th = np.linspace(0.0, 1.0, 400)
    psis = np.concatenate([path.sample(i, th)["psi"] for i in range(path.n_segments)])
    raw = np.concatenate([np.arctan2(path.sample(i, th)["dp"][:, 1], path.sample(i, th)["dp"][:, 0])
                          for i in range(path.n_segments)])
    assert np.abs(np.diff(raw)).max() > 6.0  # the raw angle does wrap ...
    assert np.abs(np.diff(psis)).max() < 0.05  # ... the path's heading does not
    assert np.all(np.abs(psis - math.pi) < 1.0) or np.all(np.abs(psis + math.pi) < 1.0)


@pytest.mark.parametrize("seed", SEEDS[:4])
def test_heading_derivatives_equal_central_differences(seed):
    pts, lam = random_waypoints(seed)
    path = build(pts, lam)
    h = 1e-5
    rng = np.random.default_rng(200 + seed)
    for i in range(path.n_segments):
        for th in rng.uniform(h, 1.0 - h, size=5):
            psi, dpsi, ddpsi = path.heading(i, th)
            pm, pp = path.heading(i, th - h), path.heading(i, th + h)
            scale = 1.0 + abs(dpsi) + abs(ddpsi)
            assert math.isclose(dpsi, (pp[0] - pm[0]) / (2 * h), rel_tol=1e-6, abs_tol=1e-6 * scale)
            assert math.isclose(ddpsi, (pp[1] - pm[1]) / (2 * h), rel_tol=1e-5,
                                abs_tol=1e-5 * scale)
            # Second difference of psi itself: independent of the psi' formula. (A larger step:
            # psi carries ~1e-13 rad of rounding from the monomial sums, which h^2 amplifies.)
            H = 2e-4
            if H < th < 1.0 - H:
                d2 = (path.heading(i, th + H)[0] - 2 * psi + path.heading(i, th - H)[0]) / H**2
                assert math.isclose(ddpsi, d2, rel_tol=1e-4, abs_tol=1e-4 * scale)


def test_sample_matches_pointwise_evaluation():
    pts, lam = random_waypoints(5)
    path = build(pts, lam)
    th = np.linspace(0.0, 1.0, 13)
    for i in range(path.n_segments):
        smp = path.sample(i, th)
        for j, t in enumerate(th):
            e = path.evaluate(i, t)
            for key, r in (("p", 0), ("dp", 1), ("ddp", 2), ("dddp", 3)):
                assert_allclose(smp[key][j], e[r], rtol=1e-12, atol=1e-11)
            assert_allclose([smp["psi"][j], smp["dpsi"][j], smp["ddpsi"][j]], path.heading(i, t),
                            rtol=1e-9, atol=1e-9)


# ---------------------------------------------------------------- arc length
def polyline_length(path, i, theta_end, n=10_000):
    """Length of the polyline through n+1 and 2n+1 samples, Richardson-extrapolated (O(h^4))."""
    def chord_sum(m):
        p = path.sample(i, np.linspace(0.0, theta_end, m + 1))["p"]
        return np.hypot(*np.diff(p, axis=0).T).sum()
    return (4.0 * chord_sum(2 * n) - chord_sum(n)) / 3.0


@pytest.mark.parametrize("seed", SEEDS[:4])
def test_arc_length_matches_dense_polyline(seed):
    pts, lam = random_waypoints(seed)
    path = build(pts, lam)
    cum = [0.0]
    for i in range(path.n_segments):
        cum.append(cum[-1] + polyline_length(path, i, 1.0))
        # Inside the segment: from 0 to theta = 0.37.
        part = polyline_length(path, i, 0.37)
        assert math.isclose(path.length_at(i + 0.37), cum[i] + part, rel_tol=1e-10)
    assert_allclose(path.waypoint_lengths, cum, rtol=1e-10)
    assert math.isclose(path.total_length, cum[-1], rel_tol=1e-10)
    assert math.isclose(path.length_at(path.n_segments), path.total_length, rel_tol=1e-14)
    assert path.length_at(0.0) == 0.0
    # Monotone along the path.
    s = np.linspace(0.0, path.n_segments, 500)
    assert np.all(np.diff([path.length_at(v) for v in s]) > 0.0)


def test_arc_length_derivative_is_tangent_norm():
    pts, lam = random_waypoints(6)
    path = build(pts, lam)
    h = 1e-6
    for s in (0.3, 1.5, 2.9, 4.01):
        fd = (path.length_at(s + h) - path.length_at(s - h)) / (2 * h)
        assert math.isclose(fd, float(np.linalg.norm(path.evaluate_s(s)[1])), rel_tol=1e-7)


# ---------------------------------------------------------------- refusals
def snapshot(path):
    return (path.n_segments, path.waypoints, path.coefficients, path.total_length)


def assert_unchanged(path, snap):
    n, wp, c, L = snap
    assert path.n_segments == n
    assert_allclose(path.waypoints, wp, rtol=0, atol=0)
    assert_allclose(path.coefficients, c, rtol=0, atol=0)
    assert path.total_length == L


@pytest.mark.parametrize("bad, words", [
    ([10.0, 5.0], "coincides"),
    ([10.0 + 1e-10, 5.0], "coincides"),
    ([float("nan"), 1.0], "NaN"),
    ([1.0, float("inf")], "NaN or infinity"),
    ([1.0, 2.0, 3.0], "expected 2 numbers"),
    ("ab", "not a pair"),
    ([0.0, 5.0], "vanishes"),       # exact reversal back along the last chord
    ([5.0, 5.0], "vanishes"),       # reversal that stops short of the previous waypoint
])
def test_refused_waypoint_raises_and_leaves_path_unchanged(bad, words):
    path = StepwisePath([0.0, 0.0], 1.0)
    path.add_waypoint([0.0, 5.0])
    path.add_waypoint([10.0, 5.0])
    snap = snapshot(path)
    with pytest.raises(PathError, match=words):
        path.add_waypoint(bad)
    assert_unchanged(path, snap)
    # The path still works, and the next segment is the one a fresh path would get.
    path.add_waypoint([10.0, 0.0])
    fresh = build(np.array([[0.0, 0.0], [0.0, 5.0], [10.0, 5.0], [10.0, 0.0]]), 1.0)
    assert_allclose(path.coefficients, fresh.coefficients, rtol=0, atol=0)


def test_lambda_too_large_for_a_straight_chord_is_refused_at_the_closed_form_limit():
    # Straight segment: x'(theta) = lambda + (d - lambda) S'(theta) with the septic smoothstep
    # S, max S' = S'(1/2) = 35/16. So x' first vanishes (at theta = 1/2) for lambda = 35/19 d.
    d = 4.0
    ok = StepwisePath([0.0, 0.0], 0.99 * 35.0 / 19.0 * d)
    ok.add_waypoint([d, 0.0])
    for lam in (35.0 / 19.0 * d, 1.01 * 35.0 / 19.0 * d, 3.0 * d):
        path = StepwisePath([0.0, 0.0], lam)
        with pytest.raises(PathError, match="vanishes"):
            path.add_waypoint([d, 0.0])
        assert path.n_segments == 0 and path.total_length == 0.0


@pytest.mark.parametrize("lam", [0.0, -1.0, float("nan"), float("inf"), "x"])
def test_bad_lambda_raises(lam):
    with pytest.raises(PathError, match="lambda"):
        StepwisePath([0.0, 0.0], lam)


@pytest.mark.parametrize("start", [[0.0], [0.0, float("nan")], [[0.0, 1.0]], None])
def test_bad_start_raises(start):
    with pytest.raises(PathError, match="start"):
        StepwisePath(start, 1.0)


def test_bad_initial_tangent_raises():
    with pytest.raises(PathError, match="initial_tangent"):
        StepwisePath([0.0, 0.0], 1.0, initial_tangent=[0.0, 0.0])
    with pytest.raises(PathError, match="initial_tangent"):
        StepwisePath([0.0, 0.0], 1.0, initial_tangent=[0.0, float("nan")])


def test_path_errors_are_value_errors():
    assert issubclass(PathError, ValueError)


# ---------------------------------------------------------------- split / global s
def test_split_and_evaluate_s():
    pts, lam = random_waypoints(1, n=4)
    path = build(pts, lam)
    n = path.n_segments
    assert path.split(0.0) == (0, 0.0)
    assert path.split(-3.0) == (0, 0.0)
    assert path.split(2.0) == (2, 0.0)
    assert path.split(n) == (n - 1, 1.0)
    assert path.split(n + 7.5) == (n - 1, 1.0)
    i, th = path.split(2.25)
    assert i == 2 and math.isclose(th, 0.25)
    assert_allclose(path.evaluate_s(0.0)[0], pts[0], atol=1e-12)
    assert_allclose(path.evaluate_s(n)[0], pts[-1], atol=1e-10)
    for k in range(1, n):
        assert_allclose(path.evaluate_s(k)[0], pts[k], atol=1e-10)
        assert_allclose(path.evaluate_s(k), path.evaluate(k - 1, 1.0), atol=1e-9)
        assert_allclose(path.heading_s(k), path.heading(k - 1, 1.0), atol=1e-9)
    with pytest.raises(PathError):
        path.split(float("nan"))
    with pytest.raises(PathError):
        path.evaluate(n, 0.0)
    with pytest.raises(PathError):
        path.evaluate(0, 1.5)
    with pytest.raises(PathError):
        path.evaluate(0.5, 0.5)


def test_empty_path():
    path = StepwisePath([3.0, 4.0], 1.0)
    assert path.n_segments == 0
    assert_allclose(path.waypoints, [[3.0, 4.0]])
    assert path.total_length == 0.0
    assert_allclose(path.waypoint_lengths, [0.0])
    with pytest.raises(PathError, match="no segments"):
        path.split(0.0)


@pytest.mark.parametrize("seed", range(3))
def test_fast_arc_length_equals_gauss_legendre(seed):
    # The Chebyshev series evaluated at run time against the Gauss-Legendre quadrature it was
    # fitted to (an independent evaluation of the same integral), at random points.
    import bisect

    from vortex_guidance.path import _partial_lengths
    pts, lam = random_waypoints(seed)
    path = build(pts, lam)
    rng = np.random.default_rng(seed)
    for _ in range(300):
        i = int(rng.integers(0, path.n_segments))
        th = float(rng.random())
        j = max(bisect.bisect_right(path._edges[i], th) - 1, 0)
        h = th - path._edges[i][j]
        ref = path._seg_len0[i] + path._cum_in[i][j] + float(_partial_lengths(np.array([h]), path._taylor[i][j])[0])
        assert path.length_at_segment(i, th) == pytest.approx(ref, rel=1e-13, abs=1e-12)


# ----------------------------------------------------------------------------- whole lists at once
@pytest.mark.parametrize("seed", range(4))
def test_whole_list_coefficients_are_those_built_one_waypoint_at_a_time(seed):
    """segment_coefficients (what the path generator publishes and the guidance checks) is
    StepwisePath.add_waypoint's solve for every segment at once, bit for bit."""
    pts, lam = random_waypoints(seed, n=30)
    path = build(pts, lam)
    np.testing.assert_array_equal(segment_coefficients(pts, lam), path.coefficients)
    np.testing.assert_array_equal(check_waypoints(pts, lam), path.coefficients)


@pytest.mark.parametrize("bad_at, bad", [(3, "reversal"), (5, "coincident"), (2, "overshoot")])
def test_a_list_is_refused_where_add_waypoint_refuses_it(bad_at, bad):
    """check_waypoints (the path generator's and the scenario's check) refuses a list at the
    waypoint where building it one waypoint at a time does (the oracle), with its index."""
    pts, _ = random_waypoints(7, n=8, turn_max_deg=60.0)
    lam = 0.5
    pts = pts.copy()
    if bad == "reversal":
        pts[bad_at] = pts[bad_at - 2]                        # straight back
    elif bad == "coincident":
        pts[bad_at] = pts[bad_at - 1]
    else:            # a short straight segment: its tangent vanishes for lambda > 35/19 d
        d = pts[bad_at - 1] - pts[bad_at - 2]
        pts[bad_at] = pts[bad_at - 1] + 0.1 * d
        pts[bad_at + 1:] += pts[bad_at] - pts[bad_at - 1]          # (keep the rest apart)
        lam = 35.0 / 19.0 * 1.01 * 0.1 * np.hypot(*d)
    with pytest.raises(PathError) as whole:
        check_waypoints(pts, lam)
    path = StepwisePath(pts[0], lam)
    with pytest.raises(PathError):
        for k, q in enumerate(pts[1:], start=1):
            path.add_waypoint(q)
    assert whole.value.index == k and path.n_segments == k - 1
    assert whole.value.index <= bad_at


def test_sample_positions_are_the_path_points_and_headings():
    pts, lam = random_waypoints(3, n=6)
    path = build(pts, lam)
    th = np.linspace(0.0, 1.0, 11)
    p, psi = sample_positions(path.coefficients, th)
    for i in range(path.n_segments):
        smp = path.sample(i, th)
        assert_allclose(p[i], smp["p"], rtol=0, atol=1e-9)
        assert_allclose(wrap_to_pi(psi[i] - smp["psi"]), 0.0, atol=1e-9)


def test_the_feed_gives_the_references_of_the_whole_path():
    """The guidance's path built a few segments per step ahead of s (PathFeed) gives, step for
    step, the references the whole path gives (the oracle), bit for bit; and a 1000-waypoint
    list costs the first step two segments, not a thousand."""
    from vortex_guidance.guidance import ManeuveringGuidance
    from vortex_guidance.path import SEGMENTS_PER_STEP
    from vortex_guidance.speed import SpeedAssignment, SpeedParams
    pts, lam = random_waypoints(11, n=40, turn_max_deg=40.0)
    sp = SpeedParams(u_max=1.0, a_max=0.4)            # horizon 50 m, some 8 segments
    whole = build(pts, lam)
    g_whole = ManeuveringGuidance(whole, SpeedAssignment(sp, whole), 0.02)
    feed = PathFeed(pts, lam)
    g_feed = ManeuveringGuidance(feed.path, SpeedAssignment(sp, feed.path), 0.02)
    eta = np.array([pts[0, 0], pts[0, 1], 0.0])
    for k in range(3000):
        feed.extend(g_feed.s, sp.horizon_m, 20)
        a, b = g_whole.reference(eta), g_feed.reference(eta)
        assert (a.s, a.ref.v_s, a.ref.s_dot, a.u_d) == (b.s, b.ref.v_s, b.ref.s_dot, b.u_d), k
        np.testing.assert_array_equal(a.ref.eta_d, b.ref.eta_d)
        np.testing.assert_array_equal(a.ref.eta_d_s2, b.ref.eta_d_s2)
        g_whole.advance(a, 0.05)
        g_feed.advance(b, 0.05)
        eta = a.ref.eta_d + 0.01                       # a vehicle near the path
    assert 0 < feed.path.n_segments < whole.n_segments and g_feed.s > 5.0
    far = np.cumsum(np.full((1000, 2), 1.5), axis=0)
    big = PathFeed(far, 0.35)
    assert big.extend(0.0, sp.horizon_m, SEGMENTS_PER_STEP) == SEGMENTS_PER_STEP
    assert big.path.n_segments == SEGMENTS_PER_STEP and big.pending == 999 - SEGMENTS_PER_STEP


def test_the_feed_ends_the_path_before_a_waypoint_it_cannot_take():
    pts = np.array([[0.0, 0.0], [4.0, 0.0], [8.0, 0.0], [4.0, 0.0], [4.0, 4.0]])
    feed = PathFeed(pts, 0.35)
    feed.extend(0.0, 1e9, 10)
    assert feed.path.n_segments == 2 and feed.pending == 0
    assert feed.refused is not None and feed.refused.index == 3
