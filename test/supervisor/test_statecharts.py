"""The three statecharts as data (vortex_supervisor/statecharts.py): every transition of each,
the parallel chart of Fig. 5.1, and the diagrams in docs/supervisor.md."""
from __future__ import annotations

import pytest
from transitions import MachineError

from vortex_supervisor import statecharts as S
from vortex_supervisor.mission_file import load_mission, mission_from_dict


class Guards:
    def __init__(self, retry=True, clear=True):
        self.retry, self.clear = retry, clear

    def can_retry(self):
        return self.retry

    def risk_clear(self):
        return self.clear


@pytest.fixture(scope="module")
def mission():
    return load_mission("robosub_2019")


def machine(mission, model):
    return S.build(model, S.mission_states(mission), S.mission_transitions(mission), S.IDLE)


def test_every_command_transition_of_every_task(mission):
    for i, t in enumerate(mission.tasks):
        nxt = mission.tasks[i + 1].name if i + 1 < len(mission.tasks) else S.COMPLETE
        for j, c in enumerate(t.commands):
            model = Guards()
            m = machine(mission, model)
            m.set_state(f"{t.name}_{c}", model=model)
            getattr(model, S.COMMAND_EVENTS[c])()
            want = f"{t.name}_{t.commands[j + 1]}" if j + 1 < len(t.commands) else (
                nxt if nxt == S.COMPLETE else f"{nxt}_SetDepth")
            assert model.state == want, (t.name, c)


def test_start_and_the_happy_path_visits_every_state_in_order(mission):
    model = Guards()
    machine(mission, model)
    seen = [model.state]
    model.start()
    seen.append(model.state)
    while model.state != S.COMPLETE:
        _, _, cmd = model.state.partition("_")
        getattr(model, S.COMMAND_EVENTS[cmd])()
        seen.append(model.state)
    expected = [S.IDLE] + [f"{t.name}_{c}" for t in mission.tasks for c in t.commands] + [S.COMPLETE]
    assert seen == expected


@pytest.mark.parametrize("then", ["skip", "abort"])
def test_fail_retries_while_the_guard_allows_then_recovers(then):
    m0 = mission_from_dict({"tasks": [{"task": "EnterGate", "on_failure": {"then": then}},
                                      {"task": "PathMarker"}]}, "m.yaml")
    model = Guards(retry=True)
    machine(m0, model)
    model.start()
    model.depth_reached()
    model.fail()                               # from EnterGate/SearchForTarget: retry
    assert model.state == "EnterGate_SetDepth"
    model.retry = False
    model.fail()
    assert model.state == ("PathMarker_SetDepth" if then == "skip" else "Aborting_Hold")


def test_failing_the_last_task_with_skip_completes_and_abort_surfaces_to_failed():
    m0 = mission_from_dict({"tasks": [{"task": "EnterOctagon"}]}, "m.yaml")
    model = Guards(retry=False)
    machine(m0, model)
    model.start()
    model.fail()
    assert model.state == S.COMPLETE
    model = Guards()
    machine(m0, model)
    model.start()
    model.abort()
    assert model.state == "Aborting_Hold"
    model.held()
    assert model.state == "Aborting_Surface"
    model.surfaced()
    assert model.state == S.FAILED


def test_invalid_triggers_raise_and_there_are_no_auto_transitions(mission):
    model = Guards()
    machine(mission, model)
    with pytest.raises(MachineError):
        model.arrived()                         # not from Idle
    assert not hasattr(model, "to_MissionComplete")
    model.start()
    with pytest.raises(MachineError):
        model.start()
    model.abort()
    with pytest.raises(MachineError):
        model.abort()                           # not while aborting


def test_risk_chart():
    model = Guards()
    S.build(model, S.RISK_STATES, S.RISK_TRANSITIONS, S.NORMAL)
    model.obstacle_close()
    assert model.state == S.RISK
    with pytest.raises(MachineError):
        model.obstacle_close()
    model.zone_clear()
    assert model.state == S.NORMAL


@pytest.mark.parametrize("src, event, clear, dest", [
    ("DP", "MANEUVER", True, "Maneuver"), ("Maneuver", "DP", True, "DP"),
    ("DP", "RISK_DP", True, "RiskDP"), ("Maneuver", "RISK_DP", True, "RiskDP"),
    ("RiskDP", "MANEUVER", True, "Maneuver"), ("RiskDP", "DP", True, "DP"),
    ("RiskDP", "MANEUVER", False, "RiskDP"), ("RiskDP", "DP", False, "RiskDP"),
])
def test_every_control_mode_transition(src, event, clear, dest):
    model = Guards(clear=clear)
    m = S.build(model, S.MODE_STATES, S.MODE_TRANSITIONS, S.MODE_DP)
    m.set_state(src, model=model)
    getattr(model, event)()
    assert model.state == dest


def test_the_three_regions_run_in_parallel_and_events_reach_every_region(mission):
    model = Guards()
    S.build(model, S.supervisor_states(mission), [], "Supervisor")
    assert sorted(model.state) == ["Supervisor_ControlModeManager_DP",
                                   "Supervisor_MissionManager_Idle",
                                   "Supervisor_RiskManager_NormalOperation"]
    model.start()
    model.obstacle_close()
    model.RISK_DP()
    assert "Supervisor_MissionManager_EnterGate_SetDepth" in model.state
    assert "Supervisor_RiskManager_RiskHandling" in model.state
    assert "Supervisor_ControlModeManager_RiskDP" in model.state


def test_state_path():
    assert S.state_path("EnterGate_FollowPath") == "EnterGate/FollowPath"


def test_docs_diagrams_are_generated_from_the_definitions():
    text = S.DOCS.read_text()
    assert S.updated_docs(text) == text, "run: python -m vortex_supervisor.statecharts"
    assert S.main(["--check"]) == 0
    for name in ("mission", "risk", "control_mode"):
        start = text.index(f"<!-- diagram:{name}:start -->")
        assert text[start:].split("\n")[5] == "stateDiagram-v2", name
