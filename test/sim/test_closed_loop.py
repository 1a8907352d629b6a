"""The in-process closed loop on the thesis's experiments (ch. 7), checked on what it records."""
import dataclasses
import math

import numpy as np
import pytest

from vortex_sim.closed_loop import run_closed_loop
from vortex_sim.scenario import load_scenario

KI = [2.0, 2.0, 0.5]


@pytest.fixture(scope="module")
def runs(vehicle_module):
    """Each distinct run once per module (the loop is deterministic)."""
    cache = {}

    def get(name, alpha=None, thruster_lag=True, saturate=True, **tuning):
        key = (name, alpha, thruster_lag, saturate, repr(sorted(tuning.items())))
        if key not in cache:
            sc = load_scenario(name)
            if tuning:
                sc = sc.replace_tuning(**tuning)
            if alpha is not None:
                sc = dataclasses.replace(sc, alpha=alpha)
            cache[key] = run_closed_loop(sc, vehicle_module, thruster_lag=thruster_lag,
                                         saturate=saturate)
        return cache[key]
    return get


@pytest.fixture(scope="module")
def vehicle_module():
    from vortex_control.vehicle import load_vehicle
    return load_vehicle()


def check_common(r, vehicle):
    th = vehicle.thrusters
    assert r.t_finish is not None, "the path was not completed"
    assert r.metrics["final_position_error_m"] < 0.05
    assert np.all(r.f_cmd <= th.f_max + 1e-12) and np.all(r.f_cmd >= th.f_min - 1e-12)
    assert np.all(r.f <= th.f_max + 1e-9) and np.all(r.f >= th.f_min - 1e-9)
    assert r.metrics["depth_error_max_m"] < 0.05
    assert np.degrees(np.abs(r.eta[:, 3:5])).max() < 5.0          # roll and pitch held level
    # the path-frame cross-track error and the geometric distance to the path agree
    assert r.metrics["distance_to_path_max_m"] == pytest.approx(r.metrics["cross_track_max_m"], abs=0.03)


@pytest.mark.parametrize("mu", [0.0, 0.02])
def test_path_a_first_tuning(runs, vehicle_module, mu):
    # sec. 7.1.1: u_d,max 0.5, u_dot_d,max 0.2, lambda 0.35; gentle turns are followed closely
    r = runs("path_a", guidance={"mu": mu})
    check_common(r, vehicle_module)
    m = r.metrics
    assert m["cross_track_max_m"] < 0.25
    # the thesis's observation: the heading reference turns too fast at the waypoints
    assert 10.0 < m["heading_error_max_deg"] < 60.0
    L = r.path.total_length
    assert L / 0.5 < m["duration_s"] < 2.0 * L / 0.5


@pytest.mark.parametrize("mu", [0.0, 0.02])
def test_path_b_first_tuning_and_the_thesis_fixes(runs, vehicle_module, mu):
    # sec. 7.1.2: sharp turns at the first tuning follow the path but not the heading ...
    b = runs("path_b", guidance={"mu": mu})
    check_common(b, vehicle_module)
    assert b.metrics["cross_track_max_m"] < 0.6
    assert b.metrics["heading_error_max_deg"] > 45.0
    # ... slowing down at the waypoints, or a larger lambda, fix the heading
    slow = runs("path_b_slow")
    lam = runs("path_b_lambda")
    for r in (slow, lam):
        check_common(r, vehicle_module)
        assert r.metrics["heading_error_max_deg"] < 0.6 * b.metrics["heading_error_max_deg"]
        assert r.metrics["cross_track_max_m"] < 0.5 * b.metrics["cross_track_max_m"]
    assert lam.metrics["heading_error_max_deg"] < 6.0
    assert slow.metrics["duration_s"] > b.metrics["duration_s"]      # it costs time


def test_gradient_update_law_reduces_along_track_error(runs):
    # sec. 7.1.1 "Tuning mu": the unit-tangent gradient law (6.5) removes the along-track lag
    # (the "spatial delay" of p_d behind the vehicle) and with it some cross-track error; shown
    # on the plant heavier than the model, where the lag is largest
    def along(r):
        a = r.along[r.t <= r.t_finish]
        return np.sqrt(np.mean(a ** 2)), abs(a.mean())
    tracking = runs("robustness", guidance={"mu": 0.0})
    gradient = runs("robustness", guidance={"mu": 0.5})
    assert along(gradient)[0] < 0.5 * along(tracking)[0]
    assert along(gradient)[1] < 0.5 * along(tracking)[1]
    assert gradient.metrics["cross_track_rms_m"] < tracking.metrics["cross_track_rms_m"]


