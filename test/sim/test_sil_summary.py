"""vortex_sim.sil_summary: what makes a run incomplete and who is blamed for a stall, from the
per-node counters of a run (hand-written counters here: the oracle is the count itself)."""
from __future__ import annotations

from pathlib import Path

from vortex_sim.sil import SilResult
from vortex_sim.sil_summary import blame_stall, run_problems

NODES = ["recorder", "waypoint_source", "path_generator", "guidance", "controller",
         "thrust_allocator", "simulator"]
NS = 1_000_000_000


def whole_stats(steps: int = 100) -> dict[str, dict]:
    chain = {"guidance": "/guidance/reference", "controller": "/control/wrench",
             "thrust_allocator": "/thrusters/forces"}
    st = {n: {"published": {}, "answered": 0, "last_answered_ns": None} for n in NODES}
    for n, topic in chain.items():
        st[n].update(published={topic: steps}, answered=steps,
                     last_answered_ns=(steps - 1) * 20_000_000)
    st["simulator"].update(published={"/odometry": steps}, steps=steps,
                           last_sent_ns=(steps - 1) * 20_000_000)
    st["thrust_allocator"]["watchdog_trips"] = 0
    st["recorder"]["recorded"] = {"/odometry": steps, "/guidance/reference": steps,
                                  "/control/wrench": steps, "/thrusters/forces": steps}
    return st


def result(stats) -> SilResult:
    return SilResult(exit_code=0, failed=None, reason="", stats=stats, bag=Path("x.mcap"),
                     wall_s=1.0, run_dir=Path("."))


def test_a_whole_run_has_no_problems():
    assert run_problems(result(whole_stats()), lockstep=True, expected=NODES) == []


def test_messages_missing_from_the_bag_are_named_with_their_counts():
    st = whole_stats()
    st["recorder"]["recorded"]["/control/wrench"] = 61
    (p,) = run_problems(result(st), lockstep=True, expected=NODES)
    assert "/control/wrench 61 of 100" in p


def test_unanswered_steps_watchdog_zeros_and_missing_counters_are_named():
    st = whole_stats()
    st["controller"]["answered"] = 97
    st["thrust_allocator"]["watchdog_trips"] = 2
    del st["path_generator"]
    problems = run_problems(result(st), lockstep=True, expected=NODES)
    assert any("no counters from path_generator" in p for p in problems)
    assert any("the controller answered 97 of 100 steps" in p for p in problems)
    assert any("watchdog commanded zero thrust 2 times" in p for p in problems)
    # in real time the chain may skip steps (newest pairing), the watchdog may trip
    assert run_problems(result(st), lockstep=False, expected=NODES) == [problems[0]]


def test_steps_an_odometry_outage_withheld_are_not_missing():
    st = whole_stats()
    for n in ("guidance", "controller", "thrust_allocator"):
        st[n]["answered"] = 70                       # 30 steps without odometry
    st["simulator"]["steps_without_odometry"] = 30
    st["thrust_allocator"]["watchdog_trips"] = 1     # the zeros the outage asks for
    assert run_problems(result(st), lockstep=True, expected=NODES) == []
    st["controller"]["answered"] = 69                # one more is missing
    (p,) = run_problems(result(st), lockstep=True, expected=NODES)
    assert "the controller answered 69 of 70 steps" in p


def test_a_stall_blames_the_first_node_of_the_chain_that_did_not_answer():
    st = whole_stats()
    sim = dict(st["simulator"], last_sent_ns=100 * 20_000_000)        # step 100 unanswered
    st["guidance"]["last_answered_ns"] = 100 * 20_000_000             # guidance answered it
    node, why = blame_stall(st, sim, set(), NODES)
    assert node == "controller" and "t = 2.00 s" in why and "t = 1.98 s" in why
    node, why = blame_stall(st, sim, {"controller"}, NODES)
    assert node == "controller" and "stopped" in why
    del st["controller"]
    assert blame_stall(st, sim, set(), NODES)[0] == "controller"
    st = whole_stats()
    for n in ("guidance", "controller", "thrust_allocator"):
        st[n]["last_answered_ns"] = 100 * 20_000_000
    node, why = blame_stall(st, sim, set(), NODES)
    assert node == "simulator" and "did not reach the simulator" in why


