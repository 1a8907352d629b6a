"""The objective store: what the vehicle is trying to do now, persisted atomically on every change
so that a restarted mission manager resumes where it was (no ROS).

It holds the mission's state path, the current task and its progress (attempts, time spent,
the search step), the last departure waypoint and the target waypoints of the current path, the
speed and depth references, the DP setpoint, the targets perceived so far and the obstacles of
relevance, and the table of past segments.
"""
from __future__ import annotations

import json
import math
import os
import tempfile
import time
import types
import typing
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from vortex_common.control_modes import ModeRequest

#: Version of the file layout; a store of another version is not resumed from.
STORE_VERSION = 1


class StoreError(ValueError):
    """An objective file that cannot be read back (corrupt, another mission, another version)."""


@dataclass
class Objective:
    """Everything the mission manager needs to go on after a restart.

    Times are the node clock's (sim time in SIL) [s]; positions odom NED [m]; angles [rad].
    """

    mission: str = ""
    state: str = "Idle"                      # pytransitions state (EnterGate_SetDepth)
    reason: str = ""                         # why the mission failed
    surface_after_task: str = ""             # a health condition surfaces after this task
    started_t: float = math.nan              # when the mission started
    attempts: dict[str, int] = field(default_factory=dict)   # retries used per task
    task_t0: float = math.nan                # when the current task (attempt) began
    state_t0: float = math.nan               # when the current command state began
    paused_s: float = 0.0                    # time in RiskHandling during the current task
    settle_t0: float = math.nan              # since when a DP goal has been held
    mode: str = ModeRequest.DP                         # the mode the mission asks for
    speed: float = 0.0                       # commanded cruise speed [m/s]
    depth: float = 0.0                       # commanded depth [m]
    setpoint: list[float] | None = None      # DP setpoint [x, y, psi, z]
    generation: int = 0                      # paths started by the mission
    departure: list[float] | None = None     # last departure waypoint [x, y]
    targets: list[list[float]] = field(default_factory=list)  # target waypoints of the path
    active: int = 0                          # the active target
    published: int = 0                       # targets in the published waypoint list
    acceptance: float = 0.5
    final_acceptance: float = 0.3
    path_heading: float | None = None        # heading of the last path's last chord
    marker_heading: float | None = None      # second section of the last path marker used
    facing: float | None = None              # heading towards the current task's target
    target: list[float] | None = None        # the current task's target [x, y, z]
    search: dict[str, Any] = field(default_factory=dict)     # the search pattern's progress
    used: list[list[Any]] = field(default_factory=list)      # [class, x, y] of targets done
    used_mark: int = 0                       # len(used) when the current task began
    task_start: list[float] | None = None    # where the current task began [x, y, psi]
    pinger_hz: float | None = None           # the pinger listened to
    pinger_t0: float = math.nan              # when it was selected (older bearings are not its)
    target_ids: list[int] = field(default_factory=list)      # world-model tracks of the target
    plan_gap: float = math.inf               # least clearance margin of the current path [m]
    replans: int = 0                         # re-plans of the current task attempt
    tracks: dict[str, Any] = field(default_factory=dict)     # WorldModel.to_dict()
    obstacles: list[list[float]] = field(default_factory=list)  # last obstacles seen [x, y, z, yaw]
    segments: list[list[float]] = field(default_factory=list)   # SegmentRecord rows
    history: list[str] = field(default_factory=list)         # state paths entered, in order

    def to_json(self) -> str:
        return json.dumps({"version": STORE_VERSION, **asdict(self)}, allow_nan=True)

    @classmethod
    def from_json(cls, text: str, source: str = "objective") -> "Objective":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise StoreError(f"{source}: not valid JSON ({exc})") from None
        if not isinstance(data, dict) or data.get("version") != STORE_VERSION:
            raise StoreError(f"{source}: not an objective store of version {STORE_VERSION}")
        data.pop("version")
        known = {f for f in cls.__dataclass_fields__}
        unknown = set(data) - known
        if unknown:
            raise StoreError(f"{source}: unknown fields {sorted(unknown)}")
        hints = typing.get_type_hints(cls)
        for name, value in data.items():
            if not _is(value, hints[name]):
                raise StoreError(f"{source}: {name}: expected {_name(hints[name])}, got "
                                 f"{type(value).__name__} {json.dumps(value)[:40]}")
        return cls(**data)


def _is(value: Any, hint: Any) -> bool:
    """Whether a JSON value has the type ``hint`` of an :class:`Objective` field (an int is a
    float; a bool is neither)."""
    if hint is Any:
        return True
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        return any(_is(value, a) for a in args)
    if hint is type(None):
        return value is None
    if origin is list:
        return isinstance(value, list) and all(_is(v, args[0]) for v in value)
    if origin is dict:
        return isinstance(value, dict) and all(isinstance(k, str) and _is(v, args[1])
                                               for k, v in value.items())
    if hint is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, hint)


