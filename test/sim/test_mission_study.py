"""The mission study (vortex_sim/mission_study.py through vortex-study): a handful of runs of
generated courses x presets x coin flips, each recorded with its outcome, collisions, closest
approaches, risk handlings, retries and mission time, equal to the same scenario run alone
and measured independently (test/missionutil.py); the table and the failed runs' commands in
the results section; one run repeated by label; mistakes are one line."""
import json
import math

import numpy as np
import pytest
import yaml

from missionutil import approaches
from vortex_sim.mission_loop import run_mission_loop
from vortex_sim.mission_study import GOALS, document_section, summary, task_times
from vortex_sim.results import keep_missions, replace_section
from vortex_sim.scenario import load_scenario
from vortex_sim.study import main



def study_file(tmp_path, courses, duration=150.0):
    doc = {"name": "few", "experiments": [{
        "name": "courses", "scenario": "mission_generated", "defaults": {"duration_s": duration},
        "courses": courses}]}
    p = tmp_path / "few.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


# (slow: the loader generates and checks each of the study's courses, as test_study.py's
# test_every_shipped_study_loads does with the same file, shared through the fixture)
@pytest.mark.slow
def test_the_shipped_study_has_at_least_200_runs_of_every_combination(shipped_study):
    _, _, specs = shipped_study("missions.yaml")
    assert len(specs) >= 200
    combos = {(s.params["course"], s.params["preset"], s.params["coin_flip"]) for s in specs}
    assert len(combos) == len(specs)
    assert {s.params["preset"] for s in specs} == set(GOALS)
    assert {s.params["coin_flip"] for s in specs} == {"heads", "tails"}
    s = specs[0]
    assert s.scenario["world"] == f"generated:{s.params['course']}"
    assert s.scenario["perception"] == {"preset": s.params["preset"], "seed": s.params["course"]}
    # the written scenario says which run it is, not the base scenario's course 1
    last = specs[-1]
    assert last.scenario["description"] == (
        f"the random course of seed {last.params['course']}, coin flip "
        f"{last.params['coin_flip']}, perception preset {last.params['preset']}")


