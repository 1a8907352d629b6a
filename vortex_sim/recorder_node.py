"""rclpy node that records contract topics, as the serialized bytes received, to an MCAP bag.

Log time of a message: on the robot, when the recorder received it (wall time). With
``use_sim_time`` (SIL) the simulation time the message belongs to: the time a /clock carries,
the header stamp of a stamped message (every answer in the lockstep chain carries the stamp of
the odometry it answers), and for a message without a header (thruster forces, control mode,
segments) the latest of those times received before it. So a SIL bag is the same from run to
run, log times included, however far behind the recorder runs, and /clock may be published
less often than every step without coarsening the log times. A stamp of 0 (latched messages
sent before the first /clock) is logged at the latest time. Publish time = log time (rclpy does
not hand a raw callback the sender's time stamp).

The file is finalised on SIGINT/SIGTERM after the messages still in flight are drained (see
:meth:`RecorderNode.on_shutdown`); after a SIGKILL, ``vortex-bag recover`` keeps every complete
chunk.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException
from rcl_interfaces.msg import ParameterDescriptor

from vortex_msgs_py import contract as C
from vortex_msgs_py.bag import BagWriter, leading_time_ns
from vortex_msgs_py.convert import clock_msg
from vortex_msgs_py.node import VortexNode
from vortex_msgs_py.parameters import Param, ParameterError
from vortex_msgs_py.runtime import run_node

#: Drain on shutdown until no message arrived for this long [s wall] ...
DRAIN_QUIET_S = 0.3
#: ... or this long at most [s wall].
DRAIN_MAX_S = 5.0
#: With sim time, /recorder/progress is published every this much of it [ns] (and by a 0.1 s
#: wall timer when it has not been since the last message): the lockstep simulator's flow
#: control (its recorder_lag_s).
PROGRESS_PERIOD_NS = 250_000_000


@dataclass(frozen=True)
class TopicsParam(Param):
    """A list of contract topic names (a comma-separated string is accepted too)."""

    def descriptor(self) -> ParameterDescriptor:
        d = super().descriptor()
        d.dynamic_typing = True     # so that `-p topics:=/odometry` (a string) reaches check()
        d.additional_constraints = f"names from the contract: {', '.join(C.TOPICS_BY_NAME)}"
        return d

    def check(self, value: Any, strict: bool = False) -> list[str]:
        if isinstance(value, str):
            value = [v for v in value.replace(",", " ").split() if v]
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            raise ParameterError(f"{self.name}: expected a list of topic names, got {value!r}")
        unknown = [v for v in value if v not in C.TOPICS_BY_NAME]
        if unknown:
            raise ParameterError(f"{self.name}: unknown topic(s) {', '.join(unknown)} (the "
                                 f"contract has: {', '.join(C.TOPICS_BY_NAME)})")
        if not value:
            raise ParameterError(f"{self.name}: no topic given (the contract has: "
                                 f"{', '.join(C.TOPICS_BY_NAME)})")
        return list(dict.fromkeys(value))      # drop repeats, keep the order


RECORDER_PARAMS = (
    Param("output", "", "the .mcap file to write (overwritten; missing folders are created); "
          "required"),
    TopicsParam("topics", [t.name for t in C.RECORDED_TOPICS], "contract topics to record "
                "(default: every topic of the contract but the recorder's own progress)"),
    Param("chunk_size_kib", 32, "MCAP chunk size [KiB, uncompressed]; a SIGKILL loses the chunk "
          "in progress", low=1, high=65536),
    Param("flush_period_s", 1.0, "also close the chunk in progress once it is this old [s wall], "
          "bounding the loss after a SIGKILL at low rates; 0: only when full",
          low=0.0, high=3600.0),
)


def _has_header(t: C.Topic) -> bool:
    """Whether messages of ``t`` begin with a std_msgs/Header (whose stamp leads the CDR)."""
    fields = t.msg_type.get_fields_and_field_types()
    return next(iter(fields.items()), ("", ""))[1] == "std_msgs/Header"


class RecorderNode(VortexNode):
    """Subscribes (raw, reader QoS that sees every message) to ``topics`` and writes each
    message's CDR bytes to ``output``; ``stats()`` adds ``recorded``: messages per topic."""

    PARAMS = RECORDER_PARAMS

    #: it records /diagnostics and reports nothing there itself (its own reports would reach
    #: it after it stopped recording; its counts are in its stats)
    DIAGNOSTICS = False

    def __init__(self, **kwargs) -> None:
        super().__init__("recorder", self.PARAMS, **kwargs)
        out = self.p["output"]
        if not out.strip():
            raise ParameterError("output: required (the .mcap file to write), e.g. "
                                 "-p output:=run.mcap")
        self.output = Path(out).expanduser()
        if self.output.suffix != ".mcap":
            raise ParameterError(f"output: '{out}' must end in .mcap")
        if self.output.is_dir():
            raise ParameterError(f"output: '{out}' is a directory")
        self.topics = [C.topic(n) for n in self.p["topics"]]
        period = self.p["flush_period_s"]
        if self.output.exists():
            self.get_logger().warning(f"overwriting {self.output}")
        try:
            self.output.parent.mkdir(parents=True, exist_ok=True)
            self.writer = BagWriter(self.output,
                                    [(t.name, t.type_name, t.qos) for t in self.topics],
                                    # the channels have the full names (under the namespace)
                                    channel_names={t.name: self.resolve_topic_name(t.ros_name)
                                                   for t in self.topics},
                                    chunk_size=self.p["chunk_size_kib"] * 1024,
                                    flush_period_s=period if period > 0.0 else None)
        except OSError as exc:
            raise ParameterError(f"output: cannot write '{out}': {exc.strerror or exc}") from None
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        self._time_ns = 0           # latest sim time carried by a message received here
        # The progress reported: the newest stamp written, never lower (a /clock can arrive
        # after a stamped message of a later step; the log time then follows it back, the
        # progress must not, or a simulator waiting for it would wait for ever)
        self._progress_ns = 0
        self._progress_sent: int | None = None
        self.pub_progress = self.publisher(C.RECORDER_PROGRESS)
        if self.sim_time:
            self.create_timer(0.1, self._progress_tick,
                              clock=rclpy.clock.Clock(clock_type=rclpy.clock.ClockType.STEADY_TIME))
        for t in self.topics:
            timed = t is C.CLOCK or _has_header(t)
            self.subscribe(t, partial(self.on_message, t.name, timed), raw=True, every=True)
        self.get_logger().info(f"recording {len(self.topics)} topics to {self.output}")

    def on_message(self, name: str, timed: bool, data: bytes) -> None:
        if self.writer.closed:      # another node's shutdown spins the shared executor on
            self.reject("message after the bag was closed", name)
            return
        if not self.sim_time:
            stamp = time.time_ns()          # = the node's ROS clock, at 1/40 of the cost of now()
        elif timed:
            try:
                stamp = leading_time_ns(data)   # as carried, also when the sim time jumps back
            except ValueError as exc:
                self.reject(name, str(exc))
                stamp = 0
            if name == C.CLOCK.name:
                self._time_ns = stamp
            elif stamp > 0:
                self._time_ns = max(self._time_ns, stamp)
            else:
                stamp = self._time_ns
        else:
            stamp = self._time_ns
        self.writer.write(name, data, stamp)
        if self.sim_time:
            self._progress_ns = max(self._progress_ns, stamp)
            if (self._progress_sent is None
                    or self._progress_ns - self._progress_sent >= PROGRESS_PERIOD_NS):
                self._send_progress()

    def _progress_tick(self) -> None:
        if self.writer.total and self._progress_ns != self._progress_sent \
                and not self.writer.closed:
            self._send_progress()

    def _send_progress(self) -> None:
        """/recorder/progress: the sim time of the newest message written."""
        self._progress_sent = self._progress_ns
        self.publish(self.pub_progress, clock_msg(self._progress_ns))

    # --------------------------------------------------------------- shutdown
    def on_shutdown(self, executor) -> None:
        """Drain what is still in flight (spin until :data:`DRAIN_QUIET_S` pass without a new
        message, at most :data:`DRAIN_MAX_S`), then finalise the file."""
        if self.writer.closed:
            return
        start = last_change = time.monotonic()
        seen = self.writer.total
        try:
            while rclpy.ok(context=executor.context):
                now = time.monotonic()
                if now - last_change >= DRAIN_QUIET_S or now - start >= DRAIN_MAX_S:
                    break
                executor.spin_once(timeout_sec=0.05)
                if self.writer.total != seen:
                    seen, last_change = self.writer.total, time.monotonic()
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        self.close()

    def close(self) -> None:
        """Finalise the bag (idempotent) and log what was recorded."""
        if self.writer.closed:
            return
        self.writer.close()
        counts = ", ".join(f"{n} {c}" for n, c in self.writer.counts.items())
        self.get_logger().info(f"wrote {self.writer.total} messages to {self.output}: {counts}")

    def destroy_node(self) -> None:
        if hasattr(self, "writer"):
            self.close()
        super().destroy_node()

    def stats(self) -> dict[str, Any]:
        s = super().stats()
        s["recorded"] = dict(self.writer.counts) if hasattr(self, "writer") else {}
        s["output"] = str(getattr(self, "output", ""))
        return s


def main(args=None) -> int:
    """Console script ``vortex-recorder``."""
    return run_node(RecorderNode, "vortex-recorder", args)


if __name__ == "__main__":
    raise SystemExit(main())
