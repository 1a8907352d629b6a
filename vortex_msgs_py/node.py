"""The node runtime every node of the graph shares: the node base (declared parameters, contract
publishers and subscriptions, throttled rejection of bad input, counters), the executor, the
spin loop with its stop flag, and the ``main()`` shape.

A node subclasses :class:`VortexNode`, lists its parameters as
:class:`~vortex_msgs_py.parameters.Param` rows, and calls :meth:`VortexNode.publisher` /
:meth:`VortexNode.subscribe` with contract rows. Console scripts call :func:`run_node`.
Composed runs hand messages over through :class:`~vortex_msgs_py.bus.LocalBus`.
"""
from __future__ import annotations

import gc
import json
import os
import signal
import sys
import time
from collections import Counter, deque
from pathlib import Path
from typing import Any, Callable, Sequence

import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import QoSPolicyKind, QoSProfile
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.signals import SignalHandlerOptions

from vortex_common.config import load_yaml

from .bus import LocalBus
from .contract import (CLOCK, DIAGNOSTICS, FRAME_BODY, FRAME_WORLD, QOS_LATEST, QOS_SENSOR,
                       Frames, Topic, reader_qos)
from .convert import DIAG_LEVEL_NAMES, DIAG_OK, DIAG_WARN, node_status_msg
from .parameters import (Param, ParameterError, check_params_file_syntax, check_params_files,
                         command_line_overrides, params_files)

RCLError = _rclpy.RCLError

