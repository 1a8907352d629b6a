"""The full mission in the in-process loop (vortex_sim/mission_loop.py): supervisor, guidance,
control, allocation and the 6-DOF plant in the RoboSub worlds with simulated perception. The
same statements as the SIL tests (test_supervisor_sil.py), seconds instead of a minute each."""
from __future__ import annotations

import numpy as np
import pytest


from conftest import REPO
from missionutil import approaches, edited_mission, gave_way, in_zone, left_buoy, passed_through
from vortex_common.config import ConfigError
from vortex_sim.mission_loop import run_mission_loop
from vortex_sim.scenario import load_scenario
from vortex_supervisor.mission import MissionManager

SCENARIOS = REPO / "test" / "scenarios"


@pytest.fixture(scope="module", params=["mission_heads", "mission_tails", "mission_layout_b"])
def run(request):
    sc = load_scenario(request.param)
    return sc, run_mission_loop(sc)


def test_the_mission_completes_with_every_task_state_in_order(run):
    sc, r = run
    assert r.outcome == "MissionComplete", r.log[-5:]
    expected = ["Idle"] + [f"{t.name}/{c}" for t in sc.mission.tasks for c in t.commands] \
        + ["MissionComplete"]
    assert [s for _, s in r.states] == expected
    assert r.eta[-1, 2] < 0.2                                # surfaced in the octagon
    octagon = sc.world.objects_of("octagon")[0]
    assert np.hypot(*(r.eta[-1, :2] - octagon.position[:2])) < 0.5


def test_through_the_small_gate_section_and_the_left_buoy_touched(run):
    sc, r = run
    assert passed_through(sc.world, r.eta, "small")
    assert not passed_through(sc.world, r.eta, "large")
    a = approaches(sc.world, r.t, r.eta)
    marker = sc.world.objects_of("path_marker")[0]
    seen_from = marker.position[:2] + 2.0 * np.array([np.cos(marker.yaw), np.sin(marker.yaw)])
    chosen = left_buoy(sc.world, seen_from)
    assert a[chosen].touched
    assert all(not a[b.name].touched for b in sc.world.objects_of("buoy") if b.name != chosen)
    assert not any(x.collision for x in a.values()), [n for n, x in a.items() if x.collision]


def test_the_loop_is_deterministic():
    sc = load_scenario("mission_tails")
    a = run_mission_loop(sc, stop=lambda m, t: t > 60.0)
    b = run_mission_loop(sc, stop=lambda m, t: t > 60.0)
    np.testing.assert_array_equal(a.eta, b.eta)
    assert a.states == b.states


@pytest.fixture(scope="module")
def obstacle():
    """The whole mission with an obstacle crossing the leg to the octagon, run once for the
    checks and the figure."""
    sc = load_scenario("mission_obstacle")
    return sc, run_mission_loop(sc)


def check_gave_way(sc, r) -> None:
    """The vehicle met the ROV's lane as it crossed and gave way: it held still before the
    lane, crossed it behind the ROV (which had passed the crossing point by more than its
    radius and the hull's), kept more than 1 m from it, and the mission completed."""
    assert r.outcome == "MissionComplete", r.log[-8:]
    w = gave_way(sc.world.obstacles[0], r.t, r.eta, r.nu)
    assert w is not None, "the vehicle never crossed the ROV's leg"
    assert w.behind_m > 1.0 and w.held_s >= 5.0, w
    a = approaches(sc.world, r.t, r.eta)
    assert a["rov"].distance > 1.0 and not a["rov"].collision, a["rov"]
    assert any("giving way at an obstacle's lane: mission paused" in line for line in r.log)


def test_an_obstacle_crossing_ahead_makes_it_give_way_then_the_leg_completes():
    """The leg towards the octagon alone (test/scenarios/octagon_leg_obstacle.yaml): the ROV
    crosses it while the vehicle comes, whatever the tasks before take."""
    sc = load_scenario(SCENARIOS / "octagon_leg_obstacle.yaml")
    check_gave_way(sc, run_mission_loop(sc))


def test_on_the_whole_mission_it_gives_way_to_the_obstacle_and_completes(obstacle):
    """mission_obstacle is timed so that the ROV crosses the leg to the octagon as the vehicle
    comes (its comment says how to time it again when the tasks before take longer)."""
    check_gave_way(*obstacle)


def test_restarted_mission_manager_resumes_from_its_store(tmp_path):
    sc = load_scenario("mission_heads")
    store = tmp_path / "objective.json"
    first = run_mission_loop(sc, store_path=store,
                             stop=lambda m, t: m.state == "TouchBuoys_FollowPath")
    # a new manager from the store goes on with the same vehicle from the same time
    mm = MissionManager(sc.mission, store_path=store, start_delay_s=sc.mission_start_delay,
                        lam=sc.tuning.lam)
    assert mm.resumed and mm.state == "TouchBuoys_FollowPath"
    # (the plant state carries over; guidance and control restart from the held reference)
    from vortex_control.vehicle import load_vehicle
    from vortex_sim.model import PlantParams, VehicleModel
    model = VehicleModel(PlantParams.from_vehicle(load_vehicle()), eta0=first.eta[-1])
    second = run_mission_loop(sc, manager=mm, model=model, t0=float(first.t[-1]))
    assert second.outcome == "MissionComplete"
    assert [s for _, s in second.states][0] == "TouchBuoys/FollowPath"


