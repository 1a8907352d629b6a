"""The mission manager (thesis sec. 5.2.1, Fig. 5.2): runs the mission file's tasks as a
hierarchical statechart, plans the paths to what perception finds, and recovers from failed
tasks as the mission file says (the thesis left recovery for further work) (no ROS).

:meth:`MissionManager.step` is called periodically (10 Hz) with the vehicle's pose, what
perception reported since the last call and whether the risk manager is handling a risk; it
returns the :class:`Commands` to publish. Everything it needs to go on is in its
:class:`~.objective.Objective`, saved on every change when a store path is given, so that a
restarted manager resumes where it was.

What each command state does (the statechart is in :mod:`.statecharts`):

- SetDepth: DP where the vehicle is, at the task's depth; done when the depth has been within
  the tolerance for ``settle_s``.
- SearchForTarget: done as soon as the task's target is confirmed in the target map (it may have
  been seen before). "scan": DP turns in steps; "advance": legs along a direction (the last path
  marker's second section, the pinger's bearing, the heading, or the last path's end heading),
  handed to the path generator stepwise; found while moving: DP stops the vehicle first. A
  search that ends without the target fails the task.
- GeneratePath: the planner's waypoints for the target; DP turns the vehicle to the first chord
  (so that the path starts along the heading: bumpless), then the path is published and
  MANEUVER requested.
- FollowPath: the waypoints are handed out stepwise (the circle of acceptance of the active
  target activates the next); done inside the final target's circle, at rest. With
  ``lost_timeout_s``, a target not seen for that long while it should be in view fails the task.
- Touch (backs off from the buoy), Drop (hovers over the bin), Fire (faces the board),
  Surface (rises to the surface): DP actions.

Any task fails after its ``timeout_s`` (time in RiskHandling not counted). While the risk
manager handles a risk the mission is paused: it commands nothing new and its clocks stand still.

Health (:mod:`.health`): each step may carry a :class:`~.health.HealthInputs`; the conditions it
shows get the mission file's responses (surface at once, after the task, hold, hold then abort,
abort), and :attr:`MissionManager.conditions` names the active ones.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import health as H
from vortex_common.angles import wrap_to_pi
from vortex_common.cameras import camera_rate_hz, load_cameras
from vortex_common.control_modes import ModeRequest
from vortex_common.model import rotation_z

from . import objective as store
from .geometry import in_front_sector
from .mission_file import Mission, Task
from .objective import Objective
from .planner import (GatePlan, PlanError, SEGMENT_COLUMNS, SegmentRecord, approach_plan,
                      arrived,
                      buildable, choose,
                      clear_route, gate_plan, heading_to, leg, next_active, path_marker_plan,
                      needed, out_of_the_way, segment_distances, still_ahead, unit)
from .statecharts import (ABORTING, COMPLETE, FAILED, HOLD, IDLE, SEP, SURFACE, build,
                          mission_states, mission_transitions, state_path)
from .lanes import Crossing, Lanes, path_samples
from .world_model import (ASSOCIATION_RADIUS_M, OBJECT_RADIUS_M, OBSTACLE, PingerTracker,
                          WorldModel, WorldModelParams)

#: The vehicle counts as at rest below this horizontal speed [m/s].
REST_SPEED = 0.08
#: A DP goal counts as reached within this horizontal distance [m].
POSITION_TOLERANCE = 0.15
#: The cameras do not see a target closer than this (lost-target check) [m].
MIN_VIEW_RANGE = 1.0
#: A path is re-planned when an object it must keep clear of comes this much closer to what is
#: left of it than at planning (a track that moved, or a new one) [m]; at most MAX_REPLANS times
#: per task attempt.
REPLAN_TOLERANCE_M = 0.2
MAX_REPLANS = 3
#: A search that found its target waits (holding, looking) up to PRECISION_WAIT_S for the target's
#: tracks to be located to TARGET_SIGMA_M (standard deviation) before it plans [s], [m] (tasks
#: not named: 3 s, 0.1 m); the gate's small section leaves 0.24 m beside a centred hull, so its
#: posts must be known best (EnterGate waits GATE_LOOK_WAIT_S at its look point instead).
PRECISION_WAIT_S: dict[str, float] = {}
TARGET_SIGMA_M = {"EnterGate": 0.05}
#: EnterGate looks at the section it will pass from straight in front before it plans the
#: passage: from GATE_LOOK_M before the section on the gate's normal, facing along it (both
#: posts of the section near the camera's axis and nearer than the search saw them: a
#: camera's error grows with range and off-axis angle), where it waits up to GATE_LOOK_WAIT_S
#: for the section's posts to be located to TARGET_SIGMA_M. When the look point planned from
#: the better estimates lies more than GATE_LOOK_TOL_M from where it is, it moves there (at
#: most GATE_LOOKS looks) [m], [s].
GATE_LOOK_M = 3.0
GATE_LOOK_WAIT_S = 10.0
GATE_LOOK_TOL_M = 0.15
GATE_LOOKS = 3
#: ... and looks for GATE_LOOK_BUDGET_S at most from its first look, then plans with what it
#: knows (the task's timeout counts the scan, the looks and the passage) [s].
GATE_LOOK_BUDGET_S = 40.0
#: The passage keeps, beyond the hull's and the post's radius, GATE_ALLOWANCE_M for the
#: vehicle's tracking error plus GATE_SIGMAS standard deviations of each post's estimate; a
#: small section that cannot is passed through the large one (the rules allow either; the small
#: one scores more) [m].
GATE_ALLOWANCE_M = 0.05
GATE_SIGMAS = 3.0
#: Once the vehicle is this close to the gate line (less than approach_m + this before it) the
#: passage is committed: the gate's own posts no longer make it stop and re-plan (their tracks
#: jitter as the camera sees them from ever closer and at ever wider angles) [m].
GATE_COMMIT_M = 0.3
#: A retry of a scan that saw nothing of its target scans from this far on from where the
#: task began, along the last path marker's second section (else the last path's heading):
#: the camera's detections thin out with range (a target just beyond the scan's reach stays
#: there however often it is scanned for from the same place) [m].
RETRY_ADVANCE_M = 2.0
#: A search along a pinger's bearing waits this long for a bearing of the pinger it selected [s].
PINGER_WAIT_S = 5.0
#: A target whose class has a pinger of that name (the torpedo board, the octagon) is where
#: that pinger is: while the pinger is selected and heard, a track of the class is the target
#: only within PINGER_BAND_M of the pinger's bearing line from the vehicle and at most
#: PINGER_BEHIND_M behind the vehicle along it, the band widening by PINGER_BAND_SLOPE per
#: metre along the line for the bearing's error. The rules put the board's pinger within
#: 2 m of it (the band: that and the track's error), so a board farther than that from the
#: vehicle lies ahead along the bearing. A false detection confirmed elsewhere (false
#: detections cluster near the camera, wherever the vehicle waited) is no target [m], [m/m].
PINGER_BAND_M = 2.5
PINGER_BEHIND_M = 1.0
PINGER_BAND_SLOPE = 0.25
#: A track this close to where an earlier task found its target is that target again, not a
#: new one [m]. Path markers are the class two tasks look for: seen again from afar (the
#: position error grows with range) one marker can give two tracks some 0.7 m apart, the one
#: farther from the first task's estimate than the association radius; the course's two
#: markers lie more than 4 m apart (the buoys between them).
USED_RADIUS_M = {"path_marker": 2.0}
#: A search that sees a tentative track of its target (detected CONFIRM_HITS times, the last
#: within CONFIRM_RECENT_S) stops for it: a leg is stopped by DP, a scan stays at its heading,
#: and the vehicle faces the track and waits up to CONFIRM_WAIT_S for the world model's N of M
#: (once per track). A camera's detection probability falls with range and off its axis: a
#: vehicle that goes on turning or moving takes a far object out of view before N of its frames
#: could show it [hits], [s], [s].
CONFIRM_HITS = 2
CONFIRM_RECENT_S = 1.0
CONFIRM_WAIT_S = 5.0

MANEUVER, DP, EVADE = ModeRequest.MANEUVER, ModeRequest.DP, ModeRequest.EVADE

#: Collision avoidance beyond the thesis: while the vehicle holds still (a risk handled, DP), a
#: confirmed obstacle whose course, carried on at its filtered velocity, passes the still
#: vehicle closer than EVADE_M (centre to centre: the hull, a diver, a quarter metre) within
#: EVADE_HORIZON_S makes the vehicle step EVADE_STEP_M out of its way (across the obstacle's
#: course, away from it); the mission is paused meanwhile and goes on EVADE_CLEAR_S after the
#: course is clear [m], [s].
EVADE_M = 1.0
EVADE_HORIZON_S = 4.0
EVADE_STEP_M = 1.6
EVADE_CLEAR_S = 2.0
#: ... turned off straight across by up to this much when that way is not clear [deg].
EVADE_TURN_DEG = 60.0
#: Giving way at an obstacle's lane (:mod:`.lanes`): the vehicle stops when its way enters the
#: band of a lane it may not cross yet within STOP_AHEAD_M, turns the camera to the point
#: LOOK_AHEAD_M along the lane on each side in turn and looks for LOOK_DWELL_S once it faces
#: it (within LOOK_TOLERANCE_DEG); a wait longer than YIELD_MAX_S goes on anyway [m], [s].
STOP_AHEAD_M = 1.5
LOOK_AHEAD_M = 3.0
LOOK_DWELL_S = 2.0
LOOK_TOLERANCE_DEG = 10.0
YIELD_MAX_S = 90.0
#: Allowed across, the vehicle goes straight over in DP, to the first point of its way
#: DASH_MARGIN_M past the band, facing the side it looked at last (no turn, no path to start
#: from rest first); at most DASH_MAX_S, then on along what was left of its path from there
#: (off a path, as after an evasion) [m], [s].
DASH_MARGIN_M = 0.3
DASH_MAX_S = 30.0
#: A vehicle slower than this [m/s] (or in DP) inside a lane band it may not cross now gets out
#: of it (:meth:`MissionManager._leave_lane`), at most LEAVE_MAX times per lane.
LEAVE_BELOW_MPS = 0.1
LEAVE_MAX = 3
#: A lane whose ends were seen stands for a chain of circles this far apart to the paths
#: planned (:meth:`MissionManager._lane_chains`) [m].
LANE_CHAIN_STEP_M = 0.5
#: ShootTorpedoes fires from standoff_m in front of the board, on its normal. Where that point
#: lies in an obstacle lane's band (a lap would pass the hull while it aims, and the vehicle may
#: not hold there: it would leave the band and come back, again and again) it fires from the
#: point nearest to it that is out of every band by STAND_MARGIN_M and keeps clear of the
#: objects known: nearer along the normal down to STANDOFF_MIN_M, or off the normal by up to
#: STAND_TURN_DEG, facing the board's centre [m], [deg].
STANDOFF_MIN_M = 1.0
STAND_TURN_DEG = 40.0
STAND_MARGIN_M = 0.3
#: PathMarker's end (follow_m along the second section) moves likewise, to between
#: MARKER_FOLLOW_MIN_M and MARKER_FOLLOW_MAX_M along it from the bend [m].
MARKER_FOLLOW_MIN_M = 0.6
MARKER_FOLLOW_MAX_M = 6.0


@dataclass(frozen=True)
class Zones:
    """The front camera's view as the mission assumes it (range [m], half angle [rad]) and its
    frame rate [Hz], for the lost-target check; the perception node's own parameters should
    match."""

    front_range_m: float = field(default_factory=lambda: load_cameras()["front_range_m"])
    front_half_angle: float = field(
        default_factory=lambda: math.radians(load_cameras()["front_half_angle_deg"]))
    camera_rate_hz: float = field(default_factory=camera_rate_hz)


@dataclass
class Perceived:
    """What perception reported since the last step: per class the detections of each message
    (a list of (n, 4) arrays [x, y, z, yaw] in odom; ``obstacle``: the obstacle frames), the
    latest pinger bearing (3,) in base_link (None: none) with the frequency of the pinger it is
    of [Hz] and when it was heard [s] (None: the step's time), and the latest obstacles (k, 4)
    (display)."""

    objects: dict[str, list[np.ndarray]] = field(default_factory=dict)
    pinger: np.ndarray | None = None
    obstacles: np.ndarray | None = None
    pinger_hz: float | None = None
    pinger_t: float | None = None


@dataclass(frozen=True)
class Commands:
    """What the mission manager publishes (the node publishes what changed).

    state : the state path (``EnterGate/FollowPath``, ``MissionComplete``,
    ``MissionFailed: <reason>``); mode : MANEUVER or DP (the control-mode manager's input);
    waypoints : (k, 2) the current path's list or None; depth : its depth [m];
    generation : bumps when a new path starts; setpoint : (x, y, psi, z) or None; speed [m/s];
    pinger_hz : the pinger to listen to (None: leave it); segments : rows of the segment table;
    hold : the health condition the mission holds for ("" when none: a hold pauses the mission
    in its state, so the state alone does not show it); aborting : in an abort, its reason (what
    MissionFailed will say).
    """

    state: str
    mode: str
    waypoints: np.ndarray | None
    depth: float
    generation: int
    setpoint: tuple[float, float, float, float] | None
    speed: float
    pinger_hz: float | None
    segments: tuple[tuple[float, ...], ...]
    hold: str = ""
    aborting: str = ""


class _Model:
    """The statechart's model: its guards (pytransitions calls them by name)."""

    def __init__(self, manager: "MissionManager") -> None:
        self._m = manager

    def can_retry(self) -> bool:
        return self._m._can_retry()


class MissionManager:
    """Runs ``mission``; see the module docstring.

    Parameters
    ----------
    mission : Mission
    store_path : where the objective is persisted (None: not persisted); when it holds the
        objective of the same mission in progress, the manager resumes from it
    start_delay_s : the mission starts by itself this long after the first step (< 0: only
        :meth:`start` starts it)
    zones : the camera view assumed by the lost-target check
    log : called with a line for every state change and notable event
    lam : the path generator's lambda (the clearance check builds the same C3 path)
    world : the world model's parameters (its camera zones should be perception's)
    clearance_m : what every path keeps between the hull and the surface of every object it
        knows, but the task's own target [m]
    hull_radius_m : the hull's radius [m]
    """

    def __init__(self, mission: Mission, store_path: str | os.PathLike[str] | None = None,
                 start_delay_s: float = -1.0, zones: Zones | None = None,
                 log=None, lam: float = 0.35, world: WorldModelParams | None = None,
                 clearance_m: float = 0.5, hull_radius_m: float = 0.36) -> None:
        self.mission = mission
        self.store_path = store_path
        self.start_delay_s = float(start_delay_s)
        self.zones = zones = zones if zones is not None else Zones()
        self.lam = lam
        self._log = log or (lambda _line: None)
        self.model = _Model(self)
        self.machine = build(self.model, mission_states(mission), mission_transitions(mission), IDLE)
        self.o = Objective(mission=mission.name)
        if world is None:
            world = WorldModelParams(front_range_m=zones.front_range_m,
                                     front_half_angle_deg=math.degrees(zones.front_half_angle))
        self.world_params = world
        for name, v in (("clearance_m", clearance_m), ("hull_radius_m", hull_radius_m)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                    math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name}: must be a finite number >= 0, got {v!r}")
        self.clearance_m = float(clearance_m)
        self.hull_radius_m = float(hull_radius_m)
        self.map = WorldModel(world, mission.confirm_detections)
        self.pingers = PingerTracker()
        self.resumed = False
        self._t0: float | None = None
        self._start_requested = False
        self._abort_reason: str | None = None
        self._paused_since: float | None = None
        self._pause_why = ""
        self._dirty = False
        self._refresh_tracks = False
        self._frames: dict[str, list[np.ndarray]] = {}
        self._evade: list[float] | None = None      # the evasion's DP setpoint [x, y, psi, z]
        self._evade_clear_t: float | None = None
        self._after_evasion = False
        self.lanes = Lanes(OBJECT_RADIUS_M[OBSTACLE])
        self._yield: dict[str, Any] | None = None    # giving way at a lane (STOP_AHEAD_M)
        self.health = H.HealthMonitor(mission.health)
        #: the active health conditions -> their reasons (the last step's)
        self.conditions: dict[str, str] = {}
        #: condition -> the response it gets now
        self.responses: dict[str, str] = {}
        self._health_hold = ""                # the condition the vehicle holds for ("" none)
        self._risk_hold = ""                  # ... that counts as a risk (RISK_DP)
        self._hold_t0: dict[str, float] = {}
        if store_path is not None:
            old = store.load(store_path)
            if old is not None and old.mission == mission.name and old.state not in (
                    COMPLETE, FAILED):
                self._resume(old)

    # ------------------------------------------------------------------ persistence
    def _resume(self, old: Objective) -> None:
        self.o = old
        self.map = WorldModel.from_dict(old.tracks, self.world_params,
                                        self.mission.confirm_detections)
        self.machine.set_state(old.state, model=self.model)
        self.resumed = True
        self._refresh_tracks = True
        self._log(f"resumed from the objective store in {state_path(old.state)}")

    def _save(self) -> None:
        if self.store_path is not None:
            self.o.tracks = self.map.to_dict()
            store.save(self.o, self.store_path)
        self._dirty = False

    # ------------------------------------------------------------------ commands from outside
    @property
    def state(self) -> str:
        """The pytransitions state (EnterGate_SetDepth)."""
        return self.model.state

    @property
    def running(self) -> bool:
        return self.state not in (IDLE, COMPLETE, FAILED)

    @property
    def done(self) -> bool:
        return self.state in (COMPLETE, FAILED)

    def start(self) -> bool:
        """Start the mission (the start service); False if it is not idle (or already asked)."""
        if self.state != IDLE or self._start_requested:
            return False
        self._start_requested = True
        return True

    def abort(self, reason: str = "aborted by operator") -> bool:
        """Abort: hold position, then rise to the surface, then MissionFailed. False when the
        mission is over or already aborting."""
        if self.done or self.state.startswith(ABORTING):
            return False
        self._abort_reason = reason
        return True

    # ------------------------------------------------------------------ the step
    def step(self, t: float, eta: np.ndarray, nu: np.ndarray, perceived: Perceived,
             risk: bool = False, halted: str = "",
             health: H.HealthInputs | None = None) -> Commands:
        """One tick at time ``t`` [s] with the pose ``eta`` (6,), body velocity ``nu`` (6,),
        what perception reported, whether the risk manager handles a risk, why the operator
        halted the stack (the kill switch, a manual or off operation mode; "" when not), and
        the vehicle's health (None: nothing known, no condition). A risk, a halt or a health
        condition that holds pauses the mission: it commands nothing new (a hold stops the
        vehicle) and its clocks stand still."""
        eta = np.asarray(eta, dtype=float)
        self._eta, self._nu, self._t = eta, np.asarray(nu, dtype=float), t
        if self._t0 is None:
            self._t0 = t
        if self._refresh_tracks:
            # Resumed: the store keeps the tracks, not every sighting since; count them as seen
            # now, so the lost-target clock starts afresh rather than from before the restart.
            for tracks in self.map.tracks.values():
                for tr in tracks:
                    tr.last_t = max(tr.last_t, t)
                    tr.t = max(tr.t, t)
                    tr.expected_misses = 0
            self._refresh_tracks = False
        self._dirty |= self.map.update(t, eta, perceived.objects)
        self.lanes.update(t, self.map.confirmed(OBSTACLE))
        if perceived.pinger is not None:
            if perceived.pinger_hz is None:
                self.pingers.refused += 1        # a bearing that does not say whose it is
            else:
                self.pingers.add(t if perceived.pinger_t is None else perceived.pinger_t, eta,
                                 perceived.pinger, perceived.pinger_hz)
        if perceived.obstacles is not None:
            self.o.obstacles = np.asarray(perceived.obstacles, dtype=float).reshape(-1, 4).tolist()
        self._pinger = perceived.pinger
        self._frames = perceived.objects            # this step's messages, per class
        self._apply_health(health)
        risk = risk or bool(self._risk_hold)
        self._update_evasion(risk or bool(self._health_hold))
        why = ("risk handling" if not self._risk_hold else self._risk_hold) if risk else (
            halted or self._health_hold)
        if not why and self._evade is not None:
            why = "evading an obstacle"
        if self._evade is None and not self._health_hold and (not why or risk):
            self._update_yield(risk)      # during a risk too: it watches the obstacle
            if self._yield is not None and not why:
                why = "giving way at an obstacle's lane"
        if why:
            if self._paused_since is None:
                self._paused_since = t
                self._log(f"{why}: mission paused")
                self._pause_why = why
        elif self._paused_since is not None:
            self.o.paused_s += t - self._paused_since
            self.o.settle_t0 = math.nan
            self._paused_since = None
            self._log(("risk cleared" if self._pause_why == "risk handling"
                       else f"{self._pause_why} over") + ": mission continues")
            self._dirty = True
        if self._paused_since is None:
            if self._after_evasion:
                self._resume_after_evasion()
            self._tick()
        if self._dirty:
            self._save()
        return self.commands()

    def _tick(self) -> None:
        if self._abort_reason is not None and not self.done and not self.state.startswith(ABORTING):
            self.o.reason = self._abort_reason
            self._fire("abort")
            return
        st = self.state
        if st == IDLE:
            if self._start_requested or (self.start_delay_s >= 0.0
                                         and self._t - self._t0 >= self.start_delay_s):
                self.o.started_t = self._t
                self._fire("start")
            return
        if self.done:
            return
        task, cmd = self._split(st)
        if task == ABORTING:
            self._aborting(cmd)
            return
        t = self.mission.task(task)
        if self._task_time() > t.timeout_s:
            self._fail(f"{t.name}: timed out after {t.timeout_s:g} s")
            return
        getattr(self, f"_on_{cmd}")(t)

    # ------------------------------------------------------------------ transitions
    @staticmethod
    def _split(state: str) -> tuple[str, str]:
        task, _, cmd = state.partition(SEP)
        return task, cmd

    def _fire(self, event: str) -> None:
        before = self.state
        getattr(self.model, event)()
        self._entered(before, self.state, event)
        o = self.o
        task = self._split(self.state)[0]
        if (o.surface_after_task and task != self._split(before)[0]
                and any(t.name == task for t in self.mission.tasks)):
            # the task the condition let finish is over: surface instead of the next one
            self._surface(o.surface_after_task)

    # ------------------------------------------------------------------ health
    def _surface(self, reason: str) -> None:
        """Rise to the surface now (Aborting/Surface), ending in MissionFailed: ``reason``."""
        if self.done or self.state == f"{ABORTING}{SEP}{SURFACE}":
            return
        self._log(f"surfacing: {reason}")
        self.o.reason = reason
        self._fire("surface_now")

    def _apply_health(self, h: H.HealthInputs | None) -> None:
        """The responses of the mission file to the conditions ``h`` shows (module docstring of
        :mod:`.health`); sets the hold the step pauses for."""
        active = self.health.assess(h) if h is not None else {}
        responses = {c: self.health.response(c, h) for c in active}
        for c, why in active.items():
            if c not in self.conditions or responses[c] != self.responses.get(c):
                self._log(f"health: {c}: {why} -> {responses[c]}")
        for c in self.conditions:
            if c not in active:
                self._log(f"health: {c} cleared")
        self.conditions, self.responses = active, responses
        for c in list(self._hold_t0):
            if c not in active:
                del self._hold_t0[c]
        hold = as_risk = ""
        o = self.o
        for c, why in active.items():
            r, text = responses[c], f"{c}: {why}"
            if self.done:
                break
            if self.state == IDLE and r in (H.ABORT, H.HOLD_THEN_ABORT, H.HOLD):
                # nothing runs yet to hold or abort (the robot waits for its start with no
                # perception running): reported on /diagnostics, acted on once started
                self._hold_t0.pop(c, None)
                continue
            if r == H.SURFACE:
                self._surface(text)
            elif r == H.ABORT or (r == H.HOLD_THEN_ABORT and self._t - self._hold_t0.setdefault(
                    c, self._t) >= self.mission.health.specs[c].hold_s):
                if not self.state.startswith(ABORTING):
                    o.reason = text if r == H.ABORT else (
                        f"{text} (held {self.mission.health.specs[c].hold_s:g} s)")
                    self._log(f"aborting: {o.reason}")
                    self._fire("abort")
            elif r == H.FINISH_TASK:
                if not o.surface_after_task:
                    o.surface_after_task = text
                    self._dirty = True
                    self._log(f"{text}: surfacing after the current task")
                if self.state == IDLE:
                    self._surface(text)
            elif r in (H.HOLD, H.HOLD_THEN_ABORT):
                if c == H.RISK_MANAGER_SILENT:
                    as_risk = as_risk or text
                else:
                    hold = hold or text
        on = self.running and not self.state.startswith(ABORTING)
        # A silent risk manager counts as a risk: the control-mode manager, which watches the
        # same heartbeat, holds the vehicle on its path (RISK_DP) and the path goes on after.
        # Any other hold stops the vehicle in DP, which ends the path: it is planned again.
        self._risk_hold = as_risk if on else ""
        self._health_hold = hold if on else ""
        if (self._risk_hold or self._health_hold) and self._abort_reason is not None:
            o.reason = self._abort_reason         # the operator's abort does not wait for it
            self._fire("abort")
            self._risk_hold = self._health_hold = ""
        if self._health_hold and o.mode == MANEUVER:
            self._after_evasion = True

    def _fail(self, why: str) -> None:
        self._log(f"task failed: {why}")
        self.o.reason = why
        self._fire("fail")

    def _can_retry(self) -> bool:
        task, _ = self._split(self.state)
        t = self.mission.task(task)
        used = self.o.attempts.get(task, 0)
        if used < t.recovery.retries:
            self.o.attempts[task] = used + 1
            return True
        return False

    def _entered(self, before: str, after: str, event: str) -> None:
        o = self.o
        o.state = after
        o.state_t0 = self._t
        o.settle_t0 = math.nan
        o.history.append(state_path(after))
        self._dirty = True
        self._log(f"{state_path(before)} -> {state_path(after)} ({event})")
        task, cmd = self._split(after)
        if task in (COMPLETE, FAILED):
            self._hold(self._eta[2] if task == FAILED else None)
            return
        if task == ABORTING:
            self._hold(None if cmd == HOLD else self.mission.surface_depth_m)
            return
        t = self.mission.task(task)
        retry = cmd == t.commands[0] and self._split(before)[0] == task
        if cmd == t.commands[0]:
            self._begin_task(t, retry=retry)
        getattr(self, f"_enter_{cmd}")(t)
        if retry:
            # search afresh: what was seen may be what failed. Forgotten only now: the retry's
            # way back to where the task began (_enter_SetDepth) keeps clear of the target's
            # objects too (a gate's posts, between the vehicle and where it started)
            self.map.clear(t.target)

    def _begin_task(self, t: Task, retry: bool) -> None:
        o = self.o
        o.task_t0 = self._t
        o.paused_s = 0.0
        o.speed = t.speed_mps
        o.depth = t.depth_m
        # a scan that ended without its target (the attempt failed in it)
        unseen = retry and o.search.get("pattern") == "scan" and not o.search.get("closer") \
            and len(o.history) >= 2 and \
            o.history[-2] == f"{t.name}/SearchForTarget"
        o.search = {}
        o.target = None
        if retry:
            del o.used[o.used_mark:]        # what this attempt took as its target is free again
        else:
            o.used_mark = len(o.used)
            o.task_start = [float(self._xy[0]), float(self._xy[1]), float(self._eta[5])]
        o.replans = 0
        o.plan_gap = math.inf
        o.target_ids = []
        if t.params.get("pinger"):
            hz = self.mission.pingers[t.params["pinger"]]
            if hz != o.pinger_hz or math.isnan(o.pinger_t0):
                o.pinger_t0 = self._t            # bearings heard before are not this pinger's
            o.pinger_hz = hz
        if retry:
            o.search = {"retry": True, "unseen": unseen}

    def _task_time(self) -> float:
        return self._t - self.o.task_t0 - self.o.paused_s

    # ------------------------------------------------------------------ DP helpers
    @property
    def _xy(self) -> np.ndarray:
        return self._eta[:2]

    @property
    def _speed(self) -> float:
        return math.hypot(self._nu[0], self._nu[1])

    def _hold(self, z: float | None, heading: float | None = None,
              xy: np.ndarray | None = None) -> None:
        """DP here (or at ``xy``), at depth ``z`` (None: the commanded depth), facing
        ``heading`` (None: as now)."""
        o = self.o
        p = self._xy if xy is None else xy
        psi = self._eta[5] if heading is None else heading
        o.setpoint = [float(p[0]), float(p[1]), float(psi),
                      float(o.depth if z is None else z)]
        if z is not None:
            o.depth = float(z)
        o.mode = DP
        o.settle_t0 = math.nan
        self._dirty = True

    def _settled(self, ok: bool) -> bool:
        """Whether ``ok`` has held for the mission's settle time."""
        o = self.o
        if not ok:
            o.settle_t0 = math.nan
            return False
        if math.isnan(o.settle_t0):
            o.settle_t0 = self._t
        return self._t - o.settle_t0 >= self.mission.settle_s

    def _at_setpoint(self, heading: bool = True) -> bool:
        sp = self.o.setpoint
        dz = abs(self._eta[2] - sp[3]) <= self.mission.depth_tolerance_m
        dxy = math.hypot(self._eta[0] - sp[0], self._eta[1] - sp[1]) <= POSITION_TOLERANCE
        dpsi = abs(wrap_to_pi(self._eta[5] - sp[2])) <= math.radians(self.mission.heading_tolerance_deg)
        return dz and dxy and (dpsi or not heading) and self._speed < REST_SPEED

    # ------------------------------------------------------------------ paths
    def _start_path(self, targets: np.ndarray, t: Task, mode: str = MANEUVER) -> None:
        o = self.o
        start = np.array(o.setpoint[:2]) if o.setpoint is not None else self._xy
        kept, dropped = buildable(start, targets, self.lam)
        if not len(kept):
            # the target is nearer than a C3 path can be built to (its tangents of length
            # lambda would reverse): DP takes the vehicle there, no path is published
            last = np.asarray(targets, dtype=float).reshape(-1, 2)[-1]
            self._log(f"{t.name}: ({last[0]:.2f}, {last[1]:.2f}) is "
                      f"{math.dist(start, last):.2f} m away, too near for a path: DP there")
            psi = o.setpoint[2] if o.setpoint is not None else float(self._eta[5])
            o.departure = [float(start[0]), float(start[1])]
            o.targets = [[float(last[0]), float(last[1])]]
            o.active = o.published = 0
            o.acceptance, o.final_acceptance = t.acceptance_m, t.final_acceptance_m
            self._hold(None, heading=psi, xy=last)
            return
        targets = kept
        if dropped:
            self._log(f"{t.name}: {dropped} waypoint(s) left out: no C3 path through them "
                      f"from here")
        o.generation += 1
        o.departure = [float(start[0]), float(start[1])]
        o.targets = targets.tolist()
        o.active = 0
        o.published = min(2, len(o.targets))
        o.acceptance, o.final_acceptance = t.acceptance_m, t.final_acceptance_m
        o.mode = mode
        o.setpoint = None
        for k in range(o.published):
            self._record_segment(k)
        self._dirty = True

    def _record_segment(self, k: int) -> None:
        o = self.o
        a = o.departure if k == 0 else o.targets[k - 1]
        rec = SegmentRecord(start=(a[0], a[1]), target=(o.targets[k][0], o.targets[k][1]),
                            lam=self.lam, speed=o.speed, t_added=self._t)
        o.segments.append(rec.row())

    def _advance_plan(self, extend=None) -> None:
        """Activate the next targets whose circles the vehicle entered; keep the published list
        two targets ahead of the active one (extending an open-ended plan with ``extend()``)."""
        o = self.o
        if not o.published:
            return                    # a DP move to a target too near for a path
        new = next_active(self._xy, o.departure, o.targets, o.active, o.acceptance)
        for k in range(o.active, new):
            self._reached(k)
        if new != o.active:
            o.active = new
            self._dirty = True
        while extend is not None and len(o.targets) < o.active + 2:
            nxt = extend()
            if nxt is None:
                break
            nxt = np.asarray(nxt, dtype=float).reshape(-1, 2)
            for p in nxt:
                if not self._extends_buildably(p):
                    continue        # a point the C3 path cannot take from here (the guidance
                    #                 would end the path before it, short of the plan)
                o.targets.append([float(p[0]), float(p[1])])
        while o.published < min(o.active + 2, len(o.targets)):
            o.published += 1
            self._record_segment(o.published - 1)
            self._dirty = True

    def _extends_buildably(self, p: np.ndarray) -> bool:
        """Whether the path generator can build the path with ``p`` appended (see
        :func:`~.planner.buildable`)."""
        from vortex_guidance.path import PathError, check_waypoints
        o = self.o
        try:
            check_waypoints(np.vstack([np.array([o.departure]), np.array(o.targets).reshape(-1, 2),
                                       p[None, :]]), self.lam)
        except PathError:
            return False
        return True

    def _reached(self, k: int) -> None:
        """Note the time segment k's target was reached in the segment table."""
        o = self.o
        target = o.targets[k]
        for row in reversed(o.segments):
            if row[2] == target[0] and row[3] == target[1] and math.isnan(row[7]):
                row[7] = self._t
                break

    def _arrived(self) -> bool:
        o = self.o
        last = len(o.targets) - 1
        if arrived(self._xy, o.targets, o.active, o.final_acceptance) \
                and self._speed < REST_SPEED:
            self._reached(last)
            a = o.departure if last == 0 else o.targets[last - 1]
            if o.published:            # (a DP move too short for a path: the last path's)
                o.path_heading = heading_to(a, o.targets[last])
            return True
        return False

    # ------------------------------------------------------------------ targets
    def _known_objects(self, t: Task | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(k, 2) positions and (k,) centre distances to keep [m] of the objects the world model
        knows that stand in the water column, less the task ``t``'s own target (the buoy it
        touches) while the task runs: the hull's radius, the object's and ``clearance_m``
        between the two surfaces; the posts of the gate the task passes through and the board
        it fires at: the hull's radius and the object's (the section it passes leaves less
        than ``clearance_m``; it fires from as near as 1 m)."""
        pts, need, _ = self._known(t)
        return pts, need

    def _gate_duplicates(self, mine: list) -> set[int]:
        """Ids of the confirmed gate tracks that are not among the three posts ``mine`` the
        passage is planned with but lie on their line, within the association radius of it and
        of its span: a gate has three posts, and these are tracks of them that split off (a far
        detection's error is a good part of the 1.2 m between two posts)."""
        if len(mine) < 3:
            return set()
        P = np.array([q.xy for q in mine])
        c = P.mean(axis=0)
        a = np.linalg.svd(P - c)[2][0]
        along = (P - c) @ a
        r = ASSOCIATION_RADIUS_M["gate"]
        ids = {q.id for q in mine}
        out: set[int] = set()
        for tr in self.map.confirmed("gate"):
            d = tr.xy - c
            if tr.id not in ids and abs(float(d @ [-a[1], a[0]])) < r and \
                    along.min() - r < float(d @ a) < along.max() + r:
                out.add(tr.id)
        return out

    def _known(self, t: Task | None = None) -> tuple[np.ndarray, np.ndarray, list[int]]:
        """:meth:`_known_objects` and the objects' track ids."""
        exclude: set[int] = set()
        passing: set[int] = set()
        if t is not None and self.o.target_ids:
            # the target, and any second track of it (a detection that split off): the buoy
            # it touches is no object to keep clear of; the board it fires at is, hull to
            # board (it stands off 1 m from the face at the least, and a path from beside
            # the board, where a search that had not yet confirmed it can leave the vehicle,
            # must not go through it)
            board = t.kind == "ShootTorpedoes"
            mine = [tr for tr in (self.map.track(i) for i in self.o.target_ids) if tr]
            for tr in self.map.confirmed(t.target):
                if t.kind == "EnterGate":
                    # the gate: through it, between its posts; a detour (round an object
                    # seen on the way) still goes round each post, hull to post, as the
                    # path through the section does (the small section leaves 0.24 m a side)
                    passing.add(tr.id)
                elif any(math.hypot(tr.x - q.x, tr.y - q.y) < 1.0 for q in mine):
                    (passing if board else exclude).add(tr.id)
            if board:
                passing.update(self.o.target_ids)
            elif t.kind != "EnterGate":
                exclude.update(self.o.target_ids)
            else:
                exclude |= self._gate_duplicates(mine)
        pts, rad, ids = self.map.blocking(exclude)
        margin = np.array([0.0 if i in passing else self.clearance_m for i in ids])
        return pts, rad + self.hull_radius_m + margin.reshape(len(pts)), ids

    def _clear(self, start: np.ndarray, targets: np.ndarray, t: Task | None,
               what: str) -> np.ndarray:
        """``targets`` (m, 2) with the detours that keep the C3 path from ``start`` clear of
        every known object (:func:`~.planner.clear_route`); the path's least margin goes to
        ``o.plan_gap`` and a path that cannot keep clear is logged."""
        pts, need = self._known_objects(t)
        lp, ln = self._lane_chains()
        if len(lp):
            pts, need = np.vstack([pts.reshape(-1, 2), lp]), np.concatenate([need, ln])
        if t is None:                      # a search leg: its end only sets the direction
            targets = out_of_the_way(targets, pts, need)
        wps, gap = clear_route(start, targets, self.lam, pts, need)
        self.o.plan_gap = float(gap)
        if len(wps) > len(np.asarray(targets).reshape(-1, 2)):
            self._log(f"{what}: {len(wps) - len(np.asarray(targets).reshape(-1, 2))} detour "
                      f"waypoint(s) keep {self.clearance_m:g} m clear of the objects known")
        if gap < -0.02:
            self._log(f"{what}: no way keeps {self.clearance_m:g} m clear of every object known "
                      f"(short by {-gap:.2f} m)")
        return wps

    def _lane_chains(self) -> tuple[np.ndarray, np.ndarray]:
        """(k, 2) centres and (k,) centre distances to keep [m] that stand for the obstacle lanes
        whose both ends were seen (the obstacle swims laps between its turns): circles
        LANE_CHAIN_STEP_M apart along the stretch it may be on, each the obstacle's radius, the
        hull's and the clearance wide, so that a path goes round the lane's end rather than
        across it (and a path that must cross it gives way there, :mod:`.lanes`)."""
        pts, need = [], []
        depths = self._depths()
        for lane in self.lanes.lanes:
            if not lane.bounded or self.lanes.apart(lane, depths, self.hull_radius_m +
                                                    self.clearance_m):
                continue
            lo, hi = lane.ends()
            n = max(2, int(math.ceil((hi - lo) / LANE_CHAIN_STEP_M)) + 1)
            for s in np.linspace(lo, hi, n):
                pts.append(lane.point(float(s)))
                need.append(lane.radius + self.hull_radius_m + self.clearance_m)
        return np.array(pts, dtype=float).reshape(-1, 2), np.array(need, dtype=float)

    def _around(self, start: np.ndarray, end: np.ndarray, t: Task | None = None) -> np.ndarray:
        """(q, 2): the leg from ``start`` to ``end`` with the detours it needs (``end`` last)."""
        return self._clear(np.asarray(start, dtype=float), np.asarray(end)[None, :], t, "leg")

    def _routed(self, start: np.ndarray, targets: np.ndarray, t: Task) -> np.ndarray:
        """``targets`` with the detours each leg needs to keep clear of the known objects."""
        return self._clear(np.asarray(start, dtype=float), targets, t, t.name)

    def _blocked(self, t: Task) -> bool:
        """Whether what is left of the current path (from the vehicle through the targets not
        reached) now comes closer to an object than the plan did, by more than
        ``REPLAN_TOLERANCE_M``: a track that moved, or one that is new."""
        o = self.o
        if o.replans >= MAX_REPLANS or not o.targets:
            return False
        pts, need, ids = self._known(t)
        if t is not None and t.kind == "EnterGate" and self._committed(t):
            gate = {tr.id for tr in self.map.confirmed("gate")}
            keep = np.array([i not in gate for i in ids], dtype=bool)
            pts, need = pts[keep], need[keep]
        if not len(pts):
            return False
        legs = np.vstack([self._xy[None, :], np.array(o.targets[o.active:])])
        r = needed(legs[0], legs[-1], pts, need)       # as the plan allows
        gap = min(float(np.min(segment_distances(a, b, pts) - r))
                  for a, b in zip(legs[:-1], legs[1:]))
        return gap < min(o.plan_gap, 0.0) - REPLAN_TOLERANCE_M

    def _committed(self, t: Task) -> bool:
        """Whether the vehicle is on the gate's passage: nearer the gate line than its approach
        point by GATE_COMMIT_M (see there)."""
        o = self.o
        if o.target is None:
            return False
        n = unit(o.facing)
        return float((self._xy - np.array(o.target[:2])) @ n) > -(
            t.params["approach_m"] + GATE_COMMIT_M)

    def _unused(self, cls: str) -> list:
        """The confirmed tracks of ``cls`` (the gate: its posts) that are not what an earlier
        task, or this one, took as its target: farther than the class's association radius
        from each (path markers: ``USED_RADIUS_M``)."""
        r = USED_RADIUS_M.get(cls, ASSOCIATION_RADIUS_M.get(cls, 0.5))
        used = [(u[1], u[2]) for u in self.o.used if u[0] == cls]
        tracks = self.map.gate_posts() if cls == "gate" else self.map.confirmed(cls)
        return [tr for tr in tracks
                if all(math.hypot(tr.x - x, tr.y - y) > r for x, y in used)
                and self._by_its_pinger(cls, tr.xy)]

    def _by_its_pinger(self, cls: str, xy: np.ndarray) -> bool:
        """Whether a track of ``cls`` at ``xy`` (2,) can be the object of the pinger of that
        name (see PINGER_BAND_M); True when the class has no pinger, it is not the one
        selected, or no bearing of it was heard since it was selected."""
        o = self.o
        hz = self.mission.pingers.get(cls)
        if hz is None or o.pinger_hz is None or hz != o.pinger_hz:
            return True
        h = self._direction_from(self._xy, None)
        if h is None:
            return True
        d = np.asarray(xy, dtype=float) - self._xy
        along = float(d @ unit(h))
        across = abs(float(d[0] * math.sin(h) - d[1] * math.cos(h)))
        return along > -PINGER_BEHIND_M and across <= PINGER_BAND_M + PINGER_BAND_SLOPE * max(
            along, 0.0)

    def _found(self, t: Task) -> bool:
        cls = t.target
        n = len(self._unused(cls))
        if t.kind == "EnterGate":
            return n >= 3
        if t.kind in ("TouchBuoys", "DropMarkers"):
            which = t.params.get("buoy", t.params.get("bin"))
            return n >= (1 if which == "nearest" else 2)
        return n >= 1

    def _precise(self, t: Task) -> bool:
        """Whether the target's tracks are located to ``TARGET_SIGMA_M`` (the gate's posts,
        whose section is 1.2 m wide for a 0.72 m hull, most of all)."""
        tracks = self._unused(t.target)
        sigma = TARGET_SIGMA_M.get(t.kind, 0.1)
        return bool(tracks) and all(tr.variance() <= sigma ** 2 for tr in tracks)

    def _use(self, cls: str, tracks) -> None:
        for tr in tracks:
            self.o.used.append([cls, tr.x, tr.y])
            self.o.target_ids.append(int(tr.id))

    def _direction(self, t: Task) -> float:
        """The heading a search or transition heads along [rad]."""
        o, d = self.o, t.search.direction
        if d == "path_marker" and o.marker_heading is not None:
            return o.marker_heading
        if d == "previous_path" and o.path_heading is not None:
            return o.path_heading
        if d == "pinger":
            h = self._direction_from(self._xy, None)
            if h is not None:
                return h
        return float(self._eta[5]) if o.setpoint is None else o.setpoint[2]

    def _direction_from(self, xy: np.ndarray, default: float | None) -> float | None:
        """The heading from ``xy`` (2,) towards the selected pinger [rad] (``default`` while
        none of its bearings was heard since it was selected)."""
        o = self.o
        if o.pinger_hz is None:
            return default
        since = -math.inf if math.isnan(o.pinger_t0) else o.pinger_t0
        h = self.pingers.direction(o.pinger_hz, since, np.asarray(xy, dtype=float), self._t)
        return default if h is None else h

    # ------------------------------------------------------------------ command states
    def _enter_SetDepth(self, t: Task) -> None:
        o = self.o
        if o.attempts.get(t.name, 0) and o.task_start is not None and o.search.get("retry"):
            # a retry starts again from where the task began, where it saw its target before,
            # when DP's straight way there keeps clear of every object known; else from here
            x, y, psi = o.task_start
            h = o.marker_heading if o.marker_heading is not None else o.path_heading
            if o.search.get("unseen") and h is not None:
                # the scan from there saw nothing of its target: on along the way the course
                # leads, so that the next scan sees farther ahead
                ahead = leg(np.array([x, y]), h, RETRY_ADVANCE_M)
                if self._dp_way_clear(ahead) and not self._in_lane_band(ahead):
                    self._log(f"{t.name}: nothing seen from where the task began; scanning "
                              f"again from ({ahead[0]:.1f}, {ahead[1]:.1f})")
                    self._hold(t.depth_m, heading=psi, xy=ahead)
                    return
            start = np.array([x, y])
            lanes = self._in_lane_band(start)
            if self._dp_way_clear(start) and not lanes:
                self._hold(t.depth_m, heading=psi, xy=start)
                return
            if lanes:
                self._log(f"{t.name}: where the task began lies in obstacle lane "
                          f"{lanes[0].lane.id}'s band; retrying from here")
            else:
                self._log(f"{t.name}: the way back to where the task began passes an object "
                          f"known; retrying from here")
            o.search = {}
        self._hold(t.depth_m)

    def _in_lane_band(self, xy: np.ndarray) -> list:
        """The obstacle lanes whose band (widened by STAND_MARGIN_M, at the depths the vehicle
        goes at) holds the point ``xy`` (2,) (:meth:`.lanes.Lanes.inside`). A retry does not
        go back to scan there: the vehicle would hold still in the band while a lap passes
        (it leaves a band it holds in at most LEAVE_MAX times, then stays)."""
        band = self.hull_radius_m + self.clearance_m + STAND_MARGIN_M
        return self.lanes.inside(np.asarray(xy, dtype=float), band, self._depths())

    def _dp_way_clear(self, goal: np.ndarray) -> bool:
        """Whether DP's straight way from here to ``goal`` (2,) keeps the clearance of every
        object known (no nearer than it is now, or than ``goal`` is)."""
        pts, need = self._known_objects(None)
        if not len(pts):
            return True
        r = needed(self._xy, goal, pts, need)
        return bool(np.all(segment_distances(self._xy, goal, pts) >= r))

    def _scan_offset(self, s, k: int) -> float | None:
        """The k-th heading offset of a scan [rad] (k >= 1), None when the scan is over: a full
        turn for sweeps of 360 deg or more, else out to +sweep/2 and then to -sweep/2."""
        n = int(round(360.0 / s.step_deg))
        if s.sweep_deg >= 360.0:
            return math.radians(k * s.step_deg) if k < n else None
        half = int(math.floor(s.sweep_deg / 2.0 / s.step_deg + 1e-9))
        if k <= half:
            return math.radians(k * s.step_deg)
        if k <= 2 * half:
            return -math.radians((k - half) * s.step_deg)
        return None

    def _on_SetDepth(self, t: Task) -> None:
        ok = abs(self._eta[2] - t.depth_m) <= self.mission.depth_tolerance_m
        if self.o.search.get("retry"):
            ok = ok and self._at_setpoint()           # back where the task began
        if self._settled(ok):
            self._fire("depth_reached")

    def _enter_SearchForTarget(self, t: Task) -> None:
        o, s = self.o, t.search
        base = float(self._eta[5])
        retry = o.attempts.get(t.name, 0)
        if retry and s.pattern == "scan" and t.kind != "EnterGate":
            # a retry does not look at the headings that did not show the target: half a step
            # on (a step wider than the camera's view leaves gaps between its headings)
            base += math.radians(0.5 * s.step_deg * retry)
        o.search = {"pattern": s.pattern, "k": 0, "base": base, "phase": "turn", "legs": 0}
        if s.pattern == "scan":
            self._hold(None, heading=base)
        else:
            o.search["heading"] = self._direction(t)
            self._hold(None, heading=o.search["heading"])

    def _on_SearchForTarget(self, t: Task) -> None:
        o, s, sr = self.o, t.search, self.o.search
        found = self._found(t)
        if t.kind == "EnterGate" and sr.get("look") is not None and not found:
            # looking at the section from in front: a post whose track splits or flickers for
            # a moment does not send the vehicle back to its scan
            if self._t - sr.get("seen_t", self._t) < GATE_LOOK_WAIT_S:
                return
            sr.pop("look")
        if found and t.kind != "EnterGate" and not self._precise(t) and o.mode == DP:
            # seen, but not yet well located: keep looking from here a little longer
            if sr.get("precise_t0") is None:
                sr["precise_t0"] = self._t
                if self._sweeping(s):
                    self._hold(None)                # a sweep stops turning: it stays in view
            if self._t - sr["precise_t0"] < PRECISION_WAIT_S.get(t.kind, 3.0):
                return
        if found:
            if o.mode == MANEUVER:
                # Stop first: DP without a setpoint, so the guidance stops smoothly on the path
                # and holds where it stopped.
                o.mode, o.setpoint = DP, None
                sr["phase"] = "stop"
                self._dirty = True
                return
            if sr.get("phase") == "stop" and self._speed >= REST_SPEED:
                return
            if t.kind == "EnterGate" and self._gate_look(t):
                return
            self._fire("target_found")
            return
        if self._wait_for_tentative(t):
            return
        if sr["phase"] == "stop":
            if self._speed >= REST_SPEED:
                return
            sr["phase"] = "turn"
            if o.setpoint is None:
                self._hold(None, heading=sr.get("heading") if sr["pattern"] == "advance"
                           else None)
        if sr["pattern"] == "advance" and sr["phase"] == "turn":
            if s.direction == "pinger" and not sr.get("heard"):
                # wait for a bearing of the selected pinger heard since it was selected (a
                # bearing of the pinger before is no direction for this search)
                h = self._direction_from(self._xy, None)
                if h is None and self._t - o.state_t0 < PINGER_WAIT_S:
                    return
                if h is None:
                    self._log(f"{t.name}: no bearing of the {o.pinger_hz:g} Hz pinger in "
                              f"{PINGER_WAIT_S:g} s; searching along the heading")
                    h = sr["heading"]
                sr["heard"] = True
                sr["heading"] = h
                self._hold(None, heading=h)
                return
            if self._settled(self._at_setpoint()):
                h = sr["heading"]
                ends = [leg(self._xy, h, s.leg_m)]
                if s.legs > 1:
                    ends.append(leg(ends[0], h, s.leg_m))
                targets = self._clear(self._xy.copy(), np.array(ends), None, f"{t.name} search")
                sr["legs"] = sr.get("legs", 0) + len(ends)
                first = heading_to(self._xy, targets[0])
                if abs(wrap_to_pi(first - self._eta[5])) > math.radians(
                        self.mission.heading_tolerance_deg):
                    # a detour first: DP turns to it before the path starts (bumpless)
                    sr["phase"], sr["pending"] = "aim", np.asarray(targets).tolist()
                    self._hold(None, heading=first)
                    return
                sr["phase"] = "legs"
                self._start_path(targets, t)
            return
        if sr["pattern"] == "advance" and sr["phase"] == "aim":
            if self._settled(self._at_setpoint()):
                sr["phase"] = "legs"
                self._start_path(np.array(sr.pop("pending")), t)
            return
        if sr["pattern"] == "advance" and sr["phase"] == "legs":
            def extend():
                if sr["legs"] >= s.legs:
                    return None
                sr["legs"] += 1
                a = np.array(o.targets[-1])
                # towards the pinger from where the leg starts
                h = self._direction_from(a, sr["heading"]) if s.direction == "pinger" \
                    else sr["heading"]
                return self._around(a, leg(a, h, s.leg_m), None)
            if self._blocked(t):
                # an object the legs must keep clear of moved or appeared: stop, legs anew
                o.replans += 1
                self._log(f"{t.name}: search legs blocked by an object seen; stopping to "
                          f"re-plan ({o.replans})")
                o.mode, o.setpoint = DP, None
                sr["phase"] = "stop"
                sr["heading"] = self._direction(t)
                self._dirty = True
                return
            self._advance_plan(extend)
            if self._arrived():
                if s.sweep_deg > 0.0:
                    sr.update(pattern="scan", k=0, base=float(self._eta[5]), phase="turn")
                    self._hold(None)
                else:
                    self._fail(f"{t.name}: {t.target} not found after {sr['legs']} legs")
            return
        # scan: turn in steps, dwell at each heading; a sweep (dwell_s 0) turns on to the next
        # heading once half a step from this one, so it never stops between them
        if self._sweeping(s) and not sr.get("near"):
            nxt = self._scan_offset(s, sr["k"] + 1)
            if nxt is not None and abs(wrap_to_pi(self._eta[5] - o.setpoint[2])) \
                    <= math.radians(0.5 * s.step_deg):
                sr["k"] += 1
                self._hold(None, heading=sr["base"] + nxt, xy=np.array(o.setpoint[:2]))
                return
        if self._settled(self._at_setpoint()):
            if sr.get("dwell_t0") is None:
                sr["dwell_t0"] = self._t
            if self._t - sr["dwell_t0"] < s.dwell_s:
                return
            sr["dwell_t0"] = None
            if sr.get("near"):
                # after moving closer: either side of the part first (one view each)
                self._hold(None, heading=sr["base"] + sr["near"].pop(0))
                self._dirty = True
                return
            sr["k"] += 1
            offset = self._scan_offset(s, sr["k"])
            if offset is None:
                if not sr.get("closer") and self._move_closer(t):
                    return
                self._fail(f"{t.name}: {t.target} not found in a {s.sweep_deg:g} deg scan")
                return
            self._hold(None, heading=sr["base"] + offset)
            self._dirty = True

    def _sweeping(self, s) -> bool:
        """Whether the search's scan turns on without stopping at its headings (``dwell_s`` 0): the
        camera looks as the vehicle turns. At the DP reference's omega = 0.6 rad/s the turn
        settles at about 13 deg/s for 45 deg steps (a lag of about 2 rate / omega behind a
        target kept 22-67 deg ahead), so an object crosses the front camera's 40 deg in about
        three seconds: some 30 frames at 10 Hz for the world model's 3 of 6."""
        return self.o.search.get("pattern") == "scan" and s.dwell_s == 0.0

    def _tentative(self, t: Task):
        """The tentative track of the task's target worth stopping for (see CONFIRM_WAIT_S):
        not confirmed, not what an earlier task used, detected ``CONFIRM_HITS`` times, the last
        lately, not waited for before; the most detected. None: none (the gate, whose posts
        a scan confirms by moving closer, is left out)."""
        if t.kind == "EnterGate":
            return None
        cls = t.target
        r = USED_RADIUS_M.get(cls, ASSOCIATION_RADIUS_M.get(cls, 0.5))
        used = [(u[1], u[2]) for u in self.o.used if u[0] == cls]
        waited = self.o.search.get("waited", [])
        best = None
        for tr in self.map.tracks.get(cls, []):
            if tr.confirmed or tr.hits < CONFIRM_HITS or self._t - tr.last_t > CONFIRM_RECENT_S \
                    or tr.id in waited \
                    or any(math.hypot(tr.x - x, tr.y - y) <= r for x, y in used) \
                    or not self._by_its_pinger(cls, tr.xy):
                continue
            if best is None or tr.hits > best.hits:
                best = tr
        return best

    def _wait_for_tentative(self, t: Task) -> bool:
        """Stop the search for a tentative track of its target, face it and wait for it to be
        confirmed (see CONFIRM_WAIT_S); True while waiting. When the wait ends (the track
        confirmed, gone, or the time up) the search goes on: a scan from the heading it was
        at, legs afresh from where the vehicle stopped."""
        o, sr = self.o, self.o.search
        w = sr.get("wait")
        if w is None:
            tr = self._tentative(t)
            if tr is None:
                return False
            psi = o.setpoint[2] if o.setpoint is not None else float(self._eta[5])
            sr["wait"] = w = {"id": int(tr.id), "t0": self._t, "psi": psi}
            self._log(f"{t.name}: {t.target} seen at ({tr.x:.1f}, {tr.y:.1f}), not yet "
                      f"confirmed: stopping to look")
            if o.mode == MANEUVER:
                o.mode, o.setpoint = DP, None      # the guidance stops on the path
            self._dirty = True
        tr = self.map.track(w["id"])
        if tr is None or tr.confirmed or self._t - w["t0"] >= CONFIRM_WAIT_S:
            sr.pop("wait")
            sr.setdefault("waited", []).append(w["id"])
            if sr["pattern"] == "advance" and sr["phase"] in ("legs", "aim"):
                # on along the legs not yet reached, from where DP stopped the vehicle: turned
                # to the first chord first (bumpless), as a detour's first leg is
                if sr["phase"] == "legs":
                    rest = [q for q in o.targets[o.active:]]
                    while len(rest) > 1 and math.dist(rest[0], self._xy) < t.acceptance_m:
                        rest.pop(0)
                    sr["pending"] = rest
                sr["phase"] = "aim"
                self._hold(None, heading=heading_to(self._xy, sr["pending"][0]))
            elif sr["pattern"] == "advance":
                sr["phase"] = "turn"
                self._hold(None, heading=sr.get("heading", w["psi"]))
            else:
                sr["dwell_t0"] = None
                self._hold(None, heading=w["psi"])
            self._dirty = True
            return False
        if o.setpoint is None:
            if self._speed >= REST_SPEED:
                return True                         # still stopping
            self._hold(None)
        d = tr.xy - self._xy
        if math.hypot(d[0], d[1]) > MIN_VIEW_RANGE:
            face = math.atan2(d[1], d[0])
            if abs(wrap_to_pi(face - o.setpoint[2])) > math.radians(1.0):
                self._hold(None, heading=face, xy=np.array(o.setpoint[:2]))
        return True

    #: Where a scan that saw only part of its target moves to, from the part's centre [m]; for
    #: the gate, back from the posts seen along its normal [m].
    CLOSER_M = 3.0
    GATE_BACK_M = 3.5

    def _move_closer(self, t: Task) -> bool:
        """After a scan that confirmed only part of the target (a gate post or two, one of two
        buoys): DP towards what it saw, to ``CLOSER_M`` from it, and scan again (once)."""
        part = self._unused(t.target)
        if not part:
            return False
        c = np.mean([tr.xy for tr in part], axis=0)
        d = c - self._xy
        dist = float(np.hypot(d[0], d[1]))
        if t.kind == "EnterGate":
            # in front of the posts seen, on the gate's normal (their faces' mean normal), far
            # enough back that a view to either side takes in the rest of the gate
            n = unit(math.atan2(sum(tr.s for tr in part), sum(tr.c for tr in part)))
            if float(n @ d) < 0.0:
                n = -n
            goal = c - self.GATE_BACK_M * n
            if float(np.hypot(*(goal - self._xy))) < 0.3:
                goal = self._xy.copy()
            heading = math.atan2(n[1], n[0])
        else:
            if dist <= self.CLOSER_M + 0.2:
                return False
            goal = c - self.CLOSER_M * d / dist
            heading = math.atan2(d[1], d[0])
        self._log(f"{t.name}: saw {len(part)} of the {t.target}; moving to "
                  f"({goal[0]:.1f}, {goal[1]:.1f}) to look again")
        view = 2.0 * self.zones.front_half_angle
        self.o.search.update(closer=True, k=0, base=heading, dwell_t0=None,
                             near=[view, -view, 0.0])
        self._hold(None, heading=heading, xy=goal)
        return True

    def _gate_plan(self, t: Task, start: np.ndarray, section: str | None = None
                   ) -> tuple[GatePlan, list, str]:
        """The plan through the gate from the posts' tracks (the line keeping the same number of
        standard deviations from both posts of the section), the tracks, and the section:
        ``section``, else the one chosen (``o.search["section"]``), else the mission file's,
        falling back to the large one when the small one cannot keep GATE_SIGMAS."""
        p = t.params
        tracks = self._unused(t.target)
        posts = np.array([tr.xy for tr in tracks])
        yaw = math.atan2(sum(tr.s for tr in tracks), sum(tr.c for tr in tracks))
        sig = [math.sqrt(tr.variance()) for tr in tracks]

        def plan(sec: str) -> GatePlan:
            return gate_plan(posts, yaw, sec, start, p["approach_m"], p["pass_m"], sigmas=sig,
                             keep_m=self.hull_radius_m + OBJECT_RADIUS_M["gate"],
                             allowance_m=GATE_ALLOWANCE_M)
        chosen = section or self.o.search.get("section")
        if chosen is not None:
            return plan(chosen), tracks, chosen
        small = plan(p["section"])
        if p["section"] == "small" and small.k < GATE_SIGMAS:
            large = plan("large")
            if large.k > small.k:
                self._log(f"{t.name}: the small section leaves {small.k:.1f} sigma of its "
                          f"posts beside the hull ({GATE_SIGMAS:g} needed): through the large "
                          f"one ({large.k:.1f} sigma)")
                return large, tracks, "large"
        return small, tracks, p["section"]

    def _gate_look(self, t: Task) -> bool:
        """Whether the gate's search still looks at the section before planning (see
        GATE_LOOK_M): it holds at the look point, facing the gate, until the section's posts are
        located or GATE_LOOK_WAIT_S has passed there; the section (small, else large) is chosen
        at its end."""
        sr = self.o.search
        sr["seen_t"] = self._t
        if sr.get("look") == "skip":
            return False
        try:
            plan, tracks, section = self._gate_plan(
                t, self._xy, sr.get("look_section", t.params["section"]))
        except PlanError:
            return False                              # GeneratePath says why
        look = plan.centre - GATE_LOOK_M * plan.normal
        heading = math.atan2(plan.normal[1], plan.normal[0])
        cur = sr.get("look")
        spent = cur is not None and self._t - sr["look_start"] >= GATE_LOOK_BUDGET_S
        if spent:
            if "look_section" not in sr:
                sr["look_section"] = self._gate_plan(t, self._xy)[2]
            sr["section"] = sr["look_section"]
            return False
        if cur is not None and not self._settled(self._at_setpoint()):
            return True                               # on the way there, or turning
        if cur is None or (math.dist(look, cur) > GATE_LOOK_TOL_M
                           and sr.get("looks", 0) < GATE_LOOKS):
            pts, need = self._known_objects(None)
            if len(pts) and float(np.min(segment_distances(self._xy, look, pts)
                                         - needed(self._xy, look, pts, need))) < 0.0:
                if cur is None:
                    sr["look"] = "skip"               # no straight way there: plan from here
                    return False
            else:
                sr["look"], sr["looks"], sr["look_t0"] = look.tolist(), sr.get("looks", 0) + 1, None
                sr.setdefault("look_start", self._t)
                self._log(f"{t.name}: looking at the {section} section from "
                          f"({look[0]:.1f}, {look[1]:.1f})")
                self._hold(None, heading=heading, xy=look)
                return True
        if sr.get("look_t0") is None:
            sr["look_t0"] = self._t
        i, j = plan.section_posts
        located = all(tracks[k].variance() <= TARGET_SIGMA_M["EnterGate"] ** 2 for k in (i, j))
        if not located and self._t - sr["look_t0"] < GATE_LOOK_WAIT_S:
            return True
        if "look_section" not in sr:
            # the section to pass, now that its posts are known as well as they will be
            _, _, chosen = self._gate_plan(t, self._xy)
            sr["look_section"] = chosen
            if chosen != section:
                sr["looks"] = 0
                return True                            # look at that one
        sr["section"] = sr["look_section"]
        return False

    def _enter_GeneratePath(self, t: Task) -> None:
        o = self.o
        start, psi = self._xy.copy(), float(self._eta[5])
        try:
            targets = self._plan(t, start, psi)
            # planned again on the way: on from here, not back to the points gone by
            targets = still_ahead(start, targets, POSITION_TOLERANCE if t.kind == "EnterGate"
                                  else t.acceptance_m)
        except PlanError as exc:
            rest = (o.targets[o.active:] if t.kind == "EnterGate" and o.search.get("replan")
                    else [])
            if not rest:
                o.search = {"error": str(exc)}
                return
            # stopped on the passage (a hold, a re-plan) with posts out of view that close:
            # on along the passage planned before, from here
            self._log(f"{t.name}: {exc}; on along the passage planned before")
            targets = np.array(rest, dtype=float)
        section = o.search.get("section")
        if t.kind == "EnterGate":
            # the passage itself (approach point, gate, beyond) is straight along the normal:
            # detours only on the way to its first point
            targets = np.vstack([self._routed(start, targets[:1], t), targets[1:]])
        else:
            targets = self._routed(start, targets, t)
        o.search = {"targets": np.asarray(targets).tolist()}
        if section is not None:
            o.search["section"] = section
        self._hold(None, heading=heading_to(start, targets[0]), xy=start)

    def _on_GeneratePath(self, t: Task) -> None:
        o = self.o
        if "error" in o.search:
            self._fail(f"{t.name}: {o.search['error']}")
            return
        if self._settled(self._at_setpoint()):
            self._start_path(np.array(o.search["targets"]), t)
            self._fire("path_ready")

    def _enter_FollowPath(self, t: Task) -> None:
        pass

    def _on_FollowPath(self, t: Task) -> None:
        o = self.o
        if o.search.get("replan"):
            if self._speed < REST_SPEED:
                del o.used[o.used_mark:]        # the target is planned for afresh
                o.target_ids = []
                self._fire("replan")
            return
        if self._blocked(t):
            o.replans += 1
            self._log(f"{t.name}: the path is blocked by an object that moved or appeared; "
                      f"stopping to re-plan ({o.replans})")
            o.mode, o.setpoint = DP, None
            o.search["replan"] = True
            self._dirty = True
            return
        self._advance_plan()
        if t.lost_timeout_s > 0.0 and o.target is not None and self._lost(t):
            self._fail(f"{t.name}: {t.target} lost (not seen for {t.lost_timeout_s:g} s)")
            return
        if self._arrived():
            self._fire("arrived")

    def _lost(self, t: Task) -> bool:
        """The target should be in the front camera's view, but the last ``lost_timeout_s`` of
        camera frames (of its class; each frame is a message, empty when nothing was seen) did
        not show it. Counted in frames rather than in time: perception that falls behind (a busy
        computer) delays frames, it does not lose the target. Frames in which no camera saw
        anything, for less than the world model's dropout grace, are a perception dropout, not
        misses (a dropout as long as the timeout must not fail the task)."""
        o = self.o
        target = np.array(o.target)
        if math.dist(self._eta[:3], target) < MIN_VIEW_RANGE or not in_front_sector(
                self._eta, target[None, :], self.zones.front_range_m,
                self.zones.front_half_angle)[0]:
            o.search["misses"] = 0
            return False
        if self.map.in_dropout(self._t):
            return False
        misses = o.search.get("misses", 0)
        for frame in self._frames.get(t.target, []):
            det = np.asarray(frame, dtype=float).reshape(-1, 4)
            near = det.size and np.min(np.hypot(det[:, 0] - target[0], det[:, 1] - target[1])) < 1.0
            misses = 0 if near else misses + 1
        o.search["misses"] = misses
        return misses >= math.ceil(t.lost_timeout_s * self.zones.camera_rate_hz)

    def _plan(self, t: Task, start: np.ndarray, psi: float) -> np.ndarray:
        """The task's waypoints from the target map (PlanError when they cannot be planned)."""
        o, p = self.o, t.params
        cls = t.target
        tracks = self._unused(cls)
        if t.kind == "EnterGate":
            plan, tracks, section = self._gate_plan(t, start)
            o.search["section"] = section
            o.target = [*plan.centre.tolist(), 0.0]
            o.facing = math.atan2(plan.normal[1], plan.normal[0])
            self._use(cls, tracks)
            return plan.waypoints
        if t.kind == "PathMarker":
            k = choose(np.array([tr.xy for tr in tracks]), "nearest", start)
            tr = tracks[k]
            o.marker_heading = tr.yaw
            o.target = [tr.x, tr.y, tr.z]
            self._use(cls, [tr])
            return self._marker_plan(tr.xy, tr.yaw, start, p["follow_m"], t)
        if t.kind in ("TouchBuoys", "DropMarkers", "ShootTorpedoes", "EnterOctagon"):
            which = p.get("buoy", p.get("bin", "nearest"))
            k = choose(np.array([tr.xy for tr in tracks]), which, start)
            tr = tracks[k]
            o.target = [tr.x, tr.y, tr.z]
            self._use(cls, [tr])
            if t.kind == "TouchBuoys":
                a = approach_plan(tr.xy, start, p["approach_m"], p["touch_distance_m"])
            elif t.kind == "ShootTorpedoes":
                n = unit(tr.yaw)
                if float(n @ (tr.xy - start)) < 0.0:
                    n = -n
                stand, o.facing = self._stand_point(tr.xy, n, p["standoff_m"], t)
                return stand[None, :]
            else:
                a = approach_plan(tr.xy, start, 1.5, 0.0)
            o.facing = a.facing
            return a.waypoints
        raise PlanError(f"{t.kind}: nothing to plan")

    def _out_of_lanes(self, nominal: np.ndarray, candidates, t: Task) -> np.ndarray | None:
        """None when the point ``nominal`` (2,) where the vehicle will stop is out of every
        obstacle lane's band (by STAND_MARGIN_M, at the depths it goes at); else the first of
        ``candidates`` (an iterable of (2,) points, the preferred first) that is, and is clear
        of the objects known (the task's own target excepted), or ``nominal`` if none is. A
        lap would pass the hull where it stops, and the vehicle may not stay in the band: it
        would leave it and come back, again and again."""
        band = self.hull_radius_m + self.clearance_m + STAND_MARGIN_M
        depths = self._depths()
        if not self.lanes.inside(nominal, band, depths):
            return None
        pts, need = self._known_objects(t)
        for q in candidates:
            if self.lanes.inside(q, band, depths):
                continue
            if len(pts) and float(np.min(np.hypot(*(pts - q).T) - need)) < 0.0:
                continue
            return np.asarray(q, dtype=float)
        return np.asarray(nominal, dtype=float)

    def _stand_point(self, target: np.ndarray, n: np.ndarray, standoff: float,
                     t: Task) -> tuple[np.ndarray, float]:
        """((2,) where to fire at ``target`` (2,) from, the heading to face there [rad]):
        ``standoff`` [m] before it along its normal ``n`` (2,) (unit, towards the target),
        facing along ``n``; where that point is in an obstacle lane's band, the one nearest to
        it that is not (:meth:`_out_of_lanes`; STANDOFF_MIN_M to ``standoff`` from the target,
        up to STAND_TURN_DEG off the normal, the hull's radius and ``clearance_m`` from the
        target's plane), facing the target."""
        nominal = target - standoff * n
        lo = min(STANDOFF_MIN_M, standoff)
        plane = self.hull_radius_m + self.clearance_m       # from the board's plane, at least
        cands = []
        for s in np.linspace(lo, standoff, max(2, int(round((standoff - lo) / 0.1)) + 1)):
            for deg in np.arange(-STAND_TURN_DEG, STAND_TURN_DEG + 1e-9, 5.0):
                a = math.radians(float(deg))
                if s * math.cos(a) >= plane:
                    cands.append(target - float(s) * (rotation_z(a)[:2, :2] @ n))
        cands.sort(key=lambda q: math.dist(q, nominal))
        best = self._out_of_lanes(nominal, cands, t)
        if best is None or best is nominal:
            return nominal, math.atan2(n[1], n[0])
        self._log(f"{t.name}: firing from ({best[0]:.1f}, {best[1]:.1f}), out of the obstacle "
                  "lanes' bands")
        return best, heading_to(best, target)

    def _marker_plan(self, bend: np.ndarray, yaw2: float, start: np.ndarray,
                     follow_m: float, t: Task) -> np.ndarray:
        """:func:`~.planner.path_marker_plan`, its end moved where it would stop in an obstacle
        lane's band (:meth:`_out_of_lanes`): shorter along the second section, down to
        MARKER_FOLLOW_MIN_M, else longer, up to MARKER_FOLLOW_MAX_M."""
        wps = path_marker_plan(bend, yaw2, start, follow_m)
        d = unit(yaw2)
        lo = min(MARKER_FOLLOW_MIN_M, follow_m)
        shorter = [bend + s * d for s in np.arange(follow_m - 0.1, lo - 1e-9, -0.1)]
        longer = [bend + s * d for s in np.arange(follow_m + 0.1, MARKER_FOLLOW_MAX_M + 1e-9, 0.1)]
        nominal = wps[-1]
        end = self._out_of_lanes(nominal, shorter + longer, t)
        if end is None or end is nominal:
            return wps
        self._log(f"{t.name}: along the marker to ({end[0]:.1f}, {end[1]:.1f}), out of the "
                  "obstacle lanes' bands")
        return path_marker_plan(bend, yaw2, start, float(np.hypot(*(end - bend))))

    # ------------------------------------------------------------------ actions
    def _enter_Touch(self, t: Task) -> None:
        back = self._xy - t.params["back_off_m"] * unit(self.o.facing)
        self._hold(None, heading=self.o.facing, xy=back)
        self._log(f"{t.name}: touched the buoy at ({self.o.target[0]:.2f}, {self.o.target[1]:.2f})")

    def _on_Touch(self, t: Task) -> None:
        if self._settled(self._at_setpoint(heading=False)):
            self._fire("action_done")

    def _enter_Drop(self, t: Task) -> None:
        self._hold(None)

    def _on_Drop(self, t: Task) -> None:
        if self._settled(self._at_setpoint(heading=False)) and \
                self._t - self.o.settle_t0 >= t.params["drop_s"]:
            self._log(f"{t.name}: markers dropped at ({self._xy[0]:.2f}, {self._xy[1]:.2f})")
            self._fire("action_done")

    def _enter_Fire(self, t: Task) -> None:
        self._hold(None, heading=self.o.facing)

    def _on_Fire(self, t: Task) -> None:
        if self._settled(self._at_setpoint()) and self._t - self.o.settle_t0 >= t.params["aim_s"]:
            self._log(f"{t.name}: torpedoes fired")
            self._fire("action_done")

    def _enter_Surface(self, t: Task) -> None:
        self._hold(self.mission.surface_depth_m)

    def _on_Surface(self, t: Task) -> None:
        if self._settled(abs(self._eta[2] - self.mission.surface_depth_m)
                         <= self.mission.depth_tolerance_m):
            self._fire("action_done")

    def _aborting(self, cmd: str) -> None:
        if cmd == HOLD:
            if self._t - self.o.state_t0 >= self.mission.abort_hold_s:
                self._fire("held")
        elif cmd == SURFACE:
            if abs(self._eta[2] - self.mission.surface_depth_m) <= self.mission.depth_tolerance_m:
                self._fire("surfaced")

    # ------------------------------------------------------------------ collision avoidance
    def _threat(self) -> tuple[float, Any] | None:
        """(closest distance [m], track) of the confirmed obstacle whose course passes the
        vehicle nearest within the horizon, if nearer than EVADE_M; else None."""
        best = None
        v_veh = np.zeros(2)           # it holds still (or is stopping): that is the premise
        for tr in self.map.confirmed(OBSTACLE):
            if self._t - tr.last_t > 3.0:
                continue                          # not seen lately: the risk manager's memory
            r = tr.at(self._t) - self._xy
            w = tr.velocity - v_veh
            ww = float(w @ w)
            tau = 0.0 if ww < 1e-9 else min(max(-float(r @ w) / ww, 0.0), EVADE_HORIZON_S)
            d = float(np.hypot(*(r + w * tau)))
            if d < EVADE_M and (best is None or d < best[0]):
                best = (d, tr)
        return best

    def _update_evasion(self, risk: bool) -> None:
        """Start, keep or end an evasion (see EVADE_M): a last resort of a vehicle that holds
        still (risk handling, DP) while an obstacle comes at it; a vehicle on its way stops for
        obstacles ahead as the thesis says (the risk manager)."""
        if not self.running or self.state.startswith(ABORTING):
            self._evade = None
            return
        holding = (risk or self.o.mode == DP or self._evade is not None
                   or self._yield is not None)
        threat = self._threat() if holding else None
        if threat is not None:
            self._evade_clear_t = None
            if self._evade is None:
                self._evade = self._evasion_goal(threat[1])
                self._log(f"obstacle on a collision course ({threat[0]:.2f} m): evading to "
                          f"({self._evade[0]:.1f}, {self._evade[1]:.1f})")
            return
        if self._evade is not None:
            if self._evade_clear_t is None:
                self._evade_clear_t = self._t
            if self._t - self._evade_clear_t >= EVADE_CLEAR_S:
                self._evade = None
                self._after_evasion = True
                self._log("obstacle's course clear: the mission goes on")

    def _evasion_goal(self, tr) -> list[float]:
        """A DP setpoint EVADE_STEP_M across the obstacle's course, on the vehicle's side of it
        (straight away from it when it stands still), clear of the objects known: turned by
        30 deg or EVADE_TURN_DEG, else 0.6 times as far, if the way straight across is not
        (never to the other side: that crosses in front of it). The course is the line of the
        lane the track swims on when that line was fitted to its sightings (:mod:`.lanes`):
        the velocity of a track just seen again can be tens of degrees off, and a step along
        the obstacle's way is no step out of it."""
        r = self._xy - tr.at(self._t)
        v = tr.velocity
        speed = float(np.hypot(*v))
        lane = next((ln for ln in self.lanes.lanes if ln.track == tr.id and ln.fitted), None)
        if lane is not None and speed > 0.05:
            v = lane.direction * speed
        if speed > 0.05:
            n = np.array([-v[1], v[0]]) / speed
            away = n if float(n @ r) >= 0.0 else -n
        else:
            dist = float(np.hypot(*r))
            away = r / dist if dist > 1e-6 else np.array([1.0, 0.0])
        # away from its course only (a step to the other side crosses in front of it): straight
        # across, else turned by up to EVADE_TURN_DEG, else shorter, the first whose straight
        # move keeps clear of the objects known (they stand still); if none does, the one that
        # comes least close to them (a vehicle holding next to the torpedo board is within
        # the clearance of it already: the full step straight across could be into it)
        pts, need = self._known_objects(None)
        steps = [self._xy + step * (rotation_z(math.radians(deg))[:2, :2] @ away)
                 for step in (EVADE_STEP_M, 0.6 * EVADE_STEP_M)
                 for deg in (0.0, 30.0, -30.0, EVADE_TURN_DEG, -EVADE_TURN_DEG)]
        goal = steps[0]
        if len(pts):
            margins = [float(np.min(segment_distances(self._xy, g, pts) - need)) for g in steps]
            goal = next((g for g, m in zip(steps, margins) if m >= 0.0),
                        steps[int(np.argmax(margins))])
        return [float(goal[0]), float(goal[1]), float(self._eta[5]), self._goal_depth()]

    def _way_ahead(self) -> np.ndarray | None:
        """(m, 2): the way the vehicle is about to go from where it is (what is left of its
        path, or a straight DP move to its setpoint); None when it stays where it is."""
        o = self.o
        if o.mode == MANEUVER and o.targets and o.active < len(o.targets):
            return np.vstack([self._xy[None, :], np.array(o.targets[o.active:])])
        if o.mode == DP and o.setpoint is not None and math.dist(
                self._xy, o.setpoint[:2]) > POSITION_TOLERANCE:
            return np.vstack([self._xy[None, :], np.array(o.setpoint[:2])[None, :]])
        return None

    def _goal_depth(self) -> float:
        """The depth the vehicle is going to [m]: its DP setpoint's, else the task's."""
        return float(self.o.depth if self.o.setpoint is None else self.o.setpoint[3])

    def _depths(self) -> tuple[float, float]:
        """The depths the lanes are judged at [m]: the vehicle's and the one it is going to."""
        return float(self._eta[2]), self._goal_depth()

    def _update_yield(self, risk: bool = False) -> None:
        """Start, go on with or end giving way at an obstacle's lane (STOP_AHEAD_M; the rules
        in :mod:`.lanes`); during a ``risk`` it only watches (the crossing is decided once
        the vehicle may move)."""
        if not self.running or self.state.startswith(ABORTING) or not self.lanes.lanes:
            self._yield = None
            return
        clearance = self.hull_radius_m + self.clearance_m
        y = self._yield
        if y is None and risk:
            return
        if y is None:
            way = self._way_ahead()
            c = None if way is None else self.lanes.crossing(way, clearance, self._depths())
            if c is None or c.ahead_m > STOP_AHEAD_M:
                self._leave_lane(clearance)
                return
            ok, why = self.lanes.verdict(c, self._t)
            if ok:
                if why != "crossing":
                    c.lane.cleared_t = self._t       # sets out: not stopped for it again
                    c.lane.cleared_for = self.lanes.clear_for(c, self._t, why)
                return
            z = self._goal_depth()
            y = self._yield = {"crossing": c, "sides": self.lanes.look_sides(c), "i": 0,
                               "t0": self._t, "facing_t": None,
                               "setpoint": [float(self._xy[0]), float(self._xy[1]),
                                            float(self._eta[5]), float(z)]}
            self._log(f"obstacle lane {c.lane.id} {c.ahead_m:.1f} m ahead ({why}): giving way, "
                      "looking along it")
        c: Crossing = y["crossing"]
        lane = c.lane
        if y.get("dash"):
            sp = y["setpoint"]
            ok, why = self.lanes.verdict(c, self._t)
            if not ok and why == "the obstacle is coming" and not y.get("aborted") and abs(
                    float(lane.offset(self._xy))) >= c.half_width:
                # seen coming before it is in the band: back to waiting, here (once: a lap
                # short enough to turn in view would keep it waiting; the next time it
                # goes on, and evades if it must)
                y["dash"], y["facing_t"], y["aborted"] = None, None, True
                sp[:2] = [float(self._xy[0]), float(self._xy[1])]
                lane.cleared_t = -math.inf
                self._log(f"obstacle lane {lane.id}: the obstacle comes: waiting")
                return
            if math.dist(self._xy, sp[:2]) <= 2 * POSITION_TOLERANCE or \
                    self._t - y["dash"] > DASH_MAX_S:
                self._yield = None
                self._log(f"obstacle lane {lane.id}: " + ("out of its band" if y.get("leave")
                                                          else "across"))
                self._go_on(y["rest"])
            return
        ok, why = self.lanes.verdict(c, self._t)
        if not ok and not risk and not lane.rerouted and self.lanes.never_behind(c):
            # a lap too short to cross behind its obstacle, both its ends known: the path
            # planned again goes round an end (:meth:`_lane_chains`)
            lane.rerouted = True
            self._yield = None
            self._after_evasion = True
            self._log(f"obstacle lane {lane.id}: its lap is too short to cross behind the "
                      "obstacle: round its end")
            return
        if not risk and (ok or self._t - y["t0"] > YIELD_MAX_S):
            if not ok:
                why = f"waited {YIELD_MAX_S:g} s"
            lane.cleared_t = self._t
            lane.cleared_for = self.lanes.clear_for(c, self._t, why)
            end, rest = self._beyond(c)
            cmd = self._split(self.state)[1]
            if end is None and cmd == "SearchForTarget":
                # a search leg that ends in the band: across to its far edge all the same (the
                # search goes on from there) rather than slowly along the leg into the lane
                end, rest = self._lane_exit(c, far=True), []
            if end is None and cmd == "FollowPath" and self.o.mode == MANEUVER:
                # a path that ends in the band (or just past it): on along what is left of it
                # at once, not planned again (the time the obstacle is away is short)
                way = self._way_ahead()
                rest = [] if way is None else [[float(q[0]), float(q[1])] for q in way[1:]
                                               if math.dist(q, self._xy) > 0.5]
                if rest:
                    self._yield = None
                    self._log(f"obstacle lane {lane.id}: {why}: on along the path")
                    self._go_on(rest)
                    return
            if end is None:
                self._yield = None
                self._log(f"obstacle lane {lane.id}: {why}: crossing")
                self._after_evasion = True           # the path planned again from here
                return
            other = self._lane_in_the_way(c, end)
            if other is not None:
                # the way across enters another lane's band it may not cross now: give way
                # at that one first (where two laps cross)
                y = self._yield = {"crossing": other, "sides": self.lanes.look_sides(other),
                                   "i": 0, "t0": y["t0"], "facing_t": None,
                                   "setpoint": y["setpoint"]}
                self._log(f"obstacle lane {lane.id}: {why}, but the way across enters lane "
                          f"{other.lane.id}: giving way, looking along it")
                return
            # across in DP, straight, still facing the side it looked at last
            y["dash"], y["rest"] = self._t, rest
            y["setpoint"][:2] = [float(end[0]), float(end[1])]
            self._log(f"obstacle lane {lane.id}: {why}: across to ({end[0]:.1f}, {end[1]:.1f})")
            return
        sp = y["setpoint"]
        here = np.array(sp[:2])
        if self._t - lane.last_t <= 1.0:
            aim, y["facing_t"] = lane.point(lane.last_s), None        # watch it pass
        else:
            side = y["sides"][min(y["i"], 1)]
            aim = lane.point(c.s + side * LOOK_AHEAD_M)
        sp[2] = heading_to(here, aim)
        if self._t - lane.last_t > 1.0:
            if abs(wrap_to_pi(self._eta[5] - sp[2])) <= math.radians(LOOK_TOLERANCE_DEG):
                if y["facing_t"] is None:
                    y["facing_t"] = self._t
                elif self._t - y["facing_t"] >= LOOK_DWELL_S:
                    lane.looked[y["sides"][min(y["i"], 1)]] = self._t
                    y["i"] += 1
                    y["facing_t"] = None
                    if y["i"] >= 2:
                        y["i"] = 0              # both seen empty: the verdict lets it go
            else:
                y["facing_t"] = None

    def _lane_in_the_way(self, c: Crossing, goal: np.ndarray) -> Crossing | None:
        """The band of a lane other than that of ``c`` which the straight move from here to
        ``goal`` (2,) enters first, if the vehicle may not cross it now
        (:meth:`.lanes.Lanes.verdict`); else None."""
        o = self.lanes.crossing(np.array([self._xy, goal]), self.hull_radius_m +
                                self.clearance_m, self._depths(), skip=c.lane)
        return None if o is None or self.lanes.verdict(o, self._t)[0] else o

    def _leave_lane(self, clearance: float) -> None:
        """Holding still (DP, or slower than LEAVE_BELOW_MPS) inside the band of a lane it may
        not be in now (:meth:`.lanes.Lanes.verdict` at its own place, holding: having set out
        across the lane does not count once it stops in the band; an obstacle not yet seen to
        turn back may swim laps all the same): out of the band first, across the lane's line
        to the nearer edge (the other one if the way there is not clear of the objects known),
        in DP, facing along the lane where the obstacle was last seen; then the mission goes
        on as after an evasion (planned again from there, a path that enters the band stops
        short of it and looks). At most LEAVE_MAX times per lane (a task whose target is in
        the band)."""
        if self.o.mode != DP and self._speed > LEAVE_BELOW_MPS:
            return
        for c in self.lanes.inside(self._xy, clearance, self._depths()):
            lane = c.lane
            ok, why = self.lanes.verdict(c, self._t, holding=True)
            if ok or lane.left >= LEAVE_MAX:
                continue
            goal = self._lane_exit(c)
            if goal is None:
                continue
            lane.left += 1
            lane.cleared_t = -math.inf          # back across it: after a look
            z = self._goal_depth()
            side = 1 if lane.last_s >= c.s else -1
            psi = heading_to(goal, lane.point(c.s + side * LOOK_AHEAD_M))
            self._yield = {"crossing": c, "sides": self.lanes.look_sides(c), "i": 0,
                           "t0": self._t, "facing_t": None, "dash": self._t, "rest": [],
                           "leave": True,
                           "setpoint": [float(goal[0]), float(goal[1]), float(psi), float(z)]}
            self._log(f"holding in obstacle lane {lane.id}'s band ({why}): out of it to "
                      f"({goal[0]:.1f}, {goal[1]:.1f})")
            return

    def _lane_exit(self, c: Crossing, far: bool = False) -> np.ndarray | None:
        """(2,) the point DASH_MARGIN_M (and the tolerance) beyond the edge of the band of ``c`` straight across
        the lane's line from the vehicle, on its own side, else the other (``far``: the other
        side only), whichever the straight move keeps clear of the objects known, the one that
        enters no other lane's band it may not cross now (:meth:`_lane_in_the_way`) first;
        None if none keeps clear of the objects."""
        lane = c.lane
        n = np.array([-lane.direction[1], lane.direction[0]])
        off = float(lane.offset(self._xy))
        own = 1.0 if off >= 0.0 else -1.0
        task = self._split(self.state)[0]
        pts, need = self._known_objects(self.mission.task(task) if task != ABORTING else None)
        # beyond the edge by more than the tolerance it is reached within (else it stops in
        # the band still)
        beyond = c.half_width + DASH_MARGIN_M + 2 * POSITION_TOLERANCE
        clear = []
        for side in ((-own,) if far else (own, -own)):
            goal = self._xy + n * (side * beyond - off)
            if not len(pts) or float(np.min(segment_distances(self._xy, goal, pts)
                                            - need)) >= 0.0:
                clear.append(goal)
        return next((g for g in clear if self._lane_in_the_way(c, g) is None),
                    clear[0] if clear else None)

    def _go_on(self, rest: list) -> None:
        """After a crossing in DP: on along what is left of the path beyond it (``rest``) from
        here at once (no turn on the spot, no new plan: the crossing was judged for now), or,
        off a path, as after an evasion."""
        task, cmd = self._split(self.state)
        if cmd == "FollowPath" and rest and self.o.mode == MANEUVER:
            self.o.setpoint = None
            self._start_path(np.array(rest), self.mission.task(task))
        else:
            self._after_evasion = True

    def _beyond(self, c: Crossing) -> tuple[np.ndarray | None, list]:
        """((2,) the first point of the way ahead past the band of the crossing ``c`` by
        DASH_MARGIN_M, the way's points after it), if the straight move there from here keeps
        clear of the objects known; else (None, []): the path planned again takes it across."""
        way = self._way_ahead()
        if way is None:
            return None, []
        lane, w = c.lane, c.half_width + DASH_MARGIN_M
        pts, ahead = path_samples(way)
        inside = np.abs((pts - lane.origin) @ np.array([-lane.direction[1],
                                                        lane.direction[0]])) < w
        entered = np.maximum.accumulate(inside)
        out = np.flatnonzero(entered & ~inside)
        if not len(out):
            return None, []
        p = pts[out[0]]
        task = self._split(self.state)[0]
        objs, need = self._known_objects(self.mission.task(task) if task != ABORTING else None)
        if len(objs) and float(np.min(segment_distances(self._xy, p, objs) - need)) < 0.0:
            return None, []
        # what is left of the way: its points beyond p (a point at p: no C3 path)
        legs = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(way, axis=0).T))])
        rest = way[legs > ahead[out[0]] + 1e-9]
        return p, [[float(q[0]), float(q[1])] for q in rest if math.dist(q, p) > 0.5]

    def _resume_after_evasion(self) -> None:
        """The evasion's DP ended the path the vehicle was on: plan it again from here (a path
        about to start: from here, not from where it was to start)."""
        self._after_evasion = False
        o = self.o
        task, cmd = self._split(self.state)
        if cmd == "GeneratePath" and task != ABORTING:
            del o.used[o.used_mark:]            # the target is planned for afresh
            o.target_ids = []
            self._enter_GeneratePath(self.mission.task(task))
        elif cmd == "FollowPath":
            o.search["replan"] = True
            o.mode, o.setpoint = DP, None
        elif cmd == "SearchForTarget" and o.search.get("phase") in ("legs", "aim"):
            o.mode, o.setpoint = DP, None
            o.search["phase"] = "stop"
        self._dirty = True

    # ------------------------------------------------------------------ output
    def state_text(self) -> str:
        st = self.state
        if st == FAILED:
            return f"{FAILED}: {self.o.reason or 'failed'}"
        return state_path(st)

    def commands(self) -> Commands:
        o = self.o
        wps = None
        if o.departure is not None and o.targets and o.published:
            wps = np.vstack([np.array(o.departure)[None, :], np.array(o.targets[:o.published])])
        hold = self._evade if self._evade is not None else (
            self._yield["setpoint"] if self._yield is not None else None)
        if hold is not None:
            return Commands(state=self.state_text(), mode=EVADE, waypoints=wps, depth=o.depth,
                            generation=o.generation, setpoint=tuple(hold),
                            speed=o.speed, pinger_hz=o.pinger_hz,
                            segments=tuple(tuple(r) for r in o.segments), hold=self.holding,
                            aborting=self.aborting_for)
        # a health hold stops a vehicle under way (DP with no new setpoint: the guidance stops on
        # the path and holds there); the path is planned again when it is over. An abort for
        # health surfaces also during a risk (EVADE: DP whatever the risk; a risk manager that
        # cannot judge, with perception or odometry gone, must not keep a leaking vehicle down).
        mode = DP if self._health_hold and o.mode == MANEUVER else o.mode
        if self.state.startswith(ABORTING) and o.reason.partition(":")[0] in H.CONDITIONS:
            mode = EVADE
        return Commands(state=self.state_text(), mode=mode, waypoints=wps, depth=o.depth,
                        generation=o.generation,
                        setpoint=tuple(o.setpoint) if o.setpoint is not None else None,
                        speed=o.speed, pinger_hz=o.pinger_hz,
                        segments=tuple(tuple(r) for r in o.segments), hold=self.holding,
                        aborting=self.aborting_for)

    @property
    def aborting_for(self) -> str:
        """In an abort (Aborting/...), its reason; "" otherwise."""
        return (self.o.reason or "aborted") if self.state.startswith(ABORTING) else ""

    @property
    def holding(self) -> str:
        """The health condition the mission holds for (``hold``, ``hold_then_abort`` until the
        abort, a silent risk manager: its hold as a risk); "" when none."""
        return (self._health_hold or self._risk_hold).partition(":")[0]


__all__ = ["Commands", "MissionManager", "Perceived", "SEGMENT_COLUMNS", "Zones"]
