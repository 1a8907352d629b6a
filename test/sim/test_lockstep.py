"""The lockstep rounds (vortex_sim/lockstep.py) on a transport of the test's own (no DDS): the
phases of a round in order, and a participant that dies and is started again. The transport
does what DDS does to a process that starts in a running graph: its readers get nothing sent
before they matched (a latched topic's newest message once they do), and a writer counts a
dead process's reader until its lease runs out."""
from __future__ import annotations

import subprocess
from collections import Counter
from types import SimpleNamespace

import pytest

from vortex_msgs_py import contract as C
from vortex_sim import lockstep as L

NS = 1_000_000_000
STEP_NS = 10_000_000                     # 0.01 s
ROUND_NS = 100_000_000                   # 0.1 s: the camera period and the tick
GATE = C.PERCEPTION_CLASSES["gate"]


class Graph:
    """Topics between fake nodes. A reader made after start-up is unmatched until
    :meth:`match`; delivery is FIFO, run by :meth:`run`."""

    def __init__(self) -> None:
        self.pubs: list[Pub] = []
        self.subs: list[Sub] = []
        self.queue: list[tuple[Sub, object]] = []
        self.matching = True             # readers made now match at once (start-up)

    def match(self, node: "FakeNode") -> None:
        for s in self.subs:
            if s.node is node and not s.matched:
                s.matched = True
                if s.topic.is_state:     # latched: the newest message of each writer
                    for p in self.pubs:
                        if p.topic is s.topic and p.node.alive and p.latest is not None:
                            self.queue.append((s, p.latest))

    def run(self, limit: int = 100_000) -> None:
        n = 0
        while self.queue:
            sub, msg = self.queue.pop(0)
            if sub.node.alive:
                sub.deliver(msg)
            n += 1
            assert n < limit, "the fake graph does not come to rest"

    def poll(self) -> None:
        """Every wall-clock timer once (the participants' matching poll)."""
        for node in {p.node for p in self.pubs}:
            if node.alive:
                for cb in node.wall_timers:
                    cb()
        self.run()


class Pub:
    def __init__(self, graph: Graph, topic, node) -> None:
        self.graph, self.topic, self.node, self.latest = graph, topic, node, None
        graph.pubs.append(self)

    def publish(self, msg) -> None:
        if not self.node.alive:
            return
        if self.topic.is_state:
            self.latest = msg
        for s in self.graph.subs:
            if s.topic is self.topic and s.matched:
                self.graph.queue.append((s, msg))

    def get_subscription_count(self) -> int:
        # a dead process's reader is counted until its lease runs out (never, here)
        return sum(1 for s in self.graph.subs if s.topic is self.topic and s.matched)


class Sub:
    def __init__(self, graph: Graph, topic, node, callback) -> None:
        self.graph, self.topic, self.node, self.callback = graph, topic, node, callback
        self.matched = graph.matching
        graph.subs.append(self)

    def deliver(self, msg) -> None:
        self.node.received[self.topic.name] += 1
        self.callback(msg)

    def get_publisher_count(self) -> int:
        if not self.matched:
            return 0
        return sum(1 for p in self.graph.pubs if p.topic is self.topic and p.node.alive)


class Soon:
    """A stopped timer of period 0 (the participants' report): once reset, it runs after what
    the graph has queued, as an expired timer's event waits behind the ready ones in rclpy's
    EventsExecutor; cancelled, it waits for the next reset."""

    def __init__(self, node: "FakeNode", callback) -> None:
        self.node, self.callback, self.armed = node, callback, False

    def reset(self) -> None:
        if not self.armed:
            self.armed = True
            self.node.graph.queue.append((self, None))

    def cancel(self) -> None:
        self.armed = False

    def deliver(self, _msg) -> None:
        if self.armed:
            self.callback()


class FakeClock:
    def __init__(self) -> None:
        self.t_ns = 0

    def set_ros_time_override(self, t) -> None:
        self.t_ns = t.nanoseconds


