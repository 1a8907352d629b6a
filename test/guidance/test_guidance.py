"""Maneuvering guidance (sec. 6.2): path-variable dynamics (6.4), update laws (6.5), references (6.9)."""

import math

import numpy as np
import pytest

from vortex_guidance.guidance import GuidanceError, ManeuveringGuidance
from vortex_guidance.path import StepwisePath
from vortex_guidance.speed import SpeedAssignment, SpeedParams


@pytest.fixture()
def setup():
    path = StepwisePath([0.0, 0.0], 0.5)
    for wp in ([5.0, 1.0], [10.0, -1.0], [15.0, 0.0]):
        path.add_waypoint(wp)
    speed = SpeedAssignment(SpeedParams(u_max=0.5, a_max=0.2), path)
    return path, speed


def test_references_are_the_path_and_its_derivatives(setup):
    path, speed = setup
    g = ManeuveringGuidance(path, speed, mu=0.0, s0=1.37, tau0=math.inf)   # at speed
    out = g.reference(np.zeros(3))
    P = path.evaluate_s(1.37)
    psi = path.heading_s(1.37)
    np.testing.assert_allclose(out.ref.eta_d, [P[0, 0], P[0, 1], psi[0]])
    np.testing.assert_allclose(out.ref.eta_d_s, [P[1, 0], P[1, 1], psi[1]])
    np.testing.assert_allclose(out.ref.eta_d_s2, [P[2, 0], P[2, 1], psi[2]])
    v_s, v_s_s, v_s_t = speed.evaluate(1.37)
    assert (out.ref.v_s, out.ref.v_s_s, out.ref.v_s_t) == (v_s, v_s_s, v_s_t)
    assert out.ref.s_dot == v_s and out.omega == 0.0       # tracking update law
    assert out.u_d == pytest.approx(speed.u_d(1.37)[0])
    assert (out.i, out.theta) == path.split(1.37)


def test_gradient_update_law_6_5(setup):
    path, speed = setup
    mu = 0.3
    g = ManeuveringGuidance(path, speed, mu=mu, s0=0.8)
    ref0 = g.reference(np.zeros(3)).ref
    # vehicle 0.4 m ahead along the tangent, 0.2 m to the side, heading 0.1 rad off
    t = ref0.eta_d_s[:2] / np.linalg.norm(ref0.eta_d_s[:2])
    n = np.array([-t[1], t[0]])
    eta = ref0.eta_d + np.r_[0.4 * t + 0.2 * n, 0.1]
    out = g.reference(eta)
    expected = mu * ref0.eta_d_s @ (eta - ref0.eta_d) / np.linalg.norm(ref0.eta_d_s)
    assert out.omega == pytest.approx(expected)
    assert out.omega > 0                       # ahead of the reference: s speeds up
    assert out.ref.s_dot == pytest.approx(out.ref.v_s + out.omega)   # (6.4)


def test_gradient_law_removes_along_track_error(setup):
    # A vehicle parked on the path ahead of the reference: with mu > 0 the path variable
    # catches up with it; with the tracking law it just follows v_s.
    path, speed = setup
    s_vehicle = 1.5
    P = path.evaluate_s(s_vehicle)
    eta = np.array([P[0, 0], P[0, 1], path.heading_s(s_vehicle)[0]])
    g = ManeuveringGuidance(path, speed, mu=2.0, s0=1.2)
    slow = SpeedAssignment(SpeedParams(u_max=1e-3, a_max=1e-3), path)
    g.speed = slow
    for _ in range(3000):
        g.advance(g.reference(eta), 0.02)
    assert g.s == pytest.approx(s_vehicle, abs=2e-3)


def test_advance_clamps_and_finishes(setup):
    path, speed = setup
    g = ManeuveringGuidance(path, speed, mu=0.0, s0=2.999, tau0=math.inf)
    out = g.reference(np.zeros(3))
    g.advance(out, 10.0)
    assert g.s == 3.0 and g.finished
    end = g.reference(np.zeros(3))
    assert end.finished and end.ref.v_s == 0.0 and end.ref.s_dot == 0.0 and end.u_d == 0.0
    np.testing.assert_allclose(end.ref.eta_d[:2], [15.0, 0.0], atol=1e-12)
    g.advance(end, 1.0)
    assert g.s == 3.0
    g2 = ManeuveringGuidance(path, speed, mu=1.0, s0=0.0)
    back = g2.reference(np.array([-5.0, 0.0, 0.0]))   # far behind the start: omega < 0
    assert back.omega < 0
    g2.advance(back, 10.0)
    assert g2.s == 0.0


