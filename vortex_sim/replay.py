"""vortex-replay: republish a bag's recorded messages, as the recorded bytes, with the recorded
timing, and a /clock that follows the bag.

Timing: each message is published when the wall time since the start equals its log-time offset
from ``--start`` divided by ``--rate`` (late messages go out at once, so a slow consumer delays
but never reorders). /clock: the recorded /clock messages when the bag has them and /clock is
selected, otherwise a /clock synthesised at each new log time, so that ``use_sim_time`` nodes
follow the bag either way. QoS: the contract's for contract topics (transient local topics stay
latched), reliable volatile depth 100 otherwise. Before the first message the replay waits (at
most ``--wait`` s) for every topic to have a subscriber, then a moment more for the subscribers
to finish matching (messages sent right after matching can be lost: docs/design.md, "rclpy
and Fast DDS").

Order across topics: DDS keeps each topic's order but not the order between topics, so a state
change (a transient-local topic: a new path, a control mode) could reach a subscriber after
the odometry that followed it in the bag. After each state message the replay pauses
``STATE_GAP_S`` of wall time (and shifts the rest of the schedule by as much) so that it arrives
first; a DDS acknowledgement would be the cleaner signal, but Fast DDS asks for those only every
3 s by default.
"""
from __future__ import annotations

import importlib
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import rclpy
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from vortex_common.cliutil import ArgumentParser, run_cli
from vortex_msgs_py import contract as C
from vortex_msgs_py.bag import BagError, TopicInfo, info, read_raw
from vortex_msgs_py.convert import clock_msg
from vortex_msgs_py.node import VortexNode
from vortex_msgs_py.runtime import StopFlag, ros_defaults

from .attach import write_stats

PROG = "vortex-replay"
NS = 1_000_000_000
#: QoS of a topic the contract does not know.
QOS_OTHER = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
#: After the subscribers are matched, wait this long before the first message [s wall].
SETTLE_S = 0.5
#: Stop waiting for the remaining topics' subscribers when no new one matched for this long [s].
MATCH_QUIET_S = 1.0
#: Wait this long at most for the last messages to be acknowledged [s wall].
ACK_TIMEOUT_S = 3.0
#: The pause after a state (transient-local) message, so it arrives before what follows [s wall].
STATE_GAP_S = 0.02
#: Longest single sleep while pacing, so that a signal is seen promptly [s].
MAX_SLEEP_S = 0.05


@dataclass(frozen=True)
class ReplayPlan:
    """What to replay: ``topics`` (published as recorded, /clock included when
    ``recorded_clock``), from log time ``start_ns`` to ``end_ns``, at ``rate`` x the recorded
    speed."""

    path: Path
    topics: tuple[TopicInfo, ...]
    recorded_clock: bool
    start_ns: int
    end_ns: int
    rate: float

    @property
    def duration_s(self) -> float:
        """Log time to play [s]."""
        return (self.end_ns - self.start_ns) / NS


def message_class(type_name: str) -> type:
    """The rclpy message class of ``pkg/msg/Name``; BagError if it cannot be imported."""
    pkg, _, name = type_name.partition("/msg/")
    try:
        return getattr(importlib.import_module(f"{pkg}.msg"), name)
    except (ImportError, AttributeError, ValueError):
        raise BagError(f"no Python message class for '{type_name}' (is the {pkg or '?'} "
                       "package installed?)") from None


def plan_replay(path: str | Path, topics: Sequence[str] | None = None, rate: float = 1.0,
                start_s: float = 0.0) -> ReplayPlan:
    """Check the request against the bag; BagError (a ValueError) naming what is wrong."""
    if not math.isfinite(rate) or rate <= 0.0:
        raise BagError(f"--rate must be a positive number, got {rate:g}")
    if not math.isfinite(start_s) or start_s < 0.0:
        raise BagError(f"--start must be a non-negative number of seconds, got {start_s:g}")
    bag = info(path)
    if bag.message_count == 0:
        raise BagError(f"{bag.path}: the bag has no messages")
    by_name = {t.name: t for t in bag.topics if t.count > 0}
    # a contract name also selects the topic recorded under a namespace (/manta/odometry)
    by_name.update({C.key_of(n): t for n, t in by_name.items() if C.key_of(n) not in by_name})
    if topics is not None:
        unknown = [n for n in topics if n not in by_name]
        if unknown:
            raise BagError(f"--topics: {', '.join(unknown)} not in the bag (it has: "
                           f"{', '.join(t.name for t in bag.topics if t.count > 0)})")
        chosen = list({by_name[n].name: by_name[n] for n in topics}.values())
    else:
        chosen = [t for t in bag.topics if t.count > 0]
    if start_s > bag.duration_s:
        raise BagError(f"--start {start_s:g} s is beyond the end of the bag "
                       f"({bag.duration_s:.3f} s long)")
    for t in chosen:
        message_class(t.type_name)
    recorded_clock = any(t.name == C.CLOCK.name for t in chosen)
    return ReplayPlan(bag.path, tuple(chosen), recorded_clock,
                      bag.start_ns + int(round(start_s * NS)), bag.end_ns, rate)