def test_robustness_heavier_plant_sec_7_2_2(runs, vehicle_module):
    # sec. 7.2 tuning (u_d,max 0.2, u_dot_d,max 0.05, mu 0.02, lambda 0.8), plant 50 % heavier
    pd = runs("robustness", alpha=0.5, controller={"Ki": [0.0, 0.0, 0.0]})
    pi = runs("robustness", alpha=0.5, controller={"Ki": KI})
    for r in (pd, pi):
        check_common(r, vehicle_module)
        assert r.metrics["cross_track_max_m"] <= 0.25       # thesis: within 0.25 m
        assert r.metrics["heading_error_max_deg"] <= 6.0    # thesis: within about 6 degrees
    # integral action measurably reduces the error the model error leaves
    assert pi.metrics["cross_track_rms_m"] < 0.5 * pd.metrics["cross_track_rms_m"]
    assert pi.metrics["along_track_max_m"] < 0.8 * pd.metrics["along_track_max_m"]
    nominal = runs("robustness", alpha=0.0, controller={"Ki": [0.0, 0.0, 0.0]})
    assert nominal.metrics["cross_track_rms_m"] < pd.metrics["cross_track_rms_m"]


def yaw_acceleration_rms(r):
    follow = r.t <= r.t_finish
    return float(np.sqrt(np.mean(np.gradient(r.nu[follow, 5], r.t[follow]) ** 2)))


def test_robustness_lighter_plant_sec_7_2_3(runs, vehicle_module):
    # plant 50 % lighter than the model: equivalent to aggressive tuning, more oscillatory
    light = runs("robustness", alpha=-0.5, controller={"Ki": [0.0, 0.0, 0.0]})
    light_i = runs("robustness", alpha=-0.5, controller={"Ki": KI})
    heavy = runs("robustness", alpha=0.5, controller={"Ki": [0.0, 0.0, 0.0]})
    for r in (light, light_i):
        check_common(r, vehicle_module)
        assert r.metrics["cross_track_max_m"] <= 0.25
    assert yaw_acceleration_rms(light) > 1.5 * yaw_acceleration_rms(heavy)
    assert light.metrics["heading_error_max_deg"] > heavy.metrics["heading_error_max_deg"]
    # integral action does not damp the oscillation (thesis: it made it worse)
    assert yaw_acceleration_rms(light_i) > 0.95 * yaw_acceleration_rms(light)


def test_lyapunov_decreases_in_the_full_loop_from_an_offset_start(vehicle_module):
    # nominal model, no thruster lag or saturation (and no lag compensation): V2 of sec. 6.4
    # decreases at every control step until it reaches round-off level
    sc = load_scenario("robustness")
    sc = dataclasses.replace(sc, alpha=0.0, eta0=np.array([0.0, 1.0, 1.0, 0.0, 0.0, 0.5]),
                             duration=30.0).replace_tuning(controller={"lag_compensation_s": 0.0})
    r = run_closed_loop(sc, vehicle_module, thruster_lag=False, saturate=False)
    V = r.V2
    k = int(np.argmax(V < 1e-9 * V[0]))       # first step at round-off level
    assert k > 100
    assert np.all(np.diff(V[:k + 1]) < 0.0)   # strictly decreasing all the way there
    assert V[k:].max() < 1e-6 * V[0]          # and it stays there (the path is followed exactly)


@pytest.mark.parametrize("bias, bias_slow, period, factor", [
    ([0.0, 4.0, 0.0, 0.0, 0.0, 0.0], [0.0] * 6, 0.0, 0.2),                  # a current-like 4 N push
    # slowly varying (2 +- 2 N, 200 s period): integral action lags it, so less is left to win
    ([0.0, 2.0, 0.0, 0.0, 0.0, 0.0], [0.0, 2.0, 0.0, 0.0, 0.0, 0.0], 200.0, 0.5),
])
def test_integral_action_removes_a_bias(vehicle_module, bias, bias_slow, period, factor):
    # a sway bias leaves a cross-track offset with PD only; integral action (6.21) removes it
    sc = load_scenario("robustness")
    sc = dataclasses.replace(sc, alpha=0.0, bias=np.array(bias), bias_slow=np.array(bias_slow),
                             bias_period=period)
    pd = run_closed_loop(sc.replace_tuning(controller={"Ki": [0.0, 0.0, 0.0]}), vehicle_module)
    pi = run_closed_loop(sc.replace_tuning(controller={"Ki": KI}), vehicle_module)
    late = lambda r: np.abs(r.cross[(r.t > 60) & (r.t <= r.t_finish)]).mean()  # noqa: E731
    assert late(pd) > 0.02                  # PD: an offset of order b / K2
    assert late(pi) < factor * late(pd)


def test_deterministic(vehicle_module):
    sc = dataclasses.replace(load_scenario("path_a"), duration=10.0)
    a = run_closed_loop(sc, vehicle_module)
    b = run_closed_loop(sc, vehicle_module)
    np.testing.assert_array_equal(a.eta, b.eta)
    np.testing.assert_array_equal(a.f, b.f)


def test_lag_compensation_helps_heading(runs):
    on = runs("robustness", alpha=0.5)
    off = runs("robustness", alpha=0.5, controller={"lag_compensation_s": 0.0})
    assert on.metrics["heading_error_max_deg"] < 0.75 * off.metrics["heading_error_max_deg"]
    assert math.isfinite(off.metrics["duration_s"])