def _name(hint: Any) -> str:
    return getattr(hint, "__name__", None) if typing.get_origin(hint) is None else str(hint)


def save(obj: Objective, path: str | os.PathLike[str]) -> None:
    """Write ``obj`` to ``path`` atomically: a temporary file in the same directory, flushed and
    fsynced, then renamed over the old one (a crash leaves the old or the new file, never half)."""
    p = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=p.name + ".", suffix=".tmp", dir=p.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(obj.to_json())
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def load(path: str | os.PathLike[str]) -> Objective | None:
    """The objective stored at ``path``; None when there is no such file."""
    p = Path(path)
    try:
        text = p.read_text()
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise StoreError(f"{p}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise StoreError(f"{p}: not text (bytes that are no UTF-8)") from None
    return Objective.from_json(text, str(p))


def set_aside(path: str | os.PathLike[str]) -> Path:
    """Rename a store that cannot be trusted (a file or whatever stands in its place) out of
    the way, to ``<name>.unreadable-<UTC time>``, so that it is kept for a post mortem and never
    read again; returns the new path (OSError when it cannot be renamed)."""
    p = Path(path)
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    new = p.with_name(f"{p.name}.unreadable-{stamp}")
    k = 1
    while new.exists():
        k += 1
        new = p.with_name(f"{p.name}.unreadable-{stamp}-{k}")
    os.rename(p, new)
    return new


def writable(path: str | os.PathLike[str]) -> str:
    """"" when a store can be written at ``path`` (its folder made if missing), else why not."""
    p = Path(path)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=p.name + ".", suffix=".probe", dir=p.parent)
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        return f"not writable ({exc.strerror or exc})"
    return ""


@dataclass(frozen=True)
class Opening:
    """What :func:`open_store` found.

    path : the store to resume from and write to (None: the mission runs without one)
    problem : what was wrong, for the log and /diagnostics ("" when nothing)
    set_aside : where an unreadable store was moved (None: nothing was)
    abort_reason : the store was a mission's in progress (younger than the resume window) and
        cannot be trusted: the mission must end safely, for this reason ("" otherwise)
    persisted : whether the objective can be written there (False: it is only read, if it is
        there, and a restart after this one starts anew)
    """

    path: str | None
    problem: str = ""
    set_aside: Path | None = None
    abort_reason: str = ""
    persisted: bool = True


def open_store(path: str, resume_window_s: float, now: float | None = None) -> Opening:
    """Decide what a starting mission manager does with its store at ``path`` ('' = none).

    A store older than ``resume_window_s`` [s wall] (or any, with 0) is an old mission's and is
    removed. One that cannot be read (corrupt, cut short, a field of the wrong type, not a file)
    is set aside (:func:`set_aside`); when it was young enough to resume from, a mission was in
    progress whose objective is lost: ``abort_reason`` says so and names the file. A path that
    cannot be written is not written (the mission goes on, not persisted; a young store there
    that reads well is still resumed from)."""
    if not path:
        return Opening(None)
    p = Path(os.path.expanduser(path))
    now = time.time() if now is None else now
    problem, aside, abort = "", None, ""
    try:
        st = os.stat(p)
    except FileNotFoundError:
        st = None
    except OSError as exc:       # e.g. a file where a folder of the path should be
        return Opening(None, f"objective store {p}: {exc.strerror}: the mission is not persisted",
                       persisted=False)
    if st is not None:
        fresh = resume_window_s > 0.0 and now - st.st_mtime <= resume_window_s
        try:
            load(p)
            if not fresh:
                os.unlink(p)         # an old mission's objective: start anew
        except StoreError as exc:
            why = str(exc).removeprefix(f"{p}: ")
            try:
                aside = set_aside(p)
                problem = f"objective store {p} unreadable ({why}): set aside as {aside.name}"
            except OSError as err:
                return Opening(None, f"objective store {p} unreadable ({why}) and cannot be set "
                               f"aside ({err.strerror}): the mission is not persisted",
                               abort_reason=f"objective store {p} unreadable ({why})"
                               if fresh else "", persisted=False)
            if fresh:
                abort = f"objective store {p} unreadable ({why}), set aside as {aside.name}"
        except OSError as exc:
            return Opening(None, f"objective store {p}: cannot remove the old one "
                           f"({exc.strerror}): the mission is not persisted", persisted=False)
    why_not = writable(p)
    if why_not:
        problem = "; ".join(x for x in (problem, f"objective store {p} {why_not}: the mission "
                                        "is not persisted") if x)
        # a young store that reads well is still resumed from (what can be trusted)
        return Opening(str(p) if p.is_file() else None, problem, aside, abort, persisted=False)
    return Opening(str(p), problem, aside, abort)