class FakeNode:
    """What the rounds use of a VortexNode."""

    def __init__(self, graph: Graph, name: str) -> None:
        self.graph, self.name, self.alive = graph, name, True
        self.published: Counter[str] = Counter()
        self.received: Counter[str] = Counter()
        self._pub_names: dict = {}
        self.bus = None
        self.wall_timers: list = []
        self.clock = FakeClock()
        self.log: list[str] = []
        self.wanted: dict[str, int] = {}

    def publisher(self, t, matched_only=None):
        pub = Pub(self.graph, t, self)
        self._pub_names[pub] = t.name
        return pub

    def subscribe(self, t, callback, **_kwargs):
        return Sub(self.graph, t, self, callback)

    def publish(self, pub, msg) -> None:
        pub.publish(msg)
        self.published[self._pub_names[pub]] += 1

    def create_timer(self, period, callback, callback_group=None, clock=None, autostart=True):
        assert clock is not None, "a sim-time timer reached the node: the rounds drive those"
        if period == 0.0 and not autostart:
            return Soon(self, callback)
        self.wall_timers.append(callback)

    def get_clock(self) -> FakeClock:
        return self.clock

    def get_name(self) -> str:
        return self.name

    def get_logger(self):
        return SimpleNamespace(info=self.log.append, warning=self.log.append,
                               error=self.log.append)

    def reject(self, kind, message) -> None:
        raise AssertionError(f"rejected {kind}: {message}")

    def stats(self) -> dict:
        return {}


class MissionManager(FakeNode):
    """Reads odometry and the gate camera, ticks on a sim-time timer (0.1 s), says each tick's
    time on the mission state (latched, read by the simulator)."""

    def __init__(self, graph: Graph) -> None:
        super().__init__(graph, "mission_manager")
        self.frames: list[int] = []
        self.ticks: list[int] = []
        self.subscribe(C.ODOMETRY, lambda m: None)
        self.subscribe(GATE, lambda m: self.frames.append(m))
        self.pub = self.publisher(C.MISSION_STATE)
        self.create_timer(0.1, self.tick)          # sim time: captured by the rounds

    def tick(self) -> None:
        from std_msgs.msg import String
        self.ticks.append(self.clock.t_ns)
        self.publish(self.pub, String(data=f"tick {self.clock.t_ns}"))


class Perception(FakeNode):
    """Takes its odometry in phase 1 and sends a gate frame of its stamp."""

    def __init__(self, graph: Graph) -> None:
        super().__init__(graph, "perception")
        self.pub = self.publisher(GATE)
        self.subscribe(C.ODOMETRY, self.on_odometry)

    def on_odometry(self, msg) -> None:
        t = L.odometry_stamp_ns(msg)
        if t % ROUND_NS == 0:
            self.publish(self.pub, t)