#: Minimum wall time between two log lines about the same kind of rejected input [s].
REJECT_LOG_PERIOD_S = 1.0
#: How often every node reports on /diagnostics [s, wall time: also while a sim clock stands].
DIAGNOSTICS_PERIOD_S = 1.0
#: A stream input not heard for this long is stale: WARN on /diagnostics [s, wall time].
STALE_INPUT_S = 1.0
#: Exit code of a node refused at start-up (bad parameter or configuration), as argparse uses.
EXIT_CONFIG = 2
#: A node clock that goes back by more than this is a jump (a simulator or a replayed bag
#: restarted): what the node remembers of the input's order is dropped [ns].
CLOCK_JUMP_BACK_NS = 100_000_000
#: Errors a callback may raise on input it cannot use: rejected like any bad input, not fatal.
INPUT_ERRORS = (ValueError, ArithmeticError)
#: Signals that stop a node cleanly: Ctrl-C, kill, and SIGHUP (its terminal or SSH session
#: closed, or its launcher died: vortex-sil sets the parent-death signal to SIGTERM).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: Environment variable naming the launcher's PID; a node whose parent is no longer it stops.
PARENT_PID_VAR = "VORTEX_PARENT_PID"
#: A stop signal this long after the first while the node is still stopping ends it at once [s].
ESCAPE_AFTER_S = 2.0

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
    may be set on the running node: the whole new set is checked (types, ranges) and handed to
    :meth:`retune`, which validates it through the core and swaps it in; the executor runs one
    callback at a time, so the change lands between two control steps. A refusal names the
    reason; the others are read-only (restart the node to change them). Any ``**kwargs`` go to
    :class:`rclpy.node.Node`.

    Health: every :data:`DIAGNOSTICS_PERIOD_S` the node publishes its status on /diagnostics
    (:meth:`diagnose`): WARN for a stream input not heard for :data:`STALE_INPUT_S` (or never)
    and for input rejected since the last report (with the last reason), whatever the node's
    :meth:`diagnostics` hook adds (the allocator: ERROR while its watchdog holds), the counters,
    and the time its callbacks took (p50/p99/max of the period). ``DIAGNOSTICS = False`` in a
    class turns it off (the recorder, which records them).
    """

    DIAGNOSTICS = True

    def __init__(self, name: str, params: Sequence[Param], bus: LocalBus | None = None,
                 params_files: Sequence[tuple[str, Any]] = (), command_line: Sequence[str] = (),
                 **kwargs: Any) -> None:
        # A `-p name:=value` of the command line (``command_line``: the process's arguments,
        # run_node passes them; and ``cli_args``) wins over every params file, as users of a
        # ROS 2 node expect: rclpy would apply a file's section for this node after it
        # (parameters.command_line_overrides), so the node hands them to rclpy as overrides.
        cli = command_line_overrides(list(command_line) + list(kwargs.get("cli_args") or []),
                                     name, params)
        if cli:
            from rclpy.parameter import Parameter
            given = list(kwargs.pop("parameter_overrides", None) or [])
            kwargs["parameter_overrides"] = [Parameter(k, value=v) for k, v in cli.items()] + given
        super().__init__(name, **kwargs)
        # The params files the node was started with (run_node passes them), checked before
        # rclpy applies them: a wrong name or type in any file of a stack is refused by name.
        check_params_files(params_files, self.get_fully_qualified_name(), params)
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
        self._clock_high = 0       # the latest node-clock time seen [ns]
        self.clock_jumps = 0
        self.done = False          # set by a node whose job is over (the simulator at the end)
        self.exit_code = 0
        self.answered = 0          # steps (distinct stamps) this node answered
        self.last_answered_ns: int | None = None
        for prm in params:
            try:
                value = self.declare_parameter(prm.name, prm.default, prm.descriptor()).value
            except ParameterException as exc:
                raise ParameterError(f"{prm.name}: {exc}") from None
            self.p[prm.name] = prm.check(value)
        self._rows = {prm.name: prm for prm in params}
        self.retunes = 0
        self.add_on_set_parameters_callback(self._on_set_parameters)
        for key in ("world_frame", "body_frame"):
            if key in self.p and not str(self.p[key]).strip():
                raise ParameterError(f"{key}: must not be empty")
        #: what the codecs write and check (contract.Frames)
        self.frame_ids = Frames(self.p.get("world_frame", FRAME_WORLD),
                             self.p.get("body_frame", FRAME_BODY))
        # health (/diagnostics): when each stream input was last heard [monotonic s], what was
        # reported already, the callbacks' durations of this period [ns]
        self._started = time.perf_counter_ns() / 1e9
        self._heard: dict[str, float | None] = {}
        self._reported_rejects: Counter[str] = Counter()
        self._last_reason: dict[str, str] = {}
        self._callback_ns: deque[int] = deque(maxlen=8192)
        self._cpu_first_input_s: float | None = None   # process CPU at the first input [s]
        self.last_status: tuple[int, str] | None = None
        if self.DIAGNOSTICS:
            from rclpy.clock import Clock, ClockType
            self._pub_diag = self.publisher(DIAGNOSTICS)
            self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_diagnostics,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))

    # --------------------------------------------------------------- topics
    def publisher(self, t: Topic):
        """A publisher of contract row ``t`` (its QoS); publish through :meth:`publish`."""
        pub = self.create_publisher(t.msg_type, t.ros_name, t.qos,
                                    qos_overriding_options=qos_overrides())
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
        building a Time object (a third of its cost, on every message of the hot path).

        A clock that went back by more than :data:`CLOCK_JUMP_BACK_NS` calls
        :meth:`on_clock_jump_back` first (once per jump)."""
        h = self._clock_handle
        with h:
            now = h.get_now().nanoseconds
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
            self._heard.setdefault(name, None)
        heard, durations, clock = self._heard, self._callback_ns, time.perf_counter_ns

        def counted(msg: Any) -> None:
            if self._cpu_first_input_s is None:
                self._cpu_first_input_s = time.process_time()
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
                self.reject(kind, f"stale: stamp {t_ns / 1e9:.3f} s is "
                                  f"{(now - t_ns) / 1e9:.3f} s old")
                return False
            if t_ns > now + timeout_ns:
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
            except (RCLError, RuntimeError):      # the context is gone: nothing to wait for
                return False
        return ok

    # --------------------------------------------------------------- live tuning
    def _on_set_parameters(self, changes) -> SetParametersResult:
        new: dict[str, Any] = {}
        for prm in changes:
            row = self._rows.get(prm.name)
            if row is None:
                continue          # rclpy's own (use_sim_time) and the QoS overrides: rclpy's say
            if not row.tunable:
                return SetParametersResult(successful=False, reason=(
                    f"{prm.name}: read-only (structural; restart the node to change it)"))
            try:
                new[prm.name] = row.check(prm.value, strict=True)
            except ParameterError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        if not new:
            return SetParametersResult(successful=True)
        try:
            self.retune({**self.p, **new}, new)
        except ValueError as exc:            # the core refused the set (its message says why)
            return SetParametersResult(successful=False, reason=f"refused: {exc}")
        self.p.update(new)
        self.retunes += 1
        self.get_logger().info("retuned: " + ", ".join(f"{k} = {v}" for k, v in new.items()))
        return SetParametersResult(successful=True)

    def retune(self, values: dict[str, Any], changed: dict[str, Any]) -> None:
        """Swap in the tuning ``values`` (every parameter, ``changed`` the new ones): build the
        core objects from them (their constructors validate) and replace the old ones; raise a
        ValueError to refuse. A node with tunable parameters overrides it."""
        raise ParameterError(f"{', '.join(changed)}: this node cannot be retuned")

    # --------------------------------------------------------------- health
    def diagnostics(self) -> list[tuple[int, str]]:
        """The node's own findings for /diagnostics: (level, reason) pairs (DIAG_OK/WARN/ERROR
        of vortex_msgs_py.convert). Override it; the base has none."""
        return []

    def diagnostic_values(self) -> list[tuple[str, Any]]:
        """The node's own key/value pairs for /diagnostics. Override it; the base has none."""
        return []

    def diagnose(self) -> tuple[int, str, list[tuple[str, Any]]]:
        """(level, message, values) of the node now: the worst finding's level, every
        finding's reason (worst first; "OK" when none), and the values. Resets the period's
        rejection count and callback times."""
        now = time.perf_counter_ns() / 1e9
        findings: list[tuple[int, str]] = []
        for name, last in self._heard.items():
            age = now - (last if last is not None else self._started)
            if last is None and age > STALE_INPUT_S:
                findings.append((DIAG_WARN, f"stale input: no {name} yet ({age:.1f} s)"))
            elif last is not None and age > STALE_INPUT_S:
                findings.append((DIAG_WARN, f"stale input: no {name} for {age:.1f} s"))
        new = {k: n - self._reported_rejects[k] for k, n in self.rejected.items()
               if n > self._reported_rejects[k]}
        self._reported_rejects = Counter(self.rejected)
        for kind, n in sorted(new.items()):
            findings.append((DIAG_WARN, f"rejected {n} {kind} in the last "
                             f"{DIAGNOSTICS_PERIOD_S:g} s: {self._last_reason.get(kind, '')}"))
        findings += self.diagnostics()
        findings.sort(key=lambda f: -f[0])
        level = findings[0][0] if findings else DIAG_OK
        message = "; ".join(m for _, m in findings) if findings else "OK"
        times = sorted(self._callback_ns)
        self._callback_ns.clear()
        values: list[tuple[str, Any]] = [("level", DIAG_LEVEL_NAMES[level])]
        if times:
            pick = lambda q: times[min(len(times) - 1, int(q * len(times)))] / 1e3  # noqa: E731
            values += [("callbacks in the period", len(times)),
                       ("callback time p50 [us]", f"{pick(0.5):.1f}"),
                       ("callback time p99 [us]", f"{pick(0.99):.1f}"),
                       ("callback time max [us]", f"{times[-1] / 1e3:.1f}")]
        values += [(f"published {k}", v) for k, v in sorted(self.published.items())]
        values += [(f"received {k}", v) for k, v in sorted(self.received.items())]
        values += [(f"rejected {k}", v) for k, v in sorted(self.rejected.items())]
        values += self.diagnostic_values()
        return level, message, values

    def diagnostics_stamp_ns(self) -> int:
        """The stamp of this node's /diagnostics: its clock (sim time in SIL, where the
        recorder orders what it writes by the stamps)."""
        return self.now_ns()

    def publish_diagnostics(self) -> None:
        """One status on /diagnostics (:meth:`diagnose`), stamped :meth:`diagnostics_stamp_ns`."""
        level, message, values = self.diagnose()
        self.last_status = (level, message)
        try:
            self.publish(self._pub_diag, node_status_msg(self.diagnostics_stamp_ns(),
                                                         self.get_fully_qualified_name(),
                                                         level, message, values))
        except (RCLError, RuntimeError):          # the context is going away
            pass

    # --------------------------------------------------------------- stats
    def stats(self) -> dict[str, Any]:
        """Counters of this node: published, received and rejected per topic/kind; and the CPU
        time its process has used so far, user + system [s] (``process_cpu_s``: the node's own
        when it runs alone in its process, the whole process's when composed), and the part of
        it since the node's first input arrived (``process_cpu_since_first_input_s``: without
        the start-up)."""
        cpu = time.process_time()
        return {"node": self.get_name(), "published": dict(self.published),
                "received": dict(self.received), "rejected": dict(self.rejected),
                "answered": self.answered, "last_answered_ns": self.last_answered_ns,
                "clock_jumps": self.clock_jumps,
                "process_cpu_s": round(cpu, 4),
                "process_cpu_since_first_input_s": None if self._cpu_first_input_s is None else
                round(cpu - self._cpu_first_input_s, 4)}

    def write_stats(self) -> None:
        """Write :meth:`stats` to ``$VORTEX_STATS_DIR/<node>.json`` if that variable is set."""
        d = os.environ.get("VORTEX_STATS_DIR")
        if d:
            path = Path(d) / f"{self.get_name()}.json"
            path.write_text(json.dumps(self.stats(), indent=1))