def test_sigma_zero_holds_the_path_variable(setup):
    path, speed = setup
    g = ManeuveringGuidance(path, speed, mu=0.5, s0=1.0)
    out = g.reference(np.array([3.0, 2.0, 0.0]), sigma=0)
    assert out.ref.s_dot == 0.0 and out.omega == 0.0 and out.ref.v_s == 0.0
    g.advance(out, 1.0)
    assert g.s == 1.0


@pytest.mark.parametrize("kwargs, call, match", [
    (dict(mu=-1.0), None, "mu"),
    (dict(mu=0.0, s0=-1.0), None, "s0"),
    (dict(mu=0.0), dict(eta=np.array([np.nan, 0, 0])), "non-finite"),
    (dict(mu=0.0), dict(eta=np.zeros(3), sigma=2), "sigma"),
])
def test_bad_input(setup, kwargs, call, match):
    path, speed = setup
    with pytest.raises(GuidanceError, match=match):
        g = ManeuveringGuidance(path, speed, **kwargs)
        g.reference(**call)


def test_empty_path_refused():
    path = StepwisePath([0.0, 0.0], 0.5)
    path_speed = SpeedAssignment(SpeedParams(u_max=0.5, a_max=0.2), path)
    g = ManeuveringGuidance(path, path_speed, mu=0.0)
    with pytest.raises(GuidanceError, match="no segments"):
        g.reference(np.zeros(3))


def fly(g, dt=0.02, t_max=400.0):
    """Step the guidance with the vehicle on its reference; returns t, s, u_d."""
    ts, ss, us = [], [], []
    t = 0.0
    while t < t_max:
        out = g.reference(np.zeros(3))
        ts.append(t)
        ss.append(out.s)
        us.append(out.u_d)
        if out.finished:
            break
        g.advance(out, dt)
        t += dt
    return np.array(ts), np.array(ss), np.array(us)


@pytest.mark.parametrize("rho, dwell", [(1.0, 0.0), (0.3, 0.0), (0.0, 0.0), (0.0, 2.5)])
def test_sets_off_and_stops_at_rest_within_the_acceleration_bound(setup, rho, dwell):
    path, _ = setup
    a_bar, dt = 0.2, 0.02
    speed = SpeedAssignment(SpeedParams(0.5, a_bar, transition_speed_fraction=rho, dwell_s=dwell),
                            path)
    t, s, u = fly(ManeuveringGuidance(path, speed, mu=0.0), dt)
    assert s[-1] == path.n_segments
    assert u[0] == 0.0 and u[-1] == 0.0 and u[-2] < a_bar * dt     # no step at either end
    # oracle: the change of u_d from step to step, i.e. the commanded acceleration
    assert np.abs(np.diff(u)).max() <= a_bar * dt * (1.0 + 1e-6)
    if rho == 0.0:
        for k in range(1, path.n_segments):
            held = (s == k) & (u == 0.0)
            # the path variable rests on the waypoint, at zero speed, for the dwell time
            assert held.sum() * dt == pytest.approx(dwell + dt, abs=1.01 * dt)
            assert np.all(np.diff(np.flatnonzero(s == k)) == 1)   # one contiguous hold


def test_with_path_keeps_the_motion_state(setup):
    path, speed = setup
    g = ManeuveringGuidance(path, speed, mu=0.1)
    for _ in range(30):
        g.advance(g.reference(np.zeros(3)), 0.02)
    g.dwell_left = 1.5
    grown = StepwisePath([0.0, 0.0], 0.5)
    for wp in ([5.0, 1.0], [10.0, -1.0], [15.0, 0.0], [20.0, 2.0]):
        grown.add_waypoint(wp)
    h = g.with_path(grown, SpeedAssignment(speed.params, grown))
    assert (h.s, h.tau, h.dwell_left, h.mu) == (g.s, g.tau, 1.5, 0.1) and h.path is grown
    with pytest.raises(GuidanceError, match="tau0"):
        ManeuveringGuidance(path, speed, mu=0.0, tau0=-1.0)
