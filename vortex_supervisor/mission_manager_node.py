"""rclpy node of the mission manager (thesis sec. 5.2.1): perception, odometry and the risk state
in; waypoints, DP setpoint, speed, mode request, pinger frequency, mission state and the segment
table out; start and abort services. A thin shell around :mod:`vortex_supervisor.mission`."""
from __future__ import annotations

import math
import time

import numpy as np
from std_srvs.srv import Trigger

from vortex_control.allocation import ThrustAllocator
from vortex_control.thruster_health import HealthBoard
from vortex_control.vehicle import load_vehicle
from vortex_common.cameras import camera_param_rows
from vortex_msgs_py import contract as C
from vortex_msgs_py.cdr import odometry_from_cdr
from vortex_msgs_py.convert import (DIAG_ERROR, DIAG_WARN, battery_from_msg, bearing_from_msg,
                                    frequency_msg, health_from_msg, mission_state_msg,
                                    mode_request_msg, path_msg, pose_array_from_msg,
                                    risk_state_from_msg, segments_from_msg, setpoint_msg,
                                    speed_msg, stamp_ns, table_msg, world_model_msg)
from vortex_msgs_py.diagnostics import Status
from vortex_msgs_py.node import FRAME_PARAMS, VortexNode
from vortex_msgs_py.operator import OPERATOR_PARAMS, OperatorState
from vortex_msgs_py.parameters import Param
from vortex_msgs_py.runtime import run_node

from . import health as H
from . import objective as store
from .mission import MissionManager, Perceived, Zones
from .mission_file import CLASSES, load_mission
from .planner import SEGMENT_COLUMNS
from .start import StartCountdown
from .statecharts import IDLE
from .world_model import OBSTACLE, WorldModelParams

MISSION_MANAGER_PARAMS = (
    Param("mission_file", "robosub_2019", "the mission (a path, or a name in config/missions/)"),
    Param("objective_file", "", "where the objective is stored on every change, so that a "
          "restarted mission manager resumes ('' = not stored)"),
    Param("resume_window_s", 120.0, "resume from the objective file only if it was written less "
          "than this long ago [s wall] (a respawn resumes, a new launch the next day does not); "
          "0 = never resume", low=0.0, high=1e6),
    Param("start_delay_s", -1.0, "the mission starts by itself this long after the node's first "
          "tick [s of the node clock] (SIL's scenarios); < 0: only on the start service or the "
          "start switch (the robot: config/nodes.yaml)", low=-1.0, high=3600.0),
    Param("start_countdown_s", 0.0, "from the start service or the start switch to the start "
          "of the mission [s of the node clock] (time to let go of the vehicle); 0 = at once",
          low=0.0, high=600.0),
    Param("tick_period_s", 0.1, "period of the mission logic [s of the node clock]", low=0.01,
          high=1.0),
    # the cameras as the lost-target check (a target is lost after lost_timeout_s of frames
    # without it) and the world model assume them (defaults: config/vehicle.yaml)
    *(Param(name, default, what, low=low, high=high) for name, default, what, low, high
      in camera_param_rows(("front_range_m", "front_half_angle_deg", "rate_hz",
                            "bottom_radius_m"))),
    Param("quiet_wall_s", 0.5, "a stream counts as stale for the health section (odometry, "
          "perception, the risk manager's heartbeat) only if nothing arrived for this long in "
          "wall time too [s wall]: a SIL whose clock runs faster than the wall makes a late "
          "process look silent; on the robot a floor below the after_s changes nothing",
          low=0.0, high=60.0),
    Param("vehicle_file", "vehicle.yaml", "the vehicle whose thrusters the health section's "
          "needs are judged against (the reach of the thrusters a /thrusters/health report "
          "leaves)"),
    Param("operating_area_m", "", "the world model's operating area as 'x,y; x,y; ...' in odom "
          "[m] (a polygon; detections outside it are not objects); '' = no such check"),
    Param("clearance_m", 0.5, "every path keeps this much between the hull and every object the "
          "world model knows, but the task's own target [m]", low=0.0, high=10.0),
    Param("hull_radius_m", 0.36, "the hull's radius for the clearance [m]", low=0.0, high=5.0),
)

