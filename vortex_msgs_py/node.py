"""The node base every node of the graph shares: declared parameters, contract publishers and
subscriptions, throttled rejection of bad input, counters, the node clock.

A node subclasses :class:`VortexNode`, lists its parameters as
:class:`~vortex_msgs_py.parameters.Param` rows, and calls :meth:`VortexNode.publisher` /
:meth:`VortexNode.subscribe` with contract rows. Console scripts call
:func:`~vortex_msgs_py.runtime.run_node`. Composed runs hand messages over through
:class:`~vortex_msgs_py.bus.LocalBus`.
"""
from __future__ import annotations

import time
from collections import Counter
from typing import Any, Callable, Sequence

from rclpy.node import Node
from rclpy.qos import QoSPolicyKind, QoSProfile
from rclpy.qos_overriding_options import QoSOverridingOptions

from .bus import LocalBus
from .contract import (CLOCK, FRAME_BODY, FRAME_WORLD, QOS_LATEST, QOS_SENSOR, Frames, Topic,
                       reader_qos)
from .diagnostics import (DIAGNOSTICS_PERIOD_S, CallbackTimes, Rejections, StaleInputs, Updater,
                          counters_task)
from .param_handler import ParameterHandler, with_command_line
from .parameters import Param, ParameterError

#: Minimum wall time between two log lines about the same kind of rejected input [s].
REJECT_LOG_PERIOD_S = 1.0
#: A node clock that goes back by more than this is a jump (a simulator or a replayed bag
#: restarted): what the node remembers of the input's order is dropped [ns].
CLOCK_JUMP_BACK_NS = 100_000_000
#: Errors a callback may raise on input it cannot use: rejected like any bad input, not fatal.
INPUT_ERRORS = (ValueError, ArithmeticError)

#: The QoS policies a site may set per topic and node from a params file (rclpy's QoS overrides,
#: read once when the publisher or subscription is made):
#: ``qos_overrides.<full topic name>.<publisher|subscription>.<policy>``, e.g.
#: ``qos_overrides./manta/odometry.subscription.reliability: reliable``.
QOS_OVERRIDE_POLICIES = (QoSPolicyKind.HISTORY, QoSPolicyKind.DEPTH, QoSPolicyKind.RELIABILITY,
                         QoSPolicyKind.DURABILITY)


def qos_overrides(entity_id: str | None = None) -> QoSOverridingOptions:
    """The QoS override options of every publisher and subscription of the graph."""
    return QoSOverridingOptions(QOS_OVERRIDE_POLICIES, entity_id=entity_id)


#: How the chain nodes (guidance, controller, thrust allocator) take their inputs.
PAIRING_EXACT, PAIRING_NEWEST = "exact", "newest"
PAIRING = Param("pairing", PAIRING_NEWEST,
                "how inputs of the control chain are taken: newest = the newest fresh message "
                "(best-effort queues of depth 1, so a stall leaves no backlog and a lost "
                "message costs one step: the robot); exact = every message in order, matched "
                "by stamp, resent steps answered again (the deterministic lockstep SIL, which "
                "vortex-sil sets)", choices=(PAIRING_EXACT, PAIRING_NEWEST))


#: The frames a node's messages carry and its inputs must carry (a wrong one is rejected and
#: counted like any bad input): declared by every node that reads or writes framed messages.
FRAME_PARAMS = (
    Param("world_frame", FRAME_WORLD, "frame id of poses, waypoints, paths, references and "
          "detections (north-east-down); an input in another frame is rejected"),
    Param("body_frame", FRAME_BODY, "frame id of the body (forward-right-down): the odometry's "
          "child frame, wrenches, bearings; an input in another frame is rejected"),
)