def test_the_summary_says_when_the_path_did_not_finish():
    """A run stopped before the end of the path (--duration) has no finishing time: the summary
    says so instead of "finished after nan s"."""
    import math
    from vortex_sim.scenario import load_scenario
    from vortex_sim.sil_summary import format_summary
    keys = ("cross_track_max_m", "cross_track_rms_m", "along_track_max_m",
            "heading_error_max_deg", "heading_error_rms_deg", "depth_error_max_m",
            "max_thruster_force_N", "saturated_fraction")
    metrics = dict.fromkeys(keys, 0.0)
    sc = load_scenario("path_b")
    stopped = format_summary(sc, result(whole_stats()), dict(metrics, duration_s=math.nan,
                                                             final_position_error_m=11.7),
                             composed=True, real_time=True)
    assert "path not finished when the run stopped" in stopped and "11.700 m" in stopped
    assert "nan" not in stopped
    done = format_summary(sc, result(whole_stats()), dict(metrics, duration_s=62.6,
                                                          final_position_error_m=0.0),
                          composed=True, real_time=False)
    assert "path finished after 62.6 s; final position error 0.000 m" in done


def test_a_contact_is_meant_only_for_the_first_buoy_of_a_touch_task():
    """Issue 17, item 5: what counts as a collision. Hand-built approaches (the oracle is the
    rule itself): the first buoy reached while the mission is in a TouchBuoys task is meant;
    the other buoy, a buoy outside the task, any other object and an obstacle are not; a route
    (no task windows) is meant to touch nothing."""
    from vortex_sim.bag_metrics import MissionRun
    from vortex_sim.sil_summary import approaches_json, format_approaches, unmeant_contacts
    from vortex_sim.world import Approach
    buoy_1 = Approach("buoy_1", "buoy", 0.0, 92.8, True, 92.8)
    buoy_2 = Approach("buoy_2", "buoy", 0.0, 95.0, True, 95.0)
    gate = Approach("gate", "gate", 0.0, 33.5, False, 33.5)
    board = Approach("torpedo_board", "torpedo_board", 0.95, 243.9, False, None)
    diver = Approach("diver", "obstacle", 0.0, 40.0, False, 40.0)
    run = MissionRun(states=[(0.0, "Idle"), (2.0, "EnterGate/SetDepth"),
                             (60.0, "TouchBuoys/SetDepth"), (93.0, "TouchBuoys/Touch"),
                             (94.0, "Transition1/SetDepth"), (300.0, "MissionComplete")],
                     risk=[], modes=[])
    windows = run.task_windows(["TouchBuoys"])
    assert windows == [(60.0, 94.0)]
    assert unmeant_contacts([buoy_1, board], windows) == []
    assert unmeant_contacts([buoy_2, buoy_1, board], windows + [(94.5, 96.0)]) == []
    assert unmeant_contacts([buoy_1, buoy_2, gate, board, diver], windows) == [gate, diver,
                                                                                buoy_2]
    assert unmeant_contacts([buoy_1, board], []) == [buoy_1]       # a route touches nothing
    assert unmeant_contacts([buoy_1, gate], None) == [gate]        # no mission known: old rule
    lines = format_approaches([buoy_1, buoy_2, gate, board], [gate, buoy_2])
    assert "buoy_1 touched at 92.8 s" in lines[1] and "buoy_2 COLLISION at 95.0 s" in lines[1]
    assert lines[-1] == "  collision: yes, with gate, buoy_2"
    js = approaches_json([buoy_1, buoy_2], [buoy_2])
    assert js["buoy_1"]["touched"] and not js["buoy_1"]["collision"]
    assert js["buoy_2"]["collision"] and not js["buoy_2"]["touched"]
