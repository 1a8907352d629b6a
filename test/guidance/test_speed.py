"""Tests of vortex_guidance.speed against independent oracles (thesis sec. 6.3, 7.1.2)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from vortex_guidance.path import StepwisePath
from vortex_guidance.speed import SpeedAssignment, SpeedError, SpeedParams

#: Peak of tanh(x) sech^2(x), the acceleration of one tanh ramp in units of a_bar.
RAMP_PEAK = 2.0 / (3.0 * math.sqrt(3.0))


def make_path(points, lam=2.0) -> StepwisePath:
    path = StepwisePath(points[0], lam)
    for q in points[1:]:
        path.add_waypoint(q)
    return path


#: A long path with turns (and one turn sharp enough to be "path B"-like), segments >= 20 m.
LONG = np.array([[0.0, 0.0], [25.0, 0.0], [25.0, 30.0], [0.0, 45.0], [-20.0, 20.0], [5.0, 5.0]])


def fd(f, x, h):
    return (f(x + h) - f(x - h)) / (2.0 * h)


# ---------------------------------------------------------------- parameters
@pytest.mark.parametrize("field, value", [
    ("u_max", 0.0), ("u_max", -1.0), ("u_max", float("nan")), ("u_max", float("inf")),
    ("u_max", "1"), ("u_max", True),
    ("a_max", 0.0), ("a_max", -0.1), ("a_max", float("nan")),
    ("ramp_offset_m", -0.01), ("ramp_offset_m", float("inf")),
    ("transition_speed_fraction", -0.5), ("dwell_s", -1.0), ("dwell_s", float("nan")),
    ("transition_speed_fraction", 1.01), ("transition_speed_fraction", float("nan")),
])
def test_bad_params_raise_naming_the_field(field, value):
    kw = dict(u_max=0.5, a_max=0.1, ramp_offset_m=0.05, transition_speed_fraction=1.0)
    kw[field] = value
    with pytest.raises(SpeedError, match=field):
        SpeedParams(**kw)
    assert issubclass(SpeedError, ValueError)


def test_dwell_needs_a_full_stop():
    with pytest.raises(SpeedError, match="dwell_s: a dwell needs a full stop"):
        SpeedParams(0.5, 0.1, transition_speed_fraction=0.2, dwell_s=3.0)
    p = SpeedParams(0.5, 0.1, transition_speed_fraction=0.0, dwell_s=3.0)
    assert p.full_stops and not SpeedParams(0.5, 0.1).full_stops


def test_params_are_frozen_and_k_is_a_over_u_squared():
    p = SpeedParams(u_max=0.5, a_max=0.2)
    assert p.k == pytest.approx(0.8)
    assert p.ramp_offset_m == 0.05 and p.transition_speed_fraction == 1.0
    with pytest.raises(AttributeError):
        p.u_max = 1.0  # type: ignore[misc]


def test_bad_constructor_arguments_and_inputs():
    path = make_path(LONG)
    with pytest.raises(SpeedError):
        SpeedAssignment({"u_max": 1.0}, path)  # type: ignore[arg-type]
    with pytest.raises(SpeedError):
        SpeedAssignment(SpeedParams(0.5, 0.1), "path")  # type: ignore[arg-type]
    sa = SpeedAssignment(SpeedParams(0.5, 0.1), path)
    for kw in ({"sigma": 2}, {"sigma": 0.5}, {"scale": -1.0}, {"scale": float("nan")},
               {"scale_dot": float("inf")}):
        with pytest.raises(SpeedError):
            sa.evaluate(1.0, **kw)


# ---------------------------------------------------------------- closed form on a straight line
def test_profile_equals_closed_form_on_a_straight_line():
    # lambda = chord gives p(theta) = theta (p1 - p0): l = d s exactly, so u_d has a closed form.
    d, u_bar, a_bar, l0 = 20.0, 0.5, 0.1, 0.05
    path = make_path(np.array([[0.0, 0.0], [0.0, d]]), lam=d)
    sa = SpeedAssignment(SpeedParams(u_bar, a_bar, ramp_offset_m=l0), path)
    k = a_bar / u_bar**2
    u0 = u_bar * math.tanh(k * l0)
    x_f = u0 ** 2 / (0.6 * a_bar)               # the final braking curve's length scale
    for s in np.linspace(0.0, 1.0, 41):
        expect = (u_bar * math.tanh(k * (d * s + l0)) * math.tanh(k * (d - d * s + l0))
                  * math.sqrt(1.0 - math.exp(-2.0 * (d - d * s) / x_f)))
        u, u_s = sa.u_d(s)
        # (at s = 1 the arc length is L to rounding, where the braking curve is steep)
        assert math.isclose(u, expect, rel_tol=1e-12, abs_tol=1e-7)
        v, _, _ = sa.evaluate(s)
        assert math.isclose(v, expect / d, rel_tol=1e-12, abs_tol=1e-7 / d)
    assert sa.u_d(1.0)[0] < 1e-7                 # at rest at the end
    # Not stuck at the start: u_d(0) = u_bar tanh(k l0) tanh(k (L + l0)) > 0.
    assert sa.u_d(0.0)[0] == pytest.approx(u_bar * math.tanh(k * l0) * math.tanh(k * (d + l0)))
    assert sa.u_d(0.0)[0] > 0.0


# ---------------------------------------------------------------- bounds and derivatives
@pytest.mark.parametrize("rho", [1.0, 0.3])
def test_u_d_within_zero_and_u_max(rho):
    path = make_path(LONG)
    sa = SpeedAssignment(SpeedParams(0.5, 0.1, transition_speed_fraction=rho), path)
    u = np.array([sa.u_d(s)[0] for s in np.linspace(0.0, path.n_segments, 2001)])
    assert np.all(u >= 0.0) and np.all(u <= 0.5)
    assert u.max() > 0.49  # and it does cruise


@pytest.mark.parametrize("rho", [1.0, 0.4])
def test_u_d_s_and_v_s_s_equal_central_differences(rho):
    path = make_path(LONG)
    sa = SpeedAssignment(SpeedParams(0.5, 0.1, transition_speed_fraction=rho), path)
    h = 1e-6
    rng = np.random.default_rng(7)
    # Random points, the junctions (theta = 0/1 on both sides) and the middle of the path.
    ss = np.concatenate([rng.uniform(h, path.n_segments - h, 40), np.arange(1, path.n_segments),
                         [path.n_segments / 2.0]])
    for s in ss:
        u, u_s = sa.u_d(s)
        assert math.isclose(u_s, fd(lambda x: sa.u_d(x)[0], s, h), rel_tol=1e-5, abs_tol=1e-8)
        v, v_s, v_t = sa.evaluate(s)
        assert v_t == 0.0
        assert math.isclose(v_s, fd(lambda x: sa.evaluate(x)[0], s, h), rel_tol=1e-5,
                            abs_tol=1e-8)


def test_scale_and_its_rate():
    path = make_path(LONG)
    sa = SpeedAssignment(SpeedParams(0.5, 0.1), path)
    s, scale, scale_dot = 2.3, 0.6, -0.25
    v, v_s, v_t = sa.evaluate(s, scale=scale, scale_dot=scale_dot)
    v1, v_s1, _ = sa.evaluate(s)
    assert math.isclose(v, scale * v1, rel_tol=1e-14)
    assert math.isclose(v_s, scale * v_s1, rel_tol=1e-14)
    # v_s^t = (dv_s/dscale) scale_dot, by a difference in scale.
    h = 1e-6
    dv = (sa.evaluate(s, scale=scale + h)[0] - sa.evaluate(s, scale=scale - h)[0]) / (2 * h)
    assert math.isclose(v_t, dv * scale_dot, rel_tol=1e-7)


def test_sigma_zero_gives_zeros():
    path = make_path(LONG)
    sa = SpeedAssignment(SpeedParams(0.5, 0.1), path)
    for s in (0.0, 1.0, 2.5, path.n_segments):
        assert sa.evaluate(s, sigma=0, scale_dot=0.3) == (0.0, 0.0, 0.0)
        assert sa.evaluate(s, sigma=1)[0] > 0.0


def test_physical_speed_is_u_d():
    path = make_path(LONG)
    sa = SpeedAssignment(SpeedParams(0.5, 0.1), path)
    for s in np.linspace(0.0, path.n_segments, 57):
        v, _, _ = sa.evaluate(s)
        assert math.isclose(float(np.linalg.norm(path.evaluate_s(s)[1])) * v, sa.u_d(s)[0],
                            rel_tol=1e-12)


# ---------------------------------------------------------------- integrating s_dot = v_s
def integrate(sa, path, dt, t_max):
    """Explicit midpoint steps of s_dot = v_s(s); returns times, s and positions p_d(s)."""
    s, t = 0.0, 0.0
    ts, ss = [0.0], [0.0]
    n = path.n_segments
    while s < n and t < t_max:
        v1 = sa.evaluate(s)[0]
        mid = s + 0.5 * dt * v1
        # the braking curve reaches the end in finite time: a midpoint past it ends the run
        s = n if mid >= n else min(s + dt * sa.evaluate(mid)[0], n)
        t += dt
        ts.append(t)
        ss.append(s)
    pos = np.array([path.evaluate_s(v)[0] for v in ss])
    return np.array(ts), np.array(ss), pos


@pytest.mark.parametrize("rho", [1.0, 0.3])
def test_integrated_motion_respects_speed_and_acceleration_limits(rho):
    u_bar, a_bar = 0.5, 0.1
    path = make_path(LONG)
    sa = SpeedAssignment(SpeedParams(u_bar, a_bar, transition_speed_fraction=rho), path)
    dt = 0.02
    ts, ss, pos = integrate(sa, path, dt, t_max=2000.0)
    assert ss[-1] == path.n_segments  # the stop ramp keeps u_d > 0, so s reaches the end
    # the last step is cut short at s = n, and over the one before it the braking curve's
    # infinite slope at the stop makes the interpolated u_d(s_mid) inaccurate
    ts, ss, pos = ts[:-2], ss[:-2], pos[:-2]
    # Oracle: speed and acceleration from the positions alone (finite differences in time).
    speed = np.hypot(*np.diff(pos, axis=0).T) / dt
    t_mid = 0.5 * (ts[1:] + ts[:-1])
    s_mid = np.interp(t_mid, ts, ss)
    u_d = np.array([sa.u_d(v)[0] for v in s_mid])
    assert_allclose(speed, u_d, rtol=2e-3, atol=2e-4)
    acc = np.diff(speed) / dt
    assert acc.max() <= a_bar * 1.02 and -acc.min() <= a_bar * 1.02
    # One tanh ramp peaks at 2/(3 sqrt 3) a_bar: the thesis's k is conservative by that factor.
    assert acc.max() == pytest.approx(RAMP_PEAK * a_bar, rel=0.03)
    assert speed.max() == pytest.approx(u_bar, rel=1e-3)
    if rho < 1.0:
        # At each interior waypoint (s crosses an integer) the speed is rho u_bar.
        for k in range(1, path.n_segments):
            j = int(np.searchsorted(ss, k))
            assert speed[j - 1] == pytest.approx(rho * u_bar, rel=5e-3)
        # And the slowdown costs time: the same path without dips is faster.
        fast = SpeedAssignment(SpeedParams(u_bar, a_bar), path)
        assert ts[-1] > integrate(fast, path, 0.1, 2000.0)[0][-1] + 10.0


@pytest.mark.parametrize("rho", [1.0, 0.5, 0.05])
@pytest.mark.parametrize("spacing", [0.4, 1.5, 4.0])
def test_acceleration_bound_holds_when_ramps_and_dips_overlap(rho, spacing):
    # Waypoints much closer than the ramp length 1/k = 2.5 m: every factor overlaps.
    u_bar, a_bar = 0.5, 0.1
    pts = np.array([[spacing * j, 0.6 * spacing * (j % 2)] for j in range(7)])
    path = make_path(pts, lam=0.5 * spacing)
    sa = SpeedAssignment(SpeedParams(u_bar, a_bar, ramp_offset_m=0.0,
                                     transition_speed_fraction=rho), path)
    ell = np.linspace(0.0, path.total_length, 20001)
    u = np.array([sa.profile(v)[0] for v in ell])
    # du_d/dt = u_d du_d/dl, from a difference of the profile (independent of the derivative).
    acc = 0.5 * (u[1:] + u[:-1]) * np.diff(u) / np.diff(ell)
    assert np.abs(acc).max() <= a_bar * (1.0 + 1e-6)
    assert np.all(u >= 0.0) and np.all(u <= u_bar)


def test_profile_is_smooth_where_the_thesis_switches_branches():
    # The thesis switches ramps at s = (1 - lambda)/2, but its branches meet at s = 1/2; the
    # product form needs no switch: u_d and du_d/dl are continuous through the middle.
    path = make_path(np.array([[0.0, 0.0], [0.0, 8.0]]), lam=8.0)
    sa = SpeedAssignment(SpeedParams(0.5, 0.1, ramp_offset_m=0.05), path)
    L = path.total_length
    left, right = sa.profile(L / 2 - 1e-9), sa.profile(L / 2 + 1e-9)
    assert abs(left[0] - right[0]) < 1e-9
    assert abs(left[1] - right[1]) < 1e-8
    assert abs(sa.profile(L / 2)[1]) < 1e-12  # symmetric: the peak is in the middle


def test_growing_path_is_picked_up_lazily():
    path = make_path(LONG[:3])
    sa = SpeedAssignment(SpeedParams(0.5, 0.1, transition_speed_fraction=0.5), path)
    u_end_before = sa.u_d(path.n_segments)[0]
    L_before = sa.total_length
    assert u_end_before < 0.05  # the stop ramp ends the current path
    path.add_waypoint(LONG[3])
    assert sa.total_length == pytest.approx(path.total_length) and sa.total_length > L_before
    # The old end is now an interior waypoint: it is passed at rho u_bar.
    assert sa.u_d(2.0)[0] == pytest.approx(0.25, rel=1e-3)


# ---------------------------------------------------------------- starting and stopping at rest
def test_start_ramp_closed_form_and_rate():
    u_bar, a_bar, l0 = 0.5, 0.2, 0.05
    sa = SpeedAssignment(SpeedParams(u_bar, a_bar, ramp_offset_m=l0), make_path(LONG))
    u0 = u_bar * math.tanh(a_bar / u_bar**2 * l0)
    rate = 0.6 * a_bar / u0
    assert sa.start_ramp(0.0) == (0.0, rate)         # from rest, at 0.6 a_bar (times u_0)
    for tau in (0.01, 0.05, 0.2, 1.0):
        sigma, sigma_dot = sa.start_ramp(tau)
        assert sigma == pytest.approx(math.tanh(rate * tau), rel=1e-14)
        assert sigma_dot == pytest.approx(fd(lambda x: sa.start_ramp(x)[0], tau, 1e-6),
                                          rel=1e-5, abs=1e-9)
    assert sa.start_ramp(5.0)[0] == pytest.approx(1.0, abs=1e-12)
    # without the thesis's shift there is nothing to ramp (and s starts only through omega)
    flat = SpeedAssignment(SpeedParams(u_bar, a_bar, ramp_offset_m=0.0), make_path(LONG))
    assert flat.start_ramp(0.0) == (1.0, 0.0)


def test_stops_are_the_end_or_every_waypoint_with_full_stops():
    path = make_path(LONG)
    n = path.n_segments
    assert SpeedAssignment(SpeedParams(0.5, 0.1), path).stop_after(1.3) == n
    full = SpeedAssignment(SpeedParams(0.5, 0.1, transition_speed_fraction=0.0), path)
    assert [full.stop_after(s) for s in (0.0, 0.5, 1.0, 3.99, n)] == [1, 1, 2, 4, n]
    # u_d falls to rest just before each interior waypoint and sets off again from it
    for k in range(1, n):
        assert full.u_d(k - 1e-9)[0] < 1e-4
        assert full.u_d(k)[0] == pytest.approx(0.5 * math.tanh(0.4 * 0.05), rel=0.01)
