"""What every node of the graph shares: declared and checked parameters, contract publishers and
subscriptions, throttled rejection of bad input, counters, and the ``main()`` shape.

A node subclasses :class:`VortexNode`, lists its parameters as :class:`Param` rows, and calls
:meth:`VortexNode.publisher` / :meth:`VortexNode.subscribe` with contract rows. Console scripts
call :func:`run_node`.
"""
from __future__ import annotations

import gc
import json
import math
import os
import signal
import sys
import time
from collections import Counter, deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.signals import SignalHandlerOptions

from .contract import TOPICS_BY_NAME, Topic, reader_qos

RCLError = _rclpy.RCLError

#: Minimum wall time between two log lines about the same kind of rejected input [s].
REJECT_LOG_PERIOD_S = 1.0
#: Exit code of a node refused at start-up (bad parameter or configuration), as argparse uses.
EXIT_CONFIG = 2


class LocalBus:
    """Intra-process delivery between the nodes of one process, as rclcpp's intra-process
    manager does (rclpy has none): a message a node of ``local`` publishes reaches the
    subscribers in this process from one FIFO queue, without a DDS round trip and an executor
    event each (about 30 us apiece); it still goes out over DDS for readers in other processes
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

    def attach(self, node: "VortexNode") -> None:
        """Let ``node``'s clock follow the bus's /clock (unless it publishes /clock)."""
        if self.time_source is not None and node.get_name() != TOPICS_BY_NAME["/clock"].publisher:
            self.time_source.attach_clock(node.get_clock())

    def serves(self, t: Topic) -> bool:
        """Whether subscriptions to ``t`` are served here (its publisher is in this process)."""
        return t.publisher in self.local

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
        t = TOPICS_BY_NAME.get(topic_name)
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


class ParameterError(ValueError):
    """A parameter value was refused; the message names the parameter and the reason."""


@dataclass(frozen=True)
class Param:
    """A declared parameter.

    default : float, int, bool, str or list of float (its type is the parameter's type);
    low/high : inclusive bounds, for numbers and for every element of a float list;
    length : required length of a list (None: any).
    """

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    length: int | None = None

    def descriptor(self) -> ParameterDescriptor:
        d = ParameterDescriptor(description=self.description, read_only=True)
        rng = ""
        if self.low is not None or self.high is not None:
            lo = -math.inf if self.low is None else self.low
            hi = math.inf if self.high is None else self.high
            rng = f" [{lo:g} .. {hi:g}]"
            if isinstance(self.default, float):
                d.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                             to_value=float(hi))]
            elif isinstance(self.default, int) and not isinstance(self.default, bool):
                d.integer_range = [IntegerRange(from_value=int(max(lo, -2**63)),
                                                to_value=int(min(hi, 2**63 - 1)))]
        if isinstance(self.default, list):
            d.additional_constraints = (f"{self.length or 'any number of'} elements" + rng)
        return d

    def check(self, value: Any) -> Any:
        """``value`` if it satisfies this row, else ParameterError with the reason."""
        items = value if isinstance(value, (list, tuple)) else [value]
        if isinstance(self.default, list):
            if not isinstance(value, (list, tuple)):
                raise ParameterError(f"{self.name}: expected a list of numbers, got {value!r}")
            if self.length is not None and len(value) != self.length:
                raise ParameterError(f"{self.name}: expected {self.length} elements, "
                                     f"got {len(value)}")
        if isinstance(self.default, (float, list)) or (isinstance(self.default, int)
                                                       and not isinstance(self.default, bool)):
            for v in items:
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise ParameterError(f"{self.name}: expected a number, got {v!r}")
                if not math.isfinite(v):
                    raise ParameterError(f"{self.name}: must be finite, got {v!r}")
                if self.low is not None and v < self.low:
                    raise ParameterError(f"{self.name}: {v!r} is below the minimum {self.low:g}")
                if self.high is not None and v > self.high:
                    raise ParameterError(f"{self.name}: {v!r} is above the maximum {self.high:g}")
        return list(value) if isinstance(self.default, list) else value


class VortexNode(Node):
    """Base of the graph's nodes.

    ``params`` are declared read-only (a change at run time is refused by rclpy with the reason
    "read-only"; restart the node to retune) with their descriptions and ranges; the values are
    checked by :meth:`Param.check` and available as ``self.p[name]``. Any ``**kwargs`` go to
    :class:`rclpy.node.Node`.
    """

    def __init__(self, name: str, params: Sequence[Param], bus: LocalBus | None = None,
                 **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.bus = bus
        if bus is not None:
            bus.attach(self)
        self.p: dict[str, Any] = {}
        self.published: Counter[str] = Counter()
        self.received: Counter[str] = Counter()
        self.rejected: Counter[str] = Counter()
        self._last_reject_log: dict[str, float] = {}
        self._suppressed: Counter[str] = Counter()
        self._pub_names: dict[Any, str] = {}
        self._clock_handle = self.get_clock().handle
        self.done = False          # set by a node whose job is over (the simulator at the end)
        self.exit_code = 0
        for prm in params:
            try:
                value = self.declare_parameter(prm.name, prm.default, prm.descriptor()).value
            except ParameterException as exc:
                raise ParameterError(f"{prm.name}: {exc}") from None
            self.p[prm.name] = prm.check(value)

    # --------------------------------------------------------------- topics
    def publisher(self, t: Topic):
        """A publisher of contract row ``t`` (its QoS); publish through :meth:`publish`."""
        pub = self.create_publisher(t.msg_type, t.name, t.qos)
        self._pub_names[pub] = t.name
        return pub

    def publish(self, pub, msg: Any) -> None:
        """Publish a message (or its CDR bytes) and count it (the counts go to the stats file
        the recorder loss check reads)."""
        pub.publish(msg)
        name = self._pub_names.get(pub)
        if name is None:                       # a publisher not made by publisher()
            name = self._pub_names[pub] = pub.topic_name
        self.published[name] += 1
        if self.bus is not None:
            self.bus.post(name, msg)

    def now_ns(self) -> int:
        """The node clock [ns] (sim time with use_sim_time): ``get_clock().now()`` without
        building a Time object (a third of its 7 us, on every message of the hot path)."""
        h = self._clock_handle
        with h:
            return h.get_now().nanoseconds

    def subscribe(self, t: Topic, callback: Callable[[Any], None], *, raw: bool = False,
                  every: bool = False):
        """Subscribe to ``t``; ``every`` uses the reader QoS that sees every message (recorder)."""
        qos = reader_qos(t) if every else t.qos

        def counted(msg: Any) -> None:
            self.received[t.name] += 1
            callback(msg)
        if self.bus is not None and self.bus.serves(t):
            self.bus.add(t, counted, raw)
            return None
        return self.create_subscription(t.msg_type, t.name, counted, qos, raw=raw)

    # --------------------------------------------------------------- bad input
    def reject(self, kind: str, message: str) -> None:
        """Count a rejected input of ``kind`` and log it, at most once per second per kind."""
        self.rejected[kind] += 1
        now = time.monotonic()
        last = self._last_reject_log.get(kind)
        if last is not None and now - last < REJECT_LOG_PERIOD_S:
            self._suppressed[kind] += 1
            return
        extra = f" ({self._suppressed[kind]} more like it suppressed)" if self._suppressed[kind] else ""
        self._suppressed[kind] = 0
        self._last_reject_log[kind] = now
        self.get_logger().warning(f"rejected {kind}: {message}{extra}")

    def decode(self, kind: str, decoder: Callable[..., Any], msg: Any, *args: Any) -> Any:
        """``decoder(msg, *args)``, or None after :meth:`reject` if it raises a ValueError
        (every codec's MessageError is one)."""
        try:
            return decoder(msg, *args)
        except ValueError as exc:
            self.reject(kind, str(exc))
            return None

    def fresh(self, kind: str, t_ns: int, timeout_ns: int) -> bool:
        """Whether a stamp is at most ``timeout_ns`` older than the node clock; a stale one is
        rejected. (Before the first /clock, with use_sim_time, the clock is 0: no check.)"""
        now = self.now_ns()
        if now > 0 and t_ns < now - timeout_ns:
            self.reject(kind, f"stale: stamp {t_ns / 1e9:.3f} s is {(now - t_ns) / 1e9:.3f} s old")
            return False
        return True

    # --------------------------------------------------------------- stats
    def stats(self) -> dict[str, Any]:
        """Counters of this node: published, received and rejected per topic/kind."""
        return {"node": self.get_name(), "published": dict(self.published),
                "received": dict(self.received), "rejected": dict(self.rejected)}

    def write_stats(self) -> None:
        """Write :meth:`stats` to ``$VORTEX_STATS_DIR/<node>.json`` if that variable is set."""
        d = os.environ.get("VORTEX_STATS_DIR")
        if d:
            path = Path(d) / f"{self.get_name()}.json"
            path.write_text(json.dumps(self.stats(), indent=1))


def ros_defaults() -> None:
    """Keep DDS on loopback unless the user chose otherwise (ENVIRONMENT.md)."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def make_executor(context=None):
    """The executor of every node: rclpy's EventsExecutor (about 2x faster per hop than the
    single-threaded one, ENVIRONMENT.md) driven by a spin_once loop; ``VORTEX_EXECUTOR=single``
    selects the SingleThreadedExecutor."""
    if os.environ.get("VORTEX_EXECUTOR", "events") == "single":
        return rclpy.executors.SingleThreadedExecutor(context=context)
    from rclpy.experimental import EventsExecutor
    return EventsExecutor(context=context)


class StopFlag:
    """SIGINT/SIGTERM set a flag instead of raising (rclpy's own handlers are off: ENVIRONMENT.md
    measured clean exits 12/12 that way)."""

    def __init__(self) -> None:
        self.set = False
        self.signal = 0
        self._old = {s: signal.signal(s, self._handle) for s in (signal.SIGINT, signal.SIGTERM)}

    def _handle(self, signum, _frame) -> None:
        self.set = True
        self.signal = signum

    def restore(self) -> None:
        """Put back the handlers there were before."""
        for sig, handler in self._old.items():
            signal.signal(sig, handler)


def nodes_done(nodes: Sequence[VortexNode]) -> bool:
    for n in nodes:
        if n.done:
            return True
    return False


def spin_nodes(nodes: Sequence[VortexNode], executor, stop: StopFlag,
               check: Callable[[], bool] | None = None, bus: LocalBus | None = None) -> int:
    """Spin until a signal, rclpy shutdown, a node has set ``done``, or ``check()`` is true
    (looked at every few events). With a ``bus``, its queue is drained in batches between the
    executor's events (timers, /clock, other processes' messages).

    Returns the first nonzero ``exit_code`` of the nodes, else 0.
    """
    for n in nodes:
        executor.add_node(n)
    context = executor.context
    spin_once = executor.spin_once
    i = 0
    try:
        while not stop.set:
            if bus is not None and bus.queue:
                bus.run()
                spin_once(timeout_sec=0.0)
            else:
                spin_once(timeout_sec=0.05)
            i += 1
            if i % 32 == 0 and (not context.ok() or (check is not None and check())):
                break                                # (4.5 us a call: not after every event)
            if nodes_done(nodes):
                break
    except KeyboardInterrupt:
        pass
    for n in nodes:
        if hasattr(n, "on_shutdown"):
            n.on_shutdown(executor)
    return next((n.exit_code for n in nodes if n.exit_code), 0)


def run_node(factory: Callable[..., VortexNode], name: str,
             args: Sequence[str] | None = None) -> int:
    """The ``main()`` of a node console script: init, construct, spin, clean up.

    A refused parameter or configuration is one line ``<name>: error: ...`` and exit code 2.
    """
    ros_defaults()
    argv = list(sys.argv if args is None else args)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopFlag()
    node = None
    code = 0
    try:
        node = factory()
        # What exists now lives as long as the process: out of the collector's sight, so that
        # its collections (every ~700 allocations, and the hot path allocates) stay short.
        gc.collect()
        gc.freeze()
        executor = make_executor()
        code = spin_nodes([node], executor, stop)
        executor.shutdown(timeout_sec=1.0)
    except ValueError as exc:       # ParameterError, ConfigError and every core error
        print(f"{name}: error: {exc}", file=sys.stderr)
        code = EXIT_CONFIG
    except RCLError as exc:         # e.g. a ROS_DOMAIN_ID DDS cannot use
        print(f"{name}: error: ROS: {str(exc).splitlines()[0]}", file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            node.write_stats()
            node.destroy_node()
        rclpy.try_shutdown()
    return code