def ros_defaults() -> None:
    """Keep DDS on loopback unless the user chose otherwise (docs/design.md, "rclpy and Fast
    DDS": otherwise discovery multicast leaves the machine)."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def make_executor(context=None):
    """The executor of every node: rclpy's EventsExecutor (faster per hop than the
    single-threaded one) driven by a spin_once loop (its ``spin()`` is not used: docs/design.md,
    "rclpy and Fast DDS"); ``VORTEX_EXECUTOR=single``
    selects the SingleThreadedExecutor."""
    if os.environ.get("VORTEX_EXECUTOR", "events") == "single":
        return rclpy.executors.SingleThreadedExecutor(context=context)
    from rclpy.experimental import EventsExecutor
    return EventsExecutor(context=context)


class StopFlag:
    """SIGINT/SIGTERM/SIGHUP set a flag instead of raising (rclpy's own handlers are off, which
    exits cleanly: docs/design.md, "rclpy and Fast DDS"). Another one at least
    :data:`ESCAPE_AFTER_S` after the first, while that one is being handled, ends the process at
    once (exit 128 + signal) after printing where every thread was: a stop that hangs (rclpy
    can hang in shutdown) cannot keep a node alive past the next signal, which is what launch
    and vortex-sil send. (Signals in quick succession are one request to stop.)"""

    def __init__(self) -> None:
        self.set = False
        self.signal = 0
        self._first = 0.0
        self._old = {s: signal.signal(s, self._handle) for s in STOP_SIGNALS}

    def _handle(self, signum, _frame) -> None:
        if self.set and time.monotonic() - self._first >= ESCAPE_AFTER_S:
            import faulthandler
            print(f"second {signal.Signals(signum).name} while stopping: exiting now; "
                  "where each thread was:", file=sys.stderr, flush=True)
            faulthandler.dump_traceback(all_threads=True)
            os._exit(128 + signum)
        if not self.set:
            self._first = time.monotonic()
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
                break                                # (not free: not after every event)
            if nodes_done(nodes):
                break
    except KeyboardInterrupt:
        pass
    for n in nodes:
        if hasattr(n, "on_shutdown"):
            n.on_shutdown(executor)
    return next((n.exit_code for n in nodes if n.exit_code), 0)


def parent_watch(logger=None) -> Callable[[], bool] | None:
    """A check that is true once the process named by ``$VORTEX_PARENT_PID`` (the launcher) is
    no longer this process's parent (it died; the kernel's parent-death signal, which vortex-sil
    also sets, is the first line; this is the one that needs no Linux); None without it."""
    want = os.environ.get(PARENT_PID_VAR, "")
    if not want.isdigit():
        return None
    parent = int(want)

    def gone() -> bool:
        if os.getppid() == parent:
            return False
        if logger is not None:
            logger.warning(f"the launcher (pid {parent}) is gone: stopping")
        return True
    return gone


def run_node(factory: Callable[..., VortexNode], name: str,
             args: Sequence[str] | None = None) -> int:
    """The ``main()`` of a node console script: init, construct, spin, clean up.

    A refused parameter or configuration is one line ``<name>: error: ...`` and exit code 2:
    also a params file that cannot be read, and a params-file section for this node with an
    unknown parameter or a value of the wrong type, whichever file of a stack it is in.
    """
    ros_defaults()
    argv = list(sys.argv if args is None else args)
    try:
        files = [(f, load_yaml(f)) for f in params_files(argv)]
        for f, data in files:
            check_params_file_syntax(f, data)
    except ValueError as exc:       # ConfigError or ParameterError naming the file
        print(f"{name}: error: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:         # bad ROS arguments, or a ROS_DOMAIN_ID DDS cannot use
        print(f"{name}: error: ROS: {str(exc).splitlines()[0]}", file=sys.stderr)
        return EXIT_CONFIG
    stop = StopFlag()
    node = None
    code = 0
    try:
        node = factory(params_files=files, command_line=argv)
        # rclpy's first log line in a process inspects its caller's source (milliseconds, more
        # on a loaded machine): pay it now, not in the control chain
        node.get_logger().info("ready")
        # What exists now lives as long as the process: out of the collector's sight, so that
        # its collections (every ~700 allocations, and the hot path allocates) stay short.
        gc.collect()
        gc.freeze()
        executor = make_executor()
        code = spin_nodes([node], executor, stop, check=parent_watch(node.get_logger()))
        executor.shutdown(timeout_sec=1.0)
    except ValueError as exc:       # ParameterError, ConfigError and every core error
        print(f"{name}: error: {exc}", file=sys.stderr)
        code = EXIT_CONFIG
    except RCLError as exc:         # e.g. a ROS_DOMAIN_ID DDS cannot use
        print(f"{name}: error: ROS: {str(exc).splitlines()[0]}", file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            node.flush()
            node.write_stats()
            node.destroy_node()
        rclpy.try_shutdown()
    return code
