"""Guidance by control mode (vortex_guidance/modes.py): bumpless switches between path following,
the smooth RISK_DP stop and DP with setpoints (thesis Fig. 5.4)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from vortex_control.backstepping import BacksteppingGains, control_law
from vortex_guidance.guidance import GuidanceError, ManeuveringGuidance
from vortex_guidance.modes import (DP, MANEUVER, RISK_DP, DpParams, DpReferenceModel,
                                   ModeGuidance, SpeedScale)
from vortex_guidance.path import StepwisePath
from vortex_guidance.speed import SpeedAssignment, SpeedParams

DT = 0.02
SPEED = SpeedParams(u_max=0.5, a_max=0.2)


def make_path(points=((0.0, 0.0), (5.0, 1.0), (10.0, -1.0), (15.0, 0.0)), lam=0.5):
    path = StepwisePath(points[0], lam)
    for p in points[1:]:
        path.add_waypoint(p)
    return path


def run(mg: ModeGuidance, steps: int, events=None, vehicle=None):
    """Step the guidance with the vehicle on the reference (or at ``vehicle``); ``events`` maps
    step -> callable(mg). Returns the outputs."""
    outs = []
    out = None
    for k in range(steps):
        if events and k in events:
            events[k](mg)
        if out is not None:
            mg.advance(out, DT)
        eta = vehicle if vehicle is not None else (out.ref.eta_d if out is not None
                                                   else np.array([0.0, 0.0, 0.2]))
        out = mg.reference(np.asarray(eta, dtype=float), z=1.0)
        outs.append(out)
    return outs


# ----------------------------------------------------------------------------- SpeedScale
@pytest.mark.parametrize("start, target", [(1.0, 0.0), (0.0, 1.0), (1.0, 0.4), (0.3, 0.9)])
def test_speed_scale_ramp_is_smooth_and_within_the_acceleration_bound(start, target):
    g = SpeedScale(u_max=0.5, a_max=0.2, value=start)
    g.set_target(target)
    v, r = [g.value], [g.rate]
    for _ in range(2000):
        g.advance(DT)
        v.append(g.value)
        r.append(g.rate)
    v, r = np.array(v), np.array(r)
    assert v[-1] == target and r[-1] == 0.0 and g.settled
    # continuous value (steps bounded by the rate) and rate; rate matches the value's slope
    assert np.max(np.abs(np.diff(v))) <= np.max(np.abs(r)) * DT + 1e-12
    np.testing.assert_allclose(np.diff(v) / DT, 0.5 * (r[1:] + r[:-1]), atol=2e-3)
    # the deceleration of the cruise speed it scales stays within a_max
    assert np.max(np.abs(r)) * 0.5 <= 0.2 + 1e-9
    assert np.all((v >= min(start, target) - 1e-12) & (v <= max(start, target) + 1e-12))


def test_speed_scale_retarget_mid_ramp_keeps_value_and_rate():
    g = SpeedScale(u_max=0.5, a_max=0.2, value=1.0)
    g.set_target(0.0)
    for _ in range(60):
        g.advance(DT)
    v, r = g.value, g.rate
    assert 0.0 < v < 1.0 and r < 0.0
    g.set_target(1.0)                   # back up before it stopped
    g.advance(1e-6)
    assert g.value == pytest.approx(v, abs=1e-6) and g.rate == pytest.approx(r, abs=1e-3)


# ----------------------------------------------------------------------------- DP model
def test_dp_model_reaches_its_target_within_its_limits():
    m = DpReferenceModel(DpParams(omega=0.6, speed_max=0.25, yaw_rate_max=0.35), [0, 0, 0])
    m.retarget([3.0, -4.0, 2.0])
    speeds, rates = [], []
    for _ in range(3000):
        eta, eta_dot, eta_ddot = m.reference(DT)
        before = eta.copy()
        m.advance(DT)
        # the reported acceleration is what the step applied (semi-implicit Euler)
        np.testing.assert_allclose(m.eta - before, DT * (eta_dot + DT * eta_ddot), atol=1e-12)
        speeds.append(math.hypot(*m.eta_dot[:2]))
        rates.append(abs(m.eta_dot[2]))
    assert m.at_rest
    np.testing.assert_allclose(m.eta, [3.0, -4.0, 2.0], atol=1e-3)
    assert max(speeds) <= 0.25 + 1e-12 and max(rates) <= 0.35 + 1e-12
    assert max(speeds) > 0.24            # 5 m away: it cruises at the limit


def test_dp_model_turns_the_short_way_across_pi():
    m = DpReferenceModel(DpParams(), [0.0, 0.0, math.pi - 0.1])
    m.retarget([0.0, 0.0, -math.pi + 0.1])             # 0.2 rad away across +-pi
    for _ in range(2000):
        m.advance(DT)
    assert m.eta[2] == pytest.approx(math.pi + 0.1, abs=1e-3)   # unwrapped, not -2 pi + 0.2


# ----------------------------------------------------------------------------- ModeGuidance
def test_maneuver_is_the_maneuvering_guidance_bit_for_bit():
    path = make_path()
    mg = ModeGuidance(SPEED, mu=0.02)
    mg.set_path(path, depth=1.0)
    ref = ManeuveringGuidance(make_path(), SpeedAssignment(SPEED, make_path()), 0.02)
    eta = np.array([0.1, -0.05, 0.3])
    out_m = out_r = None
    for _ in range(1500):
        if out_m is not None:
            mg.advance(out_m, DT)
            ref.advance(out_r, DT)
        out_m, out_r = mg.reference(eta), ref.reference(eta)
        for f in ("eta_d", "eta_d_s", "eta_d_s2", "v_s", "v_s_s", "v_s_t", "s_dot"):
            assert np.array_equal(getattr(out_m.ref, f), getattr(out_r.ref, f)), f
        assert out_m.s == out_r.s and out_m.u_d == out_r.u_d
        eta = out_m.ref.eta_d + np.array([0.05, 0.02, 0.01])


def test_risk_dp_stops_smoothly_on_the_path_and_resumes_from_the_same_s():
    mg = ModeGuidance(SPEED, mu=0.0)
    mg.set_path(make_path(), depth=1.0)
    outs = run(mg, 2500, events={600: lambda g: g.set_mode(RISK_DP),
                                 1200: lambda g: g.set_mode(MANEUVER)})
    u = np.array([o.u_d for o in outs])
    s = np.array([o.s for o in outs])
    assert u[599] > 0.4                                   # cruising when the obstacle came
    assert np.max(np.abs(np.diff(u))) <= 0.8 * DT * 1.05  # no jump: |du/dt| <= risk_deceleration
    stopped = slice(600 + int(1.6 * 0.5 / 0.8 / DT) + 2, 1200)   # after the ramp T = 1.6 u/a_risk
    assert np.all(u[stopped] == 0.0)
    assert np.ptp(s[stopped]) == 0.0                       # the path variable stands still
    assert all(not o.holding for o in outs)                # still the same path, not a hold
    assert s[-1] > s[1199] + 0.5                           # and goes on from there
    d = np.diff(np.array([o.ref.eta_d[:2] for o in outs]), axis=0)
    assert np.max(np.hypot(d[:, 0], d[:, 1])) <= 0.5 * DT * 1.2   # eta_d continuous


def test_dp_at_rest_holds_at_once_with_the_same_wrench_as_the_held_path():
    path = make_path(((0.0, 0.0), (4.0, 0.0)))
    mg = ModeGuidance(SPEED, mu=0.0)
    mg.set_path(path, depth=1.0)
    outs = run(mg, 2000)
    assert outs[-1].finished and outs[-1].s == 1.0
    mg.set_mode(DP)
    mg.advance(outs[-1], DT)
    held = mg.reference(outs[-1].ref.eta_d)
    assert held.holding and held.s == 1.0
    np.testing.assert_array_equal(held.ref.eta_d, outs[-1].ref.eta_d)
    # the wrench of the hold equals that of the path held with sigma = 0 (module notes)
    g = ManeuveringGuidance(path, SpeedAssignment(SPEED, path), 0.0, s0=1.0)
    sigma0 = g.reference(outs[-1].ref.eta_d, sigma=0).ref
    gains = BacksteppingGains.from_values(K1=[0.5, 0.5, 1.0], K2=[20.0, 20.0, 4.0], kappa=0.5)
    M, D = np.diag([23.48, 23.48, 2.03]), np.diag([11.74, 11.74, 2.03])
    for eta, nu in (([0.1, -0.2, 0.05], [0.1, 0.0, 0.02]), ([4.3, 0.4, -0.3], [-0.2, 0.1, 0.1])):
        a = control_law(np.array(eta), np.array(nu), np.zeros(3), held.ref, M, D, gains)
        b = control_law(np.array(eta), np.array(nu), np.zeros(3), sigma0, M, D, gains)
        np.testing.assert_allclose(a.tau, b.tau, atol=1e-12)


def test_dp_while_moving_stops_first_then_holds_and_the_path_is_over():
    mg = ModeGuidance(SPEED, mu=0.0)
    mg.set_path(make_path(), depth=1.0)
    outs = run(mg, 1500, events={500: lambda g: g.set_mode(DP),
                                 1000: lambda g: g.set_mode(MANEUVER)})
    u = np.array([o.u_d for o in outs])
    assert np.max(np.abs(np.diff(u))) <= 0.2 * DT * 1.05    # no jump in the speed
    holding = np.array([o.holding for o in outs])
    k = int(np.argmax(holding))
    assert 500 < k < 500 + 4.0 / DT and np.all(holding[k:])  # holds once stopped ...
    assert np.ptp([o.s for o in outs[k:]]) == 0.0            # ... and MANEUVER does not resume
    mg.set_path(make_path(((7.0, 0.0), (9.0, 3.0))), depth=1.5)  # a new generation
    out = mg.reference(outs[-1].ref.eta_d)
    assert not out.holding and out.s == 0.0 and out.z_d == 1.5
    np.testing.assert_allclose(out.ref.eta_d[:2], [7.0, 0.0])


def test_dp_setpoint_moves_the_reference_smoothly_to_it():
    mg = ModeGuidance(SPEED, mu=0.0, dp=DpParams(omega=0.6, speed_max=0.25, yaw_rate_max=0.35))
    mg.set_mode(DP)
    outs = run(mg, 3000, events={10: lambda g: g.set_setpoint(2.0, 1.0, 1.5, z=2.0)})
    first = outs[0]
    np.testing.assert_allclose(first.ref.eta_d, [0.0, 0.0, 0.2])   # holds where it started
    assert first.z_d == 1.0 and first.holding
    np.testing.assert_allclose(outs[-1].ref.eta_d, [2.0, 1.0, 1.5], atol=1e-3)
    assert outs[-1].z_d == 2.0
    e = np.array([o.ref.eta_d for o in outs])
    v = np.array([o.ref.eta_d_s for o in outs])
    np.testing.assert_allclose(np.diff(e, axis=0)[:-1], DT * v[1:-1], atol=1e-12)
    assert np.max(np.hypot(v[:, 0], v[:, 1])) <= 0.25 + 1e-12


def test_a_mode_change_that_overtakes_the_new_path_does_not_resume_the_old_one():
    mg = ModeGuidance(SPEED, mu=0.0)
    mg.set_path(make_path(((0.0, 0.0), (3.0, 0.0))), depth=1.0)
    outs = run(mg, 1500)                                   # the path is done
    mg.set_mode(DP)
    outs += run_from(mg, outs[-1], 50)
    mg.set_mode(MANEUVER)                                   # before the new path arrives
    outs += run_from(mg, outs[-1], 50)
    assert all(o.holding for o in outs[-100:])
    np.testing.assert_allclose(outs[-1].ref.eta_d[:2], [3.0, 0.0], atol=1e-9)


def run_from(mg, out, steps):
    res = []
    for _ in range(steps):
        mg.advance(out, DT)
        out = mg.reference(out.ref.eta_d)
        res.append(out)
    return res


def test_maneuver_before_the_first_path_has_nothing_to_give_dp_holds_the_start():
    mg = ModeGuidance(SPEED, mu=0.0)
    assert not mg.ready
    with pytest.raises(GuidanceError, match="no path"):
        mg.reference(np.zeros(3))
    mg.set_mode(DP)
    assert mg.ready
    out = mg.reference(np.array([1.0, 2.0, 0.3]), z=0.7)
    np.testing.assert_allclose(out.ref.eta_d, [1.0, 2.0, 0.3])
    assert out.z_d == 0.7 and out.ref.v_s == 1.0 and not np.any(out.ref.eta_d_s)


def test_commanded_speed_ramps_the_cruise_speed():
    mg = ModeGuidance(SPEED, mu=0.0)
    mg.set_path(make_path(((0.0, 0.0), (30.0, 0.0))), depth=1.0)
    outs = run(mg, 1500, events={800: lambda g: g.set_speed(0.2)})
    u = np.array([o.u_d for o in outs])
    assert u[790] == pytest.approx(0.5, abs=1e-3) and u[-1] == pytest.approx(0.2, abs=1e-3)
    assert np.max(np.abs(np.diff(u))) <= 0.2 * DT * 1.05
    with pytest.raises(GuidanceError, match="speed"):
        mg.set_speed(float("nan"))


def test_bad_inputs_are_refused():
    mg = ModeGuidance(SPEED, mu=0.0)
    with pytest.raises(GuidanceError, match="mode"):
        mg.set_mode("HOVER")
    with pytest.raises(GuidanceError, match="setpoint"):
        mg.set_setpoint(0.0, float("inf"), 0.0)
    with pytest.raises(GuidanceError, match="dp.omega"):
        DpParams(omega=0.0)
