"""Mission files (vortex_supervisor/mission_file.py): the shipped mission and every malformed field."""
from __future__ import annotations

import copy

import pytest
import yaml

from vortex_common.config import ConfigError, config_path
from vortex_supervisor.mission_file import (TASK_COMMANDS, load_mission, mission_from_dict)

SHIPPED = config_path("missions/robosub_2019.yaml")


def shipped() -> dict:
    return yaml.safe_load(SHIPPED.read_text())


def test_shipped_mission_has_every_task_of_fig_5_2_in_order():
    m = load_mission("robosub_2019")
    assert [t.kind for t in m.tasks] == ["EnterGate", "PathMarker", "TouchBuoys", "PathMarker",
                                         "Transition", "DropMarkers", "Transition",
                                         "ShootTorpedoes", "Transition", "EnterOctagon"]
    assert len({t.name for t in m.tasks}) == len(m.tasks)
    assert m.tasks[0].params["section"] == "small" and m.tasks[0].recovery.then == "abort"
    assert m.tasks[2].lost_timeout_s == 3.0 and m.tasks[2].params["buoy"] == "left"
    assert m.task("Transition2").params["pinger"] == "torpedo_board"
    assert m.pingers == {"torpedo_board": 25000.0, "octagon": 30000.0}
    for t in m.tasks:
        assert t.commands == TASK_COMMANDS[t.kind]


def test_defaults_apply_and_tasks_override_them():
    m = load_mission(SHIPPED)
    gate, marker = m.tasks[0], m.tasks[1]
    assert gate.depth_m == 1.5 and gate.timeout_s == 150.0
    assert marker.recovery.retries == 1 and marker.recovery.then == "skip"
    assert marker.search.pattern == "advance" and marker.search.direction == "previous_path"


def edit(path: str, value):
    data = shipped()
    node = data
    keys = path.split(".")
    for k in keys[:-1]:
        node = node[int(k)] if k.isdigit() else node[k]
    last = keys[-1]
    if value is KeyError:
        del node[int(last) if last.isdigit() else last]
    elif last.isdigit():
        node[int(last)] = value
    else:
        node[last] = value
    return data


@pytest.mark.parametrize("path, value, match", [
    ("tasks.0.section", "middle", r"tasks\[0\]\.section: expected one of small, large"),
    ("tasks.0.approach_m", float("nan"), r"tasks\[0\]\.approach_m: must be finite"),
    ("tasks.0.approach_m", "2", r"tasks\[0\]\.approach_m: expected a number"),
    ("tasks.0.colour", "red", r"tasks\[0\]: unknown field 'colour'"),
    ("tasks.1.task", "Dance", r"tasks\[1\]\.task: expected one of EnterGate"),
    ("tasks.2.buoy", "middle", r"tasks\[2\]\.buoy: expected one of left, right, nearest"),
    ("tasks.3.name", "PathMarker", r"tasks\[3\]\.name: 'PathMarker' is used twice"),
    ("tasks.3.name", "Path_2", r"tasks\[3\]\.name: expected a CamelCase word"),
    ("tasks.6.pinger", "radio", r"tasks\[6\]\.pinger: 'radio' is not one of the mission's"),
    ("tasks.6.pinger", KeyError, r"tasks\[6\]\.pinger: a search towards a pinger needs"),
    ("tasks.4.towards", KeyError, r"tasks\[4\]\.towards: missing"),
    ("tasks.0.search.pattern", "spiral", r"tasks\[0\]\.search\.pattern: expected one of scan, adv"),
    ("tasks.0.search.legs", 0, r"tasks\[0\]\.search\.legs: expected an integer in 1\.\.100"),
    ("tasks.0.on_failure.then", "retry", r"tasks\[0\]\.on_failure\.then: expected one of skip, ab"),
    ("tasks.0.on_failure.retries", -1, r"on_failure\.retries: expected an integer in 0\.\.10"),
    ("defaults.speed_mps", 0.0, r"defaults\.speed_mps: must be >= 0\.01"),
    ("defaults.wobble", 1, r"defaults: unknown field 'wobble'"),
    ("pingers.octagon", -5, r"pingers\.octagon: expected a frequency > 0"),
    ("tasks", [], r"tasks: expected a non-empty list"),
    ("confirm_detections", 1.5, r"confirm_detections: expected an integer"),
    ("speed", 1.0, r"unknown field 'speed'"),
])
def test_malformed_mission_is_refused_naming_file_and_field(path, value, match):
    with pytest.raises(ConfigError, match=match) as exc:
        mission_from_dict(edit(path, value), "m.yaml")
    assert str(exc.value).startswith("m.yaml: ")


def test_a_task_that_is_not_a_mapping_and_a_missing_file():
    with pytest.raises(ConfigError, match=r"tasks\[0\]: expected a mapping"):
        mission_from_dict({"tasks": ["EnterGate"]}, "m.yaml")
    with pytest.raises(ConfigError, match="no such file"):
        load_mission("no_such_mission")


def test_repeated_kinds_get_numbered_names():
    data = {"tasks": [{"task": "PathMarker"}, {"task": "PathMarker"}, {"task": "PathMarker"}]}
    m = mission_from_dict(copy.deepcopy(data), "m.yaml")
    assert [t.name for t in m.tasks] == ["PathMarker", "PathMarker2", "PathMarker3"]


def test_the_bottom_targets_searches_see_across_the_bottom_as_far_as_the_course_puts_marker_2():
    # Marker 2 lies within MARKER2_REACH_M (horizontally) of the point the buoy task backs off
    # to (the course rules, vortex_sim/world_gen.py); its bottom camera misses objects far off
    # its axis (docs/perception.md, "Perception presets"), so the front camera must reach it:
    # from the tasks' depth its 3-D range covers that much of the bottom.
    from vortex_common.cameras import load_cameras
    from vortex_sim.world_gen import BOTTOM_M, MARKER2_REACH_M
    front = load_cameras()["front_range_m"]
    m = load_mission("robosub_2019")
    bottom = [t for t in m.tasks if t.target in ("path_marker", "bin")][1:]   # after the buoys
    assert [t.name for t in bottom] == ["PathMarker2", "Transition", "DropMarkers"]
    for t in bottom:
        dz = BOTTOM_M - t.depth_m
        assert dz > 1.0                          # the hull well above the bins (0.3 m tall)
        assert (front ** 2 - dz ** 2) ** 0.5 >= MARKER2_REACH_M, t.name
