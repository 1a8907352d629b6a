"""A node's health on /diagnostics, in the shape of ROS's ``diagnostic_updater``: tasks that
each fill a status (a summary level and message, key/value pairs), run by an :class:`Updater`
once a period of wall time or at once (:meth:`Updater.force_update`).

Unlike ``diagnostic_updater``, which publishes one status per task (``node: task``), the
updater composes its tasks into one status per node, named by the node's full name (as its
``CompositeDiagnosticTask`` does): the readers of /diagnostics (the tests, vortex-bag, a
viewer) find a node's health under its own name. The tasks every node has are here; a node
adds its own with :meth:`Updater.add`.
"""
from __future__ import annotations

import time
from collections import Counter, deque
from typing import Any, Callable

from .contract import DIAGNOSTICS
from .convert import DIAG_LEVEL_NAMES, DIAG_OK, DIAG_WARN, node_status_msg

#: How often every node reports on /diagnostics [s, wall time: also while a sim clock stands].
DIAGNOSTICS_PERIOD_S = 1.0
#: A stream input not heard for this long is stale: WARN on /diagnostics [s, wall time].
STALE_INPUT_S = 1.0


class Status:
    """What a task reports, as ``diagnostic_updater.DiagnosticStatusWrapper``: a summary
    (:meth:`summary`, :meth:`merge_summary`) and key/value pairs (:meth:`add`).

    Every finding merged in is kept, so that the composed message lists them worst first
    (``diagnostic_updater`` keeps the order of the tasks)."""

    def __init__(self) -> None:
        self.findings: list[tuple[int, str]] = []
        self.values: list[tuple[str, Any]] = []

    def summary(self, level: int, message: str) -> None:
        """Set the summary to ``level`` (DIAG_OK/WARN/ERROR of vortex_msgs_py.convert) and
        ``message``, dropping what was merged before."""
        self.findings = [(level, message)]

    def merge_summary(self, level: int, message: str) -> None:
        """Add a finding: the level is the worst one's; the message lists the findings that are
        not OK, worst first (the OK ones only when every finding is OK)."""
        self.findings.append((level, message))

    def add(self, key: str, value: Any) -> None:
        """A key/value pair (the value is sent as its ``str``)."""
        self.values.append((key, value))

    @property
    def level(self) -> int:
        return max((lvl for lvl, _ in self.findings), default=DIAG_OK)

    @property
    def message(self) -> str:
        bad = [f for f in self.findings if f[0] > DIAG_OK]
        shown = sorted(bad, key=lambda f: -f[0]) if bad else self.findings
        return "; ".join(m for _, m in shown) if shown else "OK"


#: A task: fills the status it is handed (``diagnostic_updater``'s FunctionDiagnosticTask).
Task = Callable[[Status], None]


class Updater:
    """The tasks of ``node`` (a :class:`~vortex_msgs_py.node.VortexNode`) and its /diagnostics,
    as ``diagnostic_updater.Updater``.

    With a ``period`` [s wall], the composed status is published that often (steady clock: also
    while a sim clock stands), stamped ``node.diagnostics_stamp_ns()``; None: never (the
    recorder, which records the others). The status's values start with ``level``, then every
    task's in the order the tasks were added.
    """

    def __init__(self, node: Any, period: float | None = DIAGNOSTICS_PERIOD_S) -> None:
        self.node = node
        self.tasks: list[tuple[str, Task]] = []
        #: (level, message) of the last status published
        self.last_status: tuple[int, str] | None = None
        self._pub = None
        if period is not None:
            from rclpy.clock import Clock, ClockType
            self._pub = node.publisher(DIAGNOSTICS)
            node.create_timer(period, self.force_update,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))

    def add(self, name: str, task: Task) -> None:
        """Run ``task`` in every update, after the tasks added before it."""
        self.tasks.append((name, task))

    def readers(self) -> int:
        """How many subscriptions /diagnostics has matched (0 when not published)."""
        return 0 if self._pub is None else self._pub.get_subscription_count()

    def run(self) -> tuple[int, str, list[tuple[str, Any]]]:
        """(level, message, values) of the node now: every task run, their statuses composed."""
        stat = Status()
        for _name, task in self.tasks:
            task(stat)
        return stat.level, stat.message, [("level", DIAG_LEVEL_NAMES[stat.level]), *stat.values]

    def force_update(self) -> None:
        """Publish the status now (what the timer does every period; a node calls it when
        something it reports changed, not to wait for the next period)."""
        if self._pub is None:
            return
        level, message, values = self.run()
        self.last_status = (level, message)
        node = self.node
        try:
            node.publish(self._pub, node_status_msg(node.diagnostics_stamp_ns(),
                                                    node.get_fully_qualified_name(),
                                                    level, message, values))
        except RuntimeError:          # (rclpy's RCLError) the context is going away
            pass


# ----------------------------------------------------------------------- every node's tasks
class StaleInputs:
    """WARN for each stream input not heard for :data:`STALE_INPUT_S` (or never) [wall time].
    ``heard`` maps each watched input to when it was last heard [s, ``perf_counter``], None
    before the first."""

    def __init__(self) -> None:
        self.heard: dict[str, float | None] = {}
        self.started = time.perf_counter_ns() / 1e9

    def __call__(self, stat: Status) -> None:
        now = time.perf_counter_ns() / 1e9
        for name, last in self.heard.items():
            age = now - (last if last is not None else self.started)
            if last is None and age > STALE_INPUT_S:
                stat.merge_summary(DIAG_WARN, f"stale input: no {name} yet ({age:.1f} s)")
            elif last is not None and age > STALE_INPUT_S:
                stat.merge_summary(DIAG_WARN, f"stale input: no {name} for {age:.1f} s")


class Rejections:
    """WARN for each kind of input rejected since the last update, with the last reason."""

    def __init__(self, rejected: Counter[str], last_reason: dict[str, str]) -> None:
        self.rejected, self.last_reason = rejected, last_reason
        self.reported: Counter[str] = Counter()

    def __call__(self, stat: Status) -> None:
        new = {k: n - self.reported[k] for k, n in self.rejected.items()
               if n > self.reported[k]}
        self.reported = Counter(self.rejected)
        for kind, n in sorted(new.items()):
            stat.merge_summary(DIAG_WARN, f"rejected {n} {kind} in the last "
                               f"{DIAGNOSTICS_PERIOD_S:g} s: {self.last_reason.get(kind, '')}")


class CallbackTimes:
    """The time the node's subscription callbacks took since the last update (``durations``
    [ns], appended by the node): their count, p50, p99 and max [us]."""

    def __init__(self) -> None:
        self.durations: deque[int] = deque(maxlen=8192)

    def __call__(self, stat: Status) -> None:
        times = sorted(self.durations)
        self.durations.clear()
        if times:
            pick = lambda q: times[min(len(times) - 1, int(q * len(times)))] / 1e3  # noqa: E731
            stat.add("callbacks in the period", len(times))
            stat.add("callback time p50 [us]", f"{pick(0.5):.1f}")
            stat.add("callback time p99 [us]", f"{pick(0.99):.1f}")
            stat.add("callback time max [us]", f"{times[-1] / 1e3:.1f}")


def counters_task(published: Counter[str], received: Counter[str],
                  rejected: Counter[str]) -> Task:
    """The node's counters since the start: published, received and rejected per topic/kind."""
    def counters(stat: Status) -> None:
        for what, counts in (("published", published), ("received", received),
                             ("rejected", rejected)):
            for k, v in sorted(counts.items()):
                stat.add(f"{what} {k}", v)
    return counters
