"""Intra-process delivery between the nodes of one process (composed runs): what rclcpp's
intra-process manager does and rclpy lacks."""
from __future__ import annotations

from collections import deque
from typing import Any, Callable, Iterable

from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message

from .contract import LOCKSTEP_BY_NAME, TOPICS_BY_NAME, Topic


class LocalBus:
    """Intra-process delivery between the nodes of one process, as rclcpp's intra-process
    manager does (rclpy has none): a message a node of ``local`` publishes reaches the
    subscribers in this process from one FIFO queue, without a DDS round trip and an executor
    event each; it still goes out over DDS for readers in other processes
    (the recorder, a viewer). A subscription to a topic whose contract publisher is local is
    served from here only, so nothing arrives twice. The last message of a state topic
    (transient local) is kept for subscribers that come later, as DDS does. The queue is
    drained by :func:`spin_nodes`; FIFO order keeps a lockstep run deterministic.

    With ``sim_time``, one TimeSource fed from /clock on this bus drives the clock of every
    node but the one that publishes /clock (the nodes then run with use_sim_time false):
    rclpy's own per-node /clock subscriptions are DDS events the bus would serve late, and a
    node clock that lags and jumps made the allocator's watchdog trip.
    """

    def __init__(self, local: Iterable[str], sim_time: bool = False) -> None:
        self.local = frozenset(local)
        self.subs: dict[str, list[tuple[Callable[[Any], None], bool, type]]] = {}
        self.queue: deque = deque()
        self.latched: dict[str, Any] = {}
        self.time_source = None
        if sim_time:
            from rclpy.time_source import TimeSource
            self.time_source = TimeSource()
            self.time_source.ros_time_is_active = True
            self.add(TOPICS_BY_NAME["/clock"], self.time_source.clock_callback, raw=False)

    def attach(self, node: Node) -> None:
        """Let ``node``'s clock follow the bus's /clock (unless it publishes /clock)."""
        if self.time_source is not None and node.get_name() not in TOPICS_BY_NAME["/clock"].publishers:
            self.time_source.attach_clock(node.get_clock())

    def serves(self, t: Topic) -> bool:
        """Whether subscriptions to ``t`` are served here: its publishers are in this process (or
        a stand-in for them is)."""
        return (all(p in self.local for p in t.publishers)
                or any(p in self.local for p in t.stand_ins))

    def add(self, t: Topic, callback: Callable[[Any], None], raw: bool) -> None:
        entry = (callback, raw, t.msg_type)
        self.subs.setdefault(t.name, []).append(entry)
        if t.name in self.latched:
            self._queue(entry, self.latched[t.name])

    def _queue(self, entry, msg: Any) -> None:
        callback, raw, msg_type = entry
        if raw != isinstance(msg, (bytes, bytearray)):
            msg = serialize_message(msg) if raw else deserialize_message(bytes(msg), msg_type)
        self.queue.append((callback, msg))

    def post(self, topic_name: str, msg: Any) -> None:
        """Queue ``msg`` (a message or its CDR bytes) for the local subscribers of the topic,
        each in the form it asked for (raw bytes or a message)."""
        t = TOPICS_BY_NAME.get(topic_name) or LOCKSTEP_BY_NAME.get(topic_name)
        if t is not None and t.is_state:
            self.latched[topic_name] = msg
        subs = self.subs.get(topic_name)
        if not subs:
            return
        is_raw = isinstance(msg, (bytes, bytearray))
        data = obj = None
        for callback, raw, msg_type in subs:
            if raw == is_raw:
                m = msg
            elif raw:
                data = serialize_message(msg) if data is None else data
                m = data
            else:
                obj = deserialize_message(bytes(msg), msg_type) if obj is None else obj
                m = obj
            self.queue.append((callback, m))

    def run(self, budget: int = 64) -> int:
        """Deliver up to ``budget`` queued messages; returns how many."""
        q = self.queue
        n = 0
        while q and n < budget:
            callback, m = q.popleft()
            callback(m)
            n += 1
        return n