#: Frames per class kept between two ticks (a flood of messages is not more news).
INBOX_FRAMES = 5
#: /world_model/tracks is published at 2 Hz of the node clock [ns].
WORLD_MODEL_PERIOD_NS = 500_000_000


def parse_area(text: str) -> tuple[tuple[float, float], ...]:
    """``"x,y; x,y; ..."`` [m] -> polygon corners; ValueError naming the bad corner."""
    out = []
    for k, item in enumerate(x.strip() for x in text.split(";")):
        if not item:
            continue
        try:
            x, y = (float(v) for v in item.split(","))
        except ValueError:
            raise ValueError(f"operating_area_m: corner {k} '{item}' is not x,y in metres") \
                from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"operating_area_m: corner {k} '{item}' is not finite")
        out.append((x, y))
    if out and len(out) < 3:
        raise ValueError("operating_area_m: a polygon needs at least 3 corners")
    return tuple(out)


class MissionManagerNode(VortexNode):
    """Runs the mission file's statechart at ``tick_period_s`` on the latest odometry and what
    perception reported since the last tick; publishes each output when it changes (all of them
    latched). ``/supervisor/start`` starts a mission that waits; ``/supervisor/abort`` holds
    position, surfaces and ends in MissionFailed."""

    PARAMS = (*MISSION_MANAGER_PARAMS, *FRAME_PARAMS, *OPERATOR_PARAMS)

    def __init__(self, **kwargs) -> None:
        super().__init__("mission_manager", self.PARAMS, **kwargs)
        self.updater.add("mission", self.check_mission)
        p = self.p
        self.mission = load_mission(p["mission_file"])
        log = self.get_logger()
        world = WorldModelParams(front_range_m=p["front_range_m"],
                                 front_half_angle_deg=p["front_half_angle_deg"],
                                 bottom_radius_m=p["bottom_radius_m"],
                                 area=parse_area(p["operating_area_m"]))
        # A store that cannot be trusted never stops the node (a respawned one would exit at
        # once, five times, and the mission be lost): set aside, reported, and the mission goes
        # on unpersisted or, when it held a mission in progress, ends safely (objective.py).
        opening = store.open_store(p["objective_file"], p["resume_window_s"])
        # (level, reason) for /diagnostics: ERROR when the mission is not persisted or ends for
        # it, WARN when an old store was set aside
        self.store_problem: tuple[int, str] | None = None
        self.store_reported = False
        if opening.problem:
            log.error(opening.problem)
            self.store_problem = (DIAG_ERROR if opening.abort_reason or not opening.persisted
                                  else DIAG_WARN, opening.problem)

        def manager(path):
            return MissionManager(
                self.mission, store_path=path, start_delay_s=p["start_delay_s"],
                zones=Zones(front_range_m=p["front_range_m"],
                            front_half_angle=math.radians(p["front_half_angle_deg"]),
                            camera_rate_hz=p["camera_rate_hz"]),
                log=log.info, world=world, clearance_m=p["clearance_m"],
                hull_radius_m=p["hull_radius_m"])
        abort = opening.abort_reason
        try:
            self.core = manager(opening.path)
        except (ValueError, TypeError, KeyError) as exc:   # it read, but cannot be resumed from
            try:
                aside = f"set aside as {store.set_aside(opening.path).name}"
                path = opening.path
            except OSError as err:
                aside, path = f"cannot be set aside ({err.strerror}): not persisted", None
            abort = f"objective store {opening.path} cannot be resumed from ({exc}), {aside}"
            self.store_problem = (DIAG_ERROR, abort)
            log.error(abort)
            self.core = manager(path)
        if not opening.persisted:
            self.core.store_path = None     # resumed (if it could be), but never written
        if abort:
            self.core.abort(abort)          # hold, surface, MissionFailed: <the reason>
        self.pub_world = self.publisher(C.WORLD_MODEL)
        self.world_sent_ns = -WORLD_MODEL_PERIOD_NS
        self.odom = None
        self.risk = False
        self.inbox: dict[str, list[np.ndarray]] = {}
        self.pinger: tuple | None = None
        self.obstacles: np.ndarray | None = None
        self.obstacle_frames: list[np.ndarray] = []
        self.flooded = 0
        self.sent: dict[str, object] = {}
        self.pub = {t.name: self.publisher(t) for t in (
            C.WAYPOINTS, C.MODE_REQUEST, C.DP_SETPOINT, C.SPEED, C.MISSION_STATE,
            C.SEGMENT_TABLE, C.PINGER_FREQUENCY)}
        # sensor-like inputs best effort (they hear a best-effort estimator or perception too;
        # vortex-sil makes them reliable through QoS overrides), the newest odometry only
        self.subscribe(C.ODOMETRY, self.on_odometry, raw=True, latest=True)
        for cls in CLASSES:
            self.subscribe(C.PERCEPTION_CLASSES[cls], lambda m, c=cls: self.on_objects(c, m),
                           sensor=True)
        self.subscribe(C.PERCEPTION_OBSTACLES, self.on_obstacles, sensor=True)
        self.subscribe(C.PINGER, self.on_pinger, sensor=True)
        self.subscribe(C.RISK_STATE, self.on_risk)
        self.subscribe(C.SEGMENTS, self.on_segments)
        # health (docs/health.md): the battery, the leak sensor (latched and volatile, as the
        # operator's topics), the risk manager's heartbeat, the thrusters' health reports
        self.heard_perception_ns: int | None = None
        self.arrived: dict[str, float] = {}     # stream -> wall time of its last message [s]
        self.reported_health: dict[str, str] = {}
        self.heartbeat_ns: int | None = None
        self.first_tick_ns: int | None = None   # node clock of the first tick with a pose
        self.leak: bool | None = None
        self.battery: tuple[float | None, float | None] = (None, None)
        self.subscribe(C.BATTERY, self.on_battery, sensor=True)
        self.subscribe(C.LEAK, self.on_leak)
        self.subscribe(C.LEAK, self.on_leak, qos=C.QOS_STATE_VOLATILE, entity_id="volatile")
        self.subscribe(C.RISK_HEARTBEAT, self.on_heartbeat, sensor=True)
        self.allocator = ThrustAllocator.from_params(load_vehicle(p["vehicle_file"]).thrusters)
        self.thrusters = HealthBoard(self.allocator.count)
        self.reach: np.ndarray | None = None
        self.subscribe(C.HEALTH, self.on_thruster_health)
        self.operator = OperatorState(self)
        self.countdown = StartCountdown(p["start_countdown_s"])
        # the start switch: latched (a latching publisher) and volatile (ros2 topic pub), as
        # the operator's topics are read
        self.subscribe(C.START_SWITCH, self.on_start_switch)
        self.subscribe(C.START_SWITCH, self.on_start_switch, qos=C.QOS_STATE_VOLATILE,
                       entity_id="volatile")
        self.create_service(Trigger, C.SERVICE_START, self.on_start)
        self.create_service(Trigger, C.SERVICE_ABORT, self.on_abort)
        self.create_timer(p["tick_period_s"], self.tick)
        how = "resumed in " + self.core.state_text() if self.core.resumed else (
            f"starts in {p['start_delay_s']:g} s" if p["start_delay_s"] >= 0 else
            f"waits for {C.SERVICE_START} or {C.START_SWITCH.name}"
            + (f" (then {p['start_countdown_s']:g} s)" if p["start_countdown_s"] > 0 else ""))
        log.info(f"mission {self.mission.name}: {len(self.mission.tasks)} tasks; {how}")
        # At once, before the first tick (which waits for the clock): DP and the state, so that
        # the control mode is known and the guidance holds the start (in lockstep SIL the clock
        # moves only once the chain answers); after a restart, everything it had published.
        self.publish_commands(self.core.commands(), force=True)

    # ----------------------------------------------------------------- inputs
    def on_odometry(self, msg) -> None:
        odo = self.decode("odometry", odometry_from_cdr, msg, frames=self.frame_ids)
        if odo is not None:
            self.odom = odo
            self.arrived["odometry"] = time.monotonic()

    def on_objects(self, cls: str, msg) -> None:
        got = self.decode(f"{cls} poses", pose_array_from_msg, msg, frames=self.frame_ids)
        if got is not None:
            self.heard_perception_ns = self.now_ns()
            self.arrived["perception"] = time.monotonic()
            # the frames since the last tick, at most INBOX_FRAMES (a flood is not more news)
            box = self.inbox.setdefault(cls, [])
            box.append(got[1])
            if len(box) > INBOX_FRAMES:
                del box[0]
                self.flooded += 1

    def on_obstacles(self, msg) -> None:
        got = self.decode("obstacles", pose_array_from_msg, msg, frames=self.frame_ids)
        if got is not None:
            self.heard_perception_ns = self.now_ns()
            self.arrived["perception"] = time.monotonic()
            self.obstacles = got[1]
            self.obstacle_frames = (self.obstacle_frames + [got[1]])[-INBOX_FRAMES:]

    def on_pinger(self, msg) -> None:
        got = self.decode("pinger bearing", bearing_from_msg, msg, frames=self.frame_ids)
        if got is not None:
            self.pinger = got          # (stamp, bearing, frequency): whose, and when heard

    def on_risk(self, msg) -> None:
        state = self.decode("risk state", risk_state_from_msg, msg)
        if state is not None:
            self.risk = state == C.RISK_HANDLING

    def on_battery(self, msg) -> None:
        got = self.decode("battery", battery_from_msg, msg)
        if got is not None:
            self.battery = got

    def on_leak(self, msg) -> None:
        self.leak = bool(msg.data)

    def on_heartbeat(self, msg) -> None:
        t = stamp_ns(msg.clock)
        self.arrived["risk"] = time.monotonic()
        if self.heartbeat_ns is None or t > self.heartbeat_ns:
            self.heartbeat_ns = t

    def on_thruster_health(self, msg) -> None:
        got = self.decode("thruster health", health_from_msg, msg, self.allocator.count)
        if got is not None and self.thrusters.report(got[0], got[2]):
            f = self.thrusters.factors
            self.reach = None if np.all(f == 1.0) else H.reach_of(
                *self.allocator.with_health(f).max_wrench())

    def health_inputs(self, now_ns: int) -> H.HealthInputs:
        """What the node knows of the vehicle's health at ``now_ns`` (node clock)."""
        wall = time.monotonic()

        def age(t_ns, stream):
            if t_ns is None:
                # never heard: silent for as long as this node has ticked (a mission manager
                # respawned mid-mission does not hold at its first tick for a heartbeat that
                # has not reached it yet)
                t_ns = self.first_tick_ns
                if t_ns is None:
                    return math.inf
            if wall - self.arrived.get(stream, -math.inf) < self.p["quiet_wall_s"]:
                return 0.0                   # heard lately in wall time: late, not silent
            return max(0.0, (now_ns - t_ns) / 1e9)
        f = self.thrusters.factors
        return H.HealthInputs(
            leak=self.leak, battery_percent=self.battery[0], battery_v=self.battery[1],
            odometry_age_s=age(None if self.odom is None else self.odom.t_ns, "odometry"),
            perception_age_s=age(self.heard_perception_ns, "perception"),
            risk_age_s=age(self.heartbeat_ns, "risk"),
            thruster_health=None if np.all(f == 1.0) else f,
            reach=None if self.reach is None else self.reach)

    def on_segments(self, msg) -> None:
        seg = self.decode("segments", segments_from_msg, msg)
        if seg is not None:
            self.core.lam = seg.lam

    def check_mission(self, stat: Status) -> None:
        """/diagnostics: the objective store, the health conditions and their responses, a
        pause, the start countdown; the mission's state, tracks and refused detections."""
        if self.store_problem:
            stat.merge_summary(*self.store_problem)
        for c, why in self.core.conditions.items():
            r = self.core.responses.get(c, "")
            level = DIAG_WARN if r in (H.REPORT, H.HOLD, H.CONTINUE_IF_CAPABLE) else DIAG_ERROR
            stat.merge_summary(level, f"health: {c}: {why} -> {r}")
        if self.operator.pause_reason:
            stat.merge_summary(DIAG_WARN, f"mission paused: {self.operator.pause_reason}")
        if self.countdown.counting:
            stat.merge_summary(DIAG_WARN, "start countdown: the mission starts in "
                               f"{self.countdown.left_s(self.now_ns() / 1e9):.1f} s")
        m = self.core.map
        refused = sum(m.rejected.values()) + self.core.pingers.refused
        stat.add("mission state", self.core.state_text())
        stat.add("health conditions", ", ".join(self.core.conditions) or "none")
        stat.add("tracks confirmed", sum(len(m.confirmed(c)) for c in m.tracks))
        stat.add("detections refused", refused)
        stat.add("frames beyond the rate", self.flooded)
        for why, n in sorted(m.rejected.items()):
            stat.add(f"refused: {why}", n)

    def request_start(self, source: str) -> tuple[bool, str]:
        """A start asked for by ``source`` (the service, the switch): at once, or after the
        countdown; (accepted, what happens)."""
        if self.core.state != IDLE:
            return False, f"not idle: {self.core.state_text()}"
        if self.countdown.countdown_s <= 0.0:
            ok = self.core.start()
            return ok, "starting" if ok else "already starting"
        if not self.countdown.request(self.now_ns() / 1e9):
            return False, "already counting down"
        what = f"starting in {self.countdown.countdown_s:g} s"
        self.get_logger().info(f"{source}: {what}")
        return True, what

    def on_start(self, _request, response):
        response.success, response.message = self.request_start(C.SERVICE_START)
        return response

    def on_start_switch(self, msg) -> None:
        if bool(msg.data):
            self.request_start(C.START_SWITCH.name)
        elif self.countdown.cancel():
            self.get_logger().warning("start switch released: countdown cancelled")

    def on_abort(self, _request, response):
        response.success = self.core.abort()
        response.message = ("aborting: holding position, then surfacing" if response.success
                            else f"nothing to abort: {self.core.state_text()}")
        return response

    # ----------------------------------------------------------------- the tick
    def tick(self) -> None:
        odo = self.odom
        now = self.now_ns()
        if self.countdown.due(now / 1e9):
            self.core.start()
            self.get_logger().info("countdown over: the mission starts")
        if odo is None:
            return                   # nothing to act from yet (no pose, no clock of its own)
        if self.first_tick_ns is None:
            self.first_tick_ns = now
        # stale odometry: the core still steps, on the last pose, so that the mission file's
        # response to it (hold, then abort) acts; it sees how old the pose is in the health
        health = self.health_inputs(now)
        frames = dict(self.inbox)
        frames[OBSTACLE] = self.obstacle_frames
        pinger = self.pinger
        perceived = Perceived(objects=frames, obstacles=self.obstacles,
                              pinger=None if pinger is None else pinger[1],
                              pinger_hz=None if pinger is None else pinger[2],
                              pinger_t=None if pinger is None else pinger[0] / 1e9)
        self.inbox, self.obstacle_frames, self.pinger = {}, [], None
        try:
            cmd = self.core.step(now / 1e9, odo.eta, odo.nu, perceived, risk=self.risk,
                                 halted=self.operator.pause_reason, health=health)
        except OSError as exc:           # the store cannot be written any more: go on without
            why = (f"objective store {self.core.store_path}: cannot write "
                   f"({exc.strerror or exc}): the mission is not persisted")
            self.get_logger().error(why)
            self.store_problem = (DIAG_ERROR, why)
            self.store_reported = False
            self.core.store_path = None
            cmd = self.core.commands()
        self.publish_commands(cmd)
        if (self.store_problem and not self.store_reported
                and self.updater.readers() > 0):
            # at once once heard, not at the next second of wall time: a mission manager that
            # dies again within that second (a store damaged again) would never have said it
            self.store_reported = True
            self.updater.force_update()
        if self.core.responses != self.reported_health:
            # a condition that changes what the vehicle does is reported at once, as
            # diagnostic_updater's force_update (not a second later: SIL runs at 10x and more)
            self.reported_health = dict(self.core.responses)
            self.updater.force_update()
        if now - self.world_sent_ns >= WORLD_MODEL_PERIOD_NS:
            self.world_sent_ns = now
            self.publish(self.pub_world, world_model_msg(now, self.core.map,
                                                         frames=self.frame_ids))

    def _changed(self, key: str, value) -> bool:
        old = self.sent.get(key, None)
        same = (old is not None and (np.array_equal(old, value) if isinstance(value, np.ndarray)
                                     else old == value))
        if same:
            return False
        self.sent[key] = value
        return True

    def publish_commands(self, cmd, force: bool = False) -> None:
        if force:
            self.sent.clear()
        t = self.now_ns()
        if cmd.pinger_hz is not None and self._changed("pinger", cmd.pinger_hz):
            self.publish(self.pub[C.PINGER_FREQUENCY.name], frequency_msg(cmd.pinger_hz))
        if cmd.speed > 0.0 and self._changed("speed", cmd.speed):
            self.publish(self.pub[C.SPEED.name], speed_msg(cmd.speed))
        if cmd.setpoint is not None and self._changed("setpoint", cmd.setpoint):
            x, y, psi, z = cmd.setpoint
            self.publish(self.pub[C.DP_SETPOINT.name],
                         setpoint_msg(t, x, y, psi, z, frames=self.frame_ids))
        if cmd.waypoints is not None and self._changed(
                "waypoints", (cmd.generation, len(cmd.waypoints))):
            self.publish(self.pub[C.WAYPOINTS.name],
                         path_msg(t, cmd.waypoints, cmd.depth, frames=self.frame_ids))
        if self._changed("mode", cmd.mode):
            self.publish(self.pub[C.MODE_REQUEST.name], mode_request_msg(cmd.mode))
        if self._changed("segments", len(cmd.segments)) or self._changed(
                "reached", sum(1 for r in cmd.segments if not math.isnan(r[7]))):
            self.publish(self.pub[C.SEGMENT_TABLE.name], table_msg(cmd.segments, SEGMENT_COLUMNS))
        if self._changed("state", (cmd.state, cmd.hold, cmd.aborting)):
            self.publish(self.pub[C.MISSION_STATE.name],
                         mission_state_msg(cmd.state, cmd.hold, cmd.aborting))

    def stats(self) -> dict:
        out = super().stats()
        out["mission_history"] = list(self.core.o.history)
        out["mission_state"] = self.core.state_text()
        out["resumed"] = self.core.resumed
        out["health_conditions"] = dict(self.core.conditions)
        return out


def main(args=None) -> int:
    """Console script ``vortex-mission-manager``."""
    return run_node(MissionManagerNode, "vortex-mission-manager", args)