def odometry(t_ns: int):
    return SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(
        sec=t_ns // NS, nanosec=t_ns % NS)))


class Sim(FakeNode):
    """The simulator's side: odometry each step, a round at each round step."""

    def __init__(self, graph: Graph, participants) -> None:
        super().__init__(graph, "simulator")
        self.t_ns = 0
        self.sent_ns = -1
        self.odom = self.publisher(C.ODOMETRY)
        self.subscribe(C.MISSION_STATE, lambda m: self.rounds.check())
        self.rounds = L.Rounds(self, ROUND_NS, participants)

    def step(self) -> None:
        """Publish the odometry of this step, run its round until the graph is quiet; the next
        step only once the round is over (the chain answers after it)."""
        if self.sent_ns != self.t_ns:
            self.sent_ns = self.t_ns
            self.publish(self.odom, odometry(self.t_ns))
            self.rounds.begin(self.t_ns)
        self.graph.run()
        if self.rounds.active is None:
            self.t_ns += STEP_NS

    def run_until(self, t_ns: int) -> None:
        while self.t_ns < t_ns:
            before = self.t_ns
            self.step()
            assert self.t_ns > before, self.rounds.waiting_for(*self.rounds.active)


def graph_of_three():
    g = Graph()
    mm = L.member_class(MissionManager, "mission_manager", ROUND_NS)(g)
    per = L.member_class(Perception, "perception", ROUND_NS)(g)
    sim = Sim(g, ["mission_manager", "perception"])
    sim.wanted = {GATE.name: 1}
    g.run()
    return g, sim, mm, per


def test_each_round_has_the_camera_frame_then_the_tick_at_its_time():
    g, sim, mm, _per = graph_of_three()
    sim.run_until(1 * NS)
    rounds = list(range(0, 1 * NS, ROUND_NS))
    assert mm.ticks == rounds
    assert mm.frames == rounds                       # each frame before the tick of its round
    assert sim.rounds.rounds == len(rounds) and sim.rounds.degraded is None


def respawn(g: Graph, sim: Sim, old):
    """``old`` dies in phase 0 of the round under way; a new one starts whose readers match
    only later (discovery); returns it."""
    old.alive = False
    g.matching = False
    new = L.member_class(MissionManager, "mission_manager", ROUND_NS)(g)
    g.matching = True
    g.run()
    return new


def test_a_respawned_participant_rejoins_the_rounds():
    g, sim, mm, _per = graph_of_three()
    sim.run_until(1 * NS)
    # the mission manager dies as the round at 1.0 s begins: the round waits for it
    mm.alive = False
    sim.step()
    assert sim.rounds.active == [1 * NS, L.PHASE_SYNC]
    assert "odometry at t = 1.00 s in mission_manager" in sim.rounds.waiting_for(1 * NS, 0)
    new = respawn(g, sim, mm)
    assert "mission_manager restarted" in sim.rounds.degraded
    # its readers have not matched yet: the round waits for that, not for an odometry that
    # was sent before it was there (and would never come)
    why = sim.rounds.waiting_for(*sim.rounds.active)
    assert why.startswith("mission_manager (started again): its /odometry reader"), why
    assert new.ticks == []
    # matched: its poll reports it, it rejoins in this round and the rounds go on
    g.match(new)
    g.poll()
    sim.run_until(2 * NS)
    assert sim.rounds.joined == {"mission_manager": 1 * NS}
    assert sim.rounds.joining == {}
    # its timer from the round it was ticked first, at every round since, at the round's time
    assert new.ticks == list(range(1 * NS, 2 * NS, ROUND_NS)), new.ticks
    # from the round after it rejoined each round waited for its odometry and its tick: both
    # were there when its round ended, as for the participant before it
    assert new._ls_odometry_ns == 2 * NS - STEP_NS
    assert new.frames[-1] == 2 * NS - ROUND_NS


def test_a_respawned_participant_that_matched_late_misses_no_round_after_it_rejoined():
    g, sim, mm, _per = graph_of_three()
    sim.run_until(5 * ROUND_NS)
    new = respawn(g, sim, mm)
    sim.step()                                        # phase 0 of 0.5 s: waits for the match
    assert sim.rounds.active == [5 * ROUND_NS, L.PHASE_SYNC]
    g.match(new)
    g.poll()
    g.run()
    assert sim.rounds.active is None                  # rejoined in 0.5 s: that round is over
    sim.run_until(10 * ROUND_NS)
    assert new.ticks == list(range(5 * ROUND_NS, 10 * ROUND_NS, ROUND_NS))
    assert new.frames == list(range(5 * ROUND_NS, 10 * ROUND_NS, ROUND_NS))


def test_the_process_of_a_participant_that_died_is_seen_gone():
    g, sim, mm, _per = graph_of_three()
    sim.run_until(2 * ROUND_NS)
    assert sim.rounds.gone(0.0) == {}                # (this process: alive)
    dead = subprocess.Popen(["true"])
    dead.wait()
    sim.rounds.reports["mission_manager"]["pid"] = dead.pid
    assert sim.rounds.gone(1.0) == {"mission_manager": 1.0}
    assert sim.rounds.gone(2.0) == {"mission_manager": 1.0}     # since when first seen


@pytest.mark.parametrize("restart_ago, gone_for, waits", [
    (1.0, None, True),            # a new one reported 1 s ago: its discovery is its round's
    (20.0, None, False),          # long ago, nothing gone: a stall
    (20.0, 5.0, True),            # a participant's process gone for 5 s: being started again
    (20.0, 40.0, False)])         # gone longer than the start-up timeout: a stall
def test_a_round_waiting_for_a_respawn_is_no_stall(restart_ago, gone_for, waits):
    from vortex_sim.simulator_node import SimulatorNode
    now = 1000.0
    rounds = SimpleNamespace(active=[0, 0], restart_wall=now - restart_ago,
                             gone=lambda _now: {} if gone_for is None
                             else {"mission_manager": now - gone_for})
    log: list[str] = []
    node = SimpleNamespace(rounds=rounds, p={"stall_timeout_s": 10.0, "startup_timeout_s": 30.0},
                           get_logger=lambda: SimpleNamespace(error=log.append))
    assert SimulatorNode.waiting_for_respawn(node, now) is waits
    assert bool(log) == (gone_for is not None and not waits)
