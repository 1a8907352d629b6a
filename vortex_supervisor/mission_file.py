"""Mission files (``config/missions/*.yaml``): which tasks in which order, each with its parameters
and its recovery, read and checked into frozen dataclasses (no ROS).

Every mistake is a :class:`~vortex_common.config.ConfigError` naming the file and the field,
e.g. ``robosub_2019.yaml: tasks[2].buoy: expected one of left, right, nearest, got 'middle'``.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any, Mapping

from vortex_common.config import ConfigError, config_path, load_yaml

from .health import DEFAULT_POLICY, HealthPolicy, policy_from_dict

#: The task kinds (the task states of thesis Fig. 5.2, plus ShootTorpedoes) and, per kind, its
#: command states in order. The first four kinds of command state are the thesis's (sec. 5.2.1);
#: Touch, Drop, Fire and Surface are the actions the tasks end with.
TASK_COMMANDS: dict[str, tuple[str, ...]] = {
    "EnterGate": ("SetDepth", "SearchForTarget", "GeneratePath", "FollowPath"),
    "PathMarker": ("SetDepth", "SearchForTarget", "GeneratePath", "FollowPath"),
    "TouchBuoys": ("SetDepth", "SearchForTarget", "GeneratePath", "FollowPath", "Touch"),
    "Transition": ("SetDepth", "SearchForTarget"),
    "DropMarkers": ("SetDepth", "SearchForTarget", "GeneratePath", "FollowPath", "Drop"),
    "ShootTorpedoes": ("SetDepth", "SearchForTarget", "GeneratePath", "FollowPath", "Fire"),
    "EnterOctagon": ("SetDepth", "SearchForTarget", "GeneratePath", "FollowPath", "Surface"),
}
#: The perceived object class each task looks for (Transition: its ``towards``).
TASK_TARGET = {"EnterGate": "gate", "PathMarker": "path_marker", "TouchBuoys": "buoy",
               "DropMarkers": "bin", "ShootTorpedoes": "torpedo_board", "EnterOctagon": "octagon"}
#: Object classes of the perception topics.
CLASSES = ("gate", "path_marker", "buoy", "bin", "torpedo_board", "octagon")
#: Where a search or a transition heads: the last path marker's second section, the active
#: pinger's bearing, the vehicle's heading now, or the heading at the end of the last path.
DIRECTIONS = ("path_marker", "pinger", "heading", "previous_path")
SEARCH_PATTERNS = ("scan", "advance")
FAILURE_ACTIONS = ("skip", "abort")
CHOICES = ("left", "right", "nearest")


@dataclass(frozen=True)
class SearchSpec:
    """How SearchForTarget looks for the target.

    pattern : "scan" (turn in place in steps of ``step_deg`` up to ``sweep_deg``, ``dwell_s`` at
    each heading; ``dwell_s`` 0: a sweep, turning on through the headings without stopping)
    or "advance" (legs of ``leg_m`` along ``direction``, a scan of ``sweep_deg`` about it at
    the end of each leg when ``sweep_deg`` > 0, at most ``legs`` legs).
    """

    pattern: str = "scan"
    step_deg: float = 45.0
    sweep_deg: float = 360.0
    dwell_s: float = 1.0
    direction: str = "heading"
    leg_m: float = 2.0
    legs: int = 3


@dataclass(frozen=True)
class Recovery:
    """What a failed task (timeout, target lost, target not found) does: retry it ``retries``
    times (from its SetDepth), then ``then``: skip to the next task or abort the mission."""

    retries: int = 1
    then: str = "skip"


@dataclass(frozen=True)
class Task:
    """One task of the mission.

    kind : a key of :data:`TASK_COMMANDS`; name : its state name (unique); depth_m : operating
    depth [m]; speed_mps : cruise speed [m/s]; timeout_s : the task fails after this long
    (time in RiskHandling not counted) [s]; acceptance_m : circle of acceptance of the
    intermediate waypoints [m]; final_acceptance_m : that of the task's last waypoint [m];
    search : SearchSpec; recovery : Recovery; lost_timeout_s : the target counts as lost when
    it is not seen for this long while it should be in view [s] (0: never);
    params : the kind's own parameters (see the mission file's comments).
    """

    kind: str
    name: str
    depth_m: float
    speed_mps: float
    timeout_s: float
    acceptance_m: float
    final_acceptance_m: float
    search: SearchSpec
    recovery: Recovery
    lost_timeout_s: float
    params: Mapping[str, Any] = field(default_factory=dict)

    @property
    def commands(self) -> tuple[str, ...]:
        return TASK_COMMANDS[self.kind]

    @property
    def target(self) -> str:
        """The object class this task looks for."""
        return self.params["towards"] if self.kind == "Transition" else TASK_TARGET[self.kind]


@dataclass(frozen=True)
class Mission:
    """A checked mission file.

    name; tasks : in order; pingers : {name: frequency [Hz]}; depth_tolerance_m,
    heading_tolerance_deg : when SetDepth / a DP turn counts as done; settle_s : how long they
    must hold first [s]; confirm_detections : detections of a target before it counts as
    found; abort_hold_s : how long an abort holds position before it surfaces [s]; source;
    health : the response to each health condition (:mod:`.health`, docs/health.md).
    """

    name: str
    tasks: tuple[Task, ...]
    pingers: Mapping[str, float]
    depth_tolerance_m: float
    heading_tolerance_deg: float
    settle_s: float
    confirm_detections: int
    abort_hold_s: float
    surface_depth_m: float
    source: str
    health: HealthPolicy = DEFAULT_POLICY

    def task(self, name: str) -> Task:
        for t in self.tasks:
            if t.name == name:
                return t
        raise KeyError(name)


# ----------------------------------------------------------------------------- checking
class _Fields:
    """Typed, range-checked reads from one mapping; every error names file and field."""

    def __init__(self, data: Any, where: str, allowed: tuple[str, ...], top: bool = False) -> None:
        if not isinstance(data, Mapping):
            raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
        for key in data:
            if key not in allowed:
                raise ConfigError(f"{where}: unknown field '{key}' (allowed: {', '.join(allowed)})")
        self.data, self.where, self.sep = data, where, ": " if top else "."

    def _name(self, key: str) -> str:
        return f"{self.where}{self.sep}{key}"

    def num(self, key: str, default: float, low: float | None = None, high: float | None = None,
            low_open: bool = False) -> float:
        v = self.data.get(key, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f"{self._name(key)}: expected a number, got {v!r}")
        x = float(v)
        if not math.isfinite(x):
            raise ConfigError(f"{self._name(key)}: must be finite, got {v!r}")
        if low is not None and (x < low or (low_open and x == low)):
            raise ConfigError(f"{self._name(key)}: must be {'>' if low_open else '>='} {low:g}, "
                              f"got {x:g}")
        if high is not None and x > high:
            raise ConfigError(f"{self._name(key)}: must be <= {high:g}, got {x:g}")
        return x

    def integer(self, key: str, default: int, low: int, high: int) -> int:
        v = self.data.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= high:
            raise ConfigError(f"{self._name(key)}: expected an integer in {low}..{high}, got {v!r}")
        return v

    def choice(self, key: str, default: str | None, allowed: tuple[str, ...]) -> str:
        v = self.data.get(key, default)
        if v is None:
            raise ConfigError(f"{self._name(key)}: missing (one of {', '.join(allowed)})")
        if v not in allowed:
            raise ConfigError(f"{self._name(key)}: expected one of {', '.join(allowed)}, got {v!r}")
        return v


def _search(data: Any, where: str, default: SearchSpec) -> SearchSpec:
    if data is None:
        return default
    f = _Fields(data, where, ("pattern", "step_deg", "sweep_deg", "dwell_s", "direction",
                              "leg_m", "legs"))
    return SearchSpec(pattern=f.choice("pattern", default.pattern, SEARCH_PATTERNS),
                      step_deg=f.num("step_deg", default.step_deg, 1.0, 180.0),
                      sweep_deg=f.num("sweep_deg", default.sweep_deg, 0.0, 720.0),
                      dwell_s=f.num("dwell_s", default.dwell_s, 0.0, 60.0),
                      direction=f.choice("direction", default.direction, DIRECTIONS),
                      leg_m=f.num("leg_m", default.leg_m, 0.1, 50.0),
                      legs=f.integer("legs", default.legs, 1, 100))


def _recovery(data: Any, where: str, default: Recovery) -> Recovery:
    if data is None:
        return default
    f = _Fields(data, where, ("retries", "then"))
    return Recovery(retries=f.integer("retries", default.retries, 0, 10),
                    then=f.choice("then", default.then, FAILURE_ACTIONS))


#: Each kind's own parameters: name -> (default, low, high) for numbers, or a tuple of choices
#: (the first is the default), or a type for free values.
KIND_PARAMS: dict[str, dict[str, Any]] = {
    "EnterGate": {"section": ("small", "large"), "approach_m": (2.0, 0.3, 20.0),
                  "pass_m": (1.5, 0.3, 20.0)},
    "PathMarker": {"follow_m": (2.0, 0.3, 20.0)},
    "TouchBuoys": {"buoy": CHOICES, "approach_m": (2.0, 0.5, 20.0),
                   "touch_distance_m": (0.45, 0.05, 3.0), "back_off_m": (1.5, 0.3, 10.0)},
    "Transition": {"towards": CLASSES},
    "DropMarkers": {"bin": CHOICES, "drop_s": (2.0, 0.0, 60.0)},
    "ShootTorpedoes": {"standoff_m": (2.0, 0.5, 10.0), "aim_s": (2.0, 0.0, 60.0)},
    "EnterOctagon": {},
}
#: Which pinger a task heads for when its search direction is "pinger" (a key of ``pingers``).
PINGER_PARAM = "pinger"

COMMON_FIELDS = ("task", "name", "depth_m", "speed_mps", "timeout_s", "acceptance_m",
                 "final_acceptance_m", "search", "on_failure", "lost_timeout_s", PINGER_PARAM)
TOP_FIELDS = ("name", "description", "defaults", "pingers", "tasks", "depth_tolerance_m",
              "heading_tolerance_deg", "settle_s", "confirm_detections", "abort_hold_s",
              "surface_depth_m", "health")
DEFAULT_FIELDS = ("depth_m", "speed_mps", "timeout_s", "acceptance_m", "final_acceptance_m",
                  "search", "on_failure", "lost_timeout_s")


def _kind_params(kind: str, f: _Fields) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, spec in KIND_PARAMS[kind].items():
        if isinstance(spec, tuple) and isinstance(spec[0], str):
            out[key] = f.choice(key, spec[0] if kind != "Transition" else None, spec)
        else:
            default, low, high = spec
            out[key] = f.num(key, default, low, high)
    return out


def mission_from_dict(data: Mapping[str, Any], source: str) -> Mission:
    """Check a mission mapping (see ``config/missions/robosub_2019.yaml`` for the fields)."""
    top = _Fields(data, source, TOP_FIELDS, top=True)
    pingers_raw = data.get("pingers", {}) or {}
    if not isinstance(pingers_raw, Mapping):
        raise ConfigError(f"{source}: pingers: expected a mapping of name: frequency [Hz]")
    pingers = {}
    for name, hz in pingers_raw.items():
        if isinstance(hz, bool) or not isinstance(hz, (int, float)) or not (math.isfinite(hz)
                                                                           and hz > 0):
            raise ConfigError(f"{source}: pingers.{name}: expected a frequency > 0 [Hz], got {hz!r}")
        pingers[str(name)] = float(hz)
    dflt = _Fields(data.get("defaults") or {}, f"{source}: defaults", DEFAULT_FIELDS)
    base = {
        "depth_m": dflt.num("depth_m", 1.5, 0.0, 100.0),
        "speed_mps": dflt.num("speed_mps", 0.4, 0.01, 3.0),
        "timeout_s": dflt.num("timeout_s", 180.0, 1.0, 36000.0),
        "acceptance_m": dflt.num("acceptance_m", 0.8, 0.05, 20.0),
        "final_acceptance_m": dflt.num("final_acceptance_m", 0.3, 0.02, 20.0),
        "lost_timeout_s": dflt.num("lost_timeout_s", 0.0, 0.0, 600.0),
    }
    search0 = _search(dflt.data.get("search"), f"{source}: defaults.search", SearchSpec())
    recovery0 = _recovery(dflt.data.get("on_failure"), f"{source}: defaults.on_failure",
                          Recovery())
    raw_tasks = data.get("tasks")
    if not isinstance(raw_tasks, list) or not raw_tasks:
        raise ConfigError(f"{source}: tasks: expected a non-empty list of tasks")
    tasks: list[Task] = []
    seen: dict[str, int] = {}
    for k, item in enumerate(raw_tasks):
        where = f"{source}: tasks[{k}]"
        if not isinstance(item, Mapping):
            raise ConfigError(f"{where}: expected a mapping with a 'task' field")
        kind = item.get("task")
        if kind not in TASK_COMMANDS:
            raise ConfigError(f"{where}.task: expected one of {', '.join(TASK_COMMANDS)}, "
                              f"got {kind!r}")
        f = _Fields(item, where, COMMON_FIELDS + tuple(KIND_PARAMS[kind]))
        seen[kind] = seen.get(kind, 0) + 1
        name = item.get("name", kind if seen[kind] == 1 else f"{kind}{seen[kind]}")
        if not isinstance(name, str) or not name.isidentifier() or "_" in name:
            raise ConfigError(f"{where}.name: expected a CamelCase word without '_', got {name!r}")
        if any(t.name == name for t in tasks) or name in ("Idle", "MissionComplete",
                                                          "MissionFailed", "Aborting"):
            raise ConfigError(f"{where}.name: '{name}' is used twice (give the task a name)")
        params = _kind_params(kind, f)
        search = _search(item.get("search"), f"{where}.search", search0)
        if PINGER_PARAM in item:
            pinger = item[PINGER_PARAM]
            if pinger not in pingers:
                raise ConfigError(f"{where}.{PINGER_PARAM}: '{pinger}' is not one of the "
                                  f"mission's pingers ({', '.join(pingers) or 'none'})")
            params[PINGER_PARAM] = pinger
        if search.direction == "pinger" and PINGER_PARAM not in params:
            raise ConfigError(f"{where}.{PINGER_PARAM}: a search towards a pinger needs the "
                              f"pinger's name")
        task = Task(kind=kind, name=name,
                    depth_m=f.num("depth_m", base["depth_m"], 0.0, 100.0),
                    speed_mps=f.num("speed_mps", base["speed_mps"], 0.01, 3.0),
                    timeout_s=f.num("timeout_s", base["timeout_s"], 1.0, 36000.0),
                    acceptance_m=f.num("acceptance_m", base["acceptance_m"], 0.05, 20.0),
                    final_acceptance_m=f.num("final_acceptance_m", base["final_acceptance_m"],
                                             0.02, 20.0),
                    search=search,
                    recovery=_recovery(item.get("on_failure"), f"{where}.on_failure", recovery0),
                    lost_timeout_s=f.num("lost_timeout_s", base["lost_timeout_s"], 0.0, 600.0),
                    params=params)
        tasks.append(task)
    return Mission(
        name=str(data.get("name", os.path.splitext(os.path.basename(source))[0])),
        tasks=tuple(tasks), pingers=pingers,
        depth_tolerance_m=top.num("depth_tolerance_m", 0.15, 0.01, 5.0),
        heading_tolerance_deg=top.num("heading_tolerance_deg", 8.0, 0.5, 90.0),
        settle_s=top.num("settle_s", 1.0, 0.0, 60.0),
        confirm_detections=top.integer("confirm_detections", 3, 1, 100),
        abort_hold_s=top.num("abort_hold_s", 3.0, 0.0, 600.0),
        surface_depth_m=top.num("surface_depth_m", 0.0, 0.0, 5.0),
        source=source, health=policy_from_dict(data.get("health"), f"{source}: health"))


def load_mission(path: str | os.PathLike[str]) -> Mission:
    """Load a mission file; a bare name such as ``robosub_2019`` means
    ``config/missions/robosub_2019.yaml``."""
    p = str(path)
    if not os.path.exists(p) and not p.endswith((".yaml", ".yml")):
        p = os.path.join("missions", p + ".yaml")
    resolved = config_path(p)
    return mission_from_dict(load_yaml(resolved), str(resolved))
