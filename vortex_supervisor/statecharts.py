"""The three statecharts of the supervisory system (thesis ch. 5, Fig. 5.1-5.4) as data: states
and transitions in pytransitions' dictionary form, guards named as methods of the model.

- Mission manager (Fig. 5.2): Idle, then one superstate per task of the mission file, each with
  its command states (:data:`~.mission_file.TASK_COMMANDS`), then MissionComplete; a failed task
  is retried or skipped as the mission file says, or the mission aborts (Aborting: Hold, then
  Surface, then MissionFailed).
- Risk manager (Fig. 5.3): NormalOperation and RiskHandling.
- Control-mode manager (Fig. 5.4): DP, Maneuver and RiskDP, switched by the events MANEUVER, DP
  and RISK_DP; leaving RiskDP is guarded by ``risk_clear``.

At the top they are the three parallel regions of one chart (Fig. 5.1, :func:`supervisor_states`);
each supervisor node runs its own region, and the events the regions broadcast to each other
travel as topics. ``python -m vortex_supervisor.statecharts --update-docs`` writes the mermaid
diagrams of ``docs/supervisor.md`` from these definitions; ``--check`` fails when they drift.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, Sequence

from transitions.extensions import HierarchicalGraphMachine, HierarchicalMachine

from vortex_common.control_modes import ControlMode

from .mission_file import Mission

#: Separator of nested state names in pytransitions (EnterGate_SetDepth); task and command names
#: are CamelCase without it. Published state paths use "/" (EnterGate/SetDepth).
SEP = "_"

#: The event that ends each kind of command state.
COMMAND_EVENTS = {"SetDepth": "depth_reached", "SearchForTarget": "target_found",
                  "GeneratePath": "path_ready", "FollowPath": "arrived", "Touch": "action_done",
                  "Drop": "action_done", "Fire": "action_done", "Surface": "action_done"}

IDLE, COMPLETE, FAILED, ABORTING = "Idle", "MissionComplete", "MissionFailed", "Aborting"
HOLD, SURFACE = "Hold", "Surface"

NORMAL, RISK = "NormalOperation", "RiskHandling"
RISK_STATES: list[Any] = [NORMAL, RISK]
RISK_TRANSITIONS: list[dict[str, Any]] = [
    {"trigger": "obstacle_close", "source": NORMAL, "dest": RISK},
    {"trigger": "zone_clear", "source": RISK, "dest": NORMAL},
]

MODE_DP, MODE_MANEUVER, MODE_RISK_DP = ControlMode.DP.value, "Maneuver", "RiskDP"
#: the events: the mode each leads to
_MANEUVER, _DP, _RISK_DP = (m.value for m in (ControlMode.MANEUVER, ControlMode.DP,
                                               ControlMode.RISK_DP))
#: Control-mode states -> the mode string of /supervisor/control_mode.
MODE_NAMES = {MODE_DP: ControlMode.DP, MODE_MANEUVER: ControlMode.MANEUVER,
              MODE_RISK_DP: ControlMode.RISK_DP}
MODE_STATES: list[Any] = [MODE_DP, MODE_MANEUVER, MODE_RISK_DP]
MODE_TRANSITIONS: list[dict[str, Any]] = [
    {"trigger": _MANEUVER, "source": MODE_DP, "dest": MODE_MANEUVER},
    {"trigger": _MANEUVER, "source": MODE_RISK_DP, "dest": MODE_MANEUVER,
     "conditions": "risk_clear"},
    {"trigger": _DP, "source": MODE_MANEUVER, "dest": MODE_DP},
    {"trigger": _DP, "source": MODE_RISK_DP, "dest": MODE_DP, "conditions": "risk_clear"},
    {"trigger": _RISK_DP, "source": [MODE_DP, MODE_MANEUVER], "dest": MODE_RISK_DP},
]


def mission_states(mission: Mission) -> list[Any]:
    """The mission manager's states: Idle, a superstate per task, Aborting, the two ends."""
    return ([IDLE]
            + [{"name": t.name, "children": list(t.commands), "initial": t.commands[0]}
               for t in mission.tasks]
            + [{"name": ABORTING, "children": [HOLD, SURFACE], "initial": HOLD}, COMPLETE, FAILED])


def mission_transitions(mission: Mission) -> list[dict[str, Any]]:
    """The mission manager's transitions.

    Within a task each command state ends with its event (:data:`COMMAND_EVENTS`) and the last
    one leads to the next task (after the last task: MissionComplete). ``fail`` (timeout, target
    lost or not found) re-enters the task while the guard ``can_retry`` allows, else goes where
    the task's recovery says (the next task, or Aborting). ``abort`` from Idle or any task;
    ``surface_now`` (a health condition that surfaces, :mod:`.health`) from there or
    Aborting/Hold straight to Aborting/Surface.
    """
    tasks = mission.tasks
    out: list[dict[str, Any]] = [{"trigger": "start", "source": IDLE, "dest": tasks[0].name}]
    for i, t in enumerate(tasks):
        nxt = tasks[i + 1].name if i + 1 < len(tasks) else COMPLETE
        cmds = t.commands
        for j, c in enumerate(cmds):
            dest = f"{t.name}{SEP}{cmds[j + 1]}" if j + 1 < len(cmds) else nxt
            out.append({"trigger": COMMAND_EVENTS[c], "source": f"{t.name}{SEP}{c}", "dest": dest})
        if "FollowPath" in cmds and "GeneratePath" in cmds:
            # a path blocked by an object that moved or appeared is planned again
            out.append({"trigger": "replan", "source": f"{t.name}{SEP}FollowPath",
                        "dest": f"{t.name}{SEP}GeneratePath"})
        out.append({"trigger": "fail", "source": t.name, "dest": t.name,
                    "conditions": "can_retry"})
        out.append({"trigger": "fail", "source": t.name,
                    "dest": nxt if t.recovery.then == "skip" else ABORTING})
    out.append({"trigger": "abort", "source": [IDLE] + [t.name for t in tasks], "dest": ABORTING})
    # a health condition whose response is to surface (a leak): no hold first
    out.append({"trigger": "surface_now", "source": [IDLE] + [t.name for t in tasks]
                + [f"{ABORTING}{SEP}{HOLD}"], "dest": f"{ABORTING}{SEP}{SURFACE}"})
    out.append({"trigger": "held", "source": f"{ABORTING}{SEP}{HOLD}",
                "dest": f"{ABORTING}{SEP}{SURFACE}"})
    out.append({"trigger": "surfaced", "source": f"{ABORTING}{SEP}{SURFACE}", "dest": FAILED})
    return out