def test_no_saturation_removes_the_bounds(runs, vehicle_module):
    # --no-saturation: neither the allocator nor the plant bounds the forces any more
    th = vehicle_module.thrusters
    sat = runs("path_b")
    free = runs("path_b", saturate=False)
    assert sat.saturated.any() and np.abs(sat.f_cmd).max() <= th.f_max.max() + 1e-12
    assert np.abs(free.f_cmd).max() > 3.0 * th.f_max.max()
    assert (free.f > th.f_max + 1.0).any() and (free.f < th.f_min - 1.0).any()  # the plant made them
    np.testing.assert_allclose(free.tau_achieved, free.tau, atol=1e-9)          # tau = T T^+ tau
    assert not free.saturated.any() and free.metrics["saturated_fraction"] == 0.0
    assert free.metrics["cross_track_max_m"] < 0.5 * sat.metrics["cross_track_max_m"]


def test_scenario_thruster_time_constant(vehicle_module):
    # the scenario's time constant reaches the plant: 0 is the same run as no lag, bit for bit
    sc = dataclasses.replace(load_scenario("path_a"), duration=8.0)
    no_lag = run_closed_loop(sc, vehicle_module, thruster_lag=False)
    zero = run_closed_loop(dataclasses.replace(sc, thruster_time_constant=0.0), vehicle_module)
    np.testing.assert_array_equal(zero.eta, no_lag.eta)
    slow = run_closed_loop(dataclasses.replace(sc, thruster_time_constant=1.0), vehicle_module)
    # with a 1 s lag the actual force trails the command as a first-order lag does: f' = (u - f)/T
    df = np.diff(slow.f, axis=0) / sc.tuning.dt
    np.testing.assert_allclose(df, (slow.f_cmd[:-1] - slow.f[:-1]) / 1.0, atol=0.05 * np.abs(df).max())
    assert not np.array_equal(slow.eta, run_closed_loop(sc, vehicle_module).eta)


def test_full_stop_at_the_waypoints_holds_zero_speed_for_the_dwell(runs, vehicle_module):
    # sec. 7.1.2 "stopping ... at path segment transitions": transition_speed_fraction 0 with a
    # dwell of 3 s on path B (u_d,max 0.5, u_dot_d,max 0.1, mu 0.03 as in the thesis)
    dwell, dt = 3.0, 0.02
    r = runs("path_b_stop")
    assert (r.scenario.tuning.speed.transition_speed_fraction, r.scenario.tuning.speed.dwell_s) == (0.0, dwell)
    check_common(r, vehicle_module)
    wp = r.scenario.waypoints
    for k in range(1, len(wp) - 1):
        held = np.flatnonzero((r.s == k) & (r.u_d == 0.0))
        assert np.all(np.diff(held) == 1)                         # one contiguous hold ...
        assert len(held) * dt == pytest.approx(dwell + dt, abs=dt)  # ... for the dwell time
        np.testing.assert_allclose(r.eta_d[held, :2], np.tile(wp[k], (len(held), 1)), atol=1e-9)
        end = held[-1]                                            # the vehicle came to rest there
        assert np.hypot(*r.nu[end, :2]) < 0.005
        assert np.linalg.norm(r.eta[end, :2] - wp[k]) < 0.01
        assert 0.0 < r.u_d[end + 1] <= 0.1 * dt and r.u_d[end + 30] > 0.01  # then sets off from rest
    fast = runs("path_b")
    assert r.metrics["heading_error_max_deg"] < 0.1 * fast.metrics["heading_error_max_deg"]
    assert r.metrics["duration_s"] > fast.metrics["duration_s"] + 3 * dwell


def test_no_extra_turns_on_a_random_walk(vehicle_module):
    # 20 random waypoints at the first tuning: the heading reference turns faster than the
    # thrusters can follow at the sharp ones. The vehicle may fall behind, but it must not make a
    # full turn the path does not make (the lead filter acting on unattainable wrenches did:
    # one extra turn on this walk). Oracle: the unwrapped headings of vehicle and reference.
    rng = np.random.default_rng(1)
    wp = np.vstack([[0.0, 0.0], np.cumsum(rng.uniform(-5.0, 5.0, (19, 2)), axis=0)])
    sc = dataclasses.replace(load_scenario("path_a"), waypoints=wp, duration=400.0,
                             eta0=np.array([0.0, 0.0, 1.0, 0.0, 0.0, math.atan2(*(wp[1] - wp[0])[::-1])]))
    for lag in (0.4, 0.0):
        r = run_closed_loop(sc.replace_tuning(controller={"lag_compensation_s": lag}), vehicle_module)
        assert r.t_finish is not None
        turns = (np.unwrap(r.eta[:, 5]) - r.eta_d[:, 2]) / (2 * math.pi)
        assert abs(turns[-1] - turns[0]) < 0.1, lag