class VortexNode(Node):
    """Base of the graph's nodes.

    ``params`` are declared with their descriptions and ranges; the values are checked by
    :meth:`Param.check` and available as ``self.p[name]``. The tunable ones (``Param.tunable``)
    may be set on the running node, as nav2 does it (:class:`~.param_handler.ParameterHandler`):
    the whole new set is checked (types, ranges) and validated through the core
    (:meth:`validate_tuning`) in the on-set callback, a refusal naming the reason and changing
    nothing, and swapped in (:meth:`apply_tuning`) in the post-set callback; the others are
    read-only (restart the node to change them). Any ``**kwargs`` go to
    :class:`rclpy.node.Node`.

    Health, shaped like ``diagnostic_updater`` (:class:`~.diagnostics.Updater`, ``self.updater``):
    every :data:`~.diagnostics.DIAGNOSTICS_PERIOD_S` the node publishes one status on
    /diagnostics composed of its tasks: WARN for a stream input not heard for a second (or
    never) and for input rejected since the last report (with the last reason), the time its
    callbacks took (p50/p99/max of the period), the counters, and whatever tasks the node adds
    (the allocator: ERROR while its watchdog holds). ``DIAGNOSTICS = False`` in a class turns
    the publishing off (the recorder, which records them).
    """

    DIAGNOSTICS = True

    def __init__(self, name: str, params: Sequence[Param], bus: LocalBus | None = None,
                 params_files: Sequence[tuple[str, Any]] = (), command_line: Sequence[str] = (),
                 **kwargs: Any) -> None:
        super().__init__(name, **with_command_line(kwargs, name, params, command_line))
        self.bus = bus
        if bus is not None:
            bus.attach(self)
        self.published: Counter[str] = Counter()
        self.received: Counter[str] = Counter()
        self.rejected: Counter[str] = Counter()
        #: of those, the ones refused for their stamp alone (stale or from the future)
        self.rejected_stamp: Counter[str] = Counter()
        self._last_reject_log: dict[str, float] = {}
        self._suppressed: Counter[str] = Counter()
        self._pub_names: dict[Any, str] = {}
        self._pub_matched_only: set[Any] = set()    # publish() over DDS only when matched
        self._clock_high = 0       # the latest node-clock time seen [ns]
        self.clock_jumps = 0
        self.done = False          # set by a node whose job is over (the simulator at the end)
        self.exit_code = 0
        self.answered = 0          # steps (distinct stamps) this node answered
        self.last_answered_ns: int | None = None
        self.param_handler = ParameterHandler(self, params, self.validate_tuning, self.apply_tuning,
                                              params_files)
        self.p = self.param_handler.values
        for key in ("world_frame", "body_frame"):
            if key in self.p and not str(self.p[key]).strip():
                raise ParameterError(f"{key}: must not be empty")
        #: what the codecs write and check (contract.Frames)
        self.frame_ids = Frames(self.p.get("world_frame", FRAME_WORLD),
                             self.p.get("body_frame", FRAME_BODY))
        # health (/diagnostics), shaped like diagnostic_updater: every node's tasks first, a
        # node adds its own (self.updater.add)
        self._last_reason: dict[str, str] = {}
        self._stale = StaleInputs()
        self._callback_times = CallbackTimes()
        self.updater = Updater(self, DIAGNOSTICS_PERIOD_S if self.DIAGNOSTICS else None)
        self.updater.add("inputs", self._stale)
        self.updater.add("rejected input", Rejections(self.rejected, self._last_reason))
        self.updater.add("callback times", self._callback_times)
        self.updater.add("counters", counters_task(self.published, self.received, self.rejected))

    # --------------------------------------------------------------- topics
    def publisher(self, t: Topic, matched_only: bool | None = None):
        """A publisher of contract row ``t`` (its QoS); publish through :meth:`publish`.
        ``matched_only``: in a composed process, whether a message goes out over DDS only while
        a reader in another process has matched it (None: for a stream, not for a state topic;
        see :meth:`publish`)."""
        pub = self.create_publisher(t.msg_type, t.ros_name, t.qos,
                                    qos_overriding_options=qos_overrides())
        self._pub_names[pub] = t.name
        if self.bus is not None and (not t.is_state if matched_only is None else matched_only):
            self._pub_matched_only.add(pub)
        return pub

    def publish(self, pub, msg: Any) -> None:
        """Publish a message (or its CDR bytes) and count it (the counts: /diagnostics, the
        node's stats, which the SIL's loss check reads, and the lockstep rounds).

        In a composed process (a bus) a stream topic goes out over DDS only while a reader in
        another process has matched it: DDS would deliver it to no one else (a stream is
        volatile), and its conversion and write cost more than the bus's delivery. A state
        topic always goes out (DDS keeps its last message for readers that come later)."""
        if pub not in self._pub_matched_only or pub.get_subscription_count():
            pub.publish(msg)
        name = self._pub_names.get(pub)
        if name is None:                       # a publisher not made by publisher()
            name = self._pub_names[pub] = pub.topic_name
        self.published[name] += 1
        if self.bus is not None:
            self.bus.post(name, msg)

    def now_ns(self) -> int:
        """The node clock [ns] (sim time with use_sim_time).

        A clock that went back by more than :data:`CLOCK_JUMP_BACK_NS` calls
        :meth:`on_clock_jump_back` first (once per jump)."""
        now = self.get_clock().now().nanoseconds
        if now >= self._clock_high:
            self._clock_high = now
        elif self._clock_high - now > CLOCK_JUMP_BACK_NS:
            old, self._clock_high = self._clock_high, now
            self.clock_jumps += 1
            self.get_logger().warning(f"the node clock went back from {old / 1e9:.3f} s to "
                                      f"{now / 1e9:.3f} s: forgetting the order of earlier input")
            self.on_clock_jump_back(now)
        return now

    def on_clock_jump_back(self, now_ns: int) -> None:
        """Called when the node clock jumped back (a simulator reset, a replayed bag started
        again): a node forgets the stamps it orders its input by, so that input stamped in the
        new time line is taken. Override it; the base does nothing."""

    def answer(self, t_ns: int) -> None:
        """Count an answer to the step stamped ``t_ns`` (once per distinct stamp): vortex-sil
        checks that every step of a lockstep run was answered by every node of the chain."""
        if t_ns != self.last_answered_ns:
            self.answered += 1
            self.last_answered_ns = t_ns

    def subscribe(self, t: Topic, callback: Callable[[Any], None], *, raw: bool = False,
                  every: bool = False, latest: bool = False, sensor: bool = False,
                  qos: QoSProfile | None = None, entity_id: str | None = None):
        """Subscribe to ``t``: ``every`` with the reader QoS that sees every message (recorder);
        ``latest`` with :data:`~vortex_msgs_py.contract.QOS_LATEST` (the newest message only:
        control-chain inputs with ``pairing: newest``, the newest odometry of a supervisor);
        ``sensor`` with :data:`~vortex_msgs_py.contract.QOS_SENSOR` (best effort: hears
        best-effort and reliable publishers); ``qos`` as given; else with the contract's QoS.
        State topics keep theirs (transient local needs reliable). A params file can override
        each (:data:`QOS_OVERRIDE_POLICIES`); ``entity_id`` tells two subscriptions to one topic
        apart there.

        A ValueError or ArithmeticError the callback raises is input the node cannot use: it is
        rejected (counted and logged as ``<topic>``) and the node goes on. No value on a topic
        stops a node.
        """
        if qos is None:
            qos = reader_qos(t) if every else t.qos if t.is_state else (
                QOS_LATEST if latest else QOS_SENSOR if sensor else t.qos)

        name = t.name
        watched = not (every or t.is_state or t is CLOCK)   # stale when not heard
        if watched:
            self._stale.heard.setdefault(name, None)
        heard, durations = self._stale.heard, self._callback_times.durations
        clock = time.perf_counter_ns

        def counted(msg: Any) -> None:
            self.received[name] += 1
            t0 = clock()
            if watched:
                heard[name] = t0 / 1e9
            try:
                callback(msg)
            except INPUT_ERRORS as exc:
                self.reject(name, f"{type(exc).__name__}: {exc}")
            durations.append(clock() - t0)
        if self.bus is not None and self.bus.serves(t):
            self.bus.add(t, counted, raw)
            return None
        return self.create_subscription(t.msg_type, t.ros_name, counted, qos, raw=raw,
                                        qos_overriding_options=qos_overrides(entity_id))

    # --------------------------------------------------------------- bad input
    def reject(self, kind: str, message: str) -> None:
        """Count a rejected input of ``kind`` and log it, at most once per second per kind."""
        self.rejected[kind] += 1
        self._last_reason[kind] = message
        now = time.monotonic()
        last = self._last_reject_log.get(kind)
        if last is not None and now - last < REJECT_LOG_PERIOD_S:
            self._suppressed[kind] += 1
            return
        extra = f" ({self._suppressed[kind]} more like it suppressed)" if self._suppressed[kind] else ""
        self._suppressed[kind] = 0
        self._last_reject_log[kind] = now
        self.get_logger().warning(f"rejected {kind}: {message}{extra}")

    def decode(self, kind: str, decoder: Callable[..., Any], msg: Any, *args: Any,
               **kwargs: Any) -> Any:
        """``decoder(msg, *args, **kwargs)``, or None after :meth:`reject` if it raises a
        ValueError (every codec's MessageError is one; a wrong frame is one)."""
        try:
            return decoder(msg, *args, **kwargs)
        except ValueError as exc:
            self.reject(kind, str(exc))
            return None

    def fresh(self, kind: str, t_ns: int, timeout_ns: int) -> bool:
        """Whether a stamp is within ``timeout_ns`` of the node clock, either way; a stale one
        and one from the future (which would make every later message look out of order) are
        rejected. (Before the first /clock, with use_sim_time, the clock is 0: no check.)"""
        now = self.now_ns()
        if now > 0:
            if t_ns < now - timeout_ns:
                self.rejected_stamp[kind] += 1
                self.reject(kind, f"stale: stamp {t_ns / 1e9:.3f} s is "
                                  f"{(now - t_ns) / 1e9:.3f} s old")
                return False
            if t_ns > now + timeout_ns:
                self.rejected_stamp[kind] += 1
                self.reject(kind, f"from the future: stamp {t_ns / 1e9:.3f} s is "
                                  f"{(t_ns - now) / 1e9:.3f} s ahead of the node clock")
                return False
        return True

    def flush(self, timeout_s: float = 2.0) -> bool:
        """Wait until every reader has acknowledged what this node published, at most
        ``timeout_s`` [s wall] in all; True if they all did. A node that is destroyed earlier
        takes the messages a slower reader (the recorder) has not yet received with it."""
        from rclpy.duration import Duration
        deadline = time.monotonic() + timeout_s
        ok = True
        for pub in self._pub_names:
            left = max(0.0, deadline - time.monotonic())
            try:
                ok = pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))) and ok
            except RuntimeError:       # (rclpy's RCLError) the context is gone: nothing to wait for
                return False
        return ok

    # --------------------------------------------------------------- live tuning
    @property
    def retunes(self) -> int:
        """How many sets of tunable parameters were applied since the start."""
        return self.param_handler.retunes

    def validate_tuning(self, values: dict[str, Any], changed: dict[str, Any]) -> Any:
        """Check the tuning ``values`` (every parameter, ``changed`` the new ones) before any of
        it is applied: build the core objects from them (their constructors validate) and
        return them for :meth:`apply_tuning`, or raise a ValueError to refuse. A node with
        tunable parameters overrides it (and :meth:`apply_tuning`)."""
        raise ParameterError(f"{', '.join(changed)}: this node cannot be retuned")

    def apply_tuning(self, values: dict[str, Any], changed: dict[str, Any], staged: Any) -> None:
        """Swap in what :meth:`validate_tuning` built (``staged``) for the accepted ``values``;
        ``self.p`` holds them afterwards. The base has nothing to swap."""

    # --------------------------------------------------------------- health
    def diagnostics_stamp_ns(self) -> int:
        """The stamp of this node's /diagnostics: its clock (sim time in SIL, where the
        recorder orders what it writes by the stamps)."""
        return self.now_ns()

    # --------------------------------------------------------------- stats
    def stats(self) -> dict[str, Any]:
        """Counters of this node: published, received and rejected per topic/kind (and of
        those, rejected for their stamp alone), the steps answered, the clock's jumps back. A
        node adds its own; vortex-sil writes them to the run's stats file (vortex_sim.attach)."""
        return {"node": self.get_name(), "published": dict(self.published),
                "received": dict(self.received), "rejected": dict(self.rejected),
                "rejected_stamp": dict(self.rejected_stamp),
                "answered": self.answered, "last_answered_ns": self.last_answered_ns,
                "clock_jumps": self.clock_jumps}
