"""Lockstep rounds of a mission SIL run: the supervisor and the perception emulator in step with
the simulator, so that a run repeats bit for bit whatever the machine's load.

SIL only: vortex-sil attaches this to the nodes from outside (:func:`member_class`, through
vortex_sim.attach: ``python -m vortex_sim.attach <executable> <round_ns>`` for a node's
process), in lockstep mode only; the nodes' own files know nothing of it, and the robot's
graph never has it.

A round is held at each odometry whose stamp t is a multiple of the round period (the camera
period and the mission manager's tick, on the step grid). Before the chain may answer that
odometry, the simulator (:class:`Rounds`) runs the round in phases, each one ending only when
the graph is quiet (below):

0. every participant that reads odometry has it up to t;
1. ``tick t 1``: the perception emulator takes the odometry it was held (a camera frame at t);
   the risk manager, the control-mode manager and the mission manager's inbox react;
2. ``tick t 2``: the sim-time timers (the mission manager's tick) due at t run, with the
   node's clock at t; the path generator and the control-mode manager react;
3. ``tick t 3``: the guidance takes what it was held (speed, setpoint, path, control mode, in
   the order the in-process mission loop applies them), then the odometry t, and answers it.

Quiet: every participant has reported (on its own latched topic) after its inputs of the
counted topics (what the supervisor, the path generator and the perception emulator publish;
one report for the inputs that were waiting at once), and for each counted topic every reader's
received count equals the sum of what the writers report having published. A report is sent
after the callback that received or published, so a message still in flight always shows as a
count that does not match. A participant seen restarted (a respawned mission manager) makes the
counts meaningless: the rest of the run waits for the phases only (and says so: that run does
not repeat anyway).

A restarted participant rejoins the rounds (:class:`Rounds`): while its process is gone the
rounds wait for the new one without counting it as a stall (vortex-sil starts it again, or
ends the run); the new one is waited for in phase 0 only once its readers and writers have
matched again (its report says how many writers each of its readers has matched), from the
round after; its phases (latched ticks) from the first one it gets, its sim-time timers from
the first multiple of their period at or after that round.
"""
from __future__ import annotations

import json
import math
import os
import struct
import time
import uuid
from collections import Counter
from typing import Any, Callable, Sequence

from vortex_msgs_py import contract as C

NS = 1_000_000_000
#: Phases of a round (see the module docstring).
PHASE_SYNC, PHASE_CAMERA, PHASE_TIMERS, PHASE_RELEASE = 0, 1, 2, 3
#: The nodes whose outputs are counted: what they publish to each other and to the guidance
#: (and the simulator: the mission state) is the supervisor's side of the graph.
COUNTED_PUBLISHERS = frozenset({"perception", "risk_manager", "mission_manager",
                                "control_mode_manager", "path_generator"})
#: Topics counted in a round.
COUNTED = frozenset(t.name for t in C.TOPICS if set(t.publishers) <= COUNTED_PUBLISHERS)
#: The perception emulator's odometry is held until phase 1 (its camera frames come then).
HOLDS_ODOMETRY = frozenset({"perception"})
#: The guidance holds its counted inputs, and the odometry of a round, until phase 3.
RELEASES = frozenset({"guidance"})
#: The order in which the guidance takes its held inputs: that of the in-process mission loop
#: (speed, setpoint, path, mode); FIFO within a topic.
RELEASE_ORDER = (C.SPEED.name, C.DP_SETPOINT.name, C.SEGMENTS.name, C.CONTROL_MODE.name)
_STAMP = struct.Struct("<iI")
#: How often a participant looks whether its readers and writers matched a peer [s wall].
LINK_POLL_S = 0.05
#: How often the rounds ask the graph for writers outside them on a topic [s wall].
OUTSIDE_POLL_S = 0.5


def odometry_stamp_ns(msg: Any) -> int:
    """The header stamp [ns] of a nav_msgs/Odometry, raw (little-endian CDR) or a message."""
    if isinstance(msg, (bytes, bytearray, memoryview)):
        sec, nsec = _STAMP.unpack_from(msg, 4)
    else:
        sec, nsec = msg.header.stamp.sec, msg.header.stamp.nanosec
    return sec * NS + nsec


def tick_text(t_ns: int, phase: int) -> str:
    return f"{t_ns} {phase}"