def short_mission(tmp_path, perception=None, **task_changes):
    """test/scenarios/mission_short.yaml with its mission's tasks edited (task name -> fields)
    and a perception block, loaded."""
    import yaml
    sc = edited_mission(tmp_path, **task_changes)
    if perception is not None:
        sc["perception"] = perception
    (tmp_path / "scenario.yaml").write_text(yaml.safe_dump(sc))
    return load_scenario(tmp_path / "scenario.yaml")


def test_a_lost_target_is_retried_as_the_mission_file_says(tmp_path):
    # the cameras drop out during the approach to the buoy (it starts at about 68 s)
    sc = short_mission(tmp_path, {"dropouts_s": [[69.0, 81.0]]},
                       TouchBuoys={"on_failure": {"retries": 1, "then": "abort"}})
    r = run_mission_loop(sc)
    assert r.outcome == "MissionComplete", r.log[-5:]
    states = [s for _, s in r.states]
    i = states.index("TouchBuoys/FollowPath")
    assert states[i + 1] == "TouchBuoys/SetDepth"              # lost -> retry
    assert "TouchBuoys/Touch" in states[i:]
    assert not any(x.collision for x in approaches(sc.world, r.t, r.eta).values())


def test_a_task_timeout_is_skipped_as_the_mission_file_says(tmp_path):
    sc = short_mission(tmp_path, PathMarker={"timeout_s": 2.0,
                                             "on_failure": {"retries": 0, "then": "skip"}})
    r = run_mission_loop(sc)
    assert r.outcome == "MissionComplete", r.log[-5:]
    states = [s for _, s in r.states]
    assert "PathMarker/FollowPath" not in states               # it timed out before
    after = [s for s in states[states.index("PathMarker/SetDepth"):]
             if not s.startswith("PathMarker/")]
    assert after[0] == "TouchBuoys/SetDepth"                   # skipped to the next task


def test_a_route_scenario_is_not_a_mission():
    with pytest.raises(ConfigError, match="not a mission scenario"):
        run_mission_loop(load_scenario("path_a"))


def test_the_mission_figure_has_every_panel_labelled(tmp_path, obstacle):
    from vortex_sim.mission_plot import mission_figure
    from vortex_sim.plots import save
    sc, r = obstacle
    windows = [(t, t + 5.0) for t, h in r.risk if h] or [(30.0, 35.0)]
    fig = mission_figure(sc.world, r.t, r.eta, r.nu, r.states, r.modes, windows,
                         approaches(sc.world, r.t, r.eta).values(), "test")
    axes = fig.axes
    assert len(axes) == 5
    for ax in axes:
        assert ax.get_xlabel() or ax is not axes[-1]
        assert ax.get_ylabel() or ax.get_yticklabels()
        assert ax.lines or ax.patches or ax.collections
    tasks = [t.get_text() for t in axes[1].get_yticklabels()]
    assert tasks[:2] == ["EnterGate", "PathMarker"]
    out = save(fig, tmp_path / "m.png")
    assert out.stat().st_size > 20_000


@pytest.mark.parametrize("name", ["realistic_a_heads", "realistic_a_tails", "realistic_b_heads",
                                  "realistic_b_tails", "realistic_obstacle"])
def test_with_noisy_perception_the_mission_completes_and_stops_only_for_real_obstacles(name):
    """Position noise 0.15 m, yaw 5 deg, bearing 5 deg, 20 % misses, 2 % false positives per
    frame and class, a 2 s dropout: the world model's case. Every task in order, no collision,
    and a risk handling for each time a real obstacle came into the danger zone, none for
    ghosts (the true obstacles against the track, independently of the supervisor)."""
    sc = load_scenario(f"{SCENARIOS}/{name}.yaml")
    r = run_mission_loop(sc)
    assert r.outcome == "MissionComplete", r.log[-8:]
    expected = ["Idle"] + [f"{t.name}/{c}" for t in sc.mission.tasks for c in t.commands] \
        + ["MissionComplete"]
    got = [s for _, s in r.states]
    order = list(dict.fromkeys(got))                 # first entries (a re-plan repeats some)
    assert order == [s for s in expected if s in order]
    assert all(any(s.startswith(f"{t.name}/") for s in got) for t in sc.mission.tasks)
    a = approaches(sc.world, r.t, r.eta)
    assert not any(x.collision for x in a.values()), [n for n, x in a.items() if x.collision]
    inside = np.array([len(sc.world.obstacles) > 0 and in_zone(r.eta[k], r.obstacles[k])
                       for k in range(len(r.t))])
    handled = [t for t, h in r.risk if h]
    # each risk handling began with a real obstacle at the zone (its detections are noisy: 2.5 m
    # and +-30 deg of the truth), none for a ghost ...
    for t in handled:
        k = int(np.searchsorted(r.t, t))
        assert len(sc.world.obstacles) and in_zone(r.eta[k], r.obstacles[k], 2.5, 30.0), t
    # ... and a real obstacle in the zone was handled, within a second
    if inside.any():
        first = r.t[int(np.argmax(inside))]
        assert any(first - 1.0 <= t <= first + 1.0 for t in handled), (first, handled)