@pytest.mark.slow                       # whole missions, in vortex-study and alone
def test_a_few_runs_recorded_and_measured(tmp_path, capsys):
    # two short runs (150 s: the mission does not end, so both are failures to list)
    p = study_file(tmp_path, {"seeds": [3, 3], "presets": ["none", "harsh"], "coin_flips": ["tails"]})
    out = tmp_path / "out"
    assert main([str(p), "--out", str(out), "--jobs", "2", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "none: 0 of 1 runs succeeded" in text and "harsh: 0 of 1 runs succeeded" in text
    rows = [json.loads((out / "runs" / "courses" / f"3_{pr}_tails.json").read_text())
            for pr in ("none", "harsh")]
    # oracle: the recorded scenario run alone, measured with the tests' own helper
    sc = load_scenario(out / "runs" / "courses" / "3_harsh_tails.yaml")
    assert sc.world.name == "generated_3" and sc.perception.realism.miss_per_m > 0
    r = run_mission_loop(sc)
    m = rows[1]["mission"]
    assert m["outcome"] == "not finished in 150 s" and m["last_state"] == r.outcome
    assert m["risk_handlings"] == sum(1 for _t, on in r.risk if on)
    assert m["retries"] == sum(r.manager.o.attempts.values())
    assert m["mission_time_s"] is None and not m["success"]
    ap = approaches(sc.world, r.t, r.eta)
    for cls, d in m["closest"].items():
        assert d == pytest.approx(min(a.distance for a in ap.values() if a.cls == cls), abs=1e-9)
    assert m["collisions"] == [a.name for a in ap.values() if a.collision]
    # the time in the tasks: from the first task's first state to the run's end, every second
    # in one task (the run did not end: no end state)
    assert sum(m["task_time_s"].values()) == pytest.approx(r.t[-1] - r.states[1][0], abs=0.5)
    assert list(m["task_time_s"]) == list(dict.fromkeys(s.split("/")[0] for _, s in r.states[1:]))
    assert rows[0]["mission"]["closest"] != m["closest"]          # realism changed the run
    npz = np.load(out / "runs" / "courses" / "3_harsh_tails.npz")
    np.testing.assert_array_equal(npz["eta"], r.eta)
    # the section: the table per preset and every failed run with its two commands
    sec = document_section(rows, "few", "out/study/few")
    assert "| none | 1 | **0 %** (0) |" in sec and "| harsh | 1 | **0 %** (0) |" in sec
    assert "100 % none, >= 95 % realistic, >= 80 % harsh, no collision" in sec
    assert "`vortex-study few --run '3 harsh tails'`" in sec
    assert "`vortex-sil --scenario out/study/few/runs/courses/3_harsh_tails.yaml`" in sec
    md = (out / "results.md").read_text()
    assert md.startswith("## The mission study")
    assert "`vortex-study few --run '3 harsh tails'`" in md       # the study's name, not --out's


@pytest.mark.slow                       # a whole mission
def test_a_complete_run_counts_as_a_success_and_one_run_repeats_by_label(tmp_path, capsys):
    p = study_file(tmp_path, {"seeds": [3, 3], "presets": ["none"], "coin_flips": ["heads"]},
                   duration=600.0)
    out = tmp_path / "out"
    assert main([str(p), "--out", str(out), "--run", "3 none heads", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "courses: 3 none heads: MissionComplete" in text
    assert f"vortex-sil --scenario {out}/runs/courses/3_none_heads.yaml" in text
    row = json.loads((out / "runs" / "courses" / "3_none_heads.json").read_text())
    m = row["mission"]
    assert m["success"] and row["success"] and not m["collisions"]
    assert m["touched"] and all(b.startswith("buoy") for b in m["touched"])  # touches, not collisions
    assert 200.0 < m["mission_time_s"] < m["sim_s"]
    s = summary([row])
    assert s[0]["rate"] == 1.0 and s[0]["complete"] == 1 and s[0]["collided"] == 0
    # the scenario file is one vortex-sil takes: checked, world and mission named
    sc = load_scenario(out / "runs" / "courses" / "3_none_heads.yaml")
    assert sc.mission is not None and sc.world.name == "generated_3"


def test_replace_section_keeps_the_rest():
    text = "# R\n\n## A\n\na\n\n## The mission study\n\nold\n\n## Z\n\nz\n"
    new = replace_section(text, "## The mission study", "## The mission study\n\nnew\n")
    assert new == "# R\n\n## A\n\na\n\n## The mission study\n\nnew\n\n## Z\n\nz\n"
    assert replace_section("# R\n", "## M", "## M\n\nm\n") == "# R\n\n## M\n\nm\n"


def test_the_chapter_7_part_keeps_the_mission_study_and_the_sections_after_it():
    old = "# R\n\n## A\n\nold a\n\n## The mission study\n\nm\n\n## Why missions still fail\n\nw\n"
    assert keep_missions("# R\n\n## A\n\nnew a\n", old) == \
        "# R\n\n## A\n\nnew a\n\n## The mission study\n\nm\n\n## Why missions still fail\n\nw\n"
    assert keep_missions("# R\n\n## A\n\nnew a\n", "# R\n") == "# R\n\n## A\n\nnew a\n"


@pytest.mark.parametrize("courses, message", [
    ({"seeds": [5]}, "courses.seeds: expected [first, last]"),
    ({"seeds": [1, 2], "presets": ["foggy"]}, "courses.presets: expected a list of none"),
    ({"seeds": [1, 2], "coin_flips": ["edge"]}, "courses.coin_flips"),
    ({"seeds": [1, 2], "colour": 1}, "courses.colour: unknown field"),
    ({"seeds": [-1, 2]}, "courses.seeds"),
])
def test_bad_courses_block_one_line_exit_2(tmp_path, capsys, courses, message):
    p = study_file(tmp_path, courses)
    assert main([str(p), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("vortex-study: error:") and message in err[0], err


def test_an_unknown_run_label_is_refused(tmp_path, capsys):
    p = study_file(tmp_path, {"seeds": [1, 1]})
    assert main([str(p), "--run", "9 none heads", "--quiet"]) == 2
    assert "--run '9 none heads': no run of that label" in capsys.readouterr().err


def test_a_run_that_raises_is_a_failed_run_and_the_study_goes_on(tmp_path, capsys, monkeypatch):
    # a fault of the code under study (here: the loop raising, as a path the path generator
    # refused once did) fails its run, named, and the other runs are still made
    import vortex_sim.mission_loop as loop
    from vortex_guidance.path import PathError
    def flaky(scenario, *a, **k):
        raise PathError("waypoint 1 (0, 0): the tangent p' of segment 0 vanishes")
    monkeypatch.setattr(loop, "run_mission_loop", flaky)
    p = study_file(tmp_path, {"seeds": [3, 4], "presets": ["none"], "coin_flips": ["heads"]})
    out = tmp_path / "out"
    # (the runs' worker processes are forked: they run the patched loop)
    assert main([str(p), "--out", str(out), "--jobs", "1", "--quiet"]) == 0
    for seed in (3, 4):
        m = json.loads((out / "runs" / "courses" / f"{seed}_none_heads.json").read_text())["mission"]
        assert not m["success"] and m["last_state"] == "error"
        assert m["outcome"].startswith("error: PathError: waypoint 1")
    assert "none: 0 of 2 runs succeeded" in capsys.readouterr().out


class _Lap:
    """A moving obstacle on a straight line at 1 m/s: (3, -10 + t, 1) in odom [m]."""

    name = "diver"

    def state(self, t: float) -> np.ndarray:
        return np.array([3.0, -10.0 + t, 1.0, math.pi / 2])


class _Beside:
    """A moving obstacle that stays 35 deg to the right of a vehicle heading north (outside
    the camera's +-20 deg), 4 m away."""

    name = "rov"

    def state(self, t: float) -> np.ndarray:
        a = math.radians(35.0)
        return np.array([4.0 * math.cos(a), 4.0 * math.sin(a), 1.0, 0.0])


def test_an_obstacle_hit_is_classed_by_when_the_camera_last_saw_it():
    from types import SimpleNamespace

    from vortex_common.cameras import CameraZones
    from vortex_sim.mission_study import APPROACH_EVERY, cause, last_in_view
    zones = CameraZones(front_range_m=5.0, front_half_angle_deg=20.0)
    sc = SimpleNamespace(world=SimpleNamespace(obstacles=(_Lap(), _Beside())),
                         perception=SimpleNamespace(zones=zones))
    t = np.arange(0.0, 20.0, 0.02)
    eta = np.zeros((len(t), 6))
    eta[:, 2] = 1.0                                   # still, heading north, at its depth
    # oracle: the lap is within +-20 deg while |y| <= 3 tan 20 deg (range sqrt(9 + y^2) < 5),
    # up to t = 10 + 3 tan 20 deg; judged on every APPROACH_EVERY-th pose (0.1 s apart)
    step = 0.02 * APPROACH_EVERY
    last = math.floor((10.0 + 3.0 * math.tan(math.radians(20.0))) / step + 1e-9) * step
    assert last_in_view(sc, t, eta, "diver", 15.0) == pytest.approx(15.0 - last, abs=1e-9)
    assert last_in_view(sc, t, eta, "diver", 5.0) is None          # not yet in view then
    assert last_in_view(sc, t, eta, "rov", 15.0) is None
    m = {"outcome": "MissionComplete", "mission_time_s": 100.0, "last_state": "MissionComplete",
         "collisions": ["diver", "rov", "gate"],
         "collision_at_s": {"diver": 15.0, "rov": 12.0, "gate": 3.0},
         "collision_last_in_view_s": {"diver": 3.9, "rov": None}}
    assert cause(m) == ("diver COLLISION at 15.0 s, last in the camera's view 3.9 s before; "
                        "rov COLLISION at 12.0 s, never in the camera's view; "
                        "gate COLLISION at 3.0 s")


def test_the_study_timing_says_shared_only_when_the_load_exceeds_the_jobs(tmp_path):
    from vortex_sim.results import timing_lines
    own, busy = tmp_path / "own.json", tmp_path / "busy.json"
    for f, load in ((own, 1.92), (busy, 3.4)):
        f.write_text(json.dumps({"study": "missions", "runs": 204, "jobs": 2, "cpus": 2,
                                 "wall_s": 1148.3, "load_average": [load, 2.0, 2.4]}))
    lines = timing_lines([str(own), str(busy)])
    assert lines[2] == ("- 204 runs with `--jobs 2` on 2 cores: 19.1 min of wall time "
                        "(load average 1.9 at the end)")
    assert lines[3].endswith("(load average 3.4 at the end: the cores were shared with "
                             "other work)")


def test_task_times_add_up_each_tasks_stretches_and_leave_out_the_rest():
    # by hand: EnterGate 2-10 s (8 s); PathMarker 10-20 s, its retry's SetDepth from 14 s
    # included (10 s); the abort's states, Idle and the end state are left out
    states = [(0.0, "Idle"), (2.0, "EnterGate/SetDepth"), (5.0, "EnterGate/SearchForTarget"),
              (10.0, "PathMarker/SetDepth"), (12.0, "PathMarker/FollowPath"),
              (14.0, "PathMarker/SetDepth"), (20.0, "Aborting/Hold"),
              (23.0, "Aborting/Surface"), (30.0, "MissionFailed: PathMarker: timed out")]
    assert task_times(states, 31.0) == {"EnterGate": 8.0, "PathMarker": 10.0}
    assert task_times([(0.0, "Idle"), (1.0, "EnterGate/SetDepth")], 4.3) == {"EnterGate": 3.3}


def test_the_section_tables_the_median_and_slowest_time_of_each_task():
    def row(preset, outcome, times):
        return {"experiment": "courses", "label": f"1 {preset} heads",
                "params": {"course": 1, "preset": preset, "coin_flip": "heads"},
                "mission": {"outcome": outcome, "success": outcome == "MissionComplete",
                            "collisions": [], "collision_at_s": {}, "touched": [],
                            "closest": {}, "risk_handlings": 0, "retries": 0,
                            "mission_time_s": 100.0 if outcome == "MissionComplete" else None,
                            "task_time_s": times, "last_state": outcome, "sim_s": 100.0,
                            "duration_s": 600.0, "wall_s": 1.0}}
    rows = [row("none", "MissionComplete", {"EnterGate": 30.0, "PathMarker": 20.0}),
            row("none", "MissionComplete", {"EnterGate": 50.0, "PathMarker": 25.0}),
            row("none", "MissionComplete", {"EnterGate": 70.0, "PathMarker": 90.0}),
            row("none", "not finished in 600 s", {"EnterGate": 500.0}),   # not counted
            row("harsh", "MissionComplete", {"EnterGate": 44.0, "PathMarker": 33.0})]
    sec = document_section(rows, "few", "out/study/few")
    assert "| task | none median | none slowest | harsh median | harsh slowest |" in sec
    assert "| EnterGate | 50 | 70 | 44 | 44 |" in sec
    assert "| PathMarker | 25 | 90 | 33 | 33 |" in sec
    # rows of a study run before task times were recorded: no table
    for r in rows:
        del r["mission"]["task_time_s"]
    assert "Where the time goes" not in document_section(rows, "few", "out/study/few")