def parse_tick(text: str) -> tuple[int, int]:
    t, phase = text.split()
    return int(t), int(phase)


class _CapturedTimer:
    """Stands in for a sim-time timer the rounds drive (what a node may call on its timer)."""

    def cancel(self) -> None:
        pass

    def reset(self) -> None:
        pass

    def destroy(self) -> None:
        pass


class LockstepMember:
    """Mixin of a participant's node class (made by :func:`member_class`): counts, holds and
    reports its inputs, drives its sim-time timers from the round ticks."""

    #: set by member_class
    LOCKSTEP_NAME = ""
    LOCKSTEP_ROUND_NS = 0

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        name = self.LOCKSTEP_NAME
        self._ls_inc = f"{os.getpid()}-{uuid.uuid4().hex[:8]}"
        self._ls_timers: list[list] = []        # [period_ns, next_ns or None, callback]
        self._ls_subscribed: set[str] = set()
        self._ls_hold_odometry = name in HOLDS_ODOMETRY
        self._ls_releases = name in RELEASES
        self._ls_held_odometry: list[tuple[Callable, Any, int]] = []
        self._ls_held: list[tuple[int, int, Callable, Any]] = []
        self._ls_seq = 0
        self._ls_released_ns = -1
        self._ls_odometry_ns = -1
        self._ls_reads_odometry = False
        self._ls_done: tuple[int, int] | None = None
        self._ls_pub = None
        self._ls_reports = 0
        self._ls_readers: dict[str, Any] = {}   # odometry and counted stream -> subscription
        self._ls_links: tuple[dict, dict] = ({}, {})
        self._ls_pending = False                # a report is due (:meth:`_ls_report`)
        self._ls_wake: Callable[[], None] | None = None
        self._ls_flush = None                   # (processes) the timer that sends it
        super().__init__(*args, **kwargs)
        # (composed: the rounds and every participant share the process, and the recorder does
        # not record the lockstep topics: a report goes out over DDS only to a reader elsewhere)
        self._ls_pub = self.publisher(C.LOCKSTEP_REPORTS[name], matched_only=True)
        if self.bus is not None and self.bus.serves(C.LOCKSTEP_REPORTS[name]):
            # composed: the report comes after what the process's bus has queued so far
            bus = self.bus
            self._ls_wake = lambda: bus.queue.append((self._ls_send_report, None))
        else:
            # processes: after the events the executor has ready (an expired timer's event is
            # queued behind them; rclpy's EventsExecutor takes no guard conditions)
            from rclpy.clock import Clock, ClockType
            flush = self.create_timer(0.0, self._ls_send_report, autostart=False,
                                      clock=Clock(clock_type=ClockType.STEADY_TIME))
            self._ls_flush = flush
            self._ls_wake = flush.reset
        if self._ls_phases():
            tick = self.subscribe(C.LOCKSTEP_TICK, self._ls_on_tick)
            if tick is not None:
                self._ls_readers[C.LOCKSTEP_TICK.name] = tick
        # what its readers and writers have matched, as of the last poll (a node that starts
        # in a running graph, a respawned one, matches over a second or two: reported when it
        # changes, so that the rounds can wait for it; every report carries the last poll's,
        # not a fresh DDS query per report)
        self._ls_links = (self._ls_matched(), self._ls_sources())
        from rclpy.clock import Clock, ClockType
        self.create_timer(LINK_POLL_S, self._ls_poll_links,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._ls_report()

    # ----------------------------------------------------------------- interception
    def create_timer(self, timer_period_sec, callback, callback_group=None, clock=None,
                     autostart=True):
        """A timer on the node's clock (sim time) runs in phase 2 of the rounds instead, at
        each multiple of its period (wall-clock timers, such as /diagnostics, stay)."""
        if clock is not None:
            return super().create_timer(timer_period_sec, callback, callback_group, clock,
                                        autostart)
        self._ls_timers.append([int(round(timer_period_sec * NS)), None, callback])
        return _CapturedTimer()

    def subscribe(self, t, callback, **kwargs):
        if t is C.ODOMETRY:
            self._ls_reads_odometry = True
            callback = self._ls_wrap_odometry(callback)
        elif t.name in COUNTED:
            self._ls_subscribed.add(t.name)
            callback = self._ls_wrap_counted(t.name, callback)
        sub = super().subscribe(t, callback, **kwargs)
        if sub is not None and (t is C.ODOMETRY or (t.name in COUNTED and not t.is_state)):
            self._ls_readers.setdefault(t.name, sub)   # (None: the process's bus delivers it)
        return sub

    def _ls_wrap_odometry(self, callback: Callable) -> Callable:
        round_ns = self.LOCKSTEP_ROUND_NS

        def on_odometry(msg: Any) -> None:
            try:
                t = odometry_stamp_ns(msg)
            except (struct.error, AttributeError):
                callback(msg)                  # the node rejects it as it would
                return
            if self._ls_hold_odometry or (self._ls_releases and t % round_ns == 0
                                          and t > self._ls_released_ns):
                self._ls_held_odometry.append((callback, msg, t))
            else:
                callback(msg)
            if t >= self._ls_odometry_ns:
                self._ls_odometry_ns = t
                if t % round_ns == 0:
                    # phase 0: this node has the round's odometry (again for each resent first
                    # step: its matched readers may have grown since)
                    self._ls_report()
        return on_odometry

    def _ls_wrap_counted(self, name: str, callback: Callable) -> Callable:
        order = RELEASE_ORDER.index(name) if name in RELEASE_ORDER else len(RELEASE_ORDER)

        def on_counted(msg: Any) -> None:
            if self._ls_releases:
                self._ls_seq += 1
                self._ls_held.append((order, self._ls_seq, callback, msg))
            else:
                callback(msg)
            self._ls_report()
        return on_counted

    # ----------------------------------------------------------------- rounds
    def _ls_phases(self) -> list[int]:
        out = []
        if self._ls_hold_odometry:
            out.append(PHASE_CAMERA)
        if self._ls_timers:
            out.append(PHASE_TIMERS)
        if self._ls_releases:
            out.append(PHASE_RELEASE)
        return out

    def _ls_on_tick(self, msg) -> None:
        t, phase = parse_tick(msg.data)
        if phase == PHASE_CAMERA and self._ls_hold_odometry:
            held, self._ls_held_odometry = self._ls_held_odometry, []
            for callback, m, _ in held:
                callback(m)
        elif phase == PHASE_TIMERS and self._ls_timers:
            from rclpy.time import Time
            for timer in self._ls_timers:
                period, due, callback = timer
                if due is None:                 # the first tick: from the next multiple on
                    due = -(-t // period) * period
                while due <= t:
                    self.get_clock().set_ros_time_override(Time(nanoseconds=t))
                    callback()
                    due += period
                timer[1] = due
        elif phase == PHASE_RELEASE and self._ls_releases:
            held, self._ls_held = sorted(self._ls_held, key=lambda h: h[:2]), []
            for _, _, callback, m in held:
                callback(m)
            odometry = [h for h in self._ls_held_odometry if h[2] <= t]
            self._ls_held_odometry = [h for h in self._ls_held_odometry if h[2] > t]
            self._ls_released_ns = max(self._ls_released_ns, t)
            for callback, m, _ in odometry:
                callback(m)
            return                              # the simulator waits for its forces instead
        else:
            return
        self._ls_done = (t, phase)
        self._ls_report()

    def _ls_report(self) -> None:
        """A report is due: sent once the inputs already waiting have been taken (one report
        for a camera frame's detections, not one per class), still after the callback that
        made it due (the counts it carries cannot be older)."""
        if self._ls_pub is None:                # (still in the node's constructor)
            return
        if not self._ls_pending:
            self._ls_pending = True
            self._ls_wake()

    def _ls_send_report(self, _msg: Any = None) -> None:
        if self._ls_flush is not None:
            self._ls_flush.cancel()
        if not self._ls_pending:
            return
        self._ls_pending = False
        from std_msgs.msg import String
        report = {"inc": self._ls_inc, "pid": os.getpid(), "phases": self._ls_phases(),
                  "odometry": self._ls_odometry_ns if self._ls_reads_odometry else None,
                  "done": self._ls_done,
                  "pub": {k: v for k, v in self.published.items() if k in COUNTED},
                  "matched": self._ls_links[0], "sources": self._ls_links[1],
                  "recv": {k: self.received.get(k, 0) for k in sorted(self._ls_subscribed)}}
        self._ls_reports += 1
        self.publish(self._ls_pub, String(data=json.dumps(report, separators=(",", ":"))))

    def _ls_matched(self) -> dict[str, int]:
        """Readers matched by each writer of a counted stream topic that goes over DDS: a
        stream is volatile, so what is sent before a reader matched never reaches it (the
        first round waits until every reader has matched)."""
        out = {}
        for pub, name in self._pub_names.items():
            if name not in COUNTED or C.topic(name).is_state:
                continue
            if self.bus is not None and self.bus.serves(C.topic(name)):
                continue                       # composed: the process's bus delivers it
            out[name] = pub.get_subscription_count()
        return out

    def _ls_sources(self) -> dict[str, int]:
        """Writers matched by each of its readers of odometry, the ticks and a counted stream
        over DDS (a volatile stream is lost to a reader that has not matched its writer yet)."""
        return {name: sub.get_publisher_count() for name, sub in self._ls_readers.items()}

    def _ls_poll_links(self) -> None:
        """(Wall clock.) Report when a reader or writer matched or lost a peer."""
        links = (self._ls_matched(), self._ls_sources())
        if links != self._ls_links:
            self._ls_links = links
            self._ls_report()

    def stats(self) -> dict:
        out = super().stats()
        out["lockstep_reports"] = self._ls_reports
        return out


def member_class(cls: type, name: str, round_ns: int) -> type:
    """``cls`` (a node class) taking part in the rounds as participant ``name``."""
    if name not in C.LOCKSTEP_PARTICIPANTS:
        raise ValueError(f"'{name}' is not a lockstep participant "
                         f"({', '.join(C.LOCKSTEP_PARTICIPANTS)})")
    if round_ns <= 0:
        raise ValueError(f"round period must be > 0 ns, got {round_ns}")
    return type(f"Lockstep{cls.__name__}", (LockstepMember, cls),
                {"LOCKSTEP_NAME": name, "LOCKSTEP_ROUND_NS": int(round_ns)})


def round_period_ns(step_ns: int, periods_s: Sequence[float]) -> int:
    """The round period: the greatest common divisor of the participants' periods (camera,
    timers), each rounded to whole steps [ns]."""
    import math
    steps = 0
    for p in periods_s:
        steps = math.gcd(steps, max(1, int(round(p * NS / step_ns))))
    return max(1, steps) * step_ns


# --------------------------------------------------------------------------------- simulator
class Rounds:
    """The simulator's side: runs the round of each round step (:meth:`begin`), moving to the
    next phase when the graph is quiet (:meth:`check`, called on every report and on the
    simulator's own counted input)."""

    def __init__(self, node, round_ns: int, participants: Sequence[str]) -> None:
        self.node = node
        self.round_ns = int(round_ns)
        self.participants = tuple(participants)
        unknown = [p for p in self.participants if p not in C.LOCKSTEP_REPORTS]
        if unknown:
            raise ValueError(f"lockstep_participants: not participants: {', '.join(unknown)}")
        self.reports: dict[str, dict] = {}
        self.active: list[int] | None = None        # [t_ns, phase] of the round under way
        self.last_begun = -1
        self.rounds = 0
        self.degraded: str | None = None
        #: restarted participants that have not rejoined: name -> the round it restarted in
        self.joining: dict[str, int] = {}
        #: restarted participants that have: name -> the round they rejoined in
        self.joined: dict[str, int] = {}
        #: participants whose process is gone: name -> when that was first seen [s monotonic]
        self.gone_since: dict[str, float] = {}
        #: when the last restarted participant reported first [s monotonic]
        self.restart_wall = -math.inf
        self.wait_s = 0.0
        self._t0 = 0.0
        self._counted_topics: dict[str, bool] = {}
        self._asked: dict[str, float] = {}      # topic -> when the graph was asked [s monotonic]
        self.pub = node.publisher(C.LOCKSTEP_TICK, matched_only=True)   # (as the reports)
        for p in self.participants:
            node.subscribe(C.LOCKSTEP_REPORTS[p], lambda m, p=p: self.on_report(p, m))

    def due(self, t_ns: int) -> bool:
        return t_ns % self.round_ns == 0

    def begin(self, t_ns: int) -> None:
        """The odometry ``t_ns`` is out: its round, if it is a round step (once per stamp)."""
        if not self.due(t_ns) or t_ns <= self.last_begun:
            return
        self.last_begun = t_ns
        self.active = [t_ns, PHASE_SYNC]
        self._t0 = time.monotonic()
        self.check()

    def on_report(self, name: str, msg) -> None:
        try:
            report = json.loads(msg.data)
        except ValueError:
            self.node.reject(f"lockstep report of {name}", "not JSON")
            return
        old = self.reports.get(name)
        self.reports[name] = report
        if old is not None and old["inc"] != report["inc"]:
            if self.degraded is None:
                self.degraded = f"{name} restarted at t = {self.node.t_ns / NS:.2f} s"
                self.node.get_logger().warning(
                    f"lockstep rounds: {self.degraded}; from here on the rounds wait for the "
                    "phases only, not for the counts (this run does not repeat)")
            # it cannot have the odometry of the round under way (sent before it was there), nor
            # what was sent to it before its readers matched: it acts in no phase until it
            # rejoins, in phase 0 of a round once they have (_rejoin); the stall clock starts
            # again for its discovery
            self.joining[name] = self.active[0] if self.active is not None else self.last_begun
            self.joined.pop(name, None)
            self.gone_since.pop(name, None)
            self.restart_wall = time.monotonic()
        self.check()

    def _outside_writers(self, topic: str) -> list[str]:
        """The nodes outside the rounds that write ``topic`` (a test injecting perception, an
        operator's tool), from the graph, asked at most every OUTSIDE_POLL_S per topic (a
        reader's count is ahead of its writer's report for a moment in every round)."""
        info = getattr(self.node, "get_publishers_info_by_topic", None)
        now = time.monotonic()
        if info is None or now - self._asked.get(topic, -math.inf) < OUTSIDE_POLL_S:
            return []
        self._asked[topic] = now
        ours = set(self.participants) | {self.node.get_name()}
        return sorted({w.node_name for w in info(topic)} - ours)

    def gone(self, now: float) -> dict[str, float]:
        """The participants whose process has ended (vortex-sil starts a supervisor node again
        when it dies): name -> since when [s monotonic]. A round waiting for one waits for the
        new process, not for a stall."""
        own = os.getpid()
        for p, r in self.reports.items():
            pid = r.get("pid")
            if pid is None or pid == own or _alive(int(pid)):
                self.gone_since.pop(p, None)
            else:
                self.gone_since.setdefault(p, now)
        return dict(self.gone_since)

    def _rejoin(self, t: int) -> None:
        """Phase 0 of the round at ``t``: each restarted participant whose readers and writers
        have matched again rejoins (its odometry is waited for from the next round on)."""
        for p in [p for p in self.joining if self._unlinked(p) is None]:
            del self.joining[p]
            self.joined[p] = t
            self.node.get_logger().info(f"lockstep rounds: {p} rejoined at t = {t / NS:.2f} s")

    def _unlinked(self, p: str) -> str | None:
        """What participant ``p`` has not matched yet (None: everything): a reader of a stream
        with fewer writers than the rounds have, or a writer with fewer readers than the
        graph has."""
        r = self.reports[p]
        for topic, n in r.get("sources", {}).items():
            want = self._writers(topic)
            if n < want:
                return f"its {topic} reader to match its writers ({n} of {want})"
        wanted = getattr(self.node, "wanted", {})
        for topic, n in r.get("matched", {}).items():
            if n < wanted.get(topic, 0):
                return f"its {topic} writer to match its readers ({n} of {wanted[topic]})"
        return None

    def _synced(self, p: str, t: int) -> bool:
        """Whether the round at ``t`` waits for participant ``p``'s odometry. A restarted one: from
        the round after it rejoined, once it has had an odometry at all (a reader that has
        matched its writer may still miss what the writer sends before it matched the reader;
        after the first delivery none is missed)."""
        if p in self.joining:
            return False
        if p not in self.joined:
            return True
        return self.joined[p] < t and self.reports[p]["odometry"] >= 0

    def _writers(self, topic: str) -> int:
        """Writers of ``topic`` a reader must have matched: the simulator for the odometry and
        the ticks, else the participants among the topic's publishers (a writer outside the rounds is not
        waited for)."""
        if topic in (C.ODOMETRY.name, C.LOCKSTEP_TICK.name):
            return 1
        spec = C.TOPICS_BY_NAME.get(topic)
        return 0 if spec is None else sum(1 for w in spec.publishers if w in self.participants)

    def _tick(self, t_ns: int, phase: int) -> None:
        from std_msgs.msg import String
        self.node.publish(self.pub, String(data=tick_text(t_ns, phase)))

    def _acting(self, phase: int) -> list[str]:
        return [p for p, r in self.reports.items()
                if phase in r["phases"] and p not in self.joining]

    def check(self) -> None:
        """Go on through the phases of the active round as far as the graph is quiet."""
        while self.active is not None:
            t, phase = self.active
            if phase == PHASE_SYNC and self.joining:
                self._rejoin(t)
            if self.waiting_for(t, phase) is not None:
                return
            nxt = phase + 1
            while nxt < PHASE_RELEASE and not self._acting(nxt):
                nxt += 1                        # no one acts in that phase
            self.active[1] = nxt
            self._tick(t, nxt)
            if nxt == PHASE_RELEASE:
                self.active = None
                self.rounds += 1
                self.wait_s += time.monotonic() - self._t0

    def waiting_for(self, t: int, phase: int) -> str | None:
        """What phase ``phase`` of the round at ``t`` still waits for (None: nothing)."""
        missing = [p for p in self.participants if p not in self.reports]
        if missing:
            return f"the first report of {', '.join(missing)}"
        if phase == PHASE_SYNC:
            # (the first round only: later a reader may come and go, a respawned one, and a
            # writer counts a reader whose process died until its lease runs out; a restarted
            # participant's own readers and writers are waited for below)
            wanted = getattr(self.node, "wanted", {}) if self.rounds == 0 else {}
            for p, r in self.reports.items():
                for topic, n in r.get("matched", {}).items():
                    if n < wanted.get(topic, 0):
                        return (f"{p}'s {topic} to match its readers ({n} of "
                                f"{wanted[topic]})")
            for p in self.joining:
                why = self._unlinked(p)
                if why is not None:
                    return f"{p} (started again): {why}"
            behind = [p for p, r in self.reports.items()
                      if r["odometry"] is not None and r["odometry"] < t and self._synced(p, t)]
            if behind:
                return f"the odometry at t = {t / NS:.2f} s in {', '.join(behind)}"
        else:
            behind = [p for p in self._acting(phase) if self.reports[p]["done"] != [t, phase]]
            if behind:
                return f"phase {phase} of {', '.join(behind)}"
        if self.degraded is None:
            return self.unmatched()
        return None

    def unmatched(self) -> str | None:
        """A counted topic whose reader has not received what its writers published (the first
        one), None when every count matches."""
        published: Counter[str] = Counter()
        for r in self.reports.values():
            published.update(r["pub"])
        readers = [(p, r["recv"]) for p, r in self.reports.items()]
        readers.append((self.node.get_name(),
                        {k: self.node.received.get(k, 0) for k in self.own_counted}))
        for p, recv in readers:
            for topic, n in recv.items():
                if not self._counted(topic):
                    continue            # a writer outside the rounds (vortex-sil --outside-rounds)
                if n > published[topic] and self.degraded is None:
                    # more than the participants published: heard from a writer outside the
                    # rounds, whose messages the counts never account for
                    outside = self._outside_writers(topic)
                    if outside:
                        self.degraded = (f"{', '.join(outside)} (outside the rounds) published "
                                         f"on {topic}, which {p} reads")
                        self.node.get_logger().warning(
                            f"lockstep rounds: {self.degraded}; from here on the rounds wait for "
                            "the phases only, not for the counts (this run does not repeat)")
                        return None
                if n != published[topic]:
                    return f"{p} has {n} of the {published[topic]} messages on {topic}"
        return None

    def _counted(self, topic: str) -> bool:
        """Whether every writer of ``topic`` takes part in the rounds (else its count is not
        reported, and the topic is not waited for)."""
        counted = self._counted_topics.get(topic)
        if counted is None:
            spec = C.TOPICS_BY_NAME.get(topic)
            counted = self._counted_topics[topic] = spec is None or all(
                w in self.participants for w in spec.publishers)
        return counted

    #: counted topics the simulator itself reads (its count is 0 until the first message)
    own_counted = frozenset({C.MISSION_STATE.name})

    def stats(self) -> dict:
        return {"lockstep_rounds": self.rounds, "lockstep_round_wait_s": round(self.wait_s, 3),
                "lockstep_degraded": self.degraded,
                "lockstep_rejoined": {p: t / NS for p, t in self.joined.items()}}


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie, dead and not yet reaped, does not)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False
    except (OSError, IndexError):
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            pass
        return True