def supervisor_states(mission: Mission) -> list[Any]:
    """Fig. 5.1: the three regions in parallel under one superstate ``Supervisor``."""
    return [{"name": "Supervisor", "parallel": [
        {"name": "MissionManager", "children": mission_states(mission), "initial": IDLE,
         "transitions": mission_transitions(mission)},
        {"name": "RiskManager", "children": RISK_STATES, "initial": NORMAL,
         "transitions": RISK_TRANSITIONS},
        {"name": "ControlModeManager", "children": MODE_STATES, "initial": MODE_DP,
         "transitions": MODE_TRANSITIONS},
    ]}]


def build(model: Any, states: list[Any], transitions: list[dict[str, Any]], initial: str,
          graph: bool = False) -> HierarchicalMachine:
    """A machine on ``model``: no auto transitions (they would bypass the guards), invalid
    triggers raise."""
    cls = HierarchicalGraphMachine if graph else HierarchicalMachine
    kwargs = {"graph_engine": "mermaid"} if graph else {}
    return cls(model=model, states=states, transitions=transitions, initial=initial,
               auto_transitions=False, ignore_invalid_triggers=False, send_event=False,
               **kwargs)


def state_path(state: str) -> str:
    """``EnterGate_SetDepth`` -> ``EnterGate/SetDepth`` (the published form)."""
    return state.replace(SEP, "/")


# ----------------------------------------------------------------------------- diagrams
class _Guards:
    """A model with every guard, for drawing."""

    def can_retry(self) -> bool:
        return True

    def risk_clear(self) -> bool:
        return True


def mermaid(states: list[Any], transitions: list[dict[str, Any]], initial: str,
            title: str) -> str:
    """The mermaid stateDiagram of a chart as drawn by pytransitions, in its initial state."""
    model = _Guards()
    m = build(model, states, transitions, initial, graph=True)
    text = m.get_graph().draw(None).replace("title: State Machine", f"title: {title}")
    text = text.replace("---\nState Machine\n---", f"---\ntitle: {title}\n---")
    # Keep the diagram independent of which state is active (pytransitions marks it) and of
    # the mermaid styling lines.
    lines = [ln for ln in text.splitlines()
             if not ln.strip().startswith(("classDef", "Class ", "class "))]
    return "\n".join(lines).strip() + "\n"


DOCS = Path(__file__).resolve().parent.parent / "docs" / "supervisor.md"
_BEGIN, _END = "<!-- diagram:{}:start -->", "<!-- diagram:{}:end -->"


def diagrams() -> dict[str, str]:
    """The three diagrams of the shipped mission (config/missions/robosub_2019.yaml)."""
    from .mission_file import load_mission
    mission = load_mission("robosub_2019")
    return {
        "mission": mermaid(mission_states(mission), mission_transitions(mission), IDLE,
                           f"Mission manager ({mission.name})"),
        "risk": mermaid(RISK_STATES, RISK_TRANSITIONS, NORMAL, "Risk manager"),
        "control_mode": mermaid(MODE_STATES, MODE_TRANSITIONS, MODE_DP, "Control-mode manager"),
    }


def updated_docs(text: str) -> str:
    """``text`` (docs/supervisor.md) with each diagram region replaced by the generated one."""
    for name, body in diagrams().items():
        begin, end = _BEGIN.format(name), _END.format(name)
        i, j = text.find(begin), text.find(end)
        if i < 0 or j < i:
            raise ValueError(f"{DOCS}: no region {begin} ... {end}")
        text = text[:i + len(begin)] + "\n```mermaid\n" + body + "```\n" + text[j:]
    return text


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m vortex_supervisor.statecharts",
                                     description="Writes the statechart diagrams of "
                                                 "docs/supervisor.md from their definitions.")
    parser.add_argument("--check", action="store_true",
                        help="do not write; exit 1 if docs/supervisor.md is not up to date")
    args = parser.parse_args(argv)
    old = DOCS.read_text()
    new = updated_docs(old)
    if args.check:
        if new != old:
            print(f"{DOCS} is out of date: run python -m vortex_supervisor.statecharts",
                  file=sys.stderr)
            return 1
        return 0
    if new != old:
        DOCS.write_text(new)
        print(f"wrote {DOCS}")
    else:
        print(f"{DOCS} is up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main())