class ReplayNode(VortexNode):
    """Node ``replay``: one publisher per replayed topic plus /clock; :meth:`run` plays."""

    DIAGNOSTICS = False       # a tool, not a node of the graph

    def __init__(self, plan: ReplayPlan, **kwargs) -> None:
        super().__init__("replay", (), **kwargs)
        self.plan = plan
        self.pubs = {}
        for t in plan.topics:
            # a contract topic is published under this node's namespace, whichever it was
            # recorded under (a bag of /manta replays into a graph at the root); others as
            # recorded
            row = C.TOPICS_BY_NAME.get(C.key_of(t.name))
            qos = row.qos if row is not None else QOS_OTHER
            self.pubs[t.name] = self.create_publisher(message_class(t.type_name),
                                                      row.ros_name if row else t.name, qos)
        self.state_topics = {n for n, p in self.pubs.items()
                             if p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL}
        self.clock_pub = (self.pubs[C.CLOCK.name] if plan.recorded_clock
                          else self.create_publisher(C.CLOCK.msg_type, C.CLOCK.name, C.CLOCK.qos))

    def wait_for_subscribers(self, timeout_s: float, stop: StopFlag) -> None:
        """Until every replayed topic has a subscriber, or ``timeout_s``, or no new one matched
        for :data:`MATCH_QUIET_S` once some did; then :data:`SETTLE_S` more if any did."""
        start = last_change = time.monotonic()
        matched: frozenset[str] = frozenset()
        while not stop.set and time.monotonic() - start < timeout_s:
            now_matched = frozenset(n for n, p in self.pubs.items()
                                    if p.get_subscription_count() > 0)
            if len(now_matched) == len(self.pubs):
                matched = now_matched
                break
            if now_matched != matched:
                matched, last_change = now_matched, time.monotonic()
            elif matched and time.monotonic() - last_change >= MATCH_QUIET_S:
                break
            time.sleep(0.01)
        missing = [n for n in self.pubs if n not in matched]
        if timeout_s > 0.0 and missing:
            print(f"{PROG}: no subscriber on {', '.join(missing)}", file=sys.stderr)
        if matched and not stop.set:
            time.sleep(SETTLE_S)

    def run(self, stop: StopFlag, progress_period_s: float = 5.0) -> float:
        """Publish the plan; returns the wall time the playing took [s]."""
        plan = self.plan
        names = [t.name for t in plan.topics]
        t0 = time.monotonic()
        next_progress = t0 + progress_period_s
        last_clock = -1
        for topic, _type, log_ns, data in read_raw(plan.path, names, start_ns=plan.start_ns):
            target = t0 + (log_ns - plan.start_ns) / NS / plan.rate
            while not stop.set:
                wait = target - time.monotonic()
                if wait <= 0.0:
                    break
                time.sleep(min(wait, MAX_SLEEP_S))
            if stop.set:
                break
            if not plan.recorded_clock and log_ns > last_clock:
                self.publish(self.clock_pub, clock_msg(log_ns))
                last_clock = log_ns
            self.publish(self.pubs[topic], data)
            if topic in self.state_topics:         # delivered before what follows it
                time.sleep(STATE_GAP_S)
                t0 += STATE_GAP_S
            now = time.monotonic()
            if now >= next_progress:
                next_progress = now + progress_period_s
                print(f"{PROG}: {(log_ns - plan.start_ns) / NS:.1f} / {plan.duration_s:.1f} s "
                      f"of the bag, {sum(self.published.values())} messages", file=sys.stderr)
        elapsed = time.monotonic() - t0
        deadline = time.monotonic() + ACK_TIMEOUT_S
        for p in {id(p): p for p in (*self.pubs.values(), self.clock_pub)}.values():
            left = deadline - time.monotonic()
            if left <= 0.0 or stop.set:
                break
            p.wait_for_all_acked(Duration(nanoseconds=int(left * NS)))
        return elapsed


def _parser() -> ArgumentParser:
    ap = ArgumentParser(prog=PROG, description="Republish a recorded MCAP bag with its timing "
                        "(and /clock). ROS arguments go after --ros-args.")
    ap.add_argument("file", help="the .mcap bag (finalised; see vortex-bag recover)")
    ap.add_argument("--topics", nargs="+", metavar="TOPIC",
                    help="replay only these topics (default: every topic of the bag)")
    ap.add_argument("--rate", type=float, default=1.0,
                    help="speed factor over the recorded timing (default 1)")
    ap.add_argument("--start", type=float, default=0.0, metavar="S",
                    help="skip the first S seconds of the bag (default 0)")
    ap.add_argument("--wait", type=float, default=5.0, metavar="S",
                    help="wait at most S seconds for subscribers before the first message "
                    "(default 5; 0: do not wait)")
    return ap


def _main(argv: Sequence[str] | None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    a = _parser().parse_args(remove_ros_args([PROG, *argv])[1:])
    topics = None if a.topics is None else [n for arg in a.topics for n in arg.split(",") if n]
    if not math.isfinite(a.wait) or a.wait < 0.0:
        raise BagError(f"--wait must be a non-negative number of seconds, got {a.wait:g}")
    plan = plan_replay(a.file, topics, a.rate, a.start)
    ros_defaults()
    rclpy.init(args=[PROG, *argv], signal_handler_options=SignalHandlerOptions.NO)
    stop = StopFlag()
    node = None
    try:
        node = ReplayNode(plan)
        node.wait_for_subscribers(a.wait, stop)
        elapsed = node.run(stop)
        counts = dict(node.published)
        write_stats(node)
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    total = sum(counts.values())
    per_topic = ", ".join(f"{n} {c}" for n, c in sorted(counts.items()))
    print(f"{PROG}: {'interrupted after' if stop.set else 'replayed'} {total} messages of "
          f"{plan.path.name} in {elapsed:.2f} s: {per_topic or 'none'}")
    return 130 if stop.set else 0


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``vortex-replay``."""
    return run_cli(PROG, _main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
