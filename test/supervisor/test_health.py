"""Health -> behaviour (vortex_supervisor/health.py, docs/health.md): the mission file's health
section, the conditions judged from what the node hears, and each response in the in-process
mission loop with the scenario's injections (a leak, a draining battery, odometry and perception
outages). The same responses in SIL: test_health_sil.py."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import REPO
from scipy.optimize import linprog

from vortex_common.config import ConfigError
from vortex_control.allocation import ThrustAllocator
from vortex_control.vehicle import load_vehicle
from vortex_sim.mission_loop import run_mission_loop
from vortex_sim.scenario import scenario_from_dict
from vortex_sim.sensor_faults import Battery, parse_windows, windows_text
from vortex_supervisor import health as H
from vortex_supervisor.control_mode import ControlModeManager
from vortex_supervisor.mission_file import load_mission, mission_from_dict

SCENARIOS = REPO / "test" / "scenarios"


# ----------------------------------------------------------------------------- the section
def test_without_a_health_section_the_defaults_apply():
    m = load_mission("robosub_2019")
    assert m.health == H.DEFAULT_POLICY
    assert m.health.response(H.LEAK) == H.SURFACE
    assert m.health.response(H.BATTERY_LOW) == H.FINISH_TASK
    assert m.health.response(H.ODOMETRY_STALE) == H.HOLD_THEN_ABORT


def _mission(health):
    data = yaml.safe_load((SCENARIOS / "short_mission.yaml").read_text())
    data["health"] = health
    return mission_from_dict(data, "m.yaml")


def test_a_health_section_sets_responses_and_thresholds():
    m = _mission({"leak": "abort", "battery_below_percent": 30.0,
                  "odometry_stale": {"response": "hold", "after_s": 0.5},
                  "needs": {"surge_N": 5.0}})
    p = m.health
    assert p.response(H.LEAK) == H.ABORT
    assert p.specs[H.ODOMETRY_STALE] == H.ConditionSpec(H.HOLD, after_s=0.5, hold_s=10.0)
    assert p.battery_below_percent == 30.0
    assert p.needs["surge_N"] == 5.0 and p.needs["heave_N"] == H.DEFAULT_NEEDS["heave_N"]
    assert p.response(H.THRUSTER_LOST) == H.CONTINUE_IF_CAPABLE      # not given: the default


@pytest.mark.parametrize("health, message", [
    ({"leek": "surface"}, "m.yaml: health: unknown field 'leek'"),
    ({"leak": "swim"}, "m.yaml: health.leak.response: expected one of"),
    ({"leak": "continue_if_capable"}, "continue_if_capable is for thruster_lost only"),
    ({"leak": {"response": "surface", "after_s": 1.0}}, "health.leak.after_s: only for"),
    ({"odometry_stale": {"after_s": -1.0}}, "health.odometry_stale.after_s: must be in"),
    ({"needs": {"roll_Nm": 1.0}}, "health.needs: unknown field 'roll_Nm'"),
    ({"battery_below_percent": 120.0}, "health.battery_below_percent: must be in"),
    (["leak"], "health: expected a mapping"),
])
def test_a_bad_health_section_is_refused_naming_the_field(health, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(")):
        _mission(health)


# ----------------------------------------------------------------------------- the monitor
def test_the_conditions_and_their_reasons():
    mon = H.HealthMonitor()
    assert mon.assess(H.HealthInputs()) == {}
    assert mon.assess(H.HealthInputs(leak=False, battery_percent=50.0, odometry_age_s=0.5,
                                     perception_age_s=1.9, risk_age_s=0.9)) == {}
    got = mon.assess(H.HealthInputs(battery_percent=19.0, odometry_age_s=1.2,
                                    perception_age_s=math.inf, risk_age_s=1.5))
    assert got == {H.BATTERY_LOW: "battery at 19 % (below 20 %)",
                   H.ODOMETRY_STALE: "no odometry for 1.2 s",
                   H.PERCEPTION_SILENT: "no perception yet",
                   H.RISK_MANAGER_SILENT: "no risk manager for 1.5 s"}


def test_a_leak_and_a_low_battery_latch_the_stale_streams_clear():
    mon = H.HealthMonitor(H.HealthPolicy(specs=H.DEFAULT_SPECS, battery_below_v=14.0))
    mon.assess(H.HealthInputs(leak=True, battery_v=13.9, odometry_age_s=3.0))
    got = mon.assess(H.HealthInputs(leak=False, battery_v=14.5, odometry_age_s=0.0))
    assert set(got) == {H.LEAK, H.BATTERY_LOW}
    assert got[H.BATTERY_LOW] == "battery at 13.90 V (below 14 V)"


def max_surge_lp(thrusters, health, way: float) -> float:
    """The largest pure surge force [N] forwards (``way`` 1) or backwards (-1) the thrusters
    attain with ``health``: a linear programme (the oracle of the allocator's reach)."""
    T = thrusters.T
    lo, hi = thrusters.f_min * health, thrusters.f_max * health
    # max X s.t. T f = way X e_1: variables (f, X), minimise -X
    A = np.hstack([T, -way * np.eye(T.shape[0])[:, :1]])
    res = linprog(np.r_[np.zeros(T.shape[1]), -1.0], A_eq=A, b_eq=np.zeros(T.shape[0]),
                  bounds=[(a, b) for a, b in zip(lo, hi)] + [(0.0, None)])
    assert res.success
    return float(-res.fun)


@pytest.mark.parametrize("dead, capable", [([3], True), ([0, 1, 2, 3], False)])
def test_a_lost_thruster_goes_on_only_while_the_rest_reach_the_needs(dead, capable):
    thrusters = load_vehicle().thrusters
    health = np.ones(thrusters.T.shape[1])
    health[dead] = 0.0
    alloc = ThrustAllocator.from_params(thrusters).with_health(health)
    reach = H.reach_of(*alloc.max_wrench())
    # the allocator's surge reach is the linear programmes' (the weaker way)
    lp = min(max_surge_lp(thrusters, health, 1.0), max_surge_lp(thrusters, health, -1.0))
    np.testing.assert_allclose(reach[0], lp, rtol=1e-6, atol=1e-6)
    mon = H.HealthMonitor()
    h = H.HealthInputs(thruster_health=health, reach=reach)
    got = mon.assess(h)
    assert got[H.THRUSTER_LOST].startswith(f"thruster {dead[0]} failed")
    assert mon.response(H.THRUSTER_LOST, h) == (H.REPORT if capable else H.SURFACE)
    assert ("short of the mission's needs" in got[H.THRUSTER_LOST]) is not capable


def test_a_silent_risk_manager_counts_as_a_risk_in_the_control_mode():
    cm = ControlModeManager(risk_timeout_s=1.0)
    cm.heartbeat(0.0)
    cm.update(request="MANEUVER")
    assert cm.watch(0.9) == "MANEUVER"
    assert cm.watch(1.2) == "RISK_DP" and cm.risk_silent
    cm.heartbeat(1.3)
    assert cm.watch(1.35) == "MANEUVER"
    # an evasion (DP to a setpoint out of the way) goes on during it, as during a risk
    assert cm.watch(3.0) == "RISK_DP"
    assert cm.update(request="EVADE") == "DP"
    # late in wall time is not silent: nothing for less than the floor of wall time
    late = ControlModeManager(risk_timeout_s=1.0, min_quiet_wall_s=0.5)
    late.heartbeat(0.0)
    late.update(request="MANEUVER")
    assert late.watch(5.0, quiet_wall_s=0.4) == "MANEUVER"
    assert late.watch(5.0, quiet_wall_s=0.6) == "RISK_DP"
    # without a timeout nobody watches
    quiet = ControlModeManager()
    quiet.update(request="MANEUVER")
    assert quiet.watch(100.0) == "MANEUVER"


# ----------------------------------------------------------------------------- injections
def test_scenario_injections_are_checked():
    base = yaml.safe_load((SCENARIOS / "mission_short.yaml").read_text())
    src = str(SCENARIOS / "mission_short.yaml")
    sc = scenario_from_dict({**base, "leak_at_s": 5.0, "battery": {"start_percent": 50.0,
                                                                   "drain_percent_per_min": 6.0},
                             "odometry_outages_s": [[1.0, 2.0]]}, src)
    f = sc.sensor_faults
    assert not f.leak(4.9) and f.leak(5.0)
    assert f.battery.percent(60.0) == pytest.approx(44.0)
    assert f.battery.voltage(0.0) == pytest.approx(13.2 + 3.6 * 0.5)
    assert f.odometry_out(1.5) and not f.odometry_out(2.0)
    for bad, msg in [({"leak_at_s": -1.0}, "leak_at_s"),
                     ({"battery": {"full_v": 10.0}}, "battery.full_v: must be above empty_v"),
                     ({"battery": {"amps": 3}}, "battery: unknown field 'amps'"),
                     ({"odometry_outages_s": [[3.0, 2.0]]}, "odometry_outages_s\\[0\\]: end")]:
        with pytest.raises(ConfigError, match=msg):
            scenario_from_dict({**base, **bad}, src)
    path = yaml.safe_load((Path(src).parents[1] / "scenarios" / "short.yaml").read_text())
    with pytest.raises(ConfigError, match="leak_at_s: only with a mission"):
        scenario_from_dict({**path, "leak_at_s": 3.0}, str(SCENARIOS / "short.yaml"))
    assert parse_windows(windows_text(((1.0, 2.5), (3.0, 4.0)))) == ((1.0, 2.5), (3.0, 4.0))
    assert Battery(start_percent=10.0, drain_percent_per_min=60.0).percent(60.0) == 0.0


def short(**faults):
    data = yaml.safe_load((SCENARIOS / "mission_short.yaml").read_text())
    data.update(faults)
    return scenario_from_dict(data, str(SCENARIOS / "mission_short.yaml"))


def speed(r):
    return np.hypot(r.nu[:, 0], r.nu[:, 1])


@pytest.mark.slow
def test_a_leak_surfaces_at_once_and_the_mission_fails_naming_it():
    r = run_mission_loop(short(leak_at_s=30.0))
    states = [s for _, s in r.states]
    assert states[-2:] == ["Aborting/Surface", "MissionFailed: leak: water in the hull (leak "
                                               "sensor)"]
    assert states[-3] == "EnterGate/FollowPath"
    t_surface = dict((s, t) for t, s in r.states)["Aborting/Surface"]
    assert 30.0 <= t_surface <= 30.1
    assert r.eta[r.t < 30.0][-1, 2] > 1.0 and r.eta[-1, 2] < 0.2


@pytest.mark.slow
def test_a_low_battery_finishes_the_task_then_surfaces():
    # 25 % draining 6 %/min: below 20 % at 50 s, during PathMarker (40 s to 62 s)
    r = run_mission_loop(short(battery={"start_percent": 25.0, "drain_percent_per_min": 6.0}))
    states = [s for _, s in r.states]
    i = states.index("Aborting/Surface")
    assert states[i - 1] == "PathMarker/FollowPath"            # the task ran to its end
    assert not any(s.startswith("TouchBuoys/") for s in states)
    assert states[-1] == "MissionFailed: battery_low: battery at 20 % (below 20 %)"
    t_low = 50.0
    assert r.states[i][0] > t_low + 5.0                         # not at once
    assert r.eta[-1, 2] < 0.2


@pytest.fixture(scope="module")
def outage():
    """Odometry gone for 6 s in the gate's FollowPath (30 s .. 36 s)."""
    return run_mission_loop(short(odometry_outages_s=[[30.0, 36.0]]), stop=lambda m, t: t > 60.0)


@pytest.mark.slow
def test_stale_odometry_holds_the_mission_and_the_vehicle(outage):
    r = outage
    # held: no state change while the odometry is out; the vehicle stopped (DP) within the
    # detection time (1 s) and the stop ramp
    assert not [s for t, s in r.states if 30.0 < t < 36.0]
    assert speed(r)[(r.t > 29.0) & (r.t < 30.0)].min() > 0.2
    assert speed(r)[(r.t > 35.0) & (r.t < 36.0)].max() < 0.05
    assert any("health: odometry_stale: no odometry for 1.1 s -> hold_then_abort" == line
               for line in r.log)
    # the mission state's text says the hold, from its start (1 s of no odometry) to its end
    (t0, held), (t1, over) = [h for h in r.holds if 29.0 < h[0] < 38.0]
    assert held == "odometry_stale" and over == ""
    assert 30.9 <= t0 <= 31.3 and 36.0 <= t1 <= 36.3, r.holds
    # and it goes on once the odometry is back (the stopped path planned again)
    after = [s for t, s in r.states if t >= 36.0]
    assert after[:2] == ["EnterGate/GeneratePath", "EnterGate/FollowPath"]


@pytest.mark.slow
def test_odometry_that_stays_stale_aborts_after_the_hold():
    r = run_mission_loop(short(odometry_outages_s=[[30.0, 60.0]]), stop=lambda m, t: m.done)
    t = dict((s, t) for t, s in r.states)
    spec = H.DEFAULT_SPECS[H.ODOMETRY_STALE]
    # stale after after_s, held hold_s, then the abort: hold, surface, failed naming it
    assert t["Aborting/Hold"] == pytest.approx(30.0 + spec.after_s + spec.hold_s, abs=0.2)
    assert r.states[-1][1].startswith("MissionFailed: odometry_stale: no odometry for 11.")
    assert r.states[-1][1].endswith(f"(held {spec.hold_s:g} s)")
    assert r.eta[-1, 2] < 0.2


@pytest.mark.slow
def test_silent_perception_counts_as_a_risk_and_the_mission_goes_on_after():
    r = run_mission_loop(short(perception_outages_s=[[30.0, 35.0]]), stop=lambda m, t: t > 60.0)
    # the risk manager hears nothing either: RISK_DP within its timeout, on the path
    risk_dp = [t for t, m in r.modes if m == "RISK_DP"]
    assert risk_dp and 30.0 < risk_dp[0] <= 31.2
    assert speed(r)[(r.t > 33.5) & (r.t < 35.0)].max() < 0.05
    assert any(line.startswith("health: perception_silent: no perception for 2.")
               for line in r.log)
    # back: the risk manager starts with a risk (it saw nothing meanwhile), the mission goes on
    assert any(line.startswith("no frame judged for 5.") for line in r.log)
    assert "MANEUVER" in [m for t, m in r.modes if t > 35.0]
    assert any(t > 35.0 for t, _s in r.states)
